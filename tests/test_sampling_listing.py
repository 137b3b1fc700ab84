"""The sampler caches its store listings by folder mtime: cheap resets, and snapshots written
later (by this or another process) still become visible."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy

from sb3_selfplay.sampling import OpponentSampler
from sb3_selfplay.store import SnapshotStore

OBS_SPACE = spaces.Box(-np.inf, np.inf, shape=(3,), dtype=np.float32)
ACT_SPACE = spaces.Box(-2.0, 2.0, shape=(1,), dtype=np.float32)


def _policy() -> ActorCriticPolicy:
    return ActorCriticPolicy(OBS_SPACE, ACT_SPACE, lambda _: 3e-4, net_arch=[4])


def _sampler(root: Path, **kwargs) -> OpponentSampler:
    return OpponentSampler(root, observation_space=OBS_SPACE, action_space=ACT_SPACE, **kwargs)


def _age(*folders: Path, seconds: float = 60.0) -> None:
    """Move folder mtimes into the past, as if the last write were long ago."""
    for folder in folders:
        past = time.time_ns() - int(seconds * 1e9)
        os.utime(folder, ns=(past, past))


@pytest.fixture()
def counting_scans(monkeypatch) -> list[str]:
    calls: list[str] = []
    original = SnapshotStore.versions

    def versions(self, name="main"):
        calls.append(name)
        return original(self, name)

    monkeypatch.setattr(SnapshotStore, "versions", versions)
    return calls


def test_unchanged_store_is_not_listed_again(tmp_path, counting_scans):
    store = SnapshotStore(tmp_path)
    for _ in range(3):
        store.save(_policy(), timestep=0)
    _age(tmp_path, tmp_path / "main")
    sampler = _sampler(tmp_path)
    assert sampler.pool() == {"main": [1, 2, 3]}
    scans = len(counting_scans)
    for _ in range(5):
        assert sampler.pool() == {"main": [1, 2, 3]}
        sampler.sample()
    assert len(counting_scans) == scans  # served from the cache


def test_new_snapshots_become_visible(tmp_path):
    store = SnapshotStore(tmp_path)
    store.save(_policy(), timestep=0)
    _age(tmp_path, tmp_path / "main")
    sampler = _sampler(tmp_path, delta=1.0)
    assert sampler.pool() == {"main": [1]}
    store.save(_policy(), timestep=10)  # changes main/'s mtime
    assert sampler.pool() == {"main": [1, 2]}
    sampler.sample()
    assert sampler.last_opponent_version == 2
    store.save(_policy(), timestep=10, name="other")  # a new member: root's mtime changes
    assert sampler.pool() == {"main": [1, 2], "other": [1]}


def test_write_in_the_same_mtime_tick_is_seen(tmp_path, counting_scans):
    """A listing taken right after a write is not trusted: a second write in the same
    timestamp tick (coarse file-system clocks) would leave the mtime unchanged."""
    store = SnapshotStore(tmp_path)
    store.save(_policy(), timestep=0)
    sampler = _sampler(tmp_path)
    assert sampler.pool() == {"main": [1]}
    folder = tmp_path / "main"
    mtime = folder.stat().st_mtime_ns
    store.save(_policy(), timestep=0)
    os.utime(folder, ns=(mtime, mtime))  # the same tick: mtime did not move
    assert sampler.pool() == {"main": [1, 2]}


def test_snapshots_from_another_process_become_visible(tmp_path):
    store = SnapshotStore(tmp_path)
    store.save(_policy(), timestep=0)
    _age(tmp_path, tmp_path / "main")
    sampler = _sampler(tmp_path)
    assert sampler.pool() == {"main": [1]}
    code = (
        "import sys, numpy as np\n"
        "from gymnasium import spaces\n"
        "from stable_baselines3.common.policies import ActorCriticPolicy\n"
        "from sb3_selfplay.store import SnapshotStore\n"
        "obs = spaces.Box(-np.inf, np.inf, shape=(3,), dtype=np.float32)\n"
        "act = spaces.Box(-2.0, 2.0, shape=(1,), dtype=np.float32)\n"
        "p = ActorCriticPolicy(obs, act, lambda _: 3e-4, net_arch=[4])\n"
        "SnapshotStore(sys.argv[1]).save(p, timestep=5)\n"
    )
    subprocess.run([sys.executable, "-c", code, str(tmp_path)], check=True)
    assert sampler.pool() == {"main": [1, 2]}


def test_removed_folder_and_bad_files(tmp_path):
    store = SnapshotStore(tmp_path)
    for _ in range(2):
        store.save(_policy(), timestep=0)
    _age(tmp_path, tmp_path / "main")
    sampler = _sampler(tmp_path, delta=0.0)
    assert sampler.pool() == {"main": [1, 2]}
    (tmp_path / "main" / "v00000002.safetensors").write_bytes(b"garbage")
    with pytest.warns(UserWarning, match="skipping unusable snapshot"):
        for _ in range(20):
            sampler.sample()
    assert sampler.pool() == {"main": [1]}
    for path in (tmp_path / "main").iterdir():
        path.unlink()
    (tmp_path / "main").rmdir()
    assert sampler.pool() == {}


def test_views_of_one_process_share_one_cache(tmp_path, counting_loads):
    import gc

    from sb3_selfplay.sampling import shared_cache
    from sb3_selfplay.view import SelfPlayEnv

    # views of earlier tests, unreachable but still in reference cycles, would count as owners
    # without a bound (cache_size None) until the collector frees them
    gc.collect()
    probe = SelfPlayEnv("sumo-ants", opponent="zero")
    store = SnapshotStore(tmp_path)
    policy = ActorCriticPolicy(
        probe.observation_space, probe.action_space, lambda _: 3e-4, net_arch=[4]
    )
    for _ in range(3):
        store.save(policy, timestep=0)
    envs = [
        SelfPlayEnv("sumo-ants", opponent=str(tmp_path), delta=0.0, cache_size=2) for _ in range(3)
    ]
    caches = {id(env._sampler.cache) for env in envs}
    assert len(caches) == 1
    cache = envs[0]._sampler.cache
    assert cache.max_size == 6  # 3 views x 2
    for seed in range(12):
        for env in envs:
            env.reset(seed=seed)
            env.step(env.action_space.sample())
    assert len(counting_loads) == 3  # each version loaded once for all three envs
    names = {env.opponent.name for env in envs}
    assert names <= {f"main/v{v:08d}" for v in (1, 2, 3)}
    # an env that re-points its opponents keeps its share; one that is gone gives it back
    envs[0].set_opponent_source(str(tmp_path))
    assert envs[0]._sampler.cache is cache and cache.max_size == 6
    del envs[1:], env
    import gc

    gc.collect()
    assert shared_cache(probe, 2, envs[0].observation_space, envs[0].action_space) is cache
    assert cache.max_size == 4  # envs[0] and probe
