"""Vectorized envs that fail cleanly: a raising worker ends the run with its cause, not a hang.

SB3's ``SubprocVecEnv`` workers die silently when their env raises (the traceback goes to
stderr, the parent reads ``EOFError``), and ``SubprocVecEnv.close()`` then waits on pipes that
never answer: with the results of some workers already read, ``close()`` blocks forever in
``recv()``. Two small pieces fix this without touching SB3:

* :class:`FailureRecorder`, an env wrapper (``make_vec_env(wrapper_class=...)``) that writes the
  exception of a failing ``step``/``reset`` to a folder before re-raising it, so the parent can
  name the cause (:func:`worker_failure_message`);
* :func:`close_vec_env`, which closes any VecEnv and never blocks on a dead or busy worker.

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
from pathlib import Path
from typing import Any

import gymnasium
from stable_baselines3.common.vec_env import SubprocVecEnv, VecEnv, VecEnvWrapper, VecNormalize

__all__ = [
    "WORKER_ERRORS",
    "FailureRecorder",
    "close_vec_env",
    "normalize",
    "worker_failure_message",
]

#: what the parent sees when a ``SubprocVecEnv`` worker died (its pipe is closed)
WORKER_ERRORS: tuple[type[BaseException], ...] = (EOFError, ConnectionError)

_REPORT_SUFFIX = ".failure.txt"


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
