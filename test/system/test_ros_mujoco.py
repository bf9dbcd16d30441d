"""``slip-bringup CONFIG --plant mujoco``: the unchanged control side (controller manager, estimator,
layers) and the recorder on the biped in MuJoCo (``slip-mujoco-plant``), in lockstep; the bag is read by
``slip-bag analyze``, and the run is the offline one on the same plant (docs/sim2sim.md)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from slip_msgs_py import topics
from slip_sim.bags.reader import bag_info
from slip_sim.closed_loop import registry
from slip_sim.closed_loop.mujoco_runs import run_mujoco_sensed
from slip_sim.config import load_config

from support import ROOT, domain

pytestmark = [pytest.mark.ros, pytest.mark.mujoco]

STRIDES = 3


def model_contact_config(tmp_path: Path) -> Path:
    path = tmp_path / "biped_hardware_mujoco.yaml"
    path.write_text((ROOT / "config/biped_hardware.yaml").read_text() + "mujoco:\n  contact: model\n")
    return path


def test_bringup_runs_the_control_side_on_mujoco_recorded_and_the_bag_is_analysed(tmp_path: Path) -> None:
    config_path = model_contact_config(tmp_path)
    bag = tmp_path / "bag"
    env = {k: v for k, v in os.environ.items() if k not in ("_ROS_WHEELS_BOOTSTRAP_COMPLETE", "LD_LIBRARY_PATH")}
    env["ROS_DOMAIN_ID"] = str(domain(72))
    proc = subprocess.run(
        [sys.executable, "-m", "slip_sim.cli.bringup", str(config_path), "--plant", "mujoco", "--strides",
         str(STRIDES), "--bag", str(bag), "--log-dir", str(tmp_path / "logs"), "--quiet"],
        capture_output=True, text=True, cwd=ROOT, timeout=300, env=env)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert f"slip-bringup: {STRIDES} strides" in proc.stdout and "fell" not in proc.stdout, proc.stdout
    counts = {t.topic: t.count for t in bag_info(str(bag)).topics}
    for topic in (*topics.SENSOR_TOPICS, topics.EFFORT_COMMANDS, topics.TRUTH_JOINT_STATES):
        assert counts[topic.name] == counts[topics.CLOCK.name] > 1500, topic.name
    analysed = subprocess.run([sys.executable, "-m", "slip_sim.cli.bag", "analyze", str(bag), "--json"],
                              capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert analysed.returncode == 0, analysed.stderr
    report = json.loads(analysed.stdout)
    assert len(report["strides"]) == STRIDES and report["estimation"]["strides"] == STRIDES
    # ROS = offline: the same MuJoCo plant, sensors, estimator and layers without ROS
    config = load_config(config_path)
    biped = registry.build(config)
    offline, _ = run_mujoco_sensed(biped, config.control.controller(), registry.to_internal(biped, config.guess),
                                   1e-3, STRIDES + 1, config.mujoco, config.estimator)
    estimated = [e.mean_speed for e in offline.estimated_events if e.kind == "stride"][:STRIDES]
    assert [s["mean_speed"] for s in report["strides"]] == pytest.approx(estimated, abs=1e-9)
