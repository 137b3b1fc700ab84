"""``sb3-selfplay tune``: the search space, storages, pruning, and real studies with tiny
budgets (SQLite in one process; PostgreSQL with two worker processes at once)."""

from __future__ import annotations

import os
import shlex
import subprocess
import sys
from pathlib import Path

import optuna
import pytest
from optuna.trial import TrialState
from postgres_server import postgres_server, why_unavailable

from sb3_selfplay import tune
from sb3_selfplay.cli import main

ENV = "sb3_selfplay/SumoHumans-v0"  # shared seats: one policy per trial's run
# every study here: 1 env, 20-step games, 2 evaluation games per panel player
TINY = ["--n-envs", "1", "--games", "2", "--max-pool", "1", "--sampler-seed", "0"]


# ------------------------------------------------------------------------- search space
def test_sampled_settings_are_valid_for_every_budget_and_pool() -> None:
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0), direction="maximize")
    for budget, n_envs, max_pool in [(256, 1, 1), (100_000, 4, 3), (2_000_000, 8, 3)]:
        for _ in range(40):
            trial = study.ask()
            params = tune.sample_params(trial, budget, n_envs=n_envs, max_pool=max_pool)
            rollout = params.n_steps * n_envs
            assert params.batch_size >= 64
            assert rollout % params.batch_size == 0
            assert 64 <= params.n_steps <= 2048
            per_member = budget // params.pool
            if budget >= 2 * 64 * n_envs * max_pool:  # two rollouts fit unless tiny
                assert 2 * rollout <= budget // max_pool
            assert 1 <= params.pool <= max_pool
            assert 0.0 <= params.delta <= 1.0
            assert 1 <= params.anneal_timesteps <= per_member
            assert 3e-5 <= params.learning_rate <= 3e-3
            assert params.width in (64, 128, 256)
            study.tell(trial, 0.0)


def test_train_command_names_every_setting() -> None:
    params = tune.TrialParams(
        learning_rate=1e-4,
        n_steps=256,
        batch_size=128,
        n_epochs=4,
        width=64,
        delta=0.5,
        anneal_timesteps=1000,
        snapshot_every=2,
        pool=3,
    )
    words = shlex.split(params.train_command(ENV, "runs/best", 5000, "ppo", seed=7))
    assert words[:3] == ["sb3-selfplay", "train", ENV]
    flags = dict(zip(words[3::2], words[4::2], strict=True))
    assert flags == {
        "--run-dir": "runs/best",
        "--pool": "3",
        "--algo": "ppo",
        "--timesteps": "5000",
        "--n-steps": "256",
        "--batch-size": "128",
        "--n-epochs": "4",
        "--learning-rate": "0.0001",
        "--width": "64",
        "--delta": "0.5",
        "--anneal-timesteps": "1000",
        "--snapshot-every": "2",
        "--seed": "7",
    }


# -------------------------------------------------------------------- storages, pruners
def test_storages_by_name(tmp_path: Path) -> None:
    default = tune.make_storage(None, tmp_path / "run")
    assert isinstance(default, optuna.storages.RDBStorage)
    assert (tmp_path / "run" / "study.db").is_file()
    for spec in (f"journal:{tmp_path / 'a' / 'study.journal'}", str(tmp_path / "b.log")):
        storage = tune.make_storage(spec, tmp_path)
        assert isinstance(storage, optuna.storages.JournalStorage)
        study = optuna.create_study(storage=storage, study_name="s", direction="maximize")
        study.enqueue_trial({"x": 1.0})
        study.optimize(lambda t: t.suggest_float("x", 0, 2), n_trials=1)
        again = optuna.load_study(storage=tune.make_storage(spec, tmp_path), study_name="s")
        assert [t.value for t in again.trials] == [1.0]


@pytest.mark.parametrize(
    "spec, message",
    [
        ("redis://localhost/0", "unknown storage 'redis://localhost/0'"),
        ("study.db", "unknown storage 'study.db'"),
        ("postgresql://nobody@127.0.0.1:1/none", "cannot open storage"),
    ],
)
def test_bad_storage_is_one_line_and_status_2(
    tmp_path: Path, capsys, spec: str, message: str
) -> None:
    status = main(["tune", ENV, "--storage", spec, "--run-dir", str(tmp_path), "--trials", "1"])
    err = capsys.readouterr().err
    assert status == 2
    assert err.startswith("error: ") and message in err
    assert len(err.strip().splitlines()) == 1
    assert "Traceback" not in err


@pytest.mark.parametrize(
    "spec, cls",
    [
        ("median", optuna.pruners.MedianPruner),
        ("halving", optuna.pruners.SuccessiveHalvingPruner),
        ("none", optuna.pruners.NopPruner),
        ("threshold:0.2", optuna.pruners.ThresholdPruner),
    ],
)
def test_pruners_by_name(spec: str, cls: type) -> None:
    assert isinstance(tune.make_pruner(spec), cls)


@pytest.mark.parametrize("spec", ["best", "threshold:x", "threshold:2"])
def test_bad_pruner(spec: str, tmp_path: Path, capsys) -> None:
    assert main(["tune", ENV, "--pruner", spec, "--run-dir", str(tmp_path)]) == 2
    assert "pruner" in capsys.readouterr().err


def test_summary_without_enough_complete_trials(tmp_path: Path) -> None:
    study = optuna.create_study(direction="maximize")
    lines: list[str] = []
    result = tune.summarize(study, tmp_path, print_fn=lines.append)
    assert result["best"] is None and result["plots"] == []
    assert "no trial completed" in "\n".join(lines)
    study.optimize(lambda t: t.suggest_float("x", 0, 1), n_trials=1)
    result = tune.summarize(study, tmp_path, print_fn=lines.append)
    assert result["plots"] == [tmp_path / "optimization_history.png"]
    assert "needs 2 complete trials" in result["skipped"]["param_importances.png"]
    assert not (tmp_path / "param_importances.png").exists()


# ----------------------------------------------------------------------------- studies
def test_two_trial_study_on_sqlite(tmp_path: Path, capsys) -> None:
    run_dir = tmp_path / "tune"
    status = main(
        [
            "tune",
            ENV,
            "--trials",
            "2",
            "--budget",
            "128",
            "--reports",
            "2",
            "--max-steps",
            "5",
            "--run-dir",
            str(run_dir),
            *TINY,
        ]
    )
    out = capsys.readouterr().out
    assert status == 0
    study = optuna.load_study(
        study_name="tune-SumoHumans-v0", storage=f"sqlite:///{run_dir / 'study.db'}"
    )
    assert [t.state for t in study.trials] == [TrialState.COMPLETE] * 2
    for trial in study.trials:
        # two evaluations each, at the same nominal steps, real win rates in [0, 1]
        assert sorted(trial.intermediate_values) == [64, 128]
        assert all(0.0 <= v <= 1.0 for v in trial.intermediate_values.values())
        assert trial.value == trial.intermediate_values[128]
        run = Path(trial.user_attrs["run_dir"])
        assert run.parent == run_dir and (run / "run.json").is_file()
        assert list((run / "store").rglob("*.safetensors"))  # it trained by self-play
    best = study.best_trial
    assert f"best trial: {best.number}" in out
    command = best.user_attrs["command"]
    assert command in out and command.startswith(f"sb3-selfplay train {ENV} --run-dir ")
    assert f"--n-steps {best.user_attrs['n_steps']}" in command
    # the command is one the train subcommand accepts, with the trial's settings
    from sb3_selfplay.cli import build_parser

    args = build_parser().parse_args(shlex.split(command)[1:])
    assert args.func.__name__ == "_cmd_train"
    assert (args.n_steps, args.batch_size) == (
        best.user_attrs["n_steps"],
        best.user_attrs["batch_size"],
    )
    assert (args.n_epochs, args.width) == (best.params["n_epochs"], best.params["width"])
    assert args.delta == pytest.approx(best.params["delta"], abs=1e-3)
    assert args.timesteps == 128 and args.max_steps == 5 and args.n_envs == 1
    assert (run_dir / "optimization_history.png").stat().st_size > 0
    assert (run_dir / "param_importances.png").stat().st_size > 0
    assert study.user_attrs["budget"] == 128 and study.user_attrs["env_id"] == ENV


def test_worker_with_other_settings_is_refused(tmp_path: Path, capsys) -> None:
    storage = f"sqlite:///{tmp_path / 'study.db'}"
    study = optuna.create_study(storage=storage, study_name="s", direction="maximize")
    study.set_user_attr("budget", 999)
    status = main(
        [
            "tune",
            ENV,
            "--storage",
            storage,
            "--study-name",
            "s",
            "--budget",
            "128",
            "--run-dir",
            str(tmp_path / "run"),
            *TINY,
        ]
    )
    assert status == 2
    assert "budget=999" in capsys.readouterr().err
    assert len(optuna.load_study(study_name="s", storage=storage).trials) == 0


@pytest.fixture(scope="module")
def postgres():
    reason = why_unavailable()
    if reason is not None:
        pytest.skip(f"no PostgreSQL server for this test: {reason}")
    with postgres_server() as server:
        yield server


def test_two_workers_share_one_study_on_postgresql(postgres, tmp_path: Path) -> None:
    """Two processes at once on one PostgreSQL study: every trial runs exactly once.

    Games last 1 step, so every evaluation game is a draw and every win rate is exactly 0:
    worker A (no pruner) completes its trials; worker B prunes any trial below a win rate of
    0.5, so its trials stop at their first evaluation. Nothing is faked; the pruning decision
    goes through Optuna and the database.
    """
    run_dir = tmp_path / "shared"
    common = [
        sys.executable,
        "-m",
        "sb3_selfplay.cli",
        "tune",
        ENV,
        "--storage",
        postgres.url,
        "--study-name",
        "two-workers",
        "--trials",
        "2",
        "--budget",
        "128",
        "--reports",
        "2",
        "--max-steps",
        "1",
        "--run-dir",
        str(run_dir),
        "--n-envs",
        "1",
        "--games",
        "2",
        "--max-pool",
        "1",
    ]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    workers = {
        "A": subprocess.Popen(
            [*common, "--pruner", "none", "--sampler-seed", "1"],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=env,
        ),
        "B": subprocess.Popen(
            [*common, "--pruner", "threshold:0.5", "--sampler-seed", "2"],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=env,
        ),
    }
    outputs = {name: proc.communicate(timeout=300)[0] for name, proc in workers.items()}
    for name, proc in workers.items():
        assert proc.returncode == 0, f"worker {name}:\n{outputs[name]}"

    study = optuna.load_study(study_name="two-workers", storage=postgres.url)
    trials = study.trials
    assert sorted(t.number for t in trials) == [0, 1, 2, 3]  # none lost, none extra
    by_worker: dict[str, list[optuna.trial.FrozenTrial]] = {}
    for trial in trials:
        by_worker.setdefault(trial.user_attrs["worker"], []).append(trial)
    pid = {name: f":{proc.pid}" for name, proc in workers.items()}
    worker_a = next(w for w in by_worker if w.endswith(pid["A"]))
    worker_b = next(w for w in by_worker if w.endswith(pid["B"]))
    assert len(by_worker) == 2
    assert [t.state for t in by_worker[worker_a]] == [TrialState.COMPLETE] * 2
    assert [t.state for t in by_worker[worker_b]] == [TrialState.PRUNED] * 2
    for trial in by_worker[worker_a]:
        assert trial.intermediate_values == {64: 0.0, 128: 0.0}
    for trial in by_worker[worker_b]:
        assert trial.intermediate_values == {64: 0.0}  # stopped at the first evaluation
    # each trial trained once, in its own folder
    folders = [Path(t.user_attrs["run_dir"]) for t in trials]
    assert len(set(folders)) == 4
    assert sorted(p.name for p in run_dir.glob("trial_*")) == sorted(f.name for f in folders)
    for folder in folders:
        assert (folder / "run.json").is_file()
    assert "pruned at 64 steps" in outputs["B"]


_ZOO_CANDIDATES = (
    [Path(os.environ["SB3_SELFPLAY_BANSAL_ZOO"])]
    if os.environ.get("SB3_SELFPLAY_BANSAL_ZOO")
    else [
        Path(__file__).resolve().parents[2] / "shared/reference/bansal-zoo",
        Path("/work/shared/reference/bansal-zoo"),
    ]
)
ZOO_DIR = next((p for p in _ZOO_CANDIDATES if p.is_dir()), _ZOO_CANDIDATES[0])
KEEPER = "agent-zoo_kick-and-defend_defender_agent2_parameters-v1.pkl"
KICKER = "agent-zoo_kick-and-defend_kicker_agent1_parameters-v1.pkl"


@pytest.mark.skipif(
    not (ZOO_DIR / KEEPER).is_file(),
    reason=f"released agent zoo not found at {ZOO_DIR} (set SB3_SELFPLAY_BANSAL_ZOO)",
)
def test_reference_joins_the_panel_on_the_other_role(tmp_path: Path) -> None:
    config = tune.TuneConfig(
        "sb3_selfplay/KickAndDefendKicker-v0", tmp_path, budget=128, reference=str(ZOO_DIR / KEEPER)
    )
    objective = tune.SelfPlayObjective(config, trainer_cls=object)
    assert list(objective.panel) == ["zero", "random", f"ref:{Path(KEEPER).stem}"]
    assert objective.panel[f"ref:{Path(KEEPER).stem}"].seat == 1  # the keeper's seat
    assert objective.seat == 0  # the learner kicks
    wrong = tune.TuneConfig(
        "sb3_selfplay/KickAndDefendKicker-v0", tmp_path, budget=128, reference=str(ZOO_DIR / KICKER)
    )
    with pytest.raises(ValueError, match="needs a keeper"):
        tune.SelfPlayObjective(wrong, trainer_cls=object)


def test_a_failing_trial_is_recorded_and_the_study_goes_on(tmp_path: Path) -> None:
    class Diverges:  # a trainer whose training breaks, as a NaN in PPO's loss does
        def __init__(self, *args, **kwargs) -> None:
            self.members = []

        def learn(self, timesteps: int) -> None:
            raise ValueError("Expected parameter loc to satisfy the constraint Real()")

        def close(self) -> None:
            self.closed = True

    config = tune.TuneConfig(ENV, tmp_path, budget=128, reports=1, n_envs=1)
    study = tune.run_study(config, 2, None, "s", tune.make_pruner("none"), trainer_cls=Diverges)
    assert [t.state for t in study.trials] == [TrialState.FAIL] * 2
    lines: list[str] = []
    tune.summarize(study, tmp_path, print_fn=lines.append)
    assert "2 trials (2 fail)" in lines[0]


def test_separate_seats_are_scored_as_pairs(tmp_path: Path) -> None:
    """Run to Goal trains one policy per seat: a trial scores agent0-i and agent1-i together,
    each in its own seat, and its budget is shared by both."""
    from sb3_selfplay.trainer import SelfPlayTrainer

    config = tune.TuneConfig("sb3_selfplay/RunToGoalAnts-v0", tmp_path, budget=128, games=2)
    objective = tune.SelfPlayObjective(config)
    assert objective._seats_trained() == 2
    hyperparams = dict(n_envs=1, n_steps=32, batch_size=32, n_epochs=1)
    with SelfPlayTrainer(
        config.env_id, tmp_path / "run", hyperparams=hyperparams, max_steps=8
    ) as trainer:
        trainer.learn(32)
        ((name, player),) = objective._scored_players(trainer)
        assert name == "agent0-0+agent1-0"
        assert {seat: Path(path).parent.name for seat, path in player.items()} == {
            0: "agent0-0",
            1: "agent1-0",
        }
        rate, rates = objective.evaluate(player)
    assert 0.0 <= rate <= 1.0 and set(rates) == {"zero", "random"}
