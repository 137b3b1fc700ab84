"""Self-play on Run to Goal Ants as in the paper: one policy per seat, top to bottom.

Two ants start facing each other; each must cross the goal line behind the other. As the paper's
released agents, each seat has its own policy (the preset's ``seats="separate"``): ``agent0-0``
runs toward +x, ``agent1-0`` toward -x, each playing frozen past versions of the other, with
the exploration reward annealed over the preset's 3M timesteps. Before and after training it
measures, on copies kept apart from the training store, against a motionless ant over
deterministic games (half from each seat):

* the distance run toward the goal (5 m away at the start), with a 95% interval: what a few
  minutes of training move;
* how often the ant reaches its goal first, with a 95% interval: what takes longer (the
  motionless ant stands in the way).

It prints both and saves ``<out>/training.png``.

    python examples/selfplay_run_to_goal_ants.py            # 426k steps, about 7 minutes on 2 cores
    python examples/selfplay_run_to_goal_ants.py --quick    # one rollout of 8,192 per seat, ~30 s
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

import numpy as np
import torch
from sb3_selfplay.envs import SYMMETRIC_ROLES

import sb3_selfplay  # noqa: F401  (registers the envs)
from sb3_selfplay.evaluate import wilson_interval
from sb3_selfplay.opponents import make_opponent
from sb3_selfplay.store import SnapshotStore
from sb3_selfplay.trainer import SelfPlayTrainer
from sb3_selfplay.view import SelfPlayEnv

try:
    import matplotlib
except ImportError:  # the plot is part of what this example shows
    sys.exit("this example needs matplotlib: pip install -e '.[examples]'")

ENV_ID = "sb3_selfplay/RunToGoalAnts-v0"
START_TO_GOAL = 5.0  # an ant starts at x = -1 (seat 0) or +1; its goal line is at +4 or -4


def against_a_motionless_ant(players: dict[int, Path], games: int, seed: int) -> dict:
    """Distance run toward the goal (mean and 95% half-width) and goals reached first, over
    ``games`` deterministic games against a motionless ant, seats alternating."""
    distances, goals = [], 0
    for game in range(games):
        seat = game % 2
        env = SelfPlayEnv("run-to-goal-ants", opponent="zero", seat=seat, alpha=1.0)
        player = make_opponent(
            str(players[seat]), env.observation_space, env.action_space, deterministic=True
        )
        observation, _ = env.reset(seed=seed + game)
        player.reset()
        done = False
        while not done:
            observation, _, terminated, truncated, info = env.step(player.act(observation))
            done = terminated or truncated
        distances.append(START_TO_GOAL + info["reward_goal"])  # reward_goal = -distance left
        goals += info["outcome"] == "win"
        env.close()
    values = np.asarray(distances)
    return {
        "distance": float(values.mean()),
        "ci": float(1.96 * values.std(ddof=1) / np.sqrt(len(values))),
        "goals": goals,
        "games": games,
    }


def describe(result: dict) -> str:
    low, high = wilson_interval(result["goals"], result["games"])
    return (
        f"{result['distance']:.2f} ± {result['ci']:.2f} m toward the goal, goal reached in "
        f"{result['goals']}/{result['games']} ({low:.0%}-{high:.0%})"
    )


def main() -> None:
    torch.set_num_threads(1)  # small networks: more threads only contend with the envs
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=200_000, help="per seat's policy")
    parser.add_argument("--eval-games", type=int, default=40)
    parser.add_argument("--out", default="runs/run_to_goal_ants")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quick", action="store_true", help="short run for a smoke test")
    args = parser.parse_args()
    if args.quick:
        args.timesteps, args.eval_games = 8192, 10
    out = Path(args.out)
    if out.exists():  # a fresh run: snapshots of an earlier run are other players
        shutil.rmtree(out)
    evaluation = SnapshotStore(out / "eval")

    # 1. The trainer: the preset (sb3_selfplay/presets.py) for this game, one PPO policy per
    #    seat (the paper's MLP, 2 x 128), 4 envs each, a snapshot every rollout, opponents
    #    drawn from the other seat's history (delta = 0 for ants), alpha annealed from 1.
    # --quick: one rollout of 8,192 per seat (the preset's 16,384, one update, moved nothing
    # measurable in 10 games; 8,192 is the preset of the twenty-sixth to thirtieth rounds)
    hyperparams = {"n_steps": 2048} if args.quick else None
    with SelfPlayTrainer(
        ENV_ID, out / "run", hyperparams=hyperparams, seed=args.seed, progress_bar=True
    ) as trainer:
        seats = {SYMMETRIC_ROLES.index(m.role): m for m in trainer.members}  # agent0, agent1

        def keep(tag: str) -> dict[int, Path]:
            """Copies of both seats' policies for evaluation, apart from the training store."""
            return {
                seat: evaluation.save_model(m.model, name=f"{tag}-{m.name}", **m.tags()).path
                for seat, m in seats.items()
            }

        # 2. Measure, train, measure again.
        before = against_a_motionless_ant(keep("before"), args.eval_games, seed=10_000)
        trainer.learn(args.timesteps)
        after = against_a_motionless_ant(keep("after"), args.eval_games, seed=10_000)
        histories = {seat: m.callback.outcomes.history for seat, m in seats.items()}

    # 3. Plot: each seat's outcomes against the other's past selves, and the measurement.
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (curve, bars) = plt.subplots(
        1, 2, figsize=(10, 4), layout="constrained", width_ratios=(2, 1)
    )
    for seat, history in histories.items():
        if history:
            steps, wins, _, _ = zip(*history, strict=True)
            curve.plot(steps, wins, label=f"seat {seat}: goal first vs past opponents")
    curve.set_xlabel("timesteps per seat's policy")
    curve.set_ylim(-0.05, 1.05)
    curve.legend(loc="upper left")
    curve.set_title("Run to Goal Ants self-play (training episodes)")
    bars.bar(
        ["before", "after"],
        [before["distance"], after["distance"]],
        yerr=[before["ci"], after["ci"]],
        capsize=6,
        color=["grey", "tab:blue"],
    )
    bars.set_title("distance run toward the goal (m)\nvs a motionless ant (95% CI)")
    plot = out / "training.png"
    fig.savefig(plot, dpi=100)

    print(f"against a motionless ant, {args.eval_games} deterministic games, half per seat:")
    print(f"  before: {describe(before)}")
    print(f"  after:  {describe(after)}")
    print(f"run directory {out / 'run'}, evaluation copies in {out / 'eval'}, plot: {plot}")


if __name__ == "__main__":
    main()
