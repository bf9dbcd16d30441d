"""Trunk-SLIP, thesis chapter 4 (eqs 4.1-4.13), SI units.

A rigid trunk (mass m, inertia I) on a massless damped spring leg attached at the hip, r0 below
the centre of mass, with a hip torque between leg and trunk.

State ``y = [x, y, alpha, x_dot, y_dot, alpha_dot, W]``: centre of mass, trunk angle alpha (clockwise
from vertical, leaning forward positive) and the accumulated hip work W (J). The hip is at
``CoM - r0 (sin alpha, cos alpha)``; the foot at ``(x_f, 0)``; theta (eq 4.4) is the leg angle from the
ground ahead of the hip.

Stance (4.5-4.7)::

    m x'' = F_x      m y'' = F_y - m g      I alpha'' = -tau + F_y r0 sin(alpha) - F_x r0 cos(alpha)

with ``[F_x, F_y] = [[-cos th, sin th], [sin th, cos th]] [F_r, F_tau]``, ``F_r = k (l0 - l) - c l'``,
``F_tau = tau / l``. Liftoff when F_y = 0 (4.13). Flight: ballistic CoM, constant trunk rate; the leg
is placed at the controller's landing angle beta; touchdown when the hip height equals l0 sin(beta).
Section state at touchdown: ``[v, delta, alpha, alpha_dot]`` (CoM speed, velocity angle positive
down, rad, rad/s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from slip_control.laws.trunk_slip import StanceObservation, TrunkSlipController
from slip_sim.models.common import GaitEvent, StrideResult, Trajectory, Vector
from slip_sim.models.hybrid import ControlSignal, EventFunction, IntegratorSettings, Phase, integrate_phase
from slip_sim.params import Validated, param

SECTION_NAMES = ("speed_mps", "velocity_angle_deg", "trunk_angle_deg", "trunk_rate_deg_s")
SECTION_IN_DEGREES = (False, True, True, True)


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


def leg_geometry(y: Vector, foot_x: float, r0: float) -> tuple[float, float, float, float, float, float]:
    """(l, l_dot, cos theta, sin theta, theta_dot, hip height) of the stance leg."""
    sa, ca = math.sin(y[2]), math.cos(y[2])
    xh = y[0] - r0 * sa
    yh = y[1] - r0 * ca
    xh_dot = y[3] - r0 * y[5] * ca
    yh_dot = y[4] + r0 * y[5] * sa
    ahead = foot_x - xh
    l = math.hypot(ahead, yh)
    l_dot = (-ahead * xh_dot + yh * yh_dot) / l
    theta_dot = (ahead * yh_dot + yh * xh_dot) / (l * l)
    return l, l_dot, ahead / l, yh / l, theta_dot, yh


def stance_rhs(y: Vector, torque: float, foot_x: float, p: TrunkSlipParameters) -> Vector:
    """Stance right-hand side including the hip-work integrand (power = -tau phi_dot)."""
    l, l_dot, cth, sth, theta_dot, _ = leg_geometry(y, foot_x, p.hip_to_com)
    f_r = p.stiffness * (p.leg_length - l) - p.damping * l_dot
    f_tau = torque / l
    fx = -f_r * cth + f_tau * sth
    fy = f_r * sth + f_tau * cth
    r0 = p.hip_to_com
    alpha_dd = (-torque + fy * r0 * math.sin(y[2]) - fx * r0 * math.cos(y[2])) / p.inertia
    power = torque * (theta_dot - y[5])
    return np.array([y[3], y[4], y[5], fx / p.mass, fy / p.mass - p.gravity, alpha_dd, power])


def vertical_ground_force(y: Vector, torque: float, foot_x: float, p: TrunkSlipParameters) -> float:
    l, l_dot, cth, sth, _, _ = leg_geometry(y, foot_x, p.hip_to_com)
    f_r = p.stiffness * (p.leg_length - l) - p.damping * l_dot
    return f_r * sth + (torque / l) * cth


def stance_observation(y: Vector, foot_x: float, r0: float) -> StanceObservation:
    """Trunk angle/rate and the proprioceptive angle phi = alpha - theta + 90 deg and its rate."""
    _l, _, cth, sth, theta_dot, _ = leg_geometry(y, foot_x, r0)
    theta = math.atan2(sth, cth)
    return StanceObservation(float(y[2]), float(y[5]), float(y[2] - theta + 0.5 * math.pi), float(y[5] - theta_dot))


def flight_rhs(y: Vector, g: float) -> Vector:
    return np.array([y[3], y[4], y[5], 0.0, -g, 0.0, 0.0])


def mechanical_energy(y: Vector, p: TrunkSlipParameters, foot_x: float | None) -> float:
    """Kinetic + potential (+ spring in stance) energy, J."""
    energy = 0.5 * p.mass * (y[3] ** 2 + y[4] ** 2) + 0.5 * p.inertia * y[5] ** 2 + p.mass * p.gravity * y[1]
    if foot_x is not None:
        l = leg_geometry(y, foot_x, p.hip_to_com)[0]
        energy += 0.5 * p.stiffness * (p.leg_length - l) ** 2
    return float(energy)


class TrunkSlip:
    """The Trunk-SLIP stride map (touchdown to touchdown) under a :class:`TrunkSlipController`."""

    section_names = SECTION_NAMES
    section_in_degrees = SECTION_IN_DEGREES

    def __init__(
        self, params: TrunkSlipParameters, controller: TrunkSlipController, settings: IntegratorSettings | None = None
    ) -> None:
        self.params = params
        self.controller = controller
        self.settings = settings or IntegratorSettings(step=2e-4, max_phase_time=5.0)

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
        xh, yh = -p.leg_length * math.cos(beta), p.leg_length * math.sin(beta)
        x = xh + p.hip_to_com * math.sin(alpha)
        y = yh + p.hip_to_com * math.cos(alpha)
        return np.array([x, y, alpha, v * math.cos(delta), -v * math.sin(delta), alpha_dot, 0.0]), beta

    @staticmethod
    def section_of(y: Vector) -> Vector:
        """The section state ``[v, delta, alpha, alpha_dot]`` of a touchdown state."""
        return np.array([math.hypot(y[3], y[4]), math.atan2(-y[4], y[3]), y[2], y[5]])

    def hip_height(self, y: Vector) -> float:
        return float(y[1] - self.params.hip_to_com * math.cos(y[2]))

    def stance_phase(self, foot_x: float) -> Phase:
        """Stance on the foot at ``(foot_x, 0)``; the command ``u[0]`` is the hip torque."""
        p, hip_height = self.params, self.hip_height
        return Phase(
            "stance",
            lambda t, y, u: stance_rhs(y, u[0], foot_x, p),
            (
                EventFunction("liftoff", lambda t, y, u: vertical_ground_force(y, u[0], foot_x, p)),
                EventFunction("hip_on_ground", lambda t, y, u: hip_height(y) - 0.05 * p.leg_length),
                EventFunction("trunk_limit", lambda t, y, u: 0.5 * math.pi - abs(y[2])),
            ),
        )

    def flight_phase(self, landing_angle: float | None = None) -> Phase:
        """Ballistic flight with the leg at ``landing_angle`` (default: the controller's leg reset, a
        function of the trunk angle); touchdown when the hip height is ``l0 sin(landing angle)``."""
        p, ctrl, hip_height = self.params, self.controller, self.hip_height

        def touchdown_value(t: float, y: Vector, u: Vector) -> float:
            beta = ctrl.landing_angle(float(y[2])) if landing_angle is None else landing_angle
            return hip_height(y) - p.leg_length * math.sin(beta)

        return Phase(
            "flight",
            lambda t, y, u: flight_rhs(y, p.gravity),
            (
                EventFunction("touchdown", touchdown_value),
                EventFunction("hip_on_ground", lambda t, y, u: hip_height(y)),
                EventFunction("trunk_limit", lambda t, y, u: 0.5 * math.pi - abs(y[2])),
            ),
        )

    def stride(self, section: Vector, trajectory: Trajectory | None = None) -> StrideResult:
        p, ctrl, settings = self.params, self.controller, self.settings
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
        td = integrate_phase(self.flight_phase(), lo.t, lo.y, zero, settings, trajectory)
        if td.event != "touchdown":
            events.append(GaitEvent("fall", td.t, td.y[:6], reason=td.event))
            return StrideResult(nan, True, f"flight ended by {td.event}", td.t, math.nan, float(td.y[6]), events)
        y1 = td.y
        events.append(GaitEvent("touchdown", td.t, y1[:6].copy()))
        return StrideResult(self.section_of(y1), False, "", td.t, float(y1[0] - y0[0]), float(y1[6]), events)
