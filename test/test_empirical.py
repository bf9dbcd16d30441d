"""Empirical stability from section sequences: a known linear map is recovered from noisy strides."""

from __future__ import annotations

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
