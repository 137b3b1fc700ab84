"""Opponent sampling from a snapshot store: delta, pools, empty stores, bad files, caching."""

from __future__ import annotations

import logging
import os
import warnings
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy

from sb3_selfplay.opponents import FrozenPolicy, RandomOpponent, ZeroOpponent
from sb3_selfplay.sampling import OpponentSampler
from sb3_selfplay.store import SnapshotStore

OBS_SPACE = spaces.Box(-np.inf, np.inf, shape=(3,), dtype=np.float32)
ACT_SPACE = spaces.Box(-2.0, 2.0, shape=(1,), dtype=np.float32)


def _policy(obs_space: spaces.Box = OBS_SPACE) -> ActorCriticPolicy:
    return ActorCriticPolicy(obs_space, ACT_SPACE, lambda _: 3e-4, net_arch=[4])


def _fill(root: Path, versions: int, name: str = "main") -> SnapshotStore:
    store = SnapshotStore(root)
    policy = _policy()
    for version in range(1, versions + 1):
        store.save(policy, timestep=1000 * version, name=name)
    return store


def _sampler(root: Path, **kwargs) -> OpponentSampler:
    return OpponentSampler(root, observation_space=OBS_SPACE, action_space=ACT_SPACE, **kwargs)


def _drawn_versions(sampler: OpponentSampler, draws: int, seed: int = 0) -> Counter:
    rng = np.random.default_rng(seed)
    counts: Counter = Counter()
    for _ in range(draws):
        opponent = sampler.sample(rng)
        counts[(sampler.last_opponent_member, sampler.last_opponent_version)] += 1
        assert (
            opponent.name == f"{sampler.last_opponent_member}/v{sampler.last_opponent_version:08d}"
        )
    return counts


def test_delta_one_plays_only_the_newest(tmp_path):
    _fill(tmp_path, 6)
    counts = _drawn_versions(_sampler(tmp_path, delta=1.0), 40)
    assert set(counts) == {("main", 6)}


def test_delta_zero_covers_the_whole_history(tmp_path):
    _fill(tmp_path, 10)
    counts = _drawn_versions(_sampler(tmp_path, delta=0.0), 400)
    assert set(counts) == {("main", v) for v in range(1, 11)}
    assert min(counts.values()) > 15  # roughly uniform (expected 40 each)


def test_delta_half_draws_the_upper_half(tmp_path):
    _fill(tmp_path, 10)
    counts = _drawn_versions(_sampler(tmp_path, delta=0.5), 300)
    assert set(counts) == {("main", v) for v in range(5, 11)}


def test_threshold_uses_existing_versions_only(tmp_path):
    store = SnapshotStore(tmp_path)
    for version in (1, 2, 8, 9):
        store.save(_policy(), timestep=version, version=version)
    counts = _drawn_versions(_sampler(tmp_path, delta=0.5), 100)
    assert set(counts) == {("main", 8), ("main", 9)}


def test_pool_draws_members_uniformly_then_versions(tmp_path):
    _fill(tmp_path, 2, name="alpha")
    _fill(tmp_path, 8, name="beta")
    counts = _drawn_versions(_sampler(tmp_path, delta=0.0), 400)
    by_member = Counter({m: 0 for m in ("alpha", "beta")})
    for (member, _), n in counts.items():
        by_member[member] += n
    assert 140 < by_member["alpha"] < 260  # members uniform, not weighted by history length
    assert {v for m, v in counts if m == "beta"} == set(range(1, 9))
    only_beta = _drawn_versions(_sampler(tmp_path, delta=0.0, names=["beta"]), 50)
    assert {m for m, _ in only_beta} == {"beta"}


def test_last_opponent_timestep_and_path(tmp_path):
    store = _fill(tmp_path, 3)
    sampler = _sampler(tmp_path, delta=1.0)
    opponent = sampler.sample(np.random.default_rng(0))
    assert isinstance(opponent, FrozenPolicy)
    assert sampler.last_opponent_version == 3
    assert sampler.last_opponent_timestep == 3000 == opponent.info.timestep
    assert sampler.last_opponent_path == store.path("main", 3)
    assert sampler.last_opponent_name == "main/v00000003"


def test_empty_store_plays_the_initial_opponent_and_logs_once(tmp_path, caplog):
    caplog.set_level(logging.INFO, logger="sb3_selfplay.sampling")
    sampler = _sampler(tmp_path / "not-yet-created", initial_opponent="random", seed=1)
    rng = np.random.default_rng(0)
    opponents = [sampler.sample(rng) for _ in range(5)]
    assert all(isinstance(o, RandomOpponent) for o in opponents)
    assert sampler.last_opponent_name == "random" and sampler.last_opponent_version is None
    records = [r for r in caplog.records if r.name == "sb3_selfplay.sampling"]
    assert len(records) == 1 and "initial opponent" in records[0].getMessage()

    zero = _sampler(tmp_path, initial_opponent="zero").sample(rng)
    assert isinstance(zero, ZeroOpponent)
    # Once snapshots appear they are played.
    _fill(tmp_path / "not-yet-created", 1)
    assert isinstance(sampler.sample(rng), FrozenPolicy)


def test_corrupt_snapshot_is_skipped_with_one_warning(tmp_path):
    store = _fill(tmp_path, 3)
    bad = store.path("main", 4)
    bad.write_bytes(os.urandom(2048))
    sampler = _sampler(tmp_path, delta=1.0)
    rng = np.random.default_rng(0)
    with pytest.warns(UserWarning, match=r"v00000004\.safetensors"):
        first = sampler.sample(rng)
    assert first.name == "main/v00000003"
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the bad file is not retried
        assert {sampler.sample(rng).name for _ in range(10)} == {"main/v00000003"}
    assert str(bad) in sampler.bad_files


def test_truncated_and_mismatched_snapshots_are_skipped(tmp_path):
    store = _fill(tmp_path, 2)
    real = store.path("main", 2).read_bytes()
    store.path("main", 3).write_bytes(real[: len(real) // 2])
    store.save(_policy(spaces.Box(-1, 1, shape=(5,), dtype=np.float32)), timestep=0)  # v4
    sampler = _sampler(tmp_path, delta=1.0)
    with pytest.warns(UserWarning) as record:
        names = {sampler.sample(np.random.default_rng(s)).name for s in range(5)}
    assert names == {"main/v00000002"}
    messages = " ".join(str(w.message) for w in record)
    assert "v00000003.safetensors" in messages and "v00000004.safetensors" in messages
    assert "expected Box(shape=(3,)), found Box(shape=(5,))" in messages


def test_all_bad_falls_back_to_initial_opponent(tmp_path):
    folder = tmp_path / "main"
    folder.mkdir()
    (folder / "v00000001.safetensors").write_bytes(b"not a snapshot at all")
    sampler = _sampler(tmp_path, initial_opponent="zero")
    with pytest.warns(UserWarning, match="v00000001"):
        assert isinstance(sampler.sample(np.random.default_rng(0)), ZeroOpponent)


def test_temp_and_foreign_files_are_ignored(tmp_path):
    store = _fill(tmp_path, 3)
    folder = tmp_path / "main"
    (folder / ".v00000009.abc123.tmp").write_bytes(b"half a snapshot")
    (folder / "notes.txt").write_text("hello")
    (folder / "v9.safetensors").write_bytes(b"badly named")
    (tmp_path / ".hidden").mkdir()
    (tmp_path / "empty-member").mkdir()
    assert store.versions("main") == [1, 2, 3]
    assert store.names() == ["main"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        counts = _drawn_versions(_sampler(tmp_path, delta=0.0), 60)
    assert {v for _, v in counts} == {1, 2, 3}


def test_cache_hits_do_not_reload(tmp_path, counting_loads):
    _fill(tmp_path, 3)
    loads = counting_loads
    sampler = _sampler(tmp_path, delta=0.0, cache_size=16)
    counts = _drawn_versions(sampler, 100)
    assert len(counts) == 3 and len(loads) == 3
    tiny = _sampler(tmp_path, delta=0.0, cache_size=1)
    _drawn_versions(tiny, 30)
    assert len(loads) > 6  # a cache of one snapshot must reload when versions alternate


def test_delta_is_validated(tmp_path):
    for bad in (-0.1, 1.5, "half", None, float("nan")):
        with pytest.raises(ValueError, match=r"delta must be .*\[0, 1\]"):
            _sampler(tmp_path, delta=bad)
    sampler = _sampler(tmp_path, delta=0.3)
    sampler.delta = 1.0
    assert sampler.delta == 1.0
    with pytest.raises(ValueError, match="delta"):
        sampler.delta = 2
    with pytest.raises(ValueError, match=r"initial_opponent.*'nobody'"):
        _sampler(tmp_path, initial_opponent="nobody")


def test_the_usable_versions_are_filtered_once_per_change_of_the_store(tmp_path, monkeypatch):
    # filtering every version at every reset would cost milliseconds in a long run
    store = _fill(tmp_path, 50)
    sampler = _sampler(tmp_path, delta=0.0)
    checked: list[str] = []
    usable = sampler._usable

    def counting(path: str, role: str | None) -> bool:
        checked.append(path)
        return usable(path, role)

    monkeypatch.setattr(sampler, "_usable", counting)
    rng = np.random.default_rng(0)
    for _ in range(200):
        sampler.sample(rng)
    assert len(checked) == 50  # once, not once per draw
    store.save(_policy(), timestep=51_000, name="main")
    drawn = {sampler.sample(rng).name for _ in range(400)}
    assert len(checked) == 50 + 51
    assert "main/v00000051" in drawn  # a new version is drawn at once
    (tmp_path / "main" / "v00000051.safetensors").write_bytes(b"not a snapshot")
    with pytest.warns(UserWarning, match="v00000051"):
        drawn = {sampler.sample(rng).name for _ in range(400)}
    assert "main/v00000051" not in drawn  # a file found bad is filtered out from then on
