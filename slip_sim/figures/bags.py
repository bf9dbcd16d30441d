"""Figures and a stick-figure animation of a recorded run, from the bag alone (topics only, no model).

- :func:`plot_bag` (``slip-bag plot BAG [--out DIR]``): PNGs in ``BAG/plots`` by default. ``time_series.png``:
  forward speed x_dot, hip height y, trunk pitch alpha, leg angles phi_l / phi_r, hip torques u_l / u_r
  against sim time, from ``/slip/joint_states``, with touchdowns (solid) and liftoffs (dashed) coloured
  per leg, strides (the Poincare sections) and falls marked. ``strides.png``: the section state
  (v, delta, alpha, alpha_dot) against the stride index, from ``/slip/events/stride``. Perturbations
  (the ``perturbation_*`` fields of a stride event, non-zero at the section they were applied) are
  marked on both. A long run (drawn reduced, below) also gets ``time_series_start.png``: its first
  :data:`~slip_sim.bags.series.DETAIL_SECONDS` at full resolution with every event.
- :func:`animate_bag` (``slip-bag animate BAG --out run.gif``): a GIF drawn from the recorded
  ``/slip/markers`` (the stick figure of ``slip_msgs_py.markers``), one frame per 1/fps sim second.
- :func:`plot_perturbation_responses` (for ``slip-bag analyze --plots DIR``): section-state response
  after perturbations against the stride number, in the style of the thesis's Figs 5.6, 5.9, 5.10, with
  the ch. 4 neighbourhood of the steady value shaded.

Angles are radians inside, degrees on the figures (the labels say so). The run is read by
:func:`slip_sim.bags.series.read_run_record`: long runs are drawn downsampled, as a min/max envelope
of at most :data:`~slip_sim.bags.series.MAX_POINTS_PER_LINE` points per line built while the bag is
read (memory stays bounded).
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle

from slip_msgs_py import biped_wire as wire
from slip_msgs_py.markers import HIP_ID, LEFT_COLOR, NAMESPACE, RIGHT_COLOR
from slip_msgs_py.topics import JOINT_STATES, MARKERS
from slip_sim.analysis.empirical import NEIGHBOURHOOD
from slip_sim.bags.analysis import StrideRecord
from slip_sim.bags.errors import BagError
from slip_sim.bags.reader import open_bag, topic_connections
from slip_sim.bags.series import RunEvents, RunRecord, read_run_record
from slip_sim.bags.writer import first_marker_stamp
from slip_sim.progress import CountedProgressSink

DPI = 120
MAX_EVENT_LINES = 600  # touchdown + liftoff lines per axis beyond which the overview leaves them out
DEFAULT_ANIMATION_SECONDS = 4.0  # sim s
MAX_ANIMATION_FRAMES = 1500
STAMP_SLACK_S = 10.0  # s: how far a bag timestamp may be off the message's own stamp (see _marker_messages)
LEG_COLORS = {"left": LEFT_COLOR, "right": RIGHT_COLOR}
PERTURBATION_COLOR = (1.0, 0.6, 0.1)
NEIGHBOURHOOD_COLOR = (0.3, 0.75, 0.3)
BACKGROUND_COLOR = (0.2, 0.2, 0.23)

# analysis.SECTION_KEYS -> the names of empirical.NEIGHBOURHOOD, the thesis's ch. 4 "small neighborhood"
# of the fixed point (SI: |dv| < 0.05 m/s, |d delta| < 0.035 rad, |d alpha| < 0.018 rad, |d alpha_dot| < 0.018 rad/s)
NEIGHBOURHOOD_NAMES = {"speed_mps": "speed", "velocity_angle_deg": "velocity_angle",
                       "trunk_angle_deg": "trunk_angle", "trunk_rate_deg_s": "trunk_rate"}

# axis labels of the section variables (keys of analysis.SECTION_KEYS; angles there are degrees)
SECTION_LABELS = {
    "speed_mps": r"speed $v$ (m/s)",
    "speed": r"speed $v$ ($\sqrt{g l_0}$)",
    "velocity_angle_deg": r"velocity angle $\delta$ (deg)",
    "left_leg_angle_deg": r"left leg angle $\phi_l$ (deg)",
    "right_leg_angle_deg": r"right leg angle $\phi_r$ (deg)",
    "right_leg_rate_deg_s": r"right leg rate $\dot\phi_r$ (deg/s)",
    "trunk_angle_deg": r"trunk angle $\alpha$ (deg)",
    "trunk_rate_deg_s": r"trunk rate $\dot\alpha$ (deg/s)",
}


#: per model: the leg panel's labels (left, right, axis) and the torque panel's (left, right, axis); the
#: one-leg models' leg is drawn as the left one
_ONE_LEG_LABELS = (r"leg $\theta$ (from the ground ahead)", "_nolegend_", r"leg angle $\theta$ (deg)",
                   r"hip torque $\tau$ (held in flight, applied in stance)", "_nolegend_",
                   r"hip torque $\tau$ (N m; actuated-SLIP: m g $l_0$)")
LEG_LABELS = {
    "biped": (r"left $\phi_l$", r"right $\phi_r$", r"leg angle $\phi$ (deg)", r"left $u_l$", r"right $u_r$",
              r"hip torque $u$ (N m)"),
    "trunk-slip": _ONE_LEG_LABELS, "actuated-slip": _ONE_LEG_LABELS,
}


def _unit(key: str) -> str:
    """The unit of a section key (analysis.SECTION_KEYS end in their unit)."""
    return ("deg/s" if key.endswith("_deg_s") else "deg" if key.endswith("_deg") else "m/s" if key.endswith("_mps")
            else "sqrt(g l0)")


def neighbourhood_half_width(key: str) -> float | None:
    """Half-width of the ch. 4 neighbourhood in the section's own units (m/s, deg, deg/s); None: no band."""
    name = NEIGHBOURHOOD_NAMES.get(key)
    if name is None or name not in NEIGHBOURHOOD:
        return None
    return NEIGHBOURHOOD[name] if key == "speed_mps" else math.degrees(NEIGHBOURHOOD[name])


# ----------------------------------------------------------------------------------------- figures


def _event_lines(ax: Axes, times: np.ndarray, color: Any, style: str, width: float = 0.7,
                 alpha: float = 0.45) -> None:
    """Vertical lines at ``times`` over the full height of ``ax`` (one collection; no autoscale)."""
    if len(times) == 0:
        return
    segments = np.stack([np.stack([times, np.zeros_like(times)], 1), np.stack([times, np.ones_like(times)], 1)], 1)
    ax.add_collection(LineCollection(list(segments), colors=[color], linestyles=style, linewidths=width,
                                     alpha=alpha, transform=ax.get_xaxis_transform(), zorder=0.5), autolim=False)


def _between(times: np.ndarray, low: float, high: float) -> np.ndarray:
    return times[(times >= low) & (times <= high)]


def time_series_figure(run: RunRecord, detail: bool = False) -> Figure:
    """Forward speed, hip height, trunk pitch, leg angles and hip torques against sim time, events
    marked; ``detail``: the first :data:`~slip_sim.bags.series.DETAIL_SECONDS` at full resolution instead
    of the whole run.
    Beyond :data:`MAX_EVENT_LINES` touchdowns and liftoffs (strides likewise) the overview leaves
    those lines out (they would fill it); perturbations and falls are always marked."""
    s = run.head if detail else run.series
    t_first = float(s.forward_speed.time[0]) if len(s.forward_speed.time) else 0.0
    t_last = float(s.forward_speed.time[-1]) if len(s.forward_speed.time) else 0.0
    low, high = (t_first, t_last) if detail else (-math.inf, math.inf)
    ev = RunEvents({leg: _between(v, low, high) for leg, v in run.events.touchdown.items()},
                   {leg: _between(v, low, high) for leg, v in run.events.liftoff.items()},
                   _between(run.events.stride, low, high), _between(run.events.fall, low, high),
                   _between(run.events.perturbation, low, high))
    draw_steps = ev.step_count() <= MAX_EVENT_LINES
    draw_strides = len(ev.stride) <= MAX_EVENT_LINES
    fig = Figure(figsize=(11.0, 12.0), dpi=DPI, layout="constrained")
    axes = fig.subplots(5, 1, sharex=True)
    deg = np.degrees
    speed, height, pitch, legs, torques = axes
    speed.plot(s.forward_speed.time, s.forward_speed.value, color="k", lw=0.9, label=r"$\dot x$ (base_x velocity)")
    speed.plot(s.desired_speed.time, s.desired_speed.value, color="0.5", lw=0.9, ls="--",
               label=r"$v_{des}$ in effect")
    speed.set_ylabel(r"forward speed $\dot x$ (m/s)")
    height.plot(s.hip_height.time, s.hip_height.value, color="k", lw=0.9)
    height.set_ylabel(r"hip height $y$ (m)")
    pitch.plot(s.trunk_pitch.time, deg(s.trunk_pitch.value), color="k", lw=0.9, label=r"$\alpha$")
    pitch.plot(s.trunk_reference.time, deg(s.trunk_reference.value), color="0.5", lw=0.9, ls="--",
               label=r"$\alpha_r$ in effect")
    pitch.set_ylabel(r"trunk pitch $\alpha$ (deg)")
    left_leg, right_leg, leg_axis, left_torque, right_torque, torque_axis = LEG_LABELS[run.model]
    legs.plot(s.left_leg_angle.time, deg(s.left_leg_angle.value), color=LEFT_COLOR, lw=0.9, label=left_leg)
    legs.plot(s.right_leg_angle.time, deg(s.right_leg_angle.value), color=RIGHT_COLOR, lw=0.9, label=right_leg)
    legs.set_ylabel(leg_axis)
    torques.plot(s.left_hip_torque.time, s.left_hip_torque.value, color=LEFT_COLOR, lw=0.8, label=left_torque)
    torques.plot(s.right_hip_torque.time, s.right_hip_torque.value, color=RIGHT_COLOR, lw=0.8, label=right_torque)
    torques.set_ylabel(torque_axis)
    torques.set_xlabel(r"sim time $t$ (s)")
    for ax in axes:
        if draw_steps:
            for leg, color in LEG_COLORS.items():
                _event_lines(ax, ev.touchdown[leg], color, "solid")
                _event_lines(ax, ev.liftoff[leg], color, "dashed")
        if draw_strides:
            _event_lines(ax, ev.stride, "k", "dotted", width=1.0, alpha=0.8)
        _event_lines(ax, ev.fall, "k", "solid", width=2.5, alpha=1.0)
        _event_lines(ax, ev.perturbation, PERTURBATION_COLOR, "solid", width=3.0, alpha=0.8)
        ax.grid(True, lw=0.3, alpha=0.5)
    for ax in (speed, pitch, legs, torques):
        ax.legend(loc="upper right", fontsize="small")
    marks = []
    if draw_steps:
        marks += [Line2D([], [], color=LEFT_COLOR, ls="-", label="left touchdown"),
                  Line2D([], [], color=LEFT_COLOR, ls="--", label="left liftoff"),
                  Line2D([], [], color=RIGHT_COLOR, ls="-", label="right touchdown"),
                  Line2D([], [], color=RIGHT_COLOR, ls="--", label="right liftoff")]
    if draw_strides:
        marks.append(Line2D([], [], color="k", ls=":", label="stride (section)"))
    if len(ev.perturbation):
        marks.append(Line2D([], [], color=PERTURBATION_COLOR, lw=3.0, label="perturbation (at the section)"))
    if len(ev.fall):
        marks.append(Line2D([], [], color="k", lw=2.5, label="fall"))
    if marks:
        fig.legend(handles=marks, loc="outside lower center", ncol=len(marks), fontsize="small")
    notes = []
    if s.bucket > 1:
        notes.append(f"drawn as min/max of every {s.bucket} ticks")
    if not draw_steps:
        notes.append(f"{ev.step_count()} touchdown/liftoff lines left out")
    if not draw_strides:
        notes.append("stride lines left out")
    if detail:
        notes.append(f"the first {t_last - t_first:.3f} s at full resolution")
    elif run.bag_end - t_last > 0.05:
        notes.append(f"{JOINT_STATES.name} ends at {t_last:.3f} s, the bag at {run.bag_end:.3f} s")
    title = f"{Path(run.bag).name}: {s.ticks} ticks, {t_last - t_first:.3f} s, {len(ev.stride)} strides"
    fig.suptitle(title + ("\n" + textwrap.fill("(" + "; ".join(notes) + ")", 110) if notes else ""))
    return fig


def _stride_axes(fig: Figure, rows: int, cols: int) -> list[Axes]:
    grid = fig.subplots(rows, cols, sharex=True, squeeze=False)
    return [grid[r, c] for c in range(cols) for r in range(rows)]


def _marker_style(n: int) -> str:
    return "o-" if n <= 200 else "-"


def stride_figure(run: RunRecord) -> Figure | None:
    """Section state (v, delta, alpha, alpha_dot) against the stride index; None without strides."""
    st = run.strides
    if len(st.index) == 0:
        return None
    fig = Figure(figsize=(10.0, 9.0), dpi=DPI, layout="constrained")
    keys = [k for k in ("speed_mps", "speed", "velocity_angle_deg", "trunk_angle_deg", "trunk_rate_deg_s")
            if k in st.section]
    axes = _stride_axes(fig, len(keys), 1)
    style = _marker_style(len(st.index))
    for ax, key in zip(axes, keys, strict=True):
        ax.plot(st.index, st.section[key], style, color="k", ms=3, lw=0.9, label="at the section")
        ax.set_ylabel(SECTION_LABELS[key])
        ax.grid(True, lw=0.3, alpha=0.5)
        _perturbation_slots(ax, st.index[st.perturbed])
    axes[0].plot(st.index, st.mean_speed, style, color="tab:blue", ms=3, lw=0.9, label="stride mean speed")
    axes[0].plot(st.index, st.desired_speed, color="0.5", ls="--", lw=0.9, label=r"$v_{des}$ in effect")
    axes[0].legend(loc="best", fontsize="small")
    axes[-1].set_xlabel("stride index")
    fig.suptitle(f"{Path(run.bag).name}: section state just after each left touchdown (Poincare section)")
    return fig


def _perturbation_slots(ax: Axes, strides: Sequence[int] | np.ndarray) -> None:
    """Shade the perturbed strides (one stride wide, as the thesis's Figs 5.6, 5.9, 5.10)."""
    for k, stride in enumerate(sorted({int(i) for i in strides})):
        ax.axvspan(stride - 0.5, stride + 0.5, color=PERTURBATION_COLOR, alpha=0.35, lw=0,
                   label="perturbation" if k == 0 else None)


def _save(fig: Figure, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=DPI)
    return path


def is_reduced(run: RunRecord) -> bool:
    """The overview does not show every tick or every event: a detail figure is worth writing."""
    return run.series.bucket > 1 or run.events.step_count() > MAX_EVENT_LINES


def plot_bag(bag: str, out: str | None, progress: CountedProgressSink | None = None) -> list[Path]:
    """Write ``time_series.png``, for a long run also ``time_series_start.png`` (its first
    :data:`~slip_sim.bags.series.DETAIL_SECONDS` at full resolution, every event drawn) and, when a
    stride was recorded, ``strides.png`` to ``out`` (default ``BAG/plots``); return the paths written.
    ``progress`` (anything with ``update``) counts the ``/slip/joint_states`` messages read."""
    run = read_run_record(bag, progress=progress)
    out_dir = Path(out) if out is not None else Path(bag) / "plots"
    if out_dir.exists() and not out_dir.is_dir():
        raise BagError(f"{out_dir}: exists and is not a directory")
    written = [_save(time_series_figure(run), out_dir / "time_series.png")]
    if is_reduced(run):
        written.append(_save(time_series_figure(run, detail=True), out_dir / "time_series_start.png"))
    strides = stride_figure(run)
    if strides is not None:
        written.append(_save(strides, out_dir / "strides.png"))
    return written


# ------------------------------------------------------------------------------ perturbation responses


def steady_section(rows: Sequence[StrideRecord], perturbed_strides: Sequence[int]) -> dict[str, float]:
    """The steady value the response is drawn against: the section of the last stride before the first
    perturbation, else (no stride before it, or no perturbation) of the last stride."""
    first = min(perturbed_strides) if perturbed_strides else None
    before = [r for r in rows if first is not None and r.index < first]
    return dict((before[-1] if before else rows[-1]).section)


def perturbation_figure(rows: Sequence[StrideRecord], perturbed_strides: Sequence[int],
                        model_prediction: Sequence[Mapping[str, float]] | None = None,
                        steady: Mapping[str, float] | None = None) -> Figure:
    """Section state against the stride number (Figs 5.6, 5.9, 5.10 of the thesis): v, delta, alpha,
    alpha_dot with the ch. 4 neighbourhood of the steady value shaded (``steady``: a section dict in
    the units of ``StrideRecord.section``, default :func:`steady_section`), the leg angles and rate,
    and the references in effect; the perturbed strides shaded. ``model_prediction``: one section
    dict per stride from the first row's stride on, drawn dashed."""
    if not rows:
        raise BagError("no strides to plot a perturbation response from")
    steady = dict(steady) if steady is not None else steady_section(rows, perturbed_strides)
    index = np.array([r.index for r in rows])
    fig = Figure(figsize=(12.0, 10.0), dpi=DPI, layout="constrained")
    present = rows[0].section  # the model's section keys (the one-leg models have fewer)
    left = [k for k in ("speed_mps", "speed", "velocity_angle_deg", "trunk_angle_deg", "trunk_rate_deg_s")
            if k in present]
    right = [k for k in ("left_leg_angle_deg", "right_leg_angle_deg", "right_leg_rate_deg_s") if k in present]
    axes = _stride_axes(fig, 4, 2)
    style = _marker_style(len(rows))
    model_index = (index if model_prediction is not None and len(model_prediction) == len(rows)
                   else rows[0].index + np.arange(len(model_prediction or ())))
    for ax, key in zip(axes, (*left, *right), strict=False):
        ax.plot(index, [r.section.get(key, math.nan) for r in rows], style, color="k", ms=3, lw=0.9, label="bag")
        if model_prediction:
            ax.plot(model_index, [p.get(key, math.nan) for p in model_prediction], "--", color="tab:blue", lw=1.2,
                    label="model prediction")
        half = neighbourhood_half_width(key)
        if half is not None and key in steady:
            ax.axhspan(steady[key] - half, steady[key] + half, color=NEIGHBOURHOOD_COLOR, alpha=0.25, lw=0,
                       label=f"steady ± {half:.3g} {_unit(key)} (ch. 4 neighbourhood)")
            ax.axhline(steady[key], color=NEIGHBOURHOOD_COLOR, lw=0.8)
        ax.set_ylabel(SECTION_LABELS[key])
    refs = axes[-1]
    refs.plot(index, [r.trunk_reference_deg for r in rows], style, color="tab:purple", ms=3, lw=0.9)
    refs.set_ylabel(r"trunk reference $\alpha_r$ in effect (deg)", color="tab:purple")
    landing = refs.twinx()
    landing.plot(index, [r.landing_angle_reference_deg for r in rows], style, color="tab:green", ms=3, lw=0.9)
    landing.set_ylabel(r"landing angle $\phi_{des}$ in effect (deg)", color="tab:green")
    for ax in axes:
        _perturbation_slots(ax, perturbed_strides)
        ax.grid(True, lw=0.3, alpha=0.5)
        if ax is not refs:
            ax.legend(loc="best", fontsize="x-small")
    for ax in (axes[3], axes[7]):
        ax.set_xlabel("stride number")
    marked = sorted(set(perturbed_strides))
    fig.suptitle(f"Section state after each stride: perturbation response (perturbed strides {marked or 'none'})")
    return fig


def plot_perturbation_responses(rows: list[StrideRecord], perturbed_strides: list[int], out_dir: Path,
                                model_prediction: list[dict[str, float]] | None = None, *,
                                steady: Mapping[str, float] | None = None) -> Path:
    """Write ``perturbation_response.png`` to ``out_dir`` (see :func:`perturbation_figure`); return its path.

    ``perturbed_strides``: ``StrideRecord.index`` of each stride whose end section carries a perturbation."""
    fig = perturbation_figure(rows, perturbed_strides, model_prediction, steady)
    return _save(fig, Path(out_dir) / "perturbation_response.png")


# ----------------------------------------------------------------------------------------- animation


@dataclass
class _Shape:
    """One drawable piece of a marker, in the sagittal plane (world x forward, z up)."""

    kind: str  # "line" (polyline), "segments", "disc"
    points: np.ndarray  # (n, 2) x, z; a disc: its centre
    depth: float  # world y (left +): farther from the camera (which looks along +y) with larger y
    color: tuple[float, float, float, float]
    size: float  # line width or disc diameter, m


# visualization_msgs/Marker types and actions
_SPHERE, _LINE_STRIP, _LINE_LIST, _SPHERE_LIST, _POINTS = 2, 4, 5, 7, 8
_ADD = 0


def _shapes(msg: Any) -> tuple[list[_Shape], float | None]:
    """The drawable shapes of one MarkerArray and the hip x (m) when the hip marker is there."""
    shapes: list[_Shape] = []
    hip_x: float | None = None
    for m in msg.markers:
        if m.action != _ADD:
            continue
        color = (float(m.color.r), float(m.color.g), float(m.color.b), float(m.color.a) or 1.0)
        points = np.array([[p.x, p.z] for p in m.points]).reshape(-1, 2)
        depth = float(np.mean([p.y for p in m.points])) if len(m.points) else float(m.pose.position.y)
        if m.type == _SPHERE:
            centre = np.array([[m.pose.position.x, m.pose.position.z]])
            shapes.append(_Shape("disc", centre, depth, color, float(m.scale.x)))
            if m.ns == NAMESPACE and m.id == HIP_ID:
                hip_x = float(m.pose.position.x)
        elif m.type == _LINE_STRIP and len(points) >= 2:
            shapes.append(_Shape("line", points, depth, color, float(m.scale.x)))
        elif m.type == _LINE_LIST and len(points) >= 2:
            shapes.append(_Shape("segments", points[: len(points) // 2 * 2], depth, color, float(m.scale.x)))
        elif m.type in (_SPHERE_LIST, _POINTS):
            shapes.extend(_Shape("disc", p[None, :], depth, color, float(m.scale.x)) for p in points)
    if hip_x is None and shapes:
        hip_x = float(np.mean(np.concatenate([s.points for s in shapes])[:, 0]))
    return shapes, hip_x


def frame_times(start: float, duration: float, fps: float) -> np.ndarray:
    """Sim times of the frames: ``start + k / fps``, k = 0 .. round(duration fps) - 1."""
    return start + np.arange(max(1, round(duration * fps))) / fps


def _check_positive(name: str, value: float | None) -> None:
    unit = "frames per sim second" if name == "fps" else "sim seconds"
    if value is not None and not (math.isfinite(value) and value > 0):
        raise BagError(f"--{name} must be a positive number of {unit}, got {value:g}")


class _StickFigure:
    """One matplotlib figure redrawn per frame; the camera follows the hip in x."""

    def __init__(self, title: str, width_m: float = 3.2, low_m: float = -0.15, high_m: float = 1.55) -> None:
        self.width_m, self.low_m, self.high_m = width_m, low_m, high_m
        self.fig = Figure(figsize=(6.4, 4.0), dpi=100, layout="constrained")
        self.canvas = FigureCanvasAgg(self.fig)
        self.ax = self.fig.add_subplot()
        self.ax.set_aspect("equal", adjustable="box")
        self.ax.set_xlim(-width_m / 2, width_m / 2)
        self.ax.set_ylim(low_m, high_m)
        self.ax.set_xlabel("x (m, forward)")
        self.ax.set_ylabel("z (m, up)")
        self.ax.set_title(title, fontsize="small")
        self.ax.set_facecolor(BACKGROUND_COLOR)  # dark, as in RViz: the light grey trunk shows
        self.ax.grid(True, lw=0.3, alpha=0.3, color="w")
        self.label = self.ax.text(0.02, 0.95, "t = 0.000 s", transform=self.ax.transAxes, va="top",
                                  family="monospace", color="w")
        self.artists: list[Any] = []
        self.canvas.draw()
        self.fig.set_layout_engine("none")  # the layout is fixed from here on: redraws stay cheap
        self.points_per_m = self.ax.get_window_extent().width / width_m * 72.0 / self.fig.dpi

    def frame(self, shapes: list[_Shape], hip_x: float, t: float) -> np.ndarray:
        for artist in self.artists:
            artist.remove()
        self.artists = []
        self.ax.set_xlim(hip_x - self.width_m / 2, hip_x + self.width_m / 2)
        for s in shapes:
            z = 2.0 - s.depth  # the right leg (world y < 0) is nearer the camera: drawn on top
            width = max(1.0, s.size * self.points_per_m)
            if s.kind == "disc":
                centre = (float(s.points[0, 0]), float(s.points[0, 1]))
                patch = Circle(centre, s.size / 2, color=s.color, zorder=z + 0.5)
                self.artists.append(self.ax.add_patch(patch))
            elif s.kind == "line":
                (line,) = self.ax.plot(s.points[:, 0], s.points[:, 1], color=s.color, lw=width,
                                       solid_capstyle="round", zorder=z)
                self.artists.append(line)
            else:
                segments = list(s.points.reshape(-1, 2, 2))
                self.artists.append(self.ax.add_collection(
                    LineCollection(segments, colors=[s.color], linewidths=width, zorder=z - 1.0), autolim=False))
        self.label.set_text(f"t = {t:7.3f} s")
        self.canvas.draw()
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()


def _marker_messages(reader: Any, connections: list[Any], low: float, high: float) -> tuple[np.ndarray, list[bytes]]:
    """(sim times in s, sorted; raw messages) of the marker arrays stamped in [low, high].

    The stamp is the markers' own header stamp: a MarkerArray has no header, so its bag timestamp is
    the recorder's latest /clock, which can lag (or lead) the real one; bag times are only used to
    narrow the read, with :data:`STAMP_SLACK_S` to spare."""
    window = {"start": max(0, int((low - STAMP_SLACK_S) * 1e9)), "stop": int((high + STAMP_SLACK_S) * 1e9)}
    found: list[tuple[int, bytes]] = []
    checked = False
    for connection, timestamp, raw in reader.messages(connections=connections, **window):
        stamp = first_marker_stamp(raw)
        if not checked and stamp is not None:  # the byte offsets against the real decoder, once
            msg = reader.deserialize(raw, connection.msgtype)
            checked = wire.stamp_ns(msg.markers[0].header.stamp) == stamp
            if not checked:
                raise BagError(f"{MARKERS.name}: unexpected message encoding (first marker stamp mismatch)")
        found.append((timestamp if stamp is None else stamp, raw))
    found.sort(key=lambda item: item[0])
    kept = [(t, raw) for t, raw in found if low * 1e9 <= t <= high * 1e9]
    return np.array([t for t, _ in kept], dtype=float) * 1e-9, [raw for _, raw in kept]


def animate_bag(bag: str, out: str, fps: float = 25.0, start: float | None = None,
                duration: float | None = None) -> Path:
    """Write a stick-figure GIF of ``/slip/markers`` to ``out``: frames every 1/fps sim second from
    ``start`` (sim s, default the first marker message) for ``duration`` sim seconds (default 4; fewer
    frames where the markers end earlier), each the marker message nearest in sim time (its own header
    stamp); played at ``fps`` it runs in real time. Return the path."""
    from PIL import Image

    _check_positive("fps", fps)
    _check_positive("duration", duration)
    if start is not None and not math.isfinite(start):
        raise BagError(f"--start must be a finite sim time in seconds, got {start:g}")
    seconds = DEFAULT_ANIMATION_SECONDS if duration is None else duration
    if round(seconds * fps) > MAX_ANIMATION_FRAMES:
        raise BagError(f"{round(seconds * fps)} frames requested (duration {seconds:g} s x fps {fps:g}); "
                       f"at most {MAX_ANIMATION_FRAMES}: lower --fps or --duration")
    target = Path(out)
    if target.is_dir():
        raise BagError(f"{target}: is a directory; give a GIF file name")
    reader = open_bag(bag)
    try:
        connections, count = topic_connections(reader, MARKERS.name)
        if count == 0:
            raise BagError(f"{bag}: no {MARKERS.name} recorded (nothing to animate)")
        bag_start = reader.start_time * 1e-9
        low = bag_start if start is None else start - STAMP_SLACK_S
        try:
            marker_t, raws = _marker_messages(reader, connections, low, low + seconds + 2 * STAMP_SLACK_S)
        except BagError:
            raise
        except Exception as exc:  # a truncated or corrupt file surfaces mid-iteration
            raise BagError(f"{bag}: {MARKERS.name} unreadable ({type(exc).__name__}: {str(exc)[:80]})") from None
        if len(marker_t) == 0:
            where = f"t = {start:.3f} .. {start + seconds:.3f} s" if start is not None else "the bag's start"
            raise BagError(f"{bag}: no {MARKERS.name} message near {where} (the bag spans {bag_start:.3f} .. "
                           f"{reader.end_time * 1e-9:.3f} s)")
        t0 = float(marker_t[0]) if start is None else start
        times = frame_times(t0, seconds, fps)
        period = float(np.median(np.diff(marker_t))) if len(marker_t) > 1 else 1.0 / fps
        slack = max(period, 0.5 / fps)  # a frame needs a marker message within it
        times = times[(times <= marker_t[-1] + slack) & (times >= marker_t[0] - slack)]
        if len(times) == 0:
            raise BagError(f"{bag}: no {MARKERS.name} message near t = {t0:.3f} s (markers near it: "
                           f"{marker_t[0]:.3f} .. {marker_t[-1]:.3f} s)")
        nearest = np.abs(marker_t[None, :] - times[:, None]).argmin(axis=1)
        decoded = {int(i): _shapes(reader.deserialize(raws[i], connections[0].msgtype)) for i in np.unique(nearest)}
    finally:
        reader.close()
    drawing = _StickFigure(f"{Path(bag).name}: {MARKERS.name}")
    frames = []
    hip_x = 0.0
    for t, i in zip(times, nearest, strict=True):
        shapes, hip = decoded[int(i)]
        hip_x = hip if hip is not None else hip_x
        rgb = Image.fromarray(drawing.frame(shapes, hip_x, float(t)))
        frames.append(rgb.quantize(colors=64, method=Image.Quantize.FASTOCTREE))
    target.parent.mkdir(parents=True, exist_ok=True)
    frames[0].save(target, format="GIF", save_all=True, append_images=frames[1:], duration=round(1000.0 / fps),
                   loop=0)
    return target

