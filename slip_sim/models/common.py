"""Types shared by every model's stride map."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

Vector = NDArray[np.float64]
#: A state, derivative or set of event values as the models' scalar functions take and return it.
State = tuple[float, ...]
#: The Euclidean norm of a plane vector, hypot(a, b): math.hypot in the models' own use (the fast
#: engine passes compiled ones).
Norm = Callable[[float, float], float]


@dataclass
class GaitEvent:
    """A touchdown, liftoff or fall, with the exact event time and the full state there."""

    kind: str  # "touchdown", "liftoff", "fall"
    time: float
    state: Vector
    leg: str = ""  # "left"/"right" for the biped, "" otherwise
    reason: str = ""  # why a fall happened
    #: a biped's touchdown: the ground's impulse on the foot (x, y; N s) in the plastic impact, None otherwise
    impulse: tuple[float, float] | None = None


@dataclass
class StrideResult:
    """One application of a section (return) map.

    ``section`` is the next section state (NaN-free only when ``fell`` is False).
    ``hip_work`` is the positive-and-negative mechanical work of the hip actuators in the stride
    (same units as the model: dimensionless in actuated-SLIP, J in the SI models).
    """

    section: Vector
    fell: bool
    fall_reason: str
    stride_time: float
    stride_length: float
    hip_work: float
    events: list[GaitEvent] = field(default_factory=list)

    @property
    def mean_speed(self) -> float:
        return self.stride_length / self.stride_time if self.stride_time > 0 else float("nan")

    def cost_of_transport(self, weight: float) -> float:
        """Mechanical cost of transport ``c_t = W / (m g L)``: hip work per weight and distance."""
        return self.hip_work / (weight * self.stride_length)


def as_state(y: Vector | Sequence[float]) -> State:
    """``y`` as the scalar functions take it: a tuple of Python floats."""
    if isinstance(y, np.ndarray) and y.dtype == np.float64:
        return tuple(y.tolist())
    return tuple(np.asarray(y, dtype=np.float64).tolist())


class Trajectory:
    """Samples (t, state, command) collected by an integrator observer."""

    def __init__(self) -> None:
        self.t: list[float] = []
        self.y: list[Vector] = []
        self.u: list[Vector] = []
        self.phase: list[str] = []
        self._phase = ""

    def set_phase(self, name: str) -> None:
        self._phase = name

    def __call__(self, t: float, y: Vector, u: Vector) -> None:
        self.t.append(t)
        self.y.append(np.array(y))
        self.u.append(np.array(u))
        self.phase.append(self._phase)

    def arrays(self) -> tuple[Vector, Vector, Vector]:
        return np.array(self.t), np.array(self.y), np.array(self.u)
