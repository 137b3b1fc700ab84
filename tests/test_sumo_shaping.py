"""Sumo's optional shaping terms: approach, push and advance speeds, left out by default."""

from __future__ import annotations

import numpy as np
import pytest
from sb3_selfplay.envs import make_game


def _com_xy(game) -> list[np.ndarray]:
    return [agent.com(game.data)[:2].copy() for agent in game.agents]


def _random_actions(game, rng) -> list[np.ndarray]:
    return [rng.uniform(space.low, space.high) for space in game.action_spaces]


def _landed(**kwargs) -> tuple[object, list[np.ndarray]]:
    """A Sumo Ants game after 20 steps of zero actions (both ants on the ring), and that action."""
    game = make_game("sumo-ants", parallel=False, **kwargs)
    game.reset(seed=0)
    zero = [np.zeros(space.shape) for space in game.action_spaces]
    for _ in range(20):
        game.step(zero)
    return game, zero


def test_default_sumo_reward_has_no_shaping_terms():
    game = make_game("sumo-ants", parallel=False)
    game.reset(seed=0)
    _, _, _, infos = game.step(_random_actions(game, np.random.default_rng(0)))
    for info in infos:
        assert not {"reward_approach", "reward_push", "reward_gap", "reward_advance"} & set(info)


@pytest.mark.parametrize("name", ["sumo-ants", "sumo-humans"])
def test_shaping_terms_are_the_speeds_and_sum_to_potential_differences(name):
    approach_w, push_w, gap_w = 1.5, 2.0, 0.5
    game = make_game(
        name,
        parallel=False,
        approach_reward_weight=approach_w,
        push_reward_weight=push_w,
        gap_cost_weight=gap_w,
    )
    rng = np.random.default_rng(3)
    game.reset(seed=3)
    start = _com_xy(game)
    totals = np.zeros((2, 2))
    steps = 0
    while steps < 40:
        before = _com_xy(game)
        _, terminated, _, infos = game.step(_random_actions(game, rng))
        after = _com_xy(game)
        steps += 1
        for seat, info in enumerate(infos):
            if "reward_approach" not in info:  # an unstable end carries no terms
                continue
            me, other = seat, 1 - seat
            gap_before = np.linalg.norm(before[other] - before[me])
            gap_after = np.linalg.norm(after[other] - after[me])
            closing = approach_w * (gap_before - gap_after) / game.dt
            outward = push_w * (np.linalg.norm(after[other]) - np.linalg.norm(before[other]))
            assert info["reward_approach"] == pytest.approx(closing, abs=1e-9)
            assert info["reward_push"] == pytest.approx(outward / game.dt, abs=1e-9)
            assert info["reward_gap"] == pytest.approx(-gap_w * gap_after, abs=1e-12)
            terms = [k for k in info if k.startswith("reward_")]
            terms = [k for k in terms if k not in ("reward_dense", "reward_sparse")]
            assert info["reward_dense"] == pytest.approx(sum(info[k] for k in terms))
            totals[seat] += info["reward_approach"], info["reward_push"]
        if terminated:
            break
    end = _com_xy(game)
    for seat in (0, 1):
        other = 1 - seat
        gap_change = np.linalg.norm(start[other] - start[seat]) - np.linalg.norm(
            end[other] - end[seat]
        )
        radius_change = np.linalg.norm(end[other]) - np.linalg.norm(start[other])
        # speeds: an episode's sum is a difference of potentials, whatever the path
        assert totals[seat][0] == pytest.approx(approach_w * gap_change / game.dt, rel=1e-6)
        assert totals[seat][1] == pytest.approx(push_w * radius_change / game.dt, rel=1e-6)


def test_pushing_the_opponent_outward_pays_the_pusher_only():
    game, zero = _landed(push_reward_weight=1.0)
    # move agent 1 outward (away from the centre, along its own xy direction) by 1 cm
    data = game.data
    qpos = game.agents[1].qpos_ids[:2]  # the free joint's x, y
    xy = data.qpos[qpos].copy()
    data.qpos[qpos] = xy * (1.0 + 0.05 / np.linalg.norm(xy))
    _, _, _, infos = game.step(zero)
    # agent 1 moved ~5 cm outward within one step of dt = 0.015 s: ~3 m/s
    assert infos[0]["reward_push"] > 1.5
    assert abs(infos[1]["reward_push"]) < abs(infos[0]["reward_push"])


@pytest.mark.parametrize("value", [-1.0, float("nan"), float("inf")])
@pytest.mark.parametrize(
    "kwarg",
    [
        "approach_reward_weight",
        "push_reward_weight",
        "gap_cost_weight",
        "center_reward_weight",
        "advance_reward_weight",
    ],
)
def test_bad_shaping_weights_are_refused_by_name(kwarg, value):
    with pytest.raises(ValueError, match=kwarg):
        make_game("sumo-ants", parallel=False, **{kwarg: value})


@pytest.mark.parametrize("weight", [0.0, 0.5])
def test_center_reward_weight_scales_the_papers_centre_term(weight):
    paper = make_game("sumo-ants", parallel=False)
    weighted = make_game("sumo-ants", parallel=False, center_reward_weight=weight)
    rng = np.random.default_rng(5)
    paper.reset(seed=5)
    weighted.reset(seed=5)
    for _ in range(30):
        actions = _random_actions(paper, rng)
        *_, paper_infos = paper.step(actions)
        *_, weighted_infos = weighted.step(actions)
        for ours, theirs in zip(weighted_infos, paper_infos, strict=True):
            assert theirs["reward_center"] < 0  # the ants start off the centre
            assert ours["reward_center"] == pytest.approx(weight * theirs["reward_center"])
            dense_gap = theirs["reward_dense"] - ours["reward_dense"]
            assert dense_gap == pytest.approx((1 - weight) * theirs["reward_center"])


@pytest.mark.parametrize("name", ["sumo-ants", "sumo-humans"])
def test_advance_term_is_the_own_speed_along_the_line_to_the_other(name):
    weight = 2.0
    game = make_game(name, parallel=False, advance_reward_weight=weight)
    rng = np.random.default_rng(4)
    game.reset(seed=4)
    checked = 0
    for _ in range(30):
        before = _com_xy(game)
        _, terminated, _, infos = game.step(_random_actions(game, rng))
        after = _com_xy(game)
        for seat, info in enumerate(infos):
            if "reward_advance" not in info:  # an unstable end carries no terms
                continue
            line = before[1 - seat] - before[seat]
            toward = np.dot(after[seat] - before[seat], line / np.linalg.norm(line))
            assert info["reward_advance"] == pytest.approx(weight * toward / game.dt, abs=1e-9)
            assert "reward_approach" not in info and "reward_push" not in info
            checked += 1
        if terminated:
            break
    assert checked >= 20


def test_advance_term_pays_for_moving_toward_the_other_and_keeps_paying_while_both_move():
    game, zero = _landed(advance_reward_weight=1.0)
    data = game.data
    ids = [agent.qpos_ids[:2] for agent in game.agents]  # each free joint's x, y
    xy = [data.qpos[i].copy() for i in ids]
    unit = (xy[1] - xy[0]) / np.linalg.norm(xy[1] - xy[0])

    def shift(seats: tuple[int, ...], by: np.ndarray) -> list[dict]:
        for seat in seats:
            data.qpos[ids[seat]] = data.qpos[ids[seat]] + by
        return game.step(zero)[3]

    toward = shift((0,), 0.03 * unit)  # agent 0 steps 3 cm toward agent 1
    assert toward[0]["reward_advance"] > 1.0
    assert abs(toward[1]["reward_advance"]) < 0.5 * toward[0]["reward_advance"]
    away = shift((0,), -0.03 * unit)
    assert away[0]["reward_advance"] < -1.0
    # both shoved the same way, as when one pushes the other: the gap does not close, so the
    # approach speed would pay nothing, but the pusher still advances
    together = shift((0, 1), 0.03 * unit)
    assert together[0]["reward_advance"] > 1.0
    assert together[1]["reward_advance"] < -1.0
