"""More games for the end of learning.py's hours: the last checkpoint of each run against the
fixed players, with tighter intervals than the 40 games a checkpoint gets there.

    python benchmarks/final_games.py runs/bench/RunToGoalAnts runs/bench/RunToGoalAnts_s1 \\
        --games 200

Each run's ``training.json`` names its last checkpoint (a file per seat for ``seats="separate"``);
its games use seeds apart from learning.py's (10,000 on, where learning.py plays 1,000 on), the
seats alternating (``--by-seat``: half the games from each seat, on seeds apart from those
again, 40,000 and 45,000 on against ``zero``, and each seat's result printed as well).
``--opponents zero random released`` adds the paper's released agent, played as learning.py
plays it (half the games from each seat; a half-turn run's from seat 1 only), seeds 50,000 on.
Prints W/D/L with the 95% Wilson interval per run and over the runs together (what the
recipe's hour gives, not one hour's draw).

learning.py keeps checkpoints of the first member of each seat only; ``--member m1`` plays
another member of a pool (``--pool 2``, ``seats`` ``shared``) instead: its latest snapshot in
the run's store, the hour's last rollout.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import default_zoo  # noqa: E402
from learning import _observation_kwargs, _player, play_released, released_files  # noqa: E402

from sb3_selfplay.evaluate import MatchResult, play_match  # noqa: E402
from sb3_selfplay.registration import ENV_IDS  # noqa: E402
from sb3_selfplay.store import SnapshotStore  # noqa: E402
from sb3_selfplay.trainer import STORE  # noqa: E402

#: first game seed per fixed player (learning.py's are 1,000, 2,000 and 3,000)
SEEDS = {"zero": 10_000, "random": 20_000, "released": 50_000}


def _cell(match: MatchResult) -> str:
    low, high = match.win_interval
    return f"{match.wins}/{match.draws}/{match.losses} ({match.win_rate:.0%}, {low:.0%}-{high:.0%})"


def _latest_snapshot(out: Path, config: dict, member: str) -> tuple[str, str]:
    """``member``'s latest snapshot in the run's store, and what it is."""
    seats = config.get("hyperparams", {}).get("seats", "shared")
    if seats != "shared":
        sys.exit(f"{out}: --member needs a run with seats 'shared' (its members play either seat)")
    store = SnapshotStore(out / "run" / STORE)
    version = store.latest_version(member)
    if version is None:
        sys.exit(f"{out}: no member {member!r} in its store (members: {store.names()})")
    timestep = store.info((member, version)).timestep
    return str(store.path(member, version)), f"{member} v{version}, {timestep} timesteps"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", type=Path, help="learning.py --out folders")
    parser.add_argument("--games", type=int, default=200, help="games per fixed player per run")
    parser.add_argument("--opponents", nargs="+", default=["zero", "random"], choices=list(SEEDS))
    parser.add_argument(
        "--by-seat",
        action="store_true",
        help="play half the games from each seat and print each seat's result as well",
    )
    parser.add_argument(
        "--zoo", type=Path, default=default_zoo(), help="folder of the released agent-zoo files"
    )
    parser.add_argument(
        "--member",
        help="play this member's latest snapshot in each run's store (a pool with seats "
        "'shared') instead of the last checkpoint",
    )
    args = parser.parse_args()
    pooled = {name: MatchResult() for name in args.opponents}
    games = set()
    for out in args.runs:
        rows = json.loads((out / "training.json").read_text())
        config = json.loads((out / "run" / "run.json").read_text())
        game = ENV_IDS[config["env_id"].split("/")[-1]].game
        games.add(game)
        if len(games) > 1:
            sys.exit(f"{out}: a run of {game}, the others are of {sorted(games - {game})}")
        last = rows[-1]
        player, game_kwargs = _player(last), _observation_kwargs(out)
        what = f"checkpoint {last['checkpoint']}, {last['timesteps']} timesteps"
        if args.member:
            player, what = _latest_snapshot(out, config, args.member)
        seats = (0, 1) if args.by_seat else ("alternate",)
        cells = []
        for name in args.opponents:
            if name == "released":  # learning.py's seats for it (seat 1 only in a half-turn game)
                released = released_files(game, args.zoo)
                if released is None:
                    sys.exit(f"no released agent of {game} in {args.zoo} (--zoo)")
                match = play_released(game, player, game_kwargs, args.games, SEEDS[name], released)
                pooled[name] += match
                cells.append(f"vs {name} {_cell(match)}")
                continue
            parts = {
                seat: play_match(
                    game,
                    player,
                    name,
                    n_games=args.games // len(seats),
                    seat_a=seat,
                    seed=SEEDS[name] + (0 if seat == "alternate" else 30_000 + 5_000 * seat),
                    game_kwargs=game_kwargs,
                    progress=True,
                )
                for seat in seats
            }
            match = sum(parts.values(), MatchResult())
            pooled[name] += match
            cell = f"vs {name} {_cell(match)}"
            if args.by_seat:
                cell += " [" + ", ".join(f"seat {k}: {_cell(v)}" for k, v in parts.items()) + "]"
            cells.append(cell)
        print(
            f"{out} ({what}): " + ", ".join(cells),
            flush=True,
        )
    if len(args.runs) > 1:
        print(
            f"all {len(args.runs)} runs: "
            + ", ".join(f"vs {name} {_cell(pooled[name])}" for name in args.opponents)
        )


if __name__ == "__main__":
    main()
