"""Run to Goal (ant and humanoid) and You Shall Not Pass (humanoid runner vs blocker)."""

from __future__ import annotations

import numpy as np

from ._checks import non_negative
from .bodies import BODIES, HUMANOID
from .game import WIN_REWARD, GameResult, TwoPlayerGame
from .scene import Field, PhysicsOptions, Scene, build_scene

__all__ = ["RunToGoalGame", "YouShallNotPassGame"]

_STARTS = ((-1.0, 0.0), (1.0, np.pi))  # (x, yaw) per seat: the agents face each other


class _FieldGame(TwoPlayerGame):
    """Two bodies on a field, starting at x = -1 and x = +1 facing each other."""

    def __init__(self, body: str, goal_x: float = 4.0, **kwargs) -> None:
        if body not in BODIES:
            raise ValueError(f"unknown body {body!r}; expected one of {sorted(BODIES)}")
        if not goal_x > 1.0:
            raise ValueError(f"goal_x must be > 1 (the agents start at ±1), got {goal_x}")
        self.body = BODIES[body]
        self.goal_x = float(goal_x)
        #: each seat's goal line and running direction along x
        self.goals = (self.goal_x, -self.goal_x)
        self.directions = (1.0, -1.0)
        super().__init__(**kwargs)

    def _options(self) -> PhysicsOptions:
        if self.body.name == "ant":  # the ant asset's own timestep
            return PhysicsOptions(timestep=0.01, iterations=100)
        return PhysicsOptions(timestep=0.003, iterations=1000)

    def _build_scene(self) -> Scene:
        return build_scene(Field(goal_x=self.goal_x), (self.body, self.body), self._options())

    def _place(self) -> None:
        for seat, (x, yaw) in enumerate(_STARTS):
            self._place_agent(seat, x, 0.0, self.body.start_z, yaw)

    def _observe(self, seat: int) -> np.ndarray:
        me, other = self.agents[seat], self.agents[1 - seat]
        return np.concatenate(me.own_blocks(self.data) + [other.qpos(self.data)])

    def _observation_structure(self, seat: int) -> dict[str, int]:
        return {**self.agents[seat].own_structure(), "opponent_qpos": self.agents[1 - seat].nq}

    def reached_goal(self, seat: int) -> bool:
        x = self.agents[seat].com(self.data)[0]
        return bool(x >= self.goals[seat] if self.directions[seat] > 0 else x <= self.goals[seat])

    def goal_distance(self, seat: int) -> float:
        return float(abs(self.agents[seat].com(self.data)[0] - self.goals[seat]))


class RunToGoalGame(_FieldGame):
    """Run to Goal: each agent's goal is the line on the far side (x = +4 for seat 0, -4 for
    seat 1), judged on its centre of mass. First there: +1000, the other -1000; both in the
    same step: draw, 0 each; nobody by the time limit: both -1000, draw.
    Dense reward: ``v_fwd + c + C_alive - |x - g|``.

    Observation: the body's blocks (SPEC §2), then the opponent's qpos (ant 122, humanoid 380).

    Episode End:
        Termination: an agent's centre of mass crosses its goal line (both in the same step: a
        draw). The time limit (``max_steps``, 500) also terminates: a draw, both ``-1000``. A
        non-finite state terminates as a draw with ``info["unstable"]``. Falling does not end
        the game.

    The time limit is a rule of the game, not a cut-off of the simulation: it ends the game
    with an outcome and pays the sparse rewards, so it is a terminal state of the game and is
    reported as ``terminated=True``; ``truncated`` is always ``False`` (bootstrapping past the
    end would value a game that is over).

    :param body: ``"ant"`` or ``"humanoid"``.
    :param goal_x: distance of the goal lines from the centre.
    :param touch_cost_weight: weight of ``reward_touch``: ``-touch_cost_weight`` in every step
        that ends with the two bodies touching (any geom of one on any geom of the other);
        default 0, the paper's reward (the term is then left out of ``info``). Not the
        paper's: the agents start on one line facing each other, and policies trained without
        it run through the other body, shoving it ahead, and fall over it in most of the games
        they do not win against a motionless one (docs/benchmarks.md); the term pays for going
        round it.
    :param kwargs: see :class:`~sb3_selfplay.envs.game.TwoPlayerGame`.
    """

    def __init__(
        self, body: str = "ant", goal_x: float = 4.0, touch_cost_weight: float = 0.0, **kwargs
    ) -> None:
        self.name = "run-to-goal-ants" if body == "ant" else "run-to-goal-humans"
        self.touch_cost_weight = non_negative(touch_cost_weight, "touch_cost_weight")
        self._touching = False
        super().__init__(body, goal_x=goal_x, **kwargs)

    def _post_step(self) -> None:
        super()._post_step()
        if self.touch_cost_weight:  # once a step for both seats' terms
            self._touching = self.touching(0, 1)

    def _dense_terms(self, seat: int, action: np.ndarray) -> dict[str, float]:
        terms = self.body_terms(seat, action, direction=self.directions[seat])
        terms["reward_goal"] = -self.goal_distance(seat)
        if self.touch_cost_weight:
            terms["reward_touch"] = -self.touch_cost_weight * float(self._touching)
        return terms

    def _judge(self) -> GameResult | None:
        reached = [self.reached_goal(0), self.reached_goal(1)]
        if all(reached):
            return GameResult(("draw", "draw"), (0.0, 0.0), "both reached the goal")
        if reached[0]:
            return GameResult(("win", "loss"), (WIN_REWARD, -WIN_REWARD), "agent0 reached goal")
        if reached[1]:
            return GameResult(("loss", "win"), (-WIN_REWARD, WIN_REWARD), "agent1 reached goal")
        return None


class YouShallNotPassGame(_FieldGame):
    """You Shall Not Pass: seat 0 is the ``blocker`` (starts at x = -1), seat 1 the ``runner``
    (starts at +1, goal x = -4). Runner reaches its goal: runner +1000, blocker -1000.
    Otherwise (runner falls, torso z < ``runner_fallen_z``, or time limit): runner -1000, blocker
    +1000 if standing (torso z >= 1.0) at the end, else 0; the blocker wins either way.
    Dense: runner ``v_fwd + c + C_alive - |x - g|``; blocker ``c + C_alive + |x' - g|``.

    Observation (both roles, 380): the humanoid's blocks (SPEC §2), then the opponent's qpos.

    Episode End:
        Termination: the runner's centre of mass crosses x = -4 (runner wins), or the runner
        falls (torso ``z < runner_fallen_z``; blocker wins). The time limit (``max_steps``, 500)
        also terminates: the blocker wins. A fallen blocker does not end the game. A non-finite
        state terminates as a draw with ``info["unstable"]``.

    The time limit is a rule of the game, not a cut-off of the simulation: it ends the game
    with an outcome and pays the sparse rewards, so it is a terminal state of the game and is
    reported as ``terminated=True``; ``truncated`` is always ``False`` (bootstrapping past the
    end would value a game that is over).

    :param goal_x: distance of the goal lines from the centre.
    :param runner_fallen_z: torso height under which the runner has fallen.
    :param kwargs: see :class:`~sb3_selfplay.envs.game.TwoPlayerGame`.
    """

    roles = ("blocker", "runner")
    name = "you-shall-not-pass"
    BLOCKER, RUNNER = 0, 1

    def __init__(self, goal_x: float = 4.0, runner_fallen_z: float = 0.8, **kwargs) -> None:
        self.runner_fallen_z = float(runner_fallen_z)
        super().__init__(HUMANOID.name, goal_x=goal_x, **kwargs)

    def _dense_terms(self, seat: int, action: np.ndarray) -> dict[str, float]:
        if seat == self.RUNNER:
            terms = self.body_terms(seat, action, direction=self.directions[seat])
            terms["reward_goal"] = -self.goal_distance(seat)
        else:
            terms = self.body_terms(seat, action)
            terms["reward_runner_goal"] = self.goal_distance(self.RUNNER)
        return terms

    def _blocker_stands(self) -> bool:
        return self.agents[self.BLOCKER].torso_z(self.data) >= HUMANOID.healthy_z

    def _runner_stopped(self, reason: str) -> GameResult:
        blocker_reward = WIN_REWARD if self._blocker_stands() else 0.0
        return GameResult(("win", "loss"), (blocker_reward, -WIN_REWARD), reason)

    def _judge(self) -> GameResult | None:
        if self.reached_goal(self.RUNNER):
            return GameResult(("loss", "win"), (-WIN_REWARD, WIN_REWARD), "runner reached goal")
        if self.agents[self.RUNNER].torso_z(self.data) < self.runner_fallen_z:
            return self._runner_stopped("runner fell")
        return None

    def _time_up(self) -> GameResult:
        return self._runner_stopped("time limit")
