"""The learning-rate decay follows each policy's own timesteps, across learn calls and resumes."""

from __future__ import annotations

import gymnasium
import pytest
from stable_baselines3 import PPO
from tiny_run import ROLLOUT, TINY, assert_refused_before_run_json, logged

from sb3_selfplay.callbacks import LearningRateDecay, SelfPlayCallback, linear_schedule_value
from sb3_selfplay.presets import preset
from sb3_selfplay.trainer import SelfPlayTrainer

DECAY = ROLLOUT * 6
HYPER = dict(TINY, learning_rate=1e-3, learning_rate_final=1e-4, learning_rate_timesteps=DECAY)


def _expected(step: int) -> float:
    return linear_schedule_value(1e-3, 1e-4, DECAY, step)


def test_the_rate_decays_once_over_a_resumed_run(tmp_path):
    run = tmp_path / "run"
    with SelfPlayTrainer("SumoHumans-v0", run, hyperparams=HYPER, max_steps=16) as trainer:
        trainer.learn(ROLLOUT * 3)
        model = trainer.members[0].model
        # the optimizer runs at the rate of the rollout just trained on
        assert model.policy.optimizer.param_groups[0]["lr"] == pytest.approx(_expected(ROLLOUT * 3))
        first = logged(run, "train/learning_rate")
    with SelfPlayTrainer("SumoHumans-v0", run, resume=True) as trainer:
        trainer.learn(ROLLOUT * 8)  # past the decay's end
        model = trainer.members[0].model
        assert model.policy.optimizer.param_groups[0]["lr"] == pytest.approx(1e-4)
    rates = logged(run, "train/learning_rate")
    assert len(rates) > len(first) >= 2
    # SB3 logs a rollout's row before its update: the rate shown is the previous update's
    for step, rate in rates:  # each update's rate is the whole run's line at its timestep
        assert rate == pytest.approx(_expected(step - ROLLOUT), rel=1e-6), (step, rate)
    # it did not start again at the preset's rate after the resume
    assert rates[len(first)][1] < first[-1][1]
    assert rates[-1][1] == pytest.approx(1e-4)


def test_the_preset_keeps_a_constant_rate(tmp_path):
    values = preset("SumoHumans-v0")
    assert values["learning_rate_final"] is None and values["learning_rate_timesteps"] is None
    hyper = {k: v for k, v in HYPER.items() if not k.startswith("learning_rate_")}
    with SelfPlayTrainer("SumoHumans-v0", tmp_path / "run", hyperparams=hyper, max_steps=16) as t:
        assert t.members[0].callback.learning_rate is None
        t.learn(ROLLOUT * 2)
    rates = logged(tmp_path / "run", "train/learning_rate")
    assert rates and all(rate == pytest.approx(1e-3) for _, rate in rates)


def test_plain_sb3_learn_calls_decay_once(tmp_path):
    env = gymnasium.make("sb3_selfplay/SumoHumans-v0", max_steps=16)
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=64, n_epochs=1, learning_rate=1e-3)
    callback = SelfPlayCallback(
        str(tmp_path / "store"), learning_rate_final=1e-4, learning_rate_timesteps=DECAY
    )
    model.learn(ROLLOUT * 2, callback=callback)
    model.learn(ROLLOUT * 2, callback=callback, reset_num_timesteps=False)
    # SB3's own schedule would restart with the second call; this one is at 4 of 6 rollouts
    assert callback.learning_rate is not None
    assert callback.learning_rate.value == pytest.approx(_expected(ROLLOUT * 4))
    assert model.policy.optimizer.param_groups[0]["lr"] == pytest.approx(_expected(ROLLOUT * 4))
    env.close()


@pytest.mark.parametrize(
    "bad, message",
    [
        ({"learning_rate_final": 1e-4}, "go together"),
        ({"learning_rate_timesteps": 1000}, "go together"),
        ({"learning_rate_final": -1.0, "learning_rate_timesteps": 10}, "must be a number > 0"),
        ({"learning_rate_final": "1e-4", "learning_rate_timesteps": 10}, "must be a number > 0"),
        ({"learning_rate_final": 1e-4, "learning_rate_timesteps": 0}, "integer >= 1"),
        ({"learning_rate_final": 1e-4, "learning_rate_timesteps": 2.5}, "integer >= 1"),
        ({"learning_rate_final": 1e-4, "learning_rate_timesteps": "many"}, "integer >= 1"),
    ],
)
def test_bad_decay_settings_are_refused_before_anything_is_written(tmp_path, bad, message):
    assert_refused_before_run_json(tmp_path / "run", bad, message)


def test_the_callback_checks_its_arguments():
    with pytest.raises(ValueError, match="final learning rate must be a number > 0"):
        LearningRateDecay(0.0, 100)
    with pytest.raises(ValueError, match="integer >= 1"):
        LearningRateDecay(1e-4, 0)
    with pytest.raises(ValueError, match="needs learning_rate_timesteps"):
        SelfPlayCallback("store", learning_rate_final=1e-4)
    with pytest.raises(ValueError, match="without learning_rate_final"):
        SelfPlayCallback("store", learning_rate_timesteps=100)


def test_the_zoo_entry_passes_the_decay_to_the_callback():
    from sb3_selfplay.presets import _zoo_entry

    values = {**preset("SumoHumans-v0"), "learning_rate_final": 3e-5, "learning_rate_timesteps": 9}
    text = "\n".join(_zoo_entry("SumoHumans-v0", "ppo", values))
    callback = text.split("SelfPlayCallback:")[1]
    assert "learning_rate_final: !!float 3e-05" in callback
    assert "learning_rate_timesteps: 9" in callback
    plain = "\n".join(_zoo_entry("SumoHumans-v0", "ppo", preset("SumoHumans-v0")))
    assert "learning_rate_final" not in plain
