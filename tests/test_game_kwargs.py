"""The ``game_kwargs`` preset key: game keyword arguments for every env of a run."""

from __future__ import annotations

import json

import pytest
from tiny_run import TINY, assert_refused_before_run_json, zoo_entries_setting

from sb3_selfplay.presets import preset
from sb3_selfplay.trainer import SelfPlayTrainer, TrainerError


def _games(trainer):
    return [env.unwrapped.game for env in trainer.members[0].venv.venv.envs]


def test_game_kwargs_reach_every_env_and_survive_a_resume(tmp_path):
    shaping = {"approach_reward_weight": 0.5, "push_reward_weight": 2.0}
    hyper = {**TINY, "game_kwargs": shaping}
    with SelfPlayTrainer("SumoHumans-v0", tmp_path / "run", hyperparams=hyper) as trainer:
        assert [g.push_reward_weight for g in _games(trainer)] == [2.0, 2.0]
        assert [g.approach_reward_weight for g in _games(trainer)] == [0.5, 0.5]
        trainer.learn(64)
        rows = [
            json.loads(line)
            for line in (tmp_path / "run/logs/m0/progress.jsonl").read_text().splitlines()
        ]
        assert rows, "the member logged nothing"
    recorded = json.loads((tmp_path / "run/run.json").read_text())["hyperparams"]
    assert recorded["game_kwargs"] == shaping
    with SelfPlayTrainer("SumoHumans-v0", tmp_path / "run", resume=True) as resumed:
        assert [g.push_reward_weight for g in _games(resumed)] == [2.0, 2.0]


def test_default_game_kwargs_leave_the_paper_reward_but_in_sumo_ants():
    assert preset("SumoHumans-v0")["game_kwargs"] == {}
    # of the default rl-zoo3 entries only Sumo Ants' carries shaping terms (its own recipe)
    assert zoo_entries_setting("push_reward_weight") == ["SumoAnts-v0"]


@pytest.mark.parametrize(
    ("game_kwargs", "message"),
    [
        ({"push_reward_weight": -1.0}, "push_reward_weight must be a finite number"),
        ({"no_such_weight": 1.0}, "no_such_weight"),
        ({"max_steps": 100}, "may not set \\['max_steps'\\]"),
        ({"randomization": 0.5}, "may not set \\['randomization'\\]"),
        ([1, 2], "must be a dict"),
    ],
)
def test_bad_game_kwargs_are_refused_before_anything_is_written(tmp_path, game_kwargs, message):
    assert_refused_before_run_json(tmp_path / "run", {"game_kwargs": game_kwargs}, message)


def test_run_to_goal_refuses_sumo_weights(tmp_path):
    with pytest.raises(TrainerError, match="refused by run-to-goal-ants"):
        SelfPlayTrainer(
            "RunToGoalAnts-v0",
            tmp_path / "run",
            hyperparams={"game_kwargs": {"push_reward_weight": 1.0}},
        )


# ------------------------------------------------------------------------------ the CLI
TRAIN = ["train", "SumoHumans-v0", "--timesteps", "64", "--n-envs", "1", "--n-steps", "32"]


@pytest.mark.parametrize(
    ("value", "needle"),
    [("not json", "expected a JSON object"), ("[1]", "expected a JSON object")],
)
def test_cli_refuses_game_kwargs_that_are_not_a_json_object(tmp_path, capsys, value, needle):
    from sb3_selfplay.cli import main

    assert main([*TRAIN, "--run-dir", str(tmp_path / "r"), "--game-kwargs", value]) == 2
    err = capsys.readouterr().err
    assert "--game-kwargs" in err and needle in err
    assert not (tmp_path / "r").exists()


def test_cli_game_kwargs_reach_the_run(tmp_path, capsys):
    from sb3_selfplay.cli import main

    run = tmp_path / "r"
    bad = main([*TRAIN, "--run-dir", str(run), "--game-kwargs", '{"push_reward_weight": -2}'])
    assert bad == 2
    assert "push_reward_weight must be a finite number" in capsys.readouterr().err
    args = [*TRAIN, "--run-dir", str(run), "--no-progress-bar", "--eval-games", "1"]
    assert main([*args, "--game-kwargs", '{"push_reward_weight": 1.5}']) == 0
    recorded = json.loads((run / "run.json").read_text())["hyperparams"]
    assert recorded["game_kwargs"] == {"push_reward_weight": 1.5}
