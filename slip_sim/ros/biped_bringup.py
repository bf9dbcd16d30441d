"""The biped's part of ``slip-bringup`` (:class:`slip_sim.ros.bringup_models.ModelRun`): the simulator (or
the controller manager, with ``interface: hardware``) and its layer nodes, its stride row and table, SI units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from slip_sim.ros.bringup_models import SI, Launcher, ModelRun, StrideTable


@dataclass
class StrideRow:
    index: int
    time: float
    section: list[float]
    stride_time: float
    stride_length: float
    mean_speed: float
    cot: float
    refs: tuple[float, float, float]


HEADER = (f"{'stride':>6} {'t[s]':>8} {'v[m/s]':>7} {'delta':>7} {'alpha':>7} {'adot':>8} {'T[s]':>6} "
          f"{'L[m]':>6} {'vavg':>6} {'CoT':>6} {'alpha_r':>7} {'phi_des':>7} {'v_des':>6}")


def format_row(r: StrideRow) -> str:
    d = math.degrees
    s = r.section
    return (f"{r.index:6d} {r.time:8.3f} {s[0]:7.4f} {d(s[1]):7.3f} {d(s[5]):7.3f} {d(s[6]):8.3f} "
            f"{r.stride_time:6.4f} {r.stride_length:6.4f} {r.mean_speed:6.4f} {r.cot:6.4f} "
            f"{d(r.refs[0]):7.3f} {d(r.refs[1]):7.3f} {r.refs[2]:6.3f}")


def section_text(row: StrideRow) -> str:
    return f"v={row.section[0]:.4f} m/s, alpha={math.degrees(row.section[5]):.3f} deg"


def layer_module(role: str) -> str:
    from slip_sim.ros.launch import NODE_MODULES

    return NODE_MODULES[role]


def start_nodes(run: Launcher, group: Any) -> None:
    """The simulator and the layer nodes (:func:`slip_sim.ros.launch.start_system`), the ``--layer`` nodes,
    the monitor."""
    from slip_sim.ros.launch import start_system

    s = run.settings
    sim_params = {"control_period": float(s.period), "wait_for_recorder": s.record, "mode": s.mode,
                  **run.schedule_parameter()}
    start_system(group, s.config_path, list(s.layers), sim_params, run.params_file(), plant=s.plant, chain=s.chain)
    run.start_extra_layers(group)
    run.start_monitor(group)


def biped_run(sim: Any) -> ModelRun:
    """``sim``: the biped's stride map (its weight makes the cost of transport)."""

    def stride_row(msg: Any) -> StrideRow:
        import numpy as np

        from slip_msgs_py import biped_wire as wire

        f = wire.event_fields(msg)
        _, refs = wire.observation_from(msg)
        section = [float(v) for v in sim.section_of(np.array(wire.state_from(msg)))]
        return StrideRow(int(f["stride_index"]), wire.stamp_ns(msg.header.stamp) * 1e-9, section,
                         f["stride_time"], f["stride_length"], f["mean_speed"],
                         f["hip_work"] / (sim.weight * f["stride_length"]),
                         (refs.trunk_reference, refs.landing_angle, refs.desired_speed))

    def intro(reason: str, log_dir: Path) -> list[str]:
        return [f"{reason}; logs in {log_dir}"]

    table = StrideTable(intro, HEADER, format_row, section_text)
    return ModelRun(SI, table, layer_module, start_nodes, stride_row)
