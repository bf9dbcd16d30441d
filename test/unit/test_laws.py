"""Control laws as pure objects: the equations of the thesis, with numbers that can fail."""

from __future__ import annotations

import math

import pytest

from slip_control.laws.biped import LayeredController, RealTimeLaw, SpeedRegulator, TransitionRegulator
from slip_control.laws.trunk_slip import TrunkSlipControlParameters, make_controller
from slip_sim.shared.params import ParameterError
from slip_sim.shared.signals import BipedObservation, BipedReferences, StanceObservation

D = math.radians
OBS = BipedObservation("left", D(12.0), 0.5, D(100.0), -2.0, D(105.0), 3.0, 4.2)
REFS = BipedReferences(D(-17.1), D(110.8), 3.45)


def test_real_time_law_equations() -> None:
    law = RealTimeLaw(flight_speed_gain=3.0)
    tau_l, tau_r = law.thesis_torques(OBS, REFS)
    assert tau_l == pytest.approx(-400 * (D(12.0) - D(-17.1)) - 100 * 0.5, rel=1e-12)  # 5.25
    assert tau_r == pytest.approx(280 * (D(105.0) - D(110.8)) + 30 * 3.0 + 3.0 * (4.2 - 3.45), rel=1e-12)  # 5.30
    u_l, u_r = law.torques(OBS, REFS)
    assert (u_l, u_r) == pytest.approx((-tau_l, tau_r), rel=1e-15)


def test_real_time_law_is_restoring() -> None:
    """The generalized forces -u (on alpha) and -u_i (on phi_i) oppose the tracking errors."""
    law = RealTimeLaw()
    ahead = BipedObservation("left", REFS.trunk_reference + 0.1, 0.0, 1.9, 0.0, REFS.landing_angle + 0.1, 0.0, 4.0)
    u_l, u_r = law.torques(ahead, REFS)
    assert -u_l < 0  # stance-hip generalized force on alpha is negative for alpha > alpha_r
    assert -u_r < 0  # swing leg pulled back towards phi_des


def test_stance_speed_term_sign() -> None:
    """5.28 with the sign opposite to the text (docs/conventions.md)."""
    base = RealTimeLaw().thesis_torques(OBS, REFS)[0]
    with_speed = RealTimeLaw(stance_speed_gain=10.0).thesis_torques(OBS, REFS)[0]
    assert with_speed - base == pytest.approx(-10.0 * (4.2 - 3.45), rel=1e-12)


def test_transition_regulator() -> None:
    reg = TransitionRegulator(0.02, D(-16.77), D(1.0), D(115.03))
    refs = BipedReferences(D(-17.1), D(110.8), 3.45)
    reg.on_touchdown(4.0, refs)
    assert refs.trunk_reference == pytest.approx(D(-16.77) - 0.02 * (4.0 - 3.45), abs=1e-15)  # 5.31
    reg.on_liftoff(4.0, refs)
    assert refs.landing_angle == pytest.approx(D(115.03) - D(1.0) * 4.0, abs=1e-15)  # 5.32


def test_speed_regulator_integrates_and_resets() -> None:
    reg = SpeedRegulator(3.7, 0.15)
    assert reg.on_stride(3.9) == pytest.approx(3.7 + 0.15 * (-0.2))
    assert reg.on_stride(3.8) == pytest.approx(3.7 + 0.15 * (-0.3))
    assert reg.on_stride(3.0) == pytest.approx(3.7)  # |error| = 0.7 > 0.5: reset (5.34)


def test_layered_controller_memory_round_trip() -> None:
    ctrl = LayeredController(RealTimeLaw(), BipedReferences(D(-17.1), D(110.8), 3.45),
                             TransitionRegulator(0.02, D(-16.77), D(1.0), D(115.03)), SpeedRegulator(3.7, 0.15))
    ctrl.set_memory([D(111.0), -2.0])
    assert ctrl.memory() == pytest.approx([D(111.0), -2.0])
    assert ctrl.references.desired_speed == pytest.approx(3.7 - 0.3)
    with pytest.raises(ValueError, match="2 entries"):
        ctrl.set_memory([1.0])


@pytest.mark.parametrize(
    "case, expected",
    [
        ("a", 320 * (D(14.0) - D(2.92)) + 2.5 * -0.2),
        ("c", 320 * (D(14.0) - D(2.92)) + 2.5 * -0.2),
        ("b", 300 * (D(12.0) - D(5.0)) + 5 * 0.3),
        ("d", 300 * (D(12.0) - D(5.0)) + 5 * 0.3),
        ("combined", 180.7 * (D(12.0) - D(9.29)) + 18.7 * 0.3 + 60 * D(14.0) - 3.007 * -0.2),
    ],
)
def test_trunk_slip_stance_laws(case: str, expected: float) -> None:
    gains = {"a": dict(kp=320, kd=2.5), "c": dict(kp=320, kd=2.5), "b": dict(kp=300, kd=5), "d": dict(kp=300, kd=5)}
    params = TrunkSlipControlParameters(trunk_reference=D(9.29 if case == "combined" else 5.0), **gains.get(case, {}))
    obs = StanceObservation(D(12.0), 0.3, D(14.0), -0.2)
    assert make_controller(case, params).stance_torque(obs) == pytest.approx(expected, rel=1e-12)


def test_trunk_slip_flight_resets() -> None:
    params = TrunkSlipControlParameters(leg_reference=D(143.0), landing_angle=D(67.0))
    assert make_controller("a", params).landing_angle(D(13.0)) == pytest.approx(D(143.0 + 13.0 - 90.0))
    assert make_controller("d", params).landing_angle(D(13.0)) == pytest.approx(D(67.0))
    with pytest.raises(ParameterError, match="feedback_case"):
        make_controller("e", params)
