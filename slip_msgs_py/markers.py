"""RViz / Foxglove stick figure of the planar biped (``slip_sim.models.biped``) as a ``MarkerArray``, and of
the one-leg models (:func:`one_leg_markers`: Trunk-SLIP, actuated-SLIP).

Frames. The model lives in the sagittal plane: model ``x`` forward, model ``y`` up. The markers are
in a REP-103 world frame (``frame_id``, default ``"world"``): world ``x`` = model ``x`` (forward),
world ``z`` = model ``y`` (up), world ``y`` = 0 (left), except that the left leg and foot are drawn at
``y = +LEG_OFFSET`` and the right at ``y = -LEG_OFFSET`` so they can be told apart (REP-103: +y left).

Model kinematics (see the biped module docstring): hip at ``(x, y)``; trunk (alpha clockwise from
vertical, leaning forward positive) drawn from the hip to ``hip + trunk_length (sin alpha, cos alpha)``,
its CoM at ``hip + r0 (sin alpha, cos alpha)``; leg i along ``-(cos phi_i, sin phi_i)`` from the hip,
thigh to the knee at ``2 r_l``, shank from the knee to the foot at ``l_i`` (current spring length).

Markers (namespace ``slip_biped``, fixed ids so each array replaces the last, action ADD, lifetime 0):
0 trunk LINE_STRIP, 1 left leg LINE_STRIP (blue), 2 right leg LINE_STRIP (red), 3 hip SPHERE,
4 trunk-CoM SPHERE, 5 left foot / 6 right foot SPHERE (green in contact, grey otherwise), 7 ground
LINE_LIST from ``x - 5`` to ``x + 5``: the run's ground profile (:mod:`slip_sim.models.terrain`; flat:
one segment at ``z = 0``), a segment per level and one per step's riser.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from slip_sim.models.biped import BipedParameters
from slip_sim.models.terrain import Terrain

NAMESPACE = "slip_biped"
LEG_OFFSET = 0.1  # m, world y of the left leg (right leg at -LEG_OFFSET)
LINE_WIDTH = 0.03  # m
JOINT_DIAMETER = 0.08  # m
GROUND_HALF_LENGTH = 5.0  # m
TRUNK_ID, LEFT_LEG_ID, RIGHT_LEG_ID, HIP_ID, COM_ID, LEFT_FOOT_ID, RIGHT_FOOT_ID, GROUND_ID = range(8)

Rgb = tuple[float, float, float]  # dyadic fractions: exact in float32, so a serialization round trip is exact
TRUNK_COLOR: Rgb = (0.875, 0.875, 0.875)
LEFT_COLOR: Rgb = (0.125, 0.25, 1.0)
RIGHT_COLOR: Rgb = (1.0, 0.125, 0.125)
JOINT_COLOR: Rgb = (1.0, 0.75, 0.0)
CONTACT_COLOR: Rgb = (0.0, 0.875, 0.0)
SWING_COLOR: Rgb = (0.5, 0.5, 0.5)
GROUND_COLOR: Rgb = (0.625, 0.375, 0.25)


@dataclass(frozen=True)
class BipedGeometry:
    """Drawing dimensions in metres: trunk drawn from the hip, hip to thigh CoM r_l, leg rest length l0."""

    hip_to_body_com: float = 0.2
    hip_to_leg_com: float = 0.25
    leg_length: float = 0.9
    trunk_length: float = 0.4

    @classmethod
    def from_parameters(cls, p: BipedParameters) -> BipedGeometry:
        """Geometry of a model parameter set; the trunk is drawn 2 r0 long (its CoM in the middle)."""
        return cls(p.hip_to_body_com, p.hip_to_leg_com, p.leg_length, 2.0 * p.hip_to_body_com)


def _point(x: float, z: float, y: float = 0.0) -> Point:
    return Point(x=float(x), y=float(y), z=float(z))


def _marker(mid: int, kind: int, rgb: Rgb, stamp: Time, frame_id: str, size: float) -> Marker:
    m = Marker()
    m.header.stamp = stamp
    m.header.frame_id = frame_id
    m.ns, m.id, m.type, m.action = NAMESPACE, mid, kind, Marker.ADD
    m.pose.orientation.w = 1.0
    m.scale.x = m.scale.y = m.scale.z = float(size)
    m.color = ColorRGBA(r=rgb[0], g=rgb[1], b=rgb[2], a=1.0)
    return m


def _sphere(mid: int, at: Point, rgb: Rgb, stamp: Time, frame_id: str) -> Marker:
    m = _marker(mid, Marker.SPHERE, rgb, stamp, frame_id, JOINT_DIAMETER)
    m.pose.position = at
    return m


def _line(mid: int, kind: int, points: list[Point], rgb: Rgb, stamp: Time, frame_id: str, width: float) -> Marker:
    m = _marker(mid, kind, rgb, stamp, frame_id, width)
    m.scale.y = m.scale.z = 0.0  # only scale.x (line width) is used by LINE_STRIP / LINE_LIST
    m.points = points
    return m


def ground_points(terrain: Terrain | None, x0: float, x1: float) -> list[Point]:
    """The LINE_LIST of the ground between ``x0`` and ``x1``: each level's segment and each step's riser."""
    ground = terrain or Terrain()
    levels = (ground.base, *ground.heights)
    inside = [i for i, p in enumerate(ground.positions) if x0 < p < x1]
    edges = [x0, *(ground.positions[i] for i in inside), x1]
    points: list[Point] = []
    for start, end in itertools.pairwise(edges):
        level = ground.height(start)
        points += [_point(start, level), _point(end, level + ground.slope * (end - start))]
    for i in inside:
        p = ground.positions[i]
        points += [_point(p, levels[i] + ground.slope * p), _point(p, levels[i + 1] + ground.slope * p)]
    return points


def biped_markers(
    state: Sequence[float] | Any,
    leg_lengths: tuple[float, float],
    contacts: tuple[bool, bool],
    stamp: Time,
    geometry: BipedGeometry,
    frame_id: str = "world",
    terrain: Terrain | None = None,
) -> MarkerArray:
    """Stick figure of the 10-state ``[x, y, alpha, phi_l, phi_r, ...]`` with current leg lengths (l_l, l_r)
    and foot contacts (left, right); all markers carry ``stamp`` and ``frame_id``."""
    x, y, alpha, phi_l, phi_r = (float(v) for v in state[:5])
    sa, ca = math.sin(alpha), math.cos(alpha)
    trunk_end = _point(x + geometry.trunk_length * sa, y + geometry.trunk_length * ca)
    com = _point(x + geometry.hip_to_body_com * sa, y + geometry.hip_to_body_com * ca)
    knee = 2.0 * geometry.hip_to_leg_com
    markers = [
        _line(TRUNK_ID, Marker.LINE_STRIP, [_point(x, y), trunk_end], TRUNK_COLOR, stamp, frame_id, 2 * LINE_WIDTH)
    ]
    feet: list[Marker] = []
    legs = zip((phi_l, phi_r), leg_lengths, contacts, (LEG_OFFSET, -LEG_OFFSET), strict=True)
    for i, (phi, length, contact, wy) in enumerate(legs):
        cp, sp = math.cos(phi), math.sin(phi)
        foot = _point(x - length * cp, y - length * sp, wy)
        strip = [_point(x, y, wy), _point(x - knee * cp, y - knee * sp, wy), foot]
        rgb = LEFT_COLOR if i == 0 else RIGHT_COLOR
        markers.append(_line(LEFT_LEG_ID + i, Marker.LINE_STRIP, strip, rgb, stamp, frame_id, LINE_WIDTH))
        foot_rgb = CONTACT_COLOR if contact else SWING_COLOR
        feet.append(_sphere(LEFT_FOOT_ID + i, foot, foot_rgb, stamp, frame_id))
    markers.append(_sphere(HIP_ID, _point(x, y), JOINT_COLOR, stamp, frame_id))
    markers.append(_sphere(COM_ID, com, JOINT_COLOR, stamp, frame_id))
    markers.extend(feet)
    ground = ground_points(terrain, x - GROUND_HALF_LENGTH, x + GROUND_HALF_LENGTH)
    markers.append(_line(GROUND_ID, Marker.LINE_LIST, ground, GROUND_COLOR, stamp, frame_id, LINE_WIDTH / 3))
    return MarkerArray(markers=markers)


def one_leg_markers(
    com: tuple[float, float],
    trunk_angle: float | None,
    leg_angle: float,
    leg_length: float,
    contact: bool,
    stamp: Time,
    hip_to_com: float,
    frame_id: str = "world",
    terrain: Terrain | None = None,
) -> MarkerArray:
    """Stick figure of a one-leg model with the biped's ids (the leg as the left one, no right leg):
    Trunk-SLIP (``trunk_angle`` alpha, the hip ``hip_to_com`` = r0 below the CoM along the trunk, the
    trunk drawn 2 r0 long) or actuated-SLIP (``trunk_angle`` None: a point mass, hip = CoM). The leg goes
    from the hip to the foot at ``hip + leg_length (cos theta, -sin theta)``, theta = ``leg_angle`` from the
    ground ahead (the one-leg wire's convention). Model units (actuated-SLIP: lengths in l0)."""
    x, y = (float(v) for v in com)
    markers: list[Marker] = []
    hip_x, hip_y = x, y
    if trunk_angle is not None:
        sa, ca = math.sin(trunk_angle), math.cos(trunk_angle)
        hip_x, hip_y = x - hip_to_com * sa, y - hip_to_com * ca
        top = _point(hip_x + 2 * hip_to_com * sa, hip_y + 2 * hip_to_com * ca)
        markers.append(_line(TRUNK_ID, Marker.LINE_STRIP, [_point(hip_x, hip_y), top], TRUNK_COLOR, stamp, frame_id,
                             2 * LINE_WIDTH))
    foot = _point(hip_x + leg_length * math.cos(leg_angle), hip_y - leg_length * math.sin(leg_angle))
    markers.append(_line(LEFT_LEG_ID, Marker.LINE_STRIP, [_point(hip_x, hip_y), foot], LEFT_COLOR, stamp, frame_id,
                         LINE_WIDTH))
    markers.append(_sphere(HIP_ID, _point(hip_x, hip_y), JOINT_COLOR, stamp, frame_id))
    markers.append(_sphere(COM_ID, _point(x, y), JOINT_COLOR, stamp, frame_id))
    markers.append(_sphere(LEFT_FOOT_ID, foot, CONTACT_COLOR if contact else SWING_COLOR, stamp, frame_id))
    ground = ground_points(terrain, x - GROUND_HALF_LENGTH, x + GROUND_HALF_LENGTH)
    markers.append(_line(GROUND_ID, Marker.LINE_LIST, ground, GROUND_COLOR, stamp, frame_id, LINE_WIDTH / 3))
    return MarkerArray(markers=markers)
