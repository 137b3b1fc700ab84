"""rl-zoo3 integration, unforked: a self-play sampler for ``-optimize``, run folders for the
snapshot store, and ``python -m sb3_selfplay.zoo`` for the rl-zoo3 scripts that have no
``--gym-packages``.

* ``python -m rl_zoo3.train --gym-packages sb3_selfplay ...`` imports :mod:`sb3_selfplay`, which
  calls :func:`register` when rl-zoo3 is loaded: ``HYPERPARAMS_SAMPLER["ppo"]`` and
  ``["ppo_lstm"]`` are wrapped so that trials on an ``sb3_selfplay/`` env id sample the
  self-play space of :func:`sb3_selfplay.tune.sample_params` (other env ids keep rl-zoo3's own
  sampler). δ, the annealing length and the snapshot interval are not PPO arguments: they stay
  in the trial's parameters and :class:`~sb3_selfplay.callbacks.SelfPlayCallback` applies them
  at the start of the trial's training (:func:`apply_trial_params`).
* :func:`run_folder` tells :class:`~sb3_selfplay.callbacks.SelfPlayCallback` where the run
  keeps its files when the hyperparameter file gives no ``snapshot_dir``: rl-zoo3's experiment
  folder (``logs/<algo>/<env>_<N>/snapshots``), for an ``-optimize`` trial its own folder
  (``<optimization-log-path or experiment folder>/trial_<N>/snapshots``), elsewhere the SB3
  logger's folder.
* ``python -m sb3_selfplay.zoo record_video --algo ppo --env sb3_selfplay/SumoAnts-v0 -f logs``
  imports :mod:`sb3_selfplay` first, then runs rl-zoo3's script unchanged (``train`` and
  ``enjoy`` work the same way). Not ``record_training``: it starts ``python -m
  rl_zoo3.record_video`` in child processes, which do not import :mod:`sb3_selfplay`.
"""

from __future__ import annotations

import runpy
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path
from types import FrameType
from typing import Any

__all__ = [
    "SCRIPTS",
    "apply_trial_params",
    "convert_selfplay_params",
    "main",
    "register",
    "run_folder",
    "sample_selfplay_ppo_params",
]

SCRIPTS = ("train", "enjoy", "record_video")
"""rl-zoo3 scripts ``python -m sb3_selfplay.zoo`` runs."""

NAMESPACE = "sb3_selfplay/"
_MARK = "_sb3_selfplay_dispatch"
SELFPLAY_KEYS = ("delta", "anneal_fraction", "snapshot_every")
"""Trial parameters that :func:`apply_trial_params` hands to ``SelfPlayCallback``."""


# ------------------------------------------------------------------- rl-zoo3 on the stack
def _experiment_manager(frame: FrameType | None) -> tuple[Any, Any]:
    """The rl-zoo3 ``ExperimentManager`` running below us on the call stack, and the Optuna
    trial of the ``objective`` frame if we are inside one.

    :param frame: where to start walking outwards.
    :return: ``(manager or None, trial or None)``.
    """
    exp_module = sys.modules.get("rl_zoo3.exp_manager")
    if exp_module is None:
        return None, None
    manager_cls = exp_module.ExperimentManager
    trial = None
    while frame is not None:
        owner = frame.f_locals.get("self")
        if isinstance(owner, manager_cls):
            if frame.f_code.co_name == "objective":
                trial = frame.f_locals.get("trial")
            return owner, trial
        frame = frame.f_back
    return None, None


def run_folder(logger_dir: str | None = None) -> tuple[Path | None, Any]:
    """Where the current run keeps its files, and the Optuna trial when in ``-optimize``.

    :param logger_dir: the SB3 logger's folder, the fallback outside rl-zoo3.
    :return: ``(folder or None, trial or None)``.
    """
    manager, trial = _experiment_manager(sys._getframe(1))
    if manager is not None:
        if trial is not None:
            base = Path(getattr(manager, "optimization_log_path", None) or manager.save_path)
            return base / f"trial_{trial.number}", trial
        return Path(manager.save_path), None
    if logger_dir:
        return Path(logger_dir), None
    return None, None


def apply_trial_params(callback: Any, trial: Any, n_timesteps: int | None) -> dict[str, Any]:
    """Give a ``SelfPlayCallback`` the self-play settings an ``-optimize`` trial sampled.

    :param callback: the :class:`~sb3_selfplay.callbacks.SelfPlayCallback`.
    :param trial: the Optuna trial.
    :param n_timesteps: the trial's training budget (for the annealing fraction).
    :return: the settings applied (empty when the trial sampled none).
    """
    params = getattr(trial, "params", {}) or {}
    applied: dict[str, Any] = {}
    if "delta" in params:
        callback.delta = float(params["delta"])
        applied["delta"] = callback.delta
    if "snapshot_every" in params:
        callback.snapshots.every_n_rollouts = int(params["snapshot_every"])
        applied["snapshot_every"] = int(params["snapshot_every"])
    if "anneal_fraction" in params and n_timesteps:
        steps = max(1, int(float(params["anneal_fraction"]) * int(n_timesteps)))
        callback.annealing.timesteps = steps
        callback._anneal_from_rollouts = False
        applied["anneal_timesteps"] = steps
    if applied:
        trial.set_user_attr("selfplay", applied)
    return applied


# ------------------------------------------------------------------------ the sampler
def sample_selfplay_ppo_params(
    trial: Any,
    n_actions: int,
    n_envs: int,
    additional_args: dict,
    recurrent: bool = False,
    n_timesteps: int | None = None,
) -> dict[str, Any]:
    """rl-zoo3 sampler for PPO / RecurrentPPO on the self-play envs.

    Samples :func:`sb3_selfplay.tune.sample_params` (without pools) and returns the PPO
    arguments; the self-play settings stay in ``trial.params`` for ``SelfPlayCallback``.

    :param trial: the Optuna trial.
    :param n_actions: unused (rl-zoo3's sampler signature).
    :param n_envs: parallel envs of the trial.
    :param additional_args: unused.
    :param recurrent: build RecurrentPPO ``policy_kwargs`` (the paper's LSTM) instead of MLP.
    :param n_timesteps: the trial's budget (caps the rollout length); default 1e6.
    :return: keyword arguments for the algorithm.
    """
    from .tune import sample_params

    params = sample_params(trial, int(n_timesteps or 1_000_000), n_envs=n_envs, max_pool=1)
    return _ppo_kwargs(
        params.learning_rate,
        params.n_steps,
        params.batch_size,
        params.n_epochs,
        params.width,
        recurrent,
    )


def _ppo_kwargs(
    learning_rate: float, n_steps: int, batch_size: int, n_epochs: int, width: int, recurrent: bool
) -> dict[str, Any]:
    from .presets import policy_kwargs

    return dict(
        learning_rate=learning_rate,
        n_steps=n_steps,
        batch_size=batch_size,
        n_epochs=n_epochs,
        policy_kwargs=policy_kwargs("recurrentppo" if recurrent else "ppo", width),
    )


def convert_selfplay_params(params: dict[str, Any], recurrent: bool = False) -> dict[str, Any]:
    """The PPO arguments of a trial sampled by :func:`sample_selfplay_ppo_params` (rl-zoo3's
    ``--storage ... --study-name ... --trial-id N`` converts a stored trial with this).

    The minibatch is the sampled power of two, capped at ``n_steps`` (the trial capped it at
    ``n_steps * n_envs``; the trial's ``batch_size`` user attribute has the exact value).
    δ, the annealing length and the snapshot interval are not PPO arguments: give them to
    ``SelfPlayCallback`` in the hyperparameter file (a warning lists them).

    :param params: the trial's parameters.
    :param recurrent: RecurrentPPO ``policy_kwargs``.
    :return: keyword arguments for the algorithm.
    """
    n_steps = 2 ** int(params["n_steps_pow"])
    batch_size = min(2 ** int(params["batch_size_pow"]), n_steps)
    left = {key: params[key] for key in SELFPLAY_KEYS if key in params}
    if left:
        warnings.warn(
            "rl-zoo3 --trial-id applies the trial's PPO settings only; set these in "
            f"SelfPlayCallback's entry of the hyperparameter file: {left} "
            "(anneal_timesteps = anneal_fraction * n_timesteps)",
            stacklevel=2,
        )
    return _ppo_kwargs(
        float(params["learning_rate"]),
        n_steps,
        batch_size,
        int(params["n_epochs"]),
        int(params["width"]),
        recurrent,
    )


def _dispatcher(algo: str, original: Any) -> Any:
    """A sampler that uses ours for ``sb3_selfplay/`` env ids and ``original`` otherwise."""

    def sample(trial: Any, n_actions: int, n_envs: int, additional_args: dict) -> dict:
        manager, _ = _experiment_manager(sys._getframe(1))
        env_id = getattr(getattr(manager, "env_name", None), "gym_id", "")
        if not str(env_id).startswith(NAMESPACE):
            return original(trial, n_actions, n_envs, additional_args)
        return sample_selfplay_ppo_params(
            trial,
            n_actions,
            n_envs,
            additional_args,
            recurrent=algo == "ppo_lstm",
            n_timesteps=getattr(manager, "n_timesteps", None),
        )

    setattr(sample, _MARK, original)
    sample.__name__ = f"sample_{algo}_params_selfplay"
    return sample


def _converter(algo: str, original: Any) -> Any:
    """A converter that handles our trials' parameters and passes others to ``original``."""

    def convert(params: dict[str, Any]) -> dict[str, Any]:
        if "anneal_fraction" in params and "n_steps_pow" in params:
            return convert_selfplay_params(params, recurrent=algo == "ppo_lstm")
        return original(params)

    setattr(convert, _MARK, original)
    return convert


def register() -> bool:
    """Register the self-play sampler (and its parameter converter, for ``--trial-id``) with
    rl-zoo3 (idempotent).

    Called by ``import sb3_selfplay`` when ``rl_zoo3`` is already imported (as under
    ``python -m rl_zoo3.train --gym-packages sb3_selfplay``); call it yourself otherwise.

    :return: ``True`` when rl-zoo3's sampler table was found.
    """
    try:
        from rl_zoo3 import hyperparams_opt
    except ImportError:
        return False
    samplers = hyperparams_opt.HYPERPARAMS_SAMPLER
    converters = hyperparams_opt.HYPERPARAMS_CONVERTER
    for algo in ("ppo", "ppo_lstm"):
        if algo in samplers and not hasattr(samplers[algo], _MARK):
            samplers[algo] = _dispatcher(algo, samplers[algo])
        if algo in converters and not hasattr(converters[algo], _MARK):
            converters[algo] = _converter(algo, converters[algo])
    return True


# ----------------------------------------------------------------------- script runner
def main(argv: Sequence[str] | None = None) -> int:
    """``python -m sb3_selfplay.zoo SCRIPT [ARGS...]``: run an rl-zoo3 script with the
    self-play envs registered.

    :param argv: ``[SCRIPT, *ARGS]``; default ``sys.argv[1:]``.
    :return: the exit status.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help") or argv[0] not in SCRIPTS:
        given = f" (got {argv[0]!r})" if argv and argv[0] not in ("-h", "--help") else ""
        print(
            f"usage: python -m sb3_selfplay.zoo {{{','.join(SCRIPTS)}}} [ARGS...]{given}\n"
            "runs rl-zoo3's script after importing sb3_selfplay (registers its env ids)",
            file=sys.stderr,
        )
        return 0 if argv and argv[0] in ("-h", "--help") else 2
    import sb3_selfplay  # noqa: F401  (registers the env ids)

    try:
        import rl_zoo3  # noqa: F401
    except ImportError:
        print("error: rl-zoo3 is not installed: pip install 'sb3-selfplay[zoo]'", file=sys.stderr)
        return 2
    register()
    script = argv[0]
    saved = sys.argv
    sys.argv = [f"rl_zoo3.{script}", *argv[1:]]
    try:
        runpy.run_module(f"rl_zoo3.{script}", run_name="__main__", alter_sys=True)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    finally:
        sys.argv = saved
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
