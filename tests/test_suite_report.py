"""The suite says why tests were skipped (tests/conftest.py's terminal summary)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

TESTS = Path(__file__).resolve().parent


def test_skip_reasons_are_counted_in_the_summary_under_q(tmp_path):
    (tmp_path / "test_sample.py").write_text(
        "import pytest\n"
        "needs_data = pytest.mark.skipif(True, reason='reference data absent at /x')\n"
        "@needs_data\ndef test_a(): pass\n"
        "@needs_data\ndef test_b(): pass\n"
        "def test_c(): pytest.skip('no EGL')\n"
        "def test_d(): assert True\n"
    )
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")]),
    }
    # load tests/conftest.py as a plugin into a run of the sample file only
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "pytest",
            "-q",
            "-p",
            "conftest",
            "-p",
            "no:cacheprovider",
            "--rootdir",
            str(tmp_path),
            str(tmp_path / "test_sample.py"),
        ],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
        timeout=120,
    )
    assert out.returncode == 0, out.stdout + out.stderr
    assert "why tests were skipped" in out.stdout
    assert "2 skipped: reference data absent at /x" in out.stdout
    assert "1 skipped: no EGL" in out.stdout
