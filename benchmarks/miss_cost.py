"""What one opponent-cache miss costs: a cold ``OpponentCache(...).get(path)``.

A miss reads a snapshot file and builds the frozen opponent that acts from it. This script
saves one snapshot of each of the paper's SumoAnts MLP, SumoHumans MLP and SumoHumans LSTM
policies (untrained, with observation statistics), then times ``get`` on a fresh cache, many
times. To compare two versions of the code on a shared machine, ``--compare SRC`` runs the
timing in subprocesses that import ``sb3_selfplay`` from ``SRC`` (e.g. a ``git archive`` of an
older commit) and from this checkout, alternating, and reports both medians and their ratio::

    git archive <commit> sb3_selfplay | tar -x -C /tmp/old
    python benchmarks/miss_cost.py --compare /tmp/old

Only the store's ``save`` and the cache's ``get`` are used, which both versions have.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
ROWS = ("sumo-ants/mlp", "sumo-humans/mlp", "sumo-humans/lstm")


def make_snapshots(folder: Path) -> dict[str, str]:
    """One snapshot per row under ``folder/<game>-<kind>``; returns row -> file."""
    import numpy as np
    from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.common.running_mean_std import RunningMeanStd

    from sb3_selfplay.policies import lstm_policy_kwargs, mlp_policy_kwargs
    from sb3_selfplay.store import SnapshotStore
    from sb3_selfplay.view import SelfPlayEnv

    files = {}
    for row in ROWS:
        game, kind = row.split("/")
        env = SelfPlayEnv(game, opponent="zero")
        obs, act = env.observation_space, env.action_space
        if kind == "mlp":
            policy = ActorCriticPolicy(obs, act, lambda _: 0.0, **mlp_policy_kwargs())
        else:
            policy = RecurrentActorCriticPolicy(obs, act, lambda _: 0.0, **lstm_policy_kwargs())
        rms = RunningMeanStd(shape=obs.shape)
        rms.update(np.random.default_rng(0).normal(size=(10, *obs.shape)))
        store = SnapshotStore(folder / f"{game}-{kind}")
        files[row] = str(store.save(policy, timestep=0, obs_rms=rms).path)
        env.close()
    return files


def time_misses(files: dict[str, str], n: int) -> dict[str, float]:
    """Median milliseconds of a cold-cache ``get`` per row (after a few warm-up calls)."""
    import torch

    from sb3_selfplay.opponents import OpponentCache

    torch.set_num_threads(1)
    out = {}
    for row, path in files.items():
        for _ in range(5):
            OpponentCache().get(path)
        times = []
        for _ in range(n):
            cache = OpponentCache()
            start = time.perf_counter()
            cache.get(path)
            times.append(time.perf_counter() - start)
        out[row] = 1e3 * statistics.median(times)
    return out


def _run(src: Path, files: dict[str, str], n: int) -> dict[str, float]:
    env = {**os.environ, "PYTHONPATH": str(src)}
    code = (
        f"import sys, json; sys.path.insert(1, {str(REPO / 'benchmarks')!r}); "
        "import miss_cost, sb3_selfplay; "
        f"assert sb3_selfplay.__file__.startswith({str(Path(src).resolve())!r}), "
        "sb3_selfplay.__file__; "
        f"print(json.dumps(miss_cost.time_misses({files!r}, {n})))"
    )
    # run from the source folder: "python -c" puts the working directory first on sys.path
    result = subprocess.run(
        [sys.executable, "-c", code], env=env, cwd=src, check=True, capture_output=True, text=True
    )
    return json.loads(result.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--n", type=int, default=200, help="misses timed per row and round")
    parser.add_argument("--rounds", type=int, default=4, help="alternations with --compare")
    parser.add_argument("--compare", type=Path, help="sb3_selfplay source to compare against")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        files = make_snapshots(Path(tmp))
        if args.compare is None:
            for row, ms in time_misses(files, args.n).items():
                print(f"{row}: {ms:.3f} ms per miss")
            return 0
        runs: dict[str, dict[str, list[float]]] = {"before": {}, "after": {}}
        for _ in range(args.rounds):
            for label, src in (("before", args.compare), ("after", REPO)):
                for row, ms in _run(src, files, args.n).items():
                    runs[label].setdefault(row, []).append(ms)
        print("| policy | before ms/miss | after ms/miss | after/before |")
        print("|---|---|---|---|")
        for row in ROWS:
            before = statistics.median(runs["before"][row])
            after = statistics.median(runs["after"][row])
            print(f"| {row} | {before:.2f} | {after:.2f} | {after / before:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
