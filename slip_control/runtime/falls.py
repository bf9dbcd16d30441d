"""Falls judged on the control side, from what it knows: the state estimate with ``interface: hardware``
(a robot has no other state). The plant's own fall (the truth's, ``/slip/truth/events/fall``) stays an
evaluation signal; this one is the control side's, so a robot stops driving its legs when *it* believes
it has fallen, and bring-up can end a run on a plant that reports no truth.

The rule is the model's (:func:`slip_sim.models.biped.fall_margins`): the hip below ``hip_floor * l0``
above the ground, the trunk beyond 90 deg, a leg angle outside (0, 180) deg; on the estimate, whose hip
height is measured from the stance foot's ground (flat ground under the stance foot)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from slip_sim.models.biped import FALL_EVENTS, fall_margins


@dataclass(frozen=True)
class FallDetector:
    """The reason (the model's ``FALL_EVENTS`` text) a state counts as fallen, or ''."""

    hip_floor: float  # m, the hip's lowest height above the ground (the model's hip_floor * l0)

    def __post_init__(self) -> None:
        if not self.hip_floor >= 0:
            raise ValueError(f"hip_floor={self.hip_floor}: must be >= 0 (m)")

    def reason(self, state: Sequence[float]) -> str:
        """``state``: the model's 10-state ``[x, z, alpha, phi_l, phi_r, ...]`` (rad, m)."""
        for margin, reason in zip(fall_margins(tuple(state), self.hip_floor, 0.0), FALL_EVENTS, strict=True):
            if not margin > 0:  # (a NaN is a fall too)
                return reason
        return ""
