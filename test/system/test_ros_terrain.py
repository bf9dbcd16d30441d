"""Terrain through ROS: a step down put into the ground during a recorded bring-up is seen in the bag and
recovered from."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from slip_sim.closed_loop import registry
from slip_sim.closed_loop.offline import run_layered

from support import ROOT, build, record


@pytest.mark.ros
def test_a_recorded_step_down_is_seen_and_recovered_from(tmp_path: Path) -> None:
    """Through ROS (config/biped_transition_tuned.yaml, lockstep, composed): a hidden 9 cm drop (10 %
    of the leg) at the section ending stride 6. The bag's stride events carry it; `slip-bag analyze`
    reports it as a perturbation with its recovery (8 strides), within one stride of the model's own
    recovery from the same step; the first stride after it equals the offline 1 kHz run's to 1e-9."""
    bag = record(tmp_path, "mcap", "biped_transition_tuned.yaml", strides=22, compose=True, extra=(
        "--perturb-at", "6", "--perturb-speed", "0", "--perturb-ground", "-0.09"))
    proc = subprocess.run([sys.executable, "-m", "slip_sim.cli.bag", "analyze", str(bag), "--json",
                           "--bootstrap", "20"], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    [recovery] = report["recoveries"]
    assert recovery["stride"] == 6 and recovery["perturbation"]["ground_step"] == pytest.approx(-0.09)
    assert recovery["recovery_strides"] is not None
    [model_recovery] = report["model"]["same_estimator"]["recovery_strides"]
    assert model_recovery is not None and abs(recovery["recovery_strides"] - model_recovery) <= 1
    strides = report["strides"]
    assert [s["index"] for s in strides if s["ground_step"]] == [6]
    config, sim = build("biped_transition_tuned.yaml")
    offline = run_layered(sim, config.control.controller(), registry.to_internal(sim, config.guess), 1e-3, 8,
                          perturbations={6: (0.0, 0.0, 0.0, -0.09)})
    sections = [e for e in offline.events if e.kind == "stride"]
    assert strides[7]["section"]["speed_mps"] == pytest.approx(sections[7].section[0], abs=1e-9)
    text = subprocess.run([sys.executable, "-m", "slip_sim.cli.bag", "analyze", str(bag)], capture_output=True,
                          text=True, cwd=ROOT, timeout=300).stdout
    assert "ground step -0.090 m" in text
