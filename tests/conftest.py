"""Shared test setup: render offscreen with EGL unless the user chose a backend.

This runs before any test module imports mujoco (MuJoCo reads ``MUJOCO_GL`` at import).
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")
