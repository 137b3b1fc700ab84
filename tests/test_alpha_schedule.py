"""α goes from alpha_start to alpha_end over anneal_timesteps and stays there, in every env."""

from __future__ import annotations

import json

import pytest

from sb3_selfplay.callbacks import SelfPlayCallback, linear_schedule_value
from sb3_selfplay.cli import main
from sb3_selfplay.presets import _zoo_entry, preset
from sb3_selfplay.trainer import SelfPlayTrainer, TrainerError

ROLLOUT = 64  # n_envs 2 x n_steps 32
ANNEAL = ROLLOUT * 3
HYPER = dict(
    n_envs=2,
    n_steps=32,
    batch_size=64,
    n_epochs=1,
    anneal_timesteps=ANNEAL,
    alpha_start=0.8,
    alpha_end=0.4,
)


def _logged_alphas(log) -> list[tuple[int, float]]:
    rows = [json.loads(line) for line in log.read_text().splitlines()]
    return [(r["step"], r["selfplay/alpha"]) for r in rows if "selfplay/alpha" in r]


def test_alpha_falls_to_its_floor_and_stays_there_across_a_resume(tmp_path):
    run = tmp_path / "run"
    with SelfPlayTrainer("SumoAnts-v0", run, hyperparams=HYPER, max_steps=16) as trainer:
        trainer.learn(ROLLOUT * 2)
        alphas = trainer.members[0].venv.get_attr("alpha")
        # pushed at the last rollout's start, at ROLLOUT timesteps
        assert alphas == pytest.approx([linear_schedule_value(0.8, 0.4, ANNEAL, ROLLOUT)] * 2)
    with SelfPlayTrainer("SumoAnts-v0", run, resume=True) as trainer:
        trainer.learn(ROLLOUT * 4)  # past the annealing's end
        assert trainer.members[0].venv.get_attr("alpha") == pytest.approx([0.4, 0.4])
    logged = _logged_alphas(run / "logs" / "m0" / "progress.jsonl")
    assert logged[0][1] == pytest.approx(0.8)
    assert [alpha for _, alpha in logged] == sorted((alpha for _, alpha in logged), reverse=True)
    assert logged[-1][1] == pytest.approx(0.4) and min(a for _, a in logged) == pytest.approx(0.4)


def test_the_preset_anneals_from_one_to_zero():
    values = preset("SumoAnts-v0")
    assert (values["alpha_start"], values["alpha_end"]) == (1.0, 0.0)
    callback = SelfPlayCallback("store")
    assert (callback.annealing.start, callback.annealing.end) == (1.0, 0.0)


@pytest.mark.parametrize(
    "bad",
    [{"alpha_start": 1.5}, {"alpha_end": -0.1}, {"alpha_end": "0.5"}, {"alpha_start": True}],
)
def test_bad_alpha_settings_are_refused_before_anything_is_written(tmp_path, bad):
    run = tmp_path / "run"
    key = next(iter(bad))
    with pytest.raises(TrainerError, match=f"{key} must be a number in \\[0, 1\\]"):
        SelfPlayTrainer("SumoAnts-v0", run, hyperparams=bad)
    assert not (run / "run.json").exists()


def test_the_callback_checks_alpha():
    with pytest.raises(ValueError, match=r"alpha_start must be in \[0, 1\]"):
        SelfPlayCallback("store", alpha_start=2.0)
    with pytest.raises(ValueError, match=r"alpha_end must be in \[0, 1\]"):
        SelfPlayCallback("store", alpha_end=-1.0)


def test_the_zoo_entry_passes_a_non_paper_alpha_to_the_callback():
    values = {**preset("SumoAnts-v0"), "alpha_start": 0.5, "alpha_end": 0.5}
    callback = "\n".join(_zoo_entry("SumoAnts-v0", "ppo", values)).split("SelfPlayCallback:")[1]
    assert "alpha_start: 0.5" in callback and "alpha_end: 0.5" in callback
    plain = "\n".join(_zoo_entry("SumoAnts-v0", "ppo", preset("SumoAnts-v0")))
    assert "alpha_" not in plain


def test_the_cli_flags_set_alpha(tmp_path):
    run = tmp_path / "run"
    args = ["train", "SumoAnts-v0", "--timesteps", "64", "--n-envs", "1", "--n-steps", "32"]
    args += ["--batch-size", "32", "--max-steps", "20", "--eval-games", "2", "--no-progress-bar"]
    args += ["--run-dir", str(run), "--alpha-start", "0.7", "--alpha-end", "0.2"]
    assert main(args) == 0
    hyperparams = json.loads((run / "run.json").read_text())["hyperparams"]
    assert (hyperparams["alpha_start"], hyperparams["alpha_end"]) == (0.7, 0.2)
    assert _logged_alphas(run / "logs" / "m0" / "progress.jsonl")[0][1] == pytest.approx(0.7)
