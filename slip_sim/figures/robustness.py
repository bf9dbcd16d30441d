"""Figure of the robustness benchmark (``slip-analyze robustness``; matplotlib, Agg canvas).

For one or more configurations: on top the largest single disturbance survived, one panel per kind
(speed in the model's unit, trunk angle, trunk rate, ground step in % of the leg length), a bar per
direction and configuration ('+' on a bar: survived the whole range scanned); below the survival rate on
rough ground against its roughness and of kick sequences against the kick scale.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from slip_sim.analysis.robustness import RobustnessReport

DPI = 120
#: (panel title, the directions in it (name, bar label), scale to the plotted unit: None = as measured,
#: "leg" = % of the leg length)
PANELS = (
    ("speed (m/s; actuated-SLIP sqrt(g l0))", (("speed up", "up"), ("speed down", "down")), None),
    ("trunk angle (deg)", (("trunk forward", "forward"), ("trunk back", "back")), None),
    ("trunk rate (deg/s)", (("trunk rate forward", "forward"), ("trunk rate back", "back")), None),
    ("ground step (% of leg length)", (("step down", "down"), ("step up", "up")), "leg"),
)


def robustness_figure(reports: Sequence[RobustnessReport], path: Path) -> Path:
    fig = Figure(figsize=(15, 8), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(2, 4, height_ratios=(1, 1.1))
    width = 0.8 / max(1, len(reports))
    colors = [f"C{i % 10}" for i in range(len(reports))]
    for column, (title, directions, scale) in enumerate(PANELS):
        axes = fig.add_subplot(grid[0, column])
        for i, report in enumerate(reports):
            by_name = {r.direction.name: r for r in report.directions}
            for j, (name, _) in enumerate(directions):
                result = by_name.get(name)
                if result is None:
                    continue
                factor = 100.0 / report.leg_length if scale == "leg" else 1.0
                x = j + (i - (len(reports) - 1) / 2) * width
                axes.bar(x, result.largest * factor, width, color=colors[i])
                if result.capped:
                    axes.text(x, result.largest * factor, "+", ha="center", va="bottom", fontsize=8)
        axes.set_xticks(range(len(directions)), [label for _, label in directions])
        axes.set_title(title, fontsize=9)
        axes.grid(axis="y", alpha=0.3)
        if scale == "leg":
            axes.axhline(10.0, color="0.4", lw=0.8, ls="--")
            axes.text(1.45, 10.3, "10 %: a hidden drop\nhumans run across", fontsize=7, ha="right", va="bottom")
    rough = fig.add_subplot(grid[1, :2])
    kicks = fig.add_subplot(grid[1, 2:])
    for i, report in enumerate(reports):
        label = Path(report.config).stem
        rough.plot([100 * p.level / report.leg_length for p in report.rough], [100 * p.rate for p in report.rough],
                   "o-", color=colors[i], label=label)
        kicks.plot([p.level for p in report.kicks], [100 * p.rate for p in report.kicks], "o-", color=colors[i],
                   label=label)
    first = reports[0] if reports else None
    rough.set_xlabel("ground level standard deviation (% of leg length), a new level at every stride")
    rough.set_ylabel("courses survived (%)")
    rough.set_title(f"rough ground: {first.seeds if first else 0} courses of {first.course_strides if first else 0} "
                    "strides per level", fontsize=9)
    kicks.set_xlabel("kick scale (x the base kick: 0.06 m/s, 1 deg, 6 deg/s; actuated-SLIP 0.02 sqrt(g l0))")
    kicks.set_ylabel("sequences survived (%)")
    kicks.set_title(f"kick sequences: a random kick every {first.kick_every if first else 0} strides, "
                    f"{first.kick_strides if first else 0} strides", fontsize=9)
    for axes in (rough, kicks):
        axes.set_ylim(-5, 105)
        axes.axhline(90, color="0.6", lw=0.8, ls="--")
        axes.grid(alpha=0.3)
    kicks.legend(fontsize=7, ncols=2)
    fig.savefig(path)
    return path
