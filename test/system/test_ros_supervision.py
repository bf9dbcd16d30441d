"""Bring-up survives its own nodes (ros2 launch's respawn): a layer process killed by PID mid-run is
respawned and switched back in while the lockstep tick waits for it, and the run goes on as if nothing
had happened."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from support import CONFIG, ROOT, build, domain

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def _read_until(proc: subprocess.Popen[str], lines: list[str], pattern: str, timeout: float) -> re.Match[str]:
    deadline = time.monotonic() + timeout
    assert proc.stdout is not None
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line)
        found = re.search(pattern, line)
        if found:
            return found
    raise AssertionError(f"no {pattern!r} in the bring-up's output:\n{''.join(lines)}")


def _bringup(tmp_path: Path, domain_offset: int, strides: int | None,
             *extra: str) -> tuple[subprocess.Popen[str], Path]:
    """``slip-bringup`` of the layered biped, recorded, its output piped (read it with :func:`_read_until`):
    ``strides`` without a perturbation, or (None) the default run, ``./run.sh``'s."""
    bag = tmp_path / "run"
    env = {k: v for k, v in os.environ.items() if k not in ("_ROS_WHEELS_BOOTSTRAP_COMPLETE", "LD_LIBRARY_PATH")}
    env["ROS_DOMAIN_ID"] = str(domain(domain_offset))
    length = [] if strides is None else ["--strides", str(strides), "--perturb-at", str(strides + 10)]
    proc = subprocess.Popen(
        [sys.executable, "-m", "slip_sim.cli.bringup", str(CONFIG / "biped_speed_regulator.yaml"), *length,
         "--bag", str(bag), "--log-dir", str(tmp_path / "logs"), *extra],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT, env=env, start_new_session=True)
    return proc, bag


def _kill_and_finish(proc: subprocess.Popen[str], name: str, after: int, back: str) -> str:
    """SIGKILL the child ``name`` (by its printed PID) once ``after`` strides have run, wait for ``back``
    in the output and for a normal end (exit 0); the whole output."""
    lines: list[str] = []
    try:
        pid = int(_read_until(proc, lines, rf"processes \(PID\):.* {name}=(\d+)", 120).group(1))
        _read_until(proc, lines, rf"^\s+{after}\s", 120)
        os.kill(pid, signal.SIGKILL)
        _read_until(proc, lines, back, 120)
        assert proc.stdout is not None
        lines += proc.stdout.readlines()
        assert proc.wait(timeout=180) == 0, "".join(lines)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
            proc.wait(timeout=60)
    return "".join(lines)


def test_a_killed_real_time_layer_is_respawned_and_the_run_goes_on(tmp_path: Path) -> None:
    from slip_msgs_py import biped_wire as wire
    from slip_sim.bags.reader import bag_info, read_run
    from slip_sim.closed_loop import registry
    from slip_sim.closed_loop.offline import run_layered

    proc, bag = _bringup(tmp_path, 80, 10)
    out = _kill_and_finish(proc, "real_time", 3, r"slip_real_time is back and active")
    assert re.search(r"node process real_time exited \(-9\); respawned as PID \d+ \(1 of at most 3\)", out), out
    assert "FALL" not in out and "10 strides" in out
    assert re.search(r"respawned slip_real_time \(exit -9; back in [\d.]+ s\)", out), out
    counts = {t.topic: t.count for t in bag_info(str(bag)).topics}
    assert counts["/clock"] == counts["/slip/joint_states"]  # every tick's state recorded with its clock
    assert counts["/slip/events/safety"] == 0  # the waiting tick went to the respawned layer: no safe policy
    # and the run is the one without the kill: the offline run, to 1e-9
    strides = read_run(str(bag)).strides
    config, sim = build("biped_speed_regulator.yaml")
    offline = run_layered(sim, config.control.controller(), registry.to_internal(sim, config.guess), 1e-3, 10)
    assert len(strides) == len(offline.strides) == 10
    for message, event in zip(strides, offline.strides, strict=True):
        np.testing.assert_allclose(wire.state_from(message), event.state, rtol=0, atol=1e-9)


def test_a_killed_recorder_is_respawned_into_a_new_segment(tmp_path: Path) -> None:
    """The recorder's default policy is respawn: the simulator is paused, a new recorder writes
    segment_001 of the run directory, the run resumes and ends normally; the killed segment is repaired
    to whole ticks, the ticks between the segments are counted and printed, and slip-bag reads the
    directory as one run with as many states as clocks. The run is ``./run.sh``'s, and nothing in it
    changes: every line of the README's sample of its output is in this output (but for the PIDs, the
    domain id, the log directory and the wall-clock figures)."""
    from slip_sim.bags.reader import bag_info, first_stamp, read_run

    from support import readme_bringup_sample, run_independent

    proc, bag = _bringup(tmp_path, 90, None)
    out = _kill_and_finish(proc, "recorder", 5, r"recording again into segment_001")
    assert "FALL" not in out and "30 strides" in out, out
    printed = {run_independent(line) for line in out.splitlines()}
    sample = [run_independent(line) for line in readme_bringup_sample()]
    assert len(sample) >= 8 and [line for line in sample if line not in printed] == [], out
    lost = re.search(r"(\d+) control ticks lost between it and segment_001 \(t=([\d.]+)\.\.([\d.]+) s", out)
    assert lost, out
    assert f"2 segments in that run directory, read as one run by slip-bag; {lost.group(1)} control ticks" in out
    info = bag_info(str(bag))
    assert info.segments == ["segment_000", "segment_001"]
    for segment in info.segments:  # whole ticks in each segment, the repaired one included
        counts = {t.topic: t.count for t in bag_info(str(bag / segment)).topics}
        assert counts["/clock"] == counts["/slip/joint_states"] > 500, (segment, counts)
    # the printed loss is what the bag shows: the gap between the segments, in 1 ms ticks
    resumed = first_stamp(bag / "segment_001", "/clock")
    assert resumed is not None and abs(resumed * 1e-9 - float(lost.group(3))) < 1e-3
    ticks = {t.topic: t.count for t in info.topics}["/clock"]
    last_tick = (info.end_time - 1) // 1_000_000  # (rosbags' end time: the last stamp + 1 ns)
    assert ticks + int(lost.group(1)) == last_tick + 1  # every tick 0..last recorded, or counted as lost
    assert int(lost.group(1)) < 5000  # the unwritten chunk and the ticks before the pause: seconds, not more
    assert len(read_run(str(bag)).strides) >= 30 - 2  # the stride events of the gap are the only ones missing


def test_a_killed_recorder_under_shutdown_ends_the_run_cleanly_and_its_bag_is_repaired(tmp_path: Path) -> None:
    """--on-exit recorder=shutdown: the run ends (exit 1, every child stopped) and bring-up copies what the
    killed recorder's bag holds into BAG.repaired (whole ticks), which reads as a bag."""
    from slip_sim.bags.reader import bag_info

    proc, bag = _bringup(tmp_path, 85, 30, "--on-exit", "recorder=shutdown")
    lines: list[str] = []
    try:
        pid = int(_read_until(proc, lines, r"processes \(PID\):.* recorder=(\d+)", 120).group(1))
        _read_until(proc, lines, r"^\s+3\s", 120)
        os.kill(pid, signal.SIGKILL)
        assert proc.wait(timeout=120) == 1
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
            proc.wait(timeout=60)
    assert proc.stdout is not None
    out = "".join(lines) + proc.stdout.read()
    assert "node process recorder exited (-9; its policy is shutdown)" in out, out
    assert re.search(r"the recorder died; recovered \d+ messages on \d+ topics", out), out
    counts = {t.topic: t.count for t in bag_info(str(bag) + ".repaired").topics}
    assert counts["/slip/joint_states"] > 2000 and counts["/clock"] == counts["/slip/joint_states"]
