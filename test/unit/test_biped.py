"""Extended Trunk-SLIP biped (ch. 5): checked orbits, impact momenta, power balance, sampling."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from slip_sim.models import biped
from slip_sim.models.biped import BipedParameters
from slip_sim.models.hybrid import ControlMode, IntegratorSettings

from support import build, fixed_point

P = BipedParameters().constants()


def degrees_section(section: np.ndarray) -> list[float]:
    return [float(section[0]), *np.degrees(section[1:7])]


@pytest.mark.parametrize(
    "config, expected, max_eig",
    [
        ("biped.yaml", (4.0192, 11.873, 111.776, 97.992, 190.93, 9.295, 41.57), 0.915),
        pytest.param("biped_table51.yaml", (3.6638, 11.026, 120.780, 97.784, 300.07, 17.797, 80.59), 0.763,
                     marks=pytest.mark.slow),
        pytest.param("biped_speed_feedback.yaml", (3.8395, 13.225, 111.361, 99.979, 171.54, 9.547, 36.72), 0.758,
                     marks=pytest.mark.slow),
        pytest.param("biped_transition.yaml", (3.8395, 13.225, 111.361, 99.979, 171.54, 9.547, 36.72), 0.391,
                     marks=pytest.mark.slow),
    ],
)
def test_checked_orbits(config: str, expected: tuple[float, ...], max_eig: float) -> None:
    _, fp = fixed_point(config)
    assert_allclose(degrees_section(fp.section), expected, rtol=1e-3)
    assert fp.max_abs_eigenvalue == pytest.approx(max_eig, abs=0.01)


def test_default_mean_speed() -> None:
    _, fp = fixed_point("biped.yaml")
    assert fp.stride.mean_speed == pytest.approx(4.050, abs=1e-3)


@pytest.mark.slow
def test_speed_regulator_removes_the_speed_error() -> None:
    """docs/conventions.md: with v_cmd = 3.70 inside the reset window the mean speed settles at 3.700."""
    sim, fp = fixed_point("biped_speed_regulator.yaml")
    assert fp.stride.mean_speed == pytest.approx(3.700, abs=1e-6)
    assert fp.max_abs_eigenvalue < 1.0
    assert sim.section_names[-2:] == ("landing_angle_deg", "speed_integral_mps")


def random_touchdown_state(rng: np.random.Generator, leg: str) -> np.ndarray:
    """A flight state with the foot of ``leg`` on the ground (y = l0 sin phi)."""
    l0 = P[5]
    phi_l, phi_r = rng.uniform(1.7, 2.1), rng.uniform(1.3, 1.9)
    phi = phi_l if leg == "left" else phi_r
    q = np.array([0.3, l0 * math.sin(phi), rng.uniform(-0.3, 0.4), phi_l, phi_r])
    qd = np.array([rng.uniform(3, 5), rng.uniform(-1.5, -0.2), *rng.uniform(-3, 3, 3)])
    return np.concatenate([q, qd])


@pytest.mark.parametrize("leg", ["left", "right"])
def test_impact_conserves_momenta(leg: str) -> None:
    """Plastic impact: 5.18-5.21 (as corrected) conserved to 1e-10, 5.22 holds, energy is lost."""
    rng = np.random.default_rng(3)
    swing = "right" if leg == "left" else "left"
    for _ in range(25):
        before = random_touchdown_state(rng, leg)
        foot_x = float(before[0]) - P[5] * math.cos(float(before[biped.LEG_INDEX[leg]]))
        after = biped.impact(before, leg, P, foot_x)
        for quantity in (
            lambda s: biped.swing_thigh_momentum(s, swing, P),
            lambda s: biped.trunk_momentum(s, P),
            lambda s, foot_x=foot_x: biped.contact_angular_momentum(s, foot_x, P),
            lambda s: biped.leg_axial_momentum(s, leg, P),
        ):
            assert quantity(after) == pytest.approx(quantity(before), abs=1e-10)
        i = biped.LEG_INDEX[leg]
        phi = after[i]
        assert after[5] * math.sin(phi) - after[6] * math.cos(phi) + P[5] * after[i + 5] == pytest.approx(0, abs=1e-12)
        assert_allclose(after[:5], before[:5], atol=0)
        assert biped.mechanical_energy(after, None, P) <= biped.mechanical_energy(before, None, P) + 1e-9


@pytest.mark.parametrize("stance", [0, biped.LEFT, biped.RIGHT])
def test_power_balance(stance: int) -> None:
    """dE/dt = hip power - c l_dot^2 (stance) or = hip power (flight), at random states and torques."""
    rng = np.random.default_rng(11)
    leg = {0: None, biped.LEFT: "left", biped.RIGHT: "right"}[stance]
    for _ in range(20):
        state = random_touchdown_state(rng, leg or "left")
        state[1] *= rng.uniform(0.9, 1.0)  # compress the leg: the hip stays on the leg line
        foot_x = 0.0
        if leg is not None:
            phi = float(state[stance])
            foot_x = float(state[0]) - float(state[1]) / math.tan(phi)
            jac = biped.constraint_jacobian(state, leg, foot_x)
            state[5:10] -= jac * float(jac @ state[5:10]) / float(jac @ jac)  # J q_dot = 0
        y = np.concatenate([state, [0.0, 0.0]])
        u_l, u_r = rng.uniform(-150, 150, 2)
        f = biped.rhs(y, u_l, u_r, stance, foot_x, P)
        eps = 1e-7

        def energy(z: np.ndarray, leg: str | None = leg, foot_x: float = foot_x) -> float:
            return biped.mechanical_energy(z, leg, P, foot_x if leg else None)

        d_energy = (energy(y + eps * f) - energy(y - eps * f)) / (2 * eps)
        assert d_energy == pytest.approx(f[10] - f[11], rel=1e-6, abs=1e-5)
        assert f[10] == pytest.approx(biped.hip_power(state, np.array([u_l, u_r])), rel=1e-12)


def com_and_momentum(state: np.ndarray) -> tuple[float, float, float]:
    """Whole-body CoM (x, y) and angular momentum about it."""
    _, mb, ml, _, _, _, r0, rl, _, _ = P
    x, yy, a, pl, pr = state[:5]
    cx = (mb * (x + r0 * math.sin(a)) + ml * (2 * x - rl * math.cos(pl) - rl * math.cos(pr))) / (mb + 2 * ml)
    cy = (mb * (yy + r0 * math.cos(a)) + ml * (2 * yy - rl * math.sin(pl) - rl * math.sin(pr))) / (mb + 2 * ml)
    # linear momentum from the two leg-axis projections (any two independent directions)
    p_l = biped.leg_axial_momentum(state, "left", P)
    p_r = biped.leg_axial_momentum(state, "right", P)
    basis = np.array([[math.cos(pl), math.sin(pl)], [math.cos(pr), math.sin(pr)]])
    px, py = np.linalg.solve(basis, [p_l, p_r])
    h_origin = biped.contact_angular_momentum(state, 0.0, P)
    h_com = h_origin - (cx * py - cy * px)
    return cx, cy, h_com


def test_flight_angular_momentum_about_com_is_conserved_with_hip_torques() -> None:
    """Hip torques are internal action-reaction pairs: no drift of the angular momentum in flight."""
    _, sim = build("biped.yaml")
    rng = np.random.default_rng(5)
    state = random_touchdown_state(rng, "left")
    state[1] += 0.3
    phase = sim.flight_phase("right")
    y = np.concatenate([state, [0.0, 0.0]])
    h0 = com_and_momentum(state)[2]
    from slip_sim.models.hybrid import ControlSignal, integrate_phase

    control = ControlSignal(lambda t, z: np.array([80.0 * math.sin(9 * t), -60.0]), ControlMode.CONTINUOUS, 1e-3)
    settings = IntegratorSettings(step=2e-4, max_phase_time=0.15)
    result = integrate_phase(phase, 0.0, y, control, settings)
    assert result.t > 0.1
    assert com_and_momentum(result.y)[2] == pytest.approx(h0, abs=1e-8)


def test_sampled_mode_converges_to_continuous() -> None:
    config, sim = build("biped.yaml")
    _, fp = fixed_point("biped.yaml")
    exact = sim.stride(fp.section).section
    """The zero-order hold carries across touchdown/liftoff, so the error depends on where the events
    fall between ticks and is not monotonic; overall it shrinks at least ~linearly with the period."""
    errors = []
    periods = (4e-3, 2e-3, 1e-3, 5e-4, 2.5e-4, 1.25e-4)
    for period in periods:
        settings = IntegratorSettings(step=min(period, 5e-4), control_mode=ControlMode.SAMPLED, control_period=period)
        sampled = type(sim)(sim.params, config.control.controller(), settings).stride(fp.section).section
        errors.append(float(np.linalg.norm(sampled - exact)))
    slope = np.polyfit(np.log(periods), np.log(errors), 1)[0]
    assert slope > 0.8, errors
    assert errors[-1] < 0.1 * errors[0], errors


def test_fall_is_detected_with_a_reason() -> None:
    _, sim = build("biped.yaml")
    _, fp = fixed_point("biped.yaml")
    section = fp.section.copy()
    section[0] -= 2.0  # a large speed drop: the runner falls within a few strides
    for _ in range(30):
        result = sim.stride(section)
        if result.fell:
            break
        section = result.section
    assert result.fell
    assert result.fall_reason
    assert result.events[-1].kind == "fall"
    assert np.all(np.isnan(result.section))
