"""The estimation error of a hardware-interface bag (``slip_sim.bags.estimation_error``) on hand-made events."""

from __future__ import annotations

import pytest


def test_estimation_error_pairs_each_estimated_event_with_the_true_one_before_it() -> None:
    """``slip-bag analyze``'s estimation error: detected 1-2 ticks after the truth, same leg; an event
    with no true one within 0.1 s is unpaired; the section error is estimated minus true."""
    from slip_msgs_py import biped_wire as wire
    from slip_sim.bags.estimation_error import estimation_error
    from slip_sim.shared.signals import BipedReferences

    refs = BipedReferences(0.0, 2.0, 3.7)
    legs = wire.LegReadings((0.9, 0.9), (0.0, 0.0), (0.0, 0.0))
    state = [0.0, 0.9, 0.17, 1.94, 1.78, 3.6, -0.9, 0.5, -1.0, 2.6]

    def event(t: float, leg: str, speed: float = 3.6, mean: float = 3.7) -> tuple[float, object]:
        y = [*state[:5], speed, *state[6:]]
        msg = wire.event_message(wire.state_message(wire.seconds_to_ns(t), y, leg, legs, (0.0, 0.0), refs), leg, 0,
                                 {"mean_speed": mean})
        return t, msg

    truth = {"stride": [event(0.7, "left"), event(1.4, "left")], "touchdown": [event(0.35, "right")], "liftoff": []}
    estimated = {"stride": [event(0.7015, "left", 3.61, 3.72), event(1.402, "left", 3.58, 3.69)],
                 "touchdown": [event(0.351, "right"), event(0.9, "right")], "liftoff": []}
    error = estimation_error(estimated, truth)  # type: ignore[arg-type]
    assert error.strides == 2 and error.paired == {"touchdown": 1, "liftoff": 0, "stride": 2}
    assert error.unpaired == {"touchdown": 1, "liftoff": 0, "stride": 0}  # 0.9 s: no true touchdown within 0.1 s
    assert error.delay_ms["stride"].mean == pytest.approx(1.75)
    assert error.delay_ms["stride"].max_abs == pytest.approx(2.0)
    assert error.section["speed_mps"].mean < 0  # speed = |velocity|: 3.61 and 3.58 against 3.6
    assert error.mean_speed.mean == pytest.approx(0.005) and error.mean_speed.max_abs == pytest.approx(0.02)
