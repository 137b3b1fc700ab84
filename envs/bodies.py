"""The two bodies of the paper, ant and humanoid, built from the assets gymnasium ships.

A :class:`BodyModel` knows how to load its asset as an ``MjSpec`` (with the fidelity fixes of
SPEC §2 applied), and, once a scene is compiled, an :class:`AgentIndex` locates one attached copy
of it in the model and reads its observation blocks and dense-reward terms from ``MjData``.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import gymnasium
import mujoco
import numpy as np

__all__ = ["ANT", "HUMANOID", "BODIES", "AgentIndex", "BodyModel", "asset_path"]


def asset_path(filename: str) -> str:
    """Path of one of gymnasium's bundled MuJoCo assets (read at run time, never copied)."""
    path = os.path.join(os.path.dirname(gymnasium.__file__), "envs", "mujoco", "assets", filename)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"gymnasium's MuJoCo asset {filename!r} not found at {path}")
    return path


@dataclass(frozen=True)
class BodyModel:
    """One kind of body and the constants of its exploration reward (paper appendix).

    :param name: ``"ant"`` or ``"humanoid"``.
    :param asset: file name of gymnasium's asset.
    :param action_bound: actions live in ``[-action_bound, action_bound]``.
    :param capsule_density: density used for the MuJoCo-1.31 capsule mass fix.
    :param start_z: height of the torso at the start of Run to Goal style games.
    :param healthy_z: torso height at or above which the body stands: ``C_alive`` (gymnasium's
        ``reward_survive``) is positive, and the games' "standing" rules hold.
    :param healthy_reward: the paper's magnitude of ``C_alive`` (``+healthy_reward`` standing,
        ``-healthy_reward`` not); the games' default for their ``healthy_reward`` kwarg.
    :param ctrl_cost_weight: the paper's weight of ``||a||^2`` in the control cost (default of
        the games' kwarg).
    :param contact_cost_weight: the paper's weight of ``||F||^2`` (clipped ``cfrc_ext``) in the
        impact cost (default of the games' kwarg).
    :param contact_cost_max: the paper's cap of the impact cost (default of the games' kwarg).
    :param sumo_fallen_z: Sumo: torso height (world frame, ring top at 0.5) at or below which the
        body has fallen.
    :param rich_observation: whether the observation includes ``cinert``, ``cvel`` and
        ``qfrc_actuator`` (humanoid) or only ``cfrc_ext`` (ant).
    """

    name: str
    asset: str
    action_bound: float
    capsule_density: float
    start_z: float
    healthy_z: float
    healthy_reward: float
    ctrl_cost_weight: float
    contact_cost_weight: float
    contact_cost_max: float
    sumo_fallen_z: float
    rich_observation: bool

    def load_spec(self, capsule_mass_fix: bool = True) -> mujoco.MjSpec:
        """Load the asset and apply the fidelity fixes of SPEC §2.

        - every geom collides with the other agent (``conaffinity=1``; the ant asset sets 0);
        - capsule masses as MuJoCo 1.31 computed them, ``density * pi r^2 (L + r)``, because the
          released agents were trained with those masses (they enter the observation via cinert).

        :param capsule_mass_fix: apply the capsule mass fix.
        """
        spec = mujoco.MjSpec.from_file(asset_path(self.asset))
        for geom in spec.geoms:
            geom.conaffinity = 1
            geom.contype = 1
            if capsule_mass_fix and geom.type == mujoco.mjtGeom.mjGEOM_CAPSULE:
                radius = float(geom.size[0])
                if np.isnan(geom.fromto[0]):
                    length = 2.0 * float(geom.size[1])
                else:
                    length = float(np.linalg.norm(geom.fromto[3:] - geom.fromto[:3]))
                geom.mass = self.capsule_density * np.pi * radius**2 * (length + radius)
        return spec


ANT = BodyModel(
    name="ant",
    asset="ant.xml",
    action_bound=1.0,
    capsule_density=5.0,
    start_z=0.75,
    healthy_z=0.28,
    healthy_reward=1.0,
    ctrl_cost_weight=0.5,
    contact_cost_weight=5e-4,
    contact_cost_max=float("inf"),
    sumo_fallen_z=0.8,
    rich_observation=False,
)

HUMANOID = BodyModel(
    name="humanoid",
    asset="humanoid.xml",
    action_bound=0.4,
    capsule_density=1000.0,
    start_z=1.4,
    healthy_z=1.0,
    healthy_reward=5.0,
    ctrl_cost_weight=0.1,
    contact_cost_weight=5e-7,
    contact_cost_max=10.0,
    sumo_fallen_z=1.0,
    rich_observation=True,
)

BODIES: dict[str, BodyModel] = {"ant": ANT, "humanoid": HUMANOID}


class AgentIndex:
    """Where one attached body lives in a compiled model, and readers of its state.

    An agent's bodies are the subtree of its root body in tree order (bodies left unnamed by
    ``attach`` are included, so selection is by tree, not by name prefix).

    :param model: the compiled scene.
    :param body: which kind of body this is.
    :param prefix: the attach prefix, e.g. ``"agent0/"``.
    """

    def __init__(self, model: mujoco.MjModel, body: BodyModel, prefix: str) -> None:
        self.body = body
        self.prefix = prefix
        self.root_body = model.body(prefix + "torso").id
        self.body_ids = np.flatnonzero(model.body_rootid == self.root_body)
        if self.body_ids[0] != self.root_body or np.any(np.diff(self.body_ids) != 1):
            raise RuntimeError(f"bodies of {prefix!r} are not one contiguous subtree")
        joints = np.flatnonzero(np.isin(model.jnt_bodyid, self.body_ids))
        qpos_adr = [
            np.arange(model.jnt_qposadr[j], model.jnt_qposadr[j] + _nq(model, j)) for j in joints
        ]
        dof_adr = [
            np.arange(model.jnt_dofadr[j], model.jnt_dofadr[j] + _nv(model, j)) for j in joints
        ]
        self.qpos_ids = np.concatenate(qpos_adr)
        self.dof_ids = np.concatenate(dof_adr)
        self.qpos_slice = _as_slice(self.qpos_ids, prefix)
        self.dof_slice = _as_slice(self.dof_ids, prefix)
        body_slice = _as_slice(self.body_ids, prefix)
        self.body_slice = body_slice
        trn_joint = model.actuator_trnid[:, 0]
        self.actuator_ids = np.flatnonzero(np.isin(trn_joint, joints))
        self.geom_ids = np.flatnonzero(np.isin(model.geom_bodyid, self.body_ids))
        self.action_dim = len(self.actuator_ids)
        self.nq = len(self.qpos_ids)
        self.nv = len(self.dof_ids)

    # --- state readers (views into MjData, copy before keeping) ---------------------------
    def qpos(self, data: mujoco.MjData) -> np.ndarray:
        return data.qpos[self.qpos_slice]

    def qvel(self, data: mujoco.MjData) -> np.ndarray:
        return data.qvel[self.dof_slice]

    def com(self, data: mujoco.MjData) -> np.ndarray:
        """Centre of mass of the whole agent (``subtree_com`` of its root body)."""
        return data.subtree_com[self.root_body]

    def torso_xy(self, data: mujoco.MjData) -> np.ndarray:
        return data.qpos[self.qpos_slice.start : self.qpos_slice.start + 2]

    def torso_z(self, data: mujoco.MjData) -> float:
        return float(data.qpos[self.qpos_slice.start + 2])

    def torso_radius(self, data: mujoco.MjData) -> float:
        """Distance of the torso from the z axis, ``||xy||``."""
        qpos, start = data.qpos, self.qpos_slice.start
        return math.hypot(qpos[start], qpos[start + 1])

    def torso_xmat(self, data: mujoco.MjData) -> np.ndarray:
        return data.xmat[self.root_body]

    def clipped_cfrc_ext(self, data: mujoco.MjData) -> np.ndarray:
        # maximum/minimum: same result as np.clip (NaN included) without its Python overhead
        force = np.maximum(data.cfrc_ext[self.body_slice].ravel(), -1.0)
        return np.minimum(force, 1.0, out=force)

    def own_blocks(self, data: mujoco.MjData, drop_xy: bool = False) -> list[np.ndarray]:
        """The agent's own observation blocks in the released agents' order (SPEC §2)."""
        qpos = self.qpos(data)
        blocks = [qpos[2:] if drop_xy else qpos, self.qvel(data)]
        if self.body.rich_observation:
            blocks += [
                data.cinert[self.body_slice].ravel(),
                data.cvel[self.body_slice].ravel(),
                data.qfrc_actuator[self.dof_slice],
            ]
        blocks.append(self.clipped_cfrc_ext(data))
        return blocks

    def own_structure(self, drop_xy: bool = False) -> dict[str, int]:
        """Names and sizes of :meth:`own_blocks`, in order (gymnasium's block names).

        :param drop_xy: the ``qpos`` block leaves out the root's x, y.
        """
        n_bodies = len(self.body_ids)
        structure = {"qpos": self.nq - (2 if drop_xy else 0), "qvel": self.nv}
        if self.body.rich_observation:
            structure.update(cinert=10 * n_bodies, cvel=6 * n_bodies, qfrc_actuator=self.nv)
        structure["cfrc_ext"] = 6 * n_bodies
        return structure


def _nq(model: mujoco.MjModel, joint: int) -> int:
    return {0: 7, 1: 4, 2: 1, 3: 1}[int(model.jnt_type[joint])]


def _nv(model: mujoco.MjModel, joint: int) -> int:
    return {0: 6, 1: 3, 2: 1, 3: 1}[int(model.jnt_type[joint])]


def _as_slice(ids: np.ndarray, prefix: str) -> slice:
    if len(ids) == 0 or np.any(np.diff(ids) != 1):
        raise RuntimeError(f"addresses of {prefix!r} are not contiguous")
    return slice(int(ids[0]), int(ids[-1]) + 1)
