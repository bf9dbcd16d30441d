"""Linters as tests, the way ament_lint runs them: ruff (style, imports, bugs) and mypy (types)."""

from __future__ import annotations

import subprocess
import sys

from support import ROOT

PACKAGES = ["slip_sim", "slip_control", "slip_msgs_py", "bench", "tools"]


def test_ruff() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "ruff", "check", *PACKAGES, "test"], capture_output=True, text=True, cwd=ROOT
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_mypy() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "mypy", "--config-file", "setup.cfg"], capture_output=True, text=True, cwd=ROOT
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
