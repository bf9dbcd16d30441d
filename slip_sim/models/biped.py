"""Extended Trunk-SLIP biped, thesis chapter 5 (eqs 5.1-5.23), SI units.

A rigid trunk and two rigid thighs joined at the hip, each thigh ending in a massless damped spring
shank. Generalized coordinates ``q = [x, y, alpha, phi_l, phi_r]``: the hip at ``(x, y)``; the trunk
angle ``alpha`` clockwise from vertical (leaning forward positive), trunk CoM at
``hip + r0 (sin alpha, cos alpha)``; the leg angles ``phi`` counter-clockwise from +x, thigh CoM at
``hip - r_l (cos phi, sin phi)``, foot at ``hip - l (cos phi, sin phi)`` (``phi > 90 deg``: foot ahead).
State ``[q, q_dot]`` (10); inside the integrator two more entries accumulate the hip work and the
damper dissipation (the trajectory and events see the 10-state).

Dynamics (TMT, 5.1-5.4): ``M(q) q_dd = Q``, ``M = T^T diag(m_b, m_b, I_b, m_l, m_l, I_l, m_l, m_l, I_l) T``
with the trunk-above-hip Jacobian (docs/conventions.md). ``Q``: gravity, the convective terms
``-T^T M D``, the hip torques and (stance) the spring force ``f_s = k (l0 - l) - c l_dot`` along
``(cos phi_i, sin phi_i)`` at the hip. Stance on leg i adds the constraint 5.7
``M q_dd = Q + J_i^T f_i``, ``J_i q_dd + C_i = 0`` (J of 5.9/5.15 in q order, C = J_dot q_dot = 5.10).
The 5x5 solves use the block structure of M (x, y coupled to the three angles, the angles not to
each other) and are written out by hand.

Hip torques: the model input ``u = [u_l, u_r]`` is the torque the trunk applies to thigh i about +y
(REP-103, clockwise in an x-right/z-up picture): ``Q_alpha = -(u_l + u_r)``, ``Q_phi_i = -u_i``. The
hip power is ``sum_i u_i (-phi_i_dot - alpha_dot)`` (torque times the thigh's clockwise rate
relative to the trunk), so ``dE/dt = hip power - c l_dot^2``.

Events: touchdown of the swing leg only, in flight, when ``y - l0 sin(phi_swing)`` minus the ground
height under the swing foot (:mod:`slip_sim.models.terrain`; 0 on flat ground) crosses zero downward,
with the plastic impact ``q_dot+ = q_dot- + M^-1 J^T lambda``, ``J q_dot+ = 0``; liftoff when
``f_s sin(phi) - f_i cos(phi)`` (vertical ground force, 5.23) crosses zero downward. Falls: hip below
0.3 l0 above the ground (the stance foot's in stance, under the hip in flight), |alpha| > 90 deg, a
leg angle outside (0, 180) deg, or a phase timeout.

Stride: left touchdown (post-impact) -> left stance -> flight -> right touchdown -> right stance ->
flight -> left touchdown. Section ``P = [v, delta, phi_l, phi_r, phi_r_dot, alpha, alpha_dot]``
(radians) just after the left-touchdown impact, ``v`` the hip speed, ``delta = atan2(-y_dot, x_dot)``,
followed by the controller memory (``LayeredController.memory()``) when an event or stride layer is on.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from slip_sim.models.common import GaitEvent, Norm, State, StrideResult, Trajectory, Vector, as_state
from slip_sim.models.hybrid import ControlSignal, IntegratorSettings, Phase, event_phase, integrate_phase
from slip_sim.models.terrain import FLAT, TRIP_REASON, ground_height, tripped
from slip_sim.shared.params import Validated, param
from slip_sim.shared.signals import LEFT, RIGHT, BipedControl, BipedObservation, Observation

SECTION_NAMES = (
    "speed_mps",
    "velocity_angle_deg",
    "left_leg_angle_deg",
    "right_leg_angle_deg",
    "right_leg_rate_deg_s",
    "trunk_angle_deg",
    "trunk_rate_deg_s",
)
SECTION_IN_DEGREES = (False, True, True, True, True, True, True)
MEMORY_SECTION = {"landing_angle": ("landing_angle_deg", True), "speed_integral": ("speed_integral_mps", False)}

# LEFT, RIGHT (3, 4): the index of phi_l, phi_r in q, and the law's stance-leg codes (0: flight)
LEG_INDEX = {"left": LEFT, "right": RIGHT}
OTHER = {"left": "right", "right": "left"}
FALL_EVENTS = (
    "hip too low",
    "trunk beyond 90 deg",
    "trunk beyond 90 deg",
    "left leg angle out of range",
    "left leg angle out of range",
    "right leg angle out of range",
    "right leg angle out of range",
)

Constants = tuple[float, float, float, float, float, float, float, float, float, float]


# Declared like the other models' parameters (trunk_slip.py, actuated_slip.py): one validated `param`
# per physical constant, each model its own table (its symbols, units and ranges).
@dataclass(frozen=True)
class BipedParameters(Validated):
    """Physical parameters, Table 5.1 (stiffness 22 kN/m by default, see docs/conventions.md)."""

    gravity: float = param("gravity", 9.81, unit="m/s^2", low=0.0, high=100.0, doc="g")
    body_mass: float = param("body_mass", 55.0, unit="kg", low=0.0, high=1e5, doc="m_b, trunk mass")
    leg_mass: float = param("leg_mass", 10.0, unit="kg", low=0.0, high=1e5, doc="m_l, thigh mass")
    body_inertia: float = param("body_inertia", 5.0, unit="kg m^2", low=0.0, high=1e5, doc="I_b")
    leg_inertia: float = param("leg_inertia", 1.0, unit="kg m^2", low=0.0, high=1e5, doc="I_l")
    leg_length: float = param("leg_length", 0.9, unit="m", low=0.0, high=100.0, doc="l_0, leg rest length")
    hip_to_body_com: float = param(
        "hip_to_body_com", 0.2, unit="m", low=0.0, high=10.0, low_inclusive=True, doc="r_0, hip to trunk CoM"
    )
    hip_to_leg_com: float = param(
        "hip_to_leg_com", 0.25, unit="m", low=0.0, high=10.0, low_inclusive=True, doc="r_l, hip to thigh CoM"
    )
    stiffness: float = param("stiffness", 22000.0, unit="N/m", low=0.0, high=1e8, doc="k, shank stiffness")
    damping: float = param(
        "damping", 100.0, unit="N s/m", low=0.0, high=1e6, low_inclusive=True, doc="c, shank damping"
    )

    def constants(self) -> Constants:
        """(g, m_b, m_l, I_b, I_l, l0, r0, r_l, k, c): what the plain functions take."""
        return (
            self.gravity, self.body_mass, self.leg_mass, self.body_inertia, self.leg_inertia,
            self.leg_length, self.hip_to_body_com, self.hip_to_leg_com, self.stiffness, self.damping,
        )


# ------------------------------------------------------------------------------------------------
# the model as scalar functions (tuples of floats; the fast engine compiles them)
# ------------------------------------------------------------------------------------------------


def mass_matrix(q: State | Vector, p: Constants) -> Vector:
    """M(q) = T^T M_9 T (5x5), q order [x, y, alpha, phi_l, phi_r]."""
    _, mb, ml, ib, il, _, r0, rl, _, _ = p
    a, pl, pr = float(q[2]), float(q[3]), float(q[4])
    mt = mb + 2.0 * ml
    m = np.zeros((5, 5))
    m[0, 0] = m[1, 1] = mt
    m[0, 2] = m[2, 0] = mb * r0 * math.cos(a)
    m[1, 2] = m[2, 1] = -mb * r0 * math.sin(a)
    m[2, 2] = mb * r0 * r0 + ib
    for i, phi in ((LEFT, pl), (RIGHT, pr)):
        m[0, i] = m[i, 0] = ml * rl * math.sin(phi)
        m[1, i] = m[i, 1] = -ml * rl * math.cos(phi)
        m[i, i] = ml * rl * rl + il
    return m


def contact_jacobian(state: State | Vector, leg: int, foot_x: float, foot_y: float) -> Vector:
    """J_i of 5.9/5.15 in q order for the foot of leg ``leg`` (LEFT, RIGHT) at (foot_x, foot_y):
    [sin phi, -cos phi, 0, (y - y_f) sin phi + (x - x_f) cos phi (at phi_i), 0]."""
    phi = float(state[leg])
    jac = np.zeros(5)
    jac[0] = math.sin(phi)
    jac[1] = -math.cos(phi)
    jac[leg] = (float(state[1]) - foot_y) * math.sin(phi) + (float(state[0]) - foot_x) * math.cos(phi)
    return jac


def dynamics(
    y: State, u_l: float, u_r: float, stance: int, foot_x: float, foot_y: float, p: Constants
) -> tuple[float, float, float, float, float, float, float, float]:
    """(x_dd, y_dd, alpha_dd, phi_l_dd, phi_r_dd, f_s, f_i, l_dot).

    ``stance``: 0 in flight, LEFT or RIGHT = index of the stance leg angle, its foot at (foot_x,
    foot_y). In flight f_s, f_i and l_dot are 0.
    """
    g, mb, ml, ib, il, l0, r0, rl, k, c = p
    x, yy, a, pl, pr, xd, yd, ad, pld, prd = y[:10]
    sa, ca = math.sin(a), math.cos(a)
    spl, cpl = math.sin(pl), math.cos(pl)
    spr, cpr = math.sin(pr), math.cos(pr)
    mt = mb + 2.0 * ml
    # M = [[mt I2, B], [B^T, diag(da, dl, dl)]]
    bax, bay = mb * r0 * ca, -mb * r0 * sa
    mlrl = ml * rl
    blx, bly = mlrl * spl, -mlrl * cpl
    brx, bry = mlrl * spr, -mlrl * cpr
    da = mb * r0 * r0 + ib
    dl = ml * rl * rl + il
    s11 = mt - bax * bax / da - (blx * blx + brx * brx) / dl
    s12 = -bax * bay / da - (blx * bly + brx * bry) / dl
    s22 = mt - bay * bay / da - (bly * bly + bry * bry) / dl
    det = s11 * s22 - s12 * s12
    # generalized forces: gravity, convective -T^T M D, hip torques
    qx = mb * r0 * sa * ad * ad - mlrl * (cpl * pld * pld + cpr * prd * prd)
    qy = -mt * g + mb * r0 * ca * ad * ad - mlrl * (spl * pld * pld + spr * prd * prd)
    qa = mb * g * r0 * sa - (u_l + u_r)
    ql = mlrl * g * cpl - u_l
    qr = mlrl * g * cpr - u_r
    fs = 0.0
    ld = 0.0
    sp, cp, pd, dx, dy = 0.0, 0.0, 0.0, 0.0, 0.0
    if stance != 0:
        if stance == LEFT:
            sp, cp, pd = spl, cpl, pld
        else:
            sp, cp, pd = spr, cpr, prd
        dx = x - foot_x
        dy = yy - foot_y
        l = math.sqrt(dx * dx + dy * dy)
        ld = (dx * xd + dy * yd) / l
        fs = k * (l0 - l) - c * ld
        qx += fs * cp
        qy += fs * sp
    # solve M z = Q
    rx = qx - bax * qa / da - (blx * ql + brx * qr) / dl
    ry = qy - bay * qa / da - (bly * ql + bry * qr) / dl
    zx = (s22 * rx - s12 * ry) / det
    zy = (s11 * ry - s12 * rx) / det
    za = (qa - bax * zx - bay * zy) / da
    zl = (ql - blx * zx - bly * zy) / dl
    zr = (qr - brx * zx - bry * zy) / dl
    if stance == 0:
        return zx, zy, za, zl, zr, 0.0, 0.0, 0.0
    # constraint: J = [sp, -cp, 0, L (at the stance slot), 0]; C = J_dot q_dot (5.10)
    lever = dy * sp + dx * cp
    cc = 2.0 * pd * (xd * cp + yd * sp) + pd * pd * (dy * cp - dx * sp)
    # solve M w = J^T
    wl_r = lever if stance == LEFT else 0.0
    wr_r = lever if stance == RIGHT else 0.0
    rx = sp - (blx * wl_r + brx * wr_r) / dl
    ry = -cp - (bly * wl_r + bry * wr_r) / dl
    wx = (s22 * rx - s12 * ry) / det
    wy = (s11 * ry - s12 * rx) / det
    wa = (-bax * wx - bay * wy) / da
    wl = (wl_r - blx * wx - bly * wy) / dl
    wr = (wr_r - brx * wx - bry * wy) / dl
    if stance == LEFT:
        jz = sp * zx - cp * zy + lever * zl
        jw = sp * wx - cp * wy + lever * wl
    else:
        jz = sp * zx - cp * zy + lever * zr
        jw = sp * wx - cp * wy + lever * wr
    f = -(cc + jz) / jw
    return zx + f * wx, zy + f * wy, za + f * wa, zl + f * wl, zr + f * wr, fs, f, ld


def derivatives(
    y: State, u_l: float, u_r: float, stance: int, foot_x: float, foot_y: float, p: Constants
) -> tuple[State, float]:
    """The 12-state [q, q_dot, hip work, damper dissipation]: its derivative, and (stance) the vertical
    ground force f_s sin(phi_i) - f_i cos(phi_i), the liftoff function (5.23; 0 in flight)."""
    xdd, ydd, add, pldd, prdd, fs, f, ld = dynamics(y, u_l, u_r, stance, foot_x, foot_y, p)
    xd, yd, ad, pld, prd = y[5], y[6], y[7], y[8], y[9]
    power = -u_l * (ad + pld) - u_r * (ad + prd)
    derivative = (xd, yd, ad, pld, prd, xdd, ydd, add, pldd, prdd, power, p[9] * ld * ld)
    if stance == 0:
        return derivative, 0.0
    phi = y[stance]
    return derivative, fs * math.sin(phi) - f * math.cos(phi)


def observation(y: State) -> Observation:
    """What the real-time layer measures of ``y``: (alpha, alpha_dot, phi_l, phi_l_dot, phi_r,
    phi_r_dot, x_dot)."""
    return y[2], y[7], y[3], y[8], y[4], y[9], y[5]


def touchdown_height(y: State, swing: int, l0: float, terrain: Vector) -> float:
    """y - l0 sin(phi_swing) - h(foot): the swing foot's height above the ground under it, the
    touchdown function of a flight."""
    return y[1] - l0 * math.sin(y[swing]) - ground_height(foot_position(y, swing, l0), terrain)


def fall_margins(y: State, floor: float, ground: float) -> tuple[float, float, float, float, float, float, float]:
    """The FALL_EVENTS functions, all > 0 while running: the hip ``floor`` above ``ground``, |alpha| <
    90 deg, both leg angles in (0, 180) deg."""
    half = 0.5 * math.pi
    return y[1] - floor - ground, half - y[2], y[2] + half, y[3], math.pi - y[3], y[4], math.pi - y[4]


def foot_position(y: State, leg: int, l0: float) -> float:
    """x of the foot of leg ``leg`` (LEFT, RIGHT) at full length: x - l0 cos(phi_i)."""
    return y[0] - l0 * math.cos(y[leg])


def impact_rates(
    y: State, leg: int, foot_x: float, foot_y: float, p: Constants
) -> tuple[float, float, float, float, float]:
    """Plastic touchdown of leg ``leg`` (LEFT, RIGHT) at (foot_x, foot_y): q_dot+ = q_dot- + M^-1 J^T
    lambda with J q_dot+ = 0 (LAPACK's solve on M)."""
    jac = contact_jacobian(y, leg, foot_x, foot_y)
    w = np.linalg.solve(mass_matrix(y, p), jac)
    qd = np.array([y[5], y[6], y[7], y[8], y[9]])
    lam = -np.dot(jac, qd) / np.dot(jac, w)
    return y[5] + lam * w[0], y[6] + lam * w[1], y[7] + lam * w[2], y[8] + lam * w[3], y[9] + lam * w[4]


def touchdown_state(section: State, l0: float) -> State:
    """The 10-state just after a left touchdown (x = 0, y = l0 sin phi_l) from the first 7 entries of P."""
    v, delta, pl, pr, prd, a, ad = section[:7]
    xd, yd = v * math.cos(delta), -v * math.sin(delta)
    pld = -(xd * math.sin(pl) - yd * math.cos(pl)) / l0  # J q_dot = 0 (5.22)
    return 0.0, l0 * math.sin(pl), a, pl, pr, xd, yd, ad, pld, prd


def section_values(state: State, norm: Norm = math.hypot) -> tuple[float, float, float, float, float, float, float]:
    """The 7 physical entries of P from a (post-impact, left-stance) state."""
    xd, yd = state[5], state[6]
    return norm(xd, yd), math.atan2(-yd, xd), state[3], state[4], state[9], state[2], state[7]


# ------------------------------------------------------------------------------------------------
# the same on state vectors
# ------------------------------------------------------------------------------------------------


def constraint_jacobian(state: Vector, leg: str, foot_x: float, foot_y: float = 0.0) -> Vector:
    """J_i of 5.9/5.15 in q order for the foot of ``leg`` at (foot_x, foot_y)."""
    return contact_jacobian(state, LEG_INDEX[leg], foot_x, foot_y)


def rhs(y: Vector, u_l: float, u_r: float, stance: int, foot_x: float, p: Constants, foot_y: float = 0.0) -> Vector:
    """Right-hand side of the 12-state [q, q_dot, hip work, damper dissipation]."""
    return np.array(derivatives(as_state(y), u_l, u_r, stance, foot_x, foot_y, p)[0])


def vertical_ground_force(
    y: Vector, u_l: float, u_r: float, stance: int, foot_x: float, p: Constants, foot_y: float = 0.0
) -> float:
    """f_s sin(phi_i) - f_i cos(phi_i): the liftoff function (5.23)."""
    return derivatives(as_state(y), u_l, u_r, stance, foot_x, foot_y, p)[1]


def hip_power(state: Vector, command: Vector) -> float:
    """sum_i u_i (-phi_i_dot - alpha_dot): power the hip actuators put into the system (W)."""
    ad = float(state[7])
    return float(-command[0] * (ad + state[8]) - command[1] * (ad + state[9]))


def leg_length(state: Vector, leg: str, foot_x: float | None = None, foot_y: float = 0.0) -> float:
    """|hip - foot| of a stance leg, its foot at (foot_x, foot_y) (on the ground at foot_y on the leg
    line when foot_x is None)."""
    if foot_x is None:
        return (float(state[1]) - foot_y) / math.sin(float(state[LEG_INDEX[leg]]))
    return math.hypot(float(state[0]) - foot_x, float(state[1]) - foot_y)


def mechanical_energy(
    state: Vector, stance_leg: str | None, p: Constants, foot_x: float | None = None, foot_y: float = 0.0
) -> float:
    """Kinetic + gravitational (+ spring of the stance leg) energy (J)."""
    g, mb, ml, _, _, l0, r0, rl, k, _ = p
    q = np.asarray(state[:5], dtype=float)
    qd = np.asarray(state[5:10], dtype=float)
    kinetic = 0.5 * float(qd @ mass_matrix(q, p) @ qd)
    yy = float(state[1])
    potential = g * (mb * (yy + r0 * math.cos(q[2])) + ml * (2.0 * yy - rl * math.sin(q[3]) - rl * math.sin(q[4])))
    if stance_leg is not None:
        l = leg_length(state, stance_leg, foot_x, foot_y)
        potential += 0.5 * k * (l0 - l) ** 2
    return kinetic + potential


def impact(state: Vector, leg: str, p: Constants, foot_x: float | None = None, foot_y: float = 0.0) -> Vector:
    """Plastic touchdown of ``leg`` on the ground at ``foot_y``: q_dot+ = q_dot- + M^-1 J^T lambda with
    J q_dot+ = 0 (the foot at full leg length along the leg when foot_x is None)."""
    y = as_state(state[:10])
    if foot_x is None:
        foot_x = foot_position(y, LEG_INDEX[leg], p[5])
    return np.array(y[:5] + impact_rates(y, LEG_INDEX[leg], foot_x, foot_y, p))


def touchdown_impulse(pre: Vector, post: Vector, leg: str, p: Constants, foot_x: float,
                      foot_y: float = 0.0) -> tuple[float, float]:
    """The ground's impulse on the foot of ``leg`` at (foot_x, foot_y) in the plastic touchdown from the
    state ``pre`` to ``post`` (x, y; N s, + forward, + up): ``M (q_dot+ - q_dot-) = J^T lambda`` gives the
    constraint's impulse ``lambda``, which acts on the foot along ``(sin phi, -cos phi)``, across the leg (the
    massless spring leaves the axial direction free). On flat ground its y is the normal impulse: negative,
    the ground would have to pull the foot (docs/conventions.md, the impact's feasibility)."""
    q = as_state(pre[:10])
    index = LEG_INDEX[leg]
    jac = contact_jacobian(q, index, foot_x, foot_y)
    generalized = mass_matrix(q, p) @ (np.asarray(post[5:10], dtype=float) - np.asarray(pre[5:10], dtype=float))
    lam = float(jac @ generalized) / float(jac @ jac)
    phi = float(q[index])
    return lam * math.sin(phi), -lam * math.cos(phi)


# conserved quantities of the impact (5.18-5.21 as corrected in docs/conventions.md) --------------------


def swing_thigh_momentum(state: Vector, swing_leg: str, p: Constants) -> float:
    """5.18: angular momentum of the swing thigh about the hip (counter-clockwise), kg m^2/s."""
    _, _, ml, _, il, _, _, rl, _, _ = p
    i = LEG_INDEX[swing_leg]
    phi, phid = float(state[i]), float(state[i + 5])
    xd, yd = float(state[5]), float(state[6])
    return ml * rl * xd * math.sin(phi) - ml * rl * yd * math.cos(phi) + (ml * rl * rl + il) * phid


def trunk_momentum(state: Vector, p: Constants) -> float:
    """5.19: angular momentum of the trunk about the hip (counter-clockwise), kg m^2/s."""
    _, mb, _, ib, _, _, r0, _, _, _ = p
    a, ad = float(state[2]), float(state[7])
    xd, yd = float(state[5]), float(state[6])
    return -mb * r0 * xd * math.cos(a) + mb * r0 * yd * math.sin(a) - (mb * r0 * r0 + ib) * ad


def contact_angular_momentum(state: Vector, foot_x: float, p: Constants, foot_y: float = 0.0) -> float:
    """5.20: whole-body angular momentum about the contact point (foot_x, foot_y), counter-clockwise."""
    _, mb, ml, ib, il, _, r0, rl, _, _ = p
    x, yy, a, pl, pr, xd, yd, ad, pld, prd = (float(v) for v in state[:10])
    bodies = (
        (mb, ib, x + r0 * math.sin(a), yy + r0 * math.cos(a), xd + r0 * math.cos(a) * ad,
         yd - r0 * math.sin(a) * ad, -ad),
        (ml, il, x - rl * math.cos(pl), yy - rl * math.sin(pl), xd + rl * math.sin(pl) * pld,
         yd - rl * math.cos(pl) * pld, pld),
        (ml, il, x - rl * math.cos(pr), yy - rl * math.sin(pr), xd + rl * math.sin(pr) * prd,
         yd - rl * math.cos(pr) * prd, prd),
    )
    total = 0.0
    for m, inertia, px, py, vx, vy, omega in bodies:
        total += m * ((px - foot_x) * vy - (py - foot_y) * vx) + inertia * omega
    return total


def hip_joint_angle(leg_angle: float, trunk_angle: float) -> float:
    """q = pi/2 - phi - alpha: the thigh from the trunk axis (+ = leg back), the hip encoder's angle. The
    relation is its own inverse: ``hip_joint_angle(q, alpha)`` is phi (and the same for the rates, with
    the pi/2 dropped)."""
    return 0.5 * math.pi - leg_angle - trunk_angle


def body_horizontal_momentum(a: float, ad: float, pl: float, pld: float, pr: float, prd: float,
                             p: Constants) -> float:
    """The trunk's and thighs' horizontal momentum relative to the hip (kg m/s): the whole body's is
    ``(m_b + 2 m_l) x_dot`` plus this."""
    _, mb, ml, _, _, _, r0, rl, _, _ = p
    return mb * r0 * math.cos(a) * ad + ml * rl * (math.sin(pl) * pld + math.sin(pr) * prd)


def leg_axial_momentum(state: Vector, stance_leg: str, p: Constants) -> float:
    """5.21 (corrected): whole-body linear momentum along the stance leg (cos phi_i, sin phi_i)."""
    _, mb, ml, _, _, _, r0, rl, _, _ = p
    _x, _yy, a, pl, pr, xd, yd, ad, pld, prd = (float(v) for v in state[:10])
    mt = mb + 2.0 * ml
    px = mt * xd + body_horizontal_momentum(a, ad, pl, pld, pr, prd, p)
    py = mt * yd - mb * r0 * math.sin(a) * ad - ml * rl * (math.cos(pl) * pld + math.cos(pr) * prd)
    phi = pl if stance_leg == "left" else pr
    return px * math.cos(phi) + py * math.sin(phi)


# ------------------------------------------------------------------------------------------------
# the stride map
# ------------------------------------------------------------------------------------------------


def observe(stance_leg: str | None, y: Vector) -> BipedObservation:
    """What the real-time layer sees of the state ``y`` (stance leg None in flight)."""
    return BipedObservation(stance_leg, *observation(as_state(y)))


class _Observer:
    """Passes the 10-state (not the work accumulators) to a Trajectory."""

    def __init__(self, trajectory: Trajectory) -> None:
        self.trajectory = trajectory

    def __call__(self, t: float, y: Vector, u: Vector) -> None:
        self.trajectory(t, y[:10], u)


class Biped:
    """The extended Trunk-SLIP stride map with a controller (:class:`~slip_sim.shared.signals.BipedControl`:
    the layered controller of ``slip_control.laws.biped``, composed by ``slip_sim.closed_loop.registry``)."""

    def __init__(
        self,
        params: BipedParameters,
        controller: BipedControl,
        settings: IntegratorSettings | None = None,
        *,
        hip_floor: float = 0.3,
    ) -> None:
        self.params = params
        self.controller = controller
        self.settings = settings or IntegratorSettings(step=5e-4, max_phase_time=3.0)
        self.hip_floor = hip_floor  # fall when y < hip_floor * l0
        self._p = params.constants()
        #: the ground in the stride's frame (the section's left foot on height 0), packed (terrain module)
        self.terrain: Vector = FLAT
        self.last_damper_work = math.nan  # damper dissipation of the last completed stride (J)

    # section ---------------------------------------------------------------------------------
    @property
    def section_names(self) -> tuple[str, ...]:
        return SECTION_NAMES + tuple(MEMORY_SECTION[n][0] for n in self.controller.memory_names())

    @property
    def section_in_degrees(self) -> tuple[bool, ...]:
        return SECTION_IN_DEGREES + tuple(MEMORY_SECTION[n][1] for n in self.controller.memory_names())

    @property
    def weight(self) -> float:
        """Total weight (m_b + 2 m_l) g, which makes the cost of transport dimensionless."""
        p = self.params
        return (p.body_mass + 2.0 * p.leg_mass) * p.gravity

    def initial_state(self, section: Vector) -> Vector:
        """State just after a left touchdown (x = 0, y = l0 sin phi_l) from the first 7 entries of P."""
        return np.array(touchdown_state(as_state(section[:7]), self.params.leg_length))

    @staticmethod
    def section_of(state: Vector) -> Vector:
        """The 7 physical entries of P from a (post-impact, left-stance) state."""
        return np.array(section_values(as_state(state[:10])))

    # physics helpers -------------------------------------------------------------------------
    def mechanical_energy(
        self, state: Vector, stance_leg: str | None, foot_x: float | None = None, foot_y: float = 0.0
    ) -> float:
        return mechanical_energy(state, stance_leg, self._p, foot_x, foot_y)

    def hip_power(self, state: Vector, command: Vector) -> float:
        return hip_power(state, command)

    def impact(self, state: Vector, leg: str, foot_x: float | None = None, foot_y: float = 0.0) -> Vector:
        return impact(state, leg, self._p, foot_x, foot_y)

    # the map ---------------------------------------------------------------------------------
    def _law(self, stance_leg: list[str | None]) -> Callable[[float, Vector], Vector]:
        """The command function: controller torques from the observed state, for the phase whose
        stance leg is ``stance_leg[0]`` (None in flight; the stride updates it at every event)."""
        torques = self.controller.torques

        def law(t: float, y: Vector) -> Vector:
            return np.array(torques(observe(stance_leg[0], y)))

        return law

    def stance_phase(self, leg: str, foot_x: float, foot_y: float = 0.0) -> Phase:
        p = self._p
        code = LEG_INDEX[leg]
        floor = self.hip_floor * self.params.leg_length

        def values(t: float, y: Vector, u: Vector) -> State:
            state = as_state(y)
            force = derivatives(state, float(u[0]), float(u[1]), code, foot_x, foot_y, p)[1]
            return (force, *fall_margins(state, floor, foot_y))

        return event_phase(
            f"{leg}_stance", lambda t, y, u: rhs(y, float(u[0]), float(u[1]), code, foot_x, p, foot_y),
            ("liftoff", *FALL_EVENTS), values,
        )

    def flight_phase(self, swing_leg: str, terrain: Vector | None = None) -> Phase:
        p = self._p
        l0 = self.params.leg_length
        i = LEG_INDEX[swing_leg]
        floor = self.hip_floor * l0
        ground = self.terrain if terrain is None else terrain

        def values(t: float, y: Vector, u: Vector) -> State:
            state = as_state(y)
            below = ground_height(state[0], ground)
            return (touchdown_height(state, i, l0, ground), *fall_margins(state, floor, below))

        return event_phase(
            "flight", lambda t, y, u: rhs(y, float(u[0]), float(u[1]), 0, 0.0, p), ("touchdown", *FALL_EVENTS), values
        )

    def stance_foot_x(self, section: Vector) -> float:
        """The stance (left) foot's x in a stride's frame (the hip at its origin)."""
        return foot_position(as_state(self.initial_state(section)), LEFT, self.params.leg_length)

    def stride(
        self, section: Vector, trajectory: Trajectory | None = None, terrain: Vector | None = None
    ) -> StrideResult:
        """Left touchdown (post-impact) to the next left touchdown (post-impact), on ``terrain``
        (packed, in the stride's frame; default the simulator's)."""
        section = np.asarray(section, dtype=float)
        ground = self.terrain if terrain is None else terrain
        ctrl = self.controller
        settings = self.settings
        n = len(self.section_names)
        nan = np.full(n, np.nan)
        ctrl.set_memory(section[7:].tolist())
        state = self.initial_state(section)
        ctrl.on_touchdown("left", float(state[5]))
        y = np.concatenate([state, [0.0, 0.0]])
        t = 0.0
        events: list[GaitEvent] = [GaitEvent("touchdown", 0.0, state.copy(), "left")]
        observer = _Observer(trajectory) if trajectory is not None else None
        l0 = self.params.leg_length

        def fail(reason: str, t_end: float, y_end: Vector) -> StrideResult:
            events.append(GaitEvent("fall", t_end, y_end[:10].copy(), reason=reason))
            return StrideResult(nan, True, reason, t_end, float(y_end[0]), float(y_end[10]), events)

        leg = "left"
        foot_x = foot_position(as_state(state), LEFT, l0)
        foot_y = 0.0
        # One control signal for the whole stride: in sampled mode the ticks are t = n T from the
        # section instant, and a held command carries across touchdown and liftoff until the next
        # tick, as in the lockstep ROS runtime.
        stance_leg: list[str | None] = [leg]
        control = ControlSignal(self._law(stance_leg), settings.control_mode, settings.control_period, 0.0)
        for _ in range(2):
            # stance on `leg`
            if trajectory is not None:
                trajectory.set_phase(f"{leg}_stance")
            stance_leg[0] = leg
            res = integrate_phase(self.stance_phase(leg, foot_x, foot_y), t, y, control, settings, observer)
            if res.event != "liftoff":
                reason = f"{leg} stance: {res.event if res.event != 'timeout' else 'phase timeout'}"
                return fail(reason, res.t, res.y)
            t, y = res.t, res.y
            events.append(GaitEvent("liftoff", t, y[:10].copy(), leg))
            ctrl.on_liftoff(leg, float(y[5]))
            # flight, the other leg swings to touchdown
            swing = OTHER[leg]
            if trajectory is not None:
                trajectory.set_phase("flight")
            stance_leg[0] = None
            res = integrate_phase(self.flight_phase(swing, ground), t, y, control, settings, observer)
            if res.event != "touchdown":
                reason = f"flight: {res.event if res.event != 'timeout' else 'phase timeout'}"
                return fail(reason, res.t, res.y)
            t, y = res.t, res.y
            if tripped(touchdown_height(as_state(y), LEG_INDEX[swing], l0, ground), ground):
                return fail(TRIP_REASON, t, y)
            foot_x = foot_position(as_state(y), LEG_INDEX[swing], l0)
            foot_y = ground_height(foot_x, ground)
            pre = y
            y = np.concatenate([impact(y, swing, self._p, foot_x, foot_y), y[10:]])
            events.append(GaitEvent("touchdown", t, y[:10].copy(), swing,
                                    impulse=touchdown_impulse(pre, y, swing, self._p, foot_x, foot_y)))
            leg = swing
            if leg == "right":
                ctrl.on_touchdown(leg, float(y[5]))
        length = float(y[0] - state[0])
        ctrl.on_stride(length / t)
        self.last_damper_work = float(y[11])
        out = np.concatenate([self.section_of(y), np.asarray(ctrl.memory(), dtype=float)])
        return StrideResult(out, False, "", t, length, float(y[10]), events)
