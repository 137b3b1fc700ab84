"""CLI arguments are checked before any work, and a dying env worker ends ``train`` with one
line naming its cause instead of a hang (issue #10, items 1 and 10)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import gymnasium
import numpy as np
import pytest

import sb3_selfplay.cli as cli
from sb3_selfplay.cli import main

TRAIN = [
    "train",
    "SumoAnts-v0",
    "--timesteps",
    "64",
    "--n-envs",
    "1",
    "--n-steps",
    "32",
    "--no-progress-bar",
]


@pytest.fixture()
def no_training(monkeypatch):
    """Fail the test if training starts (an env is built)."""
    import stable_baselines3.common.env_util as env_util

    import sb3_selfplay.trainer as trainer

    def refuse(*args, **kwargs):
        raise AssertionError("training started before the arguments were checked")

    monkeypatch.setattr(env_util, "make_vec_env", refuse)
    monkeypatch.setattr(trainer, "make_vec_env", refuse)


def _one_error_line(err: str, *needles: str) -> str:
    lines = [line for line in err.splitlines() if "error:" in line]
    assert len(lines) == 1, err
    for needle in needles:
        assert needle in lines[0], lines[0]
    assert "Traceback" not in err
    return lines[0]


@pytest.mark.parametrize(
    ("option", "value", "needle"),
    [
        ("--batch-size", "1", "--batch-size"),
        ("--device", "foo", "foo"),
        ("--learning-rate", "nan", "--learning-rate"),
        ("--learning-rate", "-1", "--learning-rate"),
        ("--learning-rate", "inf", "--learning-rate"),
        ("--gamma", "nan", "--gamma"),
        ("--gamma", "2", "--gamma"),
        ("--gamma", "0", "--gamma"),
        ("--log-std-init", "nan", "--log-std-init"),
        ("--log-std-init", "9", "--log-std-init"),
    ],
)
def test_bad_train_numbers_are_refused_first(tmp_path, capsys, no_training, option, value, needle):
    assert main([*TRAIN, "--run-dir", str(tmp_path / "s"), option, value]) == 2
    _one_error_line(capsys.readouterr().err, needle)


def test_good_train_numbers_still_parse():
    args = cli.build_parser().parse_args(
        [
            *TRAIN,
            "--run-dir",
            "s",
            "--gamma",
            "1",
            "--learning-rate",
            "1e-5",
            "--device",
            "cpu",
            "--batch-size",
            "2",
        ]
    )
    assert (args.gamma, args.learning_rate, args.device, args.batch_size) == (1.0, 1e-5, "cpu", 2)
    assert (
        cli.build_parser().parse_args([*TRAIN, "--run-dir", "s", "--device", "cuda"]).device
        == "cuda"
    )


def test_unwritable_save_path_is_refused_before_training(tmp_path, capsys, no_training):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    assert main([*TRAIN, "--run-dir", str(tmp_path / "s"), "--save", str(blocker / "model")]) == 2
    _one_error_line(capsys.readouterr().err, "--save", "a-file")
    if Path("/proc").is_dir():
        assert main([*TRAIN, "--run-dir", str(tmp_path / "s"), "--save", "/proc/nope/m"]) == 2
        _one_error_line(capsys.readouterr().err, "--save", "/proc/nope")


def test_unwritable_snapshot_dir_is_refused_before_training(tmp_path, capsys, no_training):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    assert main([*TRAIN, "--run-dir", str(blocker / "store")]) == 2
    _one_error_line(capsys.readouterr().err, "--run-dir")


def test_crossplay_plot_format_is_checked_before_any_game(tmp_path, capsys, monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("games were played before --plot was checked")

    monkeypatch.setattr(cli, "cross_play", refuse)
    assert (
        main(
            [
                "crossplay",
                "sumo-ants",
                "random",
                "zero",
                "--games",
                "1",
                "--plot",
                str(tmp_path / "x.jpgx"),
            ]
        )
        == 2
    )
    _one_error_line(capsys.readouterr().err, "--plot", ".jpgx", ".png")


SITECUSTOMIZE = textwrap.dedent(
    """
    import os

    if os.environ.get("SB3SP_TEST_FAIL_AFTER"):
        import sb3_selfplay.view as _view

        _reset, _step = _view.SelfPlayEnv.reset, _view.SelfPlayEnv.step
        _count = [0]

        def reset(self, *, seed=None, options=None):
            if seed is not None:  # make_vec_env seeds worker i with --seed + i
                self._sb3sp_rank = seed
            return _reset(self, seed=seed, options=options)

        def step(self, action):
            _count[0] += 1
            if _count[0] == int(os.environ["SB3SP_TEST_FAIL_AFTER"]) and self._sb3sp_rank == 1:
                # the second worker: its sibling's result is read first, which made SB3's
                # close() wait forever on it
                open(os.environ["SB3SP_TEST_MARKER"], "w").close()
                raise RuntimeError("boom: the env failed")
            return _step(self, action)

        _view.SelfPlayEnv.reset, _view.SelfPlayEnv.step = reset, step
    """
)


def test_a_dying_worker_ends_train_with_its_cause(tmp_path):
    """Two SubprocVecEnv workers, one raising mid-rollout: before the fix this hung forever."""
    hook = tmp_path / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(SITECUSTOMIZE)
    path = os.pathsep.join([str(hook), os.environ.get("PYTHONPATH", "")])
    env = dict(
        os.environ,
        PYTHONPATH=path,
        SB3SP_TEST_FAIL_AFTER="40",
        SB3SP_TEST_MARKER=str(tmp_path / "marker"),
    )
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "sb3_selfplay.cli",
            "train",
            "SumoAnts-v0",
            "--timesteps",
            "4096",
            "--n-envs",
            "2",
            "--vec-env",
            "subproc",
            "--n-steps",
            "128",
            "--run-dir",
            str(tmp_path / "s"),
            "--no-progress-bar",
        ],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 2, done.stderr[-3000:]
    last = done.stderr.strip().splitlines()[-1]
    # Sumo Ants trains one policy for both seats (its own recipe), member m0
    assert last == "error: member m0: an env worker failed: RuntimeError: boom: the env failed"
    assert (tmp_path / "marker").exists()
    assert not list(tmp_path.glob("MUJOCO_LOG.TXT"))


class _FailingEnv(gymnasium.Env):
    """A one-number env whose second copy raises on its first step."""

    observation_space = gymnasium.spaces.Box(-1.0, 1.0, (1,), np.float32)
    action_space = gymnasium.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def __init__(self, rank: int) -> None:
        self.rank = rank

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(1, np.float32), {}

    def step(self, action):
        if self.rank == 1:
            raise RuntimeError(f"rank {self.rank} failed")
        return np.zeros(1, np.float32), 0.0, False, False, {}


def test_close_vec_env_never_blocks_on_a_dead_worker(tmp_path):
    from stable_baselines3.common.vec_env import SubprocVecEnv, VecNormalize

    from sb3_selfplay.vec import (
        WORKER_ERRORS,
        FailureRecorder,
        close_vec_env,
        worker_failure_message,
    )

    def make(rank):
        return lambda: FailureRecorder(_FailingEnv(rank), tmp_path)

    # forkserver (SB3's default): with fork, a sibling inherits the dead worker's pipe end
    venv = VecNormalize(SubprocVecEnv([make(0), make(1)], start_method="forkserver"))
    venv.reset()
    with pytest.raises(WORKER_ERRORS) as excinfo:
        venv.step(np.zeros((2, 1), np.float32))
    base = venv.venv
    assert base.waiting  # worker 0's result was read: SB3's own close() would block here
    close_vec_env(venv)
    assert base.closed and not any(process.is_alive() for process in base.processes)
    assert worker_failure_message(tmp_path, excinfo.value) == (
        "an env worker failed: RuntimeError: rank 1 failed"
    )
    close_vec_env(venv)  # closing twice is harmless
