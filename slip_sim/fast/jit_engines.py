"""The fast engines: a simulator's parameters packed into one float64 array, the jitted kernels of
:mod:`slip_sim.fast.kernels` behind the accurate engines' ``stride`` interface.

Two schemes:

* ``"replica"``: the accurate engine's own discretisation (RK4 at the simulator's step, Brent to its
  event tolerance, CPython's hypot, numpy's LAPACK solve at the biped's impacts), compiled. Same
  results to the last bit (tested). The biped's default: its accurate fixed point moves by 6e-9 and
  its eigenvalues by ~4e-5 between steps 1e-3 and 5e-4 s (measured), so nothing but a replica can
  agree with it to 1e-8 / 1e-6; and its falls are events on the accurate engine's 1 ms grid, which
  only a scheme checking that grid reproduces near a fall boundary. ``BipedEngine(sim, "rk8")``
  (opt-in) runs the biped's stance and flight on the RK8 tableau at 0.2 / omega (~12 ms): fixed point
  within 6.2e-9 of the accurate engine's (4.8e-11 of a 1 ms RK8 reference), eigenvalue moduli within
  3e-8 of that reference, 2.9x the replica's speed (``bench/biped_rk8.py``); its events are checked
  every 12 ms, so a fall by a shallow dip of the hip below its floor can come a stride earlier or later
  than the accurate engine's (fall boundaries move by more than 1e-5: not for basins).
* ``"rk8"`` (actuated-SLIP and Trunk-SLIP default): the same models, phases, events and sections with
  stance on a fixed-step 8th-order Runge-Kutta scheme (the DOP853 tableau, step ``RK8_STEP / omega``,
  omega the fastest rate of the stance dynamics) and flight exact (ballistic), its events checked on
  the accurate engine's own grid (so grazing touchdowns, a common basin boundary, come out the same);
  events to 1e-15, found on each step's cubic Hermite interpolant and polished by secant steps on the
  step map. ~10-20x faster than the replica, and closer to the exact solution than the accurate
  engine: fixed points within ~1e-11 of it (2e-9 for the unstable case a); eigenvalues see
  :mod:`slip_sim.fast`.
"""

from __future__ import annotations

import copy
import math
import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

import slip_sim.fast.kernels as kn
from slip_control.laws.actuated_slip import ConstantStanceTorque
from slip_control.laws.biped import LayeredController, RealTimeLaw, SpeedRegulator, TransitionRegulator
from slip_control.laws.trunk_slip import (
    CombinedStancePD,
    ExproprioceptiveLegReset,
    ExproprioceptiveStancePD,
    ProprioceptiveLegReset,
    ProprioceptiveStancePD,
    TrunkSlipController,
)
from slip_sim.fast.cache import compiles_on_call
from slip_sim.models import actuated_slip, biped, trunk_slip
from slip_sim.models.actuated_slip import ActuatedSlip
from slip_sim.models.biped import Biped
from slip_sim.models.common import StrideResult
from slip_sim.models.hybrid import ControlMode, IntegratorSettings
from slip_sim.models.terrain import TRIP_REASON
from slip_sim.models.trunk_slip import TrunkSlip

Vector = NDArray[np.float64]
StrideKernel = Callable[[Vector, Vector, Vector], int]
IterateKernel = Callable[..., None]

#: RK8 stance step = RK8_STEP / omega, omega the fastest rate of the stance dynamics (the leg spring
#: sqrt(k/m) at every shipped configuration; see _trunk_rate): ~30 steps per period of the spring. Fixed
#: points within 2e-11 (4e-10 for the unstable case a) of a reference 1e-15-accurate in event time and
#: with an 8x finer RK4 step, at the shipped configurations.
RK8_STEP = 0.2
RK8_EVENT_TOLERANCE = 1e-15


@dataclass
class IterateResult:
    """Outcome of ``FastEngine.iterate`` for N initial sections.

    returned_at: (N,) first stride k >= 1 with |section_k - center| < radius componentwise, -1 if the
      run fell, 0 if it neither fell nor returned within max_strides (always 0 without a center).
    fell_at: (N,) stride index (from 1) of the fall, -1 if none.
    final: (N, n) last section reached (a NaN row if it fell).
    """

    returned_at: NDArray[np.int64]
    fell_at: NDArray[np.int64]
    final: Vector


def threads() -> int:
    """Threads ``iterate`` uses: NUMBA_NUM_THREADS when set, else the cores this process may run on."""
    env = os.environ.get("NUMBA_NUM_THREADS", "")
    if env.isdigit() and int(env) > 0:
        return int(env)
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def _event_name(code: int, names: tuple[str, ...]) -> str:
    if code == kn.TIMEOUT:
        return "timeout"
    if code == kn.DIVERGED:
        return "diverged"
    return names[code]


#: the compiled entry points of each (model, RK8?): kernels.py has one per model and scheme, its codes
#: compile-time constants
_KERNELS: dict[tuple[str, bool], tuple[StrideKernel, IterateKernel]] = {
    ("actuated", False): (kn.actuated_stride, kn.actuated_iterate),
    ("actuated", True): (kn.actuated_stride_rk8, kn.actuated_iterate_rk8),
    ("trunk", False): (kn.trunk_stride, kn.trunk_iterate),
    ("trunk", True): (kn.trunk_stride_rk8, kn.trunk_iterate_rk8),
    ("biped", False): (kn.biped_stride, kn.biped_iterate),
    ("biped", True): (kn.biped_stride_rk8, kn.biped_iterate_rk8),
}


class _Engine:
    """Shared wrapper: a jitted stride kernel, its iterate kernel, the parameter array ``params`` (the
    kernels' only model input: a new engine per parameter value reuses the compiled code), and the
    reasons of falls. Each model's engine ends its ``__init__`` alike (its parameters, its kernels
    from :data:`_KERNELS`) and has a ``supported`` of the same shape: which laws it has a fast form of."""

    section_names: tuple[str, ...]
    scheme: str
    params: Vector  # the model's slots, then the ground in the stride's frame (flat unless a sim's terrain)
    size: int  # the model's slots (the ground profile starts here)
    extra: int  # kernel outputs after the section: stride time, stride length, hip work (, damper work)
    _stride_kernel: StrideKernel
    _iterate_kernel: IterateKernel

    def _reason(self, phase: int, event: int) -> str:
        raise NotImplementedError

    @property
    def _n(self) -> int:
        return len(self.section_names)

    @property
    def kernel_name(self) -> str:
        """Its stride kernel's name, one per model and scheme: every engine of that name runs the same
        compiled code (a new parameter value compiles nothing)."""
        return str(self._stride_kernel.__name__)  # (a numba dispatcher keeps its function's name)

    @property
    def stride_compiles(self) -> bool:
        """Whether the first :meth:`stride` compiles its kernel (not compiled in this process, nor in
        numba's on-disk cache for these sources): ~30 s of CPU for the biped's replica."""
        return compiles_on_call(self._stride_kernel)

    def params_on(self, terrain: Vector) -> Vector:
        """The parameter array with ``terrain`` (packed, in the stride's frame) as the ground."""
        return np.concatenate([self.params[: self.size], np.asarray(terrain, dtype=np.float64)])

    def stride(self, section: Vector, terrain: Vector | None = None) -> StrideResult:
        """One application of the section map, as the accurate engine's ``stride`` (``events`` empty),
        on ``terrain`` (packed, in the stride's frame; default the ground in ``params``)."""
        x = np.ascontiguousarray(section, dtype=np.float64)
        n = self._n
        if x.shape != (n,):
            raise ValueError(f"section must have shape ({n},), got {x.shape}")
        out = np.empty(n + self.extra)
        status = self._stride_kernel(x, self.params if terrain is None else self.params_on(terrain), out)
        if status == 0:
            return StrideResult(out[:n], False, "", float(out[n]), float(out[n + 1]), float(out[n + 2]))
        phase, code = divmod(status, kn.STATUS_PHASE)
        event = code - kn.STATUS_OFFSET
        reason = TRIP_REASON if event == kn.TRIP else self._reason(phase, event)
        return StrideResult(np.full(n, np.nan), True, reason, float(out[n]), float(out[n + 1]), float(out[n + 2]))

    def iterate(
        self,
        sections: Vector,
        max_strides: int,
        center: Vector | None = None,
        radius: Vector | None = None,
    ) -> IterateResult:
        """Run each row of ``sections`` (N, n) up to ``max_strides`` strides, the stride loop inside
        numba, rows in parallel (one thread per core, :func:`threads`); a row stops when it falls or,
        with ``center``, when it first returns to within ``radius`` of ``center`` (componentwise,
        strict). ``radius`` may be a scalar or an (n,) array (``inf`` for components that do not count).
        Every stride sees the same ground in its own frame (``params``'s: flat unless the simulator had
        a terrain); a course of uneven ground is :mod:`slip_sim.analysis.robustness`'s, stride by stride."""
        n = len(self.section_names)
        x = np.ascontiguousarray(np.asarray(sections, dtype=np.float64))
        if x.ndim == 1:
            x = x.reshape(1, -1)
        if x.ndim != 2 or x.shape[1] != n:
            raise ValueError(f"sections must have shape (N, {n}), got {np.shape(sections)}")
        if int(max_strides) < 0:
            raise ValueError(f"max_strides={max_strides} must be >= 0")
        use_center = center is not None
        if center is not None:
            if radius is None:
                raise ValueError("iterate: a center needs a radius")
            c = np.ascontiguousarray(np.asarray(center, dtype=np.float64).reshape(n))
            r = np.ascontiguousarray(np.broadcast_to(np.asarray(radius, dtype=np.float64), (n,)))
        else:
            c = np.zeros(n)
            r = np.zeros(n)
        count = x.shape[0]
        returned_at = np.zeros(count, dtype=np.int64)
        fell_at = np.full(count, -1, dtype=np.int64)
        final = np.empty_like(x)
        kernel, params, strides = self._iterate_kernel, self.params, int(max_strides)

        def run(lo: int, hi: int) -> None:  # the kernel releases the GIL
            kernel(x[lo:hi], params, strides, c, r, use_center, returned_at[lo:hi], fell_at[lo:hi], final[lo:hi])

        workers = min(threads(), count)
        if workers <= 1:
            run(0, count)
        else:
            # small chunks, handed out as threads free up: the work per row varies (falls are quick)
            size = max(1, math.ceil(count / (8 * workers)))
            with ThreadPoolExecutor(max_workers=workers) as pool:
                for future in [pool.submit(run, lo, min(lo + size, count)) for lo in range(0, count, size)]:
                    future.result()
        return IterateResult(returned_at, fell_at, final)


def _common(settings: IntegratorSettings, size: int, scheme: str, omega: float, terrain: Vector) -> Vector:
    """The shared slots (the replica takes the simulator's settings, RK8 its own steps), the model's
    zeroed, then the ground ``terrain`` (packed)."""
    p = np.concatenate([np.zeros(size), np.asarray(terrain, dtype=np.float64)])
    p[kn.P_MAX_PHASE_TIME] = settings.max_phase_time
    if scheme == "replica":
        p[kn.P_STEP] = settings.step
        p[kn.P_FLIGHT_STEP] = settings.step
        p[kn.P_EVENT_TOL] = settings.event_time_tolerance
    else:
        p[kn.P_STEP] = RK8_STEP / omega
        p[kn.P_FLIGHT_STEP] = settings.step  # the accurate engine's event grid (flight is exact)
        p[kn.P_EVENT_TOL] = RK8_EVENT_TOLERANCE
    return p


class ActuatedSlipEngine(_Engine):
    """actuated-SLIP with a constant stance torque (:class:`ConstantStanceTorque`)."""

    extra = 3

    def __init__(self, sim: ActuatedSlip, scheme: str = "rk8") -> None:
        self.section_names = tuple(sim.section_names)
        self.scheme = scheme
        q = sim.params
        self.size = kn.A_SIZE
        p = _common(sim.settings, kn.A_SIZE, scheme, _spring_rate(q.relative_stiffness, q.damping, 1.0), sim.terrain)
        p[kn.A_K] = q.relative_stiffness
        p[kn.A_C] = q.damping
        p[kn.A_BETA] = q.landing_angle
        p[kn.A_TAU] = float(sim.law.hip_torque)  # type: ignore[attr-defined]
        self.params = p
        self._stride_kernel, self._iterate_kernel = _KERNELS["actuated", scheme == "rk8"]

    def _reason(self, phase: int, event: int) -> str:
        names = actuated_slip.STANCE_EVENTS if phase == 1 else actuated_slip.FLIGHT_EVENTS
        return f"{'stance' if phase == 1 else 'flight'} ended by {_event_name(event, names)}"


_TRUNK_STANCE = (ProprioceptiveStancePD, ExproprioceptiveStancePD, CombinedStancePD)


def _spring_rate(k: float, c: float, m: float) -> float:
    """|lambda|max of m s^2 + c s + k = 0: sqrt(k/m) underdamped, the fast real root overdamped."""
    k, c = abs(k) / m, abs(c) / m
    if c * c <= 4.0 * k:
        return math.sqrt(k)
    return 0.5 * c + math.sqrt(0.25 * c * c - k)


def _trunk_controller(sim: TrunkSlip) -> TrunkSlipController:
    """The Trunk-SLIP stride map's controller as the engine compiles it (the models take any controller)."""
    if not isinstance(sim.controller, TrunkSlipController):
        raise TypeError(f"the fast engine compiles a TrunkSlipController, not {type(sim.controller).__name__}")
    return sim.controller


def _layered_controller(sim: Biped) -> LayeredController:
    """The biped stride map's controller as the engine compiles it (the models take any controller)."""
    if not isinstance(sim.controller, LayeredController):
        raise TypeError(f"the fast engine compiles a LayeredController, not {type(sim.controller).__name__}")
    return sim.controller


def _trunk_rate(sim: TrunkSlip) -> float:
    """The fastest rate (1/s) of Trunk-SLIP's stance dynamics: the leg's spring-damper on the mass, and
    the PD pitch loop the stance law closes on the inertia (sum of |K_p|, sum of |K_d|)."""
    q = sim.params
    stance = _trunk_controller(sim).stance
    if isinstance(stance, CombinedStancePD):
        kp = abs(stance.kp_ext) + abs(stance.kp_pro)
        kd = abs(stance.kd_ext) + abs(stance.kd_pro)
    else:
        kp = abs(getattr(stance, "kp", 0.0))
        kd = abs(getattr(stance, "kd", 0.0))
    return max(_spring_rate(q.stiffness, q.damping, q.mass), _spring_rate(kp, kd, q.inertia))
_TRUNK_RESET = (ProprioceptiveLegReset, ExproprioceptiveLegReset)


class TrunkSlipEngine(_Engine):
    """Trunk-SLIP under a :class:`TrunkSlipController` built from the chapter-4 laws: any stance law
    (4.14, 4.15, 4.17) with any leg reset, i.e. cases a, b, c, d and combined."""

    extra = 3

    def __init__(self, sim: TrunkSlip, scheme: str = "rk8") -> None:
        self.section_names = tuple(sim.section_names)
        self.scheme = scheme
        q = sim.params
        self.size = kn.T_SIZE
        p = _common(sim.settings, kn.T_SIZE, scheme, _trunk_rate(sim), sim.terrain)
        p[kn.T_G : kn.T_C + 1] = q.constants()
        ctrl = _trunk_controller(sim)
        stance, flight = ctrl.stance, ctrl.flight
        if isinstance(stance, ProprioceptiveStancePD):
            p[kn.T_LAW], p[kn.T_KP], p[kn.T_KD] = kn.LAW_PROPRIOCEPTIVE, stance.kp, stance.kd
            p[kn.T_PHI_R] = stance.stance_reference
        elif isinstance(stance, ExproprioceptiveStancePD):
            p[kn.T_LAW], p[kn.T_KP], p[kn.T_KD] = kn.LAW_EXPROPRIOCEPTIVE, stance.kp, stance.kd
            p[kn.T_ALPHA_R] = stance.trunk_reference
        elif isinstance(stance, CombinedStancePD):
            p[kn.T_LAW], p[kn.T_ALPHA_R] = kn.LAW_COMBINED, stance.trunk_reference
            p[kn.T_KP_EXT], p[kn.T_KD_EXT] = stance.kp_ext, stance.kd_ext
            p[kn.T_KP_PRO], p[kn.T_KD_PRO] = stance.kp_pro, stance.kd_pro
        else:
            raise TypeError(f"no fast form of the stance law {type(stance).__name__}")
        if isinstance(flight, ProprioceptiveLegReset):
            p[kn.T_RESET], p[kn.T_THETA_R] = kn.RESET_PROPRIOCEPTIVE, flight.leg_reference
        elif isinstance(flight, ExproprioceptiveLegReset):
            p[kn.T_RESET], p[kn.T_BETA_R] = kn.RESET_EXPROPRIOCEPTIVE, flight.landing_angle_reference
        else:
            raise TypeError(f"no fast form of the leg reset {type(flight).__name__}")
        self.params = p
        self._stride_kernel, self._iterate_kernel = _KERNELS["trunk", scheme == "rk8"]

    @staticmethod
    def supported(sim: TrunkSlip) -> bool:
        ctrl = sim.controller
        return (
            type(ctrl) is TrunkSlipController
            and type(ctrl.stance) in _TRUNK_STANCE
            and type(ctrl.flight) in _TRUNK_RESET
        )

    def _reason(self, phase: int, event: int) -> str:
        if phase == 1:
            return f"stance ended by {_event_name(event, trunk_slip.STANCE_EVENTS)}"
        return f"flight ended by {_event_name(event, trunk_slip.FLIGHT_EVENTS)}"


def _biped_rate(sim: Biped) -> float:
    """The fastest rate (1/s) of the biped's dynamics: the leg spring-damper on the whole mass, and the
    real-time law's PD loops on the trunk's and a thigh's inertia about the hip (~20 1/s for biped.yaml)."""
    q = sim.params
    trunk_kp, trunk_kd, leg_kp, leg_kd = (abs(g) for g in _layered_controller(sim).real_time.gains[:4])
    mass = q.body_mass + 2.0 * q.leg_mass
    trunk = q.body_inertia + q.body_mass * q.hip_to_body_com ** 2
    thigh = q.leg_inertia + q.leg_mass * q.hip_to_leg_com ** 2
    return max(_spring_rate(q.stiffness, q.damping, mass), _spring_rate(trunk_kp, trunk_kd, trunk),
               _spring_rate(leg_kp, leg_kd, thigh))


class BipedEngine(_Engine):
    """The biped under a :class:`LayeredController` (real-time law, optional transition and speed
    regulators; the section carries their memory as ``Biped.section_names``), continuous control; the
    replica scheme (default) or RK8 (stance and flight, no exact flight: the swing leg moves)."""

    extra = 4  # + damper dissipation of the stride (J)

    def __init__(self, sim: Biped, scheme: str = "replica") -> None:
        if scheme not in ("replica", "rk8"):
            raise ValueError(f"the biped's fast engine schemes are replica and rk8, not {scheme!r}")
        self.section_names = tuple(sim.section_names)
        self.scheme = scheme
        self.size = kn.B_SIZE
        p = _common(sim.settings, kn.B_SIZE, scheme, _biped_rate(sim), sim.terrain)
        if scheme == "rk8":  # no exact flight: the swing leg's dynamics need the RK8 step there too
            p[kn.P_FLIGHT_STEP] = p[kn.P_STEP]
        p[kn.B_G : kn.B_C + 1] = sim.params.constants()
        p[kn.B_HIP_FLOOR] = sim.hip_floor
        ctrl = _layered_controller(sim)
        p[kn.B_TRUNK_KP : kn.B_FSIS + 1] = ctrl.real_time.gains  # flight_speed_in_stance as 1.0 / 0.0
        # the base references, which set_memory restores at every section (read from a copy: the
        # simulator's controller is not touched)
        probe = copy.deepcopy(ctrl)
        probe.set_memory([0.0] * len(probe.memory_names()))
        p[kn.B_ALPHA_R0] = probe.references.trunk_reference
        p[kn.B_PHI_DES0] = probe.references.landing_angle
        p[kn.B_V_DES0] = probe.references.desired_speed
        if ctrl.transition is not None:
            tr = ctrl.transition
            p[kn.B_TRANSITION] = 1.0
            p[kn.B_K_ALPHA], p[kn.B_ALPHA_B] = tr.trunk_gain, tr.trunk_base
            p[kn.B_K_PHI], p[kn.B_PHI_B] = tr.leg_gain, tr.leg_base
        if ctrl.speed is not None:
            sp = ctrl.speed
            p[kn.B_SPEED] = 1.0
            p[kn.B_V_CMD], p[kn.B_K_I], p[kn.B_WINDOW] = sp.commanded_speed, sp.gain, sp.reset_window
        self.params = p
        self._stride_kernel, self._iterate_kernel = _KERNELS["biped", scheme == "rk8"]

    @staticmethod
    def supported(sim: Biped) -> bool:
        ctrl = sim.controller
        return (
            type(ctrl) is LayeredController
            and type(ctrl.real_time) is RealTimeLaw
            and (ctrl.transition is None or type(ctrl.transition) is TransitionRegulator)
            and (ctrl.speed is None or type(ctrl.speed) is SpeedRegulator)
        )

    def _reason(self, phase: int, event: int) -> str:
        first = "liftoff" if phase in (1, 3) else "touchdown"
        name = "phase timeout" if event == kn.TIMEOUT else _event_name(event, (first, *biped.FALL_EVENTS))
        if phase in (1, 3):
            return f"{'left' if phase == 1 else 'right'} stance: {name}"
        return f"flight: {name}"


Engine = ActuatedSlipEngine | TrunkSlipEngine | BipedEngine


#: the schemes a caller may name (:func:`make_engine`'s ``scheme``)
SCHEMES = ("replica", "rk8")


def make_engine(sim: object, exact: bool = False, scheme: str | None = None) -> Engine | None:
    """The fast engine of a simulator from ``registry.build``, None when it has none (sampled control,
    a law or controller the kernels do not implement, another model). ``exact``: the replica scheme
    for actuated-SLIP and Trunk-SLIP too (the biped always has it). ``scheme`` ("replica" or "rk8")
    names the scheme for every model instead (``"rk8"``: the biped's opt-in RK8 too)."""
    if scheme is not None and scheme not in SCHEMES:
        raise ValueError(f"fast engine scheme {scheme!r}: choose one of {', '.join(SCHEMES)}")
    if scheme == "rk8" and exact:
        raise ValueError("the rk8 scheme is not exact (the replica is)")
    settings = getattr(sim, "settings", None)
    if not isinstance(settings, IntegratorSettings) or settings.control_mode is not ControlMode.CONTINUOUS:
        return None
    biped_scheme = scheme or "replica"
    scheme = scheme or ("replica" if exact else "rk8")
    if type(sim) is ActuatedSlip:
        if type(sim.law) is not ConstantStanceTorque or not math.isfinite(sim.law.hip_torque):
            return None
        return ActuatedSlipEngine(sim, scheme)
    if type(sim) is TrunkSlip:
        return TrunkSlipEngine(sim, scheme) if TrunkSlipEngine.supported(sim) else None
    if type(sim) is Biped:
        return BipedEngine(sim, biped_scheme) if BipedEngine.supported(sim) else None
    return None
