"""Probe: how fast PPO learns Run to Goal Ants' running skill from the exploration reward alone.

The learner trains with alpha = 1 (dense reward only) against a fixed opponent (default a
motionless ant) in a world without randomization, with the preset's PPO settings and any
overrides. Every ``--every`` timesteps it prints, over the last 40 finished training episodes,
the mean distance run toward the goal (5 m from the start; the start-to-goal distance minus the
distance left at the end) and how many reached the goal first. This is what separated the
settings in docs/benchmarks.md (third round): the initial policy std and a fixed versus a random
seat.

    python benchmarks/dense_probe.py --seat 0 --log-std-init -1 --timesteps 600000
    python benchmarks/dense_probe.py --seat random --log-std-init -1
    python benchmarks/dense_probe.py --seat 0 --log-std-init 0 --hyperparams '{"n_epochs": 10}'
"""

from __future__ import annotations

import argparse

import numpy as np
import torch
from _probe import EpisodeProgress, preset_ppo

from sb3_selfplay.cli import json_object
from sb3_selfplay.presets import preset
from sb3_selfplay.view import SelfPlayEnv

GAME = "run-to-goal-ants"
START_TO_GOAL = 5.0  # start at x = -1 (seat 0) or +1, goal line at +4 or -4


class Progress(EpisodeProgress):
    """Prints distance run toward the goal and goals reached, over recent episodes."""

    def record(self, info: dict) -> tuple[float, str]:
        return START_TO_GOAL + info["reward_goal"], info.get("outcome", "draw")

    def describe(self, recent: list[tuple[float, str]]) -> str:
        distances = np.array([distance for distance, _ in recent])
        goals = sum(outcome == "win" for _, outcome in recent)
        std = torch.exp(self.model.policy.log_std).mean().item()
        return (
            f"toward goal {distances.mean():5.2f} m (max {distances.max():4.2f})"
            f"  goals {goals}/{len(recent)}  policy std {std:.2f}"
        )


def main() -> None:
    torch.set_num_threads(1)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seat", default="0", choices=("0", "1", "random"))
    parser.add_argument("--log-std-init", type=float, default=None, help="default: the preset")
    parser.add_argument("--opponent", default="zero", help="zero, random or a snapshot file")
    parser.add_argument("--timesteps", type=int, default=600_000)
    parser.add_argument("--every", type=int, default=50_000)
    parser.add_argument(
        "--hyperparams", type=json_object, default={}, help="JSON overrides of the preset"
    )
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    values = preset("RunToGoalAnts-v0")
    values.update(args.hyperparams)
    if args.log_std_init is not None:
        values["log_std_init"] = args.log_std_init
    seat = args.seat if args.seat == "random" else int(args.seat)

    def make() -> SelfPlayEnv:
        return SelfPlayEnv(GAME, opponent=args.opponent, seat=seat, alpha=1.0, randomization=0.0)

    model = preset_ppo(make, values, seed=args.seed)
    label = f"seat={args.seat} log_std_init={values['log_std_init']:g}"
    model.learn(args.timesteps, callback=Progress(args.every, label))


if __name__ == "__main__":
    main()
