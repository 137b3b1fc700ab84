"""The half turn of a round arena: the world turned 180 degrees about its vertical axis.

Sumo's ring is round and its two seats start on opposite halves, so seat 1's game is seat 0's
turned by half a turn. :class:`HalfTurn` writes an observation as it would read in that turned
world: every horizontal world-frame vector (positions, linear velocities, forces, torques) has
its x and y negated, the rotation matrix its first two rows, and a root quaternion ``q`` is
multiplied by the half turn's quaternion. Angular velocities of a free joint are in the body's
own frame and joint coordinates are relative, so both stay as they are.

A quaternion and its negative are the same rotation, and the two quaternions of a half turn
square to -1, so the one map cannot be its own inverse: the agent's own quaternion is turned by
``(0, 0, 0, -1)`` and the opponent's by ``(0, 0, 0, 1)``. With seat 1 starting at seat 0's yaw
plus pi (:mod:`sumo`), both seats then read the same numbers in mirrored states, signs
included, at the start and (MuJoCo's integration being continuous) after it.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

__all__ = ["HalfTurn"]

#: per block name: offsets (within one repeat) of the entries the half turn negates, and the
#: length of one repeat (a body's 6 or 10 numbers; 0: the block is one repeat)
_NEGATED: dict[str, tuple[tuple[int, ...], int]] = {
    "qpos": ((0, 1), 0),
    "qvel": ((0, 1), 0),
    "opponent_qpos": ((0, 1), 0),
    "opponent_relative_xy": ((0, 1), 0),
    "torso_xmat": ((0, 1, 2, 3, 4, 5), 0),
    # spatial vectors (rotational, then translational), world-aligned, one per body
    "cfrc_ext": ((0, 1, 3, 4), 6),
    "cvel": ((0, 1, 3, 4), 6),
    # MuJoCo's cinert: inertia (xx, yy, zz, xy, xz, yz), mass x offset (3), mass
    "cinert": ((4, 5, 6, 7), 10),
    # the free joint's force on its translational dofs is world-frame, its torque body-frame
    "qfrc_actuator": ((0, 1), 0),
}
#: blocks a half turn leaves as they are: lengths, distances, counts, torso-frame vectors
_INVARIANT = frozenset(
    {
        "ring_radius",
        "ring_margin",
        "opponent_ring_margin",
        "steps_left",
        "opponent_in_torso_frame",
        "ring_center_in_torso_frame",
    }
)
#: per block name: index of the root quaternion's w, and whether it is the agent's own (turned
#: by (0, 0, 0, -1)) or the opponent's (turned by (0, 0, 0, 1))
_QUATERNIONS = {"qpos": (3, True), "opponent_qpos": (3, False)}


class HalfTurn:
    """An observation's half turn, as a permutation and signs: ``turned = obs[order] * signs``.

    :param structure: the observation's block names and sizes in order (a game's
        ``observation_structures[seat]``).
    :raises ValueError: a block this map does not know (it would not know how it turns).
    """

    def __init__(self, structure: Mapping[str, int]) -> None:
        size = sum(structure.values())
        order, signs = np.arange(size), np.ones(size)
        start = 0
        for name, length in structure.items():
            if name in _NEGATED:
                offsets, repeat = _NEGATED[name]
                repeat = repeat or length
                for base in range(start, start + length, repeat):
                    signs[[base + offset for offset in offsets]] = -1.0
            elif name not in _INVARIANT:
                raise ValueError(f"no half turn known for observation block {name!r}")
            if name in _QUATERNIONS:
                at, own = _QUATERNIONS[name]
                w, x, y, z = range(start + at, start + at + 4)
                # own: (w, x, y, z) -> (z, y, -x, -w); the opponent's: (-z, -y, x, w)
                order[[w, x, y, z]] = (z, y, x, w)
                signs[[w, x, y, z]] = (1.0, 1.0, -1.0, -1.0) if own else (-1.0, -1.0, 1.0, 1.0)
            start += length
        self.order, self.signs = order, signs

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        """The observation as it reads in the turned world."""
        return observation[..., self.order] * self.signs

    def undo(self, turned: np.ndarray) -> np.ndarray:
        """The observation a turned one came from (:meth:`__call__`'s inverse)."""
        observation = np.empty_like(turned, dtype=np.result_type(turned, self.signs))
        observation[..., self.order] = turned * self.signs
        return observation
