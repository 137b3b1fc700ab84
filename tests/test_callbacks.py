"""Callbacks: plain-kwarg construction (rl-zoo3), env pushes, logging, snapshot cadence."""

from __future__ import annotations

import gymnasium
import pytest
from rl_zoo3.utils import get_callback_list
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import KVWriter, Logger
from stable_baselines3.common.vec_env import VecNormalize

import sb3_selfplay  # noqa: F401
from sb3_selfplay.callbacks import (
    ExplorationAnnealing,
    OutcomeLogger,
    RandomizationCurriculum,
    SelfPlayCallback,
    SnapshotCallback,
    linear_schedule_value,
)

N_STEPS = 32


class Collector(KVWriter):
    """Keeps every dumped key/value dict in memory."""

    def __init__(self) -> None:
        self.rows: list[dict] = []

    def write(self, key_values, key_excluded, step=0) -> None:
        self.rows.append(dict(key_values))

    def close(self) -> None:
        pass


def _model(n_envs: int = 2, normalize: bool = True, **env_kwargs) -> PPO:
    venv = make_vec_env(
        "sb3_selfplay/RunToGoalAnts-v0",
        n_envs=n_envs,
        seed=0,
        env_kwargs={"max_steps": 8, **env_kwargs},
    )
    if normalize:
        venv = VecNormalize(venv)
    return PPO("MlpPolicy", venv, n_steps=N_STEPS, batch_size=32, n_epochs=1, seed=0)


def _learn(model: PPO, callback, rollouts: int) -> list[dict]:
    collector = Collector()
    model.set_logger(Logger(folder=None, output_formats=[collector]))
    model.learn(rollouts * N_STEPS * model.n_envs, callback=callback)
    return collector.rows


def test_callbacks_build_from_rl_zoo_hyperparameters(tmp_path):
    hyperparams = {
        "callback": [
            {
                "sb3_selfplay.callbacks.SelfPlayCallback": {
                    "snapshot_dir": str(tmp_path / "a"),
                    "anneal_timesteps": 1000,
                    "delta": 0.5,
                    "curriculum_timesteps": 500,
                }
            },
            {
                "sb3_selfplay.callbacks.SnapshotCallback": {
                    "snapshot_dir": str(tmp_path / "b"),
                    "every_n_rollouts": 3,
                }
            },
            {"sb3_selfplay.callbacks.ExplorationAnnealing": {"anneal_timesteps": 100}},
            {
                "sb3_selfplay.callbacks.RandomizationCurriculum": {
                    "curriculum_timesteps": 100,
                    "start": 0.2,
                }
            },
            "sb3_selfplay.callbacks.OutcomeLogger",
        ]
    }
    callbacks = get_callback_list(hyperparams)
    kinds = [type(c) for c in callbacks]
    assert kinds == [
        SelfPlayCallback,
        SnapshotCallback,
        ExplorationAnnealing,
        RandomizationCurriculum,
        OutcomeLogger,
    ]
    assert callbacks[0].curriculum is not None and callbacks[0].delta == 0.5
    assert callbacks[1].every_n_rollouts == 3
    assert callbacks[3].start == 0.2


@pytest.mark.parametrize(
    "make",
    [
        lambda d: SnapshotCallback(d, every_n_rollouts=0),
        lambda d: ExplorationAnnealing(100, start=1.5),
        lambda d: ExplorationAnnealing(-1),
        lambda d: RandomizationCurriculum(100, end=2.0),
        lambda d: SelfPlayCallback(d, anneal_rollouts=0),
        lambda d: SelfPlayCallback(d, delta=1.2),
    ],
)
def test_bad_callback_values_are_refused(make, tmp_path):
    with pytest.raises(ValueError, match=r"must be"):
        make(str(tmp_path))


def test_linear_schedule_value():
    assert linear_schedule_value(1.0, 0.0, 100, 0) == 1.0
    assert linear_schedule_value(1.0, 0.0, 100, 25) == pytest.approx(0.75)
    assert linear_schedule_value(1.0, 0.0, 100, 1000) == 0.0
    assert linear_schedule_value(0.0, 1.0, 0, 5) == 1.0


def test_annealing_and_curriculum_reach_every_env_through_vecnormalize():
    model = _model()
    total = 4 * N_STEPS * 2
    annealing = ExplorationAnnealing(total)
    curriculum = RandomizationCurriculum(total, start=0.0)
    rows = _learn(model, [annealing, curriculum], rollouts=4)
    # the last push happened at the start of the 4th rollout: 3/4 of the way
    assert model.get_env().get_attr("alpha") == [pytest.approx(0.25)] * 2
    levels = [g.randomization for g in model.get_env().get_attr("game")]
    assert levels == [pytest.approx(0.75)] * 2
    logged = [row["selfplay/alpha"] for row in rows if "selfplay/alpha" in row]
    assert logged == sorted(logged, reverse=True) and logged[0] == 1.0
    assert any("selfplay/randomization" in row for row in rows)


def test_snapshot_cadence_and_no_overwrite(tmp_path):
    model = _model()
    callback = SnapshotCallback(str(tmp_path), every_n_rollouts=2)
    _learn(model, callback, rollouts=6)
    store = callback.store
    # initial + at the starts of rollouts 3 and 5
    assert store.versions() == [1, 2, 3]
    before = {v: store.path("main", v).read_bytes() for v in store.versions()}
    # a second run in the same directory continues the numbering and keeps old files intact
    again = SnapshotCallback(str(tmp_path), every_n_rollouts=1)
    _learn(_model(), again, rollouts=3)
    assert store.versions() == [1, 2, 3, 4, 5]
    assert {v: store.path("main", v).read_bytes() for v in before} == before


def test_outcome_logger_counts_finished_episodes(tmp_path):
    model = _model()
    outcomes = OutcomeLogger()
    rows = _learn(model, outcomes, rollouts=2)
    # 8-step episodes: nobody reaches a goal 3 m away, every game is a time-limit draw
    assert outcomes.totals["draw"] == 2 * (2 * N_STEPS // 8)
    assert outcomes.totals["win"] == outcomes.totals["loss"] == 0
    assert outcomes.win_rate() == 0.0
    rates = [row for row in rows if "selfplay/draw_rate" in row]
    assert rates and all(
        r["selfplay/draw_rate"] == 1.0 and r["selfplay/win_rate"] == 0.0 for r in rates
    )
    assert [h[2] for h in outcomes.history] == [1.0, 1.0]


def test_outcome_logger_logs_each_built_in_opponent_over_its_own_window():
    model = _model()
    model.set_logger(Logger(folder=None, output_formats=[]))
    outcomes = OutcomeLogger(window=3)
    outcomes.init_callback(model)
    games = [("zero", "win"), ("main/v1", "loss"), ("zero", "loss"), ("random", "draw")]
    games += [("zero", "win"), ("zero", "win"), ("main/v2", "loss")]
    for opponent, outcome in games:
        outcomes.locals = {"infos": [{"opponent": opponent, "outcome": outcome}], "dones": [True]}
        outcomes.on_step()
    outcomes.on_rollout_end()
    logged = model.logger.name_to_value
    # the last 3 games against zero: loss, win, win; snapshots have no key of their own
    assert logged["selfplay/win_rate_vs_zero"] == pytest.approx(2 / 3)
    assert logged["selfplay/win_rate_vs_random"] == 0.0
    assert not any("main" in key for key in logged)
    # the overall rate counts every game of the rollout
    assert logged["selfplay/win_rate"] == pytest.approx(3 / 7)
    for bad in (0, 2.5, "3", True):
        with pytest.raises(ValueError, match="window must be an integer >= 1"):
            OutcomeLogger(window=bad)


def test_a_run_against_zero_logs_its_win_rate_against_zero():
    rows = _learn(_model(opponent="zero"), OutcomeLogger(), rollouts=2)
    key = "selfplay/win_rate_vs_zero"
    logged = [row[key] for row in rows if key in row]
    assert len(logged) == 2 and logged == [0.0, 0.0]  # 8-step games: time-limit draws
    assert not any("selfplay/win_rate_vs_random" in row for row in rows)


def test_selfplay_callback_points_envs_at_the_store_and_logs_ages(tmp_path):
    model = _model(delta=0.0)
    selfplay = SelfPlayCallback(str(tmp_path), anneal_timesteps=64)
    rows = _learn(model, selfplay, rollouts=5)
    assert [str(s) for s in model.get_env().get_attr("opponent_source")] == [str(tmp_path)] * 2
    assert selfplay.snapshots.store.versions() == [1, 2, 3, 4, 5]
    assert any(name.startswith("main/v") for name in selfplay.outcomes.opponents)
    ages = [
        row["selfplay/opponent_age_mean"] for row in rows if "selfplay/opponent_age_mean" in row
    ]
    assert ages and all(a >= 0 for a in ages)
    assert any(row.get("selfplay/snapshot_version") == 5 for row in rows)


def test_selfplay_callback_default_anneals_over_paper_rollouts(tmp_path):
    model = _model(normalize=False)
    selfplay = SelfPlayCallback(str(tmp_path), anneal_rollouts=500)
    _learn(model, selfplay, rollouts=1)
    assert selfplay.annealing.timesteps == 500 * N_STEPS * 2


def test_view_env_created_with_gymnasium_make_accepts_pushes():
    env = gymnasium.make("sb3_selfplay/RunToGoalAnts-v0")
    env.unwrapped.set_alpha(0.3)
    env.unwrapped.set_randomization(0.0)
    env.reset(seed=0)
    _, _, _, _, info = env.step(env.action_space.sample())
    assert info["alpha"] == 0.3
    with pytest.raises(ValueError, match="alpha"):
        env.unwrapped.set_alpha(-0.1)
