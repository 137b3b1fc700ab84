"""``benchmarks/learning.py`` in a game with observation kwargs (a half-turn or egocentric run):
the released agent it is measured against still reads the paper's observation of the state."""

from __future__ import annotations

from types import ModuleType

import mujoco
import numpy as np
import pytest
from sb3_selfplay.envs import make_game


@pytest.fixture(scope="module")
def learning(load_benchmark) -> ModuleType:
    return load_benchmark("learning")


class _Recorder:
    """Stands in for a released agent: keeps what it is shown."""

    name = "recorder"

    def __init__(self, observation_dim: int, action_dim: int) -> None:
        self.observation_dim, self.action_dim = observation_dim, action_dim
        self.seen: list[np.ndarray] = []

    def reset(self) -> None:
        self.seen.clear()

    def act(self, observation: np.ndarray) -> np.ndarray:
        self.seen.append(np.array(observation))
        return np.zeros(self.action_dim)


def _paper_copy(game):
    """The paper's game (no observation kwargs) in ``game``'s state, both forwarded."""
    paper = make_game("sumo-ants", parallel=False)
    paper.reset(seed=0)
    paper.data.qpos[:], paper.data.qvel[:] = game.data.qpos, game.data.qvel
    paper.data.ctrl[:] = game.data.ctrl
    paper.radius, paper.steps = game.radius, game.steps
    for built in (game, paper):  # both from the same qpos (a step leaves xmat one step behind)
        mujoco.mj_forward(built.model, built.data)
        mujoco.mj_rnePostConstraint(built.model, built.data)  # cfrc_ext, as after a step
    return paper


@pytest.mark.parametrize(
    "kwargs",
    [
        {"seat_symmetric_observation": True},
        {"seat_symmetric_observation": True, "egocentric_observation": True},
        {"egocentric_observation": True},
    ],
    ids=["half-turn", "half-turn+egocentric", "egocentric"],
)
@pytest.mark.parametrize("seat", [0, 1])
def test_the_released_agent_reads_the_papers_observation(learning, kwargs, seat):
    game = make_game("sumo-ants", parallel=False, **kwargs)
    game.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(20):  # moving bodies and contacts: every block nonzero
        game.step(tuple(rng.uniform(-0.4, 0.4, size=space.shape) for space in game.action_spaces))
    paper = _paper_copy(game)
    expected = paper._observe(seat)
    recorder = _Recorder(expected.size, game.action_spaces[seat].shape[0])
    half_turn = learning._half_turn("sumo-ants", seat, kwargs)
    assert (half_turn is not None) == (seat == 1 and "seat_symmetric_observation" in kwargs)
    player = learning._PaperObservation(recorder, half_turn)
    observation = game._observe(seat)
    player.act(observation)
    np.testing.assert_allclose(recorder.seen[-1], expected, atol=1e-9)
    if half_turn is not None:  # what seat 1 reads in the game is not what the agent needs
        assert np.abs(observation[: expected.size] - expected).max() > 0.1
    if "egocentric_observation" in kwargs:
        assert observation.size > expected.size


def test_in_a_half_turn_game_the_released_agent_plays_seat_0_where_it_starts_as_in_the_paper(
    learning,
):
    assert learning.released_seats({}) == (0, 1)
    assert learning.released_seats({"egocentric_observation": True}) == (0, 1)
    half_turn = {"seat_symmetric_observation": True}
    assert learning.released_seats(half_turn) == (1,)  # the learner's seat; the agent's is 0
    paper = make_game("sumo-ants", parallel=False)
    turned = make_game("sumo-ants", parallel=False, **half_turn)
    for seed in range(5):
        paper.reset(seed=seed)
        turned.reset(seed=seed)
        for seat, same in ((0, True), (1, False)):
            index = paper.agents[seat].qpos_slice
            start = np.abs(paper.data.qpos[index] - turned.data.qpos[index]).max()
            assert (start < 1e-12) == same, (seed, seat, start)
        # seat 0's own blocks read as in the paper's game: its observation starts with its qpos
        own = paper.agents[0].nq
        np.testing.assert_allclose(turned._observe(0)[:own], paper._observe(0)[:own])


def test_the_released_agent_is_played_only_where_its_files_are(learning, tmp_path):
    assert learning.released_files("sumo-ants", tmp_path) is None
    assert learning.released_files("kick-and-defend", tmp_path) is None
    (tmp_path / learning.RELEASED["sumo-ants"][0]).write_bytes(b"")
    assert learning.released_files("sumo-ants", tmp_path) == {
        seat: tmp_path / name for seat, name in learning.RELEASED["sumo-ants"].items()
    }
