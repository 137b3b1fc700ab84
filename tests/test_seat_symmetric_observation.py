"""Sumo's ``seat_symmetric_observation``: seat 1 reads the game turned by half a turn, so both
seats read the same numbers in mirrored states and one policy can play either."""

from __future__ import annotations

import gymnasium
import mujoco
import numpy as np
import pytest
from sb3_selfplay.envs import make_game
from sb3_selfplay.envs.symmetry import HalfTurn
from tiny_run import ROLLOUT, TINY

import sb3_selfplay  # noqa: F401  (registers the env ids)
from sb3_selfplay.evaluate import play_match
from sb3_selfplay.store import SnapshotStore
from sb3_selfplay.trainer import STORE, SelfPlayTrainer

GAMES = ["sumo-ants", "sumo-humans"]


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    (a1, b1, c1, d1), (a2, b2, c2, d2) = a, b
    return np.array(
        [
            a1 * a2 - b1 * b2 - c1 * c2 - d1 * d2,
            a1 * b2 + b1 * a2 + c1 * d2 - d1 * c2,
            a1 * c2 - b1 * d2 + c1 * a2 + d1 * b2,
            a1 * d2 + b1 * c2 - c1 * b2 + d1 * a2,
        ]
    )


def _mirror_into(source, target) -> None:
    """Set ``target`` to ``source`` turned by half a turn with the two agents swapped: target's
    agent 0 is source's agent 1 turned, and the other way round (controls too)."""
    for dst, src, turn in ((0, 1, (0, 0, 0, -1.0)), (1, 0, (0, 0, 0, 1.0))):
        qpos = source.data.qpos[source.agents[src].qpos_slice].copy()
        qvel = source.data.qvel[source.agents[src].dof_slice].copy()
        qpos[:2] *= -1  # the free joint's x, y and its world-frame linear velocity
        qvel[:2] *= -1
        qpos[3:7] = _quat_mul(np.array(turn), qpos[3:7])
        target.data.qpos[target.agents[dst].qpos_slice] = qpos
        target.data.qvel[target.agents[dst].dof_slice] = qvel
    half = source.model.nu // 2
    target.data.ctrl[:half], target.data.ctrl[half:] = (
        source.data.ctrl[half:],
        source.data.ctrl[:half],
    )
    target.radius, target.steps = source.radius, source.steps
    for game in (source, target):
        mujoco.mj_forward(game.model, game.data)
        mujoco.mj_rnePostConstraint(game.model, game.data)  # cfrc_ext, as after a step


def _two_turned_games(name: str, seed: int):
    """Two games with the half turn, reset with different seeds (so they start apart)."""
    game = make_game(name, parallel=False, seat_symmetric_observation=True)
    mirrored = make_game(name, parallel=False, seat_symmetric_observation=True)
    game.reset(seed=seed)
    mirrored.reset(seed=seed + 1)
    return game, mirrored


@pytest.mark.parametrize("name", GAMES)
def test_seat_1_reads_what_seat_0_reads_in_the_mirrored_state(name):
    game, mirrored = _two_turned_games(name, seed=5)
    rng = np.random.default_rng(0)
    for _ in range(20):  # moving bodies, contacts with the ring: every block nonzero
        game.step(tuple(rng.uniform(-0.4, 0.4, size=space.shape) for space in game.action_spaces))
    _mirror_into(game, mirrored)
    seat_1, seat_0 = game._observe(1), mirrored._observe(0)
    start = 0
    for block, size in game.observation_structures[1].items():
        np.testing.assert_allclose(
            seat_1[start : start + size], seat_0[start : start + size], atol=1e-9, err_msg=block
        )
        start += size
    # the paper's observation does not have this property: its seat 1 reads the world as is
    paper = make_game(name, parallel=False)
    paper.reset(seed=5)
    paper.data.qpos[:], paper.data.qvel[:] = game.data.qpos, game.data.qvel
    paper.data.ctrl[:] = game.data.ctrl
    paper.radius, paper.steps = game.radius, game.steps
    mujoco.mj_forward(paper.model, paper.data)
    mujoco.mj_rnePostConstraint(paper.model, paper.data)
    assert np.abs(paper._observe(1) - seat_0).max() > 0.1
    np.testing.assert_allclose(HalfTurn(paper.observation_structures[1])(paper._observe(1)), seat_1)


@pytest.mark.parametrize("name", GAMES)
def test_both_seats_start_with_the_same_orientations(name):
    # no reset noise: the torsos start exactly at their yaws
    game = make_game(name, parallel=False, seat_symmetric_observation=True, reset_noise_scale=0)
    (seat_0, seat_1), _ = game.reset(seed=1)
    structure = list(game.observation_structures[0].items())
    names = [block for block, _ in structure]
    opponent = sum(size for _, size in structure[: names.index("opponent_qpos")])
    for at in (3, opponent + 3):  # the own and the opponent's root quaternion
        np.testing.assert_allclose(seat_1[at : at + 4], seat_0[at : at + 4], atol=1e-12)
    # seat 0 keeps the paper's start; seat 1 faces it from the other half
    paper = make_game(name, parallel=False, reset_noise_scale=0)
    (paper_0, _), _ = paper.reset(seed=1)
    np.testing.assert_allclose(seat_0[3:7], paper_0[3:7])
    assert seat_0[0] < 0 and game.data.qpos[game.agents[1].qpos_slice][0] > 0


@pytest.mark.parametrize("name", GAMES)
def test_swapped_actions_play_the_mirrored_game(name):
    game, mirrored = _two_turned_games(name, seed=2)
    _mirror_into(game, mirrored)
    rng = np.random.default_rng(1)
    for _ in range(30):
        actions = [rng.uniform(-0.4, 0.4, size=space.shape) for space in game.action_spaces]
        (_, seat_1), done, _, infos = game.step((actions[0], actions[1]))
        (seat_0, _), done_mirrored, _, infos_mirrored = mirrored.step((actions[1], actions[0]))
        # the contact solver's sums run in another order: equal to rounding, which grows slowly
        np.testing.assert_allclose(seat_1, seat_0, atol=1e-4)
        assert infos[1]["reward_dense"] == pytest.approx(
            infos_mirrored[0]["reward_dense"], abs=1e-6
        )
        assert done == done_mirrored
        if done:
            break


def test_the_half_turn_is_undone():
    game = make_game("sumo-humans", parallel=False)
    (_, observation), _ = game.reset(seed=4)
    turn = HalfTurn(game.observation_structures[1])
    turned = turn(observation)
    assert np.abs(turned - observation).max() > 0.1
    np.testing.assert_array_equal(turn.undo(turned), observation)
    # twice is not once undone: a half turn's quaternion squares to -1
    assert not np.allclose(turn(turned), observation)


def test_a_block_it_does_not_know_is_refused():
    with pytest.raises(ValueError, match="no half turn known for observation block 'ball_xy'"):
        HalfTurn({"qpos": 15, "ball_xy": 2})


@pytest.mark.parametrize("bad", ["yes", 1, None])
def test_a_value_other_than_true_or_false_is_refused(bad):
    with pytest.raises(TypeError, match="seat_symmetric_observation must be True or False"):
        make_game("sumo-ants", parallel=False, seat_symmetric_observation=bad)


def _a_paper_snapshot(tmp_path):
    with SelfPlayTrainer("SumoHumans-v0", tmp_path / "paper", hyperparams=TINY) as trainer:
        trainer.learn(ROLLOUT)
    store = SnapshotStore(tmp_path / "paper" / STORE)
    (name,) = store.names()
    return store.path(name, store.latest_version(name))


def test_one_shared_policy_trains_on_both_seats_and_plays_either(tmp_path):
    hyper = {**TINY, "seats": "shared", "game_kwargs": {"seat_symmetric_observation": True}}
    with SelfPlayTrainer("SumoHumans-v0", tmp_path / "run", hyperparams=hyper) as trainer:
        trainer.learn(2 * ROLLOUT)
    store = SnapshotStore(tmp_path / "run" / STORE)
    (name,) = store.names()
    snapshot = store.path(name, store.latest_version(name))
    kwargs = {"seat_symmetric_observation": True, "max_steps": 20}
    result = play_match("sumo-humans", snapshot, "zero", n_games=2, game_kwargs=kwargs)
    assert result.n == 2
    # it reads seat 1 turned: the game without the half turn refuses it, naming both readings
    refused = "trained for 'sumo-humans:half-turn'; this game is 'sumo-humans'"
    with pytest.raises(ValueError, match=refused):
        play_match("sumo-humans", snapshot, "zero", n_games=1, game_kwargs={"max_steps": 20})
    with pytest.raises(ValueError, match="this env plays 'sumo-humans'"):
        gymnasium.make("sb3_selfplay/SumoHumans-v0", opponent=str(snapshot))
    paper_snapshot = _a_paper_snapshot(tmp_path)
    with pytest.raises(ValueError, match="this env plays 'sumo-humans:half-turn'"):
        gymnasium.make(
            "sb3_selfplay/SumoHumans-v0",
            opponent=str(paper_snapshot),
            seat_symmetric_observation=True,
        )
    env = gymnasium.make("sb3_selfplay/SumoAnts-v0", seat_symmetric_observation=True, seat=1)
    observation, _ = env.reset(seed=0)
    game = env.unwrapped.game
    # the view hands its learner the turned observation of its seat
    np.testing.assert_allclose(observation, game._observe(1), rtol=1e-6, atol=1e-6)
    assert observation[0] < 0  # seat 1 stands at x > 0 and reads itself on seat 0's half
    env.close()


def test_evaluate_and_crossplay_take_the_game_kwargs(capsys):
    from sb3_selfplay.cli import main

    short = ["--games", "2", "--max-steps", "5", "--no-progress-bar"]
    turned = ["--game-kwargs", '{"seat_symmetric_observation": true}']
    assert main(["evaluate", "sumo-ants", "random", "zero", *short, *turned]) == 0
    assert "2 games:" in capsys.readouterr().out
    # the value reaches the game: a bad one is the game's own error, named
    for command in (
        ["evaluate", "sumo-ants", "random", "zero"],
        ["crossplay", "sumo-ants", "random", "zero"],
    ):
        bad = ["--game-kwargs", '{"seat_symmetric_observation": "yes"}']
        assert main([*command, *short, *bad]) == 2
        assert "seat_symmetric_observation must be True or False" in capsys.readouterr().err
