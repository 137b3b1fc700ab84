"""The single-agent gymnasium views (SPEC §3): registration, spaces, seats, rewards, infos,
opponents, the setters the callbacks drive, input errors, and silence."""

from __future__ import annotations

import subprocess
import sys
import warnings

import gymnasium
import mujoco
import numpy as np
import pytest
from stable_baselines3.common.env_checker import check_env
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

import sb3_selfplay  # noqa: F401  (registers the ids)
from sb3_selfplay.view import SelfPlayEnv

#: id -> (observation size, action bound, learner seat; None: drawn at every reset)
IDS = {
    "SumoAnts-v0": (137, 1.0, None),
    "SumoHumans-v0": (395, 0.4, None),
    "RunToGoalAnts-v0": (122, 1.0, None),
    "RunToGoalHumans-v0": (380, 0.4, None),
    "YouShallNotPassRunner-v0": (380, 0.4, 1),
    "YouShallNotPassBlocker-v0": (380, 0.4, 0),
    "KickAndDefendKicker-v0": (384, 0.4, 0),
    "KickAndDefendKeeper-v0": (384, 0.4, 1),
}


def make(env_id: str, **kwargs) -> gymnasium.Env:
    return gymnasium.make(f"sb3_selfplay/{env_id}", **kwargs)


class RecordingPredictor:
    """An SB3-like model: ``predict(obs, state=None, episode_start=None, deterministic=False)``
    returning ``(action, state)``; records what it was given."""

    def __init__(self, action_size: int, value: float = 0.3) -> None:
        self.action = np.full(action_size, value, dtype=np.float32)
        self.calls: list[dict] = []

    def predict(self, observation, state=None, episode_start=None, deterministic=False):
        self.calls.append(
            {
                "obs": np.array(observation),
                "state": state,
                "episode_start": episode_start,
                "deterministic": deterministic,
            }
        )
        return self.action.copy(), len(self.calls)


# -------------------------------------------------------------------------------- registration
def test_all_eight_ids_registered():
    for env_id in IDS:
        assert f"sb3_selfplay/{env_id}" in gymnasium.registry, env_id


def test_make_with_module_prefix_in_a_fresh_interpreter():
    code = (
        "import gymnasium; env = gymnasium.make('sb3_selfplay:sb3_selfplay/SumoAnts-v0'); "
        "obs, _ = env.reset(seed=0); print(obs.shape)"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "(137,)"


@pytest.mark.filterwarnings("ignore:We recommend you to use a symmetric and normalized Box")
@pytest.mark.parametrize("env_id", list(IDS))
def test_check_env_spaces_and_seat(env_id):  # humanoid actions are ±0.4 by SPEC (SB3 warns)
    size, bound, seat = IDS[env_id]
    env = make(env_id)
    check_env(env.unwrapped)
    assert env.observation_space.shape == (size,)
    assert env.action_space.shape == ((8,) if bound == 1.0 else (17,))
    assert np.all(env.action_space.low == np.float32(-bound))
    assert np.all(env.action_space.high == np.float32(bound))
    obs, info = env.reset(seed=0)
    assert obs.shape == (size,) and env.observation_space.contains(obs)
    if seat is None:  # symmetric games draw the learner's seat (default seat="random")
        assert info["seat"] == env.unwrapped.seat
        seats = {env.reset(seed=s)[1]["seat"] for s in range(12)}
        assert seats == {0, 1}
    else:
        assert env.unwrapped.seat == seat
    game = env.unwrapped.game
    assert isinstance(game.model, mujoco.MjModel) and isinstance(game.data, mujoco.MjData)
    for agent in ("agent0", "agent1"):
        joint = game.model.joint(f"{agent}/root")
        assert joint.type == mujoco.mjtJoint.mjJNT_FREE
        assert game.data.joint(f"{agent}/root").qpos.shape == (7,)
    env.close()


def test_learner_observation_is_its_seat():
    """The runner plays seat 1: its observation starts with agent 1's qpos."""
    env = make("YouShallNotPassRunner-v0")
    obs, _ = env.reset(seed=0)
    data = env.unwrapped.game.data
    np.testing.assert_array_equal(obs[:7], data.joint("agent1/root").qpos)
    np.testing.assert_array_equal(obs[-24:-17], data.joint("agent0/root").qpos)


# ------------------------------------------------------------------------------------- seats
def test_seat_choice_in_symmetric_games():
    env = make("SumoAnts-v0", seat=1)
    obs, info = env.reset(seed=0)
    assert env.unwrapped.seat == 1 and info["seat"] == 1
    np.testing.assert_array_equal(obs[:7], env.unwrapped.game.data.joint("agent1/root").qpos)
    env = make("SumoAnts-v0", seat="random")
    seats = set()
    for seed in range(20):
        _, info = env.reset(seed=seed)
        seats.add(env.unwrapped.seat)
        assert info["seat"] == env.unwrapped.seat
        obs, _, _, _, info = env.step(env.action_space.sample())
        assert info["seat"] == env.unwrapped.seat
        learner = f"agent{env.unwrapped.seat}/root"
        np.testing.assert_array_equal(obs[:7], env.unwrapped.game.data.joint(learner).qpos)
    assert seats == {0, 1}


# ----------------------------------------------------------------------------- rewards, infos
def _dense_and_sparse(info) -> tuple[float, float]:
    return info["reward_dense"], info["reward_sparse"]


@pytest.mark.parametrize("alpha", [0.0, 0.3, 1.0])
@pytest.mark.parametrize("env_id", ["SumoHumans-v0", "KickAndDefendKeeper-v0"])
def test_reward_mixes_dense_and_sparse(env_id, alpha):
    env = make(env_id, alpha=alpha, max_steps=3, opponent="zero")
    env.reset(seed=0)
    for step in range(3):
        _, reward, terminated, truncated, info = env.step(env.action_space.sample())
        dense, sparse = _dense_and_sparse(info)
        assert info["alpha"] == alpha
        assert reward == pytest.approx(alpha * dense + (1 - alpha) * sparse, abs=1e-9)
        if step < 2:
            assert not terminated and sparse == 0.0 and "outcome" not in info
        else:
            assert terminated and not truncated
            assert sparse != 0.0  # time limit: both -1000 (sumo) / keeper +1000 or more
            assert info["outcome"] in ("win", "loss", "draw")
    assert dense != 0.0


def test_forced_ending_reward_and_outcome_from_the_learners_side():
    """Push the learner (seat 1) out of the ring: its sparse reward and outcome are its own."""
    env = make("SumoAnts-v0", seat=1, alpha=0.3, opponent="zero", require_contact=False)
    env.reset(seed=0)
    game = env.unwrapped.game
    joint = game.data.joint("agent1/root")
    joint.qpos[:3] = (game.radius + 1.0, 0.0, 2.0)
    joint.qvel[:] = 0
    _, reward, terminated, _, info = env.step(np.zeros(8, dtype=np.float32))
    assert terminated
    assert info["outcome"] == "loss" and info["reward_sparse"] == -1000.0
    assert reward == pytest.approx(0.3 * info["reward_dense"] + 0.7 * -1000.0)


def test_info_keys():
    env = make("RunToGoalAnts-v0", opponent="zero", max_steps=2)
    _, info = env.reset(seed=0)
    assert info["opponent"] == "zero"
    _, _, _, _, info = env.step(env.action_space.sample())
    for key in ("reward_dense", "reward_sparse", "alpha", "opponent"):
        assert key in info
    assert info["opponent"] == "zero" and "outcome" not in info
    terms = [
        k for k in info if k.startswith("reward_") and k not in ("reward_dense", "reward_sparse")
    ]
    assert info["reward_dense"] == pytest.approx(sum(info[k] for k in terms))
    _, _, terminated, _, info = env.step(env.action_space.sample())
    assert terminated and info["outcome"] == "draw"


# --------------------------------------------------------------------------------- opponents
def _opponent_ctrl(env) -> np.ndarray:
    game = env.unwrapped.game
    return game.data.ctrl[game.agents[1 - env.unwrapped.seat].actuator_ids].copy()


def test_zero_and_random_opponents():
    env = make("RunToGoalAnts-v0", opponent="zero")
    env.reset(seed=0)
    for _ in range(3):
        env.step(env.action_space.sample())
        assert np.all(_opponent_ctrl(env) == 0.0)
    env = make("RunToGoalAnts-v0", opponent="random")
    _, info = env.reset(seed=0)
    assert info["opponent"] == "random"
    controls = []
    for _ in range(3):
        env.step(np.zeros(8, dtype=np.float32))
        controls.append(_opponent_ctrl(env))
    assert np.all(np.abs(controls) <= 1.0)
    assert not np.allclose(controls[0], controls[1])


def test_seeded_reset_replays_the_episode_with_a_random_opponent():
    def episode():
        env = make("RunToGoalAnts-v0", opponent="random")
        env.reset(seed=7)
        actions = np.random.default_rng(0).uniform(-1, 1, (5, 8)).astype(np.float32)
        return [env.step(a)[0] for a in actions]

    np.testing.assert_array_equal(episode(), episode())


@pytest.mark.parametrize("env_id", ["RunToGoalAnts-v0", "YouShallNotPassBlocker-v0"])
def test_predict_opponent_gets_the_other_seats_observation(env_id):
    env = make(env_id)
    game = env.unwrapped.game
    model = RecordingPredictor(game.action_spaces[1].shape[0])  # both seats' sizes are equal
    env.unwrapped.set_opponent_source(model)
    obs, info = env.reset(seed=0)
    seat = env.unwrapped.seat  # drawn at reset in symmetric games
    other = f"agent{1 - seat}/root"
    assert info["opponent"] == "RecordingPredictor"
    expected_first = []
    for _ in range(3):
        expected_first.append(game.data.joint(other).qpos.copy())  # opponent's own qpos first
        env.step(env.action_space.sample())
        np.testing.assert_allclose(_opponent_ctrl(env), model.action)  # its action was used
    assert len(model.calls) == 3
    for call, own_qpos in zip(model.calls, expected_first, strict=True):
        assert call["obs"].shape == game.observation_spaces[1 - seat].shape
        np.testing.assert_array_equal(call["obs"][:7], own_qpos)
        assert not np.array_equal(call["obs"][:7], obs[:7])
    assert model.calls[0]["state"] is None and model.calls[1]["state"] == 1  # state carried
    assert bool(np.all(model.calls[0]["episode_start"]))
    assert not bool(np.any(model.calls[1]["episode_start"]))
    env.reset(seed=1)
    env.step(env.action_space.sample())
    assert model.calls[-1]["state"] is None and bool(np.all(model.calls[-1]["episode_start"]))


# ---------------------------------------------------------------------------------- setters
def test_setters_on_the_env():
    env = make("SumoAnts-v0", opponent="random")
    view = env.unwrapped
    view.set_alpha(0.25)
    assert view.alpha == 0.25
    env.reset(seed=0)
    assert env.step(env.action_space.sample())[4]["alpha"] == 0.25
    view.set_randomization(0.0)
    radii = set()
    for seed in range(4):
        env.reset(seed=seed)
        radii.add(view.game.radius)
    assert radii == {3.5}
    view.set_opponent_source("zero")
    _, info = env.reset(seed=0)
    assert info["opponent"] == "zero"
    env.step(env.action_space.sample())
    assert np.all(_opponent_ctrl(env) == 0.0)


def test_setters_through_dummy_vec_env():
    venv = DummyVecEnv([lambda: make("SumoAnts-v0", opponent="random") for _ in range(2)])
    venv.env_method("set_alpha", 0.4)
    venv.env_method("set_randomization", 0.0)
    venv.env_method("set_opponent_source", "zero", indices=[1])
    assert venv.get_attr("alpha") == [0.4, 0.4]
    venv.seed(0)
    venv.reset()
    _, _, _, infos = venv.step(np.zeros((2, 8), dtype=np.float32))
    assert [info["opponent"] for info in infos] == ["random", "zero"]
    assert [info["alpha"] for info in infos] == [0.4, 0.4]
    assert [env.unwrapped.game.radius for env in venv.envs] == [3.5, 3.5]
    assert [env.unwrapped.game.randomization for env in venv.envs] == [0.0, 0.0]
    venv.close()


def test_setters_through_subproc_vec_env():
    venv = SubprocVecEnv(
        [lambda: make("RunToGoalAnts-v0", opponent="random", seat=0) for _ in range(2)]
    )
    try:
        venv.env_method("set_alpha", 0.0)
        venv.env_method("set_opponent_source", "zero")
        venv.env_method("set_randomization", 0.0)
        assert venv.get_attr("alpha") == [0.0, 0.0]
        venv.reset()
        _, rewards, _, infos = venv.step(np.zeros((2, 8), dtype=np.float32))
        assert [info["opponent"] for info in infos] == ["zero", "zero"]
        assert np.all(rewards == 0.0)  # alpha 0: only the (zero) sparse reward mid-episode
        obs = venv.reset()
        np.testing.assert_array_equal(obs[0], obs[1])  # randomization 0: the same world
    finally:
        venv.close()


# ------------------------------------------------------------------------------ input errors
def test_unknown_env_id():
    with pytest.raises(gymnasium.error.Error, match="NoSuchGame"):
        gymnasium.make("sb3_selfplay/NoSuchGame-v0")


def test_unknown_game():
    with pytest.raises(ValueError, match="unknown game 'pingpong'"):
        SelfPlayEnv(game="pingpong")


def test_arena_radius_must_be_positive():
    with pytest.raises(ValueError, match="radius"):
        make("SumoAnts-v0", radius_range=(0, 1))
    env = make("SumoAnts-v0")
    with pytest.raises(ValueError, match="radius"):
        env.unwrapped.game.set_radius(0)


def test_unknown_seat_and_role():
    with pytest.raises(ValueError, match="unknown seat 2"):
        make("SumoAnts-v0", seat=2)
    with pytest.raises(ValueError, match="unknown role 'goalie'"):
        make("KickAndDefendKicker-v0", role="goalie")
    with pytest.raises(ValueError, match="role"):
        SelfPlayEnv(game="kick-and-defend")  # asymmetric: needs a role


def test_wrong_action_shape():
    env = make("SumoAnts-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must have shape \(8,\)"):
        env.unwrapped.step(np.zeros(17, dtype=np.float32))


@pytest.mark.parametrize("alpha", [-0.1, 1.5, float("nan")])
def test_alpha_outside_unit_interval(alpha):
    with pytest.raises(ValueError, match="alpha"):
        make("SumoAnts-v0", alpha=alpha)
    env = make("SumoAnts-v0")
    with pytest.raises(ValueError, match="alpha"):
        env.unwrapped.set_alpha(alpha)


def test_randomization_outside_unit_interval():
    with pytest.raises(ValueError, match="randomization"):
        make("SumoAnts-v0", randomization=2.0)


def test_unknown_opponent():
    with pytest.raises(ValueError, match="unknown opponent"):
        make("SumoAnts-v0", opponent="nobody")


# -------------------------------------------------------------------------------- silence
@pytest.mark.parametrize("env_id", list(IDS))
def test_construct_reset_step_print_nothing(env_id, capfd):
    capfd.readouterr()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env = make(env_id)
        env.reset(seed=0)
        for _ in range(5):
            env.step(env.action_space.sample())
        env.close()
    out, err = capfd.readouterr()
    assert out == "" and err == ""
    assert [str(w.message) for w in caught] == []
