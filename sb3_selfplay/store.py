"""Snapshot store: frozen copies of a learner's policy, one safetensors file each.

Layout::

    root/
      main/                        # one folder per policy name (a pool member, a role, ...)
        v00000001.safetensors
        v00000002.safetensors
        .v00000003.<host>.<pid>.<random>.tmp  # a write in progress; ignored by every listing,
                                              # removed by the next save once its writer died

Each file is one snapshot in the format of :mod:`sb3_selfplay.snapshot_format` (tensors,
header metadata, what a load checks); this module names, lists and writes the files. The
format's public names are re-exported here.

Writes are atomic: the bytes go to a hidden temp file in the same folder, are fsynced, and are
hard-linked to the final name, which fails if that name exists (nothing is ever overwritten).
Files are created like ordinary files (mode 0666 less the umask).
"""

from __future__ import annotations

import contextlib
import os
import re
import secrets
import socket
import time
from pathlib import Path
from typing import Any

from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy

from sb3_selfplay.codecs import ACTIVATION_FUNCTIONS, FEATURES_EXTRACTORS, POLICY_CLASSES
from sb3_selfplay.snapshot_format import (
    FORMAT,
    FORMAT_VERSION,
    READABLE_FORMAT_VERSIONS,
    ObsStats,
    PathLike,
    Snapshot,
    SnapshotError,
    SnapshotInfo,
    check_spaces,
    encode_snapshot,
    load_snapshot,
    read_info,
    snapshot_id,
)

__all__ = [
    "ACTIVATION_FUNCTIONS",
    "DEFAULT_NAME",
    "FEATURES_EXTRACTORS",
    "FORMAT",
    "FORMAT_VERSION",
    "READABLE_FORMAT_VERSIONS",
    "POLICY_CLASSES",
    "SUFFIX",
    "ObsStats",
    "Snapshot",
    "SnapshotError",
    "SnapshotInfo",
    "SnapshotStore",
    "check_spaces",
    "load_snapshot",
    "read_info",
    "snapshot_id",
]

DEFAULT_NAME = "main"
SUFFIX = ".safetensors"

_FILE_RE = re.compile(r"^v(\d{8,})" + re.escape(SUFFIX) + r"$")
_NAME_RE = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.\-]*$")
_TMP_SUFFIX = ".tmp"
_TMP_RE = re.compile(r"^\.v\d{8,}\..*" + re.escape(_TMP_SUFFIX) + "$")
#: temp names written since writer ids are recorded: .v<version>.<host>.<pid>.<random>.tmp
_TMP_WRITER_RE = re.compile(
    r"^\.v\d{8,}\.(?P<host>[A-Za-z0-9_-]+)\.(?P<pid>\d+)\.[0-9a-f]+" + re.escape(_TMP_SUFFIX) + "$"
)
_STALE_TEMP_SECONDS = 3600.0

SnapshotRef = PathLike | tuple[str, int]


def _validate_name(name: str) -> str:
    """A policy name must be a plain, visible folder name."""
    if not isinstance(name, str) or not _NAME_RE.match(name):
        raise ValueError(
            f"invalid snapshot name {name!r}: use letters, digits, '_', '-', '.' "
            "(not starting with '.' or '-', no path separators)"
        )
    return name


def _host_tag() -> str:
    """This host's name as it may appear in a temp file name (no dots: they separate fields)."""
    return re.sub(r"[^A-Za-z0-9_-]", "-", socket.gethostname())[:64] or "host"


def _pid_alive(pid: int) -> bool:
    """Whether a process with this id runs on this host."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True  # it exists (another user's), or the id is odd: leave it to the age rule
    return True


def _fsync_dir(directory: Path) -> None:
    """Best-effort fsync of a directory so a new entry survives a crash."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


class SnapshotStore:
    """A directory of policy snapshots, one subfolder per policy name.

    :param root: the store directory (created on the first save)
    """

    def __init__(self, root: PathLike) -> None:
        self.root = Path(root)

    def __repr__(self) -> str:
        return f"SnapshotStore({str(self.root)!r})"

    # ---- listing

    def names(self) -> list[str]:
        """Policy names that have at least one snapshot file, sorted.

        :return: subfolder names (hidden folders and folders without snapshots are skipped)
        """
        if not self.root.is_dir():
            return []
        found = []
        with os.scandir(self.root) as entries:
            for entry in entries:
                if entry.name.startswith(".") or not _NAME_RE.match(entry.name):
                    continue
                if entry.is_dir() and self.versions(entry.name):
                    found.append(entry.name)
        return sorted(found)

    def versions(self, name: str = DEFAULT_NAME) -> list[int]:
        """Versions of ``name`` on disk, ascending (temp files and other files are ignored).

        :param name: policy name
        :return: sorted versions, empty if there are none
        """
        folder = self.root / _validate_name(name)
        if not folder.is_dir():
            return []
        found = []
        with os.scandir(folder) as entries:
            for entry in entries:
                match = _FILE_RE.match(entry.name)
                if match and entry.is_file():
                    found.append(int(match.group(1)))
        return sorted(found)

    def latest_version(self, name: str = DEFAULT_NAME) -> int | None:
        """The newest version of ``name``.

        :param name: policy name
        :return: the newest version, or ``None`` if there is none
        """
        versions = self.versions(name)
        return versions[-1] if versions else None

    def path(self, name: str, version: int) -> Path:
        """Where snapshot ``version`` of ``name`` lives (whether or not it exists).

        :param name: policy name
        :param version: snapshot version (>= 1)
        :return: ``root/<name>/v<version:08d>.safetensors``
        """
        if isinstance(version, bool) or int(version) != version or version < 1:
            raise ValueError(f"snapshot version must be an integer >= 1, got {version!r}")
        return self.root / _validate_name(name) / f"v{int(version):08d}{SUFFIX}"

    def _resolve(self, ref: SnapshotRef) -> Path:
        """A snapshot reference (path or ``(name, version)``) as a path."""
        if isinstance(ref, tuple):
            if len(ref) != 2:
                raise ValueError(f"a snapshot reference tuple must be (name, version), got {ref!r}")
            return self.path(ref[0], ref[1])
        return Path(ref)

    # ---- reading

    def info(self, ref: SnapshotRef) -> SnapshotInfo:
        """Read a snapshot's header only.

        :param ref: a file path or ``(name, version)``
        :return: the header information
        :raises SnapshotError: if the file is missing, corrupt or foreign
        """
        return read_info(self._resolve(ref))

    def load(
        self,
        ref: SnapshotRef,
        *,
        expected_observation_space: spaces.Space | None = None,
        expected_action_space: spaces.Space | None = None,
    ) -> Snapshot:
        """Load a snapshot and rebuild its policy (see :func:`load_snapshot`).

        :param ref: a file path or ``(name, version)``
        :param expected_observation_space: if given, the snapshot's observation space must match
        :param expected_action_space: if given, the snapshot's action space must match
        :return: the loaded snapshot
        :raises SnapshotError: naming the file on any problem
        """
        return load_snapshot(
            self._resolve(ref),
            expected_observation_space=expected_observation_space,
            expected_action_space=expected_action_space,
        )

    # ---- writing

    def save(
        self,
        policy: ActorCriticPolicy,
        *,
        version: int | None = None,
        timestep: int,
        obs_rms: Any = None,
        clip_obs: float = 10.0,
        epsilon: float = 1e-8,
        name: str = DEFAULT_NAME,
        game: str | None = None,
        role: str | None = None,
    ) -> SnapshotInfo:
        """Write a new snapshot of ``policy``; never overwrites an existing file.

        The policy is encoded once (:func:`~sb3_selfplay.snapshot_format.encode_snapshot`); only
        the version in its header changes when a concurrent writer took the one tried first.

        :param policy: an SB3 ``ActorCriticPolicy`` (PPO ``MlpPolicy``) or sb3-contrib
            ``RecurrentActorCriticPolicy`` (``MlpLstmPolicy``)
        :param version: the version to write; default: newest + 1 (starting at 1)
        :param timestep: the learner's timestep (e.g. ``model.num_timesteps``)
        :param obs_rms: the learner's observation ``RunningMeanStd`` (anything with ``mean``,
            ``var`` and ``count``), or ``None`` when observations are not normalized
        :param clip_obs: the normalizer's ``clip_obs``
        :param epsilon: the normalizer's ``epsilon``
        :param name: policy name (store subfolder)
        :param game: the game the policy plays (recorded so samplers can refuse other games)
        :param role: its role in an asymmetric game (``None`` in symmetric games)
        :return: the header information of the written snapshot
        :raises FileExistsError: if that version already exists
        :raises SnapshotError: if the policy cannot be represented
        """
        _validate_name(name)
        encoded = encode_snapshot(
            policy,
            name=name,
            timestep=timestep,
            obs_rms=obs_rms,
            clip_obs=clip_obs,
            epsilon=epsilon,
            game=game,
            role=role,
        )
        folder = self.root / name
        folder.mkdir(parents=True, exist_ok=True)

        self.remove_stale_temp_files(name)
        auto = version is None
        next_version = (self.latest_version(name) or 0) + 1 if auto else int(version)
        while True:
            target = self.path(name, next_version)
            blob = encoded.to_bytes(next_version)
            try:
                self._write_new(target, blob)
            except FileExistsError:
                if not auto:
                    raise
                # a concurrent writer took this version; every failure means another version
                # was published, so this loop ends
                next_version = max(next_version, self.latest_version(name) or 0) + 1
                continue
            return read_info(target)

    def save_model(
        self,
        model: Any,
        timestep: int | None = None,
        vec_normalize: Any = None,
        name: str = DEFAULT_NAME,
        version: int | None = None,
        game: str | None = None,
        role: str | None = None,
    ) -> SnapshotInfo:
        """Snapshot an SB3 model: its policy, timestep and observation statistics.

        :param model: an SB3 algorithm (``PPO``, ``RecurrentPPO``, ...)
        :param timestep: default ``model.num_timesteps``
        :param vec_normalize: the ``VecNormalize`` whose obs statistics to store; default
            ``model.get_vec_normalize_env()`` (no statistics if there is none or it does not
            normalize observations)
        :param name: policy name (store subfolder)
        :param version: the version to write; default: newest + 1
        :param game: the game the policy plays (see :meth:`save`)
        :param role: its role in an asymmetric game (see :meth:`save`)
        :return: the header information of the written snapshot
        """
        if vec_normalize is None and hasattr(model, "get_vec_normalize_env"):
            vec_normalize = model.get_vec_normalize_env()
        obs_rms = None
        clip_obs, epsilon = 10.0, 1e-8
        if vec_normalize is not None and getattr(vec_normalize, "norm_obs", True):
            obs_rms = vec_normalize.obs_rms
            if isinstance(obs_rms, dict):
                raise SnapshotError("cannot store VecNormalize statistics for dict observations")
            clip_obs = float(vec_normalize.clip_obs)
            epsilon = float(vec_normalize.epsilon)
        return self.save(
            model.policy,
            version=version,
            timestep=int(model.num_timesteps if timestep is None else timestep),
            obs_rms=obs_rms,
            clip_obs=clip_obs,
            epsilon=epsilon,
            name=name,
            game=game,
            role=role,
        )

    def remove_stale_temp_files(self, name: str = DEFAULT_NAME) -> list[Path]:
        """Remove the temp files that killed writers left in ``name``'s folder.

        A temp file is stale when its writer ran on this host and is dead, or when it is older
        than an hour (a write takes seconds; this also covers writers on other hosts sharing
        the store, and files from before writer ids were recorded in temp names).

        :param name: policy name
        :return: the files removed
        """
        folder = self.root / _validate_name(name)
        if not folder.is_dir():
            return []
        removed = []
        now = time.time()
        host = _host_tag()
        with os.scandir(folder) as entries:
            for entry in entries:
                if not _TMP_RE.match(entry.name):
                    continue
                match = _TMP_WRITER_RE.match(entry.name)
                try:
                    old = now - entry.stat(follow_symlinks=False).st_mtime > _STALE_TEMP_SECONDS
                except OSError:
                    continue
                dead = (
                    match is not None
                    and match.group("host") == host
                    and not _pid_alive(int(match.group("pid")))
                )
                if old or dead:
                    with contextlib.suppress(OSError):  # another cleaner may be first
                        os.unlink(entry.path)
                        removed.append(Path(entry.path))
        return removed

    @staticmethod
    def _write_new(target: Path, blob: bytes) -> None:
        """Atomically create ``target`` with ``blob``; raise ``FileExistsError`` if it exists.

        The bytes go to a temp file created like an ordinary file (mode 0666 less the umask, so
        a shared store stays readable), are fsynced, then hard-linked to ``target``: one atomic
        step that fails if ``target`` exists. There is no fallback to a rename, which would
        overwrite a file published between a check and the rename.
        """
        if target.exists():
            raise FileExistsError(
                f"snapshot {target} already exists; snapshots are never overwritten"
            )
        tmp = target.parent / (
            f".{target.stem}.{_host_tag()}.{os.getpid()}.{secrets.token_hex(4)}{_TMP_SUFFIX}"
        )
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        try:
            with os.fdopen(fd, "wb") as handle:
                handle.write(blob)
                handle.flush()
                os.fsync(handle.fileno())
            try:
                os.link(tmp, target)  # atomic, and fails if target exists
            except FileExistsError:
                raise FileExistsError(
                    f"snapshot {target} already exists; snapshots are never overwritten"
                ) from None
            except OSError as exc:
                raise SnapshotError(
                    f"cannot publish snapshot {target}: the file system refused a hard link "
                    f"({exc}); a snapshot store needs a file system with hard links"
                ) from exc
            _fsync_dir(target.parent)
        finally:
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()
