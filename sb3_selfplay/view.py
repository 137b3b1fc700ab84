"""Single-agent Gymnasium views of the two-player games, with an embedded frozen opponent.

The learner plays one seat; the other seat is played by an :class:`~sb3_selfplay.opponents.
Opponent` that is either fixed (``"random"``, ``"zero"``, a snapshot file, a model) or drawn
at every reset from a snapshot directory by an :class:`~sb3_selfplay.sampling.OpponentSampler`.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass
from typing import Any

import gymnasium
import numpy as np

from .envs import GAMES, TwoPlayerGame
from .opponents import Opponent, RandomOpponent, make_opponent
from .sampling import OpponentSampler, shared_cache

__all__ = ["ENV_IDS", "SelfPlayEnv", "ViewSpec"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class ViewSpec:
    """What a registered id plays: the game and the learner's role."""

    game: str
    role: str | None  # None: symmetric game, the seat is chosen with ``seat``


#: registered gymnasium id (without the ``sb3_selfplay/`` namespace) -> view spec
ENV_IDS: dict[str, ViewSpec] = {
    "SumoAnts-v0": ViewSpec("sumo-ants", None),
    "SumoHumans-v0": ViewSpec("sumo-humans", None),
    "RunToGoalAnts-v0": ViewSpec("run-to-goal-ants", None),
    "RunToGoalHumans-v0": ViewSpec("run-to-goal-humans", None),
    "YouShallNotPassRunner-v0": ViewSpec("you-shall-not-pass", "runner"),
    "YouShallNotPassBlocker-v0": ViewSpec("you-shall-not-pass", "blocker"),
    "KickAndDefendKicker-v0": ViewSpec("kick-and-defend", "kicker"),
    "KickAndDefendKeeper-v0": ViewSpec("kick-and-defend", "keeper"),
}


class SelfPlayEnv(gymnasium.Env):
    """The learner's seat of a two-player game; the other seat is an embedded opponent.

    Reward: ``alpha * reward_dense + (1 - alpha) * reward_sparse``. ``info`` holds the named
    dense terms, ``reward_dense``, ``reward_sparse``, ``alpha``, ``opponent`` (snapshot id or
    name), ``seat`` and, on the last step, ``outcome`` from the learner's side.

    :param game: game name (see :data:`sb3_selfplay.envs.GAMES`).
    :param opponent: ``"random"``, ``"zero"``, a snapshot directory (sampled every reset), a
        snapshot file, an object with ``act``/``reset`` or SB3's ``predict``.
    :param delta: opponent sampling threshold in [0, 1]: versions are drawn uniformly from
        ``[delta * v, v]`` (v = newest); 1 plays only the newest, 0 the whole history.
    :param seat: the learner's seat in a symmetric game: 0, 1 or ``"random"`` (drawn each reset).
    :param role: the learner's role in an asymmetric game (``"runner"``/``"blocker"``,
        ``"kicker"``/``"keeper"``); fixes the seat.
    :param alpha: exploration-reward weight in [0, 1] (annealed by a callback).
    :param randomization: world randomization level in [0, 1] (paper 5.4.1).
    :param render_mode: ``None`` or ``"rgb_array"``.
    :param initial_opponent: who plays while a snapshot directory is still empty.
    :param pool: restrict a snapshot directory to these member names (ensemble pool).
    :param opponent_deterministic: frozen opponents play their mean action.
    :param cache_size: snapshots kept loaded for this env's sampler (the views of one process
        share one cache, the sum of their sizes).
    :param game_kwargs: further keyword arguments of the game (``max_steps``,
        ``radius_range``...).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(self, game: str = "sumo-ants", opponent: Any = "random", delta: float = 0.5,
                 seat: int | str = 0, role: str | None = None, alpha: float = 1.0,
                 randomization: float = 1.0, render_mode: str | None = None,
                 initial_opponent: str = "random", pool: list[str] | None = None,
                 opponent_deterministic: bool = False, cache_size: int = 16,
                 **game_kwargs: Any) -> None:
        if game not in GAMES:
            raise ValueError(f"unknown game {game!r}; expected one of {sorted(GAMES)}")
        cls, fixed = GAMES[game]
        self.game: TwoPlayerGame = cls(**fixed, randomization=randomization,
                                       render_mode=render_mode, **game_kwargs)
        self.render_mode = render_mode
        self._seat_choice = self._resolve_seat(seat, role)
        self.seat = 0 if self._seat_choice == "random" else int(self._seat_choice)
        spaces_ok = self.game.observation_spaces[0] == self.game.observation_spaces[1]
        if self._seat_choice == "random" and not spaces_ok:
            raise ValueError(f"seat='random' needs a symmetric game; {game} is not")
        self.observation_space = self.game.observation_spaces[self.seat]
        self.action_space = self.game.action_spaces[self.seat]
        self.set_alpha(alpha)
        self.delta = delta
        self.initial_opponent = initial_opponent
        self.pool = pool
        self.opponent_deterministic = bool(opponent_deterministic)
        self.cache_size = int(cache_size)
        self._sampler: OpponentSampler | None = None
        self._fixed_opponent: Opponent | None = None
        self.opponent: Opponent | None = None
        self.set_opponent_source(opponent, delta=delta)
        self._opponent_obs: np.ndarray | None = None

    # ----------------------------------------------------------- setters for callbacks
    def set_alpha(self, alpha: float) -> None:
        """Set the exploration-reward weight (takes effect at the next step)."""
        alpha = float(alpha)
        if not 0.0 <= alpha <= 1.0:
            raise ValueError(f"alpha must be in [0, 1], got {alpha}")
        self.alpha = alpha

    def set_randomization(self, level: float) -> None:
        """Set the world randomization level (takes effect at the next reset)."""
        self.game.set_randomization(level)

    def set_opponent_source(self, source: Any, delta: float | None = None,
                            pool: list[str] | None = None) -> None:
        """Choose who plays the other seat from the next reset on.

        :param source: see the ``opponent`` parameter of the class.
        :param delta: new sampling threshold (snapshot directories only).
        :param pool: new pool restriction (snapshot directories only).
        """
        if delta is not None:
            if not 0.0 <= float(delta) <= 1.0:
                raise ValueError(f"delta must be in [0, 1], got {delta}")
            self.delta = float(delta)
        if pool is not None:
            self.pool = list(pool)
        opp_seat = 1 - self.seat
        obs_space = self.game.observation_spaces[opp_seat]
        act_space = self.game.action_spaces[opp_seat]
        if isinstance(source, (str, os.PathLike)) and os.path.isdir(source):
            self._sampler = OpponentSampler(
                source, delta=self.delta, initial_opponent=self.initial_opponent,
                cache_size=self.cache_size, observation_space=obs_space,
                action_space=act_space, names=self.pool,
                deterministic=self.opponent_deterministic,
                cache=shared_cache(self, self.cache_size, obs_space, act_space))
            self._fixed_opponent = None
        else:
            self._fixed_opponent = make_opponent(source, obs_space, act_space,
                                                 deterministic=self.opponent_deterministic)
            self._sampler = None
        self.opponent_source = source

    # ------------------------------------------------------------------ gymnasium API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if self._seat_choice == "random":
            self.seat = int(self.np_random.integers(2))
        game_seed = None if seed is None else int(self.np_random.integers(2**31))
        observations, _ = self.game.reset(seed=game_seed)
        if self._sampler is not None:
            self.opponent = self._sampler.sample(self.np_random)
        else:
            self.opponent = self._fixed_opponent
        assert self.opponent is not None
        if seed is not None and isinstance(self.opponent, RandomOpponent):
            # a seeded reset replays the same episode, the random opponent's moves included
            self.opponent.action_space.seed(int(self.np_random.integers(2**31)))
        self.opponent.reset()
        self._opponent_obs = observations[1 - self.seat]
        return observations[self.seat].copy(), {"opponent": self.opponent.name, "seat": self.seat}

    def step(self, action: np.ndarray):
        if self._opponent_obs is None:
            raise RuntimeError("call reset() before step()")
        assert self.opponent is not None
        action = np.asarray(action)
        if action.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, "
                             f"got {action.shape}")
        opponent_action = self.opponent.act(self._opponent_obs)
        actions = [action, opponent_action] if self.seat == 0 else [opponent_action, action]
        observations, terminated, truncated, infos = self.game.step(actions)
        info = dict(infos[self.seat])
        info["alpha"] = self.alpha
        info["opponent"] = self.opponent.name
        info["seat"] = self.seat
        reward = self.alpha * info["reward_dense"] + (1.0 - self.alpha) * info["reward_sparse"]
        self._opponent_obs = observations[1 - self.seat]
        return observations[self.seat].copy(), float(reward), terminated, truncated, info

    def render(self):
        return self.game.render()

    def close(self) -> None:
        self.game.close()

    # ------------------------------------------------------------------------ helpers
    def _resolve_seat(self, seat: int | str, role: str | None) -> int | str:
        roles = self.game.roles
        if role is not None:
            if role not in roles:
                raise ValueError(f"unknown role {role!r} for {self.game.name}; "
                                 f"expected one of {list(roles)}")
            return roles.index(role)
        if roles != ("agent0", "agent1"):
            raise ValueError(f"{self.game.name} is asymmetric: choose the learner with "
                             f"role= one of {list(roles)}")
        if seat == "random" or (isinstance(seat, (int, np.integer)) and int(seat) in (0, 1)
                                and not isinstance(seat, bool)):
            return seat if seat == "random" else int(seat)
        raise ValueError(f"unknown seat {seat!r}; expected 0, 1 or 'random'")
