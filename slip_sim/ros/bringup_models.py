"""What ``slip-bringup`` does differently per kind of model, as data: which nodes it starts, how a stride
event becomes a table row, the table, and the units of its texts. The biped's is
:func:`slip_sim.ros.biped_bringup.biped_run`, the one-leg models' :func:`slip_sim.ros.one_leg_bringup.one_leg_run`;
:func:`slip_sim.ros.bringup.model_run` picks one by the model registry's ``legs``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from slip_sim.ros.bringup_settings import BringupSettings


@dataclass(frozen=True)
class Units:
    """What follows a sim time, a speed and a length in the printed texts (leading space included)."""

    time: str = " s"
    speed: str = " m/s"
    length: str = " m"


SI = Units()


@dataclass(frozen=True)
class StrideTable:
    """How a model's stride rows are shown: the lines before the table, its header and rows, and the
    summary's model-specific parts."""

    intro: Callable[[str, Path], list[str]]  # (the activation's answer, log dir) -> lines after "slip-bringup: "
    header: str
    format_row: Callable[[Any], str]
    section_text: Callable[[Any], str]  # the last section state in the summary
    summary_label: str = ""  # before the stride count in the summary's headline
    rtf_note: str = ""  # after the real-time factor in the summary's headline


class Launcher(Protocol):
    """What a model's :attr:`ModelRun.start_nodes` uses of the orchestrator."""

    settings: BringupSettings

    def schedule_parameter(self) -> dict[str, object]: ...

    def params_file(self) -> str | None: ...

    def start_monitor(self, group: Any) -> None: ...

    def start_extra_layers(self, group: Any) -> None: ...


@dataclass(frozen=True)
class ModelRun:
    """One kind of model's part of a bring-up."""

    units: Units
    table: StrideTable
    layer_module: Callable[[str], str]  # role -> the module of a layer node of that role
    start_nodes: Callable[[Launcher, Any], None]  # (orchestrator, process group): the simulator and layers
    stride_row: Callable[[Any], Any]  # a stride event message -> its table row
