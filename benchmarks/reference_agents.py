"""Play the agents released with Bansal et al. (2018) in our games and tabulate how they do.

Each released agent plays its game against a zero-action opponent and a uniformly random one
(in every seat its file can take), and the released agents play each other (Sumo Ants v1..v4
round robin, Sumo Humans v1..v3 round robin, kicker v1..v3 against keeper v1..v3, and the one
seat-0 file against the one seat-1 file of Run to Goal and You Shall Not Pass). Every pairing
plays ``--episodes`` games from the same start states (episode ``k`` of every pairing of a game
is reset with the same seed). The table reports win/draw/loss from the
released agent's side (seat 0's side for zoo-vs-zoo), the mean episode length, how the games
ended and, for humanoids, how long each seat stays up before its torso falls.

The parameter files are reference data and are not shipped: point ``--zoo`` (or the environment
variable ``SB3_SELFPLAY_BANSAL_ZOO``) at a copy of ``gym-compete/agent-zoo`` flattened the way
``sb3_selfplay.reference.ZOO_FILES`` names the files.

Example::

    python benchmarks/reference_agents.py --episodes 20 --jobs 2 --out results.json
    python benchmarks/reference_agents.py --games sumo-ants run-to-goal-ants --episodes 5
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from _common import (
    DEFAULT_FALLEN_Z,
    FALLEN_Z,
    HUMANOID_GAMES,
    add_zoo_argument,
    cached,
    episode_seed,
    run_tasks,
    torso_height,
)
from sb3_selfplay.envs import GAMES, make_game

from sb3_selfplay.reference import ZOO_FILES, load_reference_agent

BASELINES = ("zero", "random")


# ------------------------------------------------------------------------------ pairings
@dataclass(frozen=True)
class Player:
    """One seat's player: ``kind`` is ``"zoo"`` (with a file name), ``"zero"`` or ``"random"``."""

    kind: str
    file: str = ""

    @property
    def label(self) -> str:
        if self.kind != "zoo":
            return self.kind
        return short_name(self.file)


@dataclass(frozen=True)
class Pairing:
    """A game, the players of seat 0 and seat 1, and the seat whose outcome is reported."""

    game: str
    players: tuple[Player, Player]
    side: int

    @property
    def label(self) -> str:
        return f"{self.game}: {self.players[0].label} (seat 0) vs {self.players[1].label} (seat 1)"


def short_name(file: str) -> str:
    """A short label for a released file, e.g. ``kicker-v2`` or ``agent1``."""
    stem = file.replace("agent-zoo_", "").replace("_parameters", "").removesuffix(".pkl")
    stem = stem.removesuffix("pkl")
    game, _ = ZOO_FILES[file]
    for prefix in (
        "run-to-goal_ants_",
        "run-to-goal_humans_",
        "you-shall-not-pass_",
        "sumo_ants_",
        "sumo_humans_",
        "kick-and-defend_",
    ):
        stem = stem.removeprefix(prefix)
    stem = stem.replace("kicker_agent1", "kicker").replace("defender_agent2", "keeper")
    if game == "you-shall-not-pass":
        stem = stem.replace("agent1", "blocker").replace("agent2", "runner")
    return stem.replace("agent-v", "v").replace("_", "-")


def zoo_files(game: str) -> list[tuple[str, int | None]]:
    """Released files of a game with their seat (``None``: either), in a stable order."""
    return sorted((f, seat) for f, (g, seat) in ZOO_FILES.items() if g == game)


def build_pairings(games: list[str]) -> list[Pairing]:
    """Every pairing this benchmark plays for the chosen games."""
    pairings: list[Pairing] = []
    for game in games:
        files = zoo_files(game)
        for file, seat in files:
            for zoo_seat in (0, 1) if seat is None else (seat,):
                for baseline in BASELINES:
                    players = [Player(baseline), Player(baseline)]
                    players[zoo_seat] = Player("zoo", file)
                    pairings.append(Pairing(game, (players[0], players[1]), zoo_seat))
        if game in ("sumo-ants", "sumo-humans"):
            for a, _ in files:
                for b, _ in files:
                    pairings.append(Pairing(game, (Player("zoo", a), Player("zoo", b)), 0))
        elif game in ("run-to-goal-ants", "run-to-goal-humans", "you-shall-not-pass"):
            seat0 = [f for f, seat in files if seat == 0]
            seat1 = [f for f, seat in files if seat == 1]
            for a in seat0:
                for b in seat1:
                    pairings.append(Pairing(game, (Player("zoo", a), Player("zoo", b)), 0))
        elif game == "kick-and-defend":
            kickers = [f for f, seat in files if seat == 0]
            keepers = [f for f, seat in files if seat == 1]
            for a in kickers:
                for b in keepers:
                    pairings.append(Pairing(game, (Player("zoo", a), Player("zoo", b)), 0))
    return pairings


# -------------------------------------------------------------------------------- playing
def _game(name: str):
    return cached(("game", name), lambda: make_game(name, parallel=False))


def _agent(zoo: Path, file: str, game: str, seat: int):
    return cached(("agent", file, seat), lambda: load_reference_agent(zoo / file, game, seat))


@dataclass
class EpisodeResult:
    """How one game went, from the reported seat's side."""

    outcome: str
    length: int
    reason: str
    contact: bool | None = None
    #: steps until each seat's torso first dropped below its fall height (None: never;
    #: humanoid games only)
    first_fall: list[int | None] = field(default_factory=lambda: [None, None])


def play_episode(task: tuple[Pairing, int, int, str]) -> tuple[Pairing, int, EpisodeResult]:
    """Play episode ``episode`` of a pairing (worker entry point)."""
    pairing, episode, seed, zoo = task
    game = _game(pairing.game)
    humanoid = pairing.game in HUMANOID_GAMES
    rng = np.random.default_rng([seed, episode, 1])
    players = []
    for seat, player in enumerate(pairing.players):
        if player.kind == "zoo":
            agent = _agent(Path(zoo), player.file, pairing.game, seat)
            agent.reset()
            players.append(agent)
        else:
            players.append(player.kind)
    observations, _ = game.reset(seed=episode_seed(seed, episode))
    first_fall: list[int | None] = [None, None]
    fallen_z = FALLEN_Z.get(pairing.game, DEFAULT_FALLEN_Z)
    while True:
        actions = []
        for seat, player in enumerate(players):
            space = game.action_spaces[seat]
            if player == "zero":
                actions.append(np.zeros(space.shape))
            elif player == "random":
                actions.append(rng.uniform(space.low, space.high))
            else:
                actions.append(player.act(observations[seat]))
        observations, terminated, truncated, infos = game.step(actions)
        if humanoid:
            for seat in (0, 1):
                if first_fall[seat] is None and torso_height(game, seat) < fallen_z:
                    first_fall[seat] = game.steps
        if terminated or truncated:
            break
    info = infos[pairing.side]
    contact = getattr(game, "contact_happened", None)
    result = EpisodeResult(
        outcome=info.get("outcome", "draw"),
        length=game.steps,
        reason=info.get("end_reason", "truncated"),
        contact=None if contact is None else bool(contact),
        first_fall=first_fall,
    )
    return pairing, episode, result


# ------------------------------------------------------------------------------- summary
def summarize(pairing: Pairing, results: list[EpisodeResult]) -> dict:
    """Aggregate the episodes of one pairing."""
    n = len(results)
    outcomes = Counter(r.outcome for r in results)
    reasons = Counter(r.reason for r in results)
    summary = {
        "game": pairing.game,
        "seat0": pairing.players[0].label,
        "seat1": pairing.players[1].label,
        "reported_seat": pairing.side,
        "episodes": n,
        "win": outcomes.get("win", 0),
        "draw": outcomes.get("draw", 0),
        "loss": outcomes.get("loss", 0),
        "mean_length": float(np.mean([r.length for r in results])),
        "loss_lengths": sorted(r.length for r in results if r.outcome == "loss"),
        "end_reasons": dict(reasons.most_common()),
    }
    if results and results[0].contact is not None:
        summary["contact_episodes"] = sum(bool(r.contact) for r in results)
    if pairing.game in HUMANOID_GAMES:
        for seat in (0, 1):
            falls = [r.first_fall[seat] for r in results]
            fell = [f for f in falls if f is not None]
            summary[f"seat{seat}_fell"] = len(fell)
            # steps up: until the first fall, or the whole episode if it never fell
            up = [f if f is not None else r.length for f, r in zip(falls, results, strict=True)]
            summary[f"seat{seat}_median_steps_up"] = float(np.median(up))
    return summary


def _reasons(reasons: dict[str, int]) -> str:
    return ", ".join(f"{k} {v}" for k, v in reasons.items())


def format_table(summaries: list[dict]) -> str:
    """Markdown tables, one per game."""
    lines: list[str] = []
    for game in dict.fromkeys(s["game"] for s in summaries):
        rows = [s for s in summaries if s["game"] == game]
        humanoid = game in HUMANOID_GAMES
        contact = "contact_episodes" in rows[0]
        header = ["seat 0", "seat 1", "reported", "W", "D", "L", "mean len", "loss at steps"]
        if contact:
            header.append("contact")
        if humanoid:
            header += ["fell (s0/s1)", "median steps up (s0/s1)"]
        header.append("end reasons")
        lines += [f"### {game}", "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        for s in rows:
            cells = [
                s["seat0"],
                s["seat1"],
                f"seat {s['reported_seat']}",
                str(s["win"]),
                str(s["draw"]),
                str(s["loss"]),
                f"{s['mean_length']:.0f}",
                " ".join(map(str, s["loss_lengths"])) or "-",
            ]
            if contact:
                cells.append(f"{s['contact_episodes']}/{s['episodes']}")
            if humanoid:
                cells.append(f"{s['seat0_fell']}/{s['seat1_fell']}")
                cells.append(f"{s['seat0_median_steps_up']:.0f}/{s['seat1_median_steps_up']:.0f}")
            cells.append(_reasons(s["end_reasons"]))
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


# ----------------------------------------------------------------------------------- main
def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--games",
        nargs="+",
        default=list(GAMES),
        choices=list(GAMES),
        help="games to play (default: all six)",
    )
    parser.add_argument("--episodes", type=int, default=20, help="games per pairing")
    add_zoo_argument(parser)
    parser.add_argument("--seed", type=int, default=0, help="seed of the start states")
    parser.add_argument("--jobs", type=int, default=1, help="worker processes")
    parser.add_argument("--out", type=Path, default=None, help="write all results as JSON")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error("--episodes must be >= 1")
    if args.jobs < 1:
        parser.error("--jobs must be >= 1")
    missing = [
        f for f, (g, _) in ZOO_FILES.items() if g in args.games and not (args.zoo / f).is_file()
    ]
    if missing:
        parser.error(
            f"released agent files not found in {args.zoo}: {', '.join(missing)} "
            "(pass --zoo DIR or set SB3_SELFPLAY_BANSAL_ZOO)"
        )
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    pairings = build_pairings(args.games)
    # humanoid episodes first: they are the long ones, so the workers finish together
    tasks = [(p, ep, args.seed, str(args.zoo)) for p in pairings for ep in range(args.episodes)]
    tasks.sort(key=lambda t: t[0].game not in HUMANOID_GAMES)
    results: dict[Pairing, list[EpisodeResult | None]] = {
        p: [None] * args.episodes for p in pairings
    }
    start = time.perf_counter()
    for pairing, episode, result in run_tasks(
        play_episode, tasks, args.jobs, progress=not args.no_progress
    ):
        results[pairing][episode] = result
    elapsed = time.perf_counter() - start
    summaries = [summarize(p, [r for r in results[p] if r is not None]) for p in pairings]
    print(
        f"# Released agents in our games: {args.episodes} episodes per pairing, seed "
        f"{args.seed}, {elapsed:.0f} s on {args.jobs} process(es)\n"
    )
    print(
        "W/D/L are counted from the reported seat's side. Humanoid games: 'fell' counts "
        f"episodes in which a torso dropped below {DEFAULT_FALLEN_Z} above the floor (Sumo: "
        f"{FALLEN_Z['sumo-humans']} above the ring) before the game ended; 'median steps up' "
        "is the median number of steps before that fall (the episode length if none).\n"
    )
    print(format_table(summaries))
    if args.out is not None:
        payload = {
            "episodes": args.episodes,
            "seed": args.seed,
            "zoo": str(args.zoo),
            "elapsed_s": elapsed,
            "summaries": summaries,
            "episodes_detail": [
                {"pairing": p.label, "game": p.game, "episode": i, **asdict(r)}
                for p in pairings
                for i, r in enumerate(results[p])
                if r is not None
            ],
        }
        args.out.write_text(json.dumps(payload, indent=1))
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
