"""Self-matches: the learner plays both seats of a game, two envs of one ``SelfMatchVecEnv``."""

from __future__ import annotations

import json

import numpy as np
import pytest
from tiny_run import ROLLOUT, TINY, TINY_TRAIN_ARGS

from sb3_selfplay.cli import main as cli_main
from sb3_selfplay.self_match import (
    SELF,
    SelfMatch,
    SelfMatchSeat,
    SelfMatchVecEnv,
    self_match_vec_env,
)
from sb3_selfplay.store import SnapshotStore
from sb3_selfplay.trainer import STORE, SelfPlayTrainer, TrainerError, observation_kwargs
from sb3_selfplay.view import SelfPlayEnv

HALF_TURN = {"seat_symmetric_observation": True}
# short episodes, so that the steps below cross several resets
GAME = {"max_steps": 25, **HALF_TURN}


class Scripted:
    """An opponent that plays given actions and keeps what it observed."""

    name = "scripted"

    def __init__(self, actions: list[np.ndarray]) -> None:
        self.actions, self.seen = list(actions), []

    def reset(self) -> None:
        pass

    def act(self, observation: np.ndarray) -> np.ndarray:
        self.seen.append(observation.copy())
        return self.actions[len(self.seen) - 1]


def _actions(n: int, shape: tuple[int, ...], seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1, 1, size=(n, *shape)).astype(np.float32)


def test_a_self_match_plays_the_game_the_two_views_play():
    venv = self_match_vec_env("SumoAnts-v0", n_envs=2, self_match_envs=2, seed=3, env_kwargs=GAME)
    shape = venv.action_space.shape
    moves = [_actions(20, shape, seed) for seed in (1, 2)]  # seat 0's, seat 1's
    views = []
    for seat in (0, 1):
        view = SelfPlayEnv("sumo-ants", opponent=Scripted(moves[1 - seat]), seat=seat, **GAME)
        views.append((view, view.reset(seed=3)[0]))
    first = venv.reset()
    for seat, (_, obs) in enumerate(views):
        np.testing.assert_array_equal(first[seat], obs)
    obs = first
    for t in range(20):
        before = obs
        obs, rewards, dones, infos = venv.step(np.stack([moves[0][t], moves[1][t]]))
        for seat, (view, _) in enumerate(views):
            view_obs, view_reward, *_, view_info = view.step(moves[seat][t])
            np.testing.assert_array_equal(obs[seat], view_obs)
            assert rewards[seat] == pytest.approx(view_reward)
            assert infos[seat]["reward_dense"] == view_info["reward_dense"]
            assert infos[seat]["opponent"] == SELF and infos[seat]["seat"] == seat
        # the seat-0 view's opponent saw what the match's seat 1 saw
        np.testing.assert_array_equal(views[0][0].opponent.seen[t], before[1])
        assert not dones.any()
    venv.close()


def test_both_seats_end_together_with_opposite_outcomes_and_start_again():
    venv = self_match_vec_env("SumoAnts-v0", n_envs=2, self_match_envs=2, seed=0, env_kwargs=GAME)
    venv.reset()
    moves = _actions(80, (2, *venv.action_space.shape))
    episodes = []
    for t in range(80):
        obs, _, dones, infos = venv.step(moves[t])
        assert dones[0] == dones[1]
        if dones[0]:
            outcomes = {infos[0]["outcome"], infos[1]["outcome"]}
            assert outcomes in ({"win", "loss"}, {"draw"})
            for seat in (0, 1):
                assert infos[seat]["episode"]["l"] == 25  # SB3's Monitor counted the episode
                assert infos[seat]["terminal_observation"].shape == obs[seat].shape
                assert not np.array_equal(infos[seat]["terminal_observation"], obs[seat])
            episodes.append(t)
    assert episodes == [24, 49, 74]
    venv.close()


def test_threads_give_the_results_of_one_thread():
    kwargs = {"opponent": "random", **GAME}
    one, two = (
        self_match_vec_env("SumoAnts-v0", 5, 4, seed=7, env_kwargs=kwargs, threads=threads)
        for threads in (1, 2)
    )
    assert two.threads == 2 and one.self_match_envs == 4 and one.num_envs == 5
    np.testing.assert_array_equal(one.reset(), two.reset())
    moves = _actions(60, (5, *one.action_space.shape), seed=4)
    ends = 0
    for t in range(60):
        a, b = one.step(moves[t]), two.step(moves[t])
        for x, y in zip(a[:3], b[:3], strict=True):
            np.testing.assert_array_equal(x, y)
        ends += int(a[2].sum())
        assert [info["opponent"] for info in a[3]] == ["random", SELF, SELF, SELF, SELF]
    assert ends == 10  # the view and the four seats each ended two episodes
    one.close()
    two.close()


def test_the_callbacks_setters_reach_the_matches():
    venv = self_match_vec_env("SumoAnts-v0", 3, 2, seed=0, env_kwargs={"opponent": "zero", **GAME})
    venv.reset()
    venv.env_method("set_alpha", 0.0)  # only the sparse reward is left: zero before the end
    venv.env_method("set_opponent_source", "random", None, None)  # a view's; a match keeps self
    venv.env_method("set_opponent_mass_scale", 0.5)
    venv.env_method("set_fixed_opponents", {"zero": 0.5})
    venv.env_method("set_randomization", 0.0)
    assert venv.get_attr("alpha") == [0.0, 0.0, 0.0]
    _, rewards, _, infos = venv.step(np.zeros((3, *venv.action_space.shape), np.float32))
    assert rewards[1:].tolist() == [0.0, 0.0] and infos[1]["reward_dense"] != 0.0
    assert [info["opponent"] for info in infos] == ["zero", SELF, SELF]
    tags = venv.env_method("snapshot_tags")
    assert tags == [{"game": "sumo-ants:half-turn", "role": None}] * 3
    venv.close()


def test_a_seat_does_not_step_outside_its_vec_env():
    match = SelfMatch("sumo-ants", **GAME)
    seats = SelfMatchSeat(match, 0), SelfMatchSeat(match, 1)
    with pytest.raises(RuntimeError, match="reset the self-match"):
        seats[1].reset()
    seats[0].reset(seed=0)
    seats[1].reset()
    with pytest.raises(RuntimeError, match="steps only inside SelfMatchVecEnv"):
        seats[0].step(seats[0].action_space.sample())
    with pytest.raises(ValueError, match="seat must be 0 or 1"):
        SelfMatchSeat(match, 2)


@pytest.mark.parametrize(
    ("env_id", "n_envs", "count", "message"),
    [
        ("SumoAnts-v0", 4, 3, "self_match_envs must be even"),
        ("SumoAnts-v0", 4, 6, "at most n_envs"),
        ("SumoAnts-v0", 4, 0, "at least 2"),
        ("YouShallNotPassRunner-v0", 4, 2, "asymmetric game"),
        ("Sumo-v9", 4, 2, "unknown env id 'Sumo-v9'"),
    ],
)
def test_bad_self_match_counts_and_games_are_refused(env_id, n_envs, count, message):
    with pytest.raises(ValueError, match=message):
        self_match_vec_env(env_id, n_envs, count)


def test_a_vec_env_without_matches_or_with_mixed_seats_is_refused():
    with pytest.raises(ValueError, match="at least one self-match"):
        SelfMatchVecEnv([lambda: SelfPlayEnv("sumo-ants")], [])
    a, b = SelfMatch("sumo-ants"), SelfMatch("sumo-ants")
    with pytest.raises(ValueError, match="two seats of one match"):
        SelfMatchVecEnv([], [lambda: (SelfMatchSeat(a, 0), SelfMatchSeat(b, 1))])


def test_the_trainer_trains_a_member_in_self_matches(tmp_path):
    hyperparams = {**TINY, "n_envs": 4, "n_steps": 16, "self_match_envs": 2}
    run = tmp_path / "run"
    with SelfPlayTrainer("SumoHumans-v0", run, hyperparams=hyperparams, max_steps=20) as trainer:
        member = trainer.members[0]
        assert isinstance(member.venv.venv, SelfMatchVecEnv)
        assert member.venv.venv.self_match_envs == 2
        trainer.learn(3 * ROLLOUT)
        opponents = member.callback.outcomes.opponents
        assert opponents[SELF] > 0 and sum(opponents.values()) > opponents[SELF]
        assert member.num_timesteps >= 3 * ROLLOUT
    store = SnapshotStore(tmp_path / "run" / STORE)
    assert store.latest_version("m0") >= 2


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"self_match_envs": 3}, "self_match_envs must be even"),
        ({"self_match_envs": 4}, "at most n_envs"),
        ({"self_match_envs": -2}, "self_match_envs must be an integer >= 0"),
        ({"self_match_envs": 2, "seats": "separate"}, "needs one policy for both seats"),
        ({"self_match_envs": 2, "vec_env": "subproc"}, "not 'subproc'"),
    ],
)
def test_the_trainer_refuses_self_matches_it_cannot_play(tmp_path, overrides, message):
    with pytest.raises(TrainerError, match=message):
        SelfPlayTrainer("SumoHumans-v0", tmp_path / "run", hyperparams={**TINY, **overrides})
    assert not (tmp_path / "run" / "run.json").exists()


def test_an_asymmetric_game_has_no_self_matches(tmp_path):
    with pytest.raises(TrainerError, match="needs a symmetric game"):
        SelfPlayTrainer(
            "KickAndDefendKicker-v0",
            tmp_path / "run",
            hyperparams={**TINY, "self_match_envs": 2},
        )


def test_train_with_self_matches_and_the_half_turn_evaluates_its_own_snapshots(tmp_path, capsys):
    run = tmp_path / "run"
    args = [*TINY_TRAIN_ARGS, "--run-dir", str(run), "--n-envs", "2", "--n-steps", "16"]
    args += ["--self-match-envs", "2", "--game-kwargs", json.dumps(HALF_TURN)]
    assert cli_main(args) == 0
    out = capsys.readouterr().out
    assert "vs zero W/D/L" in out and "m0" in out
    assert observation_kwargs(run) == HALF_TURN
    assert json.loads((run / "run.json").read_text())["hyperparams"]["self_match_envs"] == 2


def test_seats_play_their_views_until_the_matches_start():
    venv = self_match_vec_env(
        "SumoAnts-v0", 2, 2, seed=0, env_kwargs={"opponent": "zero", **GAME}, started=False
    )
    venv.reset()
    moves = _actions(60, (2, *venv.action_space.shape))
    for t in range(30):  # views: the seats' episodes are apart, each against zero
        _, _, dones, infos = venv.step(moves[t])
        assert [info["opponent"] for info in infos] == ["zero", "zero"]
    assert not venv.self_matches_started
    venv.env_method("set_alpha", 0.25)
    assert venv.get_attr("alpha") == [0.25] * 2
    assert [seat.unwrapped.view.unwrapped.alpha for seat in venv.envs] == [0.25] * 2
    venv.start_self_matches()
    assert venv.self_matches_started
    _, _, dones, infos = venv.step(moves[30])  # the views' episodes are cut here
    assert dones.tolist() == [True, True]
    assert [info["TimeLimit.truncated"] for info in infos] == [True, True]
    assert [info["opponent"] for info in infos] == ["zero", "zero"]
    for t in range(31, 56):
        _, _, dones, infos = venv.step(moves[t])
        assert [info["opponent"] for info in infos] == [SELF, SELF]
        assert dones[0] == dones[1] == (t == 55)  # the match's first episode: 25 steps
    assert infos[0]["alpha"] == 0.25
    venv.close()


def test_self_match_start_starts_them_after_its_timesteps_and_names_a_wrong_env():
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    from sb3_selfplay.self_match import SelfMatchStart

    venv = self_match_vec_env(
        "SumoAnts-v0", 2, 2, seed=0, env_kwargs={"opponent": "zero", **GAME}, started=False
    )
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=1, seed=0)
    start = SelfMatchStart(100)
    model.learn(64, callback=start)
    assert not venv.self_matches_started and not start.started
    model.learn(64, callback=start, reset_num_timesteps=False)
    assert venv.self_matches_started and start.started
    venv.close()
    plain = make_vec_env("sb3_selfplay/SumoAnts-v0", n_envs=1, env_kwargs={"opponent": "zero"})
    with pytest.raises(TypeError, match="SelfMatchStart needs a SelfMatchVecEnv"):
        PPO("MlpPolicy", plain, n_steps=32, batch_size=32).learn(32, callback=SelfMatchStart(0))
    with pytest.raises(ValueError, match="timesteps must be an integer >= 0"):
        SelfMatchStart(-1)


def test_the_trainer_starts_self_matches_after_self_match_start_timesteps(tmp_path):
    hyperparams = {**TINY, "n_envs": 4, "n_steps": 16, "self_match_envs": 2}
    hyperparams["self_match_start_timesteps"] = 2 * ROLLOUT
    run = tmp_path / "run"
    with SelfPlayTrainer("SumoHumans-v0", run, hyperparams=hyperparams, max_steps=20) as trainer:
        member = trainer.members[0]
        trainer.learn(2 * ROLLOUT)
        assert member.callback.outcomes.opponents[SELF] == 0
        trainer.learn(5 * ROLLOUT)
        assert member.callback.outcomes.opponents[SELF] > 0
    with pytest.raises(TrainerError, match="delays self_match_envs, which is 0"):
        SelfPlayTrainer(
            "SumoHumans-v0",
            tmp_path / "bad",
            hyperparams={**TINY, "self_match_start_timesteps": 10},
        )


def test_a_resumed_run_past_the_start_plays_its_self_matches_again(tmp_path):
    hyperparams = {**TINY, "n_envs": 4, "n_steps": 16, "self_match_envs": 2}
    hyperparams["self_match_start_timesteps"] = ROLLOUT
    run = tmp_path / "run"
    with SelfPlayTrainer("SumoHumans-v0", run, hyperparams=hyperparams, max_steps=20) as trainer:
        trainer.learn(2 * ROLLOUT)
        assert trainer.members[0].venv.venv.self_matches_started
    with SelfPlayTrainer("SumoHumans-v0", run, resume=True) as trainer:
        member = trainer.members[0]
        assert not member.venv.venv.self_matches_started  # built with the seats on views
        trainer.learn(5 * ROLLOUT)
        assert member.venv.venv.self_matches_started
        assert member.callback.outcomes.opponents[SELF] > 0
