"""The watchdog, the safe policies and the safety events: what a tick applies when the real-time layer is
missing, silent or late, computed from what the control side observes (the state message in truth mode,
the estimate with ``interface: hardware``), never from a plant's hidden state.

* :class:`Watchdog`: a lockstep tick waits for its command up to ``lockstep_timeout`` (a late command,
  later than ``watchdog_timeout``, is counted but changes nothing); a layer that misses that wait is taken
  for gone and later ticks wait only ``watchdog_timeout`` until it answers again. In real-time mode a
  command older than ``watchdog_timeout`` trips it.
* :class:`HipDamper` (the biped) and the one-leg models' ``SafeLaw`` (``slip_control.laws.one_leg``): the
  safe policy's command.
* :class:`SafetySupervisor`: which of the two a tick applies, and the safety event when that changes
  (entered, with its cause; left)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from slip_sim.shared.signals import BipedObservation

#: ``cause`` of a safety event: no active real-time layer, the watchdog (no / too old a command), or a fall
#: the control side detected (:mod:`slip_control.runtime.falls`; the safe policy holds until the run restarts)
CAUSE_NO_LAYER, CAUSE_WATCHDOG, CAUSE_FALL = 1.0, 2.0, 3.0
#: ... or the chained estimator or real-time law raised in the tick (``slip-controller-manager chain:=...``)
CAUSE_CHAIN = 4.0

Command = TypeVar("Command")


@dataclass(frozen=True)
class HipDamper:
    """The biped's safe policy: a passive damper on each hip joint, ``u_i = -b q_i_dot`` with the hip rate
    ``q_i_dot = -phi_i_dot - alpha_dot`` (``slip_sim.models.biped.hip_joint_angle``) of the observation."""

    damping: float  # b, N m s/rad (safe_hip_damping)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.damping) and self.damping >= 0):
            raise ValueError(f"safe_hip_damping={self.damping}: must be a finite number >= 0 (N m s/rad)")

    def command(self, obs: BipedObservation) -> tuple[float, float]:
        return self.on_hip_rates((-obs.phi_l_dot - obs.alpha_dot, -obs.phi_r_dot - obs.alpha_dot))

    def on_hip_rates(self, rates: tuple[float, float]) -> tuple[float, float]:
        """From the hip encoders' rates (q_l_dot, q_r_dot) directly: a robot's joint damper, which needs no
        state estimate."""
        return (-self.damping * rates[0], -self.damping * rates[1])


@dataclass
class Watchdog:
    """How long a tick waits for its real-time command, and the counts of what happened."""

    timeout: float  # watchdog_timeout, wall s: the real-time budget of a command
    lockstep_timeout: float  # wall s a lockstep tick waits for a late command before the layer is taken for gone
    silent: bool = False  # the layer missed a lockstep_timeout: wait only ``timeout`` until it answers again
    trips: int = 0
    late: int = 0  # lockstep commands later than ``timeout``, waited for
    longest_wait: float = 0.0  # wall s

    def __post_init__(self) -> None:
        if not (math.isfinite(self.timeout) and self.timeout > 0):
            raise ValueError(f"watchdog_timeout={self.timeout}: must be a finite number > 0 (wall s)")
        if not (math.isfinite(self.lockstep_timeout) and self.lockstep_timeout >= self.timeout):
            raise ValueError(f"lockstep_timeout={self.lockstep_timeout}: must be finite and >= watchdog_timeout")

    @property
    def budget(self) -> float:
        """Wall s the next lockstep tick waits for its command."""
        return self.timeout if self.silent else self.lockstep_timeout

    def answered(self, waited: float) -> bool:
        """A lockstep command came after ``waited`` wall s; True if it was late (counted)."""
        late = waited > self.timeout and not self.silent
        if late:
            self.late += 1
            self.longest_wait = max(self.longest_wait, waited)
        self.silent = False
        return late

    def missed(self) -> None:
        """No lockstep command within the budget: a trip; the layer is taken for gone."""
        self.silent = True
        self.trips += 1

    def too_old(self, age: float) -> bool:
        """Real-time mode: whether a held command of ``age`` wall s (inf: none yet) trips the watchdog (counted)."""
        if age > self.timeout:
            self.trips += 1
            return True
        return False

    def rearm(self) -> None:
        """A new active set (a switch): give it the full lockstep wait."""
        self.silent = False


@dataclass(frozen=True)
class SafetyEvent:
    """The safe policy turned on (``entered``, with its ``cause``) or off, before tick ``stamp`` (ns)."""

    stamp: int
    entered: bool
    cause: float  # CAUSE_NO_LAYER, CAUSE_WATCHDOG, CAUSE_FALL, CAUSE_CHAIN; 0 when it ends


class SafetySupervisor(Generic[Command]):
    """Chooses each tick's command: the real-time layer's, or ``policy(observation)``; reports each change
    to ``on_event`` (a :class:`SafetyEvent`)."""

    def __init__(self, policy: Callable[[Any], Command], on_event: Callable[[SafetyEvent], None]) -> None:
        self.policy = policy
        self.on_event = on_event
        self.safe_mode = False

    def safe(self, stamp: int, observation: Any, cause: float) -> Command:
        """The safe policy's command for the tick ``stamp``; on entering it, a safety event."""
        if not self.safe_mode:
            self.safe_mode = True
            self.on_event(SafetyEvent(stamp, True, cause))
        return self.policy(observation)

    def commanded(self, stamp: int, command: Command) -> Command:
        """The real-time layer's ``command``; if the safe policy was on, a safety event (it ends)."""
        if self.safe_mode:
            self.safe_mode = False
            self.on_event(SafetyEvent(stamp, False, 0.0))
        return command
