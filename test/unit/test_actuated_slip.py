"""actuated-SLIP: docs/conventions.md's checked Fig 3.1 numbers and physics invariants."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from slip_control.laws.actuated_slip import ConstantStanceTorque
from slip_sim.models.actuated_slip import (
    ActuatedSlip,
    ActuatedSlipParameters,
    mechanical_energy,
    vertical_ground_force,
)
from slip_sim.models.common import Trajectory
from slip_sim.models.hybrid import ControlMode, IntegratorSettings

from support import fixed_point


def test_fig_3_1_fixed_point_and_stability() -> None:
    _, fp = fixed_point("actuated_slip.yaml")
    assert_allclose(fp.section, [0.970605, 0.160691], atol=1e-5)
    assert_allclose(sorted(fp.eigenvalues.real, reverse=True), [0.71988, -0.71919], atol=1e-4)
    assert_allclose(fp.eigenvalues.imag, 0.0, atol=1e-12)
    assert_allclose(fp.singular_values, [0.8891, 0.5823], atol=1e-4)
    assert fp.contraction == pytest.approx(0.5648, abs=1e-4)
    stride = fp.stride
    assert stride.hip_work / stride.stride_length == pytest.approx(0.2200, abs=1e-4)
    assert stride.mean_speed == pytest.approx(0.89997, abs=1e-5)


def test_liftoff_leg_still_compressed() -> None:
    """docs/conventions.md: at the Fig 3.1 point the leg is still compressed at liftoff, l ~ 0.944."""
    sim, fp = fixed_point("actuated_slip.yaml")
    liftoff = next(e for e in fp.stride.events if e.kind == "liftoff")
    foot_x = 0.0
    l = math.hypot(liftoff.state[0] - foot_x, liftoff.state[1])
    assert l == pytest.approx(0.944, abs=1e-3)
    # The event is located on the integrator's trajectory: the liftoff function vanishes there.
    p = sim.params
    force = vertical_ground_force(liftoff.state, p.hip_torque, foot_x, p.relative_stiffness, p.damping)
    assert abs(force) < 1e-8


def test_events_located_to_nanoseconds() -> None:
    """Shrinking the event tolerance 1000x moves the stride time by < 1e-9."""
    p = ActuatedSlipParameters()
    section = np.array([0.970605, 0.160691])
    times = []
    for tol in (1e-9, 1e-12):
        settings = IntegratorSettings(step=1e-3, event_time_tolerance=tol)
        sim = ActuatedSlip(p, ConstantStanceTorque(p.hip_torque), settings)
        times.append(sim.stride(section).stride_time)
    assert abs(times[0] - times[1]) < 1e-9


def test_passive_slip_conserves_energy() -> None:
    """tau = 0, zeta = 0: mechanical energy is constant to 1e-9 (relative) through every stride."""
    p = ActuatedSlipParameters(
        relative_stiffness=20.0, landing_angle=math.radians(68.0), hip_torque=0.0, damping_ratio=0.0
    )
    sim = ActuatedSlip(p, ConstantStanceTorque(0.0), IntegratorSettings(step=5e-4))
    section = np.array([1.1, 0.2])
    energy0 = 0.5 * section[0] ** 2 + math.sin(p.landing_angle)
    strides = 0
    for _ in range(50):
        trajectory = Trajectory()
        result = sim.stride(section, trajectory)
        # within the stride: stance samples include the spring energy (foot at the origin)
        for t, y, phase in zip(trajectory.t, trajectory.y, trajectory.phase, strict=True):
            energy = mechanical_energy(y, p.relative_stiffness, 0.0 if phase == "stance" else None)
            assert abs(energy - energy0) / energy0 < 1e-9, (strides, t)
        if result.fell:
            break
        section = result.section
        assert abs(0.5 * section[0] ** 2 + math.sin(p.landing_angle) - energy0) / energy0 < 1e-9
        strides += 1
    assert strides >= 3


@pytest.mark.parametrize("torque, zeta", [(0.3, 0.2), (-0.1, 0.5)])
def test_stance_energy_balance(torque: float, zeta: float) -> None:
    """Energy change over stance = hip work - damping loss (trapezoid over the RK4 samples)."""
    p = ActuatedSlipParameters(hip_torque=torque, damping_ratio=zeta)
    sim = ActuatedSlip(p, ConstantStanceTorque(torque), IntegratorSettings(step=2e-4))
    trajectory = Trajectory()
    sim.stride(np.array([1.0, 0.2]), trajectory)
    t, y, _ = trajectory.arrays()
    stance = np.array([ph == "stance" for ph in trajectory.phase])
    t, y = t[stance], y[stance]
    y = np.vstack([sim.initial_state(np.array([1.0, 0.2])), y])
    t = np.concatenate([[0.0], t])
    dx, yy = y[:, 0], y[:, 1]
    l = np.hypot(dx, yy)
    l_dot = (dx * y[:, 2] + yy * y[:, 3]) / l
    phi = np.arctan2(yy, -dx)
    energy = 0.5 * (y[:, 2] ** 2 + y[:, 3] ** 2) + yy + 0.5 * p.relative_stiffness * (1 - l) ** 2
    loss = np.trapezoid(p.damping * l_dot**2, t)
    work = torque * (phi[-1] - phi[0])
    assert energy[-1] - energy[0] == pytest.approx(work - loss, abs=1e-6)


def test_sampled_mode_equals_continuous_for_constant_torque() -> None:
    """Stance starts on a tick and its torque is constant: the hold changes nothing."""
    p = ActuatedSlipParameters()
    section = np.array([0.970605, 0.160691])
    exact = ActuatedSlip(p, ConstantStanceTorque(p.hip_torque), IntegratorSettings(step=2.5e-4)).stride(section)
    settings = IntegratorSettings(step=2.5e-4, control_mode=ControlMode.SAMPLED, control_period=1e-3)
    sampled = ActuatedSlip(p, ConstantStanceTorque(p.hip_torque), settings).stride(section)
    assert_allclose(sampled.section, exact.section, atol=1e-10)
    assert sampled.stride_time == pytest.approx(exact.stride_time, abs=1e-9)
