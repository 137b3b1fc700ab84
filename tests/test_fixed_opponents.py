"""Built-in players mixed into the opponent draw (``fixed_opponents``)."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy
from tiny_run import TINY, zoo_entries_setting

from sb3_selfplay.opponents import FrozenPolicy, RandomOpponent, ZeroOpponent
from sb3_selfplay.presets import preset
from sb3_selfplay.sampling import OpponentSampler
from sb3_selfplay.store import SnapshotStore
from sb3_selfplay.trainer import SelfPlayTrainer, TrainerError
from sb3_selfplay.view import SelfPlayEnv

OBS_SPACE = spaces.Box(-np.inf, np.inf, shape=(3,), dtype=np.float32)
ACT_SPACE = spaces.Box(-2.0, 2.0, shape=(1,), dtype=np.float32)


def _store(root: Path, versions: int = 3) -> SnapshotStore:
    store = SnapshotStore(root)
    policy = ActorCriticPolicy(OBS_SPACE, ACT_SPACE, lambda _: 3e-4, net_arch=[4])
    for version in range(1, versions + 1):
        store.save(policy, timestep=1000 * version, name="main")
    return store


def _sampler(root: Path, **kwargs) -> OpponentSampler:
    return OpponentSampler(root, observation_space=OBS_SPACE, action_space=ACT_SPACE, **kwargs)


def _kinds(sampler: OpponentSampler, draws: int, seed: int = 0) -> Counter:
    rng = np.random.default_rng(seed)
    return Counter(type(sampler.sample(rng)).__name__ for _ in range(draws))


def test_shares_are_played_in_proportion_and_the_rest_from_the_store(tmp_path):
    _store(tmp_path)
    sampler = _sampler(tmp_path, delta=0.0, fixed_opponents={"zero": 0.2, "random": 0.1})
    draws = 3000
    kinds = _kinds(sampler, draws)
    assert set(kinds) == {"ZeroOpponent", "RandomOpponent", "FrozenPolicy"}
    for kind, share in (("ZeroOpponent", 0.2), ("RandomOpponent", 0.1), ("FrozenPolicy", 0.7)):
        sigma = (draws * share * (1 - share)) ** 0.5
        assert abs(kinds[kind] - draws * share) < 5 * sigma, (kind, kinds)


def test_a_fixed_draw_records_no_snapshot(tmp_path):
    _store(tmp_path)
    sampler = _sampler(tmp_path, fixed_opponents={"zero": 1.0})
    opponent = sampler.sample(np.random.default_rng(0))
    assert isinstance(opponent, ZeroOpponent)
    assert sampler.last_opponent_name == "zero"
    assert sampler.last_opponent_path is None and sampler.last_opponent_version is None


def test_without_shares_the_draws_are_those_of_the_paper_sampling(tmp_path):
    _store(tmp_path, versions=6)
    plain, empty = _sampler(tmp_path, delta=0.0), _sampler(tmp_path, delta=0.0, fixed_opponents={})
    rng_a, rng_b = np.random.default_rng(7), np.random.default_rng(7)
    for _ in range(50):
        a, b = plain.sample(rng_a), empty.sample(rng_b)
        assert isinstance(a, FrozenPolicy) and a.name == b.name


def test_a_full_share_plays_even_before_the_first_snapshot(tmp_path):
    sampler = _sampler(tmp_path / "empty", initial_opponent="random", fixed_opponents={"zero": 1})
    assert all(isinstance(sampler.sample(), ZeroOpponent) for _ in range(5))


@pytest.mark.parametrize(
    ("shares", "error", "match"),
    [
        ({"zeros": 0.1}, ValueError, r"unknown opponent 'zeros'; expected one of \['zero'"),
        ({"zero": 1.5}, ValueError, r"fixed_opponents\['zero'\] must be in \[0, 1\]"),
        ({"zero": float("nan")}, ValueError, r"fixed_opponents\['zero'\]"),
        ({"zero": 0.6, "random": 0.5}, ValueError, "sum to more than 1"),
        (["zero"], TypeError, "must map opponent names to shares"),
    ],
)
def test_bad_shares_are_refused_naming_the_problem(tmp_path, shares, error, match):
    with pytest.raises(error, match=match):
        _sampler(tmp_path, fixed_opponents=shares)
    with pytest.raises(error, match=match):
        SelfPlayEnv("sumo-ants", fixed_opponents=shares)


def test_the_view_keeps_its_mix_when_a_callback_sets_the_store_later(tmp_path):
    _store(tmp_path)  # spaces do not fit Sumo: only the fixed share may be drawn
    env = SelfPlayEnv("sumo-ants", opponent="random", fixed_opponents={"zero": 1.0}, max_steps=3)
    env.set_opponent_source(str(tmp_path))
    _, info = env.reset(seed=0)
    assert info["opponent"] == "zero" and isinstance(env.opponent, ZeroOpponent)
    _, _, _, _, info = env.step(env.action_space.sample())
    assert info["opponent"] == "zero"
    env.close()


def test_the_trainer_mixes_the_fixed_players_into_its_members_draws(tmp_path):
    hyper = {**TINY, "fixed_opponents": {"random": 1.0}}
    with SelfPlayTrainer("SumoHumans-v0", tmp_path / "run", hyperparams=hyper, max_steps=16) as t:
        t.learn(64 * 2)
        seen = set(t.members[0].callback.outcomes.opponents)
        kinds = {type(env.unwrapped.opponent) for env in t.members[0].venv.venv.envs}
    assert seen == {"random"}
    assert kinds == {RandomOpponent}
    recorded = json.loads((tmp_path / "run/run.json").read_text())["hyperparams"]
    assert recorded["fixed_opponents"] == {"random": 1.0}


def test_the_trainer_refuses_bad_shares_before_writing_anything(tmp_path):
    with pytest.raises(TrainerError, match="unknown opponent 'best'"):
        SelfPlayTrainer(
            "SumoHumans-v0", tmp_path / "run", hyperparams={"fixed_opponents": {"best": 0.5}}
        )
    assert not (tmp_path / "run").exists()


def test_the_default_is_the_papers_sampling_but_in_sumo_ants():
    assert preset("SumoHumans-v0")["fixed_opponents"] == {}
    assert zoo_entries_setting("fixed_opponents") == ["SumoAnts-v0"]
    assert preset("SumoAnts-v0")["fixed_opponents"] == {"zero": 0.25}
