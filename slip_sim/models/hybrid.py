"""The one hybrid integrator every model uses.

A hybrid system is a sequence of *phases* (flight, stance, ...). Each phase is a smooth ODE
``y' = f(t, y, u)`` plus event functions ``g(t, y, u)`` whose zero crossings end the phase (a phase
may give all of them as one function returning their values, :func:`event_phase`). The
integrator is a fixed-step classical Runge-Kutta (RK4) scheme; an event is located on the
integrator's own step map by Brent's method to ``event_time_tolerance`` (default 1e-12, well inside
the 1e-9 s the project requires), so the section maps are smooth functions of the initial state, as
the central-difference Jacobians need.

Control enters through :class:`ControlSignal`, in one of two modes:

* ``continuous``: the law is evaluated at every right-hand-side evaluation;
* ``sampled``: the law is evaluated once per control period (at ``t = t0 + n T``) and held (zero-order
  hold), exactly as the ROS runtime does in lockstep. Integration steps never straddle a tick.

Right-hand sides are plain functions of numpy arrays (no objects inside the inner loop), so they can
later be batched or compiled.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Vector = NDArray[np.float64]
RightHandSide = Callable[[float, Vector, Vector], Vector]
EventValue = Callable[[float, Vector, Vector], float]
EventValues = Callable[[float, Vector, Vector], Sequence[float]]
Law = Callable[[float, Vector], Vector]
Observer = Callable[[float, Vector, Vector], None]


class ControlMode(enum.Enum):
    """How a control law is applied by the integrator."""

    CONTINUOUS = "continuous"
    SAMPLED = "sampled"


@dataclass(frozen=True)
class EventFunction:
    """A zero crossing that ends a phase.

    ``direction`` -1 fires when the value goes from positive to non-positive, +1 from negative to
    non-negative, 0 on either.
    """

    name: str
    value: EventValue
    direction: int = -1


@dataclass(frozen=True)
class Phase:
    """One smooth mode of a hybrid system.

    ``values``, when given, returns the values of all of ``events`` at once (entry i is
    ``events[i].value``); the integrator then calls it once per point instead of every event function.
    """

    name: str
    rhs: RightHandSide
    events: tuple[EventFunction, ...]
    values: EventValues | None = None

    def event_values(self, t: float, y: Vector, u: Vector) -> Sequence[float]:
        """The value of every event function at ``(t, y, u)``."""
        if self.values is not None:
            return self.values(t, y, u)
        return [ev.value(t, y, u) for ev in self.events]


def event_phase(
    name: str, rhs: RightHandSide, names: Sequence[str], values: EventValues, direction: int = -1
) -> Phase:
    """A phase whose event functions are the entries of ``values(t, y, u)``, named ``names``, all
    firing in ``direction``."""

    def entry(index: int) -> EventValue:
        return lambda t, y, u: values(t, y, u)[index]

    events = tuple(EventFunction(event, entry(i), direction) for i, event in enumerate(names))
    return Phase(name, rhs, events, values)


@dataclass(frozen=True)
class IntegratorSettings:
    """Fixed step, control mode and limits of one simulation.

    step: integration step h (s in SI models, dimensionless time in actuated-SLIP).
    control_period: the sampling period T of the sampled mode (ignored when continuous).
    max_phase_time: a phase that lasts longer than this ends with the event ``"timeout"``.
    """

    step: float = 1e-3
    control_mode: ControlMode = ControlMode.CONTINUOUS
    control_period: float = 1e-3
    event_time_tolerance: float = 1e-12
    max_phase_time: float = 10.0

    def __post_init__(self) -> None:
        for name in ("step", "control_period", "event_time_tolerance", "max_phase_time"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"integrator setting {name}={value!r} must be a finite number > 0")


class ControlSignal:
    """The command ``u`` seen by the dynamics: the law itself, or its zero-order hold."""

    def __init__(self, law: Law, mode: ControlMode, period: float, t0: float = 0.0) -> None:
        self.law = law
        self.mode = mode
        self.period = period
        self._tick_index = 0
        self._t0 = t0
        self._held: Vector | None = None

    @property
    def next_tick(self) -> float:
        """Time of the next sample instant (sampled mode)."""
        return self._t0 + self._tick_index * self.period

    def tick_if_due(self, t: float, y: Vector) -> None:
        """In sampled mode, sample the law when ``t`` has reached the next tick."""
        if self.mode is ControlMode.SAMPLED and t >= self.next_tick - 1e-12:
            self._held = np.asarray(self.law(t, y), dtype=float)
            self._tick_index = math.floor((t - self._t0) / self.period + 1e-9) + 1

    def __call__(self, t: float, y: Vector) -> Vector:
        if self.mode is ControlMode.CONTINUOUS:
            return np.asarray(self.law(t, y), dtype=float)
        if self._held is None:
            self.tick_if_due(t, y)
        assert self._held is not None
        return self._held


@dataclass
class PhaseResult:
    """Where and why a phase ended. ``event`` is the event name, or ``"timeout"``."""

    t: float
    y: Vector
    event: str
    command: Vector


def rk4_step(f: Callable[[float, Vector], Vector], t: float, y: Vector, h: float) -> Vector:
    """One classical fourth-order Runge-Kutta step."""
    k1 = f(t, y)
    k2 = f(t + 0.5 * h, y + (0.5 * h) * k1)
    k3 = f(t + 0.5 * h, y + (0.5 * h) * k2)
    k4 = f(t + h, y + h * k3)
    result: Vector = y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return result


def _crossed(direction: int, before: float, after: float) -> bool:
    if direction < 0:
        return before > 0.0 and after <= 0.0
    if direction > 0:
        return before < 0.0 and after >= 0.0
    return (before > 0.0 and after <= 0.0) or (before < 0.0 and after >= 0.0)


def integrate_phase(
    phase: Phase,
    t0: float,
    y0: Vector,
    control: ControlSignal,
    settings: IntegratorSettings,
    observer: Observer | None = None,
    t_stop: float | None = None,
) -> PhaseResult:
    """Integrate ``phase`` from ``(t0, y0)`` until its first event, the phase time limit
    (event ``"timeout"``) or, when given, ``t_stop`` (event ``"stopped"``, the last step shortened to
    land on it exactly)."""
    t = float(t0)
    y = np.array(y0, dtype=float)

    def closed_loop(tt: float, yy: Vector) -> Vector:
        return phase.rhs(tt, yy, control(tt, yy))

    control.tick_if_due(t, y)
    u = control(t, y)
    values = phase.event_values(t, y, u)
    t_end = t0 + settings.max_phase_time
    sampled = control.mode is ControlMode.SAMPLED
    while t < t_end:
        h = settings.step
        if t_stop is not None:
            if t >= t_stop - 1e-14:
                return PhaseResult(t, y, "stopped", u)
            h = min(h, t_stop - t)
        if sampled:
            h = min(h, control.next_tick - t)
            if h <= 1e-14:
                control.tick_if_due(t, y)
                continue
        y_new = rk4_step(closed_loop, t, y, h)
        u_new = control(t + h, y_new)
        new_values = phase.event_values(t + h, y_new, u_new)
        fired: list[tuple[float, int]] = []
        for index, ev in enumerate(phase.events):
            if _crossed(ev.direction, values[index], new_values[index]):
                tau = _locate(ev, closed_loop, control, t, y, h, values[index], settings)
                fired.append((tau, index))
        if fired:
            tau, index = min(fired)
            y_event = rk4_step(closed_loop, t, y, tau) if tau < h else y_new
            u_event = control(t + tau, y_event)
            if observer is not None:
                observer(t + tau, y_event, u_event)
            return PhaseResult(t + tau, y_event, phase.events[index].name, u_event)
        if not all(math.isfinite(v) for v in y_new):
            return PhaseResult(t, y, "diverged", u)
        t, y, u, values = t + h, y_new, u_new, new_values
        if observer is not None:
            observer(t, y, u)
        if sampled:
            control.tick_if_due(t, y)
            u = control(t, y)
    return PhaseResult(t, y, "timeout", u)


def _locate(
    ev: EventFunction,
    closed_loop: Callable[[float, Vector], Vector],
    control: ControlSignal,
    t: float,
    y: Vector,
    h: float,
    value_before: float,
    settings: IntegratorSettings,
) -> float:
    """Fraction of the step at which ``ev`` crosses zero, on the integrator's own step map."""

    def g(tau: float) -> float:
        if tau <= 0.0:
            y_tau = y
        else:
            y_tau = rk4_step(closed_loop, t, y, tau)
        return ev.value(t + tau, y_tau, control(t + tau, y_tau))

    from scipy.optimize import brentq  # here: scipy.optimize is 60 % of a node process's import time

    g_end = g(h)
    if g_end == 0.0:
        return h
    root = brentq(g, 0.0, h, xtol=settings.event_time_tolerance, rtol=4 * np.finfo(float).eps)
    tau = float(root)
    # Make sure the located point is on the far side of the crossing (g <= 0 for a downward one),
    # so the next phase starts strictly past the event.
    for _ in range(8):
        if _crossed(0, value_before, g(tau)):
            break
        tau = min(h, tau + settings.event_time_tolerance)
    return tau
