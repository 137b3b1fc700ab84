"""The two-player games in the PettingZoo Parallel API."""

from __future__ import annotations

import numpy as np
from pettingzoo import ParallelEnv

from ._checks import unit_interval
from .game import TwoPlayerGame, mix_rewards

__all__ = ["ParallelGame"]


class ParallelGame(ParallelEnv):
    """PettingZoo Parallel face of a :class:`TwoPlayerGame`.

    Agent names are the game's roles (``"agent0"``/``"agent1"`` in symmetric games,
    ``"blocker"``/``"runner"``, ``"kicker"``/``"keeper"``). Each agent's reward is
    ``alpha * dense + (1 - alpha) * sparse`` (:func:`~sb3_selfplay.envs.game.mix_rewards`).

    :param game: the game to expose.
    :param alpha: weight of the dense exploration reward, in [0, 1].
    """

    metadata = {
        "name": "sb3_selfplay_parallel",
        "render_modes": ["rgb_array"],
        "is_parallelizable": True,
    }

    def __init__(self, game: TwoPlayerGame, alpha: float = 1.0) -> None:
        self.game = game
        self.set_alpha(alpha)
        self.possible_agents = list(game.roles)
        self.agents: list[str] = []
        self.render_mode = game.render_mode
        self.metadata = {
            **self.metadata,
            "name": game.name,
            "render_fps": game.metadata["render_fps"],
        }

    def set_alpha(self, alpha: float) -> None:
        """Set the weight of the dense exploration reward, in [0, 1]."""
        self.alpha = unit_interval(alpha, "alpha")

    def observation_space(self, agent: str):
        return self.game.observation_spaces[self._seat(agent)]

    def action_space(self, agent: str):
        return self.game.action_spaces[self._seat(agent)]

    def _seat(self, agent: str) -> int:
        try:
            return self.possible_agents.index(agent)
        except ValueError:
            raise ValueError(
                f"unknown agent {agent!r}; expected one of {self.possible_agents}"
            ) from None

    def reset(self, seed: int | None = None, options: dict | None = None):
        observations, infos = self.game.reset(seed=seed)
        self.agents = list(self.possible_agents)
        return dict(zip(self.agents, observations, strict=True)), dict(
            zip(self.agents, infos, strict=True)
        )

    def step(self, actions: dict[str, np.ndarray]):
        missing = set(self.agents) - set(actions)
        if missing:
            raise ValueError(f"actions missing for agents {sorted(missing)}")
        observations, terminated, truncated, infos = self.game.step(
            [actions[agent] for agent in self.possible_agents]
        )
        names = self.possible_agents
        rewards = {
            name: mix_rewards(self.alpha, info["reward_dense"], info["reward_sparse"])
            for name, info in zip(names, infos, strict=True)
        }
        obs = dict(zip(names, observations, strict=True))
        terms = {name: terminated for name in names}
        truncs = {name: truncated for name in names}
        info_d = dict(zip(names, infos, strict=True))
        if terminated or truncated:
            self.agents = []
        return obs, rewards, terms, truncs, info_d

    def render(self):
        return self.game.render()

    def close(self) -> None:
        self.game.close()

    def state(self) -> np.ndarray:
        return np.concatenate([self.game.data.qpos, self.game.data.qvel])
