"""The control runtime as plain code, without processes: the watchdog's trips and recovery, the lockstep
wait on a fake clock, the safe policy's torques and safety events, the one reference holder, and a run
driven through the hardware interface that equals the offline run bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from slip_control.runtime.falls import FallDetector
from slip_control.runtime.lockstep import wait_until
from slip_control.runtime.references import ReferenceHolder
from slip_control.runtime.safety import (
    CAUSE_NO_LAYER,
    CAUSE_WATCHDOG,
    HipDamper,
    SafetyEvent,
    SafetySupervisor,
    Watchdog,
)
from slip_control.runtime.timing import TickTimer
from slip_sim.closed_loop import registry
from slip_sim.closed_loop.offline import run_layered, run_supervised
from slip_sim.models.biped import hip_joint_angle
from slip_sim.runtime.biped_plant import BipedPlant, PlantEvent
from slip_sim.shared.signals import BipedObservation, BipedReferences

from support import build


class FakeClock:
    """A monotonic clock that moves only when the waiting code spins (by the time it asked to wait)."""

    def __init__(self) -> None:
        self.now = 100.0
        self.spins: list[float] = []

    def __call__(self) -> float:
        return self.now

    def spin(self, seconds: float) -> None:
        self.spins.append(seconds)
        self.now += seconds


# ------------------------------------------------------------------------------------------ watchdog
def test_the_watchdog_waits_the_lockstep_timeout_then_only_its_budget_until_the_layer_answers() -> None:
    dog = Watchdog(0.05, 10.0)
    assert dog.budget == 10.0
    assert not dog.answered(0.01) and dog.late == 0  # in budget
    assert dog.answered(0.2) and dog.late == 1 and dog.longest_wait == 0.2  # late, waited for, counted
    dog.missed()  # no answer within lockstep_timeout: the layer is taken for gone
    assert dog.silent and dog.trips == 1 and dog.budget == 0.05
    dog.missed()
    assert dog.trips == 2 and dog.budget == 0.05
    assert not dog.answered(0.3) and dog.late == 1  # the first answer after silence is not "late"
    assert not dog.silent and dog.budget == 10.0  # recovered: the full wait again
    dog.missed()
    dog.rearm()  # a switch: the new active set gets the full wait
    assert dog.budget == 10.0 and dog.trips == 3


def test_the_real_time_watchdog_trips_on_an_old_or_missing_command() -> None:
    dog = Watchdog(0.002, 1.0)
    assert not dog.too_old(0.002) and dog.trips == 0
    assert dog.too_old(0.0021) and dog.trips == 1
    assert dog.too_old(math.inf) and dog.trips == 2


@pytest.mark.parametrize(("timeout", "lockstep"), [(0.0, 1.0), (math.nan, 1.0), (0.1, 0.05), (0.1, math.inf)])
def test_the_watchdog_rejects_bad_timeouts(timeout: float, lockstep: float) -> None:
    with pytest.raises(ValueError, match="timeout"):
        Watchdog(timeout, lockstep)


# ------------------------------------------------------------------------------------- lockstep wait
def test_the_lockstep_wait_ends_when_the_answer_arrives_and_polls_meanwhile() -> None:
    clock = FakeClock()
    polls: list[float] = []
    arrives_at = clock.now + 0.73
    ready = wait_until(lambda: clock.now >= arrives_at, 10.0, clock.spin, clock,
                       every=(0.25, lambda: polls.append(clock.now)), slice_s=0.01)
    assert ready
    assert clock.now == pytest.approx(arrives_at, abs=0.011)
    assert max(clock.spins) == pytest.approx(0.01)
    assert len(polls) == 2 and polls[0] - 100.0 == pytest.approx(0.26, abs=0.011)  # every 0.25 s of waiting


def test_the_lockstep_wait_gives_up_at_its_timeout_without_overshooting() -> None:
    clock = FakeClock()
    assert not wait_until(lambda: False, 0.05, clock.spin, clock, slice_s=0.01)
    assert clock.now - 100.0 == pytest.approx(0.05)  # the last spin is cut to the remaining time
    assert wait_until(lambda: True, 0.0, clock.spin, clock)  # already there: no spin
    assert len(clock.spins) == 5


# ------------------------------------------------------------------------------------- safe policy
def test_the_hip_damper_opposes_the_hip_joint_rates_of_the_observation() -> None:
    obs = BipedObservation("left", 0.1, 0.5, 1.2, -2.0, 1.9, 3.0, 3.7)
    u_l, u_r = HipDamper(5.0).command(obs)
    # q_dot = d/dt hip_joint_angle(phi, alpha) = -phi_dot - alpha_dot; u = -b q_dot
    q_l_dot = hip_joint_angle(obs.phi_l_dot, obs.alpha_dot) - 0.5 * math.pi
    q_r_dot = hip_joint_angle(obs.phi_r_dot, obs.alpha_dot) - 0.5 * math.pi
    assert (u_l, u_r) == pytest.approx((-5.0 * q_l_dot, -5.0 * q_r_dot), rel=1e-15)
    assert (u_l, u_r) == (-5.0 * 1.5, -5.0 * -3.5)
    assert HipDamper(0.0).command(obs) == (0.0, 0.0)
    with pytest.raises(ValueError, match="safe_hip_damping"):
        HipDamper(-1.0)


def test_the_supervisor_reports_each_takeover_and_each_end_once() -> None:
    events: list[SafetyEvent] = []
    supervisor: SafetySupervisor[tuple[float, float]] = SafetySupervisor(lambda obs: (obs, -obs), events.append)
    assert supervisor.commanded(0, (1.0, 2.0)) == (1.0, 2.0)
    assert supervisor.safe(1, 3.0, CAUSE_NO_LAYER) == (3.0, -3.0)
    assert supervisor.safe(2, 4.0, CAUSE_WATCHDOG) == (4.0, -4.0)  # still on: no second event
    assert supervisor.commanded(3, (5.0, 6.0)) == (5.0, 6.0)
    assert supervisor.commanded(4, (5.0, 6.0)) == (5.0, 6.0)
    assert events == [SafetyEvent(1, True, CAUSE_NO_LAYER), SafetyEvent(3, False, 0.0)]


# --------------------------------------------------------------------------------- reference holder
def test_the_reference_holder_applies_the_answer_to_an_event_and_drops_older_ones() -> None:
    initial = BipedReferences(0.1, 1.9, 3.5)
    holder = ReferenceHolder(initial)
    holder.take("event", 10, {"trunk_reference": 0.2})
    holder.take("event", 20, {"landing_angle_reference": 2.0})
    holder.take("stride", 20, {"desired_speed": 3.7})
    assert holder.waiting("event", 20) and not holder.waiting("stride", 10)
    holder.apply("event", 20)  # the answer to 20; 10's (given up on) is dropped, not applied
    assert holder.refs == BipedReferences(0.1, 2.0, 3.5)
    assert not holder.waiting("event", 10)
    holder.apply("stride", 20)
    assert holder.refs == BipedReferences(0.1, 2.0, 3.7)
    assert initial == BipedReferences(0.1, 1.9, 3.5)  # the initial references are copied, never changed
    holder.reset(initial)
    assert holder.refs == initial and holder.pending == {"event": {}, "stride": {}}


def test_the_reference_holder_applies_everything_that_arrived_stride_layer_first() -> None:
    holder = ReferenceHolder(BipedReferences(0.0, 0.0, 0.0))
    holder.take("event", 30, {"desired_speed": 1.0})
    holder.take("stride", 40, {"desired_speed": 2.0})
    holder.take("event", 20, {"desired_speed": 0.5, "trunk_reference": 0.3})
    holder.apply_all()  # real-time mode: stride first, then the event layer's in stamp order
    assert holder.refs == BipedReferences(0.3, 0.0, 1.0)
    assert holder.pending == {"event": {}, "stride": {}}


@pytest.mark.parametrize(("layer", "values", "problem"), [
    ("real_time", {"desired_speed": 1.0}, "no reference updates from"),
    ("event", {"speed": 1.0}, "unknown references"),
])
def test_the_reference_holder_refuses_what_no_layer_sends(layer: str, values: dict[str, float], problem: str) -> None:
    with pytest.raises(ValueError, match=problem):
        ReferenceHolder(BipedReferences(0.0, 0.0)).take(layer, 0, values)


def test_the_initial_references_are_the_controllers_at_the_configured_section() -> None:
    config, sim = build("biped_speed_regulator.yaml")
    controller = config.control.controller()
    controller.set_memory([float(v) for v in registry.to_internal(sim, config.guess)[7:]])
    r = controller.references
    assert registry.initial_references(config) == BipedReferences(r.trunk_reference, r.landing_angle,
                                                                  r.desired_speed)


# ------------------------------------------------------------------- the runtime driving a plant
def test_a_supervised_run_through_the_hardware_interface_is_the_offline_run_bit_for_bit() -> None:
    config, sim = build("biped_speed_regulator.yaml")
    section = registry.to_internal(sim, config.guess)
    offline = run_layered(sim, config.control.controller(), section, 1e-3, 3)
    supervised = run_supervised(sim, config.control.controller(), section, 1e-3, 3)
    np.testing.assert_array_equal(supervised.result.sections, offline.sections)
    assert supervised.result.ticks == offline.ticks and not supervised.safety


def test_a_silent_real_time_layer_hands_the_ticks_to_the_safe_policy_and_back() -> None:
    config, sim = build("biped_speed_regulator.yaml")
    section = registry.to_internal(sim, config.guess)
    silent = range(300, 320)
    run = run_supervised(sim, config.control.controller(), section, 1e-3, 2, silent_ticks=lambda k: k in silent,
                         safe_hip_damping=5.0)
    assert run.safety == [SafetyEvent(300_000_000, True, CAUSE_WATCHDOG), SafetyEvent(320_000_000, False, 0.0)]
    replay = run_supervised(sim, config.control.controller(), section, 1e-3, 2)
    assert run.efforts[:300] == replay.efforts[:300]  # the same run up to the outage
    assert run.efforts[300] != replay.efforts[300]
    damper = HipDamper(5.0)
    assert all(run.efforts[k] == damper.command(run.observations[k]) for k in silent)  # on what the layers see
    assert run.efforts[320] != damper.command(run.observations[320])  # and the law's again after it
    assert not run.result.fallen and len(run.result.strides) == 2  # a 20 ms outage: the biped runs on


# ------------------------------------------------------------------------- falls (the control side's)
@pytest.mark.parametrize(("change", "reason"), [
    ({}, ""),
    ({1: 0.29}, "hip too low"),  # hip_floor 0.3 m
    ({2: math.radians(91)}, "trunk beyond 90 deg"),
    ({2: math.radians(-91)}, "trunk beyond 90 deg"),
    ({3: math.radians(-1)}, "left leg angle out of range"),
    ({4: math.radians(181)}, "right leg angle out of range"),
    ({1: math.nan}, "hip too low"),
])
def test_the_fall_detector_applies_the_models_rule(change: dict[int, float], reason: str) -> None:
    state = [0.0, 0.9, 0.05, math.radians(70), math.radians(110), 3.0, 0.0, 0.0, 0.0, 0.0]
    for index, value in change.items():
        state[index] = value
    assert FallDetector(0.3).reason(state) == reason


def test_the_fall_detector_on_the_state_sees_the_plants_fall_at_its_tick() -> None:
    """Drives off from the fixed point: the biped falls; the detector, given each tick's state (what the
    state message carries), reports nothing before the plant's fall and the plant's reason at it."""
    config, sim = build("biped_speed_regulator.yaml")
    plant = BipedPlant(sim, registry.to_internal(sim, config.guess), 1e-3)
    detector = FallDetector(sim.hip_floor * sim.params.leg_length)
    falls: list[PlantEvent] = []
    while not plant.fallen and plant.tick < 5000:
        assert detector.reason(plant.y[:10]) == "", plant.tick
        falls = [e for e in plant.step((0.0, 0.0)) if e.kind == "fall"]
    assert plant.fallen and falls
    assert detector.reason(falls[0].state) == falls[0].reason.split(": ")[-1]


# ------------------------------------------------------------------------------- tick timing
def test_the_tick_timer_counts_overruns_and_jitter_on_fake_clocks() -> None:
    now, cpu = [0.0], [0.0]
    timer = TickTimer(1e-3, clock=lambda: now[0], cpu_clock=lambda: cpu[0], window=4)
    for start, latency, work in [(0.0, 2e-4, 1e-4), (1.0e-3, 3e-4, 1e-4), (2.5e-3, 1.5e-3, 2e-4), (3.0e-3, 1e-4, 0.0)]:
        now[0] = start
        timer.start()
        now[0] += latency
        cpu[0] += work
        timer.written()
    assert timer.due
    s = timer.summary()
    assert (s.ticks, s.overruns, s.total_overruns) == (4, 1, 1)  # the 1.5 ms tick missed its deadline
    assert s.latency_max == pytest.approx(1.5e-3) and s.latency_p50 == pytest.approx(2e-4)
    assert s.jitter_p99 == pytest.approx(5e-4)  # starts 1.0, 1.5, 0.5 ms apart: |1.5 - 1| = |0.5 - 1| = 0.5 ms
    assert s.cpu_per_tick == pytest.approx(1e-4)
    assert not timer.due and timer.summary().ticks == 0  # a new window


def test_a_dropped_tick_is_an_overrun_and_counted() -> None:
    """Dropped: by the loop (a newer tick is in), or by the next start (its effort never written)."""
    now = [0.0]
    timer = TickTimer(1e-3, clock=lambda: now[0], cpu_clock=lambda: 0.0, window=4)
    for k, end in enumerate(("written", "drop", "none", "written")):
        now[0] = k * 1e-3
        timer.start()
        now[0] += 2e-4
        if end == "written":
            timer.written()
        elif end == "drop":
            timer.drop()
    s = timer.summary()
    assert (s.ticks, s.overruns, s.dropped, s.total_ticks) == (4, 2, 2, 4)
    assert s.latency_max == pytest.approx(2e-4)  # the written ticks' only
    lockstep = TickTimer(1e-3, clock=lambda: now[0], cpu_clock=lambda: 0.0, paced=False)
    lockstep.start()
    now[0] += 5e-3  # a lockstep tick that waits for the layers: by design, no overrun
    lockstep.written()
    assert lockstep.summary().overruns == 0


def test_the_tick_timer_refuses_a_bad_period() -> None:
    with pytest.raises(ValueError, match="period"):
        TickTimer(0.0)
