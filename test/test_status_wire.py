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
    LayerAnnouncement,
    RecorderMatched,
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


def test_a_controller_entry_says_when_its_node_is_gone() -> None:
    status = ControllerEntry("slip_real_time", "real_time", "active", True, "biped", False).to_status()
    assert status.message == "active (not on the graph)" and status.level == status.WARN
