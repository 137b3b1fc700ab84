"""The games' ``healthy_z``: the torso height the survive term (``C_alive``) counts as standing,
a reward kwarg only (who has fallen stays the game's rule)."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from sb3_selfplay.envs import GAMES, make_game

import sb3_selfplay  # noqa: F401  (registers the ids)


@pytest.mark.parametrize("name", sorted(GAMES))
def test_the_default_is_the_bodys_height(name):
    game = make_game(name, parallel=False)
    assert game.healthy_z == (0.28 if game.agents[0].body.name == "ant" else 1.0)
    game.close()


def _first_step(**kwargs):
    # Sumo drops the ants from z 2.5, 2.0 above the ring: the first step is far above 0.28
    game = make_game("sumo-ants", parallel=False, **kwargs)
    observations, _ = game.reset(seed=5)
    zeros = [np.zeros(space.shape) for space in game.action_spaces]
    observations, done, _, infos = game.step(zeros)
    heights = [agent.torso_z(game.data) - game.RING_HEIGHT for agent in game.agents]
    game.close()
    return observations, done, infos, heights


def test_a_torso_under_the_height_costs_the_survive_term_and_nothing_else():
    default_observations, default_done, default_infos, heights = _first_step(healthy_reward=4.0)
    assert min(heights) > 1.9 and max(heights) < 2.1
    observations, done, infos, _ = _first_step(healthy_reward=4.0, healthy_z=2.1)
    for seat in (0, 1):
        assert default_infos[seat]["reward_survive"] == 4.0
        assert infos[seat]["reward_survive"] == -4.0
        # the dense sum moves by the survive term alone; the physics and the rules do not move
        assert infos[seat]["reward_dense"] == pytest.approx(
            default_infos[seat]["reward_dense"] - 8.0
        )
        assert np.array_equal(observations[seat], default_observations[seat])
    assert done == default_done and not done


def test_the_single_agent_view_passes_it_to_the_game():
    env = gymnasium.make("sb3_selfplay/SumoAnts-v0", healthy_z=2.1)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(env.action_space.shape, dtype=np.float32))
    assert info["reward_survive"] < 0
    env.close()


@pytest.mark.parametrize("bad", [-0.1, float("nan"), float("inf")])
def test_a_bad_height_is_refused_by_name(bad):
    with pytest.raises(ValueError, match="healthy_z"):
        make_game("sumo-ants", parallel=False, healthy_z=bad)
