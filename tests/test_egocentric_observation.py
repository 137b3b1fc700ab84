"""Sumo's ``egocentric_observation``: the other torso and the ring's centre in the agent's own
torso frame, appended to the paper's observation."""

from __future__ import annotations

import gymnasium
import mujoco
import numpy as np
import pytest
from sb3_selfplay.envs import make_game
from sb3_selfplay.envs.game import yaw_quat
from tiny_run import ROLLOUT, TINY

import sb3_selfplay  # noqa: F401  (registers the env ids)
from sb3_selfplay.evaluate import play_match
from sb3_selfplay.snapshot_format import SnapshotError
from sb3_selfplay.store import SnapshotStore
from sb3_selfplay.trainer import STORE, SelfPlayTrainer


def _placed(game, yaw: float, me: tuple[float, float], other: tuple[float, float]) -> np.ndarray:
    """Seat 0's observation with both torsos upright at 0.6 m, seat 0 turned by ``yaw``."""
    game.reset(seed=0)
    for seat, (x, y), turn in ((0, me, yaw), (1, other, 0.0)):
        start = game.agents[seat].qpos_slice.start
        game.data.qpos[start : start + 3] = (x, y, 0.6 + game.RING_HEIGHT)
        game.data.qpos[start + 3 : start + 7] = yaw_quat(turn)
    mujoco.mj_forward(game.model, game.data)
    return game._observe(0)


@pytest.mark.parametrize("body", ["ant", "humanoid"])
def test_the_paper_observation_is_kept_and_the_two_blocks_follow_it(body):
    name = f"sumo-{body}s" if body == "ant" else "sumo-humans"
    paper = make_game(name, parallel=False)
    egocentric = make_game(name, parallel=False, egocentric_observation=True)
    (plain, _), (extended, _) = paper.reset(seed=3), egocentric.reset(seed=3)
    assert extended[0].shape == (plain[0].shape[0] + 6,)
    np.testing.assert_array_equal(extended[0][:-6], plain[0])
    structure = egocentric.observation_structures[0]
    assert list(structure)[-2:] == ["opponent_in_torso_frame", "ring_center_in_torso_frame"]
    assert sum(structure.values()) == egocentric.observation_spaces[0].shape[0]
    assert "opponent_in_torso_frame" not in paper.observation_structures[0]
    paper.close()
    egocentric.close()


@pytest.mark.parametrize("yaw", [0.0, 0.7, np.pi / 2, 2.5, -2.0])
def test_an_opponent_straight_ahead_reads_the_same_whichever_way_the_agent_faces(yaw):
    game = make_game("sumo-ants", parallel=False, egocentric_observation=True)
    me = np.array([0.4, -0.3])
    ahead = me + 1.5 * np.array([np.cos(yaw), np.sin(yaw)])
    obs = _placed(game, yaw, tuple(me), tuple(ahead))
    opponent, centre = obs[-6:-3], obs[-3:]
    np.testing.assert_allclose(opponent, [1.5, 0.0, 0.0], atol=1e-9)
    # the centre: -me, turned back by the yaw
    c, s = np.cos(yaw), np.sin(yaw)
    np.testing.assert_allclose(centre[:2], [c * -me[0] + s * -me[1], -s * -me[0] + c * -me[1]])
    # the paper's world-frame block moves with the yaw where the new one does not
    names = list(game.observation_structures[0])
    sizes = list(game.observation_structures[0].values())
    start = sum(sizes[: names.index("opponent_relative_xy")])
    np.testing.assert_allclose(obs[start : start + 2], ahead - me, atol=1e-12)
    game.close()


def test_the_opponent_on_the_left_is_on_the_left():
    game = make_game("sumo-ants", parallel=False, egocentric_observation=True)
    # facing +y (north), the other ant at -x (west) is on the agent's left: positive torso y
    obs = _placed(game, np.pi / 2, (0.0, 0.0), (-1.0, 0.0))
    np.testing.assert_allclose(obs[-6:-3], [0.0, 1.0, 0.0], atol=1e-9)
    obs = _placed(game, np.pi / 2, (0.0, 0.0), (1.0, 0.0))
    np.testing.assert_allclose(obs[-6:-3], [0.0, -1.0, 0.0], atol=1e-9)
    game.close()


def test_the_env_id_takes_it_through_game_kwargs():
    env = gymnasium.make("sb3_selfplay/SumoAnts-v0", egocentric_observation=True)
    plain = gymnasium.make("sb3_selfplay/SumoAnts-v0")
    assert env.observation_space.shape[0] == plain.observation_space.shape[0] + 6
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    env.close()
    plain.close()


@pytest.mark.parametrize("bad", ["yes", 1, None])
def test_a_value_other_than_true_or_false_is_refused(bad):
    with pytest.raises(TypeError, match="egocentric_observation must be True or False"):
        make_game("sumo-ants", parallel=False, egocentric_observation=bad)


def test_a_run_trains_on_it_and_its_snapshots_play_only_where_the_blocks_are(tmp_path):
    hyper = {**TINY, "game_kwargs": {"egocentric_observation": True}}
    with SelfPlayTrainer("SumoAnts-v0", tmp_path / "run", hyperparams=hyper) as trainer:
        trainer.learn(2 * ROLLOUT)  # the second rollout's opponents are the first's snapshots
    store = SnapshotStore(tmp_path / "run" / STORE)
    names = store.names()
    snapshot = store.path(names[0], store.latest_version(names[0]))
    result = play_match(
        "sumo-ants", snapshot, "zero", n_games=1, game_kwargs={"egocentric_observation": True}
    )
    assert result.n == 1
    # in the paper's game the snapshot's observation is 6 too long: refused, with the sizes
    with pytest.raises(SnapshotError, match="observation"):
        play_match("sumo-ants", snapshot, "zero", n_games=1)
