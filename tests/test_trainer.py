"""The paper's training method end to end: roles, pools, resume, bad input (real short runs)."""

from __future__ import annotations

import json
import re
import warnings
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from stable_baselines3 import PPO
from tiny_run import TINY, logged

import sb3_selfplay  # noqa: F401  (registers the ids)
from sb3_selfplay.callbacks import ExplorationAnnealing, linear_schedule_value
from sb3_selfplay.presets import preset
from sb3_selfplay.store import SnapshotStore, load_snapshot
from sb3_selfplay.trainer import SelfPlayTrainer, TrainerError, member_specs

_VERSION = re.compile(r"^(.+)/v(\d{8})$")


def _snapshot_of(env_id: str, store: SnapshotStore, name: str) -> Path:
    """Save an untrained PPO policy of ``env_id``'s learner, tagged like training does."""
    env = gymnasium.make(env_id)
    model = PPO("MlpPolicy", env, n_steps=32, batch_size=32, seed=0)
    tags = env.unwrapped.snapshot_tags()
    env.close()
    return store.save_model(model, name=name, **tags).path


# ----------------------------------------------------------------------- game and role
@pytest.mark.parametrize(
    ("learner", "same_role", "other_role"),
    [
        ("KickAndDefendKicker-v0", "KickAndDefendKicker-v0", "KickAndDefendKeeper-v0"),
        ("YouShallNotPassRunner-v0", "YouShallNotPassRunner-v0", "YouShallNotPassBlocker-v0"),
    ],
)
def test_view_plays_a_snapshot_only_in_its_role(tmp_path, learner, same_role, other_role):
    store = SnapshotStore(tmp_path)
    wrong = _snapshot_of("sb3_selfplay/" + same_role, store, "same")
    env = gymnasium.make("sb3_selfplay/" + learner, opponent=str(tmp_path), max_steps=5)
    with pytest.warns(UserWarning, match=re.escape(str(wrong))) as caught:
        names = {env.reset(seed=i)[1]["opponent"] for i in range(6)}
    assert names == {"random"}  # the learner's own role never takes the other seat
    assert len([w for w in caught if "trained as" in str(w.message)]) == 1  # one warning
    right = _snapshot_of("sb3_selfplay/" + other_role, store, "other")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the refused file is not warned about again
        names = {env.reset(seed=i)[1]["opponent"] for i in range(6)}
    assert names == {"other/v00000001"}
    assert right.is_file()
    # a fixed snapshot opponent of the wrong role is refused outright
    with pytest.raises(ValueError, match="trained as"):
        gymnasium.make("sb3_selfplay/" + learner, opponent=str(wrong))


def test_view_refuses_a_snapshot_of_another_game(tmp_path):
    # Run to Goal Humans and You Shall Not Pass have equal spaces (380): only the tag tells
    humans = _snapshot_of("sb3_selfplay/RunToGoalHumans-v0", SnapshotStore(tmp_path), "m0")
    env = gymnasium.make(
        "sb3_selfplay/YouShallNotPassRunner-v0", opponent=str(tmp_path), max_steps=5
    )
    with pytest.warns(UserWarning, match="trained for the game 'run-to-goal-humans'"):
        assert env.reset(seed=0)[1]["opponent"] == "random"
    with pytest.raises(ValueError, match="trained for 'run-to-goal-humans'"):
        gymnasium.make("sb3_selfplay/YouShallNotPassRunner-v0", opponent=str(humans))


def test_members_per_role():
    specs = member_specs("sb3_selfplay/KickAndDefendKeeper-v0", 2)
    assert [(s.name, s.role) for s in specs] == [
        ("kicker0", "kicker"),
        ("kicker1", "kicker"),
        ("keeper0", "keeper"),
        ("keeper1", "keeper"),
    ]
    assert all(s.opponents == ("keeper0", "keeper1") for s in specs if s.role == "kicker")
    assert all(s.opponents == ("kicker0", "kicker1") for s in specs if s.role == "keeper")
    symmetric = member_specs("SumoAnts-v0", 3)
    assert all(s.opponents == ("m0", "m1", "m2") and s.role is None for s in symmetric)
    with pytest.raises(TrainerError, match="pool must be an integer >= 1"):
        member_specs("SumoAnts-v0", 0)


# ----------------------------------------------------------------------------- pools
def _opponents_seen(trainer: SelfPlayTrainer) -> dict[str, set[str]]:
    return {m.name: set(m.callback.outcomes.opponents) for m in trainer.members}


def test_members_per_seat_when_seats_are_separate():
    specs = member_specs("sb3_selfplay/RunToGoalAnts-v0", 2, seats="separate")
    assert [(s.name, s.role, s.opponents) for s in specs] == [
        ("agent0-0", "agent0", ("agent1-0", "agent1-1")),
        ("agent0-1", "agent0", ("agent1-0", "agent1-1")),
        ("agent1-0", "agent1", ("agent0-0", "agent0-1")),
        ("agent1-1", "agent1", ("agent0-0", "agent0-1")),
    ]
    assert [s.name for s in member_specs("SumoAnts-v0", 2)] == ["m0", "m1"]
    with pytest.raises(TrainerError, match="seats must be one of"):
        member_specs("SumoAnts-v0", 1, seats="both")
    assert preset("RunToGoalAnts-v0")["seats"] == "separate"
    assert preset("SumoAnts-v0")["seats"] == "shared"  # its own recipe: through the half turn
    assert preset("SumoHumans-v0")["seats"] == "shared"


def test_separate_seats_train_one_policy_per_seat_against_the_other(tmp_path):
    with SelfPlayTrainer(
        "RunToGoalAnts-v0", tmp_path / "run", hyperparams=TINY, max_steps=16
    ) as trainer:
        trainer.learn(64 * 4)
        envs = {m.name: m.venv.get_attr("seat") for m in trainer.members}
        seen = _opponents_seen(trainer)
        store = trainer.store
        roles = {
            name: {load_snapshot(store.path(name, v)).info.role for v in store.versions(name)}
            for name in store.names()
        }
    assert envs == {"agent0-0": [0, 0], "agent1-0": [1, 1]}  # TINY: 2 envs per member
    assert roles == {"agent0-0": {"agent0"}, "agent1-0": {"agent1"}}
    assert seen["agent0-0"] and all(o.startswith("agent1-0/") for o in seen["agent0-0"])
    assert seen["agent1-0"] and all(o.startswith("agent0-0/") for o in seen["agent1-0"])


def test_symmetric_pool_draws_members_of_the_pool(tmp_path):
    with SelfPlayTrainer(
        "SumoHumans-v0", tmp_path / "run", pool=2, hyperparams=TINY, max_steps=16
    ) as trainer:
        trainer.learn(64 * 6)
        store = trainer.store
        assert store.names() == ["m0", "m1"]
        for member in trainer.members:
            assert len(store.versions(member.name)) >= 6  # every member's history is there
            assert member.num_timesteps >= 64 * 6
        seen = _opponents_seen(trainer)
    for name, opponents in seen.items():
        members = {_VERSION.match(o).group(1) for o in opponents}  # no "random": only snapshots
        assert members <= {"m0", "m1"}, (name, opponents)
    assert {_VERSION.match(o).group(1) for o in set().union(*seen.values())} == {"m0", "m1"}
    for path in (tmp_path / "run" / "store").rglob("*.safetensors"):
        info = load_snapshot(path).info
        assert info.game == "sumo-humans" and info.role is None  # seat "random": either seat


def test_asymmetric_roles_train_together_against_each_other(tmp_path):
    with SelfPlayTrainer(
        "KickAndDefendKicker-v0", tmp_path / "run", pool=1, hyperparams=TINY, max_steps=16
    ) as trainer:
        trainer.learn(64 * 4)
        assert [(m.name, m.role) for m in trainer.members] == [
            ("kicker0", "kicker"),
            ("keeper0", "keeper"),
        ]
        seen = _opponents_seen(trainer)
        store = trainer.store
        roles = {
            name: {load_snapshot(store.path(name, v)).info.role for v in store.versions(name)}
            for name in store.names()
        }
    assert roles == {"kicker0": {"kicker"}, "keeper0": {"keeper"}}
    assert seen["kicker0"] and all(o.startswith("keeper0/") for o in seen["kicker0"])
    assert seen["keeper0"] and all(o.startswith("kicker0/") for o in seen["keeper0"])


# ---------------------------------------------------------------------------- resume
def test_resume_continues_versions_alpha_and_logs(tmp_path):
    run = tmp_path / "run"
    anneal = 64 * 8
    hyper = {**TINY, "anneal_timesteps": anneal, "curriculum_timesteps": anneal}
    with SelfPlayTrainer("SumoHumans-v0", run, hyperparams=hyper, max_steps=16) as trainer:
        trainer.learn(64 * 3)
        versions = trainer.store.versions("m0")
        first_log = logged(run, "selfplay/alpha")
    with SelfPlayTrainer("SumoHumans-v0", run, resume=True) as trainer:
        member = trainer.members[0]
        assert member.num_timesteps == 64 * 3
        assert trainer.hyperparams["anneal_timesteps"] == anneal  # the run's own settings
        trainer.learn(64 * 6)
        after = trainer.store.versions("m0")
    assert after[: len(versions)] == versions and after == list(range(1, len(after) + 1))
    log = logged(run, "selfplay/alpha")
    assert log[: len(first_log)] == first_log  # appended, not rewritten
    resumed = log[len(first_log) :]
    assert resumed, "the resumed run logged nothing"
    for step, alpha in resumed:  # alpha at each rollout follows the schedule of the whole run
        assert alpha == pytest.approx(linear_schedule_value(1, 0, anneal, step - 64), abs=1e-9)
    assert resumed[0][1] < first_log[-1][1]  # it did not start again at 1


def test_bad_run_directories(tmp_path):
    run = tmp_path / "run"
    with pytest.raises(TrainerError, match="no checkpoint"):
        SelfPlayTrainer("SumoAnts-v0", run, resume=True)
    with SelfPlayTrainer("SumoAnts-v0", run, hyperparams=TINY, max_steps=8) as trainer:
        trainer.learn(64)
    with pytest.raises(TrainerError, match="was made for sb3_selfplay/SumoAnts-v0"):
        SelfPlayTrainer("RunToGoalAnts-v0", run, resume=True)
    with pytest.raises(TrainerError, match="already holds a run"):
        SelfPlayTrainer("SumoAnts-v0", run)
    state_file = run / "checkpoints" / "m0" / "state.json"  # Sumo Ants: one policy for both seats
    state = json.loads(state_file.read_text())
    state["observation_shape"] = [395]
    state_file.write_text(json.dumps(state))
    with pytest.raises(TrainerError, match=r"observation/action shapes .*395"):
        SelfPlayTrainer("SumoAnts-v0", run, resume=True)
    with pytest.raises(TrainerError, match="unknown hyperparameter 'lr'"):
        SelfPlayTrainer("SumoAnts-v0", tmp_path / "other", hyperparams={"lr": 1e-3})


# ------------------------------------------------------------------ paper defaults
def test_preset_follows_the_paper_where_it_can():
    assert (
        preset("KickAndDefendKicker-v0")["anneal_timesteps"]
        == 2 * preset("SumoHumans-v0")["anneal_timesteps"]
    )
    lstm = preset("SumoHumans-v0", "recurrentppo")
    assert lstm["n_epochs"] == 3 and lstm["n_steps"] >= 500  # whole episodes for GAE
    assert preset("SumoAnts-v0")["n_epochs"] == 6
    assert preset("SumoAnts-v0")["delta"] == 0.0 and preset("SumoHumans-v0")["delta"] == 0.5
    assert all(preset(i)["curriculum_timesteps"] > 0 for i in ("SumoAnts-v0", "RunToGoalAnts-v0"))


@pytest.mark.parametrize("algo", ["ppo", "recurrentppo"])
def test_initial_policy_std_comes_from_the_preset(tmp_path, algo):
    default = preset("SumoAnts-v0", algo)["log_std_init"]
    chosen = default - 0.5
    for value, run in ((None, "default"), (chosen, "chosen")):
        hyperparams = {**TINY, "log_std_init": value}
        if algo == "recurrentppo":
            hyperparams.update(n_steps=32, batch_size=32)
        with SelfPlayTrainer(
            "SumoAnts-v0", tmp_path / run, algo=algo, hyperparams=hyperparams, max_steps=16
        ) as trainer:
            log_std = trainer.members[0].model.policy.log_std.detach().numpy()
        expected = default if value is None else chosen
        np.testing.assert_allclose(log_std, np.full(8, expected, dtype=np.float32))


@pytest.mark.parametrize("algo", ["ppo", "recurrentppo"])
def test_target_kl_reaches_the_algorithm_and_stops_an_update_early(tmp_path, algo):
    hyperparams = {**TINY, "target_kl": 1e-9, "n_epochs": 4, "learning_rate": 1e-2}
    if algo == "recurrentppo":
        hyperparams.update(n_steps=32, batch_size=32)
    with SelfPlayTrainer(
        "SumoAnts-v0", tmp_path / "run", algo=algo, hyperparams=hyperparams, max_steps=16
    ) as trainer:
        model = trainer.members[0].model
        assert model.target_kl == 1e-9
        trainer.learn(64)
        bounded = (model.num_timesteps, model._n_updates)
    plain = {**hyperparams, "target_kl": None}
    with SelfPlayTrainer(
        "SumoAnts-v0", tmp_path / "plain", algo=algo, hyperparams=plain, max_steps=16
    ) as trainer:
        model = trainer.members[0].model
        assert model.target_kl is None  # the preset: every epoch
        trainer.learn(64)
        # the same samples; SB3 counts the epochs it began, and the bound stops them early
        assert model.num_timesteps == bounded[0] and bounded[1] < model._n_updates
    with pytest.raises(TrainerError, match="target_kl must be a number > 0"):
        SelfPlayTrainer("SumoAnts-v0", tmp_path / "bad", hyperparams={"target_kl": 0})


def test_zoo_configs_are_generated_from_the_preset():
    from sb3_selfplay.presets import zoo_config_text

    root = Path(__file__).resolve().parents[1] / "zoo_configs"
    for algo, name in (("ppo", "ppo.yml"), ("recurrentppo", "ppo_lstm.yml")):
        assert (root / name).read_text() == zoo_config_text(algo), (
            f"zoo_configs/{name} is stale: run python -m sb3_selfplay.presets zoo_configs"
        )


def test_annealing_continues_after_rl_zoo3_style_reload(tmp_path):
    """rl-zoo3's -i loads a model and calls learn() again, which zeroes num_timesteps."""
    env = gymnasium.make("sb3_selfplay/SumoAnts-v0", max_steps=8)
    model = PPO("MlpPolicy", env, n_steps=32, batch_size=32, n_epochs=2, seed=0)
    model.learn(96)
    model.save(tmp_path / "model.zip")
    reloaded = PPO.load(tmp_path / "model.zip", env=env)
    annealing = ExplorationAnnealing(anneal_timesteps=320)
    reloaded.learn(32, callback=annealing)  # reset_num_timesteps=True, as rl-zoo3 does
    assert annealing.offset == 96
    assert annealing.value == pytest.approx(linear_schedule_value(1, 0, 320, 96))  # not 1
    assert np.isclose(env.unwrapped.alpha, annealing.value)


def test_a_saved_snapshot_keeps_the_game_and_role_it_was_given(tmp_path):
    for role in (None, "keeper"):
        path = _snapshot_of(
            "sb3_selfplay/KickAndDefendKeeper-v0", SnapshotStore(tmp_path), "keeper0"
        )
        info = load_snapshot(path).info
        assert (info.game, info.role) == ("kick-and-defend", "keeper")
        env = gymnasium.make("sb3_selfplay/SumoAnts-v0")
        model = PPO("MlpPolicy", env, n_steps=32, batch_size=32, seed=0)
        info = SnapshotStore(tmp_path).save_model(model, name="m0", game="sumo-ants", role=role)
        assert (info.game, info.role) == ("sumo-ants", role)
