"""Sumo's ``start_distance`` option: the two ants start a set distance apart on the x axis."""

from __future__ import annotations

import gymnasium
import mujoco
import numpy as np
import pytest
from sb3_selfplay.envs import make_game

import sb3_selfplay  # noqa: F401  (registers the ids)


def _torso_xy(game) -> list[np.ndarray]:
    return [agent.torso_xy(game.data).copy() for agent in game.agents]


@pytest.mark.parametrize(("name", "distance"), [("sumo-ants", 1.8), ("sumo-humans", 1.2)])
def test_the_agents_start_the_given_distance_apart_through_the_centre(name, distance):
    exact = make_game(name, parallel=False, randomization=0.0, start_distance=distance)
    exact.reset(seed=0)
    first, second = _torso_xy(exact)
    np.testing.assert_allclose(first, [-distance / 2, 0.0], atol=1e-9)
    np.testing.assert_allclose(second, [distance / 2, 0.0], atol=1e-9)
    noisy = make_game(name, parallel=False, randomization=1.0, start_distance=distance)
    for seed in range(3):
        noisy.reset(seed=seed)
        first, second = _torso_xy(noisy)
        # the reset noise moves each coordinate by at most reset_noise_scale (0.1)
        np.testing.assert_allclose(first, [-distance / 2, 0.0], atol=0.1 + 1e-9)
        np.testing.assert_allclose(second, [distance / 2, 0.0], atol=0.1 + 1e-9)


def test_the_default_placement_is_unchanged_and_varies_between_resets():
    game = make_game("sumo-ants", parallel=False, randomization=1.0)
    gaps = set()
    for seed in range(4):
        game.reset(seed=seed)
        first, second = _torso_xy(game)
        gaps.add(round(float(np.linalg.norm(first - second)), 2))
    assert len(gaps) > 1, "the paper's placement draws the starts; they should differ"


def test_a_small_ring_with_the_ants_apart_stands_still_under_zero_actions():
    # with the paper's placement a 2 m ring starts the ants interlocked and both fall out; set
    # apart they stand until the time limit
    game = make_game(
        "sumo-ants", parallel=False, randomization=0.0, radius_range=(2.0, 2.0), start_distance=1.8
    )
    game.reset(seed=0)
    zero = [np.zeros(space.shape) for space in game.action_spaces]
    for _ in range(game.max_steps):
        _, terminated, _, infos = game.step(zero)
        if terminated:
            break
    assert infos[0]["end_reason"] == "time limit"
    assert not game.contact_happened


@pytest.mark.parametrize(
    ("value", "needle"),
    [
        (0.0, "start_distance must be > 0"),
        (5.0, "below the smallest ring's diameter 5"),
        (-1.0, "start_distance must be a finite number >= 0"),
        ("far", "start_distance must be a number >= 0, got 'far'"),
    ],
)
def test_bad_start_distances_are_refused_by_name(value, needle):
    with pytest.raises(ValueError, match=needle):
        make_game("sumo-ants", parallel=False, start_distance=value)


def test_the_option_reaches_the_game_through_gymnasium_make():
    env = gymnasium.make("sb3_selfplay/SumoAnts-v0", opponent="zero", start_distance=2.0)
    try:
        env.reset(seed=0)
        first, second = _torso_xy(env.unwrapped.game)
        assert np.linalg.norm(first - second) == pytest.approx(2.0, abs=0.05)
    finally:
        env.close()


# --------------------------------------------------------------------- practice bouts
def test_practice_bouts_take_their_share_of_episodes_on_the_small_ring():
    game = make_game("sumo-ants", parallel=False, randomization=1.0, practice_share=0.5)
    bouts = []
    for seed in range(40):
        observations, _ = game.reset(seed=seed)
        bouts.append(game.practice_bout)
        if game.practice_bout:
            assert game.radius == 2.0
            first, second = _torso_xy(game)
            np.testing.assert_allclose(first, [-0.9, 0.0], atol=0.1 + 1e-9)
            np.testing.assert_allclose(second, [0.9, 0.0], atol=0.1 + 1e-9)
        else:
            assert 2.5 <= game.radius <= 4.5
        # the observation's ring block tells the policy which ring this is
        assert observations[0][-4] == pytest.approx(game.radius)
    assert 10 <= sum(bouts) <= 30


def test_a_push_out_of_the_practice_ring_is_judged_on_the_practice_radius():
    game = make_game("sumo-ants", parallel=False, randomization=0.0, practice_share=1.0)
    game.reset(seed=0)
    assert game.practice_bout
    game.contact_happened = True
    start = game.agents[1].qpos_slice.start
    game.data.qpos[start] = 2.1  # outside the 2 m practice ring, inside a 3.5 m one
    mujoco.mj_forward(game.model, game.data)
    assert game.lost(1) and not game.lost(0)


class _CountingRandom:
    """A generator that counts its ``random()`` draws (the practice-bout draw) and passes the
    rest through."""

    def __init__(self, generator: np.random.Generator) -> None:
        self.generator, self.calls = generator, 0

    def random(self, *args, **kwargs):
        self.calls += 1
        return self.generator.random(*args, **kwargs)

    def __getattr__(self, name):
        return getattr(self.generator, name)


def test_without_practice_bouts_the_game_draws_exactly_as_before():
    plain = make_game("sumo-ants", parallel=False, randomization=1.0)
    off = make_game("sumo-ants", parallel=False, randomization=1.0, practice_share=0.0)
    for seed in range(3):
        a, _ = plain.reset(seed=seed)
        b, _ = off.reset(seed=seed)
        np.testing.assert_array_equal(a[0], b[0])
        assert not off.practice_bout
    # the bout is drawn only while bouts are on, so the paper's game keeps its random stream
    for share, draws in ((0.0, 0), (0.5, 1)):
        game = make_game("sumo-ants", parallel=False, randomization=1.0, practice_share=share)
        game.reset(seed=0)
        game.np_random = counting = _CountingRandom(game.np_random)
        game.reset()
        assert counting.calls == draws


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"practice_share": 1.5}, "practice_share must be in \\[0, 1\\]"),
        ({"practice_share": 0.5, "practice_radius": 5.0}, "at most the largest ring's radius 4.5"),
        (
            {"practice_share": 0.5, "practice_start_distance": 4.5},
            "below the practice ring's diameter 4",
        ),
        ({"practice_radius": -1.0}, "practice_radius must be a finite number >= 0"),
    ],
)
def test_bad_practice_settings_are_refused_by_name(kwargs, needle):
    with pytest.raises(ValueError, match=needle):
        make_game("sumo-ants", parallel=False, **kwargs)


def test_the_practice_ring_is_not_checked_while_practice_bouts_are_off():
    # a user's own small rings keep working with the practice defaults (a 2 m ring) untouched
    game = make_game("sumo-ants", parallel=False, radius_range=(1.0, 1.5))
    game.reset(seed=0)
    assert 1.0 <= game.radius <= 1.5 and not game.practice_bout
    # a 1 m ring leaves no room for both start margins (0.3 m from the centre, 0.8 m from the
    # edge); the ants start between them instead of the draw failing, at construction too
    small = make_game("sumo-ants", parallel=False, radius_range=(1.0, 1.0))
    for seed in range(3):
        small.reset(seed=seed)
        xs = [small.agents[seat].torso_xy(small.data)[0] for seat in (0, 1)]
        assert xs[0] < 0 < xs[1] and all(abs(x) < small.radius for x in xs)
