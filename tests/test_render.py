"""Rendering: ``render_mode="rgb_array"`` gives an image of the arena with both agents."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from sb3_selfplay.envs import make_game

WIDTH, HEIGHT = 240, 180


def _reddish(image: np.ndarray) -> np.ndarray:
    """Pixels of agent 0's colour, (0.85, 0.35, 0.25) shaded."""
    r, g, b = (image[..., i].astype(int) for i in range(3))
    return (r - b > 80) & (r - g > 50)


def _bluish(image: np.ndarray) -> np.ndarray:
    """Pixels of agent 1's colour, (0.25, 0.45, 0.85) shaded (the floor is a dim blue-grey)."""
    r, _, b = (image[..., i].astype(int) for i in range(3))
    return (b - r > 100) & (b > 120)


@pytest.mark.usefixtures("offscreen_rendering")
@pytest.mark.parametrize("name", ["sumo-ants", "kick-and-defend"])
def test_rgb_array_shows_both_agents(name):
    game = make_game(
        name, parallel=False, randomization=0.0, render_mode="rgb_array", width=WIDTH, height=HEIGHT
    )
    try:
        game.reset(seed=0)
        image = game.render()
        assert image.shape == (HEIGHT, WIDTH, 3) and image.dtype == np.uint8
        assert image.std() > 10  # not blank
        assert _reddish(image).sum() > 10 and _bluish(image).sum() > 10
        # move agent 1 far away: its pixels go, agent 0's stay
        game.data.joint("agent1/root").qpos[:3] = (60.0, 60.0, 1.0)
        mujoco.mj_forward(game.model, game.data)
        moved = game.render()
        assert _bluish(moved).sum() == 0 and _reddish(moved).sum() > 10
        assert not np.array_equal(image, moved)
    finally:
        game.close()


@pytest.mark.usefixtures("offscreen_rendering")
def test_view_renders():
    import gymnasium

    import sb3_selfplay  # noqa: F401

    env = gymnasium.make(
        "sb3_selfplay/RunToGoalAnts-v0", render_mode="rgb_array", width=WIDTH, height=HEIGHT
    )
    try:
        env.reset(seed=0)
        env.step(env.action_space.sample())
        frame = env.render()
        assert frame.shape == (HEIGHT, WIDTH, 3) and frame.std() > 10
    finally:
        env.close()


def test_render_without_mode_returns_none():
    game = make_game("run-to-goal-ants", parallel=False)
    game.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert game.render() is None
