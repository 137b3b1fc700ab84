"""Run to Goal's optional touch cost: paid while the two bodies touch, left out by default."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from sb3_selfplay.envs import make_game

import sb3_selfplay  # noqa: F401  (registers the env ids)


def _zero(game) -> list[np.ndarray]:
    return [np.zeros(space.shape) for space in game.action_spaces]


def _run_into_each_other(game, steps: int = 60) -> list[tuple[bool, list[dict]]]:
    """Seat 1 moved next to seat 0 (0.6 m apart, legs crossed), then zero actions: (touching
    at the end of each step, the infos), ``steps`` times."""
    game.reset(seed=0)
    start = game.agents[1].qpos_slice.start
    game.data.qpos[start] = game.agents[0].qpos(game.data)[0] + 0.6
    record = []
    for _ in range(steps):
        _, terminated, _, infos = game.step(_zero(game))
        record.append((game.touching(0, 1), infos))
        if terminated:
            break
    return record


def test_default_run_to_goal_reward_has_no_touch_term():
    record = _run_into_each_other(make_game("run-to-goal-ants", parallel=False))
    assert any(touching for touching, _ in record), "the setup never made the ants touch"
    for _, infos in record:
        for info in infos:
            assert "reward_touch" not in info


@pytest.mark.parametrize("name", ["run-to-goal-ants", "run-to-goal-humans"])
def test_touch_cost_is_paid_exactly_in_the_steps_that_end_touching(name):
    weight = 2.5
    game = make_game(name, parallel=False, touch_cost_weight=weight)
    record = _run_into_each_other(game, steps=40)
    states = {touching for touching, _ in record}
    assert True in states, "the setup never made the bodies touch"
    for touching, infos in record:
        for info in infos:
            if "reward_touch" not in info:  # an unstable end carries no terms
                continue
            assert info["reward_touch"] == (-weight if touching else 0.0)


def test_touch_cost_is_in_the_dense_reward_and_zero_while_apart():
    kwargs = {"parallel": False}
    plain = make_game("run-to-goal-ants", **kwargs)
    costly = make_game("run-to-goal-ants", touch_cost_weight=3.0, **kwargs)
    touched = []
    for game in (plain, costly):
        game.reset(seed=1)
        for _ in range(5):  # 2 m apart and standing still: no touch
            _, _, _, infos = game.step(_zero(game))
        touched.append(infos)
    assert not plain.touching(0, 1)
    for seat in (0, 1):
        assert touched[1][seat]["reward_touch"] == 0.0
        assert touched[1][seat]["reward_dense"] == pytest.approx(touched[0][seat]["reward_dense"])
    record = _run_into_each_other(costly)
    touching, infos = next(item for item in record if item[0])
    assert infos[0]["reward_touch"] == -3.0
    others = sum(v for k, v in infos[0].items() if k.startswith("reward_") and k != "reward_dense")
    assert infos[0]["reward_dense"] == pytest.approx(others)


@pytest.mark.parametrize("bad", [-1.0, float("nan"), "much"])
def test_bad_touch_cost_weight_is_refused_by_name(bad):
    with pytest.raises(ValueError, match="touch_cost_weight"):
        make_game("run-to-goal-ants", parallel=False, touch_cost_weight=bad)


def test_touch_cost_reaches_the_gymnasium_view():
    env = gymnasium.make("sb3_selfplay/RunToGoalAnts-v0", touch_cost_weight=1.5)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(env.action_space.shape))
    assert info["reward_touch"] == 0.0
    assert env.unwrapped.game.touch_cost_weight == 1.5
    env.close()
