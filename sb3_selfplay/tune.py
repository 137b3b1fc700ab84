"""Hyperparameter search for self-play with Optuna: ``sb3-selfplay tune ENV_ID``.

Training reward says little in self-play (the opponent improves with the learner), so every
trial is scored against players that stay fixed: the *panel* (``zero``, ``random`` and, when
given, the paper's released agent for the game). Each trial trains by self-play with
:class:`~sb3_selfplay.trainer.SelfPlayTrainer` in ``reports`` chunks; after each chunk the
learner's newest snapshot plays the panel and the mean win rate is reported to Optuna as an
intermediate value, so a pruner (median by default) stops trials that fall behind.

Storage (``--storage``): by default a SQLite file ``study.db`` in the run directory; an RDB URL
(``postgresql://user@host:5432/db``, ``mysql+pymysql://...``, ``sqlite:///path.db``) lets
processes on several machines work on one study; ``journal:PATH`` or a path ending in ``.log``
is Optuna's journal file storage (for a shared filesystem, no database server).

The search space (:func:`sample_params`) covers PPO (learning rate, rollout length, minibatch
size, epochs, network width) and self-play (delta, annealing length, snapshot interval, pool
size). One trial costs ``budget`` environment steps in total: a pool of K members trains each
member for ``budget // K`` steps (``budget // 2K`` in asymmetric games, where both roles train),
so pools compete at equal cost.
"""

from __future__ import annotations

import math
import os
import shlex
import socket
import sys
import warnings
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import optuna

from .view import ENV_IDS

__all__ = [
    "PANEL",
    "SPACE",
    "StorageError",
    "TrialParams",
    "TuneConfig",
    "SelfPlayObjective",
    "make_pruner",
    "make_storage",
    "run_study",
    "sample_params",
    "summarize",
]

NAMESPACE = "sb3_selfplay/"
PANEL = ("zero", "random")
"""The fixed players every trial is scored against (the reference agent is added with
``reference``)."""

#: ranges of the search space (see :func:`sample_params`)
SPACE: dict[str, Any] = {
    "learning_rate": (3e-5, 3e-3),  # log-uniform
    "n_steps_pow": (6, 11),  # rollout length per env: 64 .. 2048, capped by the budget
    "batch_size_pow": (6, 10),  # minibatch 64 .. 1024, capped by the rollout size
    "n_epochs": (3, 10),
    "width": (64, 128, 256),  # hidden units of the 2-layer nets (LSTM size for recurrentppo)
    "delta": (0.0, 1.0),  # opponent sampling threshold (paper: 0, 0.5, 1)
    "anneal_fraction": (0.1, 1.0),  # exploration reward annealed over this part of the budget
    "snapshot_every": (1, 8),  # rollouts between snapshots (paper: 1)
}
MIN_BATCH = 2 ** SPACE["batch_size_pow"][0]


class StorageError(ValueError):
    """A ``--storage`` value that names no storage Optuna can open."""


# ----------------------------------------------------------------------------- parameters
@dataclass(frozen=True)
class TrialParams:
    """One point of the search space, in the trainer's terms.

    :param learning_rate: Adam step size.
    :param n_steps: rollout length per env.
    :param batch_size: minibatch size (divides ``n_steps * n_envs``, at least 64).
    :param n_epochs: epochs per update.
    :param width: hidden units of the policy and value nets (or the LSTM).
    :param delta: opponent sampling threshold.
    :param anneal_timesteps: timesteps over which the exploration reward goes to 0.
    :param snapshot_every: rollouts between snapshots.
    :param pool: members in the pool (ensemble).
    """

    learning_rate: float
    n_steps: int
    batch_size: int
    n_epochs: int
    width: int
    delta: float
    anneal_timesteps: int
    snapshot_every: int
    pool: int = 1

    def hyperparams(self) -> dict[str, Any]:
        """The trainer's hyperparameter overrides (preset keys)."""
        values = asdict(self)
        del values["pool"]
        return values

    def train_command(
        self,
        env_id: str,
        run_dir: str | Path,
        timesteps: int,
        algo: str = "ppo",
        seed: int = 0,
        max_steps: int | None = None,
        n_envs: int | None = None,
    ) -> str:
        """The ``sb3-selfplay train`` command line that trains with these settings.

        :param env_id: the env id.
        :param run_dir: the run directory of the new run.
        :param timesteps: timesteps per member.
        :param algo: ``ppo`` or ``recurrentppo``.
        :param seed: the seed.
        :param max_steps: episode length limit, if the study used one.
        :param n_envs: parallel envs per member, if the study set them.
        """
        args = [
            "sb3-selfplay",
            "train",
            env_id,
            "--run-dir",
            str(run_dir),
            "--pool",
            str(self.pool),
            "--algo",
            algo,
            "--timesteps",
            str(timesteps),
            "--n-steps",
            str(self.n_steps),
            "--batch-size",
            str(self.batch_size),
            "--n-epochs",
            str(self.n_epochs),
            "--learning-rate",
            f"{self.learning_rate:.3g}",
            "--width",
            str(self.width),
            "--delta",
            f"{self.delta:.3g}",
            "--anneal-timesteps",
            str(self.anneal_timesteps),
            "--snapshot-every",
            str(self.snapshot_every),
            "--seed",
            str(seed),
        ]
        if n_envs is not None:
            args += ["--n-envs", str(n_envs)]
        if max_steps is not None:
            args += ["--max-steps", str(max_steps)]
        return shlex.join(args)


def n_steps_range(budget: int, n_envs: int) -> tuple[int, int]:
    """Powers of two allowed for the rollout length: at least two rollouts fit the budget.

    :param budget: timesteps per member.
    :param n_envs: parallel envs per member.
    :return: ``(low, high)`` exponents (``high == low`` when the budget is that small).
    """
    low, high = SPACE["n_steps_pow"]
    fit = int(math.floor(math.log2(max(budget // (2 * n_envs), 1))))
    # tiny budgets (tests, smoke runs): rollouts of the smallest allowed size
    return low, max(min(high, fit), low)


def sample_params(
    trial: optuna.Trial, budget: int, n_envs: int = 1, max_pool: int = 1
) -> TrialParams:
    """Sample one point of the self-play search space.

    The rollout length is capped so that a member trains for at least two rollouts within
    its budget; the minibatch is a power of two of at least 64 that divides the rollout
    (``n_steps * n_envs``). Parameter names in the study: ``learning_rate``, ``n_steps_pow``,
    ``batch_size_pow``, ``n_epochs``, ``width``, ``delta``, ``anneal_fraction``,
    ``snapshot_every``, ``pool``.

    :param trial: the Optuna trial.
    :param budget: timesteps per trial (all members together).
    :param n_envs: parallel envs per member.
    :param max_pool: the largest pool to try (1: no pools).
    :return: the sampled settings.
    """
    pool = trial.suggest_int("pool", 1, max_pool) if max_pool > 1 else 1
    per_member = max(budget // pool, 1)
    low, high = n_steps_range(budget // max_pool if max_pool > 1 else budget, n_envs)
    n_steps = 2 ** trial.suggest_int("n_steps_pow", low, high)
    rollout = n_steps * n_envs
    batch_size = min(2 ** trial.suggest_int("batch_size_pow", *SPACE["batch_size_pow"]), rollout)
    params = TrialParams(
        learning_rate=trial.suggest_float("learning_rate", *SPACE["learning_rate"], log=True),
        n_steps=n_steps,
        batch_size=batch_size,
        n_epochs=trial.suggest_int("n_epochs", *SPACE["n_epochs"]),
        width=trial.suggest_categorical("width", list(SPACE["width"])),
        delta=trial.suggest_float("delta", *SPACE["delta"]),
        anneal_timesteps=max(
            1, int(per_member * trial.suggest_float("anneal_fraction", *SPACE["anneal_fraction"]))
        ),
        snapshot_every=trial.suggest_int("snapshot_every", *SPACE["snapshot_every"], log=True),
        pool=pool,
    )
    trial.set_user_attr("n_steps", params.n_steps)
    trial.set_user_attr("batch_size", params.batch_size)
    trial.set_user_attr("anneal_timesteps", params.anneal_timesteps)
    return params


# ------------------------------------------------------------------------ storage, pruner
def make_storage(spec: str | None, run_dir: str | Path) -> str | optuna.storages.BaseStorage:
    """Open the study storage named by ``--storage``.

    :param spec: ``None`` (SQLite file ``study.db`` in ``run_dir``), an RDB URL
        (``postgresql://``, ``mysql://``, ``sqlite:///``), ``journal:PATH`` or a ``.log`` path
        (Optuna's journal file storage).
    :param run_dir: the run directory.
    :return: a storage object for :func:`optuna.create_study`.
    :raises StorageError: for a value that names no storage, or a missing database driver.
    """
    if spec is None:
        path = Path(run_dir) / "study.db"
        path.parent.mkdir(parents=True, exist_ok=True)
        return optuna.storages.RDBStorage(f"sqlite:///{path.resolve()}")
    if spec.startswith("journal:") or spec.endswith(".log"):
        path = Path(spec[len("journal:") :] if spec.startswith("journal:") else spec)
        if not str(path):
            raise StorageError("journal storage needs a file path: --storage journal:PATH")
        path.parent.mkdir(parents=True, exist_ok=True)
        from optuna.storages.journal import JournalFileBackend

        return optuna.storages.JournalStorage(JournalFileBackend(str(path)))
    scheme = spec.split("://", 1)[0] if "://" in spec else ""
    dialect = scheme.split("+", 1)[0]
    if dialect not in ("postgresql", "postgres", "mysql", "sqlite"):
        raise StorageError(
            f"unknown storage {spec!r}: expected postgresql://USER@HOST:PORT/DB, "
            "mysql://..., sqlite:///FILE.db, journal:PATH or a FILE.log path"
        )
    if dialect == "postgres":
        spec = "postgresql" + spec[len("postgres") :]
    if spec.startswith("postgresql://"):
        spec = spec.replace("postgresql://", f"postgresql+{_postgres_driver(spec)}://", 1)
    kwargs: dict[str, Any] = {}
    if dialect != "sqlite":
        # a worker that dies keeps no trial RUNNING forever: its trial is marked FAILED
        kwargs = dict(
            heartbeat_interval=60, grace_period=180, engine_kwargs={"pool_pre_ping": True}
        )
    try:
        return _open_rdb(spec, kwargs)
    except ImportError as exc:
        raise StorageError(f"storage {spec!r}: missing database driver ({exc})") from None
    except Exception as exc:  # sqlalchemy.exc.OperationalError, ArgumentError, ...
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise StorageError(f"cannot open storage {spec!r}: {first}") from None


def _open_rdb(url: str, kwargs: dict[str, Any], attempts: int = 3) -> optuna.storages.RDBStorage:
    """Open an RDB storage. Workers that start together on a fresh database race to create
    Optuna's tables; the loser sees a unique-key violation, and on the next attempt the tables
    exist."""
    from sqlalchemy.exc import IntegrityError, ProgrammingError

    for attempt in range(attempts):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
                return optuna.storages.RDBStorage(url, **kwargs)
        except (IntegrityError, ProgrammingError):
            if attempt == attempts - 1:
                raise
    raise AssertionError("unreachable")


def _postgres_driver(spec: str) -> str:
    """The installed PostgreSQL driver for a URL that names none (SQLAlchemy's default differs
    between versions: psycopg2 in 2.0, psycopg 3 in 2.1)."""
    import importlib.util

    for module in ("psycopg", "psycopg2"):
        if importlib.util.find_spec(module) is not None:
            return module
    raise StorageError(
        f"storage {spec!r} needs a PostgreSQL driver: pip install "
        "'psycopg[binary]' (or sb3-selfplay[tune])"
    )


def make_pruner(spec: str) -> optuna.pruners.BasePruner:
    """Build the pruner named by ``--pruner``.

    :param spec: ``median`` (stop a trial whose win rate is below the median of earlier trials
        at the same point, after 2 complete trials), ``halving`` (successive halving),
        ``threshold:X`` (stop a trial as soon as its win rate is below ``X``) or ``none``.
    :raises ValueError: for an unknown name or a bad threshold.
    """
    if spec == "median":
        return optuna.pruners.MedianPruner(n_startup_trials=2, n_warmup_steps=0)
    if spec == "halving":
        return optuna.pruners.SuccessiveHalvingPruner()
    if spec == "none":
        return optuna.pruners.NopPruner()
    if spec.startswith("threshold:"):
        try:
            lower = float(spec.split(":", 1)[1])
        except ValueError:
            raise ValueError(
                f"pruner {spec!r}: expected threshold:WIN_RATE, e.g. threshold:0.1"
            ) from None
        if not 0.0 <= lower <= 1.0:
            raise ValueError(f"pruner {spec!r}: the win rate must be in [0, 1]")
        return optuna.pruners.ThresholdPruner(lower=lower)
    raise ValueError(f"unknown pruner {spec!r}; expected median, halving, threshold:X or none")


# -------------------------------------------------------------------------------- objective
@dataclass
class TuneConfig:
    """What every trial of a study shares.

    :param env_id: the env id to train on (``sb3_selfplay/...``).
    :param run_dir: the study's directory; trial ``N`` trains in ``trial_000N``.
    :param budget: timesteps per trial (all pool members together).
    :param reports: evaluations (intermediate values) per trial.
    :param games: games against each panel player per evaluation.
    :param algo: ``ppo`` or ``recurrentppo``.
    :param max_pool: largest pool size to sample (1: no pools).
    :param n_envs: parallel envs per member (``None``: the preset's).
    :param max_steps: episode length limit of the games (``None``: the game's own).
    :param reference: parameter file of the released agent to add to the panel.
    :param seed: trial ``N`` trains with seed ``seed + N``; evaluation games use ``seed``.
    """

    env_id: str
    run_dir: Path
    budget: int
    reports: int = 2
    games: int = 10
    algo: str = "ppo"
    max_pool: int = 1
    n_envs: int | None = None
    max_steps: int | None = None
    reference: str | None = None
    seed: int = 0

    @property
    def short_id(self) -> str:
        return self.env_id[len(NAMESPACE) :] if self.env_id.startswith(NAMESPACE) else self.env_id

    @property
    def game(self) -> str:
        return ENV_IDS[self.short_id].game

    @property
    def role(self) -> str | None:
        return ENV_IDS[self.short_id].role

    def study_attrs(self) -> dict[str, Any]:
        """The settings two workers of one study must agree on."""
        return {
            "env_id": self.env_id,
            "budget": self.budget,
            "reports": self.reports,
            "games": self.games,
            "algo": self.algo,
            "max_pool": self.max_pool,
            "max_steps": self.max_steps,
            "reference": self.reference,
        }


def _learner_seat(game: str, role: str | None) -> int | str:
    """The seat of the learner in evaluation games."""
    from .envs import GAMES

    roles = GAMES[game][0].roles
    return "alternate" if role is None else roles.index(role)


def _load_panel(config: TuneConfig) -> dict[str, Any]:
    """The fixed players: ``zero``, ``random`` and the reference agent if given."""
    panel: dict[str, Any] = {name: name for name in PANEL}
    if config.reference:
        from .envs import GAMES
        from .reference import ZOO_FILES, load_reference_agent

        seat = _learner_seat(config.game, config.role)
        other = None if seat == "alternate" else 1 - int(seat)
        path = Path(config.reference)
        if not path.is_file():
            raise FileNotFoundError(f"--reference: file {str(path)!r} does not exist")
        released_game, released_seat = ZOO_FILES.get(path.name, (config.game, None))
        if released_game != config.game:
            raise ValueError(
                f"--reference {path.name} was released for {released_game}, not {config.game}"
            )
        if other is not None and released_seat is not None and released_seat != other:
            roles = GAMES[config.game][0].roles
            raise ValueError(
                f"--reference {path.name} plays the {roles[released_seat]}; the "
                f"panel needs a {roles[other]} to play against the "
                f"{roles[int(seat)]} of {config.env_id}"
            )
        panel[f"ref:{path.stem}"] = load_reference_agent(path, config.game, other)
    return panel


class SelfPlayObjective:
    """Optuna objective: train one trial by self-play, score it against the panel.

    :param config: the study's settings.
    :param trainer_cls: the trainer class (default
        :class:`sb3_selfplay.trainer.SelfPlayTrainer`); injectable for tests.
    :param log: where progress lines go (default: print to stdout).
    """

    def __init__(
        self,
        config: TuneConfig,
        trainer_cls: type | None = None,
        log: Callable[[str], None] | None = None,
    ) -> None:
        self.config = config
        if trainer_cls is None:
            from .trainer import SelfPlayTrainer

            trainer_cls = SelfPlayTrainer
        self.trainer_cls = trainer_cls
        self.panel = _load_panel(config)
        self.seat = _learner_seat(config.game, config.role)
        self.log = log or (lambda line: print(line, flush=True))
        self.n_envs = config.n_envs or self._preset_n_envs()

    def _preset_n_envs(self) -> int:
        from .presets import preset

        return int(preset(self.config.env_id, self.config.algo)["n_envs"])

    def evaluate(
        self, snapshot: str | Path | dict[int, str | Path]
    ) -> tuple[float, dict[str, float]]:
        """Win rate of a snapshot against every panel player.

        :param snapshot: the learner's snapshot file, or a file per seat (a run whose
            symmetric seats are trained separately).
        :return: mean win rate over the panel and the win rate against each player.
        """
        from .evaluate import play_match

        game_kwargs = {} if self.config.max_steps is None else {"max_steps": self.config.max_steps}
        rates: dict[str, float] = {}
        for name, player in self.panel.items():
            learner = (
                {seat: str(path) for seat, path in snapshot.items()}
                if isinstance(snapshot, dict)
                else str(snapshot)
            )
            result = play_match(
                self.config.game,
                learner,
                player,
                n_games=self.config.games,
                seat_a=self.seat,
                seed=self.config.seed,
                game_kwargs=game_kwargs,
            )
            rates[name] = result.win_rate
        return sum(rates.values()) / len(rates), rates

    def _seats_trained(self) -> int:
        """Roles the trainer trains: 2 in asymmetric games and with separate seats."""
        from .presets import preset

        if self.config.role is not None:
            return 2
        return 2 if preset(self.config.env_id, self.config.algo)["seats"] == "separate" else 1

    def _scored_players(self, trainer: Any) -> list[tuple[str, Any]]:
        """(name, snapshot or seat -> snapshot) of what is scored: the members of the
        learner's role, or the pairs of seat policies of a run with separate seats."""
        from .envs import SYMMETRIC_ROLES

        members = list(trainer.members)
        for member in members:
            if member.latest_snapshot is None:
                raise RuntimeError(f"member {member.name} has no snapshot to evaluate")
        if self.config.role is None and any(m.role in SYMMETRIC_ROLES for m in members):
            by_seat = [[m for m in members if m.role == role] for role in SYMMETRIC_ROLES]
            return [
                (f"{a.name}+{b.name}", {0: a.latest_snapshot, 1: b.latest_snapshot})
                for a, b in zip(*by_seat, strict=True)
            ]
        scored = [m for m in members if m.role == self.config.role] or members
        return [(m.name, m.latest_snapshot) for m in scored]

    def __call__(self, trial: optuna.Trial) -> float:
        config = self.config
        # two roles (asymmetric games, separate seats): the budget is shared by 2 * pool members
        budget = config.budget // self._seats_trained()
        params = sample_params(trial, budget, self.n_envs, config.max_pool)
        per_member = max(budget // params.pool, 1)
        trial_dir = config.run_dir / f"trial_{trial.number:04d}"
        trial.set_user_attr("run_dir", str(trial_dir))
        trial.set_user_attr("worker", f"{socket.gethostname()}:{os.getpid()}")
        trial.set_user_attr(
            "command",
            params.train_command(
                config.env_id,
                config.run_dir / "best",
                per_member,
                config.algo,
                config.seed + trial.number,
                config.max_steps,
                config.n_envs,
            ),
        )
        hyperparams = params.hyperparams()
        if config.n_envs is not None:
            hyperparams["n_envs"] = config.n_envs
        self.log(f"trial {trial.number}: {_describe(params)}")
        trainer = self.trainer_cls(
            config.env_id,
            trial_dir,
            pool=params.pool,
            algo=config.algo,
            hyperparams=hyperparams,
            seed=config.seed + trial.number,
            progress_bar=False,
            verbose=0,
            max_steps=config.max_steps,
        )
        value = float("nan")
        try:
            for i in range(1, config.reports + 1):
                step = per_member * i // config.reports
                trainer.learn(step)
                rates: list[float] = []
                detail: dict[str, float] = {}
                try:
                    scored = self._scored_players(trainer)
                except RuntimeError as exc:
                    raise RuntimeError(f"trial {trial.number}: {exc}") from None
                for _, player in scored:
                    rate, per_player = self.evaluate(player)
                    rates.append(rate)
                    for name, r in per_player.items():
                        detail[name] = detail.get(name, 0.0) + r / len(scored)
                value = sum(rates) / len(rates)
                trial.report(value, step=step)
                shown = ", ".join(f"{n} {r:.2f}" for n, r in detail.items())
                self.log(
                    f"trial {trial.number}: {step}/{per_member} steps per member, "
                    f"win rate {value:.3f} ({shown})"
                )
                if trial.should_prune():
                    self.log(f"trial {trial.number}: pruned at {step} steps")
                    raise optuna.TrialPruned(f"win rate {value:.3f} at {step} steps")
        finally:
            trainer.close()
        return value


def _describe(params: TrialParams) -> str:
    return ", ".join(
        f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in asdict(params).items()
    )


# ---------------------------------------------------------------------------- the study
def _check_study_attrs(study: optuna.Study, config: TuneConfig) -> None:
    """Record the study's settings, or check that this worker's agree with them."""
    attrs = study.user_attrs
    for key, value in config.study_attrs().items():
        if key not in attrs:
            study.set_user_attr(key, value)
        elif attrs[key] != value:
            raise ValueError(
                f"study {study.study_name!r} was created with {key}={attrs[key]!r}, "
                f"this worker has {key}={value!r}; use the same settings or "
                "another --study-name"
            )


def run_study(
    config: TuneConfig,
    n_trials: int,
    storage: Any,
    study_name: str,
    pruner: optuna.pruners.BasePruner,
    sampler_seed: int | None = None,
    trainer_cls: type | None = None,
) -> optuna.Study:
    """Create or join a study and run ``n_trials`` trials in this process.

    :param config: the study's settings.
    :param n_trials: trials this process runs (other workers add their own).
    :param storage: from :func:`make_storage`.
    :param study_name: the study's name in the storage.
    :param pruner: from :func:`make_pruner`.
    :param sampler_seed: seed of the TPE sampler (leave ``None`` with several workers, or give
        each its own).
    :param trainer_cls: the trainer class (tests).
    :return: the study.
    """
    config.run_dir.mkdir(parents=True, exist_ok=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        sampler = optuna.samplers.TPESampler(
            seed=sampler_seed, n_startup_trials=5, multivariate=True, constant_liar=True
        )
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(
        storage=storage,
        study_name=study_name,
        direction="maximize",
        sampler=sampler,
        pruner=pruner,
        load_if_exists=True,
    )
    _check_study_attrs(study, config)
    objective = SelfPlayObjective(config, trainer_cls=trainer_cls)

    def progress(study: optuna.Study, trial: optuna.trial.FrozenTrial) -> None:
        value = "" if trial.value is None else f", win rate {trial.value:.3f}"
        print(
            f"trial {trial.number} {trial.state.name.lower()}{value} "
            f"({len(study.trials)} trials in the study)",
            flush=True,
        )

    # a trial that breaks (NaN in training, a bad setting) is marked FAIL with its reason and
    # the study goes on; anything else (Ctrl-C, a bug) stops this worker
    study.optimize(
        objective,
        n_trials=n_trials,
        callbacks=[progress],
        gc_after_trial=True,
        catch=(ValueError, RuntimeError, FloatingPointError),
    )
    return study


def summarize(
    study: optuna.Study, out_dir: str | Path, print_fn: Callable[[str], None] = print
) -> dict[str, Any]:
    """Print the best trial and its command line; save optimization history and parameter
    importance plots as PNG.

    :param study: the study.
    :param out_dir: where the PNGs go.
    :param print_fn: output function.
    :return: ``{"best": FrozenTrial | None, "plots": [paths], "skipped": {plot: reason}}``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from optuna.trial import TrialState

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    states = [t.state for t in study.trials]
    counts = {s.name.lower(): states.count(s) for s in TrialState if states.count(s)}
    print_fn(
        f"study {study.study_name!r}: {len(states)} trials ("
        + ", ".join(f"{n} {k}" for k, n in counts.items())
        + ")"
    )
    complete = [t for t in study.trials if t.state == TrialState.COMPLETE]
    best = study.best_trial if complete else None
    if best is None:
        print_fn("no trial completed: no best trial yet")
    else:
        print_fn(f"best trial: {best.number}, win rate {best.value:.3f} against the panel")
        for key, value in best.params.items():
            print_fn(f"  {key}: {value}")
        print_fn("train it with:")
        print_fn(f"  {best.user_attrs.get('command', '(command not recorded)')}")
    result: dict[str, Any] = {"best": best, "plots": [], "skipped": {}}
    from optuna.visualization import matplotlib as ov

    plots: list[tuple[str, Callable[[optuna.Study], Any], int]] = [
        ("optimization_history.png", ov.plot_optimization_history, 1),
        ("param_importances.png", ov.plot_param_importances, 2),
    ]
    for name, plot, needed in plots:
        if len(complete) < needed:
            reason = f"needs {needed} complete trials, the study has {len(complete)}"
            result["skipped"][name] = reason
            print_fn(f"{name}: skipped ({reason})")
            continue
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                axes = plot(study)
        except (ValueError, RuntimeError, ZeroDivisionError) as exc:
            result["skipped"][name] = str(exc)
            print_fn(f"{name}: skipped ({exc})")
            continue
        figure = axes.figure if hasattr(axes, "figure") else plt.gcf()
        figure.tight_layout()
        path = out_dir / name
        figure.savefig(path, dpi=100)
        plt.close(figure)
        result["plots"].append(path)
        print_fn(f"{name}: saved to {path}")
    return result


def default_study_name(env_id: str) -> str:
    """The study name used without ``--study-name``: ``tune-<EnvId>``."""
    return "tune-" + (env_id[len(NAMESPACE) :] if env_id.startswith(NAMESPACE) else env_id)


def main(argv: Sequence[str] | None = None) -> int:  # pragma: no cover - thin alias
    """``python -m sb3_selfplay.tune ...`` = ``sb3-selfplay tune ...``."""
    from .cli import main as cli_main

    return cli_main(["tune", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
