"""Command line interface: ``sb3-selfplay {envs,train,evaluate,crossplay}``.

Examples::

    sb3-selfplay envs
    sb3-selfplay train sb3_selfplay/SumoAnts-v0 --run-dir runs/sumo --timesteps 200000
    sb3-selfplay train KickAndDefendKicker-v0 --run-dir runs/kick --pool 3 --workers 2
    sb3-selfplay train SumoAnts-v0 --run-dir runs/sumo --timesteps 400000 --resume
    sb3-selfplay evaluate sumo-ants runs/sumo/final/m0/v00000001.safetensors random --games 100
    sb3-selfplay evaluate sumo-ants ref:agent-zoo/agent-zoo_sumo_ants_agent_parameters-v1.pkl zero
    sb3-selfplay crossplay sumo-ants random zero runs/sumo/main/v00000010.safetensors --plot cp.png

A *player* (``evaluate``, ``crossplay``) is ``random``, ``zero``, a snapshot file written by
:class:`~sb3_selfplay.store.SnapshotStore`, or ``ref:PATH`` for a parameter file of the agents
released with Bansal et al. (2018) (see :func:`~sb3_selfplay.reference.load_reference_agent`).

Bad input (an unknown env id or game, a missing or corrupt snapshot file, ...) prints
``error: ...`` on stderr and exits with status 2, without a traceback.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from .envs import GAMES, SumoGame, TwoPlayerGame, make_game, positive_fraction, unit_interval
from .evaluate import CrossPlayResult, cross_play, play_match, plot_cross_play
from .opponents import OPPONENT_KINDS
from .reference import REFERENCE_GAMES, ZOO_FILES, ReferenceFormatError, load_reference_agent
from .registration import ENV_IDS
from .snapshot_format import Snapshot, SnapshotError, load_snapshot
from .store import SUFFIX

__all__ = ["CLIError", "build_parser", "json_object", "main"]

PROG = "sb3-selfplay"
NAMESPACE = "sb3_selfplay/"
REF_PREFIX = "ref:"
ALGOS = ("ppo", "recurrentppo")


class CLIError(Exception):
    """Bad user input; :func:`main` prints it as ``error: ...`` and returns 2."""


# ------------------------------------------------------------------------ argument types
def _env_id(value: str) -> str:
    """Parse an env id, with or without the ``sb3_selfplay/`` namespace.

    :param value: e.g. ``"sb3_selfplay/SumoAnts-v0"`` or ``"SumoAnts-v0"``.
    :return: the full registered id.
    """
    short = value[len(NAMESPACE) :] if value.startswith(NAMESPACE) else value
    if short not in ENV_IDS:
        valid = ", ".join(NAMESPACE + env_id for env_id in ENV_IDS)
        raise argparse.ArgumentTypeError(f"unknown env id {value!r}; valid ids: {valid}")
    return NAMESPACE + short


def _game(value: str) -> str:
    """Parse a game name (a key of :data:`sb3_selfplay.envs.GAMES`).

    :param value: e.g. ``"sumo-ants"``.
    :return: the game name.
    """
    if value not in GAMES:
        raise argparse.ArgumentTypeError(f"unknown game {value!r}; valid games: {', '.join(GAMES)}")
    return value


def _int_at_least(minimum: int):
    """An argparse type: an integer >= ``minimum``."""

    def parse(value: str) -> int:
        try:
            number = int(value)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {value!r}") from None
        if number < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {number}")
        return number

    parse.__name__ = f"integer >= {minimum}"
    return parse


_positive_int = _int_at_least(1)
_non_negative_int = _int_at_least(0)


def _unit_float(value: str) -> float:
    """Parse a float in [0, 1]."""
    try:
        return unit_interval(value, "value")
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _positive_fraction(value: str) -> float:
    """Parse a float in (0, 1]."""
    try:
        return positive_fraction(value, "value")
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _number(value: str) -> float:
    """Parse a float, or refuse the argument naming what was given."""
    try:
        return float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {value!r}") from None


def _positive_float(value: str) -> float:
    """Parse a finite float > 0 (``--learning-rate``)."""
    number = _number(value)
    if not math.isfinite(number) or number <= 0.0:
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {value}")
    return number


def json_object(value: str) -> dict[str, Any]:
    """argparse type: a JSON object (``--game-kwargs``, ``--hyperparams``; also the benchmarks')."""
    try:
        parsed = json.loads(value)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected a JSON object, got {value!r}: {exc}") from None
    if not isinstance(parsed, dict):
        raise argparse.ArgumentTypeError(f"expected a JSON object, got {value!r}")
    return parsed


def _log_std(value: str) -> float:
    """Parse a log standard deviation in [-5, 2] (``--log-std-init``)."""
    number = _number(value)
    if not -5.0 <= number <= 2.0:  # std from 0.007 to 7.4 of the unit action range
        raise argparse.ArgumentTypeError(f"must be a number in [-5, 2], got {value}")
    return number


def _discount(value: str) -> float:
    """Parse a discount factor in (0, 1] (``--gamma``)."""
    number = _number(value)
    if not 0.0 < number <= 1.0:  # also refuses nan
        raise argparse.ArgumentTypeError(f"must be in (0, 1], got {value}")
    return number


def _torch_device(value: str) -> str:
    """Parse a torch device that exists here (``auto``, ``cpu``, ``cuda``, ``cuda:1``...).

    CUDA devices are accepted without a GPU: SB3 then falls back to the CPU itself.
    """
    if value == "auto":
        return value
    import torch

    try:
        device = torch.device(value)
    except RuntimeError:
        raise argparse.ArgumentTypeError(
            f"unknown torch device {value!r}; expected e.g. cpu, cuda, cuda:0 or auto"
        ) from None
    if device.type != "cuda":
        try:
            torch.empty(0, device=device)
        except (RuntimeError, NotImplementedError):
            raise argparse.ArgumentTypeError(
                f"torch device {value!r} is not available on this machine"
            ) from None
    return value


def _seat_a(value: str) -> int | str:
    """Parse ``--seat-a``: ``0``, ``1`` or ``alternate``."""
    if value in ("0", "1"):
        return int(value)
    if value == "alternate":
        return value
    raise argparse.ArgumentTypeError(f"expected 0, 1 or alternate, got {value!r}")


# ------------------------------------------------------------------------------- players
def _build_game(game: str, max_steps: int | None) -> TwoPlayerGame:
    """Build a game by name, with an optional episode length limit."""
    return make_game(game, parallel=False, **_game_kwargs(max_steps))


def _game_kwargs(max_steps: int | None, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    return {**(extra or {}), **({} if max_steps is None else {"max_steps": max_steps})}


def _players_game_kwargs(game: str, players: list[Any], given: dict[str, Any] | None) -> Any:
    """``--game-kwargs`` where given; else the observation kwargs the snapshot players were
    trained with, as far as their game tag records them: a Sumo snapshot of a half-turn run
    (Sumo Ants' preset) records ``sumo-ants:half-turn``, so its game reads the ring's half turn.
    """
    if given is not None:
        return given
    tags = {player.info.game for player in players if isinstance(player, Snapshot)}
    half_turn = f"{game}{SumoGame.HALF_TURN_TAG}"
    return {"seat_symmetric_observation": True} if half_turn in tags else None


def _load_player(spec: str, game: str, seat: int | None) -> Any:
    """Turn a command-line player into something :func:`~sb3_selfplay.evaluate.play_match`
    accepts.

    :param spec: ``"random"``, ``"zero"``, a snapshot file or ``"ref:PATH"``.
    :param game: the game the player will play.
    :param seat: the seat it will take (``None``: either seat).
    :return: the spec itself (``random``, ``zero``), a loaded
        :class:`~sb3_selfplay.snapshot_format.Snapshot`, or a reference player.
    :raises CLIError: for a missing file or a directory.
    :raises SnapshotError: for a corrupt or foreign snapshot file.
    :raises ReferenceFormatError: for a malformed reference parameter file.
    """
    if spec in OPPONENT_KINDS:
        return spec
    if spec.startswith(REF_PREFIX):
        path = Path(spec[len(REF_PREFIX) :])
        if not path.is_file():
            raise CLIError(f"player {spec!r}: reference agent file {str(path)!r} does not exist")
        if game not in REFERENCE_GAMES:
            raise CLIError(f"player {spec!r}: no reference agents exist for game {game!r}")
        trained_for = ZOO_FILES.get(path.name, (game, None))
        if trained_for[0] != game:
            print(
                f"warning: {path.name} was released for {trained_for[0]}, not {game}",
                file=sys.stderr,
            )
        elif seat is not None and trained_for[1] is not None and trained_for[1] != seat:
            print(
                f"warning: {path.name} was trained for seat {trained_for[1]}, "
                f"here it plays seat {seat}",
                file=sys.stderr,
            )
        return load_reference_agent(path, game, seat)
    path = Path(spec)
    if path.is_dir():
        newest = _newest_snapshot_file(path)
        hint = (
            f"e.g. the newest one there, {newest}"
            if newest is not None
            else f"it holds no snapshot files (*{SUFFIX}), nor do its subfolders"
        )
        raise CLIError(f"player {spec!r} is a directory; pass one snapshot file: {hint}")
    if not path.is_file():
        raise CLIError(
            f"player {spec!r}: no such snapshot file (a player is one of "
            f"{', '.join(OPPONENT_KINDS)}, a snapshot file, or {REF_PREFIX}PATH "
            "for a reference agent)"
        )
    return load_snapshot(path)


def _newest_snapshot_file(directory: Path) -> Path | None:
    """The most recently written snapshot file in ``directory`` (a store member's folder) or
    in its subfolders (a store root), or ``None`` if there is none."""
    files = [*directory.glob(f"*{SUFFIX}"), *directory.glob(f"*/*{SUFFIX}")]
    if not files:
        return None
    return max(files, key=lambda file: (file.stat().st_mtime_ns, file.name))


def _label(spec: str, player: Any) -> str:
    """A short display name of a player."""
    if isinstance(player, Snapshot):
        return player.info.id
    if spec.startswith(REF_PREFIX):
        return str(getattr(player, "name", "") or spec)
    return spec


def _unique(labels: Sequence[str]) -> list[str]:
    """Make display names unique by numbering repeats (``name``, ``name#2``, ...)."""
    unique: list[str] = []
    for label in labels:
        candidate, number = label, 1
        while candidate in unique:
            number += 1
            candidate = f"{label}#{number}"
        unique.append(candidate)
    return unique


def _check_symmetric(game: str, seat_a: int | str | None) -> int | str:
    """Resolve ``--seat-a``: alternate by default, explicit in asymmetric games."""
    cls = GAMES[game][0]
    symmetric, roles = cls.symmetric, cls.roles
    if seat_a is None:
        seat_a = "alternate" if symmetric else None
    if seat_a is None or (seat_a == "alternate" and not symmetric):
        raise CLIError(
            f"{game} is asymmetric: pass --seat-a 0 (A plays the {roles[0]}) or "
            f"--seat-a 1 (A plays the {roles[1]})"
        )
    return seat_a


# ------------------------------------------------------------------------------ commands
def _cmd_envs(args: argparse.Namespace) -> int:
    """``envs``: list the registered ids and the games with their sizes."""
    games: dict[str, TwoPlayerGame] = {}

    def built(name: str) -> TwoPlayerGame:
        if name not in games:
            games[name] = _build_game(name, None)
        return games[name]

    rows = []
    for env_id, spec in ENV_IDS.items():
        game = built(spec.game)
        seat = 0 if spec.role is None else game.roles.index(spec.role)
        learner = "seat 0/1/random" if spec.role is None else f"{spec.role} (seat {seat})"
        obs = game.observation_spaces[seat].shape[0]
        space = game.action_spaces[seat]
        bound = f"{float(space.high[0]):g}"
        rows.append(
            (
                NAMESPACE + env_id,
                spec.game,
                learner,
                str(obs),
                f"{space.shape[0]} in [-{bound}, {bound}]",
            )
        )
    header = ("id", "game", "learner", "obs", "action")
    _print_table(header, rows)
    print()
    print("games (for evaluate and crossplay):")
    for name in GAMES:
        game = built(name)
        roles = "symmetric" if game.symmetric else " vs ".join(game.roles)
        print(f"  {name} ({roles})")
    for game in games.values():
        game.close()
    return 0


def _print_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> None:
    widths = [max(len(str(row[i])) for row in (header, *rows)) for i in range(len(header))]
    for row in (header, *rows):
        print(
            "  ".join(
                str(cell).ljust(width) for cell, width in zip(row, widths, strict=True)
            ).rstrip()
        )


#: train flags that override the preset (flag dest -> preset key)
_PRESET_FLAGS = {
    "n_envs": "n_envs",
    "vec_env": "vec_env",
    "n_steps": "n_steps",
    "batch_size": "batch_size",
    "n_epochs": "n_epochs",
    "learning_rate": "learning_rate",
    "target_kl": "target_kl",
    "learning_rate_final": "learning_rate_final",
    "learning_rate_timesteps": "learning_rate_timesteps",
    "gamma": "gamma",
    "width": "width",
    "log_std_init": "log_std_init",
    "delta": "delta",
    "anneal_timesteps": "anneal_timesteps",
    "alpha_start": "alpha_start",
    "alpha_end": "alpha_end",
    "curriculum_timesteps": "curriculum_timesteps",
    "curriculum_delay_timesteps": "curriculum_delay_timesteps",
    "norm_epsilon": "norm_epsilon",
    "opponent_mass_start": "opponent_mass_start",
    "snapshot_every": "snapshot_every",
    "seats": "seats",
    "self_match_envs": "self_match_envs",
    "self_match_start_timesteps": "self_match_start_timesteps",
    "game_kwargs": "game_kwargs",
    "fixed_opponents": "fixed_opponents",
    "fixed_opponents_start": "fixed_opponents_start",
    "fixed_opponents_timesteps": "fixed_opponents_timesteps",
    "fixed_opponents_delay_timesteps": "fixed_opponents_delay_timesteps",
}


def _probe_writable_dir(directory: Path, option: str) -> None:
    """Create ``directory`` (with parents) and check a file can be written in it.

    :raises CLIError: naming the option and the reason
    """
    try:
        directory.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=directory):
            pass
    except OSError as exc:
        raise CLIError(
            f"{option}: cannot write in {str(directory)!r} ({exc.strerror or exc})"
        ) from None


def _validate_train_args(args: argparse.Namespace) -> None:
    """Checks of ``train``'s arguments that argparse types cannot make alone; run before any
    work starts, so a bad value costs nothing (not a crash after hours of training).

    :param args: the parsed ``train`` arguments
    :raises CLIError: for the first bad value
    """
    if args.n_steps is not None and args.n_envs is not None and args.batch_size is not None:
        rollout = args.n_steps * args.n_envs
        if args.batch_size > rollout:
            raise CLIError(
                f"--batch-size {args.batch_size} exceeds the rollout size "
                f"(--n-steps {args.n_steps} x --n-envs {args.n_envs} = {rollout})"
            )
    run_dir = Path(args.run_dir)
    if run_dir.exists() and not run_dir.is_dir():
        raise CLIError(f"--run-dir {str(run_dir)!r} exists and is not a folder")
    _probe_writable_dir(run_dir, "--run-dir")
    if args.save:
        save = Path(args.save)
        if save.exists() and not save.is_dir():
            raise CLIError(f"--save {args.save!r} exists and is not a folder")
        _probe_writable_dir(save, "--save")


def _cmd_train(args: argparse.Namespace) -> int:
    """``train``: self-play training of a pool (both roles in asymmetric games) in a run dir."""
    _validate_train_args(args)
    import torch

    from .trainer import SelfPlayTrainer, TrainerError, evaluate_members, train_in_workers

    if args.tensorboard_log and importlib.util.find_spec("tensorboard") is None:
        raise CLIError("--tensorboard-log needs the tensorboard package (pip install tensorboard)")
    overrides = {key: getattr(args, dest) for dest, key in _PRESET_FLAGS.items()}
    torch.set_num_threads(max(1, int(args.torch_threads)))
    kwargs: dict[str, Any] = dict(
        env_id=args.env_id,
        run_dir=args.run_dir,
        pool=args.pool,
        algo=args.algo,
        hyperparams=overrides,
        seed=args.seed,
        resume=args.resume,
        max_steps=args.max_steps,
        checkpoint_every=args.checkpoint_every,
        device=args.device,
        verbose=args.verbose,
    )
    try:
        if args.workers > 1:
            finals = train_in_workers(
                kwargs, args.timesteps, args.workers, progress_bar=not args.no_progress_bar
            )
            game, run_max_steps = _run_game(Path(args.run_dir))
        else:
            trainer = SelfPlayTrainer(
                **kwargs,
                progress_bar=not args.no_progress_bar,
                tensorboard_log=args.tensorboard_log,
            )
            with trainer:
                try:
                    trainer.learn(args.timesteps)
                except KeyboardInterrupt:
                    print(
                        f"interrupted; checkpoints saved in {Path(args.run_dir) / 'checkpoints'}"
                        f" (continue with --resume)",
                        file=sys.stderr,
                    )
                    return 130
                finals = trainer.save_finals()
                if args.save:
                    for member in trainer.members:
                        folder = Path(args.save)
                        folder.mkdir(parents=True, exist_ok=True)
                        member.model.save(folder / f"{member.name}.zip")
                        member.venv.save(str(folder / f"{member.name}_vecnormalize.pkl"))
                    print(f"SB3 models and VecNormalize statistics saved in {args.save}")
            game, run_max_steps = trainer.game, trainer.config["max_steps"]
        rows = evaluate_members(
            args.run_dir, game, dict(finals), n_games=args.eval_games, max_steps=run_max_steps
        )
    except TrainerError as exc:
        raise CLIError(str(exc)) from exc
    print(f"run directory: {args.run_dir} (training store: store/, final policies: final/)")
    header = ("member", "timesteps", "versions", "vs zero W/D/L", "vs random W/D/L")
    table = []
    for row in rows:
        cells = [row["member"], str(row["timesteps"]), str(row["versions"])]
        for panel in ("zero", "random"):
            result = row[panel]
            low, high = result.win_interval
            cells.append(
                f"{result.wins}/{result.draws}/{result.losses} "
                f"(win {result.win_rate:.0%}, 95% CI {low:.0%}-{high:.0%})"
            )
        table.append(cells)
    _print_table(header, table)
    for name, path in finals.items():
        print(f"final snapshot of {name}: {path}")
    return 0


def _run_game(run_dir: Path) -> tuple[str, int | None]:
    import json

    config = json.loads((run_dir / "run.json").read_text())
    return config["game"], config["max_steps"]


def _cmd_evaluate(args: argparse.Namespace) -> int:
    """``evaluate``: play N games between two players and print the outcome counts."""
    seat_a = _check_symmetric(args.game, args.seat_a)
    seat_b = None if seat_a == "alternate" else 1 - int(seat_a)
    player_a = _load_player(args.player_a, args.game, None if seat_b is None else int(seat_a))
    player_b = _load_player(args.player_b, args.game, seat_b)
    label_a, label_b = _unique([_label(args.player_a, player_a), _label(args.player_b, player_b)])
    try:
        result = play_match(
            args.game,
            player_a,
            player_b,
            n_games=args.games,
            seat_a=seat_a,
            seed=args.seed,
            deterministic=not args.stochastic,
            game_kwargs=_game_kwargs(
                args.max_steps,
                _players_game_kwargs(args.game, [player_a, player_b], args.game_kwargs),
            ),
            progress=not args.no_progress_bar,
        )
    except (TypeError, ValueError) as exc:  # a player that does not fit the game, a bad kwarg
        raise CLIError(str(exc)) from exc
    seats = "alternating seats" if seat_a == "alternate" else f"{label_a} on seat {seat_a}"
    print(f"{label_a} vs {label_b} in {args.game} ({seats}):")
    print(f"  {result}")
    lengths = result.episode_lengths
    print(f"  mean episode length {sum(lengths) / len(lengths):.1f} steps")
    return 0


def _format_matrix(result: CrossPlayResult) -> list[str]:
    """The win-rate matrix as text lines (row's win rate against column; ``-``: not played)."""
    names = result.names
    width = max(6, *(len(name) for name in names))
    lines = [" " * width + "  " + "  ".join(name.rjust(width) for name in names)]
    rates = result.win_rates
    for i, name in enumerate(names):
        cells = []
        for j in range(len(names)):
            value = rates[i, j]
            cells.append(("-" if value != value else f"{value:.2f}").rjust(width))
        lines.append(name.ljust(width) + "  " + "  ".join(cells))
    return lines


def _cmd_crossplay(args: argparse.Namespace) -> int:
    """``crossplay``: every pair of players plays N games; print win rates and Elo ratings."""
    if len(args.players) < 2:
        raise CLIError(f"crossplay needs at least two players, got {len(args.players)}")
    if args.plot and importlib.util.find_spec("matplotlib") is None:
        raise CLIError("--plot needs matplotlib, an extra: pip install 'sb3-selfplay[plot]'")
    if args.plot and Path(args.plot).parent != Path("") and not Path(args.plot).parent.is_dir():
        raise CLIError(f"--plot: directory {str(Path(args.plot).parent)!r} does not exist")
    if args.plot and Path(args.plot).suffix:  # checked before any game is played
        from matplotlib.backend_bases import FigureCanvasBase

        formats = FigureCanvasBase.get_supported_filetypes()
        if Path(args.plot).suffix[1:].lower() not in formats:
            raise CLIError(
                f"--plot: cannot save a {Path(args.plot).suffix!r} image; use one of "
                f"{', '.join('.' + name for name in sorted(formats))}"
            )
    loaded = [_load_player(spec, args.game, None) for spec in args.players]
    names = _unique(
        [_label(spec, player) for spec, player in zip(args.players, loaded, strict=True)]
    )
    try:
        result = cross_play(
            args.game,
            dict(zip(names, loaded, strict=True)),
            n_games=args.games,
            seed=args.seed,
            deterministic=not args.stochastic,
            game_kwargs=_game_kwargs(
                args.max_steps, _players_game_kwargs(args.game, loaded, args.game_kwargs)
            ),
            progress=not args.no_progress_bar,
        )
    except (TypeError, ValueError) as exc:
        raise CLIError(str(exc)) from exc
    cls = GAMES[args.game][0]
    symmetric, roles = cls.symmetric, cls.roles
    how = "seats alternate" if symmetric else f"rows play the {roles[0]}, columns the {roles[1]}"
    print(
        f"cross-play in {args.game}, {args.games} games per pair ({how}); "
        "win rate of row vs column:"
    )
    for line in _format_matrix(result):
        print("  " + line)
    print("Elo ratings:")
    ratings = result.ratings()
    width = max(len(name) for name in ratings)
    for name, rating in sorted(ratings.items(), key=lambda item: -item[1]):
        print(f"  {name.ljust(width)}  {rating:7.1f}")
    if args.plot:
        path = plot_cross_play(result, args.plot, title=f"cross-play: {args.game}")
        print(f"heatmap saved to {path}")
    return 0


def _cmd_tune(args: argparse.Namespace) -> int:
    """``tune``: an Optuna study of self-play settings, scored by win rate against a panel."""
    if importlib.util.find_spec("optuna") is None:
        raise CLIError("tune needs optuna: pip install 'sb3-selfplay[tune]'")
    from . import tune

    run_dir = Path(args.run_dir)
    if run_dir.exists() and not run_dir.is_dir():
        raise CLIError(f"--run-dir {str(run_dir)!r} exists and is not a directory")
    if args.reference is not None and not Path(args.reference).is_file():
        raise CLIError(f"--reference: file {args.reference!r} does not exist")
    if (
        args.reference is not None
        and ENV_IDS[args.env_id[len(NAMESPACE) :]].game not in REFERENCE_GAMES
    ):
        raise CLIError(f"--reference: no released agents exist for {args.env_id}")
    try:
        storage = tune.make_storage(args.storage, run_dir)
        pruner = tune.make_pruner(args.pruner)
    except (tune.StorageError, ValueError) as exc:
        raise CLIError(str(exc)) from None
    config = tune.TuneConfig(
        env_id=args.env_id,
        run_dir=run_dir,
        budget=args.budget,
        reports=args.reports,
        games=args.games,
        algo=args.algo,
        max_pool=args.max_pool,
        n_envs=args.n_envs,
        max_steps=args.max_steps,
        reference=args.reference,
        seed=args.seed,
    )
    study_name = args.study_name or tune.default_study_name(args.env_id)
    panel = ", ".join([*tune.PANEL, *([Path(args.reference).name] if args.reference else [])])
    print(
        f"tuning {args.env_id}: study {study_name!r}, {args.trials} trials of "
        f"{args.budget} timesteps in this process, scored against {panel}"
    )
    try:
        study = tune.run_study(
            config, args.trials, storage, study_name, pruner, sampler_seed=args.sampler_seed
        )
    except ValueError as exc:  # this worker's settings differ from the study's
        raise CLIError(str(exc)) from None
    tune.summarize(study, run_dir)
    return 0


# -------------------------------------------------------------------------------- parser
def _add_match_options(parser: argparse.ArgumentParser, games_default: int) -> None:
    parser.add_argument(
        "--games",
        type=_positive_int,
        default=games_default,
        help=f"games to play (per pair for crossplay; default {games_default})",
    )
    parser.add_argument(
        "--seed",
        type=_non_negative_int,
        default=0,
        help="seed of the first game (game i uses seed + i)",
    )
    parser.add_argument(
        "--max-steps",
        type=_positive_int,
        default=None,
        help="episode length limit of the game (default: the game's own)",
    )
    parser.add_argument(
        "--game-kwargs",
        type=json_object,
        default=None,
        metavar="JSON",
        help="keyword arguments of the game, as the players' run had them where they change "
        "the observation, e.g. '{\"seat_symmetric_observation\": true}' (default: the paper's, "
        "or the ring's half turn where a snapshot player was trained with it)",
    )
    parser.add_argument(
        "--stochastic",
        action="store_true",
        help="snapshot players sample actions instead of playing the mean",
    )
    parser.add_argument("--no-progress-bar", action="store_true", help="hide the progress bar")


def build_parser() -> argparse.ArgumentParser:
    """The ``sb3-selfplay`` argument parser.

    :return: the parser; each subcommand sets ``func`` to its handler.
    """
    parser = argparse.ArgumentParser(
        prog=PROG, description="Competitive self-play for Stable-Baselines3 (Bansal et al. 2018)."
    )
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    envs = commands.add_parser(
        "envs",
        help="list the registered env ids and games",
        description="List the registered env ids with their sizes.",
    )
    envs.set_defaults(func=_cmd_envs)

    train = commands.add_parser(
        "train",
        help="self-play training of a pool of policies in a run directory",
        description="Self-play as in the paper: a pool of K policies per role (asymmetric games "
        "train both roles together), each playing frozen past versions of the pool "
        "drawn by delta; the exploration reward is annealed and the world "
        "randomization raised. Hyperparameters default to the preset in "
        "sb3_selfplay/presets.py (docs/hyperparameters.md). Checkpoints every few "
        "rollouts and on Ctrl-C; --resume continues. Ends with a table of each "
        "member's win/draw/loss against zero and random opponents.",
    )
    train.add_argument(
        "env_id",
        metavar="ENV_ID",
        type=_env_id,
        help="e.g. sb3_selfplay/SumoAnts-v0 (the namespace may be left out)",
    )
    train.add_argument(
        "--run-dir",
        required=True,
        metavar="DIR",
        help="run directory: store/, final/, checkpoints/, logs/, run.json",
    )
    train.add_argument(
        "--pool",
        type=_positive_int,
        default=1,
        metavar="K",
        help="policies per role (paper: 3); default 1",
    )
    train.add_argument(
        "--algo",
        choices=ALGOS,
        default="ppo",
        help="ppo (MLP policy) or recurrentppo (LSTM policy); default ppo",
    )
    train.add_argument(
        "--timesteps",
        type=_positive_int,
        default=1_000_000,
        help="timesteps per member (counted over the whole run); default 1e6",
    )
    train.add_argument(
        "--workers",
        type=_positive_int,
        default=1,
        metavar="W",
        help="processes sharing the run directory (members are split among "
        "them); default 1: members train round-robin in this process",
    )
    train.add_argument(
        "--resume", action="store_true", help="continue the run in --run-dir from its checkpoints"
    )
    preset_group = train.add_argument_group(
        "hyperparameters", "default: the preset for ENV_ID and --algo (sb3_selfplay.presets)"
    )
    preset_group.add_argument("--n-envs", type=_positive_int, default=None, help="envs per member")
    preset_group.add_argument(
        "--vec-env",
        choices=("dummy", "thread", "subproc"),
        default=None,
        help="run each member's envs in this process, in its threads (MuJoCo releases the GIL: "
        "one member on every core) or in subprocesses",
    )
    preset_group.add_argument(
        "--n-steps", type=_positive_int, default=None, help="rollout length per env"
    )
    preset_group.add_argument(
        "--batch-size", type=_int_at_least(2), default=None, help="minibatch size"
    )
    preset_group.add_argument(
        "--n-epochs",
        type=_positive_int,
        default=None,
        help="epochs per update (paper: 6 MLP, 3 LSTM)",
    )
    preset_group.add_argument("--learning-rate", type=_positive_float, default=None)
    preset_group.add_argument(
        "--learning-rate-final",
        type=_positive_float,
        default=None,
        help="lower the learning rate linearly to this over --learning-rate-timesteps of each "
        "policy's timesteps (default: a constant rate)",
    )
    preset_group.add_argument(
        "--learning-rate-timesteps",
        type=_positive_int,
        default=None,
        help="timesteps of that decay",
    )
    preset_group.add_argument(
        "--target-kl",
        type=_positive_float,
        default=None,
        help="stop an update's epochs once the KL to the rollout's policy passes 1.5 x this "
        "(SB3's target_kl; default: the preset's)",
    )
    preset_group.add_argument(
        "--norm-epsilon",
        type=_positive_float,
        default=None,
        help="VecNormalize's epsilon, a floor under each feature's variance "
        "(the preset's: SB3's 1e-8; Sumo Ants 0.01)",
    )
    preset_group.add_argument(
        "--gamma", type=_discount, default=None, help="discount in (0, 1] (paper: 0.995)"
    )
    preset_group.add_argument(
        "--width", type=_positive_int, default=None, help="hidden units (paper: 128)"
    )
    preset_group.add_argument(
        "--log-std-init",
        type=_log_std,
        default=None,
        help="initial log std of the Gaussian policy (SB3's default: 0)",
    )
    preset_group.add_argument(
        "--delta", type=_unit_float, default=None, help="opponent sampling threshold in [0, 1]"
    )
    preset_group.add_argument(
        "--anneal-timesteps",
        type=_positive_int,
        default=None,
        help="anneal the exploration reward's weight α from --alpha-start to --alpha-end over "
        "this many timesteps",
    )
    preset_group.add_argument(
        "--alpha-start", type=_unit_float, default=None, help="α at the start (paper: 1)"
    )
    preset_group.add_argument(
        "--alpha-end",
        type=_unit_float,
        default=None,
        help="α after the annealing, kept for the rest of the run (paper: 0)",
    )
    preset_group.add_argument(
        "--curriculum-timesteps",
        type=_non_negative_int,
        default=None,
        help="raise world randomization from 0 to 1 over this many "
        "timesteps (0: full randomization throughout)",
    )
    preset_group.add_argument(
        "--curriculum-delay-timesteps",
        type=_non_negative_int,
        default=None,
        help="hold world randomization at 0 this many timesteps before it rises over "
        "--curriculum-timesteps (the preset's: 0, it rises from the start; Sumo Ants 1M)",
    )
    preset_group.add_argument(
        "--opponent-mass-start",
        type=_positive_fraction,
        default=None,
        help="scale in (0, 1] of the opponent's masses at the start, rising to 1 over "
        "--curriculum-timesteps (a handicap; the preset's: 1, none; Sumo Ants 0.25)",
    )
    preset_group.add_argument(
        "--seats",
        choices=("shared", "separate"),
        default=None,
        help="symmetric games: one policy for both seats (shared) or one per seat (separate; "
        "the preset's choice for Run to Goal)",
    )
    preset_group.add_argument(
        "--self-match-envs",
        type=_int_at_least(0),
        default=None,
        metavar="S",
        help="of a member's --n-envs, this many (even) are seats of games it plays against "
        "itself, two samples a game step (needs --seats shared; not the paper's)",
    )
    preset_group.add_argument(
        "--self-match-start-timesteps",
        type=_int_at_least(0),
        default=None,
        metavar="T",
        help="the self-matches' seats play drawn opponents for T timesteps first (default 0)",
    )
    preset_group.add_argument(
        "--game-kwargs",
        type=json_object,
        default=None,
        metavar="JSON",
        help="keyword arguments of the game for every env, e.g. '{\"push_reward_weight\": 1}' "
        "(Sumo's optional shaping terms)",
    )
    preset_group.add_argument(
        "--fixed-opponents",
        type=json_object,
        default=None,
        metavar="JSON",
        help="built-in players mixed into the opponent draw, name -> share of episodes, e.g. "
        "'{\"zero\": 0.1}' (the preset's: none, the paper's sampling of the history; Sumo "
        "Ants '{\"zero\": 0.25}')",
    )
    preset_group.add_argument(
        "--fixed-opponents-start",
        type=json_object,
        default=None,
        metavar="JSON",
        help="an opponent curriculum: the mix of built-in players at the start, e.g. "
        "'{\"zero\": 1.0}', moving to --fixed-opponents over --fixed-opponents-timesteps "
        "(the preset's: none, --fixed-opponents from the start; Sumo Ants '{\"zero\": 1}')",
    )
    preset_group.add_argument(
        "--fixed-opponents-timesteps",
        type=_non_negative_int,
        default=None,
        help="timesteps over which the mix moves from --fixed-opponents-start to --fixed-opponents",
    )
    preset_group.add_argument(
        "--fixed-opponents-delay-timesteps",
        type=_non_negative_int,
        default=None,
        help="timesteps the mix holds at --fixed-opponents-start before it moves (Sumo Ants: 1M)",
    )
    preset_group.add_argument(
        "--snapshot-every",
        type=_positive_int,
        default=None,
        help="rollouts between snapshots (paper: 1)",
    )
    train.add_argument(
        "--checkpoint-every",
        type=_positive_int,
        default=10,
        help="rollouts of a member between its checkpoints; default 10",
    )
    train.add_argument(
        "--eval-games",
        type=_positive_int,
        default=20,
        help="games against each of zero and random in the final table",
    )
    train.add_argument(
        "--max-steps",
        type=_positive_int,
        default=None,
        help="episode length limit of the game (default: the game's own)",
    )
    train.add_argument("--seed", type=_non_negative_int, default=0)
    train.add_argument(
        "--device", type=_torch_device, default="cpu", help="torch device; default cpu"
    )
    train.add_argument(
        "--torch-threads",
        type=_positive_int,
        default=1,
        help="torch CPU threads (small networks: 1 is usually fastest)",
    )
    train.add_argument(
        "--tensorboard-log", default=None, metavar="DIR", help="TensorBoard log directory"
    )
    train.add_argument(
        "--save",
        default=None,
        metavar="DIR",
        help="also save each member as an SB3 model (.zip) with its "
        "VecNormalize statistics in this folder",
    )
    train.add_argument("--no-progress-bar", action="store_true", help="hide the progress bar")
    train.add_argument("--verbose", type=int, default=0, choices=(0, 1, 2))
    train.set_defaults(func=_cmd_train)

    evaluate = commands.add_parser(
        "evaluate",
        help="play N games between two players",
        description="Play N games between two players; print wins, draws and losses of A "
        "with a 95%% Wilson interval. A player is random, zero, a snapshot file or "
        "ref:PATH (a released reference agent).",
    )
    evaluate.add_argument("game", metavar="GAME", type=_game, help=f"one of: {', '.join(GAMES)}")
    evaluate.add_argument("player_a", metavar="PLAYER_A")
    evaluate.add_argument("player_b", metavar="PLAYER_B")
    evaluate.add_argument(
        "--seat-a",
        type=_seat_a,
        default=None,
        help="A's seat: 0, 1 or alternate (default in symmetric games; "
        "asymmetric games need 0 or 1)",
    )
    _add_match_options(evaluate, games_default=100)
    evaluate.set_defaults(func=_cmd_evaluate)

    crossplay = commands.add_parser(
        "crossplay",
        help="cross-play matrix and Elo ratings among players",
        description="Every pair of players plays N games; print the win-rate matrix and Elo "
        "ratings, optionally save a heatmap.",
    )
    crossplay.add_argument("game", metavar="GAME", type=_game, help=f"one of: {', '.join(GAMES)}")
    crossplay.add_argument("players", metavar="PLAYER", nargs="+")
    crossplay.add_argument(
        "--plot", default=None, metavar="PNG", help="save the win-rate heatmap to this PNG file"
    )
    _add_match_options(crossplay, games_default=20)
    crossplay.set_defaults(func=_cmd_crossplay)

    tune_cmd = commands.add_parser(
        "tune",
        help="hyperparameter search (Optuna) scored against fixed players",
        description="An Optuna study of self-play PPO settings: each trial trains by self-play "
        "and is scored by its win rate against zero, random and (--reference) the "
        "released agent; bad trials are pruned. Prints the best trial's train "
        "command and saves optimization_history.png and param_importances.png.",
    )
    tune_cmd.add_argument(
        "env_id",
        metavar="ENV_ID",
        type=_env_id,
        help="e.g. sb3_selfplay/SumoAnts-v0 (the namespace may be left out)",
    )
    tune_cmd.add_argument(
        "--trials",
        type=_positive_int,
        default=20,
        help="trials this process runs (several workers add up); default 20",
    )
    tune_cmd.add_argument(
        "--budget",
        type=_positive_int,
        default=200_000,
        help="timesteps per trial, all pool members together; default 200000",
    )
    tune_cmd.add_argument(
        "--run-dir",
        default="runs/tune",
        help="trial folders, default SQLite study and plots; default runs/tune",
    )
    tune_cmd.add_argument(
        "--storage",
        default=None,
        help="default: sqlite file RUN_DIR/study.db; postgresql://USER@HOST:"
        "PORT/DB for several machines; journal:PATH or PATH.log for "
        "Optuna's journal file (shared filesystem)",
    )
    tune_cmd.add_argument(
        "--study-name", default=None, help="study name in the storage; default tune-<EnvId>"
    )
    tune_cmd.add_argument(
        "--reference",
        default=None,
        metavar="PATH",
        help="released agent parameter file to add to the panel",
    )
    tune_cmd.add_argument("--algo", choices=ALGOS, default="ppo")
    tune_cmd.add_argument(
        "--reports",
        type=_positive_int,
        default=4,
        help="evaluations per trial (intermediate values for the pruner)",
    )
    tune_cmd.add_argument(
        "--games",
        type=_positive_int,
        default=20,
        help="games against each panel player per evaluation; default 20",
    )
    tune_cmd.add_argument(
        "--pruner", default="median", help="median (default), halving, threshold:WIN_RATE or none"
    )
    tune_cmd.add_argument(
        "--max-pool",
        type=_positive_int,
        default=3,
        help="largest pool size to try (1: no pools); default 3",
    )
    tune_cmd.add_argument(
        "--n-envs",
        type=_positive_int,
        default=None,
        help="parallel envs per member (default: the preset's)",
    )
    tune_cmd.add_argument(
        "--max-steps",
        type=_positive_int,
        default=None,
        help="episode length limit (smoke tests; default: the game's own)",
    )
    tune_cmd.add_argument(
        "--seed", type=_non_negative_int, default=0, help="trial N trains with seed + N"
    )
    tune_cmd.add_argument(
        "--sampler-seed",
        type=_non_negative_int,
        default=None,
        help="seed of the TPE sampler (give each worker its own)",
    )
    tune_cmd.set_defaults(func=_cmd_tune)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line.

    :param argv: arguments without the program name; default ``sys.argv[1:]``.
    :return: the exit status: 0 on success, 2 for bad input (usage errors, unknown env ids or
        games, missing or corrupt snapshot or reference files).
    """
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2)
        return exc.code if isinstance(exc.code, int) else 2
    handler: Callable[[argparse.Namespace], int] = args.func
    try:
        return handler(args)
    except (CLIError, SnapshotError, ReferenceFormatError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except FileNotFoundError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
