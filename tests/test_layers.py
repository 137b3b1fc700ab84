"""The layers hold at import time: the games and the registration never load torch or SB3."""

from __future__ import annotations

import ast
import configparser
import importlib.metadata
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
HEAVY = ("torch", "stable_baselines3", "sb3_contrib")


def _run(code: str) -> dict:
    """Run ``code`` in a fresh interpreter; it prints a JSON object as its last line."""
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def _loaded_after(statement: str) -> list[str]:
    code = (
        f"import json, sys\n{statement}\n"
        f"print(json.dumps(sorted(m for m in {HEAVY!r} if m in sys.modules)))"
    )
    return _run(code)


@pytest.mark.parametrize(
    "statement",
    [
        "import sb3_selfplay.envs",
        "import sb3_selfplay",
        "from sb3_selfplay.envs import make_game; make_game('sumo-ants').reset(seed=0)",
    ],
)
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


# --------------------------------------------------------------------------- setup.cfg
def _requirements(text: str) -> set[str]:
    """Distribution names (normalized) of a setup.cfg requirement list."""
    names = set()
    for line in text.strip().splitlines():
        name = re.split(r"[<>=!~;\[ ]", line.strip(), maxsplit=1)[0]
        names.add(re.sub(r"[-_.]+", "-", name).lower())
    return names


def _imported_modules(root: Path) -> set[str]:
    """Top-level modules imported (absolutely) by the .py files under ``root``."""
    modules = set()
    for path in root.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                modules |= {alias.name.split(".")[0] for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                modules.add(node.module.split(".")[0])
    return modules - set(sys.stdlib_module_names) - {"sb3_selfplay"}


def test_install_requires_is_what_the_library_imports():
    config = configparser.ConfigParser()
    config.read(REPO / "setup.cfg")
    required = _requirements(config["options"]["install_requires"])
    extras = {
        name: _requirements(value) for name, value in config["options.extras_require"].items()
    }
    distributions = importlib.metadata.packages_distributions()
    #: imports the library makes only inside the functions that need them, behind an extra
    optional = {"matplotlib": "plot", "optuna": "tune", "sqlalchemy": "tune", "rl_zoo3": "zoo"}
    imported = set()
    for module in _imported_modules(REPO / "sb3_selfplay") | _imported_modules(REPO / "envs"):
        # a module may be shipped by several distributions (mujoco: mujoco, mujoco-studio)
        dists = {re.sub(r"[-_.]+", "-", dist).lower() for dist in distributions[module]}
        imported |= dists
        if module in optional:
            assert dists & extras[optional[module]] and not dists & required, module
        else:
            assert dists & required, f"{module} is imported but not in install_requires"
    # SB3's progress_bar=True needs tqdm and rich; nothing else is required without a use
    assert required - imported <= {"rich"}
    assert extras["test"] >= {"pytest", "matplotlib", "rl-zoo3"}  # what tests/ imports
    assert extras["all"] >= set().union(*(v for k, v in extras.items() if k not in ("test",)))
