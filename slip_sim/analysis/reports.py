"""JSON-ready reports of analysis results (what ``slip-analyze ... --json`` prints)."""

from __future__ import annotations

from typing import Any

from slip_sim.analysis.impact import DEFAULT_FRICTION, touchdown_impacts
from slip_sim.analysis.return_map import FixedPoint
from slip_sim.closed_loop import registry


def fixed_point_report(config: Any, sim: Any, fp: FixedPoint, friction: float | None = None) -> dict[str, Any]:
    """The JSON-ready summary of a fixed point; a biped's with its touchdowns' impulses and their
    feasibility against ``friction`` (default: the configuration's ``mujoco`` friction)."""
    stride = fp.stride
    report: dict[str, Any] = {
        "model": config.model,
        "config": config.source,
        "converged": True,
        "residual": fp.residual,
        "newton_iterations": fp.iterations,
        "fixed_point": registry.to_user(sim, fp.section),
        "eigenvalues": [[float(e.real), float(e.imag)] for e in fp.eigenvalues],
        "max_abs_eigenvalue": fp.max_abs_eigenvalue,
        "cost_of_transport": stride.cost_of_transport(sim.weight),
        "mean_speed": stride.mean_speed,
        "stride_time": stride.stride_time,
        "stride_length": stride.stride_length,
        "hip_work_per_stride": stride.hip_work,
    }
    if friction is None:
        friction = getattr(getattr(config, "mujoco", None), "friction", DEFAULT_FRICTION)
    impacts = touchdown_impacts(stride.events, friction)
    if impacts:
        report["touchdown_impacts"] = [impact.report() for impact in impacts]
    if len(fp.section) == 2:
        report["contraction"] = fp.contraction
        report["singular_values"] = [float(s) for s in fp.singular_values]
        report["area_ratio"] = fp.area_ratio
    return report
