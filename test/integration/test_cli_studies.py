"""The study commands as console scripts (a process each): their output, exit codes and one-line errors for a
user's mistakes."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from slip_sim.analysis.return_map import find_fixed_point
from slip_sim.closed_loop import registry
from slip_sim.config import load_config

from support import CONFIG, ROOT


@pytest.mark.ros
def test_unknown_figure_is_one_line() -> None:
    proc = subprocess.run([sys.executable, "-m", "slip_sim.cli.analyze", "figures", "9.9"],
                          capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines() == [proc.stderr.strip()]
    assert "unknown figure" in proc.stderr and "2.3" in proc.stderr


@pytest.mark.ros
def test_tuning_the_flight_speed_gain_improves_max_eig_and_leaves_the_rest(tmp_path: Path) -> None:
    out = tmp_path / "tuned.yaml"
    proc = subprocess.run(
        [sys.executable, "-m", "slip_sim.cli.tune", str(CONFIG / "biped_speed_feedback.yaml"),
         "--param", "flight_speed_gain=0:8", "--maxiter", "1", "--popsize", "2", "--seed", "3", "--out", str(out),
         "--json", "--quiet"], capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert proc.returncode == 0, proc.stderr
    import json

    report = json.loads(proc.stdout)
    assert report["before"]["objective"] == pytest.approx(0.7579, abs=1e-3)  # README: +kvf (k_vf = 3) 0.758
    assert report["after"]["objective"] < report["before"]["objective"] - 0.05
    source = yaml.safe_load((CONFIG / "biped_speed_feedback.yaml").read_text())
    tuned = yaml.safe_load(out.read_text())
    changed = {k for k in source["control"] if source["control"][k] != tuned["control"][k]}
    assert changed == {"flight_speed_gain"}  # the layers below are untouched
    assert tuned["physical"] == source["physical"]
    # the written guess is the new orbit: Newton starts on it
    config = load_config(out)
    sim = registry.build(config)
    fp = find_fixed_point(sim.stride, registry.to_internal(sim, config.guess))
    assert fp.history[0] < 1e-6  # residual of the written guess (10 significant digits)
    # max|eig| of this orbit moves by ~1e-4 with Newton's starting point (0.39792-0.39803 from guesses 1e-7
    # apart, measured): the finite-difference Jacobian's noise here, so 5e-4, not the 1e-4 it once had
    assert fp.max_abs_eigenvalue == pytest.approx(report["after"]["objective"], abs=5e-4)


@pytest.mark.ros
def test_cli_user_mistakes_are_one_line() -> None:
    for extra in (["--param", "no_such_key=0:1"], ["--param", "flight_speed_gain=0:1", "--objective", "x"], []):
        proc = subprocess.run([sys.executable, "-m", "slip_sim.cli.tune",
                               str(CONFIG / "biped_speed_feedback.yaml"), *extra],
                              capture_output=True, text=True, cwd=ROOT, timeout=120)
        assert proc.returncode == 2 and "Traceback" not in proc.stderr
        assert len(proc.stderr.strip().splitlines()) == 1


def test_fixed_point_prints_and_reports_it() -> None:
    args = [sys.executable, "-m", "slip_sim.cli.analyze", "fixed-point", "biped", "--quiet"]
    table = subprocess.run(args, capture_output=True, text=True, cwd=ROOT, check=True).stdout
    line = next(line for line in table.splitlines() if "left touchdown impulse" in line)
    assert line.endswith("(-5.891, -2.353) N s: the ground must pull (normal impulse < 0)")
    report = json.loads(subprocess.run([*args, "--json", "--set", "friction=0.5"], capture_output=True, text=True,
                                       cwd=ROOT, check=True).stdout)
    left = report["touchdown_impacts"][-1]
    assert left["leg"] == "left" and left["ground_must_pull"] and left["friction"] == 0.5


def test_slip_analyze_sensed_runs_the_shipped_configuration() -> None:
    proc = subprocess.run([sys.executable, "-m", "slip_sim.cli.analyze", "sensed", "--strides", "4"],
                          capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "from sensors: 4 strides; from the truth: 4 strides" in proc.stdout
    x_dot = next(line for line in proc.stdout.splitlines() if line.strip().startswith("x_dot")).split()
    assert 0.001 < float(x_dot[1]) < 0.05  # RMS speed error, m/s, with nominal sensors
    bad = subprocess.run([sys.executable, "-m", "slip_sim.cli.analyze", "sensed", "--config",
                          str(CONFIG / "biped.yaml")], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert bad.returncode == 2 and "needs a biped configuration with a 'sensors' section" in bad.stderr
    assert "Traceback" not in bad.stderr


def test_slip_analyze_sensed_settling_refuses_too_few_strides(tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, "-m", "slip_sim.cli.analyze", "sensed", "--config",
                           str(CONFIG / "biped_hardware.yaml"), "--strides", "10", "--settling",
                           str(tmp_path / "s.png")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "--strides >= 80" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "s.png").exists()


def test_robustness_numbers_of_trunk_slip_combined(tmp_path: Path) -> None:
    """The benchmark's single disturbances for config/trunk_slip_case_combined.yaml (docs/robustness.md)
    and the command's files; a bad flag is one line."""
    proc = subprocess.run([sys.executable, "-m", "slip_sim.cli.analyze", "robustness",
                           "config/trunk_slip_case_combined.yaml", "--seeds", "10", "--out", str(tmp_path),
                           "--quiet"], capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert proc.returncode == 0, proc.stderr
    rows = {(r["kind"], r["name"]): r for r in _csv(tmp_path / "robustness.csv")}
    assert float(rows["single", "step down"]["level"]) == pytest.approx(0.0879, abs=2e-3)
    assert float(rows["single", "step up"]["level"]) == pytest.approx(0.0586, abs=2e-3)
    assert float(rows["single", "speed down"]["level"]) == pytest.approx(0.349, abs=5e-3)
    assert rows["single", "trunk forward"]["capped"] == "True"
    assert (tmp_path / "robustness.png").stat().st_size > 10_000
    assert "| `trunk_slip_case_combined.yaml` |" in (tmp_path / "robustness.md").read_text()
    bad = subprocess.run([sys.executable, "-m", "slip_sim.cli.analyze", "robustness", "biped", "--seeds", "0"],
                         capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert bad.returncode == 2 and "--seeds must be >= 1" in bad.stderr and "Traceback" not in bad.stderr


def _csv(path: Path) -> list[dict[str, str]]:
    import csv

    with path.open() as handle:
        return list(csv.DictReader(handle))
