"""Actuated-SLIP (Hip-SLIP), thesis chapters 2-3, dimensionless (m = g = l0 = 1).

A point mass on a massless damped spring leg with a constant hip torque in stance.

State ``y = [x, y, x_dot, y_dot]`` of the body (centre of mass). The foot is at ``(x_f, 0)``.
Leg angle ``phi`` is measured at the foot from the ground ahead of the body: the foot-to-body vector
is ``l (-cos phi, sin phi)``, so ``phi = beta`` at touchdown and ``phi`` grows as the body vaults.

Stance (eqs 2.2-2.3, as printed)::

    x'' = -F_l cos(phi) + F_tau sin(phi)
    y'' =  F_l sin(phi) + F_tau cos(phi) - 1
    F_l = k_rel (1 - l) - 2 zeta sqrt(k_rel) l'        F_tau = tau / l

Liftoff when the vertical ground force ``F_l sin(phi) + F_tau cos(phi)`` reaches zero (conventions.md).
Flight is ballistic; touchdown when ``y = sin(beta)`` while descending.
Section (return map) state at touchdown: ``[v, delta]``, speed and velocity angle (rad, positive down).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from slip_sim.models.common import GaitEvent, StrideResult, Trajectory, Vector
from slip_sim.models.hybrid import (
    ControlSignal,
    EventFunction,
    IntegratorSettings,
    Phase,
    integrate_phase,
)
from slip_sim.params import Validated, param

SECTION_NAMES = ("speed", "velocity_angle_rad")


@dataclass(frozen=True)
class ActuatedSlipParameters(Validated):
    """Dimensionless actuated-SLIP parameters (thesis section 2.2.2)."""

    relative_stiffness: float = param(
        "relative_stiffness", 11.224, low=0.0, high=1e4, doc="k_rel = k l0 / (m g)"
    )
    landing_angle: float = param(
        "landing_angle_deg", math.radians(65.0), unit="deg", low=0.0, high=90.0, degrees=True,
        doc="beta, leg angle from the ground at touchdown",
    )
    hip_torque: float = param(
        "hip_torque", 0.2236, low=-10.0, high=10.0, low_inclusive=True, high_inclusive=True,
        doc="tau~ = tau / (m g l0), constant in stance",
    )
    damping_ratio: float = param(
        "damping_ratio", 0.5923, low=0.0, high=100.0, low_inclusive=True, high_inclusive=True,
        doc="zeta = c / (2 sqrt(k m))",
    )

    @property
    def damping(self) -> float:
        """Dimensionless leg damping 2 zeta sqrt(k_rel)."""
        return 2.0 * self.damping_ratio * math.sqrt(self.relative_stiffness)


def stance_rhs(y: Vector, torque: float, foot_x: float, k: float, c: float) -> Vector:
    """Stance right-hand side (plain function of arrays and floats)."""
    dx = y[0] - foot_x
    l = math.hypot(dx, y[1])
    l_dot = (dx * y[2] + y[1] * y[3]) / l
    cos_phi = -dx / l
    sin_phi = y[1] / l
    f_leg = k * (1.0 - l) - c * l_dot
    f_tau = torque / l
    return np.array(
        [y[2], y[3], -f_leg * cos_phi + f_tau * sin_phi, f_leg * sin_phi + f_tau * cos_phi - 1.0]
    )


def vertical_ground_force(y: Vector, torque: float, foot_x: float, k: float, c: float) -> float:
    """F_l sin(phi) + F_tau cos(phi): the liftoff function."""
    dx = y[0] - foot_x
    l = math.hypot(dx, y[1])
    l_dot = (dx * y[2] + y[1] * y[3]) / l
    f_leg = k * (1.0 - l) - c * l_dot
    return f_leg * y[1] / l + (torque / l) * (-dx / l)


def leg_angle(y: Vector, foot_x: float) -> float:
    """phi: angle at the foot from the ground ahead of the body (rad)."""
    return math.atan2(y[1], foot_x - y[0])


def flight_rhs(y: Vector) -> Vector:
    return np.array([y[2], y[3], 0.0, -1.0])


def mechanical_energy(y: Vector, k: float, foot_x: float | None) -> float:
    """Kinetic + gravitational + (in stance) spring energy."""
    energy = 0.5 * (y[2] ** 2 + y[3] ** 2) + y[1]
    if foot_x is not None:
        l = math.hypot(y[0] - foot_x, y[1])
        energy += 0.5 * k * (1.0 - l) ** 2
    return float(energy)


class ActuatedSlip:
    """The actuated-SLIP stride map with a stance-torque law.

    ``law`` is any object with ``stance_torque() -> float`` (see
    :class:`slip_control.laws.actuated_slip.ConstantStanceTorque`).
    """

    section_names = SECTION_NAMES
    section_in_degrees = (False, False)

    def __init__(self, params: ActuatedSlipParameters, law: object, settings: IntegratorSettings | None = None) -> None:
        self.params = params
        self.law = law
        self.settings = settings or IntegratorSettings(step=1e-3, max_phase_time=20.0)

    @property
    def weight(self) -> float:
        """Body weight used to make the cost of transport dimensionless."""
        return 1.0

    def initial_state(self, section: Vector, landing_angle: float | None = None) -> Vector:
        """Body state at touchdown (foot at the origin) from ``[v, delta]``, the leg at ``landing_angle``
        (default: the parameters' beta)."""
        v, delta = float(section[0]), float(section[1])
        beta = self.params.landing_angle if landing_angle is None else landing_angle
        return np.array([-math.cos(beta), math.sin(beta), v * math.cos(delta), -v * math.sin(delta)])

    @staticmethod
    def section_of(y: Vector) -> Vector:
        """The section state ``[v, delta]`` of a touchdown state."""
        return np.array([math.hypot(y[2], y[3]), math.atan2(-y[3], y[2])])

    def stance_phase(self, foot_x: float) -> Phase:
        """Stance on the foot at ``(foot_x, 0)``; the command ``u[0]`` is the hip torque."""
        k, c = self.params.relative_stiffness, self.params.damping
        return Phase(
            "stance",
            lambda t, y, u: stance_rhs(y, u[0], foot_x, k, c),
            (
                EventFunction("liftoff", lambda t, y, u: vertical_ground_force(y, u[0], foot_x, k, c)),
                EventFunction("fall", lambda t, y, u: y[1] - 1e-3),
                EventFunction("fall", lambda t, y, u: math.pi - 1e-3 - leg_angle(y, foot_x)),
            ),
        )

    def flight_phase(self, landing_angle: float | None = None) -> Phase:
        """Ballistic flight; touchdown when ``y = sin(landing_angle)`` (default: the parameters' beta)."""
        beta = self.params.landing_angle if landing_angle is None else landing_angle
        return Phase(
            "flight",
            lambda t, y, u: flight_rhs(y),
            (
                EventFunction("touchdown", lambda t, y, u: y[1] - math.sin(beta)),
                EventFunction("fall", lambda t, y, u: y[1]),
            ),
        )

    def stride(self, section: Vector, trajectory: Trajectory | None = None) -> StrideResult:
        """Touchdown to next touchdown."""
        beta = self.params.landing_angle
        y0 = self.initial_state(section)
        foot_x = 0.0
        law = self.law
        nan = np.full(2, np.nan)
        events: list[GaitEvent] = [GaitEvent("touchdown", 0.0, y0.copy())]

        def stance_command(t: float, y: Vector) -> Vector:
            return np.array([law.stance_torque()])  # type: ignore[attr-defined]

        stance = self.stance_phase(foot_x)
        control = ControlSignal(stance_command, self.settings.control_mode, self.settings.control_period)
        if trajectory is not None:
            trajectory.set_phase("stance")
        result = integrate_phase(stance, 0.0, y0, control, self.settings, trajectory)
        if result.event != "liftoff":
            events.append(GaitEvent("fall", result.t, result.y, reason=f"stance ended by {result.event}"))
            return StrideResult(nan, True, f"stance ended by {result.event}", result.t, math.nan, math.nan, events)
        swept = leg_angle(result.y, foot_x) - beta
        work = float(result.command[0]) * swept
        events.append(GaitEvent("liftoff", result.t, result.y.copy()))
        flight = self.flight_phase()
        zero = ControlSignal(lambda t, y: np.zeros(1), self.settings.control_mode, self.settings.control_period)
        if trajectory is not None:
            trajectory.set_phase("flight")
        landing = integrate_phase(flight, result.t, result.y, zero, self.settings, trajectory)
        if landing.event != "touchdown":
            events.append(GaitEvent("fall", landing.t, landing.y, reason=f"flight ended by {landing.event}"))
            return StrideResult(nan, True, f"flight ended by {landing.event}", landing.t, math.nan, work, events)
        y1 = landing.y
        events.append(GaitEvent("touchdown", landing.t, y1.copy()))
        length = float(y1[0] - y0[0])
        return StrideResult(self.section_of(y1), False, "", landing.t, length, work, events)
