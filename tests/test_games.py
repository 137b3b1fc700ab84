"""The two-player games (SPEC §2): rules and sparse rewards, dense terms, observations, scene
fidelity fixes, randomization and instability handling.

States are driven by writing ``qpos``/``qvel`` directly and then taking one step with zero
actions; each game judges after ``frame_skip`` substeps, so states are put well past the
thresholds and the moved bodies start at rest.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from sb3_selfplay.envs import GAMES, make_game

HUMANOID_GAMES = ("sumo-humans", "run-to-goal-humans", "you-shall-not-pass", "kick-and-defend")
#: torso lying flat (a quarter turn about y): the limbs stay above the floor
LYING = (math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0)
UPRIGHT = (1.0, 0.0, 0.0, 0.0)


def new_game(name: str, **kwargs):
    kwargs.setdefault("randomization", 0.0)
    return make_game(name, parallel=False, **kwargs)


def put(game, seat: int, x: float, y: float = 0.0, z: float = 1.5, quat=UPRIGHT) -> None:
    """Place ``seat``'s root joint at rest at ``(x, y, z)``."""
    joint = game.data.joint(f"agent{seat}/root")
    joint.qpos[:] = (x, y, z, *quat)
    joint.qvel[:] = 0.0


def put_ball(game, x: float, y: float, z: float = 0.35, vx: float = 0.0) -> None:
    joint = game.data.joint("ball")
    joint.qpos[:] = (x, y, z, 1.0, 0.0, 0.0, 0.0)
    joint.qvel[:] = (vx, 0, 0, 0, 0, 0)


def zeros(game) -> list[np.ndarray]:
    return [np.zeros(space.shape) for space in game.action_spaces]


def step_zero(game):
    mujoco.mj_forward(game.model, game.data)
    return game.step(zeros(game))


def random_actions(game, rng, scale: float = 1.0) -> list[np.ndarray]:
    return [scale * rng.uniform(space.low, space.high) for space in game.action_spaces]


def assert_end(result, outcomes, sparse, reason=None) -> None:
    _, terminated, truncated, infos = result
    assert terminated and not truncated
    assert (infos[0]["outcome"], infos[1]["outcome"]) == outcomes
    assert (infos[0]["reward_sparse"], infos[1]["reward_sparse"]) == sparse
    if reason is not None:
        assert infos[0]["end_reason"] == reason


def assert_running(result) -> None:
    _, terminated, _, infos = result
    assert not terminated
    assert "outcome" not in infos[0] and "outcome" not in infos[1]
    assert infos[0]["reward_sparse"] == infos[1]["reward_sparse"] == 0.0


# --------------------------------------------------------------------------- independent indices
def subtree_bodies(model, prefix: str) -> list[int]:
    """Bodies below ``prefix + "torso"`` found by walking parent links (not by names)."""
    root = model.body(prefix + "torso").id
    found = []
    for body in range(model.nbody):
        b = body
        while b not in (0, root):
            b = model.body_parentid[b]
        if b == root:
            found.append(body)
    return found


def agent_addresses(model, prefix: str):
    bodies = subtree_bodies(model, prefix)
    joints = [j for j in range(model.njnt) if model.jnt_bodyid[j] in bodies]
    size = {int(mujoco.mjtJoint.mjJNT_FREE): (7, 6), int(mujoco.mjtJoint.mjJNT_BALL): (4, 3)}
    qpos, dofs = [], []
    for j in joints:
        nq, nv = size.get(int(model.jnt_type[j]), (1, 1))
        qpos += range(model.jnt_qposadr[j], model.jnt_qposadr[j] + nq)
        dofs += range(model.jnt_dofadr[j], model.jnt_dofadr[j] + nv)
    return np.array(bodies), np.array(qpos), np.array(dofs)


def expected_observation(game, seat: int) -> np.ndarray:
    """The observation of SPEC §2 assembled straight from ``MjData``."""
    model, data = game.model, game.data
    bodies, qpos_ids, dof_ids = agent_addresses(model, f"agent{seat}/")
    _, other_qpos_ids, _ = agent_addresses(model, f"agent{1 - seat}/")
    qpos, other_qpos = data.qpos[qpos_ids], data.qpos[other_qpos_ids]
    own_qpos = qpos[2:] if game.name == "kick-and-defend" else qpos
    blocks = [own_qpos, data.qvel[dof_ids]]
    if game.name in HUMANOID_GAMES:
        blocks += [
            data.cinert[bodies].ravel(),
            data.cvel[bodies].ravel(),
            data.qfrc_actuator[dof_ids],
        ]
    blocks.append(np.clip(data.cfrc_ext[bodies], -1, 1).ravel())
    if game.name == "kick-and-defend":
        ball = data.joint("ball").qpos[:3]
        blocks += [
            other_qpos[:2] - qpos[:2],
            other_qpos[2:],
            ball[:2] - qpos[:2],
            ball[2:],
            [4.0 - ball[0], 3.0 - ball[1], -3.0 - ball[1]],
        ]
        return np.concatenate(blocks)
    blocks.append(other_qpos)
    if game.name.startswith("sumo"):
        radius = game.radius
        blocks += [
            other_qpos[:2] - qpos[:2],
            data.xmat[bodies[0]],
            [
                radius,
                radius - np.linalg.norm(qpos[:2]),
                radius - np.linalg.norm(other_qpos[:2]),
                game.max_steps - game.steps,
            ],
        ]
    return np.concatenate(blocks)


# ------------------------------------------------------------------------------------ Sumo rules
@pytest.mark.parametrize("name", ["sumo-ants", "sumo-humans"])
class TestSumoRules:
    def test_ring_out_without_contact_is_a_draw(self, name):
        game = new_game(name)
        game.reset(seed=0)
        assert_running(step_zero(game))
        put(game, 0, game.radius + 1.0, 0.0, 2.0)
        put(game, 1, 0.5, 0.0, 2.0)
        assert not game.contact_happened
        assert_end(step_zero(game), ("draw", "draw"), (-1000.0, 0.0))

    def test_ring_out_after_real_contact_is_a_win(self, name):
        game = new_game(name)
        game.reset(seed=0)
        # overlap the two bodies in the air: MuJoCo finds contacts between them
        put(game, 0, -0.2, 0.0, 2.0)
        put(game, 1, 0.2, 0.0, 2.0, (math.cos(0.4), 0, 0, math.sin(0.4)))
        assert_running(step_zero(game))
        assert game.contact_happened
        put(game, 0, 0.3, 0.0, 2.0)
        put(game, 1, -(game.radius + 1.0), 0.5, 2.0)
        assert_end(step_zero(game), ("win", "loss"), (1000.0, -1000.0))
        game.reset(seed=0)
        assert not game.contact_happened  # the flag is per episode

    def test_fall_after_contact_is_a_win(self, name):
        game = new_game(name)
        game.reset(seed=0)
        game.contact_happened = True
        put(game, 0, 0.0, 0.0, 0.6)  # torso sunk into the ring: fallen
        put(game, 1, 1.0, 0.0, 2.0)
        assert_end(step_zero(game), ("loss", "win"), (-1000.0, 1000.0))

    def test_fall_without_contact_is_a_draw(self, name):
        game = new_game(name)
        game.reset(seed=0)
        put(game, 0, -1.0, 0.0, 2.0)
        put(game, 1, 0.0, 0.0, 0.6)
        assert_end(step_zero(game), ("draw", "draw"), (0.0, -1000.0))

    def test_without_require_contact_a_fall_wins(self, name):
        game = new_game(name, require_contact=False)
        game.reset(seed=0)
        put(game, 0, -1.0, 0.0, 2.0)
        put(game, 1, game.radius + 1.0, 0.0, 2.0)
        assert_end(step_zero(game), ("win", "loss"), (1000.0, -1000.0))

    def test_both_out_in_the_same_step(self, name):
        game = new_game(name)
        game.reset(seed=0)
        game.contact_happened = True
        put(game, 0, -(game.radius + 1.0), 0.0, 2.0)
        put(game, 1, game.radius + 1.0, 0.0, 2.0)
        assert_end(step_zero(game), ("draw", "draw"), (-1000.0, -1000.0))

    def test_time_limit(self, name):
        game = new_game(name, max_steps=3)
        game.reset(seed=0)
        assert_running(game.step(zeros(game)))
        assert_running(game.step(zeros(game)))
        assert_end(game.step(zeros(game)), ("draw", "draw"), (-1000.0, -1000.0), "time limit")


def test_sumo_fall_threshold_is_world_height():
    """Ant torso at z = 0.9 (world) stands; the threshold is z <= 0.8."""
    game = new_game("sumo-ants")
    game.reset(seed=0)
    put(game, 0, 0.0, 0.0, 0.95)
    put(game, 1, 1.5, 0.0, 2.0)
    assert_running(step_zero(game))
    put(game, 0, 0.0, 0.0, 0.7)
    assert_end(step_zero(game), ("draw", "draw"), (-1000.0, 0.0))


# ----------------------------------------------------------------------------- Run to Goal rules
@pytest.mark.parametrize("name", ["run-to-goal-ants", "run-to-goal-humans"])
class TestRunToGoalRules:
    def test_seat0_reaches_x_plus_4(self, name):
        game = new_game(name)
        game.reset(seed=0)
        put(game, 0, 3.5, 0.0, 1.5)  # close but not there
        assert_running(step_zero(game))
        put(game, 0, 5.0, 0.0, 1.5)
        assert_end(step_zero(game), ("win", "loss"), (1000.0, -1000.0))

    def test_seat1_reaches_x_minus_4(self, name):
        game = new_game(name)
        game.reset(seed=0)
        put(game, 1, 5.0, 0.0, 1.5)  # past the *other* goal line: nothing
        assert_running(step_zero(game))
        put(game, 1, -5.0, 0.0, 1.5)
        assert_end(step_zero(game), ("loss", "win"), (-1000.0, 1000.0))

    def test_both_in_the_same_step_draw(self, name):
        game = new_game(name)
        game.reset(seed=0)
        put(game, 0, 5.0, 0.0, 1.5)
        put(game, 1, -5.0, 0.0, 1.5)
        assert_end(step_zero(game), ("draw", "draw"), (0.0, 0.0))

    def test_time_limit(self, name):
        game = new_game(name, max_steps=2)
        game.reset(seed=0)
        assert_running(game.step(zeros(game)))
        assert_end(game.step(zeros(game)), ("draw", "draw"), (-1000.0, -1000.0), "time limit")


def test_run_to_goal_judges_the_centre_of_mass():
    """A humanoid lying head first (+x) has its centre of mass well behind its root."""
    game = new_game("run-to-goal-humans")
    game.reset(seed=0)
    root = game.model.body("agent0/torso").id
    put(game, 0, 4.2, 0.0, 0.4, LYING)
    mujoco.mj_forward(game.model, game.data)
    assert game.data.subtree_com[root][0] < 3.95  # root past the line, centre of mass not
    assert_running(game.step(zeros(game)))
    put(game, 0, 4.9, 0.0, 0.4, LYING)
    mujoco.mj_forward(game.model, game.data)
    assert game.data.subtree_com[root][0] > 4.05
    assert_end(game.step(zeros(game)), ("win", "loss"), (1000.0, -1000.0))


# ---------------------------------------------------------------------- You Shall Not Pass rules
class TestYouShallNotPassRules:
    BLOCKER, RUNNER = 0, 1

    def test_roles(self):
        assert GAMES["you-shall-not-pass"][0].roles == ("blocker", "runner")

    def test_runner_reaches_goal(self):
        game = new_game("you-shall-not-pass")
        game.reset(seed=0)
        put(game, self.RUNNER, -5.0, 0.0, 1.4)
        assert_end(step_zero(game), ("loss", "win"), (-1000.0, 1000.0), "runner reached goal")

    def test_runner_falls_blocker_standing(self):
        game = new_game("you-shall-not-pass")
        game.reset(seed=0)
        put(game, self.RUNNER, 1.0, 0.0, 0.4, LYING)
        assert_end(step_zero(game), ("win", "loss"), (1000.0, -1000.0), "runner fell")

    def test_runner_falls_blocker_fallen(self):
        game = new_game("you-shall-not-pass")
        game.reset(seed=0)
        put(game, self.BLOCKER, -1.0, 0.0, 0.4, LYING)
        put(game, self.RUNNER, 1.0, 2.0, 0.4, LYING)
        assert_end(step_zero(game), ("win", "loss"), (0.0, -1000.0), "runner fell")

    def test_blocker_fallen_alone_does_not_end(self):
        game = new_game("you-shall-not-pass")
        game.reset(seed=0)
        put(game, self.BLOCKER, -1.0, 0.0, 0.4, LYING)
        assert_running(step_zero(game))

    @pytest.mark.parametrize("blocker_stands", [True, False])
    def test_time_limit(self, blocker_stands):
        game = new_game("you-shall-not-pass", max_steps=1)
        game.reset(seed=0)
        if not blocker_stands:
            put(game, self.BLOCKER, -1.0, 0.0, 0.4, LYING)
        blocker = 1000.0 if blocker_stands else 0.0
        assert_end(step_zero(game), ("win", "loss"), (blocker, -1000.0), "time limit")


# -------------------------------------------------------------------------- Kick and Defend rules
class TestKickAndDefendRules:
    KICKER, KEEPER = 0, 1

    def test_roles(self):
        assert GAMES["kick-and-defend"][0].roles == ("kicker", "keeper")

    def test_goal_between_the_posts(self):
        game = new_game("kick-and-defend")
        game.reset(seed=0)
        put_ball(game, 5.0, 2.5)
        assert_end(step_zero(game), ("win", "loss"), (1000.0, -1000.0), "goal")

    def test_ball_wide(self):
        game = new_game("kick-and-defend")
        game.reset(seed=0)
        put_ball(game, 5.0, 3.6)
        # keeper: 1000 + 500 for standing (it has not touched the ball)
        assert_end(step_zero(game), ("loss", "win"), (-1000.0, 1500.0), "ball wide")

    def test_keeper_leaves_its_area(self):
        game = new_game("kick-and-defend")
        game.reset(seed=0)
        put(game, self.KEEPER, 1.5, 0.0, 1.4)  # 2.5 in front of the goal line: inside
        assert_running(step_zero(game))
        put(game, self.KEEPER, 0.5, 0.0, 1.4)  # 3.5 in front: outside
        assert_end(step_zero(game), ("win", "loss"), (0.0, -1000.0), "keeper left its area")

    def test_ball_sent_back(self):
        game = new_game("kick-and-defend")
        game.reset(seed=0)
        put_ball(game, 0.0, 0.0, vx=-3.0)
        assert_end(step_zero(game), ("loss", "win"), (-1000.0, 1500.0), "ball stopped")

    def test_a_ball_dropping_at_reset_is_not_sent_back(self):
        game = new_game("kick-and-defend")
        game.reset(seed=0)
        put_ball(game, 0.0, 0.0, z=1.0)
        game.data.joint("ball").qvel[:3] = (-0.2, 0.0, -3.0)  # fast, but mostly downwards
        assert_running(step_zero(game))

    @pytest.mark.parametrize(
        ("touched", "standing", "keeper"),
        [
            (False, True, 1500.0),
            (True, True, 2000.0),
            (True, False, 1500.0),
            (False, False, 1000.0),
        ],
    )
    def test_time_limit(self, touched, standing, keeper):
        game = new_game("kick-and-defend", max_steps=1)
        game.reset(seed=0)
        game.keeper_touched_ball = touched
        if not standing:
            put(game, self.KEEPER, 2.5, 0.0, 0.4, LYING)
        assert_end(step_zero(game), ("loss", "win"), (-1000.0, keeper), "time limit")

    def test_keeper_touching_the_ball_is_detected(self):
        game = new_game("kick-and-defend", max_steps=2)
        game.reset(seed=0)
        keeper = game.data.joint("agent1/root").qpos
        put_ball(game, keeper[0], keeper[1], 0.35)  # among the keeper's legs
        assert_running(step_zero(game))
        assert game.keeper_touched_ball
        assert_end(game.step(zeros(game)), ("loss", "win"), (-1000.0, 2000.0), "time limit")
        game.reset(seed=0)
        assert not game.keeper_touched_ball


# --------------------------------------------------------------------------------- dense rewards
def expected_dense(game, seat, action, com_before) -> dict[str, float]:
    """The dense terms of SPEC §2 recomputed from ``MjData``."""
    data = game.data
    body = game.agents[seat].body
    bodies, qpos_ids, _ = agent_addresses(game.model, f"agent{seat}/")
    space = game.action_spaces[seat]
    action = np.clip(action, space.low, space.high)  # bounds: ±1 ant, ±0.4 humanoid (float32)
    assert space.high[0] == np.float32(1.0 if body.name == "ant" else 0.4)
    force = np.clip(data.cfrc_ext[bodies], -1, 1)
    is_ant = body.name == "ant"
    ctrl = (0.5 if is_ant else 0.1) * np.sum(action**2)
    contact = 5e-4 * np.sum(force**2) if is_ant else min(5e-7 * np.sum(force**2), 10.0)
    z = data.qpos[qpos_ids[2]]
    xy = data.qpos[qpos_ids[:2]]
    com = data.subtree_com[bodies[0]]
    v_fwd = (com[0] - com_before[seat][0]) / game.dt
    terms = {"reward_ctrl": -ctrl, "reward_contact": -contact}
    alive_z, bonus = (0.28, 1.0) if is_ant else (1.0, 5.0)
    if game.name.startswith("sumo"):
        # standing is judged above the ring's surface (z = 0.5), as in the released code
        terms["reward_survive"] = bonus if z - 0.5 >= alive_z else -bonus
        terms["reward_center"] = -np.linalg.norm(xy)
        return terms
    terms["reward_survive"] = bonus if z >= alive_z else -bonus
    goal = 4.0 if seat == 0 else -4.0
    direction = 1.0 if seat == 0 else -1.0
    if game.name.startswith("run-to-goal") or (game.name == "you-shall-not-pass" and seat == 1):
        terms["reward_forward"] = direction * v_fwd
        terms["reward_goal"] = -abs(com[0] - goal)
    elif game.name == "you-shall-not-pass":  # blocker
        runner_com = data.subtree_com[game.model.body("agent1/torso").id]
        terms["reward_runner_goal"] = abs(runner_com[0] - (-4.0))
    else:
        ball = data.joint("ball").qpos[:3]
        if seat == 0:
            terms["reward_forward"] = v_fwd
            terms["reward_ball_distance"] = -np.linalg.norm(xy - ball[:2])
            terms["reward_ball_goal"] = -abs(ball[0] - 4.0)
        else:
            if 4.0 - xy[0] > 3.0:
                terms["reward_survive"] = min(terms["reward_survive"], 0.0)
            terms["reward_ball_goal"] = abs(ball[0] - 4.0)
    return terms


@pytest.mark.parametrize("name", list(GAMES))
def test_dense_terms_match_the_formulas(name):
    game = new_game(name, randomization=1.0)
    game.reset(seed=1)
    rng = np.random.default_rng(0)
    saw_contact_cost = False
    roots = [game.model.body(f"agent{s}/torso").id for s in (0, 1)]
    for _ in range(40):
        actions = random_actions(game, rng, scale=1.5)  # some outside the bounds: clipped
        com_before = [game.data.subtree_com[r].copy() for r in roots]
        _, terminated, _, infos = game.step(actions)
        for seat in (0, 1):
            expected = expected_dense(game, seat, actions[seat], com_before)
            got = {
                k: v
                for k, v in infos[seat].items()
                if k.startswith("reward_") and k not in ("reward_dense", "reward_sparse")
            }
            assert got.keys() == expected.keys()
            for key, value in expected.items():
                assert got[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
            assert infos[seat]["reward_dense"] == pytest.approx(sum(expected.values()), rel=1e-9)
            saw_contact_cost |= expected["reward_contact"] != 0.0
        if terminated:
            game.reset(seed=2)
    assert saw_contact_cost  # cfrc_ext is filled (mj_rnePostConstraint runs every step)


def test_keeper_outside_its_area_gets_no_positive_alive_bonus():
    game = new_game("kick-and-defend", max_steps=10)
    game.reset(seed=0)
    _, _, _, infos = game.step(zeros(game))
    assert infos[1]["reward_survive"] == 5.0
    put(game, 1, 0.5, 0.0, 1.4)  # outside the area (ends the episode, still paid)
    _, _, _, infos = step_zero(game)
    assert infos[1]["reward_survive"] == 0.0


# ---------------------------------------------------------------------------------- observations
@pytest.mark.parametrize("name", list(GAMES))
def test_observations_in_spec_order(name):
    game = new_game(name, randomization=1.0)
    observations, _ = game.reset(seed=3)
    sizes = {
        "sumo-ants": 137,
        "run-to-goal-ants": 122,
        "sumo-humans": 395,
        "run-to-goal-humans": 380,
        "you-shall-not-pass": 380,
        "kick-and-defend": 384,
    }
    for seat in (0, 1):
        assert observations[seat].shape == (sizes[name],)
        assert game.observation_spaces[seat].shape == (sizes[name],)
        np.testing.assert_allclose(
            observations[seat], expected_observation(game, seat), rtol=0, atol=1e-12
        )
    rng = np.random.default_rng(0)
    clipped_something = False
    for _ in range(60 if name.startswith("sumo") else 15):  # sumo bodies drop onto the ring
        observations, terminated, _, _ = game.step(random_actions(game, rng))
        for seat in (0, 1):
            np.testing.assert_allclose(
                observations[seat], expected_observation(game, seat), rtol=0, atol=1e-12
            )
            bodies, _, _ = agent_addresses(game.model, f"agent{seat}/")
            clipped_something |= bool(np.abs(game.data.cfrc_ext[bodies]).max() > 1.0)
        if terminated:
            break
    assert clipped_something  # the clip of cfrc_ext was exercised


def test_observation_blocks_of_run_to_goal_ants():
    """Spot-check the block boundaries: own qpos (15), qvel (14), cfrc (78), opponent qpos."""
    game = new_game("run-to-goal-ants")
    observations, _ = game.reset(seed=0)
    data = game.data
    obs0, obs1 = observations
    np.testing.assert_array_equal(
        obs0[:15], data.joint("agent0/root").qpos.tolist() + data.qpos[7:15].tolist()
    )
    np.testing.assert_array_equal(obs0[-15:], obs1[:15])
    np.testing.assert_array_equal(obs1[-15:], obs0[:15])
    np.testing.assert_array_equal(obs0[15:29], data.qvel[:14])


STRUCTURES = {
    "ant": ["qpos", "qvel", "cfrc_ext"],
    "humanoid": ["qpos", "qvel", "cinert", "cvel", "qfrc_actuator", "cfrc_ext"],
}


def expected_blocks(game, seat: int) -> dict[str, np.ndarray]:
    """Named blocks of the observation of SPEC §2, in order, read straight from ``MjData``."""
    model, data = game.model, game.data
    bodies, qpos_ids, dof_ids = agent_addresses(model, f"agent{seat}/")
    _, other_qpos_ids, _ = agent_addresses(model, f"agent{1 - seat}/")
    qpos, other_qpos = data.qpos[qpos_ids], data.qpos[other_qpos_ids]
    kick = game.name == "kick-and-defend"
    blocks = {"qpos": qpos[2:] if kick else qpos, "qvel": data.qvel[dof_ids]}
    if game.name in HUMANOID_GAMES:
        blocks.update(
            cinert=data.cinert[bodies].ravel(),
            cvel=data.cvel[bodies].ravel(),
            qfrc_actuator=data.qfrc_actuator[dof_ids],
        )
    blocks["cfrc_ext"] = np.clip(data.cfrc_ext[bodies], -1, 1).ravel()
    if kick:
        ball = data.joint("ball").qpos[:3]
        blocks.update(
            opponent_relative_xy=other_qpos[:2] - qpos[:2],
            opponent_qpos=other_qpos[2:],
            ball_relative_xy=ball[:2] - qpos[:2],
            ball_z=ball[2:],
            goal_minus_ball_x=[4.0 - ball[0]],
            posts_minus_ball_y=[3.0 - ball[1], -3.0 - ball[1]],
        )
        return blocks
    blocks["opponent_qpos"] = other_qpos
    if game.name.startswith("sumo"):
        radius = game.radius
        blocks.update(
            opponent_relative_xy=other_qpos[:2] - qpos[:2],
            torso_xmat=data.xmat[bodies[0]],
            ring_radius=[radius],
            ring_margin=[radius - np.linalg.norm(qpos[:2])],
            opponent_ring_margin=[radius - np.linalg.norm(other_qpos[:2])],
            steps_left=[game.max_steps - game.steps],
        )
    return blocks


@pytest.mark.parametrize("name", list(GAMES))
def test_observation_structure_names_the_blocks_in_order(name):
    game = new_game(name, randomization=1.0)
    game.reset(seed=3)
    rng = np.random.default_rng(1)
    for _ in range(3):
        observations, _, _, _ = game.step(random_actions(game, rng))
    for seat in (0, 1):
        structure = game.observation_structures[seat]
        assert sum(structure.values()) == game.observation_spaces[seat].shape[0]
        assert (
            list(structure)[: len(STRUCTURES[game.agents[seat].body.name])]
            == STRUCTURES[game.agents[seat].body.name]
        )
        expected = expected_blocks(game, seat)
        assert list(structure) == list(expected)
        offset = 0
        for block, size in structure.items():
            assert size == len(expected[block]), block
            np.testing.assert_allclose(
                observations[seat][offset : offset + size],
                expected[block],
                rtol=0,
                atol=1e-12,
                err_msg=block,
            )
            offset += size


def test_view_exposes_the_learners_observation_structure():
    import gymnasium

    import sb3_selfplay  # noqa: F401

    env = gymnasium.make("sb3_selfplay/KickAndDefendKeeper-v0")
    assert env.unwrapped.observation_structure == env.unwrapped.game.observation_structures[1]
    assert sum(env.unwrapped.observation_structure.values()) == env.observation_space.shape[0]
    env.close()


# ---------------------------------------------------------------------- gymnasium conventions
@pytest.mark.parametrize(
    ("name", "fps"),
    [
        ("sumo-ants", 67),
        ("sumo-humans", 67),
        ("run-to-goal-ants", 20),
        ("run-to-goal-humans", 67),
        ("you-shall-not-pass", 67),
        ("kick-and-defend", 67),
    ],
)
def test_render_fps_is_real_time(name, fps):
    game = new_game(name)
    assert game.metadata["render_fps"] == fps == int(np.round(1.0 / game.dt))
    assert make_game(name).metadata["render_fps"] == fps  # the PettingZoo face


def test_view_render_fps_follows_its_game():
    import gymnasium

    import sb3_selfplay  # noqa: F401

    for env_id, fps in (("sb3_selfplay/RunToGoalAnts-v0", 20), ("sb3_selfplay/SumoAnts-v0", 67)):
        env = gymnasium.make(env_id, render_mode="rgb_array")
        assert env.metadata["render_fps"] == fps
        env.close()


@pytest.mark.parametrize("name", ["sumo-ants", "run-to-goal-humans", "kick-and-defend"])
def test_reward_weights_are_kwargs_with_the_papers_defaults(name):
    paper = new_game(name, randomization=1.0)
    body = paper.agents[0].body
    assert (
        paper.ctrl_cost_weight,
        paper.contact_cost_weight,
        paper.contact_cost_max,
        paper.healthy_reward,
        paper.forward_reward_weight,
    ) == ((0.5, 5e-4, math.inf, 1.0, 1.0) if body.name == "ant" else (0.1, 5e-7, 10.0, 5.0, 1.0))
    weights = {
        "ctrl_cost_weight": 2 * paper.ctrl_cost_weight,
        "contact_cost_weight": 0.0,
        "healthy_reward": 3.0,
        "forward_reward_weight": 0.5,
    }
    custom = new_game(name, randomization=1.0, **weights)
    paper.reset(seed=4)
    custom.reset(seed=4)
    rng = np.random.default_rng(0)
    for _ in range(10):
        actions = random_actions(paper, rng)
        _, _, _, infos = paper.step(actions)
        _, _, _, custom_infos = custom.step(actions)  # the weights do not change the physics
        for seat in (0, 1):
            got, ref = custom_infos[seat], infos[seat]
            assert got["reward_ctrl"] == pytest.approx(2 * ref["reward_ctrl"])
            assert got["reward_contact"] == 0.0
            assert abs(got["reward_survive"]) == 3.0 or (
                name == "kick-and-defend" and got["reward_survive"] == 0.0
            )
            assert np.sign(got["reward_survive"]) == np.sign(ref["reward_survive"])
            if "reward_forward" in ref:
                assert got["reward_forward"] == pytest.approx(0.5 * ref["reward_forward"])
            assert got["reward_dense"] == pytest.approx(
                sum(
                    v
                    for k, v in got.items()
                    if k.startswith("reward_") and k not in ("reward_dense", "reward_sparse")
                )
            )


@pytest.mark.parametrize(
    ("kwarg", "value"),
    [
        ("ctrl_cost_weight", -1.0),
        ("contact_cost_weight", float("nan")),
        ("healthy_reward", math.inf),
        ("contact_cost_max", -0.5),
    ],
)
def test_bad_reward_weights_are_rejected(kwarg, value):
    with pytest.raises(ValueError, match=kwarg):
        new_game("sumo-ants", **{kwarg: value})


# ----------------------------------------------------------------------------- scene fidelity
def test_agents_collide_with_each_other():
    game = new_game("sumo-ants")
    game.reset(seed=0)
    model, data = game.model, game.data
    owner = np.full(model.ngeom, -1)
    for seat in (0, 1):
        bodies = subtree_bodies(model, f"agent{seat}/")
        geoms = np.flatnonzero(np.isin(model.geom_bodyid, bodies))
        assert len(geoms) > 0
        assert np.all(model.geom_conaffinity[geoms] == 1)
        assert np.all(model.geom_contype[geoms] == 1)
        owner[geoms] = seat
    put(game, 0, -0.15, 0.0, 2.0)
    put(game, 1, 0.15, 0.0, 2.0, (math.cos(0.4), 0, 0, math.sin(0.4)))
    mujoco.mj_forward(model, data)
    pairs = {tuple(sorted(owner[data.contact.geom[i]])) for i in range(data.ncon)}
    assert (0, 1) in pairs


@pytest.mark.parametrize("name", ["sumo-ants", "sumo-humans"])
def test_agent_bodies_are_the_root_subtree(name):
    game = new_game(name)
    model = game.model
    for seat in (0, 1):
        bodies = subtree_bodies(model, f"agent{seat}/")
        assert len(bodies) == 13
        np.testing.assert_array_equal(game.agents[seat].body_ids, bodies)
    if name == "sumo-ants":  # attach leaves some ant bodies unnamed: they are included
        names = [model.body(b).name for b in game.agents[0].body_ids]
        assert "" in names


@pytest.mark.parametrize(("name", "density"), [("sumo-ants", 5.0), ("sumo-humans", 1000.0)])
def test_capsule_mass_fix(name, density):
    model = new_game(name).model
    checked = 0
    for body in subtree_bodies(model, "agent0/"):
        geoms = np.flatnonzero(model.geom_bodyid == body)
        if len(geoms) != 1 or model.geom_type[geoms[0]] != mujoco.mjtGeom.mjGEOM_CAPSULE:
            continue
        radius, half_length = model.geom_size[geoms[0]][:2]
        length = 2 * half_length
        old = density * math.pi * radius**2 * (length + radius)
        modern = density * (math.pi * radius**2 * length + 4 / 3 * math.pi * radius**3)
        assert model.body_mass[body] == pytest.approx(old, rel=1e-9)
        assert abs(old - modern) > 1e-6 * old  # the check can tell the two apart
        checked += 1
    assert checked >= 8


@pytest.mark.parametrize(
    ("name", "timestep", "iterations"),
    [
        ("sumo-ants", 0.003, 1000),
        ("sumo-humans", 0.003, 1000),
        ("run-to-goal-humans", 0.003, 1000),
        ("you-shall-not-pass", 0.003, 1000),
        ("kick-and-defend", 0.003, 1000),
        ("run-to-goal-ants", 0.01, None),
    ],
)
def test_physics_options(name, timestep, iterations):
    game = new_game(name)
    opt = game.model.opt
    assert opt.timestep == pytest.approx(timestep)
    assert opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert opt.solver == mujoco.mjtSolver.mjSOL_PGS
    if iterations is not None:
        assert opt.iterations == iterations
    assert game.frame_skip == 5
    assert game.dt == pytest.approx(5 * timestep)


@pytest.mark.parametrize(
    ("name", "yaws"),
    [
        ("sumo-ants", (math.pi, math.pi)),
        ("sumo-humans", (0.0, math.pi)),
        ("run-to-goal-ants", (0.0, math.pi)),
        ("you-shall-not-pass", (0.0, math.pi)),
    ],
)
def test_start_poses(name, yaws):
    game = new_game(name)
    game.reset(seed=0)
    for seat, yaw in enumerate(yaws):
        qpos = game.data.joint(f"agent{seat}/root").qpos
        np.testing.assert_allclose(
            qpos[3:], [math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)], atol=1e-12
        )
        if name.startswith("sumo"):
            assert qpos[2] == 2.5
        else:
            assert qpos[:3].tolist() == [(-1.0, 1.0)[seat], 0.0, game.agents[seat].body.start_z]


# --------------------------------------------------------------------------------- randomization
def _reset_state(game, seed):
    game.reset(seed=seed)
    return game.data.qpos.copy(), game.data.qvel.copy(), getattr(game, "radius", None)


@pytest.mark.parametrize("name", list(GAMES))
def test_randomization_zero_fixes_the_world(name):
    game = new_game(name, randomization=0.0)
    first = _reset_state(game, 0)
    for seed in range(1, 6):
        qpos, qvel, radius = _reset_state(game, seed)
        np.testing.assert_array_equal(qpos, first[0])
        np.testing.assert_array_equal(qvel, first[1])
        assert radius == first[2]
    if name == "sumo-ants":
        assert first[2] == 3.5  # the middle of U(2.5, 4.5)
    if name == "kick-and-defend":
        assert game.data.joint("ball").qpos[:3].tolist() == [-0.5, 0.0, 0.35]


def test_randomization_one_spans_the_ranges_sumo():
    game = new_game("sumo-ants", randomization=1.0)
    radii, x0, x1 = [], [], []
    for seed in range(200):
        game.reset(seed=seed)
        radii.append(game.radius)
        x0.append(game.data.joint("agent0/root").qpos[0])
        x1.append(game.data.joint("agent1/root").qpos[0])
    assert 2.5 <= min(radii) < 2.7 and 4.3 < max(radii) <= 4.5
    # U(-R + gap, -0.3) and U(0.3, R - gap), gap = 0.3 + 2.5 / 2, plus the reset noise (0.1)
    assert -2.95 - 0.1 <= min(x0) < -2.6 and -0.5 < max(x0) <= -0.3 + 0.1
    assert 0.3 - 0.1 <= min(x1) < 0.5 and 2.6 < max(x1) <= 2.95 + 0.1


def test_randomization_one_spans_the_ranges_kick_and_defend():
    game = new_game("kick-and-defend", randomization=1.0)
    ball_x, ball_y, kicker_x, keeper_x = [], [], [], []
    for seed in range(100):
        game.reset(seed=seed)
        ball = game.data.joint("ball").qpos
        ball_x.append(ball[0])
        ball_y.append(ball[1])
        kicker_x.append(game.data.joint("agent0/root").qpos[0])
        keeper_x.append(game.data.joint("agent1/root").qpos[0])
    assert -2.0 <= min(ball_x) < -1.7 and 0.7 < max(ball_x) <= 1.0
    assert -4.0 <= min(ball_y) < -3.5 and 3.5 < max(ball_y) <= 4.0
    assert min(kicker_x) < -3.0 and max(kicker_x) > -1.0
    assert min(keeper_x) < 2.0 and max(keeper_x) > 3.1


def test_randomization_one_adds_reset_noise():
    game = new_game("run-to-goal-ants", randomization=1.0)
    a = _reset_state(game, 0)
    b = _reset_state(game, 1)
    assert not np.array_equal(a[0], b[0]) and not np.array_equal(a[1], b[1])
    np.testing.assert_array_equal(_reset_state(game, 0)[0], a[0])  # same seed, same world
    noise = a[0][:3] - np.array([-1.0, 0.0, 0.75])
    assert np.all(np.abs(noise) <= 0.1) and np.any(noise != 0)


def test_set_randomization_takes_effect_at_the_next_reset():
    game = new_game("sumo-ants", randomization=0.0)
    game.reset(seed=0)
    qpos = game.data.qpos.copy()
    game.set_randomization(0.5)
    assert game.radius == 3.5 and np.array_equal(game.data.qpos, qpos)  # not yet
    radii = []
    for seed in range(60):
        game.reset(seed=seed)
        radii.append(game.radius)
    assert 3.0 <= min(radii) < 3.2 and 3.8 < max(radii) <= 4.0  # U(3.0, 4.0)
    with pytest.raises(ValueError, match="randomization"):
        game.set_randomization(1.5)


def test_set_radius_resizes_the_ring_and_rejects_nonpositive():
    game = new_game("sumo-ants")
    game.set_radius(2.0)
    assert game.model.geom("arena").size[0] == 2.0 and game.radius == 2.0
    with pytest.raises(ValueError, match="radius"):
        game.set_radius(0)
    with pytest.raises(ValueError, match="radius"):
        new_game("sumo-ants", radius_range=(0, 1))


# --------------------------------------------------------------------------------- instability
@pytest.mark.parametrize("bad", [1e300, float("nan"), float("inf")])
@pytest.mark.parametrize("name", ["sumo-ants", "kick-and-defend"])
def test_non_finite_state_ends_as_unstable_draw(name, bad, capfd):
    game = new_game(name)
    game.reset(seed=0)
    game.step(zeros(game))
    game.data.qvel[:] = bad
    observations, terminated, truncated, infos = game.step(zeros(game))
    assert terminated and not truncated
    for seat in (0, 1):
        assert infos[seat]["unstable"] is True
        assert infos[seat]["outcome"] == "draw"
        assert np.isfinite(observations[seat]).all()
        assert observations[seat].shape == game.observation_spaces[seat].shape
        assert np.isfinite(infos[seat]["reward_dense"])
    out, err = capfd.readouterr()
    assert out == "" and err == ""  # caught before MuJoCo warns
    game.reset(seed=0)  # a reset recovers
    assert np.isfinite(game.data.qpos).all()
    assert not game.step(zeros(game))[1]


def test_state_going_bad_inside_mj_step_is_detected(capfd):
    """A huge but finite velocity passes the pre-check; MuJoCo then resets MjData itself
    (warning counters), which must still end the episode as unstable."""
    game = new_game("sumo-ants")
    game.reset(seed=0)
    game.data.qvel[:6] = 5e9
    _, terminated, _, infos = game.step(zeros(game))
    capfd.readouterr()  # MuJoCo's own warning
    assert terminated and infos[0]["unstable"] is True and infos[1]["outcome"] == "draw"
