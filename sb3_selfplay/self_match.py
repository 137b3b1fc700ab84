"""Self-matches: games in which the learner plays both seats, so one game step is two samples.

A self-play view (:class:`~sb3_selfplay.view.SelfPlayEnv`) spends a game step on one sample:
the other seat is a frozen opponent whose experience is thrown away. In a symmetric game where
both seats read the same numbers in mirrored states (Sumo with ``seat_symmetric_observation``;
the paper's agents are one file for both seats), one policy can act, and learn, in both seats
at once: a :class:`SelfMatch` is such a game, and its two :class:`SelfMatchSeat` envs are two
envs of a :class:`SelfMatchVecEnv`, which steps the game once with both seats' actions. The
opponent is then the learner as it is now (the paper's ``delta = 1``); the vec env's other
envs stay views whose opponents are drawn from the snapshot history, so a run mixes both.

Use::

    venv = self_match_vec_env("SumoAnts-v0", n_envs=8, self_match_envs=4,
                              env_kwargs={"opponent": "snapshots/", "seat": "random",
                                          "seat_symmetric_observation": True})
    model = PPO("MlpPolicy", venv)
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import gymnasium
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.monitor import Monitor

from .envs import TwoPlayerGame, make_game, mix_rewards, unit_interval
from .registration import ENV_IDS, NAMESPACE
from .vec import ThreadVecEnv, _innermost

__all__ = [
    "SELF",
    "SelfMatch",
    "SelfMatchSeat",
    "SelfMatchStart",
    "SelfMatchVecEnv",
    "self_match_vec_env",
]

#: ``info["opponent"]`` of a self-match's seats: the learner itself
SELF = "self"

#: view keyword arguments that choose or handicap an opponent: a self-match has none
_OPPONENT_KWARGS = frozenset(
    {
        "opponent",
        "delta",
        "seat",
        "initial_opponent",
        "pool",
        "opponent_deterministic",
        "cache_size",
        "fixed_opponents",
        "opponent_mass_scale",
    }
)


class SelfMatch:
    """One symmetric game whose two seats the learner plays; its :class:`SelfMatchSeat` envs
    share it, and a step is taken once both seats' actions are staged (:meth:`stage`).

    :param game: game name (see :data:`sb3_selfplay.envs.GAMES`); must be symmetric
    :param alpha: exploration-reward weight in [0, 1] (annealed by a callback)
    :param randomization: world randomization level in [0, 1]
    :param render_mode: ``None`` or ``"rgb_array"``
    :param game_kwargs: further keyword arguments of the game
    """

    def __init__(
        self,
        game: str = "sumo-ants",
        alpha: float = 1.0,
        randomization: float = 1.0,
        render_mode: str | None = None,
        **game_kwargs: Any,
    ) -> None:
        self.game: TwoPlayerGame = make_game(
            game,
            parallel=False,
            randomization=randomization,
            render_mode=render_mode,
            **game_kwargs,
        )
        if not self.game.symmetric:
            raise ValueError(
                f"a self-match needs a symmetric game (the learner plays both seats); {game} is not"
            )
        self.set_alpha(alpha)
        #: whether the seats play this match; until then each plays its own view (a seat built
        #: with one), and :meth:`start` asks them to end their episodes and come here
        self.started = True
        self.starting = False
        self._staged: list[np.ndarray] | None = None
        self._result: tuple[Any, bool, bool, Any] | None = None
        self._taken = [False, False]
        self._first_observations: tuple[np.ndarray, np.ndarray] | None = None

    def set_alpha(self, alpha: float) -> None:
        """Set the exploration-reward weight (takes effect at the next step)."""
        self.alpha = unit_interval(alpha, "alpha")

    def start(self) -> None:
        """Have the seats play this match from their next episode: their views' episodes end at
        the next step (truncated), then both seats reset into the match."""
        if not self.started:
            self.starting = True

    def reset(self, seed: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Start a new episode; return both seats' first observations."""
        if self.starting:
            self.started, self.starting = True, False
        observations, _ = self.game.reset(seed=seed)
        self._first_observations = observations
        self._staged, self._result, self._taken = None, None, [False, False]
        return observations

    def stage(self, action_0: np.ndarray, action_1: np.ndarray) -> None:
        """Give both seats' actions of the next step (then each seat's ``step`` reads its part)."""
        if self._first_observations is None:
            raise RuntimeError("reset the self-match (its seat 0) before stepping it")
        self._staged = [np.asarray(action_0), np.asarray(action_1)]
        self._result, self._taken = None, [False, False]

    def step_seat(self, seat: int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Seat ``seat``'s part of the staged step (the game steps at the first seat's call)."""
        if self._staged is None:
            raise RuntimeError(
                "a self-match seat steps only inside SelfMatchVecEnv, which stages both "
                "seats' actions first"
            )
        if self._taken[seat]:
            raise RuntimeError(f"seat {seat} already took this step; stage the next actions")
        if self._result is None:
            self._result = self.game.step(self._staged)
        observations, terminated, truncated, infos = self._result
        self._taken[seat] = True
        if all(self._taken):
            self._staged = None
        info = dict(infos[seat])
        info["alpha"] = self.alpha
        info["opponent"] = SELF
        info["seat"] = seat
        reward = mix_rewards(self.alpha, info["reward_dense"], info["reward_sparse"])
        return observations[seat].copy(), float(reward), terminated, truncated, info

    def first_observation(self, seat: int) -> np.ndarray:
        """Seat ``seat``'s observation at the latest reset."""
        if self._first_observations is None:
            raise RuntimeError("reset the self-match (its seat 0) before its seat 1")
        return self._first_observations[seat].copy()


class SelfMatchSeat(gymnasium.Env):
    """One seat of a :class:`SelfMatch`, as a gymnasium env of a :class:`SelfMatchVecEnv`.

    Seat 0's ``reset`` starts the match's episode, seat 1's returns its side of it; ``step``
    returns this seat's part of the step the vec env staged. The callbacks' setters of a view
    work here too: ``set_alpha`` and ``set_randomization`` set the match's, the opponent's
    setters (source, pool, built-in mix, mass handicap) change nothing in the match, for the
    opponent is the learner itself (a handicap would weaken the learner's own body).

    With a ``view``, the seat plays the view's games, a drawn opponent, until the match starts
    (:meth:`SelfMatch.start`; the view gets every setter as well): a run can begin with an
    opponent curriculum and turn to self-matches later.

    :param match: the shared match
    :param seat: 0 or 1
    :param view: a :class:`~sb3_selfplay.view.SelfPlayEnv` this seat plays until the match
        starts; ``None``: the match plays from the first episode
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(self, match: SelfMatch, seat: int, view: gymnasium.Env | None = None) -> None:
        if seat not in (0, 1) or isinstance(seat, bool):
            raise ValueError(f"seat must be 0 or 1, got {seat!r}")
        self.match = match
        self.seat = int(seat)
        self.view = view
        if view is not None:
            if view.observation_space != match.game.observation_spaces[seat]:
                raise ValueError("the view's observation space is not the match seat's")
            match.started = False
        #: whether this seat's current episode is the match's (else its view's)
        self.in_match = False
        self.observation_space = match.game.observation_spaces[seat]
        self.action_space = match.game.action_spaces[seat]
        self.render_mode = match.game.render_mode
        self.metadata = {**type(self).metadata, "render_fps": match.game.metadata["render_fps"]}

    @property
    def alpha(self) -> float:
        """The match's exploration-reward weight."""
        return self.match.alpha

    @property
    def observation_structure(self) -> dict[str, int]:
        """This seat's observation blocks, name -> size in order."""
        return self.match.game.observation_structures[self.seat]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        starts = self.match.starting if self.seat == 0 else self.match.started
        self.in_match = self.view is None or self.match.started or starts
        if not self.in_match:
            assert self.view is not None
            return self.view.reset(seed=seed, options=options)
        if self.seat == 0:
            game_seed = None if seed is None else int(self.np_random.integers(2**31))
            observation = self.match.reset(seed=game_seed)[0].copy()
        else:
            observation = self.match.first_observation(1)
        return observation, {"opponent": SELF, "seat": self.seat}

    def step(self, action: np.ndarray):
        if self.in_match:
            return self.match.step_seat(self.seat)
        assert self.view is not None
        obs, reward, terminated, truncated, info = self.view.step(action)
        # the match starts: this episode is cut here (truncated: PPO bootstraps its value)
        return obs, reward, terminated, truncated or self.match.starting, info

    def render(self):
        return self.match.game.render()

    def close(self) -> None:
        if self.seat == 0:
            self.match.game.close()
        if self.view is not None:
            self.view.close()

    def _view_call(self, method: str, *args: Any) -> None:
        if self.view is not None:
            getattr(self.view.unwrapped, method)(*args)

    # ------------------------------------------------------- the setters callbacks call
    def set_alpha(self, alpha: float) -> None:
        """Set the match's (and the view's) exploration-reward weight."""
        self.match.set_alpha(alpha)
        self._view_call("set_alpha", alpha)

    def set_randomization(self, level: float) -> None:
        """Set the match's (and the view's) world randomization level (at the next reset)."""
        self.match.game.set_randomization(level)
        self._view_call("set_randomization", level)

    def set_opponent_source(self, source: Any, delta: Any = None, pool: Any = None) -> None:
        """The view's; nothing in the match, whose opponent is the learner."""
        self._view_call("set_opponent_source", source, delta, pool)

    def set_fixed_opponents(self, shares: Any) -> None:
        """The view's; nothing in the match, which draws no opponent."""
        self._view_call("set_fixed_opponents", shares)

    def set_opponent_mass_scale(self, scale: float) -> None:
        """The view's; nothing in the match, where both bodies are the learner's own."""
        self._view_call("set_opponent_mass_scale", scale)

    def snapshot_tags(self) -> dict[str, str | None]:
        """What a snapshot of the learner records: the game, and no role (it plays either seat)."""
        return {"game": self.match.game.observation_tag, "role": None}


class SelfMatchVecEnv(ThreadVecEnv):
    """Self-play views and self-matches in one vec env, stepped in threads.

    Its first envs are those of ``env_fns`` (views, each stepped as ``DummyVecEnv`` steps it);
    then each of ``match_fns`` gives two envs, seat 0 then seat 1 of one :class:`SelfMatch`,
    stepped together: the game steps once with both actions, and both seats reset together at
    the episode's end. A thread steps whole views and whole matches.

    :param env_fns: functions that build the views (may be empty)
    :param match_fns: functions that build one match each and return its two seat envs
        (:class:`SelfMatchSeat`, possibly wrapped, e.g. in ``Monitor``)
    :param threads: number of threads; default: the process's usable cores
    """

    def __init__(
        self,
        env_fns: Sequence[Callable[[], gymnasium.Env]],
        match_fns: Sequence[Callable[[], tuple[gymnasium.Env, gymnasium.Env]]],
        threads: int | None = None,
    ) -> None:
        if not match_fns:
            raise ValueError("SelfMatchVecEnv needs at least one self-match (match_fns)")
        seats = [seat for make in match_fns for seat in make()]
        first = len(env_fns)
        super().__init__([*env_fns, *(lambda seat=seat: seat for seat in seats)], threads=threads)
        self._matches: dict[int, SelfMatch] = {}
        for offset in range(0, len(seats), 2):
            match_0 = self.envs[first + offset].get_wrapper_attr("match")
            match_1 = self.envs[first + offset + 1].get_wrapper_attr("match")
            if match_0 is not match_1:
                raise ValueError("each of match_fns must return the two seats of one match")
            self._matches[first + offset] = match_0
        units: list[tuple[int, ...]] = [(i,) for i in range(first)]
        units += [(i, i + 1) for i in self._matches]
        threads = min(self.threads, len(units))
        self._shares = [units[t::threads] for t in range(threads)]

    @property
    def self_match_envs(self) -> int:
        """How many of the envs are seats of self-matches."""
        return 2 * len(self._matches)

    def start_self_matches(self) -> None:
        """Turn seats that play views (built with ``view``) to their matches: their episodes
        end at the next step, truncated (:meth:`SelfMatch.start`)."""
        for match in self._matches.values():
            match.start()

    @property
    def self_matches_started(self) -> bool:
        """Whether every match has started (its seats play it from their next episode on)."""
        return all(m.started or m.starting for m in self._matches.values())

    def _step_share(self, units: Sequence[tuple[int, ...]]) -> None:  # type: ignore[override]
        super()._step_share([unit[0] for unit in units if len(unit) == 1])
        for unit in units:
            if len(unit) == 2:
                self._step_pair(*unit)

    def _step_pair(self, first: int, second: int) -> None:
        """Step a match's two seats: together in their match (both end at once), or apart in
        their own views; then reset the ended ones, seat 0 first (a match, also one that starts
        now, is reset by its seat 0)."""
        if self.envs[first].unwrapped.in_match:  # type: ignore[attr-defined]
            self._matches[first].stage(self.actions[first], self.actions[second])
        steps = {i: self.envs[i].step(self.actions[i]) for i in (first, second)}
        ended = [i for i, step in steps.items() if self._record(i, step)]
        for env_idx in ended:
            self._restart(env_idx, steps[env_idx][0])


def self_match_problem(env_id: str, n_envs: int, self_match_envs: int) -> str | None:
    """Why ``self_match_envs`` of a member's ``n_envs`` envs cannot be self-match seats in
    ``env_id``, or ``None`` when they can. One check for :func:`self_match_vec_env` (which
    raises ``ValueError`` with it) and the trainer's preset check (``TrainerError``, before the
    run folder is written).

    :param env_id: a registered id without the namespace (``SumoAnts-v0``)
    :param n_envs: the member's envs in all
    :param self_match_envs: how many of them would be self-match seats
    """
    if ENV_IDS[env_id].role is not None:
        return f"self_match_envs needs a symmetric game; {env_id} is one role of an asymmetric game"
    if self_match_envs < 2 or self_match_envs % 2 or self_match_envs > n_envs:
        return (
            f"self_match_envs must be even, at least 2 and at most n_envs ({n_envs}), "
            f"got {self_match_envs}"
        )
    return None


def self_match_vec_env(
    env_id: str,
    n_envs: int,
    self_match_envs: int,
    seed: int | None = None,
    env_kwargs: dict[str, Any] | None = None,
    wrapper_class: Callable[..., gymnasium.Env] | None = None,
    wrapper_kwargs: dict[str, Any] | None = None,
    threads: int | None = None,
    started: bool = True,
) -> SelfMatchVecEnv:
    """``make_vec_env`` for a run with self-matches: ``n_envs - self_match_envs`` views of
    ``env_id`` and ``self_match_envs // 2`` self-matches of its game, every env wrapped in
    ``wrapper_class`` then SB3's ``Monitor`` (as ``make_vec_env`` wraps them).

    :param env_id: a registered id of a symmetric game (``SumoAnts-v0``, with or without the
        ``sb3_selfplay/`` namespace)
    :param n_envs: envs in all
    :param self_match_envs: how many of them are self-match seats: even, 2 to ``n_envs``
    :param seed: seed of the first env; env ``i`` gets ``seed + i`` (as ``make_vec_env``)
    :param env_kwargs: the views' keyword arguments; the matches take the game's (everything
        but the opponent's)
    :param wrapper_class: a gymnasium wrapper for every env (e.g. :class:`~sb3_selfplay.vec.
        FailureRecorder`)
    :param wrapper_kwargs: its keyword arguments
    :param threads: threads that step the envs; default: the process's usable cores
    :param started: whether the matches play from the first episode; ``False``: each seat plays
        a view of ``env_kwargs`` until :meth:`SelfMatchVecEnv.start_self_matches`
        (:class:`SelfMatchStart` calls it after a number of timesteps)
    """
    short = env_id.split(":")[-1].removeprefix(NAMESPACE + "/")
    if short not in ENV_IDS:
        raise ValueError(f"unknown env id {env_id!r}; known: {', '.join(ENV_IDS)}")
    spec = ENV_IDS[short]
    for name, value in (("n_envs", n_envs), ("self_match_envs", self_match_envs)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise ValueError(f"{name} must be an integer, got {value!r}")
    problem = self_match_problem(short, n_envs, self_match_envs)
    if problem is not None:
        raise ValueError(problem)
    env_kwargs = dict(env_kwargs or {})
    match_kwargs = {k: v for k, v in env_kwargs.items() if k not in _OPPONENT_KWARGS}
    match_kwargs.setdefault("game", spec.game)

    def wrap(env: gymnasium.Env) -> gymnasium.Env:
        if wrapper_class is not None:
            env = wrapper_class(env, **(wrapper_kwargs or {}))
        return Monitor(env)

    def view_env() -> gymnasium.Env:
        return gymnasium.make(f"{NAMESPACE}/{short}", **env_kwargs)

    def make_view() -> gymnasium.Env:
        return wrap(view_env())

    def make_match() -> tuple[gymnasium.Env, gymnasium.Env]:
        match = SelfMatch(**match_kwargs)
        seats = [SelfMatchSeat(match, seat, None if started else view_env()) for seat in (0, 1)]
        return wrap(seats[0]), wrap(seats[1])

    venv = SelfMatchVecEnv(
        [make_view] * (n_envs - self_match_envs),
        [make_match] * (self_match_envs // 2),
        threads=threads,
    )
    venv.seed(seed)
    return venv


class SelfMatchStart(BaseCallback):
    """Start the self-matches of the model's :class:`SelfMatchVecEnv` (built with
    ``started=False``) once the model has trained ``timesteps``: until then their seats play
    views, e.g. through an opponent curriculum of the run's early timesteps.

    :param timesteps: the model's timesteps at which the matches start (0: at once)
    :param verbose: 1 prints when they start
    """

    def __init__(self, timesteps: int, verbose: int = 0) -> None:
        super().__init__(verbose)
        if isinstance(timesteps, bool) or not isinstance(timesteps, (int, np.integer)):
            raise ValueError(f"timesteps must be an integer >= 0, got {timesteps!r}")
        if timesteps < 0:
            raise ValueError(f"timesteps must be an integer >= 0, got {timesteps!r}")
        self.timesteps = int(timesteps)
        self.started = False

    def _vec_env(self) -> SelfMatchVecEnv:
        venv = _innermost(self.training_env)
        if not isinstance(venv, SelfMatchVecEnv):
            raise TypeError(
                f"SelfMatchStart needs a SelfMatchVecEnv under the model's env, got "
                f"{type(venv).__name__}"
            )
        return venv

    def _start_when_due(self) -> None:
        if not self.started and self.num_timesteps >= self.timesteps:
            self._vec_env().start_self_matches()
            self.started = True
            self.logger.record("selfplay/self_matches_started_at", self.num_timesteps)
            if self.verbose:
                print(f"SelfMatchStart: self-matches from {self.num_timesteps} timesteps")

    def _on_training_start(self) -> None:
        self._vec_env()  # the wrong env is named before the first rollout
        self._start_when_due()

    def _on_step(self) -> bool:
        self._start_when_due()
        return True
