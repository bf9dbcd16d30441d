"""The biped from sensors, offline: sensor models (noise, bias, quantisation, latency; seeded) and the
state estimator feeding the unchanged control layers (slip_sim/runtime/sensors.py,
slip_control/estimation.py, run_sensed)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from slip_control.estimation import BipedEstimatorParameters
from slip_sim.analysis.sensing import recovery_strides
from slip_sim.closed_loop import registry
from slip_sim.closed_loop.offline import run_layered, run_sensed
from slip_sim.config import ConfigError, load_config
from slip_sim.runtime.sensors import BipedSensorParameters, BipedSensors, pitch_quaternion
from slip_sim.shared.params import from_mapping

from support import CONFIG, build

#: datasheet-class figures (docs/sensing.md): a 14-bit hip encoder, an AHRS-class IMU, a load cell
NOMINAL = {"encoder_counts": 16384, "encoder_rate_noise_deg_s": 0.5, "imu_pitch_noise_deg": 0.1,
           "imu_pitch_bias_deg": 0.2, "gyro_noise_deg_s": 0.3, "gyro_bias_deg_s": 0.1,
           "gyro_bias_walk_deg_s_sqrt_s": 0.01, "accel_noise": 0.05, "force_noise": 5.0,
           "leg_length_noise": 0.0005, "leg_rate_noise": 0.01, "latency_ticks": 1, "seed": 1}
NOMINAL_ESTIMATOR = {"pitch_filter_tau": 0.05, "contact_on": 50.0, "contact_off": 20.0}
FIELDS = ("alpha", "alpha_dot", "phi_l", "phi_l_dot", "phi_r", "phi_r_dot", "x_dot")


def _run(name: str, strides: int, sensors: dict[str, float] | None = None,
         estimator: dict[str, float] | None = None, keep: bool = False) -> tuple[Any, Any, np.ndarray]:
    config, sim = build(name)
    section = registry.to_internal(sim, config.guess)
    run = run_sensed(sim, config.control.controller(), section, 1e-3, strides,
                     from_mapping(BipedSensorParameters, sensors or {}),
                     from_mapping(BipedEstimatorParameters, estimator or {}), keep_observations=keep)
    return config, run, section


def test_with_ideal_sensors_the_estimate_is_the_truth_but_for_the_flight_speed() -> None:
    _, run, _ = _run("biped_speed_regulator.yaml", 3, keep=True)
    errors = np.array([[getattr(e, f) - getattr(t, f) for f in FIELDS] for _, e, t in run.observations])
    stance = np.array([t.stance_leg is not None for _, _, t in run.observations])
    assert all(e.stance_leg == t.stance_leg for _, e, t in run.observations)
    assert np.max(np.abs(errors[:, :6])) < 1e-12  # pitch, leg angles and their rates: exact
    assert np.max(np.abs(errors[stance, 6])) < 1e-9  # stance speed from the leg kinematics: exact
    # flight speed from the held momentum: off by the leg-force impulse between the last stance tick
    # and liftoff (2.6e-4 m/s measured)
    assert 1e-5 < np.max(np.abs(errors[~stance, 6])) < 5e-4


def test_with_ideal_sensors_the_run_follows_the_truth_run() -> None:
    """Events are detected at the first tick after the true event and stamped with the estimated instant
    inside it (sub-tick timing), with the speeds at that instant: the first 6 strides' mean speeds equal the
    truth run's to < 1e-3 m/s; after that both jitter within the tick-sampled loop's own band (the truth run's
    spread, 0.01 m/s): the sections differ by < 0.1 (rad/s) and the mean speed by < 0.01 m/s."""
    config, run, section = _run("biped_speed_regulator.yaml", 10)
    _, sim = build("biped_speed_regulator.yaml")
    truth = run_layered(sim, config.control.controller(), section, 1e-3, 10)
    assert not run.result.fallen and len(run.result.strides) == 10
    difference = np.abs(truth.sections - run.result.sections)
    assert np.max(difference[0]) < 5e-3
    assert np.max(difference) < 0.1
    speeds = np.array([[a.mean_speed, b.mean_speed] for a, b in zip(truth.strides, run.result.strides, strict=True)])
    assert np.max(np.abs(speeds[:6, 0] - speeds[:6, 1])) < 1e-3
    assert np.max(np.abs(speeds[:, 0] - speeds[:, 1])) < 0.01
    detected = [e.tick for e in run.estimated_events if e.kind == "touchdown"]
    true_ticks = [math.ceil(e.time / 1e-3) for e in run.result.events if e.kind == "touchdown"]
    assert detected[0] == 0  # the touchdown the run starts at, reported by the first update
    assert detected[1:] == true_ticks[:len(detected) - 1]
    strides = [e for e in run.estimated_events if e.kind == "stride"]
    assert len(strides) == 9  # the run ends at the 10th true section, before the tick that detects it
    for estimated, true in zip(strides, run.result.strides, strict=False):
        assert abs(estimated.stride_time - true.stride_time) < 1e-5  # the sub-tick instants
        assert abs(estimated.stride_length - true.stride_length) < 5e-3
        assert abs(estimated.hip_work - true.hip_work) < 0.05 * abs(true.hip_work) + 1.0


def test_noisy_sensing_is_seeded_and_deterministic() -> None:
    _, first, _ = _run("biped_speed_regulator.yaml", 3, NOMINAL, NOMINAL_ESTIMATOR)
    _, again, _ = _run("biped_speed_regulator.yaml", 3, NOMINAL, NOMINAL_ESTIMATOR)
    _, other, _ = _run("biped_speed_regulator.yaml", 3, {**NOMINAL, "seed": 2}, NOMINAL_ESTIMATOR)
    np.testing.assert_array_equal(first.result.sections, again.result.sections)
    assert np.max(np.abs(first.result.sections - other.result.sections)) > 1e-6


def test_the_layered_biped_runs_from_nominal_sensors() -> None:
    """Nominal sensing (NOMINAL): 20 strides, and the speed regulator holds the commanded speed."""
    _, run, _ = _run("biped_speed_regulator.yaml", 20, NOMINAL, NOMINAL_ESTIMATOR)
    assert not run.result.fallen and len(run.result.strides) == 20
    assert run.result.strides[-1].mean_speed == pytest.approx(3.70, abs=0.03)


def test_latency_delivers_old_readings_and_quantisation_rounds_to_counts() -> None:
    sensors = BipedSensors(from_mapping(BipedSensorParameters, {"latency_ticks": 2, "encoder_counts": 360}), 1e-3)
    y = np.array([0.0, 1.0, 0.1, 1.9, 1.2, 3.7, 0.0, 0.5, 1.0, -2.0])
    stamps = [sensors.read(k, y, (0.9, 0.9), (0.0, 0.0), (0.0, 0.0)).stamp for k in range(5)]
    assert stamps == [0, 0, 0, 1, 2]
    reading = sensors.measure(5, y, (0.9, 0.9), (0.0, 0.0), (0.0, 0.0))
    step = math.radians(1.0)
    assert reading.hip_angles[0] / step == pytest.approx(round(reading.hip_angles[0] / step), abs=1e-9)
    assert abs(reading.hip_angles[0] - (math.pi / 2 - 1.9 - 0.1)) <= step / 2


@pytest.mark.parametrize(("cls", "values", "fragment"), [
    (BipedSensorParameters, {"encoder_counts": 100.5}, "whole number"),
    (BipedSensorParameters, {"gyro_noise_deg_s": -1.0}, "outside the allowed range"),
    (BipedEstimatorParameters, {"contact_on": 10.0, "contact_off": 20.0}, "must be <= contact_on"),
])
def test_sensor_and_estimator_parameters_are_validated(cls: type, values: dict[str, float], fragment: str) -> None:
    with pytest.raises(ValueError, match=fragment):
        from_mapping(cls, values)


def test_the_sensors_and_estimator_sections_load_and_are_checked(tmp_path: Path) -> None:
    config = load_config(CONFIG / "biped_sensed.yaml")
    assert config.sensors.latency_ticks == 1 and config.estimator.contact_on == 50.0
    assert math.radians(0.2) == pytest.approx(config.sensors.pitch_bias)  # degrees in the file
    assert load_config(CONFIG / "biped_speed_regulator.yaml").sensors is None  # no section: the truth
    with pytest.raises(ConfigError, match="unknown key 'gyro_noise'"):
        load_config(CONFIG / "biped_sensed.yaml", overrides={"sensors.gyro_noise": 1.0})
    with pytest.raises(ConfigError, match=r"encoder_counts=10\.5: must be a whole number"):
        load_config(CONFIG / "biped_sensed.yaml", overrides={"encoder_counts": 10.5})
    one_leg = tmp_path / "trunk.yaml"
    one_leg.write_text((CONFIG / "trunk_slip_case_d.yaml").read_text() + "sensors:\n  force_noise: 1.0\n")
    with pytest.raises(ConfigError, match="has no 'sensors' section"):
        load_config(one_leg)


@pytest.mark.slow
def test_ideal_sensing_recovers_like_the_truth() -> None:
    """Recovery from -0.2 m/s through the ideal-sensor estimator within 3 strides of the truth run's (the
    shipped speed regulator: 10 and 10 strides measured, back within 2 x the ch. 4 neighbourhood; the
    stride layer is told a mean speed integrated over ticks, and the events come up to a tick late)."""
    config = load_config(CONFIG / "biped_speed_regulator.yaml", overrides={"sensors.seed": 0})
    truth = recovery_strides(config, -0.2, sensed=False, horizon=30)
    sensed = recovery_strides(config, -0.2, sensed=True, horizon=30)
    assert truth is not None and sensed is not None
    assert abs(truth - sensed) <= 3


def test_bad_readings_are_rejected_counted_and_the_last_estimate_held() -> None:
    import dataclasses

    from slip_control.estimation import BipedEstimator
    from slip_sim.models.biped import BipedParameters

    sensors = BipedSensors(BipedSensorParameters(), 1e-3)
    estimator = BipedEstimator(BipedEstimatorParameters(), BipedParameters(), 1e-3)
    y = np.array([0.0, 0.85, 0.17, 1.94, 1.78, 3.75, -0.9, 0.5, -1.0, 2.0])
    good = sensors.measure(0, y, (0.85, 0.9), (-0.4, 0.0), (900.0, 0.0))
    with pytest.raises(ValueError, match="first sensor reading is unusable"):
        estimator.update(dataclasses.replace(good, orientation=(0.0, math.nan, 0.0, 1.0)), 0)
    first, _ = estimator.update(good, 0)
    held, events = estimator.update(dataclasses.replace(good, stamp=1, foot_forces=(math.inf, 0.0)), 1)
    assert held == first and events == []
    stale, _ = estimator.update(dataclasses.replace(good, orientation=pitch_quaternion(0.3)), 2)  # stamp 0: stale
    assert stale == first
    assert estimator.rejected == {"not finite": 2, "stale": 1}
    fresh, _ = estimator.update(dataclasses.replace(good, stamp=3, orientation=pitch_quaternion(0.3)), 3)
    assert fresh.alpha == 0.3


def _trunk_slip(name: str, strides: int, sensors: dict[str, float] | None = None) -> tuple[Any, Any]:
    from slip_sim.closed_loop.offline import run_sensed_trunk_slip
    from slip_sim.runtime.one_leg_plant import OneLegPlant
    from slip_sim.runtime.ticks import run_ticks

    config, sim = build(name)
    section = registry.to_internal(sim, config.guess)
    law = registry.real_time_law(config.model, config.physical, config.control)
    truth = run_ticks(OneLegPlant(sim, section, 1e-3), law.command, strides)
    sensed = run_sensed_trunk_slip(OneLegPlant(sim, section, 1e-3), law, strides,
                                   from_mapping(BipedSensorParameters, sensors or {}))
    return truth, sensed


def test_trunk_slip_from_ideal_sensors_is_the_truth_run() -> None:
    truth, sensed = _trunk_slip("trunk_slip_case_c.yaml", 5)
    np.testing.assert_allclose(sensed.sections, truth.sections, rtol=0, atol=1e-9)


@pytest.mark.parametrize(("name", "sensors", "survives"), [
    ("trunk_slip_case_c.yaml", {"imu_pitch_bias_deg": 1.0}, False),  # its exproprioceptive leg reset
    ("trunk_slip_case_d.yaml", {"imu_pitch_bias_deg": 1.0}, True),
    ("trunk_slip_case_c.yaml", {"encoder_noise_deg": 2.0, "seed": 3}, True),
    ("trunk_slip_case_d.yaml", {"encoder_noise_deg": 2.0, "seed": 3}, True),
])
def test_trunk_slip_cases_under_imu_bias_and_encoder_noise(name: str, sensors: dict[str, float],
                                                           survives: bool) -> None:
    """docs/sensing.md's ch. 4 answer: an IMU bias of 1 deg fells case (c) (proprioceptive stance,
    exproprioceptive reset) within 20 strides while (d) runs on; 2 deg of encoder noise fells neither."""
    _, sensed = _trunk_slip(name, 20, sensors)
    assert (not sensed.fallen and len(sensed.strides) == 20) == survives, sensed.fallen


def test_with_ideal_sensors_the_stride_map_is_that_of_the_truth() -> None:
    """The empirical return map (the fit of slip-bag analyze) of a perturbed 50-stride lockstep run of
    biped.yaml through the ideal estimator has the truth run's max|eig| (0.901 / 0.904 measured; over 600
    strides 0.912 / 0.915, the model's linearisation 0.915: docs/sensing.md)."""
    from slip_sim.analysis.sensing import loop_eigenvalues

    config = load_config(CONFIG / "biped.yaml")
    found = loop_eigenvalues(config, [(BipedSensorParameters(), BipedEstimatorParameters())], strides=50,
                             bootstrap=50, model=False)
    truth, sensed = found.truth, found.sensed[0]
    assert found.perturbations == 9 and truth.pairs == 49 and sensed.pairs == 48
    assert not truth.fallen and not sensed.fallen
    assert 0.85 < truth.max_abs_eigenvalue < 0.95
    assert abs(sensed.max_abs_eigenvalue - truth.max_abs_eigenvalue) < 0.01


def test_slip_analyze_sensed_draws_the_observation_against_the_truth(tmp_path: Path) -> None:
    from slip_sim.analysis.sensing import sensed_run
    from slip_sim.cli.analyze import main

    outcome = sensed_run(load_config(CONFIG / "biped_sensed.yaml"), 2)
    trace = outcome.last_stride
    assert trace is not None and len(outcome.strides) == 2
    stride = outcome.strides[1].time - outcome.strides[0].time  # one stride, from the tick after each section
    assert abs(trace.time[-1] - trace.time[0] - stride) <= 1e-3 + 1e-9
    assert {"left", "right", None} <= set(trace.true_stance)
    assert np.max(np.abs(trace.estimated["alpha"] - trace.true["alpha"])) < math.radians(1.0)
    png = tmp_path / "observation.png"
    assert main(["sensed", "--strides", "2", "--figure", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
