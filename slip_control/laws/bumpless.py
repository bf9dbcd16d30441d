"""Bumpless transfer for a real-time law that is switched in while the robot runs.

ros2_control gives a command interface to one controller at a time, so a smooth hand-over cannot mix
two live laws: the incoming controller has to start from what the joint is doing. This is that
hand-over, written once for the real-time nodes and the offline runs that reproduce them:

* at activation the ramp takes the torque the robot applied over the last tick (the effort its state
  interface reports; in the simulator's state message, the hips' ``effort``) as its start ``u0``;
* for the next ``ticks`` control ticks it commands ``u0 + w_i (u_law - u0)`` with
  ``w_i = (i + 1) / ticks`` (``i = 0, 1, ...`` the ticks since activation), so the ``ticks``-th
  command is the law's own; ``ticks = 0`` (or 1) switches at once.

The start torque is frozen while the law's own command moves with the state, so a long ramp is a
short stretch of a different, blended controller: 10-50 ticks (10-50 ms at 1 kHz) remove a jump
without changing the gait (docs/runtime.md, "Switching layers", has the measured jumps).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

#: the longest ramp accepted (ticks); 10 s at 1 kHz
MAX_RAMP_TICKS = 10_000


def ramp_weight(ticks_since_activation: int, ramp_ticks: int) -> float:
    """``w_i``: the law's share of the command ``i`` ticks after activation (1 once the ramp is over)."""
    if ramp_ticks <= 1:
        return 1.0
    return min(1.0, (ticks_since_activation + 1) / ramp_ticks)


def blend(start: Sequence[float], command: Sequence[float], weight: float) -> tuple[float, ...]:
    """``start + weight (command - start)``, elementwise."""
    if weight >= 1.0:
        return tuple(float(c) for c in command)
    return tuple(float(s) + weight * (float(c) - float(s)) for s, c in zip(start, command, strict=True))


@dataclass
class ActivationRamp:
    """The ramp of one real-time law: :meth:`restart` at each activation, :meth:`apply` every tick."""

    ticks: int = 0  # N: ticks to blend over (0 or 1: none)
    _start: tuple[float, ...] | None = field(default=None, init=False, repr=False)
    _since: int = field(default=0, init=False, repr=False)

    def __post_init__(self) -> None:
        if isinstance(self.ticks, bool) or not isinstance(self.ticks, int) or not 0 <= self.ticks <= MAX_RAMP_TICKS:
            raise ValueError(f"activation ramp of {self.ticks!r} ticks: must be an integer in [0, {MAX_RAMP_TICKS}]")
        self._since = self.ticks  # not ramping until restart()

    def restart(self) -> None:
        """The law was (re)activated: the next :meth:`apply` takes its start torque."""
        self._start = None
        self._since = 0

    @property
    def ramping(self) -> bool:
        return self.ticks > 1 and self._since < self.ticks

    def apply(self, applied: Sequence[float], command: Sequence[float]) -> tuple[float, ...]:
        """The command to send this tick: ``command`` (the law's) blended from the start torque, which is
        ``applied`` (the torque over the last tick) at the first call after :meth:`restart`."""
        if not self.ramping:
            return tuple(float(c) for c in command)
        if self._start is None:
            self._start = tuple(float(a) for a in applied)
        out = blend(self._start, command, ramp_weight(self._since, self.ticks))
        self._since += 1
        return out
