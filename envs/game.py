"""The two-player base game: reset and step both seats, judge outcomes, render.

A game returns, for each seat, its observation and an ``info`` dict holding the named dense
reward terms, ``reward_dense`` and ``reward_sparse`` (nonzero on the last step only) and, on the
last step, ``outcome`` (``"win"``, ``"loss"`` or ``"draw"``). The caller (the single-agent view,
or :class:`~sb3_selfplay.envs.parallel.ParallelGame`) mixes the two with :func:`mix_rewards`.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import gymnasium
import mujoco
import numpy as np
from gymnasium import spaces

from ._checks import non_negative, positive_fraction, unit_interval
from .bodies import AgentIndex
from .scene import Scene

__all__ = ["SYMMETRIC_ROLES", "GameResult", "TwoPlayerGame", "mix_rewards", "yaw_quat"]

SEATS = (0, 1)
WIN_REWARD = 1000.0
#: the roles of a symmetric game, where either seat plays the same part
SYMMETRIC_ROLES = ("agent0", "agent1")
#: MuJoCo's own limit of a sane state value (``mjMAXVAL``; ``mju_isBad``)
_MAX_STATE_VALUE = 1e10
#: warnings MuJoCo raises (and then resets ``MjData``) when the state goes bad inside ``mj_step``:
#: BADQPOS, BADQVEL, BADQACC, consecutive in ``mjtWarning``
_BAD_STATE_WARNINGS = slice(
    int(mujoco.mjtWarning.mjWARN_BADQPOS), int(mujoco.mjtWarning.mjWARN_BADQACC) + 1
)


def mix_rewards(alpha: float, dense: float, sparse: float) -> float:
    """The reward a learner gets: ``alpha * dense + (1 - alpha) * sparse`` (paper section 3).

    :param alpha: weight of the dense exploration reward, in [0, 1] (annealed from 1 to 0).
    :param dense: the dense exploration reward of the step (``info["reward_dense"]``).
    :param sparse: the sparse competition reward (``info["reward_sparse"]``, last step only).
    """
    return alpha * dense + (1.0 - alpha) * sparse


_mujoco_logger = logging.getLogger("sb3_selfplay.envs.mujoco")


def _log_mujoco_warning(message: str) -> None:
    """MuJoCo's warning handler: log the warning. MuJoCo's default prints it and appends it to
    ``MUJOCO_LOG.TXT`` in the working directory, a file the user never asked for."""
    _mujoco_logger.warning("MuJoCo: %s", message)


if mujoco.get_mju_user_warning() is None:  # leave a handler the application installed alone
    mujoco.set_mju_user_warning(_log_mujoco_warning)


def yaw_quat(yaw: float) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation by ``yaw`` radians about z."""
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


@dataclass(frozen=True)
class GameResult:
    """How an episode ended: per-seat outcome and sparse reward, and why."""

    outcomes: tuple[str, str]
    sparse: tuple[float, float]
    reason: str


class TwoPlayerGame:
    """Base class of the four games. Subclasses build a scene and define the rules.

    :param max_steps: episode length limit in agent steps.
    :param frame_skip: ``mj_step`` calls per agent step.
    :param randomization: level in [0, 1]: 0 fixes the world at the middle of every range,
        1 uses the full ranges (paper 5.4.1). Takes effect at the next reset.
    :param reset_noise_scale: half-width of the uniform qpos noise and std of the normal qvel
        noise at reset (scaled by ``randomization``, or by ``reset_noise_floor`` where larger).
    :param reset_noise_floor: the least level in [0, 1] the reset noise is scaled by; default 0,
        the noise follows ``randomization``. With 1 the bodies start from noisy poses (their
        headings turned by up to ~0.2 rad) even in the fixed world of level 0, where the
        ranges stay at their middles: a policy cannot learn one open-loop run from one start.
    :param render_mode: ``None`` or ``"rgb_array"``.
    :param width: rendered image width.
    :param height: rendered image height.
    :param forward_reward_weight: weight of ``reward_forward`` (the velocity of the centre of
        mass towards the goal, where a game pays it); paper: 1.
    :param ctrl_cost_weight: weight of ``||a||^2`` in ``reward_ctrl``; default the paper's,
        0.5 ant, 0.1 humanoid.
    :param contact_cost_weight: weight of ``||F||^2`` (``cfrc_ext`` of the agent's bodies clipped
        to [-1, 1]) in ``reward_contact``; default the paper's, 5e-4 ant, 5e-7 humanoid.
    :param contact_cost_max: cap of the contact cost; default the paper's, none (``inf``) ant,
        10 humanoid.
    :param healthy_reward: ``reward_survive`` (the paper's ``C_alive``) is ``+healthy_reward``
        while the torso stands (``z >= healthy_z``) and ``-healthy_reward`` otherwise; default
        the paper's, 1 ant, 5 humanoid.
    :param healthy_z: the torso height at or above which ``reward_survive`` counts the body as
        standing; default the body's, ``0.28`` ant, ``1.0`` humanoid (Sumo measures it above
        the ring's surface). It shapes the reward only: the games' rules (who has fallen) keep
        their own heights.

    The dense terms each step are in every seat's ``info`` under gymnasium's names
    (``reward_forward``, ``reward_ctrl``, ``reward_contact``, ``reward_survive``, then the game's
    own terms), with their sum as ``reward_dense``. ``metadata["render_fps"]`` is ``1 / dt``
    (real time), as in gymnasium's MuJoCo envs; ``observation_structures[seat]`` names the
    blocks of that seat's observation, in order, with their sizes.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}  # per instance: 1 / dt
    #: names of the two seats' roles; symmetric games use :data:`SYMMETRIC_ROLES`
    roles: tuple[str, str] = SYMMETRIC_ROLES
    #: whether the seats are interchangeable (derived from ``roles``; readable on the class)
    symmetric: ClassVar[bool] = True
    name: str = "game"
    #: call :meth:`_after_substep` after every ``mj_step`` (contacts can be brief)
    tracks_contacts: bool = False

    def __init__(
        self,
        *,
        max_steps: int = 500,
        frame_skip: int = 5,
        randomization: float = 1.0,
        reset_noise_scale: float = 0.1,
        reset_noise_floor: float = 0.0,
        render_mode: str | None = None,
        width: int = 640,
        height: int = 480,
        forward_reward_weight: float = 1.0,
        ctrl_cost_weight: float | None = None,
        contact_cost_weight: float | None = None,
        contact_cost_max: float | None = None,
        healthy_reward: float | None = None,
        healthy_z: float | None = None,
    ) -> None:
        if int(max_steps) < 1:
            raise ValueError(f"max_steps must be >= 1, got {max_steps}")
        if int(frame_skip) < 1:
            raise ValueError(f"frame_skip must be >= 1, got {frame_skip}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if reset_noise_scale < 0:
            raise ValueError(f"reset_noise_scale must be >= 0, got {reset_noise_scale}")
        self.max_steps = int(max_steps)
        self.frame_skip = int(frame_skip)
        self.reset_noise_scale = float(reset_noise_scale)
        self.reset_noise_floor = unit_interval(reset_noise_floor, "reset_noise_floor")
        self.render_mode = render_mode
        self.width, self.height = int(width), int(height)
        self.set_randomization(randomization)
        self.scene: Scene = self._build_scene()
        self.model: mujoco.MjModel = self.scene.model
        self.data: mujoco.MjData = self.scene.data
        self.agents: tuple[AgentIndex, AgentIndex] = self.scene.agents
        self.dt = self.model.opt.timestep * self.frame_skip
        # the bodies' masses and inertias as built, the base of set_mass_scale
        self._built_mass = self.model.body_mass.copy()
        self._built_inertia = self.model.body_inertia.copy()
        self.mass_scales = [1.0, 1.0]
        self.metadata = {**type(self).metadata, "render_fps": int(np.round(1.0 / self.dt))}
        body = self.agents[0].body  # both seats have the same kind of body in every game
        self.forward_reward_weight = non_negative(forward_reward_weight, "forward_reward_weight")
        self.ctrl_cost_weight = non_negative(
            body.ctrl_cost_weight if ctrl_cost_weight is None else ctrl_cost_weight,
            "ctrl_cost_weight",
        )
        self.contact_cost_weight = non_negative(
            body.contact_cost_weight if contact_cost_weight is None else contact_cost_weight,
            "contact_cost_weight",
        )
        self.contact_cost_max = non_negative(
            body.contact_cost_max if contact_cost_max is None else contact_cost_max,
            "contact_cost_max",
            allow_inf=True,
        )
        self.healthy_reward = non_negative(
            body.healthy_reward if healthy_reward is None else healthy_reward, "healthy_reward"
        )
        self.healthy_z = non_negative(
            body.healthy_z if healthy_z is None else healthy_z, "healthy_z"
        )
        self.np_random = np.random.default_rng()
        self.steps = 0
        self._renderer: mujoco.Renderer | None = None
        self._ctrl_index = [_maybe_slice(agent.actuator_ids) for agent in self.agents]
        bounds = [agent.body.action_bound for agent in self.agents]
        self.action_spaces = tuple(
            spaces.Box(-b, b, shape=(agent.action_dim,), dtype=np.float32)
            for b, agent in zip(bounds, self.agents, strict=True)
        )
        # hot-path copies of the spaces' bounds (float64, as the clipped actions)
        self._action_bounds = [
            (space.low.astype(np.float64), space.high.astype(np.float64))
            for space in self.action_spaces
        ]
        self._touch_pairs: dict[tuple[int, int], frozenset[tuple[int, int]]] = {}
        # Observations need a valid state: build them once from the initial pose.
        self._reset_state()
        self._post_step()
        sizes = [len(self._observe(seat)) for seat in SEATS]
        self.observation_spaces = tuple(
            spaces.Box(-np.inf, np.inf, shape=(size,), dtype=np.float64) for size in sizes
        )
        #: per seat: observation block name -> size, in the observation's order (SPEC §2)
        self.observation_structures: tuple[dict[str, int], dict[str, int]] = tuple(
            self._observation_structure(seat) for seat in SEATS
        )  # type: ignore[assignment]
        for seat, structure in zip(SEATS, self.observation_structures, strict=True):
            if sum(structure.values()) != sizes[seat]:
                raise RuntimeError(
                    f"{self.name}: observation_structure of seat {seat} sums to "
                    f"{sum(structure.values())}, the observation has {sizes[seat]}"
                )

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        cls.symmetric = tuple(cls.roles) == SYMMETRIC_ROLES

    # ----------------------------------------------------------------- subclass interface
    def _build_scene(self) -> Scene:
        raise NotImplementedError

    def _place(self) -> None:
        """Set ``data.qpos`` / ``data.qvel`` for a new episode (before noise)."""
        raise NotImplementedError

    def _observe(self, seat: int) -> np.ndarray:
        raise NotImplementedError

    def _observation_structure(self, seat: int) -> dict[str, int]:
        """Names and sizes of the blocks :meth:`_observe` concatenates, in order."""
        raise NotImplementedError

    def _dense_terms(self, seat: int, action: np.ndarray) -> dict[str, float]:
        """Named dense terms of ``seat`` after a step; their sum is ``reward_dense``."""
        raise NotImplementedError

    def _judge(self) -> GameResult | None:
        """The result if the episode ends now by a rule of the game, else None."""
        raise NotImplementedError

    def _time_up(self) -> GameResult:
        return GameResult(("draw", "draw"), (-WIN_REWARD, -WIN_REWARD), "time limit")

    def _on_reset(self) -> None:
        """Per-episode bookkeeping of a subclass (contact flags...)."""

    def _after_substep(self) -> None:
        """Bookkeeping after every ``mj_step`` (contact flags), if ``tracks_contacts``."""

    # ----------------------------------------------------------------------- public API
    def set_randomization(self, level: float) -> None:
        """Set the randomization level in [0, 1]; it takes effect at the next reset."""
        self.randomization = unit_interval(level, "randomization")

    def set_mass_scale(self, seat: int, scale: float) -> None:
        """Scale one agent's body masses and inertias, relative to the game as built.

        A lighter body presses less on its feet, so a smaller push slides it: a handicap for
        curricula (1, the default, is the game itself; not the paper's). Takes effect at the
        next step; ``mass_scales[seat]`` holds the current scale.

        :param seat: 0 or 1.
        :param scale: in (0, 1].
        :raises ValueError: for another seat or scale.
        """
        if seat not in SEATS:
            raise ValueError(f"seat must be 0 or 1, got {seat!r}")
        value = positive_fraction(scale, "mass scale")
        if value == self.mass_scales[seat]:
            return
        bodies = self.agents[seat].body_ids
        self.model.body_mass[bodies] = self._built_mass[bodies] * value
        self.model.body_inertia[bodies] = self._built_inertia[bodies] * value
        self.mass_scales[seat] = value

    def uniform(self, low: float, high: float) -> float:
        """Draw from ``U(low, high)`` narrowed around its middle by the randomization level."""
        mid, half = (low + high) / 2.0, (high - low) / 2.0 * self.randomization
        if half == 0.0:
            return mid
        return float(self.np_random.uniform(mid - half, mid + half))

    def reset(
        self, seed: int | None = None
    ) -> tuple[tuple[np.ndarray, np.ndarray], tuple[dict, dict]]:
        """Start a new episode. Returns both observations and both infos."""
        if seed is not None:
            self.np_random = np.random.default_rng(seed)
        self._reset_state()
        self._on_reset()
        self._post_step()
        return (self._observe(0), self._observe(1)), ({}, {})

    def step(
        self, actions: Sequence[np.ndarray]
    ) -> tuple[tuple[np.ndarray, np.ndarray], bool, bool, tuple[dict, dict]]:
        """Advance both seats by one agent step.

        Actions are clipped into the action bounds. A NaN or infinite action, or a simulation
        that goes unstable, ends the episode as a draw with zero rewards, ``info["unstable"]``
        ``True`` and ``info["end_reason"]`` saying why (zero observations are returned).

        :param actions: one action per seat.
        :return: ``(observations, terminated, truncated, infos)``; rewards are in the infos.
        """
        if len(actions) != 2:
            raise ValueError(f"step expects 2 actions, one per seat, got {len(actions)}")
        data, model = self.data, self.model
        clipped = []
        for seat, action in enumerate(actions):
            action = np.asarray(action, dtype=np.float64)
            low, high = self._action_bounds[seat]
            if action.shape != low.shape:
                raise ValueError(
                    f"{self.name}: action of seat {seat} ({self.roles[seat]}) must have shape "
                    f"{low.shape}, got {action.shape}"
                )
            if not np.isfinite(action).all():
                # clipping keeps NaN, and MuJoCo would then step a broken state
                self.steps += 1
                return self._unstable(f"non-finite action of seat {seat} ({self.roles[seat]})")
            # maximum/minimum: np.clip's result without its Python overhead
            action = np.minimum(np.maximum(action, low), high)
            clipped.append(action)
            data.ctrl[self._ctrl_index[seat]] = action
        self.steps += 1
        if self._bad_state():  # set from outside: caught before MuJoCo prints a warning
            return self._unstable()
        self._com_before = [agent.com(data).copy() for agent in self.agents]
        if self.tracks_contacts:
            for _ in range(self.frame_skip):
                mujoco.mj_step(model, data)
                self._after_substep()
        else:
            mujoco.mj_step(model, data, self.frame_skip)
        if self._bad_state() or data.warning.number[_BAD_STATE_WARNINGS].any():
            # MuJoCo resets MjData itself when the state goes bad inside mj_step: the warning
            # counters tell it happened
            return self._unstable()
        self._post_step()
        infos: tuple[dict, dict] = ({}, {})
        for seat in SEATS:
            terms = self._dense_terms(seat, clipped[seat])
            infos[seat].update(terms)
            infos[seat]["reward_dense"] = float(sum(terms.values()))
            infos[seat]["reward_sparse"] = 0.0
        result = self._judge()
        if result is None and self.steps >= self.max_steps:
            result = self._time_up()
        if result is not None:
            for seat in SEATS:
                infos[seat]["reward_sparse"] = float(result.sparse[seat])
                infos[seat]["outcome"] = result.outcomes[seat]
                infos[seat]["end_reason"] = result.reason
        observations = (self._observe(0), self._observe(1))
        return observations, result is not None, False, infos

    @property
    def observation_tag(self) -> str:
        """The game as a snapshot trained in it records it: the name, with a suffix where a
        game keyword changes how the world is read but not the observation's size (Sumo's
        ``seat_symmetric_observation``), so that such a snapshot is refused elsewhere."""
        return self.name

    def render(self) -> np.ndarray | None:
        """An RGB image of both agents and the arena (``render_mode="rgb_array"``)."""
        if self.render_mode is None:
            gymnasium.logger.warn("render() called with render_mode=None; pass 'rgb_array'")
            return None
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, height=self.height, width=self.width)
            self._camera = mujoco.MjvCamera()
            self._camera.lookat[:] = [0.0, 0.0, 0.6]
            self._camera.distance = 9.0
            self._camera.elevation = -25.0
            self._camera.azimuth = 90.0
        self._renderer.update_scene(self.data, camera=self._camera)
        return self._renderer.render().copy()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # -------------------------------------------------------------------------- helpers
    def _reset_state(self) -> None:
        mujoco.mj_resetData(self.model, self.data)
        self.steps = 0
        self._place()
        scale = self.reset_noise_scale * max(self.randomization, self.reset_noise_floor)
        if scale > 0:
            for agent in self.agents:
                qs, vs = agent.qpos_slice, agent.dof_slice
                self.data.qpos[qs] += self.np_random.uniform(-scale, scale, size=agent.nq)
                self.data.qvel[vs] += scale * self.np_random.standard_normal(agent.nv)
                quat = self.data.qpos[qs.start + 3 : qs.start + 7]
                quat /= np.linalg.norm(quat)
        mujoco.mj_forward(self.model, self.data)
        self._com_before = [agent.com(self.data).copy() for agent in self.agents]

    def _bad_state(self) -> bool:
        """Whether ``qpos``/``qvel`` hold a NaN, an infinity or a value MuJoCo deems huge."""
        data = self.data
        return not (
            np.abs(data.qpos).max() <= _MAX_STATE_VALUE
            and np.abs(data.qvel).max() <= _MAX_STATE_VALUE
        )

    def _place_agent(self, seat: int, x: float, y: float, z: float, yaw: float) -> None:
        start = self.agents[seat].qpos_slice.start
        self.data.qpos[start : start + 3] = (x, y, z)
        self.data.qpos[start + 3 : start + 7] = yaw_quat(yaw)

    def _post_step(self) -> None:
        # cfrc_ext is only filled by this call; the released agents observe it. Other derived
        # quantities stay as mj_step left them, as in the simulator the agents were trained on.
        mujoco.mj_rnePostConstraint(self.model, self.data)

    def _unstable(
        self, reason: str = "unstable simulation"
    ) -> tuple[tuple[np.ndarray, np.ndarray], bool, bool, tuple[dict, dict]]:
        infos = tuple(
            {
                "reward_dense": 0.0,
                "reward_sparse": 0.0,
                "outcome": "draw",
                "unstable": True,
                "end_reason": reason,
            }
            for _ in SEATS
        )
        observations = tuple(np.zeros(space.shape) for space in self.observation_spaces)
        return observations, True, False, infos  # type: ignore[return-value]

    def body_terms(
        self, seat: int, action: np.ndarray, direction: float | None = None
    ) -> dict[str, float]:
        """The body's own exploration terms (paper appendix): ``c = -ctrl - contact`` as
        ``reward_ctrl`` and ``reward_contact``, ``C_alive`` as ``reward_survive`` and, when a
        ``direction`` (+1 or -1 along x) is given, ``reward_forward``: the velocity of the
        centre of mass along it."""
        agent = self.agents[seat]
        action = np.asarray(action).ravel()
        force = agent.clipped_cfrc_ext(self.data)
        terms = {
            "reward_ctrl": -(self.ctrl_cost_weight * float(np.dot(action, action))),
            "reward_contact": -min(
                self.contact_cost_weight * float(np.dot(force, force)), self.contact_cost_max
            ),
            "reward_survive": self.survive_reward(agent.torso_z(self.data)),
        }
        if direction is not None:
            dx = agent.com(self.data)[0] - self._com_before[seat][0]
            velocity = float(direction * dx / self.dt)
            terms = {"reward_forward": self.forward_reward_weight * velocity, **terms}
        return terms

    def survive_reward(self, height: float) -> float:
        """``C_alive`` of a torso at ``height``: ``+healthy_reward`` standing, else negative."""
        standing = height >= self.healthy_z
        return self.healthy_reward if standing else -self.healthy_reward

    def touching(self, a: int, b: int) -> bool:
        """Whether any geom owned by ``a`` touches one owned by ``b`` (0, 1 seats; 2 ball).

        Every contact MuJoCo lists (within the geoms' margin) is an active constraint that
        transmits force, so each one counts as a touch.
        """
        if self.data.ncon == 0:
            return False
        pairs = self._touch_pairs.get((a, b))
        if pairs is None:  # the (geom1, geom2) pairs between a and b, both orders, built once
            owner = self.scene.geom_owner
            pairs = frozenset(
                (int(i), int(j))
                for i in np.flatnonzero(owner == a)
                for j in np.flatnonzero(owner == b)
            )
            pairs |= frozenset((j, i) for i, j in pairs)
            self._touch_pairs[(a, b)] = self._touch_pairs[(b, a)] = pairs
        contact = self.data.contact  # holds the ncon active contacts
        # plain Python sets: a few times faster than numpy fancy indexing at these sizes
        return not pairs.isdisjoint(map(tuple, contact.geom.tolist()))


def _maybe_slice(ids: np.ndarray) -> slice | np.ndarray:
    """``ids`` as a slice when they are consecutive (faster indexing), else unchanged."""
    if len(ids) and np.all(np.diff(ids) == 1):
        return slice(int(ids[0]), int(ids[-1]) + 1)
    return ids
