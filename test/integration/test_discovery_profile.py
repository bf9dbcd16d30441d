"""The discovery profile in a real ROS process: Fast DDS reads it without complaint."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from slip_msgs_py.discovery import PROFILE_VARIABLES, profile_path

from support import ROOT, domain


def _node_output(profile: Path) -> str:
    env = {k: v for k, v in os.environ.items()
           if k not in ("_ROS_WHEELS_BOOTSTRAP_COMPLETE", "LD_LIBRARY_PATH", *PROFILE_VARIABLES)}
    env.update(FASTRTPS_DEFAULT_PROFILES_FILE=str(profile), ROS_DOMAIN_ID=str(domain(60)))
    script = "import rclpy\nrclpy.init()\nrclpy.create_node('slip_profile_check').destroy_node()\nrclpy.shutdown()\n"
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=ROOT, timeout=60,
                          env=env)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout + proc.stderr


@pytest.mark.ros
def test_fast_dds_reads_the_profile_without_complaint(tmp_path: Path) -> None:
    assert "XMLPARSER" not in _node_output(profile_path())
    broken = tmp_path / "broken.xml"
    broken.write_text(profile_path().read_text()[:-40])  # cut short
    assert "XMLPARSER" in _node_output(broken)  # what Fast DDS prints for a profile it cannot read
