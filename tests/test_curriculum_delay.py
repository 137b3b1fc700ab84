"""The randomization curriculum's delay: the level holds at its start for a number of timesteps
before it rises, in the callback, the trainer (across a resume), the CLI and rl-zoo3's entry."""

from __future__ import annotations

import json

import pytest
from tiny_run import ROLLOUT, TINY, TINY_TRAIN_ARGS, assert_refused_before_run_json, logged

from sb3_selfplay.callbacks import RandomizationCurriculum, SelfPlayCallback
from sb3_selfplay.cli import main
from sb3_selfplay.presets import _zoo_entry, preset
from sb3_selfplay.trainer import SelfPlayTrainer

DELAY = ROLLOUT * 2
CURRICULUM = ROLLOUT * 2
HYPER = dict(TINY, curriculum_timesteps=CURRICULUM, curriculum_delay_timesteps=DELAY)


def test_the_level_holds_through_the_delay_then_rises_over_the_curriculum():
    curriculum = RandomizationCurriculum(1000, start=0.2, end=1.0, delay_timesteps=500)
    assert [curriculum.value_at(t) for t in (0, 250, 499)] == [0.2, 0.2, 0.2]
    assert curriculum.value_at(1000) == pytest.approx(0.6)
    assert curriculum.value_at(1500) == curriculum.value_at(10_000) == 1.0
    plain = RandomizationCurriculum(1000, start=0.2, end=1.0)
    assert plain.value_at(500) == pytest.approx(0.6)


@pytest.mark.parametrize("bad", [-1, 2.5, "100", True, float("inf"), float("nan")])
def test_bad_delays_are_refused(bad):
    with pytest.raises(ValueError, match="delay_timesteps must be an integer >= 0"):
        RandomizationCurriculum(1000, delay_timesteps=bad)
    with pytest.raises(ValueError, match="curriculum_delay_timesteps must be an integer >= 0"):
        SelfPlayCallback("store", curriculum_timesteps=1000, curriculum_delay_timesteps=bad)


def test_the_callback_passes_the_delay_and_needs_a_curriculum_for_it():
    callback = SelfPlayCallback("store", curriculum_timesteps=1000, curriculum_delay_timesteps=300)
    assert callback.curriculum is not None and callback.curriculum.delay == 300
    assert SelfPlayCallback("store", curriculum_timesteps=1000).curriculum.delay == 0
    with pytest.raises(ValueError, match="curriculum_delay_timesteps needs curriculum_timesteps"):
        SelfPlayCallback("store", curriculum_delay_timesteps=300)


def test_the_trained_level_stays_at_zero_through_the_delay_across_a_resume(tmp_path):
    run = tmp_path / "run"
    with SelfPlayTrainer("SumoHumans-v0", run, hyperparams=HYPER, max_steps=16) as trainer:
        trainer.learn(ROLLOUT * 3)
    with SelfPlayTrainer("SumoHumans-v0", run, resume=True) as trainer:
        trainer.learn(ROLLOUT * 6)  # past the delay and the rise
    levels = logged(run, "selfplay/randomization")
    # pushed at each rollout's start: at 0, 64 and 128 timesteps (the delay's end), then rising
    values = [value for _, value in levels]
    assert values[:3] == [0.0, 0.0, 0.0]
    assert values[3] == pytest.approx(0.5)  # 192 timesteps: halfway through the rise
    assert values[-1] == 1.0
    assert values == sorted(values)
    assert (
        json.loads((run / "run.json").read_text())["hyperparams"]["curriculum_delay_timesteps"]
        == DELAY
    )


@pytest.mark.parametrize(
    ("bad", "message"),
    [
        ({"curriculum_delay_timesteps": -5}, "curriculum_delay_timesteps must be an integer >= 0"),
        ({"curriculum_delay_timesteps": 1.5}, "curriculum_delay_timesteps must be an integer >= 0"),
        ({"curriculum_delay_timesteps": "9"}, "curriculum_delay_timesteps must be an integer >= 0"),
        (
            {"curriculum_delay_timesteps": 100, "curriculum_timesteps": 0},
            "delays the rise over curriculum_timesteps, which is 0",
        ),
    ],
)
def test_bad_delays_are_refused_before_anything_is_written(tmp_path, bad, message):
    assert_refused_before_run_json(tmp_path / "run", bad, message)


def test_the_preset_has_no_delay_and_the_zoo_entry_writes_one_only_when_set():
    assert preset("SumoHumans-v0")["curriculum_delay_timesteps"] == 0
    assert "curriculum_delay" not in "\n".join(
        _zoo_entry("SumoHumans-v0", "ppo", preset("SumoHumans-v0"))
    )
    values = {**preset("SumoHumans-v0"), "curriculum_delay_timesteps": 1_500_000}
    callback = "\n".join(_zoo_entry("SumoHumans-v0", "ppo", values)).split("SelfPlayCallback:")[1]
    assert "        curriculum_delay_timesteps: 1500000" in callback.splitlines()


def test_the_cli_flag_sets_the_delay(tmp_path, capsys):
    run = tmp_path / "run"
    args = [*TINY_TRAIN_ARGS, "--curriculum-timesteps", "1000"]
    assert main([*args, "--run-dir", str(run), "--curriculum-delay-timesteps", "5000"]) == 0
    hyper = json.loads((run / "run.json").read_text())["hyperparams"]
    assert hyper["curriculum_delay_timesteps"] == 5000
    assert {value for _, value in logged(run, "selfplay/randomization")} == {0.0}
    bad = tmp_path / "bad"
    assert main([*args, "--run-dir", str(bad), "--curriculum-delay-timesteps", "-1"]) == 2
    assert not bad.exists()
    assert "--curriculum-delay-timesteps" in capsys.readouterr().err


def test_the_first_episodes_already_play_the_curriculum_level(tmp_path):
    """SB3 resets the envs before any callback runs; the trainer primes them first, so no
    episode of a run whose curriculum starts at 0 is played at the envs' default level 1."""
    with SelfPlayTrainer("SumoHumans-v0", tmp_path / "run", hyperparams=HYPER) as trainer:
        trainer.learn(ROLLOUT)  # inside the delay: every episode at level 0
        venv = trainer.members[0].venv
        radius = venv.observation_space.shape[0] - 4  # Sumo's ring radius
        # the running variance starts at 1 with a weight of 1e-4 samples: what is left of it
        assert venv.obs_rms.var[radius] < 1e-4
        assert venv.obs_rms.mean[radius] == pytest.approx(2.5, abs=1e-3)  # humanoids' middle ring


def test_prime_gives_plain_sb3_envs_the_schedules_values_before_the_first_reset():
    from stable_baselines3.common.vec_env import DummyVecEnv

    from sb3_selfplay.view import SelfPlayEnv

    venv = DummyVecEnv([lambda: SelfPlayEnv("sumo-ants", opponent="zero")] * 2)
    callback = SelfPlayCallback(
        "store", curriculum_timesteps=1000, curriculum_delay_timesteps=200, opponent_mass_start=0.2
    )
    callback.prime(venv, 600)
    assert [env.game.randomization for env in venv.envs] == [pytest.approx(0.4)] * 2
    assert venv.get_attr("opponent_mass_scale") == [pytest.approx(0.2 + 0.8 * 600 / 1000)] * 2
    SelfPlayCallback("store").prime(venv, 600)  # no curriculum, no handicap: nothing changes
    assert [env.game.randomization for env in venv.envs] == [pytest.approx(0.4)] * 2
