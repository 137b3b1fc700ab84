"""Snapshot store: round trips, versioning, atomic never-overwrite writes, safe loads."""

from __future__ import annotations

import json
import pickle
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces
from safetensors import safe_open
from safetensors.torch import load_file, save_file
from sb3_contrib import RecurrentPPO
from stable_baselines3 import PPO
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from sb3_selfplay.policies import lstm_policy_kwargs, mlp_policy_kwargs
from sb3_selfplay.store import SnapshotError, SnapshotStore, read_info


@pytest.fixture(scope="module")
def mlp_model(normalized_pendulum) -> PPO:
    model = PPO("MlpPolicy", normalized_pendulum(0), policy_kwargs=mlp_policy_kwargs(), seed=0)
    model.num_timesteps = 1234
    return model


@pytest.fixture(scope="module")
def lstm_model(normalized_pendulum) -> RecurrentPPO:
    model = RecurrentPPO(
        "MlpLstmPolicy", normalized_pendulum(1), policy_kwargs=lstm_policy_kwargs(), seed=1
    )
    model.num_timesteps = 5678
    return model


def _pendulum_spaces() -> tuple[spaces.Box, spaces.Box]:
    env = gym.make("Pendulum-v1")
    return env.observation_space, env.action_space


def _small_policy(**kwargs) -> ActorCriticPolicy:
    obs_space, act_space = _pendulum_spaces()
    kwargs.setdefault("net_arch", dict(pi=[8], vf=[8]))
    return ActorCriticPolicy(obs_space, act_space, lambda _: 3e-4, **kwargs)


def _real_snapshot(tmp_path: Path) -> Path:
    return SnapshotStore(tmp_path / "store").save(_small_policy(), timestep=7).path


def _rewrite_metadata(src: Path, dst: Path, mutate) -> None:
    """Copy a snapshot, letting ``mutate`` edit its metadata dict (a valid safetensors file)."""
    tensors = load_file(str(src))
    with safe_open(str(src), framework="pt") as handle:
        metadata = dict(handle.metadata())
    mutate(metadata)
    save_file(tensors, str(dst), metadata=metadata)


def _edit_record(key: str, value):
    def mutate(metadata: dict[str, str]) -> None:
        record = json.loads(metadata["snapshot"])
        record[key] = value
        metadata["snapshot"] = json.dumps(record)

    return mutate


@pytest.mark.parametrize("which", ["mlp", "lstm"])
def test_round_trip(which, mlp_model, lstm_model, tmp_path):
    model = mlp_model if which == "mlp" else lstm_model
    vec_normalize = model.get_vec_normalize_env()
    store = SnapshotStore(tmp_path)
    info = store.save_model(model)
    assert info.path == tmp_path / "main" / "v00000001.safetensors"
    assert info.recurrent == (which == "lstm")

    snapshot = store.load(("main", 1))
    assert snapshot.info.version == 1 and snapshot.info.name == "main"
    assert snapshot.info.timestep == model.num_timesteps
    assert snapshot.info.path == info.path
    assert type(snapshot.policy) is type(model.policy)
    assert not snapshot.policy.training
    assert snapshot.info.observation_space == model.observation_space
    assert snapshot.info.action_space == model.action_space

    source = model.policy.state_dict()
    loaded = snapshot.policy.state_dict()
    assert set(source) == set(loaded)
    for key, value in source.items():
        assert torch.equal(value.cpu(), loaded[key]), key
        assert loaded[key].device.type == "cpu"

    stats = snapshot.obs_stats
    assert stats is not None
    np.testing.assert_array_equal(stats.mean, vec_normalize.obs_rms.mean)
    np.testing.assert_array_equal(stats.var, vec_normalize.obs_rms.var)
    assert stats.count == vec_normalize.obs_rms.count
    assert stats.clip_obs == 5.0 and stats.epsilon == vec_normalize.epsilon
    assert not np.allclose(stats.mean, 0.0)  # the fixture really moved the statistics
    raw = vec_normalize.get_original_obs()[0]
    np.testing.assert_array_equal(stats.normalize(raw), vec_normalize.normalize_obs(raw))


def test_header_info_matches_load(lstm_model, tmp_path):
    store = SnapshotStore(tmp_path)
    saved = store.save_model(lstm_model, timestep=42, name="pool3")
    info = store.info(saved.path)
    assert info == saved == store.load(saved.path).info
    assert info.timestep == 42 and info.name == "pool3" and info.id == "pool3/v00000001"
    assert info.policy_class == "RecurrentActorCriticPolicy"
    kwargs = info.policy_kwargs
    assert kwargs["features_extractor_class"] == "ReLUEmbedding"
    assert kwargs["share_features_extractor"] is False
    assert kwargs["lstm_hidden_size"] == 128 and kwargs["enable_critic_lstm"] is True
    assert info.has_obs_stats


def test_versions_rise_and_names(tmp_path):
    store = SnapshotStore(tmp_path / "does-not-exist-yet")
    assert store.names() == [] and store.versions("main") == []
    policy = _small_policy()
    assert [store.save(policy, timestep=t).version for t in (10, 20, 30)] == [1, 2, 3]
    assert store.versions("main") == [1, 2, 3]
    assert store.latest_version("main") == 3
    assert store.info(("main", 2)).timestep == 20
    store.save(policy, timestep=0, name="other", version=5)
    assert store.names() == ["main", "other"]
    assert store.save(policy, timestep=0, name="other").version == 6


def test_existing_version_is_never_overwritten(tmp_path):
    store = SnapshotStore(tmp_path)
    first = store.save(_small_policy(), timestep=1)
    before = first.path.read_bytes()
    with pytest.raises(FileExistsError, match="v00000001"):
        store.save(_small_policy(), timestep=2, version=1)
    assert first.path.read_bytes() == before
    assert sorted(p.name for p in (tmp_path / "main").iterdir()) == ["v00000001.safetensors"]


def test_concurrent_writer_race_never_overwrites(tmp_path, monkeypatch):
    """A file that appears after the existence check is still not overwritten."""
    store = SnapshotStore(tmp_path)
    first = store.save(_small_policy(), timestep=1)
    before = first.path.read_bytes()
    monkeypatch.setattr(Path, "exists", lambda self: False)  # the other writer wins the race
    with pytest.raises(FileExistsError, match="v00000001"):
        store.save(_small_policy(), timestep=2, version=1)
    # Automatic versions move on to the next free number instead.
    monkeypatch.setattr(store, "latest_version", lambda name: 0)
    assert store.save(_small_policy(), timestep=3).version == 2
    monkeypatch.undo()
    assert first.path.read_bytes() == before
    assert sorted(p.name for p in (tmp_path / "main").iterdir()) == [
        "v00000001.safetensors",
        "v00000002.safetensors",
    ]


def test_unserializable_kwargs_are_refused_and_nothing_is_written(tmp_path):
    store = SnapshotStore(tmp_path)
    with pytest.raises(SnapshotError, match="activation_fn"):
        store.save(_small_policy(activation_fn=torch.nn.Softplus), timestep=0)
    assert store.versions("main") == []
    assert list(tmp_path.rglob("*")) == []


class _SubclassedPolicy(ActorCriticPolicy):
    """Not an allowlisted class: saving must refuse it by name."""

    def __init__(self) -> None:
        obs_space, act_space = _pendulum_spaces()
        super().__init__(obs_space, act_space, lambda _: 3e-4, net_arch=[4])


def test_subclass_policy_is_refused(tmp_path):
    with pytest.raises(SnapshotError, match="_SubclassedPolicy"):
        SnapshotStore(tmp_path).save(_SubclassedPolicy(), timestep=0)


def test_non_json_extractor_kwargs_are_refused(tmp_path):
    policy = _small_policy()
    policy.features_extractor_kwargs = dict(bad=object())
    with pytest.raises(SnapshotError, match="features_extractor_kwargs.bad"):
        SnapshotStore(tmp_path).save(policy, timestep=0)


def test_no_obs_stats_is_null(tmp_path):
    store = SnapshotStore(tmp_path)
    store.save(_small_policy(), timestep=3)
    snapshot = store.load(("main", 1))
    assert snapshot.obs_stats is None and not snapshot.info.has_obs_stats


def test_save_model_without_obs_normalization(tmp_path):
    venv = VecNormalize(DummyVecEnv([lambda: gym.make("Pendulum-v1")]), norm_obs=False)
    model = PPO("MlpPolicy", venv, policy_kwargs=dict(net_arch=[8]))
    info = SnapshotStore(tmp_path).save_model(model)
    assert not info.has_obs_stats and info.timestep == 0


def test_obs_rms_shape_must_match(tmp_path):
    class Stats:
        mean = np.zeros(4)
        var = np.ones(4)
        count = 1.0

    with pytest.raises(ValueError, match="observation shape"):
        SnapshotStore(tmp_path).save(_small_policy(), timestep=0, obs_rms=Stats())


def test_load_leaves_global_torch_rng_alone(tmp_path):
    path = _real_snapshot(tmp_path)
    state = torch.get_rng_state()
    read_info(path)
    SnapshotStore(tmp_path).load(path)
    assert torch.equal(state, torch.get_rng_state())


# ---- bad files ------------------------------------------------------------------------------


def test_random_bytes(tmp_path):
    path = tmp_path / "v00000001.safetensors"
    path.write_bytes(np.random.default_rng(0).bytes(4096))
    for read in (read_info, SnapshotStore(tmp_path).load):
        with pytest.raises(SnapshotError, match=str(path)):
            read(path)


def test_empty_and_missing_files(tmp_path):
    empty = tmp_path / "empty.safetensors"
    empty.write_bytes(b"")
    with pytest.raises(SnapshotError, match="empty.safetensors"):
        SnapshotStore(tmp_path).load(empty)
    with pytest.raises(SnapshotError, match="missing.safetensors"):
        SnapshotStore(tmp_path).load(tmp_path / "missing.safetensors")


def test_truncated_file(tmp_path):
    real = _real_snapshot(tmp_path)
    half = tmp_path / "half.safetensors"
    half.write_bytes(real.read_bytes()[: real.stat().st_size // 2])
    with pytest.raises(SnapshotError, match="half.safetensors"):
        SnapshotStore(tmp_path).load(half)


def test_unknown_policy_class(tmp_path):
    real = _real_snapshot(tmp_path)
    bad = tmp_path / "foreign.safetensors"
    _rewrite_metadata(real, bad, _edit_record("policy_class", "os.system"))
    for read in (read_info, SnapshotStore(tmp_path).load):
        with pytest.raises(SnapshotError, match=r"foreign\.safetensors.*unknown policy class"):
            read(bad)


def test_unknown_activation_name(tmp_path):
    real = _real_snapshot(tmp_path)
    bad = tmp_path / "act.safetensors"

    def mutate(metadata):
        record = json.loads(metadata["snapshot"])
        record["policy_kwargs"]["activation_fn"] = "builtins.eval"
        metadata["snapshot"] = json.dumps(record)

    _rewrite_metadata(real, bad, mutate)
    with pytest.raises(SnapshotError, match=r"act\.safetensors.*allowlist"):
        SnapshotStore(tmp_path).load(bad)


def test_wrong_format_version_and_missing_keys(tmp_path):
    real = _real_snapshot(tmp_path)
    cases = {
        "version.safetensors": (lambda m: m.update(format_version="99"), "format version"),
        "nometa.safetensors": (lambda m: m.pop("snapshot"), "snapshot"),
        "notours.safetensors": (lambda m: m.update(format="something-else"), "not an sb3"),
        "notime.safetensors": (_edit_record("timestep", None), "metadata"),
    }
    for filename, (mutate, message) in cases.items():
        bad = tmp_path / filename
        _rewrite_metadata(real, bad, mutate)
        with pytest.raises(SnapshotError, match=filename.replace(".", r"\.")) as excinfo:
            SnapshotStore(tmp_path).load(bad)
        assert message in str(excinfo.value)

    def drop_record_key(metadata):
        record = json.loads(metadata["snapshot"])
        del record["action_space"]
        metadata["snapshot"] = json.dumps(record)

    bad = tmp_path / "nokey.safetensors"
    _rewrite_metadata(real, bad, drop_record_key)
    with pytest.raises(SnapshotError, match=r"nokey\.safetensors.*action_space"):
        SnapshotStore(tmp_path).load(bad)


def test_missing_policy_tensor(tmp_path):
    real = _real_snapshot(tmp_path)
    tensors = load_file(str(real))
    with safe_open(str(real), framework="pt") as handle:
        metadata = handle.metadata()
    del tensors["policy.action_net.weight"]
    bad = tmp_path / "partial.safetensors"
    save_file(tensors, str(bad), metadata=metadata)
    with pytest.raises(SnapshotError, match=r"partial\.safetensors.*action_net\.weight"):
        SnapshotStore(tmp_path).load(bad)


class _Exploit:
    """Unpickling this object writes a marker file."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (exec, (f"open({str(self.marker)!r}, 'w').write('pwned')",))


def test_pickle_is_never_executed(tmp_path):
    control = tmp_path / "control-marker"
    pickle.loads(pickle.dumps(_Exploit(control)))
    assert control.exists(), "the crafted pickle must really execute code when unpickled"

    marker = tmp_path / "marker"
    bad = tmp_path / "v00000001.safetensors"
    bad.write_bytes(pickle.dumps(_Exploit(marker)))
    torch_file = tmp_path / "torch.safetensors"
    torch.save({"x": _Exploit(marker)}, torch_file)
    for path in (bad, torch_file):
        for read in (read_info, SnapshotStore(tmp_path).load):
            with pytest.raises(SnapshotError, match=str(path)):
                read(path)
    assert not marker.exists()


def test_space_mismatch_names_expected_and_found(tmp_path):
    path = _real_snapshot(tmp_path)
    store = SnapshotStore(tmp_path)
    with pytest.raises(SnapshotError) as excinfo:
        store.load(path, expected_observation_space=spaces.Box(-1, 1, shape=(5,)))
    message = str(excinfo.value)
    assert str(path) in message and "observation" in message
    assert "expected Box(shape=(5,))" in message and "found Box(shape=(3,))" in message
    with pytest.raises(SnapshotError, match=r"action space mismatch.*Discrete\(4\)"):
        store.load(path, expected_action_space=spaces.Discrete(4))
    obs_space, act_space = _pendulum_spaces()
    store.load(path, expected_observation_space=obs_space, expected_action_space=act_space)
