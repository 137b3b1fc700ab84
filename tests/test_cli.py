"""Tests for the ``sb3-selfplay`` command line (:mod:`sb3_selfplay.cli`)."""

from __future__ import annotations

import contextlib
import importlib.util
import io
import json
import os
import pickle
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sb3_selfplay import reference
from sb3_selfplay.cli import main
from sb3_selfplay.store import SnapshotStore, load_snapshot
from sb3_selfplay.view import ENV_IDS

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
SHORT = ["--max-steps", "5", "--no-progress-bar"]


def _write_reference_file(path: Path, game: str = "run-to-goal-ants") -> Path:
    """A well-formed released-agent parameter file (zero weights, unit filter counts)."""
    spec = reference.REFERENCE_GAMES[game]
    layout = (reference.mlp_layout if spec.architecture == "mlp" else reference.lstm_layout)(
        spec.obs_dim, spec.act_dim
    )
    parts = []
    for name, shape in layout:
        value = np.ones(shape) if name.endswith("/count") else np.zeros(shape)
        parts.append(np.asarray(value, dtype=np.float32).reshape(-1))
    path.write_bytes(pickle.dumps(np.concatenate(parts), protocol=3))
    return path


def _error(capsys) -> str:
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err
    return captured.err


# ----------------------------------------------------------------------------------- envs
def test_envs_lists_every_registered_id(capsys):
    assert main(["envs"]) == 0
    out = capsys.readouterr().out
    for env_id in ENV_IDS:
        assert f"sb3_selfplay/{env_id}" in out
    lines = {line.split()[0]: line for line in out.splitlines() if line.startswith("sb3_")}
    assert len(lines) == 8
    assert " 137 " in lines["sb3_selfplay/SumoAnts-v0"]
    assert "8 in [-1, 1]" in lines["sb3_selfplay/SumoAnts-v0"]
    assert " 384 " in lines["sb3_selfplay/KickAndDefendKeeper-v0"]
    assert "keeper (seat 1)" in lines["sb3_selfplay/KickAndDefendKeeper-v0"]
    assert "kick-and-defend (kicker vs keeper)" in out


def test_module_entry_point_runs():
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    done = subprocess.run(
        [sys.executable, "-m", "sb3_selfplay.cli", "envs"],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert "sb3_selfplay/YouShallNotPassRunner-v0" in done.stdout


def test_help_and_missing_command(capsys):
    assert main(["--help"]) == 0
    assert "crossplay" in capsys.readouterr().out
    assert main([]) == 2
    assert "required" in capsys.readouterr().err


# ------------------------------------------------------------------------------- evaluate
def test_evaluate_builtin_players(capsys):
    assert main(["evaluate", "sumo-ants", "random", "zero", "--games", "2", *SHORT]) == 0
    out = capsys.readouterr().out
    assert "random vs zero in sumo-ants (alternating seats)" in out
    assert "2 games: 0 won, 2 drawn, 0 lost" in out
    assert "95% CI" in out
    assert "mean episode length 5.0 steps" in out


def test_evaluate_asymmetric_game_with_explicit_seat(capsys):
    assert (
        main(
            [
                "evaluate",
                "kick-and-defend",
                "zero",
                "random",
                "--games",
                "2",
                "--seat-a",
                "1",
                *SHORT,
            ]
        )
        == 0
    )
    assert "zero on seat 1" in capsys.readouterr().out


def test_evaluate_reference_agent(tmp_path, capsys):
    path = _write_reference_file(tmp_path / "my_ant_agent.pkl")
    assert (
        main(["evaluate", "run-to-goal-ants", f"ref:{path}", "zero", "--games", "2", *SHORT]) == 0
    )
    out = capsys.readouterr().out
    assert "my_ant_agent vs zero" in out
    assert "2 games:" in out


# ------------------------------------------------------------------------------ crossplay
def test_crossplay_prints_matrix_and_ratings_and_plots(tmp_path, capsys):
    plot = tmp_path / "cross.png"
    assert (
        main(
            [
                "crossplay",
                "run-to-goal-ants",
                "random",
                "zero",
                "random",
                "--games",
                "2",
                "--plot",
                str(plot),
                *SHORT,
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "win rate of row vs column" in out
    assert "random#2" in out  # repeated players get distinct names
    assert "Elo ratings:" in out
    ratings = re.findall(r"^\s+(\S+)\s+(\d+\.\d)$", out, flags=re.MULTILINE)
    assert {name for name, _ in ratings} == {"random", "zero", "random#2"}
    assert f"heatmap saved to {plot}" in out
    data = plot.read_bytes()
    assert data[:8] == PNG_MAGIC and len(data) > 1000


# ----------------------------------------------------------------------------- bad input
def test_unknown_game_is_a_usage_error(capsys):
    assert main(["evaluate", "chess", "random", "zero"]) == 2
    err = _error(capsys)
    assert "unknown game 'chess'" in err
    assert "sumo-ants" in err and "kick-and-defend" in err
    assert main(["crossplay", "chess", "random", "zero"]) == 2
    assert "unknown game 'chess'" in _error(capsys)


def test_unknown_env_id_lists_valid_ids(tmp_path, capsys):
    assert main(["train", "Chess-v0", "--timesteps", "10", "--run-dir", str(tmp_path)]) == 2
    err = _error(capsys)
    assert "error:" in err and "unknown env id 'Chess-v0'" in err
    for env_id in ENV_IDS:
        assert f"sb3_selfplay/{env_id}" in err


def test_missing_snapshot_file(tmp_path, capsys):
    missing = tmp_path / "main" / "v00000007.safetensors"
    assert main(["evaluate", "sumo-ants", str(missing), "random", *SHORT]) == 2
    err = _error(capsys)
    assert err.startswith("error: ")
    assert "no such snapshot file" in err and str(missing) in err


def test_corrupt_snapshot_file(tmp_path, capsys):
    corrupt = tmp_path / "v00000001.safetensors"
    corrupt.write_bytes(np.random.default_rng(0).bytes(512))
    assert main(["evaluate", "sumo-ants", "random", str(corrupt), *SHORT]) == 2
    err = _error(capsys)
    assert err.startswith("error: snapshot ")
    assert str(corrupt) in err
    assert main(["crossplay", "sumo-ants", "random", str(corrupt), *SHORT]) == 2
    assert str(corrupt) in _error(capsys)


def test_snapshot_directory_is_not_a_player(tmp_path, capsys):
    assert main(["evaluate", "sumo-ants", str(tmp_path), "random", *SHORT]) == 2
    err = _error(capsys)
    assert "is a directory; pass one snapshot file" in err and "holds no snapshot files" in err


def test_snapshot_directory_hint_names_a_file_that_exists(tmp_path, capsys):
    member = tmp_path / "main"
    member.mkdir()
    for version in (1, 2):
        (member / f"v0000000{version}.safetensors").write_bytes(b"")
        os.utime(member / f"v0000000{version}.safetensors", ns=(version * 10**9,) * 2)
    newest = member / "v00000002.safetensors"
    for directory in (tmp_path, member):  # a store root and one member's folder
        assert main(["evaluate", "sumo-ants", str(directory), "random", *SHORT]) == 2
        err = _error(capsys)
        assert f"the newest one there, {newest}" in err and "main/main" not in err


def test_unknown_player_name(capsys):
    assert main(["evaluate", "sumo-ants", "randm", "zero", *SHORT]) == 2
    err = _error(capsys)
    assert "'randm'" in err and "random, zero" in err


def test_asymmetric_game_without_seat(capsys):
    assert main(["evaluate", "you-shall-not-pass", "random", "zero", *SHORT]) == 2
    err = _error(capsys)
    assert "asymmetric" in err and "--seat-a 0" in err and "blocker" in err


def test_bad_reference_files(tmp_path, capsys):
    missing = tmp_path / "nope.pkl"
    assert main(["evaluate", "sumo-ants", f"ref:{missing}", "zero", *SHORT]) == 2
    assert "does not exist" in _error(capsys)
    wrong_game = _write_reference_file(tmp_path / "ant.pkl", "run-to-goal-ants")
    assert main(["evaluate", "sumo-ants", f"ref:{wrong_game}", "zero", *SHORT]) == 2
    assert "does not match game 'sumo-ants'" in _error(capsys)


def test_crossplay_needs_two_players(capsys):
    assert main(["crossplay", "sumo-ants", "random", *SHORT]) == 2
    assert "at least two players" in _error(capsys)


def test_bad_numbers_are_usage_errors(capsys):
    assert main(["evaluate", "sumo-ants", "random", "zero", "--games", "0"]) == 2
    assert "must be >= 1" in _error(capsys)
    assert main(["evaluate", "sumo-ants", "random", "zero", "--seat-a", "2"]) == 2
    assert "expected 0, 1 or alternate" in _error(capsys)


# ---------------------------------------------------------------------------------- train
TINY = [
    "--n-envs",
    "1",
    "--n-steps",
    "64",
    "--batch-size",
    "64",
    "--max-steps",
    "40",
    "--eval-games",
    "2",
]


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> tuple[Path, str]:
    """A tiny PPO self-play run on Run to Goal Ants (run directory, CLI output)."""
    root = tmp_path_factory.mktemp("train")
    run = root / "run"
    argv = [
        "train",
        "RunToGoalAnts-v0",
        "--timesteps",
        "256",
        *TINY,
        "--run-dir",
        str(run),
        "--save",
        str(root / "models"),
    ]
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(argv) == 0
    return run, out.getvalue()


def test_train_writes_snapshots_final_and_table(trained):
    run, out = trained
    store = SnapshotStore(run / "store")
    # Run to Goal trains a policy per seat; the training store holds only training snapshots
    assert store.names() == ["agent0-0", "agent1-0"]
    for seat, name in enumerate(("agent0-0", "agent1-0")):
        assert len(store.versions(name)) >= 4  # initial + one per rollout after the first
        final = SnapshotStore(run / "final").path(name, 1)
        assert f"final snapshot of {name}: {final}" in out
        snapshot = load_snapshot(final)
        assert snapshot.info.policy_class == "ActorCriticPolicy"
        assert snapshot.info.observation_space.shape == (122,)
        assert snapshot.info.timestep == 256
        assert snapshot.obs_stats is not None
        assert snapshot.info.game == "run-to-goal-ants"
        assert snapshot.info.role == f"agent{seat}"  # it only ever played its own seat
        table = [line for line in out.splitlines() if line.startswith(f"{name} ")]
        assert len(table) == 1 and " 256 " in table[0] and table[0].count("/") >= 4
        assert (run.parent / "models" / f"{name}.zip").is_file()
        assert (run.parent / "models" / f"{name}_vecnormalize.pkl").is_file()


def test_trained_snapshot_plays_through_the_cli(trained, capsys):
    run, _ = trained
    final = SnapshotStore(run / "final").path("agent0-0", 1)
    argv = ["evaluate", "run-to-goal-ants", str(final), "random", "--games", "2", "--seat-a", "0"]
    assert main([*argv, *SHORT]) == 0
    assert "agent0-0/v00000001 vs random" in capsys.readouterr().out
    # a Run to Goal snapshot does not fit Sumo's observations
    assert main(["evaluate", "sumo-ants", str(final), "random", *SHORT]) == 2
    err = _error(capsys)
    assert "observation space mismatch" in err and str(final) in err


def test_train_recurrent_ppo(tmp_path, capsys):
    run = tmp_path / "run"
    assert (
        main(
            [
                "train",
                "sb3_selfplay/SumoAnts-v0",
                "--algo",
                "recurrentppo",
                "--timesteps",
                "64",
                "--n-envs",
                "1",
                "--n-steps",
                "32",
                "--batch-size",
                "32",
                "--max-steps",
                "20",
                "--eval-games",
                "2",
                "--run-dir",
                str(run),
                "--no-progress-bar",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    final = SnapshotStore(run / "final").path("m0", 1)  # Sumo Ants: one policy for both seats
    assert f"final snapshot of m0: {final}" in out
    assert load_snapshot(final).info.policy_class == "RecurrentActorCriticPolicy"
    assert json.loads((run / "run.json").read_text())["hyperparams"]["n_epochs"] == 3  # paper


@pytest.mark.skipif(
    importlib.util.find_spec("tensorboard") is not None, reason="tensorboard is installed"
)
def test_tensorboard_log_without_tensorboard(tmp_path, capsys):
    assert (
        main(
            [
                "train",
                "SumoAnts-v0",
                "--timesteps",
                "64",
                "--run-dir",
                str(tmp_path / "s"),
                "--tensorboard-log",
                str(tmp_path / "tb"),
            ]
        )
        == 2
    )
    assert "needs the tensorboard package" in _error(capsys)


def test_train_rejects_bad_options(tmp_path, capsys):
    base = [
        "train",
        "KickAndDefendKicker-v0",
        "--timesteps",
        "64",
        "--run-dir",
        str(tmp_path / "s"),
        "--n-envs",
        "1",
        "--n-steps",
        "32",
    ]
    assert main([*base, "--batch-size", "64"]) == 2
    assert "exceeds the rollout size" in _error(capsys)
    assert main([*base, "--delta", "1.5"]) == 2
    assert "must be in [0, 1]" in _error(capsys)
    assert main([*base, "--alpha-end", "1.5"]) == 2
    assert "argument --alpha-end: value must be in [0, 1], got '1.5'" in _error(capsys)
    assert main([*base, "--pool", "0"]) == 2
    assert "must be >= 1" in _error(capsys)
    not_a_dir = tmp_path / "file"
    not_a_dir.write_text("x")
    assert main(["train", "SumoAnts-v0", "--timesteps", "64", "--run-dir", str(not_a_dir)]) == 2
    assert "is not a folder" in _error(capsys)


def test_crossplay_plot_without_matplotlib_names_the_extra(tmp_path, capsys, monkeypatch):
    real_find_spec = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util,
        "find_spec",
        lambda name, *a: None if name == "matplotlib" else real_find_spec(name, *a),
    )
    assert (
        main(
            ["crossplay", "sumo-ants", "random", "zero", "--plot", str(tmp_path / "cp.png"), *SHORT]
        )
        == 2
    )
    assert "pip install 'sb3-selfplay[plot]'" in _error(capsys)
    assert not (tmp_path / "cp.png").exists()
