"""``norm_epsilon``: VecNormalize's epsilon as a preset key, a floor under each feature's
variance, in the trainer (its envs and its snapshots, across a resume), the CLI and rl-zoo3."""

from __future__ import annotations

import json

import numpy as np
import pytest
from tiny_run import ROLLOUT, TINY, TINY_TRAIN_ARGS, assert_refused_before_run_json

from sb3_selfplay.cli import main
from sb3_selfplay.presets import _zoo_entry, preset
from sb3_selfplay.store import SnapshotStore
from sb3_selfplay.trainer import SelfPlayTrainer

#: the randomization stays at 0 for the whole run (the delay outlasts it)
FIXED_WORLD = dict(TINY, curriculum_timesteps=ROLLOUT, curriculum_delay_timesteps=ROLLOUT * 100)


def _trained(tmp_path, name: str, **hyper) -> SelfPlayTrainer:
    trainer = SelfPlayTrainer(
        "SumoHumans-v0", tmp_path / name, hyperparams={**FIXED_WORLD, **hyper}, max_steps=16
    )
    trainer.learn(ROLLOUT * 2)
    return trainer


def test_a_feature_constant_so_far_jumps_to_the_clip_unless_floored(tmp_path):
    """In a world without randomization the ring's radius never changes: its variance falls
    toward 0 with every step, so SB3's default epsilon scales a new ring's radius up by
    hundreds (more the longer the run) and sends it to the clip (10); a floor keeps it in range."""
    for hyper, expect_clipped in (({}, True), ({"norm_epsilon": 0.1}, False)):
        with _trained(tmp_path, f"run{int(expect_clipped)}", **hyper) as trainer:
            venv = trainer.members[0].venv
            # Sumo's observation ends with the radius, two distances to the edge and the steps left
            radius = venv.observation_space.shape[0] - 4
            assert venv.obs_rms.var[radius] < 1e-4  # SB3's running variance starts at 1
            venv.env_method("set_randomization", 1.0)
            raw = np.stack(venv.venv.reset())
            inputs = np.abs(venv.normalize_obs(raw)[:, radius])
            if expect_clipped:
                assert np.any(inputs == 10.0)
            else:
                assert np.all(inputs < 10.0) and np.any(inputs > 0.1)


def test_the_epsilon_reaches_the_envs_and_the_snapshots_and_survives_a_resume(tmp_path):
    run = tmp_path / "run"
    with SelfPlayTrainer(
        "SumoHumans-v0", run, hyperparams=dict(TINY, norm_epsilon=0.01)
    ) as trainer:
        trainer.learn(ROLLOUT)
        assert trainer.members[0].venv.epsilon == 0.01
    with SelfPlayTrainer("SumoHumans-v0", run, resume=True) as trainer:
        trainer.learn(ROLLOUT * 2)
        assert trainer.members[0].venv.epsilon == 0.01
    store = SnapshotStore(run / "store")
    latest = store.load(("m0", store.latest_version("m0")))
    assert latest.obs_stats is not None and latest.obs_stats.epsilon == 0.01
    assert json.loads((run / "run.json").read_text())["hyperparams"]["norm_epsilon"] == 0.01


@pytest.mark.parametrize("bad", [0, -1e-3, float("inf"), "0.01", True])
def test_bad_epsilons_are_refused_before_anything_is_written(tmp_path, bad):
    message = "norm_epsilon must be a finite number > 0"
    assert_refused_before_run_json(tmp_path / "run", {"norm_epsilon": bad}, message)


def test_the_zoo_entry_passes_the_epsilon_to_vecnormalize_only_when_set():
    plain = "\n".join(_zoo_entry("SumoHumans-v0", "ppo", preset("SumoHumans-v0")))
    assert "epsilon" not in plain
    values = {**preset("SumoHumans-v0"), "norm_epsilon": 0.01}
    (line,) = [x for x in _zoo_entry("SumoHumans-v0", "ppo", values) if "normalize:" in x]
    kwargs = eval(line.split(":", 1)[1].strip().strip('"'))  # as rl-zoo3 reads it
    assert kwargs == {"norm_obs": True, "norm_reward": True, "clip_obs": 10.0, "epsilon": 0.01}


def test_the_cli_flag_sets_the_epsilon(tmp_path, capsys):
    run = tmp_path / "run"
    assert main([*TINY_TRAIN_ARGS, "--run-dir", str(run), "--norm-epsilon", "0.001"]) == 0
    assert json.loads((run / "run.json").read_text())["hyperparams"]["norm_epsilon"] == 0.001
    bad = tmp_path / "bad"
    assert main([*TINY_TRAIN_ARGS, "--run-dir", str(bad), "--norm-epsilon", "0"]) == 2
    assert not bad.exists()
    assert "argument --norm-epsilon: must be a finite number > 0, got 0" in capsys.readouterr().err
