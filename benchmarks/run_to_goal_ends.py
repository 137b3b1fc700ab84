"""How Run to Goal Ants games against a motionless ant end: the last checkpoint of learning.py
runs, ``--games`` deterministic games against ``zero`` each, seats alternating.

    python benchmarks/run_to_goal_ends.py runs/bench/RunToGoalAnts --games 40

For every game (``--verbose``): the outcome, the step of the first touch between the two ants,
the step at which the runner first fell (torso under the ant's healthy height), and where both
ended along x. The summary splits the games not won into the runner down and the runner
standing at the end, and counts the games with a touch: whether the runner goes round the
other ant or through it. Game seeds 10,000 on, as final_games.py's.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from learning import _observation_kwargs, _player  # noqa: E402
from sb3_selfplay.envs import make_game  # noqa: E402

from sb3_selfplay.evaluate import _for_seat  # noqa: E402
from sb3_selfplay.opponents import make_opponent  # noqa: E402

SEED = 10_000


def _game_ends(out: Path, n_games: int, verbose: bool) -> dict[str, int]:
    row = json.loads((out / "training.json").read_text())[-1]
    player = _player(row)
    game = make_game("run-to-goal-ants", parallel=False, **_observation_kwargs(out))
    counts = dict.fromkeys(("won", "down", "standing", "touched", "won_touched"), 0)
    seatings = {}  # the runner's seat -> (seat 0's player, seat 1's player), built once
    for seat in (0, 1):
        runner = make_opponent(
            _for_seat(player, seat, str(out)),
            game.observation_spaces[seat],
            game.action_spaces[seat],
            deterministic=True,
        )
        still = make_opponent(
            "zero", game.observation_spaces[1 - seat], game.action_spaces[1 - seat]
        )
        seatings[seat] = (runner, still) if seat == 0 else (still, runner)
    for i in range(n_games):
        seat = i % 2
        seated = seatings[seat]
        observations, _ = game.reset(seed=SEED + i)
        for p in seated:
            p.reset()
        first_touch = fell = None
        while True:
            actions = [p.act(o) for p, o in zip(seated, observations, strict=True)]
            observations, terminated, truncated, infos = game.step(actions)
            if first_touch is None and game.touching(0, 1):
                first_touch = game.steps
            agent = game.agents[seat]
            if fell is None and agent.torso_z(game.data) < agent.body.healthy_z:
                fell = game.steps
            if terminated or truncated:
                break
        outcome = infos[seat].get("outcome", "draw")
        won = outcome == "win"
        counts["won"] += won
        counts["touched"] += first_touch is not None
        counts["won_touched"] += won and first_touch is not None
        if not won:
            counts["down" if agent.torso_z(game.data) < agent.body.healthy_z else "standing"] += 1
        if verbose:
            xs = [f"{a.com(game.data)[0]:+.2f}" for a in (game.agents[seat], game.agents[1 - seat])]
            print(
                f"  game {i} seat {seat}: {outcome} at step {game.steps}, first touch "
                f"{first_touch}, fell {fell}, x runner {xs[0]} other {xs[1]}"
            )
    return counts


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", type=Path, help="learning.py --out folders")
    parser.add_argument("--games", type=int, default=40)
    parser.add_argument("--verbose", action="store_true", help="a line per game")
    args = parser.parse_args()
    for out in args.runs:
        c = _game_ends(out, args.games, args.verbose)
        n, lost = args.games, args.games - c["won"]
        print(
            f"{out}: {c['won']}/{n} won ({c['won_touched']} of them after touching the other "
            f"ant); of the {lost} not won, runner down {c['down']}, standing {c['standing']}; "
            f"a touch in {c['touched']}/{n} games",
            flush=True,
        )


if __name__ == "__main__":
    main()
