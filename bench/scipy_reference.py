"""A straightforward scipy implementation of the three stride maps, the baseline of the speed benchmark.

Each phase is one ``solve_ivp(method="DOP853", rtol=1e-10, atol=1e-12, events=...)`` call with
terminal, downward (``direction=-1``) events, exactly the phases, events and section definitions of
the accurate models; the right-hand sides, event functions, laws and the biped's impact are the models'
own plain functions (``slip_sim.models.*``), so only the integrator differs. No trajectory, no events
list (``StrideResult.events`` is empty).

    from bench.scipy_reference import scipy_stride_map
    stride = scipy_stride_map(registry.build(config))
    result = stride(section)
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from slip_sim.models import actuated_slip as am
from slip_sim.models import biped as bm
from slip_sim.models import trunk_slip as tm
from slip_sim.models.common import StrideResult

RTOL = 1e-10
ATOL = 1e-12
Vector = np.ndarray
EventFn = Callable[[float, Vector], float]


def _event(fn: EventFn) -> EventFn:
    fn.terminal = True  # type: ignore[attr-defined]
    fn.direction = -1  # type: ignore[attr-defined]
    return fn


def _phase(
    rhs: Callable[[float, Vector], Vector], t0: float, y0: Vector, events: Sequence[tuple[str, EventFn]],
    max_time: float,
) -> tuple[float, Vector, str]:
    """Integrate to the first terminal event: (time, state, event name | "timeout" | "failed")."""
    sol = solve_ivp(
        rhs, (t0, t0 + max_time), y0, method="DOP853", rtol=RTOL, atol=ATOL,
        events=[_event(fn) for _, fn in events],
    )
    if sol.status == 1:
        fired = [(float(te[0]), i) for i, te in enumerate(sol.t_events) if len(te)]
        t, i = min(fired)
        return t, np.asarray(sol.y_events[i][0], dtype=float), events[i][0]
    return float(sol.t[-1]), np.asarray(sol.y[:, -1], dtype=float), "timeout" if sol.status == 0 else "failed"


def actuated_stride_map(sim: am.ActuatedSlip) -> Callable[[Vector], StrideResult]:
    p = sim.params
    k, c, beta = p.relative_stiffness, p.damping, p.landing_angle
    torque = float(sim.law.stance_torque())  # type: ignore[attr-defined]
    max_time = sim.settings.max_phase_time

    def stride(section: Vector) -> StrideResult:
        nan = np.full(2, np.nan)
        y0 = sim.initial_state(section)
        t, y, ev = _phase(
            lambda t, y: am.stance_rhs(y, torque, 0.0, k, c), 0.0, y0,
            (
                ("liftoff", lambda t, y: am.vertical_ground_force(y, torque, 0.0, k, c)),
                ("fall", lambda t, y: y[1] - 1e-3),
                ("fall", lambda t, y: math.pi - 1e-3 - am.leg_angle(y, 0.0, 0.0)),
            ),
            max_time,
        )
        if ev != "liftoff":
            return StrideResult(nan, True, f"stance ended by {ev}", t, math.nan, math.nan)
        work = torque * (am.leg_angle(y, 0.0, 0.0) - beta)
        t, y1, ev = _phase(
            lambda t, y: am.flight_rhs(y), t, y,
            (("touchdown", lambda t, y: y[1] - math.sin(beta)), ("fall", lambda t, y: y[1])),
            max_time,
        )
        if ev != "touchdown":
            return StrideResult(nan, True, f"flight ended by {ev}", t, math.nan, work)
        return StrideResult(sim.section_of(y1), False, "", t, float(y1[0] - y0[0]), work)

    return stride


def trunk_stride_map(sim: tm.TrunkSlip) -> Callable[[Vector], StrideResult]:
    p, ctrl = sim.params, sim.controller
    r0, l0 = p.hip_to_com, p.leg_length
    max_time = sim.settings.max_phase_time

    def torque(y: Vector) -> float:
        return float(ctrl.stance_torque(tm.stance_observation(y, 0.0, r0)))

    def hip_height(y: Vector) -> float:
        return float(y[1] - r0 * math.cos(y[2]))

    def stride(section: Vector) -> StrideResult:
        nan = np.full(4, np.nan)
        y0, _ = sim.initial_state(section)
        t, y, ev = _phase(
            lambda t, y: tm.stance_rhs(y, torque(y), 0.0, p), 0.0, y0,
            (
                ("liftoff", lambda t, y: tm.vertical_ground_force(y, torque(y), 0.0, p)),
                ("hip_on_ground", lambda t, y: hip_height(y) - 0.05 * l0),
                ("trunk_limit", lambda t, y: 0.5 * math.pi - abs(y[2])),
            ),
            max_time,
        )
        if ev != "liftoff":
            return StrideResult(nan, True, f"stance ended by {ev}", t, math.nan, math.nan)
        t, y1, ev = _phase(
            lambda t, y: tm.flight_rhs(y, p.gravity), t, y,
            (
                ("touchdown", lambda t, y: hip_height(y) - l0 * math.sin(ctrl.landing_angle(float(y[2])))),
                ("hip_on_ground", lambda t, y: hip_height(y)),
                ("trunk_limit", lambda t, y: 0.5 * math.pi - abs(y[2])),
            ),
            max_time,
        )
        if ev != "touchdown":
            return StrideResult(nan, True, f"flight ended by {ev}", t, math.nan, float(y1[6]))
        return StrideResult(sim.section_of(y1), False, "", t, float(y1[0] - y0[0]), float(y1[6]))

    return stride


def biped_stride_map(sim: bm.Biped) -> Callable[[Vector], StrideResult]:
    """The biped's stride: the KKT stance / flight right-hand side is ``slip_sim.models.biped.rhs``."""
    p = sim.params.constants()
    ctrl = sim.controller
    l0 = sim.params.leg_length
    floor = sim.hip_floor * l0
    half = 0.5 * math.pi
    max_time = sim.settings.max_phase_time
    falls: tuple[tuple[str, EventFn], ...] = (
        ("hip too low", lambda t, y: y[1] - floor),
        ("trunk beyond 90 deg", lambda t, y: half - y[2]),
        ("trunk beyond 90 deg", lambda t, y: y[2] + half),
        ("left leg angle out of range", lambda t, y: y[3]),
        ("left leg angle out of range", lambda t, y: math.pi - y[3]),
        ("right leg angle out of range", lambda t, y: y[4]),
        ("right leg angle out of range", lambda t, y: math.pi - y[4]),
    )

    def law(leg: str | None, y: Vector) -> tuple[float, float]:
        return ctrl.torques(bm.observe(leg, y))

    # The set-up of Biped.stride (slip_sim.models.biped), on purpose: the same phases and events, only the
    # integrator differs (this module's docstring).
    def stride(section: Vector) -> StrideResult:
        section = np.asarray(section, dtype=float)
        n = len(sim.section_names)
        nan = np.full(n, np.nan)
        ctrl.set_memory(section[7:].tolist())
        state = sim.initial_state(section)
        ctrl.on_touchdown("left", float(state[5]))
        y = np.concatenate([state, [0.0, 0.0]])
        t = 0.0
        leg = "left"
        foot_x = float(state[0]) - l0 * math.cos(float(state[3]))
        for _ in range(2):
            code = bm.LEG_INDEX[leg]

            def stance_rhs(t: float, y: Vector, code: int = code, leg: str = leg, foot_x: float = foot_x) -> Any:
                u_l, u_r = law(leg, y)
                return bm.rhs(y, u_l, u_r, code, foot_x, p)

            def liftoff(t: float, y: Vector, code: int = code, leg: str = leg, foot_x: float = foot_x) -> float:
                u_l, u_r = law(leg, y)
                return bm.vertical_ground_force(y, u_l, u_r, code, foot_x, p)

            t, y, ev = _phase(stance_rhs, t, y, (("liftoff", liftoff), *falls), max_time)
            if ev != "liftoff":
                reason = f"{leg} stance: {ev if ev != 'timeout' else 'phase timeout'}"
                return StrideResult(nan, True, reason, t, float(y[0]), float(y[10]))
            ctrl.on_liftoff(leg, float(y[5]))
            swing = bm.OTHER[leg]
            i = bm.LEG_INDEX[swing]

            def flight_rhs(t: float, y: Vector) -> Any:
                u_l, u_r = law(None, y)
                return bm.rhs(y, u_l, u_r, 0, 0.0, p)

            def touchdown(t: float, y: Vector, i: int = i) -> float:
                return float(y[1] - l0 * math.sin(y[i]))

            t, y, ev = _phase(flight_rhs, t, y, (("touchdown", touchdown), *falls), max_time)
            if ev != "touchdown":
                reason = f"flight: {ev if ev != 'timeout' else 'phase timeout'}"
                return StrideResult(nan, True, reason, t, float(y[0]), float(y[10]))
            foot_x = float(y[0]) - l0 * math.cos(float(y[i]))
            y = np.concatenate([bm.impact(y, swing, p, foot_x), y[10:]])
            leg = swing
            if leg == "right":
                ctrl.on_touchdown(leg, float(y[5]))
        length = float(y[0] - state[0])
        ctrl.on_stride(length / t)
        out = np.concatenate([sim.section_of(y), np.asarray(ctrl.memory(), dtype=float)])
        return StrideResult(out, False, "", t, length, float(y[10]))

    return stride


def scipy_stride_map(sim: object) -> Callable[[Vector], StrideResult]:
    """The scipy stride map of a simulator from ``registry.build`` (continuous control)."""
    if isinstance(sim, am.ActuatedSlip):
        return actuated_stride_map(sim)
    if isinstance(sim, tm.TrunkSlip):
        return trunk_stride_map(sim)
    if isinstance(sim, bm.Biped):
        return biped_stride_map(sim)
    raise TypeError(f"no scipy reference for {type(sim).__name__}")
