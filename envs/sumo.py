"""Sumo (ant and humanoid): push the other off the ring or make it fall."""

from __future__ import annotations

import math

import numpy as np

from ._checks import non_negative, unit_interval
from .bodies import BODIES
from .game import WIN_REWARD, GameResult, TwoPlayerGame
from .scene import PhysicsOptions, Ring, Scene, build_scene
from .symmetry import HalfTurn

__all__ = ["SumoGame"]

_RADIUS_RANGES = {"ant": (2.5, 4.5), "humanoid": (1.5, 3.5)}
_START_YAWS = {"ant": (np.pi, np.pi), "humanoid": (0.0, np.pi)}


def _start_distance(value: float, what: str, diameter: float, ring: str) -> float:
    """Check that a start distance is a number in ``(0, diameter)`` (both agents on the ring).

    :param ring: the ring's diameter in words, for the error message.
    :return: ``value`` as a float.
    :raises ValueError: naming ``what`` and ``ring``.
    """
    distance = non_negative(value, what)
    if not 0 < distance < diameter:
        raise ValueError(f"{what} must be > 0 and below {ring}, got {value!r}")
    return distance


class SumoGame(TwoPlayerGame):
    """Sumo on a round ring of radius ``R`` resampled every reset.

    An agent loses when its torso falls (``z <= 0.8`` ant, ``z <= 1.0`` humanoid) or leaves the
    ring (``||xy|| > R``): it gets ``-1000``; the other gets ``+1000`` and the win only if the two
    touched at least once (``require_contact``), else the episode is a draw and the other gets 0.
    Time limit: both ``-1000``, draw. Dense reward: ``c + C_alive - ||xy||``, with ``C_alive``
    judged on the torso height above the ring's surface.

    Observation: the body's blocks (SPEC §2), opponent qpos, opponent xy minus own xy, own torso
    ``xmat``, then ``[R, R - ||own xy||, R - ||opponent xy||, max_steps - steps]``, then, with
    ``egocentric_observation``, the other torso and the ring's centre in the torso's frame
    (``observation_structures`` names them).

    Episode End:
        Termination: an agent's torso falls (``z <= 0.8`` ant, ``z <= 1.0`` humanoid, world
        frame) or leaves the ring (``||xy|| > R``); both at once is a draw, both ``-1000``.
        The time limit (``max_steps``, 500) also terminates: a draw, both ``-1000``. A
        non-finite state terminates as a draw with ``info["unstable"]``.

    The time limit is a rule of the game, not a cut-off of the simulation: it ends the game
    with an outcome and pays the sparse rewards, so it is a terminal state of the game and is
    reported as ``terminated=True``; ``truncated`` is always ``False`` (bootstrapping past the
    end would value a game that is over).

    :param body: ``"ant"`` or ``"humanoid"``.
    :param radius_range: range of the ring radius (ant ``(2.5, 4.5)``, humanoid ``(1.5, 3.5)``).
    :param require_contact: a fall or ring-out only counts as a win after contact.
    :param drop_height: z of the torsos at the start (they drop onto the ring).
    :param iterations: PGS solver iterations.
    :param approach_reward_weight: weight of ``reward_approach``, the speed at which the two
        centres of mass close in (m/s); default 0, the paper's reward (the term is then left
        out of ``info``).
    :param push_reward_weight: weight of ``reward_push``, the speed of the opponent's centre
        of mass away from the ring's centre (m/s); default 0 (left out of ``info``).
    :param center_reward_weight: weight of ``reward_center``, minus the torso's distance from
        the ring's centre (m); default 1, the paper's (at 0 the term is paid as 0 and stays in
        ``info``).
    :param gap_cost_weight: weight of ``reward_gap``, minus the distance between the two
        centres of mass (m), as Run to Goal's ``-|x - g|``; default 0 (left out of ``info``).
    :param advance_reward_weight: weight of ``reward_advance``, the agent's own speed toward the
        other ant (m/s): its centre of mass's displacement over the step along the line to the
        other's, as Run to Goal's ``v_fwd`` along x; default 0 (left out of ``info``). Unlike
        ``reward_approach`` it keeps paying while the two move together, so it pays for driving
        into the other ant, not only for closing the gap.
    :param start_distance: distance between the two torsos at the start (m), on the ring's
        x axis, each ``start_distance / 2`` from the centre; must be below the smallest ring's
        diameter. Default ``None``: the paper's placement, each agent anywhere on its half at
        least ``0.3 + low / 2`` from the edge (narrowed by the randomization level). With a
        small ring the paper's rule starts the ants with their legs interlocked; this option
        keeps them apart, so that a small ring is a short push from a ring-out.
    :param practice_share: share of episodes in [0, 1] played as practice bouts: on a ring of
        ``practice_radius`` with the agents ``practice_start_distance`` apart, a short push from
        a ring-out (not the paper's; default 0, every bout the paper's). The observation holds
        the ring's radius, so a policy can tell the bouts apart. ``practice_bout`` says whether
        the current episode is one.
    :param practice_radius: the practice ring's radius (m), default 2.0 (the ant's smallest
        ring is 2.5).
    :param practice_start_distance: the agents' distance at a practice bout's start (m),
        default 1.8: two ants stand apart, where the paper's placement on a 2 m ring starts
        them interlocked and both fall out.
    :param egocentric_observation: append ``opponent_in_torso_frame`` and
        ``ring_center_in_torso_frame`` to the observation: the other torso and the ring's centre
        relative to the agent's torso, in the torso's own frame (3 coordinates each: the offset
        on the ground rotated by the transposed ``xmat``). Default ``False``: the paper's
        observation, which the released agents take. The paper's blocks hold the same facts
        in the world's frame (``opponent_relative_xy`` and ``torso_xmat``), so a policy must
        learn the rotation to steer; these hand it over (not the paper's).
    :param seat_symmetric_observation: seat 1 reads the game turned by half a turn about the
        ring's centre (:class:`~sb3_selfplay.envs.symmetry.HalfTurn`), and starts turned by pi
        from seat 0 (the ants: yaw 2 pi where the paper's has pi for both, the same pose by the
        ant's four-fold symmetry; the humanoids' starts are already half a turn apart). Both
        seats then read the same numbers in mirrored states, so one policy plays either seat
        and learns from both (not the paper's). Default ``False``: the paper's observation,
        which the released agents take. The observation's size does not change, so the game's
        :attr:`observation_tag` (``"sumo-ants:half-turn"``) is what its snapshots record, and
        games built without it refuse them (and the other way round).
    :param kwargs: see :class:`~sb3_selfplay.envs.game.TwoPlayerGame`.

    The four optional terms are not the paper's. ``reward_gap`` pays for staying close, as the
    paper's ``-||xy||`` pays for staying central (measured: with it PPO closed in on a
    motionless ant within 300k steps; in self-play with ``reward_approach`` alone it had not
    after 2M; ``benchmarks/sumo_probe.py``, docs/benchmarks.md). Against the paper's
    ``reward_center`` it pulls only where its weight is the larger: an agent beside an opponent
    standing ``d`` from the centre pays about ``center_reward_weight * d``, one at the centre
    ``gap_cost_weight * d``, so with both at 1 closing in on an opponent off the centre pays
    about nothing; ``center_reward_weight`` below 1 lets the gap term pull.
    ``reward_approach`` and ``reward_push`` are speeds, so over an episode each sums to a
    difference of potentials (the start gap minus the end gap, the opponent's end radius minus
    its start radius, over ``dt``): shaping of that form leaves the game's best policy unchanged
    (Ng et al., 1999) and pays nothing for drawing a game out. ``reward_advance`` is a speed
    along a line that moves with the other ant, so it is not of that form: as Run to Goal's
    ``v_fwd`` it pays for a gait, here one that drives into the other ant (the released agent
    meets it at about 1 m/s and keeps driving while touching; policies trained without it walk
    up and lean at a few cm/s).
    """

    tracks_contacts = True
    RING_HEIGHT = 0.5
    #: what ``seat_symmetric_observation`` appends to :attr:`observation_tag`
    HALF_TURN_TAG = ":half-turn"

    def __init__(
        self,
        body: str = "ant",
        radius_range: tuple[float, float] | None = None,
        require_contact: bool = True,
        drop_height: float = 2.5,
        iterations: int = 1000,
        approach_reward_weight: float = 0.0,
        push_reward_weight: float = 0.0,
        center_reward_weight: float = 1.0,
        gap_cost_weight: float = 0.0,
        advance_reward_weight: float = 0.0,
        start_distance: float | None = None,
        practice_share: float = 0.0,
        practice_radius: float = 2.0,
        practice_start_distance: float = 1.8,
        egocentric_observation: bool = False,
        seat_symmetric_observation: bool = False,
        **kwargs,
    ) -> None:
        if body not in BODIES:
            raise ValueError(f"unknown body {body!r}; expected one of {sorted(BODIES)}")
        self.body = BODIES[body]
        self.name = f"sumo-{body}s" if body == "ant" else "sumo-humans"
        low, high = radius_range if radius_range is not None else _RADIUS_RANGES[body]
        if not 0 < low <= high:
            raise ValueError(f"arena radius range must satisfy 0 < low <= high, got {(low, high)}")
        self.radius_range = (float(low), float(high))
        self.require_contact = bool(require_contact)
        self.drop_height = float(drop_height)
        self.iterations = int(iterations)
        self.approach_reward_weight = non_negative(approach_reward_weight, "approach_reward_weight")
        self.push_reward_weight = non_negative(push_reward_weight, "push_reward_weight")
        self.gap_cost_weight = non_negative(gap_cost_weight, "gap_cost_weight")
        self.center_reward_weight = non_negative(center_reward_weight, "center_reward_weight")
        self.advance_reward_weight = non_negative(advance_reward_weight, "advance_reward_weight")
        if start_distance is not None:
            start_distance = _start_distance(
                start_distance,
                "start_distance",
                2 * low,
                f"the smallest ring's diameter {2 * low:g} (radius_range {(low, high)})",
            )
        self.start_distance = start_distance
        self.practice_share = unit_interval(practice_share, "practice_share")
        self.practice_radius = non_negative(practice_radius, "practice_radius")
        self.practice_start_distance = non_negative(
            practice_start_distance, "practice_start_distance"
        )
        # the practice ring's geometry only matters, and is only checked, when bouts are on
        practice = self.practice_share > 0
        if practice:
            diameter = 2 * self.practice_radius
            _start_distance(
                practice_start_distance,
                "practice_start_distance",
                diameter,
                f"the practice ring's diameter {diameter:g}",
            )
        if practice and self.practice_radius > self.radius_range[1]:
            raise ValueError(
                f"practice_radius must be at most the largest ring's radius "
                f"{self.radius_range[1]:g}, got {practice_radius!r}"
            )
        if not isinstance(egocentric_observation, (bool, np.bool_)):
            raise TypeError(
                f"egocentric_observation must be True or False, got {egocentric_observation!r}"
            )
        self.egocentric_observation = bool(egocentric_observation)
        if not isinstance(seat_symmetric_observation, (bool, np.bool_)):
            raise TypeError(
                "seat_symmetric_observation must be True or False, got "
                f"{seat_symmetric_observation!r}"
            )
        self.seat_symmetric_observation = bool(seat_symmetric_observation)
        self._half_turn: HalfTurn | None = None
        self.practice_bout = False
        self.radius = (low + high) / 2.0
        self.contact_happened = False
        super().__init__(**kwargs)
        if self.seat_symmetric_observation:
            self._half_turn = HalfTurn(self.observation_structures[1])

    @property
    def observation_tag(self) -> str:
        return self.name + (self.HALF_TURN_TAG if self.seat_symmetric_observation else "")

    def _start_yaw(self, seat: int) -> float:
        yaw = _START_YAWS[self.body.name][0]
        if self.seat_symmetric_observation:
            # seat 0's plus pi exactly (2 pi, not 0, for the ants): the quaternion's sign matters
            return yaw + np.pi * seat
        return _START_YAWS[self.body.name][seat]

    def _build_scene(self) -> Scene:
        ring = Ring(radius=self.radius_range[1], height=self.RING_HEIGHT)
        return build_scene(
            ring, (self.body, self.body), PhysicsOptions(timestep=0.003, iterations=self.iterations)
        )

    def set_radius(self, radius: float) -> None:
        """Resize the ring now (normally drawn at reset)."""
        if not radius > 0:
            raise ValueError(f"arena radius must be > 0, got {radius}")
        self.radius = float(radius)
        Ring.set_radius(self.model, self.radius)

    def _place(self) -> None:
        # no draw unless practice bouts are on, so the paper's game keeps its random stream
        self.practice_bout = (
            self.practice_share > 0 and self.np_random.random() < self.practice_share
        )
        if self.practice_bout:
            self.set_radius(self.practice_radius)
            self._place_apart(self.practice_start_distance)
            return
        low, high = self.radius_range
        self.set_radius(self.uniform(low, high))
        if self.start_distance is not None:
            self._place_apart(self.start_distance)
            return
        radius, gap = self.radius, 0.3 + low / 2.0
        for seat, (x_low, x_high) in enumerate(((-radius + gap, -0.3), (0.3, radius - gap))):
            if x_low > x_high:  # a ring too small for both margins: start between them
                x_low = x_high = (x_low + x_high) / 2.0
            x = self.uniform(x_low, x_high)
            y_lim = np.sqrt(max(radius**2 - x**2, 0.0))
            y = self.uniform(-y_lim + gap, y_lim - gap) if y_lim > gap else 0.0
            self._place_agent(seat, x, y, self.drop_height, self._start_yaw(seat))

    def _place_apart(self, distance: float) -> None:
        for seat, x in enumerate((-distance / 2, distance / 2)):
            self._place_agent(seat, x, 0.0, self.drop_height, self._start_yaw(seat))

    def _on_reset(self) -> None:
        self.contact_happened = False

    def _after_substep(self) -> None:
        if not self.contact_happened and self.touching(0, 1):
            self.contact_happened = True

    def _observe(self, seat: int) -> np.ndarray:
        me, other = self.agents[seat], self.agents[1 - seat]
        data = self.data
        my_xy, other_xy = me.torso_xy(data), other.torso_xy(data)
        radius = self.radius
        xmat, offset = me.torso_xmat(data), other_xy - my_xy
        blocks = me.own_blocks(data) + [
            other.qpos(data),
            offset,
            xmat,
            [
                radius,
                radius - me.torso_radius(data),
                radius - other.torso_radius(data),
                self.max_steps - self.steps,
            ],
        ]
        if self.egocentric_observation:
            # world -> torso frame: the transpose of the torso's rotation, on the ground offset
            to_torso = xmat.reshape(3, 3)[:2].T
            blocks += [to_torso @ offset, to_torso @ -my_xy]
        observation = np.concatenate(blocks)
        if seat == 1 and self._half_turn is not None:
            return self._half_turn(observation)
        return observation

    def _observation_structure(self, seat: int) -> dict[str, int]:
        me, other = self.agents[seat], self.agents[1 - seat]
        structure = {
            **me.own_structure(),
            "opponent_qpos": other.nq,
            "opponent_relative_xy": 2,
            "torso_xmat": 9,
            "ring_radius": 1,
            "ring_margin": 1,
            "opponent_ring_margin": 1,
            "steps_left": 1,
        }
        if self.egocentric_observation:
            structure.update(opponent_in_torso_frame=3, ring_center_in_torso_frame=3)
        return structure

    def _dense_terms(self, seat: int, action: np.ndarray) -> dict[str, float]:
        terms = self.body_terms(seat, action)
        # standing is judged above the ring's surface, as in the released code
        height = self.agents[seat].torso_z(self.data) - self.RING_HEIGHT
        terms["reward_survive"] = self.survive_reward(height)
        terms["reward_center"] = -self.center_reward_weight * self.agents[seat].torso_radius(
            self.data
        )
        shaped = (
            self.approach_reward_weight,
            self.push_reward_weight,
            self.gap_cost_weight,
            self.advance_reward_weight,
        )
        if any(shaped):
            me, other = self.agents[seat], self.agents[1 - seat]
            my_xy, other_xy = me.com(self.data)[:2], other.com(self.data)[:2]
            my_before, other_before = self._com_before[seat][:2], self._com_before[1 - seat][:2]
            gap = math.hypot(*(other_xy - my_xy))
            if self.approach_reward_weight:
                closing = math.hypot(*(other_before - my_before)) - gap
                terms["reward_approach"] = self.approach_reward_weight * closing / self.dt
            if self.gap_cost_weight:
                terms["reward_gap"] = -self.gap_cost_weight * gap
            if self.push_reward_weight:
                outward = math.hypot(*other_xy) - math.hypot(*other_before)
                terms["reward_push"] = self.push_reward_weight * outward / self.dt
            if self.advance_reward_weight:
                line = other_before - my_before
                length = math.hypot(*line)
                toward = float(np.dot(my_xy - my_before, line)) / length if length > 0 else 0.0
                terms["reward_advance"] = self.advance_reward_weight * toward / self.dt
        return terms

    def lost(self, seat: int) -> bool:
        agent = self.agents[seat]
        fallen = agent.torso_z(self.data) <= self.body.sumo_fallen_z
        return fallen or agent.torso_radius(self.data) > self.radius

    def _judge(self) -> GameResult | None:
        lost = [self.lost(0), self.lost(1)]
        if not any(lost):
            return None
        if all(lost):
            return GameResult(("draw", "draw"), (-WIN_REWARD, -WIN_REWARD), "both out")
        loser = lost.index(True)
        sparse, outcomes = [0.0, 0.0], ["draw", "draw"]
        sparse[loser] = -WIN_REWARD
        if self.contact_happened or not self.require_contact:
            sparse[1 - loser] = WIN_REWARD
            outcomes[loser], outcomes[1 - loser] = "loss", "win"
        reason = f"agent{loser} out" + ("" if outcomes[loser] == "loss" else " without contact")
        return GameResult((outcomes[0], outcomes[1]), (sparse[0], sparse[1]), reason)
