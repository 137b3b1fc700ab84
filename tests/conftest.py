"""Shared test setup: render offscreen with EGL unless the user chose a backend.

This runs before any test module imports mujoco (MuJoCo reads ``MUJOCO_GL`` at import).
"""

from __future__ import annotations

import importlib.util
import os
import sys
from collections import Counter
from pathlib import Path
from types import ModuleType

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402


@pytest.fixture(scope="session")
def normalized_pendulum():
    """Factory: Pendulum behind VecNormalize, with statistics moved away from their defaults."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    def make(seed: int = 0, clip_obs: float = 5.0) -> VecNormalize:
        venv = VecNormalize(DummyVecEnv([lambda: gym.make("Pendulum-v1")]), clip_obs=clip_obs)
        venv.seed(seed)
        venv.reset()
        rng = np.random.default_rng(seed)
        for _ in range(60):
            venv.step(rng.uniform(-2, 2, size=(1, 1)).astype(np.float32))
        return venv

    return make


@pytest.fixture(scope="session")
def offscreen_rendering() -> None:
    """Skip when no offscreen OpenGL context (EGL by default) can be created here."""
    import mujoco

    model = mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>")
    try:
        renderer = mujoco.Renderer(model, height=8, width=8)
    except Exception as exc:  # no EGL/OSMesa device, missing libraries, ...
        pytest.skip(f"offscreen MuJoCo rendering unavailable: {exc}")
    renderer.close()


@pytest.fixture()
def counting_loads(monkeypatch) -> list[str]:
    """Paths passed to ``sb3_selfplay.snapshot_format.load_snapshot`` during the test, in call
    order (the calls through the module, as the opponent cache makes them)."""
    import sb3_selfplay.snapshot_format as format_module

    calls: list[str] = []
    original = format_module.load_snapshot

    def counting(path, **kwargs):
        calls.append(os.fspath(path))
        return original(path, **kwargs)

    monkeypatch.setattr(format_module, "load_snapshot", counting)
    return calls


def pytest_terminal_summary(terminalreporter, exitstatus, config) -> None:
    """Say why tests were skipped, grouped by reason, even under ``-q``.

    Most skips mean missing data (the released agent zoo) or hardware (EGL); a bare
    "42 skipped" hides that a whole part of the suite did not run.
    """
    reasons: Counter[str] = Counter()
    for report in terminalreporter.stats.get("skipped", []):
        longrepr = report.longrepr
        reason = longrepr[2] if isinstance(longrepr, tuple) else str(longrepr)
        reasons[reason.removeprefix("Skipped: ")] += 1
    if not reasons:
        return
    terminalreporter.section("why tests were skipped", sep="-")
    for reason, count in reasons.most_common():
        terminalreporter.write_line(f"{count} skipped: {reason}")


@pytest.fixture(scope="session")
def load_benchmark():
    """Factory: import a script of ``benchmarks/`` (not a package) by its file name."""
    folder = Path(__file__).resolve().parent.parent / "benchmarks"

    def load(name: str) -> ModuleType:
        if str(folder) not in sys.path:  # run as scripts, they import their sibling _common
            sys.path.insert(0, str(folder))
        spec = importlib.util.spec_from_file_location(f"benchmark_{name}", folder / f"{name}.py")
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = module  # a dataclass in it looks its module up there
        spec.loader.exec_module(module)
        return module

    return load
