"""The layers hold at import time: the games and the registration never load torch or SB3."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

HEAVY = ("torch", "stable_baselines3", "sb3_contrib")


def _run(code: str) -> dict:
    """Run ``code`` in a fresh interpreter; it prints a JSON object as its last line."""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=120)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _loaded_after(statement: str) -> list[str]:
    code = (f"import json, sys\n{statement}\n"
            f"print(json.dumps(sorted(m for m in {HEAVY!r} if m in sys.modules)))")
    return _run(code)


@pytest.mark.parametrize("statement", ["import sb3_selfplay.envs", "import sb3_selfplay",
                                       "from sb3_selfplay.envs import make_game; "
                                       "make_game('sumo-ants').reset(seed=0)"])
def test_import_loads_neither_torch_nor_sb3(statement):
    assert _loaded_after(statement) == []


def test_registered_id_makes_a_view_after_import():
    result = _run(
        "import json, gymnasium, sb3_selfplay\n"
        "env = gymnasium.make('sb3_selfplay/SumoAnts-v0')\n"
        "obs, _ = env.reset(seed=0)\n"
        "print(json.dumps({'cls': type(env.unwrapped).__name__, 'obs': len(obs)}))"
    )
    assert result == {"cls": "SelfPlayEnv", "obs": 137}


def test_module_prefixed_id_imports_the_package():
    result = _run(
        "import json, gymnasium\n"
        "env = gymnasium.make('sb3_selfplay:sb3_selfplay/YouShallNotPassBlocker-v0')\n"
        "print(json.dumps({'cls': type(env.unwrapped).__name__, 'seat': env.unwrapped.seat}))"
    )
    assert result == {"cls": "SelfPlayEnv", "seat": 0}


def test_selfplay_env_is_exported_lazily():
    import sb3_selfplay
    from sb3_selfplay.view import SelfPlayEnv

    assert sb3_selfplay.SelfPlayEnv is SelfPlayEnv
    with pytest.raises(AttributeError, match="no attribute 'Nope'"):
        sb3_selfplay.Nope  # noqa: B018


def test_view_keeps_exporting_the_id_table():
    from sb3_selfplay import registration, view

    assert view.ENV_IDS is registration.ENV_IDS
    assert len(view.ENV_IDS) == 8
