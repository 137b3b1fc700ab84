"""Training steps/s of the recipe's member for several vec-env setups, measured in one run.

One member of a self-play run (``SelfPlayTrainer``: the preset, a snapshot every rollout,
opponents drawn from the store) trains in each setup, ``n_envs`` envs in a ``DummyVecEnv`` or
a ``SubprocVecEnv``, ``S`` of them seats of self-matches where a setup says ``N:VEC:S``
(``self_match.SelfMatchVecEnv``: the member plays both seats of a game, two samples a game
step; one policy for both seats, ``seats`` ``shared``). Every setup keeps the rollout at
``--rollout`` timesteps (``n_steps`` is ``rollout / n_envs``), so each update sees as many
samples and only the cost of collecting them changes. The setups are timed interleaved (the
order rotates every round) so that drift and the load of the machine hit all alike; per setup
the median over ``--repeats`` timed rounds of ``--rollouts`` rollouts (collection and update)
is reported, after one untimed rollout, and its ratio to the first setup.

A ``DummyVecEnv`` member uses one core, as each of ``learning.py --workers 2``'s processes
does; a ``SubprocVecEnv`` member takes every core it finds.

Usage::

    python benchmarks/recipe_throughput.py                         # Run to Goal Ants, ~4 min
    python benchmarks/recipe_throughput.py SumoAnts-v0 --setups 4:dummy 4:thread 16:subproc
    python benchmarks/recipe_throughput.py SumoAnts-v0 --setups 8:thread 8:thread:4 8:thread:8
    python benchmarks/recipe_throughput.py SumoAnts-v0 --setups 4:dummy 4:thread --rollout 8192 \
        --hyperparams '{"fixed_opponents_start": {"zero": 0.25}}'  # opponents as after 2M
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import torch
from _common import (
    interleaved,
    machine_description,
    markdown_table,
    median,
    positive_int,
    text_table,
    today,
)

from sb3_selfplay.cli import json_object
from sb3_selfplay.trainer import Member, SelfPlayTrainer

VEC_ENVS = ("dummy", "thread", "subproc")


def parse_setup(text: str) -> tuple[int, str, int]:
    """argparse type: ``N:dummy``, ``N:thread`` or ``N:subproc``, then optionally ``:S``, the
    envs that are seats of self-matches."""
    n_envs, _, rest = text.partition(":")
    vec_env, _, self_matches = rest.partition(":")
    if (
        not n_envs.isdigit()
        or int(n_envs) < 1
        or vec_env not in VEC_ENVS
        or not (self_matches == "" or self_matches.isdigit())
    ):
        raise argparse.ArgumentTypeError(
            f"expected N_ENVS:VEC_ENV[:SELF_MATCH_ENVS] with VEC_ENV one of {list(VEC_ENVS)}, "
            f"got {text!r}"
        )
    return int(n_envs), vec_env, int(self_matches or 0)


def build_trainer(
    env_id: str,
    folder: Path,
    n_envs: int,
    vec_env: str,
    self_matches: int,
    rollout: int,
    overrides: dict[str, Any] | None = None,
) -> SelfPlayTrainer:
    """A fresh run of ``env_id`` in ``folder`` with this setup. Every member is built, so each
    has its initial snapshot in the store and the first one, the one timed, plays frozen
    opponents (a Run to Goal member draws the other seat's).

    :param overrides: preset keys over the preset's, under the setup's own keys
    """
    if rollout % n_envs:
        raise SystemExit(f"--rollout {rollout} is not a multiple of n_envs {n_envs}")
    hyperparams: dict[str, Any] = {
        **(overrides or {}),
        "n_envs": n_envs,
        "n_steps": rollout // n_envs,
        "vec_env": vec_env,
    }
    if self_matches:
        hyperparams.update(self_match_envs=self_matches, seats="shared")
    return SelfPlayTrainer(env_id, folder, hyperparams=hyperparams, seed=0)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("env_id", nargs="?", default="RunToGoalAnts-v0")
    parser.add_argument(
        "--setups",
        nargs="+",
        type=parse_setup,
        default=[(4, "dummy", 0), (8, "dummy", 0), (16, "dummy", 0), (32, "dummy", 0)]
        + [(16, "subproc", 0)],
        help="N_ENVS:VEC_ENV[:SELF_MATCH_ENVS] per setup; the first is the reference of the ratios",
    )
    parser.add_argument("--rollout", type=positive_int, default=4096, help="timesteps")
    parser.add_argument("--rollouts", type=positive_int, default=2, help="per timed round")
    parser.add_argument("--repeats", type=positive_int, default=3, help="timed rounds")
    parser.add_argument("--markdown", type=Path, help="also write the table to this file")
    parser.add_argument(
        "--hyperparams",
        type=json_object,
        default=None,
        help="JSON overrides of the preset for every setup, e.g. Sumo Ants' opponent mix after its "
        'first 2M timesteps from the start: \'{"fixed_opponents_start": {"zero": 0.25}}\'',
    )
    args = parser.parse_args(argv)
    torch.set_num_threads(1)  # as the trainer's workers: small networks, envs on the cores

    started = time.perf_counter()
    names = [f"{n}:{vec}" + (f":{sm}" if sm else "") for n, vec, sm in args.setups]
    trainers: list[SelfPlayTrainer] = []
    members: dict[str, Member] = {}
    with tempfile.TemporaryDirectory() as tmp:
        try:
            for name, (n_envs, vec_env, sm) in zip(names, args.setups, strict=True):
                folder = Path(tmp) / name.replace(":", "-")
                trainers.append(
                    build_trainer(
                        args.env_id, folder, n_envs, vec_env, sm, args.rollout, args.hyperparams
                    )
                )
                members[name] = trainers[-1].members[0]
                members[name].train_rollouts(1)  # warm up: first snapshots, caches, imports

            def measure(name: str) -> float:
                start = time.perf_counter()
                members[name].train_rollouts(args.rollouts)
                return args.rollouts * args.rollout / (time.perf_counter() - start)

            results = interleaved(names, measure, args.repeats)
        finally:  # every member's envs, the untimed members' worker processes included
            for trainer in trainers:
                trainer.close()
    reference = median(results[names[0]])
    rows = [
        [
            name,
            args.rollout // n_envs,
            f"{median(results[name]):.0f}",
            " ".join(f"{v:.0f}" for v in results[name]),
            f"{median(results[name]) / reference:.2f}",
        ]
        for name, (n_envs, _, _) in zip(names, args.setups, strict=True)
    ]
    header = ["n_envs:vec_env", "n_steps", "steps/s (median)", "rounds", f"vs {names[0]}"]
    setup = (
        f"{args.env_id}, the preset's first member, rollouts of {args.rollout} timesteps, "
        f"{args.rollouts} per timed round, median of {args.repeats} interleaved rounds, "
        "torch threads 1"
        + (f", preset overrides {json.dumps(args.hyperparams)}" if args.hyperparams else "")
    )
    print(f"{today()}; {machine_description()}\n{setup}\n")
    print(text_table(header, rows))
    print(f"\n({time.perf_counter() - started:.0f} s)")
    if args.markdown:
        text = (
            f"Measured {today()} with `python benchmarks/recipe_throughput.py "
            f"{' '.join(argv if argv is not None else sys.argv[1:])}`.\n\n"
            f"Machine: {machine_description()}.\n\nSetup: {setup}.\n\n"
            f"{markdown_table(header, rows)}\n"
        )
        args.markdown.write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
