"""actuated-SLIP control law: a constant hip torque during stance (thesis section 2.2.1)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class ConstantStanceTorque:
    """tau~: dimensionless hip torque applied throughout stance, zero in flight."""

    hip_torque: float  # tau~

    def stance_torque(self) -> float:
        return self.hip_torque
