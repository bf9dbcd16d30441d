"""The plant's perturbation requests (slip_sim.runtime.perturbations): what ``/slip/perturb`` takes and refuses,
its units, and the schedule at a stride; the simulator node only converts the ROS parameters."""

from __future__ import annotations

import math

import pytest

from slip_sim.runtime.perturbations import PerturbationError, PerturbationSchedule, parse_request

LIMITS = {"d_speed": 10.0, "d_trunk_angle_deg": 90.0, "d_trunk_rate_deg_s": 1000.0, "d_ground": 10.0}


def test_a_request_is_scaled_to_the_plants_units() -> None:
    asked = parse_request([("d_speed", -0.2), ("d_trunk_angle_deg", 1), ("d_trunk_rate_deg_s", 6.0),
                           ("at_stride", 4)], LIMITS)
    assert asked.at_stride == 4
    assert dict(asked.values) == pytest.approx({"d_speed": -0.2, "d_trunk_angle_deg": math.radians(1.0),
                                                "d_trunk_rate_deg_s": math.radians(6.0), "d_ground": 0.0})
    assert parse_request([]).at_stride is None and set(parse_request([]).values.values()) == {0.0}


@pytest.mark.parametrize(("fields", "reason"), [
    ([("at_stride", 3.0)], "at_stride takes an integer"),
    ([("at_stride", True)], "at_stride takes an integer"),
    ([("d_sped", 0.1)], "got 'd_sped'"),
    ([("d_speed", math.nan)], "got 'd_speed'"),
    ([("d_speed", None)], "got 'd_speed'"),  # not a number on the wire (a string parameter)
    ([("d_speed", 11.0)], "d_speed=11: |value| must be <= 10"),
    ([("d_trunk_angle_deg", -91)], "d_trunk_angle_deg=-91: |value| must be <= 90"),
])
def test_a_bad_request_is_refused_with_its_reason(fields: list[tuple[str, object]], reason: str) -> None:
    with pytest.raises(PerturbationError) as refused:
        parse_request(fields, LIMITS)
    assert reason in str(refused.value)


def test_without_limits_any_finite_number_is_taken() -> None:
    assert parse_request([("d_speed", 1e6)]).values["d_speed"] == 1e6


def test_the_schedule_takes_one_perturbation_per_stride_not_an_ended_one() -> None:
    schedule = PerturbationSchedule()
    assert not schedule and schedule.pop_due(3) is None
    schedule.add(3, (0.1, 0.0, 0.0, 0.0), current_stride=1)
    with pytest.raises(PerturbationError, match="already scheduled"):
        schedule.add(3, (0.2, 0.0, 0.0, 0.0), current_stride=1)
    with pytest.raises(PerturbationError, match=r"has ended \(the run is in stride 2\)"):
        schedule.add(1, (0.2, 0.0, 0.0, 0.0), current_stride=2)
    schedule.add(2, (0.0, 0.0, 0.0, -0.09), current_stride=2)  # the stride now running: still due
    assert schedule and schedule.pop_due(2) == (0.0, 0.0, 0.0, -0.09) and schedule.pop_due(2) is None
    assert schedule.pop_due(3) == (0.1, 0.0, 0.0, 0.0) and not schedule
