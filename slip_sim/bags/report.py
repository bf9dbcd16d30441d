"""What ``slip-bag analyze`` reports about a recorded run, as a result (the command prints it).

:func:`analyze_bag` reads the run (:func:`slip_sim.bags.reader.read_run`), builds the per-stride table,
the steady state, the empirical return map with its eigenvalues and the recovery after each
perturbation (:mod:`slip_sim.bags.analysis`), and, when the bag stores a configuration that loads, the
model's fixed point and eigenvalues (:func:`model_stability`) for comparison. The JSON report's keys
are those of :attr:`BagAnalysis.report`.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from slip_sim.analysis.engines import exact_engine
from slip_sim.analysis.return_map import FixedPointError, find_fixed_point
from slip_sim.bags.analysis import (
    SectionSeries,
    Stability,
    StrideRecord,
    as_dicts,
    model_series,
    section_series,
    stability,
    stride_table,
)
from slip_sim.bags.estimation_error import bag_estimation_error
from slip_sim.bags.layouts import RunLayout
from slip_sim.bags.reader import RunMessages, read_run, stored_config, stored_model
from slip_sim.closed_loop import registry
from slip_sim.progress import NotedProgressSink

if TYPE_CHECKING:
    from slip_sim.config import ModelConfig

#: the longest bag whose perturbations are replayed on the model (a biped stride: ~0.25 ms on the fast
#: replica, ~30 ms on the accurate engine)
REPLAY_MAX_STRIDES = 1000


def model_stability(model: tuple[ModelConfig, Any], series: SectionSeries | None = None,
                    bootstrap: int = 400, progress: NotedProgressSink | None = None) -> dict[str, Any]:
    """The model's fixed point and eigenvalues, for comparison with the bag (``error`` if it has no fixed
    point). With ``series`` (the bag's), also the bag's estimator applied to the model under the bag's
    perturbations (``same_estimator``: max|eig| and the recovery after each perturbation; ``skipped``
    beyond :data:`REPLAY_MAX_STRIDES` strides). The model's strides are those of :func:`exact_engine`: the
    fast replica where the model has one (the accurate engine's numbers to the last bit), named in
    ``engine``. ``progress`` is told when that replica is about to be compiled (its first use after an
    install or an edit of the models)."""
    config, sim = model
    engine = exact_engine(sim)
    if progress is not None and engine.compiles_first_stride:
        progress.note(f"compiling the {config.model}'s fast engine, once (numba; ~30 s of CPU, cached for later "
                      "runs)")
    try:
        fp = find_fixed_point(engine.stride, registry.to_internal(sim, config.guess))
    except FixedPointError as exc:
        return {"error": str(exc)}
    eig = sorted(fp.eigenvalues, key=lambda e: -abs(e))
    report: dict[str, Any] = {
        "max_abs_eigenvalue": fp.max_abs_eigenvalue, "eigenvalues": [[e.real, e.imag] for e in eig],
        "fixed_point": dict(zip(sim.section_names, map(float, fp.section), strict=True)), "engine": engine.label}
    if series is not None and len(series.sections) > REPLAY_MAX_STRIDES:
        report["same_estimator"] = {"skipped": f"{len(series.sections)} strides (the replay runs up to "
                                               f"{REPLAY_MAX_STRIDES})"}
    elif series is not None:
        replay, fell = model_series(sim, np.asarray(fp.section, dtype=float), series, engine)
        found = stability(replay, bootstrap=bootstrap)
        same: dict[str, Any] = {"sections": len(replay.sections), "fell": fell, "problems": found.problems,
                                "recovery_strides": [r.recovery_strides for r in found.recoveries]}
        if found.return_map is not None:
            rm = found.return_map
            same.update(max_abs_eigenvalue=rm.max_abs_eigenvalue, max_abs_eigenvalue_std=rm.max_abs_eigenvalue_std,
                        max_abs_eigenvalue_interval=list(rm.max_abs_eigenvalue_interval), pairs=rm.pairs,
                        identifiable=rm.identifiable)
        report["same_estimator"] = same
    return report


@dataclass
class BagAnalysis:
    """The analysis of one bag: the table rows, the stability estimates and the report built from them."""

    rows: list[StrideRecord]
    stability: Stability
    report: dict[str, Any]  # bag, run_model, strides, problems[, steady_state][, return_map][, model], recoveries
    layout: RunLayout

    @property
    def perturbed_strides(self) -> list[int]:
        """The stride index (:attr:`StrideRecord.index`) of every perturbation with a recovery entry."""
        return [self.rows[r.stride].index for r in self.stability.recoveries]


def analyze_bag(path: str, bootstrap: int = 400, progress: NotedProgressSink | None = None) -> BagAnalysis:
    """Analyse the run recorded in ``path`` (see the module doc); ``bootstrap`` resamples for the
    eigenvalue uncertainty, ``progress`` counts the messages read (:func:`~slip_sim.bags.reader.read_run`)
    and is told before the model's fast engine compiles.
    Raises :class:`~slip_sim.bags.errors.BagError` for a bag that cannot be read and
    :class:`~slip_msgs_py.biped_wire.WireError` for messages that do not keep one model's layout."""
    run = read_run(path, progress)
    result = analyze_run(run, stored_model(stored_config(path)), path, bootstrap, progress=progress)
    error = bag_estimation_error(path)
    if error is not None:
        result.report["estimation"] = error.summary()
    return result


def analyze_run(run: RunMessages, model: tuple[ModelConfig, Any] | None, source: str | None,
                bootstrap: int = 400, compare: bool = True, progress: NotedProgressSink | None = None) -> BagAnalysis:
    """The analysis of a run's messages (from a bag, or received by the stability monitor node):
    ``model`` (configuration, model) for the cost of transport and the comparison, ``source`` the
    report's ``bag``; ``compare=False`` leaves out the model comparison (a fixed point, its Jacobian and
    the replay: ~0.5 s for a biped bag on the fast replica); ``progress``: see :func:`model_stability`."""
    assert run.layout is not None, "a run with strides has a layout"
    rows = stride_table(run.strides, run.states, float(model[1].weight) if model else None, run.layout)
    series = section_series(run.strides, run.desired_speed_updates, run.layout)
    found = stability(series, bootstrap=bootstrap)
    names = series.names
    report: dict[str, Any] = {"bag": source, "run_model": run.layout.model, "strides": as_dicts(rows),
                              "problems": found.problems}
    if found.steady is not None:
        st = found.steady
        report["steady_state"] = {"first_stride": rows[st.first].index, "last_stride": rows[st.last].index,
                                  "mean": dict(zip(names, map(float, st.mean), strict=True)),
                                  "spread": dict(zip(names, map(float, st.spread), strict=True))}
    if found.return_map is not None:
        report["return_map"] = found.return_map.summary()
        if model is not None and compare:
            report["model"] = model_stability(model, series, bootstrap, progress)
    disturbed = series.disturbances()[2]  # the map's coordinates, and the ground step when the run has one
    report["recoveries"] = [
        {"stride": rows[r.stride].index, "perturbation": dict(zip(disturbed, r.perturbation, strict=True)),
         "recovery_strides": r.recovery_strides, "recovery_time_s": r.recovery_time, "overshoot": r.overshoot}
        for r in found.recoveries]
    return BagAnalysis(rows, found, report, run.layout)


def finite_or_null(value: Any) -> Any:
    """NaN / inf -> None, recursively: strict JSON (jq and friends reject NaN)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite_or_null(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_or_null(v) for v in value]
    return value


def report_json(report: dict[str, Any]) -> str:
    """The report as one line of strict JSON (``slip-bag analyze --json``, the stability monitor's file)."""
    return json.dumps(finite_or_null(report), allow_nan=False)
