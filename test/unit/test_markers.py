"""The biped stick-figure MarkerArray: geometry in world coordinates, colours, header, serialization."""

from __future__ import annotations

import math

import pytest
from builtin_interfaces.msg import Time  # type: ignore[import-untyped, unused-ignore]
from geometry_msgs.msg import Point  # type: ignore[import-untyped, unused-ignore]
from rclpy.serialization import deserialize_message, serialize_message
from visualization_msgs.msg import Marker, MarkerArray  # type: ignore[import-untyped, unused-ignore]

from slip_msgs_py.markers import (
    COM_ID,
    CONTACT_COLOR,
    GROUND_ID,
    HIP_ID,
    LEFT_FOOT_ID,
    LEFT_LEG_ID,
    RIGHT_FOOT_ID,
    RIGHT_LEG_ID,
    SWING_COLOR,
    TRUNK_ID,
    BipedGeometry,
    biped_markers,
)
from slip_sim.models.biped import BipedParameters

GEOMETRY = BipedGeometry.from_parameters(BipedParameters())
ALPHA = math.radians(10.0)
STATE = [1.0, 0.9, ALPHA, math.radians(90.0), math.radians(110.0), 3.0, 0.0, 0.0, 0.0, 0.0]
STAMP = Time(sec=12, nanosec=345)


def by_id(array: MarkerArray) -> dict[int, Marker]:
    return {m.id: m for m in array.markers}


def xyz(p: Point) -> tuple[float, float, float]:
    return (p.x, p.y, p.z)


def rgba(m: Marker) -> tuple[float, float, float, float]:
    return (m.color.r, m.color.g, m.color.b, m.color.a)


def make(contacts: tuple[bool, bool] = (True, False), frame_id: str = "world") -> dict[int, Marker]:
    return by_id(biped_markers(STATE, (0.9, 0.85), contacts, STAMP, GEOMETRY, frame_id))


def test_geometry_from_parameters() -> None:
    p = BipedParameters()
    assert GEOMETRY.trunk_length == pytest.approx(2 * p.hip_to_body_com)
    assert GEOMETRY.hip_to_leg_com == p.hip_to_leg_com
    assert GEOMETRY.leg_length == p.leg_length


def test_left_foot_below_hip_when_leg_vertical() -> None:
    m = make()
    foot = xyz(m[LEFT_FOOT_ID].pose.position)
    assert foot[0] == pytest.approx(1.0, abs=1e-12)
    assert abs(foot[1]) == pytest.approx(0.1)
    assert foot[2] == pytest.approx(0.0, abs=1e-12)
    assert xyz(m[LEFT_LEG_ID].points[-1]) == pytest.approx(foot)
    knee = xyz(m[LEFT_LEG_ID].points[1])
    assert knee == pytest.approx((1.0, foot[1], 0.9 - 2 * GEOMETRY.hip_to_leg_com))


def test_right_foot_ahead_and_on_other_side() -> None:
    m = make()
    phi = math.radians(110.0)
    foot = xyz(m[RIGHT_FOOT_ID].pose.position)
    assert foot[0] == pytest.approx(1.0 - 0.85 * math.cos(phi)) and foot[0] > 1.0
    assert foot[2] == pytest.approx(0.9 - 0.85 * math.sin(phi))
    assert foot[1] == pytest.approx(-xyz(m[LEFT_FOOT_ID].pose.position)[1])
    assert len(m[RIGHT_LEG_ID].points) == 3


def test_trunk_hip_and_com() -> None:
    m = make()
    r0 = BipedParameters().hip_to_body_com
    assert xyz(m[HIP_ID].pose.position) == pytest.approx((1.0, 0.0, 0.9))
    assert xyz(m[TRUNK_ID].points[0]) == pytest.approx((1.0, 0.0, 0.9))
    end = (1.0 + 2 * r0 * math.sin(ALPHA), 0.0, 0.9 + 2 * r0 * math.cos(ALPHA))
    assert xyz(m[TRUNK_ID].points[-1]) == pytest.approx(end)
    com = (1.0 + r0 * math.sin(ALPHA), 0.0, 0.9 + r0 * math.cos(ALPHA))
    assert xyz(m[COM_ID].pose.position) == pytest.approx(com)


def test_ground_segment() -> None:
    g = make()[GROUND_ID]
    assert g.type == Marker.LINE_LIST
    assert [xyz(p) for p in g.points] == [pytest.approx((-4.0, 0.0, 0.0)), pytest.approx((6.0, 0.0, 0.0))]


@pytest.mark.parametrize("contacts", [(True, False), (False, True), (True, True), (False, False)])
def test_contact_colours(contacts: tuple[bool, bool]) -> None:
    m = make(contacts)
    for mid, contact in zip((LEFT_FOOT_ID, RIGHT_FOOT_ID), contacts, strict=True):
        assert rgba(m[mid]) == pytest.approx((*(CONTACT_COLOR if contact else SWING_COLOR), 1.0))


def test_header_ids_and_colours() -> None:
    m = make(frame_id="odom")
    assert sorted(m) == list(range(8))
    assert rgba(m[LEFT_LEG_ID]) != rgba(m[RIGHT_LEG_ID])
    for marker in m.values():
        assert marker.header.stamp == STAMP and marker.header.frame_id == "odom"
        assert marker.ns == "slip_biped" and marker.action == Marker.ADD
        assert marker.lifetime.sec == 0 and marker.lifetime.nanosec == 0
        assert marker.color.a == 1.0 and marker.scale.x > 0.0


def test_serialization_round_trip() -> None:
    array = biped_markers(STATE, (0.9, 0.85), (True, False), STAMP, GEOMETRY)
    back = deserialize_message(serialize_message(array), MarkerArray)
    assert back == array
    assert len(back.markers) == 8
