"""The shipped ROS 2 parameter files: what the nodes give with each model YAML (generated, checked here),
loaded by every node with ``--params-file`` alone, and given to every node by ``slip-bringup
--params-file``."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from support import CONFIG, ROOT, domain

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def _env(offset: int) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("_ROS_WHEELS_BOOTSTRAP_COMPLETE", "LD_LIBRARY_PATH")}
    env["ROS_DOMAIN_ID"] = str(domain(offset))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    return env


def test_the_checked_in_files_and_table_are_what_the_nodes_give() -> None:
    """One file per shipped configuration, each (and docs/parameters.md) equal to a fresh generation."""
    shipped = sorted(p.stem for p in CONFIG.glob("*.yaml"))
    assert sorted(p.name.removesuffix(".params.yaml") for p in (CONFIG / "ros").glob("*.params.yaml")
                  if p.name != "real_time_stiff.params.yaml") == shipped
    proc = subprocess.run([sys.executable, "-m", "slip_sim.cli.params", "--check"], capture_output=True, text=True,
                          cwd=ROOT, timeout=300, env=_env(101))
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stderr == ""  # no rosout warnings, no live-view server started to read its parameters


def test_slip_params_takes_a_path_shipped_or_not(tmp_path: Path) -> None:
    """A shipped configuration by path gives its checked-in file; any other model YAML its own file, with
    its path as the nodes' config; a missing one is one line, exit 2."""
    def slip_params(config: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "slip_sim.cli.params", config], capture_output=True, text=True,
                              cwd=ROOT, timeout=120, env=_env(104))

    shipped = slip_params("config/trunk_slip_case_d.yaml")
    assert shipped.returncode == 0 and shipped.stderr == "", shipped.stderr[-2000:]
    assert shipped.stdout == (CONFIG / "ros" / "trunk_slip_case_d.params.yaml").read_text()
    own = tmp_path / "mine.yaml"
    own.write_text((CONFIG / "trunk_slip_case_d.yaml").read_text().replace("kp: 300.0", "kp: 250.0"))
    mine = slip_params(str(own))
    assert mine.returncode == 0, mine.stderr[-2000:]
    assert f'config: "{own}"' in mine.stdout and "    kp: 250.0\n" in mine.stdout
    missing = slip_params(str(tmp_path / "none.yaml"))
    assert missing.returncode == 2 and missing.stderr.count("\n") == 1 and "no such file" in missing.stderr


#: a node built with the parameter file alone has the values of the one built from the model YAML
LOAD_SCRIPT = """
import json, sys
from pathlib import Path
from slip_sim.ros.params_files import declared_parameters, nodes_of
config = sys.argv[1]
params = str(Path('config/ros') / (Path(config).stem + '.params.yaml'))
out = {}
for spec in nodes_of(config):
    from_yaml = {p.name: p.value for p in declared_parameters(spec, config)}
    from_file = {p.name: p.value for p in declared_parameters(spec, config, params_file=params)}
    out[spec.name] = [[k, from_yaml[k], from_file.get(k)] for k in from_yaml if from_file.get(k) != from_yaml[k]]
print(json.dumps(out))
"""


@pytest.mark.parametrize("config", ["biped_speed_regulator.yaml", "biped_hardware.yaml", "trunk_slip_case_d.yaml",
                                    "actuated_slip.yaml"])
def test_every_node_loads_its_parameter_file_alone(config: str) -> None:
    proc = subprocess.run([sys.executable, "-c", LOAD_SCRIPT, config], capture_output=True, text=True, cwd=ROOT,
                          timeout=300, env=_env(102))
    assert proc.returncode == 0, proc.stderr[-2000:]
    differences = json.loads(proc.stdout.strip().splitlines()[-1])
    nodes = set(differences)
    assert "slip_simulator" in nodes and "slip_real_time" in nodes
    assert all(not found for found in differences.values()), differences  # every gain and setting equal


def test_bringup_gives_its_params_file_to_every_node(tmp_path: Path) -> None:
    """The shipped file gives the run of the model YAML alone; a copy with another commanded speed changes
    the stride layer's desired speed (the table's last column) from the first stride's answer on."""
    data = yaml.safe_load((CONFIG / "ros" / "biped_speed_regulator.params.yaml").read_text())
    data["slip_stride_layer"]["ros__parameters"]["commanded_speed"] = 3.9
    faster = tmp_path / "faster.params.yaml"
    faster.write_text(yaml.safe_dump(data))

    def desired_speeds(*extra: str) -> list[str]:
        proc = subprocess.run(
            [sys.executable, "-m", "slip_sim.cli.bringup", str(CONFIG / "biped_speed_regulator.yaml"), "--strides",
             "3", "--perturb-at", "-1", "--no-record", "--log-dir", str(tmp_path / "logs"), *extra],
            capture_output=True, text=True, cwd=ROOT, timeout=300, env=_env(103))
        assert proc.returncode == 0, proc.stdout + proc.stderr
        return [line.split()[-1] for line in proc.stdout.splitlines() if line.strip()[:1].isdigit()]

    alone = desired_speeds()
    assert len(alone) == 3
    assert desired_speeds("--params-file", str(CONFIG / "ros" / "biped_speed_regulator.params.yaml")) == alone
    changed = desired_speeds("--params-file", str(faster))
    assert changed[0] == alone[0] and changed[1:] != alone[1:]  # v_cmd enters with the first stride's update
    bad = subprocess.run([sys.executable, "-m", "slip_sim.cli.bringup", "--params-file", str(CONFIG / "biped.yaml")],
                         capture_output=True, text=True, cwd=ROOT, timeout=60, env=_env(103))
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "no node section" in bad.stderr
