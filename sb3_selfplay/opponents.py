"""Opponents: whoever plays the other seat of a single-agent view.

Every opponent follows the :class:`Opponent` protocol: a ``name`` (shown in
``info["opponent"]``), ``reset()`` at every episode start and ``act(observation)`` on the raw,
unnormalized observation of its seat.
"""

from __future__ import annotations

import copy
import os
import threading
import weakref
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np
import torch
from gymnasium import spaces

from sb3_selfplay import snapshot_format as _format
from sb3_selfplay.numpy_policy import NumpyActor
from sb3_selfplay.snapshot_format import ObsStats, Snapshot, SnapshotError, SnapshotInfo

__all__ = [
    "DEFAULT_CACHE_BYTES",
    "ENTRY_OVERHEAD_BYTES",
    "OPPONENT_KINDS",
    "FrozenPolicy",
    "NonFiniteActionError",
    "Opponent",
    "OpponentCache",
    "PredictorOpponent",
    "RandomOpponent",
    "ZeroOpponent",
    "make_opponent",
]

OPPONENT_KINDS = ("random", "zero")
"""The opponent names :func:`make_opponent` understands besides snapshot files."""


@runtime_checkable
class Opponent(Protocol):
    """The other seat's player as the single-agent view drives it."""

    name: str
    """Shown in ``info["opponent"]``, e.g. ``"main/v00000012"`` or ``"random"``."""

    def reset(self) -> None:
        """Called at every episode start (clears recurrent state)."""

    def act(self, observation: np.ndarray) -> np.ndarray:
        """Map the seat's raw (unnormalized) single observation to an action."""


class NonFiniteActionError(ValueError):
    """An opponent produced a NaN or infinite action (its snapshot is unusable)."""


class RandomOpponent:
    """Uniformly random actions from the action space.

    :param action_space: the seat's action space (copied, so its RNG is not shared)
    :param seed: seed of the opponent's own RNG
    """

    name = "random"

    def __init__(self, action_space: spaces.Space, seed: int | None = None) -> None:
        self.action_space = copy.deepcopy(action_space)
        self.action_space.seed(seed)

    def reset(self) -> None:
        """Nothing to reset."""

    def act(self, observation: np.ndarray) -> np.ndarray:
        """Sample an action, ignoring the observation.

        :param observation: ignored
        :return: a random action
        """
        return np.asarray(self.action_space.sample())


class ZeroOpponent:
    """Always the zero action (clipped into the bounds); a body that does nothing.

    :param action_space: the seat's action space
    """

    name = "zero"

    def __init__(self, action_space: spaces.Space) -> None:
        if isinstance(action_space, spaces.Box):
            zero = np.zeros(action_space.shape, dtype=action_space.dtype)
            self._action = np.clip(zero, action_space.low, action_space.high).astype(
                action_space.dtype
            )
        elif isinstance(action_space, spaces.Discrete):
            self._action = np.asarray(action_space.start, dtype=action_space.dtype)
        elif isinstance(action_space, (spaces.MultiDiscrete, spaces.MultiBinary)):
            self._action = np.zeros(action_space.shape, dtype=action_space.dtype)
        else:
            raise TypeError(f"ZeroOpponent: unsupported action space {type(action_space).__name__}")

    def reset(self) -> None:
        """Nothing to reset."""

    def act(self, observation: np.ndarray) -> np.ndarray:
        """Return the zero action.

        :param observation: ignored
        :return: a copy of the zero action
        """
        return self._action.copy()


class PredictorOpponent:
    """Wraps anything with SB3's ``predict(obs, state, episode_start, deterministic)``.

    The recurrent state and the ``episode_start`` flag are kept per episode. The observation is
    passed as is: a model trained with ``VecNormalize`` must be given normalized inputs by the
    caller (or use a snapshot and :class:`FrozenPolicy`, which normalizes itself).

    :param model: an SB3 algorithm or policy, or any object with a compatible ``predict``
    :param name: display name; default the model's ``name`` attribute or class name
    :param deterministic: passed to ``predict``
    """

    def __init__(self, model: Any, name: str | None = None, deterministic: bool = False) -> None:
        if not callable(getattr(model, "predict", None)):
            raise TypeError(f"PredictorOpponent: {type(model).__name__} has no predict() method")
        self.model = model
        self.name = name or str(getattr(model, "name", None) or type(model).__name__)
        self.deterministic = bool(deterministic)
        self._state: Any = None
        self._episode_start = True

    def reset(self) -> None:
        """Forget the recurrent state; the next ``act`` starts an episode."""
        self._state = None
        self._episode_start = True

    def act(self, observation: np.ndarray) -> np.ndarray:
        """Predict an action, carrying the recurrent state.

        :param observation: single observation
        :return: the action
        """
        action, self._state = self.model.predict(
            observation,
            state=self._state,
            episode_start=np.array([self._episode_start]),
            deterministic=self.deterministic,
        )
        self._episode_start = False
        return np.asarray(action)


class FrozenPolicy:
    """A snapshot playing a seat: CPU, no gradients, its own observation normalization.

    Actions follow SB3's ``predict``: Box actions are clipped to the action-space bounds (or
    unscaled when the policy squashes its output). An LSTM policy carries its state between
    steps; :meth:`reset` zeroes it. Several ``FrozenPolicy`` objects may share one loaded
    snapshot (each has its own recurrent state); they must not be used from several threads.

    The paper's MLP and LSTM policies (and any other policy
    :func:`~sb3_selfplay.numpy_policy.extract_actor` covers) act through a numpy copy of the
    actor, made once per loaded snapshot, instead of SB3's torch path (about 8x faster per
    call); the actions are the same up to float32 rounding. Stochastic actions then draw their
    Gaussian noise from :attr:`rng`. Other policies (gSDE, squashed, image inputs...) keep the
    torch path; :attr:`lean` says which one runs. On the numpy path the torch policy is never
    needed: a snapshot :func:`~sb3_selfplay.snapshot_format.load_snapshot` loaded without it
    (the paper's kinds) builds it only when :attr:`policy` is read.

    :param snapshot: a loaded :class:`~sb3_selfplay.snapshot_format.Snapshot`
    :param deterministic: use the distribution's mode instead of sampling
    :param name: display name; default ``"<name>/v<version:08d>"``
    """

    def __init__(
        self, snapshot: Snapshot, deterministic: bool = False, name: str | None = None
    ) -> None:
        self.snapshot = snapshot
        self.deterministic = bool(deterministic)
        self.name = name or snapshot.info.id
        # read on every call: plain attributes, not properties of the snapshot
        self.obs_stats: ObsStats | None = snapshot.obs_stats
        self.observation_space = snapshot.info.observation_space
        self.action_space = snapshot.info.action_space
        self.recurrent = snapshot.info.recurrent
        self._state: tuple[Any, Any] | None = None
        self._episode_starts = torch.zeros(1, dtype=torch.float32)
        self._obs_shape = tuple(self.observation_space.shape or ())
        self._lean = _lean_forward(snapshot)
        #: whether ``act`` runs the numpy copy of the actor (else SB3's torch path)
        self.lean = self._lean is not None
        #: noise source of stochastic lean actions; seeded from torch's global RNG, which
        #: drew the noise of the torch path (SB3's ``set_random_seed`` seeds it)
        self.rng: np.random.Generator | None = None
        if self.lean and not self.deterministic:
            self.rng = np.random.default_rng(int(torch.randint(2**62, (1,)).item()))
        self.reset()

    @property
    def info(self) -> SnapshotInfo:
        """The snapshot's header: ``name``, ``version``, ``timestep``, spaces, ``path``..."""
        return self.snapshot.info

    @property
    def policy(self) -> Any:
        """The snapshot's SB3 policy (built on first access when the snapshot was loaded
        without it; the numpy path never needs it)."""
        return self.snapshot.policy

    def reset(self) -> None:
        """Zero the LSTM state (and resample gSDE noise) for a new episode."""
        if self._lean is not None:
            if self.recurrent:
                self._state = self._lean.actor.initial_state()
            return
        policy = self.snapshot.policy
        if self.recurrent:
            shape = policy.lstm_hidden_state_shape
            self._state = (torch.zeros(shape), torch.zeros(shape))
        if policy.use_sde:
            policy.reset_noise(1)

    def normalize(self, observation: np.ndarray) -> np.ndarray:
        """Normalize a raw observation with the snapshot's own statistics.

        :param observation: raw observation
        :return: the normalized observation (unchanged when there are no statistics)
        """
        if self.obs_stats is None:
            return np.asarray(observation)
        return self.obs_stats.normalize(np.asarray(observation))

    def act(self, observation: np.ndarray) -> np.ndarray:
        """Act on a raw single observation.

        :param observation: raw (unnormalized) observation of this seat
        :return: the action, shaped like the action space
        :raises NonFiniteActionError: if the policy produces a NaN or infinite action
        """
        observation = np.asarray(observation)
        expected = self._obs_shape
        if observation.shape != expected:
            raise ValueError(
                f"FrozenPolicy {self.name}: observation shape {observation.shape} does not "
                f"match the snapshot's observation space shape {expected}"
            )
        lean = self._lean
        if lean is not None:
            if lean.mean is None:
                x = observation.astype(np.float32)
            else:  # the arithmetic of ObsStats.normalize, with the square root taken once
                x = observation - lean.mean
                x /= lean.scale
                np.maximum(x, -lean.clip, out=x)  # np.clip, without its wrapper's overhead
                np.minimum(x, lean.clip, out=x)
                x = x.astype(np.float32)
            action, self._state = lean.actor.mean(x, self._state)
            if not self.deterministic:
                assert self.rng is not None
                noise = self.rng.standard_normal(action.shape, dtype=np.float32)
                noise *= lean.actor.std
                action += noise
            if not np.isfinite(action).all():
                raise NonFiniteActionError(
                    f"FrozenPolicy {self.name}: non-finite action {action.reshape(lean.shape)}"
                )
            action = np.maximum(action, lean.low)  # np.clip(action, low, high) as SB3 does
            np.minimum(action, lean.high, out=action)
            return action.reshape(lean.shape)
        policy = self.snapshot.policy
        obs_tensor, _ = policy.obs_to_tensor(self.normalize(observation))
        try:
            with torch.no_grad():
                if self.recurrent:
                    distribution, self._state = policy.get_distribution(
                        obs_tensor, self._state, self._episode_starts
                    )
                else:
                    distribution = policy.get_distribution(obs_tensor)
                actions = distribution.get_actions(deterministic=self.deterministic)
        except ValueError as exc:  # torch's argument check refuses NaN distribution parameters
            raise NonFiniteActionError(
                f"FrozenPolicy {self.name}: non-finite action ({' '.join(str(exc).split())})"
            ) from exc
        action = actions.cpu().numpy().reshape((-1, *(self.action_space.shape or ())))
        if not np.isfinite(action).all():
            raise NonFiniteActionError(f"FrozenPolicy {self.name}: non-finite action {action[0]}")
        if isinstance(self.action_space, spaces.Box):
            if policy.squash_output:
                action = policy.unscale_action(action)
            else:
                action = np.clip(action, self.action_space.low, self.action_space.high)
        return action[0]


@dataclass(frozen=True)
class _LeanForward:
    """What the numpy path of :class:`FrozenPolicy` needs, built once per loaded snapshot."""

    actor: NumpyActor
    mean: np.ndarray | None
    scale: np.ndarray | None  # sqrt(var + epsilon), as ObsStats.normalize computes it
    clip: float
    low: np.ndarray
    high: np.ndarray
    shape: tuple[int, ...]


_LEAN: weakref.WeakKeyDictionary[Snapshot, _LeanForward | None] = weakref.WeakKeyDictionary()


def _lean_forward(snapshot: Snapshot) -> _LeanForward | None:
    """The numpy forward of a snapshot's actor (cached per loaded snapshot), or ``None`` when
    the policy is of a kind :func:`~sb3_selfplay.numpy_policy.extract_actor` does not cover.

    A snapshot :func:`~sb3_selfplay.snapshot_format.load_snapshot` loaded without its torch
    policy brings its actor; the torch policy is not built."""
    if snapshot in _LEAN:
        return _LEAN[snapshot]
    actor = snapshot.actor
    lean = None
    space = snapshot.info.action_space
    if actor is not None and isinstance(space, spaces.Box):
        stats = snapshot.obs_stats
        lean = _LeanForward(
            actor=actor,
            mean=None if stats is None else stats.mean,
            scale=None if stats is None else np.sqrt(stats.var + stats.epsilon),
            clip=10.0 if stats is None else float(stats.clip_obs),
            low=space.low,
            high=space.high,
            shape=tuple(space.shape),
        )
    _LEAN[snapshot] = lean
    return lean


DEFAULT_CACHE_BYTES = 128 * 1024 * 1024
"""The default memory budget of an :class:`OpponentCache`: 128 MiB. The paper's policies load
without their torch modules into entries of about 0.3 MB (SumoAnts MLP), 0.55 MB (SumoHumans
MLP) and 1.5 MB (SumoHumans LSTM), so one budget holds about 450, 240 or 85 versions (the
window of an hour's run on one machine). The
budget is per cache, and the views of one process share one
(:func:`~sb3_selfplay.sampling.shared_cache`); each ``SubprocVecEnv`` worker is a process of
its own, with its own cache. It fills only as far as the drawn versions need."""

_RECOUNT_EVERY = 64
"""Misses between two recounts of every cached entry's size."""

ENTRY_OVERHEAD_BYTES = 32 * 1024
"""Bytes counted per cache entry on top of
:attr:`~sb3_selfplay.snapshot_format.Snapshot.nbytes`: the Python objects around the arrays
(header, spaces, layer lists), measured at 15-40 KB."""


class OpponentCache:
    """Bounded LRU of loaded snapshots, keyed by file path, modification time and size.

    ``get`` returns a fresh :class:`FrozenPolicy` (fresh recurrent state) around a shared
    loaded snapshot, so the same file is read once while it stays in the cache.

    The cache is bounded by memory: the least recently used entries are dropped while the
    entries' bytes (:attr:`~sb3_selfplay.snapshot_format.Snapshot.nbytes` plus
    :data:`ENTRY_OVERHEAD_BYTES` each) exceed ``max_bytes``, and, when ``max_size`` is given,
    while there are more than ``max_size`` of them. The newest entry is always kept, so a
    snapshot bigger than the whole budget is still served (and cached alone). Snapshots of the
    kinds the numpy path covers are held without their torch policy, unless someone asked for
    it (:attr:`~sb3_selfplay.snapshot_format.Snapshot.policy`), which then counts too: at the
    entry's next use, or at the latest at the next full recount (every 64 misses).

    :param max_size: at most this many loaded snapshots; ``None``: bounded by bytes only
    :param observation_space: if given, every snapshot's observation space must match
    :param action_space: if given, every snapshot's action space must match
    :param max_bytes: memory budget of the entries (default :data:`DEFAULT_CACHE_BYTES`);
        ``None``: bounded by ``max_size`` only
    """

    def __init__(
        self,
        max_size: int | None = None,
        observation_space: spaces.Space | None = None,
        action_space: spaces.Space | None = None,
        *,
        max_bytes: int | None = DEFAULT_CACHE_BYTES,
    ) -> None:
        self.max_size = _optional_bound(max_size, "max_size")
        self.max_bytes = _optional_bound(max_bytes, "max_bytes")
        if self.max_size is None and self.max_bytes is None:
            raise ValueError("OpponentCache: give max_size, max_bytes or both")
        self.observation_space = observation_space
        self.action_space = action_space
        self._entries: OrderedDict[tuple[str, int, int], Snapshot] = OrderedDict()
        self._sizes: dict[tuple[str, int, int], int] = {}
        self._total = 0
        self._misses = 0
        self.loads = 0
        self.hits = 0
        # the views of a ThreadVecEnv share this cache from several threads
        self._lock = threading.RLock()

    def __len__(self) -> int:
        return len(self._entries)

    @property
    def nbytes(self) -> int:
        """Bytes the cached entries count for now (see the class description)."""
        with self._lock:
            self._recount()
            return self._total

    def clear(self) -> None:
        """Drop every cached snapshot."""
        with self._lock:
            self._entries.clear()
            self._sizes.clear()
            self._total = 0

    def snapshot(self, path: str | os.PathLike[str]) -> Snapshot:
        """The loaded snapshot at ``path``, from the cache when it is unchanged on disk.

        :param path: snapshot file
        :return: the loaded snapshot (shared; do not modify)
        :raises SnapshotError: if the file is missing, corrupt or mismatched
        """
        with self._lock:
            return self._snapshot(Path(path))

    def _snapshot(self, path: Path) -> Snapshot:
        try:
            stat = path.stat()
        except OSError as exc:
            raise SnapshotError(f"snapshot {path}: cannot read ({exc})") from exc
        key = (str(path.resolve()), stat.st_mtime_ns, stat.st_size)
        snapshot = self._entries.get(key)
        if snapshot is not None:
            self._entries.move_to_end(key)
            self.hits += 1
            self._resize(key, snapshot)
            return snapshot
        # One torch thread for the load (and any torch build): in SubprocVecEnv workers,
        # several processes on few cores each running torch's thread pool slow the whole
        # machine down.
        threads = torch.get_num_threads()
        torch.set_num_threads(1)
        try:
            snapshot = _format.load_snapshot(
                path,
                expected_observation_space=self.observation_space,
                expected_action_space=self.action_space,
            )
        finally:
            torch.set_num_threads(threads)
        self.loads += 1
        self._entries[key] = snapshot
        self._sizes[key] = 0
        self._resize(key, snapshot)
        self._misses += 1
        if self._misses % _RECOUNT_EVERY == 0:
            self._recount()
        self._evict()
        return snapshot

    def _resize(self, key: tuple[str, int, int], snapshot: Snapshot) -> None:
        """Count an entry at its current size (it grows when its torch policy is built)."""
        size = _entry_bytes(snapshot)
        self._total += size - self._sizes[key]
        self._sizes[key] = size

    def _recount(self) -> None:
        """Count every entry at its current size (entries are otherwise counted again only
        when they are used, which keeps a miss O(1))."""
        for key, snapshot in self._entries.items():
            self._resize(key, snapshot)

    def _evict(self) -> None:
        """Drop the least recently used entries until the bounds hold (the newest stays)."""
        entries = self._entries
        while len(entries) > 1 and (
            (self.max_size is not None and len(entries) > self.max_size)
            or (self.max_bytes is not None and self._total > self.max_bytes)
        ):
            key, _ = entries.popitem(last=False)
            self._total -= self._sizes.pop(key)

    def get(
        self, path: str | os.PathLike[str], deterministic: bool = False, name: str | None = None
    ) -> FrozenPolicy:
        """A new :class:`FrozenPolicy` for the snapshot at ``path``.

        :param path: snapshot file
        :param deterministic: see :class:`FrozenPolicy`
        :param name: display name; default ``"<name>/v<version:08d>"`` from the header
        :return: the opponent
        :raises SnapshotError: if the file is missing, corrupt or mismatched
        """
        return FrozenPolicy(self.snapshot(path), deterministic=deterministic, name=name)


def _optional_bound(value: Any, what: str) -> int | None:
    """``None`` or an integer >= 1."""
    if value is None:
        return None
    if isinstance(value, bool) or int(value) != value or int(value) < 1:
        raise ValueError(f"OpponentCache: {what} must be None or an integer >= 1, got {value!r}")
    return int(value)


def _entry_bytes(snapshot: Snapshot) -> int:
    return snapshot.nbytes + ENTRY_OVERHEAD_BYTES


def make_opponent(
    spec: Any,
    observation_space: spaces.Space,
    action_space: spaces.Space,
    *,
    deterministic: bool = False,
    seed: int | None = None,
    cache: OpponentCache | None = None,
) -> Opponent:
    """Build an opponent from a specification.

    :param spec: ``"random"``, ``"zero"``, the path of a snapshot file, a loaded
        :class:`~sb3_selfplay.snapshot_format.Snapshot`, an object already following
        :class:`Opponent`, or an object with SB3's ``predict``. (A snapshot *directory* is a
        source for :class:`~sb3_selfplay.sampling.OpponentSampler`, not a single opponent.)
    :param observation_space: the seat's observation space (snapshots are checked against it)
    :param action_space: the seat's action space
    :param deterministic: for snapshot and ``predict`` opponents
    :param seed: for the random opponent
    :param cache: load snapshot files through this cache
    :return: the opponent
    :raises ValueError: for an unknown string or a directory
    :raises SnapshotError: for a bad or mismatched snapshot file
    """
    if isinstance(spec, (str, os.PathLike)):
        text = os.fspath(spec)
        if text == "random":
            return RandomOpponent(action_space, seed=seed)
        if text == "zero":
            return ZeroOpponent(action_space)
        path = Path(text)
        if path.is_dir():
            raise ValueError(
                f"opponent {text!r} is a snapshot directory; sample from it with "
                "sb3_selfplay.sampling.OpponentSampler"
            )
        if path.is_file():
            if cache is not None:
                snapshot = cache.snapshot(path)
                _format.check_spaces(snapshot.info, observation_space, action_space)
            else:
                snapshot = _format.load_snapshot(
                    path,
                    expected_observation_space=observation_space,
                    expected_action_space=action_space,
                )
            return FrozenPolicy(snapshot, deterministic=deterministic)
        raise ValueError(
            f"unknown opponent {text!r}: expected one of {list(OPPONENT_KINDS)}, "
            "the path of a snapshot file, or an object with predict()"
        )
    if isinstance(spec, Snapshot):
        _format.check_spaces(spec.info, observation_space, action_space)
        return FrozenPolicy(spec, deterministic=deterministic)
    if isinstance(spec, Opponent):
        return spec
    if callable(getattr(spec, "predict", None)):
        return PredictorOpponent(spec, deterministic=deterministic)
    raise TypeError(
        f"cannot make an opponent from {type(spec).__name__}: expected one of "
        f"{list(OPPONENT_KINDS)}, a snapshot file path, or an object with predict()"
    )
