"""What the probes (``dense_probe.py``, ``sumo_probe.py``) share: their learner and the
callback that prints their progress. Kept apart from ``_common`` so that the other benchmarks
do not import SB3 for it."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback


def normalized_envs(
    make_env: Callable[[], Any], n_envs: int, gamma: float, epsilon: float = 1e-8
) -> Any:
    """``n_envs`` envs in one process behind the trainer's normalization
    (:func:`sb3_selfplay.vec.normalize`): every probe learner's vec env.

    :param make_env: builds one env
    :param n_envs: how many envs
    :param gamma: the discount the reward normalization's returns use
    :param epsilon: ``VecNormalize``'s epsilon, added to every feature's variance (SB3's
        default 1e-8)
    """
    from stable_baselines3.common.vec_env import DummyVecEnv

    from sb3_selfplay.vec import normalize

    return normalize(DummyVecEnv([make_env] * n_envs), gamma, epsilon)


def preset_ppo(
    make_env: Callable[[], Any], values: dict[str, Any], seed: int = 0, epsilon: float = 1e-8
) -> Any:
    """PPO with a preset's settings on ``values["n_envs"]`` envs in one process, normalized
    as the trainer does (the probes' learner).

    :param make_env: builds one env
    :param values: a preset (``sb3_selfplay.presets.preset``), possibly with overrides
    :param seed: the model's seed
    :param epsilon: ``VecNormalize``'s epsilon, added to every feature's variance (SB3's
        default 1e-8)
    """
    from stable_baselines3 import PPO

    from sb3_selfplay.presets import algo_kwargs

    venv = normalized_envs(make_env, int(values["n_envs"]), values["gamma"], epsilon)
    return PPO("MlpPolicy", venv, seed=seed, **algo_kwargs(values, "ppo"))


def sac_learner(
    make_env: Callable[[], Any],
    n_envs: int = 1,
    seed: int = 0,
    epsilon: float = 1e-8,
    gamma: float = 0.99,
    gradient_steps: int = 1,
) -> Any:
    """SB3's SAC with rl-zoo3's MuJoCo settings (2 x 256, batch 256, lr 3e-4, 10k random
    steps first), normalized as :func:`preset_ppo` is: an off-policy learner to set beside PPO.

    :param make_env: builds one env
    :param n_envs: envs in one process; each collection step takes one step of every env
    :param seed: the model's seed
    :param epsilon: ``VecNormalize``'s epsilon
    :param gamma: the discount
    :param gradient_steps: gradient steps after each collection step (SB3's ``gradient_steps``)
    """
    from stable_baselines3 import SAC

    venv = normalized_envs(make_env, n_envs, gamma, epsilon)
    return SAC(
        "MlpPolicy",
        venv,
        seed=seed,
        gamma=gamma,
        learning_starts=10_000,
        gradient_steps=gradient_steps,
    )


class EpisodeProgress(BaseCallback):
    """Every ``every`` timesteps, prints one line about the last ``window`` finished episodes.

    Subclasses say what to keep of an episode (:meth:`record`, from its last ``info``) and
    how to describe the recent ones (:meth:`describe`).

    :param every: timesteps between two lines
    :param label: printed at the start of every line (none if empty)
    :param window: how many of the latest episodes a line describes
    """

    def __init__(self, every: int, label: str = "", window: int = 40) -> None:
        super().__init__()
        self.every, self.next, self.label, self.window = every, every, label, window
        self.start = time.perf_counter()
        self.episodes: list[Any] = []

    def record(self, info: dict[str, Any]) -> Any:
        """What to keep of a finished episode, from its last step's ``info``."""
        raise NotImplementedError

    def describe(self, recent: list[Any]) -> str:
        """The line's text about the latest episodes' records."""
        raise NotImplementedError

    def _on_step(self) -> bool:
        for info, done in zip(self.locals["infos"], self.locals["dones"], strict=True):
            if done:
                self.episodes.append(self.record(info))
        if self.num_timesteps >= self.next and self.episodes:
            self.next += self.every
            prefix = f"{self.label} " if self.label else ""
            wall = time.perf_counter() - self.start
            print(
                f"{prefix}{self.num_timesteps:>8} steps {wall:6.0f} s"
                f"  {self.describe(self.episodes[-self.window :])}",
                flush=True,
            )
        return True
