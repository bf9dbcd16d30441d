"""The fast stride engine (slip_sim.fast) against the accurate engine (the models' own ``stride``).

* fixed points within 1e-8 and eigenvalues within 1e-6 of the accurate engine's, for actuated-SLIP,
  Trunk-SLIP (c), (d), combined, biped.yaml and biped_transition.yaml: the replica scheme
  (``exact=True``) with the project's Jacobian step 1e-6; the default RK8 scheme of the one-leg models
  with fixed points at step 1e-6 and eigenvalues from Jacobians with step 1e-5 (at 1e-6 the accurate
  engine's own eigenvalues carry up to ~2e-6 of noise from its 1e-12 event-time tolerance, see
  ``test_the_accurate_engines_eigenvalue_noise``); the biped's RK8 within 1e-8 and 1e-5 (its accurate
  engine's own step error);
* the same fall / no-fall outcome on initial sections within +-1e-6 (BAND, in the perturbed
  component's units) of fall boundaries located by bisection with the accurate engine;
* ``iterate`` equals a Python loop over ``stride``; the pieces the replica must reproduce bit for bit
  (CPython's hypot, numpy's solve at the biped's impact, the models' own functions compiled); the
  interface;
* the on-disk cache is stamped with every source the kernels compile: an edit to a model recompiles.

First run in a fresh checkout: numba compiles the kernels (~1 min); later runs load the cache.
"""

from __future__ import annotations

import inspect
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from slip_sim.analysis.return_map import FixedPoint, find_fixed_point, jacobian
from slip_sim.closed_loop import registry
from slip_sim.fast import FastEngine, IterateResult, fast_engine_for
from slip_sim.models.common import StrideResult
from slip_sim.models.hybrid import ControlMode, IntegratorSettings

from support import ROOT, build, fixed_point

ONE_LEG = ("actuated_slip.yaml", "trunk_slip_case_c.yaml", "trunk_slip_case_d.yaml", "trunk_slip_case_combined.yaml")
BIPEDS = ("biped.yaml", "biped_transition.yaml")
BAND = 1e-6
NEIGHBOURHOOD = np.array([0.05, 0.035, 0.018, 0.018])  # chapter 4: v, delta, alpha, alpha_dot


def engine(name: str, exact: bool = False) -> tuple[Any, FastEngine]:
    _, sim = build(name)
    fast = fast_engine_for(sim, exact=exact)
    assert fast is not None
    return sim, fast


def eigenvalue_gap(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(np.sort_complex(a) - np.sort_complex(b))))


def fast_fixed_point(name: str, exact: bool) -> tuple[FixedPoint, FixedPoint, Any, FastEngine]:
    sim, accurate = fixed_point(name)
    _, fast = engine(name, exact)
    config, _ = build(name)
    return accurate, find_fixed_point(fast.stride, registry.to_internal(sim, config.guess)), sim, fast


# ------------------------------------------------------------------------------------------------
# fixed points and eigenvalues
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "name", [*ONE_LEG, "biped.yaml", pytest.param("biped_transition.yaml", marks=pytest.mark.slow)]
)
def test_replica_fixed_point_and_eigenvalues(name: str) -> None:
    accurate, fast, _, engine_ = fast_fixed_point(name, exact=True)
    assert getattr(engine_, "scheme", "") == "replica"
    assert np.max(np.abs(fast.section - accurate.section)) < 1e-8
    assert eigenvalue_gap(fast.eigenvalues, accurate.eigenvalues) < 1e-6
    # in fact the same numbers to the last bit (the same arithmetic)
    assert np.array_equal(fast.section, accurate.section)
    assert np.array_equal(fast.jacobian, accurate.jacobian)


@pytest.mark.parametrize("name", ONE_LEG)
def test_rk8_fixed_point_and_eigenvalues(name: str) -> None:
    accurate, fast, sim, engine_ = fast_fixed_point(name, exact=False)
    assert getattr(engine_, "scheme", "") == "rk8"
    assert np.max(np.abs(fast.section - accurate.section)) < 1e-8
    eig_accurate = np.linalg.eigvals(jacobian(sim.stride, accurate.section, 1e-5))
    eig_fast = np.linalg.eigvals(jacobian(engine_.stride, fast.section, 1e-5))
    assert eigenvalue_gap(eig_fast, eig_accurate) < 1e-6
    # and with the project's step, within the accurate engine's own noise (below)
    assert eigenvalue_gap(fast.eigenvalues, accurate.eigenvalues) < 3e-6


def test_the_accurate_engines_eigenvalue_noise() -> None:
    """Why the RK8 eigenvalues are compared at a Jacobian step of 1e-5: the accurate engine locates
    events to 1e-12 (Brent), so its map carries ~1e-12 of non-smooth noise, which a central difference
    with step 1e-6 turns into ~1e-6 in the eigenvalues. Its own eigenvalues at steps 1e-6 and 1e-5
    differ by about that much; the RK8 scheme (events to 1e-15) is smooth: its two agree to ~1e-8."""
    sim, accurate = fixed_point("trunk_slip_case_d.yaml")
    _, fast = engine("trunk_slip_case_d.yaml")
    eig_5 = np.linalg.eigvals(jacobian(sim.stride, accurate.section, 1e-5))
    noise = eigenvalue_gap(accurate.eigenvalues, eig_5)
    assert 3e-7 < noise < 3e-6
    fast_fp = find_fixed_point(fast.stride, accurate.section)
    smooth = eigenvalue_gap(fast_fp.eigenvalues, np.linalg.eigvals(jacobian(fast.stride, fast_fp.section, 1e-5)))
    assert smooth < 1e-7


# ------------------------------------------------------------------------------------------------
# fall / no-fall near fall boundaries
# ------------------------------------------------------------------------------------------------


def fell_within(stride: Any, x: np.ndarray, strides: int) -> int:
    """Stride index (from 1) of the fall within ``strides`` strides, 0 if none."""
    for k in range(1, strides + 1):
        result: StrideResult = stride(x)
        if result.fell:
            return k
        x = result.section
    return 0


# (config, section component, perturbation bracket [a, b] with the outcome changing inside,
#  strides watched): found by a scan of the fast engine; the falls happen in the first stride or two
BOUNDARIES = (
    ("actuated_slip.yaml", 0, (-0.070, -0.060), 2),  # speed: too slow
    ("actuated_slip.yaml", 1, (0.055, 0.060), 2),  # velocity angle: too steep
    ("trunk_slip_case_d.yaml", 0, (1.230, 1.240), 2),  # speed: too fast
    pytest.param("trunk_slip_case_d.yaml", 1, (-0.745, -0.740), 2, marks=pytest.mark.slow),  # too shallow
    ("biped.yaml", 0, (0.690, 0.700), 2),  # speed: too fast
    ("biped.yaml", 2, (-0.040, -0.035), 2),  # left leg angle at touchdown
)


@pytest.mark.parametrize(("name", "component", "bracket", "strides"), BOUNDARIES)
def test_same_fall_outcome_near_a_fall_boundary(
    name: str, component: int, bracket: tuple[float, float], strides: int
) -> None:
    """The boundary s* of "falls within `strides` strides" along one section component, by bisection
    with the accurate engine (from the fast engine's estimate, to 1e-8); then initial sections at
    s* +- BAND * (1, 3, 10): the fast engine (both schemes) falls exactly where the accurate one does,
    at the same stride."""
    sim, accurate = fixed_point(name)
    _, fast = engine(name)
    _, replica = engine(name, exact=True)
    center = accurate.section

    def section(s: float) -> np.ndarray:
        x = center.copy()
        x[component] += s
        return x

    def bisect(stride: Any, lo: float, hi: float, width: float) -> float:
        f_lo = fell_within(stride, section(lo), strides) > 0
        assert f_lo != (fell_within(stride, section(hi), strides) > 0), "no boundary in the bracket"
        while hi - lo > width:
            mid = 0.5 * (lo + hi)
            if (fell_within(stride, section(mid), strides) > 0) == f_lo:
                lo = mid
            else:
                hi = mid
        return 0.5 * (lo + hi)

    s_fast = bisect(fast.stride, *bracket, 1e-12)
    s_accurate = bisect(sim.stride, s_fast - 1e-5, s_fast + 1e-5, 1e-8)
    assert abs(s_fast - s_accurate) < BAND / 10
    for offset in BAND * np.array([-10.0, -3.0, -1.0, 1.0, 3.0, 10.0]):
        x = section(s_accurate + offset)
        expected = fell_within(sim.stride, x, strides)
        assert fell_within(fast.stride, x, strides) == expected, (offset, expected)
        assert fell_within(replica.stride, x, strides) == expected, (offset, expected)


# ------------------------------------------------------------------------------------------------
# iterate
# ------------------------------------------------------------------------------------------------


def python_iterate(stride: Any, sections: np.ndarray, max_strides: int, center: np.ndarray | None,
                   radius: np.ndarray | None) -> IterateResult:
    n = sections.shape[1]
    returned_at = np.zeros(len(sections), dtype=np.int64)
    fell_at = np.full(len(sections), -1, dtype=np.int64)
    final = np.empty_like(sections)
    for i, x in enumerate(sections):
        for k in range(1, max_strides + 1):
            result = stride(x)
            if result.fell:
                returned_at[i], fell_at[i], x = -1, k, np.full(n, np.nan)
                break
            x = result.section
            if center is not None and radius is not None and np.all(np.abs(x - center) < radius):
                returned_at[i] = k
                break
        final[i] = x
    return IterateResult(returned_at, fell_at, final)


def perturbed(center: np.ndarray, scale: np.ndarray, count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.asarray(center + scale * rng.uniform(-1.0, 1.0, size=(count, len(center))), dtype=float)


ITERATE_CASES = (
    ("actuated_slip.yaml", np.array([0.08, 0.06]), np.array([0.01, 0.01]), 24, 60),
    ("trunk_slip_case_d.yaml", np.array([0.9, 0.3, 0.4, 0.8]), NEIGHBOURHOOD, 24, 300),
    pytest.param("biped_transition.yaml", np.array([0.4, 0.1, 0.05, 0.05, 0.5, 0.1, 0.5, 0.02]),
                 np.array([0.05, 0.035, 0.035, 0.035, 0.1, 0.018, 0.018, 0.035]), 4, 20, marks=pytest.mark.slow),
)


@pytest.mark.parametrize(("name", "scale", "radius", "count", "max_strides"), ITERATE_CASES)
@pytest.mark.parametrize("exact", [False, True])
def test_iterate_equals_a_loop_over_stride(
    name: str, scale: np.ndarray, radius: np.ndarray, count: int, max_strides: int, exact: bool
) -> None:
    _, accurate = fixed_point(name)
    _, fast = engine(name, exact)
    if exact and not name.startswith("biped"):
        count, max_strides = 6, min(max_strides, 40)  # the replica is 10x slower
    sections = perturbed(accurate.section, scale, count, seed=7)
    got = fast.iterate(sections, max_strides, accurate.section, radius)
    want = python_iterate(fast.stride, sections, max_strides, accurate.section, radius)
    np.testing.assert_array_equal(got.returned_at, want.returned_at)
    np.testing.assert_array_equal(got.fell_at, want.fell_at)
    np.testing.assert_array_equal(got.final, want.final)
    if not exact and not name.startswith("biped"):
        # the sample has both outcomes (else the comparison would say little)
        assert np.any(got.returned_at > 0) and np.any(got.fell_at > 0)
    # without a center: max_strides strides (or a fall), never "returned"
    got = fast.iterate(sections[:3], 3)
    want = python_iterate(fast.stride, sections[:3], 3, None, None)
    assert np.all(got.returned_at <= 0)
    np.testing.assert_array_equal(got.fell_at, want.fell_at)
    np.testing.assert_array_equal(got.final, want.final)


@pytest.mark.parametrize("name", ["actuated_slip.yaml", "trunk_slip_case_d.yaml", "biped_transition.yaml"])
def test_replica_iterate_equals_the_accurate_engine(name: str) -> None:
    sim, accurate = fixed_point(name)
    _, replica = engine(name, exact=True)
    sections = perturbed(accurate.section, 0.02 * np.maximum(np.abs(accurate.section), 0.1), 2, seed=3)
    got = replica.iterate(sections, 3)
    want = python_iterate(sim.stride, sections, 3, None, None)
    np.testing.assert_array_equal(got.final, want.final)


# ------------------------------------------------------------------------------------------------
# what the replica must reproduce bit for bit; the interface
# ------------------------------------------------------------------------------------------------


def test_cpython_hypot_bit_for_bit() -> None:
    from numba import njit

    from slip_sim.fast.kernels import _py_hypot

    call = njit(lambda a, b: _py_hypot(a, b))
    rng = np.random.default_rng(0)
    values = rng.uniform(-5.0, 5.0, size=(20000, 2)) * 10.0 ** rng.uniform(-3.0, 1.0, size=(20000, 2))
    assert all(call(a, b) == math.hypot(a, b) for a, b in values)
    assert call(0.0, 0.0) == 0.0 and math.isinf(call(math.inf, 1.0)) and math.isnan(call(math.nan, 1.0))


def test_biped_impact_bit_for_bit() -> None:
    """The fast impact calls the same LAPACK solve and BLAS dots as biped.impact (numba binds scipy's
    OpenBLAS, numpy its own); they agree to the last bit on this machine. If this fails elsewhere,
    the biped's replica Jacobians differ from the accurate engine's by ~1e-5 (the accurate engine's
    event noise, no longer reproduced), though its fixed points still agree to ~1e-11."""
    from numba import njit

    from slip_sim.fast.kernels import LEFT, RIGHT, _biped_impact
    from slip_sim.models import biped as bm

    _, sim = build("biped.yaml")
    fast = fast_engine_for(sim)
    assert fast is not None
    params = fast.params  # type: ignore[attr-defined]
    impact = njit(lambda y, leg, foot, foot_y, p: _biped_impact(
        (y[0], y[1], y[2], y[3], y[4], y[5], y[6], y[7], y[8], y[9], y[10], y[11]), leg, foot, foot_y, p))
    rng = np.random.default_rng(1)
    for k in range(300):
        y = np.concatenate([[0.1, 0.85, 0.2, 1.9, 1.7], rng.normal(size=5), [0.0, 0.0]])
        y[:5] += 0.05 * rng.normal(size=5)
        leg = "left" if k % 2 else "right"
        foot = float(y[0] - 0.9 * math.cos(y[bm.LEG_INDEX[leg]]))
        foot_y = 0.0 if k % 3 else float(y[1] - 0.9 * math.sin(y[bm.LEG_INDEX[leg]]))  # flat, or on a step
        want = bm.impact(y, leg, sim.params.constants(), foot, foot_y)
        got = np.array(impact(y, LEFT if leg == "left" else RIGHT, foot, foot_y, params))[:10]
        np.testing.assert_array_equal(got, want)


@pytest.mark.slow
def test_the_compiled_model_functions_are_the_python_ones_bit_for_bit() -> None:
    """The kernels compile the models' and laws' own scalar functions: on 20,000 random flight and
    stance states each, compiled and interpreted give the same numbers to the last bit (the replica's
    norm is CPython's hypot)."""
    from numba import njit

    from slip_control.laws import biped as bl
    from slip_sim.fast import kernels as kn
    from slip_sim.models import actuated_slip as am
    from slip_sim.models import biped as bm
    from slip_sim.models import trunk_slip as tm
    from slip_sim.models.trunk_slip import TrunkSlipParameters

    rng = np.random.default_rng(2)
    count = 20000
    p = bm.BipedParameters().constants()
    gains = (-400.0, -100.0, 280.0, 30.0, 12.0, 7.0, True)

    @njit
    def biped_rhs(stance: int, y: tuple[float, ...], refs: tuple[float, float, float], foot_x: float,
                  foot_y: float) -> Any:
        u_l, u_r = bl.hip_torques(stance, bm.observation(y), refs, gains)
        return bm.derivatives(y, u_l, u_r, stance, foot_x, foot_y, p)

    trunk = TrunkSlipParameters()
    tp, r0 = trunk.constants(), trunk.hip_to_com
    trunk_rhs = njit(lambda y, torque, foot_x, foot_y: tm.stance_derivatives(
        y, torque, tm.leg_geometry(y, foot_x, foot_y, r0, kn._py_hypot), tp))
    actuated_rhs = njit(lambda y, torque, foot_x, foot_y: am.stance_derivatives(
        y, torque, foot_x, foot_y, 11.2, 4.0, kn._py_hypot))
    for k in range(count):
        stance = (0, bm.LEFT, bm.RIGHT)[k % 3]
        q = (rng.uniform(-0.2, 0.2), rng.uniform(0.6, 0.9), rng.uniform(-0.4, 0.4), rng.uniform(1.5, 2.2),
             rng.uniform(1.2, 1.9))
        y = (*q, *rng.uniform(-4.0, 4.0, 5).tolist(), 0.0, 0.0)
        refs = (rng.uniform(-0.4, 0.0), rng.uniform(1.8, 2.1), rng.uniform(3.0, 4.0))
        foot_x = rng.uniform(-0.3, 0.3)
        foot_y = 0.0 if k % 2 else rng.uniform(-0.1, 0.1)  # flat ground, and a foot on a step
        u_l, u_r = bl.hip_torques(stance, bm.observation(y), refs, gains)
        assert biped_rhs(stance, y, refs, foot_x, foot_y) == bm.derivatives(y, u_l, u_r, stance, foot_x, foot_y, p)
        z = (*rng.uniform(-0.3, 0.3, 1).tolist(), rng.uniform(0.7, 1.1), *rng.uniform(-0.5, 0.5, 1).tolist(),
             *rng.uniform(-3.0, 3.0, 3).tolist(), 0.0)
        torque = rng.uniform(-50.0, 50.0)
        assert trunk_rhs(z, torque, foot_x, foot_y) == tm.stance_derivatives(
            z, torque, tm.leg_geometry(z, foot_x, foot_y, r0), tp)
        body = z[:4]
        assert actuated_rhs(body, 0.2 * torque, foot_x, foot_y) == am.stance_derivatives(
            body, 0.2 * torque, foot_x, foot_y, 11.2, 4.0)


@pytest.mark.parametrize("name", ["actuated_slip.yaml", "trunk_slip_case_combined.yaml", "biped_transition.yaml"])
def test_falls_are_reported_like_the_accurate_engine(name: str) -> None:
    sim, accurate = fixed_point(name)
    falls = 0
    v = accurate.section[0]
    for component, offset in ((0, -0.7 * v), (0, 0.3 * v), (1, -0.8), (1, 0.1), (2, -0.05)):
        x = accurate.section.copy()
        if component >= len(x):
            continue
        x[component] += offset
        want = sim.stride(x)
        if not want.fell:
            continue
        falls += 1
        for exact in (False, True):
            got = fast_engine_for(sim, exact=exact).stride(x)  # type: ignore[union-attr]
            assert got.fell and got.fall_reason == want.fall_reason
            assert np.all(np.isnan(got.section))
            assert abs(got.stride_time - want.stride_time) < 1e-6
    assert falls >= 2


def test_interface() -> None:
    for name in ONE_LEG + BIPEDS + ("trunk_slip_case_a.yaml", "biped_speed_regulator.yaml"):
        _, sim = build(name)
        fast = fast_engine_for(sim)
        assert fast is not None
        assert fast.section_names == tuple(sim.section_names)
        x = registry.to_internal(sim, build(name)[0].guess)
        got, want = fast.stride(x), sim.stride(x)
        assert not got.fell and got.events == []
        assert np.max(np.abs(got.section - want.section)) < 1e-8
        assert abs(got.stride_time - want.stride_time) < 1e-8
        assert abs(got.stride_length - want.stride_length) < 1e-8
        assert abs(got.hip_work - want.hip_work) < 1e-6
    # sampled control and unknown simulators have no fast engine
    config, sim = build("trunk_slip_case_d.yaml")
    sampled = registry.build(config, IntegratorSettings(step=2e-4, control_mode=ControlMode.SAMPLED))
    assert fast_engine_for(sampled) is None
    assert fast_engine_for(object()) is None
    with pytest.raises(ValueError, match="shape"):
        fast_engine_for(sim).stride(np.zeros(3))  # type: ignore[union-attr]


def test_parameters_are_an_array_one_compilation_serves_a_sweep() -> None:
    from slip_sim.fast import kernels

    before = len(kernels.trunk_stride_rk8.signatures)
    speeds = []
    for kp in (250.0, 300.0, 350.0):
        _, sim = build("trunk_slip_case_d.yaml", kp=kp)
        fast = fast_engine_for(sim)
        assert fast is not None
        speeds.append(fast.stride(fixed_point("trunk_slip_case_d.yaml")[1].section).section[0])
    assert len(set(speeds)) == 3
    assert len(kernels.trunk_stride_rk8.signatures) == max(before, 1)


def test_one_kernel_name_per_model_and_scheme() -> None:
    """What tools/compile_kernels.py compiles once each: every configuration of a model shares its
    scheme's kernel, the schemes and the models do not."""
    def names(config: str) -> tuple[str, ...]:
        _, sim = build(config)
        engines = (fast_engine_for(sim), fast_engine_for(sim, exact=True), fast_engine_for(sim, scheme="rk8"))
        return tuple(e.kernel_name for e in engines if e is not None)

    assert names("biped.yaml") == names("biped_speed_regulator.yaml") == ("biped_stride", "biped_stride",
                                                                        "biped_stride_rk8")
    assert names("trunk_slip_case_a.yaml") == names("trunk_slip_case_d.yaml")
    assert set(names("trunk_slip_case_d.yaml")) == {"trunk_stride", "trunk_stride_rk8"}
    assert set(names("actuated_slip.yaml")) == {"actuated_stride", "actuated_stride_rk8"}


# ------------------------------------------------------------------------------------------------
# the on-disk cache
# ------------------------------------------------------------------------------------------------


def test_the_cache_stamp_covers_every_source_the_kernels_compile(tmp_path: Path) -> None:
    """Every cached kernel carries one stamp, the hash of the kernels' file and of every file defining a
    function they compile (the models and laws): an edit to any of those files changes it."""
    from numba.core.dispatcher import Dispatcher

    from slip_sim.fast import cache
    from slip_sim.fast import kernels as kn

    sources = {os.path.realpath(path) for path in kn.SOURCES}
    assert os.path.realpath(kn.__file__) in sources
    assert {os.path.realpath(inspect.getfile(f)) for f in kn.COMPILED} <= sources
    for module in ("slip_sim/models/biped.py", "slip_sim/models/trunk_slip.py", "slip_sim/models/actuated_slip.py",
                   "slip_control/laws/biped.py", "slip_control/laws/trunk_slip.py"):
        assert os.path.realpath(ROOT / module) in sources
    copies = []
    for i, path in enumerate(kn.SOURCES):
        copies.append(tmp_path / f"{i}_{Path(path).name}")
        copies[-1].write_bytes(Path(path).read_bytes())
    assert cache.source_hash(copies) == kn.SOURCE_HASH
    for copy in copies:
        original = copy.read_bytes()
        copy.write_bytes(original.replace(b"return", b"return  ", 1))
        assert cache.source_hash(copies) != kn.SOURCE_HASH, copy.name
        copy.write_bytes(original)
    kernels = [f for f in vars(kn).values() if isinstance(f, Dispatcher) and f.py_func.__module__ == kn.__name__]
    assert len(kernels) > 30
    assert all(cache.cache_stamp(f) == kn.SOURCE_HASH for f in kernels)


def test_the_bag_analysis_says_before_the_fast_engine_compiles(monkeypatch: pytest.MonkeyPatch) -> None:
    """model_stability notes the compilation through its progress reporter before the first stride, only
    when the engine will compile (the cached replica here: silent); Progress writes the note as a line."""
    import io

    from slip_sim.analysis import engines
    from slip_sim.bags import report
    from slip_sim.config import load_config
    from slip_sim.progress import Progress

    config = load_config(ROOT / "config" / "biped.yaml")
    sim = registry.build(config)
    assert engines.exact_engine(sim).compiles_first_stride is False  # ./test.sh compiled every kernel
    stream = io.StringIO()
    progress = Progress("slip-bag: reading", 0, stream=stream, in_place=False, prefix="slip-bag: ")
    first = report.model_stability((config, sim), progress=progress)
    assert stream.getvalue() == ""

    class Compiling(engines.FastAdapter):
        compiles_first_stride = True  # type: ignore[assignment]

    monkeypatch.setattr(report, "exact_engine", lambda s: Compiling(engines.exact_engine(s).fast))  # type: ignore[attr-defined]
    again = report.model_stability((config, sim), progress=progress)
    assert stream.getvalue() == "slip-bag: compiling the biped's fast engine, once (numba; ~30 s of CPU, cached for " \
                                "later runs)\n"
    assert again["max_abs_eigenvalue"] == first["max_abs_eigenvalue"]


@pytest.mark.slow
def test_the_biped_rk8_scheme_finds_the_accurate_fixed_point() -> None:
    """The biped's RK8 scheme (opt-in), at ~12 ms in stance and flight: the fixed point within 1e-8 of the
    accurate engine's (measured 6.2e-9, the accurate engine's own step error), its eigenvalue moduli
    within 1e-5 of them (measured 2.9e-6; 3e-8 from a 1 ms RK8 reference). Its speed: bench/biped_rk8.py."""
    from slip_sim.fast.jit_engines import BipedEngine

    config, sim = build("biped.yaml")
    guess = registry.to_internal(sim, config.guess)
    replica = fast_engine_for(sim, exact=True)
    rk8 = BipedEngine(sim, "rk8")
    assert replica is not None
    accurate = find_fixed_point(replica.stride, guess)
    fast = find_fixed_point(rk8.stride, guess)
    assert np.max(np.abs(fast.section - accurate.section)) < 1e-8
    assert np.max(np.abs(np.sort(np.abs(fast.eigenvalues)) - np.sort(np.abs(accurate.eigenvalues)))) < 1e-5
    assert rk8.scheme == "rk8" and rk8.params[0] > 1e-2  # a step over ten times the replica's
