"""The tiny training runs the schedule tests make, and what they read back from a run folder.

A run of :data:`TINY` takes one 64-timestep rollout per update (2 envs x 32 steps), so a test
can place a schedule's end a few rollouts in and see it reached; :data:`TINY_TRAIN_ARGS` is the
same idea for ``sb3-selfplay train`` (one env, two rollouts, two evaluation games).

The runs are of Sumo Humans: a symmetric game whose preset is the common recipe (one shared
policy ``m0``, α 1 -> 0, no schedules), so a test sees only the flags it sets. Sumo Ants has
its own recipe (``presets._GAME_RECIPES``), tested in ``test_sumo_ants_recipe.py``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from sb3_selfplay.presets import zoo_config_text
from sb3_selfplay.trainer import SelfPlayTrainer, TrainerError

__all__ = [
    "ROLLOUT",
    "TINY",
    "TINY_TRAIN_ARGS",
    "assert_refused_before_run_json",
    "logged",
    "zoo_entries_setting",
]

#: timesteps of one rollout of :data:`TINY`
ROLLOUT = 64
#: hyperparameters of a tiny run: n_envs 2 x n_steps 32, one epoch over one batch
TINY: dict[str, Any] = dict(n_envs=2, n_steps=32, batch_size=64, n_epochs=1)
#: ``sb3-selfplay train SumoHumans-v0`` for 64 timesteps; add ``--run-dir`` and the flags under test
TINY_TRAIN_ARGS = [
    *("train", "SumoHumans-v0", "--timesteps", "64", "--n-envs", "1", "--n-steps", "32"),
    *("--batch-size", "32", "--max-steps", "20", "--eval-games", "2", "--no-progress-bar"),
]


def logged(run: Path, key: str, member: str = "m0") -> list[tuple[int, float]]:
    """``(step, value)`` of every row of a member's progress log that has ``key``.

    :param run: the run folder
    :param key: a logger key, e.g. ``"selfplay/alpha"``
    :param member: the member whose log is read
    """
    log = run / "logs" / member / "progress.jsonl"
    rows = [json.loads(line) for line in log.read_text().splitlines()]
    return [(row["step"], row[key]) for row in rows if key in row]


def assert_refused_before_run_json(run: Path, hyperparams: dict[str, Any], message: str) -> None:
    """The trainer refuses ``hyperparams`` with ``message`` and leaves no ``run.json`` behind.

    :param run: a run folder that does not exist yet
    :param hyperparams: the bad settings
    :param message: a regular expression the error must match
    """
    with pytest.raises(TrainerError, match=message):
        SelfPlayTrainer("SumoHumans-v0", run, hyperparams=hyperparams)
    assert not (run / "run.json").exists()


def zoo_entries_setting(key: str, algo: str = "ppo") -> list[str]:
    """The env ids (without the namespace) of the rl-zoo3 file's entries that set ``key``.

    :param key: a hyperparameter's name as the file writes it, e.g. ``"fixed_opponents"``
    :param algo: the algorithm whose file is read
    """
    entries = zoo_config_text(algo).split("\nsb3_selfplay/")
    return [entry.split(":")[0] for entry in entries if key in entry]
