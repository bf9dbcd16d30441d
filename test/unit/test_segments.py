"""A run directory of recorder segments (a respawned recorder) reads as one run: its killed segment is
repaired to whole control ticks, and the slip-bag tools sum over the segments."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

TICK_NS = 1_000_000


def _segment(path: Path, ticks: range, extra_clock: bool = False) -> None:
    """A bag of /clock and /slip/joint_states, one of each per 1 ms tick (``extra_clock``: one more /clock,
    of a tick whose state was never written: a kill between the two)."""
    from rosbags.typesys import Stores, get_typestore

    from slip_sim.bags.writer import BagRecorder

    store = get_typestore(Stores.ROS2_JAZZY)
    types = store.types
    clock_type, state_type = "rosgraph_msgs/msg/Clock", "sensor_msgs/msg/JointState"
    config = {"slip_biped.config_path": "config/biped.yaml", "slip_biped.config": "model: biped\n"}
    with BagRecorder(path, "mcap", config) as recorder:
        recorder.add_topic("/clock", clock_type)
        recorder.add_topic("/slip/joint_states", state_type)
        for tick in [*ticks, *([ticks.stop] if extra_clock else [])]:
            stamp = types["builtin_interfaces/msg/Time"](sec=tick * TICK_NS // 10**9, nanosec=tick * TICK_NS % 10**9)
            recorder.write("/clock", store.serialize_cdr(types[clock_type](clock=stamp), clock_type))
            if tick in ticks:
                header = types["std_msgs/msg/Header"](stamp=stamp, frame_id="")
                state = types[state_type](header=header, name=["x"], position=np.array([tick * 1e-3]),
                                          velocity=np.array([]), effort=np.array([]))
                recorder.write("/slip/joint_states", store.serialize_cdr(state, state_type))


@pytest.fixture()
def run_directory(tmp_path: Path) -> Path:
    """segment_000.killed (no metadata, its last tick cut in two), segment_001 (closed): ticks 0..499 and
    620..999 (120 ticks unrecorded between them)."""
    run = tmp_path / "run"
    run.mkdir()
    _segment(run / "segment_000.killed", range(500), extra_clock=True)
    (run / "segment_000.killed" / "metadata.yaml").unlink()  # as a SIGKILL leaves it
    _segment(run / "segment_001", range(620, 1000))
    return run


def test_a_killed_segment_must_be_repaired_first(run_directory: Path) -> None:
    from slip_sim.bags.errors import BagError
    from slip_sim.bags.reader import open_bag

    with pytest.raises(BagError, match=r"segment_000.killed is not repaired yet; run `slip-bag repair"):
        open_bag(run_directory)


def test_repaired_segments_read_as_one_run_with_whole_ticks(run_directory: Path) -> None:
    from slip_sim.bags.reader import bag_info, first_stamp
    from slip_sim.bags.repair import repair_run

    reports = repair_run(run_directory)
    assert [r.output.name for r in reports] == ["segment_000"]
    assert reports[0].trimmed == 1 and reports[0].last_tick_ns == 499 * TICK_NS  # the half tick dropped
    assert repair_run(run_directory) == []  # nothing left to repair
    info = bag_info(str(run_directory))
    assert info.segments == ["segment_000", "segment_001"]
    counts = {t.topic: t.count for t in info.topics}
    assert counts["/clock"] == counts["/slip/joint_states"] == 500 + 380  # summed over the segments, equal
    assert info.config_path == "config/biped.yaml"  # from the repaired segment's /slip/run_config
    assert first_stamp(run_directory / "segment_001", "/clock") == 620 * TICK_NS
    assert info.end_time // TICK_NS == 999  # (rosbags: the last stamp + 1 ns)


def test_slip_bag_repair_and_info_on_a_run_directory(run_directory: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """slip-bag's commands in this process (its exit codes and one-line errors as the console script's)."""
    from slip_sim.cli.bag import main as slip_bag

    def refused(*args: str) -> str:
        with pytest.raises(SystemExit) as exit_info:
            slip_bag(list(args))
        assert exit_info.value.code == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1, err
        return err

    assert "in place" in refused("repair", str(run_directory), "--out", str(run_directory / "x"))
    assert slip_bag(["repair", str(run_directory)]) == 0
    assert "1 messages of an incomplete last tick dropped" in capsys.readouterr().out
    assert slip_bag(["info", str(run_directory)]) == 0
    assert "segments: 2 (segment_000, segment_001" in capsys.readouterr().out
    shutil.rmtree(run_directory / "segment_001")
    (run_directory / "segment_001").mkdir()  # a segment without metadata
    assert "segment_001 has no metadata.yaml" in refused("info", str(run_directory))


def test_no_stride_pair_is_formed_across_a_recording_gap() -> None:
    """x_{k+1} = A x_k exactly; with stride 6 missing, pairing (5, 7) would be A^2 x_5: the fit skips it."""
    from slip_sim.analysis.empirical import fit_return_map

    rng = np.random.default_rng(3)
    a = np.array([[0.6, 0.2], [-0.1, 0.3]])
    pushes = rng.normal(scale=0.1, size=(30, 2))  # added at each section: x_{k+1} = A x_k + p_{k+1}
    x = [pushes[0]]
    for k in range(1, 30):
        x.append(a @ x[-1] + pushes[k])
    index = np.delete(np.arange(30), 6)
    sections, pushed = np.delete(np.array(x), 6, axis=0), np.delete(pushes, 6, axis=0)
    names = ("speed", "trunk_angle")
    kept = fit_return_map(sections, names, pushed, stride_index=index, bootstrap=0)
    naive = fit_return_map(sections, names, pushed, bootstrap=0)
    assert kept.pairs == 27 and naive.pairs == 28
    np.testing.assert_allclose(kept.jacobian, a, atol=1e-9)
    assert np.abs(naive.jacobian - a).max() > 1e-3


def test_the_analysis_text_has_no_empty_recovery_line(capsys: pytest.CaptureFixture[str]) -> None:
    """A bag without perturbation entries (a hardware bag's estimator events) compared with the model: no
    'recovery strides, bag / model:' line with nothing after it; with perturbations, one pair per entry."""
    from slip_sim.analysis.empirical import fit_return_map
    from slip_sim.bags.layouts import layout
    from slip_sim.cli.bag import print_report

    rng = np.random.default_rng(4)
    sections = np.cumsum(rng.normal(scale=0.01, size=(30, 2)), axis=0) + np.array([3.7, 0.2])
    fit = fit_return_map(sections, ("speed", "trunk_angle"), bootstrap=20).summary()
    same = {"max_abs_eigenvalue": 0.9, "max_abs_eigenvalue_std": 0.01, "pairs": 29, "fell": "", "identifiable": True,
            "recovery_strides": []}
    report = {"return_map": fit, "model": {"max_abs_eigenvalue": 0.9, "engine": "fast", "same_estimator": same},
              "recoveries": [], "problems": []}
    print_report([], report, layout("biped"))
    text = capsys.readouterr().out
    assert "model through this estimator" in text and "recovery strides" not in text
    same["recovery_strides"] = [7]
    report["recoveries"] = [{"stride": 10, "perturbation": {"speed": -0.2}, "recovery_strides": 8,
                             "recovery_time_s": 5.5, "overshoot": {}}]
    print_report([], report, layout("biped"))
    assert "recovery strides, bag / model: 8/7\n" in capsys.readouterr().out
