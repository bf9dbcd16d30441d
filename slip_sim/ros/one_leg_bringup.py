"""``slip-bringup`` for the one-leg models: ``slip-bringup config/trunk_slip_case_d.yaml --strides 10``.

:func:`slip_sim.cli.bringup.main` hands Trunk-SLIP and actuated-SLIP configurations here: the simulator
(``slip-sim``, which runs the one-leg node for these models) and the one-leg real-time layer
(``slip-one-leg-real-time``, node ``slip_real_time``), each its own process, in lockstep, plus the
recorder unless ``--no-record``. There are no event-to-event or stride-to-stride layers for these
models: ``--layers`` may name ``real_time`` or nothing (``--layers ''``: the safe policy runs, the
runner falls). Speeds (``--perturb-speed``) and times are in the model's units (dimensionless for
actuated-SLIP, like ``--period``). This module is their :class:`~slip_sim.ros.bringup_models.ModelRun`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from slip_sim.closed_loop import registry
from slip_sim.closed_loop.registry import MODEL_SPECS, ModelSpec
from slip_sim.ros.bringup_models import Launcher, ModelRun, StrideTable, Units


@dataclass
class OneLegStrideRow:
    index: int
    time: float
    section: dict[str, float]  # user units (registry.to_user)
    stride_time: float
    stride_length: float
    mean_speed: float
    hip_work: float
    cot: float


def header(names: tuple[str, ...]) -> str:
    return (f"{'stride':>6} {'t':>8} " + " ".join(f"{n:>18}" for n in names)
            + f" {'T':>7} {'L':>7} {'vavg':>7} {'W':>8} {'CoT':>6}")


def format_row(r: OneLegStrideRow) -> str:
    return (f"{r.index:6d} {r.time:8.3f} " + " ".join(f"{v:18.4f}" for v in r.section.values())
            + f" {r.stride_time:7.4f} {r.stride_length:7.4f} {r.mean_speed:7.4f} {r.hip_work:8.3f} {r.cot:6.4f}")


def section_text(row: OneLegStrideRow) -> str:
    return ", ".join(f"{k}={v:.4f}" for k, v in row.section.items())


def units(model: str) -> str:
    if MODEL_SPECS[model].dimensionless:
        return "dimensionless (m = g = l0 = 1): t, T in sqrt(l0/g), L in l0, speeds in sqrt(g l0), W in m g l0"
    return "SI: t, T in s, L in m, vavg in m/s, W (hip work per stride) in J"


ONE_LEG_ROLES = ("real_time",)
REAL_TIME_MODULE = "slip_control.nodes.one_leg_real_time"
#: the units of a dimensionless model's texts (actuated-SLIP: m = g = l0 = 1)
DIMENSIONLESS = Units(" sqrt(l0/g)", " sqrt(g l0)", " l0")


def layer_module(role: str) -> str:
    return REAL_TIME_MODULE


def start_nodes(run: Launcher, group: Any) -> None:
    """The simulator, the monitor, the real-time layer (unless ``--layers ''``), the ``--layer`` nodes."""
    from slip_sim.ros.launch import node_command

    s = run.settings
    group.start("simulator", node_command("slip_sim.nodes.simulator", parameters={
        "config": str(s.config_path), "control_period": float(s.period),
        "wait_for_recorder": s.record, **run.schedule_parameter()}, params_file=run.params_file()))
    run.start_monitor(group)
    if s.layers:
        group.start("real_time", node_command(REAL_TIME_MODULE, name="slip_real_time",
                                              parameters={"config": str(s.config_path)},
                                              params_file=run.params_file()))
    run.start_extra_layers(group)


def one_leg_run(spec: ModelSpec, sim: Any) -> ModelRun:
    """Times and speeds in the model's units (said once, before the table); ``sim``: its stride map."""

    def stride_row(msg: Any) -> OneLegStrideRow:
        import numpy as np

        from slip_msgs_py import one_leg_wire as wire

        f = wire.event_fields(msg)
        section = registry.to_user(sim, sim.section_of(np.array(wire.state_from(msg))))
        return OneLegStrideRow(int(f["stride_index"]), wire.stamp_ns(msg.header.stamp) * 1e-9, section,
                             f["stride_time"], f["stride_length"], f["mean_speed"], f["hip_work"],
                             f["hip_work"] / (sim.weight * f["stride_length"]))

    def intro(reason: str, log_dir: Path) -> list[str]:
        return [f"{spec.name}, {reason}; logs in {log_dir}", f"units {units(spec.name)}"]

    table = StrideTable(intro, header(sim.section_names), format_row, section_text, summary_label=f"{spec.name}, ",
                        rtf_note=", sim time dimensionless" if spec.dimensionless else "")
    return ModelRun(DIMENSIONLESS if spec.dimensionless else Units(), table, layer_module, start_nodes, stride_row)
