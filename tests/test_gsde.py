"""gSDE (SB3's ``use_sde``) as a preset key: off by default, passed to the learner when set,
its values checked, its snapshots played by frozen opponents (SB3's torch path), and carried
into rl-zoo3 entries only when on."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from tiny_run import ROLLOUT, TINY, assert_refused_before_run_json

from sb3_selfplay.opponents import FrozenPolicy
from sb3_selfplay.presets import _zoo_entry, algo_kwargs, preset
from sb3_selfplay.trainer import SelfPlayTrainer


def test_off_by_default_and_passed_to_the_learner_when_set():
    for algo in ("ppo", "recurrentppo"):
        values = preset("SumoAnts-v0", algo)
        assert (values["use_sde"], values["sde_sample_freq"]) == (False, -1)
        kwargs = algo_kwargs(values, algo)
        assert (kwargs["use_sde"], kwargs["sde_sample_freq"]) == (False, -1)
        values.update(use_sde=True, sde_sample_freq=4)
        kwargs = algo_kwargs(values, algo)
        assert (kwargs["use_sde"], kwargs["sde_sample_freq"]) == (True, 4)


@pytest.mark.parametrize(
    "hyperparams, message",
    [
        ({"use_sde": "yes"}, "use_sde must be true or false, got 'yes'"),
        ({"use_sde": 1}, "use_sde must be true or false, got 1"),
        ({"sde_sample_freq": -2}, r"sde_sample_freq must be an integer >= -1, got -2"),
        ({"sde_sample_freq": 2.5}, r"sde_sample_freq must be an integer >= -1, got 2.5"),
        ({"sde_sample_freq": True}, r"sde_sample_freq must be an integer >= -1, got True"),
    ],
)
def test_bad_values_are_refused_before_anything_is_written(tmp_path, hyperparams, message):
    assert_refused_before_run_json(tmp_path / "run", {**TINY, **hyperparams}, message)


def test_a_gsde_run_trains_and_its_snapshots_play_as_opponents(tmp_path):
    run = tmp_path / "run"
    hyperparams = {**TINY, "use_sde": True, "sde_sample_freq": 4, "log_std_init": -3.0}
    with SelfPlayTrainer("SumoHumans-v0", run, hyperparams=hyperparams, max_steps=16) as trainer:
        trainer.learn(ROLLOUT * 2)
        (member,) = trainer.members
        assert member.model.use_sde and member.model.sde_sample_freq == 4
        assert member.model.policy.use_sde
        store = member.store
        versions = store.versions(member.name)
        assert len(versions) >= 2  # the untrained policy and a snapshot per rollout
        snapshot = store.load((member.name, versions[-1]))
    assert snapshot.info.policy_kwargs["use_sde"] is True
    space = snapshot.info.observation_space
    observation = np.random.default_rng(0).normal(size=space.shape).astype(np.float32)
    greedy = FrozenPolicy(snapshot, deterministic=True)
    assert not greedy.lean  # the numpy forward has no gSDE: SB3's torch path plays it
    first = greedy.act(observation)
    assert np.array_equal(first, greedy.act(observation))
    low, high = snapshot.info.action_space.low, snapshot.info.action_space.high
    stochastic = FrozenPolicy(snapshot, deterministic=False)
    # the gSDE noise matrix is drawn at each reset and held within an episode: the same
    # observation gets the same action until the next reset, then another one
    episode = [stochastic.act(observation) for _ in range(2)]
    assert np.array_equal(episode[0], episode[1])
    stochastic.reset()
    after = stochastic.act(observation)
    assert not np.array_equal(episode[0], after)
    for action in (*episode, after):
        assert np.all(action >= low) and np.all(action <= high)


def test_the_zoo_entry_carries_gsde_only_when_on():
    values = preset("SumoAnts-v0")
    entry = "\n".join(_zoo_entry("SumoAnts-v0", "ppo", values))
    assert "use_sde" not in entry and "sde_sample_freq" not in entry
    values.update(use_sde=True, sde_sample_freq=4)
    parsed = yaml.safe_load("\n".join(_zoo_entry("SumoAnts-v0", "ppo", values)))
    hyperparams = parsed["sb3_selfplay/SumoAnts-v0"]
    assert (hyperparams["use_sde"], hyperparams["sde_sample_freq"]) == (True, 4)


def test_a_run_recorded_before_the_keys_existed_resumes_without_gsde(tmp_path):
    run = tmp_path / "run"
    with SelfPlayTrainer("SumoHumans-v0", run, hyperparams=TINY, max_steps=16) as trainer:
        trainer.learn(ROLLOUT)
    config = json.loads((run / "run.json").read_text())
    for key in ("use_sde", "sde_sample_freq"):
        del config["hyperparams"][key]  # as a run.json written before this change
    (run / "run.json").write_text(json.dumps(config))
    with SelfPlayTrainer("SumoHumans-v0", run, resume=True) as trainer:
        (member,) = trainer.members
        assert member.model.num_timesteps == ROLLOUT  # continued from the checkpoint
        trainer.learn(2 * ROLLOUT)
        assert not member.model.use_sde
        assert member.model.num_timesteps == 2 * ROLLOUT
