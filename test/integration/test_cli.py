"""slip-analyze as a user runs it: real processes, exit codes, JSON."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from support import ROOT

pytestmark = pytest.mark.ros


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "slip_sim.cli.analyze", *args], capture_output=True, text=True, cwd=ROOT, timeout=300
    )


def test_fixed_point_json_actuated_slip() -> None:
    proc = run("fixed-point", "actuated-slip", "--json", "--quiet")
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    assert report["converged"] is True
    assert report["fixed_point"]["speed"] == pytest.approx(0.970605, abs=1e-5)
    assert report["fixed_point"]["velocity_angle_rad"] == pytest.approx(0.160691, abs=1e-5)
    for key in ("eigenvalues", "max_abs_eigenvalue", "contraction", "cost_of_transport", "mean_speed",
                "stride_time", "stride_length"):
        assert key in report
    assert report["contraction"] == pytest.approx(0.5648, abs=1e-4)


def test_fixed_point_set_and_guess() -> None:
    proc = run("fixed-point", "actuated-slip", "--set", "relative_stiffness=12", "--guess", "speed=0.97", "--json")
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    assert report["converged"]
    assert report["fixed_point"]["speed"] != pytest.approx(0.970605, abs=1e-4)


def test_fixed_point_trunk_slip_named_components() -> None:
    proc = run("fixed-point", "trunk-slip", "--config", "config/trunk_slip_case_c.yaml", "--json", "--quiet")
    assert proc.returncode == 0, proc.stderr
    fp = json.loads(proc.stdout)["fixed_point"]
    assert set(fp) == {"speed_mps", "velocity_angle_deg", "trunk_angle_deg", "trunk_rate_deg_s"}
    assert fp["trunk_rate_deg_s"] == pytest.approx(14.069, rel=1e-3)


def test_a_mistake_through_the_console_script_is_one_line_exit_2() -> None:
    """unit/test_cli_mistakes.py runs every mistake's table in-process; once here as a user's process."""
    proc = run("fixed-point", "actuated-slip", "--set", "relative_stiffness=-2")
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    [line] = proc.stderr.strip().splitlines()
    assert line.startswith("slip-analyze: error: ") and "relative_stiffness" in line


def test_no_convergence_is_a_clear_failure() -> None:
    proc = run("fixed-point", "actuated-slip", "--guess", "speed=0.3", "--guess", "velocity_angle_rad=1.3", "--json")
    assert proc.returncode == 1
    assert "Traceback" not in proc.stderr
    assert json.loads(proc.stdout)["converged"] is False


def test_help_explains() -> None:
    proc = run("fixed-point", "--help")
    assert proc.returncode == 0
    assert "--guess" in proc.stdout and "Newton" in proc.stdout


def test_a_process_group_starts_what_is_off_the_ticks_path_nicer(tmp_path: Path) -> None:
    from slip_sim.ros.launch import ProcessGroup

    base = os.getpriority(os.PRIO_PROCESS, 0)
    sleeper = [sys.executable, "-c", "import time; time.sleep(5)"]
    with ProcessGroup(dict(os.environ), tmp_path, niceness={"recorder": 7}) as group:
        recorder, simulator = group.start("recorder", sleeper), group.start("simulator", sleeper)
        assert os.getpriority(os.PRIO_PROCESS, recorder.process.pid) == min(19, base + 7)
        assert os.getpriority(os.PRIO_PROCESS, simulator.process.pid) == base
        again = group.restart(recorder)
        assert os.getpriority(os.PRIO_PROCESS, again.process.pid) == min(19, base + 7)


def test_bringup_refuses_a_bad_ros_domain_id_from_the_environment() -> None:
    env = {**os.environ, "ROS_DOMAIN_ID": "lots"}
    proc = subprocess.run([sys.executable, "-m", "slip_sim.cli.bringup", "--strides", "1"], capture_output=True,
                          text=True, cwd=ROOT, timeout=60, env=env)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert proc.stderr.strip().splitlines()[-1] == ("slip-bringup: error: ROS_DOMAIN_ID 'lots': must be an integer "
                                                    "in [0, 232]")


@pytest.mark.parametrize(("args", "fragment"), [
    ((), "nothing to do"),
    (("--list", "--domain-id", "999"), "--domain-id 999"),
])
def test_switch_user_mistakes(args: tuple[str, ...], fragment: str) -> None:
    proc = subprocess.run([sys.executable, "-m", "slip_sim.cli.switch", *args], capture_output=True, text=True,
                          cwd=ROOT, timeout=60)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert fragment in proc.stderr.strip().splitlines()[-1]
