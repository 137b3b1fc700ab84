"""Careless use of the views and samplers (issue #10, items 3, 4 and 7): opponents that play NaN
are retired, NaN actions end the episode, and bad arguments fail loudly."""

from __future__ import annotations

import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch
from stable_baselines3.common.policies import ActorCriticPolicy

from sb3_selfplay.sampling import OpponentSampler
from sb3_selfplay.store import SnapshotStore
from sb3_selfplay.view import SelfPlayEnv


def _nan_playing_policy(env: SelfPlayEnv) -> ActorCriticPolicy:
    """Finite weights whose forward pass overflows to inf - inf = NaN (identity activations)."""
    seat = 1 - env.seat
    policy = ActorCriticPolicy(
        env.game.observation_spaces[seat],
        env.game.action_spaces[seat],
        lambda _: 3e-4,
        net_arch=dict(pi=[2, 2], vf=[2]),
        activation_fn=torch.nn.Identity,
    )
    with torch.no_grad():
        net = policy.mlp_extractor.policy_net
        net[0].weight.zero_()
        net[0].bias.fill_(3e38)
        net[2].weight.fill_(1.0)  # 3e38 + 3e38 overflows to inf
        net[2].bias.zero_()
        policy.action_net.weight.zero_()
        policy.action_net.weight[:, 0] = 1.0
        policy.action_net.weight[:, 1] = -1.0  # inf - inf = NaN
    return policy


def test_frozen_opponent_playing_nan_is_retired_for_good(tmp_path):
    env = SelfPlayEnv(
        "sumo-ants", opponent=str(tmp_path), delta=0.0, max_steps=20, opponent_deterministic=True
    )
    path = SnapshotStore(tmp_path).save(_nan_playing_policy(env), timestep=1).path
    _, info = env.reset(seed=0)
    assert info["opponent"] == "main/v00000001"
    with pytest.warns(UserWarning, match=f"retiring snapshot {path}.*non-finite action"):
        _, reward, terminated, _, info = env.step(np.zeros(env.action_space.shape))
    assert info["opponent"] == "random" and np.isfinite(reward) and not terminated
    assert not info.get("unstable", False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # retired once: no second warning, never drawn again
        for seed in range(5):
            assert env.reset(seed=seed)[1]["opponent"] == "random"
            env.step(np.zeros(env.action_space.shape))


def test_fixed_snapshot_opponent_playing_nan_is_replaced(tmp_path):
    probe = SelfPlayEnv("sumo-ants")
    path = SnapshotStore(tmp_path).save(_nan_playing_policy(probe), timestep=1).path
    env = SelfPlayEnv(
        "sumo-ants", opponent=str(path), initial_opponent="zero", opponent_deterministic=True
    )
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="non-finite action.*'zero'"):
        _, reward, _, _, info = env.step(np.zeros(env.action_space.shape))
    assert info["opponent"] == "zero" and np.isfinite(reward)
    env.reset(seed=1)
    assert env.opponent.name == "zero"


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_learner_action_ends_the_episode_as_unstable(bad, tmp_path):
    env = SelfPlayEnv("sumo-ants")
    env.reset(seed=0)
    action = np.zeros(env.action_space.shape)
    action[3] = bad
    obs, reward, terminated, truncated, info = env.step(action)
    assert terminated and not truncated
    assert info["unstable"] is True and info["outcome"] == "draw"
    assert "non-finite action" in info["end_reason"]
    assert reward == 0.0 and np.isfinite(obs).all()


def test_mujoco_warnings_never_write_files_into_the_working_directory(tmp_path):
    """MuJoCo's own log file: bad controls set directly on MjData still warn, but not to disk."""
    code = "import mujoco, numpy as np\n"
    code += (
        "from sb3_selfplay.envs import GAMES\n"
        "cls, fixed = GAMES['sumo-ants']\n"
        "game = cls(**fixed)\n"
        "game.reset(seed=0)\n"
        "game.data.ctrl[:] = np.nan\n"
        "mujoco.mj_step(game.model, game.data)\n"
        "assert game.data.warning.number[int(mujoco.mjtWarning.mjWARN_BADCTRL)] > 0\n"
    )
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    result = subprocess.run(
        [sys.executable, "-c", code],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    assert list(tmp_path.iterdir()) == []
    assert "CTRL" in result.stderr  # the warning still reaches the user, through logging


def test_pool_must_be_a_list_not_a_string(tmp_path):
    with pytest.raises(TypeError, match=r"pool must be a list.*\['main'\]"):
        SelfPlayEnv("sumo-ants", opponent=str(tmp_path), pool="main")
    env = SelfPlayEnv("sumo-ants", opponent=str(tmp_path))
    with pytest.raises(TypeError, match="pool must be a list"):
        env.set_opponent_source(str(tmp_path), pool="main")


def test_pool_of_absent_members_warns_once(tmp_path):
    env = SelfPlayEnv("sumo-ants", opponent=str(tmp_path), pool=["nope"])
    env.reset(seed=0)  # an empty store: nothing to warn about yet, training just started
    policy = ActorCriticPolicy(
        env.observation_space, env.action_space, lambda _: 3e-4, net_arch=dict(pi=[4], vf=[4])
    )
    SnapshotStore(tmp_path).save(policy, timestep=1)
    with pytest.warns(UserWarning, match=r"none of the pool members \['nope'\].*\['main'\]"):
        env.reset(seed=1)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for seed in range(3):
            assert env.reset(seed=seed)[1]["opponent"] == "random"


def test_member_folder_is_not_a_store(tmp_path):
    env = SelfPlayEnv("sumo-ants")
    policy = ActorCriticPolicy(
        env.observation_space, env.action_space, lambda _: 3e-4, net_arch=dict(pi=[4], vf=[4])
    )
    SnapshotStore(tmp_path / "store").save(policy, timestep=1)
    with pytest.raises(ValueError, match=r"one pool member.*pool=\['main'\]"):
        SelfPlayEnv("sumo-ants", opponent=str(tmp_path / "store" / "main"))
    with pytest.raises(ValueError, match="not a snapshot store"):
        OpponentSampler(
            Path(tmp_path / "store" / "main"),
            observation_space=env.observation_space,
            action_space=env.action_space,
        )
    # the store itself, and an empty folder (a store before its first snapshot), are fine
    SelfPlayEnv("sumo-ants", opponent=str(tmp_path / "store"))
    (tmp_path / "empty").mkdir()
    SelfPlayEnv("sumo-ants", opponent=str(tmp_path / "empty"))


@pytest.mark.parametrize("bad", ["no", "False", 0, 1, None])
def test_opponent_deterministic_must_be_a_bool(bad, tmp_path):
    with pytest.raises(TypeError, match="must be a bool"):
        SelfPlayEnv("sumo-ants", opponent_deterministic=bad)
    env = SelfPlayEnv("sumo-ants")
    with pytest.raises(TypeError, match="must be a bool"):
        OpponentSampler(
            tmp_path,
            observation_space=env.observation_space,
            action_space=env.action_space,
            deterministic=bad,
        )
