"""Switching control laws, without processes: the bumpless ramp, the offline law change the lockstep
simulator reproduces, ros2_control's switch rules, the schedule and --layer syntax, and the measured
jumps of a swap to a 30 % stiffer swing-leg PD."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from slip_control.laws.bumpless import ActivationRamp, ramp_weight
from slip_control.runtime.switching import LayerNodeInfo, ScheduledSwitch, SwitchError, plan_switch
from slip_sim.analysis.swaps import measure_swaps
from slip_sim.closed_loop import registry
from slip_sim.closed_loop.offline import LawChange, run_layered
from slip_sim.ros.bringup import ExtraLayer, outside_the_run

from support import CONFIG, build, domain


@pytest.mark.parametrize(("since", "ticks", "weight"), [
    (0, 0, 1.0), (5, 0, 1.0), (0, 1, 1.0), (0, 4, 0.25), (1, 4, 0.5), (3, 4, 1.0), (10, 4, 1.0), (0, 20, 0.05),
])
def test_ramp_weight(since: int, ticks: int, weight: float) -> None:
    assert ramp_weight(since, ticks) == weight


def test_ramp_starts_from_the_applied_torque_and_ends_on_the_law() -> None:
    ramp = ActivationRamp(4)
    assert ramp.apply((1.0, 2.0), (9.0, 9.0)) == (9.0, 9.0)  # not restarted: no ramp
    ramp.restart()
    out = [ramp.apply(applied, (10.0, -10.0)) for applied in [(2.0, 2.0), (99.0, 99.0), (0.0, 0.0), (0.0, 0.0),
                                                               (0.0, 0.0)]]
    assert out == [(4.0, -1.0), (6.0, -4.0), (8.0, -7.0), (10.0, -10.0), (10.0, -10.0)]  # start frozen at (2, 2)


@pytest.mark.parametrize("ticks", [-1, 10_001, 2.5, True])
def test_ramp_rejects_a_bad_length(ticks: object) -> None:
    with pytest.raises(ValueError, match="integer"):
        ActivationRamp(ticks)  # type: ignore[arg-type]


def _published() -> tuple[Any, Any, np.ndarray]:
    config, sim = build("biped_speed_regulator.yaml")
    return config, sim, registry.to_internal(sim, config.guess)


def test_switching_to_the_same_law_changes_nothing() -> None:
    config, sim, section = _published()
    law = config.control.controller().real_time
    plain = run_layered(sim, config.control.controller(), section, 1e-3, 3)
    switched = run_layered(sim, config.control.controller(), section, 1e-3, 3,
                           law_changes={400: LawChange(law, 0)})
    np.testing.assert_array_equal(plain.sections, switched.sections)


def test_a_law_change_commands_its_tick_and_the_ramp_blends_from_the_last_command() -> None:
    config, sim, section = _published()
    published = config.control.controller().real_time
    stiffer = dataclasses.replace(published, leg_kp=364.0, leg_kd=39.0)
    before: list[tuple[float, ...]] = []
    run_layered(sim, config.control.controller(), section, 1e-3, 1, record=before)
    at_once: list[tuple[float, ...]] = []
    run_layered(sim, config.control.controller(), section, 1e-3, 1, record=at_once,
                law_changes={150: LawChange(stiffer, 0)})
    ramped: list[tuple[float, ...]] = []
    run_layered(sim, config.control.controller(), section, 1e-3, 1, record=ramped,
                law_changes={150: LawChange(stiffer, 20)})
    assert at_once[:150] == before[:150] == ramped[:150]
    assert at_once[150] != before[150]
    jump = np.subtract(at_once[150], at_once[149])
    np.testing.assert_allclose(np.subtract(ramped[150], ramped[149]), jump / 20, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize(("activate", "deactivate", "active_after", "problem"), [
    (["rt_b"], ["rt_a"], "rt_b", ""),  # a swap in one request
    (["rt_b"], [], "rt_a", "'rt_a' is active as real_time; deactivate it in the same request"),
    (["rt_a"], [], "rt_a", ""),  # already active: a no-op
    ([], ["rt_b"], "rt_a", "'rt_b' is not active"),
    (["rt_dead"], ["rt_a"], "", "not running"),
    (["nobody"], [], "rt_a", "unknown layer node 'nobody'"),
    (["ev_a"], [], "rt_a", "has role 'event'; this simulator runs real_time"),
    (["rt_slip"], ["rt_a"], "", "speaks the trunk_slip wire schema"),
    (["rt_b", "rt_c"], ["rt_a"], "rt_b", "'rt_b' is activated in the same request as real_time"),
])
def test_switch_rules(activate: list[str], deactivate: list[str], active_after: str, problem: str) -> None:
    known = {n.name: n for n in [
        LayerNodeInfo("rt_a", "real_time", "active", "biped"), LayerNodeInfo("rt_b", "real_time", "inactive", "biped"),
        LayerNodeInfo("rt_c", "real_time", "unconfigured", "biped"),
        LayerNodeInfo("rt_dead", "real_time", "inactive", "biped", alive=False),
        LayerNodeInfo("ev_a", "event", "inactive", "biped"), LayerNodeInfo("rt_slip", "real_time", "inactive",
                                                                            "trunk_slip")]}
    new, down, up, problems = plan_switch(known, {"real_time": "rt_a"}, ("real_time",), "biped", activate, deactivate)
    assert new["real_time"] == active_after
    assert bool(problems) == bool(problem)
    if problem:
        assert problem in "; ".join(problems)
    assert set(up) <= set(activate) and set(down) <= set(deactivate)


@pytest.mark.parametrize(("text", "expected"), [
    ("10:slip_real_time_stiff,slip_real_time", ScheduledSwitch(10, ("slip_real_time_stiff",), ("slip_real_time",))),
    ("0:a+b", ScheduledSwitch(0, ("a", "b"), ())),
    ("12:,slip_event_layer", ScheduledSwitch(12, (), ("slip_event_layer",))),
])
def test_schedule_syntax(text: str, expected: ScheduledSwitch) -> None:
    assert ScheduledSwitch.parse(text) == expected


@pytest.mark.parametrize("text", ["", "10", "x:a", "-1:a", "3:", "3:,", "3:a,b,c", "3:a,a"])
def test_schedule_syntax_errors_say_what_is_expected(text: str) -> None:
    with pytest.raises(SwitchError, match=r"STRIDE:ACTIVATE|both activated"):
        ScheduledSwitch.parse(text)


def test_extra_layer_syntax(tmp_path: Path) -> None:
    params = CONFIG / "ros" / "real_time_stiff.params.yaml"
    layer = ExtraLayer.parse(f"real_time:slip_real_time_stiff:{params}", ("real_time", "event", "stride"))
    assert (layer.role, layer.name, layer.params_file) == ("real_time", "slip_real_time_stiff", str(params))
    for text, fragment in [("kalman:x", "ROLE must be one of"), ("real_time:1x", "not a ROS node name"),
                           (f"real_time:other_name:{params}", "no 'other_name:'"),
                           (f"real_time:x:{tmp_path / 'missing.yaml'}", "FileNotFoundError")]:
        with pytest.raises(ValueError, match=fragment):
            ExtraLayer.parse(text, ("real_time", "event", "stride"))


def test_perturbations_and_switches_outside_the_run_are_warned_about() -> None:
    args = argparse.Namespace(strides=10, perturb_at=10, perturb_count=2, perturb_every=8, perturb_speed=-0.2,
                              perturb_trunk_deg=0.0, perturb_trunk_rate_deg=0.0, perturb_ground=0.0)
    warnings = outside_the_run(args, [ScheduledSwitch(4, ("a",), ()), ScheduledSwitch(10, ("b",), ())])
    assert len(warnings) == 3  # perturbations at 10 and 18, the switch at 10
    assert "--strides 11" in warnings[0]
    args.perturb_at, args.perturb_count = 9, 1
    assert outside_the_run(args, []) == []


def test_only_a_requested_perturbation_outside_the_run_is_warned_about() -> None:
    """--strides 5 leaves the default perturbation (stride 10) out silently; one asked for (any perturbation
    option, at its default value too) is warned about."""
    from slip_sim.cli.bringup import PERTURBATION_OPTIONS, build_parser
    from slip_sim.cli.common import given_options

    parser = build_parser()
    for argv, asked in [(["--strides", "5"], set()), (["--strides", "5", "--perturb-speed", "-0.5"], {"perturb_speed"}),
                        (["--strides", "5", "--perturb-at=10"], {"perturb_at"})]:
        args = parser.parse_args(argv)
        assert (args.perturb_at, args.perturb_speed) == (10, -0.5 if "perturb_speed" in asked else -0.2)
        assert given_options(parser, argv, PERTURBATION_OPTIONS) == asked
        warnings = outside_the_run(args, [], perturbations_asked=bool(asked))
        assert len(warnings) == (1 if asked else 0)
        assert all("requested at stride 10 is outside the 5-stride run" in w for w in warnings)


def test_a_ramp_divides_the_swap_jump_and_the_stiffer_legs_keep_running() -> None:
    """The measured numbers of docs/runtime.md: a swap to a 30 % stiffer swing-leg PD at 4 places in a
    stride; without a ramp the jump reaches ~245 N m just after the section (a typical tick changes
    ~1.2 N m), a 20-tick ramp divides it by 20; no run falls."""
    config, sim, section = _published()
    published = config.control.controller().real_time
    stiffer = dataclasses.replace(published, leg_kp=364.0, leg_kd=39.0)
    at_once, ramped = measure_swaps(sim, config.control.controller, section, 1e-3, stiffer,
                                    ramps=(0, 20), switches=4, strides=5)
    assert at_once.falls == ramped.falls == 0
    assert 200.0 < at_once.max_jump < 300.0
    assert 0.5 < at_once.typical_change < 3.0
    assert ramped.max_jump == pytest.approx(at_once.max_jump / 20, rel=0.05)


def test_a_layer_node_role_is_read_only_and_the_ramp_length_is_checked() -> None:
    """In this process, on its own context (no traffic): the role comes from the executable; a wrong
    ``role:=`` is a one-line configuration error; ``activation_ramp_ticks`` takes 0..10000 only."""
    import os

    import rclpy
    from rclpy.parameter import Parameter

    from slip_control.nodes.real_time import RealTimeNode
    from slip_sim.config import ConfigError

    os.environ["ROS_DOMAIN_ID"] = str(domain(210))
    rclpy.init(args=["--ros-args", "-p", "role:=event"])
    try:
        with pytest.raises(ConfigError, match="role:=event: this executable's role is real_time"):
            RealTimeNode("slip_real_time_role_test")
    finally:
        rclpy.try_shutdown()
    rclpy.init()
    try:
        node = RealTimeNode("slip_real_time_ramp_test")
        assert node.get_parameter("role").value == "real_time"
        assert not node.set_parameters([Parameter("role", value="stride")])[0].successful
        assert not node.set_parameters([Parameter("activation_ramp_ticks", value=-1)])[0].successful
        assert node.set_parameters([Parameter("activation_ramp_ticks", value=20)])[0].successful
        assert node.ramp.ticks == 20 and not node.ramp.ramping  # armed at the next activation only
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
