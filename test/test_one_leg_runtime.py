"""The one-leg models (Trunk-SLIP, actuated-SLIP) tick by tick: the pure plant against the stride maps
and energy balance, the wire, and the ROS system (simulator + real-time layer, separate processes,
each test on its own ROS domain) against the offline tick-by-tick run."""

from __future__ import annotations

import itertools
import math
import os
import signal
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from builtin_interfaces.msg import Time  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_srvs.srv import SetBool, Trigger  # noqa: E402

from slip_msgs_py import one_leg_wire as wire  # noqa: E402
from slip_msgs_py import topics  # noqa: E402
from slip_sim.closed_loop import registry  # noqa: E402
from slip_sim.closed_loop.offline import run_slip  # noqa: E402
from slip_sim.closed_loop.registry import real_time_law, safe_law  # noqa: E402
from slip_sim.models import actuated_slip, trunk_slip  # noqa: E402
from slip_sim.nodes.node_args import configured_model  # noqa: E402
from slip_sim.ros import client as ros_client  # noqa: E402
from slip_sim.ros.launch import ProcessGroup, child_environment, node_command  # noqa: E402
from slip_sim.runtime.one_leg_plant import OneLegPlant  # noqa: E402
from slip_sim.shared.node_main import drain  # noqa: E402
from slip_sim.shared.signals import OneLegObservation  # noqa: E402

from support import CONFIG, build, domain  # noqa: E402

D = math.radians
TRUNK_D = "trunk_slip_case_d.yaml"
ACTUATED = "actuated_slip.yaml"


def _setup(name: str, **overrides: object) -> tuple[Any, Any, np.ndarray, Any]:
    config, sim = build(name, **overrides)
    return config, sim, registry.to_internal(sim, config.guess), real_time_law(config.model, config.physical,
                                                                               config.control)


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
    _, sim, section, law = _setup(ACTUATED)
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
    _, sim, section, law = _setup(name)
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
    config, sim, guess, law = _setup(name, **overrides)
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
    _, sim, section, law = _setup(TRUNK_D)
    plain = run_slip(sim, law, section, 1e-3, 3)
    kick = (-0.1, D(1.0), D(5.0))
    kicked = run_slip(sim, law, section, 1e-3, 3, {1: kick})
    assert kicked.strides[0].perturbation == (0.0, 0.0, 0.0)
    assert kicked.strides[1].perturbation == kick
    np.testing.assert_array_equal(kicked.strides[0].section, plain.strides[0].section)
    expected = plain.strides[1].section + np.array([kick[0], 0.0, kick[1], kick[2]])
    np.testing.assert_allclose(kicked.strides[1].section, expected, rtol=0, atol=1e-14)
    assert np.abs(kicked.strides[2].section - plain.strides[2].section).max() > 1e-3

    _, asim, asection, alaw = _setup(ACTUATED)
    kicked = run_slip(asim, alaw, asection, 1e-3, 2, {0: (0.01, 0.0, 0.0)})
    assert kicked.strides[0].perturbation == (0.01, 0.0, 0.0)
    kicked_section = asim.stride(asection).section + np.array([0.01, 0.0])
    np.testing.assert_allclose(kicked.strides[0].section, kicked_section, rtol=0, atol=1e-11)
    np.testing.assert_allclose(kicked.strides[1].section, asim.stride(kicked_section).section, rtol=0, atol=1e-11)
    with pytest.raises(ValueError, match="no trunk"):
        OneLegPlant(asim, asection, 1e-3).perturb(0.0, 0.1, 0.0)


def test_a_command_change_that_crosses_a_guard_fires_it_at_the_tick() -> None:
    """A large negative hip torque makes the vertical ground force negative at once: liftoff at the tick."""
    _, sim, section, law = _setup(TRUNK_D)
    plant = OneLegPlant(sim, section, 1e-3)
    for _ in range(5):
        assert plant.step(law.command(plant.observation())) == []
    events = plant.step((-5000.0, D(67.0)))
    assert [e.kind for e in events][:1] == ["liftoff"]
    assert events[0].time == 5e-3


def test_safe_policy_falls_and_a_fallen_plant_refuses_to_step() -> None:
    config, sim, section, _ = _setup(TRUNK_D)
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
    config, sim, section, law = _setup(name)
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


def _command(names: list[str], position: list[float], effort: list[float]) -> JointState:
    msg = JointState()
    msg.name, msg.position, msg.effort = names, position, effort
    return msg


@pytest.mark.parametrize("msg, match", [
    (_command(["left_hip", "right_hip"], [], [1.0, 2.0]), "expected names"),
    (_command(["hip", "landing_angle"], [1.0], [1.0, 0.0]), "2 efforts and 2 positions"),
    (_command(["hip", "landing_angle"], [0.0, 1.0], [math.nan, 0.0]), "non-finite"),
    (_command(["hip", "landing_angle"], [0.0, math.inf], [1.0, 0.0]), "non-finite"),
    (_command(["hip", "landing_angle"], [0.0, -0.2], [1.0, 0.0]), r"outside \(0, pi\)"),
])
def test_wire_rejects_bad_commands(msg: JointState, match: str) -> None:
    with pytest.raises(wire.WireError, match=match):
        wire.command_from(msg)


def test_wire_rejects_bad_states() -> None:
    msg = _command(["base_x", "base_z"], [0.0, 1.0], [])
    with pytest.raises(wire.WireError, match="expected the joint names"):
        wire.observation_from(msg)
    config, sim, section, _ = _setup(TRUNK_D)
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


# ----------------------------------------------------------------------------------- ROS system
def _domain(k: int) -> int:
    """Own domain per system test (slots 106-108 of this process's band)."""
    return domain(106 + k)


class Client:
    """A test client node in its own context (its own domain), recording states, events, diagnostics."""

    def __init__(self, domain: int) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node("slip_test_client", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.events: dict[str, list[JointState]] = {kind: [] for kind in topics.EVENT_TOPICS}
        self.states: list[JointState] = []
        self.safety: list[JointState] = []
        self.diagnostics: list[DiagnosticArray] = []
        self.node.create_subscription(JointState, topics.SAFETY.name, self.safety.append, topics.RELIABLE)
        for kind, topic in topics.EVENT_TOPICS.items():
            self.node.create_subscription(JointState, topic.name, self.events[kind].append, topics.RELIABLE)
        self.node.create_subscription(JointState, topics.JOINT_STATES.name, self.states.append, topics.RELIABLE)
        self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS.name, self.diagnostics.append,
                                      topics.RELIABLE)
        self.command_pub = self.node.create_publisher(JointState, topics.HIP_TORQUE_CMD.name, topics.RELIABLE)

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        self.context.try_shutdown()

    def call(self, srv_type: type, name: str, request: Any, timeout: float = 30.0, attempts: int = 1) -> Any:
        """Call ``name``; an idempotent request may be sent up to ``attempts`` times, each given
        ``timeout / attempts``: a response sent before the server has matched a new client's reply
        reader is lost (DDS discovery), and only a new request gets another one."""
        client = self.node.create_client(srv_type, name)
        try:
            assert client.wait_for_service(timeout_sec=timeout), f"no service {name}"
            for _ in range(attempts):
                future = client.call_async(request)
                self.executor.spin_until_future_complete(future, timeout_sec=timeout / attempts)
                if future.done() and future.result() is not None:
                    return future.result()
                client.remove_pending_request(future)
            raise AssertionError(f"{name} did not answer ({attempts} request(s) in {timeout:g} s)")
        finally:
            self.node.destroy_client(client)

    def switch(self, activate: list[str]) -> Any:
        request = SetParameters.Request()
        request.parameters = [ros_client.string_array("activate_controllers", activate),
                              ros_client.string_array("deactivate_controllers", [])]
        return self.call(SetParameters, topics.SWITCH_CONTROLLER, request).results[0]

    def perturb(self, d_speed: float, d_trunk_deg: float = 0.0, d_rate_deg: float = 0.0,
                at_stride: float | None = None) -> Any:
        request = SetParameters.Request()
        request.parameters = [ros_client.double("d_speed", d_speed),
                              ros_client.double("d_trunk_angle_deg", d_trunk_deg),
                              ros_client.double("d_trunk_rate_deg_s", d_rate_deg)]
        if isinstance(at_stride, int):
            request.parameters.append(ros_client.integer("at_stride", at_stride))
        elif at_stride is not None:  # a wrong type, to be refused
            request.parameters.append(ros_client.double("at_stride", at_stride))
        return self.call(SetParameters, topics.PERTURB, request).results[0]

    def pause(self, paused: bool) -> None:
        assert self.call(SetBool, topics.PAUSE, SetBool.Request(data=paused), attempts=3).success

    def spin_until(self, ready: Callable[[], bool], timeout: float = 120.0) -> None:
        deadline = time.monotonic() + timeout
        while not ready():
            assert time.monotonic() < deadline, "timed out waiting for the ROS system"
            self.executor.spin_once(timeout_sec=0.05)

    def drain(self, quiet: float = 0.5, limit: float = 20.0) -> None:
        """Take messages until none has come for ``quiet`` s (a loaded machine delivers late), at most ``limit``."""
        drain(lambda: self.executor.spin_once(timeout_sec=0.02),
              lambda: len(self.states) + sum(len(v) for v in self.events.values()), quiet, limit, self.context.ok)

    def run(self, ready: Callable[[], bool]) -> None:
        self.pause(False)
        self.spin_until(lambda: ready() or bool(self.events["fall"]))
        self.pause(True)
        self.drain()

    def run_strides(self, n: int) -> None:
        target = len(self.events["stride"]) + n
        self.run(lambda: len(self.events["stride"]) >= target)


@contextmanager
def slip_system(name: str, tmp_path: Path, domain: int, real_time: bool = True,
                watchdog: float = 0.5) -> Iterator[tuple[Client, ProcessGroup]]:
    """The simulator (``slip-sim``: it dispatches on the model) and, optionally, the one-leg real-time
    layer (activated through ``/slip/switch_controller``), each its own process, on ``domain``."""
    config = str(CONFIG / name)
    env = child_environment(domain, str(tmp_path / "ros"))
    with ProcessGroup(env, tmp_path) as group:
        group.start("simulator", node_command("slip_sim.nodes.simulator", parameters={
            "config": config, "watchdog_timeout": watchdog}))
        if real_time:
            group.start("real_time", node_command("slip_control.nodes.one_leg_real_time", name="slip_real_time",
                                                  parameters={"config": config}))
        client = Client(domain)
        try:
            client.call(SetBool, topics.PAUSE, SetBool.Request(data=True), timeout=60.0, attempts=6)
            if real_time:
                result = client.switch(["slip_real_time"])
                assert result.successful, result.reason + group.tail("real_time")
            yield client, group
        finally:
            client.close()


def _t(msg: JointState) -> float:
    return wire.stamp_ns(msg.header.stamp) * 1e-9


def _assert_same_events(client: Client, offline: Any, sim: Any) -> None:
    """Every offline event (time, state; strides: section and fields) is in the ROS run, to 1e-9."""
    ros = {kind: [m for m in msgs if _t(m) > 0.0] for kind, msgs in client.events.items()}
    for kind in ("touchdown", "liftoff", "stride", "fall"):
        expected = [e for e in offline.events if e.kind == kind]
        assert len(ros[kind]) >= len(expected), (kind, len(ros[kind]), len(expected))
        for msg, event in zip(ros[kind], expected, strict=False):
            assert _t(msg) == pytest.approx(event.time, abs=1e-9)
            np.testing.assert_allclose(wire.state_from(msg), event.state, rtol=0, atol=1e-9)
            fields = wire.event_fields(msg)
            assert fields["stride_index"] == event.stride_index
            if kind == "stride":
                section = sim.section_of(np.array(wire.state_from(msg)))
                np.testing.assert_allclose(section, event.section, rtol=0, atol=1e-9)
                for key in ("stride_time", "stride_length", "mean_speed", "hip_work"):
                    assert fields[key] == pytest.approx(getattr(event, key), abs=1e-9), key
                perturbation = [fields[k] for k in wire.PERTURBATION_FIELDS]
                np.testing.assert_allclose(perturbation, event.perturbation, rtol=0, atol=1e-12)


@pytest.mark.ros
def test_ros_trunk_slip_lockstep_equals_offline_then_watchdog(tmp_path: Path) -> None:
    """trunk_slip_case_d.yaml, 1 ms: 3 strides (a perturbation at the section ending stride 2) equal the
    offline tick-by-tick run to 1e-9; then the real-time layer is killed: the watchdog trips and the
    safe policy (zero torque, beta_r) holds."""
    with slip_system(TRUNK_D, tmp_path, _domain(0)) as (client, group):
        rejected = client.call(SetParameters, "/slip_real_time/set_parameters", SetParameters.Request(parameters=[
            Parameter(name="kp", value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=1e9))]))
        assert not rejected.results[0].successful and "kp" in rejected.results[0].reason
        client.run_strides(2)
        assert client.perturb(-0.1, 1.0, 5.0).successful
        client.run_strides(1)
        _, sim, section, law = _setup(TRUNK_D)
        offline = run_slip(sim, law, section, 1e-3, 3, {2: (-0.1, D(1.0), D(5.0))})
        _assert_same_events(client, offline, sim)
        assert client.events["touchdown"][0].header.stamp.sec == 0 and _t(client.events["touchdown"][0]) == 0.0
        assert not [d for d in client.diagnostics if "watchdog" in d.status[0].message]

        real_time = next(p for p in group.processes if p.name == "real_time")
        os.kill(real_time.process.pid, signal.SIGKILL)
        real_time.process.wait(timeout=10)
        start = len(client.states)
        client.run(lambda: len(client.states) >= start + 5)
        trips = [d for d in client.diagnostics if "watchdog" in d.status[0].message]
        assert len(trips) >= 4
        hip = wire.TRUNK_STATE_NAMES.index("hip")
        for msg in client.states[start + 1:]:
            assert msg.effort[hip] == 0.0
        assert not client.events["fall"]
        fields = [wire.event_fields(msg) for msg in client.safety]  # the takeover, once, by the watchdog
        assert [(f["safe_policy"], f["cause"]) for f in fields] == [(1.0, 2.0)], fields


@pytest.mark.ros
def test_ros_actuated_slip_lockstep_equals_offline(tmp_path: Path) -> None:
    """actuated_slip.yaml, period 1e-3 (dimensionless time): 3 strides with speed perturbations scheduled
    before the run for the sections ending strides 1 and 2 (``at_stride``: exact however late the
    simulator takes the request, as slip-bringup schedules them) equal the offline run to 1e-9; a trunk
    perturbation, a second one for the same stride, one for a stride that has ended and a non-integer
    stride are refused."""
    with slip_system(ACTUATED, tmp_path, _domain(1)) as (client, _):
        refused = client.perturb(0.0, 1.0)
        assert not refused.successful and "no trunk" in refused.reason
        assert client.perturb(0.005, at_stride=1).successful
        assert client.perturb(-0.003, at_stride=2).successful
        twice = client.perturb(0.001, at_stride=2)
        assert not twice.successful and "already scheduled" in twice.reason
        not_integer = client.perturb(0.001, at_stride=3.0)
        assert not not_integer.successful and "integer" in not_integer.reason
        client.run_strides(3)
        ended = client.perturb(0.001, at_stride=1)
        assert not ended.successful and "has ended" in ended.reason
        _, sim, section, law = _setup(ACTUATED)
        offline = run_slip(sim, law, section, 1e-3, 3, {1: (0.005, 0.0, 0.0), 2: (-0.003, 0.0, 0.0)})
        _assert_same_events(client, offline, sim)


@pytest.mark.ros
def test_ros_without_real_time_layer_safe_policy_equals_offline_and_reset(tmp_path: Path) -> None:
    """No real-time layer: every tick runs the safe policy at once (no watchdog wait); the run until the
    fall equals the offline run with the safe law to 1e-9. A bad command is rejected on /diagnostics.
    Reset restores the configured section state."""
    with slip_system(TRUNK_D, tmp_path, _domain(2), real_time=False) as (client, _):
        client.command_pub.publish(_command(["hip", "landing_angle"], [0.0, math.nan], [1.0, 0.0]))
        client.run(lambda: False)
        config, sim, section, _ = _setup(TRUNK_D)
        offline = run_slip(sim, safe_law(config.model, config.physical, config.control), section, 1e-3, 50)
        assert offline.fallen and client.events["fall"]
        _assert_same_events(client, offline, sim)
        hip = wire.TRUNK_STATE_NAMES.index("hip")
        assert all(msg.effort[hip] == 0.0 for msg in client.states)
        messages = [d.status[0].message for d in client.diagnostics]
        assert any("rejected command" in m for m in messages), messages
        assert any("fall" in m for m in messages), messages
        assert not any("watchdog" in m for m in messages), messages
        takeover = [(_t(m), wire.event_fields(m)["cause"]) for m in client.safety]
        assert takeover == [(0.0, 1.0)]  # from the first tick, for want of a real-time layer
        fell_at = _t(client.events["fall"][-1])
        assert client.call(Trigger, topics.RESET, Trigger.Request()).success
        start = len(client.states)
        client.run(lambda: any(_t(m) == 0.0 for m in client.states[start:]))
        # on a loaded machine states of the run before the reset can still be arriving: only those
        backlog = list(itertools.takewhile(lambda m: _t(m) != 0.0, client.states[start:]))
        assert all(0.0 < _t(m) <= fell_at + 2e-3 for m in backlog), [_t(m) for m in backlog]  # up to its last tick
        first = client.states[start + len(backlog)]
        assert _t(first) == 0.0
        expected = OneLegPlant(sim, section, 1e-3).state
        np.testing.assert_array_equal(wire.state_from(first), expected)

