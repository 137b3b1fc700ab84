"""Hostile and damaged snapshot files (issue #10): every one is refused with a SnapshotError
naming it, cheaply, and a sampler skips it with one warning and goes on."""

from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch
from gymnasium import spaces
from safetensors import safe_open
from safetensors.torch import load_file, save_file
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.running_mean_std import RunningMeanStd

import sb3_selfplay.store as store_module
from sb3_selfplay.sampling import OpponentSampler
from sb3_selfplay.store import SnapshotError, SnapshotStore, load_snapshot, read_info

OBS = spaces.Box(-np.inf, np.inf, (3,), np.float32)
ACT = spaces.Box(-1.0, 1.0, (2,), np.float32)
FIXTURES = Path(__file__).parent / "data" / "format1-store"


def _policy(**kwargs) -> ActorCriticPolicy:
    kwargs.setdefault("net_arch", dict(pi=[8], vf=[8]))
    return ActorCriticPolicy(OBS, ACT, lambda _: 3e-4, **kwargs)


def _good(root: Path, name: str = "main") -> Path:
    rms = RunningMeanStd(shape=(3,))
    rms.update(np.random.default_rng(0).normal(size=(20, 3)))
    return SnapshotStore(root).save(_policy(), timestep=5, obs_rms=rms, name=name).path


def _rewrite(src: Path, dst: Path, record=None, tensors=None, snapshot_text=None) -> Path:
    """Copy a snapshot, editing its record (a dict), its tensors, or its raw JSON text."""
    data = load_file(str(src))
    with safe_open(str(src), framework="pt") as handle:
        metadata = dict(handle.metadata())
    if record is not None:
        parsed = json.loads(metadata["snapshot"])
        record(parsed)
        metadata["snapshot"] = json.dumps(parsed)  # allow_nan: writes NaN / Infinity
    if snapshot_text is not None:
        metadata["snapshot"] = snapshot_text
    if tensors is not None:
        tensors(data)
    dst.parent.mkdir(parents=True, exist_ok=True)
    save_file(data, str(dst), metadata=metadata)
    return dst


def _set(path: list, value):
    def edit(record):
        target = record
        for key in path[:-1]:
            target = target[key]
        target[path[-1]] = value

    return edit


def _fill(key: str, value: float):
    def edit(tensors):
        tensors[key] = torch.full_like(tensors[key], value)

    return edit


def _hostile_files(src: Path, folder: Path) -> dict[str, Path]:
    """One file per problem of issue #10, items 2, 3 and 6, each as version 2.. of a member."""
    files: dict[str, Path] = {}

    def add(label: str, **edits) -> None:
        files[label] = _rewrite(src, folder / label / "v00000001.safetensors", **edits)

    deep = "[" * 200_000 + "]" * 200_000
    add("deep-json", snapshot_text=json.dumps({"x": 1})[:-1] + f', "deep": {deep}}}')
    add("timestep-inf", record=_set(["timestep"], float("inf")))
    add("timestep-nan", record=_set(["timestep"], float("nan")))
    add("huge-discrete", record=_set(["action_space"], {"type": "Discrete", "n": 10**30}))
    add("box-shape-inf", record=_set(["observation_space", "shape"], [float("inf")]))
    add("box-shape-huge", record=_set(["observation_space", "shape"], [2**40, 2**40]))
    add("nan-weights", tensors=_fill("policy.action_net.weight", float("nan")))
    add("inf-weights", tensors=_fill("policy.value_net.bias", float("inf")))
    add("negative-var", tensors=_fill("obs_rms.var", -1.0))
    add("nan-mean", tensors=_fill("obs_rms.mean", float("nan")))
    add("clip-obs-nan", record=_set(["obs_rms", "clip_obs"], float("nan")))
    add("clip-obs-zero", record=_set(["obs_rms", "clip_obs"], 0.0))
    add("count-inf", record=_set(["obs_rms", "count"], float("inf")))
    add(
        "huge-layers",
        record=_set(["policy_kwargs", "net_arch"], {"pi": [6000] * 8, "vf": [6000] * 8}),
    )
    add("width-bool", record=_set(["policy_kwargs", "net_arch"], {"pi": [True], "vf": [8]}))

    # the safetensors header itself nested 200,000 deep
    nested = folder / "deep-header" / "v00000001.safetensors"
    nested.parent.mkdir(parents=True)
    header = b'{"x": ' + b"[" * 200_000 + b"]" * 200_000 + b"}"
    nested.write_bytes(struct.pack("<Q", len(header)) + header)
    files["deep-header"] = nested

    # a sparse 1 TiB file: only its size is ever looked at
    sparse = folder / "sparse-tib" / "v00000001.safetensors"
    sparse.parent.mkdir(parents=True)
    with open(sparse, "wb") as handle:
        handle.write(src.read_bytes())
        try:
            handle.truncate(2**40)
        except OSError:  # a file system without sparse files: a 1 GiB one says the same
            handle.truncate(2**30)
    files["sparse-tib"] = sparse
    return files


@pytest.fixture()
def hostile(tmp_path) -> tuple[Path, dict[str, Path]]:
    src = _good(tmp_path / "src")
    return tmp_path / "store", _hostile_files(src, tmp_path / "store")


def test_every_hostile_file_is_refused_naming_it(hostile, monkeypatch):
    _, files = hostile
    built = []
    original = store_module.POLICY_CLASSES["ActorCriticPolicy"]

    class Spy(original):
        def __init__(self, *args, **kwargs):
            built.append(kwargs.get("net_arch"))
            super().__init__(*args, **kwargs)

    monkeypatch.setitem(store_module.POLICY_CLASSES, "ActorCriticPolicy", Spy)
    for label, path in files.items():
        with pytest.raises(SnapshotError, match=label) as excinfo:
            load_snapshot(path)
        assert "\n" not in str(excinfo.value), label
    # no hostile file got as far as building a policy (item 6: shapes are checked first)
    assert built == []


def test_header_only_reads_refuse_too(hostile):
    _, files = hostile
    for label in (
        "deep-json",
        "timestep-inf",
        "huge-discrete",
        "box-shape-inf",
        "deep-header",
        "sparse-tib",
        "clip-obs-nan",
    ):
        with pytest.raises(SnapshotError, match=label):
            read_info(files[label])


def test_sampler_skips_each_hostile_file_once_and_plays_the_good_one(hostile):
    root, files = hostile
    _good(root, name="good")
    sampler = OpponentSampler(root, delta=0.0, observation_space=OBS, action_space=ACT, seed=0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        names = {sampler.sample().name for _ in range(200)}
    assert names == {"good/v00000001"}
    messages = [str(w.message) for w in caught]
    for label, path in files.items():
        assert sum(str(path) in message for message in messages) == 1, label
    assert len(messages) == len(files)
    assert sampler.bad_files == {str(path) for path in files.values()}


def test_old_format_fixture_still_loads():
    """Files written by the code before the store was hardened (tests/data) load unchanged."""
    mlp = load_snapshot(FIXTURES / "mlp" / "v00000001.safetensors")
    assert mlp.info.timestep == 123 and mlp.info.game == "sumo-ants" and mlp.info.role is None
    assert np.isinf(mlp.info.observation_space.low[0]) and mlp.info.observation_space.high[1] == 1
    assert mlp.obs_stats is not None and mlp.obs_stats.clip_obs == 5.0
    np.testing.assert_allclose(
        mlp.obs_stats.mean, [-0.1982296569458159, 0.08947089394542407, 0.29782002023513826]
    )
    with torch.no_grad():
        mean = mlp.policy.get_distribution(torch.tensor([[0.5, -0.25, 2.0]])).distribution.mean
    np.testing.assert_allclose(
        mean.numpy(), [[-0.011423134244978428, -0.006568070035427809]], rtol=1e-6
    )
    lstm = load_snapshot(FIXTURES / "lstm" / "v00000001.safetensors")
    assert lstm.info.recurrent and lstm.info.role == "kicker" and lstm.obs_stats is None


@pytest.mark.parametrize("umask", [0o022, 0o077, 0o002])
def test_snapshot_files_honour_the_umask(tmp_path, umask):
    old = os.umask(umask)
    try:
        path = SnapshotStore(tmp_path).save(_policy(), timestep=1).path
    finally:
        os.umask(old)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask


def _dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def test_stale_temp_files_are_removed_and_never_sampled(tmp_path):
    store = SnapshotStore(tmp_path)
    store.save(_policy(), timestep=1)
    folder = tmp_path / "main"
    host = store_module._host_tag()
    dead = folder / f".v00000002.{host}.{_dead_pid()}.0a1b2c3d.tmp"
    live = folder / f".v00000002.{host}.{os.getpid()}.0a1b2c3d.tmp"
    other_host = folder / ".v00000002.elsewhere.1.0a1b2c3d.tmp"
    old_style = folder / ".v00000002.k3j4h5.tmp"  # the name the previous code gave them
    ancient = folder / ".v00000003.elsewhere.1.ffff.tmp"
    for path in (dead, live, other_host, old_style, ancient):
        path.write_bytes(b"half a snapshot")
    hours_ago = os.stat(ancient).st_mtime - 2 * 3600
    os.utime(old_style, (hours_ago, hours_ago))
    os.utime(ancient, (hours_ago, hours_ago))
    assert store.versions() == [1]  # temp files are never listed, so never sampled
    store.save(_policy(), timestep=2)
    left = sorted(p.name for p in folder.iterdir())
    assert left == sorted(
        [live.name, other_host.name, "v00000001.safetensors", "v00000002.safetensors"]
    )


def test_save_publishes_with_one_link_and_retries_the_next_version(tmp_path, monkeypatch):
    """A version taken between the listing and the link moves on; no rename ever happens."""
    store = SnapshotStore(tmp_path)
    store.save(_policy(), timestep=1)
    monkeypatch.setattr(store, "latest_version", lambda name: 0)  # a stale view of the folder
    monkeypatch.setattr(os, "replace", None)  # any rename would raise TypeError
    monkeypatch.setattr(os, "rename", None)
    assert store.save(_policy(), timestep=2).version == 2


def test_file_systems_without_hard_links_fail_clearly(tmp_path, monkeypatch):
    def no_links(src, dst):
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(os, "link", no_links)
    with pytest.raises(SnapshotError, match="hard link"):
        SnapshotStore(tmp_path).save(_policy(), timestep=1)
    assert [p.name for p in (tmp_path / "main").iterdir()] == []


def test_box_bounds_are_tensors_not_strings(tmp_path):
    obs = spaces.Box(
        np.array([-np.inf, -2.0, 0.0], np.float32), np.array([np.inf, 2.0, 0.5], np.float32)
    )
    policy = ActorCriticPolicy(obs, ACT, lambda _: 3e-4, net_arch=dict(pi=[4], vf=[4]))
    path = SnapshotStore(tmp_path).save(policy, timestep=1).path
    with safe_open(str(path), framework="pt") as handle:
        record = json.loads(handle.metadata()["snapshot"])
        low = handle.get_tensor("space.observation.low")
    assert "low" not in record["observation_space"] and "inf" not in json.dumps(record)
    assert low.dtype == torch.float64 and np.isneginf(low[0].item()) and low[1].item() == -2.0
    snapshot = load_snapshot(path)
    assert snapshot.info.format_version == 2
    assert snapshot.info.observation_space == obs and snapshot.info.action_space == ACT
    assert load_snapshot(FIXTURES / "mlp" / "v00000001.safetensors").info.format_version == 1


def test_bad_bound_tensors_are_refused(tmp_path):
    src = _good(tmp_path / "src")
    wrong_shape = _rewrite(
        src,
        tmp_path / "shape.safetensors",
        tensors=lambda t: t.update({"space.observation.low": torch.zeros(5, dtype=torch.float64)}),
    )
    with pytest.raises(SnapshotError, match=r"shape\.safetensors.*Box bounds have shapes"):
        read_info(wrong_shape)
    wrong_dtype = _rewrite(
        src,
        tmp_path / "dtype.safetensors",
        tensors=lambda t: t.update({"space.action.high": torch.ones(2, dtype=torch.float32)}),
    )
    with pytest.raises(SnapshotError, match=r"dtype\.safetensors.*not float64"):
        read_info(wrong_dtype)
