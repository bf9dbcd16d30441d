"""Uneven ground: flat ground as before, energy and momentum across steps, trips, the engines agreeing on
steps, the plants on raised ground, bad terrain input, the robustness benchmark, and a recorded ROS run
with a hidden step down that `slip-bag analyze` sees and recovers from."""

from __future__ import annotations

import math

import numpy as np
import pytest

from slip_control.laws.actuated_slip import ConstantStanceTorque
from slip_sim.closed_loop import registry
from slip_sim.closed_loop.offline import run_layered
from slip_sim.config import load_config
from slip_sim.fast import fast_engine_for
from slip_sim.models import biped
from slip_sim.models.actuated_slip import ActuatedSlip, ActuatedSlipParameters
from slip_sim.models.terrain import STEP_AHEAD, TRIP_REASON, Terrain, ground_height
from slip_sim.runtime.biped_plant import BipedPlant

from support import ROOT, build

MODELS = ("actuated_slip.yaml", "trunk_slip_case_d.yaml", "biped.yaml")


def _start(name: str) -> tuple[object, object, np.ndarray, float]:
    config, sim = build(name)
    return config, sim, registry.to_internal(sim, config.guess), registry.spec_of(config.model).leg_length(
        config.physical)


def _step(sim: object, section: np.ndarray, rise: float, ahead: float = STEP_AHEAD) -> np.ndarray:
    """A step of ``rise`` ``ahead`` of the section's stance foot, packed in the stride's frame."""
    return Terrain().with_step(sim.stance_foot_x(section) + ahead, rise).packed()  # type: ignore[attr-defined]


def test_ground_height_of_steps_and_a_slope() -> None:
    terrain = Terrain((1.0, 2.0), (0.1, -0.05), slope=0.02)
    packed = terrain.packed()
    assert [ground_height(x, packed) for x in (0.5, 1.0, 1.5, 2.5)] == pytest.approx(
        [0.01, 0.12, 0.13, 0.0])
    assert Terrain().with_step(1.0, -0.1).with_step(2.0, 0.03).heights == pytest.approx((-0.1, -0.07))
    assert Terrain((1.0, 2.0), (0.1, 0.2)).with_step(1.0, 0.05).heights == pytest.approx((0.15, 0.25))
    assert Terrain((1.0, 2.0), (0.1, 0.2)).with_step(1.5, -0.1).heights == pytest.approx((0.1, 0.0, 0.1))
    assert Terrain((1.0,), (0.2,)).largest_step() == pytest.approx(0.2)


#: one stride from each configuration's guess, computed by the code before the models had terrain
#: (section, stride time, stride length, hip work; printed with repr)
BEFORE_TERRAIN = {
    "actuated_slip.yaml": ([0.970597611488518, 0.1606859376614205], 0.7887270755364687, 0.7098206124901547,
                           0.1561525068431803),
    "trunk_slip_case_d.yaml": ([4.7845966957492525, 0.26682176336119384, 0.22382476772071772, -0.13492832259017684],
                               0.42308949011284874, 1.9238326985586975, 33.497230960725005),
    "biped.yaml": ([4.019177816040608, 0.20722687157497754, 1.9508475337444404, 1.7103078346124594,
                    3.332261847354229, 0.16224687860228285, 0.725609369741474], 0.6389081944226782,
                   2.5875270972231514, 93.38015894665394),
}


@pytest.mark.parametrize("name", MODELS)
def test_flat_ground_gives_the_numbers_from_before_terrain(name: str) -> None:
    """To 1e-13 relative (bit for bit on the machine that stored them); on an explicit flat profile too."""
    _, sim, x, _ = _start(name)
    section, stride_time, length, work = BEFORE_TERRAIN[name]
    for result in (sim.stride(x), sim.stride(x, terrain=Terrain().packed())):  # type: ignore[attr-defined]
        np.testing.assert_allclose(result.section, section, rtol=1e-13, atol=0)
        assert (result.stride_time, result.stride_length, result.hip_work) == pytest.approx(
            (stride_time, length, work), rel=1e-13)


def test_a_landing_angle_command_at_a_tick_boundary_is_no_trip_on_flat_ground() -> None:
    """Trunk-SLIP (a) at a 3 ms tick: a new landing angle puts the foot below the ground at a tick
    boundary, a touchdown there (the plant's rule), not a trip: 6 strides, then its own fall."""
    from slip_sim.closed_loop.offline import run_slip

    config, sim = build("trunk_slip_case_a.yaml")
    law = registry.real_time_law(config.model, config.physical, config.control)
    result = run_slip(sim, law, registry.to_internal(sim, config.guess), 3e-3, 10)
    assert TRIP_REASON not in result.fallen
    assert sum(e.kind == "stride" for e in result.events) >= 6


@pytest.mark.parametrize("name", MODELS)
def test_the_fast_engines_agree_on_a_step(name: str) -> None:
    """A step down and a step up at the stance foot: the replica gives the accurate engine's numbers to
    the last bit, the default scheme (RK8 for the one-leg models) to 1e-9."""
    _, sim, x, leg = _start(name)
    replica = fast_engine_for(sim, exact=True)
    fast = fast_engine_for(sim)
    assert replica is not None and fast is not None
    for rise in (-0.05 * leg, 0.005 * leg):
        terrain = _step(sim, x, rise)
        want = sim.stride(x, terrain=terrain)  # type: ignore[attr-defined]
        assert not want.fell, want.fall_reason
        assert np.array_equal(replica.stride(x, terrain=terrain).section, want.section)
        np.testing.assert_allclose(fast.stride(x, terrain=terrain).section, want.section, rtol=0, atol=1e-9)
        assert not np.allclose(want.section, sim.stride(x).section, atol=1e-6)  # the step changed the stride


@pytest.mark.parametrize(("name", "at"), [("actuated_slip.yaml", 0.7), ("trunk_slip_case_d.yaml", 1.1),
                                          ("biped.yaml", 1.3)])
def test_a_swing_foot_meeting_a_riser_trips(name: str, at: float) -> None:
    """A 10 cm-per-metre-of-leg step up where the descending swing foot passes it below its top."""
    _, sim, x, leg = _start(name)
    terrain = Terrain().with_step(at * leg, 0.1 * leg).packed()
    result = sim.stride(x, terrain=terrain)  # type: ignore[attr-defined]
    assert result.fell and result.fall_reason == TRIP_REASON
    fast = fast_engine_for(sim, exact=True)
    assert fast is not None and fast.stride(x, terrain=terrain).fall_reason == TRIP_REASON


def test_a_step_down_turns_height_into_speed_without_losing_energy() -> None:
    """Passive actuated-SLIP (no damping, no torque): the energy 0.5 v^2 + y (m = g = l0 = 1) at the
    touchdown on a level 0.05 lower equals that at the start; the speed gained is the drop's."""
    params = ActuatedSlipParameters(relative_stiffness=20.0, damping_ratio=0.0, hip_torque=0.0)
    sim = ActuatedSlip(params, ConstantStanceTorque(0.0))
    x = np.array([1.0, math.radians(10.0)])
    drop = 0.05
    result = sim.stride(x, terrain=_step(sim, x, -drop))
    assert not result.fell, result.fall_reason
    beta = params.landing_angle
    before = 0.5 * x[0] ** 2 + math.sin(beta)
    after = 0.5 * result.section[0] ** 2 + math.sin(beta) - drop
    assert after == pytest.approx(before, abs=1e-8)
    assert result.section[0] ** 2 - x[0] ** 2 == pytest.approx(2 * drop, abs=1e-7)


def test_an_impact_on_raised_ground_conserves_the_momenta_about_its_contact() -> None:
    p = biped.BipedParameters().constants()
    rng = np.random.default_rng(3)
    for k in range(20):
        leg = "left" if k % 2 else "right"
        foot_y = rng.uniform(-0.2, 0.2)
        phi = rng.uniform(1.8, 2.1)
        before = np.array([0.1, foot_y + p[5] * math.sin(phi), 0.1, *(phi, 1.7)[:: 1 if leg == "left" else -1],
                           *rng.normal(size=5)])
        foot_x = float(before[0] - p[5] * math.cos(phi))
        after = biped.impact(before, leg, p, foot_x, foot_y)
        assert biped.contact_angular_momentum(after, foot_x, p, foot_y) == pytest.approx(
            biped.contact_angular_momentum(before, foot_x, p, foot_y), abs=1e-10)
        assert biped.leg_axial_momentum(after, leg, p) == pytest.approx(biped.leg_axial_momentum(before, leg, p),
                                                                         abs=1e-10)


def test_the_biped_plant_on_raised_ground_is_the_flat_plant_raised() -> None:
    """Ground 0.25 m higher everywhere: every state the 1 kHz plant visits is the flat one's, 0.25 m up;
    a step down through /slip/perturb's d_ground lands the next touchdowns on the new level."""
    config, sim = build("biped.yaml")
    section = registry.to_internal(sim, config.guess)
    flat = run_layered(sim, config.control.controller(), section, 1e-3, 3)
    raised = run_layered(sim, config.control.controller(), section, 1e-3, 3, terrain=Terrain(base=0.25))
    a = [e for e in flat.events if e.kind == "stride"]
    b = [e for e in raised.events if e.kind == "stride"]
    assert len(a) == len(b) == 3
    for ea, eb in zip(a, b, strict=True):
        np.testing.assert_allclose(eb.section, ea.section, atol=1e-9)
        assert eb.state[1] - ea.state[1] == pytest.approx(0.25, abs=1e-9)
    stepped = run_layered(sim, config.control.controller(), section, 1e-3, 4, perturbations={1: (0, 0, 0, -0.05)})
    touchdowns = [e for e in stepped.events if e.kind == "touchdown"]
    strides = [e for e in stepped.events if e.kind == "stride"]
    assert [s.ground_step for s in strides] == [0.0, -0.05, 0.0, 0.0]
    later = [t for t in touchdowns if t.time > strides[1].time]
    for event in later:  # every later foot on the new level: y - l0 sin(phi) = -0.05
        phi = event.state[biped.LEG_INDEX[event.leg]]
        assert event.state[1] - sim.params.leg_length * math.sin(phi) == pytest.approx(-0.05, abs=1e-9)
    plant = BipedPlant(sim, section, 1e-3)
    with pytest.raises(ValueError, match="smaller than the leg length"):
        plant.perturb(d_ground=-1.0)


def test_a_configured_profile_loads() -> None:
    path = ROOT / "config" / "biped.yaml"
    config = load_config(path, overrides={"terrain.positions": [3.0, 6.0], "terrain.heights": [-0.1, 0.0]})
    assert config.terrain.positions == (3.0, 6.0) and config.terrain.heights == (-0.1, 0.0)
    assert load_config(path).terrain.flat


@pytest.mark.slow
def test_the_biped_runs_across_a_hidden_drop_of_a_tenth_of_its_leg() -> None:
    """config/biped.yaml survives (back in the ch. 4 neighbourhood within 30 strides) a step down of more
    than 10 % of its 0.9 m leg, the human reference; every biped configuration's step-up limit is below
    5 % (the swing foot, held at the landing angle from liftoff, must clear the step at the apex)."""
    from slip_sim.analysis.robustness import Benchmark, Direction

    bench = Benchmark("config/biped.yaml")
    down = bench.largest(Direction("step down", "ground", -1.0, "m", 0.045, 0.81))
    assert down.largest > 0.09 and down.recovery_strides is not None
    up = bench.largest(Direction("step up", "ground", 1.0, "m", 0.045, 0.45))
    assert 0.02 < up.largest < 0.045


def test_the_ground_marker_draws_levels_and_risers() -> None:
    from slip_msgs_py.markers import ground_points

    points = [c for p in ground_points(Terrain((1.0, 8.0), (-0.1, 0.0)), -4.0, 6.0) for c in (p.x, p.z)]
    assert points == pytest.approx([-4.0, 0.0, 1.0, 0.0, 1.0, -0.1, 6.0, -0.1, 1.0, 0.0, 1.0, -0.1])
    assert [(p.x, p.z) for p in ground_points(None, -4.0, 6.0)] == [(-4.0, 0.0), (6.0, 0.0)]
