"""Kick and Defend: a humanoid kicker shoots a ball at a goal a humanoid keeper defends."""

from __future__ import annotations

import numpy as np

from .bodies import HUMANOID
from .game import WIN_REWARD, GameResult, TwoPlayerGame
from .scene import Ball, GoalPosts, PhysicsOptions, Scene, build_scene

__all__ = ["KickAndDefendGame"]

BALL_SEAT = 2  # owner id of the ball's geom in contact checks


class KickAndDefendGame(TwoPlayerGame):
    """Kick and Defend: seat 0 ``kicker``, seat 1 ``keeper``; goal line at ``x = goal_x``
    between posts at ``y = ±half_width``.

    Ball crosses the goal line inside the posts: kicker +1000, keeper -1000. Keeper leaves its
    area (more than ``keeper_area`` in front of the goal line): keeper -1000, kicker 0, episode
    ends (a kicker win). Any other end (time limit, ball across the line wide of the posts,
    ball sent back towards the kicker faster than ``stop_speed`` horizontally): keeper +1000,
    plus 500 if it touched the ball, plus 500 if standing at the end; kicker -1000.
    Dense: kicker ``v_fwd + c + C_alive - ||x - b|| - |b_x - g|``; keeper
    ``c + C_alive + |b_x - g|`` with the positive alive bonus only inside its area.

    Observation (both roles, 384): own qpos without x, y; qvel, cinert, cvel, qfrc_actuator,
    clipped cfrc_ext; opponent xy relative to own and opponent qpos without x, y; ball xy
    relative to own and ball z; goal x minus ball x, and post y minus ball y for each post
    (``observation_structures`` names them).

    Episode End:
        Termination: the ball crosses the goal line (inside the posts: a goal; wide: the
        keeper holds), the keeper leaves its area, or the ball is sent back towards the kicker
        faster than ``stop_speed``. The time limit (``max_steps``, 500) also terminates: the
        keeper holds. A non-finite state terminates as a draw with ``info["unstable"]``.

    The time limit is a rule of the game, not a cut-off of the simulation: it ends the game
    with an outcome and pays the sparse rewards, so it is a terminal state of the game and is
    reported as ``terminated=True``; ``truncated`` is always ``False`` (bootstrapping past the
    end would value a game that is over).

    :param goal_x: x of the goal line.
    :param half_width: half the goal width.
    :param keeper_area: depth of the keeper's area in front of the goal line.
    :param stop_speed: speed of a ball moving back towards the kicker that ends the episode.
    :param kwargs: see :class:`~sb3_selfplay.envs.game.TwoPlayerGame`.
    """

    tracks_contacts = True
    roles = ("kicker", "keeper")
    name = "kick-and-defend"
    KICKER, KEEPER = 0, 1

    def __init__(
        self,
        goal_x: float = 4.0,
        half_width: float = 3.0,
        keeper_area: float = 3.0,
        stop_speed: float = 1.0,
        **kwargs,
    ) -> None:
        if not half_width > 0:
            raise ValueError(f"goal half_width must be > 0, got {half_width}")
        if not keeper_area > 0:
            raise ValueError(f"keeper_area must be > 0, got {keeper_area}")
        self.goal_x = float(goal_x)
        self.half_width = float(half_width)
        self.keeper_area = float(keeper_area)
        self.stop_speed = float(stop_speed)
        self.keeper_touched_ball = False
        super().__init__(**kwargs)

    def _build_scene(self) -> Scene:
        arena = GoalPosts(goal_x=self.goal_x, half_width=self.half_width)
        return build_scene(arena, (HUMANOID, HUMANOID), PhysicsOptions(), ball=Ball())

    @property
    def ball_position(self) -> np.ndarray:
        return self.data.qpos[self.scene.ball_qpos][:3]

    @property
    def ball_velocity(self) -> np.ndarray:
        return self.data.qvel[self.scene.ball_qvel][:3]

    def _place(self) -> None:
        kicker_x = self.uniform(-3.5, -0.5)
        keeper_x = self.uniform(1.6, 3.5)
        for seat, x in ((self.KICKER, kicker_x), (self.KEEPER, keeper_x)):
            yaw = 0.0 if seat == self.KICKER else np.pi
            self._place_agent(seat, x, self.uniform(-2.0, 2.0), HUMANOID.start_z, yaw)
        start = self.scene.ball_qpos.start
        self.data.qpos[start : start + 3] = (self.uniform(-2.0, 1.0), self.uniform(-4.0, 4.0), 0.35)

    def _on_reset(self) -> None:
        self.keeper_touched_ball = False

    def _after_substep(self) -> None:
        if not self.keeper_touched_ball and self.touching(self.KEEPER, BALL_SEAT):
            self.keeper_touched_ball = True

    def _observe(self, seat: int) -> np.ndarray:
        me, other = self.agents[seat], self.agents[1 - seat]
        data = self.data
        my_xy = me.torso_xy(data)
        other_qpos = other.qpos(data)
        ball = self.ball_position
        return np.concatenate(
            me.own_blocks(data, drop_xy=True)
            + [
                other_qpos[:2] - my_xy,
                other_qpos[2:],
                ball[:2] - my_xy,
                ball[2:3],
                [self.goal_x - ball[0], self.half_width - ball[1], -self.half_width - ball[1]],
            ]
        )

    def _observation_structure(self, seat: int) -> dict[str, int]:
        me, other = self.agents[seat], self.agents[1 - seat]
        return {
            **me.own_structure(drop_xy=True),
            "opponent_relative_xy": 2,
            "opponent_qpos": other.nq - 2,
            "ball_relative_xy": 2,
            "ball_z": 1,
            "goal_minus_ball_x": 1,
            "posts_minus_ball_y": 2,
        }

    def keeper_in_area(self) -> bool:
        return bool(
            self.goal_x - self.agents[self.KEEPER].torso_xy(self.data)[0] <= self.keeper_area
        )

    def _dense_terms(self, seat: int, action: np.ndarray) -> dict[str, float]:
        ball_to_goal = abs(float(self.ball_position[0]) - self.goal_x)
        if seat == self.KICKER:
            terms = self.body_terms(seat, action, direction=1.0)
            xy = self.agents[seat].torso_xy(self.data)
            terms["reward_ball_distance"] = -float(np.linalg.norm(xy - self.ball_position[:2]))
            terms["reward_ball_goal"] = -ball_to_goal
        else:
            terms = self.body_terms(seat, action)
            if not self.keeper_in_area():
                terms["reward_survive"] = min(terms["reward_survive"], 0.0)
            terms["reward_ball_goal"] = ball_to_goal
        return terms

    def _keeper_holds(self, reason: str) -> GameResult:
        keeper = WIN_REWARD
        if self.keeper_touched_ball:
            keeper += WIN_REWARD / 2
        if self.agents[self.KEEPER].torso_z(self.data) >= HUMANOID.healthy_z:
            keeper += WIN_REWARD / 2
        return GameResult(("loss", "win"), (-WIN_REWARD, keeper), reason)

    def _judge(self) -> GameResult | None:
        ball = self.ball_position
        if ball[0] > self.goal_x:
            if abs(ball[1]) <= self.half_width:
                return GameResult(("win", "loss"), (WIN_REWARD, -WIN_REWARD), "goal")
            return self._keeper_holds("ball wide")
        if not self.keeper_in_area():
            return GameResult(("win", "loss"), (0.0, -WIN_REWARD), "keeper left its area")
        velocity = self.ball_velocity
        # horizontal speed: a ball still dropping onto the field at reset is not "sent back"
        if velocity[0] < 0 and np.hypot(velocity[0], velocity[1]) > self.stop_speed:
            return self._keeper_holds("ball stopped")
        return None

    def _time_up(self) -> GameResult:
        return self._keeper_holds("time limit")
