"""rl-zoo3, unforked, on our ids: train (with EvalCallback against a fixed opponent), enjoy
(headless), record_video (through ``python -m sb3_selfplay.zoo``) and ``-optimize`` with the
self-play sampler, each as a subprocess with a tiny budget; and the callback's run folders."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import optuna
import pytest

pytest.importorskip("rl_zoo3")

ROOT = Path(__file__).resolve().parents[1]
ENV = "sb3_selfplay/SumoAnts-v0"
FOLDER = "sb3_selfplay-SumoAnts-v0"
# 5-step games, one env, 64-step rollouts
TINY_ENV = ["--env-kwargs", "max_steps:5", "--eval-env-kwargs", "max_steps:5", "opponent:'zero'"]


def _zoo_train(conf: Path = ROOT / "zoo_configs" / "ppo.yml", folder: str = "logs") -> list[str]:
    """rl-zoo3's train on our Sumo Ants with a hyperparameter file, logging to ``folder``."""
    return [
        "-m",
        "rl_zoo3.train",
        "--algo",
        "ppo",
        "--env",
        ENV,
        "--gym-packages",
        "sb3_selfplay",
        "--conf-file",
        str(conf),
        "-f",
        folder,
    ]


#: the generated hyperparameter file, logging to ./logs
ZOO_TRAIN = _zoo_train()


def _run(args: list[str], cwd: Path) -> str:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    proc = subprocess.run(
        [sys.executable, *args], cwd=cwd, capture_output=True, text=True, timeout=300, env=env
    )
    output = proc.stdout + proc.stderr
    assert proc.returncode == 0, f"{' '.join(args)} failed:\n{output[-4000:]}"
    return output


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> Path:
    """One tiny ``rl_zoo3.train`` run with an EvalCallback against the zero opponent."""
    cwd = tmp_path_factory.mktemp("zoo")
    _run(
        [
            *ZOO_TRAIN,
            "-n",
            "128",
            "--eval-freq",
            "64",
            "--eval-episodes",
            "2",
            "--seed",
            "0",
            "--hyperparams",
            "n_envs:1",
            "n_steps:64",
            "batch_size:64",
            *TINY_ENV,
        ],
        cwd,
    )
    return cwd


def test_train_keeps_snapshots_in_its_log_folder_and_evaluates(trained: Path) -> None:
    run = trained / "logs" / "ppo" / f"{FOLDER}_1"
    snapshots = sorted((run / "snapshots" / "main").glob("v*.safetensors"))
    assert len(snapshots) >= 2  # the initial policy and one per rollout
    assert not (trained / "logs" / "snapshots").exists()  # no shared fixed folder
    evaluations = np.load(run / "evaluations.npz")
    assert evaluations["timesteps"].tolist() == [64, 128]  # EvalCallback ran and returned
    assert evaluations["ep_lengths"].tolist() == [[5, 5], [5, 5]]
    assert (run / f"{FOLDER}.zip").is_file()


def test_enjoy_headless(trained: Path) -> None:
    out = _run(
        [
            "-m",
            "rl_zoo3.enjoy",
            "--algo",
            "ppo",
            "--env",
            ENV,
            "--gym-packages",
            "sb3_selfplay",
            "-f",
            "logs",
            "-n",
            "12",
            "--no-render",
            "--env-kwargs",
            "max_steps:5",
        ],
        trained,
    )
    assert f"{FOLDER}.zip" in out


def test_record_video_through_sb3_selfplay_zoo(trained: Path, offscreen_rendering) -> None:
    _run(
        [
            "-m",
            "sb3_selfplay.zoo",
            "record_video",
            "--algo",
            "ppo",
            "--env",
            ENV,
            "-f",
            "logs",
            "-n",
            "8",
            "-o",
            "videos",
            "--env-kwargs",
            "max_steps:5",
        ],
        trained,
    )
    videos = list((trained / "videos").glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 0


def test_zoo_runner_refuses_unknown_scripts() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "sb3_selfplay.zoo", "push_to_hub"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert "record_video" in proc.stderr


def test_optimize_uses_the_selfplay_sampler_and_trial_folders(tmp_path: Path) -> None:
    storage = tmp_path / "study.log"
    _run(
        [
            *ZOO_TRAIN,
            "-n",
            "128",
            "-optimize",
            "--n-trials",
            "2",
            "--n-evaluations",
            "1",
            "--eval-episodes",
            "1",
            "--no-optim-plots",
            "--optimization-log-path",
            "logs/opt",
            "--storage",
            str(storage),
            "--study-name",
            "zoo",
            "--sampler",
            "random",
            "--seed",
            "3",
            "--hyperparams",
            "n_envs:1",
            *TINY_ENV,
        ],
        tmp_path,
    )
    study = optuna.load_study(
        study_name="zoo",
        storage=optuna.storages.JournalStorage(
            optuna.storages.journal.JournalFileBackend(str(storage))
        ),
    )
    assert [t.state.name for t in study.trials] == ["COMPLETE", "COMPLETE"]
    for trial in study.trials:
        assert {"delta", "anneal_fraction", "snapshot_every", "width"} <= set(trial.params)
        assert "net_arch" not in trial.params  # not rl-zoo3's generic sampler
        assert trial.user_attrs["batch_size"] >= 64
        assert trial.user_attrs["n_steps"] % trial.user_attrs["batch_size"] == 0
        # the callback took the trial's self-play settings
        applied = trial.user_attrs["selfplay"]
        assert applied["delta"] == trial.params["delta"]
        assert applied["snapshot_every"] == trial.params["snapshot_every"]
        folder = tmp_path / "logs" / "opt" / f"trial_{trial.number}" / "snapshots" / "main"
        assert list(folder.glob("v*.safetensors"))
    assert list((tmp_path / "logs" / "ppo").glob("report_*.csv"))  # pandas was there

    # train with a stored trial's settings (rl-zoo3 skips --trial-id 0, so take trial 1)
    out = _run(
        [
            *_zoo_train(folder="best"),
            "-n",
            "64",
            "--storage",
            str(storage),
            "--study-name",
            "zoo",
            "--trial-id",
            "1",
            "--hyperparams",
            "n_envs:1",
            *TINY_ENV[:2],
        ],
        tmp_path,
    )
    assert "set these in SelfPlayCallback" in out  # says which settings it could not apply
    import yaml

    # rl-zoo3 dumps an OrderedDict (a file this test's own run wrote)
    saved = dict(
        yaml.load(
            (tmp_path / "best" / "ppo" / f"{FOLDER}_1" / FOLDER / "config.yml").read_text(),
            Loader=yaml.UnsafeLoader,
        )
    )
    assert saved["n_steps"] == study.trials[1].user_attrs["n_steps"]
    assert saved["learning_rate"] == study.trials[1].params["learning_rate"]


def test_other_env_ids_keep_rl_zoo3s_sampler() -> None:
    from rl_zoo3 import hyperparams_opt

    from sb3_selfplay.zoo import register

    assert register()
    sampler = hyperparams_opt.HYPERPARAMS_SAMPLER["ppo"]
    register()  # idempotent: not wrapped twice
    assert hyperparams_opt.HYPERPARAMS_SAMPLER["ppo"] is sampler
    trial = optuna.create_study().ask()
    params = sampler(trial, 1, 1, {})  # not called by an ExperimentManager of ours
    assert "net_arch" in trial.params and "delta" not in trial.params
    assert "policy_kwargs" in params


def _view_model(tmp_path: Path):
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    import sb3_selfplay  # noqa: F401

    venv = make_vec_env(ENV, n_envs=1, seed=0, env_kwargs={"max_steps": 5})
    return PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, verbose=0)


def test_callback_without_snapshot_dir_uses_the_logger_folder(tmp_path: Path) -> None:
    from stable_baselines3.common.logger import configure

    from sb3_selfplay.callbacks import SelfPlayCallback

    model = _view_model(tmp_path)
    model.set_logger(configure(str(tmp_path / "log"), ["csv"]))
    callback = SelfPlayCallback()
    model.learn(128, callback=callback)
    assert callback.snapshot_dir == str(tmp_path / "log" / "snapshots")
    assert len(list((tmp_path / "log" / "snapshots" / "main").glob("v*.safetensors"))) >= 2


def test_callback_without_any_folder_says_so(tmp_path: Path) -> None:
    from stable_baselines3.common.logger import Logger

    from sb3_selfplay.callbacks import SelfPlayCallback

    model = _view_model(tmp_path)
    model.set_logger(Logger(folder=None, output_formats=[]))
    with pytest.raises(ValueError, match="pass snapshot_dir"):
        model.learn(64, callback=SelfPlayCallback())


def test_eval_env_keeps_its_fixed_opponent_while_self_play_trains(tmp_path: Path) -> None:
    from stable_baselines3.common.callbacks import EvalCallback
    from stable_baselines3.common.env_util import make_vec_env

    from sb3_selfplay.callbacks import SelfPlayCallback

    model = _view_model(tmp_path)
    eval_env = make_vec_env(ENV, n_envs=1, seed=1, env_kwargs={"max_steps": 5, "opponent": "zero"})
    evaluation = EvalCallback(
        eval_env, eval_freq=64, n_eval_episodes=2, verbose=0, log_path=str(tmp_path / "eval")
    )
    selfplay = SelfPlayCallback(str(tmp_path / "store"))
    model.learn(192, callback=[selfplay, evaluation])
    assert evaluation.evaluations_timesteps == [64, 128, 192]  # every evaluation returned
    assert [len(x) for x in evaluation.evaluations_length] == [2, 2, 2]
    # the training envs play snapshots; the eval env still plays the fixed opponent
    assert model.get_env().get_attr("opponent_source") == [str(tmp_path / "store")]
    assert eval_env.get_attr("opponent_source") == ["zero"]
    assert eval_env.get_attr("opponent")[0].name == "zero"


def test_continuing_with_i_keeps_the_annealing_schedule(trained: Path) -> None:
    """``-i`` reloads the model and learn() zeroes its timestep counter; alpha must not
    restart at 1. The continued run anneals over 256 steps: after the first run's 128 steps,
    alpha starts at 0.5."""
    first = trained / "logs" / "ppo" / f"{FOLDER}_1" / f"{FOLDER}.zip"
    conf = trained / "anneal256.yml"
    conf.write_text(
        (ROOT / "zoo_configs" / "ppo.yml")
        .read_text()
        .replace("anneal_timesteps: 3000000", "anneal_timesteps: 256")
    )
    out = _run(
        [
            *_zoo_train(conf),
            "-n",
            "64",
            "-i",
            str(first),
            "--seed",
            "1",
            "--verbose",
            "1",
            "--hyperparams",
            "n_envs:1",
            "n_steps:64",
            "batch_size:64",
            *TINY_ENV,
        ],
        trained,
    )
    alphas = [
        float(line.split("|")[2])
        for line in out.splitlines()
        if line.strip().startswith("|") and line.split("|")[1].strip() == "alpha"
    ]
    assert alphas, out[-3000:]
    assert alphas[0] == pytest.approx(0.5)  # not 1: the schedule went on from step 128
    assert (trained / "logs" / "ppo" / f"{FOLDER}_2" / "snapshots").is_dir()


def test_a_zoo_entry_with_a_delay_a_floor_and_an_opponent_mix_trains_with_them(
    tmp_path: Path,
) -> None:
    """The generated entry's ``epsilon`` reaches rl-zoo3's VecNormalize (and so the snapshots),
    its ``curriculum_delay_timesteps`` the callback (the randomization stays at 0), and its
    opponent curriculum the envs (the share of ``zero`` starts at 1 and falls)."""
    from sb3_selfplay.presets import _zoo_entry, preset
    from sb3_selfplay.store import SnapshotStore

    values = {
        **preset(ENV),
        "norm_epsilon": 0.01,
        "curriculum_delay_timesteps": 1000,
        "fixed_opponents": {},
        "fixed_opponents_start": {"zero": 1.0},
        "fixed_opponents_timesteps": 1000,
        "fixed_opponents_delay_timesteps": 0,
    }
    conf = tmp_path / "floor.yml"
    conf.write_text("\n".join(_zoo_entry("SumoAnts-v0", "ppo", values)) + "\n")
    out = _run(
        [
            *_zoo_train(conf),
            *("-n", "128", "--seed", "0", "--verbose", "1"),
            *("--hyperparams", "n_envs:1", "n_steps:64", "batch_size:64"),
            *TINY_ENV,
        ],
        tmp_path,
    )

    def logged(key: str) -> list[float]:
        return [
            float(line.split("|")[2])
            for line in out.splitlines()
            if line.strip().startswith("|") and line.split("|")[1].strip() == key
        ]

    levels = logged("randomization")
    assert levels and set(levels) == {0.0}, out[-3000:]
    # pushed at the starts of the two rollouts of 64 timesteps: 1, then 1 - 64 / 1000
    assert logged("fixed_share_zero") == [1.0, pytest.approx(0.936)], out[-3000:]
    store = SnapshotStore(tmp_path / "logs" / "ppo" / f"{FOLDER}_1" / "snapshots")
    latest = store.load(("main", store.latest_version("main")))
    assert latest.obs_stats is not None and latest.obs_stats.epsilon == 0.01
