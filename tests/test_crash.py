"""Crash tests: real ``sb3-selfplay train`` processes killed with SIGKILL, then resumed.

The kills are driven by what the trainer prints (``--verbose 1`` prints every snapshot it
saves), never by sleeping.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from tiny_run import logged

from sb3_selfplay.callbacks import linear_schedule_value
from sb3_selfplay.sampling import OpponentSampler
from sb3_selfplay.store import SnapshotStore, load_snapshot

N_ENVS, N_STEPS = 2, 32
ROLLOUT = N_ENVS * N_STEPS
ANNEAL = ROLLOUT * 16
TIMESTEPS = ROLLOUT * 14
#: the length of a run that is killed or interrupted: it must not finish before the signal
#: arrives (the trainer's output runs ahead of the test reading it)
LONG = ROLLOUT * 10_000


def _command(run: Path, *extra: str, timesteps: int = TIMESTEPS) -> list[str]:
    return [
        sys.executable,
        "-m",
        "sb3_selfplay.cli",
        "train",
        "SumoHumans-v0",
        "--run-dir",
        str(run),
        "--timesteps",
        str(timesteps),
        "--n-envs",
        str(N_ENVS),
        "--n-steps",
        str(N_STEPS),
        "--batch-size",
        "64",
        "--n-epochs",
        "1",
        "--max-steps",
        "16",
        "--checkpoint-every",
        "2",
        "--anneal-timesteps",
        str(ANNEAL),
        "--eval-games",
        "2",
        "--no-progress-bar",
        "--verbose",
        "1",
        *extra,
    ]


def _start(run: Path, *extra: str) -> subprocess.Popen:
    """A run that is to be killed or interrupted (it would train :data:`LONG` timesteps)."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen(
        _command(run, *extra, timesteps=LONG),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
        # as from a terminal: a test run started in the background (``cmd &``) inherits an
        # ignored SIGINT, and so would the trainer
        preexec_fn=_default_sigint,
    )


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _read_until_saves(
    process: subprocess.Popen, saves: int, members: tuple[str, ...] = ()
) -> list[str]:
    """Read the trainer's output until it has reported ``saves`` snapshots, and at least one
    of each of ``members`` (so each of their workers is past its start-up checkpoint)."""
    lines, seen, saved = [], 0, set()
    assert process.stdout is not None
    for line in process.stdout:
        lines.append(line)
        if line.startswith("saved snapshot"):
            seen += 1
            saved.add(line.split()[2].split("/")[0])
        if seen >= saves and saved >= set(members):
            break
    return lines


def _kill_after_saves(process: subprocess.Popen, saves: int) -> list[str]:
    """Read the trainer's output until it reports ``saves`` more snapshots, then SIGKILL it."""
    lines = _read_until_saves(process, saves)
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=120)
    assert process.returncode == -signal.SIGKILL, "".join(lines)
    return lines


def _check_store(run: Path) -> list[int]:
    """Every snapshot the store lists loads; sampling sees nothing else."""
    store = SnapshotStore(run / "store")
    versions = store.versions("m0")
    for version in versions:
        load_snapshot(store.path("m0", version))  # raises for a partial file
    import gymnasium

    env = gymnasium.make("sb3_selfplay/SumoHumans-v0")
    sampler = OpponentSampler(
        run / "store",
        observation_space=env.observation_space,
        action_space=env.action_space,
        game="sumo-humans",
    )
    assert sampler.pool() == {"m0": versions}
    env.close()
    return versions


def test_sigkill_then_resume_finishes_the_run(tmp_path):
    run = tmp_path / "run"
    for saves in (1, 3, 4):  # kill early, then twice more while resuming
        extra = ("--resume",) if (run / "run.json").exists() else ()
        _kill_after_saves(_start(run, *extra), saves)
        versions = _check_store(run)
        assert versions == list(range(1, len(versions) + 1))
        state = json.loads((run / "checkpoints" / "m0" / "state.json").read_text())
        assert (run / "checkpoints" / "m0" / state["params"]).is_file()
    before = _check_store(run)
    done = subprocess.run(_command(run, "--resume"), capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr
    after = _check_store(run)
    assert after[: len(before)] == before and after == list(range(1, len(after) + 1))
    state = json.loads((run / "checkpoints" / "m0" / "state.json").read_text())
    assert state["num_timesteps"] >= TIMESTEPS
    assert "final snapshot of m0" in done.stdout
    # alpha followed the schedule of the whole run, across every restart
    alphas = logged(run, "selfplay/alpha")
    assert alphas and alphas[-1][0] >= TIMESTEPS
    for step, alpha in alphas:
        assert alpha == pytest.approx(
            linear_schedule_value(1, 0, ANNEAL, step - ROLLOUT), abs=1e-6
        ), (step, alpha)


def _worker_pids(parent: int) -> list[int]:
    """The multiprocessing workers (spawned children running ``spawn_main``) of ``parent``."""
    children = Path(f"/proc/{parent}/task/{parent}/children").read_text().split()
    pids = []
    for pid in map(int, children):
        try:
            cmdline = Path(f"/proc/{pid}/cmdline").read_bytes()
        except FileNotFoundError:
            continue
        if b"spawn_main" in cmdline:
            pids.append(pid)
    return pids


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
def test_a_killed_worker_ends_the_run_promptly_and_corrupts_nothing(tmp_path):
    run = tmp_path / "run"
    process = _start(run, "--pool", "2", "--workers", "2")
    # under load one worker can save four snapshots before the other has started: wait for
    # both, or SIGTERM would reach a worker with nothing yet to checkpoint
    lines = _read_until_saves(process, 4, members=("m0", "m1"))
    workers = _worker_pids(process.pid)
    assert len(workers) == 2, lines
    os.kill(workers[0], signal.SIGKILL)
    out, _ = process.communicate(timeout=180)  # never hangs on the dead worker's pipe
    lines.append(out)
    assert process.returncode == 2, "".join(lines)
    error = [line for line in "".join(lines).splitlines() if line.startswith("error:")]
    assert len(error) == 1 and "died with exit code -9" in error[0], error
    store = SnapshotStore(run / "store")
    for name in ("m0", "m1"):
        for version in store.versions(name):
            load_snapshot(store.path(name, version))
    # the surviving worker checkpointed on its way out; the run resumes
    states = [
        json.loads((run / "checkpoints" / n / "state.json").read_text()) for n in ("m0", "m1")
    ]
    assert all(state["num_timesteps"] >= 0 for state in states)
    done = subprocess.run(
        _command(run, "--resume", "--workers", "2"), capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert "final snapshot of m1" in done.stdout


def test_ctrl_c_checkpoints_where_training_stopped(tmp_path):
    run = tmp_path / "run"
    process = _start(run, "--checkpoint-every", "1000")  # no periodic checkpoint in this run
    lines = _read_until_saves(process, 4)
    process.send_signal(signal.SIGINT)
    out, _ = process.communicate(timeout=120)
    assert process.returncode == 130, "".join(lines) + out
    assert "continue with --resume" in out
    state = json.loads((run / "checkpoints" / "m0" / "state.json").read_text())
    assert state["num_timesteps"] >= 3 * ROLLOUT  # not the start-up checkpoint at 0
    _check_store(run)
