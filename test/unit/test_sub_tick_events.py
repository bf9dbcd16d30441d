"""Sub-tick event timing in the state estimator (slip_control/estimation.py, docs/sensing.md "Why the sensed
loop did not settle"): the touchdown and liftoff instants estimated inside the tick from the force readings,
the speeds at them, and the stance flag held while the foot still pushes on the ground."""

from __future__ import annotations

import numpy as np
import pytest

from slip_control.estimation import BipedEstimatorParameters
from slip_sim.analysis.sensing import settling
from slip_sim.closed_loop import registry
from slip_sim.closed_loop.offline import SensedRun, run_sensed
from slip_sim.config import load_config
from slip_sim.runtime.sensors import BipedSensorParameters

from support import CONFIG

#: the estimator of config/biped_hardware.yaml (and biped_sensed.yaml): thresholds above the force noise
THRESHOLDS = BipedEstimatorParameters(pitch_filter_tau=0.05, contact_on=50.0, contact_off=20.0)


def _ideal_run(estimator: BipedEstimatorParameters, strides: int, sub_tick: bool = True) -> SensedRun:
    config = load_config(CONFIG / "biped_hardware.yaml")
    sim = registry.build(config)
    section = registry.to_internal(sim, config.guess)
    return run_sensed(sim, config.control.controller(), section, 1e-3, strides, BipedSensorParameters(), estimator,
                      keep_observations=True, sub_tick=sub_tick)


@pytest.mark.parametrize("estimator", [BipedEstimatorParameters(), THRESHOLDS], ids=["thresholds 0", "50/20 N"])
def test_with_ideal_sensors_the_event_instants_are_within_a_tenth_of_a_millisecond(
        estimator: BipedEstimatorParameters) -> None:
    run = _ideal_run(estimator, 8)
    for kind in ("touchdown", "liftoff", "stride"):
        true = [e for e in run.result.events if e.kind == kind]
        found = [e for e in run.estimated_events if e.kind == kind and e.tick > 0]
        assert len(found) >= len(true) - 1 >= 6, kind  # the last true event may not be detected yet
        for t, f in zip(true, found, strict=False):
            assert abs(f.time - t.time) < 1e-4, (kind, t.time, f.time)  # measured: < 2e-6 s
            assert f.tick == int(np.ceil(t.time / 1e-3 - 1e-12))  # detected at the first tick after it
            if kind == "stride":
                assert abs(f.mean_speed - t.mean_speed) < 5e-4  # measured: < 2e-4 m/s
                assert abs(f.stride_time - t.stride_time) < 1e-5
            else:
                assert abs(f.x_dot - float(t.state[5])) < 5e-4  # the speed at the instant; measured < 2e-4


def test_a_foot_below_contact_off_that_still_pushes_stays_in_stance() -> None:
    """The cause of the unsettled loop: with a 20 N liftoff threshold, the force falls below it in the last
    stance tick in some strides and not in others (by the liftoff's phase within the tick). Events at the
    tick declared flight there, and the real-time law swung a leg still on the ground; with sub-tick timing
    the estimated stance leg is the true one at every tick."""
    tick = _ideal_run(THRESHOLDS, 8, sub_tick=False)
    early = sum(1 for _, e, t in tick.observations if e.stance_leg is None and t.stance_leg is not None)
    assert early >= 3
    sub = _ideal_run(THRESHOLDS, 8)
    assert all(e.stance_leg == t.stance_leg for _, e, t in sub.observations)


@pytest.mark.slow
def test_the_sensed_loop_settles_like_the_truth_fed_one() -> None:
    """docs/sensing.md: over strides 61-80 of config/biped_hardware.yaml the stride mean-speed spread from
    ideal sensors (its estimator) is within 2x the truth run's, from its nominal sensors within 0.03 m/s;
    with events at the tick it was 12x (0.121 against 0.010 m/s)."""
    truth, tick, ideal, nominal = settling(load_config(CONFIG / "biped_hardware.yaml"))
    assert not (truth.fallen or tick.fallen or ideal.fallen or nominal.fallen)
    assert 0.005 < truth.spread() < 0.02
    assert tick.spread() > 5.0 * truth.spread()  # the finding, reproduced
    assert ideal.spread() <= 2.0 * truth.spread()
    assert nominal.spread() <= 0.03
    assert np.max(np.abs(ideal.liftoff_errors)) < 1e-4
