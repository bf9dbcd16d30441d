"""The layer-by-layer tuner: it improves its objective, touches only the layer it tunes, re-bases the
transition regulator so the orbit stays put, and writes a configuration that runs."""

from __future__ import annotations

import numpy as np
import pytest

from slip_sim.analysis.return_map import FixedPointError, find_fixed_point
from slip_sim.analysis.tune import Bound, TuneError, Tuner, parse_bound
from slip_sim.closed_loop import registry
from slip_sim.config import load_config

from support import CONFIG


@pytest.mark.slow
def test_rebasing_keeps_the_orbit_when_the_transition_gains_change() -> None:
    tuner = Tuner(CONFIG / "biped_transition.yaml", [Bound("trunk_regulator_gain_deg", 0.0, 3.0)], "max-eig")
    base = tuner.base_fp.section
    for gain in (0.5, 2.5):
        rebased = tuner.evaluate({"trunk_regulator_gain_deg": gain, "leg_regulator_gain_deg": 2.0})
        assert rebased.fixed_point is not None, rebased.note
        assert np.max(np.abs(rebased.fixed_point.section - base)) < 0.02  # the orbit stays (close to) put
    plain = load_config(CONFIG / "biped_transition.yaml", overrides={"trunk_regulator_gain_deg": 2.5,
                                                                     "leg_regulator_gain_deg": 2.0})
    sim = registry.build(plain)
    try:  # without re-basing the orbit moves away: measured, the model falls from the old orbit
        moved = find_fixed_point(sim.stride, base)
        assert np.max(np.abs(moved.section - base)) > 0.05
    except FixedPointError:
        pass


@pytest.mark.parametrize("text, message", [
    ("flight_speed_gain", "KEY=LOW:HIGH"), ("flight_speed_gain=3:1", "LOW < HIGH"), ("k=a:b", "numbers")])
def test_bad_bounds_are_clear_errors(text: str, message: str) -> None:
    with pytest.raises(TuneError, match=message):
        parse_bound(text)


@pytest.mark.parametrize("name, max_eig", [
    ("biped_transition_tuned.yaml", 0.5095),  # slip-tune --objective speed-drop on the transition gains
    pytest.param("biped_speed_regulator_tuned.yaml", 0.6141, marks=pytest.mark.slow),  # --objective max-eig on k_i
])
def test_shipped_tuned_configurations_are_periodic_at_their_numbers(name: str, max_eig: float) -> None:
    config = load_config(CONFIG / name)
    sim = registry.build(config)
    fp = find_fixed_point(sim.stride, registry.to_internal(sim, config.guess))
    assert fp.history[0] < 1e-6  # the shipped guess is the orbit
    assert fp.max_abs_eigenvalue == pytest.approx(max_eig, abs=2e-4)


@pytest.mark.slow
def test_story_row_of_the_real_time_layer() -> None:
    """`slip-analyze story` on config/biped.yaml: the README row (max|eig| 0.915, -0.2 m/s
    back for good in 23 strides, largest speed drop 0.62 m/s) and a non-empty (v, delta) basin slice."""
    from slip_sim.analysis.story import story
    from slip_sim.config import config_dir

    row = story(config_dir() / "biped.yaml", horizon=60, basin_grid=6)
    assert row.max_abs_eigenvalue == pytest.approx(0.9148, abs=1e-3)
    assert row.responses["dv=-0.2 m/s"].recovered_in == 23
    assert row.largest_speed_drop == pytest.approx(0.62, abs=0.011)
    assert row.basin_areas is not None
    area, fraction = row.basin_areas["v-delta"]
    assert 0.1 < fraction < 0.9 and area > 0


def test_the_search_evaluates_each_point_once(monkeypatch: pytest.MonkeyPatch) -> None:
    """A 2-member population (--popsize 2, one key): every evaluation is a new point, the best one handed
    back included (it was evaluated by the search). Newton is replaced by the configured orbit (fast)."""
    tuner = Tuner(CONFIG / "biped_speed_feedback.yaml", [Bound("flight_speed_gain", 0.0, 8.0)], "max-eig")
    monkeypatch.setattr(tuner, "_fixed_point", lambda sim, guess: tuner.base_fp)
    result = tuner.run(seed=3, maxiter=1, popsize=2)
    points = [tuple(sorted(values.items())) for values, _ in result.history]
    assert len(points) == len(set(points)) == result.evaluations
    assert result.after.values in [values for values, _ in result.history]


@pytest.mark.parametrize("kwargs, message", [
    ({"objective": "speed-drop", "plant": "mujoco physical"}, "is the model's"),
    ({"objective": "recovery", "plant": "mujoco physical", "perturbation": {"trunk_angle_deg": -5.0}},
     "a speed drop only"),
    ({"objective": "max-eig", "plant": "mujoco"}, "choose one of model"),
    ({"objective": "max-eig", "plant": "project", "plant_strides": 5}, "must be >= 10"),
])
def test_plant_objectives_refuse_what_they_cannot_measure(kwargs: dict[str, object], message: str) -> None:
    objective = str(kwargs.pop("objective"))
    with pytest.raises(TuneError, match=message):
        Tuner(CONFIG / "biped_mujoco.yaml", [Bound("speed_integral_gain", 0.0, 0.5)], objective,
              **kwargs)  # type: ignore[arg-type]


@pytest.mark.slow
def test_an_objective_measured_in_mujoco_physical_contact() -> None:
    """slip-tune --plant mujoco-physical: the objective from runs through the estimator on MuJoCo's one-sided
    contact; config/biped_mujoco.yaml's gain gives a finite max |eig| below 1, a gain that cannot hold the gait
    the penalty."""
    tuner = Tuner(CONFIG / "biped_mujoco.yaml", [Bound("speed_integral_gain", 0.0, 0.5)], "max-eig",
                  plant="mujoco physical", plant_strides=40)
    shipped = tuner.evaluate({"speed_integral_gain": 0.15})
    assert 0.5 < shipped.objective < 1.0
    assert tuner.evaluate({"speed_integral_gain": 0.45}).objective == tuner.penalty  # falls in MuJoCo
    recovery = Tuner(CONFIG / "biped_mujoco.yaml", [Bound("speed_integral_gain", 0.0, 0.5)], "recovery",
                     plant="mujoco physical").evaluate({"speed_integral_gain": 0.15})
    assert 1 <= recovery.objective <= 40  # strides: back (not back: 50, a fall: 60)
