"""numba kernels of the fast stride engine: one hybrid integrator, three models, two schemes.

The right-hand sides, control laws, event functions, impact, touchdown states and section maps are the
scalar functions of ``slip_sim.models.*`` and ``slip_control.laws.*`` (floats and tuples in, tuples
out), which the accurate engine calls and which numba compiles where a kernel calls them
(:data:`COMPILED`). This file holds the engine around them: the parameter array and its slots, the
per-phase context, the compile-time dispatch over models and schemes, the RK8 scheme's exact ballistic
flight, and the integrator.

numba's on-disk cache (``cache=True``) is stamped with one hash of this file and of every file the
kernels compile (:mod:`slip_sim.fast.cache`): an edit to a model or law recompiles the kernels.

The integrator is the accurate engine's (``slip_sim.models.hybrid``) ported operation for operation:
a fixed step, the phase grid starting at the phase's first instant, every event function checked at
every step (all the models' events fire on a downward crossing), each crossing located by Brent's
method (a port of scipy's ``brentq``, which ``hybrid._locate`` calls) on the step map, the earliest
crossing ending the phase, then the same nudge past the crossing. The step map is the scheme:

* ``RK4`` (the replica): classical RK4 at the simulator's step and its event tolerance, CPython's
  hypot (the models' ``norm``), numpy's LAPACK solve at impacts: the accurate engine's numbers to the
  last bit. That is what lets central-difference Jacobians agree to 1e-6: the accurate engine's map
  carries ~1e-12 of event-location noise (its Brent tolerance), which a step of 1e-6 turns into ~1e-6
  in its eigenvalues (2-4e-5 for the biped); a replica reproduces that noise, any other scheme differs
  by it.
* ``RK8``: stance (and the biped's flight) on the 12-stage 8th-order DOP853 tableau with a step ~1/5
  of the spring's time constant, events to 1e-15 (a smooth map), libm's hypot (faster than CPython's);
  a crossing is first found on the step's cubic Hermite interpolant (its end states and rates: no
  integration), then polished by secant steps on the step map (Brent on the step map if they fail),
  about 3 steps per event instead of Brent's ~10. The one-leg models' flight is exact (``BALLISTIC``:
  the ballistic flow is the step map) with its events checked on the simulator's grid, skipping the
  grid points where no event can change sign (``_safe_time``), so grazing touchdowns fall out as in
  the accurate engine.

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
compiled kernel serves every parameter value of a sweep; ``slip_sim.fast.jit_engines`` builds it from a
simulator. The ground profile in the stride's frame follows the model's slots (from ``A_SIZE``,
``T_SIZE``, ``B_SIZE``), packed as :mod:`slip_sim.models.terrain` packs it.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numba import njit, types
from numba.extending import overload, register_jitable
from numpy.typing import NDArray

from slip_control.laws import biped as bl
from slip_control.laws import trunk_slip as tl
from slip_sim.fast.cache import stamp_cache
from slip_sim.models import actuated_slip as am
from slip_sim.models import biped as bm
from slip_sim.models import terrain as gm
from slip_sim.models import trunk_slip as tm
from slip_sim.models.common import Norm, State

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]
Context = tuple[float, float, float, float, float, float, float]

ACTUATED, TRUNK, BIPED = 0, 1, 2
STANCE, FLIGHT = 0, 1
# integrate_phase outcome codes besides an event index; TRIP: a touchdown at a step's riser (the stride's)
TIMEOUT, DIVERGED, TRIP = -1, -2, -3
EPS4 = 4.0 * 2.220446049250313e-16  # scipy brentq's rtol = 4 * machine epsilon
BRENT_MAXITER = 100  # scipy brentq's default

# parameter slots shared by every model: the step in stance and in flight (the replica uses the
# simulator's step for both), the phase time limit, the event-time tolerance of Brent's method
P_STEP, P_FLIGHT_STEP, P_MAX_PHASE_TIME, P_EVENT_TOL = 0, 1, 2, 3

# integration schemes (compile-time constants, like the model codes)
RK4, RK8 = 0, 1  # the accurate engine's classical RK4 (replica); 8th-order DOP853 tableau, fixed step
BALLISTIC = 2  # the RK8 scheme's flight (one-leg models): the exact ballistic flow as the "step map"

# actuated-SLIP: k_rel, dimensionless damping 2 zeta sqrt(k_rel), beta, tau
A_K, A_C, A_BETA, A_TAU = 4, 5, 6, 7
A_SIZE = 8

# Trunk-SLIP: physics (TrunkSlipParameters.constants order), stance law (0 proprioceptive 4.14,
# 1 exproprioceptive 4.15, 2 combined 4.17), leg reset (0 proprioceptive, 1 exproprioceptive)
T_G, T_M, T_I, T_L0, T_R0, T_K, T_C = 4, 5, 6, 7, 8, 9, 10
T_LAW, T_KP, T_KD, T_PHI_R, T_ALPHA_R = 11, 12, 13, 14, 15
T_KP_EXT, T_KD_EXT, T_KP_PRO, T_KD_PRO = 16, 17, 18, 19
T_RESET, T_THETA_R, T_BETA_R = 20, 21, 22
T_SIZE = 23
LAW_PROPRIOCEPTIVE, LAW_EXPROPRIOCEPTIVE, LAW_COMBINED = 0, 1, 2
RESET_PROPRIOCEPTIVE, RESET_EXPROPRIOCEPTIVE = 0, 1

# biped: physics (BipedParameters.constants order), hip floor, real-time gains (RealTimeLaw.gains
# order), base references, transition regulator, speed regulator
B_G, B_MB, B_ML, B_IB, B_IL, B_L0, B_R0, B_RL, B_K, B_C = 4, 5, 6, 7, 8, 9, 10, 11, 12, 13
B_HIP_FLOOR = 14
B_TRUNK_KP, B_TRUNK_KD, B_LEG_KP, B_LEG_KD, B_KVS, B_KVF, B_FSIS = 15, 16, 17, 18, 19, 20, 21
B_ALPHA_R0, B_PHI_DES0, B_V_DES0 = 22, 23, 24
B_TRANSITION, B_K_ALPHA, B_ALPHA_B, B_K_PHI, B_PHI_B = 25, 26, 27, 28, 29
B_SPEED, B_V_CMD, B_K_I, B_WINDOW = 30, 31, 32, 33
B_SIZE = 34
LEFT, RIGHT = bl.LEFT, bl.RIGHT  # the biped's stance-leg codes (0 = flight), the index of phi_l, phi_r

# the per-phase context tuple (what the accurate engine's closures hold): the foot position, and for
# the biped the stance leg (0 in flight), the swing leg and the references in effect; the height of the
# stance foot's ground
C_FOOT, C_STANCE, C_SWING, C_ALPHA_R, C_PHI_DES, C_V_DES, C_FOOT_Y = 0, 1, 2, 3, 4, 5, 6

# status of a stride kernel: 0 = completed, else 100 * (phase number, from 1) + (event code + 3)
STATUS_PHASE = 100
STATUS_OFFSET = 3


# ------------------------------------------------------------------------------------------------
# the model and law functions the kernels compile, and the cache stamp over their sources
# ------------------------------------------------------------------------------------------------

#: compiled inline at numba's IR level: the biped's law and dynamics (its hot path), and the functions
#: taking a ``norm`` (a compiled function as an argument, which only inlining keeps out of the machine
#: code: passed through a call, its address would make the kernels uncachable)
INLINED: tuple[Callable[..., Any], ...] = (
    bm.dynamics, bm.derivatives, bm.observation, bm.touchdown_height, bm.fall_margins, bl.hip_torques,
    bl.thesis_hip_torques, bm.section_values, am.stance_derivatives, am.section_values, tm.leg_geometry,
    tm.section_values,
)
#: every model and law function a kernel calls, directly or through another one
COMPILED: tuple[Callable[..., Any], ...] = (
    *INLINED,
    bm.mass_matrix, bm.contact_jacobian, bm.impact_rates, bm.foot_position, bm.touchdown_state,
    bl.touchdown_trunk_reference, bl.liftoff_landing_angle, bl.regulated_speed, bl.speed_integral,
    am.flight_derivatives, am.leg_angle, am.stance_events, am.flight_events, am.touchdown_state, am.stance_work,
    tm.stance_angles, tm.stance_derivatives, tm.flight_derivatives, tm.hip_height, tm.stance_events,
    tm.flight_events, tm.touchdown_state,
    tl.proprioceptive_torque, tl.exproprioceptive_torque, tl.combined_torque, tl.proprioceptive_landing_angle,
    gm.ground_height, gm.is_smooth, gm.tripped,
)
for _function in COMPILED:
    register_jitable(inline="always" if _function in INLINED else "never")(_function)

#: the files whose edits must recompile the kernels: this one, and those defining COMPILED
SOURCES: tuple[str, ...] = (
    __file__, *sorted({inspect.getfile(f) for f in COMPILED}),
)
SOURCE_HASH = stamp_cache(__file__, SOURCES)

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


def _combine(a: object, y0: object, b: object, k0: object, c: object, y1: object, d: object, k1: object) -> State:
    """``a y0 + b k0 + c y1 + d k1`` componentwise (the cubic Hermite interpolant of a step)."""
    raise NotImplementedError("only callable from numba-compiled code")


@overload(_combine)
def _overload_combine(
    a: object, y0: object, b: object, k0: object, c: object, y1: object, d: object, k1: object
) -> object:
    if not isinstance(y0, types.UniTuple):
        return None
    return _generate(
        "impl", "a: object, y0: object, b: object, k0: object, c: object, y1: object, d: object, k1: object",
        "a * y0[{i}] + b * k0[{i}] + c * y1[{i}] + d * k1[{i}]", y0.count,
    )


def _literal(code: object) -> int:
    """The value of a literal integer argument at typing time; -1 (no implementation) otherwise."""
    if not isinstance(code, types.IntegerLiteral):
        return -1
    return int(code.literal_value)


def _rhs(scheme: int, model: int, phase: int, y: State, p: F64, ctx: Context) -> tuple[State, float]:
    """Closed-loop right-hand side and the phase's liftoff function (0 in flight), with the scheme's
    hypot (``_NORMS``).

    ``scheme`` and ``model`` are compile-time constants at every call site: the dispatch happens at
    typing time, so a model's kernels contain only its own code (a run-time branch could not even be
    typed: the models' states have different lengths)."""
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
def _libm_hypot(a: float, b: float) -> float:
    """libm's hypot (what numba compiles math.hypot to)."""
    return math.hypot(a, b)


#: the ``norm`` the models' functions get from each scheme: CPython's hypot for the replica, libm's
#: (faster) for the RK8 scheme. Every function that passes a norm on is inlined (``inline="always"``,
#: :data:`INLINED`), so that the norm stays a compile-time constant.
_NORMS: dict[int, Norm] = {RK4: _py_hypot, RK8: _libm_hypot, BALLISTIC: _libm_hypot}


# ------------------------------------------------------------------------------------------------
# actuated-SLIP (slip_sim.models.actuated_slip); state (x, y, x_dot, y_dot)
# ------------------------------------------------------------------------------------------------


@njit(cache=True, inline="always")
def _actuated_rhs(phase: int, y: State, p: F64, ctx: Context, norm: Norm) -> tuple[State, float]:
    """The constant stance torque tau (ConstantStanceTorque) in stance, ballistic flight."""
    if phase == FLIGHT:
        return am.flight_derivatives(y), 0.0
    return am.stance_derivatives(y, p[A_TAU], ctx[C_FOOT], ctx[C_FOOT_Y], p[A_K], p[A_C], norm)


@njit(cache=True)
def _actuated_events(phase: int, y: State, lift: float, p: F64, ctx: Context) -> State:
    if phase == STANCE:
        return am.stance_events(y, lift, ctx[C_FOOT], ctx[C_FOOT_Y])
    return (*am.flight_events(y, p[A_BETA], p[A_SIZE:]), 1.0)  # the third entry pads flight's two events


@njit(cache=True)
def _actuated_flow(y: State, tau: float, p: F64) -> State:
    return (y[0] + y[2] * tau, y[1] + y[3] * tau - 0.5 * tau * tau, y[2], y[3] - tau)


@njit(cache=True)
def _actuated_safe_time(index: int, y: State, value: float, p: F64) -> float:
    if index == 2:  # the padding entry never crosses
        return math.inf
    if not gm.is_smooth(p[A_SIZE:]):  # a step or slope: no bound, check every grid point
        return 0.0
    return _quadratic_safe_time(abs(value), abs(y[3]), 1.0)  # y'' = -1 for both y - sin(beta) and y


@njit(cache=True, inline="always")
def _actuated_stride(scheme: int, section: F64, p: F64, out: F64, norm: Norm) -> int:
    """One stride from [v, delta]; out = [v, delta, stride time, stride length, hip work]."""
    beta = p[A_BETA]
    y = am.touchdown_state(section[0], section[1], beta)
    x0 = y[0]
    ctx = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    out[0] = np.nan
    out[1] = np.nan
    out[3] = np.nan
    out[4] = np.nan
    t, y, ev = integrate_phase(scheme, ACTUATED, STANCE, 0.0, y, p, ctx)
    if ev != 0:
        out[2] = t
        return STATUS_PHASE * 1 + ev + STATUS_OFFSET
    out[4] = am.stance_work(p[A_TAU], y, ctx[C_FOOT], ctx[C_FOOT_Y], beta)
    t, y, ev = _flight_phase(scheme, ACTUATED, t, y, p, ctx)
    out[2] = t
    if ev == 0 and gm.tripped(am.flight_events(y, beta, p[A_SIZE:])[0], p[A_SIZE:]):
        ev = TRIP
    if ev != 0:
        return STATUS_PHASE * 2 + ev + STATUS_OFFSET
    out[0], out[1] = am.section_values(y, norm)
    out[3] = y[0] - x0
    return 0


# ------------------------------------------------------------------------------------------------
# Trunk-SLIP (slip_sim.models.trunk_slip, slip_control.laws.trunk_slip); state
# (x, y, alpha, x_dot, y_dot, alpha_dot, hip work)
# ------------------------------------------------------------------------------------------------


@njit(cache=True)
def _trunk_constants(p: F64) -> tm.Constants:
    return p[T_G], p[T_M], p[T_I], p[T_L0], p[T_R0], p[T_K], p[T_C]


@njit(cache=True)
def _trunk_landing_angle(alpha: float, p: F64) -> float:
    """The leg reset (TrunkSlipController.landing_angle) in p[T_RESET]."""
    if p[T_RESET] == RESET_PROPRIOCEPTIVE:
        return tl.proprioceptive_landing_angle(p[T_THETA_R], alpha)
    return p[T_BETA_R]


@njit(cache=True)
def _trunk_torque(y: State, geometry: tm.Geometry, p: F64) -> float:
    """The stance law (TrunkSlipController.stance_torque) in p[T_LAW]; the exproprioceptive one
    measures alpha, alpha_dot (y[2], y[5]) only, and skips the leg angle."""
    law = p[T_LAW]
    if law == LAW_EXPROPRIOCEPTIVE:
        return tl.exproprioceptive_torque(p[T_KP], p[T_KD], p[T_ALPHA_R], y[2], y[5])
    alpha, alpha_dot, phi, phi_dot = tm.stance_angles(y, geometry)
    if law == LAW_PROPRIOCEPTIVE:
        return tl.proprioceptive_torque(p[T_KP], p[T_KD], p[T_PHI_R], phi, phi_dot)
    return tl.combined_torque(
        p[T_KP_EXT], p[T_KD_EXT], p[T_KP_PRO], p[T_KD_PRO], p[T_ALPHA_R], alpha, alpha_dot, phi, phi_dot
    )


@njit(cache=True, inline="always")
def _trunk_rhs(phase: int, y: State, p: F64, ctx: Context, norm: Norm) -> tuple[State, float]:
    if phase == FLIGHT:
        return tm.flight_derivatives(y, p[T_G]), 0.0
    geometry = tm.leg_geometry(y, ctx[C_FOOT], ctx[C_FOOT_Y], p[T_R0], norm)
    return tm.stance_derivatives(y, _trunk_torque(y, geometry, p), geometry, _trunk_constants(p))


@njit(cache=True)
def _trunk_events(phase: int, y: State, lift: float, p: F64, ctx: Context) -> State:
    if phase == STANCE:
        return tm.stance_events(y, lift, p[T_L0], p[T_R0], ctx[C_FOOT_Y])
    return tm.flight_events(y, _trunk_landing_angle(y[2], p), p[T_L0], p[T_R0], p[T_SIZE:])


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
    if not gm.is_smooth(p[T_SIZE:]):  # a step or slope: no bound, check every grid point
        return 0.0
    lever = p[T_R0]
    if index == 0 and p[T_RESET] == RESET_PROPRIOCEPTIVE:
        lever += p[T_L0]
    return _quadratic_safe_time(abs(value), abs(y[4]) + lever * w, p[T_G] + lever * w * w)


@njit(cache=True, inline="always")
def _trunk_stride(scheme: int, section: F64, p: F64, out: F64, norm: Norm) -> int:
    """One stride from [v, delta, alpha, alpha_dot]; out = [section (4), time, length, hip work]."""
    alpha = section[2]
    beta = _trunk_landing_angle(alpha, p)
    y = tm.touchdown_state(section[0], section[1], alpha, section[3], beta, p[T_L0], p[T_R0])
    x0 = y[0]
    ctx = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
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
    if ev == 0:
        touchdown = tm.flight_events(y, _trunk_landing_angle(y[2], p), p[T_L0], p[T_R0], p[T_SIZE:])[0]
        if gm.tripped(touchdown, p[T_SIZE:]):
            ev = TRIP
    if ev != 0:
        return STATUS_PHASE * 2 + ev + STATUS_OFFSET
    out[0], out[1], out[2], out[3] = tm.section_values(y, norm)
    out[5] = y[0] - x0
    return 0


# ------------------------------------------------------------------------------------------------
# biped (slip_sim.models.biped, slip_control.laws.biped); state
# (x, y, alpha, phi_l, phi_r, and their rates, hip work, damper dissipation)
# ------------------------------------------------------------------------------------------------


@njit(cache=True, inline="always")
def _biped_constants(p: F64) -> bm.Constants:
    return p[B_G], p[B_MB], p[B_ML], p[B_IB], p[B_IL], p[B_L0], p[B_R0], p[B_RL], p[B_K], p[B_C]


@njit(cache=True, inline="always")
def _biped_rhs(phase: int, y: State, p: F64, ctx: Context, norm: Norm) -> tuple[State, float]:
    """LayeredController.torques (the real-time law on the references in ctx) closing biped.derivatives."""
    stance = int(ctx[C_STANCE])
    gains = (p[B_TRUNK_KP], p[B_TRUNK_KD], p[B_LEG_KP], p[B_LEG_KD], p[B_KVS], p[B_KVF], p[B_FSIS] != 0.0)
    u_l, u_r = bl.hip_torques(stance, bm.observation(y), (ctx[C_ALPHA_R], ctx[C_PHI_DES], ctx[C_V_DES]), gains)
    return bm.derivatives(y, u_l, u_r, stance, ctx[C_FOOT], ctx[C_FOOT_Y], _biped_constants(p))


@njit(cache=True, inline="always")
def _biped_events(phase: int, y: State, lift: float, p: F64, ctx: Context) -> State:
    floor = p[B_HIP_FLOOR] * p[B_L0]
    if phase == STANCE:
        return (lift, *bm.fall_margins(y, floor, ctx[C_FOOT_Y]))
    terrain = p[B_SIZE:]
    first = bm.touchdown_height(y, int(ctx[C_SWING]), p[B_L0], terrain)
    return (first, *bm.fall_margins(y, floor, gm.ground_height(y[0], terrain)))


@njit(cache=True)
def _biped_impact(y: State, leg: int, foot_x: float, foot_y: float, p: F64) -> State:
    """biped.impact on the 12-state (the work accumulators carried over)."""
    return y[:5] + bm.impact_rates(y, leg, foot_x, foot_y, _biped_constants(p)) + y[10:]


@njit(cache=True)
def _biped_fail(out: F64, n: int, t: float, y: State, half_stride: int, flight: int, ev: int) -> int:
    out[n] = t
    out[n + 1] = y[0]
    out[n + 2] = y[10]
    out[n + 3] = y[11]
    return STATUS_PHASE * (2 * half_stride + 1 + flight) + ev + STATUS_OFFSET


@njit(cache=True, inline="always")
def _biped_stride(scheme: int, section: F64, p: F64, out: F64, norm: Norm) -> int:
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
        v_des = bl.regulated_speed(p[B_V_CMD], p[B_K_I], integral)
    l0 = p[B_L0]
    physical = (section[0], section[1], section[2], section[3], section[4], section[5], section[6])
    y = bm.touchdown_state(physical, l0) + (0.0, 0.0)  # noqa: RUF005 (numba: y is assigned again below)
    x0 = y[0]
    if transition:  # TransitionRegulator.on_touchdown at the section (left)
        alpha_r = bl.touchdown_trunk_reference(p[B_ALPHA_B], p[B_K_ALPHA], y[5], v_des)
    for i in range(n):
        out[i] = np.nan
    t = 0.0
    leg = LEFT
    foot_x = bm.foot_position(y, LEFT, l0)
    foot_y = 0.0
    terrain = p[B_SIZE:]
    for half_stride in range(2):
        ctx = (foot_x, float(leg), 0.0, alpha_r, phi_des, v_des, foot_y)
        t, y, ev = integrate_phase(scheme, BIPED, STANCE, t, y, p, ctx)
        if ev != 0:
            return _biped_fail(out, n, t, y, half_stride, 0, ev)
        if transition:  # TransitionRegulator.on_liftoff
            phi_des = bl.liftoff_landing_angle(p[B_PHI_B], p[B_K_PHI], y[5])
        swing = RIGHT if leg == LEFT else LEFT
        ctx = (foot_x, 0.0, float(swing), alpha_r, phi_des, v_des, foot_y)
        t, y, ev = integrate_phase(scheme, BIPED, FLIGHT, t, y, p, ctx)
        if ev == 0 and gm.tripped(bm.touchdown_height(y, swing, l0, terrain), terrain):
            ev = TRIP
        if ev != 0:
            return _biped_fail(out, n, t, y, half_stride, 1, ev)
        foot_x = bm.foot_position(y, swing, l0)
        foot_y = gm.ground_height(foot_x, terrain)
        y = _biped_impact(y, swing, foot_x, foot_y, p)
        leg = swing
        if leg == RIGHT and transition:
            alpha_r = bl.touchdown_trunk_reference(p[B_ALPHA_B], p[B_K_ALPHA], y[5], v_des)
    length = y[0] - x0
    if speed:  # SpeedRegulator.on_stride
        integral = bl.speed_integral(p[B_V_CMD], p[B_WINDOW], integral, length / t)
    values = bm.section_values(y, norm)
    for i in range(7):
        out[i] = values[i]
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
def _overload_rhs(scheme: Any, model: Any, phase: Any, y: Any, p: Any, ctx: Any) -> object:
    kernel = _RHS.get(_literal(model))
    norm = _NORMS.get(_literal(scheme))
    if kernel is None or norm is None:
        return None

    def impl(scheme: Any, model: Any, phase: Any, y: Any, p: Any, ctx: Any) -> object:
        return kernel(phase, y, p, ctx, norm)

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
    norm = _NORMS.get(_literal(scheme))
    if kernel is None or norm is None:
        return None

    def impl(model: Any, scheme: Any, section: Any, p: Any, out: Any) -> object:
        return kernel(scheme, section, p, out, norm)

    return impl


# ------------------------------------------------------------------------------------------------
# the hybrid integrator (slip_sim.models.hybrid, continuous control)
# ------------------------------------------------------------------------------------------------


@njit(cache=True, inline="always")
def _rk4(model: int, phase: int, y: State, k1: State, h: float, p: F64, ctx: Context) -> State:
    """hybrid.rk4_step, the first stage ``k1 = f(y)`` already known."""
    half = 0.5 * h
    k2 = _rhs(RK4, model, phase, _axpy(y, half, k1), p, ctx)[0]
    k3 = _rhs(RK4, model, phase, _axpy(y, half, k2), p, ctx)[0]
    k4 = _rhs(RK4, model, phase, _axpy(y, h, k3), p, ctx)[0]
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
        lines.append(f"    k{stage + 1} = _rhs(RK8, model, phase, ({point},), p, ctx)[0]")
    lines.append(f"    return ({', '.join(combination(b, dop853.N_STAGES, i) for i in range(n))},)")
    namespace: dict[str, Any] = {"_rhs": _rhs, "RK8": RK8}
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
    lift = _rhs(scheme, model, phase, y_tau, p, ctx)[1] if phase == STANCE and index == 0 else 0.0
    return _events(model, phase, y_tau, lift, p, ctx)[index], y_tau


@njit(cache=True, inline="always")
def _hermite(y0: State, k0: State, y1: State, k1: State, h: float, tau: float) -> State:
    """The cubic Hermite interpolant at ``tau`` of a step of length ``h`` from its end states and rates."""
    s = tau / h
    r = 1.0 - s
    return _combine((1.0 + 2.0 * s) * r * r, y0, h * s * r * r, k0, s * s * (3.0 - 2.0 * s), y1, -h * s * s * r, k1)


@njit(cache=True)
def _guide_at(
    scheme: int, model: int, phase: int, index: int, tau: float, y: State, k1: State, y_end: State, k_end: State,
    h: float, p: F64, ctx: Context,
) -> float:
    """Event ``index`` on the step's cubic Hermite interpolant (no integration: a guess of the crossing)."""
    y_tau = _hermite(y, k1, y_end, k_end, h, tau)
    lift = _rhs(scheme, model, phase, y_tau, p, ctx)[1] if phase == STANCE and index == 0 else 0.0
    return _events(model, phase, y_tau, lift, p, ctx)[index]


@njit(cache=True)
def _brent(
    scheme: int, model: int, phase: int, index: int, y: State, k1: State, y_end: State, k_end: State, h: float,
    f_start: float, f_end: float, xtol: float, guided: bool, p: F64, ctx: Context,
) -> float:
    """scipy's brentq (Zeros/brentq.c, rtol 4 eps, 100 iterations) on [0, h] for event ``index`` on the
    step map (``guided`` False) or on the step's interpolant (True); ``f_start``/``f_end``: its values at
    both ends of the step (the same for both: the interpolant meets the step map there)."""
    xpre = 0.0
    xcur = h
    fpre = f_start
    fcur = f_end
    xblk = 0.0
    fblk = 0.0
    spre = 0.0
    scur = 0.0
    if fpre == 0.0:
        return xpre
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
        if guided:
            fcur = _guide_at(scheme, model, phase, index, xcur, y, k1, y_end, k_end, h, p, ctx)
        else:
            fcur = _event_at(scheme, model, phase, index, xcur, y, k1, p, ctx)[0]
    return xcur


@njit(cache=True)
def _polish(
    scheme: int, model: int, phase: int, index: int, y: State, k1: State, y_end: State, k_end: State, h: float,
    f_start: float, f_end: float, xtol: float, p: F64, ctx: Context,
) -> float:
    """The crossing on the step map from a guess: Brent on the step's interpolant (cheap), then secant
    steps on the step map (the first with the interpolant's slope) until a step is below the tolerance.
    Returns the crossing, or -1 when the secant steps leave the step or do not settle in 6."""
    t0 = _brent(scheme, model, phase, index, y, k1, y_end, k_end, h, f_start, f_end, xtol, True, p, ctx)
    g0 = _event_at(scheme, model, phase, index, t0, y, k1, p, ctx)[0]
    if g0 == 0.0:
        return t0
    d = 1e-6 * h
    slope = (_guide_at(scheme, model, phase, index, t0 + d, y, k1, y_end, k_end, h, p, ctx)
             - _guide_at(scheme, model, phase, index, t0 - d, y, k1, y_end, k_end, h, p, ctx)) / (2.0 * d)
    if slope == 0.0 or not math.isfinite(slope):
        return -1.0
    t1 = t0 - g0 / slope
    for _ in range(6):
        if not 0.0 <= t1 <= h:
            return -1.0
        if abs(t1 - t0) < (xtol + EPS4 * abs(t1)) / 2.0:
            return t1
        g1 = _event_at(scheme, model, phase, index, t1, y, k1, p, ctx)[0]
        if g1 == 0.0:
            return t1
        if g1 == g0:
            return -1.0
        t0, g0, t1 = t1, g1, t1 - g1 * (t1 - t0) / (g1 - g0)
    return -1.0


@njit(cache=True)
def _locate(
    scheme: int, model: int, phase: int, index: int, y: State, k1: State, y_end: State, k_end: State, h: float,
    f_start: float, f_end: float, xtol: float, p: F64, ctx: Context,
) -> tuple[float, float, State]:
    """hybrid._locate: the crossing of event ``index`` in the step from ``y`` (rate ``k1``) to ``y_end``
    (rate ``k_end``), then the nudge past it. ``f_start``/``f_end``: the event's values at both ends.
    The replica runs scipy's brentq on the step map as the accurate engine does (each evaluation a
    step); RK8 finds the same crossing from the step's interpolant and a few secant steps on the step
    map (Brent on the step map where they fail). Returns the crossing ``tau`` and the last point
    evaluated (``tau_last``, its state), which is the event state when ``tau_last == tau``."""
    if f_end == 0.0:
        return h, -1.0, y
    tau = -1.0
    if scheme == RK8:
        tau = _polish(scheme, model, phase, index, y, k1, y_end, k_end, h, f_start, f_end, xtol, p, ctx)
    if tau < 0.0:
        tau = _brent(scheme, model, phase, index, y, k1, y_end, k_end, h, f_start, f_end, xtol, False, p, ctx)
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
    k1, lift = _rhs(scheme, model, phase, y, p, ctx)
    values = _events(model, phase, y, lift, p, ctx)
    while t < t_end:
        y_new = _step(scheme, model, phase, y, k1, h, p, ctx)
        k_new, lift_new = _rhs(scheme, model, phase, y_new, p, ctx)
        values_new = _events(model, phase, y_new, lift_new, p, ctx)
        best = -1
        best_tau = math.inf
        best_last = -1.0
        best_state = y
        for i in range(len(values)):
            if values[i] > 0.0 and values_new[i] <= 0.0:
                tau, tau_last, y_last = _locate(
                    scheme, model, phase, i, y, k1, y_new, k_new, h, values[i], values_new[i], tol, p, ctx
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
                    BALLISTIC, model, FLIGHT, i, y, y, y_new, y_new, h, values[i], values_new[i], tol, p, ctx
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
    return _stride(ACTUATED, RK4, section, p, out)


@njit(cache=True)
def actuated_stride_rk8(section: F64, p: F64, out: F64) -> int:
    """actuated-SLIP stride, RK8 scheme."""
    return _stride(ACTUATED, RK8, section, p, out)


@njit(cache=True)
def trunk_stride(section: F64, p: F64, out: F64) -> int:
    """Trunk-SLIP stride, RK4 replica; out = [v, delta, alpha, alpha_dot, time, length, hip work]."""
    return _stride(TRUNK, RK4, section, p, out)


@njit(cache=True)
def trunk_stride_rk8(section: F64, p: F64, out: F64) -> int:
    """Trunk-SLIP stride, RK8 scheme."""
    return _stride(TRUNK, RK8, section, p, out)


@njit(cache=True)
def biped_stride(section: F64, p: F64, out: F64) -> int:
    """Biped stride, RK4 replica; out = [P, time, length, hip work, damper work]."""
    return _stride(BIPED, RK4, section, p, out)


@njit(cache=True)
def biped_stride_rk8(section: F64, p: F64, out: F64) -> int:
    """Biped stride, RK8 scheme in stance and flight (the swing leg's dynamics have no closed form)."""
    return _stride(BIPED, RK8, section, p, out)


# The iterate kernels release the GIL: engines.py runs chunks of initial sections on a thread pool (one
# thread per core). numba's parallel=True/prange would do the same work but costs ~5 s more compilation
# per kernel (the parfor pipeline), for no speed-up on a loop whose iterations are whole stride runs.


# The iterate entry points, one per (model, scheme) like the stride ones: alike but for the two codes,
# which must be compile-time constants inside (a factory's closures would share one cache entry).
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


@njit(nogil=True, cache=True)
def biped_iterate_rk8(
    sections: F64, p: F64, max_strides: int, center: F64, radius: F64, use_center: bool, returned_at: I64,
    fell_at: I64, final: F64,
) -> None:
    """As :func:`actuated_iterate`, the biped, RK8 scheme."""
    for i in range(sections.shape[0]):
        returned_at[i], fell_at[i] = _iterate_one(
            BIPED, RK8, sections[i], p, max_strides, center, radius, use_center, final[i]
        )
