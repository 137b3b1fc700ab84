"""The two-player games in the PettingZoo Parallel API (SPEC §3)."""

from __future__ import annotations

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test
from sb3_selfplay.envs import GAMES, ParallelGame, make_game, mix_rewards, unit_interval

NAMES = [
    "sumo-ants",
    "sumo-humans",
    "run-to-goal-ants",
    "run-to-goal-humans",
    "you-shall-not-pass",
    "kick-and-defend",
]


def test_the_six_games_are_listed():
    assert sorted(GAMES) == sorted(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_parallel_api(name):
    env = make_game(name)
    assert isinstance(env, ParallelGame)
    parallel_api_test(env, num_cycles=20)


@pytest.mark.parametrize(
    ("name", "agents"),
    [
        ("sumo-ants", ["agent0", "agent1"]),
        ("you-shall-not-pass", ["blocker", "runner"]),
        ("kick-and-defend", ["kicker", "keeper"]),
    ],
)
def test_agent_names_and_rewards(name, agents):
    env = make_game(name, alpha=0.5, max_steps=2)
    observations, _ = env.reset(seed=0)
    assert env.possible_agents == agents and list(observations) == agents
    actions = {agent: np.zeros(env.action_space(agent).shape) for agent in agents}
    _, rewards, terminations, truncations, infos = env.step(actions)
    for agent in agents:
        info = infos[agent]
        assert rewards[agent] == pytest.approx(0.5 * info["reward_dense"])
        assert not terminations[agent] and not truncations[agent]
    _, rewards, terminations, _, infos = env.step(actions)
    for agent in agents:
        info = infos[agent]
        assert terminations[agent] and "outcome" in info
        assert rewards[agent] == pytest.approx(
            0.5 * info["reward_dense"] + 0.5 * info["reward_sparse"]
        )
    assert env.agents == []
    assert env.state().shape == (env.game.model.nq + env.game.model.nv,)


def test_unknown_game_name():
    with pytest.raises(ValueError, match=r"unknown game 'nope'.*sumo-ants"):
        make_game("nope")


def test_unknown_agent_and_bad_alpha():
    env = make_game("sumo-ants")
    with pytest.raises(ValueError, match="unknown agent 'agent7'"):
        env.action_space("agent7")
    with pytest.raises(ValueError, match="alpha"):
        make_game("sumo-ants", alpha=2.0)


@pytest.mark.parametrize(
    ("name", "symmetric"),
    [
        ("sumo-ants", True),
        ("sumo-humans", True),
        ("run-to-goal-ants", True),
        ("run-to-goal-humans", True),
        ("you-shall-not-pass", False),
        ("kick-and-defend", False),
    ],
)
def test_symmetric_is_known_before_building(name, symmetric):
    cls = GAMES[name][0]
    assert cls.symmetric is symmetric
    assert make_game(name, parallel=False).symmetric is symmetric


@pytest.mark.parametrize(
    ("alpha", "dense", "sparse", "expected"),
    [(1.0, 3.0, -1000.0, 3.0), (0.0, 3.0, -1000.0, -1000.0), (0.25, 4.0, 8.0, 7.0)],
)
def test_mix_rewards(alpha, dense, sparse, expected):
    assert mix_rewards(alpha, dense, sparse) == pytest.approx(expected)


@pytest.mark.parametrize("value", [0, 0.5, 1, "0.25"])
def test_unit_interval_accepts(value):
    assert unit_interval(value, "x") == float(value)


@pytest.mark.parametrize(
    ("value", "message"),
    [
        (1.5, r"alpha must be in \[0, 1\], got 1.5"),
        (-0.1, r"must be in \[0, 1\]"),
        (float("nan"), r"must be in \[0, 1\]"),
        ("abc", r"alpha must be a number in \[0, 1\]"),
        (None, "must be a number"),
    ],
)
def test_unit_interval_rejects(value, message):
    with pytest.raises(ValueError, match=message):
        unit_interval(value, "alpha")


def test_unit_interval_hint_is_in_the_message():
    with pytest.raises(ValueError, match=r"delta must be in \[0, 1\] \(1 = latest\), got 2"):
        unit_interval(2, "delta", hint="1 = latest")
