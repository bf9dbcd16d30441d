"""Empirical stability from section sequences: a known linear map is recovered from noisy strides."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from slip_sim.analysis.empirical import EmpiricalError, fit_return_map, recoveries, steady_state

NAMES = ("speed", "velocity_angle", "trunk_angle", "trunk_rate")
FIXED = np.array([3.8, 0.23, 0.16, 0.64])


def known_map(eigs: tuple[float, ...] = (0.9, 0.5, 0.3, -0.2), seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    basis = rng.normal(size=(4, 4))
    return np.asarray(basis @ np.diag(eigs) @ np.linalg.inv(basis))


def simulate(jac: np.ndarray, strides: int, every: int, size: float, noise: float,
             seed: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """x_{k+1} = x* + A (x_k - x*) + w_k, and a perturbation added every ``every`` strides."""
    rng = np.random.default_rng(seed)
    x = np.zeros((strides, 4))
    p = np.zeros((strides, 4))
    x[0] = FIXED
    for k in range(1, strides):
        x[k] = FIXED + jac @ (x[k - 1] - FIXED) + noise * rng.normal(size=4)
        if k % every == 0:
            p[k] = size * rng.choice([-1.0, 1.0], size=4) * np.array([1.0, 0.5, 0.3, 0.3])
            x[k] += p[k]
    return x, p


def test_a_known_map_is_recovered_with_its_uncertainty() -> None:
    jac = known_map()
    x, p = simulate(jac, 120, 8, 0.05, 1e-3)
    fit = fit_return_map(x, NAMES, p, bootstrap=200)
    assert fit.names == NAMES and fit.rank == 4 and fit.pairs == 119
    assert fit.max_abs_eigenvalue == pytest.approx(0.9, abs=0.01)
    assert_allclose(np.sort(np.abs(fit.eigenvalues)), [0.2, 0.3, 0.5, 0.9], atol=0.03)
    assert_allclose(fit.fixed_point, FIXED, atol=2e-3)
    lo, hi = fit.max_abs_eigenvalue_interval
    assert lo <= 0.9 <= hi and 0 < fit.max_abs_eigenvalue_std < 0.01
    assert_allclose(fit.residual_rms, 1e-3, rtol=0.3)  # the process noise is what is left


def test_noise_free_map_is_exact_and_perturbations_must_be_removed() -> None:
    jac = known_map()
    x, p = simulate(jac, 60, 6, 0.05, 0.0)
    fit = fit_return_map(x, NAMES, p, bootstrap=0)
    assert_allclose(fit.jacobian, jac, atol=1e-9)
    # the perturbed sections are not where the map took the robot: ignoring that biases the fit
    naive = fit_return_map(x, NAMES, None, bootstrap=0)
    assert abs(naive.max_abs_eigenvalue - 0.9) > 0.05


def test_constant_coordinates_are_dropped_and_unexplored_directions_give_zero() -> None:
    jac = known_map()
    x, p = simulate(jac, 60, 6, 0.05, 0.0)
    x = np.column_stack([x, np.full(len(x), 1.234)])
    p = np.column_stack([p, np.zeros(len(x))])
    fit = fit_return_map(x, (*NAMES, "desired_speed"), p, bootstrap=0)
    assert fit.names == NAMES
    assert fit.max_abs_eigenvalue == pytest.approx(0.9, abs=1e-9)


def test_a_direction_explored_only_by_rounding_is_not_fitted() -> None:
    """A model replay on its fixed point (rounding only, 1e-12) until one speed perturbation, cut after
    the next stride (a repaired bag's last strides): before a stride, only the speed was explored; the fit
    is that one direction (max|eig| = A[0, 0]) and the bootstrap stays bounded. Scaled by their own spread,
    the rounding-only coordinates used to be fitted as data: max|eig| +- 6e8 in slip-bag analyze."""
    jac = known_map()
    rng = np.random.default_rng(5)
    x = FIXED + FIXED * 1e-12 * rng.normal(size=(12, 4))
    p = np.zeros_like(x)
    p[10, 0] = -0.2
    x[10, 0] += p[10, 0]
    x[11] = FIXED + jac @ (x[10] - FIXED)
    fit = fit_return_map(x, NAMES, p, bootstrap=400)
    assert fit.rank == 1 and fit.pairs == 11
    assert fit.max_abs_eigenvalue == pytest.approx(abs(jac[0, 0]), rel=1e-6)
    assert fit.max_abs_eigenvalue_std < 1.0  # (resamples without the perturbed pair: nothing fitted, 0)
    assert 0.0 <= fit.bootstrap_interval[0] <= fit.bootstrap_interval[1] <= abs(jac[0, 0]) + 1e-6


def test_too_few_strides_is_a_clear_error() -> None:
    x, p = simulate(known_map(), 5, 2, 0.05, 0.0)
    with pytest.raises(EmpiricalError, match="need at least 6"):
        fit_return_map(x, NAMES, p)
    with pytest.raises(EmpiricalError, match="NaN"):
        fit_return_map(np.full((10, 4), math.nan), NAMES)


def test_steady_state_is_the_longest_quiet_unperturbed_stretch() -> None:
    x, p = simulate(known_map(), 100, 40, 0.05, 1e-4)
    steady = steady_state(x, NAMES, perturbations=p)
    assert (steady.first, steady.last) == (0, 39)  # before the first perturbation (at 40; the next at 80)
    assert_allclose(steady.mean, FIXED, atol=2e-3)


def test_recovery_counts_strides_back_into_the_neighbourhood() -> None:
    # speed decays by 0.5 per stride from +0.42 m/s: 0.42, 0.21, 0.105, 0.0525, 0.026 -> inside (< 0.05) at 4
    jac = np.diag([0.5, 0.0, 0.0, 0.0])
    x, p = simulate(jac, 12, 100, 0.0, 0.0)
    x[3:, 0] = FIXED[0] + 0.42 * 0.5 ** np.arange(9)
    p[3, 0] = 0.42
    (rec,) = recoveries(x, NAMES, [0.5 * k for k in range(12)], p, FIXED)
    assert rec.stride == 3 and rec.recovery_strides == 4 and rec.recovery_time == pytest.approx(2.0)
    assert rec.overshoot == {"speed": 0.0}


@pytest.mark.slow
def test_model_replay_follows_the_stride_map_and_separates_estimator_bias() -> None:
    """`slip-bag analyze`'s model replay: the bag's perturbations added at the same sections of the
    model's own stride map. Unperturbed it stays at the fixed point; a perturbed section is the
    perturbed fixed point and the next one its stride; on the all-layers tuned config, small
    perturbations give the model's linearisation back and the bring-up size (0.06 m/s, 1 deg, 6 deg/s)
    gives a biased estimate (a non-normal map: the bias is the estimator's, not the plant's)."""
    from slip_sim.analysis.engines import exact_engine
    from slip_sim.analysis.return_map import find_fixed_point
    from slip_sim.bags.analysis import MAP_NAMES, SectionSeries, model_series
    from slip_sim.closed_loop import registry
    from slip_sim.config import config_dir, load_config

    config = load_config(config_dir() / "biped_speed_regulator_tuned.yaml")
    sim = registry.build(config)
    fp = find_fixed_point(sim.stride, registry.to_internal(sim, config.guess))
    center = np.array(fp.section)

    def series(size: float, strides: int) -> SectionSeries:
        p = np.zeros((strides, len(MAP_NAMES)))
        signs = ((1, 1, 1), (-1, 1, -1), (1, -1, -1), (-1, -1, 1))
        for i, k in enumerate(range(4, strides, 6)):
            p[k, [0, 5, 6]] = size * np.array([0.06, math.radians(1), math.radians(6)]) * signs[i % 4]
        return SectionSeries(np.zeros(strides), np.zeros((strides, len(MAP_NAMES))), p)

    replay, fell = model_series(sim, center, series(1.0, 6))
    assert fell == ""
    assert_allclose(replay.sections[:4, :7], np.tile(center[:7], (4, 1)), atol=1e-8)
    perturbed = center.copy()
    perturbed[[0, 5, 6]] += [0.06, math.radians(1), math.radians(6)]
    assert_allclose(replay.sections[4, :7], perturbed[:7], atol=1e-8)
    assert_allclose(replay.sections[5, :7], np.asarray(sim.stride(perturbed).section)[:7], atol=1e-12)
    gain, command = sim.controller.speed.gain, sim.controller.speed.commanded_speed
    assert_allclose(replay.sections[4, 8], command + gain * perturbed[8], atol=1e-12)  # v_des from the integral

    replica = exact_engine(sim)  # the accurate engine's strides to the last bit, 100x faster
    assert replica.label == "fast (replica)"
    stepped = dataclasses.replace(series(1.0, 6), ground_steps=np.array([0.0, 0.0, -0.03, 0.0, 0.02, 0.0]))
    for case in (series(1.0, 6), stepped):
        assert model_series(sim, center, case, replica)[0].sections.tobytes() == model_series(
            sim, center, case)[0].sections.tobytes()
    fits = {}
    for size in (0.01, 1.0):
        replay = model_series(sim, center, series(size, 120), replica)[0]
        fits[size] = fit_return_map(replay.sections, MAP_NAMES, replay.perturbations, bootstrap=0).max_abs_eigenvalue
    assert fits[0.01] == pytest.approx(fp.max_abs_eigenvalue, abs=0.01)  # 0.614
    assert fits[1.0] - fp.max_abs_eigenvalue > 0.1  # the bring-up size: biased upward (README)


def test_identifiability_says_when_max_eig_cannot_be_read() -> None:
    """A well-excited map is identifiable; a strongly non-normal one (eigenvalue sensitivity in the
    hundreds, as the layered biped's) is not, whatever its bootstrap says; nor is one with too little
    excitation (the resampled fits scatter)."""
    good = fit_return_map(*_with_names(simulate(known_map(), 120, 8, 0.05, 1e-3)), bootstrap=100)
    assert good.identifiable and 1.0 <= good.eigenvalue_condition < 20.0
    shear = np.array([[0.9, 40.0, 0.0, 0.0], [0.0, 0.88, 0.0, 0.0], [0.0, 0.0, 0.5, 0.0], [0.0, 0.0, 0.0, 0.3]])
    skewed = fit_return_map(*_with_names(simulate(shear, 200, 8, 0.05, 1e-3)), bootstrap=100)
    assert not skewed.identifiable and "sensitivity" in skewed.not_identifiable
    starved = fit_return_map(*_with_names(simulate(known_map(), 12, 100, 0.05, 1e-2)), bootstrap=100)
    assert not starved.identifiable and "bootstrap" in starved.not_identifiable


def _with_names(run: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, tuple[str, ...], np.ndarray]:
    return run[0], NAMES, run[1]


def test_first_order_std_is_the_spread_of_the_estimates() -> None:
    """The delta method's standard deviation of max|eig| (the eigenvalue's sensitivity times the
    least-squares covariance) against the scatter of the estimate over 200 independent noisy runs of
    a known non-normal map; and the reported interval holds both the bootstrap's and the first-order one."""
    from slip_sim.analysis.empirical import Z95, first_order_std

    a = np.array([[0.9, 0.3], [0.0, 0.5]])
    estimates, stds = [], []
    for seed in range(200):
        rng = np.random.default_rng(seed)
        x = [np.zeros(2)]
        for _ in range(200):
            x.append(a @ x[-1] + rng.normal(scale=0.05, size=2))
        sections = np.array(x)
        estimates.append(float(np.max(np.abs(np.linalg.eigvals(
            fit_return_map(sections, ("speed", "trunk_angle"), bootstrap=0).jacobian)))))
        stds.append(first_order_std(sections[:-1], sections[1:]))
    assert np.mean(stds) == pytest.approx(np.std(estimates), rel=0.15)  # measured: 0.0407 against 0.0427
    fit = fit_return_map(sections, ("speed", "trunk_angle"), bootstrap=200)
    lo, hi = fit.max_abs_eigenvalue_interval
    est, half = fit.max_abs_eigenvalue, Z95 * fit.first_order_std
    assert lo <= min(fit.bootstrap_interval[0], est - half) + 1e-12
    assert hi >= max(fit.bootstrap_interval[1], est + half) - 1e-12
