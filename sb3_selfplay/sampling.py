"""Opponent sampling from a snapshot store (Bansal et al. 2018, section 5.2).

At every episode start a pool member (store subfolder) is drawn uniformly, then a version
uniformly among its existing versions in ``[delta * v, v]`` where ``v`` is the member's newest
version: ``delta = 1`` plays the latest snapshot only, ``delta = 0`` the whole history.

A snapshot records the game and the role it was trained for (see
:meth:`~sb3_selfplay.store.SnapshotStore.save`); the sampler only draws it for that game and a
seat of that role, so a kicker's snapshot never ends up in goal.
"""

from __future__ import annotations

import bisect
import logging
import os
import time
import warnings
import weakref
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces

from sb3_selfplay.envs import unit_interval
from sb3_selfplay.opponents import Opponent, OpponentCache, make_opponent
from sb3_selfplay.snapshot_format import SnapshotError, SnapshotInfo, read_info, snapshot_id
from sb3_selfplay.store import SnapshotStore

__all__ = [
    "FIXED_OPPONENTS",
    "OpponentSampler",
    "shared_cache",
    "validate_delta",
    "validate_fixed_opponents",
    "validate_pool",
]

_logger = logging.getLogger(__name__)

_BAD_FILE_ERRORS = (SnapshotError, OSError, ValueError, RecursionError, OverflowError, MemoryError)
_RACY_NS = 2_000_000_000
"""Listings taken within this many ns of their folder's mtime are redone at the next reset."""


_SHARED: list[tuple[spaces.Space, spaces.Space, OpponentCache, weakref.WeakKeyDictionary]] = []


def shared_cache(
    owner: object,
    cache_size: int | None,
    observation_space: spaces.Space,
    action_space: spaces.Space,
) -> OpponentCache:
    """The process-wide :class:`~sb3_selfplay.opponents.OpponentCache` for these spaces.

    The envs of a ``DummyVecEnv`` draw from the same store; one cache for all of them loads a
    version once instead of once per env. It holds what its byte budget
    (:data:`~sb3_selfplay.opponents.DEFAULT_CACHE_BYTES`, one per process and spaces) allows;
    when every live owner gives a ``cache_size``, it also holds at most their sum (so the count
    is bounded as with one cache each, and hits are more frequent).

    :param owner: who asks (e.g. the view); it counts toward the size while it lives
    :param cache_size: its share of the cache in snapshots, or ``None`` for no count bound
    :param observation_space: the seat's observation space
    :param action_space: the seat's action space
    :return: the shared cache
    """
    found = [
        (cache, owners)
        for obs_space, act_space, cache, owners in _SHARED
        if obs_space == observation_space and act_space == action_space
    ]
    if found:
        cache, owners = found[0]
    else:
        cache = OpponentCache(cache_size, observation_space, action_space)
        owners = weakref.WeakKeyDictionary()
        _SHARED.append((observation_space, action_space, cache, owners))
    owners[owner] = None if cache_size is None else int(cache_size)
    shares = list(owners.values())
    cache.max_size = None if None in shares else max(1, sum(shares))
    return cache


def validate_delta(delta: float) -> float:
    """Check an opponent-sampling threshold.

    :param delta: the threshold
    :return: ``delta`` as a float
    :raises ValueError: unless ``0 <= delta <= 1``
    """
    return unit_interval(delta, "delta", hint="1 = latest snapshot only, 0 = whole history")


#: the built-in players a sampler can mix in (see ``fixed_opponents`` of :class:`OpponentSampler`)
FIXED_OPPONENTS = ("zero", "random")


def validate_fixed_opponents(shares: Mapping[str, float] | None) -> dict[str, float]:
    """Check a mix of built-in opponents: name -> share of the episodes it plays.

    :param shares: e.g. ``{"zero": 0.1}``; ``None`` or ``{}``: none (the paper's sampling)
    :return: the shares as floats (zero shares dropped)
    :raises TypeError: unless a mapping of names to numbers
    :raises ValueError: for a name not in :data:`FIXED_OPPONENTS`, a share outside [0, 1], or
        shares summing to more than 1
    """
    if shares is None:
        return {}
    if not isinstance(shares, Mapping):
        raise TypeError(
            f"fixed_opponents must map opponent names to shares, e.g. {{'zero': 0.1}}, "
            f"got {shares!r}"
        )
    checked: dict[str, float] = {}
    for name, share in shares.items():
        if name not in FIXED_OPPONENTS:
            raise ValueError(
                f"fixed_opponents: unknown opponent {name!r}; expected one of "
                f"{list(FIXED_OPPONENTS)}"
            )
        value = unit_interval(share, f"fixed_opponents[{name!r}]", hint="a share of episodes")
        if value > 0:
            checked[name] = value
    if sum(checked.values()) > 1:
        raise ValueError(f"fixed_opponents: the shares sum to more than 1: {dict(shares)}")
    return checked


def validate_pool(names: Iterable[str] | None) -> list[str] | None:
    """Check a pool restriction: ``None`` (every member) or a non-empty list of member names.

    :param names: the member names
    :return: them as a list, or ``None``
    :raises TypeError: for a single string (``"main"`` would mean the members m, a, i, n)
    :raises ValueError: for an empty list or an invalid name
    """
    if names is None:
        return None
    if isinstance(names, (str, bytes, os.PathLike)):
        raise TypeError(
            f"pool must be a list of member names, got the string {names!r} "
            f"(did you mean [{names!r}]?)"
        )
    members = list(names)
    for name in members:
        if not isinstance(name, str):
            raise TypeError(f"pool member names must be strings, got {name!r}")
        SnapshotStore("").path(name, 1)  # validates the name
    if not members:
        raise ValueError("pool must not be empty (use None for every member)")
    return members


def _refuse_member_folder(root: Path) -> None:
    """Refuse a member folder (``store/main``) given where a store root belongs: read as a
    store it has no members, and the initial opponent would play the whole run."""
    parent = SnapshotStore(root.parent)
    try:
        versions = parent.versions(root.name)
    except ValueError:  # not a valid member name, so not a member folder
        return
    if versions:
        raise ValueError(
            f"{root} is the folder of one pool member ({len(versions)} snapshots), not a "
            f"snapshot store: pass the store {root.parent} (and pool=[{root.name!r}] to play "
            "only this member)"
        )


class OpponentSampler:
    """Draws an opponent from a snapshot directory at every episode start.

    Bad snapshots (corrupt, truncated, foreign, or with mismatched spaces) are skipped with a
    ``warnings.warn`` naming the file and never retried; sampling never raises because of one.
    While the store has no usable snapshot the initial opponent plays (logged once).

    :param root: the snapshot store directory (may not exist yet)
    :param delta: sampling threshold in ``[0, 1]``
    :param initial_opponent: what plays while the store is empty (see
        :func:`~sb3_selfplay.opponents.make_opponent`)
    :param cache_size: at most this many loaded snapshots kept in memory; default ``None``: as
        many as the cache's byte budget holds (:class:`~sb3_selfplay.opponents.OpponentCache`)
    :param observation_space: the seat's observation space (snapshots must match it)
    :param action_space: the seat's action space (snapshots must match it)
    :param names: restrict sampling to these pool members; default every member in the store
    :param deterministic: whether snapshot opponents act deterministically
    :param seed: seed of the generator used when :meth:`sample` gets no ``rng``, and of the
        random initial opponent
    :param game: the game the opponents play; snapshots recorded for another game are skipped
        (``None``: do not check)
    :param cache: load snapshots through this cache (e.g. :func:`shared_cache`) instead of an
        own one of ``cache_size``
    :param fixed_opponents: built-in players mixed into the draw, name -> share of episodes
        (e.g. ``{"zero": 0.1}``: one episode in ten against a motionless body, whatever the
        store holds); default none, the paper's sampling. See
        :func:`validate_fixed_opponents`.
    """

    def __init__(
        self,
        root: str | os.PathLike[str],
        delta: float = 0.5,
        initial_opponent: Any = "random",
        cache_size: int | None = None,
        *,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        names: Iterable[str] | None = None,
        deterministic: bool = False,
        seed: int | None = None,
        game: str | None = None,
        cache: OpponentCache | None = None,
        fixed_opponents: Mapping[str, float] | None = None,
    ) -> None:
        self.store = SnapshotStore(root)
        self.fixed_opponents = validate_fixed_opponents(fixed_opponents)
        self.game = game
        _refuse_member_folder(self.store.root)
        self._delta = validate_delta(delta)
        self.observation_space = observation_space
        self.action_space = action_space
        self.names = validate_pool(names)
        if not isinstance(deterministic, (bool, np.bool_)):
            raise TypeError(f"OpponentSampler: deterministic must be a bool, got {deterministic!r}")
        self.deterministic = bool(deterministic)
        if cache is None:
            cache = OpponentCache(cache_size, observation_space, action_space)
        self.cache = cache
        try:
            self.initial_opponent: Opponent = make_opponent(
                initial_opponent,
                observation_space,
                action_space,
                deterministic=self.deterministic,
                seed=seed,
                cache=self.cache,
            )
        except (TypeError, ValueError) as exc:
            raise type(exc)(f"OpponentSampler: invalid initial_opponent: {exc}") from exc
        self._seed = seed
        self._fixed_players: dict[str, Opponent] = {}
        self.set_fixed_opponents(self.fixed_opponents)
        self._rng = np.random.default_rng(seed)
        self._bad: set[str] = set()
        self._roles: dict[str, str | None] = {}  # path -> role recorded in its header
        self._role_counts: dict[str, int] = {}  # role -> files recorded with it
        self._warned_role: set[str] = set()
        self._listings: dict[Path, tuple[int, Any]] = {}
        self._usable_cache: dict[tuple[str, str | None], tuple[list[int], tuple, list[int]]] = {}
        self._logged_empty = False
        self._warned_missing = False
        self.last_opponent_name: str | None = None
        self.last_opponent_member: str | None = None
        self.last_opponent_version: int | None = None
        self.last_opponent_timestep: int | None = None
        self.last_opponent_path: Path | None = None

    def set_fixed_opponents(self, shares: Mapping[str, float] | None) -> None:
        """Set the mix of built-in players drawn from the next :meth:`sample` on (see the
        ``fixed_opponents`` parameter; an opponent curriculum moves it during training)."""
        self.fixed_opponents = validate_fixed_opponents(shares)
        for name in self.fixed_opponents:
            if name not in self._fixed_players:
                self._fixed_players[name] = make_opponent(
                    name, self.observation_space, self.action_space, seed=self._seed
                )

    @property
    def root(self) -> Path:
        """The snapshot store directory."""
        return self.store.root

    @property
    def delta(self) -> float:
        """The sampling threshold in ``[0, 1]``."""
        return self._delta

    @delta.setter
    def delta(self, value: float) -> None:
        self._delta = validate_delta(value)

    @property
    def bad_files(self) -> frozenset[str]:
        """Snapshot files that failed to load and are no longer drawn."""
        return frozenset(self._bad)

    def pool(self, role: str | None = None) -> dict[str, list[int]]:
        """The members that can be drawn now and their usable versions (ascending).

        :param role: the role of the seat to fill; versions known to be trained for another
            role are left out (``None``: no role filter)
        :return: member name -> versions, only members with at least one usable version
        """
        return {member: list(versions) for member, versions in self._pool(role).items()}

    def _pool(self, role: str | None) -> dict[str, list[int]]:
        """:meth:`pool` without copies: the lists are the sampler's own (do not modify)."""
        members = self._member_folders() if self.names is None else self.names
        pool = {}
        for member in members:
            versions = self._usable_versions(member, role)
            if versions:
                pool[member] = versions
        return pool

    def _usable_versions(self, member: str, role: str | None) -> list[int]:
        """The member's listed versions that :meth:`_usable` lets through for ``role``.

        Filtering checks every version, so with the thousands of versions of a long run it
        would cost milliseconds at every reset; the result is kept until the listing changes,
        a file is found bad, or a file is found to be of another role (all only grow).
        """
        listed = self._listed_versions(member)
        others = 0  # files known to be of a role other than ``role``
        if role is not None:
            others = sum(self._role_counts.values()) - self._role_counts.get(role, 0)
        stamp = (len(self._bad), others)
        cached = self._usable_cache.get((member, role))
        if cached is not None and cached[1] == stamp and cached[0] == listed:
            return cached[2]
        usable = [
            version
            for version in listed
            if self._usable(str(self.store.path(member, version)), role)
        ]
        self._usable_cache[(member, role)] = (listed, stamp, usable)
        return usable

    def _listing(self, folder: Path, list_now: Any) -> Any:
        """``list_now()`` for ``folder``, cached while the folder's mtime stays the same.

        Adding or removing a file changes its folder's mtime, so snapshots written by any
        process become visible at the next call. A listing taken less than
        :data:`_RACY_NS` after the mtime it saw is not trusted (a write in the same
        timestamp tick would not change the mtime again) and is redone next time.
        """
        try:
            mtime = os.stat(folder).st_mtime_ns
        except OSError:
            self._listings.pop(folder, None)
            return list_now()
        cached = self._listings.get(folder)
        if cached is not None and cached[0] == mtime:
            return cached[1]
        listed = list_now()
        if time.time_ns() - mtime > _RACY_NS:
            self._listings[folder] = (mtime, listed)
        else:
            self._listings.pop(folder, None)
        return listed

    def _listed_versions(self, member: str) -> list[int]:
        """The member's versions on disk (see :meth:`_listing`)."""
        return self._listing(self.store.root / member, lambda: self.store.versions(member))

    def _member_folders(self) -> list[str]:
        """Folders of the store that may hold snapshots, sorted (see :meth:`_listing`)."""

        def list_now() -> list[str]:
            root = self.store.root
            if not root.is_dir():
                return []
            with os.scandir(root) as entries:
                return sorted(e.name for e in entries if not e.name.startswith(".") and e.is_dir())

        return [name for name in self._listing(self.store.root, list_now) if self._valid(name)]

    def _valid(self, name: str) -> bool:
        try:
            self.store.path(name, 1)  # validates the name
        except ValueError:
            return False
        return True

    def eligible_versions(self, versions: list[int]) -> list[int]:
        """The versions in ``[delta * v, v]`` where ``v`` is the newest.

        :param versions: a member's usable versions, ascending
        :return: the drawable subset
        """
        return versions[bisect.bisect_left(versions, self._delta * versions[-1]) :]

    def sample(self, rng: np.random.Generator | None = None, role: str | None = None) -> Opponent:
        """Draw the opponent for the next episode.

        :param rng: random generator (e.g. the env's ``np_random``); default the sampler's own
        :param role: the role of the seat the opponent takes (``"keeper"``, ``"agent1"``...);
            snapshots recorded for another role are skipped, with one warning per file
        :return: a fresh opponent (the caller still calls its ``reset()``); snapshot opponents
            are named ``"<member>/v<version:08d>"``
        """
        rng = self._rng if rng is None else rng
        if self.fixed_opponents:  # no draw without them: the paper's sampling stays as it was
            fixed = self._draw_fixed(rng)
            if fixed is not None:
                return fixed
        while True:
            pool = self._pool(role)
            if not pool:
                self._warn_missing_members()
                return self._initial()
            members = sorted(pool)
            member = members[int(rng.integers(len(members)))]
            eligible = self.eligible_versions(pool[member])
            version = eligible[int(rng.integers(len(eligible)))]
            path = self.store.path(member, version)
            if not self._check_header(path, role):
                continue
            try:
                opponent = self.cache.get(
                    path, deterministic=self.deterministic, name=snapshot_id(member, version)
                )
            except _BAD_FILE_ERRORS as exc:
                # the store turns every problem of a file into a SnapshotError; the others are
                # caught too because one bad file must never end a long run
                self._skip_unusable(path, exc)
                continue
            self.last_opponent_name = opponent.name
            self.last_opponent_member = member
            self.last_opponent_version = version
            self.last_opponent_timestep = opponent.info.timestep
            self.last_opponent_path = path
            return opponent

    def _draw_fixed(self, rng: np.random.Generator) -> Opponent | None:
        """The built-in player of this episode, or ``None`` (with the remaining share)."""
        u = float(rng.random())
        for name, share in self.fixed_opponents.items():
            if u < share:
                return self._played(self._fixed_players[name])
            u -= share
        return None

    def _skip_unusable(self, path: Path, exc: BaseException) -> None:
        """Never draw ``path`` again, with one warning naming it and the cause."""
        self._bad.add(str(path))
        message = (
            str(exc)
            if isinstance(exc, SnapshotError)
            else f"snapshot {path}: {type(exc).__name__}: {' '.join(str(exc).split())}"
        )
        warnings.warn(
            f"OpponentSampler: skipping unusable snapshot {path}: {message}", stacklevel=4
        )

    def _usable(self, path: str, role: str | None) -> bool:
        """Whether ``path`` may be drawn for a seat of ``role`` (as far as is known yet)."""
        if path in self._bad:
            return False
        recorded = self._roles.get(path)
        return role is None or recorded is None or recorded == role

    def _check_header(self, path: Path, role: str | None) -> bool:
        """Read a drawn file's header once; refuse it for another game or another role.

        :return: whether the file may play the seat of ``role``
        """
        key = str(path)
        if key not in self._roles:
            try:
                info: SnapshotInfo = read_info(path)
            except _BAD_FILE_ERRORS as exc:  # one bad file must never end a long run
                self._skip_unusable(path, exc)
                return False
            if self.game is not None and info.game is not None and info.game != self.game:
                self._bad.add(key)
                warnings.warn(
                    f"OpponentSampler: skipping snapshot {path}: it was trained for the game "
                    f"{info.game!r}, this env plays {self.game!r}",
                    stacklevel=3,
                )
                return False
            self._roles[key] = info.role
            if info.role is not None:
                self._role_counts[info.role] = self._role_counts.get(info.role, 0) + 1
        recorded = self._roles[key]
        if role is None or recorded is None or recorded == role:
            return True
        if key not in self._warned_role:
            self._warned_role.add(key)
            warnings.warn(
                f"OpponentSampler: skipping snapshot {path} for the {role} seat: it was "
                f"trained as {recorded}",
                stacklevel=3,
            )
        return False

    def _warn_missing_members(self) -> None:
        """Warn once when the store has snapshots but none of the requested members (a typo in
        ``names`` would otherwise play the initial opponent for the whole run)."""
        if self._warned_missing or self.names is None:
            return
        present = self.store.names()
        if present and not set(self.names) & set(present):
            self._warned_missing = True
            warnings.warn(
                f"OpponentSampler: none of the pool members {self.names} exists in {self.root} "
                f"(it holds {present}); playing the initial opponent "
                f"{self.initial_opponent.name!r} until one does",
                stacklevel=3,
            )

    def retire(self, path: str | os.PathLike[str], reason: str) -> Opponent:
        """Never draw the snapshot at ``path`` again, e.g. because it played a NaN action.

        :param path: the snapshot file
        :param reason: why, for the warning
        :return: the initial opponent, to play on with
        """
        self._bad.add(str(Path(path)))
        self.cache.clear()
        warnings.warn(f"OpponentSampler: retiring snapshot {path}: {reason}", stacklevel=2)
        return self._initial()

    def _initial(self) -> Opponent:
        """The initial opponent, logging the first time the store is found empty."""
        if not self._logged_empty:
            self._logged_empty = True
            where = "" if self.names is None else f" for members {self.names}"
            _logger.info(
                "no usable snapshots in %s%s yet; playing the initial opponent %r",
                self.root,
                where,
                self.initial_opponent.name,
            )
        return self._played(self.initial_opponent)

    def _played(self, opponent: Opponent) -> Opponent:
        """Record a player that is not a snapshot as the last one drawn."""
        self.last_opponent_name = opponent.name
        self.last_opponent_member = None
        self.last_opponent_version = None
        self.last_opponent_timestep = None
        self.last_opponent_path = None
        return opponent
