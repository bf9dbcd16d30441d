"""``slip-stability-monitor``: the bag analysis live. Its report is ``slip-bag analyze --json`` of the same
run, exactly, whether it watched the run live (``slip-bringup --monitor``) or a replay of its bag
(``slip-bag play --rate 10``); only ``bag`` differs (the monitor has no bag: null). Bad stride events are
counted, skipped and reported, and the node goes on."""

from __future__ import annotations

import copy
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from support import CONFIG, ROOT, RosTestClient, domain

pytestmark = [pytest.mark.ros, pytest.mark.slow]

STRIDES = 32


def _env(offset: int) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("_ROS_WHEELS_BOOTSTRAP_COMPLETE", "LD_LIBRARY_PATH")}
    env["ROS_DOMAIN_ID"] = str(domain(offset))
    return env


def _analyze(bag: Path) -> dict[str, Any]:
    proc = subprocess.run([sys.executable, "-m", "slip_sim.cli.bag", "analyze", str(bag), "--json"],
                          capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return dict(json.loads(proc.stdout))


def _same_report(monitor: dict[str, Any], bag: dict[str, Any]) -> None:
    assert monitor.pop("bag") is None and bag.pop("bag")
    assert sorted(monitor) == sorted(bag)
    for key in bag:
        assert monitor[key] == bag[key], key  # floats included: the same bytes through the same functions


#: (configuration, bring-up arguments): the biped with three perturbations; Trunk-SLIP case (d) with a
#: series exciting speed, trunk angle and trunk rate (its map is 4-dimensional), small: the estimate's
#: bias grows with the size (the model replayed through the estimator: +0.034 at 0.1 m/s, 1 deg, 6 deg/s)
RUNS = {
    "biped": ("biped.yaml", ("--perturb-count", "3", "--perturb-every", "8", "--perturb-trunk-deg", "1")),
    "trunk-slip": ("trunk_slip_case_d.yaml", ("--perturb-at", "4", "--perturb-count", "7", "--perturb-every", "4",
                                              "--perturb-speed", "0.025", "--perturb-trunk-deg", "0.25",
                                              "--perturb-trunk-rate-deg", "1.5")),
}


@pytest.fixture(scope="module", params=sorted(RUNS))
def live(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, str]:
    """A recorded bring-up with the monitor: (bag, monitor report, stdout); ``slip-bag analyze --json`` of
    the bag is :func:`bag_report`'s. Composed (the simulator, layers and recorder in one process; the
    monitor in its own, reading the run over DDS as it would any run): half the CPU of six processes."""
    config, extra = RUNS[request.param]
    work = tmp_path_factory.mktemp(f"live_{request.param}")
    bag, report = work / "bag", work / "stability.json"
    proc = subprocess.run(
        [sys.executable, "-m", "slip_sim.cli.bringup", str(CONFIG / config), "--strides", str(STRIDES), *extra,
         "--compose", "--monitor", "--monitor-json", str(report), "--bag", str(bag), "--log-dir", str(work / "logs")],
        capture_output=True, text=True, cwd=ROOT, timeout=300, env=_env(95))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return bag, report, proc.stdout


@pytest.fixture(scope="module")
def bag_report(live: tuple[Path, Path, str]) -> dict[str, Any]:
    """``slip-bag analyze --json`` of the live run's bag, once for both tests that compare with it (each
    compares a copy: :func:`_same_report` pops keys)."""
    return _analyze(live[0])


def test_live_monitor_reports_what_the_bag_analysis_does(live: tuple[Path, Path, str],
                                                         bag_report: dict[str, Any]) -> None:
    _bag, report, out = live
    assert out.count("slip-bringup: stability monitor: ") == STRIDES // 10  # every 10 strides
    assert f"stability monitor: {STRIDES} strides" in out and str(report) in out  # and in the summary
    monitor = json.loads(report.read_text())
    assert len(monitor["strides"]) == STRIDES and "model" in monitor  # the model compared, from --config
    bag_report = copy.deepcopy(bag_report)
    if bag_report["run_model"] == "trunk-slip":  # the thesis's case (d): max|eig| 0.927 (Table 4.2)
        assert bag_report["model"]["max_abs_eigenvalue"] == pytest.approx(0.927, abs=5e-4)
        assert bag_report["return_map"]["max_abs_eigenvalue"] == pytest.approx(0.927, abs=0.03)
        strides = bag_report["strides"]
        for row in strides:  # hip work from the recorded torques: the simulator's to 1 %
            assert row["hip_work"] == pytest.approx(row["hip_work_simulator"], rel=0.01)
    _same_report(monitor, bag_report)


def test_a_replayed_bag_into_the_monitor_gives_the_bag_analysis(live: tuple[Path, Path, str],
                                                               bag_report: dict[str, Any], tmp_path: Path) -> None:
    """No configuration given: the monitor takes it from the replayed /slip/run_config."""
    bag, _, _ = live
    report = tmp_path / "replayed.json"
    env = _env(96)
    monitor = subprocess.Popen(
        [sys.executable, "-m", "slip_sim.nodes.stability_monitor", "--ros-args", "-p", f"json_out:={report}"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT, env=env, start_new_session=True)
    try:
        time.sleep(2.0)  # the player also waits until every subscriber it sees is matched
        play = subprocess.run([sys.executable, "-m", "slip_sim.cli.bag", "play", str(bag), "--rate", "10"],
                              capture_output=True, text=True, cwd=ROOT, timeout=300, env=env)
        assert play.returncode == 0, play.stderr
        os.killpg(monitor.pid, signal.SIGINT)
        out, _ = monitor.communicate(timeout=120)
    finally:
        if monitor.poll() is None:
            os.killpg(monitor.pid, signal.SIGKILL)
    assert monitor.returncode == 0, out
    replayed = json.loads(report.read_text())
    assert "model" in replayed, out
    _same_report(replayed, copy.deepcopy(bag_report))


def test_bad_stride_events_are_counted_skipped_and_reported(tmp_path: Path) -> None:
    """Into a monitor process: good states and strides, then a stride event with a NaN field, one without
    its fields, one with a stride index that does not increase and one with the wrong joints; each is
    reported on /diagnostics, and a good stride after them is still analysed."""
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState

    from slip_msgs_py import biped_wire as wire
    from slip_msgs_py import topics

    env = _env(97)
    monitor = subprocess.Popen([sys.executable, "-m", "slip_sim.nodes.stability_monitor"],
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT, env=env,
                               start_new_session=True)
    probe = RosTestClient(None, "bad_events", domain=int(env["ROS_DOMAIN_ID"]))
    try:
        node = probe.node
        reports: list[str] = []
        statuses: list[dict[str, str]] = []
        node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS.name, lambda m: reports.extend(
            s.message for s in m.status if s.name == "slip_biped/stability_monitor"), topics.RELIABLE)
        node.create_subscription(DiagnosticArray, topics.STABILITY.name, lambda m: statuses.extend(
            {kv.key: kv.value for kv in s.values} for s in m.status), topics.RELIABLE)
        pub_state = node.create_publisher(JointState, topics.JOINT_STATES.name, topics.RELIABLE)
        pub_stride = node.create_publisher(JointState, topics.STRIDE.name, topics.RELIABLE)

        spin = probe.drain  # spin for that many seconds

        deadline = time.monotonic() + 60
        while min(pub_state.get_subscription_count(), pub_stride.get_subscription_count()) < 1:
            assert time.monotonic() < deadline and monitor.poll() is None, "the monitor did not subscribe"
            spin(0.1)
        spin(0.5)

        def state(ms: int) -> JointState:
            msg = wire.new_message(wire.STATE_NAMES)
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ms * 1_000_000, 1_000_000_000)
            msg.position = [0.0] * len(wire.STATE_NAMES)
            msg.velocity = [0.0] * len(wire.STATE_NAMES)
            msg.position[wire.INDEX["left_contact"]] = 1.0
            msg.velocity[wire.INDEX["base_x"]] = 4.0
            msg.effort = [0.0] * len(wire.STATE_NAMES)
            return msg

        def stride(ms: int, index: float, fields: dict[str, float] | None = None) -> JointState:
            msg = state(ms)
            values = {"stride_index": index, **wire.stride_fields(0.65, 2.6, 4.0, 10.0)} if fields is None else fields
            msg.name = [*msg.name, *values]
            msg.position = [*msg.position, *values.values()]
            return msg

        for ms in range(0, 2001):
            pub_state.publish(state(ms))
        pub_stride.publish(stride(650, 0))
        pub_stride.publish(stride(1300, 1))
        bad_nan = stride(1400, 2)
        bad_nan.position[-1] = math.nan
        pub_stride.publish(bad_nan)
        pub_stride.publish(stride(1500, 3, {"stride_index": 3}))  # no stride time, length, ...
        pub_stride.publish(stride(1600, 1))  # not after 1
        wrong = stride(1700, 4)
        wrong.name[0] = "q0"
        pub_stride.publish(wrong)
        pub_stride.publish(stride(1950, 5))
        deadline = time.monotonic() + 30
        while len(reports) < 4 or not statuses or statuses[-1]["stride_index"] != "5":
            assert time.monotonic() < deadline, (reports, statuses)
            spin(0.1)
        assert monitor.poll() is None  # it goes on
    finally:
        probe.close()
        os.killpg(monitor.pid, signal.SIGINT)
        monitor.wait(timeout=60)
    text = "\n".join(reports)
    assert "not finite" in text and "'stride_time' is missing" in text and "not increasing" in text, text
    assert "expected the biped joint names" in text, text
    assert statuses[-1]["strides"] == "3" and statuses[-1]["skipped_messages"] == "4"
