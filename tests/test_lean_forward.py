"""The frozen opponent's numpy forward (``sb3_selfplay.numpy_policy``) against SB3's torch path:
the same actions for the same inputs (``predict``) and, when stochastic, the same distribution
and the same samples for the same noise; also for snapshots whose numpy actor is made straight
from the file (the torch policy built later, on request). Multi-dimensional, asymmetric action
bounds so that clipping shows."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces
from sb3_contrib import RecurrentPPO
from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy
from stable_baselines3 import PPO
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

import sb3_selfplay.snapshot_format as format_module
from sb3_selfplay.numpy_policy import extract_actor
from sb3_selfplay.opponents import FrozenPolicy, OpponentCache
from sb3_selfplay.policies import lstm_policy_kwargs, mlp_policy_kwargs
from sb3_selfplay.store import SnapshotStore

OBS = spaces.Box(-np.inf, np.inf, shape=(13,), dtype=np.float32)
ACT = spaces.Box(np.array([-0.4] * 3 + [-1.0], np.float32), np.array([0.4] * 3 + [0.5], np.float32))


class _Stats:
    """A RunningMeanStd stand-in with statistics far from the defaults."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.mean = rng.normal(0.0, 2.0, OBS.shape)
        self.var = rng.uniform(0.1, 5.0, OBS.shape)
        self.count = 1234.0


def _policy(kind: str, seed: int = 0, scale: float = 1.0, **extra) -> ActorCriticPolicy:
    torch.manual_seed(seed)
    if kind == "mlp":
        policy = ActorCriticPolicy(OBS, ACT, lambda _: 0.0, **mlp_policy_kwargs(), **extra)
    else:
        policy = RecurrentActorCriticPolicy(
            OBS, ACT, lambda _: 0.0, **lstm_policy_kwargs(), **extra
        )
    with torch.no_grad():  # large actions (some clipped) and a std that is not all ones
        weight = policy.action_net.weight
        generator = torch.Generator().manual_seed(seed)
        weight.copy_(scale * torch.randn(weight.shape, generator=generator))
        if not policy.use_sde:
            policy.log_std.copy_(torch.linspace(-1.5, 0.5, ACT.shape[0]))
    policy.set_training_mode(False)
    return policy


def _snapshot(policy, tmp_path, clip_obs: float = 3.0):
    stats = _Stats(np.random.default_rng(1))
    store = SnapshotStore(tmp_path)
    info = store.save(policy, timestep=0, obs_rms=stats, clip_obs=clip_obs)
    return store.load(info.path)


def _raw(n: int, seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [rng.normal(0.0, 4.0, OBS.shape).astype(np.float32) for _ in range(n)]


def _reference_episode(policy, snapshot, observations, deterministic=True):
    """SB3's own predict on the snapshot's normalized observations, state carried."""
    state, start, actions = None, np.array([True]), []
    for raw in observations:
        obs = snapshot.obs_stats.normalize(raw)
        if isinstance(policy, RecurrentActorCriticPolicy):
            action, state = policy.predict(
                obs, state=state, episode_start=start, deterministic=deterministic
            )
        else:
            action, _ = policy.predict(obs, deterministic=deterministic)
        start = np.array([False])
        actions.append(action)
    return np.array(actions)


@pytest.mark.parametrize("kind", ["mlp", "lstm"])
def test_lean_deterministic_matches_predict(kind, tmp_path):
    policy = _policy(kind)
    snapshot = _snapshot(policy, tmp_path)
    frozen = FrozenPolicy(snapshot, deterministic=True)
    assert frozen.lean
    observations = _raw(40, seed=2)
    expected = _reference_episode(snapshot.policy, snapshot, observations)
    assert np.any(expected == ACT.low) and np.any(expected == ACT.high)  # clipping exercised
    assert np.any((expected > ACT.low) & (expected < ACT.high))
    for _ in range(2):  # the second episode checks that reset() clears the LSTM state
        frozen.reset()
        got = np.array([frozen.act(raw) for raw in observations])
        assert got.shape == (40, 4) and got.dtype == np.float32
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-5)
    # the rebuilt policy is the saved one: the original predicts the same
    np.testing.assert_allclose(
        _reference_episode(policy, snapshot, observations), expected, rtol=0, atol=1e-6
    )


def _torch_distributions(policy, snapshot, observations):
    """Mean and std of SB3's action distribution along an episode."""
    state = None
    if isinstance(policy, RecurrentActorCriticPolicy):
        zeros = torch.zeros(policy.lstm_hidden_state_shape)
        state = (zeros, zeros.clone())
    means, stds = [], []
    with torch.no_grad():
        for raw in observations:
            obs, _ = policy.obs_to_tensor(snapshot.obs_stats.normalize(raw))
            if state is None:
                dist = policy.get_distribution(obs)
            else:
                dist, state = policy.get_distribution(obs, state, torch.zeros(1))
            means.append(dist.distribution.mean[0].numpy())
            stds.append(dist.distribution.stddev[0].numpy())
    return np.array(means), np.array(stds)


@pytest.mark.parametrize("kind", ["mlp", "lstm"])
def test_lean_stochastic_same_distribution_and_same_samples(kind, tmp_path):
    snapshot = _snapshot(_policy(kind, seed=3, scale=0.05), tmp_path)
    observations = _raw(30, seed=4)
    means, stds = _torch_distributions(snapshot.policy, snapshot, observations)

    actor = extract_actor(snapshot.policy)
    assert actor is not None and actor.recurrent == (kind == "lstm")
    state = actor.initial_state()
    for raw, mean, std in zip(observations, means, stds, strict=True):
        got, state = actor.mean(snapshot.obs_stats.normalize(raw), state)
        np.testing.assert_allclose(got, mean, rtol=0, atol=1e-5)
        np.testing.assert_allclose(actor.std, std, rtol=1e-6)

    # the same noise gives the same (clipped) samples
    frozen = FrozenPolicy(snapshot)
    assert frozen.lean and not frozen.deterministic
    frozen.rng = np.random.default_rng(7)
    frozen.reset()
    got = np.array([frozen.act(raw) for raw in observations])
    noise_rng = np.random.default_rng(7)
    noise = np.array([noise_rng.standard_normal(4, dtype=np.float32) for _ in observations])
    expected = np.clip(means + stds * noise, ACT.low, ACT.high)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-5)
    interior = (got > ACT.low) & (got < ACT.high)
    assert interior.sum() > 10  # unclipped samples were compared too
    assert not np.allclose(got[interior], np.clip(means, ACT.low, ACT.high)[interior])


def test_lean_forward_is_built_once_per_loaded_snapshot(tmp_path):
    snapshot = _snapshot(_policy("lstm"), tmp_path)
    a, b = FrozenPolicy(snapshot), FrozenPolicy(snapshot)
    assert a._lean is b._lean
    obs = _raw(1, seed=5)[0]
    a.act(obs)
    a.act(obs)
    b.reset()
    first = FrozenPolicy(snapshot, deterministic=True).act(obs)
    # b's state is its own: a's two steps did not move it
    b_det = FrozenPolicy(snapshot, deterministic=True)
    np.testing.assert_array_equal(b_det.act(obs), first)


def test_lean_unseeded_noise_follows_torch_seed(tmp_path):
    snapshot = _snapshot(_policy("mlp"), tmp_path)
    obs = _raw(1, seed=6)[0]
    runs = []
    for _ in range(2):
        torch.manual_seed(11)
        frozen = FrozenPolicy(snapshot)
        runs.append([frozen.act(obs) for _ in range(5)])
    np.testing.assert_array_equal(runs[0], runs[1])


@pytest.mark.parametrize("kind", ["mlp", "lstm"])
def test_unsupported_policies_keep_the_torch_path(kind, tmp_path):
    policy = _policy(kind, use_sde=True)
    snapshot = _snapshot(policy, tmp_path)
    assert extract_actor(snapshot.policy) is None
    frozen = FrozenPolicy(snapshot, deterministic=True)
    assert not frozen.lean
    observations = _raw(10, seed=8)
    expected = _reference_episode(snapshot.policy, snapshot, observations)
    got = np.array([frozen.act(raw) for raw in observations])
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-6)


def test_lean_without_obs_stats(tmp_path):
    policy = _policy("mlp")
    store = SnapshotStore(tmp_path)
    snapshot = store.load(store.save(policy, timestep=0).path)
    assert snapshot.obs_stats is None
    frozen = FrozenPolicy(snapshot, deterministic=True)
    assert frozen.lean
    for raw in _raw(10, seed=9):
        expected, _ = snapshot.policy.predict(raw, deterministic=True)
        np.testing.assert_allclose(frozen.act(raw), expected, rtol=0, atol=1e-5)


def test_loaded_policy_keeps_its_recorded_ortho_init(tmp_path):
    """The rebuild skips the orthogonal init (the weights are overwritten), but the policy still
    says what it was built with, so a snapshot of it records the same kwargs."""
    store = SnapshotStore(tmp_path)
    for ortho in (True, False):
        policy = ActorCriticPolicy(OBS, ACT, lambda _: 0.0, ortho_init=ortho, net_arch=[8])
        loaded = store.load(store.save(policy, timestep=0).path).policy
        assert loaded.ortho_init is ortho
        for key, value in policy.state_dict().items():
            torch.testing.assert_close(loaded.state_dict()[key], value, rtol=0, atol=0)


def _episode(frozen, observations) -> np.ndarray:
    frozen.reset()
    return np.array([frozen.act(raw) for raw in observations])


@pytest.mark.parametrize("kind", ["mlp", "lstm"])
def test_direct_build_matches_predict_before_and_after_the_torch_build(kind, tmp_path, monkeypatch):
    """A snapshot loaded without its torch policy (the numpy actor made from the file's
    tensors) acts as SB3's predict does, and as before the direct build: the same actions bit
    for bit as a snapshot built with torch, deterministic and stochastic, before and after the
    torch policy is built on request."""
    policy = _policy(kind, seed=4)
    snapshot = _snapshot(policy, tmp_path)
    assert not snapshot.policy_built
    observations = _raw(40, seed=12)
    deterministic = _episode(FrozenPolicy(snapshot, deterministic=True), observations)
    stochastic_frozen = FrozenPolicy(snapshot)
    stochastic_frozen.rng = np.random.default_rng(3)
    stochastic = _episode(stochastic_frozen, observations)
    assert not snapshot.policy_built  # acting never needed it
    expected = _reference_episode(policy, snapshot, observations)  # the saved policy's predict
    np.testing.assert_allclose(deterministic, expected, rtol=0, atol=1e-5)

    # the same file built with torch first, as before (numpy actor extracted from it)
    with monkeypatch.context() as patch:
        patch.setattr(format_module, "actor_spec", lambda *args: None)
        eager = format_module.load_snapshot(snapshot.info.path)
    assert eager.policy_built
    np.testing.assert_array_equal(
        _episode(FrozenPolicy(eager, deterministic=True), observations), deterministic
    )
    eager_frozen = FrozenPolicy(eager)
    eager_frozen.rng = np.random.default_rng(3)
    np.testing.assert_array_equal(_episode(eager_frozen, observations), stochastic)

    # after the lazy torch build: predict of the built policy, and the numpy path unchanged
    loaded = snapshot.policy
    assert snapshot.policy_built and loaded is not policy
    np.testing.assert_allclose(
        _reference_episode(loaded, snapshot, observations), expected, rtol=0, atol=1e-6
    )
    after = FrozenPolicy(snapshot, deterministic=True)
    assert after.lean and after.policy is loaded
    np.testing.assert_array_equal(_episode(after, observations), deterministic)
    after_stochastic = FrozenPolicy(snapshot)
    after_stochastic.rng = np.random.default_rng(3)
    np.testing.assert_array_equal(_episode(after_stochastic, observations), stochastic)
    means, stds = _torch_distributions(loaded, snapshot, observations)
    noise_rng = np.random.default_rng(3)
    noise = np.array([noise_rng.standard_normal(4, dtype=np.float32) for _ in observations])
    np.testing.assert_allclose(
        stochastic, np.clip(means + stds * noise, ACT.low, ACT.high), rtol=0, atol=1e-5
    )


@pytest.mark.parametrize("kind", ["mlp", "lstm"])
def test_direct_build_of_a_saved_model_matches_its_predict(kind, tmp_path):
    """Through the store's ``save_model`` and the cache, as self-play loads opponents."""
    venv = VecNormalize(DummyVecEnv([lambda: gym.make("Pendulum-v1")]), clip_obs=4.0)
    venv.seed(0)
    venv.reset()
    for _ in range(30):
        venv.step(np.random.default_rng(0).uniform(-2, 2, size=(1, 1)).astype(np.float32))
    if kind == "mlp":
        model = PPO("MlpPolicy", venv, policy_kwargs=mlp_policy_kwargs(), seed=0)
    else:
        model = RecurrentPPO("MlpLstmPolicy", venv, policy_kwargs=lstm_policy_kwargs(), seed=0)
    path = SnapshotStore(tmp_path).save_model(model).path
    opponent = OpponentCache().get(path, deterministic=True)
    assert opponent.lean and not opponent.snapshot.policy_built
    rng = np.random.default_rng(1)
    state, start = None, np.array([True])
    opponent.reset()
    for _ in range(25):
        raw = rng.normal(0.0, 2.0, size=(3,)).astype(np.float32)
        expected, state = model.predict(
            venv.normalize_obs(raw), state=state, episode_start=start, deterministic=True
        )
        start = np.array([False])
        np.testing.assert_allclose(opponent.act(raw), expected, rtol=0, atol=1e-5)
    assert not opponent.snapshot.policy_built
