"""The plant's perturbation requests as plain code (no ROS): what a ``/slip/perturb`` request carries, checked
and scaled to the plant's units, and the schedule of perturbations due at the section ending a stride.

The simulator node only turns the request's ROS parameters into (name, value) pairs and the answer back into
a ``SetParametersResult``; what is accepted, and why a request is refused, is here."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

#: the request's fields and their scale to the plant's units (m/s or the model's speed unit, rad, rad/s;
#: ``d_ground``: a step of the ground at the next section's foot, m or leg lengths, + up)
PERTURB_SCALE = {"d_speed": 1.0, "d_trunk_angle_deg": math.pi / 180, "d_trunk_rate_deg_s": math.pi / 180,
                 "d_ground": 1.0}
#: the field naming the stride whose ending section is perturbed (an integer)
AT_STRIDE = "at_stride"

#: (d_speed, d_trunk_angle, d_trunk_rate, d_ground) in the plant's units
Perturbation = tuple[float, float, float, float]


class PerturbationError(ValueError):
    """A request the plant does not take; the message is the answer's reason."""


@dataclass(frozen=True)
class PerturbationRequest:
    values: Mapping[str, float]  # each PERTURB_SCALE field, in the plant's units (0 where not given)
    at_stride: int | None  # None: at the next section


def parse_request(fields: Iterable[tuple[str, object]],
                  limits: Mapping[str, float] | None = None) -> PerturbationRequest:
    """A request from its (name, value) pairs: ``at_stride`` an int; each ``d_*`` an int or float, finite,
    within ``limits`` (user units) if given. Raises :class:`PerturbationError`."""
    values = dict.fromkeys(PERTURB_SCALE, 0.0)
    at_stride: int | None = None
    for name, value in fields:
        if name == AT_STRIDE:
            if not isinstance(value, int) or isinstance(value, bool):
                raise PerturbationError("at_stride takes an integer")
            at_stride = value
            continue
        number = float(value) if isinstance(value, int | float) and not isinstance(value, bool) else math.nan
        if name not in PERTURB_SCALE or not math.isfinite(number):
            raise PerturbationError(f"perturb takes finite numbers {sorted(PERTURB_SCALE)}; got {name!r}")
        if limits is not None and abs(number) > limits[name]:
            raise PerturbationError(f"{name}={number:g}: |value| must be <= {limits[name]:g}")
        values[name] = number * PERTURB_SCALE[name]
    return PerturbationRequest(values, at_stride)


class PerturbationSchedule:
    """The perturbations scheduled at the section ending a stride (``at_stride``), at most one per stride."""

    def __init__(self) -> None:
        self._due: dict[int, Perturbation] = {}

    def add(self, at_stride: int, perturbation: Perturbation, current_stride: int) -> None:
        """Schedule ``perturbation``; raises :class:`PerturbationError` for a stride that has ended or one
        that has a perturbation already."""
        if at_stride < current_stride:
            raise PerturbationError(f"at_stride={at_stride}: that stride has ended (the run is in stride "
                                      f"{current_stride})")
        if at_stride in self._due:
            raise PerturbationError(f"at_stride={at_stride}: a perturbation is already scheduled there")
        self._due[at_stride] = perturbation

    def pop_due(self, stride_index: int) -> Perturbation | None:
        """The perturbation due at the section ending ``stride_index`` (taken off the schedule), or None."""
        return self._due.pop(stride_index, None)

    def clear(self) -> None:
        self._due.clear()

    def __bool__(self) -> bool:
        return bool(self._due)
