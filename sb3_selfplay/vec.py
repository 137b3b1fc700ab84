"""Vectorized envs that fail cleanly: a raising worker ends the run with its cause, not a hang.

SB3's ``SubprocVecEnv`` workers die silently when their env raises (the traceback goes to
stderr, the parent reads ``EOFError``), and ``SubprocVecEnv.close()`` then waits on pipes that
never answer: with the results of some workers already read, ``close()`` blocks forever in
``recv()``. Two small pieces fix this without touching SB3:

* :class:`FailureRecorder`, an env wrapper (``make_vec_env(wrapper_class=...)``) that writes the
  exception of a failing ``step``/``reset`` to a folder before re-raising it, so the parent can
  name the cause (:func:`worker_failure_message`);
* :func:`close_vec_env`, which closes any VecEnv and never blocks on a dead or busy worker.

:class:`ThreadVecEnv` steps a ``DummyVecEnv``'s envs in threads of one process: MuJoCo's
``mj_step`` releases the GIL, so one learner's envs step on every core without a process
each (``benchmarks/recipe_throughput.py SumoAnts-v0 --setups 4:dummy 8:thread`` on 2 cores: a
self-play member's steps/s, its update included, 1.27x with 8 envs in threads; the policy's
forward, the update and the envs' Python stay on one core at a time).

Use::

    report_dir = tempfile.mkdtemp()
    venv = make_vec_env(env_id, n_envs=2, vec_env_cls=SubprocVecEnv,
                        wrapper_class=FailureRecorder, wrapper_kwargs={"directory": report_dir})
    try:
        model.learn(...)
    except WORKER_ERRORS as exc:
        raise SystemExit(worker_failure_message(report_dir, exc)) from exc
    finally:
        close_vec_env(venv)
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from copy import deepcopy
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
from stable_baselines3.common.vec_env import (
    DummyVecEnv,
    SubprocVecEnv,
    VecEnv,
    VecEnvWrapper,
    VecNormalize,
)
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn

__all__ = [
    "WORKER_ERRORS",
    "FailureRecorder",
    "ThreadVecEnv",
    "close_vec_env",
    "normalize",
    "worker_failure_message",
]

#: what the parent sees when a ``SubprocVecEnv`` worker died (its pipe is closed)
WORKER_ERRORS: tuple[type[BaseException], ...] = (EOFError, ConnectionError)

_REPORT_SUFFIX = ".failure.txt"


class ThreadVecEnv(DummyVecEnv):
    """A ``DummyVecEnv`` whose ``step`` runs the envs in threads, each thread a fixed share.

    Env ``i`` is stepped (and reset at its episode's end) by thread ``i % threads`` and writes
    only its own slots of the buffers, so the results are those of ``DummyVecEnv``, whatever
    the threads' timing. The envs must not share unguarded state (the self-play views share
    only their process's opponent cache, which locks). An exception in an env is raised here,
    as ``DummyVecEnv`` raises it.

    :param env_fns: functions that build the envs
    :param threads: number of threads; default: the process's usable cores, at most the envs
    """

    def __init__(self, env_fns: list[Callable[[], gymnasium.Env]], threads: int | None = None):
        super().__init__(env_fns)
        if threads is None:
            threads = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1
        if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1:
            raise ValueError(f"threads must be an integer >= 1, got {threads!r}")
        self.threads = min(int(threads), self.num_envs)
        self._shares: list[Sequence[int]] = [
            range(t, self.num_envs, self.threads) for t in range(self.threads)
        ]
        self._pool = ThreadPoolExecutor(self.threads, thread_name_prefix="ThreadVecEnv")

    def _step_share(self, indices: Sequence[int]) -> None:
        for env_idx in indices:  # DummyVecEnv.step_wait's body, for these envs only
            step = self.envs[env_idx].step(self.actions[env_idx])
            if self._record(env_idx, step):
                self._restart(env_idx, step[0])

    def _record(self, env_idx: int, step: tuple) -> bool:
        """Write env ``env_idx``'s ``step`` result into the buffers; return whether it ended."""
        obs, reward, terminated, truncated, info = step
        self.buf_rews[env_idx], self.buf_infos[env_idx] = reward, info
        self.buf_dones[env_idx] = terminated or truncated
        info["TimeLimit.truncated"] = truncated and not terminated
        self._save_obs(env_idx, obs)
        return bool(self.buf_dones[env_idx])

    def _restart(self, env_idx: int, terminal_observation: Any) -> None:
        """Reset env ``env_idx`` after its episode ended in ``terminal_observation``."""
        self.buf_infos[env_idx]["terminal_observation"] = terminal_observation
        obs, self.reset_infos[env_idx] = self.envs[env_idx].reset()
        self._save_obs(env_idx, obs)

    def step_wait(self) -> VecEnvStepReturn:
        for future in [self._pool.submit(self._step_share, share) for share in self._shares]:
            future.result()  # re-raises an env's exception
        return (
            self._obs_from_buf(),
            np.copy(self.buf_rews),
            np.copy(self.buf_dones),
            deepcopy(self.buf_infos),
        )

    def close(self) -> None:
        self._pool.shutdown(wait=True)
        super().close()


class FailureRecorder(gymnasium.Wrapper):
    """Record the exception of a failing ``step`` or ``reset`` in ``directory``, then re-raise.

    One file per worker process (``<pid>.failure.txt``) holding one line:
    ``"<ExceptionType>: <message>"``.

    :param env: the env to watch
    :param directory: an existing folder the parent reads after a failure
    """

    def __init__(self, env: gymnasium.Env, directory: str | os.PathLike[str]) -> None:
        super().__init__(env)
        self.directory = Path(directory)

    def _record(self, exc: BaseException) -> None:
        message = " ".join(f"{type(exc).__name__}: {exc}".split())
        with contextlib.suppress(OSError):  # reporting must never hide the original error
            (self.directory / f"{os.getpid()}{_REPORT_SUFFIX}").write_text(message + "\n")

    def step(self, action: Any) -> Any:
        """``env.step``, recording its exception."""
        try:
            return self.env.step(action)
        except Exception as exc:
            self._record(exc)
            raise

    def reset(self, **kwargs: Any) -> Any:
        """``env.reset``, recording its exception."""
        try:
            return self.env.reset(**kwargs)
        except Exception as exc:
            self._record(exc)
            raise


def worker_failure_message(directory: str | os.PathLike[str], exc: BaseException) -> str:
    """One line naming why an env worker died.

    :param directory: the folder given to :class:`FailureRecorder`
    :param exc: what the parent caught (one of :data:`WORKER_ERRORS`)
    :return: e.g. ``"an env worker failed: RuntimeError: boom"``
    """
    causes = []
    with contextlib.suppress(OSError):
        for path in sorted(Path(directory).glob("*" + _REPORT_SUFFIX)):
            with contextlib.suppress(OSError):
                causes.append(path.read_text().strip())
    if causes:
        return "an env worker failed: " + "; ".join(dict.fromkeys(causes))
    return f"an env worker died ({type(exc).__name__}); its traceback, if any, is above on stderr"


def _innermost(venv: VecEnv) -> VecEnv:
    """The VecEnv under every ``VecEnvWrapper`` (``VecNormalize``, ``VecMonitor``, ...)."""
    while isinstance(venv, VecEnvWrapper):
        venv = venv.venv
    return venv


def close_vec_env(venv: VecEnv | None, timeout: float = 10.0) -> None:
    """Close a VecEnv; for a ``SubprocVecEnv``, never block on a dead or busy worker.

    Live workers are asked to close and get ``timeout`` seconds in all to exit; the rest are
    terminated. Wrappers hold no processes, so only the innermost env needs this care.

    :param venv: the env (``None`` is allowed, for ``finally`` blocks)
    :param timeout: seconds the workers get, in all, to exit on their own
    """
    if venv is None:
        return
    base = _innermost(venv)
    if not isinstance(base, SubprocVecEnv):
        venv.close()
        return
    if base.closed:
        return
    for remote in base.remotes:
        # drop a pending result instead of waiting for one (SB3's close() waits forever when
        # a worker is dead or its result was already read)
        with contextlib.suppress(OSError, EOFError):
            while remote.poll(0):
                remote.recv()
        with contextlib.suppress(OSError, EOFError):
            remote.send(("close", None))
    deadline = time.monotonic() + timeout
    for process in base.processes:
        process.join(max(0.0, deadline - time.monotonic()))
    for process in base.processes:
        if process.is_alive():
            process.terminate()
            process.join(1.0)
        if process.is_alive():
            process.kill()
            process.join()
    for remote in base.remotes:
        with contextlib.suppress(OSError):
            remote.close()
    base.waiting = False
    base.closed = True


def normalize(venv: VecEnv, gamma: float, epsilon: float = 1e-8) -> VecNormalize:
    """The recipe's normalization: running mean and variance of observations and discounted
    returns (``VecNormalize``), observations clipped at 10.

    :param venv: the env to wrap
    :param gamma: the discount of the returns that scale the reward
    :param epsilon: added to every feature's variance before the square root (SB3's default 1e-8)
    """
    return VecNormalize(
        venv, norm_obs=True, norm_reward=True, clip_obs=10.0, gamma=gamma, epsilon=epsilon
    )
