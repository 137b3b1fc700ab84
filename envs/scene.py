"""Scenes: an arena (written here) with two bodies attached under ``agent0/`` and ``agent1/``.

Arena pieces add their geoms to the parent ``MjSpec``; bodies are attached with
``MjFrame.attach_body``, never by merging XML strings. The physics options live on the parent
spec; each child spec is given the same options before it is attached, so MuJoCo reports no
attach conflicts.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np

from .bodies import AgentIndex, BodyModel

__all__ = ["Arena", "Ball", "Field", "GoalPosts", "PhysicsOptions", "Ring", "Scene", "build_scene"]

_GEOM = mujoco.mjtGeom


@dataclass(frozen=True)
class PhysicsOptions:
    """MuJoCo options of a scene (SPEC §2).

    :param timestep: integrator step in seconds.
    :param iterations: constraint solver iterations.
    :param integrator: ``"RK4"`` or ``"Euler"``.
    :param solver: ``"PGS"``, ``"CG"`` or ``"Newton"``.
    """

    timestep: float = 0.003
    iterations: int = 1000
    integrator: str = "RK4"
    solver: str = "PGS"

    def apply(self, spec: mujoco.MjSpec) -> None:
        spec.option.timestep = self.timestep
        spec.option.iterations = self.iterations
        spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{self.integrator}")
        spec.option.solver = getattr(mujoco.mjtSolver, f"mjSOL_{self.solver.upper()}")


class Arena:
    """Base arena: a floor, lights, a skybox. Subclasses add their own pieces in ``build``."""

    def build(self, spec: mujoco.MjSpec) -> None:
        spec.add_texture(
            name="skybox",
            type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
            builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
            rgb1=[0.4, 0.5, 0.6],
            rgb2=[0.0, 0.0, 0.0],
            width=100,
            height=100,
        )
        spec.add_texture(
            name="floor",
            type=mujoco.mjtTexture.mjTEXTURE_2D,
            builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
            rgb1=[0.2, 0.3, 0.4],
            rgb2=[0.1, 0.15, 0.2],
            width=300,
            height=300,
        )
        material = spec.add_material(name="floor", texrepeat=[8, 8], reflectance=0.1)
        material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "floor"
        world = spec.worldbody
        world.add_light(
            pos=[0, 0, 6],
            dir=[0, 0, -1],
            diffuse=[0.8, 0.8, 0.8],
            type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
        )
        world.add_geom(
            name="floor",
            type=_GEOM.mjGEOM_PLANE,
            size=[20, 20, 0.125],
            material="floor",
            condim=3,
            friction=[1, 0.1, 0.1],
        )


@dataclass
class Ring(Arena):
    """Sumo ring: a cylinder whose top is at ``height``; its radius is changed at reset.

    :param radius: initial radius (the geom is resized by :meth:`set_radius`).
    :param height: z of the ring's top surface.
    """

    radius: float = 3.0
    height: float = 0.5

    def build(self, spec: mujoco.MjSpec) -> None:
        super().build(spec)
        spec.worldbody.add_geom(
            name="arena",
            type=_GEOM.mjGEOM_CYLINDER,
            size=[self.radius, self.height / 2, 0],
            pos=[0, 0, self.height / 2],
            rgba=[0.75, 0.65, 0.5, 1],
            condim=3,
            friction=[1, 0.1, 0.1],
        )

    @staticmethod
    def set_radius(model: mujoco.MjModel, radius: float) -> None:
        """Resize the compiled ring, including its bounding volumes used by collision."""
        gid = model.geom("arena").id
        half_height = model.geom_size[gid, 1]
        model.geom_size[gid, 0] = radius
        model.geom_rbound[gid] = float(np.hypot(radius, half_height))
        model.geom_aabb[gid, 3:] = [radius, radius, half_height]
        # The world body's bounding volume (bvh_aabb) keeps the compiled, largest radius: a
        # box too large only costs a little culling, never a missed contact.


@dataclass
class Field(Arena):
    """Open field with visual lines at ``x = ±goal_x`` (no collision).

    :param goal_x: distance of each goal line from the centre.
    :param width: length of the drawn lines along y.
    """

    goal_x: float = 4.0
    width: float = 8.0

    def build(self, spec: mujoco.MjSpec) -> None:
        super().build(spec)
        for sign in (-1, 1):
            spec.worldbody.add_geom(
                name=f"goal_line_{'pos' if sign > 0 else 'neg'}",
                type=_GEOM.mjGEOM_BOX,
                size=[0.03, self.width / 2, 0.005],
                pos=[sign * self.goal_x, 0, 0.005],
                rgba=[1, 1, 1, 1],
                contype=0,
                conaffinity=0,
            )


@dataclass
class GoalPosts(Field):
    """Field with a goal at ``x = goal_x``: two visual posts at ``y = ±half_width``.

    :param half_width: half the goal's width.
    """

    half_width: float = 3.0

    def build(self, spec: mujoco.MjSpec) -> None:
        super().build(spec)
        for sign in (-1, 1):
            spec.worldbody.add_geom(
                name=f"post_{'left' if sign > 0 else 'right'}",
                type=_GEOM.mjGEOM_CYLINDER,
                size=[0.06, 0.6, 0],
                pos=[self.goal_x, sign * self.half_width, 0.6],
                rgba=[0.9, 0.9, 0.9, 1],
                contype=0,
                conaffinity=0,
            )
            spec.worldbody.add_geom(
                name=f"area_{'left' if sign > 0 else 'right'}",
                type=_GEOM.mjGEOM_BOX,
                size=[1.5, 0.02, 0.005],
                pos=[self.goal_x - 1.5, sign * self.half_width, 0.005],
                rgba=[1, 1, 0, 1],
                contype=0,
                conaffinity=0,
            )


@dataclass(frozen=True)
class Ball:
    """A free ball named ``ball``.

    :param radius: sphere radius.
    :param mass: ball mass.
    """

    radius: float = 0.15
    mass: float = 0.1

    def build(self, spec: mujoco.MjSpec) -> None:
        body = spec.worldbody.add_body(name="ball", pos=[0, 0, 0.35])
        # Contact as in the scene the released agents were trained in: MuJoCo's default
        # friction and condim, slight damping. A ball with rolling friction stops within ~1 m
        # and the released kickers score far less often (docs/fidelity.md, section 5).
        joint = body.add_freejoint(name="ball")
        joint.damping[0] = 0.001  # linear damping; the rest of MjsJoint.damping is unused
        body.add_geom(
            name="ball",
            type=_GEOM.mjGEOM_SPHERE,
            size=[self.radius, 0, 0],
            mass=self.mass,
            rgba=[0.9, 0.9, 0.2, 1],
            condim=3,
            friction=[1.0, 0.005, 0.0001],
        )


@dataclass
class Scene:
    """A compiled scene and the indices of both agents (and the ball, if any)."""

    model: mujoco.MjModel
    data: mujoco.MjData
    agents: tuple[AgentIndex, AgentIndex]
    ball_qpos: slice | None = None
    ball_qvel: slice | None = None
    ball_geom: int | None = None
    geom_owner: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))


_AGENT_COLOURS = ([0.85, 0.35, 0.25, 1.0], [0.25, 0.45, 0.85, 1.0])


def build_scene(
    arena: Arena,
    bodies: Sequence[BodyModel],
    options: PhysicsOptions,
    ball: Ball | None = None,
    capsule_mass_fix: bool = True,
) -> Scene:
    """Compose ``arena`` and two bodies (attached at the origin; reset places them).

    :param arena: the arena pieces.
    :param bodies: the two body kinds, seat 0 then seat 1.
    :param options: physics options, set on the parent spec.
    :param ball: optional ball.
    :param capsule_mass_fix: apply the MuJoCo 1.31 capsule mass fix to the bodies.
    """
    spec = mujoco.MjSpec()
    spec.modelname = "sb3_selfplay_scene"
    spec.compiler.degree = False
    options.apply(spec)
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960
    arena.build(spec)
    for seat, body in enumerate(bodies):
        child = body.load_spec(capsule_mass_fix=capsule_mass_fix)
        options.apply(child)  # same options on both sides: no attach conflict
        child.nkey = 0  # the asset reserves keyframes it never defines
        spec.nuser_geom = max(spec.nuser_geom, child.nuser_geom)
        for geom in child.geoms:
            geom.rgba = _AGENT_COLOURS[seat]
            geom.material = ""
        frame = spec.worldbody.add_frame(pos=[0, 0, body.start_z])
        frame.attach_body(child.body("torso"), f"agent{seat}/", "")
    if ball is not None:
        ball.build(spec)
    model = spec.compile()
    data = mujoco.MjData(model)
    agents = (AgentIndex(model, bodies[0], "agent0/"), AgentIndex(model, bodies[1], "agent1/"))
    owner = np.full(model.ngeom, -1, dtype=np.int64)
    for seat, agent in enumerate(agents):
        owner[agent.geom_ids] = seat
    scene = Scene(model=model, data=data, agents=agents, geom_owner=owner)
    if ball is not None:
        joint = model.joint("ball")
        scene.ball_qpos = slice(int(joint.qposadr[0]), int(joint.qposadr[0]) + 7)
        scene.ball_qvel = slice(int(joint.dofadr[0]), int(joint.dofadr[0]) + 6)
        scene.ball_geom = model.geom("ball").id
        owner[scene.ball_geom] = 2
    return scene
