"""Single-agent Gymnasium views of the two-player games, with an embedded frozen opponent.

The learner plays one seat; the other seat is played by an :class:`~sb3_selfplay.opponents.
Opponent` that is either fixed (``"random"``, ``"zero"``, a snapshot file, a model) or drawn
at every reset from a snapshot directory by an :class:`~sb3_selfplay.sampling.OpponentSampler`.
"""

from __future__ import annotations

import logging
import os
import warnings
from typing import Any

import gymnasium
import numpy as np

from .envs import TwoPlayerGame, make_game, mix_rewards, positive_fraction, unit_interval
from .opponents import NonFiniteActionError, Opponent, RandomOpponent, make_opponent
from .registration import ENV_IDS, ViewSpec
from .sampling import OpponentSampler, shared_cache, validate_fixed_opponents, validate_pool
from .snapshot_format import SnapshotInfo, read_info

__all__ = ["ENV_IDS", "SelfPlayEnv", "ViewSpec"]

logger = logging.getLogger(__name__)


class SelfPlayEnv(gymnasium.Env):
    """The learner's seat of a two-player game; the other seat is an embedded opponent.

    Reward: ``alpha * reward_dense + (1 - alpha) * reward_sparse``. ``info`` holds the named
    dense terms, ``reward_dense``, ``reward_sparse``, ``alpha``, ``opponent`` (snapshot id or
    name), ``seat`` and, on the last step, ``outcome`` from the learner's side.

    A NaN or infinite learner action ends the episode as an ``unstable`` draw
    (``info["unstable"]`` is ``True``; see :meth:`~sb3_selfplay.envs.TwoPlayerGame.step`). A
    frozen opponent that plays one is retired with a warning (never drawn again) and the
    initial opponent plays on.

    :param game: game name (see :data:`sb3_selfplay.envs.GAMES`), built by
        :func:`~sb3_selfplay.envs.make_game`.
    :param opponent: ``"random"``, ``"zero"``, a snapshot directory (sampled every reset), a
        snapshot file, an object with ``act``/``reset`` or SB3's ``predict``.
    :param delta: opponent sampling threshold in [0, 1]: versions are drawn uniformly from
        ``[delta * v, v]`` (v = newest); 1 plays only the newest, 0 the whole history.
    :param seat: the learner's seat in a symmetric game: 0, 1 or ``"random"`` (default: drawn
        each reset, so the policy, and every snapshot of it, can play either seat).
    :param role: the learner's role in an asymmetric game (``"runner"``/``"blocker"``,
        ``"kicker"``/``"keeper"``); fixes the seat.
    :param alpha: exploration-reward weight in [0, 1] (annealed by a callback).
    :param randomization: world randomization level in [0, 1] (paper 5.4.1).
    :param render_mode: ``None`` or ``"rgb_array"``.
    :param initial_opponent: who plays while a snapshot directory is still empty.
    :param pool: restrict a snapshot directory to these member names (ensemble pool).
    :param opponent_deterministic: frozen opponents play their mean action.
    :param cache_size: at most this many snapshots kept loaded for this env's sampler (the
        views of one process share one cache, the sum of their sizes); default ``None``: as many
        as the shared cache's byte budget holds (128 MiB per process, hundreds of versions; see
        :data:`~sb3_selfplay.opponents.DEFAULT_CACHE_BYTES`).
    :param fixed_opponents: built-in players mixed into the draw from a snapshot directory, name
        -> share of episodes (``{"zero": 0.1}``: one episode in ten against a motionless body);
        default none, the paper's sampling. Used whenever the opponent is a snapshot directory
        (also one set later by a callback).
    :param opponent_mass_scale: scale in (0, 1] of the opponent's body masses and inertias, a
        handicap (a lighter body slides at a smaller push; not the paper's); default 1, the
        game itself. Raised towards 1 by a callback (``SelfPlayCallback(opponent_mass_start=)``).
        Takes effect at the next reset; the learner's body always keeps its own.
    :param game_kwargs: further keyword arguments of the game (``max_steps``,
        ``radius_range``...).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}  # per instance: the game's

    def __init__(
        self,
        game: str = "sumo-ants",
        opponent: Any = "random",
        delta: float = 0.5,
        seat: int | str = "random",
        role: str | None = None,
        alpha: float = 1.0,
        randomization: float = 1.0,
        render_mode: str | None = None,
        initial_opponent: str = "random",
        pool: list[str] | None = None,
        opponent_deterministic: bool = False,
        cache_size: int | None = None,
        fixed_opponents: dict[str, float] | None = None,
        opponent_mass_scale: float = 1.0,
        **game_kwargs: Any,
    ) -> None:
        self.game: TwoPlayerGame = make_game(
            game,
            parallel=False,
            randomization=randomization,
            render_mode=render_mode,
            **game_kwargs,
        )
        self.render_mode = render_mode
        self.metadata = {**type(self).metadata, "render_fps": self.game.metadata["render_fps"]}
        self._seat_choice = self._resolve_seat(seat, role)
        self.seat = 0 if self._seat_choice == "random" else int(self._seat_choice)
        spaces_ok = self.game.observation_spaces[0] == self.game.observation_spaces[1]
        if self._seat_choice == "random" and not spaces_ok:
            raise ValueError(f"seat='random' needs a symmetric game; {game} is not")
        self.observation_space = self.game.observation_spaces[self.seat]
        self.action_space = self.game.action_spaces[self.seat]
        self.set_alpha(alpha)
        self.set_opponent_mass_scale(opponent_mass_scale)
        self.delta = delta
        self.initial_opponent = initial_opponent
        self.pool = validate_pool(pool)
        if not isinstance(opponent_deterministic, (bool, np.bool_)):
            raise TypeError(
                f"opponent_deterministic must be a bool, got {opponent_deterministic!r}"
            )
        self.opponent_deterministic = bool(opponent_deterministic)
        self.cache_size = None if cache_size is None else int(cache_size)
        self.fixed_opponents = validate_fixed_opponents(fixed_opponents)
        self._sampler: OpponentSampler | None = None
        self._fixed_opponent: Opponent | None = None
        self.opponent: Opponent | None = None
        self.set_opponent_source(opponent, delta=delta)
        self._opponent_obs: np.ndarray | None = None

    @property
    def observation_structure(self) -> dict[str, int]:
        """The learner's observation blocks, name -> size in order (as gymnasium's MuJoCo envs)."""
        return self.game.observation_structures[self.seat]

    # ----------------------------------------------------------- setters for callbacks
    def set_alpha(self, alpha: float) -> None:
        """Set the exploration-reward weight (takes effect at the next step)."""
        self.alpha = unit_interval(alpha, "alpha")

    def set_randomization(self, level: float) -> None:
        """Set the world randomization level (takes effect at the next reset)."""
        self.game.set_randomization(level)

    def set_opponent_mass_scale(self, scale: float) -> None:
        """Set the scale of the opponent's masses and inertias (takes effect at the next reset)."""
        self.opponent_mass_scale = positive_fraction(scale, "opponent_mass_scale")

    def set_fixed_opponents(self, shares: dict[str, float] | None) -> None:
        """Set the mix of built-in opponents drawn from a snapshot directory (see the
        ``fixed_opponents`` parameter of the class; takes effect at the next reset)."""
        self.fixed_opponents = validate_fixed_opponents(shares)
        if self._sampler is not None:
            self._sampler.set_fixed_opponents(self.fixed_opponents)

    def set_opponent_source(
        self, source: Any, delta: float | None = None, pool: list[str] | None = None
    ) -> None:
        """Choose who plays the other seat from the next reset on.

        :param source: see the ``opponent`` parameter of the class.
        :param delta: new sampling threshold (snapshot directories only).
        :param pool: new pool restriction (snapshot directories only).
        """
        if delta is not None:
            self.delta = unit_interval(delta, "delta")
        if pool is not None:
            self.pool = validate_pool(pool)
        opp_seat = 1 - self.seat
        obs_space = self.game.observation_spaces[opp_seat]
        act_space = self.game.action_spaces[opp_seat]
        if isinstance(source, (str, os.PathLike)) and os.path.isdir(source):
            self._sampler = OpponentSampler(
                source,
                delta=self.delta,
                initial_opponent=self.initial_opponent,
                cache_size=self.cache_size,
                observation_space=obs_space,
                action_space=act_space,
                names=self.pool,
                deterministic=self.opponent_deterministic,
                game=self.game.observation_tag,
                cache=shared_cache(self, self.cache_size, obs_space, act_space),
                fixed_opponents=self.fixed_opponents,
            )
            self._fixed_opponent = None
        else:
            if isinstance(source, (str, os.PathLike)) and os.path.isfile(source):
                self._check_snapshot_fits(read_info(source))
            self._fixed_opponent = make_opponent(
                source, obs_space, act_space, deterministic=self.opponent_deterministic
            )
            self._sampler = None
        self.opponent_source = source

    # ------------------------------------------------------------------ gymnasium API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if self._seat_choice == "random":
            self.seat = int(self.np_random.integers(2))
        self.game.set_mass_scale(self.seat, 1.0)
        self.game.set_mass_scale(1 - self.seat, self.opponent_mass_scale)
        game_seed = None if seed is None else int(self.np_random.integers(2**31))
        observations, _ = self.game.reset(seed=game_seed)
        if self._sampler is not None:
            self.opponent = self._sampler.sample(
                self.np_random, role=self.game.roles[1 - self.seat]
            )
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
            raise ValueError(
                f"action must have shape {self.action_space.shape}, got {action.shape}"
            )
        try:
            opponent_action = self.opponent.act(self._opponent_obs)
        except NonFiniteActionError:
            opponent_action = None
        if opponent_action is None or not np.isfinite(opponent_action).all():
            opponent_action = self._retire_opponent()
        actions = [action, opponent_action] if self.seat == 0 else [opponent_action, action]
        observations, terminated, truncated, infos = self.game.step(actions)
        info = dict(infos[self.seat])
        info["alpha"] = self.alpha
        info["opponent"] = self.opponent.name
        info["seat"] = self.seat
        reward = mix_rewards(self.alpha, info["reward_dense"], info["reward_sparse"])
        self._opponent_obs = observations[1 - self.seat]
        return observations[self.seat].copy(), float(reward), terminated, truncated, info

    def render(self):
        return self.game.render()

    def close(self) -> None:
        self.game.close()

    def snapshot_tags(self) -> dict[str, str | None]:
        """What a snapshot of the learner records about where it may play.

        :return: ``{"game": ..., "role": ...}``; the role is the learner's role, or ``None``
            in a symmetric game with ``seat="random"`` (the policy plays either seat)
        """
        role = None if self._seat_choice == "random" else self.game.roles[self.seat]
        return {"game": self.game.observation_tag, "role": role}

    # ------------------------------------------------------------------------ helpers
    def _check_snapshot_fits(self, info: SnapshotInfo) -> None:
        """Refuse a fixed snapshot opponent trained for another game or another role."""
        info.check_game(self.game.observation_tag, "this env plays")
        seats = (0, 1) if self._seat_choice == "random" else (1 - self.seat,)
        for seat in seats:
            if info.role is not None and info.role != self.game.roles[seat]:
                raise ValueError(
                    f"snapshot {info.path} was trained as {info.role}; here it "
                    f"would play the {self.game.roles[seat]} seat"
                )

    def _retire_opponent(self) -> np.ndarray:
        """Replace an opponent that played a NaN or infinite action for good (with a warning)
        by the initial opponent, which plays on in this episode; return its action."""
        assert self.opponent is not None
        snapshot = getattr(self.opponent, "snapshot", None)
        reason = f"opponent {self.opponent.name} played a non-finite action"
        if self._sampler is not None and snapshot is not None:
            self.opponent = self._sampler.retire(snapshot.info.path, reason)
        else:
            warnings.warn(
                f"SelfPlayEnv: {reason}; the initial opponent "
                f"{self.initial_opponent!r} plays instead from now on",
                stacklevel=3,
            )
            opp_seat = 1 - self.seat
            self.opponent = make_opponent(
                self.initial_opponent,
                self.game.observation_spaces[opp_seat],
                self.game.action_spaces[opp_seat],
            )
            if self._sampler is None:
                self._fixed_opponent = self.opponent
        self.opponent.reset()
        return self.opponent.act(self._opponent_obs)

    def _resolve_seat(self, seat: int | str, role: str | None) -> int | str:
        roles = self.game.roles
        if role is not None:
            if role not in roles:
                raise ValueError(
                    f"unknown role {role!r} for {self.game.name}; expected one of {list(roles)}"
                )
            return roles.index(role)
        if not self.game.symmetric:
            raise ValueError(
                f"{self.game.name} is asymmetric: choose the learner with "
                f"role= one of {list(roles)}"
            )
        if seat == "random" or (
            isinstance(seat, (int, np.integer))
            and int(seat) in (0, 1)
            and not isinstance(seat, bool)
        ):
            return seat if seat == "random" else int(seat)
        raise ValueError(f"unknown seat {seat!r}; expected 0, 1 or 'random'")
