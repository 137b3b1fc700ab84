"""Command line interface: ``sb3-selfplay {envs,train,evaluate,crossplay}``.

Examples::

    sb3-selfplay envs
    sb3-selfplay train sb3_selfplay/SumoAnts-v0 --timesteps 200000 --snapshot-dir runs/sumo
    sb3-selfplay evaluate sumo-ants runs/sumo/final/v00000001.safetensors random --games 100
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
import math
import shutil
import sys
import tempfile
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from .envs import GAMES, TwoPlayerGame
from .evaluate import CrossPlayResult, cross_play, play_match, plot_cross_play
from .opponents import OPPONENT_KINDS
from .reference import REFERENCE_GAMES, ZOO_FILES, ReferenceFormatError, load_reference_agent
from .store import Snapshot, SnapshotError, load_snapshot
from .view import ENV_IDS

__all__ = ["CLIError", "build_parser", "main"]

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
        raise argparse.ArgumentTypeError(
            f"unknown game {value!r}; valid games: {', '.join(GAMES)}"
        )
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
        number = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {value!r}") from None
    if not 0.0 <= number <= 1.0:
        raise argparse.ArgumentTypeError(f"must be in [0, 1], got {number}")
    return number


def _positive_float(value: str) -> float:
    """Parse a finite float > 0 (``--learning-rate``)."""
    try:
        number = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {value!r}") from None
    if not math.isfinite(number) or number <= 0.0:
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {value}")
    return number


def _discount(value: str) -> float:
    """Parse a discount factor in (0, 1] (``--gamma``)."""
    try:
        number = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {value!r}") from None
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


def _learner_seat(value: str) -> int | str:
    """Parse ``--seat`` of ``train``: ``0``, ``1`` or ``random``."""
    if value in ("0", "1"):
        return int(value)
    if value == "random":
        return value
    raise argparse.ArgumentTypeError(f"expected 0, 1 or random, got {value!r}")


# ------------------------------------------------------------------------------- players
def _build_game(game: str, max_steps: int | None) -> TwoPlayerGame:
    """Build a game by name, with an optional episode length limit."""
    cls, fixed = GAMES[game]
    kwargs: dict[str, Any] = dict(fixed)
    if max_steps is not None:
        kwargs["max_steps"] = max_steps
    return cls(**kwargs)


def _game_kwargs(max_steps: int | None) -> dict[str, Any]:
    return {} if max_steps is None else {"max_steps": max_steps}


def _load_player(spec: str, game: str, seat: int | None) -> Any:
    """Turn a command-line player into something :func:`~sb3_selfplay.evaluate.play_match`
    accepts.

    :param spec: ``"random"``, ``"zero"``, a snapshot file or ``"ref:PATH"``.
    :param game: the game the player will play.
    :param seat: the seat it will take (``None``: either seat).
    :return: the spec itself (``random``, ``zero``), a loaded
        :class:`~sb3_selfplay.store.Snapshot`, or a reference player.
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
            print(f"warning: {path.name} was released for {trained_for[0]}, not {game}",
                  file=sys.stderr)
        elif seat is not None and trained_for[1] is not None and trained_for[1] != seat:
            print(f"warning: {path.name} was trained for seat {trained_for[1]}, "
                  f"here it plays seat {seat}", file=sys.stderr)
        return load_reference_agent(path, game, seat)
    path = Path(spec)
    if path.is_dir():
        raise CLIError(f"player {spec!r} is a directory; pass one snapshot file, "
                       f"e.g. {path / 'main' / 'v00000001.safetensors'}")
    if not path.is_file():
        raise CLIError(f"player {spec!r}: no such snapshot file (a player is one of "
                       f"{', '.join(OPPONENT_KINDS)}, a snapshot file, or {REF_PREFIX}PATH "
                       "for a reference agent)")
    return load_snapshot(path)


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
    roles = GAMES[game][0].roles
    symmetric = roles == ("agent0", "agent1")
    if seat_a is None:
        seat_a = "alternate" if symmetric else None
    if seat_a is None or (seat_a == "alternate" and not symmetric):
        raise CLIError(f"{game} is asymmetric: pass --seat-a 0 (A plays the {roles[0]}) or "
                       f"--seat-a 1 (A plays the {roles[1]})")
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
        rows.append((NAMESPACE + env_id, spec.game, learner, str(obs),
                     f"{space.shape[0]} in [-{bound}, {bound}]"))
    header = ("id", "game", "learner", "obs", "action")
    _print_table(header, rows)
    print()
    print("games (for evaluate and crossplay):")
    for name in GAMES:
        game = built(name)
        roles = " vs ".join(game.roles) if game.roles != ("agent0", "agent1") else "symmetric"
        print(f"  {name} ({roles})")
    for game in games.values():
        game.close()
    return 0


def _print_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> None:
    widths = [max(len(str(row[i])) for row in (header, *rows)) for i in range(len(header))]
    for row in (header, *rows):
        print("  ".join(str(cell).ljust(width) for cell, width in zip(row, widths, strict=True))
              .rstrip())


def _probe_writable_dir(directory: Path, option: str) -> None:
    """Create ``directory`` (with parents) and check a file can be written in it.

    :raises CLIError: naming the option and the reason
    """
    try:
        directory.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=directory):
            pass
    except OSError as exc:
        raise CLIError(f"{option}: cannot write in {str(directory)!r} "
                       f"({exc.strerror or exc})") from None


def _validate_train_args(args: argparse.Namespace) -> None:
    """Checks of ``train``'s arguments that argparse types cannot make alone; run before any
    work starts, so a bad value costs nothing (not a crash after hours of training).

    :param args: the parsed ``train`` arguments
    :raises CLIError: for the first bad value
    """
    rollout = args.n_steps * args.n_envs
    if args.batch_size is not None and args.batch_size > rollout:
        raise CLIError(f"--batch-size {args.batch_size} exceeds the rollout size "
                       f"(--n-steps {args.n_steps} x --n-envs {args.n_envs} = {rollout})")
    if args.batch_size is None and rollout < 2:
        raise CLIError("the rollout (--n-steps x --n-envs) must hold at least 2 steps")
    snapshot_dir = Path(args.snapshot_dir)
    if snapshot_dir.exists() and not snapshot_dir.is_dir():
        raise CLIError(f"--snapshot-dir {str(snapshot_dir)!r} exists and is not a directory")
    _probe_writable_dir(snapshot_dir, "--snapshot-dir")
    if args.save:
        save = Path(args.save)
        if save.is_dir():
            raise CLIError(f"--save {args.save!r} is a directory; give a file name")
        _probe_writable_dir(save.parent, "--save")


def _cmd_train(args: argparse.Namespace) -> int:
    """``train``: self-play PPO / RecurrentPPO on a registered id; saves a final snapshot."""
    _validate_train_args(args)
    import torch
    from sb3_contrib import RecurrentPPO
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize
    from tqdm import TqdmExperimentalWarning

    from .callbacks import SelfPlayCallback
    from .policies import lstm_policy_kwargs, mlp_policy_kwargs
    from .store import SnapshotStore
    from .vec import WORKER_ERRORS, FailureRecorder, close_vec_env, worker_failure_message

    if args.tensorboard_log and importlib.util.find_spec("tensorboard") is None:
        raise CLIError("--tensorboard-log needs the tensorboard package (pip install tensorboard)")
    snapshot_dir = Path(args.snapshot_dir)
    if snapshot_dir.exists() and not snapshot_dir.is_dir():
        raise CLIError(f"--snapshot-dir {str(snapshot_dir)!r} exists and is not a directory")
    spec = ENV_IDS[args.env_id[len(NAMESPACE) :]]
    env_kwargs: dict[str, Any] = {"delta": args.delta}
    if spec.role is None:
        env_kwargs["seat"] = args.seat
    elif args.seat != "random":
        raise CLIError(f"{args.env_id} fixes the learner's role ({spec.role}); drop --seat")
    if args.max_steps is not None:
        env_kwargs["max_steps"] = args.max_steps
    rollout = args.n_steps * args.n_envs
    batch_size = args.batch_size or min(1024, rollout)
    if batch_size > rollout:
        raise CLIError(f"--batch-size {batch_size} exceeds the rollout size "
                       f"(--n-steps {args.n_steps} x --n-envs {args.n_envs} = {rollout})")

    torch.set_num_threads(max(1, int(args.torch_threads)))
    report_dir = tempfile.mkdtemp(prefix="sb3-selfplay-workers-")
    venv = make_vec_env("sb3_selfplay:" + args.env_id, n_envs=args.n_envs, seed=args.seed,
                        vec_env_cls=SubprocVecEnv if args.n_envs > 1 else DummyVecEnv,
                        env_kwargs=env_kwargs, wrapper_class=FailureRecorder,
                        wrapper_kwargs={"directory": report_dir})
    venv = VecNormalize(venv, norm_obs=True, norm_reward=True, clip_obs=10.0, gamma=args.gamma)
    try:
        common = dict(n_steps=args.n_steps, batch_size=batch_size, n_epochs=args.n_epochs,
                      learning_rate=args.learning_rate, gamma=args.gamma, gae_lambda=0.95,
                      clip_range=0.2, ent_coef=0.0, seed=args.seed, device=args.device,
                      tensorboard_log=args.tensorboard_log, verbose=args.verbose)
        model: Any
        if args.algo == "ppo":
            model = PPO("MlpPolicy", venv, policy_kwargs=mlp_policy_kwargs(), **common)
        else:
            model = RecurrentPPO("MlpLstmPolicy", venv, policy_kwargs=lstm_policy_kwargs(),
                                 **common)
        callback = SelfPlayCallback(str(snapshot_dir), anneal_timesteps=args.anneal_timesteps,
                                    curriculum_timesteps=args.curriculum_timesteps,
                                    delta=args.delta, verbose=args.verbose)
        with warnings.catch_warnings():  # SB3's bar is tqdm.rich, which warns it is "alpha"
            warnings.filterwarnings("ignore", category=TqdmExperimentalWarning)
            model.learn(args.timesteps, callback=callback,
                        progress_bar=not args.no_progress_bar,
                        tb_log_name=f"{args.algo}_{args.env_id[len(NAMESPACE):]}")
        store = SnapshotStore(snapshot_dir)
        final = store.save_model(model, vec_normalize=venv, name="final")
        versions = store.versions("main")
        outcomes = callback.outcomes.totals
        episodes = sum(outcomes.values())
        print(f"trained {args.algo} on {args.env_id} for {model.num_timesteps} timesteps; "
              f"{len(versions)} snapshots in {snapshot_dir / 'main'}")
        if episodes:
            print(f"training episodes: {episodes} ({outcomes['win']} won, {outcomes['draw']} "
                  f"drawn, {outcomes['loss']} lost against past selves)")
        if args.save:
            save = Path(args.save)
            save = save if save.suffix else save.with_suffix(".zip")
            save.parent.mkdir(parents=True, exist_ok=True)
            model.save(save)
            stats = save.with_name(save.stem + "_vecnormalize.pkl")
            venv.save(str(stats))
            print(f"model saved to {save} (VecNormalize statistics: {stats})")
        print(f"final snapshot: {final.path}")
    except WORKER_ERRORS as exc:  # a SubprocVecEnv worker died: name its cause, do not hang
        raise CLIError(worker_failure_message(report_dir, exc)) from None
    finally:
        close_vec_env(venv)
        shutil.rmtree(report_dir, ignore_errors=True)
    return 0


def _cmd_evaluate(args: argparse.Namespace) -> int:
    """``evaluate``: play N games between two players and print the outcome counts."""
    seat_a = _check_symmetric(args.game, args.seat_a)
    seat_b = None if seat_a == "alternate" else 1 - int(seat_a)
    player_a = _load_player(args.player_a, args.game, None if seat_b is None else int(seat_a))
    player_b = _load_player(args.player_b, args.game, seat_b)
    label_a, label_b = _unique([_label(args.player_a, player_a), _label(args.player_b, player_b)])
    try:
        result = play_match(args.game, player_a, player_b, n_games=args.games, seat_a=seat_a,
                            seed=args.seed, deterministic=not args.stochastic,
                            game_kwargs=_game_kwargs(args.max_steps),
                            progress=not args.no_progress_bar)
    except ValueError as exc:  # a snapshot or reference player that does not fit the game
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
    if args.plot and Path(args.plot).parent != Path("") and not Path(args.plot).parent.is_dir():
        raise CLIError(f"--plot: directory {str(Path(args.plot).parent)!r} does not exist")
    if args.plot and Path(args.plot).suffix:  # checked before any game is played
        from matplotlib.backend_bases import FigureCanvasBase

        formats = FigureCanvasBase.get_supported_filetypes()
        if Path(args.plot).suffix[1:].lower() not in formats:
            raise CLIError(f"--plot: cannot save a {Path(args.plot).suffix!r} image; use one of "
                           f"{', '.join('.' + name for name in sorted(formats))}")
    loaded = [_load_player(spec, args.game, None) for spec in args.players]
    names = _unique([_label(spec, player) for spec, player in zip(args.players, loaded,
                                                                    strict=True)])
    try:
        result = cross_play(args.game, dict(zip(names, loaded, strict=True)),
                            n_games=args.games, seed=args.seed,
                            deterministic=not args.stochastic,
                            game_kwargs=_game_kwargs(args.max_steps),
                            progress=not args.no_progress_bar)
    except ValueError as exc:
        raise CLIError(str(exc)) from exc
    symmetric = GAMES[args.game][0].roles == ("agent0", "agent1")
    roles = GAMES[args.game][0].roles
    how = ("seats alternate" if symmetric
           else f"rows play the {roles[0]}, columns the {roles[1]}")
    print(f"cross-play in {args.game}, {args.games} games per pair ({how}); "
          "win rate of row vs column:")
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


# -------------------------------------------------------------------------------- parser
def _add_match_options(parser: argparse.ArgumentParser, games_default: int) -> None:
    parser.add_argument("--games", type=_positive_int, default=games_default,
                        help=f"games to play (per pair for crossplay; default {games_default})")
    parser.add_argument("--seed", type=_non_negative_int, default=0,
                        help="seed of the first game (game i uses seed + i)")
    parser.add_argument("--max-steps", type=_positive_int, default=None,
                        help="episode length limit of the game (default: the game's own)")
    parser.add_argument("--stochastic", action="store_true",
                        help="snapshot players sample actions instead of playing the mean")
    parser.add_argument("--no-progress-bar", action="store_true", help="hide the progress bar")


def build_parser() -> argparse.ArgumentParser:
    """The ``sb3-selfplay`` argument parser.

    :return: the parser; each subcommand sets ``func`` to its handler.
    """
    parser = argparse.ArgumentParser(
        prog=PROG, description="Competitive self-play for Stable-Baselines3 (Bansal et al. 2018)."
    )
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    envs = commands.add_parser("envs", help="list the registered env ids and games",
                               description="List the registered env ids with their sizes.")
    envs.set_defaults(func=_cmd_envs)

    train = commands.add_parser(
        "train", help="self-play training on a registered env id",
        description="Self-play PPO/RecurrentPPO with the paper's policies, VecNormalize and "
                    "SelfPlayCallback; saves a final snapshot (store name 'final').")
    train.add_argument("env_id", metavar="ENV_ID", type=_env_id,
                       help="e.g. sb3_selfplay/SumoAnts-v0 (the namespace may be left out)")
    train.add_argument("--timesteps", type=_positive_int, required=True,
                       help="total environment steps")
    train.add_argument("--snapshot-dir", required=True, help="snapshot store directory")
    train.add_argument("--algo", choices=ALGOS, default="ppo",
                       help="ppo (MLP policy) or recurrentppo (LSTM policy); default ppo")
    train.add_argument("--n-envs", type=_positive_int, default=2,
                       help="parallel envs (subprocesses when > 1); default 2")
    train.add_argument("--n-steps", type=_positive_int, default=2048,
                       help="rollout length per env; default 2048")
    train.add_argument("--batch-size", type=_int_at_least(2), default=None,
                       help="minibatch size; default min(1024, n_steps * n_envs)")
    train.add_argument("--n-epochs", type=_positive_int, default=6,
                       help="epochs per update (paper: 6)")
    train.add_argument("--learning-rate", type=_positive_float, default=3e-4,
                       help="default 3e-4")
    train.add_argument("--gamma", type=_discount, default=0.995,
                       help="discount in (0, 1] (paper: 0.995)")
    train.add_argument("--delta", type=_unit_float, default=0.5,
                       help="opponent sampling threshold in [0, 1]; default 0.5")
    train.add_argument("--seat", type=_learner_seat, default="random",
                       help="learner's seat in symmetric games: 0, 1 or random (default)")
    train.add_argument("--anneal-timesteps", type=_positive_int, default=None,
                       help="anneal the exploration reward to 0 over this many timesteps "
                            "(default: 500 rollouts, as in the paper)")
    train.add_argument("--curriculum-timesteps", type=_non_negative_int, default=None,
                       help="raise world randomization from 0 to 1 over this many timesteps "
                            "(default: full randomization throughout)")
    train.add_argument("--max-steps", type=_positive_int, default=None,
                       help="episode length limit of the game (default: the game's own)")
    train.add_argument("--seed", type=_non_negative_int, default=0)
    train.add_argument("--device", type=_torch_device, default="cpu",
                       help="torch device; default cpu")
    train.add_argument("--torch-threads", type=_positive_int, default=1,
                       help="torch CPU threads (small networks: 1 is usually fastest)")
    train.add_argument("--tensorboard-log", default=None, metavar="DIR",
                       help="TensorBoard log directory")
    train.add_argument("--save", default=None, metavar="PATH",
                       help="also save the SB3 model (.zip) and its VecNormalize statistics")
    train.add_argument("--no-progress-bar", action="store_true", help="hide the progress bar")
    train.add_argument("--verbose", type=int, default=0, choices=(0, 1, 2))
    train.set_defaults(func=_cmd_train)

    evaluate = commands.add_parser(
        "evaluate", help="play N games between two players",
        description="Play N games between two players; print wins, draws and losses of A "
                    "with a 95%% Wilson interval. A player is random, zero, a snapshot file or "
                    "ref:PATH (a released reference agent).")
    evaluate.add_argument("game", metavar="GAME", type=_game,
                          help=f"one of: {', '.join(GAMES)}")
    evaluate.add_argument("player_a", metavar="PLAYER_A")
    evaluate.add_argument("player_b", metavar="PLAYER_B")
    evaluate.add_argument("--seat-a", type=_seat_a, default=None,
                          help="A's seat: 0, 1 or alternate (default in symmetric games; "
                               "asymmetric games need 0 or 1)")
    _add_match_options(evaluate, games_default=100)
    evaluate.set_defaults(func=_cmd_evaluate)

    crossplay = commands.add_parser(
        "crossplay", help="cross-play matrix and Elo ratings among players",
        description="Every pair of players plays N games; print the win-rate matrix and Elo "
                    "ratings, optionally save a heatmap.")
    crossplay.add_argument("game", metavar="GAME", type=_game, help=f"one of: {', '.join(GAMES)}")
    crossplay.add_argument("players", metavar="PLAYER", nargs="+")
    crossplay.add_argument("--plot", default=None, metavar="PNG",
                           help="save the win-rate heatmap to this PNG file")
    _add_match_options(crossplay, games_default=20)
    crossplay.set_defaults(func=_cmd_crossplay)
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
