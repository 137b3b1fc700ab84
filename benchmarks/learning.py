"""Learning benchmark: self-play from scratch with the default recipe, against fixed players.

Trains one env id with :class:`~sb3_selfplay.trainer.SelfPlayTrainer` (the preset of
``sb3_selfplay/presets.py`` unless overridden) for a wall-clock budget, keeping a copy of the
learner at evenly spaced checkpoints (apart from the training store). Then every checkpoint plays
``zero``, ``random`` and, when its file is present, the paper's released agent for the game, and
the checkpoints play each other for an Elo fit. Writes, under ``--out``:

* ``results.json``: every measurement (timesteps, wall time, RSS, win/draw/loss with 95% Wilson
  intervals, Elo);
* ``curves.png``: win rate against each fixed player over training, with intervals;
* ``elo.png``: Elo of the checkpoints over training;
* ``summary.md``: the table for ``docs/benchmarks.md``, with the machine and wall time.

    python benchmarks/learning.py RunToGoalAnts-v0 --minutes 60 --out runs/bench/run-to-goal-ants
    python benchmarks/learning.py SumoAnts-v0 --minutes 60 --out runs/bench/sumo-ants
    python benchmarks/learning.py SumoAnts-v0 --evaluate-only --out runs/bench/sumo-ants
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import sys
import time
from pathlib import Path
from typing import Any

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import default_zoo, machine_description, markdown_table, today  # noqa: E402
from sb3_selfplay.envs import GAMES, make_game  # noqa: E402
from sb3_selfplay.envs.symmetry import HalfTurn  # noqa: E402

import sb3_selfplay  # noqa: E402,F401
from sb3_selfplay.cli import json_object  # noqa: E402
from sb3_selfplay.evaluate import MatchResult, cross_play, play_match  # noqa: E402
from sb3_selfplay.reference import ReferencePolicy, load_reference_agent  # noqa: E402
from sb3_selfplay.registration import ENV_IDS  # noqa: E402
from sb3_selfplay.store import SnapshotStore  # noqa: E402
from sb3_selfplay.trainer import (  # noqa: E402
    STORE,
    SelfPlayTrainer,
    observation_kwargs,
    train_in_workers,
)

#: the released agent each game is measured against: file name per seat it plays
RELEASED = {
    "run-to-goal-ants": {
        1: "agent-zoo_run-to-goal_ants_agent2_parameters-v1.pkl",
        0: "agent-zoo_run-to-goal_ants_agent1_parameters-v1.pkl",
    },
    "sumo-ants": {
        0: "agent-zoo_sumo_ants_agent_parameters-v1.pkl",
        1: "agent-zoo_sumo_ants_agent_parameters-v1.pkl",
    },
}


class _PaperObservation:
    """A released agent in a game whose observation differs from the paper's: it sees the
    paper's part, the first ``observation_dim`` features (extra blocks are appended, so that
    part is a prefix), in the world's own frame (a ``seat_symmetric_observation`` game turns
    seat 1's; the turn is undone first).

    :param player: the released agent (a :class:`~sb3_selfplay.reference.ReferencePolicy`).
    :param half_turn: the game's turn of the released agent's seat, or ``None``.
    """

    def __init__(self, player: ReferencePolicy, half_turn: HalfTurn | None = None) -> None:
        self.player, self.size = player, player.observation_dim
        self.name, self.half_turn = player.name, half_turn

    def reset(self) -> None:
        self.player.reset()

    def act(self, observation: Any) -> Any:
        if self.half_turn is not None:
            observation = self.half_turn.undo(observation)
        return self.player.act(observation[: self.size])


def _half_turn(game: str, seat: int, kwargs: dict[str, Any]) -> HalfTurn | None:
    """The turn a ``seat_symmetric_observation`` game applies to ``seat``'s observation."""
    if seat != 1 or not kwargs.get("seat_symmetric_observation"):
        return None
    built = make_game(game, parallel=False, **kwargs)
    structure = built.observation_structures[seat]
    built.close()
    return HalfTurn(structure)


def released_seats(kwargs: dict[str, Any]) -> tuple[int, ...]:
    """The learner's seats in its games against the released agent: both, half the games each,
    but in a ``seat_symmetric_observation`` game only seat 1, so that the released agent plays
    seat 0, where it starts as in the paper's game and reads its own observation unturned
    (seat 1 starts turned by pi there, which the released agent was never trained from; it
    still sees the learner's torso turned by pi)."""
    return (1,) if kwargs.get("seat_symmetric_observation") else (0, 1)


def released_files(game: str, zoo: Path) -> dict[int, Path] | None:
    """The game's released agent files in ``zoo``, per seat it plays; ``None`` where the game
    has none or ``zoo`` lacks one."""
    released = {seat: zoo / name for seat, name in RELEASED.get(game, {}).items()}
    if not released or not all(path.is_file() for path in released.values()):
        return None
    return released


def play_released(
    game: str,
    player: Any,
    kwargs: dict[str, Any],
    n_games: int,
    seed: int,
    released: dict[int, Path],
) -> MatchResult:
    """``player`` (a checkpoint: one file, or a file per seat) against the game's released
    agent, the learner's seats from :func:`released_seats` with ``n_games`` split between them.

    :param kwargs: the run's observation kwargs (:func:`_observation_kwargs`)
    :param seed: the first game's seed for the learner's seat 0 (``seed + 1`` for seat 1)
    :param released: the agent's files per seat, from :func:`released_files`
    """
    seats = released_seats(kwargs)
    total = MatchResult()
    for seat in seats:  # the released agents are seat-specific: the learner takes the other
        ref = load_reference_agent(released[1 - seat], game, seat=1 - seat)
        if kwargs:  # it reads its observation as in the paper's game
            ref = _PaperObservation(ref, _half_turn(game, 1 - seat, kwargs))
        learner = player if isinstance(player, str) else player[seat]
        total += play_match(
            game,
            learner,
            ref,
            n_games=max(1, n_games // len(seats)),
            seat_a=seat,
            seed=seed + seat,
            game_kwargs=kwargs,
        )
    return total


def _observation_kwargs(out: Path) -> dict[str, Any]:
    """The run's observation kwargs (``trainer.OBSERVATION_KWARGS``; the rest of its game kwargs
    shape the reward or the curriculum: the checkpoints are measured in the paper's game)."""
    return observation_kwargs(out / "run")


def _rss_mb() -> tuple[float, float]:
    """(current, peak) resident memory of this process in MB."""
    current = 0.0
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmRSS:"):
                current = float(line.split()[1]) / 1024
    return current, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _player(row: dict[str, Any]) -> str | dict[int, str]:
    """A checkpoint as a player: one file, or a file per seat (``seats="separate"``)."""
    player = row["player"]
    return player if isinstance(player, str) else {int(k): v for k, v in player.items()}


def _seat(role: str | None, game: str) -> str | int:
    """The seat a member's checkpoints are played in: ``"shared"`` or 0 / 1."""
    return "shared" if role is None else GAMES[game][0].roles.index(role)


class _Checkpoints:
    """The rows of ``training.json``: a player file per seat, timesteps, wall time, memory."""

    def __init__(self, out: Path, start: float, workers: bool) -> None:
        self.out = out
        self.start = start
        self.workers = workers
        self.rows: list[dict[str, Any]] = []

    def keep(self, files: dict[str | int, str], steps: list[int], versions: int) -> None:
        current, peak = _rss_mb()
        # workers' peak: the largest resident set of any finished worker so far
        workers_peak = (
            resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024 if self.workers else 0.0
        )
        k = len(self.rows)
        # no worker has run before the first interval
        ran = self.workers and k > 0
        workers_field = {"workers_peak_rss_mb": round(workers_peak, 1)} if ran else {}
        self.rows.append(
            {
                "checkpoint": k,
                "timesteps": int(sum(steps)),
                "timesteps_per_policy": steps,
                "wall_s": round(time.perf_counter() - self.start, 1),
                "player": files.get("shared", files),
                "snapshot_versions": versions,
                "rss_mb": round(current, 1),
                "peak_rss_mb": round(peak, 1),
                **workers_field,
            }
        )
        memory = f"rss {current:.0f} MB" + (f", workers' peak {workers_peak:.0f} MB" if ran else "")
        print(
            f"[{self.rows[-1]['wall_s']:7.0f} s] checkpoint {k}: {sum(steps)} steps, {memory}",
            flush=True,
        )
        (self.out / "training.json").write_text(json.dumps(self.rows, indent=1))


def train(args: argparse.Namespace, out: Path) -> list[dict[str, Any]]:
    """Train for ``args.minutes``; keep ``args.checkpoints`` evenly spaced copies.

    With ``args.workers`` > 1 the members train in that many processes
    (:func:`~sb3_selfplay.trainer.train_in_workers`, as ``sb3-selfplay train --workers``),
    restarted from the run's checkpoints for each checkpoint interval.
    """
    overrides = args.hyperparams or {}
    kwargs = {
        "env_id": args.env_id,
        "run_dir": out / "run",
        "pool": args.pool,
        "algo": args.algo,
        "hyperparams": overrides,
        "seed": args.seed,
    }
    trainer = SelfPlayTrainer(**kwargs, progress_bar=False)
    # the first member of each seat (pool 1: the learner, or one policy per seat)
    seated: dict[str | int, Any] = {}
    for member in trainer.members:
        seated.setdefault(_seat(member.role, trainer.game), member)
    bench = SnapshotStore(out / "checkpoints")
    budget = args.minutes * 60.0
    log = _Checkpoints(out, time.perf_counter(), args.workers > 1)

    def keep_in_process() -> None:
        files = {
            seat: str(bench.save_model(m.model, name=m.name, **m.tags()).path)
            for seat, m in seated.items()
        }
        steps = [m.num_timesteps for m in seated.values()]
        versions = sum(len(trainer.store.versions(m.name)) for m in seated.values())
        log.keep(files, steps, versions)

    keep_in_process()
    if args.workers > 1:
        names = {seat: m.name for seat, m in seated.items()}
        rollout = trainer.members[0].rollout_size
        steps = min(m.num_timesteps for m in trainer.members)
        trainer.close()
        return _train_in_workers(args, kwargs, names, rollout, steps, budget, log)
    chunk = 10  # rollouts per learn() call; each call ends with a checkpoint of the trainer
    for k in range(1, args.checkpoints + 1):
        deadline = budget * k / args.checkpoints
        while time.perf_counter() - log.start < deadline:
            done = min(m.num_timesteps for m in trainer.members)
            trainer.learn(done + chunk * trainer.members[0].rollout_size)
        keep_in_process()
    trainer.close()
    return log.rows


def _train_in_workers(
    args: argparse.Namespace,
    kwargs: dict[str, Any],
    names: dict[str | int, str],
    rollout: int,
    steps: int,
    budget: float,
    log: _Checkpoints,
) -> list[dict[str, Any]]:
    """The checkpoint intervals of :func:`train`, each one or more ``train_in_workers`` calls.

    A call trains to a timestep target, so each interval's target comes from the speed of the
    previous call (per member); a call that ends early is followed by another.
    """
    store = SnapshotStore(Path(kwargs["run_dir"]) / STORE)
    rate = 500.0  # timesteps per second per member: a low first guess, measured from then on
    finals: dict[str, Path] = {}
    for k in range(1, args.checkpoints + 1):
        deadline = budget * k / args.checkpoints
        while (left := deadline - (time.perf_counter() - log.start)) > 20:
            target = steps + max(1, round(rate * left / rollout)) * rollout
            began = time.perf_counter()
            finals = train_in_workers({**kwargs, "resume": True}, target, args.workers, False)
            rate = (target - steps) / (time.perf_counter() - began)
            steps = target
        files = {seat: str(finals[name]) for seat, name in names.items()}
        versions = sum(len(store.versions(name)) for name in names.values())
        log.keep(files, [steps] * len(names), versions)
    return log.rows


def _result(match: MatchResult) -> dict[str, Any]:
    low, high = match.win_interval
    return {
        "wins": match.wins,
        "draws": match.draws,
        "losses": match.losses,
        "n": match.n,
        "win_rate": match.win_rate,
        "ci": [low, high],
    }


def evaluate(args: argparse.Namespace, out: Path, rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Every checkpoint against zero, random, the released agent; Elo among checkpoints."""
    game = ENV_IDS[args.env_id.split("/")[-1]].game
    zoo = Path(args.zoo)
    released = released_files(game, zoo)
    kwargs = _observation_kwargs(out)
    for row in rows:
        path = _player(row)
        for fixed, seed in (("zero", 1000), ("random", 2000)):
            match = play_match(game, path, fixed, n_games=args.games, seed=seed, game_kwargs=kwargs)
            row[fixed] = _result(match)
        if released is not None:
            row["released"] = _result(play_released(game, path, kwargs, args.games, 3000, released))
        print(
            f"checkpoint {row['checkpoint']} ({row['timesteps']} steps): "
            f"zero {row['zero']['win_rate']:.0%}, random {row['random']['win_rate']:.0%}"
            + (f", released {row['released']['win_rate']:.0%}" if released is not None else ""),
            flush=True,
        )
    players = {f"c{row['checkpoint']}": _player(row) for row in rows}
    cross = cross_play(game, players, n_games=args.elo_games, seed=4000, game_kwargs=kwargs)
    ratings = cross.ratings()
    for row in rows:
        row["elo"] = ratings[f"c{row['checkpoint']}"]
    return {
        "game": game,
        "released": {str(k): str(v) for k, v in released.items()} if released is not None else None,
        "rows": rows,
    }


def plot(out: Path, env_id: str, results: dict[str, Any]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = results["rows"]
    steps = [row["timesteps"] for row in rows]
    fig, ax = plt.subplots(figsize=(7, 4), layout="constrained")
    for key, label in (
        ("zero", "vs zero"),
        ("random", "vs random"),
        ("released", "vs released agent"),
    ):
        if key not in rows[0]:
            continue
        rates = [row[key]["win_rate"] for row in rows]
        low = [row[key]["ci"][0] for row in rows]
        high = [row[key]["ci"][1] for row in rows]
        ax.plot(steps, rates, marker="o", label=label)
        ax.fill_between(steps, low, high, alpha=0.15)
    ax.set_xlabel("timesteps")
    ax.set_ylabel("win rate (95% CI)")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title(f"{env_id}: self-play from scratch ({rows[-1]['wall_s'] / 60:.0f} min)")
    ax.legend(loc="upper left")
    fig.savefig(out / "curves.png", dpi=110)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(7, 3.5), layout="constrained")
    ax.plot(steps, [row["elo"] for row in rows], marker="o")
    ax.set_xlabel("timesteps")
    ax.set_ylabel("Elo (fit from cross-play)")
    ax.set_title(f"{env_id}: checkpoints against each other")
    fig.savefig(out / "elo.png", dpi=110)
    plt.close(fig)


def summary(out: Path, args: argparse.Namespace, results: dict[str, Any]) -> str:
    rows = results["rows"]

    def cell(row: dict[str, Any], key: str) -> str:
        if key not in row:
            return "-"
        r = row[key]
        return (
            f"{r['wins']}/{r['draws']}/{r['losses']} ({r['win_rate']:.0%}, "
            f"{r['ci'][0]:.0%}-{r['ci'][1]:.0%})"
        )

    header = [
        "checkpoint",
        "timesteps",
        "wall (min)",
        "vs zero W/D/L",
        "vs random W/D/L",
        "vs released W/D/L",
        "Elo",
        "RSS (MB)" if not rows[-1].get("workers_peak_rss_mb") else "RSS (MB): this / workers' peak",
    ]
    table = [
        [
            row["checkpoint"],
            row["timesteps"],
            f"{row['wall_s'] / 60:.1f}",
            cell(row, "zero"),
            cell(row, "random"),
            cell(row, "released"),
            f"{row['elo']:.0f}",
            f"{row['rss_mb']:.0f}"
            + (f" / {row['workers_peak_rss_mb']:.0f}" if row.get("workers_peak_rss_mb") else ""),
        ]
        for row in rows
    ]
    text = (
        f"### {args.env_id}\n\n{today()}, {machine_description()}; "
        f"{rows[-1]['wall_s'] / 60:.0f} minutes of training, {rows[-1]['timesteps']} "
        f"timesteps; {args.games} games per fixed opponent per checkpoint, "
        f"{args.elo_games} per checkpoint pair for Elo.\n\n" + markdown_table(header, table) + "\n"
    )
    (out / "summary.md").write_text(text)
    return text


def main() -> None:
    torch.set_num_threads(1)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("env_id", help="e.g. RunToGoalAnts-v0")
    parser.add_argument("--minutes", type=float, default=60.0, help="training wall time")
    parser.add_argument("--checkpoints", type=int, default=8)
    parser.add_argument("--games", type=int, default=40, help="games per fixed opponent")
    parser.add_argument("--elo-games", type=int, default=10, help="games per checkpoint pair")
    parser.add_argument("--pool", type=int, default=1)
    parser.add_argument("--algo", default="ppo", choices=("ppo", "recurrentppo"))
    parser.add_argument(
        "--hyperparams",
        type=json_object,
        default=None,
        help="JSON overrides of the preset, e.g. '{\"learning_rate\": 1e-3}'",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--workers",
        type=int,
        default=1,
        help="train the members in this many processes (at most one per member)",
    )
    parser.add_argument(
        "--zoo", default=str(default_zoo()), help="folder of the released agent-zoo files"
    )
    parser.add_argument("--out", required=True)
    parser.add_argument(
        "--evaluate-only",
        action="store_true",
        help="re-measure the checkpoints of an earlier run in --out",
    )
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.evaluate_only:
        rows = json.loads((out / "training.json").read_text())
    else:
        if (out / "run").exists():
            sys.exit(f"{out / 'run'} exists: choose a new --out or use --evaluate-only")
        rows = train(args, out)
    results = evaluate(args, out, rows)
    results.update(
        env_id=args.env_id,
        machine=machine_description(),
        date=today(),
        pid=os.getpid(),
        args=vars(args),
    )
    (out / "results.json").write_text(json.dumps(results, indent=1))
    plot(out, args.env_id, results)
    print(summary(out, args, results))


if __name__ == "__main__":
    main()
