"""The real `ros2` command in tests (built from ../shared/ros2 by scripts/setup.sh; apt's on a Pi)."""

from __future__ import annotations

import shutil

import pytest


def ros2_command() -> str:
    """The path of `ros2`; the test fails naming what is missing when there is none."""
    path = shutil.which("ros2")
    if path is None:
        pytest.fail("no `ros2` command: scripts/setup.sh builds it from ../shared/ros2 (source env.sh)")
    return path
