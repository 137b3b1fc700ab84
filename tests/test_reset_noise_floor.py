"""The games' ``reset_noise_floor``: the reset noise (joint poses, the bodies' headings, their
velocities) kept on in the fixed world of randomization level 0, where it would follow the
level down to nothing."""

from __future__ import annotations

import numpy as np
import pytest
from sb3_selfplay.envs import GAMES, make_game


def _start(game, seed: int) -> np.ndarray:
    game.reset(seed=seed)
    return np.concatenate([game.data.qpos, game.data.qvel]).copy()


@pytest.mark.parametrize("name", sorted(GAMES))
def test_the_fixed_world_starts_the_same_unless_the_noise_has_a_floor(name):
    fixed = make_game(name, parallel=False, randomization=0.0)
    assert np.array_equal(_start(fixed, 1), _start(fixed, 2))
    noisy = make_game(name, parallel=False, randomization=0.0, reset_noise_floor=1.0)
    first, second = _start(noisy, 1), _start(noisy, 2)
    assert not np.allclose(first, second)
    # the noise only: the world's own ranges stay at their middles
    assert np.max(np.abs(first - _start(fixed, 1))) <= 0.1 * 5  # qvel ~ N(0, 0.1): within 5 std
    fixed.close()
    noisy.close()


def test_the_floor_scales_the_noise_as_the_level_would():
    # Sumo's ring and start places follow the level; the noise alone follows the floor
    level = make_game("sumo-ants", parallel=False, randomization=0.0, reset_noise_floor=0.5)
    half = make_game("sumo-ants", parallel=False, randomization=0.0)
    spread = np.abs(_start(level, 3) - _start(half, 3))
    assert 0 < spread[: level.model.nq].max() <= 0.05 + 1e-9  # uniform in [-0.05, 0.05]
    level.close()
    half.close()


@pytest.mark.parametrize("bad", [-0.1, 1.5, float("nan")])
def test_a_floor_outside_zero_one_is_refused(bad):
    with pytest.raises((TypeError, ValueError), match=r"reset_noise_floor must be in \[0, 1\]"):
        make_game("sumo-ants", parallel=False, reset_noise_floor=bad)
