"""Opponents (frozen snapshots, random, zero, predict wrappers), their cache, and the paper's
policy networks from ``sb3_selfplay.policies``."""

from __future__ import annotations

import os

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces
from sb3_contrib import RecurrentPPO
from sb3_contrib.common.recurrent.type_aliases import RNNStates
from stable_baselines3 import PPO

from sb3_selfplay.opponents import (
    FrozenPolicy,
    Opponent,
    OpponentCache,
    PredictorOpponent,
    RandomOpponent,
    ZeroOpponent,
    make_opponent,
)
from sb3_selfplay.policies import (
    LSTM_POLICY_KWARGS,
    MLP_POLICY_KWARGS,
    ReLUEmbedding,
    lstm_policy_kwargs,
    mlp_policy_kwargs,
)
from sb3_selfplay.store import SnapshotError, SnapshotStore


def _amplify_actions(model) -> None:
    """Scale the action head so actions are large: some get clipped, differences show."""
    generator = torch.Generator().manual_seed(0)
    weight = model.policy.action_net.weight
    with torch.no_grad():
        weight.copy_(torch.randn(weight.shape, generator=generator))


@pytest.fixture(scope="module")
def mlp_model(normalized_pendulum) -> PPO:
    venv = normalized_pendulum(0, clip_obs=3.0)
    model = PPO("MlpPolicy", venv, policy_kwargs=mlp_policy_kwargs(), seed=0)
    _amplify_actions(model)
    return model


@pytest.fixture(scope="module")
def lstm_model(normalized_pendulum) -> RecurrentPPO:
    venv = normalized_pendulum(1, clip_obs=3.0)
    model = RecurrentPPO("MlpLstmPolicy", venv, policy_kwargs=lstm_policy_kwargs(), seed=1)
    _amplify_actions(model)
    return model


def _raw_observations(n: int, seed: int) -> list[np.ndarray]:
    """Raw Pendulum observations along a random trajectory."""
    env = gym.make("Pendulum-v1")
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = [obs]
    for _ in range(n - 1):
        obs, *_ = env.step(rng.uniform(-2, 2, size=(1,)).astype(np.float32))
        out.append(obs)
    return out


# ---- the paper's networks ------------------------------------------------------------------


def linears(net: torch.nn.Module) -> list[tuple[int, int]]:
    """(in, out) of every Linear layer in ``net``."""
    return [
        (m.in_features, m.out_features) for m in net.modules() if isinstance(m, torch.nn.Linear)
    ]


def test_kwargs_functions_return_fresh_copies():
    first, second = mlp_policy_kwargs(), mlp_policy_kwargs()
    assert first == MLP_POLICY_KWARGS and first is not second
    first["net_arch"]["pi"].append(7)
    assert MLP_POLICY_KWARGS["net_arch"]["pi"] == [128, 128] == second["net_arch"]["pi"]
    lstm = lstm_policy_kwargs()
    lstm["features_extractor_kwargs"]["features_dim"] = 3
    assert LSTM_POLICY_KWARGS["features_extractor_kwargs"] == {"features_dim": 128}


def test_mlp_policy_shape(mlp_model):
    policy = mlp_model.policy
    assert linears(policy.mlp_extractor.policy_net) == [(3, 128), (128, 128)]
    assert linears(policy.mlp_extractor.value_net) == [(3, 128), (128, 128)]
    for net in (policy.mlp_extractor.policy_net, policy.mlp_extractor.value_net):
        assert sum(isinstance(m, torch.nn.Tanh) for m in net) == 2
    assert (policy.action_net.in_features, policy.action_net.out_features) == (128, 1)
    assert (policy.value_net.in_features, policy.value_net.out_features) == (128, 1)
    assert policy.log_std.shape == (1,)  # state-independent learned log-std
    policy_ids = {id(p) for p in policy.mlp_extractor.policy_net.parameters()}
    assert policy_ids.isdisjoint(id(p) for p in policy.mlp_extractor.value_net.parameters())


def test_lstm_policy_shape_and_separate_actor_critic(lstm_model):
    policy = lstm_model.policy
    actor = [policy.pi_features_extractor, policy.lstm_actor, policy.action_net]
    critic = [policy.vf_features_extractor, policy.lstm_critic, policy.value_net]
    for extractor in (policy.pi_features_extractor, policy.vf_features_extractor):
        assert isinstance(extractor, ReLUEmbedding)
        assert (extractor.linear.in_features, extractor.linear.out_features) == (3, 128)
        assert isinstance(extractor.activation, torch.nn.ReLU)
    for lstm in (policy.lstm_actor, policy.lstm_critic):
        assert (lstm.input_size, lstm.hidden_size, lstm.num_layers) == (128, 128, 1)
    assert (policy.action_net.in_features, policy.action_net.out_features) == (128, 1)
    assert (policy.value_net.in_features, policy.value_net.out_features) == (128, 1)
    assert list(policy.mlp_extractor.parameters()) == []  # linear outputs right after the LSTM
    assert policy.pi_features_extractor is not policy.vf_features_extractor
    actor_ids = {id(p) for module in actor for p in module.parameters()}
    critic_ids = {id(p) for module in critic for p in module.parameters()}
    assert actor_ids.isdisjoint(critic_ids)

    # The value loss reaches the critic's modules only, through the real forward path.
    policy.zero_grad(set_to_none=True)
    obs = torch.randn(4, 3)
    h, c = torch.randn((1, 4, 128)), torch.randn((1, 4, 128))
    values, _, _ = policy.evaluate_actions(
        obs, torch.zeros(4, 1), RNNStates((h, c), (h, c)), torch.zeros(4)
    )
    values.sum().backward()
    assert all(p.grad is None or not p.grad.any() for m in actor for p in m.parameters())
    assert all(p.grad is not None and p.grad.any() for m in critic for p in m.parameters())
    policy.zero_grad(set_to_none=True)


# ---- frozen snapshots ------------------------------------------------------------------------


def test_frozen_mlp_matches_model_predict(mlp_model, tmp_path):
    vec_normalize = mlp_model.get_vec_normalize_env()
    info = SnapshotStore(tmp_path).save_model(mlp_model, timestep=99)
    frozen = FrozenPolicy(SnapshotStore(tmp_path).load(info.path), deterministic=True)
    assert frozen.name == "main/v00000001" and frozen.info.timestep == 99
    assert isinstance(frozen, Opponent)
    frozen.reset()
    clipped = 0
    space = mlp_model.observation_space
    space.seed(3)
    for raw in [space.sample() for _ in range(30)]:
        expected, _ = mlp_model.predict(vec_normalize.normalize_obs(raw), deterministic=True)
        action = frozen.act(raw)
        assert action.shape == (1,)
        np.testing.assert_allclose(action, expected, rtol=0, atol=1e-6)
        clipped += int(np.abs(expected[0]) == 2.0)
    assert 0 < clipped < 30  # both clipped and unclipped actions were compared


def test_frozen_lstm_matches_model_predict_with_state(lstm_model, tmp_path):
    vec_normalize = lstm_model.get_vec_normalize_env()
    info = SnapshotStore(tmp_path).save_model(lstm_model)
    snapshot = SnapshotStore(tmp_path).load(info.path)
    frozen = FrozenPolicy(snapshot, deterministic=True)
    observations = _raw_observations(10, seed=4)

    def reference_episode() -> list[np.ndarray]:
        state, start, actions = None, np.array([True]), []
        for raw in observations:
            action, state = lstm_model.predict(
                vec_normalize.normalize_obs(raw),
                state=state,
                episode_start=start,
                deterministic=True,
            )
            start = np.array([False])
            actions.append(action)
        return actions

    expected = reference_episode()
    for _ in range(2):  # the second episode checks that reset() really clears the state
        frozen.reset()
        got = [frozen.act(raw) for raw in observations]
        np.testing.assert_allclose(np.array(got), np.array(expected), rtol=0, atol=1e-5)

    # State carries over: the last observation alone gives a different action.
    fresh = FrozenPolicy(snapshot, deterministic=True)
    assert not np.allclose(fresh.act(observations[-1]), expected[-1], atol=1e-4)


def test_frozen_stochastic_actions_vary_and_stay_in_bounds(mlp_model, tmp_path):
    info = SnapshotStore(tmp_path).save_model(mlp_model)
    frozen = FrozenPolicy(SnapshotStore(tmp_path).load(info.path))
    raw = _raw_observations(1, seed=5)[0]
    actions = np.array([frozen.act(raw) for _ in range(50)])
    assert np.all(np.abs(actions) <= 2.0)
    assert len(np.unique(actions)) > 1


def test_frozen_rejects_wrong_observation_shape(mlp_model, tmp_path):
    info = SnapshotStore(tmp_path).save_model(mlp_model)
    frozen = FrozenPolicy(SnapshotStore(tmp_path).load(info.path))
    with pytest.raises(ValueError, match=r"shape \(4,\).*\(3,\)"):
        frozen.act(np.zeros(4, dtype=np.float32))


# ---- simple opponents ------------------------------------------------------------------------


def test_random_opponent_is_seeded_and_in_bounds():
    space = spaces.Box(-0.4, 0.4, shape=(17,), dtype=np.float32)
    a, b = RandomOpponent(space, seed=3), RandomOpponent(space, seed=3)
    first = [a.act(np.zeros(3)) for _ in range(5)]
    np.testing.assert_array_equal(first, [b.act(np.zeros(3)) for _ in range(5)])
    assert all(space.contains(action) for action in first)
    assert len({tuple(x) for x in first}) == 5
    assert a.name == "random" and isinstance(a, Opponent)
    discrete = RandomOpponent(spaces.Discrete(3), seed=0).act(np.zeros(1))
    assert isinstance(discrete, np.ndarray) and int(discrete) in (0, 1, 2)


def test_zero_opponent():
    zero = ZeroOpponent(spaces.Box(-1, 1, shape=(8,), dtype=np.float32))
    np.testing.assert_array_equal(zero.act(np.ones(3)), np.zeros(8, dtype=np.float32))
    assert zero.name == "zero"
    shifted = ZeroOpponent(spaces.Box(0.5, 1.0, shape=(2,), dtype=np.float32))
    np.testing.assert_array_equal(shifted.act(None), [0.5, 0.5])


class _RecordingModel:
    """A predict() that records what it is given."""

    def __init__(self) -> None:
        self.calls: list[tuple[object, bool]] = []

    def predict(self, obs, state=None, episode_start=None, deterministic=False):
        self.calls.append((state, bool(episode_start[0])))
        return np.array([float(len(self.calls))]), ("state", len(self.calls))


def test_predictor_opponent_keeps_state_per_episode():
    model = _RecordingModel()
    opponent = PredictorOpponent(model, name="rec")
    opponent.reset()
    for _ in range(3):
        opponent.act(np.zeros(3))
    opponent.reset()
    opponent.act(np.zeros(3))
    assert model.calls == [
        (None, True),
        (("state", 1), False),
        (("state", 2), False),
        (None, True),
    ]
    assert opponent.name == "rec"


def test_predictor_opponent_wraps_recurrent_model(lstm_model):
    opponent = PredictorOpponent(lstm_model, deterministic=True)
    assert opponent.name == "RecurrentPPO"
    observations = _raw_observations(5, seed=6)
    state, start, expected = None, np.array([True]), []
    for obs in observations:
        action, state = lstm_model.predict(
            obs, state=state, episode_start=start, deterministic=True
        )
        start = np.array([False])
        expected.append(action)
    for _ in range(2):
        opponent.reset()
        got = [opponent.act(obs) for obs in observations]
        np.testing.assert_allclose(np.array(got), np.array(expected), atol=1e-6)


# ---- cache and factory -----------------------------------------------------------------------


def test_cache_hits_do_not_reload(mlp_model, tmp_path, counting_loads):
    store = SnapshotStore(tmp_path)
    paths = [store.save_model(mlp_model).path for _ in range(3)]
    cache = OpponentCache(max_size=2)
    first, second = cache.get(paths[0]), cache.get(paths[0])
    assert first is not second and first.snapshot.policy is second.snapshot.policy
    assert len(counting_loads) == 1 and cache.hits == 1
    cache.get(paths[1])
    cache.get(paths[0])  # refreshes paths[0]: paths[1] is now the oldest
    cache.get(paths[2])  # evicts paths[1]
    assert len(counting_loads) == 3 and len(cache) == 2
    cache.get(paths[0])
    assert len(counting_loads) == 3
    cache.get(paths[1])
    assert len(counting_loads) == 4
    stat = paths[0].stat()
    os.utime(paths[0], ns=(stat.st_atime_ns, stat.st_mtime_ns + 10**9))
    cache.get(paths[0])  # changed on disk: reloaded
    assert len(counting_loads) == 5


def test_cache_checks_spaces(mlp_model, tmp_path):
    path = SnapshotStore(tmp_path).save_model(mlp_model).path
    cache = OpponentCache(observation_space=spaces.Box(-1, 1, shape=(7,)))
    with pytest.raises(SnapshotError, match=r"expected Box\(shape=\(7,\)\)"):
        cache.get(path)
    with pytest.raises(ValueError, match="max_size"):
        OpponentCache(max_size=0)


def test_make_opponent(mlp_model, tmp_path):
    obs_space, act_space = mlp_model.observation_space, mlp_model.action_space
    assert isinstance(make_opponent("random", obs_space, act_space), RandomOpponent)
    assert isinstance(make_opponent("zero", obs_space, act_space), ZeroOpponent)
    path = SnapshotStore(tmp_path).save_model(mlp_model).path
    frozen = make_opponent(path, obs_space, act_space)
    assert isinstance(frozen, FrozenPolicy) and frozen.name == "main/v00000001"
    cached = make_opponent(str(path), obs_space, act_space, cache=OpponentCache())
    assert isinstance(cached, FrozenPolicy)
    assert isinstance(make_opponent(mlp_model, obs_space, act_space), PredictorOpponent)
    assert make_opponent(frozen, obs_space, act_space) is frozen
    with pytest.raises(ValueError, match=r"'rnadom'.*\['random', 'zero'\]"):
        make_opponent("rnadom", obs_space, act_space)
    with pytest.raises(ValueError, match="OpponentSampler"):
        make_opponent(tmp_path, obs_space, act_space)
    with pytest.raises(SnapshotError, match="action space mismatch"):
        make_opponent(path, obs_space, spaces.Box(-1, 1, shape=(2,)))
    with pytest.raises(TypeError, match="int"):
        make_opponent(3, obs_space, act_space)
