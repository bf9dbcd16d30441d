"""The structured status messages (slip_msgs_py.status_wire): each kind's encoder and decoder round-trip, and
the decoders read a bag reader's messages (any object with a DiagnosticStatus's fields) as rclpy's."""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import pytest

from slip_msgs_py.status_wire import (
    ActiveLayers,
    ControllerEntry,
    FallReport,
    LayerAnnouncement,
    RecorderMatched,
    StabilityReport,
    SwitchPoint,
    SwitchReport,
    make_status,
)


def as_bag_message(status: Any) -> SimpleNamespace:
    """What a bag reader hands over: the same fields, other classes."""
    return SimpleNamespace(name=status.name, message=status.message, hardware_id=status.hardware_id, level=status.level,
                           values=[SimpleNamespace(key=kv.key, value=kv.value) for kv in status.values])


@pytest.mark.parametrize("value", [
    LayerAnnouncement("slip_real_time", "real_time", "inactive", "biped"),
    ControllerEntry("slip_event_layer", "event", "active", True, "biped", True),
    ControllerEntry("slip_stride_layer", "stride", "inactive", False, "biped", False),
    RecorderMatched("/tmp/run/bag", {"/clock": 1, "/slip/joint_states": 2}),
    FallReport("left stance: hip too low", 12.345678901234567, "slip_simulator"),
])
def test_a_status_round_trips(value: Any) -> None:
    status = value.to_status()
    assert type(value).from_status(status) == value
    assert type(value).from_status(as_bag_message(status)) == value


@pytest.mark.parametrize("point", [None, SwitchPoint(1234, 1.234, 1)])
def test_the_active_layers_round_trip_with_and_without_a_switch(point: SwitchPoint | None) -> None:
    value = ActiveLayers({"real_time": "slip_real_time", "event": "", "stride": "slip_stride_layer"}, point)
    status = value.to_status("slip_simulator", "real_time=slip_real_time")
    assert ActiveLayers.from_status(status) == ActiveLayers.from_status(as_bag_message(status)) == value


def test_a_switch_report_round_trips_and_a_refused_switch_is_no_report() -> None:
    report = SwitchReport(700, 0.7, 1, "service", {"real_time": "slip_real_time_stiff", "event": ""},
                          {"left_hip": -12.5, "right_hip": 0.25}, 1.5)
    status = make_status("slip_biped/switch", "switch at tick 700", "slip_simulator", report.values())
    assert SwitchReport.is_report(status) and SwitchReport.from_status(as_bag_message(status)) == report
    no_history = SwitchReport.from_status(make_status("s", "", "", SwitchReport(1, 0.0, 0, "", {}, {}).values()))
    assert math.isnan(no_history.typical_change)
    assert not SwitchReport.is_report(make_status("slip_biped/switch", "scheduled switch refused", "x", {}))


def test_a_switch_report_says_what_changed_in_one_line() -> None:
    """The line bring-up prints and the manager's message carries, from the report's values alone (a
    decoded report gives the same line: the floats round-trip through repr)."""
    report = SwitchReport(700, 0.7, 1, "service", {"real_time": "slip_real_time_stiff", "event": ""},
                          {"left_hip": -12.5, "right_hip": 0.25}, 1.5, "N m")
    line = ("real_time=slip_real_time_stiff, event=-; command jump left_hip -12.5, right_hip +0.25 N m "
            "(typical change per tick 1.5)")
    assert report.summary() == line
    status = make_status("slip_biped/switch", f"switch at tick 700: {line}", "slip_simulator", report.values())
    assert SwitchReport.from_status(as_bag_message(status)).summary() == line
    old = {k: v for k, v in report.values().items() if k != "command_unit"}  # a bag from before the unit key
    assert SwitchReport.from_status(make_status("slip_biped/switch", "", "", old)).command_unit == ""


def test_a_stability_report_round_trips_and_other_statuses_are_none() -> None:
    from slip_msgs_py.status_wire import STABILITY_KEYS

    values = {k: "" for k in STABILITY_KEYS} | {"strides": "32", "identifiable": "false"}
    report = StabilityReport(values, "32 strides, v 3.7 m/s", "slip_stability_monitor", identifiable=False)
    status = report.to_status()
    assert status.level == status.WARN and [kv.key for kv in status.values] == list(STABILITY_KEYS)
    decoded = StabilityReport.from_status(as_bag_message(status))
    assert decoded == report and decoded is not None and decoded.strides == 32
    assert StabilityReport.from_status(make_status("slip_biped/stability_monitor", "skipped", "x", {})) is None


def test_a_controller_entry_says_when_its_node_is_gone() -> None:
    status = ControllerEntry("slip_real_time", "real_time", "active", True, "biped", False).to_status()
    assert status.message == "active (not on the graph)" and status.level == status.WARN


def test_a_fall_report_is_read_from_new_and_old_bags_and_nothing_else_is_one() -> None:
    """A typed report, a bag recorded before it (the reason only in the simulator status's message), and
    statuses that report no fall (another simulator status, the estimator's own fall text)."""
    new = FallReport("flight: tripped: the swing foot struck the riser of a step up", 1.5, "slip_simulator")
    assert FallReport.from_status(as_bag_message(new.to_status())) == new
    old = make_status("slip_biped/simulator", "fall: right stance: phase timeout", "slip_simulator", {"time": 2.0})
    legacy = FallReport.from_status(as_bag_message(old))
    assert legacy is not None and legacy.reason == "right stance: phase timeout" and math.isnan(legacy.time)
    for name, message in (("slip_biped/simulator", "lockstep: a command came late"),
                          ("slip_biped/estimator", "the estimate shows a fall: hip too low")):
        assert FallReport.from_status(make_status(name, message, "x", {})) is None
