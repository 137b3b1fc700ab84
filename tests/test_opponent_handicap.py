"""The opponent handicap: a lighter opponent whose masses rise to the game's own over the
curriculum, in the game, the view, the callback, the trainer, the CLI and rl-zoo3's entry."""

from __future__ import annotations

import json

import numpy as np
import pytest
from sb3_selfplay.envs import make_game
from tiny_run import ROLLOUT, TINY, TINY_TRAIN_ARGS, assert_refused_before_run_json, logged

from sb3_selfplay.callbacks import SelfPlayCallback, linear_schedule_value
from sb3_selfplay.cli import main
from sb3_selfplay.presets import _zoo_entry, preset
from sb3_selfplay.trainer import SelfPlayTrainer
from sb3_selfplay.view import SelfPlayEnv

CURRICULUM = ROLLOUT * 3
HYPER = dict(TINY, curriculum_timesteps=CURRICULUM, opponent_mass_start=0.25)


def _masses(game, seat: int) -> tuple[np.ndarray, np.ndarray]:
    bodies = game.agents[seat].body_ids
    return game.model.body_mass[bodies].copy(), game.model.body_inertia[bodies].copy()


def test_the_game_scales_one_seat_from_its_built_masses():
    game = make_game("sumo-ants", parallel=False)
    built = [_masses(game, seat) for seat in (0, 1)]
    game.set_mass_scale(1, 0.5)
    game.set_mass_scale(1, 0.5)  # relative to the game as built: no compounding
    mass, inertia = _masses(game, 1)
    np.testing.assert_allclose(mass, built[1][0] * 0.5)
    np.testing.assert_allclose(inertia, built[1][1] * 0.5)
    np.testing.assert_array_equal(_masses(game, 0)[0], built[0][0])
    assert game.mass_scales == [1.0, 0.5]
    game.set_mass_scale(1, 1.0)
    np.testing.assert_array_equal(_masses(game, 1)[0], built[1][0])


@pytest.mark.parametrize("bad", [0.0, -0.5, 1.5, float("nan"), "heavy"])
def test_bad_mass_scales_are_refused(bad):
    game = make_game("sumo-ants", parallel=False)
    with pytest.raises(ValueError, match=r"mass scale must be (a number )?in \(0, 1\]"):
        game.set_mass_scale(0, bad)
    with pytest.raises(ValueError, match="seat must be 0 or 1"):
        game.set_mass_scale(2, 0.5)


def _slide(scale: float) -> float:
    """How far a motionless ant's torso slides under 25 steps of the same sideways force."""
    game = make_game("sumo-ants", parallel=False, randomization=0.0)
    game.set_mass_scale(1, scale)
    game.reset(seed=0)
    zero = [np.zeros(space.shape) for space in game.action_spaces]
    for _ in range(120):  # land
        game.step(zero)
    torso = game.agents[1].body_ids[0]
    start = game.data.xpos[torso, :2].copy()
    game.data.xfrc_applied[torso, 1] = 6.0  # newtons, along y (away from the other ant)
    for _ in range(25):
        game.step(zero)
    return float(np.linalg.norm(game.data.xpos[torso, :2] - start))


def test_a_lighter_ant_slides_further_under_the_same_push():
    heavy, light = _slide(1.0), _slide(0.25)
    assert light > 3 * heavy and light > 0.1


def test_the_view_lightens_the_opponent_whichever_seat_the_learner_draws():
    env = SelfPlayEnv("sumo-ants", opponent="zero", seat="random", opponent_mass_scale=0.3)
    seats = set()
    for seed in range(8):
        env.reset(seed=seed)
        seats.add(env.seat)
        assert env.game.mass_scales[env.seat] == 1.0
        assert env.game.mass_scales[1 - env.seat] == pytest.approx(0.3)
    assert seats == {0, 1}
    env.set_opponent_mass_scale(1.0)
    env.reset(seed=0)
    assert env.game.mass_scales == [1.0, 1.0]
    with pytest.raises(ValueError, match=r"opponent_mass_scale must be in \(0, 1\]"):
        SelfPlayEnv("sumo-ants", opponent_mass_scale=0.0)


def test_the_callback_needs_a_length_for_the_rise_and_adds_nothing_by_default():
    assert SelfPlayCallback("store").handicap is None
    with pytest.raises(ValueError, match="opponent_mass_start below 1 needs"):
        SelfPlayCallback("store", opponent_mass_start=0.5)
    with pytest.raises(ValueError, match=r"opponent_mass_start must be in \(0, 1\]"):
        SelfPlayCallback("store", opponent_mass_start=0.0, curriculum_timesteps=10)
    callback = SelfPlayCallback("store", opponent_mass_start=0.5, curriculum_timesteps=10)
    assert callback.handicap is not None and callback.handicap.timesteps == 10


def test_the_scale_rises_to_one_over_the_curriculum_across_a_resume(tmp_path):
    run = tmp_path / "run"
    with SelfPlayTrainer("SumoHumans-v0", run, hyperparams=HYPER, max_steps=16) as trainer:
        trainer.learn(ROLLOUT * 2)
        scales = trainer.members[0].venv.get_attr("opponent_mass_scale")
        # pushed at the last rollout's start, at ROLLOUT timesteps
        expected = linear_schedule_value(0.25, 1.0, CURRICULUM, ROLLOUT)
        assert scales == pytest.approx([expected] * 2)
    with SelfPlayTrainer("SumoHumans-v0", run, resume=True) as trainer:
        trainer.learn(ROLLOUT * 4)  # past the curriculum's end
        assert trainer.members[0].venv.get_attr("opponent_mass_scale") == [1.0, 1.0]
    scales = [scale for _, scale in logged(run, "selfplay/opponent_mass")]
    assert scales[0] == pytest.approx(0.25) and scales[-1] == 1.0
    assert scales == sorted(scales)


@pytest.mark.parametrize(
    ("bad", "message"),
    [
        ({"opponent_mass_start": 0.0}, r"opponent_mass_start must be a number in \(0, 1\]"),
        ({"opponent_mass_start": 2.0}, r"opponent_mass_start must be a number in \(0, 1\]"),
        ({"opponent_mass_start": "0.5"}, r"opponent_mass_start must be a number in \(0, 1\]"),
        (
            {"opponent_mass_start": 0.5, "curriculum_timesteps": 0},
            "rises to 1 over curriculum_timesteps, which is 0",
        ),
    ],
)
def test_bad_handicaps_are_refused_before_anything_is_written(tmp_path, bad, message):
    assert_refused_before_run_json(tmp_path / "run", bad, message)


def test_the_preset_has_no_handicap_and_the_zoo_entry_writes_one_only_when_set():
    assert preset("SumoHumans-v0")["opponent_mass_start"] == 1.0
    plain = "\n".join(_zoo_entry("SumoHumans-v0", "ppo", preset("SumoHumans-v0")))
    assert "opponent_mass" not in plain
    values = {**preset("SumoHumans-v0"), "opponent_mass_start": 0.25}
    callback = "\n".join(_zoo_entry("SumoHumans-v0", "ppo", values)).split("SelfPlayCallback:")[1]
    assert "opponent_mass_start: 0.25" in callback


def test_the_cli_flag_sets_the_handicap(tmp_path, capsys):
    run = tmp_path / "run"
    args = [*TINY_TRAIN_ARGS, "--curriculum-timesteps", "1000"]
    assert main([*args, "--run-dir", str(run), "--opponent-mass-start", "0.4"]) == 0
    assert json.loads((run / "run.json").read_text())["hyperparams"]["opponent_mass_start"] == 0.4
    assert logged(run, "selfplay/opponent_mass")[0][1] == pytest.approx(0.4)
    bad = tmp_path / "bad"
    assert main([*args, "--run-dir", str(bad), "--opponent-mass-start", "0"]) == 2
    assert not bad.exists()
    assert "argument --opponent-mass-start: value must be in (0, 1], got '0'" in (
        capsys.readouterr().err
    )
