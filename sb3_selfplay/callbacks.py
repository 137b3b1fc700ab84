"""SB3 callbacks of the paper's training machinery.

Each one is constructible from plain keyword values, so it can be named in an rl-zoo3
hyperparameter file::

    callback:
      - sb3_selfplay.callbacks.SelfPlayCallback:
          snapshot_dir: logs/snapshots/sumo
          anneal_timesteps: 2000000

Callbacks reach the envs only through ``VecEnv.env_method`` (this works through
``SubprocVecEnv`` and ``VecNormalize``), never by importing them.
"""

from __future__ import annotations

import numbers
import re
from collections import Counter, deque
from pathlib import Path

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, CallbackList

from .envs import positive_fraction, unit_interval
from .sampling import FIXED_OPPONENTS, validate_fixed_opponents
from .store import SnapshotStore

__all__ = [
    "ExplorationAnnealing",
    "FixedOpponentSchedule",
    "LearningRateDecay",
    "OpponentHandicap",
    "OutcomeLogger",
    "RandomizationCurriculum",
    "SelfPlayCallback",
    "SnapshotCallback",
    "linear_schedule_value",
    "timesteps_before",
]

_VERSION_RE = re.compile(r"^(.+)/v(\d+)$")


def linear_schedule_value(start: float, end: float, timesteps: int, t: int) -> float:
    """Value at time ``t`` of a line from ``start`` (t = 0) to ``end`` (t >= ``timesteps``)."""
    if timesteps <= 0:
        return float(end)
    fraction = min(max(t / timesteps, 0.0), 1.0)
    return float(start + (end - start) * fraction)


def timesteps_before(model) -> int:
    """Timesteps a model trained in earlier ``learn`` calls that its counter no longer shows.

    ``learn(reset_num_timesteps=True)`` (rl-zoo3's ``-i`` continues a model this way) sets
    ``num_timesteps`` back to 0 but keeps the update counter, so a schedule can resume where the
    previous run stopped: an on-policy algorithm adds ``n_epochs`` updates per rollout of
    ``n_steps * n_envs`` steps. With a counter that was never reset this is 0.

    :param model: the SB3 algorithm
    :return: the timesteps of the earlier rollouts (0 when ``num_timesteps`` is still counting)
    """
    if int(getattr(model, "num_timesteps", 0)) > 0:
        return 0
    n_updates = int(getattr(model, "_n_updates", 0))
    n_epochs = int(getattr(model, "n_epochs", 0) or 0)
    n_steps = int(getattr(model, "n_steps", 0) or 0)
    if n_updates <= 0 or n_epochs <= 0 or n_steps <= 0:
        return 0
    return (n_updates // n_epochs) * n_steps * int(model.n_envs)


def _constant_schedule(value: float):
    """SB3's constant schedule (``ConstantSchedule`` from 2.6, ``constant_fn`` before)."""
    try:
        from stable_baselines3.common.utils import ConstantSchedule
    except ImportError:  # stable-baselines3 < 2.6
        from stable_baselines3.common.utils import constant_fn

        return constant_fn(value)
    return ConstantSchedule(value)


def _int_at_least(value: int, what: str, minimum: int) -> int:
    """``value`` as an int, or a ValueError naming ``what`` (a bool, a string, a fraction, an
    infinity or a number below ``minimum`` is refused)."""
    number = isinstance(value, numbers.Real) and not isinstance(value, bool)
    if not number or not float(value).is_integer() or value < minimum:
        raise ValueError(f"{what} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def _positive_int(value: int, what: str) -> int:
    return _int_at_least(value, what, 1)


def _non_negative_int(value: int, what: str) -> int:
    return _int_at_least(value, what, 0)


class SnapshotCallback(BaseCallback):
    """Save a snapshot of the learner every ``every_n_rollouts`` rollouts (paper: every one).

    A snapshot is taken after the policy update, i.e. at the start of the next rollout; with
    ``save_initial`` the untrained policy is saved at the start of training so the store is
    never empty. The learner's ``VecNormalize`` statistics go with each snapshot.

    :param snapshot_dir: the snapshot store directory.
    :param every_n_rollouts: save every this many rollouts.
    :param name: policy name (subfolder) in the store.
    :param save_initial: save the policy at the start of training.
    :param verbose: 1 prints each save.
    """

    def __init__(
        self,
        snapshot_dir: str,
        every_n_rollouts: int = 1,
        name: str = "main",
        save_initial: bool = True,
        verbose: int = 0,
    ) -> None:
        super().__init__(verbose)
        self.store = SnapshotStore(snapshot_dir)
        self.every_n_rollouts = _positive_int(every_n_rollouts, "every_n_rollouts")
        self.name = name
        self.save_initial = bool(save_initial)
        self.rollouts = 0
        self.latest_version: int | None = None
        self.tags: dict[str, str | None] = {}

    def _save(self) -> None:
        info = self.store.save_model(self.model, name=self.name, **self.tags)
        self.latest_version = info.version
        self.logger.record("selfplay/snapshot_version", info.version)
        if self.verbose:
            print(f"saved snapshot {info.id} at {self.num_timesteps} timesteps", flush=True)

    def _on_training_start(self) -> None:
        # the game and role go into every snapshot, so samplers never seat it elsewhere
        if self.training_env.has_attr("snapshot_tags"):
            self.tags = dict(self.training_env.env_method("snapshot_tags", indices=[0])[0])
        self.latest_version = self.store.latest_version(self.name)
        if self.save_initial and self.latest_version is None:
            self._save()

    def _on_rollout_start(self) -> None:
        if self.rollouts > 0 and self.rollouts % self.every_n_rollouts == 0:
            self._save()

    def _on_rollout_end(self) -> None:
        self.rollouts += 1

    def _on_step(self) -> bool:
        return True


class _EnvSchedule(BaseCallback):
    """Push a linearly scheduled value to every sub-env at each rollout start: ``start`` for
    the first ``delay`` timesteps, then a line to ``end`` over ``timesteps``."""

    method = ""
    log_key = ""

    def __init__(
        self, timesteps: int, start: float, end: float, verbose: int = 0, delay: int = 0
    ) -> None:
        super().__init__(verbose)
        self.timesteps = _non_negative_int(timesteps, "timesteps")
        self.delay = _non_negative_int(delay, "delay_timesteps")
        self.start = unit_interval(start, "start")
        self.end = unit_interval(end, "end")
        self.value = self.start
        self.offset = 0

    def value_at(self, timestep: int) -> float:
        if timestep < self.delay:
            return self.start
        return linear_schedule_value(self.start, self.end, self.timesteps, timestep - self.delay)

    def _push(self) -> None:
        self.value = self.value_at(self.num_timesteps + self.offset)
        self.training_env.env_method(self.method, self.value)
        self.logger.record(self.log_key, self.value)

    def _on_training_start(self) -> None:
        self.offset = timesteps_before(self.model)
        self._push()

    def _on_rollout_start(self) -> None:
        self._push()

    def _on_step(self) -> bool:
        return True


class ExplorationAnnealing(_EnvSchedule):
    """Anneal the exploration-reward weight α linearly from ``start`` to ``end`` over
    ``anneal_timesteps`` (paper: 1 to 0 over 500 iterations, 1000 for Kick and Defend).

    :param anneal_timesteps: timesteps over which α goes from ``start`` to ``end``.
    :param start: α at the start of training.
    :param end: α after ``anneal_timesteps``.
    :param verbose: verbosity.
    """

    method = "set_alpha"
    log_key = "selfplay/alpha"

    def __init__(
        self, anneal_timesteps: int, start: float = 1.0, end: float = 0.0, verbose: int = 0
    ) -> None:
        super().__init__(anneal_timesteps, start, end, verbose)


class RandomizationCurriculum(_EnvSchedule):
    """Raise the world randomization level linearly from ``start`` to ``end`` over
    ``curriculum_timesteps`` (paper 5.4.1), after holding it at ``start`` for
    ``delay_timesteps``.

    The delay is not the paper's: it lets a skill form in the fixed world first. Measured
    (docs/benchmarks.md, fourteenth round): a Sumo Ants push learned at level 0 was mostly lost
    once the level rose, partly because features that never moved in the fixed world are
    normalized by a variance near 0 (see the preset's ``norm_epsilon``).

    :param curriculum_timesteps: timesteps over which the level goes from ``start`` to ``end``.
    :param start: level at the start of training.
    :param end: level after ``delay_timesteps + curriculum_timesteps``.
    :param delay_timesteps: timesteps at ``start`` before the rise begins (default 0).
    :param verbose: verbosity.
    """

    method = "set_randomization"
    log_key = "selfplay/randomization"

    def __init__(
        self,
        curriculum_timesteps: int,
        start: float = 0.0,
        end: float = 1.0,
        verbose: int = 0,
        delay_timesteps: int = 0,
    ) -> None:
        super().__init__(curriculum_timesteps, start, end, verbose, delay=delay_timesteps)


def _mix(shares: dict[str, float] | None, what: str) -> dict[str, float]:
    """:func:`validate_fixed_opponents` with ``what`` named in its errors."""
    try:
        return validate_fixed_opponents(shares)
    except (TypeError, ValueError) as exc:
        raise type(exc)(f"{what}: {exc}") from None


class FixedOpponentSchedule(_EnvSchedule):
    """Move the mix of built-in opponents (``fixed_opponents``: name -> share of episodes)
    linearly from ``start`` to ``end`` over ``timesteps``, after holding ``start`` for
    ``delay_timesteps`` (an opponent curriculum; not the paper's).

    With ``start={"zero": 1.0}`` the learner first meets only a motionless body, as the Sumo
    probes that learned to push one out, and the past snapshots take over the draw as the share
    falls. Measured (docs/benchmarks.md, fifteenth round): so the trainer's Sumo Ants policies
    learned the push that half of the episodes against past snapshots had kept from forming.
    ``end={}`` ends at the paper's sampling. Each share moves on its own line, so the mix stays
    a valid one (its sum never passes 1). The views take the mix at each rollout start
    (``set_fixed_opponents``) and draw with it from their next reset.

    :param start: the mix at the start of training (see
        :func:`~sb3_selfplay.sampling.validate_fixed_opponents`).
    :param end: the mix after ``delay_timesteps + timesteps`` (default none: the paper's
        sampling).
    :param timesteps: timesteps over which the mix goes from ``start`` to ``end``.
    :param delay_timesteps: timesteps at ``start`` before it moves (default 0).
    :param verbose: verbosity.
    """

    method = "set_fixed_opponents"
    log_key = "selfplay/fixed_share"

    def __init__(
        self,
        start: dict[str, float],
        end: dict[str, float] | None = None,
        timesteps: int = 0,
        delay_timesteps: int = 0,
        verbose: int = 0,
    ) -> None:
        # the base class schedules the fraction of the way from start to end
        super().__init__(timesteps, 0.0, 1.0, verbose, delay=delay_timesteps)
        self.start_mix = _mix(start, "start")
        self.end_mix = _mix(end, "end")
        #: the players of either mix, the ones logged (``selfplay/fixed_share_<name>``)
        self.names = [n for n in FIXED_OPPONENTS if n in self.start_mix or n in self.end_mix]
        self.value = dict(self.start_mix)

    def value_at(self, timestep: int) -> dict[str, float]:  # type: ignore[override]
        """The mix at ``timestep``: each share on its line from ``start`` to ``end``."""
        fraction = super().value_at(timestep)
        mix = {}
        for name in self.names:
            share = (1 - fraction) * self.start_mix.get(name, 0.0)
            share += fraction * self.end_mix.get(name, 0.0)
            if share > 0:
                mix[name] = share
        total = sum(mix.values())
        if total > 1:  # a convex mix of two valid mixes; only rounding can pass 1
            mix = {name: share / total for name, share in mix.items()}
        return mix

    def _push(self) -> None:
        self.value = self.value_at(self.num_timesteps + self.offset)
        self.training_env.env_method(self.method, self.value)
        for name in self.names:
            self.logger.record(f"{self.log_key}_{name}", self.value.get(name, 0.0))


class LearningRateDecay(BaseCallback):
    """Lower the learning rate linearly from the model's own to ``final`` over ``timesteps``.

    The value follows the model's timestep count, so a run trained in several ``learn`` calls
    (round-robin members, a resumed run, rl-zoo3's ``-i``, see :func:`timesteps_before`)
    decays once over the whole run. SB3's own schedules take the progress of one ``learn``
    call, which starts again at 1 with each call. The rate is set before every update.

    :param final: learning rate after ``timesteps`` (and from then on); > 0.
    :param timesteps: timesteps over which the rate goes from the model's to ``final``.
    :param verbose: verbosity.
    """

    def __init__(self, final: float, timesteps: int, verbose: int = 0) -> None:
        super().__init__(verbose)
        if isinstance(final, bool) or not isinstance(final, (int, float)) or not final > 0:
            raise ValueError(f"final learning rate must be a number > 0, got {final!r}")
        self.final = float(final)
        self.timesteps = _positive_int(timesteps, "learning rate decay timesteps")
        self.start: float | None = None
        self.value: float | None = None
        self.offset = 0

    def _set(self) -> None:
        assert self.start is not None
        t = self.num_timesteps + self.offset
        self.value = linear_schedule_value(self.start, self.final, self.timesteps, t)
        # SB3 reads lr_schedule at each update (train/learning_rate in its logs)
        self.model.lr_schedule = _constant_schedule(self.value)

    def _on_training_start(self) -> None:
        if self.start is None:  # the model's rate, before this callback replaced its schedule
            rate = self.model.learning_rate
            self.start = float(rate(1.0) if callable(rate) else rate)
        self.offset = timesteps_before(self.model)
        self._set()

    def _on_rollout_end(self) -> None:
        self._set()

    def _on_step(self) -> bool:
        return True


class OutcomeLogger(BaseCallback):
    """Log win/draw/loss rates of the episodes finished in each rollout, and opponent ages.

    Reads ``info["outcome"]`` and ``info["opponent"]`` of the view envs. An opponent's age is
    the newest version of its member in the store minus its version (0 = playing the newest).
    Totals over the whole run are kept in :attr:`totals` and :attr:`opponents`.

    Episodes against a built-in player (``zero``, ``random``: ``fixed_opponents``, or a view's
    fixed opponent) are also logged on their own, as ``selfplay/win_rate_vs_<name>`` over the
    last ``window`` such episodes (a rollout holds only a few): a learning curve against a
    fixed yardstick at no extra cost, where the overall rates face a rising opponent. The
    window starts empty in each process (as SB3's ``rollout/ep_rew_mean``).

    :param snapshot_dir: store used to know the newest version (optional).
    :param name: policy name in the store.
    :param window: episodes per built-in opponent its win rate is taken over (>= 1).
    :param verbose: verbosity.
    """

    def __init__(
        self,
        snapshot_dir: str | None = None,
        name: str = "main",
        window: int = 100,
        verbose: int = 0,
    ) -> None:
        super().__init__(verbose)
        if isinstance(window, bool) or not isinstance(window, int | np.integer) or window < 1:
            raise ValueError(f"window must be an integer >= 1, got {window!r}")
        self.store = SnapshotStore(snapshot_dir) if snapshot_dir else None
        self.name = name
        #: the last ``window`` outcomes against each built-in opponent met so far
        self.fixed_outcomes: dict[str, deque[str]] = {}
        self.window = int(window)
        self._rollout: Counter[str] = Counter()
        self._ages: list[int] = []
        self.totals: Counter[str] = Counter()
        self.opponents: Counter[str] = Counter()
        #: one row per rollout with finished episodes: (timesteps, win, draw, loss rates)
        self.history: list[tuple[int, float, float, float]] = []

    def _on_step(self) -> bool:
        infos = self.locals.get("infos", [])
        dones = self.locals.get("dones", np.zeros(len(infos), dtype=bool))
        newest: dict[str, int] = {}
        for info, done in zip(infos, dones, strict=False):
            if not done or "outcome" not in info:
                continue
            self._rollout[info["outcome"]] += 1
            self.totals[info["outcome"]] += 1
            opponent = str(info.get("opponent", ""))
            self.opponents[opponent] += 1
            if opponent in FIXED_OPPONENTS:
                recent = self.fixed_outcomes.setdefault(opponent, deque(maxlen=self.window))
                recent.append(info["outcome"])
            match = _VERSION_RE.match(opponent)
            if match and self.store is not None:
                member = match.group(1)
                if member not in newest:
                    newest[member] = self.store.latest_version(member) or 0
                self._ages.append(max(newest[member] - int(match.group(2)), 0))
        return True

    def _on_rollout_end(self) -> None:
        episodes = sum(self._rollout.values())
        if episodes:
            for outcome in ("win", "draw", "loss"):
                self.logger.record(f"selfplay/{outcome}_rate", self._rollout[outcome] / episodes)
            self.logger.record("selfplay/episodes", episodes)
            rates = [self._rollout[o] / episodes for o in ("win", "draw", "loss")]
            self.history.append((self.num_timesteps, rates[0], rates[1], rates[2]))
        for opponent, recent in self.fixed_outcomes.items():
            wins = sum(outcome == "win" for outcome in recent)
            self.logger.record(f"selfplay/win_rate_vs_{opponent}", wins / len(recent))
        if self._ages:
            self.logger.record("selfplay/opponent_age_mean", float(np.mean(self._ages)))
            self.logger.record("selfplay/opponent_age_max", int(np.max(self._ages)))
        self._rollout.clear()
        self._ages.clear()

    def win_rate(self) -> float:
        """Fraction of all finished episodes won so far (nan before the first)."""
        total = sum(self.totals.values())
        return self.totals["win"] / total if total else float("nan")


class OpponentHandicap(_EnvSchedule):
    """Raise the opponent's mass scale linearly from ``start`` to ``end`` over ``timesteps``
    (a handicap curriculum; not the paper's).

    A lighter opponent presses less on its feet and slides at a smaller push, so pushing wins
    (Sumo) come within reach of an early policy; as the scale rises to 1 the push they need
    grows to the game's own. The views scale their opponent's body masses and inertias
    (``set_opponent_mass_scale``); the learner's body keeps its own.

    :param timesteps: timesteps over which the scale goes from ``start`` to ``end``.
    :param start: the scale at the start of training, in (0, 1].
    :param end: the scale after ``timesteps``, in (0, 1].
    :param verbose: verbosity.
    """

    method = "set_opponent_mass_scale"
    log_key = "selfplay/opponent_mass"

    def __init__(self, timesteps: int, start: float, end: float = 1.0, verbose: int = 0) -> None:
        start = positive_fraction(start, "opponent_mass_start")
        super().__init__(timesteps, start, positive_fraction(end, "end"), verbose)


class SelfPlayCallback(CallbackList):
    """The paper's self-play loop wired to view envs, with sensible defaults.

    At the start of training it saves the initial policy, points every sub-env's opponent at
    the snapshot directory (``set_opponent_source``), then snapshots every
    ``snapshot_every`` rollouts, anneals α and (optionally) raises the randomization level, and
    logs outcomes. Opponents switch at each env's next reset.

    :param snapshot_dir: snapshot store directory shared by learner and opponents; by default
        ``snapshots`` inside the run's own folder, found at the start of training: rl-zoo3's
        experiment folder (``logs/<algo>/<env>_<N>``), for an rl-zoo3 ``-optimize`` trial its
        ``trial_<N>`` folder, otherwise the SB3 logger's folder (see
        :func:`sb3_selfplay.zoo.run_folder`). In an ``-optimize`` trial the self-play settings
        the trial sampled (δ, snapshot interval, annealing length) replace the given ones.
    :param snapshot_every: save a snapshot every this many rollouts (paper: 1).
    :param anneal_timesteps: α goes from ``alpha_start`` to ``alpha_end`` over this many
        timesteps; by default over ``anneal_rollouts`` rollouts.
    :param anneal_rollouts: used when ``anneal_timesteps`` is not given (paper: 500, 1000 for
        Kick and Defend).
    :param alpha_start: α at the start of training (paper: 1).
    :param alpha_end: α once the annealing is over (paper: 0; above 0 the exploration reward
        keeps that weight for the rest of the run).
    :param curriculum_timesteps: raise randomization from ``randomization_start`` to 1 over this
        many timesteps; ``None`` leaves the envs' level alone.
    :param randomization_start: randomization level at the start of the curriculum.
    :param curriculum_delay_timesteps: hold the randomization at ``randomization_start`` this
        many timesteps before it rises (:class:`RandomizationCurriculum`'s ``delay_timesteps``;
        not the paper's). Default 0: it rises from the start.
    :param opponent_mass_start: the opponent's mass scale at the start of training, in (0, 1]
        (:class:`OpponentHandicap`; not the paper's); it rises linearly to 1 over
        ``opponent_mass_timesteps``. Default 1: the game as is, and the envs' scale is left
        alone.
    :param opponent_mass_timesteps: timesteps of that rise; default the curriculum's
        (``curriculum_timesteps``).
    :param fixed_opponents_start: an opponent curriculum (:class:`FixedOpponentSchedule`; not
        the paper's): the envs' mix of built-in opponents starts at this one (e.g.
        ``{"zero": 1.0}``) and moves to ``fixed_opponents_end`` over
        ``fixed_opponents_timesteps``. ``None`` (default): the envs keep their own mix.
    :param fixed_opponents_end: the mix once the schedule is over (default none: the paper's
        sampling). Give the envs' own ``fixed_opponents`` to end where a run without the
        schedule stays.
    :param fixed_opponents_timesteps: timesteps of that move (required with
        ``fixed_opponents_start``).
    :param fixed_opponents_delay_timesteps: timesteps the mix holds at its start before it moves
        (default 0).
    :param delta: opponent sampling threshold pushed to the envs (``None``: keep theirs).
    :param name: policy name in the store.
    :param pool: the store members the envs draw opponents from (``None``: every member; an
        ensemble passes its members, an asymmetric game the other role's members).
    :param opponent_dir: the store the envs draw opponents from (default ``snapshot_dir``;
        an asymmetric role trained alone points it at a store of the other role).
    :param set_opponents: point the envs at the opponent store at the start of training (once:
        later ``learn`` calls that continue the run keep the envs' samplers and their caches).
    :param learning_rate_final: lower the model's learning rate linearly to this value over
        ``learning_rate_timesteps`` (:class:`LearningRateDecay`); ``None``: keep it.
    :param learning_rate_timesteps: timesteps of that decay (required with
        ``learning_rate_final``).
    :param verbose: verbosity.

    Schedules follow the model's timesteps, so a continued run (``reset_num_timesteps=False``,
    or rl-zoo3's ``-i``, see :func:`timesteps_before`) picks α up where it stopped.
    """

    def __init__(
        self,
        snapshot_dir: str | None = None,
        snapshot_every: int = 1,
        anneal_timesteps: int | None = None,
        anneal_rollouts: int = 500,
        alpha_start: float = 1.0,
        alpha_end: float = 0.0,
        curriculum_timesteps: int | None = None,
        randomization_start: float = 0.0,
        curriculum_delay_timesteps: int = 0,
        opponent_mass_start: float = 1.0,
        opponent_mass_timesteps: int | None = None,
        fixed_opponents_start: dict[str, float] | None = None,
        fixed_opponents_end: dict[str, float] | None = None,
        fixed_opponents_timesteps: int | None = None,
        fixed_opponents_delay_timesteps: int = 0,
        delta: float | None = None,
        name: str = "main",
        pool: list[str] | None = None,
        opponent_dir: str | None = None,
        set_opponents: bool = True,
        learning_rate_final: float | None = None,
        learning_rate_timesteps: int | None = None,
        verbose: int = 0,
    ) -> None:
        # without a snapshot_dir the store is bound at the start of training (_bind_store)
        self.snapshot_dir: str | None = None if snapshot_dir is None else str(Path(snapshot_dir))
        self.snapshots = SnapshotCallback(
            self.snapshot_dir or ".", snapshot_every, name=name, verbose=verbose
        )
        self.anneal_rollouts = _positive_int(anneal_rollouts, "anneal_rollouts")
        self.annealing = ExplorationAnnealing(
            anneal_timesteps or 0,
            start=unit_interval(alpha_start, "alpha_start"),
            end=unit_interval(alpha_end, "alpha_end"),
            verbose=verbose,
        )
        self._anneal_from_rollouts = anneal_timesteps is None
        self.outcomes = OutcomeLogger(self.snapshot_dir, name=name)
        self.trial_params: dict = {}  # self-play settings taken from an rl-zoo3 -optimize trial
        callbacks: list[BaseCallback] = [self.snapshots, self.annealing, self.outcomes]
        self.curriculum: RandomizationCurriculum | None = None
        delay = _non_negative_int(curriculum_delay_timesteps, "curriculum_delay_timesteps")
        if curriculum_timesteps is not None:
            self.curriculum = RandomizationCurriculum(
                curriculum_timesteps, start=randomization_start, delay_timesteps=delay
            )
            callbacks.append(self.curriculum)
        elif delay:
            raise ValueError("curriculum_delay_timesteps needs curriculum_timesteps")
        self.handicap: OpponentHandicap | None = None
        if positive_fraction(opponent_mass_start, "opponent_mass_start") < 1.0:
            timesteps = opponent_mass_timesteps or curriculum_timesteps
            if timesteps is None:
                raise ValueError(
                    "opponent_mass_start below 1 needs opponent_mass_timesteps "
                    "(or curriculum_timesteps) for the scale to rise over"
                )
            self.handicap = OpponentHandicap(timesteps, opponent_mass_start)
            callbacks.append(self.handicap)
        self.opponent_mix: FixedOpponentSchedule | None = None
        if fixed_opponents_start is not None:
            if fixed_opponents_timesteps is None:
                raise ValueError("fixed_opponents_start needs fixed_opponents_timesteps")
            self.opponent_mix = FixedOpponentSchedule(
                _mix(fixed_opponents_start, "fixed_opponents_start"),
                _mix(fixed_opponents_end, "fixed_opponents_end"),
                timesteps=_non_negative_int(fixed_opponents_timesteps, "fixed_opponents_timesteps"),
                delay_timesteps=_non_negative_int(
                    fixed_opponents_delay_timesteps, "fixed_opponents_delay_timesteps"
                ),
            )
            callbacks.append(self.opponent_mix)
        elif fixed_opponents_timesteps is not None or fixed_opponents_delay_timesteps:
            raise ValueError(
                "fixed_opponents_timesteps and fixed_opponents_delay_timesteps schedule "
                "fixed_opponents_start, which is not given"
            )
        elif fixed_opponents_end is not None:
            raise ValueError("fixed_opponents_end is the end of fixed_opponents_start's schedule")
        self.learning_rate: LearningRateDecay | None = None
        if learning_rate_final is not None:
            if learning_rate_timesteps is None:
                raise ValueError("learning_rate_final needs learning_rate_timesteps")
            self.learning_rate = LearningRateDecay(learning_rate_final, learning_rate_timesteps)
            callbacks.append(self.learning_rate)
        elif learning_rate_timesteps is not None:
            raise ValueError("learning_rate_timesteps is given without learning_rate_final")
        self.delta = None if delta is None else unit_interval(delta, "delta")
        if isinstance(pool, str):
            raise TypeError(f"pool must be a list of member names, got the string {pool!r}")
        self.pool = None if pool is None else [str(member) for member in pool]
        self.opponent_dir = self.snapshot_dir if opponent_dir is None else str(Path(opponent_dir))
        self.set_opponents = bool(set_opponents)
        self._opponents_set = False
        super().__init__(callbacks)
        self.verbose = verbose

    def prime(self, env, timesteps: int = 0) -> None:
        """Give ``env``'s sub-envs the randomization level, opponent mass and opponent mix of
        ``timesteps``.

        SB3's ``learn`` resets the envs before any callback runs, and these take effect at a
        reset, so without this the first episode of each env plays the level and mass the env
        was built with (by default the full game). Call it before the first ``learn``
        (the trainer does, for a new run and a resumed one).

        :param env: the model's (vectorized) env
        :param timesteps: the model's timesteps so far
        """
        for schedule in (self.curriculum, self.handicap, self.opponent_mix):
            if schedule is not None:
                env.env_method(schedule.method, schedule.value_at(timesteps))

    def _bind_store(self) -> None:
        """Find the run's folder (rl-zoo3 experiment or trial, or the SB3 logger's folder)."""
        from .zoo import apply_trial_params, run_folder

        folder, trial = run_folder(self.logger.get_dir() if self.logger is not None else None)
        if trial is not None:
            self.trial_params = apply_trial_params(self, trial, self.locals.get("total_timesteps"))
        if self.snapshot_dir is not None:
            return
        if folder is None:
            raise ValueError(
                "SelfPlayCallback: no snapshot_dir given and no run folder found "
                "(not in rl-zoo3 and the SB3 logger has no folder); pass snapshot_dir"
            )
        self.snapshot_dir = str(folder / "snapshots")
        if self.opponent_dir is None:
            self.opponent_dir = self.snapshot_dir
        self.snapshots.store = SnapshotStore(self.snapshot_dir)
        self.outcomes.store = SnapshotStore(self.snapshot_dir)
        if self.verbose:
            print(f"SelfPlayCallback: snapshots in {self.snapshot_dir}")

    def _on_training_start(self) -> None:
        if not self._opponents_set:
            self._bind_store()
        if self._anneal_from_rollouts:
            n_steps = int(getattr(self.model, "n_steps", 1))
            self.annealing.timesteps = self.anneal_rollouts * n_steps * self.training_env.num_envs
        super()._on_training_start()  # saves the initial snapshot before envs look for one
        if self.set_opponents and not self._opponents_set:
            Path(self.opponent_dir).mkdir(parents=True, exist_ok=True)
            self.training_env.env_method(
                "set_opponent_source", self.opponent_dir, self.delta, self.pool
            )
            self._opponents_set = True
