"""Trunk-SLIP, thesis chapter 4 (eqs 4.1-4.13), SI units.

A rigid trunk (mass m, inertia I) on a massless damped spring leg attached at the hip, r0 below
the centre of mass, with a hip torque between leg and trunk.

State ``y = [x, y, alpha, x_dot, y_dot, alpha_dot, W]``: centre of mass, trunk angle alpha (clockwise
from vertical, leaning forward positive) and the accumulated hip work W (J). The hip is at
``CoM - r0 (sin alpha, cos alpha)``; the foot at ``(x_f, y_f)``, its ground height (0 on flat ground,
:mod:`slip_sim.models.terrain`); theta (eq 4.4) is the leg angle from the horizontal ahead of the hip.

Stance (4.5-4.7)::

    m x'' = F_x      m y'' = F_y - m g      I alpha'' = -tau + F_y r0 sin(alpha) - F_x r0 cos(alpha)

with ``[F_x, F_y] = [[-cos th, sin th], [sin th, cos th]] [F_r, F_tau]``, ``F_r = k (l0 - l) - c l'``,
``F_tau = tau / l``. Liftoff when F_y = 0 (4.13). Flight: ballistic CoM, constant trunk rate; the leg
is placed at the controller's landing angle beta; touchdown when the hip height above the ground under
the foot equals l0 sin(beta).
Section state at touchdown: ``[v, delta, alpha, alpha_dot]`` (CoM speed, velocity angle positive
down, rad, rad/s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from slip_sim.models.common import GaitEvent, Norm, State, StrideResult, Trajectory, Vector, as_state
from slip_sim.models.hybrid import ControlSignal, IntegratorSettings, Phase, event_phase, integrate_phase
from slip_sim.models.terrain import FLAT, TRIP_REASON, ground_height, tripped
from slip_sim.shared.params import Validated, param
from slip_sim.shared.signals import StanceObservation, TrunkSlipControl

SECTION_NAMES = ("speed_mps", "velocity_angle_deg", "trunk_angle_deg", "trunk_rate_deg_s")
SECTION_IN_DEGREES = (False, True, True, True)
STANCE_EVENTS = ("liftoff", "hip_on_ground", "trunk_limit")
FLIGHT_EVENTS = ("touchdown", "hip_on_ground", "trunk_limit")

Constants = tuple[float, float, float, float, float, float, float]
#: (l, l_dot, cos theta, sin theta, theta_dot, hip height) of the stance leg
Geometry = tuple[float, float, float, float, float, float]


@dataclass(frozen=True)
class TrunkSlipParameters(Validated):
    """Physical parameters, Table 4.1."""

    gravity: float = param("gravity", 9.81, unit="m/s^2", low=0.0, high=100.0, doc="g")
    mass: float = param("mass", 80.0, unit="kg", low=0.0, high=1e5, doc="m, body mass")
    inertia: float = param("inertia", 4.58, unit="kg m^2", low=0.0, high=1e5, doc="I, body pitch inertia")
    leg_length: float = param("leg_length", 1.0, unit="m", low=0.0, high=100.0, doc="l0, leg rest length")
    hip_to_com: float = param(
        "hip_to_com", 0.1, unit="m", low=0.0, high=10.0, low_inclusive=True, doc="r0, hip to CoM"
    )
    stiffness: float = param("stiffness", 20000.0, unit="N/m", low=0.0, high=1e8, doc="k, leg stiffness")
    damping: float = param(
        "damping", 50.0, unit="N s/m", low=0.0, high=1e6, low_inclusive=True, doc="c, leg damping"
    )

    def constants(self) -> Constants:
        """(g, m, I, l0, r0, k, c): what the scalar functions take."""
        return (
            self.gravity, self.mass, self.inertia, self.leg_length, self.hip_to_com, self.stiffness, self.damping
        )


# ------------------------------------------------------------------------------------------------
# the model as scalar functions (tuples of floats; the fast engine compiles them)
# ------------------------------------------------------------------------------------------------


def leg_geometry(
    y: State | Vector, foot_x: float, foot_y: float, r0: float, norm: Norm = math.hypot
) -> Geometry:
    """(l, l_dot, cos theta, sin theta, theta_dot, hip height above the foot) of the stance leg (4.4) on
    the foot at ``(foot_x, foot_y)``; ``norm`` is the leg length's hypot."""
    sa, ca = math.sin(y[2]), math.cos(y[2])
    xh = y[0] - r0 * sa
    yh = y[1] - r0 * ca - foot_y
    xh_dot = y[3] - r0 * y[5] * ca
    yh_dot = y[4] + r0 * y[5] * sa
    ahead = foot_x - xh
    l = norm(ahead, yh)
    l_dot = (-ahead * xh_dot + yh * yh_dot) / l
    theta_dot = (ahead * yh_dot + yh * xh_dot) / (l * l)
    return l, l_dot, ahead / l, yh / l, theta_dot, yh


def stance_angles(y: State, geometry: Geometry) -> tuple[float, float, float, float]:
    """What a stance law measures: (alpha, alpha_dot, phi, phi_dot), phi = alpha - theta + 90 deg the
    trunk relative to the leg."""
    _, _, cth, sth, theta_dot, _ = geometry
    theta = math.atan2(sth, cth)
    return y[2], y[5], y[2] - theta + 0.5 * math.pi, y[5] - theta_dot


def stance_derivatives(y: State, torque: float, geometry: Geometry, p: Constants) -> tuple[State, float]:
    """Stance (4.5-4.7) with the hip-work integrand (power = -tau phi_dot): ``y'``, and the vertical
    ground force F_y (4.13, the liftoff function). ``geometry`` is :func:`leg_geometry` at ``y``."""
    g, m, inertia, l0, r0, k, c = p
    l, l_dot, cth, sth, theta_dot, _ = geometry
    f_r = k * (l0 - l) - c * l_dot
    f_tau = torque / l
    fx = -f_r * cth + f_tau * sth
    fy = f_r * sth + f_tau * cth
    alpha_dd = (-torque + fy * r0 * math.sin(y[2]) - fx * r0 * math.cos(y[2])) / inertia
    power = torque * (theta_dot - y[5])
    derivative = (y[3], y[4], y[5], fx / m, fy / m - g, alpha_dd, power)
    return derivative, f_r * sth + (torque / l) * cth


def flight_derivatives(y: State, g: float) -> State:
    """Flight: ballistic CoM, constant trunk rate, no hip work."""
    return (y[3], y[4], y[5], 0.0, -g, 0.0, 0.0)


def hip_height(y: State | Vector, r0: float) -> float:
    """Height of the hip, r0 below the CoM along the trunk."""
    return y[1] - r0 * math.cos(y[2])


def stance_events(
    y: State, vertical_force: float, l0: float, r0: float, foot_y: float
) -> tuple[float, float, float]:
    """The STANCE_EVENTS functions: F_y, the hip 0.05 l0 above the foot's ground ``foot_y``, |alpha|
    below 90 deg."""
    return vertical_force, hip_height(y, r0) - foot_y - 0.05 * l0, 0.5 * math.pi - abs(y[2])


def flight_events(
    y: State, landing_angle: float, l0: float, r0: float, terrain: Vector
) -> tuple[float, float, float]:
    """The FLIGHT_EVENTS functions: touchdown when the hip is l0 sin(beta) above the ground under the
    foot, the hip above the ground under it, |alpha| below 90 deg."""
    height = hip_height(y, r0)
    xh = y[0] - r0 * math.sin(y[2])
    foot_ground = ground_height(xh + l0 * math.cos(landing_angle), terrain)
    return (
        height - l0 * math.sin(landing_angle) - foot_ground, height - ground_height(xh, terrain),
        0.5 * math.pi - abs(y[2]),
    )


def touchdown_state(
    speed: float, velocity_angle: float, alpha: float, alpha_dot: float, landing_angle: float, l0: float, r0: float
) -> State:
    """The state at touchdown (foot at the origin, leg at ``beta``, no hip work yet) from the section."""
    xh, yh = -l0 * math.cos(landing_angle), l0 * math.sin(landing_angle)
    x = xh + r0 * math.sin(alpha)
    y = yh + r0 * math.cos(alpha)
    return x, y, alpha, speed * math.cos(velocity_angle), -speed * math.sin(velocity_angle), alpha_dot, 0.0


def section_values(y: State, norm: Norm = math.hypot) -> tuple[float, float, float, float]:
    """The section ``[v, delta, alpha, alpha_dot]`` of a touchdown state."""
    return norm(y[3], y[4]), math.atan2(-y[4], y[3]), y[2], y[5]


# ------------------------------------------------------------------------------------------------
# the same on state vectors
# ------------------------------------------------------------------------------------------------


def stance_rhs(y: Vector, torque: float, foot_x: float, p: TrunkSlipParameters, foot_y: float = 0.0) -> Vector:
    """Stance right-hand side including the hip-work integrand."""
    state = as_state(y)
    geometry = leg_geometry(state, foot_x, foot_y, p.hip_to_com)
    return np.array(stance_derivatives(state, torque, geometry, p.constants())[0])


def vertical_ground_force(
    y: Vector, torque: float, foot_x: float, p: TrunkSlipParameters, foot_y: float = 0.0
) -> float:
    state = as_state(y)
    return stance_derivatives(state, torque, leg_geometry(state, foot_x, foot_y, p.hip_to_com), p.constants())[1]


def stance_observation(y: Vector, foot_x: float, r0: float, foot_y: float = 0.0) -> StanceObservation:
    """Trunk angle/rate and the proprioceptive angle phi = alpha - theta + 90 deg and its rate."""
    state = as_state(y)
    return StanceObservation(*stance_angles(state, leg_geometry(state, foot_x, foot_y, r0)))


def flight_rhs(y: Vector, g: float) -> Vector:
    return np.array(flight_derivatives(as_state(y), g))


def mechanical_energy(y: Vector, p: TrunkSlipParameters, foot_x: float | None, foot_y: float = 0.0) -> float:
    """Kinetic + potential (+ spring in stance) energy, J."""
    energy = 0.5 * p.mass * (y[3] ** 2 + y[4] ** 2) + 0.5 * p.inertia * y[5] ** 2 + p.mass * p.gravity * y[1]
    if foot_x is not None:
        l = leg_geometry(y, foot_x, foot_y, p.hip_to_com)[0]
        energy += 0.5 * p.stiffness * (p.leg_length - l) ** 2
    return float(energy)


class TrunkSlip:
    """The Trunk-SLIP stride map (touchdown to touchdown) under a controller
    (:class:`~slip_sim.shared.signals.TrunkSlipControl`)."""

    section_names = SECTION_NAMES
    section_in_degrees = SECTION_IN_DEGREES

    def __init__(
        self, params: TrunkSlipParameters, controller: TrunkSlipControl, settings: IntegratorSettings | None = None
    ) -> None:
        self.params = params
        self.controller = controller
        self.settings = settings or IntegratorSettings(step=2e-4, max_phase_time=5.0)
        #: the ground in the stride's frame (the section's foot at the origin), packed (terrain module)
        self.terrain: Vector = FLAT

    @property
    def weight(self) -> float:
        """Body weight used to make the cost of transport dimensionless."""
        return self.params.mass * self.params.gravity

    def initial_state(self, section: Vector, landing_angle: float | None = None) -> tuple[Vector, float]:
        """State at touchdown (foot at the origin) and the landing angle, from [v, delta, alpha, alpha_dot];
        the leg at ``landing_angle`` (default: the controller's leg reset at this trunk angle)."""
        v, delta, alpha, alpha_dot = (float(s) for s in section)
        p = self.params
        beta = self.controller.landing_angle(alpha) if landing_angle is None else landing_angle
        return np.array(touchdown_state(v, delta, alpha, alpha_dot, beta, p.leg_length, p.hip_to_com)), beta

    @staticmethod
    def section_of(y: Vector) -> Vector:
        """The section state ``[v, delta, alpha, alpha_dot]`` of a touchdown state."""
        return np.array(section_values(as_state(y)))

    def hip_height(self, y: Vector) -> float:
        return float(hip_height(y, self.params.hip_to_com))

    def stance_phase(self, foot_x: float, foot_y: float = 0.0) -> Phase:
        """Stance on the foot at ``(foot_x, foot_y)``; the command ``u[0]`` is the hip torque."""
        p = self.params
        constants = p.constants()

        def rhs(t: float, y: Vector, u: Vector) -> Vector:
            state = as_state(y)
            geometry = leg_geometry(state, foot_x, foot_y, p.hip_to_com)
            return np.array(stance_derivatives(state, float(u[0]), geometry, constants)[0])

        def values(t: float, y: Vector, u: Vector) -> tuple[float, float, float]:
            state = as_state(y)
            geometry = leg_geometry(state, foot_x, foot_y, p.hip_to_com)
            force = stance_derivatives(state, float(u[0]), geometry, constants)[1]
            return stance_events(state, force, p.leg_length, p.hip_to_com, foot_y)

        return event_phase("stance", rhs, STANCE_EVENTS, values)

    def flight_phase(self, landing_angle: float | None = None, terrain: Vector | None = None) -> Phase:
        """Ballistic flight with the leg at ``landing_angle`` (default: the controller's leg reset, a
        function of the trunk angle); touchdown when the hip is ``l0 sin(landing angle)`` above the
        ground under the foot (``terrain``, default the simulator's)."""
        p, ctrl = self.params, self.controller
        ground = self.terrain if terrain is None else terrain

        def values(t: float, y: Vector, u: Vector) -> tuple[float, float, float]:
            state = as_state(y)
            beta = ctrl.landing_angle(state[2]) if landing_angle is None else landing_angle
            return flight_events(state, beta, p.leg_length, p.hip_to_com, ground)

        return event_phase("flight", lambda t, y, u: flight_rhs(y, p.gravity), FLIGHT_EVENTS, values)

    # The one-leg models share the stride's frame (the stance foot at its origin) and the stride's
    # signature with actuated_slip.py; each stride is its own model's phase sequence.
    @staticmethod
    def stance_foot_x(section: Vector) -> float:
        """The stance foot's x in a stride's frame: its origin."""
        return 0.0

    def stride(
        self, section: Vector, trajectory: Trajectory | None = None, terrain: Vector | None = None
    ) -> StrideResult:
        """Touchdown to next touchdown, on ``terrain`` (packed, in the stride's frame; default the
        simulator's)."""
        p, ctrl, settings = self.params, self.controller, self.settings
        ground = self.terrain if terrain is None else terrain
        nan = np.full(4, np.nan)
        y0, _ = self.initial_state(section)
        foot_x = 0.0
        events = [GaitEvent("touchdown", 0.0, y0[:6].copy())]

        def stance_command(t: float, y: Vector) -> Vector:
            return np.array([ctrl.stance_torque(stance_observation(y, foot_x, p.hip_to_com))])

        control = ControlSignal(stance_command, settings.control_mode, settings.control_period)
        if trajectory is not None:
            trajectory.set_phase("stance")
        lo = integrate_phase(self.stance_phase(foot_x), 0.0, y0, control, settings, trajectory)
        if lo.event != "liftoff":
            events.append(GaitEvent("fall", lo.t, lo.y[:6], reason=lo.event))
            return StrideResult(nan, True, f"stance ended by {lo.event}", lo.t, math.nan, math.nan, events)
        events.append(GaitEvent("liftoff", lo.t, lo.y[:6].copy()))
        zero = ControlSignal(lambda t, y: np.zeros(1), settings.control_mode, settings.control_period)
        if trajectory is not None:
            trajectory.set_phase("flight")
        td = integrate_phase(self.flight_phase(terrain=ground), lo.t, lo.y, zero, settings, trajectory)
        if td.event != "touchdown":
            events.append(GaitEvent("fall", td.t, td.y[:6], reason=td.event))
            return StrideResult(nan, True, f"flight ended by {td.event}", td.t, math.nan, float(td.y[6]), events)
        y1 = td.y
        beta = ctrl.landing_angle(float(y1[2]))
        if tripped(flight_events(as_state(y1), beta, p.leg_length, p.hip_to_com, ground)[0], ground):
            events.append(GaitEvent("fall", td.t, y1[:6], reason=TRIP_REASON))
            return StrideResult(nan, True, TRIP_REASON, td.t, math.nan, float(y1[6]), events)
        events.append(GaitEvent("touchdown", td.t, y1[:6].copy()))
        return StrideResult(self.section_of(y1), False, "", td.t, float(y1[0] - y0[0]), float(y1[6]), events)
