"""The MuJoCo plant's user mistakes through the console scripts (a process each): one line, exit 2."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from support import ROOT

pytestmark = pytest.mark.mujoco


def test_a_bad_key_in_a_file_exits_2_with_one_line(tmp_path: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text((ROOT / "config" / "biped.yaml").read_text() + "mujoco:\n  foot_mass: -0.2\n")
    proc = subprocess.run([sys.executable, "-m", "slip_sim.cli.analyze", "fixed-point", "biped", "--config",
                           str(path)], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "foot_mass=-0.2" in lines[0] and "Traceback" not in proc.stderr


def test_bringup_plant_mujoco_needs_the_hardware_interface() -> None:
    proc = subprocess.run([sys.executable, "-m", "slip_sim.cli.bringup", "config/biped.yaml", "--plant", "mujoco"],
                          capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.strip() == ("slip-bringup: error: --plant mujoco: biped.yaml has interface: truth; that plant "
                                   "speaks the hardware topics of docs/hardware.md (use interface: hardware, e.g. "
                                   "config/biped_hardware.yaml)")
