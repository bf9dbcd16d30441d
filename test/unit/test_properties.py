"""Property-based tests (hypothesis): thousands of random and malformed inputs to config parsing, the CLI
argument parsers and every message and service handler of the nodes. Nothing crashes, every bad input
is a clear error, and no NaN ever reaches the robot's state or a command."""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Iterator
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from slip_msgs_py import biped_wire as wire
from slip_sim.config import ConfigError, load_config

from support import CONFIG, domain

rclpy = pytest.importorskip("rclpy")

RANDOM = settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
numbers = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**12, 10**12))
scalars = st.one_of(numbers, st.text(max_size=12), st.booleans(), st.none())
BIPED_KEYS = list(yaml.safe_load((CONFIG / "biped_speed_regulator.yaml").read_text())["control"])


# ------------------------------------------------------------------------------------------- config
def _load_text(text: str) -> Any:
    with tempfile.NamedTemporaryFile("w", suffix=".yaml", delete=False) as handle:
        handle.write(text)
    try:
        return load_config(handle.name)
    finally:
        os.unlink(handle.name)


def _assert_finite(config: Any) -> None:
    """Every number of a loaded configuration is finite (validation let no NaN or inf through)."""
    import dataclasses

    for section in (s for s in (config.physical, config.control, config.integrator) if s is not None):
        for f in dataclasses.fields(section):
            value = getattr(section, f.name)
            if isinstance(value, float):
                assert math.isfinite(value), f.name
    assert all(math.isfinite(v) for v in config.guess.values())


@RANDOM
@given(st.text(max_size=300))
def test_random_yaml_text_is_a_config_or_a_config_error(text: str) -> None:
    try:
        _assert_finite(_load_text(text))
    except ConfigError as exc:
        assert str(exc) and "\n" not in str(exc).strip()


@RANDOM
@given(st.sampled_from(["biped_speed_regulator.yaml", "trunk_slip_case_d.yaml", "actuated_slip.yaml"]),
       st.sampled_from(["physical", "control", "guess", "integrator"]), st.text(max_size=30) | st.sampled_from(
           BIPED_KEYS), scalars)
def test_one_corrupted_key_is_a_config_or_a_config_error(name: str, section: str, key: str, value: Any) -> None:
    document = yaml.safe_load((CONFIG / name).read_text())
    document.setdefault(section, {})[key] = value
    try:
        _assert_finite(_load_text(yaml.safe_dump(document)))
    except ConfigError as exc:
        assert str(exc)


# ---------------------------------------------------------------------------------------------- CLIs
args = st.lists(st.one_of(st.text(max_size=15), st.sampled_from(
    ["--set", "--guess", "--json", "--config", "-h", "fixed-point", "biped", "trunk-slip", "actuated-slip",
     "speed=1", "info", "analyze", "plot", "animate", "repair", "--fps", "0", "--out", "/nonexistent/x"])),
    max_size=6)


@settings(max_examples=300, deadline=None)
@given(args)
def test_slip_bag_cli_never_tracebacks(argv: list[str]) -> None:
    from slip_sim.cli.bag import main

    if "play" in argv:  # play talks to ROS; its argument errors are covered in test_bag_play
        return
    with pytest.raises(SystemExit) as exit_info:
        main([a for a in argv if a != "--out"] if "repair" in argv else argv)
        raise SystemExit(0)
    assert exit_info.value.code in (0, 2, None)


@settings(max_examples=300, deadline=None)
@given(args)
def test_slip_analyze_and_bringup_parsers_never_traceback(argv: list[str]) -> None:
    from slip_sim.cli.analyze import build_parser as analyze_parser
    from slip_sim.cli.bringup import build_parser as bringup_parser

    for parser in (analyze_parser(), bringup_parser()):
        try:
            parser.parse_args(argv)
        except SystemExit as exc:
            assert exc.code in (0, 2)


# --------------------------------------------------------------------------------- message handlers
@pytest.fixture(scope="module")
def nodes() -> Iterator[dict[str, Any]]:
    """The simulator and the three layer nodes, in this process, on their own context (no traffic)."""
    from slip_control.nodes.event_layer import EventLayerNode
    from slip_control.nodes.real_time import RealTimeNode
    from slip_control.nodes.stride_layer import StrideLayerNode
    from slip_sim.nodes.simulator import SimulatorNode

    own = os.environ["ROS_DOMAIN_ID"]
    os.environ["ROS_DOMAIN_ID"] = str(domain(200))
    config = str(CONFIG / "biped_speed_regulator.yaml")
    rclpy.init(args=["--ros-args", "-p", f"config:={config}"])
    made: dict[str, Any] = {"sim": SimulatorNode(), "rt": RealTimeNode("slip_real_time"),
                            "event": EventLayerNode("slip_event_layer"), "stride": StrideLayerNode("slip_stride_layer")}
    from lifecycle_msgs.msg import State

    for name in ("rt", "event", "stride"):
        made[name].lifecycle_state = State.PRIMARY_STATE_ACTIVE
    try:
        yield made
    finally:
        for node in made.values():
            node.destroy_node()  # the simulator's controller manager with it
        rclpy.try_shutdown()
        os.environ["ROS_DOMAIN_ID"] = own  # later modules run in this process's own domain


joint_names = st.lists(st.sampled_from([*wire.STATE_NAMES, "left_hip", "right_hip", "x", "", "mean_speed"]),
                       max_size=20)
values = st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), max_size=20)


def _joint_state(names: list[str], position: list[float], velocity: list[float], effort: list[float],
                 stamp_ns: int) -> Any:
    from sensor_msgs.msg import JointState

    msg = JointState(name=names, position=position, velocity=velocity, effort=effort)
    msg.header.stamp = wire.to_time(stamp_ns)
    return msg


def _valid_state(node: Any) -> Any:
    """A real state message of the simulator, to corrupt field by field."""
    lengths, rates, forces = node.plant.leg_readings()
    return wire.state_message(0, node.plant.y, node.plant.stance_leg, wire.LegReadings(lengths, rates, forces),
                              (0.0, 0.0), node.references.refs)


@RANDOM
@given(joint_names, values, values, values, st.integers(0, 2**62))
def test_random_messages_never_crash_a_handler(nodes: dict[str, Any], names: list[str], position: list[float],
                                               velocity: list[float], effort: list[float], stamp: int) -> None:
    sim = nodes["sim"]
    msg = _joint_state(names, position, velocity, effort, stamp)
    sim._on_command(msg)
    sim._on_reference(msg, "event")
    nodes["rt"]._on_state(msg)
    nodes["event"]._on_event(msg, True)
    nodes["stride"]._on_stride(msg)
    _assert_nothing_poisoned(nodes)


@RANDOM
@given(st.integers(0, 13), st.sampled_from(["position", "velocity", "effort"]),
       st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e300, 0.0]), st.booleans())
def test_corrupted_valid_messages_are_rejected_or_harmless(nodes: dict[str, Any], index: int, field: str,
                                                           value: float, as_command: bool) -> None:
    sim = nodes["sim"]
    msg = _valid_state(sim)
    getattr(msg, field)[index] = value
    nodes["rt"]._on_state(msg)
    nodes["event"]._on_event(msg, False)
    msg.name = [*msg.name, "mean_speed"]
    msg.position = [*msg.position, value]
    msg.velocity = [*msg.velocity, 0.0]
    msg.effort = [*msg.effort, 0.0]
    nodes["stride"]._on_stride(msg)
    command = _joint_state(["left_hip", "right_hip"], [], [], [value, 1.0] if as_command else [1.0, value], 7)
    sim._on_command(command)
    update = _joint_state(["desired_speed"], [value], [], [], 9)
    sim._on_reference(update, "stride")
    _assert_nothing_poisoned(nodes)


def _assert_nothing_poisoned(nodes: dict[str, Any]) -> None:
    sim = nodes["sim"]
    assert all(math.isfinite(u) and abs(u) <= sim.max_torque for c in sim.commands.values() for u in c)
    for updates in sim.references.pending.values():
        assert all(math.isfinite(v) for u in updates.values() for v in u.values())
    assert all(math.isfinite(v) for v in sim.plant.y)
    assert math.isfinite(nodes["stride"].regulator.integral)
    command = nodes["rt"].command
    assert command is None or all(math.isfinite(u) for u in command.effort)
    sim.commands.clear()
    for updates in sim.references.pending.values():
        updates.clear()


@RANDOM
@given(st.lists(st.tuples(st.sampled_from(["d_speed", "d_trunk_angle_deg", "d_trunk_rate_deg_s", "d_ground", "x"]),
                          st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**20, 10**20),
                                    st.text(max_size=5))), max_size=4))
def test_random_perturb_and_switch_requests_are_answered(nodes: dict[str, Any], fields: list[tuple[str, Any]]) -> None:
    from rcl_interfaces.msg import Parameter
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter as RclpyParameter

    sim = nodes["sim"]
    request = SetParameters.Request()
    params: list[Parameter] = []
    for name, value in fields:
        try:
            params.append(RclpyParameter(name, value=value).to_parameter_msg())
        except (TypeError, ValueError, OverflowError):  # not representable as a ROS parameter at all
            continue
    request.parameters = params
    response = sim._on_perturb(request, SetParameters.Response())
    assert len(response.results) == 1 and (response.results[0].successful or response.results[0].reason)
    if response.results[0].successful and sim.plant.pending_perturbation is not None:
        d_speed, d_angle, d_rate, d_ground = sim.plant.pending_perturbation
        assert abs(d_speed) <= 10 and abs(d_angle) <= math.pi / 2 and abs(d_rate) <= math.radians(1000)
        assert abs(d_ground) < sim.plant.biped.params.leg_length
    sim.plant.pending_perturbation = None
    request.parameters = [RclpyParameter(n, value=[str(v)]).to_parameter_msg() for n, v in fields[:2]]
    answer = sim.switch_host._on_switch(request, SetParameters.Response())
    assert len(answer.results) == 1 and (answer.results[0].successful or answer.results[0].reason)


def test_the_handlers_accept_what_the_nodes_send(nodes: dict[str, Any]) -> None:
    """The corruption tests above are not vacuous: a valid state gives a finite command, and a valid
    command is stored for its tick."""
    sim = nodes["sim"]
    nodes["rt"]._on_state(_valid_state(sim))
    assert nodes["rt"].command is not None and all(math.isfinite(u) for u in nodes["rt"].command.effort)
    sim._on_command(nodes["rt"].command)
    assert sim.commands == {0: tuple(nodes["rt"].command.effort)}
    sim.commands.clear()

