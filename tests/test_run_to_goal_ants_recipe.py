"""Run to Goal Ants' own recipe (``presets._GAME_RECIPES``): what a default run trains with."""

from __future__ import annotations

import json

import pytest
import yaml
from tiny_run import ROLLOUT, TINY, logged

from sb3_selfplay.callbacks import SelfPlayCallback
from sb3_selfplay.presets import _zoo_entry, preset
from sb3_selfplay.trainer import SelfPlayTrainer


def test_the_preset_holds_the_recipe_for_both_algorithms_and_only_for_run_to_goal_ants():
    for algo in ("ppo", "recurrentppo"):
        values = preset("RunToGoalAnts-v0", algo)
        assert values["seats"] == "separate"
        assert (values["alpha_start"], values["alpha_end"]) == (1.0, 0.2)
        assert values["game_kwargs"] == {"healthy_reward": 4.0}
    humans = preset("RunToGoalHumans-v0")
    assert humans["game_kwargs"] == {} and humans["alpha_end"] == 0.0
    # a fresh dict every call: a caller's edit does not reach the next run
    preset("RunToGoalAnts-v0")["game_kwargs"]["healthy_reward"] = 9.0
    assert preset("RunToGoalAnts-v0")["game_kwargs"] == {"healthy_reward": 4.0}


def test_the_ant_mlp_recipes_collect_longer_rollouts_and_the_other_games_keep_4096():
    # Run to Goal Ants: 16,384 steps a rollout; Sumo Ants: 8,192 (docs/benchmarks.md)
    for env_id, n_steps in (("RunToGoalAnts-v0", 4096), ("SumoAnts-v0", 2048)):
        values = preset(env_id, "ppo")
        assert (values["n_envs"], values["n_steps"], values["batch_size"]) == (4, n_steps, 512)
        # the LSTM keeps its own length (one episode per env and rollout), unmeasured here
        assert preset(env_id, "recurrentppo")["n_steps"] == 512
        entry = yaml.safe_load("\n".join(_zoo_entry(env_id, "ppo", values)))
        assert entry[f"sb3_selfplay/{env_id}"]["n_steps"] == n_steps
    for env_id in ("RunToGoalHumans-v0", "SumoHumans-v0", "KickAndDefendKicker-v0"):
        assert preset(env_id, "ppo")["n_steps"] == 1024


def test_a_default_run_anneals_to_the_floor_and_pays_the_larger_survive_term(tmp_path):
    run = tmp_path / "run"
    # the annealing ends after two rollouts, so the third and fourth log the floor
    hyperparams = {**TINY, "anneal_timesteps": ROLLOUT * 2}
    with SelfPlayTrainer("RunToGoalAnts-v0", run, hyperparams=hyperparams, max_steps=16) as trainer:
        trainer.learn(ROLLOUT * 4)
        names = [member.name for member in trainer.members]
        games = [env.unwrapped.game for m in trainer.members for env in m.venv.venv.envs]
        alphas = [env.unwrapped.alpha for m in trainer.members for env in m.venv.venv.envs]
    assert names == ["agent0-0", "agent1-0"]
    assert all(game.healthy_reward == 4.0 for game in games)
    for name in names:
        logged_alphas = [alpha for _, alpha in logged(run, "selfplay/alpha", name)]
        assert logged_alphas[0] > 0.5  # it starts near 1
        assert logged_alphas[-2:] == pytest.approx([0.2, 0.2])  # and stays at the floor
        assert min(logged_alphas) == pytest.approx(0.2)
    assert alphas == pytest.approx([0.2] * len(alphas))  # what the envs pay with
    recorded = json.loads((run / "run.json").read_text())["hyperparams"]
    assert recorded["alpha_end"] == 0.2 and recorded["game_kwargs"] == {"healthy_reward": 4.0}


def test_the_zoo_entry_carries_the_recipe_to_the_callback_and_the_envs():
    values = preset("RunToGoalAnts-v0")
    parsed = yaml.safe_load("\n".join(_zoo_entry("RunToGoalAnts-v0", "ppo", values)))
    entry = parsed["sb3_selfplay/RunToGoalAnts-v0"]
    assert entry["env_kwargs"]["healthy_reward"] == 4.0
    kwargs = entry["callback"][0]["sb3_selfplay.callbacks.SelfPlayCallback"]
    callback = SelfPlayCallback("store", **kwargs)  # what rl-zoo3 builds from the entry
    assert (callback.annealing.start, callback.annealing.end) == (1.0, 0.2)
