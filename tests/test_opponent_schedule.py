"""The opponent curriculum: the mix of built-in opponents (``fixed_opponents``) moves from a
start to an end over a number of timesteps, in the callback, the views, the trainer (from the
first episode on), the CLI and rl-zoo3's entry."""

from __future__ import annotations

import json
from collections import Counter

import pytest
import yaml
from tiny_run import ROLLOUT, TINY, TINY_TRAIN_ARGS, assert_refused_before_run_json, logged

from sb3_selfplay.callbacks import FixedOpponentSchedule, SelfPlayCallback
from sb3_selfplay.cli import main
from sb3_selfplay.presets import _zoo_entry, preset
from sb3_selfplay.trainer import SelfPlayTrainer
from sb3_selfplay.view import SelfPlayEnv

#: all episodes against ``zero`` for 3 rollouts (2 held, one at the line's start), then none
HYPER = dict(
    TINY,
    fixed_opponents_start={"zero": 1.0},
    fixed_opponents_timesteps=ROLLOUT,
    fixed_opponents_delay_timesteps=ROLLOUT * 2,
)


def test_each_share_moves_on_its_line_after_the_delay():
    schedule = FixedOpponentSchedule(
        {"zero": 1.0}, {"zero": 0.25, "random": 0.25}, timesteps=1000, delay_timesteps=500
    )
    assert schedule.value_at(0) == schedule.value_at(499) == {"zero": 1.0}
    assert schedule.value_at(1000) == pytest.approx({"zero": 0.625, "random": 0.125})
    assert schedule.value_at(1500) == schedule.value_at(10**6) == {"zero": 0.25, "random": 0.25}
    # a share that reaches 0 leaves the mix: the paper's sampling at the end
    assert FixedOpponentSchedule({"zero": 1.0}, timesteps=10).value_at(10) == {}


def test_the_mix_never_sums_past_one():
    schedule = FixedOpponentSchedule(
        {"zero": 0.7, "random": 0.3}, {"zero": 0.1, "random": 0.9}, timesteps=997
    )
    assert all(sum(schedule.value_at(t).values()) <= 1 for t in range(0, 1000, 7))


def test_the_views_draw_with_the_mix_they_are_given(tmp_path):
    (tmp_path / "store").mkdir()  # empty: the initial opponent plays whatever is not fixed
    env = SelfPlayEnv("sumo-ants", opponent=str(tmp_path / "store"), initial_opponent="random")
    env.set_fixed_opponents({"zero": 1.0})
    assert {env.reset(seed=i)[1]["opponent"] for i in range(5)} == {"zero"}
    env.set_fixed_opponents({})
    assert {env.reset(seed=i)[1]["opponent"] for i in range(5)} == {"random"}
    with pytest.raises(ValueError, match="unknown opponent 'ghost'"):
        env.set_fixed_opponents({"ghost": 0.5})
    env.close()


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"fixed_opponents_start": {"zero": 1.0}}, "needs fixed_opponents_timesteps"),
        ({"fixed_opponents_timesteps": 100}, "fixed_opponents_start, which is not given"),
        ({"fixed_opponents_delay_timesteps": 100}, "fixed_opponents_start, which is not given"),
        ({"fixed_opponents_end": {"zero": 0.1}}, "end of fixed_opponents_start's schedule"),
        (
            {"fixed_opponents_start": {"ghost": 1.0}, "fixed_opponents_timesteps": 10},
            "fixed_opponents_start: .*unknown opponent 'ghost'",
        ),
        (
            {
                "fixed_opponents_start": {"zero": 0.5},
                "fixed_opponents_end": {"zero": 2},
                "fixed_opponents_timesteps": 10,
            },
            r"fixed_opponents_end: .*must be in \[0, 1\]",
        ),
        (
            {"fixed_opponents_start": {"zero": 1.0}, "fixed_opponents_timesteps": -1},
            "fixed_opponents_timesteps must be an integer >= 0",
        ),
        (
            {
                "fixed_opponents_start": {"zero": 1.0},
                "fixed_opponents_timesteps": 10,
                "fixed_opponents_delay_timesteps": 2.5,
            },
            "fixed_opponents_delay_timesteps must be an integer >= 0",
        ),
    ],
)
def test_the_callback_refuses_a_schedule_it_cannot_follow(kwargs, message):
    with pytest.raises(ValueError, match=message):
        SelfPlayCallback("store", **kwargs)


def test_a_trained_run_meets_only_zero_then_only_snapshots(tmp_path):
    with SelfPlayTrainer("SumoHumans-v0", tmp_path / "run", hyperparams=HYPER, max_steps=16) as run:
        run.learn(ROLLOUT * 3)
        outcomes = run.members[0].callback.outcomes
        # the first episodes too: the trainer primes the envs before SB3's first reset
        assert set(outcomes.opponents) == {"zero"}
        before = Counter(outcomes.opponents)
        run.learn(ROLLOUT * 8)
        later = outcomes.opponents - before
    snapshots = sum(n for name, n in later.items() if "/v" in name)
    # only an episode drawn before the mix reached its end and finished after can be zero's
    assert later["zero"] <= TINY["n_envs"]
    assert snapshots >= 10
    shares = [value for _, value in logged(tmp_path / "run", "selfplay/fixed_share_zero")]
    assert shares[:3] == [1.0, 1.0, 1.0]
    assert set(shares[3:]) == {0.0}


@pytest.mark.parametrize(
    ("bad", "message"),
    [
        ({"fixed_opponents_start": {"zero": 1.0}}, "needs fixed_opponents_timesteps"),
        ({"fixed_opponents_timesteps": 500}, "fixed_opponents_start, which is not given"),
        (
            {"fixed_opponents_start": {"zero": 0.5, "random": 0.6}, "fixed_opponents_timesteps": 5},
            "fixed_opponents_start: .*sum to more than 1",
        ),
        (
            {"fixed_opponents_start": {"zero": 1.0}, "fixed_opponents_timesteps": "9"},
            "fixed_opponents_timesteps must be an integer >= 0",
        ),
    ],
)
def test_bad_schedules_are_refused_before_anything_is_written(tmp_path, bad, message):
    assert_refused_before_run_json(tmp_path / "run", bad, message)


def test_the_zoo_entry_carries_the_schedule_only_when_set():
    entry = "\n".join(_zoo_entry("SumoHumans-v0", "ppo", preset("SumoHumans-v0")))
    assert "fixed_opponents_start" not in entry
    values = {
        **preset("SumoHumans-v0"),
        "fixed_opponents": {"zero": 0.25},
        "fixed_opponents_start": {"zero": 1.0},
        "fixed_opponents_timesteps": 2_000_000,
        "fixed_opponents_delay_timesteps": 1_000_000,
    }
    parsed = yaml.safe_load("\n".join(_zoo_entry("SumoHumans-v0", "ppo", values)))
    entry = parsed["sb3_selfplay/SumoHumans-v0"]
    kwargs = entry["callback"][0]["sb3_selfplay.callbacks.SelfPlayCallback"]
    callback = SelfPlayCallback("store", **kwargs)  # what rl-zoo3 builds from the entry
    assert callback.opponent_mix is not None
    assert callback.opponent_mix.value_at(0) == {"zero": 1.0}
    assert callback.opponent_mix.value_at(3_000_000) == {"zero": 0.25}
    assert entry["env_kwargs"]["fixed_opponents"] == {"zero": 0.25}


def test_the_cli_flags_set_the_schedule(tmp_path, capsys):
    run = tmp_path / "run"
    args = [*TINY_TRAIN_ARGS, "--run-dir", str(run), "--fixed-opponents-start", '{"zero": 1.0}']
    flags = ["--fixed-opponents-timesteps", "1000", "--fixed-opponents-delay-timesteps", "32"]
    assert main([*args, *flags]) == 0
    hyper = json.loads((run / "run.json").read_text())["hyperparams"]
    assert hyper["fixed_opponents_start"] == {"zero": 1.0}
    assert hyper["fixed_opponents_timesteps"] == 1000
    assert hyper["fixed_opponents_delay_timesteps"] == 32
    # two rollouts of 32 timesteps: the first inside the delay, the second at the line's start
    assert [value for _, value in logged(run, "selfplay/fixed_share_zero")] == [1.0, 1.0]
    bad = tmp_path / "bad"
    assert main([*TINY_TRAIN_ARGS, "--run-dir", str(bad), "--fixed-opponents-timesteps", "-3"]) == 2
    assert not bad.exists()
    assert "--fixed-opponents-timesteps" in capsys.readouterr().err
