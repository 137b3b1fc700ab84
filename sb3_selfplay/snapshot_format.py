"""The snapshot file format: one frozen policy in one safetensors file.

A snapshot file is a plain safetensors file. Its tensors are the policy ``state_dict`` (CPU,
keys prefixed ``policy.``), the bounds of Box spaces (``space.observation.low``,
``space.observation.high``, ``space.action.low``, ``space.action.high``, float64, infinities
included) and, when the learner normalized observations, the running mean and variance
(``obs_rms.mean``, ``obs_rms.var``, float64). Its header metadata (str -> str) holds:

* ``format``: ``"sb3_selfplay.snapshot"``;
* ``format_version``: ``"2"`` (version ``"1"`` files, whose Box bounds are JSON lists with
  ``"inf"``/``"nan"`` strings, are still read);
* ``snapshot``: a JSON object with ``name``, ``version``, ``timestep``, ``created`` (Unix time),
  ``policy_class`` (a key of :data:`POLICY_CLASSES`), ``policy_kwargs`` (JSON; classes by
  allowlisted name), ``observation_space`` and ``action_space`` (JSON), ``obs_rms``
  (``null`` or ``{"count", "clip_obs", "epsilon", "shape"}``), ``game`` and ``role``.

:func:`encode_snapshot` turns a policy into such a file's bytes; :func:`read_info` reads a
file's header and :func:`load_snapshot` the whole file. Loads never unpickle anything: only
safetensors and JSON are parsed, and only classes from explicit allowlists are instantiated.
Where files live, how they are named and written is :mod:`sb3_selfplay.store`'s business.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import math
import os
import re
import struct
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from safetensors import safe_open
from safetensors.torch import save as _safetensors_save
from stable_baselines3.common.policies import ActorCriticPolicy

from sb3_selfplay.codecs import (
    POLICY_CLASSES,
    EncodingError,
    box_bounds,
    flat_size,
    json_value,
    policy_class_name,
    policy_kwargs_from_json,
    policy_kwargs_to_json,
    space_from_json,
    space_to_json,
)
from sb3_selfplay.numpy_policy import (
    ActorSpec,
    NumpyActor,
    actor_from_state,
    actor_keys,
    actor_spec,
    actor_state,
    extract_actor,
    state_shapes,
)

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "READABLE_FORMAT_VERSIONS",
    "EncodedSnapshot",
    "ObsStats",
    "PathLike",
    "Snapshot",
    "SnapshotError",
    "SnapshotInfo",
    "check_spaces",
    "encode_snapshot",
    "load_snapshot",
    "read_info",
    "snapshot_id",
]

FORMAT = "sb3_selfplay.snapshot"
FORMAT_VERSION = 2
#: format versions this code reads: 1 kept Box bounds in the JSON, 2 keeps them as tensors
READABLE_FORMAT_VERSIONS = (1, 2)

#: bounds on what a file may make the reader do (see "Reading" below); generous for real
#: policies: the paper's largest is about 1.5 MB with a header of a few KB
_MAX_FILE_BYTES = 256 * 1024 * 1024
_MAX_HEADER_BYTES = 16 * 1024 * 1024
_MAX_JSON_DEPTH = 32
_MAX_INT = 2**63 - 1
_MAX_WIDTH = 2**20
#: a declared policy may be at most this many times bigger than the tensors in its file
_PARAMETER_SLACK = 4
_FLOAT_DTYPES = frozenset({"F16", "BF16", "F32", "F64"})
_JSON_STRING_RE = re.compile(r'"(?:[^"\\]|\\.)*"')
_JSON_OPEN = np.frombuffer(b"[{", dtype=np.uint8)
_JSON_CLOSE = np.frombuffer(b"]}", dtype=np.uint8)
_POLICY_PREFIX = "policy."
_SPACE_PREFIX = "space."
_SPACE_ROLES = ("observation", "action")
_MEAN_KEY = "obs_rms.mean"
_VAR_KEY = "obs_rms.var"

PathLike = str | os.PathLike[str]


class SnapshotError(ValueError):
    """A snapshot cannot be written or read: corrupt, truncated, foreign, or not rebuildable."""


def snapshot_id(name: str, version: int) -> str:
    """The display id of a snapshot, e.g. ``"main/v00000012"``.

    :param name: policy name (store subfolder)
    :param version: snapshot version
    :return: ``"<name>/v<version:08d>"``
    """
    return f"{name}/v{int(version):08d}"


@dataclass(frozen=True)
class ObsStats:
    """Observation-normalization statistics, exactly as SB3's ``VecNormalize`` applies them.

    :param mean: running mean (float64)
    :param var: running variance (float64)
    :param count: number of samples behind the statistics
    :param clip_obs: normalized observations are clipped to ``[-clip_obs, clip_obs]``
    :param epsilon: added to the variance before the square root
    """

    mean: np.ndarray
    var: np.ndarray
    count: float
    clip_obs: float = 10.0
    epsilon: float = 1e-8

    def normalize(self, observation: np.ndarray) -> np.ndarray:
        """Normalize an observation like ``VecNormalize.normalize_obs`` (without updating).

        :param observation: raw observation, shape ``mean.shape`` (or batched)
        :return: ``clip((obs - mean) / sqrt(var + epsilon), -clip_obs, clip_obs)`` as float32
        """
        normalized = np.clip(
            (observation - self.mean) / np.sqrt(self.var + self.epsilon),
            -self.clip_obs,
            self.clip_obs,
        )
        return normalized.astype(np.float32)


@dataclass(frozen=True)
class SnapshotInfo:
    """What a snapshot's header says, read without loading the weights.

    :param path: the snapshot file
    :param name: policy name recorded at save time
    :param version: snapshot version
    :param timestep: learner timestep when the snapshot was taken
    :param created: Unix time of the save
    :param policy_class: key of :data:`POLICY_CLASSES`
    :param policy_kwargs: constructor kwargs in their JSON form (classes by name)
    :param observation_space: the policy's observation space
    :param action_space: the policy's action space
    :param has_obs_stats: whether observation-normalization statistics are stored
    :param format_version: snapshot format version
    :param game: the game the policy was trained in (``None``: not recorded, older files)
    :param role: the role it was trained for in an asymmetric game (``"kicker"``, ...), or
        ``None`` in a symmetric game (it may play either seat) or when not recorded
    """

    path: Path
    name: str
    version: int
    timestep: int
    created: float
    policy_class: str
    policy_kwargs: dict[str, Any]
    observation_space: spaces.Space
    action_space: spaces.Space
    has_obs_stats: bool
    format_version: int = FORMAT_VERSION
    game: str | None = None
    role: str | None = None

    def check_game(self, game: str, here: str, hint: str = "") -> None:
        """Refuse this snapshot where it would play another game, or another reading of it.

        :param game: the observation tag of the game it would play
            (:attr:`~sb3_selfplay.envs.game.TwoPlayerGame.observation_tag`)
        :param here: how the message names that place, e.g. ``"this env plays"``
        :param hint: appended to the message, e.g. what to do instead
        :raises ValueError: the header records a game other than ``game``
        """
        if self.game is not None and self.game != game:
            raise ValueError(
                f"snapshot {self.path} was trained for {self.game!r}; {here} {game!r}{hint}"
            )

    @property
    def id(self) -> str:
        """``"<name>/v<version:08d>"``."""
        return snapshot_id(self.name, self.version)

    @property
    def recurrent(self) -> bool:
        """Whether the policy is recurrent (an LSTM)."""
        return self.policy_class == "RecurrentActorCriticPolicy"


class Snapshot:
    """A loaded snapshot: its policy (CPU, eval mode), header and statistics.

    What the header says (``name``, ``version``, ``timestep``, spaces, ``path``...) is in
    :attr:`info`.

    :func:`load_snapshot` gives the policies :func:`~sb3_selfplay.numpy_policy.actor_spec`
    covers (the paper's MLP and LSTM) their numpy :attr:`actor` straight from the file's
    tensors and builds the torch :attr:`policy` only when it is first asked for, from the
    tensors it kept (the critic's, and the actor's as the numpy arrays hold them); the file
    was checked in full at load. Other policies are built at load.

    :param policy: the rebuilt SB3 policy, or ``None`` when ``build`` makes it on first use
    :param info: the header information
    :param obs_stats: the learner's observation statistics at save time, or ``None``
    :param actor: the numpy copy of the policy's actor, if it is already made
    :param build: makes the policy on first access of :attr:`policy` (when ``policy`` is
        ``None``); called once
    :param held: tensors kept for ``build`` (counted in :attr:`nbytes`; dropped once the
        policy is built)
    """

    def __init__(
        self,
        policy: ActorCriticPolicy | None = None,
        info: SnapshotInfo | None = None,
        obs_stats: ObsStats | None = None,
        *,
        actor: NumpyActor | None = None,
        build: Callable[[], ActorCriticPolicy] | None = None,
        held: dict[str, torch.Tensor] | None = None,
    ) -> None:
        if info is None:
            raise TypeError("Snapshot: info is required")
        if policy is None and build is None:
            raise TypeError("Snapshot: give a policy or a build function")
        self.info = info
        self.obs_stats = obs_stats
        self._policy = policy
        self._build = None if policy is not None else build
        self._held = None if policy is not None else held
        self._actor = actor
        self._actor_made = actor is not None
        self._nbytes: int | None = None

    def __repr__(self) -> str:
        built = "built" if self.policy_built else "not built yet"
        return f"Snapshot({self.info.id}, {self.info.policy_class}, policy {built})"

    @property
    def policy(self) -> ActorCriticPolicy:
        """The SB3 policy (CPU, eval mode, no gradients); built on first access when the
        snapshot was loaded without it.

        :raises SnapshotError: if it cannot be built (not for files :func:`load_snapshot`
            accepted)
        """
        if self._policy is None:
            assert self._build is not None
            self._policy = self._build()
            self._build = self._held = None
            self._nbytes = None
        return self._policy

    @property
    def policy_built(self) -> bool:
        """Whether the torch :attr:`policy` exists yet (accessing it builds it)."""
        return self._policy is not None

    @property
    def actor(self) -> NumpyActor | None:
        """The numpy copy of the policy's actor, or ``None`` for a kind
        :func:`~sb3_selfplay.numpy_policy.extract_actor` does not cover (made from the torch
        policy on first access when the load did not make it)."""
        if not self._actor_made:
            self._actor = extract_actor(self.policy)
            self._actor_made = True
            self._nbytes = None
        return self._actor

    @property
    def nbytes(self) -> int:
        """Bytes of the arrays and tensors this snapshot holds: the numpy actor, the tensors
        kept to build the policy or the built policy's, the observation statistics (not the
        Python objects around them)."""
        if self._nbytes is None:
            total = 0
            if self._actor is not None:
                total += self._actor.nbytes
            if self._policy is not None:
                policy = self._policy
                total += sum(
                    t.nbytes for t in itertools.chain(policy.parameters(), policy.buffers())
                )
            elif self._held:
                total += sum(t.nbytes for t in self._held.values())
            if self.obs_stats is not None:
                total += int(self.obs_stats.mean.nbytes + self.obs_stats.var.nbytes)
            self._nbytes = total
        return self._nbytes


def _space_summary(space: spaces.Space | None) -> str:
    """Short human description of a space for error messages."""
    if space is None:
        return "None"
    if isinstance(space, spaces.Discrete):
        return f"Discrete({int(space.n)})"
    return f"{type(space).__name__}(shape={tuple(space.shape or ())})"


def _spaces_match(expected: spaces.Space, found: spaces.Space) -> bool:
    """Whether two spaces have the same type and shape (bounds are not compared)."""
    if type(expected) is not type(found):
        return False
    if isinstance(expected, spaces.Discrete):
        return int(expected.n) == int(found.n)
    return tuple(expected.shape or ()) == tuple(found.shape or ())


def check_spaces(
    info: SnapshotInfo,
    expected_observation_space: spaces.Space | None = None,
    expected_action_space: spaces.Space | None = None,
) -> None:
    """Check a snapshot's spaces against the spaces of the seat it should play.

    Type and shape are compared (and ``n`` for ``Discrete``); bounds are not.

    :param info: the snapshot's header information
    :param expected_observation_space: the seat's observation space, or ``None`` to skip
    :param expected_action_space: the seat's action space, or ``None`` to skip
    :raises SnapshotError: naming the file, expected and found spaces on a mismatch
    """
    for what, expected, found in (
        ("observation", expected_observation_space, info.observation_space),
        ("action", expected_action_space, info.action_space),
    ):
        if expected is not None and not _spaces_match(expected, found):
            raise SnapshotError(
                f"snapshot {info.path}: {what} space mismatch: expected "
                f"{_space_summary(expected)}, found {_space_summary(found)}"
            )


# --------------------------------------------------------------------------------------------
# Writing


@dataclass(frozen=True)
class EncodedSnapshot:
    """A policy encoded as a snapshot, all but its version: the version is the last thing a
    writer knows (a concurrent writer may take the one it meant), so the bytes are made per
    version by :meth:`to_bytes` from what is encoded once.

    :param tensors: the file's tensors (policy ``state_dict`` copies on CPU, Box bounds,
        observation statistics), by key
    :param record: the ``snapshot`` metadata object without ``version``
    """

    tensors: dict[str, torch.Tensor]
    record: dict[str, Any]

    def to_bytes(self, version: int) -> bytes:
        """The snapshot file's bytes for ``version``.

        :param version: the snapshot version (>= 1)
        :return: the safetensors bytes, ``format``, ``format_version`` and ``snapshot``
            metadata included
        """
        if isinstance(version, bool) or int(version) != version or version < 1:
            raise ValueError(f"snapshot version must be an integer >= 1, got {version!r}")
        record = {**self.record, "version": int(version)}
        metadata = {
            "format": FORMAT,
            "format_version": str(FORMAT_VERSION),
            "snapshot": json.dumps(record, allow_nan=False, sort_keys=True),
        }
        return _safetensors_save(self.tensors, metadata=metadata)


def encode_snapshot(
    policy: ActorCriticPolicy,
    *,
    name: str,
    timestep: int,
    obs_rms: Any = None,
    clip_obs: float = 10.0,
    epsilon: float = 1e-8,
    game: str | None = None,
    role: str | None = None,
) -> EncodedSnapshot:
    """Encode ``policy`` as a snapshot (the creation time is now); the version comes with
    :meth:`EncodedSnapshot.to_bytes`.

    :param policy: an SB3 ``ActorCriticPolicy`` (PPO ``MlpPolicy``) or sb3-contrib
        ``RecurrentActorCriticPolicy`` (``MlpLstmPolicy``)
    :param name: policy name recorded in the file
    :param timestep: the learner's timestep (e.g. ``model.num_timesteps``)
    :param obs_rms: the learner's observation ``RunningMeanStd`` (anything with ``mean``,
        ``var`` and ``count``), or ``None`` when observations are not normalized
    :param clip_obs: the normalizer's ``clip_obs``
    :param epsilon: the normalizer's ``epsilon``
    :param game: the game the policy plays (recorded so samplers can refuse other games)
    :param role: its role in an asymmetric game (``None`` in symmetric games)
    :return: the encoded snapshot
    :raises ValueError: if ``timestep`` is not an integer >= 0 or ``obs_rms`` does not fit
        the policy's observation shape
    :raises SnapshotError: if the policy cannot be represented
    """
    if isinstance(timestep, bool) or int(timestep) != timestep or timestep < 0:
        raise ValueError(f"timestep must be an integer >= 0, got {timestep!r}")
    try:
        class_name = policy_class_name(policy)
        kwargs = policy_kwargs_to_json(policy)
        observation_space = space_to_json(policy.observation_space, bounds=False)
        action_space = space_to_json(policy.action_space, bounds=False)
    except EncodingError as exc:
        raise SnapshotError(str(exc)) from exc
    tensors = {
        _POLICY_PREFIX + key: value.detach().to("cpu").clone().contiguous()
        for key, value in policy.state_dict().items()
    }
    for which, space in (
        ("observation", policy.observation_space),
        ("action", policy.action_space),
    ):
        if isinstance(space, spaces.Box):
            low, high = box_bounds(space)
            tensors[f"{_SPACE_PREFIX}{which}.low"] = torch.from_numpy(low)
            tensors[f"{_SPACE_PREFIX}{which}.high"] = torch.from_numpy(high)
    obs_json = None
    if obs_rms is not None:
        mean = np.asarray(obs_rms.mean, dtype=np.float64)
        var = np.asarray(obs_rms.var, dtype=np.float64)
        shape = tuple(policy.observation_space.shape or ())
        if mean.shape != var.shape or mean.shape != shape:
            raise ValueError(
                f"obs_rms shapes (mean {mean.shape}, var {var.shape}) do not match the "
                f"policy's observation shape {shape}"
            )
        tensors[_MEAN_KEY] = torch.from_numpy(mean.copy())
        tensors[_VAR_KEY] = torch.from_numpy(var.copy())
        try:
            obs_json = {
                "count": json_value(float(obs_rms.count), "obs_rms.count"),
                "clip_obs": json_value(float(clip_obs), "clip_obs"),
                "epsilon": json_value(float(epsilon), "epsilon"),
                "shape": list(mean.shape),
            }
        except EncodingError as exc:
            raise SnapshotError(str(exc)) from exc
    record: dict[str, Any] = {
        "name": name,
        "timestep": int(timestep),
        "created": time.time(),
        "policy_class": class_name,
        "policy_kwargs": kwargs,
        "observation_space": observation_space,
        "action_space": action_space,
        "obs_rms": obs_json,
        "game": None if game is None else str(game),
        "role": None if role is None else str(role),
    }
    return EncodedSnapshot(tensors=tensors, record=record)


# --------------------------------------------------------------------------------------------
# Reading
#
# Everything read from a file is bounded before it is parsed or allocated, so one hostile file
# costs little and always ends in a SnapshotError naming it: the file size is checked before the
# safetensors header is read, the JSON is checked for nesting depth before ``json.loads`` and
# parsed with integers, floats and constants bounded, and the declared policy is compared with
# the tensors in the file before it is built.


def _refuse_constant(name: str) -> Any:
    """``json.loads`` hook: refuse ``NaN``, ``Infinity`` and ``-Infinity``."""
    raise ValueError(f"non-finite JSON number {name}")


def _bounded_int(text: str) -> int:
    """``json.loads`` hook: an integer that fits in int64 (bounds e.g. ``10**30``)."""
    if len(text) > 20:
        raise ValueError(f"integer {text[:24]}... is too large")
    value = int(text)
    if not -_MAX_INT <= value <= _MAX_INT:
        raise ValueError(f"integer {value} is too large")
    return value


def _finite_float(text: str) -> float:
    """``json.loads`` hook: a finite float (``1e999`` overflows to infinity and is refused)."""
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"number {text[:24]} is not finite")
    return value


def _json_depth(text: str) -> int:
    """The bracket nesting depth of a JSON text (brackets inside strings do not count)."""
    stripped = _JSON_STRING_RE.sub('""', text)
    codes = np.frombuffer(stripped.encode("utf-8", "surrogatepass"), dtype=np.uint8)
    steps = np.isin(codes, _JSON_OPEN).astype(np.int64) - np.isin(codes, _JSON_CLOSE)
    return int(np.cumsum(steps).max(initial=0))


def _loads_bounded(text: Any, what: str) -> Any:
    """Parse JSON metadata with its size, nesting and numbers bounded.

    :param text: the JSON text
    :param what: what it is, for error messages
    :return: the parsed value
    :raises ValueError: if the text is not a string, too big, too deep or holds a bad number
    """
    if not isinstance(text, str):
        raise ValueError(f"{what} is not a string")
    if len(text) > _MAX_HEADER_BYTES:
        raise ValueError(f"{what} is too large ({len(text)} characters)")
    # a text with few opening brackets cannot nest deeper than their number: a snapshot's own
    # header skips the scan
    if text.count("[") + text.count("{") > _MAX_JSON_DEPTH:
        depth = _json_depth(text)
        if depth > _MAX_JSON_DEPTH:
            raise ValueError(f"{what} is nested {depth} deep (at most {_MAX_JSON_DEPTH})")
    try:
        return json.loads(
            text,
            parse_int=_bounded_int,
            parse_float=_finite_float,
            parse_constant=_refuse_constant,
        )
    except json.JSONDecodeError as exc:
        raise ValueError(f"{what} is not valid JSON ({exc})") from None


@dataclass(frozen=True)
class _Header:
    """What a snapshot file declares, parsed once: the info, the raw record and tensor shapes."""

    info: SnapshotInfo
    record: dict[str, Any]
    shapes: dict[str, tuple[int, ...]]
    dtypes: dict[str, str]


def _read_header(path: Path) -> _Header:
    """Read and validate a snapshot's header without loading its tensors.

    :param path: the snapshot file
    :return: the parsed header
    :raises SnapshotError: naming the file if it is unreadable, too big, corrupt or foreign
    """
    with contextlib.ExitStack() as stack:
        return _open_header(path, stack)[0]


def _open_header(path: Path, stack: contextlib.ExitStack) -> tuple[_Header, Any]:
    """:func:`_read_header`, and the open safetensors file (closed with ``stack``) that the
    tensors can then be read from: header and tensors come from one open file."""
    try:
        size = path.stat().st_size
        with open(path, "rb") as handle:
            prefix = handle.read(8)
    except OSError as exc:
        raise SnapshotError(f"snapshot {path}: cannot read ({exc})") from exc
    # the size is checked before anything is parsed: a sparse 1 TiB file costs one stat
    if size > _MAX_FILE_BYTES:
        raise SnapshotError(
            f"snapshot {path}: file is {size} bytes, more than the {_MAX_FILE_BYTES} a snapshot "
            "may have"
        )
    if len(prefix) < 8:
        raise SnapshotError(f"snapshot {path}: file too short ({size} bytes) to be safetensors")
    (header_len,) = struct.unpack("<Q", prefix)
    if header_len == 0 or header_len > _MAX_HEADER_BYTES or 8 + header_len > size:
        raise SnapshotError(
            f"snapshot {path}: not a safetensors file or truncated "
            f"(header length {header_len}, file has {size} bytes)"
        )
    try:
        handle = stack.enter_context(safe_open(str(path), framework="pt"))
        meta = handle.metadata()
        shapes: dict[str, tuple[int, ...]] = {}
        dtypes: dict[str, str] = {}
        for key in handle.keys():
            tensor_slice = handle.get_slice(key)
            shapes[key] = tuple(int(n) for n in tensor_slice.get_shape())
            dtypes[key] = str(tensor_slice.get_dtype())
    except Exception as exc:  # safetensors raises its own error types on corrupt data
        raise SnapshotError(
            f"snapshot {path}: not a safetensors file, corrupt or truncated ({_one_line(exc)})"
        ) from exc
    if not isinstance(meta, dict):
        raise SnapshotError(f"snapshot {path}: no sb3_selfplay metadata in the safetensors header")
    if meta.get("format") != FORMAT:
        raise SnapshotError(
            f"snapshot {path}: not an sb3_selfplay snapshot (format {meta.get('format')!r})"
        )
    found_version = meta.get("format_version")
    if found_version not in [str(v) for v in READABLE_FORMAT_VERSIONS]:
        raise SnapshotError(
            f"snapshot {path}: unsupported format version {found_version!r} "
            f"(this sb3_selfplay reads versions {list(READABLE_FORMAT_VERSIONS)})"
        )
    if "snapshot" not in meta:
        raise SnapshotError(f"snapshot {path}: missing or corrupt 'snapshot' metadata")
    try:
        data = _loads_bounded(meta["snapshot"], "'snapshot' metadata")
    except ValueError as exc:
        raise SnapshotError(
            f"snapshot {path}: missing or corrupt 'snapshot' metadata ({exc})"
        ) from exc
    if not isinstance(data, dict):
        raise SnapshotError(f"snapshot {path}: 'snapshot' metadata is not a JSON object")
    bounds = _read_bounds(path, shapes, dtypes, handle)
    info = _info_from_record(data, path, bounds, int(found_version))
    return _Header(info=info, record=data, shapes=shapes, dtypes=dtypes), handle


def _bound_keys(shapes: dict[str, tuple[int, ...]]) -> frozenset[str]:
    """The keys of the space bounds :func:`_read_bounds` reads."""
    return frozenset(
        f"{_SPACE_PREFIX}{role}.{end}"
        for role in _SPACE_ROLES
        if f"{_SPACE_PREFIX}{role}.low" in shapes
        for end in ("low", "high")
    )


def _read_bounds(
    path: Path, shapes: dict[str, tuple[int, ...]], dtypes: dict[str, str], handle: Any
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The Box bounds stored as tensors (format 2), by role; small, and checked to be so."""
    keys = {
        role: (f"{_SPACE_PREFIX}{role}.low", f"{_SPACE_PREFIX}{role}.high")
        for role in _SPACE_ROLES
        if f"{_SPACE_PREFIX}{role}.low" in shapes
    }
    for pair in keys.values():
        for key in pair:
            if key not in shapes or dtypes[key] != "F64" or math.prod(shapes[key]) > 2**24:
                raise SnapshotError(
                    f"snapshot {path}: space bounds {key} are missing, not float64 or too large"
                )
    if not keys:
        return {}
    try:
        return {
            role: (handle.get_tensor(low).numpy(), handle.get_tensor(high).numpy())
            for role, (low, high) in keys.items()
        }
    except Exception as exc:  # safetensors raises its own error types on corrupt data
        raise SnapshotError(f"snapshot {path}: corrupt space bounds ({_one_line(exc)})") from exc


def _bounded_count(value: Any, what: str, low: int = 0, high: int = _MAX_INT) -> int:
    """An integer field in ``[low, high]`` (bools and floats are refused)."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"{what} must be an integer, got {value!r}")
    if not low <= value <= high:
        raise ValueError(f"{what} must be in [{low}, {high}], got {value}")
    return value


def _finite_number(value: Any, what: str, low: float = -math.inf) -> float:
    """A finite number field ``>= low`` (bools are refused)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{what} must be a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number) or number < low:
        raise ValueError(f"{what} must be a finite number >= {low}, got {value!r}")
    return number


def _info_from_record(
    data: dict[str, Any],
    path: Path,
    bounds: dict[str, tuple[np.ndarray, np.ndarray]],
    format_version: int,
) -> SnapshotInfo:
    """Validate the parsed ``snapshot`` metadata and build the :class:`SnapshotInfo`."""
    class_name = data.get("policy_class")
    if not isinstance(class_name, str) or class_name not in POLICY_CLASSES:
        raise SnapshotError(
            f"snapshot {path}: unknown policy class {class_name!r} "
            f"(allowed: {sorted(POLICY_CLASSES)})"
        )
    try:
        obs_rms = data["obs_rms"]
        if obs_rms is not None:
            if not isinstance(obs_rms, dict):
                raise ValueError("obs_rms must be null or an object")
            _finite_number(obs_rms["count"], "obs_rms.count", low=0.0)
            if _finite_number(obs_rms["clip_obs"], "obs_rms.clip_obs", low=0.0) <= 0.0:
                raise ValueError("obs_rms.clip_obs must be > 0")
            if _finite_number(obs_rms["epsilon"], "obs_rms.epsilon", low=0.0) <= 0.0:
                raise ValueError("obs_rms.epsilon must be > 0")
        policy_kwargs = data["policy_kwargs"]
        policy_kwargs_from_json(class_name, policy_kwargs)  # validate now, fail early
        name = data["name"]
        if not isinstance(name, str):
            raise ValueError(f"name must be a string, got {type(name).__name__}")
        return SnapshotInfo(
            path=path,
            name=name,
            version=_bounded_count(data["version"], "version", low=1),
            timestep=_bounded_count(data["timestep"], "timestep"),
            created=_finite_number(data["created"], "created"),
            policy_class=class_name,
            policy_kwargs=policy_kwargs,
            observation_space=space_from_json(data["observation_space"], bounds.get("observation")),
            action_space=space_from_json(data["action_space"], bounds.get("action")),
            has_obs_stats=obs_rms is not None,
            format_version=format_version,
            game=_optional_str(data.get("game"), "game"),
            role=_optional_str(data.get("role"), "role"),
        )
    except KeyError as exc:
        raise SnapshotError(f"snapshot {path}: missing metadata key {exc}") from exc
    except (TypeError, ValueError, OverflowError) as exc:
        raise SnapshotError(f"snapshot {path}: invalid metadata ({_one_line(exc)})") from exc


def _optional_str(value: Any, what: str) -> str | None:
    if value is not None and not isinstance(value, str):
        raise ValueError(f"{what} must be null or a string, got {type(value).__name__}")
    return value


def read_info(path: PathLike) -> SnapshotInfo:
    """Read a snapshot's header only (no weights are loaded).

    :param path: the snapshot file
    :return: the header information
    :raises SnapshotError: if the file is missing, too big, corrupt, truncated or foreign
    """
    return _read_header(Path(path)).info


def _declared_parameter_bound(info: SnapshotInfo) -> int:
    """An upper bound of the number of parameters the declared policy allocates.

    It is computed from the header alone, before anything is built, so that a header declaring
    huge layers is refused for the price of some arithmetic. It counts every layer the declared
    architecture can build (both LSTMs, both features extractors), so it is at most about twice
    the real count of a genuine file.

    :param info: the header information
    :return: the bound (a Python int: no overflow)
    :raises ValueError: if the declared architecture cannot be read
    """
    kwargs = info.policy_kwargs
    features = flat_size(info.observation_space)
    actions = flat_size(info.action_space)
    total = 0
    if kwargs.get("features_extractor_class") == "ReLUEmbedding":
        extractor_kwargs = kwargs.get("features_extractor_kwargs") or {}
        if not isinstance(extractor_kwargs, dict):
            raise ValueError("features_extractor_kwargs must be an object")
        width = _bounded_count(
            extractor_kwargs.get("features_dim", 128), "features_dim", 1, _MAX_WIDTH
        )
        total += 2 * (features + 1) * width
        features = width
    if info.recurrent:
        hidden = _bounded_count(
            kwargs.get("lstm_hidden_size", 256), "lstm_hidden_size", 1, _MAX_WIDTH
        )
        layers = _bounded_count(kwargs.get("n_lstm_layers", 1), "n_lstm_layers", 1, 64)
        lstm = 4 * hidden * (features + hidden + 2) + (layers - 1) * 4 * hidden * (2 * hidden + 2)
        total += 2 * lstm + (features + 1) * hidden
        features = hidden
    arch = kwargs.get("net_arch")
    if arch is None:
        arch = [64, 64]
    if isinstance(arch, list):
        pi, vf = arch, arch
    elif isinstance(arch, dict) and set(arch) <= {"pi", "vf"}:
        pi, vf = arch.get("pi", []), arch.get("vf", [])
    else:
        raise ValueError(f"net_arch must be a list or {{'pi': [...], 'vf': [...]}}, got {arch!r}")
    last = {}
    for branch, widths in (("pi", pi), ("vf", vf)):
        if not isinstance(widths, list):
            raise ValueError(f"net_arch {branch} must be a list of layer widths")
        previous = features
        for width in widths:
            width = _bounded_count(width, f"net_arch {branch} width", 1, _MAX_WIDTH)
            total += (previous + 1) * width
            previous = width
        last[branch] = previous
    # action head, log-std (a matrix with gSDE) and value head
    total += (last["pi"] + 1) * actions + actions * (last["pi"] + 1) + last["vf"] + 1
    return total


def _check_declared_tensors(header: _Header, path: Path) -> None:
    """Refuse, before building anything, a header whose policy does not fit its own tensors."""
    info = header.info
    policy_elements = 0
    for key, shape in header.shapes.items():
        if key.startswith(_POLICY_PREFIX):
            policy_elements += math.prod(shape)
            if header.dtypes[key] not in _FLOAT_DTYPES:
                raise SnapshotError(
                    f"snapshot {path}: policy tensor {key} has dtype {header.dtypes[key]}, "
                    "expected a floating-point type"
                )
    if not policy_elements:
        raise SnapshotError(f"snapshot {path}: no policy tensors in the file")
    try:
        bound = _declared_parameter_bound(info)
    except (TypeError, ValueError) as exc:
        raise SnapshotError(
            f"snapshot {path}: cannot rebuild {info.policy_class} ({_one_line(exc)})"
        ) from exc
    # a genuine file holds every parameter of its policy, so a policy much bigger than the
    # file's tensors is a lie that would only cost memory and time to find out
    if bound > _PARAMETER_SLACK * policy_elements + 4096:
        raise SnapshotError(
            f"snapshot {path}: the declared {info.policy_class} would have up to {bound} "
            f"parameters but the file holds only {policy_elements} policy values"
        )
    if info.has_obs_stats:
        expected = (
            tuple(info.observation_space.shape)
            if isinstance(info.observation_space, spaces.Box)
            else None
        )
        for key in (_MEAN_KEY, _VAR_KEY):
            if key not in header.shapes:
                raise SnapshotError(f"snapshot {path}: missing observation statistics '{key}'")
            if header.dtypes[key] not in _FLOAT_DTYPES:
                raise SnapshotError(
                    f"snapshot {path}: observation statistics {key} have dtype "
                    f"{header.dtypes[key]}, expected a floating-point type"
                )
        if header.shapes[_MEAN_KEY] != header.shapes[_VAR_KEY] or (
            "shape" in header.record["obs_rms"]
            and list(header.shapes[_MEAN_KEY]) != header.record["obs_rms"]["shape"]
        ):
            raise SnapshotError(
                f"snapshot {path}: observation statistics have inconsistent shapes "
                f"(mean {header.shapes[_MEAN_KEY]}, var {header.shapes[_VAR_KEY]})"
            )
        if expected is not None and header.shapes[_MEAN_KEY] != expected:
            raise SnapshotError(
                f"snapshot {path}: observation statistics shape {header.shapes[_MEAN_KEY]} does "
                f"not match the observation space shape {expected}"
            )


def _load_tensors(
    path: Path, handle: Any, skip: frozenset[str] = frozenset()
) -> dict[str, torch.Tensor]:
    """The file's tensors (from its open safetensors ``handle``) but those in ``skip`` (the
    space bounds the header read), each checked to hold finite values only."""
    tensors: dict[str, torch.Tensor] = {}
    try:
        for key in handle.keys():
            if key not in skip:
                tensors[key] = handle.get_tensor(key)
    except Exception as exc:  # safetensors raises its own error types on corrupt data
        raise SnapshotError(
            f"snapshot {path}: corrupt or truncated tensor data ({_one_line(exc)})"
        ) from exc
    for key, tensor in tensors.items():
        # a NaN weight would only show up as a NaN action, far from the file that caused it
        # (space bounds may be infinite)
        if key.startswith(_SPACE_PREFIX):
            continue
        if tensor.is_floating_point() and not _all_finite(tensor):
            raise SnapshotError(f"snapshot {path}: tensor {key} holds NaN or infinite values")
    return tensors


def _all_finite(tensor: torch.Tensor) -> bool:
    """Whether a floating-point CPU tensor holds finite values only (numpy's check: torch's is
    about 20 times slower on the tensors of a policy)."""
    if tensor.dtype == torch.bfloat16:  # numpy has no bfloat16; float32 holds it exactly
        tensor = tensor.to(torch.float32)
    return bool(np.isfinite(tensor.numpy()).all())


def _obs_stats_from(
    record: dict[str, Any], tensors: dict[str, torch.Tensor], path: Path
) -> ObsStats | None:
    """Build the :class:`ObsStats` from the (validated) metadata and tensors, or ``None``."""
    obs_rms = record["obs_rms"]
    if obs_rms is None:
        return None
    mean = tensors[_MEAN_KEY].numpy().astype(np.float64)
    var = tensors[_VAR_KEY].numpy().astype(np.float64)
    if (var < 0).any():
        raise SnapshotError(f"snapshot {path}: observation statistics have a negative variance")
    return ObsStats(
        mean=mean,
        var=var,
        count=float(obs_rms["count"]),
        clip_obs=float(obs_rms["clip_obs"]),
        epsilon=float(obs_rms["epsilon"]),
    )


def _one_line(exc: BaseException) -> str:
    """An exception message on one line."""
    return _one_line_text(str(exc))


def _one_line_text(text: str) -> str:
    """A message on one line."""
    return " ".join(text.split())


def _zero_schedule(_progress: float) -> float:
    """Dummy learning-rate schedule for rebuilt (inference-only) policies."""
    return 0.0


def load_snapshot(
    path: PathLike,
    *,
    expected_observation_space: spaces.Space | None = None,
    expected_action_space: spaces.Space | None = None,
) -> Snapshot:
    """Load a snapshot file; its policy is on CPU in eval mode.

    Nothing in the file is executed: the header is JSON, the tensors are safetensors, and the
    policy is built from allowlisted classes. The global torch RNG is left untouched. Before
    anything is built, the file size, header, numbers and declared architecture are bounded
    and checked against the tensors; every tensor and statistic must be finite, and the policy
    tensors must be exactly the declared policy's (names and shapes).

    For the kinds :func:`~sb3_selfplay.numpy_policy.actor_spec` covers (the paper's MLP and
    LSTM policies) the tensors are checked against the declared architecture's
    (:func:`~sb3_selfplay.numpy_policy.state_shapes`) without building torch modules, the
    numpy :attr:`Snapshot.actor` is made from them, and the torch policy is built on the first
    access of :attr:`Snapshot.policy`. A file refused either way is refused with the same
    message.

    :param path: the snapshot file
    :param expected_observation_space: if given, the snapshot's observation space must match
    :param expected_action_space: if given, the snapshot's action space must match
    :return: the loaded snapshot
    :raises SnapshotError: naming the file, if it is unreadable, too big, corrupt, truncated,
        foreign, non-finite, not rebuildable, or its spaces do not match the expected ones
    """
    path = Path(path)
    with contextlib.ExitStack() as stack:
        header, handle = _open_header(path, stack)
        info = header.info
        check_spaces(info, expected_observation_space, expected_action_space)
        _check_declared_tensors(header, path)
        tensors = _load_tensors(path, handle, skip=_bound_keys(header.shapes))
    obs_stats = _obs_stats_from(header.record, tensors, path)
    state_dict = {
        key[len(_POLICY_PREFIX) :]: value
        for key, value in tensors.items()
        if key.startswith(_POLICY_PREFIX)
    }
    spec = actor_spec(
        info.policy_class, info.policy_kwargs, info.observation_space, info.action_space
    )
    if spec is None:
        policy = _build_policy(path, info, state_dict)
        return Snapshot(policy=policy, info=info, obs_stats=obs_stats)
    _check_state_dict(path, info.policy_class, state_shapes(spec), state_dict)
    actor = actor_from_state(spec, state_dict)
    recovered = actor_keys(spec)
    # copies: safetensors' tensors map the file, which an entry must not keep open
    held = {key: value.clone() for key, value in state_dict.items() if key not in recovered}

    build = _LazyPolicy(path, info, spec, actor, held)
    return Snapshot(info=info, obs_stats=obs_stats, actor=actor, build=build, held=held)


@dataclass(frozen=True)
class _LazyPolicy:
    """Builds a directly loaded snapshot's torch policy from its numpy actor and the tensors
    it kept (a class, not a closure, so that a snapshot pickles)."""

    path: Path
    info: SnapshotInfo
    spec: ActorSpec
    actor: NumpyActor
    held: dict[str, torch.Tensor]

    def __call__(self) -> ActorCriticPolicy:
        state = {**self.held, **actor_state(self.spec, self.actor)}
        return _build_policy(self.path, self.info, state)


def _check_state_dict(
    path: Path,
    class_name: str,
    expected: dict[str, tuple[int, ...]],
    state_dict: dict[str, torch.Tensor],
) -> None:
    """Refuse policy tensors that do not fit the declared policy, as :func:`_build_policy`
    would (the same checks, the same messages: ``load_state_dict``'s for shapes)."""
    missing = sorted(set(expected) - set(state_dict))
    unexpected = sorted(set(state_dict) - set(expected))
    if missing or unexpected:
        raise SnapshotError(
            f"snapshot {path}: policy tensors do not fit {class_name} "
            f"(missing {missing}, unexpected {unexpected})"
        )
    errors = [
        f"size mismatch for {key}: copying a param with shape {state_dict[key].shape} from "
        f"checkpoint, the shape in current model is {torch.Size(shape)}."
        for key, shape in expected.items()
        if state_dict[key].shape != shape
    ]
    if errors:
        message = f"Error(s) in loading state_dict for {class_name}:\n\t" + "\n\t".join(errors)
        raise SnapshotError(
            f"snapshot {path}: policy tensors do not fit {class_name} ({_one_line_text(message)})"
        )


def _build_policy(
    path: Path, info: SnapshotInfo, state_dict: dict[str, torch.Tensor]
) -> ActorCriticPolicy:
    """Build the declared torch policy and load ``state_dict`` into it, refusing what does not
    fit; CPU, eval mode, no gradients, the global torch RNG untouched."""
    policy_cls = POLICY_CLASSES[info.policy_class]
    try:
        kwargs = policy_kwargs_from_json(info.policy_class, info.policy_kwargs)
        # The weights are overwritten below: skip the orthogonal initialization (QR
        # decompositions, the costliest part of a rebuild), keep the recorded setting.
        with torch.random.fork_rng(devices=[]):
            policy = policy_cls(
                info.observation_space,
                info.action_space,
                _zero_schedule,
                **{**kwargs, "ortho_init": False},
            )
        policy.ortho_init = kwargs.get("ortho_init", True)
        policy = policy.to("cpu")
    except (AssertionError, TypeError, ValueError, RuntimeError, KeyError) as exc:
        raise SnapshotError(
            f"snapshot {path}: cannot rebuild {info.policy_class} ({_one_line(exc)})"
        ) from exc
    expected_keys = set(policy.state_dict())
    missing = sorted(expected_keys - set(state_dict))
    unexpected = sorted(set(state_dict) - expected_keys)
    if missing or unexpected:
        raise SnapshotError(
            f"snapshot {path}: policy tensors do not fit {info.policy_class} "
            f"(missing {missing}, unexpected {unexpected})"
        )
    try:
        policy.load_state_dict(state_dict, strict=True)
    except RuntimeError as exc:  # shape mismatches
        raise SnapshotError(
            f"snapshot {path}: policy tensors do not fit {info.policy_class} ({_one_line(exc)})"
        ) from exc
    policy.set_training_mode(False)
    for parameter in policy.parameters():
        parameter.requires_grad_(False)
    return policy
