"""α goes from alpha_start to alpha_end over anneal_timesteps and stays there, in every env."""

from __future__ import annotations

import json

import pytest
from tiny_run import ROLLOUT, TINY, TINY_TRAIN_ARGS, assert_refused_before_run_json, logged

from sb3_selfplay.callbacks import SelfPlayCallback, linear_schedule_value
from sb3_selfplay.cli import main
from sb3_selfplay.presets import _zoo_entry, preset
from sb3_selfplay.trainer import SelfPlayTrainer

ANNEAL = ROLLOUT * 3
HYPER = dict(TINY, anneal_timesteps=ANNEAL, alpha_start=0.8, alpha_end=0.4)


def test_alpha_falls_to_its_floor_and_stays_there_across_a_resume(tmp_path):
    run = tmp_path / "run"
    with SelfPlayTrainer("SumoHumans-v0", run, hyperparams=HYPER, max_steps=16) as trainer:
        trainer.learn(ROLLOUT * 2)
        alphas = trainer.members[0].venv.get_attr("alpha")
        # pushed at the last rollout's start, at ROLLOUT timesteps
        assert alphas == pytest.approx([linear_schedule_value(0.8, 0.4, ANNEAL, ROLLOUT)] * 2)
    with SelfPlayTrainer("SumoHumans-v0", run, resume=True) as trainer:
        trainer.learn(ROLLOUT * 4)  # past the annealing's end
        assert trainer.members[0].venv.get_attr("alpha") == pytest.approx([0.4, 0.4])
    alphas = [alpha for _, alpha in logged(run, "selfplay/alpha")]
    assert alphas[0] == pytest.approx(0.8)
    assert alphas == sorted(alphas, reverse=True)
    assert alphas[-1] == pytest.approx(0.4) and min(alphas) == pytest.approx(0.4)


def test_the_preset_anneals_from_one_to_zero():
    values = preset("SumoHumans-v0")
    assert (values["alpha_start"], values["alpha_end"]) == (1.0, 0.0)
    callback = SelfPlayCallback("store")
    assert (callback.annealing.start, callback.annealing.end) == (1.0, 0.0)


@pytest.mark.parametrize(
    "bad",
    [{"alpha_start": 1.5}, {"alpha_end": -0.1}, {"alpha_end": "0.5"}, {"alpha_start": True}],
)
def test_bad_alpha_settings_are_refused_before_anything_is_written(tmp_path, bad):
    key = next(iter(bad))
    assert_refused_before_run_json(tmp_path / "run", bad, f"{key} must be a number in \\[0, 1\\]")


def test_the_callback_checks_alpha():
    with pytest.raises(ValueError, match=r"alpha_start must be in \[0, 1\]"):
        SelfPlayCallback("store", alpha_start=2.0)
    with pytest.raises(ValueError, match=r"alpha_end must be in \[0, 1\]"):
        SelfPlayCallback("store", alpha_end=-1.0)


def test_the_zoo_entry_passes_a_non_paper_alpha_to_the_callback():
    values = {**preset("SumoHumans-v0"), "alpha_start": 0.5, "alpha_end": 0.5}
    callback = "\n".join(_zoo_entry("SumoHumans-v0", "ppo", values)).split("SelfPlayCallback:")[1]
    assert "alpha_start: 0.5" in callback and "alpha_end: 0.5" in callback
    plain = "\n".join(_zoo_entry("SumoHumans-v0", "ppo", preset("SumoHumans-v0")))
    assert "alpha_" not in plain


def test_the_cli_flags_set_alpha(tmp_path):
    run = tmp_path / "run"
    flags = ["--alpha-start", "0.7", "--alpha-end", "0.2"]
    assert main([*TINY_TRAIN_ARGS, "--run-dir", str(run), *flags]) == 0
    hyperparams = json.loads((run / "run.json").read_text())["hyperparams"]
    assert (hyperparams["alpha_start"], hyperparams["alpha_end"]) == (0.7, 0.2)
    assert logged(run, "selfplay/alpha")[0][1] == pytest.approx(0.7)
