"""Figures and the stick-figure GIF of a recorded run, from the bag alone (``slip-bag plot``, ``animate``)."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from slip_msgs_py import biped_wire as wire
from slip_msgs_py.topics import JOINT_STATES, STRIDE
from slip_sim.bags import series as reading
from slip_sim.bags.analysis import StrideRecord, stride_table
from slip_sim.bags.decode import JointStateDecoder, decode_each
from slip_sim.bags.errors import BagError
from slip_sim.bags.reader import open_bag, read_run
from slip_sim.figures import bags as plots

from support import ROOT, record

pytestmark = pytest.mark.ros


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One real recorded run (composed bring-up, 4 strides) shared by every test here."""
    return record(tmp_path_factory.mktemp("plots"), "mcap", strides=4, compose=True)


@pytest.fixture(scope="module")
def rows(bag: Path) -> list[StrideRecord]:
    run = read_run(str(bag))
    return stride_table(run.strides, run.states, None)


def _png_size(path: Path) -> tuple[int, int]:
    with Image.open(path) as image:
        assert image.format == "PNG"
        image.load()
        return image.size


def _slip_bag(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "slip_sim.cli.bag", *args], capture_output=True, text=True,
                          cwd=ROOT, timeout=120)


def test_plot_writes_labelled_pngs(bag: Path, tmp_path: Path) -> None:
    written = plots.plot_bag(str(bag), str(tmp_path / "out"))
    assert [p.name for p in written] == ["time_series.png", "strides.png"]
    for path in written:
        assert path.parent == tmp_path / "out"
        width, height = _png_size(path)
        assert width > 300 and height > 300
    # the figures themselves: every axis labelled with its unit, shared time axis, events drawn
    run = reading.read_run_record(str(bag))
    assert run.series.ticks > 2000 and run.series.bucket == 1  # 4 strides: every tick drawn
    assert len(run.events.stride) == 4 and len(run.strides.index) == 4
    assert len(run.events.touchdown["left"]) >= 4 and len(run.events.liftoff["right"]) >= 3
    series = plots.time_series_figure(run)
    labels = [ax.get_ylabel() for ax in series.axes]
    assert len(labels) == 5 and all(labels)
    for label, unit in zip(labels, ("(m/s)", "(m)", "(deg)", "(deg)", "(N m)"), strict=True):
        assert label.endswith(unit), label
    assert series.axes[-1].get_xlabel() == r"sim time $t$ (s)"
    assert all(ax.get_shared_x_axes().joined(ax, series.axes[0]) for ax in series.axes)
    assert all(len(ax.collections) >= 5 for ax in series.axes)  # touchdown/liftoff per leg + strides
    strides = plots.stride_figure(run)
    assert strides is not None
    assert [ax.get_ylabel().split("(")[-1] for ax in strides.axes] == ["m/s)", "deg)", "deg)", "deg/s)"]
    assert strides.axes[-1].get_xlabel() == "stride index"


def test_default_plot_dir_is_inside_the_bag(bag: Path) -> None:
    """slip-bag plot's figures and animate's GIF go into BAG/plots by default, and each path is printed."""
    proc = _slip_bag("plot", str(bag))
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == [str(bag / "plots" / "time_series.png"), str(bag / "plots" / "strides.png")]
    gif = _slip_bag("animate", str(bag), "--fps", "5", "--duration", "0.4")
    assert gif.returncode == 0, gif.stderr
    assert gif.stdout.split() == [str(bag / "plots" / "run.gif")] and (bag / "plots" / "run.gif").is_file()


def test_long_runs_are_drawn_as_a_min_max_envelope() -> None:
    t = np.arange(1_000_003) * 1e-3
    y = np.sin(t * 7.0) + (np.arange(len(t)) == 500_001) * 5.0  # one spike must survive
    bucket = 100
    t_out, y_out = reading.min_max_envelope(t, y, bucket)
    assert len(y_out) <= 2 * (len(y) // bucket + 1)
    assert np.all(np.diff(t_out) > 0)
    assert y_out.max() == y.max() and y_out.min() == y.min()
    head = y[:10]
    assert reading.min_max_envelope(t[:10], head, 1)[1] is head


def test_a_long_run_is_reduced_and_its_start_drawn_in_full(bag: Path) -> None:
    run = reading.read_run_record(str(bag), max_points=1000)
    assert run.series.bucket > 1 and plots.is_reduced(run)
    overview = plots.time_series_figure(run)
    assert all(len(line.get_xdata()) <= 1000 for ax in overview.axes for line in ax.get_lines())
    assert "min/max of every" in overview.get_suptitle()
    # the detail figure: every tick of the first DETAIL_SECONDS (here the whole 2.8 s run), and the
    # envelope kept its extremes
    detail = plots.time_series_figure(run, detail=True)
    assert "at full resolution" in detail.get_suptitle()
    assert run.head.ticks == run.series.ticks > 2000
    for reduced, full in zip(overview.axes, detail.axes, strict=True):
        for line_r, line_f in zip(reduced.get_lines(), full.get_lines(), strict=True):
            assert len(line_f.get_xdata()) == run.head.ticks
            assert max(line_r.get_ydata()) == max(line_f.get_ydata())
            assert min(line_r.get_ydata()) == min(line_f.get_ydata())


def test_fast_joint_state_decoding_matches_rosbags(bag: Path) -> None:
    reader = open_bag(str(bag))
    try:
        (connection,) = [c for c in reader.connections if c.topic == JOINT_STATES.name]
        raws = [raw for _, _, raw in reader.messages(connections=[connection])][:500]

        def deserialize(raw: bytes) -> object:
            return reader.deserialize(raw, connection.msgtype)

        decoder = JointStateDecoder.for_message(raws[0], deserialize, wire.STATE_NAMES)
        assert decoder is not None
        fast = decoder.decode(raws)
        assert fast is not None
        slow = decode_each(raws, deserialize, wire.STATE_NAMES)
    finally:
        reader.close()
    assert np.array_equal(fast.stamp, slow.stamp)
    for key in ("position", "velocity", "effort"):
        assert np.array_equal(getattr(fast, key), getattr(slow, key))
    # one byte other than a stamp or a value (here in the frame id) differs: the chunk is refused
    changed = bytearray(raws[1])
    changed[20] ^= 0xFF
    assert decoder.decode([raws[0], bytes(changed)]) is None
    assert JointStateDecoder.for_message(raws[0], deserialize, ("hip", "leg_angle")) is None


def test_animate_writes_one_frame_per_period(bag: Path, tmp_path: Path) -> None:
    out = tmp_path / "deeper" / "run.gif"
    assert plots.animate_bag(str(bag), str(out), fps=10.0, start=0.5, duration=1.0) == out
    with Image.open(out) as gif:
        assert gif.format == "GIF"
        assert abs(gif.n_frames - 10) <= 1
        assert gif.size[0] > 300 and gif.size[1] > 300
        assert gif.info["duration"] == 100  # ms: played at fps, sim time runs in real time
    # the bag ends after ~2.8 s: a longer request stops with the markers
    short = plots.animate_bag(str(bag), str(tmp_path / "end.gif"), fps=5.0, start=2.0, duration=10.0)
    with Image.open(short) as gif:
        assert 3 <= gif.n_frames <= 6


def test_perturbation_figure_from_stride_rows(rows: list[StrideRecord], tmp_path: Path) -> None:
    assert len(rows) == 4
    model = [dict(r.section) for r in rows]
    path = plots.plot_perturbation_responses(rows, [2], tmp_path / "figs", model_prediction=model)
    assert path == tmp_path / "figs" / "perturbation_response.png"
    width, height = _png_size(path)
    assert width > 300 and height > 300
    fig = plots.perturbation_figure(rows, [2], model)
    assert all(ax.get_ylabel() for ax in fig.axes)
    speed = fig.axes[0]
    assert speed.get_ylabel() == r"speed $v$ (m/s)"
    # the ch. 4 neighbourhood around the steady value (the stride before the perturbation) is shaded
    legend = [t.get_text() for t in speed.get_legend().get_texts()]
    assert "steady ± 0.05 m/s (ch. 4 neighbourhood)" in legend and "perturbation" in legend
    assert "model prediction" in legend
    assert plots.neighbourhood_half_width("trunk_angle_deg") == pytest.approx(1.0313, abs=1e-4)
    assert plots.neighbourhood_half_width("velocity_angle_deg") == pytest.approx(2.0054, abs=1e-4)
    assert plots.neighbourhood_half_width("left_leg_angle_deg") is None
    assert plots.steady_section(rows, [2]) == rows[1].section
    with pytest.raises(BagError):
        plots.perturbation_figure([], [0])


@pytest.mark.parametrize("args", [("plot", "/nonexistent"), ("animate", "{bag}", "--fps", "0")])
def test_bad_input_gives_one_line(bag: Path, tmp_path: Path, args: tuple[str, ...]) -> None:
    out = tmp_path / "x.gif"
    proc = _slip_bag(*(a.format(bag=bag) for a in args), *(["--out", str(out)] if args[0] == "animate" else []))
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert not out.exists()


@pytest.mark.parametrize(("options", "message"), [
    ({"fps": -1.0}, "--fps must be a positive"), ({"fps": math.nan}, "--fps must be a positive"),
    ({"duration": 0.0}, "--duration must be a positive"), ({"start": 100.0}, "no /slip/markers message near"),
    ({"fps": 1000.0, "duration": 10.0}, "at most 1500"),
])
def test_bad_animation_options(bag: Path, tmp_path: Path, options: dict[str, float], message: str) -> None:
    out = tmp_path / "x.gif"
    with pytest.raises(BagError, match=message) as error:
        plots.animate_bag(str(bag), str(out), **options)
    assert "\n" not in str(error.value)
    assert not out.exists()


def test_bag_without_states_or_markers(bag: Path, tmp_path: Path) -> None:
    """A slip bag missing the topic a command draws from says which one."""
    from slip_sim.bags.writer import BagRecorder

    empty = tmp_path / "events_only"
    with BagRecorder(empty, "mcap") as recorder:
        recorder.add_topic(STRIDE.name, "sensor_msgs/msg/JointState")
    with pytest.raises(BagError, match="no /slip/joint_states"):
        plots.plot_bag(str(empty), None)
    with pytest.raises(BagError, match="no /slip/markers"):
        plots.animate_bag(str(empty), str(tmp_path / "a.gif"))
