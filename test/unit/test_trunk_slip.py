"""Trunk-SLIP (ch. 4): checked fixed points, instability of cases (a)/(b), power balance, sampling."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from slip_control.laws.trunk_slip import TrunkSlipControlParameters, make_controller
from slip_sim.models.hybrid import ControlMode, IntegratorSettings
from slip_sim.models.trunk_slip import (
    TrunkSlip,
    TrunkSlipParameters,
    leg_geometry,
    mechanical_energy,
    stance_observation,
    stance_rhs,
)
from slip_sim.shared.signals import StanceObservation

from support import fixed_point

D = math.radians


@pytest.mark.parametrize(
    "config, expected, max_eig",
    [
        ("trunk_slip_case_d.yaml", (4.7846, 15.288, 12.824, -7.732), 0.927),
        ("trunk_slip_case_c.yaml", (4.7423, 16.080, 13.783, 14.069), 0.917),
        pytest.param("trunk_slip_case_combined.yaml", (4.8575, 12.895, 12.116, -3.378), 0.898,
                     marks=pytest.mark.slow),
    ],
)
def test_checked_fixed_points(config: str, expected: tuple[float, ...], max_eig: float) -> None:
    _, fp = fixed_point(config)
    ours = [fp.section[0], *np.degrees(fp.section[1:])]
    assert_allclose(ours, expected, rtol=1e-3)
    assert fp.max_abs_eigenvalue == pytest.approx(max_eig, abs=0.005)


@pytest.mark.parametrize(
    "config, overrides",
    [
        ("trunk_slip_case_a.yaml", ()),
        ("trunk_slip_case_b.yaml", ()),
        ("trunk_slip_case_a.yaml", (("leg_reference_deg", 143.22),)),
        ("trunk_slip_case_b.yaml", (("leg_reference_deg", 144.18),)),
    ],
)
@pytest.mark.slow
def test_proprioceptive_flight_reset_is_unstable(config: str, overrides: tuple[tuple[str, object], ...]) -> None:
    _, fp = fixed_point(config, overrides)
    assert fp.max_abs_eigenvalue > 1.01


@pytest.mark.slow
@pytest.mark.parametrize("prop, expro, rounded", [("a", "c", 143.22), ("b", "d", 144.18)])
def test_theta_r_matching_the_landing_angle_gives_the_same_orbit(prop: str, expro: str, rounded: float) -> None:
    """With theta_r = 90 deg + beta_r - alpha*, case (a)/(b) has case (c)/(d)'s orbit (corrected 4.9-4.10);
    docs/conventions.md's 143.22 / 144.18 deg are this value rounded."""
    _, fp_expro = fixed_point(f"trunk_slip_case_{expro}.yaml")
    theta_r = 90.0 + 67.0 - math.degrees(fp_expro.section[2])
    assert theta_r == pytest.approx(rounded, abs=0.005)
    _, fp_prop = fixed_point(f"trunk_slip_case_{prop}.yaml", (("leg_reference_deg", theta_r),))
    assert_allclose(fp_prop.section, fp_expro.section, rtol=1e-6)


@pytest.mark.parametrize("case", ["a", "b", "c", "d", "combined"])
def test_stance_power_balance(case: str) -> None:
    """dE/dt = hip power - c l_dot^2 at arbitrary stance states (directional derivative of E along f)."""
    p = TrunkSlipParameters()
    ctrl = make_controller(case, TrunkSlipControlParameters())
    rng = np.random.default_rng(7)
    foot_x = 0.3
    for _ in range(20):
        y = np.array([rng.uniform(0.0, 0.5), rng.uniform(0.9, 1.05), rng.uniform(-0.4, 0.4),
                      rng.uniform(2, 5), rng.uniform(-1, 1), rng.uniform(-1, 1), 0.0])
        torque = ctrl.stance_torque(stance_observation(y, foot_x, p.hip_to_com))
        f = stance_rhs(y, torque, foot_x, p)
        eps = 1e-6
        d_energy = (mechanical_energy(y + eps * f, p, foot_x) - mechanical_energy(y - eps * f, p, foot_x)) / (2 * eps)
        l_dot = leg_geometry(y, foot_x, 0.0, p.hip_to_com)[1]
        assert d_energy == pytest.approx(f[6] - p.damping * l_dot**2, rel=1e-6, abs=1e-6)


def test_observation_angles() -> None:
    """phi = alpha - theta + 90 deg and its rate, checked against a finite difference."""
    p = TrunkSlipParameters()
    y = np.array([0.1, 0.98, 0.2, 4.0, -0.5, 0.3, 0.0])
    foot_x = 0.4
    obs = stance_observation(y, foot_x, p.hip_to_com)
    assert isinstance(obs, StanceObservation)
    xh, yh = y[0] - 0.1 * math.sin(y[2]), y[1] - 0.1 * math.cos(y[2])
    theta = math.atan2(yh, foot_x - xh)
    assert obs.stance_angle == pytest.approx(y[2] - theta + math.pi / 2, abs=1e-14)
    eps = 1e-7
    f = np.array([y[3], y[4], y[5], 0, 0, 0, 0])
    rate = (stance_observation(y + eps * f, foot_x, 0.1).stance_angle
            - stance_observation(y - eps * f, foot_x, 0.1).stance_angle) / (2 * eps)
    assert obs.stance_rate == pytest.approx(rate, rel=1e-6)


def test_sampled_mode_converges_to_continuous() -> None:
    """Zero-order hold of the PD stance torque: the section map error shrinks ~linearly with the period."""
    p = TrunkSlipParameters()
    ctrl = make_controller("d", TrunkSlipControlParameters(kp=300, kd=5, trunk_reference=D(5), landing_angle=D(67)))
    section = np.array([4.7846, D(15.288), D(12.824), D(-7.732)])
    exact = TrunkSlip(p, ctrl, IntegratorSettings(step=1e-4)).stride(section).section
    errors = []
    for period in (4e-3, 2e-3, 1e-3, 5e-4, 2.5e-4):
        settings = IntegratorSettings(step=1e-4, control_mode=ControlMode.SAMPLED, control_period=period)
        errors.append(float(np.linalg.norm(TrunkSlip(p, ctrl, settings).stride(section).section - exact)))
    assert all(b < a for a, b in itertools.pairwise(errors)), errors
    assert errors[0] / errors[-1] > 8.0, errors
    assert errors[-1] < 1e-3
