"""Sumo Ants' own recipe (``presets._GAME_RECIPES``): what a default run of it trains with."""

from __future__ import annotations

import json

import yaml
from tiny_run import ROLLOUT, TINY, logged

from sb3_selfplay.callbacks import SelfPlayCallback
from sb3_selfplay.cli import main
from sb3_selfplay.presets import _zoo_entry, preset
from sb3_selfplay.trainer import SelfPlayTrainer

SHAPING = {
    "gap_cost_weight": 1.0,
    "push_reward_weight": 3.0,
    "reset_noise_floor": 1.0,
    "healthy_reward": 4.0,
}
#: the preset's game kwargs: the shaping terms and the ring's half turn, which lets its one
#: policy play both seats
GAME_KWARGS = {**SHAPING, "seat_symmetric_observation": True}


def test_the_preset_holds_the_recipe_for_both_algorithms_and_only_for_sumo_ants():
    for algo in ("ppo", "recurrentppo"):
        values = preset("SumoAnts-v0", algo)
        assert values["seats"] == "shared"
        assert (values["alpha_start"], values["alpha_end"]) == (0.5, 0.5)
        assert values["game_kwargs"] == GAME_KWARGS
        assert values["fixed_opponents_start"] == {"zero": 1.0}
        assert values["fixed_opponents"] == {"zero": 0.25}
        assert values["opponent_mass_start"] == 0.25
        assert values["curriculum_delay_timesteps"] == 1_000_000
        assert values["norm_epsilon"] == 0.01
    humans = preset("SumoHumans-v0")
    assert humans["game_kwargs"] == {} and humans["seats"] == "shared"
    assert (humans["alpha_start"], humans["alpha_end"]) == (1.0, 0.0)
    # a fresh dict every call: a caller's edit does not reach the next run
    preset("SumoAnts-v0")["game_kwargs"]["healthy_reward"] = 9.0
    assert preset("SumoAnts-v0")["game_kwargs"] == GAME_KWARGS


def test_a_default_run_trains_one_half_turn_policy_against_a_light_zero_in_the_fixed_world(
    tmp_path,
):
    run = tmp_path / "run"
    with SelfPlayTrainer("SumoAnts-v0", run, hyperparams=TINY, max_steps=16) as trainer:
        trainer.learn(ROLLOUT * 2)
        names = [member.name for member in trainer.members]
        seen = {m.name: set(m.callback.outcomes.opponents) for m in trainer.members}
        games = [env.unwrapped.game for m in trainer.members for env in m.venv.venv.envs]
        scales = [
            env.unwrapped.opponent_mass_scale for m in trainer.members for env in m.venv.venv.envs
        ]
        epsilons = {m.name: m.venv.epsilon for m in trainer.members}
    assert names == ["m0"]  # one policy for both seats
    assert all(opponents == {"zero"} for opponents in seen.values()), seen  # inside the 1M
    assert all(g.gap_cost_weight == 1.0 and g.push_reward_weight == 3.0 for g in games)
    assert all(g.healthy_reward == 4.0 and g.reset_noise_floor == 1.0 for g in games)
    assert all(g.seat_symmetric_observation for g in games)
    assert all(scale < 0.3 for scale in scales)  # the handicap starts at 0.25
    assert epsilons == {"m0": 0.01}
    for name in names:
        assert {level for _, level in logged(run, "selfplay/randomization", name)} == {0.0}
        assert {alpha for _, alpha in logged(run, "selfplay/alpha", name)} == {0.5}
    recorded = json.loads((run / "run.json").read_text())["hyperparams"]
    assert recorded["game_kwargs"] == GAME_KWARGS and recorded["seats"] == "shared"


def test_the_zoo_entry_carries_the_recipe_to_the_callback_and_the_envs():
    parsed = yaml.safe_load("\n".join(_zoo_entry("SumoAnts-v0", "ppo", preset("SumoAnts-v0"))))
    entry = parsed["sb3_selfplay/SumoAnts-v0"]
    assert {key: entry["env_kwargs"][key] for key in SHAPING} == SHAPING
    assert entry["env_kwargs"]["fixed_opponents"] == {"zero": 0.25}
    # rl-zoo3's one model plays both seats, as the trainer's one policy: through the half turn
    assert entry["env_kwargs"]["seat"] == "random"
    assert entry["env_kwargs"]["seat_symmetric_observation"] is True
    assert "epsilon=0.01" in entry["normalize"]
    kwargs = entry["callback"][0]["sb3_selfplay.callbacks.SelfPlayCallback"]
    callback = SelfPlayCallback("store", **kwargs)  # what rl-zoo3 builds from the entry
    assert (callback.annealing.start, callback.annealing.end) == (0.5, 0.5)
    assert callback.opponent_mix.value_at(999_999) == {"zero": 1.0}
    assert callback.opponent_mix.value_at(2_000_000) == {"zero": 0.25}


def test_the_cli_plays_a_default_runs_snapshot_in_its_half_turn_game(tmp_path, capsys):
    run = tmp_path / "run"
    with SelfPlayTrainer("SumoAnts-v0", run, hyperparams=TINY, max_steps=16) as trainer:
        trainer.learn(ROLLOUT)
        final = str(trainer.save_finals()["m0"])
    short = ["--games", "2", "--max-steps", "5", "--no-progress-bar"]
    # no --game-kwargs: the snapshot's game tag (sumo-ants:half-turn) says how to build it
    assert main(["evaluate", "sumo-ants", final, "random", *short]) == 0
    assert "2 games:" in capsys.readouterr().out
    assert main(["crossplay", "sumo-ants", final, "random", *short]) == 0
    # --game-kwargs wins over the tag: the paper's game refuses the snapshot, naming both games
    assert main(["evaluate", "sumo-ants", final, "random", "--game-kwargs", "{}", *short]) == 2
    assert "sumo-ants:half-turn" in capsys.readouterr().err
