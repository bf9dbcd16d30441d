"""The touchdown's feasibility in the project's own model: the plastic impact's impulse on the foot, its
components and the flags a one-sided frictional ground raises (docs/conventions.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from slip_sim.analysis.impact import ImpactFeasibility, touchdown_impacts
from slip_sim.closed_loop import registry
from slip_sim.closed_loop.offline import run_layered
from slip_sim.config import load_config
from slip_sim.models.biped import LEG_INDEX, contact_jacobian, impact, mass_matrix, touchdown_impulse


def fixed_point_stride() -> tuple:
    config = load_config("config/biped.yaml")
    biped = registry.build(config)
    section = registry.to_internal(biped, config.guess)
    return config, biped, section, biped.stride(section)


def test_the_impulse_is_the_impacts_generalized_impulse() -> None:
    """J^T lambda, with lambda from the impulse's components, is M (q_dot+ - q_dot-) in all five
    coordinates, and the impulse is across the leg (none along it: the spring leaves that free)."""
    _, biped, _, stride = fixed_point_stride()
    p = biped.params.constants()
    flight_end = [e for e in stride.events if e.kind == "liftoff"][-1]  # (any pre-impact state will do)
    pre = np.array(flight_end.state, dtype=float)
    phi = float(pre[LEG_INDEX["left"]])
    foot_x = float(pre[0]) - biped.params.leg_length * math.cos(phi)
    post = impact(pre, "left", p, foot_x, 0.0)
    px, py = touchdown_impulse(pre, post, "left", p, foot_x, 0.0)
    assert px * math.cos(phi) + py * math.sin(phi) == pytest.approx(0.0, abs=1e-12)
    lam = px * math.sin(phi) - py * math.cos(phi)
    jac = contact_jacobian(pre, LEG_INDEX["left"], foot_x, 0.0)
    np.testing.assert_allclose(jac * lam, mass_matrix(pre, p) @ (post[5:10] - pre[5:10]), atol=1e-9)


def test_the_fixed_point_touchdown_needs_a_pull() -> None:
    """config/biped.yaml's fixed point: both touchdowns need the ground to pull the foot down (the normal
    impulse about -2.35 N s, the tangential -5.89 N s), which no one-sided ground can."""
    _, _, _, stride = fixed_point_stride()
    impacts = touchdown_impacts(stride.events, friction=1.0)
    assert [i.leg for i in impacts] == ["right", "left"]
    for i in impacts:
        assert i.impulse_x == pytest.approx(-5.89, abs=0.01) and i.impulse_y == pytest.approx(-2.35, abs=0.01)
        assert i.ground_must_pull and not i.feasible and i.friction_needed == math.inf
        assert "must pull" in i.verdict()


def test_the_plants_touchdowns_carry_the_stride_maps_impulse() -> None:
    config, biped, section, _ = fixed_point_stride()
    run = run_layered(biped, config.control.controller(), section, 1e-3, 1)
    touchdowns = [e for e in run.events if e.kind == "touchdown"]
    stride_event = run.strides[0]
    assert touchdowns[-1].impulse == stride_event.impulse
    assert stride_event.impulse[1] < 0 and stride_event.impulse[0] == pytest.approx(-5.89, abs=0.1)


@pytest.mark.parametrize(("px", "py", "mu", "feasible", "needed", "fragment"), [
    (-1.0, 2.0, 1.0, True, 0.5, "feasible"),
    (-3.0, 2.0, 1.0, False, 1.5, "needs friction 1.5 > mu 1"),
    (-3.0, -2.0, 10.0, False, math.inf, "must pull"),
])
def test_the_flags(px: float, py: float, mu: float, feasible: bool, needed: float, fragment: str) -> None:
    impact_ = ImpactFeasibility("left", px, py, mu)
    assert impact_.feasible is feasible and impact_.friction_needed == needed and fragment in impact_.verdict()
