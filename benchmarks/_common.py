"""Helpers the benchmarks share: where the released agents live, per-process caches, the
episode loop over worker processes, interleaved timing, the machine's description and tables.

The benchmarks are scripts (``python benchmarks/<name>.py``), so this module is imported as
``_common`` from the script's own folder.
"""

from __future__ import annotations

import argparse
import datetime
import multiprocessing as mp
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

T = TypeVar("T")
R = TypeVar("R")

REPO = Path(__file__).resolve().parents[1]
ZOO_ENV = "SB3_SELFPLAY_BANSAL_ZOO"
_ZOO_PARTS = ("shared", "reference", "bansal-zoo")


def _find_zoo() -> Path:
    """``shared/reference/bansal-zoo`` in the nearest folder above the checkout that has one
    (a checkout beside ``shared/`` or a worktree a few levels below it); else the path beside
    the checkout."""
    for folder in REPO.parents:
        candidate = folder.joinpath(*_ZOO_PARTS)
        if candidate.is_dir():
            return candidate
    return REPO.parent.joinpath(*_ZOO_PARTS)


#: the released parameter files of Bansal et al. (2018), found above the checkout; overridden
#: by ``--zoo`` or the environment variable ``SB3_SELFPLAY_BANSAL_ZOO``
DEFAULT_ZOO = _find_zoo()

HUMANOID_GAMES = ("run-to-goal-humans", "you-shall-not-pass", "sumo-humans", "kick-and-defend")
#: height of the surface under the agents (the Sumo ring's top, else the floor)
SURFACE_Z = {"sumo-ants": 0.5, "sumo-humans": 0.5}
#: torso height above the surface below which a humanoid has fallen: the Sumo loss rule (0.5
#: above the ring); elsewhere the released code's "done" rule of the field games
FALLEN_Z = {"sumo-humans": 0.5}
DEFAULT_FALLEN_Z = 0.8


# ------------------------------------------------------------------------ reference files
def default_zoo() -> Path:
    """``$SB3_SELFPLAY_BANSAL_ZOO`` if set, else :data:`DEFAULT_ZOO`."""
    return Path(os.environ.get(ZOO_ENV, DEFAULT_ZOO))


def add_zoo_argument(parser: argparse.ArgumentParser) -> None:
    """``--zoo DIR``: the folder of the released parameter files."""
    parser.add_argument(
        "--zoo",
        type=Path,
        default=default_zoo(),
        help=f"folder holding the released parameter files (default: ${ZOO_ENV} or %(default)s)",
    )


# -------------------------------------------------------------------------------- caches
_CACHE: dict[Any, Any] = {}


def cached(key: Any, build: Callable[[], T]) -> T:
    """A per-process memo: ``build()`` once per key (games, loaded agents) in each worker."""
    if key not in _CACHE:
        _CACHE[key] = build()
    return _CACHE[key]


def episode_seed(seed: int, episode: int) -> int:
    """Reset seed of episode ``episode``: the same for every pairing and benchmark of a run."""
    return int(np.random.SeedSequence([seed, episode]).generate_state(1)[0])


def torso_height(game: Any, seat: int) -> float:
    """Torso height of ``seat`` above the surface it stands on."""
    return game.agents[seat].torso_z(game.data) - SURFACE_Z.get(game.name, 0.0)


def view_kwargs(game: str) -> dict[str, Any]:
    """Keyword arguments that put a view's learner in seat 0 of ``game`` (the first role of an
    asymmetric game)."""
    from sb3_selfplay.envs import GAMES

    cls = GAMES[game][0]
    return {"seat": 0} if cls.symmetric else {"role": cls.roles[0]}


# ------------------------------------------------------------------------- worker loop
def run_tasks(
    work: Callable[[T], R], tasks: Sequence[T], jobs: int = 1, progress: bool = True
) -> Iterator[R]:
    """``work(task)`` for every task, in this process (``jobs == 1``, in order) or in ``jobs``
    spawned workers (in completion order), with a progress bar on stderr.

    :param work: a module-level function (it is pickled to spawned workers)
    :param tasks: picklable tasks
    :param jobs: worker processes
    :param progress: show the bar
    """
    from tqdm import tqdm

    bar = tqdm(total=len(tasks), unit="ep", disable=not progress, file=sys.stderr)
    pool = None
    if jobs == 1:
        stream: Iterable[R] = map(work, tasks)
    else:
        pool = mp.get_context("spawn").Pool(jobs)
        stream = pool.imap_unordered(work, tasks, chunksize=1)
    try:
        for item in stream:
            bar.update()
            yield item
    finally:
        bar.close()
        if pool is not None:
            pool.close()
            pool.join()


# ------------------------------------------------------------------------------- timing
def interleaved(
    configs: Sequence[str], measure: Callable[[str], float], repeats: int
) -> dict[str, list[float]]:
    """Measure every configuration ``repeats`` times, interleaved, so drift and the load of a
    shared machine hit all alike: round ``r`` runs the configurations rotated by ``r``.

    :param configs: configuration names
    :param measure: ``measure(name)`` returns one figure (e.g. steps/s)
    :param repeats: rounds
    :return: name -> figures, in round order
    """
    results: dict[str, list[float]] = {name: [] for name in configs}
    for r in range(repeats):
        k = r % len(configs)
        for name in [*configs[k:], *configs[:k]]:
            results[name].append(measure(name))
    return results


def median(values: Iterable[float]) -> float:
    """The median (nan for no values)."""
    values = list(values)
    return statistics.median(values) if values else float("nan")


class Stopwatch:
    """``with Stopwatch() as t: ...`` then ``t.seconds``."""

    def __enter__(self) -> Stopwatch:
        self._start = time.perf_counter()
        self.seconds = 0.0
        return self

    def __exit__(self, *exc: object) -> None:
        self.seconds = time.perf_counter() - self._start


# ------------------------------------------------------------------------------ machine
def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine_description() -> str:
    """One line: CPU, cores, memory, load, OS and the versions that decide the speed."""
    parts = [_cpu_model(), f"{os.cpu_count()} logical cores"]
    try:
        pages = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        parts.append(f"{pages / 2**30:.0f} GiB RAM")
    except (ValueError, OSError, AttributeError):
        pass
    try:
        load = os.getloadavg()
        parts.append(f"load {load[0]:.2f}/{load[1]:.2f}/{load[2]:.2f} (1/5/15 min)")
    except OSError:
        pass
    versions = [f"Python {platform.python_version()}"]
    for module in ("numpy", "torch", "mujoco", "stable_baselines3", "sb3_contrib"):
        mod = sys.modules.get(module)
        if mod is not None:
            versions.append(f"{module} {getattr(mod, '__version__', '?')}")
    return f"{', '.join(parts)}; {platform.system()} {platform.release()}; {', '.join(versions)}"


def today() -> str:
    """The date in ISO form (UTC)."""
    return datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")


# ------------------------------------------------------------------------------- tables
def markdown_table(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    """A markdown table (cells are ``str()``-ed)."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(cell) for cell in row) + " |" for row in rows]
    return "\n".join(lines)


def text_table(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    """A plain aligned table for the terminal (first column left-aligned, the rest right)."""
    rows = [[str(cell) for cell in row] for row in rows]
    widths = [
        max(len(h), *(len(r[i]) for r in rows)) if rows else len(h) for i, h in enumerate(header)
    ]

    def line(cells: Sequence[str]) -> str:
        out = [cells[0].ljust(widths[0])]
        out += [cell.rjust(width) for cell, width in zip(cells[1:], widths[1:], strict=True)]
        return "  ".join(out)

    return "\n".join([line(list(header)), line(["-" * w for w in widths]), *map(line, rows)])


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text}")
    return value
