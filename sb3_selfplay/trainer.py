"""The paper's training method end to end: pools of policies, both roles, resume after a crash.

Bansal et al. (2018) train every policy against frozen past versions of its opponents (section
5.2), in a pool of several policies (5.4.2: "in each rollout for a particular policy one of the
other policies is selected at random as the opponent (in symmetric games, the same policy can
also be an opponent)"). :class:`SelfPlayTrainer` does this on one machine:

* symmetric games (Sumo, Run to Goal): ``pool`` members ``m0, m1, ...``; each episode of a
  member draws a member uniformly (itself included), then a version of that member's history
  by ``delta``;
* asymmetric games (You Shall Not Pass, Kick and Defend): both roles train together, ``pool``
  members per role (``kicker0, ...`` and ``keeper0, ...``), each drawing from the other role's
  members; a snapshot records its role, so it only ever plays that seat.

Members train round-robin, one rollout per turn, in one process, or split over ``workers``
processes that share the run directory (each reads the others' snapshots as they appear).

The run directory::

    run.json                      what was trained: env, algo, pool, hyperparameters
    store/<member>/v*.safetensors the training store: only what training should face
    final/<member>/v*.safetensors the final policies, apart from the training store
    checkpoints/<member>/         state.json (the commit point) + params-*.pt + vecnorm-*.npz
    logs/<member>/progress.jsonl  SB3's logger, one JSON object per rollout (appended)

A checkpoint (written every ``checkpoint_every`` rollouts, at the end and on Ctrl-C) holds the
model with its optimizer state, the ``VecNormalize`` statistics, the timesteps and the RNG
states. It is loaded with ``torch.load(weights_only=True)`` and ``numpy.load`` without pickle,
so resuming runs no code from the directory. ``resume=True`` continues every member: snapshot
versions continue with no gap and no reuse, α and the randomization level continue from the
member's timesteps. Episodes that were running at a crash are lost.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import signal
import tempfile
import threading
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import KVWriter, Logger
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv

from .callbacks import SelfPlayCallback
from .envs import GAMES, SYMMETRIC_ROLES, make_game
from .presets import ALGOS, PRESET_KEYS, SEATS, algo_kwargs, preset
from .registration import ENV_IDS
from .sampling import validate_fixed_opponents
from .self_match import SelfMatchStart, self_match_problem, self_match_vec_env
from .store import SnapshotStore
from .vec import (
    WORKER_ERRORS,
    FailureRecorder,
    ThreadVecEnv,
    close_vec_env,
    normalize,
    worker_failure_message,
)

__all__ = [
    "Member",
    "MemberSpec",
    "SelfPlayTrainer",
    "TrainerError",
    "evaluate_members",
    "member_specs",
    "prepare_run",
    "train_in_workers",
]

_logger = logging.getLogger(__name__)

RUN_FILE = "run.json"
#: game keyword arguments that change what a seat observes: a run's snapshots only play a game
#: built with them as in training (the rest of its game kwargs shape the reward or the start)
OBSERVATION_KWARGS = ("egocentric_observation", "seat_symmetric_observation")
RUN_FORMAT = 1
STORE = "store"
FINAL = "final"
CHECKPOINTS = "checkpoints"
LOGS = "logs"
_NAMESPACE = "sb3_selfplay/"
#: the preset's ``vec_env`` values: envs in the learner's process (``thread``: stepped in
#: threads, vec.ThreadVecEnv) or a process each
_VEC_ENVS = {"dummy": DummyVecEnv, "thread": ThreadVecEnv, "subproc": SubprocVecEnv}


class TrainerError(ValueError):
    """Bad trainer input or run directory (the CLI prints it as one line, status 2)."""


# ------------------------------------------------------------------------------ members
@dataclass(frozen=True)
class MemberSpec:
    """One policy of the pool.

    :param name: its name in the store (``m0``, ``kicker1``, ...)
    :param env_id: the registered id it trains on (its role's id in asymmetric games)
    :param role: its role in an asymmetric game, ``None`` in a symmetric one
    :param opponents: the members its episodes draw opponents from
    """

    name: str
    env_id: str
    role: str | None
    opponents: tuple[str, ...]


def _short_id(env_id: str) -> str:
    short = env_id[len(_NAMESPACE) :] if env_id.startswith(_NAMESPACE) else env_id
    if short not in ENV_IDS:
        valid = ", ".join(_NAMESPACE + name for name in ENV_IDS)
        raise TrainerError(f"unknown env id {env_id!r}; valid ids: {valid}")
    return short


def member_specs(env_id: str, pool: int, seats: str = "shared") -> list[MemberSpec]:
    """The members of a run: ``pool`` per role, each with the members it plays against.

    :param env_id: a registered id; for an asymmetric game either role's id
    :param pool: members per role (the paper used 3)
    :param seats: in a symmetric game, ``"shared"``: members ``m0..`` play either seat and
        everyone plays everyone, itself included; ``"separate"``: ``pool`` members per seat
        (``agent0-0..``, ``agent1-0..``; the seats' roles), each playing the other seat's
        members, as the two roles of an asymmetric game
    :return: the members, in training order
    """
    if isinstance(pool, bool) or int(pool) != pool or int(pool) < 1:
        raise TrainerError(f"pool must be an integer >= 1 (members per role), got {pool!r}")
    if seats not in SEATS:
        raise TrainerError(f"seats must be one of {list(SEATS)}, got {seats!r}")
    pool = int(pool)
    game = ENV_IDS[_short_id(env_id)].game
    roles = [(short, spec.role) for short, spec in ENV_IDS.items() if spec.game == game]
    if len(roles) == 1 and seats == "separate":
        short = roles[0][0]
        by_seat = {role: tuple(f"{role}-{i}" for i in range(pool)) for role in SYMMETRIC_ROLES}
        return [
            MemberSpec(name, _NAMESPACE + short, role, by_seat[other])
            for role, other in zip(SYMMETRIC_ROLES, SYMMETRIC_ROLES[::-1], strict=True)
            for name in by_seat[role]
        ]
    if len(roles) == 1:  # symmetric: everyone plays everyone, itself included
        names = tuple(f"m{i}" for i in range(pool))
        return [MemberSpec(name, _NAMESPACE + roles[0][0], None, names) for name in names]
    by_role = {role: tuple(f"{role}{i}" for i in range(pool)) for _, role in roles}
    specs = []
    for short, role in roles:
        (other,) = [r for r in by_role if r != role]
        specs += [
            MemberSpec(name, _NAMESPACE + short, role, by_role[other]) for name in by_role[role]
        ]
    return specs


class JSONLinesOutput(KVWriter):
    """SB3 logger output: one JSON object per dump, appended (a resumed run keeps its log)."""

    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.file = open(path, "a", encoding="utf-8")  # noqa: SIM115 (closed by close())

    def write(
        self, key_values: dict[str, Any], key_excluded: dict[str, tuple[str, ...]], step: int = 0
    ) -> None:
        row = {"step": int(step)}
        for key, value in key_values.items():
            if isinstance(value, (int, float, np.integer, np.floating)):
                row[key] = float(value) if np.isfinite(value) else None
            elif isinstance(value, str):
                row[key] = value
        self.file.write(json.dumps(row) + "\n")
        self.file.flush()

    def close(self) -> None:
        self.file.close()


def _atomic_write(path: Path, write: Callable[[Path], None]) -> None:
    """Write ``path`` through a temporary file, fsync, rename: readers see old or new."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    write(tmp)
    with open(tmp, "rb+") as handle:
        os.fsync(handle.fileno())
    os.replace(tmp, path)


class Member:
    """One policy of the pool: its vec env, model, callbacks, logger and checkpoints.

    :param spec: who it is
    :param run_dir: the run directory
    :param algo: ``"ppo"`` or ``"recurrentppo"``
    :param hyperparams: the full preset (see :mod:`sb3_selfplay.presets`)
    :param seed: its seed
    :param game_kwargs: game keyword arguments (e.g. ``max_steps``)
    :param device: torch device
    :param tensorboard_log: also log to TensorBoard in this folder
    :param verbose: 1 prints every snapshot it saves
    """

    def __init__(
        self,
        spec: MemberSpec,
        run_dir: Path,
        algo: str,
        hyperparams: dict[str, Any],
        seed: int,
        game_kwargs: dict[str, Any],
        device: str = "cpu",
        tensorboard_log: str | None = None,
        verbose: int = 0,
    ) -> None:
        from sb3_contrib import RecurrentPPO
        from stable_baselines3 import PPO

        self.spec = spec
        self.name = spec.name
        self.role = spec.role
        self.run_dir = run_dir
        self.hyperparams = hyperparams
        store_dir = run_dir / STORE
        store_dir.mkdir(parents=True, exist_ok=True)
        # opponents come from the store from the first episode on (never the view's default)
        env_kwargs: dict[str, Any] = {
            "delta": hyperparams["delta"],
            "opponent": str(store_dir),
            "pool": list(spec.opponents),
            "fixed_opponents": hyperparams.get("fixed_opponents", {}),
            **hyperparams.get("game_kwargs", {}),
            **game_kwargs,
        }
        if spec.role is None:
            env_kwargs["seat"] = "random"  # every snapshot must be able to play either seat
        else:  # a seat of a symmetric game is chosen by its role; asymmetric ids carry theirs
            env_kwargs["role"] = spec.role
        vec_cls = _VEC_ENVS[hyperparams["vec_env"]]
        # a raising env writes its cause here, so a dead SubprocVecEnv worker is named
        self.failure_dir = tempfile.mkdtemp(prefix=f"sb3-selfplay-{spec.name}-")
        # .get: runs made before the key existed have no self-matches
        self_match_envs = int(hyperparams.get("self_match_envs", 0))
        self_match_start = int(hyperparams.get("self_match_start_timesteps", 0))
        venv: VecEnv
        if self_match_envs:
            venv = self_match_vec_env(
                spec.env_id,
                n_envs=int(hyperparams["n_envs"]),
                self_match_envs=self_match_envs,
                seed=seed,
                env_kwargs=env_kwargs,
                wrapper_class=FailureRecorder,
                wrapper_kwargs={"directory": self.failure_dir},
                threads=None if hyperparams["vec_env"] == "thread" else 1,
                started=not self_match_start,
            )
        else:
            venv = make_vec_env(
                "sb3_selfplay:" + spec.env_id,
                n_envs=int(hyperparams["n_envs"]),
                seed=seed,
                vec_env_cls=vec_cls,
                env_kwargs=env_kwargs,
                wrapper_class=FailureRecorder,
                wrapper_kwargs={"directory": self.failure_dir},
            )
        # .get: runs made before norm_epsilon existed used SB3's default
        self.venv = normalize(
            venv, hyperparams["gamma"], float(hyperparams.get("norm_epsilon", 1e-8))
        )
        cls, policy = (PPO, "MlpPolicy") if algo == "ppo" else (RecurrentPPO, "MlpLstmPolicy")
        self.model = cls(
            policy, self.venv, **algo_kwargs(hyperparams, algo), seed=seed, device=device, verbose=0
        )
        outputs: list[KVWriter] = [JSONLinesOutput(run_dir / LOGS / self.name / "progress.jsonl")]
        if tensorboard_log:
            from stable_baselines3.common.logger import TensorBoardOutputFormat

            outputs.append(TensorBoardOutputFormat(str(Path(tensorboard_log) / self.name)))
        self.model.set_logger(Logger(str(run_dir / LOGS / self.name), outputs))
        mix_start = hyperparams.get("fixed_opponents_start")
        self.callback = SelfPlayCallback(
            str(run_dir / STORE),
            snapshot_every=int(hyperparams["snapshot_every"]),
            anneal_timesteps=int(hyperparams["anneal_timesteps"]),
            # .get: runs made before these keys existed anneal from 1 to 0
            alpha_start=float(hyperparams.get("alpha_start", 1.0)),
            alpha_end=float(hyperparams.get("alpha_end", 0.0)),
            curriculum_timesteps=int(hyperparams["curriculum_timesteps"]) or None,
            # .get: runs made before the key existed raise the randomization from the start
            curriculum_delay_timesteps=int(hyperparams.get("curriculum_delay_timesteps", 0)),
            # .get: runs made before the key existed have no handicap; it rises over the
            # curriculum (the callback's default length)
            opponent_mass_start=float(hyperparams.get("opponent_mass_start", 1.0)),
            # .get: runs made before these keys existed keep fixed_opponents from the start
            fixed_opponents_start=mix_start,
            fixed_opponents_end=None if mix_start is None else hyperparams.get("fixed_opponents"),
            fixed_opponents_timesteps=hyperparams.get("fixed_opponents_timesteps"),
            fixed_opponents_delay_timesteps=int(
                hyperparams.get("fixed_opponents_delay_timesteps", 0)
            ),
            delta=hyperparams["delta"],
            name=self.name,
            pool=list(spec.opponents),
            set_opponents=False,
            # .get: runs made before these keys existed keep a constant rate
            learning_rate_final=hyperparams.get("learning_rate_final"),
            learning_rate_timesteps=hyperparams.get("learning_rate_timesteps"),
            verbose=verbose,
        )
        if self_match_start:  # the matches' seats play views until then
            self.callback.callbacks.append(SelfMatchStart(self_match_start, verbose=verbose))
        self.store = SnapshotStore(run_dir / STORE)
        self.rollouts_since_checkpoint = 0
        self._primed = False

    # ---- state
    @property
    def num_timesteps(self) -> int:
        """Timesteps this member has trained."""
        return int(self.model.num_timesteps)

    @property
    def rollout_size(self) -> int:
        """Timesteps of one rollout (``n_steps * n_envs``)."""
        return int(self.model.n_steps) * int(self.venv.num_envs)

    @property
    def latest_snapshot(self) -> Path | None:
        """The newest snapshot of this member in the training store."""
        version = self.store.latest_version(self.name)
        return None if version is None else self.store.path(self.name, version)

    def tags(self) -> dict[str, str | None]:
        """The game and role its snapshots record."""
        return dict(self.venv.env_method("snapshot_tags", indices=[0])[0])

    def save_initial_snapshot(self) -> None:
        """Put the untrained policy in the store, so opponents exist before anyone trains."""
        if self.store.latest_version(self.name) is None:
            self.store.save_model(self.model, name=self.name, **self.tags())

    # ---- training
    def train_rollouts(self, rollouts: int = 1) -> None:
        """Collect and learn from ``rollouts`` more rollouts."""
        if not self._primed:  # the first learn() resets the envs before any callback runs
            self.callback.prime(self.venv, self.num_timesteps)
            self._primed = True
        try:
            self.model.learn(
                rollouts * self.rollout_size,
                callback=self.callback,
                reset_num_timesteps=False,
                progress_bar=False,
            )
        except WORKER_ERRORS as exc:  # a SubprocVecEnv worker died: name its cause, no hang
            raise TrainerError(
                f"member {self.name}: {worker_failure_message(self.failure_dir, exc)}"
            ) from None
        self.rollouts_since_checkpoint += rollouts

    # ---- checkpoints
    @property
    def checkpoint_dir(self) -> Path:
        return self.run_dir / CHECKPOINTS / self.name

    def save_checkpoint(self) -> Path:
        """Write an atomic checkpoint; ``state.json`` is written last and names its files."""
        folder = self.checkpoint_dir
        folder.mkdir(parents=True, exist_ok=True)
        stamp = f"{self.num_timesteps:012d}"
        params = folder / f"params-{stamp}.pt"
        stats = folder / f"vecnorm-{stamp}.npz"
        _atomic_write(params, lambda tmp: torch.save(self.model.get_parameters(), tmp))
        obs_rms, ret_rms = self.venv.obs_rms, self.venv.ret_rms
        np_state = np.random.get_state()
        arrays = {
            "obs_mean": obs_rms.mean,
            "obs_var": obs_rms.var,
            "obs_count": [obs_rms.count],
            "ret_mean": [ret_rms.mean],
            "ret_var": [ret_rms.var],
            "ret_count": [ret_rms.count],
            "returns": self.venv.returns,
            "torch_rng": torch.get_rng_state().numpy(),
            "numpy_rng_keys": np_state[1],
            "numpy_rng_pos": [np_state[2]],
        }

        def write_npz(tmp: Path) -> None:
            with open(tmp, "wb") as handle:
                np.savez(handle, **{k: np.asarray(v) for k, v in arrays.items()})

        _atomic_write(stats, write_npz)
        state = {
            "member": self.name,
            "role": self.role,
            "env_id": self.spec.env_id,
            "num_timesteps": self.num_timesteps,
            "n_updates": int(self.model._n_updates),
            "rollouts": int(self.callback.snapshots.rollouts),
            "observation_shape": list(self.venv.observation_space.shape or ()),
            "action_shape": list(self.venv.action_space.shape or ()),
            "params": params.name,
            "vecnorm": stats.name,
            "saved": time.time(),
        }
        _atomic_write(
            folder / "state.json", lambda tmp: tmp.write_text(json.dumps(state, indent=1))
        )
        for old in folder.iterdir():  # what the new state.json no longer names
            if old.name not in (params.name, stats.name, "state.json") and not old.name.startswith(
                "."
            ):
                old.unlink(missing_ok=True)
        self.rollouts_since_checkpoint = 0
        return folder / "state.json"

    def has_checkpoint(self) -> bool:
        return (self.checkpoint_dir / "state.json").is_file()

    def load_checkpoint(self) -> None:
        """Continue from the checkpoint: weights, optimizer, statistics, counters, RNG."""
        folder = self.checkpoint_dir
        try:
            state = json.loads((folder / "state.json").read_text())
            shapes = (tuple(state["observation_shape"]), tuple(state["action_shape"]))
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise TrainerError(f"checkpoint {folder / 'state.json'} is unreadable: {exc}") from exc
        found = (
            tuple(self.venv.observation_space.shape or ()),
            tuple(self.venv.action_space.shape or ()),
        )
        if shapes != found:
            raise TrainerError(
                f"checkpoint {folder} was made for observation/action shapes {shapes}, but "
                f"{self.spec.env_id} has {found}; it belongs to another game or body"
            )
        try:
            params = torch.load(folder / state["params"], map_location="cpu", weights_only=True)
            self.model.set_parameters(params, exact_match=True, device=self.model.device)
            with np.load(folder / state["vecnorm"], allow_pickle=False) as data:
                self.venv.obs_rms.mean = data["obs_mean"].copy()
                self.venv.obs_rms.var = data["obs_var"].copy()
                self.venv.obs_rms.count = float(data["obs_count"][0])
                self.venv.ret_rms.mean = float(data["ret_mean"][0])
                self.venv.ret_rms.var = float(data["ret_var"][0])
                self.venv.ret_rms.count = float(data["ret_count"][0])
                torch.set_rng_state(torch.from_numpy(data["torch_rng"].copy()))
                np.random.set_state(
                    (
                        "MT19937",
                        data["numpy_rng_keys"].copy(),
                        int(data["numpy_rng_pos"][0]),
                        0,
                        0.0,
                    )
                )
        except (OSError, ValueError, KeyError, RuntimeError) as exc:
            raise TrainerError(f"checkpoint {folder} is corrupt: {exc}") from exc
        self.model.num_timesteps = int(state["num_timesteps"])
        self.model._n_updates = int(state["n_updates"])
        self.callback.snapshots.rollouts = int(state["rollouts"])

    def close(self) -> None:
        self.model.logger.close()
        close_vec_env(self.venv)
        shutil.rmtree(self.failure_dir, ignore_errors=True)


# ------------------------------------------------------------------------------ trainer
def _seats(config: dict[str, Any]) -> str:
    """How a run's symmetric seats are played (runs made before the key existed: shared)."""
    return str(config["hyperparams"].get("seats", "shared"))


def _is_number(value: Any) -> bool:
    """An int or float as JSON gives it (a bool or a numeric string is not)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _check_integer(values: dict[str, Any], key: str, minimum: int) -> None:
    """Refuse ``values[key]`` unless ``None`` or a whole number >= ``minimum`` (a bool, a string,
    a fraction or an infinity is refused)."""
    value = values[key]
    if value is None:
        return
    if not _is_number(value) or not float(value).is_integer() or value < minimum:
        raise TrainerError(f"{key} must be an integer >= {minimum}, got {value!r}")


def _resolve_hyperparams(
    env_id: str, algo: str, overrides: dict[str, Any] | None
) -> dict[str, Any]:
    values = preset(env_id, algo)
    for key, value in (overrides or {}).items():
        if key not in PRESET_KEYS:
            raise TrainerError(f"unknown hyperparameter {key!r}; known: {', '.join(PRESET_KEYS)}")
        if value is not None:
            values[key] = value
    if values["vec_env"] not in _VEC_ENVS:
        raise TrainerError(
            f"vec_env must be one of {', '.join(map(repr, _VEC_ENVS))}, got {values['vec_env']!r}"
        )
    rollout = int(values["n_steps"]) * int(values["n_envs"])
    if (overrides or {}).get("batch_size") is None:  # the preset's batch fits any rollout
        values["batch_size"] = min(int(values["batch_size"]), rollout)
    if int(values["batch_size"]) > rollout:
        raise TrainerError(
            f"batch_size {values['batch_size']} exceeds the rollout size "
            f"(n_steps {values['n_steps']} x n_envs {values['n_envs']} = {rollout})"
        )
    epsilon = values["norm_epsilon"]
    if not (_is_number(epsilon) and 0 < epsilon < float("inf")):
        raise TrainerError(f"norm_epsilon must be a finite number > 0, got {epsilon!r}")
    for key in ("target_kl", "learning_rate_final"):
        value = values[key]
        if value is not None and not (_is_number(value) and value > 0):
            raise TrainerError(f"{key} must be a number > 0 or None, got {value!r}")
    for key in ("alpha_start", "alpha_end"):
        value = values[key]
        if not (_is_number(value) and 0 <= value <= 1):
            raise TrainerError(f"{key} must be a number in [0, 1], got {value!r}")
    mass = values["opponent_mass_start"]
    if not (_is_number(mass) and 0 < mass <= 1):
        raise TrainerError(f"opponent_mass_start must be a number in (0, 1], got {mass!r}")
    if mass < 1 and not int(values["curriculum_timesteps"]):
        raise TrainerError(
            "opponent_mass_start below 1 rises to 1 over curriculum_timesteps, which is 0"
        )
    _check_integer(values, "curriculum_delay_timesteps", 0)
    if values["curriculum_delay_timesteps"] and not int(values["curriculum_timesteps"]):
        raise TrainerError(
            "curriculum_delay_timesteps delays the rise over curriculum_timesteps, which is 0"
        )
    final, decay = values["learning_rate_final"], values["learning_rate_timesteps"]
    if (final is None) != (decay is None):
        raise TrainerError(
            "learning_rate_final and learning_rate_timesteps go together: "
            f"got {final!r} and {decay!r}"
        )
    _check_integer(values, "learning_rate_timesteps", 1)
    if not isinstance(values["use_sde"], bool):
        raise TrainerError(f"use_sde must be true or false, got {values['use_sde']!r}")
    _check_integer(values, "sde_sample_freq", -1)
    if int(values["batch_size"]) < 2:
        raise TrainerError(f"batch_size must be >= 2, got {values['batch_size']}")
    _check_game_kwargs(env_id, values["game_kwargs"])
    _check_self_matches(env_id, values)
    try:
        values["fixed_opponents"] = validate_fixed_opponents(values["fixed_opponents"])
    except (TypeError, ValueError) as exc:
        raise TrainerError(str(exc)) from exc
    _check_opponent_schedule(values)
    return values


def _check_self_matches(env_id: str, values: dict[str, Any]) -> None:
    """Check ``self_match_envs``: even, at most ``n_envs``, and only where one policy plays both
    seats of a symmetric game with its envs in its own process."""
    _check_integer(values, "self_match_envs", 0)
    _check_integer(values, "self_match_start_timesteps", 0)
    count = int(values["self_match_envs"])
    if not count:
        if values["self_match_start_timesteps"]:
            raise TrainerError("self_match_start_timesteps delays self_match_envs, which is 0")
        return
    problem = self_match_problem(_short_id(env_id), int(values["n_envs"]), count)
    if problem is not None:
        raise TrainerError(problem)
    if values["seats"] != "shared":
        raise TrainerError(
            "self_match_envs needs one policy for both seats (seats 'shared'), "
            f"got seats {values['seats']!r}"
        )
    if values["vec_env"] == "subproc":
        raise TrainerError(
            "self_match_envs steps its games in the member's process: vec_env 'dummy' or "
            "'thread', not 'subproc'"
        )


def _check_opponent_schedule(values: dict[str, Any]) -> None:
    """Check the opponent curriculum's keys (``fixed_opponents_start`` and its lengths)."""
    _check_integer(values, "fixed_opponents_timesteps", 0)
    _check_integer(values, "fixed_opponents_delay_timesteps", 0)
    start = values["fixed_opponents_start"]
    length = values["fixed_opponents_timesteps"]
    delay = values["fixed_opponents_delay_timesteps"]
    if start is None:
        if length is not None or delay:
            raise TrainerError(
                "fixed_opponents_timesteps and fixed_opponents_delay_timesteps schedule "
                "fixed_opponents_start, which is not given"
            )
        return
    try:
        values["fixed_opponents_start"] = validate_fixed_opponents(start)
    except (TypeError, ValueError) as exc:
        raise TrainerError(f"fixed_opponents_start: {exc}") from exc
    if length is None:
        raise TrainerError(
            "fixed_opponents_start needs fixed_opponents_timesteps: the timesteps over which "
            "the mix moves to fixed_opponents"
        )


#: game keyword arguments the trainer sets itself, and why
_TRAINER_GAME_KWARGS = {
    "max_steps": "the trainer's own max_steps argument",
    "randomization": "the curriculum",
    "render_mode": "training does not render",
}


def _check_game_kwargs(env_id: str, game_kwargs: Any) -> None:
    """Refuse ``game_kwargs`` that the game would refuse, before any member is built."""
    if not isinstance(game_kwargs, dict) or not all(isinstance(k, str) for k in game_kwargs):
        raise TrainerError(f"game_kwargs must be a dict of keyword arguments, got {game_kwargs!r}")
    taken = sorted(set(game_kwargs) & set(_TRAINER_GAME_KWARGS))
    if taken:
        why = "; ".join(f"{key}: {_TRAINER_GAME_KWARGS[key]}" for key in taken)
        raise TrainerError(f"game_kwargs may not set {taken} ({why})")
    if game_kwargs:
        game = ENV_IDS[_short_id(env_id)].game
        try:
            make_game(game, parallel=False, **game_kwargs).close()
        except (TypeError, ValueError) as exc:
            raise TrainerError(f"game_kwargs {game_kwargs} refused by {game}: {exc}") from exc


class SelfPlayTrainer:
    """Train a pool of policies by self-play, round-robin, with checkpoints and resume.

    :param env_id: a registered id (for an asymmetric game, either role's id: both train)
    :param run_dir: the run directory (created; see the module docstring for its layout)
    :param pool: members per role (paper: 3)
    :param algo: ``"ppo"`` (MLP) or ``"recurrentppo"`` (LSTM)
    :param hyperparams: overrides of :func:`~sb3_selfplay.presets.preset` (keys
        :data:`~sb3_selfplay.presets.PRESET_KEYS`; ``None`` values keep the preset)
    :param seed: seed of member ``i`` is ``seed + i``
    :param resume: continue the run in ``run_dir`` from its checkpoints
    :param max_steps: episode length limit of the game (default: the game's own, 500)
    :param checkpoint_every: rollouts of a member between its checkpoints
    :param progress_bar: show a progress bar over all members' timesteps
    :param members: train only these member names (the others are trained by other processes
        on the same run directory); default all
    :param device: torch device
    :param tensorboard_log: also log to TensorBoard here
    :param verbose: 1 prints checkpoints and the summary
    :param attach: join a run that another process prepared in ``run_dir`` (its ``run.json``
        decides everything); members with a checkpoint continue from it
    """

    def __init__(
        self,
        env_id: str,
        run_dir: str | os.PathLike[str],
        pool: int = 1,
        algo: str = "ppo",
        hyperparams: dict[str, Any] | None = None,
        seed: int = 0,
        resume: bool = False,
        max_steps: int | None = None,
        checkpoint_every: int = 10,
        progress_bar: bool = False,
        members: Sequence[str] | None = None,
        device: str = "cpu",
        tensorboard_log: str | None = None,
        verbose: int = 0,
        attach: bool = False,
    ) -> None:
        if algo not in ALGOS:
            raise TrainerError(f"unknown algo {algo!r}; expected one of {list(ALGOS)}")
        self.env_id = _NAMESPACE + _short_id(env_id)
        self.game = ENV_IDS[_short_id(env_id)].game
        self.run_dir = Path(run_dir)
        if self.run_dir.exists() and not self.run_dir.is_dir():
            raise TrainerError(f"run directory {str(self.run_dir)!r} exists and is not a folder")
        if isinstance(checkpoint_every, bool) or int(checkpoint_every) < 1:
            raise TrainerError(f"checkpoint_every must be >= 1, got {checkpoint_every!r}")
        self.checkpoint_every = int(checkpoint_every)
        self.progress_bar = bool(progress_bar)
        self.verbose = int(verbose)
        config = (
            self._read_run_config()
            if attach
            else prepare_run(
                self.env_id, self.run_dir, pool, algo, hyperparams, seed, max_steps, resume
            )
        )
        self.config = config
        self.algo = config["algo"]
        self.hyperparams = config["hyperparams"]
        self.specs = member_specs(self.env_id, config["pool"], _seats(config))
        wanted = [spec.name for spec in self.specs] if members is None else list(members)
        unknown = sorted(set(wanted) - {spec.name for spec in self.specs})
        if unknown:
            raise TrainerError(
                f"unknown members {unknown}; this run has {[spec.name for spec in self.specs]}"
            )
        game_kwargs = {} if config["max_steps"] is None else {"max_steps": config["max_steps"]}
        self.members: list[Member] = []
        try:
            for index, spec in enumerate(self.specs):
                if spec.name not in wanted:
                    continue
                member = Member(
                    spec,
                    self.run_dir,
                    self.algo,
                    self.hyperparams,
                    config["seed"] + index,
                    game_kwargs,
                    device,
                    tensorboard_log,
                    verbose=self.verbose,
                )
                self.members.append(member)
                if (resume or attach) and member.has_checkpoint():
                    member.load_checkpoint()
            if resume and not attach and not any(m.has_checkpoint() for m in self.members):
                raise TrainerError(f"--resume: no checkpoint in {self.run_dir / CHECKPOINTS}")
            for member in self.members:
                member.save_initial_snapshot()
                if not member.has_checkpoint():  # a crash from here on can be resumed
                    member.save_checkpoint()
        except BaseException:
            self.close()
            raise

    # ---- run directory
    def _read_run_config(self) -> dict[str, Any]:
        path = self.run_dir / RUN_FILE
        try:
            config = json.loads(path.read_text())
            found_game = config["game"]
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise TrainerError(f"{path} is not a run description: {exc}") from exc
        if found_game != self.game:
            raise TrainerError(
                f"run directory {self.run_dir} was made for {found_game}, not {self.env_id}"
            )
        return config

    @property
    def store(self) -> SnapshotStore:
        """The training store."""
        return SnapshotStore(self.run_dir / STORE)

    # ---- training
    def learn(
        self, timesteps: int, on_progress: Callable[[int, int], None] | None = None
    ) -> SelfPlayTrainer:
        """Train every member round-robin until each has ``timesteps`` timesteps.

        Checkpoints every ``checkpoint_every`` rollouts of a member, at the end, and on
        Ctrl-C (``KeyboardInterrupt`` and ``SIGTERM``; the exception is re-raised).

        :param timesteps: target timesteps per member (counted over the whole run, so calling
            again with a larger number continues)
        :param on_progress: called with (timesteps done, timesteps to do) after every rollout
        :return: self
        """
        if isinstance(timesteps, bool) or int(timesteps) < 1:
            raise TrainerError(f"timesteps must be an integer >= 1, got {timesteps!r}")
        target = int(timesteps)
        total = target * len(self.members)

        def done() -> int:
            return sum(min(m.num_timesteps, target) for m in self.members)

        bar = self._bar(total, done()) if self.progress_bar else None
        try:
            with _StopRequest() as stop:
                while True:
                    pending = [m for m in self.members if m.num_timesteps < target]
                    if not pending:
                        break
                    for member in pending:
                        member.train_rollouts(1)
                        if member.rollouts_since_checkpoint >= self.checkpoint_every:
                            member.save_checkpoint()
                        progress = done()
                        if bar is not None:
                            bar.n = progress
                            bar.refresh()
                        if on_progress is not None:
                            on_progress(progress, total)
                        if stop.requested:
                            raise KeyboardInterrupt(f"signal {stop.requested}")
        except KeyboardInterrupt:
            self.checkpoint()
            raise
        finally:
            if bar is not None:
                bar.close()
        self.checkpoint()
        return self

    @staticmethod
    def _bar(total: int, initial: int):
        from tqdm import TqdmExperimentalWarning
        from tqdm.rich import tqdm

        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", category=TqdmExperimentalWarning)
            return tqdm(total=total, initial=initial, unit="steps", desc="self-play")

    def checkpoint(self) -> None:
        """Checkpoint every member now."""
        for member in self.members:
            member.save_checkpoint()

    def save_finals(self) -> dict[str, Path]:
        """Save each member's current policy into ``final/`` (apart from the training store).

        :return: member name -> snapshot file
        """
        finals = SnapshotStore(self.run_dir / FINAL)
        return {
            m.name: finals.save_model(m.model, name=m.name, **m.tags()).path for m in self.members
        }

    def summary(
        self,
        players: dict[str, Path] | None = None,
        n_games: int = 20,
        panel: Sequence[str] = ("zero", "random"),
        seed: int = 0,
        max_steps: int | None = None,
    ) -> list[dict[str, Any]]:
        """Per member: timesteps, snapshot versions and win/draw/loss against a fixed panel.

        :param players: member name -> snapshot file to evaluate (default: latest snapshots)
        :param n_games: games against each panel player
        :param panel: fixed opponents
        :param seed: seed of the first game
        :param max_steps: episode length limit for the games (default the run's)
        :return: one row per member
        """
        steps = self.config["max_steps"] if max_steps is None else max_steps
        players = {m.name: (players or {}).get(m.name) or m.latest_snapshot for m in self.members}
        return evaluate_members(
            self.run_dir,
            self.game,
            players,
            n_games=n_games,
            panel=panel,
            seed=seed,
            max_steps=steps,
        )

    def close(self) -> None:
        """Close every member's envs and logs."""
        for member in self.members:
            member.close()

    def __enter__(self) -> SelfPlayTrainer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _raise_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


class _StopRequest:
    """Ctrl-C (SIGINT) and SIGTERM during :meth:`SelfPlayTrainer.learn`: stop after the
    current rollout, at a point where a checkpoint is consistent.

    Raising ``KeyboardInterrupt`` from the signal handler, Python's default, can land inside a
    finalizer or weakref callback (frequent with cached opponents coming and going), where it
    is printed and dropped and training goes on. A second Ctrl-C stops at once. Handlers are
    only installed in the main thread, and a SIGTERM handler the caller set is left alone.
    """

    def __init__(self) -> None:
        self.requested: int = 0  # the signal number, once one arrived
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> _StopRequest:
        if threading.current_thread() is not threading.main_thread():
            return self
        for signum, ours in (
            (signal.SIGINT, (signal.default_int_handler,)),
            (signal.SIGTERM, (signal.SIG_DFL, None, _raise_interrupt)),
        ):
            previous = signal.getsignal(signum)
            if previous in ours:
                self._previous[signum] = previous
                signal.signal(signum, self._handle)
        return self

    def _handle(self, signum: int, frame: Any) -> None:
        if self.requested and signum == signal.SIGINT:
            raise KeyboardInterrupt(f"signal {signum}")
        self.requested = signum

    def __exit__(self, *exc: object) -> None:
        for signum, previous in self._previous.items():
            signal.signal(signum, signal.SIG_DFL if previous is None else previous)


def prepare_run(
    env_id: str,
    run_dir: str | os.PathLike[str],
    pool: int,
    algo: str,
    hyperparams: dict[str, Any] | None,
    seed: int,
    max_steps: int | None,
    resume: bool,
) -> dict[str, Any]:
    """Write ``run.json`` for a new run, or read and check it to resume one.

    :return: the run description
    :raises TrainerError: for a directory made for another game, a run that exists without
        ``resume``, or ``resume`` without a run
    """
    if algo not in ALGOS:
        raise TrainerError(f"unknown algo {algo!r}; expected one of {list(ALGOS)}")
    env_id = _NAMESPACE + _short_id(env_id)
    game = ENV_IDS[_short_id(env_id)].game
    run_dir = Path(run_dir)
    path = run_dir / RUN_FILE
    if path.is_file():
        try:
            found = json.loads(path.read_text())
            found_game, found_env = found["game"], found["env_id"]
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise TrainerError(f"{path} is not a run description: {exc}") from exc
        if found_game != game:
            raise TrainerError(
                f"run directory {run_dir} was made for {found_env} "
                f"({found_game}), not {env_id}; choose another --run-dir"
            )
        if not resume:
            raise TrainerError(
                f"run directory {run_dir} already holds a run of "
                f"{found_env}; pass --resume to continue it, or choose a new "
                "--run-dir"
            )
        return found
    if resume:
        raise TrainerError(f"--resume: no checkpoint in {run_dir} (no {RUN_FILE})")
    resolved = _resolve_hyperparams(env_id, algo, hyperparams)
    member_specs(env_id, pool, resolved["seats"])  # validates pool and seats
    config = {
        "format": RUN_FORMAT,
        "env_id": env_id,
        "game": game,
        "algo": algo,
        "pool": int(pool),
        "seed": int(seed),
        "max_steps": max_steps,
        "hyperparams": resolved,
        "created": time.time(),
    }
    run_dir.mkdir(parents=True, exist_ok=True)
    _atomic_write(path, lambda tmp: tmp.write_text(json.dumps(config, indent=1)))
    return config


def observation_kwargs(run_dir: str | os.PathLike[str]) -> dict[str, Any]:
    """The run's game kwargs that change the observation (:data:`OBSERVATION_KWARGS`), from its
    ``run.json``; empty for a run directory without one."""
    path = Path(run_dir) / RUN_FILE
    if not path.is_file():
        return {}
    game_kwargs = json.loads(path.read_text())["hyperparams"].get("game_kwargs") or {}
    return {key: game_kwargs[key] for key in OBSERVATION_KWARGS if key in game_kwargs}


def evaluate_members(
    run_dir: str | os.PathLike[str],
    game: str,
    players: dict[str, Path | None],
    n_games: int = 20,
    panel: Sequence[str] = ("zero", "random"),
    seed: int = 0,
    max_steps: int | None = None,
) -> list[dict[str, Any]]:
    """Per member: timesteps, snapshot versions and win/draw/loss against a fixed panel.

    :param run_dir: the run directory (for the versions and checkpointed timesteps)
    :param game: the game name
    :param players: member name -> snapshot file to evaluate
    :param n_games: games against each panel player
    :param panel: fixed opponents (``"zero"``, ``"random"``, snapshot files)
    :param seed: seed of the first game
    :param max_steps: episode length limit of the games
    :return: one row per member: ``member``, ``timesteps``, ``versions`` and a
        :class:`~sb3_selfplay.evaluate.MatchResult` per panel player
    """
    from .evaluate import play_match

    run_dir = Path(run_dir)
    roles = GAMES[game][0].roles
    store = SnapshotStore(run_dir / STORE)
    game_kwargs = observation_kwargs(run_dir)
    if max_steps is not None:
        game_kwargs["max_steps"] = max_steps
    rows = []
    for name, path in players.items():
        state_file = run_dir / CHECKPOINTS / name / "state.json"
        state = json.loads(state_file.read_text()) if state_file.is_file() else {}
        role = state.get("role")
        if path is None:
            raise TrainerError(f"member {name} has no snapshot to evaluate")
        seat: int | str = "alternate" if role is None else roles.index(role)
        row: dict[str, Any] = {
            "member": name,
            "timesteps": state.get("num_timesteps"),
            "versions": len(store.versions(name)),
        }
        for opponent in panel:
            row[opponent] = play_match(
                game,
                str(path),
                opponent,
                n_games=n_games,
                seat_a=seat,
                seed=seed,
                game_kwargs=game_kwargs,
            )
        rows.append(row)
    return rows


# ------------------------------------------------------------------------------ workers
def _worker_main(
    index: int, names: list[str], options: dict[str, Any], timesteps: int, pipe: Any
) -> None:
    """One worker process: train ``names`` of the run prepared in ``options["run_dir"]``."""
    torch.set_num_threads(1)
    signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        with SelfPlayTrainer(
            options["env_id"],
            options["run_dir"],
            attach=True,
            members=names,
            checkpoint_every=options["checkpoint_every"],
            device=options["device"],
            verbose=options["verbose"],
        ) as trainer:
            trainer.learn(
                timesteps, on_progress=lambda done, _: pipe.send(("progress", index, done))
            )
            trainer.save_finals()
        pipe.send(("done", index, ""))
    except KeyboardInterrupt:
        pipe.send(("interrupted", index, ""))
        raise SystemExit(130) from None
    except BaseException as exc:  # reported to the parent, which stops the run
        pipe.send(("error", index, f"{type(exc).__name__}: {exc}"))
        raise SystemExit(1) from None


def train_in_workers(
    trainer_kwargs: dict[str, Any], timesteps: int, workers: int, progress_bar: bool = True
) -> dict[str, Path]:
    """Train a run's members in ``workers`` processes sharing one run directory.

    The run is prepared here (``run.json``, or checked on resume); member ``i`` trains in
    worker ``i % workers``. Each worker checkpoints its own members and reads the others'
    snapshots from the store as they appear. If one worker fails, the others are stopped
    (they checkpoint on ``SIGTERM``) and :class:`TrainerError` names the cause.

    :param trainer_kwargs: :class:`SelfPlayTrainer` keyword arguments (``env_id``,
        ``run_dir``, ``pool``, ``algo``, ``hyperparams``, ``seed``, ``resume``,
        ``max_steps``, ``checkpoint_every``, ``device``, ``verbose``)
    :param timesteps: target timesteps per member
    :param workers: number of processes (at most the number of members)
    :param progress_bar: show one bar over all members
    :return: member name -> final snapshot file
    """
    import multiprocessing as mp
    from multiprocessing.connection import wait

    kwargs = dict(trainer_kwargs)
    env_id = _NAMESPACE + _short_id(kwargs["env_id"])
    run_dir = Path(kwargs["run_dir"])
    resume = bool(kwargs.get("resume", False))
    config = prepare_run(
        env_id,
        run_dir,
        kwargs.get("pool", 1),
        kwargs.get("algo", "ppo"),
        kwargs.get("hyperparams"),
        kwargs.get("seed", 0),
        kwargs.get("max_steps"),
        resume,
    )
    specs = member_specs(env_id, config["pool"], _seats(config))
    if resume and not any((run_dir / CHECKPOINTS / s.name / "state.json").is_file() for s in specs):
        raise TrainerError(f"--resume: no checkpoint in {run_dir / CHECKPOINTS}")
    if not 1 <= int(workers) <= len(specs):
        raise TrainerError(
            f"workers must be between 1 and the {len(specs)} members of this run, got {workers}"
        )
    groups = [[s.name for s in specs[i::workers]] for i in range(workers)]
    options = {
        "env_id": env_id,
        "run_dir": str(run_dir),
        "device": kwargs.get("device", "cpu"),
        "checkpoint_every": int(kwargs.get("checkpoint_every", 10)),
        "verbose": int(kwargs.get("verbose", 0)),
    }
    ctx = mp.get_context("spawn")
    # one pipe per worker, not a shared queue: a worker killed while writing can only break
    # its own pipe (a shared queue's lock and stream would stall everyone), and a dead
    # worker's pipe and process sentinel wake the parent at once
    pipes = [ctx.Pipe(duplex=False) for _ in groups]
    processes = [
        ctx.Process(
            target=_worker_main,
            args=(i, group, options, timesteps, pipes[i][1]),
            name=f"sb3-selfplay-worker-{i}",
        )
        for i, group in enumerate(groups)
    ]
    for process in processes:
        process.start()
    readers = {}
    for i, (reader, writer) in enumerate(pipes):
        writer.close()  # the worker holds the only write end: its exit closes the pipe
        readers[i] = reader
    done = [0] * workers
    finished: set[int] = set()
    failure: str | None = None
    bar = SelfPlayTrainer._bar(timesteps * len(specs), 0) if progress_bar else None

    def handle(kind: str, index: int, payload: Any) -> str | None:
        """Act on one worker message; the failure it reports, if any."""
        if kind == "progress":
            done[index] = payload
            if bar is not None:
                bar.n = sum(done)
                bar.refresh()
        elif kind == "done":
            finished.add(index)
        elif kind == "error":
            return f"worker {index} (members {', '.join(groups[index])}) failed: {payload}"
        elif kind == "interrupted":
            raise KeyboardInterrupt
        return None

    def read(index: int, act: Callable[..., str | None] = handle) -> str | None:
        """Every message waiting in a worker's pipe, given to ``act``; the failure it
        reports, if any. A closed pipe (the worker is gone) is dropped."""
        reader = readers[index]
        try:
            while reader.poll():
                reported = act(*reader.recv())
                if reported is not None:
                    return reported
        except (EOFError, OSError):  # the worker is gone (mid-message if it was killed)
            reader.close()
            del readers[index]
        return None

    try:
        while len(finished) < workers and failure is None:
            ready = set(wait([*readers.values(), *(p.sentinel for p in processes)], timeout=1))
            for i in list(readers):
                if readers[i] in ready and failure is None:
                    failure = read(i)
            for i, process in enumerate(processes):
                if failure is None and process.sentinel in ready and i not in finished:
                    if i in readers:  # its own report of the cause comes first
                        failure = read(i)
                    process.join()
                    if failure is None and i not in finished:
                        failure = (
                            f"worker {i} (members {', '.join(groups[i])}) died with "
                            f"exit code {process.exitcode}"
                        )
    finally:
        if bar is not None:
            bar.close()
        for process in processes:
            if process.is_alive() and failure is not None:
                process.terminate()  # SIGTERM: the worker checkpoints, then exits
        # keep reading while the workers exit: a worker blocks on a full pipe
        deadline = time.monotonic() + 120
        while any(p.is_alive() for p in processes) and time.monotonic() < deadline:
            for i in list(readers):
                read(i, act=lambda *_: None)  # discarded: the run is over
            wait([*readers.values(), *(p.sentinel for p in processes if p.is_alive())], 0.5)
        for process in processes:
            if process.is_alive():
                process.kill()
            process.join()
        for reader in readers.values():
            reader.close()
    if failure is not None:
        raise TrainerError(failure)
    finals = SnapshotStore(run_dir / FINAL)
    return {s.name: finals.path(s.name, finals.latest_version(s.name) or 1) for s in specs}
