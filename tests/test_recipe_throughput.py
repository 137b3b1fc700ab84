"""``benchmarks/recipe_throughput.py --hyperparams``: the overrides reach every setup's member,
under the setup's own keys, and bad ones are refused by name before anything is timed."""

from __future__ import annotations

from types import ModuleType

import pytest

from sb3_selfplay.trainer import TrainerError


@pytest.fixture(scope="module")
def throughput(load_benchmark) -> ModuleType:
    return load_benchmark("recipe_throughput")


def test_the_overrides_reach_the_member_and_the_setup_keeps_its_own_keys(throughput, tmp_path):
    overrides = {"fixed_opponents_start": {"zero": 0.25}, "n_envs": 16, "learning_rate": 1e-4}
    trainer = throughput.build_trainer(
        "SumoAnts-v0", tmp_path / "run", 2, "dummy", 0, 512, overrides
    )
    try:
        values = trainer.hyperparams
        assert values["fixed_opponents_start"] == {"zero": 0.25}
        assert values["learning_rate"] == 1e-4
        # the setup's keys win over the overrides: 2 envs of 512 / 2 steps, not 16
        assert values["n_envs"] == 2 and values["n_steps"] == 256
        member = trainer.members[0]
        assert member.venv.num_envs == 2 and member.model.n_steps == 256
    finally:
        trainer.close()
    assert overrides["n_envs"] == 16  # the caller's dict is left as it was


def test_an_unknown_override_is_refused_by_name(throughput, tmp_path):
    with pytest.raises(TrainerError, match="unknown hyperparameter 'learning_rat'"):
        throughput.build_trainer(
            "SumoAnts-v0", tmp_path / "run", 2, "dummy", 0, 512, {"learning_rat": 1e-4}
        )


def test_hyperparams_that_are_not_json_stop_the_command_line(throughput, capsys):
    with pytest.raises(SystemExit) as stopped:
        throughput.main(["SumoAnts-v0", "--hyperparams", "{learning_rate: 1e-4}"])
    assert stopped.value.code == 2
    assert "--hyperparams: expected a JSON object" in capsys.readouterr().err
