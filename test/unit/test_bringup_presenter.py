"""slip-bringup's presenter without processes: the orchestrator's events (slip_sim/ros/bringup_events.py) become
the lines the command has always printed (the README's sample, the summary's form), on the right stream,
with --quiet, in the model's units; and the settings the command builds are checked."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from slip_sim.cli.bringup import build_parser, settings_of
from slip_sim.cli.bringup_presenter import BringupPresenter
from slip_sim.config import load_config
from slip_sim.ros.biped_bringup import HEADER, StrideRow
from slip_sim.ros.bringup import RunSummary, model_run, perturbation_schedule
from slip_sim.ros.bringup_events import (
    DomainChosen,
    Interrupted,
    LayersActive,
    MonitorReport,
    NodeBack,
    PerturbationScheduled,
    Respawned,
    RunFailed,
    RunFinished,
    RunWarning,
    SegmentRepaired,
    StrideCompleted,
    SwitchReported,
)
from slip_sim.ros.bringup_models import ModelRun
from slip_sim.ros.bringup_settings import BringupSettings, Perturbation
from slip_sim.ros.supervision import Respawn

from support import CONFIG

BIPED = load_config(CONFIG / "biped_speed_regulator.yaml")


@pytest.fixture(scope="module")
def biped_kind() -> ModelRun:
    return model_run(BIPED)


def row(index: int, stride_time: float = 0.7, speed: float = 1.1) -> StrideRow:
    return StrideRow(index, 0.7 * (index + 1), [speed, 0.1, 0.0, 0.0, 0.0, math.radians(70.0), 0.0, 0.0],
                     stride_time, 0.77, speed, 0.1, (0.0, math.radians(70.0), 1.1))


def test_the_progress_lines_are_the_readmes(biped_kind: ModelRun, capsys: pytest.CaptureFixture[str]) -> None:
    show = BringupPresenter(biped_kind)
    show(DomainChosen(7, "a fresh one"))
    show(LayersActive("active: real_time=slip_real_time", Path("/tmp/logs"), (("simulator", 11), ("real_time", 12))))
    show(PerturbationScheduled(10, -0.2, 0.0, 0.0, 0.0, True))
    show(PerturbationScheduled(12, 0.2, 0.0, 0.0, -0.1, False, "stride 12 is past"))
    show(StrideCompleted(row(3)))
    show(SwitchReported(4, 3.5, "schedule", "activate slip_real_time_stiff"))
    show(Respawned("real_time", "slip_real_time", -9, 123, 1, 3))
    show(NodeBack("slip_real_time", True, 1.234))
    show(RunWarning("the switch scheduled at stride 40 is outside the 30-stride run; it is not made"))
    out, err = capsys.readouterr()
    assert out.splitlines() == [
        "slip-bringup: ROS domain id 7 (a fresh one); from another shell: ROS_DOMAIN_ID=7 slip-switch --list",
        "slip-bringup: active: real_time=slip_real_time; logs in /tmp/logs",
        HEADER,
        "slip-bringup: processes (PID): simulator=11, real_time=12",
        "slip-bringup: perturbation d_speed=-0.2 m/s, d_trunk=+0 deg, d_trunk_rate=+0 deg/s at the section ending "
        "stride 10",
        "slip-bringup: perturbation d_speed=+0.2 m/s, d_trunk=+0 deg, d_trunk_rate=+0 deg/s, ground step -0.1 m "
        "refused: stride 12 is past",
        "     3    2.800  1.1000   5.730  70.000    0.000 0.7000 0.7700 1.1000 0.1000   0.000  70.000  1.100",
        "slip-bringup: switch at stride 4, t=3.500 s (schedule): activate slip_real_time_stiff",
        "slip-bringup: node process real_time exited (-9); respawned as PID 123 (1 of at most 3)",
        "slip-bringup: slip_real_time is back and active, 1.23 s after it exited",
    ]
    assert err == ("slip-bringup: warning: the switch scheduled at stride 40 is outside the 30-stride run; it is "
                   "not made\n")


def test_quiet_keeps_refusals_errors_and_the_summary(biped_kind: ModelRun, capsys: pytest.CaptureFixture[str]) -> None:
    show = BringupPresenter(biped_kind, quiet=True)
    for event in (DomainChosen(7, "x"), StrideCompleted(row(0)), PerturbationScheduled(10, -0.2, 0, 0, 0, True),
                  MonitorReport("stable", 10), PerturbationScheduled(3, -0.2, 0, 0, 0, False, "no")):
        show(event)
    show(RunFailed("the nodes did not come up in time (see --timeout and the logs)", 1))
    show(Interrupted())
    out, err = capsys.readouterr()
    assert out == ("slip-bringup: perturbation d_speed=-0.2 m/s, d_trunk=+0 deg, d_trunk_rate=+0 deg/s refused: no\n")
    assert err.splitlines() == ["slip-bringup: error: the nodes did not come up in time (see --timeout and the logs)",
                                "slip-bringup: interrupted; all nodes stopped"]


def test_the_monitor_is_printed_once_per_ten_strides(biped_kind: ModelRun, capsys: pytest.CaptureFixture[str]) -> None:
    show = BringupPresenter(biped_kind)
    for strides in (3, 9, 10, 12, 25, 24, 30):
        show(MonitorReport(f"h{strides}", strides))
    assert capsys.readouterr().out.splitlines() == [f"slip-bringup: stability monitor: h{n}" for n in (10, 25, 30)]


def test_the_summary(biped_kind: ModelRun, capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    summary: RunSummary[StrideRow] = RunSummary(rows=[row(i) for i in range(6)], wall=2.0,
                                                arrivals=[1.0, 1.5, 2.0, 2.5, 3.0, 3.5], falls=1,
                                                fall="fell at t=4.200 s in stride 5", fall_reason="in flight")
    summary.respawns.append(Respawn("real_time", "slip_real_time", -9, 0.0, back_at=0.5))
    end = RunFinished(summary, True, tmp_path / "bag", "mcap", tmp_path / "s.json", False, 2, 17)
    BringupPresenter(biped_kind)(end)
    assert capsys.readouterr().out.splitlines() == [
        "",
        "slip-bringup: 6 strides, 4.20 s simulated in 2.00 s wall (real-time factor 2.10; 1.400 from the first stride "
        "on)",
        "  mean speed over the last 5 strides: 1.1000 m/s; last section v=1.1000 m/s, alpha=70.000 deg",
        "  FALL: fell at t=4.200 s in stride 5 (in flight)",
        "  falls: 1, each followed by a reset to the initial state",
        "  respawned slip_real_time (exit -9; back in 0.50 s)",
        f"  recorded to {tmp_path / 'bag'} (mcap); inspect with: slip-bag info {tmp_path / 'bag'}",
        "  stability monitor: no stride analysed; its full report (that of slip-bag analyze --json): not written (see "
        "its log)",
        "  the recorder was respawned: 3 segments in that run directory, read as one run by slip-bag; 17 control "
        "ticks between them unrecorded",
    ]
    BringupPresenter(biped_kind)(RunFinished(RunSummary(fall="fell at t=0.100 s"), False, None, "mcap", None, False,
                                             0, 0))
    assert capsys.readouterr().out == "slip-bringup: no stride completed (fell at t=0.100 s)\n"


def test_a_dimensionless_model_speaks_its_units(capsys: pytest.CaptureFixture[str]) -> None:
    kind = model_run(load_config(CONFIG / "actuated_slip.yaml"))
    show = BringupPresenter(kind)
    show(SwitchReported(2, 1.0, "service", "deactivate slip_real_time"))
    show(PerturbationScheduled(1, 0.1, 0.0, 0.0, 0.05, True))
    show(SegmentRepaired("segment_000.killed: 10 messages", 3, "segment_001", 1.0, 1.004, "paused at t=1.004"))
    out, err = capsys.readouterr()
    assert out.splitlines() == [
        "slip-bringup: switch at stride 2, t=1.000 sqrt(l0/g) (service): deactivate slip_real_time",
        "slip-bringup: perturbation d_speed=+0.1 sqrt(g l0), d_trunk=+0 deg, d_trunk_rate=+0 deg/s, ground step "
        "+0.05 l0 at the section ending stride 1"]
    assert err == ("slip-bringup: recorder segment_000.killed: 10 messages; 3 control ticks lost between it and "
                   "segment_001 (t=1.000..1.004 sqrt(l0/g); the killed recorder's unwritten last chunk and the ticks "
                   "before the pause: paused at t=1.004)\n")
    assert kind.table.summary_label == "actuated-slip, " and kind.table.rtf_note == ", sim time dimensionless"


def test_the_command_builds_checked_settings(tmp_path: Path) -> None:
    parser = build_parser()
    args = parser.parse_args(["--strides", "12", "--perturb-count", "2", "--on-exit", "recorder=ignore",
                              "--bag", str(tmp_path / "b"), "--on-fall", "reset"])
    args.chain = ""
    settings = settings_of(args, CONFIG / "biped_speed_regulator.yaml", BIPED, ["real_time", "event"], [])
    assert (settings.strides, settings.layers, settings.reset_after_fall, settings.record) == (
        12, ("real_time", "event"), True, True)
    assert settings.perturbations == (Perturbation(10, -0.2, 0.0, 0.0, 0.0), Perturbation(18, 0.2, 0.0, -0.0, -0.0))
    assert settings.exit_policies["recorder"].policy == "ignore" and settings.bag == tmp_path / "b"
    assert perturbation_schedule(args) == list(settings.perturbations)
    with pytest.raises(ValueError, match="strides 0: must be >= 1"):
        BringupSettings(settings.config_path, BIPED, ("real_time",), strides=0)
    with pytest.raises(ValueError, match="plant external: no perturbations"):
        BringupSettings(settings.config_path, BIPED, ("real_time",), plant="external",
                        perturbations=settings.perturbations)
