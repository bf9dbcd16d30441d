"""Swapping control laws with real processes: ``slip-bringup --layer/--switch-at`` recorded to a bag
(exact against the offline run with the same law changes, the switches in ``slip-bag info``), and the
README's recipe run as written (a third-party node started beside a running bring-up, swapped in with
``slip-switch``)."""

from __future__ import annotations

import dataclasses
import os
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from slip_msgs_py import biped_wire as wire
from slip_sim.bags.reader import bag_info, read_run
from slip_sim.closed_loop import registry
from slip_sim.closed_loop.offline import LawChange, run_layered

from support import CONFIG, ROOT, build, domain

pytestmark = pytest.mark.ros

STIFF = "slip_real_time_stiff"
PARAMS = CONFIG / "ros" / "real_time_stiff.params.yaml"


def _child_env(domain: int) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("_ROS_WHEELS_BOOTSTRAP_COMPLETE", "LD_LIBRARY_PATH")}
    env["ROS_DOMAIN_ID"] = str(domain)
    return env


@pytest.mark.parametrize("compose", [False, True], ids=["processes", "composed"])
def test_scheduled_swaps_are_exact_printed_and_in_the_bag(tmp_path: Path, compose: bool) -> None:
    """A process per node, and composed (``--compose``: every node in one process on one executor): the
    same switches, the same bag, every stride the offline run's to 1e-9."""
    bag = tmp_path / "run"
    dom = domain(62 if compose else 60)
    proc = subprocess.run(
        [sys.executable, "-m", "slip_sim.cli.bringup", str(CONFIG / "biped_speed_regulator.yaml"), "--strides", "7",
         "--perturb-at", "7", "--bag", str(bag), "--log-dir", str(tmp_path / "logs"),
         "--layer", f"real_time:{STIFF}:{PARAMS}", "--switch-at", f"2:{STIFF},slip_real_time",
         "--switch-at", f"5:slip_real_time,{STIFF}", *(["--compose"] if compose else [])],
        capture_output=True, text=True, cwd=ROOT, timeout=300, env=_child_env(dom))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert f"ROS domain id {dom} (ROS_DOMAIN_ID)" in proc.stdout  # the environment's domain, said
    assert "perturbation requested at stride 7 is outside the 7-stride run" in proc.stderr
    printed = [line for line in proc.stdout.splitlines() if "switch at stride" in line]
    assert len(printed) == 2, proc.stdout
    assert "stride 2" in printed[0] and f"real_time={STIFF}" in printed[0] and "scheduled at stride 2" in printed[0]

    switches = bag_info(str(bag)).switches
    assert [s.active["real_time"] for s in switches] == ["slip_real_time", STIFF, "slip_real_time"]
    strides = read_run(str(bag)).strides
    assert len(strides) == 7
    stride_times = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in strides]
    for switch, after in zip(switches[1:], (2, 5), strict=True):  # the first tick after the section
        assert switch.stride_index == after
        assert (switch.tick - 1) * 1e-3 < stride_times[after - 1] <= switch.tick * 1e-3

    config, sim = build("biped_speed_regulator.yaml")
    published = config.control.controller().real_time
    stiffer = dataclasses.replace(published, leg_kp=364.0, leg_kd=39.0)
    commands: list[tuple[float, ...]] = []
    offline = run_layered(sim, config.control.controller(), registry.to_internal(sim, config.guess), 1e-3, 7,
                          record=commands, law_changes={switches[1].tick: LawChange(stiffer, 20),
                                                        switches[2].tick: LawChange(published, 0)})
    for message, event in zip(strides, offline.strides, strict=True):
        np.testing.assert_allclose(wire.state_from(message), event.state, rtol=0, atol=1e-9)
    for switch in switches[1:]:
        expected = np.subtract(commands[switch.tick], commands[switch.tick - 1])
        np.testing.assert_allclose([switch.jump["left_hip"], switch.jump["right_hip"]], expected, atol=1e-9)

    info = subprocess.run([sys.executable, "-m", "slip_sim.cli.bag", "info", str(bag)], capture_output=True,
                          text=True, cwd=ROOT, timeout=120)
    assert info.returncode == 0, info.stderr
    table = info.stdout.split("layer switches")[1].splitlines()[1:4]
    assert f"real_time={STIFF}" in table[1] and "scheduled at stride 2" in table[1] and "jump left_hip" in table[1]


def _readme_recipe() -> list[str]:
    text = (ROOT / "README.md").read_text()
    block = text.split("## Swap a control law while the biped runs")[1].split("```sh\n")[1].split("```")[0]
    return [line for line in block.splitlines() if line.strip()]


def test_the_readme_swap_recipe_works_as_written(tmp_path: Path) -> None:
    """Each line of the README's recipe, in order, from a directory laid out like the repository (its
    config/ and .venv/); the domain is this test's own; background lines are killed by PID at the end."""
    (tmp_path / "config").symlink_to(CONFIG)
    (tmp_path / ".venv").symlink_to(Path(sys.executable).parent.parent)
    env = _child_env(domain(70))
    background: list[subprocess.Popen[bytes]] = []
    outputs: dict[str, str] = {}
    try:
        for line in _readme_recipe():
            words = shlex.split(line, comments=True)
            if words[0] == "export":  # the domain is this test's; the rest as written
                env.update(dict(w.split("=", 1) for w in words[1:] if not w.startswith("ROS_DOMAIN_ID=")))
                continue
            if words[0] == "kill":  # `kill %N`: job N, as the shell numbers the background lines
                job = background[int(words[1].removeprefix("%")) - 1]
                assert background[0].poll() is not None and job.poll() is None  # it outlived bring-up
                os.killpg(job.pid, signal.SIGTERM)
                outputs["kill"] = str(job.wait(timeout=30))
                continue
            if words[-1] == "&":
                log = (tmp_path / f"bg{len(background)}.log").open("wb")
                # as from a shell: SIGINT (Ctrl-C) at its default, whatever the test worker set (as test_bag_play)
                background.append(subprocess.Popen(words[:-1], cwd=tmp_path, env=env, stdout=log,
                                                   stderr=subprocess.STDOUT, start_new_session=True,
                                                   preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL)))
                continue
            if words[1:3] == ["info", "runs/swap_demo"]:  # "after the run": end it as Ctrl-C would
                os.killpg(background[0].pid, signal.SIGINT)
                background[0].wait(timeout=120)
            deadline = time.monotonic() + 90
            while True:  # the nodes take a few seconds to come up: retry as a user would
                proc = subprocess.run(words, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
                ready = proc.returncode == 0 and ("--list" not in words or STIFF in proc.stdout)
                if ready or time.monotonic() > deadline:
                    break
                time.sleep(1.0)
            assert proc.returncode == 0, (line, proc.stdout, proc.stderr)
            outputs[words[-1] if "--list" in words else words[1]] = proc.stdout
    finally:
        for p in background:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGINT)
        for p in background:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
    assert "slip-switch: ok: active: real_time=slip_real_time_stiff" in outputs["--activate"]
    assert f"{STIFF}" in outputs["--list"] and "real_time" in outputs["--list"]
    bringup_log = (tmp_path / "bg0.log").read_text()
    assert f"real_time={STIFF}" in bringup_log and "(service)" in bringup_log
    assert "FALL" not in bringup_log
    assert f"real_time={STIFF}" in outputs["info"]
    assert "kill" in outputs  # the recipe stops the node it started by hand
