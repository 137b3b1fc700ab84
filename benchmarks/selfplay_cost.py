"""Cost of self-play: PPO training steps/s with frozen snapshot opponents over the same PPO
with a zero opponent and no callback, measured in one run.

For every row (SumoAnts and SumoHumans x MLP PPO and LSTM RecurrentPPO x DummyVecEnv and
SubprocVecEnv) one model trains on one vectorized env in two configurations, interleaved (the
order alternates every round) so that drift and the load of the machine hit both alike:

``selfplay``
    ``SelfPlayCallback``: a snapshot every rollout, and at every reset an opponent drawn from the
    store (delta 0.5) and played by a frozen policy. The store is prefilled with ``--prefill``
    versions so that draws spread over many versions and miss the opponent cache as in a long run.
``zero``
    the zero opponent, no callback.

The figure per configuration is the median over ``--repeats`` timed ``learn`` calls of
``--rollouts`` rollouts each (collection and update; a first untimed round warms up).
Target: selfplay / zero >= 0.9 in every row. Beside it, the ratio of CPU seconds per step (the
trainer's and its workers', zero over selfplay, so 1 again means free): on a shared machine the
wall-clock ratio moves with the other jobs, the CPU-time ratio much less. And where that CPU
time goes: the seconds inside MuJoCo's ``mj_step`` per step of each configuration (the two games
differ in their physics: an opponent that moves makes other contacts than one that lies still),
and the CPU-time ratio of the rest (PPO, the envs' Python, and the self-play machinery: opponent
forward, draws at resets, snapshot writes).

Also printed: the frozen opponent's forward (SB3's torch path against the numpy one), the size of
one snapshot on disk per game and policy, and with ``--memory`` the peak RSS of the trainer and
its workers over a run that writes many snapshots (the opponent cache is bounded, so it should
stay flat).

Usage::

    python benchmarks/selfplay_cost.py                      # all rows, about 6 minutes
    python benchmarks/selfplay_cost.py --rows sumo-ants/mlp/dummy --repeats 5 --rollouts 2
    python benchmarks/selfplay_cost.py --memory --memory-rollouts 60
    python benchmarks/selfplay_cost.py --markdown docs/selfplay_cost.md
"""

from __future__ import annotations

import argparse
import contextlib
import os
import resource
import sys
import tempfile
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium
import mujoco
import numpy as np
import torch
from _common import (
    Stopwatch,
    interleaved,
    machine_description,
    markdown_table,
    median,
    positive_int,
    text_table,
    today,
)
from gymnasium import spaces
from sb3_contrib import RecurrentPPO
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize

import sb3_selfplay  # noqa: F401  (registers the ids)
from sb3_selfplay.callbacks import SelfPlayCallback
from sb3_selfplay.opponents import FrozenPolicy
from sb3_selfplay.policies import lstm_policy_kwargs, mlp_policy_kwargs
from sb3_selfplay.sampling import OpponentSampler
from sb3_selfplay.store import SnapshotStore

TARGET = 0.9
GAMES = {"sumo-ants": "sb3_selfplay/SumoAnts-v0", "sumo-humans": "sb3_selfplay/SumoHumans-v0"}
ALGOS = ("mlp", "lstm")
VECS = ("dummy", "subproc")
ALL_ROWS = [f"{g}/{a}/{v}" for g in GAMES for a in ALGOS for v in VECS]
CONFIGS = ("selfplay", "zero")


@dataclass(frozen=True)
class Row:
    game: str
    algo: str
    vec: str

    @classmethod
    def parse(cls, text: str) -> Row:
        game, algo, vec = text.split("/")
        return cls(game, algo, vec)

    @property
    def label(self) -> str:
        return f"{self.game}/{self.algo}/{self.vec}"


class PhysicsClock(gymnasium.Wrapper):
    """Times MuJoCo's ``mj_step`` in this env's process (wall seconds, ``perf_counter``).

    The first clock of a process wraps ``mujoco.mj_step`` (the games call it through the module,
    so they all go through the wrapper); every config pays the same two clock reads per call.
    :meth:`physics_seconds` returns ``(pid, seconds so far)``: the envs of one process share
    one total.
    """

    def __init__(self, env: gymnasium.Env) -> None:
        super().__init__(env)
        if not hasattr(mujoco.mj_step, "seconds"):
            step = mujoco.mj_step

            def timed_step(*args: Any) -> None:
                start = time.perf_counter()
                try:
                    step(*args)
                finally:
                    timed_step.seconds += time.perf_counter() - start  # type: ignore[attr-defined]

            timed_step.seconds = 0.0  # type: ignore[attr-defined]
            mujoco.mj_step = timed_step

    def physics_seconds(self) -> tuple[int, float]:
        return os.getpid(), float(mujoco.mj_step.seconds)


def _physics_seconds(venv: Any) -> float:
    """Seconds spent in ``mj_step`` so far, summed over the processes of ``venv``'s envs."""
    return sum(dict(venv.env_method("physics_seconds")).values())


def make_model(row: Row, args: argparse.Namespace, seed: int = 0, opponent: str = "zero") -> Any:
    """A fresh model on a fresh ``VecNormalize`` env of the row (zero opponent to start)."""
    vec_cls = SubprocVecEnv if row.vec == "subproc" else DummyVecEnv
    venv = make_vec_env(
        GAMES[row.game],
        n_envs=args.n_envs,
        seed=seed,
        vec_env_cls=vec_cls,
        env_kwargs={"opponent": opponent},
        wrapper_class=PhysicsClock,
    )
    venv = VecNormalize(venv, norm_obs=True, norm_reward=True, clip_obs=10.0)
    common = dict(
        n_steps=args.n_steps,
        batch_size=min(args.batch_size, args.n_steps * args.n_envs),
        n_epochs=args.n_epochs,
        learning_rate=3e-4,
        gae_lambda=0.95,
        ent_coef=0.0,
        seed=seed,
        device="cpu",
        verbose=0,
    )
    if row.algo == "mlp":
        return PPO("MlpPolicy", venv, policy_kwargs=mlp_policy_kwargs(), **common)
    return RecurrentPPO("MlpLstmPolicy", venv, policy_kwargs=lstm_policy_kwargs(), **common)


def bench_row(row: Row, args: argparse.Namespace) -> dict[str, Any]:
    """Steps/s of both configurations of one row, interleaved.

    Each configuration has its own model and envs (built alike, same seed) that keep their state
    from one timed ``learn`` call to the next, as one long run would: the self-play envs keep
    their samplers and opponent caches, episodes continue across calls.
    """
    steps = args.rollouts * args.n_steps * args.n_envs
    with tempfile.TemporaryDirectory(prefix="selfplay_cost_") as folder:
        configs = (*CONFIGS, "random") if args.random else CONFIGS
        models = {
            config: make_model(row, args, opponent="random" if config == "random" else "zero")
            for config in configs
        }
        store = SnapshotStore(folder)
        for _ in range(args.prefill):
            store.save_model(models["selfplay"])
        callback = SelfPlayCallback(folder, delta=0.5)

        cpu: dict[str, list[float]] = {config: [] for config in configs}
        physics: dict[str, list[float]] = {config: [] for config in configs}

        def measure(config: str) -> float:
            model = models[config]
            pids = [os.getpid(), *_worker_pids(model.get_env())]
            cpu_start = sum(_cpu_seconds(pid) for pid in pids)
            physics_start = _physics_seconds(model.get_env())
            with Stopwatch() as watch:
                model.learn(
                    steps,
                    callback=callback if config == "selfplay" else None,
                    reset_num_timesteps=False,
                )
            cpu[config].append((sum(_cpu_seconds(pid) for pid in pids) - cpu_start) / steps)
            physics[config].append((_physics_seconds(model.get_env()) - physics_start) / steps)
            # the envs follow the store from the first call on; later calls continue the run
            callback.set_opponents = False
            return steps / watch.seconds

        interleaved(configs, measure, 1)  # warm-up round, not counted
        for values in (*cpu.values(), *physics.values()):
            values.clear()
        results = interleaved(configs, measure, args.repeats)
        versions = len(store.versions())
        for model in models.values():
            model.get_env().close()
    ratios = [s / z for s, z in zip(results["selfplay"], results["zero"], strict=True)]
    return {
        "row": row,
        "selfplay": median(results["selfplay"]),
        "zero": median(results["zero"]),
        "ratio": median(ratios),
        "ratios": ratios,
        "random_ratio": median(
            s / r for s, r in zip(results["selfplay"], results["random"], strict=True)
        )
        if args.random
        else None,
        # CPU time per step of the trainer and its workers: zero / selfplay, so that like the
        # steps/s ratio 1 means free; less sensitive to the other jobs on a shared machine
        "cpu_ratio": median(z / s for s, z in zip(cpu["selfplay"], cpu["zero"], strict=True)),
        # where the CPU time goes: the physics of the two games differ (an opponent that
        # moves against one that lies still); the rest is PPO and the self-play machinery
        "physics_us": {c: median(physics[c]) * 1e6 for c in CONFIGS},
        "rest_ratio": median(
            (cz - pz) / (cs - ps)
            for cs, ps, cz, pz in zip(
                cpu["selfplay"], physics["selfplay"], cpu["zero"], physics["zero"], strict=True
            )
        ),
        "versions": versions,
    }


# ------------------------------------------------------------------------ opponent forward
def bench_forward(args: argparse.Namespace) -> list[list[str]]:
    """µs per ``FrozenPolicy.act``: SB3's torch path against the numpy one, interleaved."""
    rows = []
    for game in GAMES:
        for algo in ALGOS:
            model = make_model(
                Row(game, algo, "dummy"),
                argparse.Namespace(n_envs=1, n_steps=64, batch_size=64, n_epochs=1),
            )
            with tempfile.TemporaryDirectory() as folder:
                store = SnapshotStore(folder)
                snapshot = store.load(store.save_model(model).path)
            env = model.get_env()
            obs = env.unnormalize_obs(env.reset())[0]
            lean = FrozenPolicy(snapshot)
            slow = FrozenPolicy(snapshot)
            slow._lean = None  # the torch path, as before the numpy forward
            slow.reset()
            players = {"torch": slow, "numpy": lean}
            calls = 500

            def measure(name: str, players=players, obs=obs, calls=calls) -> float:
                act = players[name].act
                with Stopwatch() as watch:
                    for _ in range(calls):
                        act(obs)
                return watch.seconds / calls * 1e6

            interleaved(list(players), measure, 1)
            result = interleaved(list(players), measure, 5)
            t, n = median(result["torch"]), median(result["numpy"])
            rows.append([f"{game}/{algo}", f"{t:.0f}", f"{n:.1f}", f"{t / n:.1f}x"])
            env.close()
    return rows


def bench_sampling(counts: tuple[int, ...] = (10, 100, 1000)) -> list[list[str]]:
    """µs per ``OpponentSampler.sample`` (an episode start) against the versions in the store.

    The policy is tiny so that every version stays in the opponent cache: what is timed is the
    sampling itself (listing, filtering, the draw), not loading files. A long run adds a
    version every rollout, so this should not grow with the history.
    """
    obs_space = spaces.Box(-np.inf, np.inf, shape=(3,), dtype=np.float32)
    act_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
    policy = ActorCriticPolicy(obs_space, act_space, lambda _: 3e-4, net_arch=[4])
    rows, first = [], None
    with tempfile.TemporaryDirectory(prefix="selfplay_sampling_") as folder:
        store, saved = SnapshotStore(folder), 0
        for count in counts:
            while saved < count:
                saved += 1
                store.save(policy, timestep=saved, name="main")
            old = time.time_ns() - 10**10  # older than the sampler's racy-listing window
            for path in (Path(folder) / "main", Path(folder)):
                os.utime(path, ns=(old, old))
            sampler = OpponentSampler(
                folder, delta=0.0, observation_space=obs_space, action_space=act_space
            )
            rng = np.random.default_rng(0)
            for _ in range(3 * count):  # load every version into the cache
                sampler.sample(rng)
            draws = 2000
            with Stopwatch() as watch:
                for _ in range(draws):
                    sampler.sample(rng)
            micros = watch.seconds / draws * 1e6
            first = micros if first is None else first
            rows.append([str(count), f"{micros:.0f}", f"{micros / first:.2f}"])
    return rows


def snapshot_sizes(args: argparse.Namespace) -> list[list[str]]:
    """Bytes on disk of one snapshot version per game and policy."""
    rows = []
    for game in GAMES:
        for algo in ALGOS:
            model = make_model(
                Row(game, algo, "dummy"),
                argparse.Namespace(n_envs=1, n_steps=64, batch_size=64, n_epochs=1),
            )
            with tempfile.TemporaryDirectory() as folder:
                info = SnapshotStore(folder).save_model(model)
                size = info.path.stat().st_size
            params = sum(p.numel() for p in model.policy.parameters())
            rows.append([f"{game}/{algo}", f"{params:,}", f"{size / 1024:.0f} KiB"])
            model.get_env().close()
    return rows


# ------------------------------------------------------------------------------- memory
def _rss_kib(pid: int, field: str) -> int:
    """``VmRSS`` or ``VmHWM`` (peak) of a process in KiB, from /proc (0 if unreadable)."""
    with contextlib.suppress(OSError):
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith(field + ":"):
                return int(line.split()[1])
    return 0


def _cpu_seconds(pid: int) -> float:
    """User + system CPU seconds of a process (all its threads), from /proc (0 if gone)."""
    with contextlib.suppress(OSError, ValueError, IndexError):
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    return 0.0


def _worker_pids(venv: Any) -> list[int]:
    inner = venv.venv if isinstance(venv, VecNormalize) else venv
    return [p.pid for p in getattr(inner, "processes", [])]


class _MemoryProbe(BaseCallback):
    """Records the RSS of the trainer and its workers at every rollout end."""

    def __init__(self) -> None:
        super().__init__()
        self.samples: list[tuple[int, int, int]] = []  # (rollout, trainer KiB, workers KiB)

    def _on_rollout_end(self) -> None:
        pids = _worker_pids(self.training_env)
        workers = sum(_rss_kib(pid, "VmRSS") for pid in pids)
        self.samples.append((len(self.samples) + 1, _rss_kib(os.getpid(), "VmRSS"), workers))

    def _on_step(self) -> bool:
        return True


def bench_memory(row: Row, args: argparse.Namespace) -> list[str]:
    """RSS over a self-play run that writes a snapshot every rollout (``--memory-rollouts``)."""
    model = make_model(row, args)
    n_steps = args.memory_n_steps
    model.n_steps = n_steps  # short rollouts: many snapshots quickly
    model.rollout_buffer.buffer_size = n_steps
    model.rollout_buffer.reset()
    model.batch_size = min(model.batch_size, n_steps * args.n_envs)
    probe = _MemoryProbe()
    with tempfile.TemporaryDirectory(prefix="selfplay_mem_") as folder:
        callback = SelfPlayCallback(folder, delta=0.0)  # the whole history: the most misses
        model.learn(args.memory_rollouts * n_steps * args.n_envs, callback=[callback, probe])
        versions = len(SnapshotStore(folder).versions())
        pids = _worker_pids(model.get_env())
        worker_peak = sum(_rss_kib(pid, "VmHWM") for pid in pids)
    model.get_env().close()
    trainer_peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
    samples = probe.samples
    half = samples[max(len(samples) // 2 - 1, 0)]  # the caches are full by then
    last = samples[-1]
    mib = 1024.0
    return [
        row.label,
        str(versions),
        f"{half[1] / mib:.0f}",
        f"{last[1] / mib:.0f}",
        f"{trainer_peak / mib:.0f}",
        f"{half[2] / mib:.0f}" if pids else "-",
        f"{last[2] / mib:.0f}" if pids else "-",
        f"{worker_peak / mib:.0f}" if pids else "-",
    ]


# --------------------------------------------------------------------------------- main
def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--rows",
        nargs="+",
        default=ALL_ROWS,
        choices=ALL_ROWS,
        metavar="GAME/ALGO/VEC",
        help=f"rows to run (default all: {ALL_ROWS})",
    )
    parser.add_argument(
        "--repeats",
        type=positive_int,
        default=2,
        help="timed rounds per configuration (median reported)",
    )
    parser.add_argument(
        "--rollouts", type=positive_int, default=1, help="rollouts per timed learn() call"
    )
    parser.add_argument("--n-envs", type=positive_int, default=4)
    parser.add_argument(
        "--n-steps", type=positive_int, default=512, help="steps per env per rollout"
    )
    parser.add_argument("--batch-size", type=positive_int, default=512)
    parser.add_argument("--n-epochs", type=positive_int, default=4)
    parser.add_argument(
        "--prefill",
        type=int,
        default=40,
        help="snapshot versions written before timing",
    )
    parser.add_argument("--torch-threads", type=positive_int, default=1)
    parser.add_argument(
        "--random",
        action="store_true",
        help="also time a uniformly random opponent without callback: "
        "selfplay/random separates the machinery's cost from the "
        "physics of a moving opponent",
    )
    parser.add_argument(
        "--no-forward",
        dest="forward",
        action="store_false",
        help="skip the opponent-forward timing",
    )
    parser.add_argument(
        "--memory", action="store_true", help="also measure RSS over a run with many snapshots"
    )
    parser.add_argument(
        "--memory-rows",
        nargs="+",
        default=["sumo-ants/mlp/subproc", "sumo-ants/lstm/dummy"],
        choices=ALL_ROWS,
        metavar="GAME/ALGO/VEC",
    )
    parser.add_argument("--memory-rollouts", type=positive_int, default=40)
    parser.add_argument("--memory-n-steps", type=positive_int, default=64)
    parser.add_argument(
        "--markdown", type=Path, default=None, help="also write the tables as markdown to this file"
    )
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    torch.set_num_threads(args.torch_threads)
    warnings.filterwarnings("ignore", category=UserWarning, module="stable_baselines3")
    start = time.perf_counter()
    machine = machine_description()
    setup = (
        f"{args.n_envs} envs, n_steps {args.n_steps}, batch {args.batch_size}, "
        f"{args.n_epochs} epochs, {args.rollouts} rollout(s) per timed learn(), "
        f"median of {args.repeats} interleaved rounds, store prefilled with "
        f"{args.prefill} versions, torch threads {args.torch_threads}"
    )
    print(f"machine: {machine}")
    print(
        "NOTE: steps/s are only comparable within a row; on a shared machine the absolute "
        "figures move with the load, the ratio much less."
    )
    print(f"setup: {setup}\n", flush=True)

    header = [
        "row",
        "selfplay steps/s",
        "zero steps/s",
        "ratio",
        "rounds",
        "target",
        "CPU-time ratio",
        "physics µs/step (selfplay / zero)",
        "CPU-time ratio without physics",
    ] + (["selfplay/random"] if args.random else [])
    rows = []
    failed = 0
    for text in args.rows:
        result = bench_row(Row.parse(text), args)
        verdict = "PASS" if result["ratio"] >= TARGET else "FAIL"
        failed += verdict == "FAIL"
        rounds = " ".join(f"{r:.2f}" for r in result["ratios"])
        rows.append(
            [
                text,
                f"{result['selfplay']:.0f}",
                f"{result['zero']:.0f}",
                f"{result['ratio']:.3f}",
                rounds,
                f">= {TARGET} {verdict}",
                f"{result['cpu_ratio']:.3f}",
                f"{result['physics_us']['selfplay']:.0f} / {result['physics_us']['zero']:.0f}",
                f"{result['rest_ratio']:.3f}",
            ]
            + ([f"{result['random_ratio']:.3f}"] if args.random else [])
        )
        print(
            f"{text}: self-play {rows[-1][1]} steps/s, zero {rows[-1][2]} steps/s, "
            f"ratio {rows[-1][3]} ({verdict})",
            flush=True,
        )
    print("\n" + text_table(header, rows))
    sections = [("Training steps/s: self-play over zero opponent", header, rows)]

    if args.forward:
        forward = bench_forward(args)
        fheader = ["policy", "torch µs/act", "numpy µs/act", "speed-up"]
        print("\n" + text_table(fheader, forward))
        sections.append(("Frozen opponent forward (FrozenPolicy.act)", fheader, forward))
    sampling = bench_sampling()
    pheader = ["versions in the store", "µs per sample()", f"over {sampling[0][0]} versions"]
    print("\n" + text_table(pheader, sampling))
    sections.append(("Opponent sampling at an episode start", pheader, sampling))
    sizes = snapshot_sizes(args)
    sheader = ["policy", "parameters", "snapshot on disk"]
    print("\n" + text_table(sheader, sizes))
    sections.append(("Snapshot size per version", sheader, sizes))
    if args.memory:
        mheader = [
            "row",
            "snapshots",
            "trainer RSS at 1/2 MiB",
            "trainer RSS at end MiB",
            "trainer peak so far MiB",
            "workers RSS at 1/2 MiB (sum)",
            "workers RSS at end MiB (sum)",
            "workers peak MiB (sum)",
        ]
        mrows = []
        for text in args.memory_rows:
            mrows.append(bench_memory(Row.parse(text), args))
            print(f"memory {text}: done", flush=True)
        print("\n" + text_table(mheader, mrows), flush=True)
        sections.append(
            (
                f"Memory over {args.memory_rollouts} rollouts of "
                f"{args.memory_n_steps} steps (a snapshot each, delta 0)",
                mheader,
                mrows,
            )
        )
    elapsed = time.perf_counter() - start
    print(f"\n{elapsed:.0f} s in all")
    if args.markdown is not None:
        lines = [
            "# Cost of self-play",
            "",
            f"Measured {today()} with `python benchmarks/selfplay_cost.py "
            f"{' '.join(sys.argv[1:] if argv is None else argv)}` ({elapsed:.0f} s).",
            "",
            f"Machine: {machine}.",
            "",
            f"Setup: {setup}.",
            "",
            "The machine was shared with other jobs while this ran: absolute steps/s move with "
            "the load; the ratios (measured side by side, interleaved) much less.",
            "",
        ]
        for title, head, body in sections:
            lines += [f"## {title}", "", markdown_table(head, body), ""]
        args.markdown.parent.mkdir(parents=True, exist_ok=True)
        args.markdown.write_text("\n".join(lines))
        print(f"wrote {args.markdown}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
