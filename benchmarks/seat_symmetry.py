"""Does a Sumo game favour a seat? The same players from each seat, on the same start states.

    python benchmarks/seat_symmetry.py --game sumo-ants --games 200

Plays the paper's game (full randomization, the paper's start) three ways over the same reset
seeds: both ants motionless (``zero`` against ``zero``), then a uniformly random ant in seat 0
against a motionless one, then the random ant in seat 1. A game that favours neither seat gives
the random ant the same wins from either seat, within the intervals. Prints W/D/L of the
moving ant (of seat 0 for ``zero`` against ``zero``) with the 95% Wilson interval, and how the
games ended.

This measures the game, not a learner: any difference between two seats' policies in a run of
``benchmarks/learning.py`` that this does not show comes from the learning, not the rules.
"""

from __future__ import annotations

import argparse
import collections

import numpy as np
from sb3_selfplay.envs import make_game

from sb3_selfplay.evaluate import wilson_interval


def play(
    name: str, mover: int | None, games: int
) -> tuple[collections.Counter, collections.Counter]:
    """Outcomes (for the mover, or seat 0) and end reasons over reset seeds ``0..games-1``.

    :param mover: the seat of the random ant, or ``None`` for both motionless.
    """
    game = make_game(name, parallel=False, randomization=1.0)
    rng = np.random.default_rng(0)
    seat = 0 if mover is None else mover
    outcomes: collections.Counter = collections.Counter()
    reasons: collections.Counter = collections.Counter()
    for episode in range(games):
        game.reset(seed=episode)
        while True:
            actions = [np.zeros(space.shape) for space in game.action_spaces]
            if mover is not None:
                actions[mover] = rng.uniform(-1.0, 1.0, game.action_spaces[mover].shape)
            _, terminated, truncated, infos = game.step(actions)
            if terminated or truncated:
                break
        outcomes[infos[seat]["outcome"]] += 1
        reasons[infos[seat]["end_reason"]] += 1
    return outcomes, reasons


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--game", default="sumo-ants", choices=["sumo-ants", "sumo-humans"])
    parser.add_argument("--games", type=int, default=200, help="games per setting")
    args = parser.parse_args()
    for label, mover in (
        ("zero vs zero (seat 0)", None),
        ("random in seat 0", 0),
        ("random in seat 1", 1),
    ):
        outcomes, reasons = play(args.game, mover, args.games)
        wins, draws, losses = (outcomes[k] for k in ("win", "draw", "loss"))
        low, high = wilson_interval(wins, args.games)
        print(
            f"{args.game}, {label}: {wins}/{draws}/{losses} "
            f"({wins / args.games:.0%}, {low:.0%}-{high:.0%}); ends: {dict(reasons)}",
            flush=True,
        )


if __name__ == "__main__":
    main()
