"""The one-leg models (Trunk-SLIP, actuated-SLIP) tick by tick: the pure plant against the stride maps
and energy balance, the wire, and the ROS system (simulator + real-time layer, separate processes,
each test on its own ROS domain) against the offline tick-by-tick run."""

from __future__ import annotations

import itertools
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from builtin_interfaces.msg import Time  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from slip_msgs_py import one_leg_wire as wire  # noqa: E402
from slip_sim.closed_loop.offline import run_slip  # noqa: E402
from slip_sim.closed_loop.registry import safe_law  # noqa: E402
from slip_sim.models import actuated_slip, trunk_slip  # noqa: E402
from slip_sim.nodes.node_args import configured_model  # noqa: E402
from slip_sim.runtime.one_leg_plant import OneLegPlant  # noqa: E402
from slip_sim.shared.signals import OneLegObservation  # noqa: E402

from support import ACTUATED, CONFIG, TRUNK_D, joint_state, one_leg_setup  # noqa: E402

D = math.radians


def _stride_map(sim: Any, section: np.ndarray, n: int) -> list[Any]:
    out = []
    for _ in range(n):
        result = sim.stride(section)
        assert not result.fell
        out.append(result)
        section = result.section
    return out


# ------------------------------------------------------------------------------------ pure plant
@pytest.mark.parametrize("period", [1e-3, 7.3e-3, 2e-2])
def test_actuated_slip_plant_equals_the_stride_map(period: float) -> None:
    """Constant stance torque: the hold changes nothing, so any period gives the continuous stride map
    (the RK4 steps are only cut differently at the ticks; flight is ballistic, exact in RK4)."""
    _, sim, section, law = one_leg_setup(ACTUATED)
    run = run_slip(sim, law, section, period, 3)
    ref = _stride_map(sim, section, 3)
    assert [e.stride_index for e in run.strides] == [0, 1, 2]
    t_prev = 0.0
    for event, result in zip(run.strides, ref, strict=True):
        np.testing.assert_allclose(event.section, result.section, rtol=0, atol=1e-11)
        assert event.stride_time == pytest.approx(result.stride_time, abs=1e-11)
        assert event.time - t_prev == pytest.approx(result.stride_time, abs=1e-11)
        assert event.stride_length == pytest.approx(result.stride_length, abs=1e-11)
        assert event.hip_work == pytest.approx(result.hip_work, abs=1e-11)
        t_prev = event.time


@pytest.mark.parametrize("name, slope", [(TRUNK_D, 1.1), ("trunk_slip_case_c.yaml", 27.0)])
def test_trunk_slip_plant_converges_to_the_continuous_stride_map(name: str, slope: float) -> None:
    """PD stance torque held per period: the section error over 3 strides is first order in the period
    (halving T halves it, to 10 %) and below ``slope * T`` (rad, m/s, rad/s; case c's law uses the leg
    rate, which jumps at touchdown, hence its larger constant)."""
    _, sim, section, law = one_leg_setup(name)
    ref = np.array([r.section for r in _stride_map(sim, section, 3)])
    periods = (2e-3, 1e-3, 5e-4, 2.5e-4)
    errors = []
    for period in periods:
        run = run_slip(sim, law, section, period, 3)
        errors.append(float(np.abs(run.sections - ref).max()))
    for e_a, e_b in itertools.pairwise(errors):
        assert 1.8 < e_a / e_b < 2.2, errors
    for period, error in zip(periods, errors, strict=True):
        assert error < slope * period, errors


def _energy(model: str, sim: Any, y: np.ndarray, foot: float | None) -> float:
    if model == "trunk-slip":
        return trunk_slip.mechanical_energy(y, sim.params, foot)
    return actuated_slip.mechanical_energy(y, sim.params.relative_stiffness, foot)


@pytest.mark.parametrize("name, overrides, section, tol", [
    (TRUNK_D, {"damping": 0.0}, None, 1e-9),
    ("trunk_slip_case_c.yaml", {"damping": 0.0}, None, 1e-9),
    (ACTUATED, {"damping_ratio": 0.0, "hip_torque": 0.05, "relative_stiffness": 20.0, "landing_angle_deg": 68.0},
     (1.1, 0.2), 1e-12),
])
@pytest.mark.parametrize("period", [1e-3, 3.7e-3])
def test_energy_balance_per_stride(name: str, overrides: dict[str, float], section: tuple[float, float] | None,
                                   tol: float, period: float) -> None:
    """Undamped leg: touchdown-to-touchdown energy change = hip work - spring energy left at liftoff
    (the massless leg lifts off compressed) for the held torques, to ``tol`` (J / dimensionless)."""
    config, sim, guess, law = one_leg_setup(name, **overrides)
    plant = OneLegPlant(sim, guess if section is None else np.array(section), period)
    e_touchdown = _energy(config.model, sim, plant.y, 0.0)
    strides, spring = 0, math.nan
    while strides < 4 and not plant.fallen:
        foot = plant.foot_x
        for event in plant.step(law.command(plant.observation())):
            if event.kind == "liftoff":
                spring = _energy(config.model, sim, event.state, foot) - _energy(config.model, sim, event.state, None)
            elif event.kind == "stride":
                e_next = _energy(config.model, sim, event.state, None)
                assert abs(event.hip_work) > 0.01
                assert e_next - e_touchdown == pytest.approx(event.hip_work - spring, abs=tol)
                e_touchdown, strides = e_next, strides + 1
    assert strides == 4, plant.fallen


def test_perturbation_applies_at_the_next_section() -> None:
    _, sim, section, law = one_leg_setup(TRUNK_D)
    plain = run_slip(sim, law, section, 1e-3, 3)
    kick = (-0.1, D(1.0), D(5.0))
    kicked = run_slip(sim, law, section, 1e-3, 3, {1: kick})
    assert kicked.strides[0].perturbation == (0.0, 0.0, 0.0)
    assert kicked.strides[1].perturbation == kick
    np.testing.assert_array_equal(kicked.strides[0].section, plain.strides[0].section)
    expected = plain.strides[1].section + np.array([kick[0], 0.0, kick[1], kick[2]])
    np.testing.assert_allclose(kicked.strides[1].section, expected, rtol=0, atol=1e-14)
    assert np.abs(kicked.strides[2].section - plain.strides[2].section).max() > 1e-3

    _, asim, asection, alaw = one_leg_setup(ACTUATED)
    kicked = run_slip(asim, alaw, asection, 1e-3, 2, {0: (0.01, 0.0, 0.0)})
    assert kicked.strides[0].perturbation == (0.01, 0.0, 0.0)
    kicked_section = asim.stride(asection).section + np.array([0.01, 0.0])
    np.testing.assert_allclose(kicked.strides[0].section, kicked_section, rtol=0, atol=1e-11)
    np.testing.assert_allclose(kicked.strides[1].section, asim.stride(kicked_section).section, rtol=0, atol=1e-11)
    with pytest.raises(ValueError, match="no trunk"):
        OneLegPlant(asim, asection, 1e-3).perturb(0.0, 0.1, 0.0)


def test_a_command_change_that_crosses_a_guard_fires_it_at_the_tick() -> None:
    """A large negative hip torque makes the vertical ground force negative at once: liftoff at the tick."""
    _, sim, section, law = one_leg_setup(TRUNK_D)
    plant = OneLegPlant(sim, section, 1e-3)
    for _ in range(5):
        assert plant.step(law.command(plant.observation())) == []
    events = plant.step((-5000.0, D(67.0)))
    assert [e.kind for e in events][:1] == ["liftoff"]
    assert events[0].time == 5e-3


def test_safe_policy_falls_and_a_fallen_plant_refuses_to_step() -> None:
    config, sim, section, _ = one_leg_setup(TRUNK_D)
    run = run_slip(sim, safe_law(config.model, config.physical, config.control), section, 1e-3, 50)
    assert run.fallen.startswith(("stance", "flight"))
    assert run.events[-1].kind == "fall"
    assert all(e.hip_work == 0.0 for e in run.strides)
    plant = OneLegPlant(sim, section, 1e-3)
    obs = plant.observation()
    assert obs == OneLegObservation(True, section[2], section[3], obs.leg_angle, obs.leg_rate)
    assert obs.leg_angle == pytest.approx(D(67.0), abs=1e-12)
    with pytest.raises(ValueError, match="beta"):
        plant.step((0.0, 4.0))
    plant.fallen = "test"
    with pytest.raises(RuntimeError, match="fallen"):
        plant.step((0.0, 1.0))


# ------------------------------------------------------------------------------------------ wire


@pytest.mark.parametrize("name", [TRUNK_D, ACTUATED])
def test_wire_round_trip_is_exact(name: str) -> None:
    config, sim, section, law = one_leg_setup(name)
    plant = OneLegPlant(sim, section, 1e-3)
    for _ in range(200):  # into flight
        plant.step(law.command(plant.observation()))
    for in_stance in (True, False):
        plant.in_stance = in_stance
        obs = plant.observation()
        msg = wire.state_message(123, config.model, plant.state, obs, plant.leg_readings(), 4.5)
        assert wire.model_of(msg) == config.model
        assert wire.observation_from(msg) == obs
        assert wire.state_from(msg) == [float(v) for v in plant.state]
        hip = msg.name.index("hip")
        assert msg.effort[hip] == 4.5
        event = wire.event_message(msg, 7, {"stride_time": 0.5})
        assert wire.event_fields(event) == {"stride_index": 7.0, "stride_time": 0.5}
    stamp = Time(sec=1, nanosec=5)
    command = wire.command_message(stamp, -12.5, D(67.0))
    assert wire.command_from(command) == (1_000_000_005, -12.5, D(67.0))




@pytest.mark.parametrize("msg, match", [
    (joint_state(["left_hip", "right_hip"], [], [1.0, 2.0]), "expected names"),
    (joint_state(["hip", "landing_angle"], [1.0], [1.0, 0.0]), "2 efforts and 2 positions"),
    (joint_state(["hip", "landing_angle"], [0.0, 1.0], [math.nan, 0.0]), "non-finite"),
    (joint_state(["hip", "landing_angle"], [0.0, math.inf], [1.0, 0.0]), "non-finite"),
    (joint_state(["hip", "landing_angle"], [0.0, -0.2], [1.0, 0.0]), r"outside \(0, pi\)"),
])
def test_wire_rejects_bad_commands(msg: JointState, match: str) -> None:
    with pytest.raises(wire.WireError, match=match):
        wire.command_from(msg)


def test_wire_rejects_bad_states() -> None:
    msg = joint_state(["base_x", "base_z"], [0.0, 1.0], [])
    with pytest.raises(wire.WireError, match="expected the joint names"):
        wire.observation_from(msg)
    config, sim, section, _ = one_leg_setup(TRUNK_D)
    plant = OneLegPlant(sim, section, 1e-3)
    msg = wire.state_message(0, config.model, plant.state, plant.observation(), plant.leg_readings(), 0.0)
    msg.velocity = list(msg.velocity[:3])
    with pytest.raises(wire.WireError, match="shorter"):
        wire.observation_from(msg)
    msg = wire.state_message(0, config.model, plant.state, plant.observation(), plant.leg_readings(), 0.0)
    msg.position = [math.nan, *msg.position[1:]]
    with pytest.raises(wire.WireError, match="non-finite"):
        wire.state_from(msg)


def test_simulator_main_dispatches_on_the_configured_model(tmp_path: Path) -> None:
    trunk = str(CONFIG / TRUNK_D)
    assert configured_model(["x", "--ros-args", "-p", f"config:={trunk}"]) == "trunk-slip"
    assert configured_model(["x", "--ros-args", "--param", f"slip_simulator:config:='{CONFIG / ACTUATED}'"]) \
        == "actuated-slip"
    assert configured_model(["x", "--ros-args", "-p", f"config:={CONFIG / 'biped.yaml'}"]) == "biped"
    params = tmp_path / "sim.params.yaml"
    params.write_text(f"slip_simulator:\n  ros__parameters:\n    config: {trunk}\n")
    assert configured_model(["x", "--ros-args", "--params-file", str(params)]) == "trunk-slip"
    assert configured_model(["x"]) is None
    assert configured_model(["x", "--ros-args", "-p", "config:=/no/such.yaml"]) is None
    from slip_sim.nodes.one_leg_simulator import OneLegSimulatorNode
    from slip_sim.nodes.simulator import SimulatorNode, simulator_class

    assert simulator_class(["x", "--ros-args", "-p", f"config:={trunk}"]) is OneLegSimulatorNode
    assert simulator_class(["x", "--ros-args", "-p", f"config:={CONFIG / 'biped.yaml'}"]) is SimulatorNode
    assert simulator_class(["x"]) is SimulatorNode  # no configuration: the biped node reports it


def _t(msg: JointState) -> float:
    return wire.stamp_ns(msg.header.stamp) * 1e-9
