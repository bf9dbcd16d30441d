"""A biped run from sensors next to the same run from the truth (``slip-analyze sensed``): the strides
with their true and estimated mean speeds, whether and where it fell, and the estimator's error per
observed quantity, and the observation against the truth over the last stride (``--figure``); the
robustness of a configuration under a sensing level (``--robustness``): recovery after a speed drop
and the largest survivable drop, from sensors and from the truth; and the stride map's max |eig| with
the estimator in the loop (:func:`loop_eigenvalues`): the empirical return map of a perturbed lockstep
run from sensors next to the same from the truth and the model's (docs/sensing.md)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from slip_control.estimation import BipedEstimatorParameters
from slip_control.laws.biped import LayeredController
from slip_sim.analysis.empirical import NEIGHBOURHOOD
from slip_sim.analysis.engines import exact_engine
from slip_sim.analysis.return_map import FixedPointError, find_fixed_point
from slip_sim.bags.analysis import MAP_NAMES, PERTURBED, SectionSeries, model_series, stability
from slip_sim.closed_loop import registry
from slip_sim.closed_loop.offline import run_layered, run_sensed
from slip_sim.config import ConfigError, ModelConfig
from slip_sim.runtime.sensors import BipedSensorParameters
from slip_sim.runtime.ticks import RunResult
from slip_sim.shared.signals import BipedObservation

#: the section components of the ch. 4 neighbourhood test: index in the biped's section -> half-width
#: (a tick-sampled run jitters by up to ~1.1 of these half-widths unperturbed, so the tests use BAND x it)
NEIGHBOURHOOD_INDEX = {0: NEIGHBOURHOOD["speed"], 1: NEIGHBOURHOOD["velocity_angle"], 5: NEIGHBOURHOOD["trunk_angle"],
                       6: NEIGHBOURHOOD["trunk_rate"]}
BAND = 2.0

#: the observation's quantities, and whether each is an angle (reported in degrees)
OBSERVED = (("alpha", True), ("alpha_dot", True), ("phi_l", True), ("phi_l_dot", True), ("phi_r", True),
            ("phi_r_dot", True), ("x_dot", False))


@dataclass(frozen=True)
class SensedStride:
    index: int
    time: float  # s, the true section time
    mean_speed: float  # m/s, true
    estimated_mean_speed: float  # m/s, what the stride layer was told


@dataclass(frozen=True)
class ObservationTrace:
    """The estimator's observation next to the truth's, tick by tick over a stretch of a run (radians,
    rad/s, m/s; the names of :data:`OBSERVED`)."""

    time: np.ndarray  # s, the tick times
    true_stance: tuple[str | None, ...]  # "left", "right" or None (flight), per tick
    estimated_stance: tuple[str | None, ...]
    estimated: dict[str, np.ndarray]
    true: dict[str, np.ndarray]


def observation_trace(observations: Sequence[tuple[int, BipedObservation, BipedObservation]], period: float,
                      first_tick: int = 0, last_tick: int | None = None) -> ObservationTrace:
    """The ticks ``first_tick`` to ``last_tick`` (inclusive; None: to the end) of a run's
    ``observations`` (:attr:`slip_sim.closed_loop.offline.SensedRun.observations`: (tick, estimated, true))."""
    rows = [o for o in observations if o[0] >= first_tick and (last_tick is None or o[0] <= last_tick)]
    return ObservationTrace(
        np.array([tick * period for tick, _, _ in rows]), tuple(true.stance_leg for _, _, true in rows),
        tuple(est.stance_leg for _, est, _ in rows),
        {name: np.array([getattr(est, name) for _, est, _ in rows]) for name, _ in OBSERVED},
        {name: np.array([getattr(true, name) for _, _, true in rows]) for name, _ in OBSERVED})


@dataclass(frozen=True)
class SensedOutcome:
    source: str
    period: float
    strides: list[SensedStride]
    fallen: str  # '' if it ran every stride
    truth_strides: int  # strides of the same run from the truth
    truth_fallen: str
    truth_final_speed: float
    #: RMS and largest |estimate - truth| per observed quantity over every tick (deg, deg/s; m/s for x_dot)
    errors: dict[str, tuple[float, float]]
    stance_mismatch_ticks: int  # ticks where the estimated stance leg was not the true one
    ticks: int
    #: the last stride from sensors (from the section before it to its own), tick by tick
    last_stride: ObservationTrace | None = None


def sensed_run(config: ModelConfig, strides: int, perturbations: dict[int, tuple[float, float, float]] | None = None,
               period: float = 1e-3) -> SensedOutcome:
    """Run ``strides`` strides of a biped configuration with a ``sensors`` section from sensors, and from
    the truth; ``perturbations`` as in :func:`slip_sim.closed_loop.offline.run_layered` (m/s, rad, rad/s)."""
    if config.model != "biped" or config.sensors is None:
        raise ConfigError(f"{config.source}: needs a biped configuration with a 'sensors' section "
                          "(e.g. config/biped_sensed.yaml)")
    sim = registry.build(config)
    section = registry.to_internal(sim, config.guess)
    run = run_sensed(sim, config.control.controller(), section, period, strides, config.sensors, config.estimator,
                     perturbations, keep_observations=True)
    truth = _run(config, strides, perturbations, False, period)
    estimated = [e.mean_speed for e in run.estimated_events if e.kind == "stride"]
    rows = [SensedStride(e.stride_index, e.time, e.mean_speed, estimated[i] if i < len(estimated) else math.nan)
            for i, e in enumerate(run.result.strides)]
    errors: dict[str, tuple[float, float]] = {}
    for name, angle in OBSERVED:
        diff = np.array([getattr(est, name) - getattr(true, name) for _, est, true in run.observations])
        scale = 180.0 / math.pi if angle else 1.0
        errors[name] = (float(np.sqrt(np.mean(diff**2))) * scale if len(diff) else math.nan,
                        float(np.max(np.abs(diff))) * scale if len(diff) else math.nan)
    mismatch = sum(1 for _, est, true in run.observations if est.stance_leg != true.stance_leg)
    final = truth.strides[-1].mean_speed if truth.strides else math.nan
    sections = [e.time for e in run.result.strides]
    start = math.ceil(sections[-2] / period - 1e-9) if len(sections) > 1 else 0
    stop = math.ceil(sections[-1] / period - 1e-9) if sections else None
    trace = observation_trace(run.observations, period, start, stop)
    return SensedOutcome(config.source, period, rows, run.result.fallen, len(truth.strides), truth.fallen, final,
                         errors, mismatch, len(run.observations), trace)


def _run(config: ModelConfig, strides: int, perturbations: dict[int, tuple[float, float, float]] | None,
         sensed: bool, period: float) -> RunResult:
    sim = registry.build(config)
    section = registry.to_internal(sim, config.guess)
    if sensed:
        return run_sensed(sim, config.control.controller(), section, period, strides, config.sensors,
                          config.estimator, perturbations).result
    return run_layered(sim, config.control.controller(), section, period, strides, perturbations)


def steady_section(config: ModelConfig, sensed: bool, strides: int, period: float = 1e-3) -> np.ndarray | None:
    """The last section of the unperturbed run (None if it falls): the centre of the recovery test."""
    reference = _run(config, strides, None, sensed, period)
    return None if reference.fallen else reference.sections[-1]


def recovery_strides(config: ModelConfig, d_speed: float, sensed: bool, at: int = 5, horizon: int = 40,
                     period: float = 1e-3, center: np.ndarray | None = None) -> int | None:
    """Strides after a ``d_speed`` (m/s) perturbation at the section ending stride ``at`` until every later
    section stays within ``BAND`` x the ch. 4 neighbourhood of the unperturbed run's last section
    (``center``, computed if not given); None when it falls or does not get back within ``horizon`` strides."""
    if center is None:
        center = steady_section(config, sensed, at + horizon, period)
    run = _run(config, at + horizon, {at: (d_speed, 0.0, 0.0)}, sensed, period)
    if run.fallen or center is None:
        return None
    return strides_to_recover(run.sections[at:], center)


def strides_to_recover(sections: np.ndarray, center: np.ndarray) -> int | None:
    """The strides until every later one of ``sections`` (from a perturbed section on) stays within
    ``BAND`` x the ch. 4 neighbourhood of ``center``; None when the last one is not back yet."""
    inside = [all(abs(s[i] - center[i]) < BAND * w for i, w in NEIGHBOURHOOD_INDEX.items()) for s in sections]
    for k in range(len(inside)):
        if all(inside[k:]):
            return k if k < len(inside) - 1 else None
    return None


def largest_drop(config: ModelConfig, sensed: bool, high: float = 1.5, resolution: float = 0.02, at: int = 5,
                 horizon: int = 40, period: float = 1e-3) -> float:
    """The largest speed drop (m/s, at the section ending stride ``at``) it recovers from (bisection to
    ``resolution``; 0 if it does not recover from the smallest)."""
    center = steady_section(config, sensed, at + horizon, period)
    if center is None or recovery_strides(config, -resolution, sensed, at, horizon, period, center) is None:
        return 0.0
    low, top = resolution, high
    while top - low > resolution:
        middle = 0.5 * (low + top)
        if recovery_strides(config, -middle, sensed, at, horizon, period, center) is None:
            top = middle
        else:
            low = middle
    return low


@dataclass(frozen=True)
class RobustnessRow:
    config: str
    truth_recovery: int | None  # strides after -0.2 m/s, from the truth
    sensed_recovery: int | None  # the same from sensors
    truth_drop: float  # the largest survivable speed drop, m/s
    sensed_drop: float


def robustness(config: ModelConfig, d_speed: float = -0.2, horizon: int = 40) -> RobustnessRow:
    """Recovery after ``d_speed`` and the largest survivable drop, from the truth and from sensors."""
    if config.model != "biped" or config.sensors is None:
        raise ConfigError(f"{config.source}: needs a biped configuration with a 'sensors' section")
    return RobustnessRow(config.source, recovery_strides(config, d_speed, False, horizon=horizon),
                         recovery_strides(config, d_speed, True, horizon=horizon),
                         largest_drop(config, False, horizon=horizon), largest_drop(config, True, horizon=horizon))


#: the sign patterns of a perturbation series (speed, trunk angle, trunk rate), as ``slip-bringup
#: --perturb-count`` applies them: perturbation i gets SERIES_SIGNS[i % 4]
SERIES_SIGNS = ((1, 1, 1), (-1, 1, -1), (1, -1, -1), (-1, -1, 1))
#: the size of each perturbation of :func:`excitation` (m/s, rad, rad/s): half of docs/bags.md's
#: (0.06 m/s, 1 deg, 6 deg/s), so that a perturbed section stays inside the fit's 6 x ch. 4 neighbourhood
#: (a 6 deg/s trunk-rate push sits at its edge, 6 x 1.03 deg/s, and the fit would drop those pairs)
EXCITATION = (0.03, math.radians(0.5), math.radians(3.0))


def excitation(strides: int, every: int = 5, first: int = 5,
               size: tuple[float, float, float] = EXCITATION) -> dict[int, tuple[float, float, float]]:
    """A perturbation series for an empirical return map: ``size`` with the signs of :data:`SERIES_SIGNS`
    in turn at the sections ending strides ``first``, ``first + every``, ... below ``strides``."""
    if every < 1 or first < 1:
        raise ValueError(f"every={every}, first={first}: both must be >= 1")
    pushes: dict[int, tuple[float, float, float]] = {}
    for i, k in enumerate(range(first, strides, every)):
        signs = SERIES_SIGNS[i % 4]
        pushes[k] = (signs[0] * size[0], signs[1] * size[1], signs[2] * size[2])
    return pushes


@dataclass
class RecordingController(LayeredController):
    """The layered controller, noting the references after each stride update: the controller state the
    stride map carries (the landing angle set at the last liftoff, the desired speed of the next stride)."""

    after_stride: list[tuple[float, float]] = field(default_factory=list)

    @classmethod
    def of(cls, base: LayeredController) -> RecordingController:
        """``base``'s layers, recording."""
        return cls(base.real_time, base.references, base.transition, base.speed)

    def on_stride(self, mean_speed: float) -> None:
        super().on_stride(mean_speed)
        self.after_stride.append((self.references.landing_angle, self.references.desired_speed))


def section_series_of_run(config: ModelConfig, strides: int, perturbations: Mapping[int, tuple[float, float, float]],
                          sensors: BipedSensorParameters | None = None,
                          estimator: BipedEstimatorParameters | None = None,
                          period: float = 1e-3) -> tuple[SectionSeries, str]:
    """The sections of a lockstep run in the coordinates of a bag's return map
    (:data:`slip_sim.bags.analysis.MAP_NAMES`: the 7 physical section entries, the landing angle
    reference and the desired speed after the stride's update), with the perturbations applied.

    From the truth (:func:`run_layered`) when ``sensors`` is None, else from sensors through the estimator
    (:func:`run_sensed`; ``estimator`` defaults to the ideal one); the controller state is what the
    layers were told, so from sensors it follows the estimated speeds. Returns the series (up to the
    fall, if it falls) and the fall reason ('' if none)."""
    sim = registry.build(config)
    section = registry.to_internal(sim, config.guess)
    controller = RecordingController.of(config.control.controller())
    if sensors is None:
        result = run_layered(sim, controller, section, period, strides, perturbations)
    else:
        result = run_sensed(sim, controller, section, period, strides, sensors,
                            estimator if estimator is not None else BipedEstimatorParameters(), perturbations).result
    return section_series(result, controller), result.fallen


def section_series(result: RunResult, controller: RecordingController) -> SectionSeries:
    """A run's sections in the coordinates of a bag's return map, with the references ``controller``
    noted after each stride and the perturbations the plant applied (:func:`section_series_of_run`)."""
    events = result.strides[:len(controller.after_stride)]  # from sensors the last section is not yet detected
    rows = np.array([[*e.section[:7], *controller.after_stride[i]] for i, e in enumerate(events)], dtype=float)
    pushed = np.zeros((len(events), len(MAP_NAMES)))
    for i, e in enumerate(events):
        for value, index in zip(e.perturbation, PERTURBED.values(), strict=True):
            pushed[i, index] = value
    times = np.array([e.time for e in events])
    return SectionSeries(times, rows.reshape(len(events), len(MAP_NAMES)), pushed)


@dataclass(frozen=True)
class MapFit:
    """max |eig| of the empirical return map fitted to a run's sections (the fit of ``slip-bag analyze``,
    :func:`slip_sim.bags.analysis.stability`)."""

    max_abs_eigenvalue: float  # nan when the fit failed (``problems`` says why)
    std: float  # its bootstrap standard deviation over stride pairs
    pairs: int  # stride pairs used
    sections: int  # sections of the run
    fallen: str  # '' if it ran every stride
    problems: tuple[str, ...] = ()


@dataclass(frozen=True)
class LoopEigenvalues:
    """The stride map's max |eig| of one configuration with the estimator in the loop, next to the truth."""

    config: str
    strides: int
    perturbations: int
    model: float | None  # the linearisation of the continuous-control stride map at its fixed point
    model_fit: MapFit | None  # the continuous-control model under the same perturbations, the same fit
    truth: MapFit  # the lockstep run from the truth (run_layered)
    sensed: tuple[MapFit, ...]  # the same run from each of the sensing levels asked for (run_sensed)


def fit_map(series: SectionSeries, fallen: str, bootstrap: int) -> MapFit:
    """max |eig| of the empirical return map of ``series`` (the fit of ``slip-bag analyze``)."""
    found = stability(series, bootstrap=bootstrap)
    fit = found.return_map
    if fit is None:
        return MapFit(math.nan, math.nan, 0, len(series.sections), fallen, tuple(found.problems))
    return MapFit(fit.max_abs_eigenvalue, fit.max_abs_eigenvalue_std, fit.pairs, len(series.sections), fallen,
                  tuple(found.problems))


def loop_eigenvalues(config: ModelConfig,
                     sensing: Sequence[tuple[BipedSensorParameters, BipedEstimatorParameters]],
                     strides: int = 600, every: int = 5, size: tuple[float, float, float] = EXCITATION,
                     bootstrap: int = 400, model: bool = True, period: float = 1e-3) -> LoopEigenvalues:
    """max |eig| of a biped configuration's stride map with the state estimator in the loop.

    Each is an empirical return map (the fit of ``slip-bag analyze``) of a ``strides``-stride lockstep
    run with the perturbation series :func:`excitation` (``size`` every ``every`` strides): from the
    truth, and from each ``(sensors, estimator)`` of ``sensing`` with the same perturbations. With
    ``model``, also the continuous-control model's linearisation at its fixed point, and the same fit
    of the model's own stride map under the same perturbations: the bias of the fit itself (the layered
    maps are strongly non-normal, docs/bags.md).

    A fit and not a finite-difference Jacobian: at 1 kHz the stride map is piecewise smooth (a control
    switch moves by a whole tick when an event crosses one), so it has no exact fixed point, and its
    derivative between the jumps is not the map's average slope. White noise in ``sensors`` adds
    process noise to the fit; without it (biases, quantisation, latency and thresholds allowed) the
    runs are deterministic."""
    if config.model != "biped":
        raise ConfigError(f"{config.source}: needs a biped configuration")
    pushes = excitation(strides, every, size=size)
    truth_series, truth_fallen = section_series_of_run(config, strides, pushes, None, None, period)
    sensed = tuple(fit_map(*section_series_of_run(config, strides, pushes, sensors, estimator, period), bootstrap)
                   for sensors, estimator in sensing)
    linear: float | None = None
    replay: MapFit | None = None
    if model:
        sim = registry.build(config)
        engine = exact_engine(sim)  # the fast replica: the accurate engine's strides, ~100x faster
        try:
            fp = find_fixed_point(engine.stride, registry.to_internal(sim, config.guess))
        except FixedPointError:
            fp = None
        if fp is not None:
            linear = fp.max_abs_eigenvalue
            replay = fit_map(*model_series(sim, np.asarray(fp.section, dtype=float), truth_series, engine), bootstrap)
    return LoopEigenvalues(config.source, strides, len(pushes), linear, replay,
                           fit_map(truth_series, truth_fallen, bootstrap), sensed)


#: the strides over which :func:`settling` measures the spread of the stride mean speed (1-based, inclusive)
SETTLING_WINDOW = (61, 80)


@dataclass(frozen=True)
class SettlingRun:
    """One run of :func:`settling`: the true mean speed of every stride, and how far each estimated liftoff
    was from the true one (s; the estimator's instant, or the detection tick's time without sub-tick timing)."""

    label: str
    mean_speeds: np.ndarray  # m/s, per stride (true)
    liftoff_errors: np.ndarray  # s, estimated minus true liftoff instant, per liftoff (empty from the truth)
    fallen: str

    def spread(self, window: tuple[int, int] = SETTLING_WINDOW) -> float:
        """max - min of the stride mean speed over strides ``window`` (1-based, inclusive; nan if not run)."""
        first, last = window
        speeds = self.mean_speeds[first - 1:last]
        return float(np.ptp(speeds)) if len(speeds) == last - first + 1 else math.nan


def _settling_run(label: str, result: RunResult, estimated: Sequence[Any] = ()) -> SettlingRun:
    true = [e for e in result.events if e.kind == "liftoff"]
    found = [e for e in estimated if e.kind == "liftoff"]
    errors = np.array([f.time - t.time for t, f in zip(true, found, strict=False)])
    return SettlingRun(label, np.array([e.mean_speed for e in result.strides]), errors, result.fallen)


def settling(config: ModelConfig, strides: int = SETTLING_WINDOW[1], period: float = 1e-3) -> tuple[SettlingRun, ...]:
    """Does the sensed loop settle where the truth-fed one does? A biped configuration with a ``sensors``
    section run ``strides`` strides from the truth (:func:`run_layered`), from ideal sensors (no noise,
    bias or latency; the configuration's estimator, its contact thresholds included) with events at the
    detection tick and with sub-tick event timing, and from the configured sensors with sub-tick timing
    (docs/sensing.md, "Why the sensed loop did not settle")."""
    if config.model != "biped" or config.sensors is None:
        raise ConfigError(f"{config.source}: needs a biped configuration with a 'sensors' section")
    sim = registry.build(config)
    section = registry.to_internal(sim, config.guess)
    runs = [_settling_run("truth", run_layered(sim, config.control.controller(), section, period, strides))]
    for label, sensors, sub_tick in (("ideal sensors, events at the tick", BipedSensorParameters(), False),
                                     ("ideal sensors, sub-tick events", BipedSensorParameters(), True),
                                     ("configured sensors, sub-tick events", config.sensors, True)):
        run = run_sensed(sim, config.control.controller(), section, period, strides, sensors, config.estimator,
                         sub_tick=sub_tick)
        runs.append(_settling_run(label, run.result, run.estimated_events))
    return tuple(runs)
