"""Does a Sumo game favour a seat? The same players from each seat, on the same start states.

    python benchmarks/seat_symmetry.py --game sumo-ants --games 200

Plays the paper's game (full randomization, the paper's start) three ways over the same reset
seeds: both ants motionless (``zero`` against ``zero``), then the built-in ``random`` player in
seat 0 against a motionless one, then in seat 1. A game that favours neither seat gives the
random ant the same wins from either seat, within the intervals. Prints W/D/L of the moving
ant (of seat 0 for ``zero`` against ``zero``) with the 95% Wilson interval, and how the games
ended.

This measures the game, not a learner: any difference between two seats' policies in a run of
``benchmarks/learning.py`` that this does not show comes from the learning, not the rules.
"""

from __future__ import annotations

import argparse

from sb3_selfplay.evaluate import play_match

#: (label, player A, A's seat); player B is ``zero``
SETTINGS = (
    ("zero vs zero (seat 0)", "zero", 0),
    ("random in seat 0", "random", 0),
    ("random in seat 1", "random", 1),
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--game", default="sumo-ants", choices=["sumo-ants", "sumo-humans"])
    parser.add_argument("--games", type=int, default=200, help="games per setting")
    args = parser.parse_args()
    for label, player, seat in SETTINGS:
        match = play_match(
            args.game,
            player,
            "zero",
            n_games=args.games,
            seat_a=seat,
            game_kwargs={"randomization": 1.0},
        )
        low, high = match.win_interval
        print(
            f"{args.game}, {label}: {match.wins}/{match.draws}/{match.losses} "
            f"({match.win_rate:.0%}, {low:.0%}-{high:.0%}); ends: {dict(match.end_reasons)}",
            flush=True,
        )


if __name__ == "__main__":
    main()
