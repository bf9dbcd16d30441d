"""numba kernels of the fast stride engine: one hybrid integrator, three models, two schemes.

Everything jitted lives in this one file on purpose: numba's on-disk cache (``cache=True``) keys a
function on its own source file only, so a kernel calling an edited function in *another* file would
keep running stale machine code. One file means any edit recompiles everything.

The integrator is the accurate engine's (``slip_sim.models.hybrid``) ported operation for operation:
a fixed step, the phase grid starting at the phase's first instant, every event function checked at
every step (all the models' events fire on a downward crossing), each crossing located by Brent's
method (a port of scipy's ``brentq``, which ``hybrid._locate`` calls) on the step map, the earliest
crossing ending the phase, then the same nudge past the crossing. The right-hand sides, laws, event
functions, section maps and the biped's impact are the formulas of ``slip_sim.models.*`` and
``slip_control.laws.*`` in the same floating-point order. The step map is the scheme:

* ``RK4`` (the replica): classical RK4 at the simulator's step and its event tolerance, CPython's
  hypot, numpy's LAPACK solve at impacts: the accurate engine's numbers to the last bit. That is what
  lets central-difference Jacobians agree to 1e-6: the accurate engine's map carries ~1e-12 of
  event-location noise (its Brent tolerance), which a step of 1e-6 turns into ~1e-6 in its eigenvalues
  (2-4e-5 for the biped); a replica reproduces that noise, any other scheme differs by it.
* ``RK8`` (one-leg models): stance on the 12-stage 8th-order DOP853 tableau with a step ~1/5 of the
  spring's time constant, events to 1e-15 (a smooth map); flight exact (``BALLISTIC``: the ballistic
  flow is the step map) with its events checked on the simulator's grid, skipping the grid points where
  no event can change sign (``_safe_time``), so grazing touchdowns fall out as in the accurate engine.

Where the speed comes from: everything is compiled; states, derivatives, event values and the
per-phase context are tuples (registers, no arrays, no reference counting in the step loop); the
right-hand side at the end of a step is evaluated once and serves both the events (the liftoff
functions are ground forces, which need the command and the dynamics) and the next step's first stage;
the located event's state is reused; the biped's law and dynamics and the RK4 step are inlined at
numba's IR level (``inline="always"``: -15 % for the biped, too big for LLVM to inline by itself);
the model, phase and scheme codes are compile-time constants
(``_rhs``, ``_events``, ``_step`` ... dispatch at typing time), so each kernel contains, and inlines,
only its own formulas; RK8 takes ~60x fewer stance steps than the accurate RK4.

Model parameters travel in one float64 array (slots ``P_*``, ``A_*``, ``T_*``, ``B_*`` below), so one
compiled kernel serves every parameter value of a sweep; ``slip_sim.fast.engines`` builds it from a
simulator.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit, types
from numba.extending import overload
from numpy.typing import NDArray

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]
State = tuple[float, ...]
Context = tuple[float, float, float, float, float, float]

ACTUATED, TRUNK, BIPED = 0, 1, 2
STANCE, FLIGHT = 0, 1
# integrate_phase outcome codes besides an event index
TIMEOUT, DIVERGED = -1, -2
EPS4 = 4.0 * 2.220446049250313e-16  # scipy brentq's rtol = 4 * machine epsilon
BRENT_MAXITER = 100  # scipy brentq's default

# parameter slots shared by every model: the step in stance and in flight (the replica uses the
# simulator's step for both), the phase time limit, the event-time tolerance of Brent's method, and
# whether hypot must be CPython's (bit-for-bit replica) rather than libm's (1 ulp apart in ~0.3 %)
P_STEP, P_FLIGHT_STEP, P_MAX_PHASE_TIME, P_EVENT_TOL, P_EXACT = 0, 1, 2, 3, 4

# integration schemes (compile-time constants, like the model codes)
RK4, RK8 = 0, 1  # the accurate engine's classical RK4 (replica); 8th-order DOP853 tableau, fixed step
BALLISTIC = 2  # the RK8 scheme's flight (one-leg models): the exact ballistic flow as the "step map"

# actuated-SLIP: k_rel, dimensionless damping 2 zeta sqrt(k_rel), beta, tau
A_K, A_C, A_BETA, A_TAU = 5, 6, 7, 8
A_SIZE = 9

# Trunk-SLIP: physics, stance law (0 proprioceptive 4.14, 1 exproprioceptive 4.15, 2 combined 4.17),
# leg reset (0 proprioceptive, 1 exproprioceptive)
T_G, T_M, T_I, T_L0, T_R0, T_K, T_C = 5, 6, 7, 8, 9, 10, 11
T_LAW, T_KP, T_KD, T_PHI_R, T_ALPHA_R = 12, 13, 14, 15, 16
T_KP_EXT, T_KD_EXT, T_KP_PRO, T_KD_PRO = 17, 18, 19, 20
T_RESET, T_THETA_R, T_BETA_R = 21, 22, 23
T_SIZE = 24
LAW_PROPRIOCEPTIVE, LAW_EXPROPRIOCEPTIVE, LAW_COMBINED = 0, 1, 2
RESET_PROPRIOCEPTIVE, RESET_EXPROPRIOCEPTIVE = 0, 1

# biped: physics, hip floor, real-time law, base references, transition regulator, speed regulator
B_G, B_MB, B_ML, B_IB, B_IL, B_L0, B_R0, B_RL, B_K, B_C = 5, 6, 7, 8, 9, 10, 11, 12, 13, 14
B_HIP_FLOOR = 15
B_TRUNK_KP, B_TRUNK_KD, B_LEG_KP, B_LEG_KD, B_KVS, B_KVF, B_FSIS = 16, 17, 18, 19, 20, 21, 22
B_ALPHA_R0, B_PHI_DES0, B_V_DES0 = 23, 24, 25
B_TRANSITION, B_K_ALPHA, B_ALPHA_B, B_K_PHI, B_PHI_B = 26, 27, 28, 29, 30
B_SPEED, B_V_CMD, B_K_I, B_WINDOW = 31, 32, 33, 34
B_SIZE = 35
LEFT, RIGHT = 3, 4  # index of phi_l, phi_r in the biped state; also its stance code (0 = flight)

# the per-phase context tuple (what the accurate engine's closures hold): the foot position, and for
# the biped the stance leg (0 in flight), the swing leg and the references in effect
C_FOOT, C_STANCE, C_SWING, C_ALPHA_R, C_PHI_DES, C_V_DES = 0, 1, 2, 3, 4, 5

# status of a stride kernel: 0 = completed, else 100 * (phase number, from 1) + (event code + 3)
STATUS_PHASE = 100
STATUS_OFFSET = 3

# kernel outputs after the section: stride time, stride length, hip work (biped: + damper work)
EXTRA = (3, 3, 4)


# ------------------------------------------------------------------------------------------------
# tuple arithmetic (generated per tuple length at typing time) and compile-time model dispatch
# ------------------------------------------------------------------------------------------------


def _generate(name: str, params: str, body: str, n: int) -> Any:
    """An implementation for ``n``-tuples: ``body`` with ``{i}`` expanded to each index."""
    items = ", ".join(body.format(i=i) for i in range(n))
    namespace: dict[str, Any] = {}
    exec(f"def {name}({params}) -> object:\n    return ({items},)\n", namespace)
    return namespace[name]


def _axpy(y: object, a: object, k: object) -> State:
    """``y + a k`` componentwise (hybrid.rk4_step's stage points)."""
    raise NotImplementedError("only callable from numba-compiled code")


def _rk4_update(y: object, s: object, k1: object, k2: object, k3: object, k4: object) -> State:
    """``y + s (k1 + 2 k2 + 2 k3 + k4)`` componentwise, in hybrid.rk4_step's order."""
    raise NotImplementedError("only callable from numba-compiled code")


# Implementations repeat the typing function's parameters with the same annotations (numba checks;
# this module's ``from __future__ import annotations`` makes them the same strings in both).
@overload(_axpy)
def _overload_axpy(y: object, a: object, k: object) -> object:
    if not isinstance(y, types.UniTuple):
        return None
    return _generate("impl", "y: object, a: object, k: object", "y[{i}] + a * k[{i}]", y.count)


@overload(_rk4_update)
def _overload_rk4_update(y: object, s: object, k1: object, k2: object, k3: object, k4: object) -> object:
    if not isinstance(y, types.UniTuple):
        return None
    return _generate(
        "impl", "y: object, s: object, k1: object, k2: object, k3: object, k4: object",
        "y[{i}] + s * (k1[{i}] + 2.0 * k2[{i}] + 2.0 * k3[{i}] + k4[{i}])", y.count,
    )


def _literal(code: object) -> int:
    """The value of a literal integer argument at typing time; -1 (no implementation) otherwise."""
    if not isinstance(code, types.IntegerLiteral):
        return -1
    return int(code.literal_value)


def _rhs(model: int, phase: int, y: State, p: F64, ctx: Context) -> tuple[State, float]:
    """Closed-loop right-hand side and the phase's liftoff function (0 in flight).

    ``model`` is a compile-time constant at every call site: the dispatch happens at typing time, so
    a model's kernels contain only its own code (a run-time branch could not even be typed: the
    models' states have different lengths)."""
    raise NotImplementedError("only callable from numba-compiled code")


def _events(model: int, phase: int, y: State, lift: float, p: F64, ctx: Context) -> State:
    """Every event function of the phase at ``y`` (all fire when crossing zero downward)."""
    raise NotImplementedError("only callable from numba-compiled code")


def _flight_phase(scheme: int, model: int, t0: float, y: State, p: F64, ctx: Context) -> tuple[float, State, int]:
    """The flight phase of a one-leg model: integrate_phase (replica), or the ballistic flight on the
    accurate engine's grid (RK8 scheme); compile-time dispatch."""
    raise NotImplementedError("only callable from numba-compiled code")


def _flow(model: int, y: State, tau: float, p: F64) -> State:
    """The exact ballistic flight of a one-leg model over ``tau`` (compile-time dispatch)."""
    raise NotImplementedError("only callable from numba-compiled code")


def _safe_time(model: int, index: int, y: State, value: float, p: F64) -> float:
    """A time within which flight event ``index`` (value ``value`` at ``y``) cannot reach zero."""
    raise NotImplementedError("only callable from numba-compiled code")


def _stride(model: int, scheme: int, section: F64, p: F64, out: F64) -> int:
    """One stride of ``model`` (compile-time dispatch to the model's stride kernel)."""
    raise NotImplementedError("only callable from numba-compiled code")


# ------------------------------------------------------------------------------------------------
# CPython's hypot
# ------------------------------------------------------------------------------------------------


@njit(cache=True)
def _py_hypot(a: float, b: float) -> float:
    """math.hypot(a, b) as CPython 3.11 computes it (Modules/mathmodule.c vector_norm: power-of-two
    scaling, Veltkamp-Dekker squaring, compensated sums, one differential correction), bit for bit.
    libm's hypot, which numba calls, differs from it by an ulp in ~0.3 % of cases, enough to change
    the accurate engine's Brent iterates now and then."""
    x0 = abs(a)
    x1 = abs(b)
    if math.isinf(x0) or math.isinf(x1):
        return math.inf
    if math.isnan(x0) or math.isnan(x1):
        return math.nan
    big = x0 if x0 > x1 else x1
    if big == 0.0:
        return big
    max_e = math.frexp(big)[1]
    scale = math.ldexp(1.0, -max_e)
    t27 = 134217729.0  # 2**27 + 1
    csum = 1.0
    frac1 = 0.0
    frac2 = 0.0
    frac3 = 0.0
    for x in (x0 * scale, x1 * scale):
        t = x * t27
        hi = t - (t - x)
        lo = x - hi
        x = hi * hi
        old = csum
        csum += x
        frac1 += (old - csum) + x
        x = 2.0 * hi * lo
        old = csum
        csum += x
        frac2 += (old - csum) + x
        frac3 += lo * lo
    h = math.sqrt(csum - 1.0 + (frac1 + frac2 + frac3))
    t = h * t27
    hi = t - (t - h)
    lo = h - hi
    x = -hi * hi
    old = csum
    csum += x
    frac1 += (old - csum) + x
    x = -2.0 * hi * lo
    old = csum
    csum += x
    frac2 += (old - csum) + x
    x = -lo * lo
    old = csum
    csum += x
    frac3 += (old - csum) + x
    x = csum - 1.0 + (frac1 + frac2 + frac3)
    return (h + x / (2.0 * h)) / scale


@njit(cache=True)
def _quadratic_safe_time(margin: float, rate: float, curvature: float) -> float:
    """The time a function with |f| = margin, |f'| <= rate and |f''| <= curvature needs at least to
    reach zero: the positive root of margin - rate t - curvature t^2 / 2."""
    return 2.0 * margin / (rate + math.sqrt(rate * rate + 2.0 * curvature * margin))


@njit(cache=True)
def _hypot(a: float, b: float, p: F64) -> float:
    """CPython's hypot for the replica (P_EXACT), libm's (3x faster) for the RK8 scheme."""
    if p[P_EXACT] != 0.0:
        return _py_hypot(a, b)
    return math.hypot(a, b)


# ------------------------------------------------------------------------------------------------
# actuated-SLIP (slip_sim.models.actuated_slip); state (x, y, x_dot, y_dot)
# ------------------------------------------------------------------------------------------------


@njit(cache=True)
def _actuated_rhs(phase: int, y: State, p: F64, ctx: Context) -> tuple[State, float]:
    if phase == FLIGHT:
        return (y[2], y[3], 0.0, -1.0), 0.0
    torque = p[A_TAU]
    k = p[A_K]
    c = p[A_C]
    dx = y[0] - ctx[C_FOOT]
    l = _hypot(dx, y[1], p)
    l_dot = (dx * y[2] + y[1] * y[3]) / l
    cos_phi = -dx / l
    sin_phi = y[1] / l
    f_leg = k * (1.0 - l) - c * l_dot
    f_tau = torque / l
    lift = f_leg * y[1] / l + (torque / l) * (-dx / l)  # vertical ground force
    return (y[2], y[3], -f_leg * cos_phi + f_tau * sin_phi, f_leg * sin_phi + f_tau * cos_phi - 1.0), lift


@njit(cache=True)
def _actuated_events(phase: int, y: State, lift: float, p: F64, ctx: Context) -> State:
    if phase == STANCE:
        return (lift, y[1] - 1e-3, math.pi - 1e-3 - math.atan2(y[1], ctx[C_FOOT] - y[0]))
    return (y[1] - math.sin(p[A_BETA]), y[1], 1.0)  # the third entry pads flight's two events


@njit(cache=True)
def _actuated_flow(y: State, tau: float, p: F64) -> State:
    return (y[0] + y[2] * tau, y[1] + y[3] * tau - 0.5 * tau * tau, y[2], y[3] - tau)


@njit(cache=True)
def _actuated_safe_time(index: int, y: State, value: float, p: F64) -> float:
    if index == 2:  # the padding entry never crosses
        return math.inf
    return _quadratic_safe_time(abs(value), abs(y[3]), 1.0)  # y'' = -1 for both y - sin(beta) and y


@njit(cache=True)
def _actuated_stride(scheme: int, section: F64, p: F64, out: F64) -> int:
    """One stride from [v, delta]; out = [v, delta, stride time, stride length, hip work]."""
    beta = p[A_BETA]
    v = section[0]
    delta = section[1]
    y: State = (-math.cos(beta), math.sin(beta), v * math.cos(delta), -v * math.sin(delta))
    x0 = y[0]
    ctx = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    out[0] = np.nan
    out[1] = np.nan
    out[3] = np.nan
    out[4] = np.nan
    t, y, ev = integrate_phase(scheme, ACTUATED, STANCE, 0.0, y, p, ctx)
    if ev != 0:
        out[2] = t
        return STATUS_PHASE * 1 + ev + STATUS_OFFSET
    swept = math.atan2(y[1], ctx[C_FOOT] - y[0]) - beta
    out[4] = p[A_TAU] * swept
    t, y, ev = _flight_phase(scheme, ACTUATED, t, y, p, ctx)
    out[2] = t
    if ev != 0:
        return STATUS_PHASE * 2 + ev + STATUS_OFFSET
    out[0] = _hypot(y[2], y[3], p)
    out[1] = math.atan2(-y[3], y[2])
    out[3] = y[0] - x0
    return 0


# ------------------------------------------------------------------------------------------------
# Trunk-SLIP (slip_sim.models.trunk_slip, slip_control.laws.trunk_slip); state
# (x, y, alpha, x_dot, y_dot, alpha_dot, hip work)
# ------------------------------------------------------------------------------------------------


@njit(cache=True)
def _trunk_landing_angle(alpha: float, p: F64) -> float:
    if p[T_RESET] == RESET_PROPRIOCEPTIVE:
        return p[T_THETA_R] + alpha - 0.5 * math.pi
    return p[T_BETA_R]


@njit(cache=True)
def _trunk_rhs(phase: int, y: State, p: F64, ctx: Context) -> tuple[State, float]:
    if phase == FLIGHT:
        return (y[3], y[4], y[5], 0.0, -p[T_G], 0.0, 0.0), 0.0
    r0 = p[T_R0]
    # leg geometry (trunk_slip.leg_geometry)
    sa = math.sin(y[2])
    ca = math.cos(y[2])
    xh = y[0] - r0 * sa
    yh = y[1] - r0 * ca
    xh_dot = y[3] - r0 * y[5] * ca
    yh_dot = y[4] + r0 * y[5] * sa
    ahead = ctx[C_FOOT] - xh
    l = _hypot(ahead, yh, p)
    l_dot = (-ahead * xh_dot + yh * yh_dot) / l
    theta_dot = (ahead * yh_dot + yh * xh_dot) / (l * l)
    cth = ahead / l
    sth = yh / l
    # stance law (TrunkSlipController.stance_torque of trunk_slip.stance_observation)
    law = p[T_LAW]
    if law == LAW_EXPROPRIOCEPTIVE:
        torque = p[T_KP] * (y[2] - p[T_ALPHA_R]) + p[T_KD] * y[5]
    else:
        theta = math.atan2(sth, cth)
        stance_angle = y[2] - theta + 0.5 * math.pi
        stance_rate = y[5] - theta_dot
        if law == LAW_PROPRIOCEPTIVE:
            torque = p[T_KP] * (stance_angle - p[T_PHI_R]) + p[T_KD] * stance_rate
        else:
            torque = (
                p[T_KP_EXT] * (y[2] - p[T_ALPHA_R])
                + p[T_KD_EXT] * y[5]
                + p[T_KP_PRO] * stance_angle
                + p[T_KD_PRO] * stance_rate
            )
    # stance right-hand side (trunk_slip.stance_rhs)
    f_r = p[T_K] * (p[T_L0] - l) - p[T_C] * l_dot
    f_tau = torque / l
    fx = -f_r * cth + f_tau * sth
    fy = f_r * sth + f_tau * cth
    alpha_dd = (-torque + fy * r0 * math.sin(y[2]) - fx * r0 * math.cos(y[2])) / p[T_I]
    lift = f_r * sth + (torque / l) * cth  # vertical ground force F_y
    return (y[3], y[4], y[5], fx / p[T_M], fy / p[T_M] - p[T_G], alpha_dd, torque * (theta_dot - y[5])), lift


@njit(cache=True)
def _trunk_events(phase: int, y: State, lift: float, p: F64, ctx: Context) -> State:
    hip_height = y[1] - p[T_R0] * math.cos(y[2])
    limit = 0.5 * math.pi - abs(y[2])
    if phase == STANCE:
        return (lift, hip_height - 0.05 * p[T_L0], limit)
    return (hip_height - p[T_L0] * math.sin(_trunk_landing_angle(y[2], p)), hip_height, limit)


@njit(cache=True)
def _trunk_flow(y: State, tau: float, p: F64) -> State:
    return (y[0] + y[3] * tau, y[1] + y[4] * tau - 0.5 * p[T_G] * tau * tau, y[2] + y[5] * tau, y[3],
            y[4] - p[T_G] * tau, y[5], y[6])


@njit(cache=True)
def _trunk_safe_time(index: int, y: State, value: float, p: F64) -> float:
    """Bounds of the flight events' rates of change: with alpha = alpha0 + w t and the CoM ballistic,
    d/dt (y - r0 cos a - l0 sin beta(a)) <= |y_dot| + (r0 + l0') |w| and its second derivative
    <= g + (r0 + l0') w^2, l0' = l0 for the proprioceptive reset (beta follows alpha), else 0."""
    w = abs(y[5])
    if index == 2:  # pi/2 - |alpha|
        return abs(value) / w if w > 0.0 else math.inf
    lever = p[T_R0]
    if index == 0 and p[T_RESET] == RESET_PROPRIOCEPTIVE:
        lever += p[T_L0]
    return _quadratic_safe_time(abs(value), abs(y[4]) + lever * w, p[T_G] + lever * w * w)


@njit(cache=True)
def _trunk_stride(scheme: int, section: F64, p: F64, out: F64) -> int:
    """One stride from [v, delta, alpha, alpha_dot]; out = [section (4), time, length, hip work]."""
    v = section[0]
    delta = section[1]
    alpha = section[2]
    l0 = p[T_L0]
    r0 = p[T_R0]
    beta = _trunk_landing_angle(alpha, p)
    xh = -l0 * math.cos(beta)
    yh = l0 * math.sin(beta)
    y: State = (xh + r0 * math.sin(alpha), yh + r0 * math.cos(alpha), alpha, v * math.cos(delta), -v * math.sin(delta),
         section[3], 0.0)
    x0 = y[0]
    ctx = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    for i in range(4):
        out[i] = np.nan
    out[5] = np.nan
    out[6] = np.nan
    t, y, ev = integrate_phase(scheme, TRUNK, STANCE, 0.0, y, p, ctx)
    if ev != 0:
        out[4] = t
        return STATUS_PHASE * 1 + ev + STATUS_OFFSET
    t, y, ev = _flight_phase(scheme, TRUNK, t, y, p, ctx)
    out[4] = t
    out[6] = y[6]
    if ev != 0:
        return STATUS_PHASE * 2 + ev + STATUS_OFFSET
    out[0] = _hypot(y[3], y[4], p)
    out[1] = math.atan2(-y[4], y[3])
    out[2] = y[2]
    out[3] = y[5]
    out[5] = y[0] - x0
    return 0


# ------------------------------------------------------------------------------------------------
# biped (slip_sim.models.biped, slip_control.laws.biped); state
# (x, y, alpha, phi_l, phi_r, and their rates, hip work, damper dissipation)
# ------------------------------------------------------------------------------------------------


@njit(cache=True, inline="always")
def _biped_law(y: State, p: F64, ctx: Context) -> tuple[float, float]:
    """LayeredController.torques = RealTimeLaw.torques(observe(stance leg, y), references in ctx)."""
    stance = int(ctx[C_STANCE])
    speed_error = y[5] - ctx[C_V_DES]
    swing_speed = 0.0
    if p[B_KVF] != 0.0 and (stance == 0 or p[B_FSIS] != 0.0):
        swing_speed = p[B_KVF] * speed_error
    phi_des = ctx[C_PHI_DES]
    tau_l = p[B_LEG_KP] * (y[3] - phi_des) + p[B_LEG_KD] * y[8] + swing_speed
    tau_r = p[B_LEG_KP] * (y[4] - phi_des) + p[B_LEG_KD] * y[9] + swing_speed
    if stance != 0:
        tau_s = p[B_TRUNK_KP] * (y[2] - ctx[C_ALPHA_R]) + p[B_TRUNK_KD] * y[7]
        if p[B_KVS] != 0.0:
            tau_s -= p[B_KVS] * speed_error
        if stance == LEFT:
            tau_l = tau_s
        else:
            tau_r = tau_s
    u_l = (-1.0 if stance == LEFT else 1.0) * tau_l
    u_r = (-1.0 if stance == RIGHT else 1.0) * tau_r
    return u_l, u_r


@njit(cache=True, inline="always")
def _biped_dynamics(
    y: State, u_l: float, u_r: float, stance: int, foot_x: float, p: F64
) -> tuple[float, float, float, float, float, float, float, float]:
    """biped.dynamics: (x_dd, y_dd, alpha_dd, phi_l_dd, phi_r_dd, f_s, f_i, l_dot)."""
    g = p[B_G]
    mb = p[B_MB]
    ml = p[B_ML]
    l0 = p[B_L0]
    r0 = p[B_R0]
    rl = p[B_RL]
    x = y[0]
    yy = y[1]
    xd = y[5]
    yd = y[6]
    ad = y[7]
    pld = y[8]
    prd = y[9]
    sa = math.sin(y[2])
    ca = math.cos(y[2])
    spl = math.sin(y[3])
    cpl = math.cos(y[3])
    spr = math.sin(y[4])
    cpr = math.cos(y[4])
    mt = mb + 2.0 * ml
    bax = mb * r0 * ca
    bay = -mb * r0 * sa
    mlrl = ml * rl
    blx = mlrl * spl
    bly = -mlrl * cpl
    brx = mlrl * spr
    bry = -mlrl * cpr
    da = mb * r0 * r0 + p[B_IB]
    dl = ml * rl * rl + p[B_IL]
    s11 = mt - bax * bax / da - (blx * blx + brx * brx) / dl
    s12 = -bax * bay / da - (blx * bly + brx * bry) / dl
    s22 = mt - bay * bay / da - (bly * bly + bry * bry) / dl
    det = s11 * s22 - s12 * s12
    qx = mb * r0 * sa * ad * ad - mlrl * (cpl * pld * pld + cpr * prd * prd)
    qy = -mt * g + mb * r0 * ca * ad * ad - mlrl * (spl * pld * pld + spr * prd * prd)
    qa = mb * g * r0 * sa - (u_l + u_r)
    ql = mlrl * g * cpl - u_l
    qr = mlrl * g * cpr - u_r
    fs = 0.0
    ld = 0.0
    sp = 0.0
    cp = 0.0
    pd = 0.0
    dx = 0.0
    if stance != 0:
        if stance == LEFT:
            sp, cp, pd = spl, cpl, pld
        else:
            sp, cp, pd = spr, cpr, prd
        dx = x - foot_x
        l = math.sqrt(dx * dx + yy * yy)
        ld = (dx * xd + yy * yd) / l
        fs = p[B_K] * (l0 - l) - p[B_C] * ld
        qx += fs * cp
        qy += fs * sp
    rx = qx - bax * qa / da - (blx * ql + brx * qr) / dl
    ry = qy - bay * qa / da - (bly * ql + bry * qr) / dl
    zx = (s22 * rx - s12 * ry) / det
    zy = (s11 * ry - s12 * rx) / det
    za = (qa - bax * zx - bay * zy) / da
    zl = (ql - blx * zx - bly * zy) / dl
    zr = (qr - brx * zx - bry * zy) / dl
    if stance == 0:
        return zx, zy, za, zl, zr, 0.0, 0.0, 0.0
    lever = yy * sp + dx * cp
    cc = 2.0 * pd * (xd * cp + yd * sp) + pd * pd * (yy * cp - dx * sp)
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


@njit(cache=True, inline="always")
def _biped_rhs(phase: int, y: State, p: F64, ctx: Context) -> tuple[State, float]:
    u_l, u_r = _biped_law(y, p, ctx)
    stance = int(ctx[C_STANCE]) if phase == STANCE else 0
    foot_x = ctx[C_FOOT] if phase == STANCE else 0.0
    xdd, ydd, add, pldd, prdd, fs, f, ld = _biped_dynamics(y, u_l, u_r, stance, foot_x, p)
    ad = y[7]
    power = -u_l * (ad + y[8]) - u_r * (ad + y[9])
    dy = (y[5], y[6], ad, y[8], y[9], xdd, ydd, add, pldd, prdd, power, p[B_C] * ld * ld)
    if stance == 0:
        return dy, 0.0
    phi = y[stance]
    return dy, fs * math.sin(phi) - f * math.cos(phi)  # vertical ground force (5.23)


@njit(cache=True, inline="always")
def _biped_events(phase: int, y: State, lift: float, p: F64, ctx: Context) -> State:
    half = 0.5 * math.pi
    first = lift if phase == STANCE else y[1] - p[B_L0] * math.sin(y[int(ctx[C_SWING])])
    return (first, y[1] - p[B_HIP_FLOOR] * p[B_L0], half - y[2], y[2] + half, y[3], math.pi - y[3], y[4],
            math.pi - y[4])


@njit(cache=True)
def _biped_impact(y: State, leg: int, foot_x: float, p: F64) -> State:
    """biped.impact: q_dot+ = q_dot- + M^-1 J^T lambda with J q_dot+ = 0, with the same numpy/LAPACK
    calls (np.linalg.solve on biped.mass_matrix, BLAS dot products), so the result is the same to the
    last bit (tested); the block solve of biped.dynamics would differ from it by rounding."""
    mb = p[B_MB]
    ml = p[B_ML]
    r0 = p[B_R0]
    rl = p[B_RL]
    a = y[2]
    m = np.zeros((5, 5))
    m[0, 0] = mb + 2.0 * ml
    m[1, 1] = mb + 2.0 * ml
    m[0, 2] = mb * r0 * math.cos(a)
    m[2, 0] = m[0, 2]
    m[1, 2] = -mb * r0 * math.sin(a)
    m[2, 1] = m[1, 2]
    m[2, 2] = mb * r0 * r0 + p[B_IB]
    for i in (LEFT, RIGHT):
        phi_i = y[i]
        m[0, i] = ml * rl * math.sin(phi_i)
        m[i, 0] = m[0, i]
        m[1, i] = -ml * rl * math.cos(phi_i)
        m[i, 1] = m[1, i]
        m[i, i] = ml * rl * rl + p[B_IL]
    phi = y[leg]
    jac = np.zeros(5)
    jac[0] = math.sin(phi)
    jac[1] = -math.cos(phi)
    jac[leg] = y[1] * math.sin(phi) + (y[0] - foot_x) * math.cos(phi)
    qd = np.empty(5)
    for i in range(5):
        qd[i] = y[5 + i]
    w = np.linalg.solve(m, jac)
    lam = -np.dot(jac, qd) / np.dot(jac, w)
    for i in range(5):
        qd[i] += lam * w[i]
    return (y[0], y[1], y[2], y[3], y[4], qd[0], qd[1], qd[2], qd[3], qd[4], y[10], y[11])


@njit(cache=True)
def _biped_fail(out: F64, n: int, t: float, y: State, half_stride: int, flight: int, ev: int) -> int:
    out[n] = t
    out[n + 1] = y[0]
    out[n + 2] = y[10]
    out[n + 3] = y[11]
    return STATUS_PHASE * (2 * half_stride + 1 + flight) + ev + STATUS_OFFSET


@njit(cache=True)
def _biped_stride(scheme: int, section: F64, p: F64, out: F64) -> int:
    """One stride from P = [v, delta, phi_l, phi_r, phi_r_dot, alpha, alpha_dot, memory...];
    out = [P (same length), time, length, hip work, damper work]."""
    n = section.size
    transition = p[B_TRANSITION] != 0.0
    speed = p[B_SPEED] != 0.0
    # LayeredController.set_memory: the base references, then the memory entries
    alpha_r = p[B_ALPHA_R0]
    phi_des = p[B_PHI_DES0]
    v_des = p[B_V_DES0]
    index = 7
    integral = 0.0
    if transition:
        phi_des = section[index]
        index += 1
    if speed:
        integral = section[index]
        v_des = p[B_V_CMD] + p[B_K_I] * integral
    # Biped.initial_state
    l0 = p[B_L0]
    v = section[0]
    delta = section[1]
    pl = section[2]
    xd = v * math.cos(delta)
    yd = -v * math.sin(delta)
    pld = -(xd * math.sin(pl) - yd * math.cos(pl)) / l0  # J q_dot = 0 (5.22)
    y: State = (0.0, l0 * math.sin(pl), section[5], pl, section[3], xd, yd, section[6], pld, section[4], 0.0, 0.0)
    x0 = y[0]
    if transition:  # TransitionRegulator.on_touchdown at the section (left)
        alpha_r = p[B_ALPHA_B] - p[B_K_ALPHA] * (y[5] - v_des)
    for i in range(n):
        out[i] = np.nan
    t = 0.0
    leg = LEFT
    foot_x = y[0] - l0 * math.cos(y[3])
    for half_stride in range(2):
        ctx = (foot_x, float(leg), 0.0, alpha_r, phi_des, v_des)
        t, y, ev = integrate_phase(scheme, BIPED, STANCE, t, y, p, ctx)
        if ev != 0:
            return _biped_fail(out, n, t, y, half_stride, 0, ev)
        if transition:  # TransitionRegulator.on_liftoff
            phi_des = p[B_PHI_B] - p[B_K_PHI] * y[5]
        swing = RIGHT if leg == LEFT else LEFT
        ctx = (foot_x, 0.0, float(swing), alpha_r, phi_des, v_des)
        t, y, ev = integrate_phase(scheme, BIPED, FLIGHT, t, y, p, ctx)
        if ev != 0:
            return _biped_fail(out, n, t, y, half_stride, 1, ev)
        foot_x = y[0] - l0 * math.cos(y[swing])
        y = _biped_impact(y, swing, foot_x, p)
        leg = swing
        if leg == RIGHT and transition:
            alpha_r = p[B_ALPHA_B] - p[B_K_ALPHA] * (y[5] - v_des)
    length = y[0] - x0
    if speed:  # SpeedRegulator.on_stride
        error = p[B_V_CMD] - length / t
        if abs(error) < p[B_WINDOW]:
            integral += error
        else:
            integral = 0.0
    out[0] = _py_hypot(y[5], y[6])
    out[1] = math.atan2(-y[6], y[5])
    out[2] = y[3]
    out[3] = y[4]
    out[4] = y[9]
    out[5] = y[2]
    out[6] = y[7]
    index = 7
    if transition:
        out[index] = phi_des
        index += 1
    if speed:
        out[index] = integral
    out[n] = t
    out[n + 1] = length
    out[n + 2] = y[10]
    out[n + 3] = y[11]
    return 0


# ------------------------------------------------------------------------------------------------
# compile-time dispatch tables
# ------------------------------------------------------------------------------------------------

_RHS = {ACTUATED: _actuated_rhs, TRUNK: _trunk_rhs, BIPED: _biped_rhs}
_EVENTS = {ACTUATED: _actuated_events, TRUNK: _trunk_events, BIPED: _biped_events}
_STRIDES = {ACTUATED: _actuated_stride, TRUNK: _trunk_stride, BIPED: _biped_stride}
_FLOWS = {ACTUATED: _actuated_flow, TRUNK: _trunk_flow}
_SAFE_TIMES = {ACTUATED: _actuated_safe_time, TRUNK: _trunk_safe_time}


@overload(_flow, prefer_literal=True)
def _overload_flow(model: Any, y: Any, tau: Any, p: Any) -> object:
    kernel = _FLOWS.get(_literal(model))
    if kernel is None:
        return None

    def impl(model: Any, y: Any, tau: Any, p: Any) -> object:
        return kernel(y, tau, p)

    return impl


@overload(_safe_time, prefer_literal=True)
def _overload_safe_time(model: Any, index: Any, y: Any, value: Any, p: Any) -> object:
    kernel = _SAFE_TIMES.get(_literal(model))
    if kernel is None:
        return None

    def impl(model: Any, index: Any, y: Any, value: Any, p: Any) -> object:
        return kernel(index, y, value, p)

    return impl


@overload(_flight_phase, prefer_literal=True)
def _overload_flight_phase(scheme: Any, model: Any, t0: Any, y: Any, p: Any, ctx: Any) -> object:
    code = _literal(scheme)
    if code == RK4:
        def replica(scheme: Any, model: Any, t0: Any, y: Any, p: Any, ctx: Any) -> object:
            return integrate_phase(RK4, model, FLIGHT, t0, y, p, ctx)

        return replica
    if code == RK8:
        def ballistic(scheme: Any, model: Any, t0: Any, y: Any, p: Any, ctx: Any) -> object:
            return _ballistic_phase(model, t0, y, p, ctx)

        return ballistic
    return None


@overload(_rhs, prefer_literal=True)
def _overload_rhs(model: Any, phase: Any, y: Any, p: Any, ctx: Any) -> object:
    kernel = _RHS.get(_literal(model))
    if kernel is None:
        return None

    def impl(model: Any, phase: Any, y: Any, p: Any, ctx: Any) -> object:
        return kernel(phase, y, p, ctx)

    return impl


@overload(_events, prefer_literal=True)
def _overload_events(model: Any, phase: Any, y: Any, lift: Any, p: Any, ctx: Any) -> object:
    kernel = _EVENTS.get(_literal(model))
    if kernel is None:
        return None

    def impl(model: Any, phase: Any, y: Any, lift: Any, p: Any, ctx: Any) -> object:
        return kernel(phase, y, lift, p, ctx)

    return impl


@overload(_stride, prefer_literal=True)
def _overload_stride(model: Any, scheme: Any, section: Any, p: Any, out: Any) -> object:
    kernel = _STRIDES.get(_literal(model))
    if kernel is None or _literal(scheme) < 0:
        return None

    def impl(model: Any, scheme: Any, section: Any, p: Any, out: Any) -> object:
        return kernel(scheme, section, p, out)

    return impl


# ------------------------------------------------------------------------------------------------
# the hybrid integrator (slip_sim.models.hybrid, continuous control)
# ------------------------------------------------------------------------------------------------


@njit(cache=True, inline="always")
def _rk4(model: int, phase: int, y: State, k1: State, h: float, p: F64, ctx: Context) -> State:
    """hybrid.rk4_step, the first stage ``k1 = f(y)`` already known."""
    half = 0.5 * h
    k2 = _rhs(model, phase, _axpy(y, half, k1), p, ctx)[0]
    k3 = _rhs(model, phase, _axpy(y, half, k2), p, ctx)[0]
    k4 = _rhs(model, phase, _axpy(y, h, k3), p, ctx)[0]
    return _rk4_update(y, h / 6.0, k1, k2, k3, k4)


def _rk8(model: int, phase: int, y: State, k1: State, h: float, p: F64, ctx: Context) -> State:
    """One step of the 8th-order Dormand-Prince DOP853 tableau (the 12 stages of its 8th-order
    solution, scipy's coefficients), the first stage ``k1 = f(y)`` already known."""
    raise NotImplementedError("only callable from numba-compiled code")


@overload(_rk8)
def _overload_rk8(model: object, phase: object, y: object, k1: object, h: object, p: object, ctx: object) -> object:
    if not isinstance(y, types.UniTuple):
        return None
    from scipy.integrate._ivp import dop853_coefficients as dop853

    a = dop853.A[: dop853.N_STAGES, : dop853.N_STAGES]
    b = dop853.B
    n = y.count

    def combination(weights: Any, stages: int, i: int) -> str:
        terms = [f"{float(weights[j])!r} * k{j + 1}[{i}]" for j in range(stages) if weights[j] != 0.0]
        return f"y[{i}] + h * ({' + '.join(terms)})"

    lines = ["def impl(model: object, phase: object, y: object, k1: object, h: object, p: object, ctx: object)"
             " -> object:"]
    for stage in range(1, dop853.N_STAGES):
        point = ", ".join(combination(a[stage], stage, i) for i in range(n))
        lines.append(f"    k{stage + 1} = _rhs(model, phase, ({point},), p, ctx)[0]")
    lines.append(f"    return ({', '.join(combination(b, dop853.N_STAGES, i) for i in range(n))},)")
    namespace: dict[str, Any] = {"_rhs": _rhs}
    exec("\n".join(lines) + "\n", namespace)
    return namespace["impl"]


def _step(scheme: int, model: int, phase: int, y: State, k1: State, h: float, p: F64, ctx: Context) -> State:
    """One step of ``scheme`` (compile-time dispatch)."""
    raise NotImplementedError("only callable from numba-compiled code")


@overload(_step, prefer_literal=True)
def _overload_step(
    scheme: Any, model: Any, phase: Any, y: Any, k1: Any, h: Any, p: Any, ctx: Any
) -> object:
    code = _literal(scheme)
    if code == RK4:
        def rk4(
            scheme: Any, model: Any, phase: Any, y: Any, k1: Any, h: Any, p: Any, ctx: Any
        ) -> object:
            return _rk4(model, phase, y, k1, h, p, ctx)

        return rk4
    if code == RK8:
        def rk8(
            scheme: Any, model: Any, phase: Any, y: Any, k1: Any, h: Any, p: Any, ctx: Any
        ) -> object:
            return _rk8(model, phase, y, k1, h, p, ctx)

        return rk8
    if code == BALLISTIC:
        def flow(
            scheme: Any, model: Any, phase: Any, y: Any, k1: Any, h: Any, p: Any, ctx: Any
        ) -> object:
            return _flow(model, y, h, p)

        return flow
    return None


@njit(cache=True)
def _event_at(
    scheme: int, model: int, phase: int, index: int, tau: float, y: State, k1: State, p: F64, ctx: Context
) -> tuple[float, State]:
    """Event ``index`` on the step map of length ``tau`` from ``y`` (hybrid._locate's ``g``), and that
    state. Only the stance liftoff function (index 0), a ground force, needs the right-hand side."""
    y_tau = y if tau <= 0.0 else _step(scheme, model, phase, y, k1, tau, p, ctx)
    lift = _rhs(model, phase, y_tau, p, ctx)[1] if phase == STANCE and index == 0 else 0.0
    return _events(model, phase, y_tau, lift, p, ctx)[index], y_tau


@njit(cache=True)
def _locate(
    scheme: int, model: int, phase: int, index: int, y: State, k1: State, h: float, f_start: float, f_end: float,
    xtol: float, p: F64, ctx: Context,
) -> tuple[float, float, State]:
    """hybrid._locate: scipy's brentq (Zeros/brentq.c, rtol 4 eps, 100 iterations) on [0, h], then the
    nudge past the crossing. ``f_start``/``f_end``: the event's values at both ends of the step.
    Returns the crossing ``tau`` and the last point evaluated (``tau_last``, its state), which is the
    event state when ``tau_last == tau``."""
    if f_end == 0.0:
        return h, -1.0, y
    xpre = 0.0
    xcur = h
    fpre = f_start
    fcur = f_end
    xblk = 0.0
    fblk = 0.0
    spre = 0.0
    scur = 0.0
    if fpre == 0.0:
        xcur = xpre
    else:
        for _ in range(BRENT_MAXITER):
            if fpre != 0.0 and fcur != 0.0 and (fpre < 0.0) != (fcur < 0.0):
                xblk = xpre
                fblk = fpre
                spre = xcur - xpre
                scur = spre
            if abs(fblk) < abs(fcur):
                xpre = xcur
                xcur = xblk
                xblk = xpre
                fpre = fcur
                fcur = fblk
                fblk = fpre
            delta = (xtol + EPS4 * abs(xcur)) / 2.0
            sbis = (xblk - xcur) / 2.0
            if fcur == 0.0 or abs(sbis) < delta:
                break
            if abs(spre) > delta and abs(fcur) < abs(fpre):
                if xpre == xblk:
                    stry = -fcur * (xcur - xpre) / (fcur - fpre)
                else:
                    dpre = (fpre - fcur) / (xpre - xcur)
                    dblk = (fblk - fcur) / (xblk - xcur)
                    stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre))
                if 2.0 * abs(stry) < min(abs(spre), 3.0 * abs(sbis) - delta):
                    spre = scur
                    scur = stry
                else:
                    spre = sbis
                    scur = sbis
            else:
                spre = sbis
                scur = sbis
            xpre = xcur
            fpre = fcur
            if abs(scur) > delta:
                xcur += scur
            else:
                xcur += delta if sbis > 0.0 else -delta
            fcur = _event_at(scheme, model, phase, index, xcur, y, k1, p, ctx)[0]
    tau = xcur
    tau_last = -1.0
    y_last = y
    for _ in range(8):
        g, y_last = _event_at(scheme, model, phase, index, tau, y, k1, p, ctx)
        tau_last = tau
        if (f_start > 0.0 and g <= 0.0) or (f_start < 0.0 and g >= 0.0):
            break
        tau = min(h, tau + xtol)
    return tau, tau_last, y_last


@njit(cache=True)
def _finite(y: State) -> bool:
    for v in y:
        if not math.isfinite(v):
            return False
    return True


@njit(cache=True)
def integrate_phase(
    scheme: int, model: int, phase: int, t0: float, y: State, p: F64, ctx: Context
) -> tuple[float, State, int]:
    """hybrid.integrate_phase (continuous control, no t_stop): from ``(t0, y)`` to the first event.
    Returns (end time, end state, event index | TIMEOUT | DIVERGED)."""
    h = p[P_STEP] if phase == STANCE else p[P_FLIGHT_STEP]
    tol = p[P_EVENT_TOL]
    t = t0
    t_end = t0 + p[P_MAX_PHASE_TIME]
    k1, lift = _rhs(model, phase, y, p, ctx)
    values = _events(model, phase, y, lift, p, ctx)
    while t < t_end:
        y_new = _step(scheme, model, phase, y, k1, h, p, ctx)
        k_new, lift_new = _rhs(model, phase, y_new, p, ctx)
        values_new = _events(model, phase, y_new, lift_new, p, ctx)
        best = -1
        best_tau = math.inf
        best_last = -1.0
        best_state = y
        for i in range(len(values)):
            if values[i] > 0.0 and values_new[i] <= 0.0:
                tau, tau_last, y_last = _locate(
                    scheme, model, phase, i, y, k1, h, values[i], values_new[i], tol, p, ctx
                )
                if tau < best_tau:
                    best_tau = tau
                    best = i
                    best_last = tau_last
                    best_state = y_last
        if best >= 0:
            if best_tau >= h:
                y_event = y_new
            elif best_last == best_tau:  # the located point's state, already computed
                y_event = best_state
            else:
                y_event = _step(scheme, model, phase, y, k1, best_tau, p, ctx)
            return t + best_tau, y_event, best
        if not _finite(y_new):
            return t, y, DIVERGED
        t = t + h
        y = y_new
        k1 = k_new
        values = values_new
    return t, y, TIMEOUT


@njit(cache=True)
def _ballistic_phase(model: int, t0: float, y0: State, p: F64, ctx: Context) -> tuple[float, State, int]:
    """The flight of a one-leg model (RK8 scheme) with the accurate engine's event semantics: a crossing
    counts where an event function is > 0 at one point of the grid t0 + n h (h = P_FLIGHT_STEP, the
    simulator's step) and <= 0 at the next, the earliest one ends the phase, located by Brent on the
    exact flow. A dip between two grid points is missed, as by the accurate engine; so near grazing
    touchdowns (a common basin boundary) both engines agree on fall / no fall.

    The flow is exact, so grid points are only evaluated where an event could change sign: from each
    one the next ``floor(safe time / h)`` are skipped (``_safe_time``: bounds on the events' rates)."""
    h = p[P_FLIGHT_STEP]
    tol = p[P_EVENT_TOL]
    t_end = t0 + p[P_MAX_PHASE_TIME]
    values = _events(model, FLIGHT, y0, 0.0, p, ctx)
    n = 0
    y = y0
    while t0 + n * h < t_end:
        skip = math.inf
        for i in range(len(values)):
            skip = min(skip, _safe_time(model, i, y, values[i], p))
        jump = math.floor(skip / h * (1.0 - 1e-9)) if skip < math.inf else 1 << 40
        if jump >= 1:  # no sign change at the next `jump` grid points
            n = min(n + jump, math.ceil(p[P_MAX_PHASE_TIME] / h) + 1)
            y = _flow(model, y0, n * h, p)
            values = _events(model, FLIGHT, y, 0.0, p, ctx)
            continue
        y_new = _flow(model, y0, (n + 1) * h, p)
        values_new = _events(model, FLIGHT, y_new, 0.0, p, ctx)
        best = -1
        best_tau = math.inf
        best_last = -1.0
        best_state = y
        for i in range(len(values)):
            if values[i] > 0.0 and values_new[i] <= 0.0:
                tau, tau_last, y_last = _locate(
                    BALLISTIC, model, FLIGHT, i, y, y, h, values[i], values_new[i], tol, p, ctx
                )
                if tau < best_tau:
                    best_tau = tau
                    best = i
                    best_last = tau_last
                    best_state = y_last
        if best >= 0:
            if best_tau >= h:
                y_event = y_new
            elif best_last == best_tau:
                y_event = best_state
            else:
                y_event = _flow(model, y, best_tau, p)
            return t0 + n * h + best_tau, y_event, best
        n += 1
        y = y_new
        values = values_new
    return t0 + n * h, y, TIMEOUT


# ------------------------------------------------------------------------------------------------
# many strides: the stride loop inside numba, parallel over initial sections (basins, long runs)
# ------------------------------------------------------------------------------------------------


@njit(cache=True)
def _returned(x: F64, center: F64, radius: F64) -> bool:
    for j in range(x.size):
        if not abs(x[j] - center[j]) < radius[j]:
            return False
    return True


@njit(cache=True)
def _iterate_one(
    model: int, scheme: int, x0: F64, p: F64, max_strides: int, center: F64, radius: F64, use_center: bool,
    final: F64,
) -> tuple[int, int]:
    """(returned_at, fell_at) of one initial section; ``final`` gets the last section (NaN if fell)."""
    n = x0.size
    x = x0.copy()
    out = np.empty(n + 4)
    for k in range(1, max_strides + 1):
        if _stride(model, scheme, x, p, out) != 0:
            for j in range(n):
                final[j] = np.nan
            return -1, k
        for j in range(n):
            x[j] = out[j]
        if use_center and _returned(x, center, radius):
            for j in range(n):
                final[j] = x[j]
            return k, -1
    for j in range(n):
        final[j] = x[j]
    return 0, -1


# The entry points called from Python, one per (model, scheme): the codes must be compile-time
# constants inside, and a Python int argument is not one.


@njit(cache=True)
def actuated_stride(section: F64, p: F64, out: F64) -> int:
    """actuated-SLIP stride, RK4 replica; out = [v, delta, time, length, hip work]; returns the status."""
    return _actuated_stride(RK4, section, p, out)


@njit(cache=True)
def actuated_stride_rk8(section: F64, p: F64, out: F64) -> int:
    """actuated-SLIP stride, RK8 scheme."""
    return _actuated_stride(RK8, section, p, out)


@njit(cache=True)
def trunk_stride(section: F64, p: F64, out: F64) -> int:
    """Trunk-SLIP stride, RK4 replica; out = [v, delta, alpha, alpha_dot, time, length, hip work]."""
    return _trunk_stride(RK4, section, p, out)


@njit(cache=True)
def trunk_stride_rk8(section: F64, p: F64, out: F64) -> int:
    """Trunk-SLIP stride, RK8 scheme."""
    return _trunk_stride(RK8, section, p, out)


@njit(cache=True)
def biped_stride(section: F64, p: F64, out: F64) -> int:
    """Biped stride, RK4 replica; out = [P, time, length, hip work, damper work]."""
    return _biped_stride(RK4, section, p, out)


# The iterate kernels release the GIL: engines.py runs chunks of initial sections on a thread pool (one
# thread per core). numba's parallel=True/prange would do the same work but costs ~5 s more compilation
# per kernel (the parfor pipeline), for no speed-up on a loop whose iterations are whole stride runs.


@njit(nogil=True, cache=True)
def actuated_iterate(
    sections: F64, p: F64, max_strides: int, center: F64, radius: F64, use_center: bool, returned_at: I64,
    fell_at: I64, final: F64,
) -> None:
    """Each row of ``sections`` up to ``max_strides`` strides, stopping a row when it falls or
    (``use_center``) first lands within ``radius`` of ``center``; results into the output arrays."""
    for i in range(sections.shape[0]):
        returned_at[i], fell_at[i] = _iterate_one(
            ACTUATED, RK4, sections[i], p, max_strides, center, radius, use_center, final[i]
        )


@njit(nogil=True, cache=True)
def actuated_iterate_rk8(
    sections: F64, p: F64, max_strides: int, center: F64, radius: F64, use_center: bool, returned_at: I64,
    fell_at: I64, final: F64,
) -> None:
    """As :func:`actuated_iterate`, RK8 scheme."""
    for i in range(sections.shape[0]):
        returned_at[i], fell_at[i] = _iterate_one(
            ACTUATED, RK8, sections[i], p, max_strides, center, radius, use_center, final[i]
        )


@njit(nogil=True, cache=True)
def trunk_iterate(
    sections: F64, p: F64, max_strides: int, center: F64, radius: F64, use_center: bool, returned_at: I64,
    fell_at: I64, final: F64,
) -> None:
    """As :func:`actuated_iterate`, Trunk-SLIP, replica."""
    for i in range(sections.shape[0]):
        returned_at[i], fell_at[i] = _iterate_one(
            TRUNK, RK4, sections[i], p, max_strides, center, radius, use_center, final[i]
        )


@njit(nogil=True, cache=True)
def trunk_iterate_rk8(
    sections: F64, p: F64, max_strides: int, center: F64, radius: F64, use_center: bool, returned_at: I64,
    fell_at: I64, final: F64,
) -> None:
    """As :func:`actuated_iterate`, Trunk-SLIP, RK8 scheme."""
    for i in range(sections.shape[0]):
        returned_at[i], fell_at[i] = _iterate_one(
            TRUNK, RK8, sections[i], p, max_strides, center, radius, use_center, final[i]
        )


@njit(nogil=True, cache=True)
def biped_iterate(
    sections: F64, p: F64, max_strides: int, center: F64, radius: F64, use_center: bool, returned_at: I64,
    fell_at: I64, final: F64,
) -> None:
    """As :func:`actuated_iterate`, the biped (replica)."""
    for i in range(sections.shape[0]):
        returned_at[i], fell_at[i] = _iterate_one(
            BIPED, RK4, sections[i], p, max_strides, center, radius, use_center, final[i]
        )
