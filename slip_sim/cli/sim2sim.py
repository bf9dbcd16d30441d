"""``slip-analyze sim2sim CONFIG|all``: the unchanged estimator and layers on the project's plant and on
MuJoCo (model and physical contact), from ideal sensors (docs/sim2sim.md); a Markdown table."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from slip_sim.analysis.sim2sim import (
    CONFIGS,
    PLANTS,
    Sim2SimRow,
    markdown_rows,
    sim2sim_table,
    stability_markdown,
    stability_one,
)
from slip_sim.cli.common import fail
from slip_sim.config import default_output, parse_assignments

PROG = "slip-analyze sim2sim"


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sim2sim", help="the control stack on the project's plant vs the biped in MuJoCo (model, physical contact)",
        description="For each biped configuration, the unchanged estimator and layers from ideal sensors through "
        "the hardware interface on the project's tick plant, on MuJoCo with the model's pinned contact and on "
        "MuJoCo with one-sided frictional contact: survives --strides strides or the stride and reason it falls, "
        "over the last 20 strides the mean speed (spread), stride time and length and cost of transport, the "
        "peak hip torque, the foot's slip per stance and the stance foot's contact breaks. The MuJoCo settings "
        "are the configuration's mujoco section (--set friction=0.8 ...). Prints a Markdown table; progress on "
        "stderr.",
        epilog="Examples: slip-analyze sim2sim all ; slip-analyze sim2sim config/biped_hardware.yaml --strides 30")
    p.add_argument("configs", nargs="+", metavar="CONFIG",
                   help=f"biped configuration files, or 'all' ({', '.join(CONFIGS)})")
    p.add_argument("--strides", type=int, default=100, help="strides per run (default 100)")
    p.add_argument("--plants", default=",".join(PLANTS), help=f"comma-separated, of: {', '.join(PLANTS)}")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="override a configuration key in every configuration (e.g. contact_time_constant=0.001)")
    p.add_argument("--nominal", action="store_true",
                   help="from each configuration's sensors section (the project's sensor models on either plant's "
                   "state; config/biped_hardware.yaml has one) instead of ideal sensors")
    p.add_argument("--stability", action="store_true",
                   help="also, per configuration and plant, max |eig| of the empirical return map of a --strides run "
                   "with the perturbation series of 'sensed --eig' and the strides to recover from -0.2 m/s at "
                   "stride 20 (three more runs each: about 3x the time); a second table")
    p.add_argument("--out", default=None, metavar="FILE",
                   help=f"also write the table here (e.g. {default_output('sim2sim.md')})")
    p.add_argument("--figure", default=None, metavar="PNG",
                   help="also draw each plant's mean speed stride by stride, a panel per configuration")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")


def _progress(row: Sim2SimRow) -> None:
    speed = "-" if math.isnan(row.mean_speed) else f"{row.mean_speed:.3f} m/s"
    outcome = "survives" if row.survived else f"falls in stride {row.strides} ({row.fall})"
    print(f"{PROG}: {row.config} on {row.plant}: {outcome}, {speed}, {row.wall:.1f} s", file=sys.stderr, flush=True)


def run(args: argparse.Namespace) -> int:
    if args.strides < 1:
        fail(PROG, f"--strides {args.strides}: must be >= 1")
    plants = [p.strip() for p in args.plants.split(",") if p.strip()]
    bad = [p for p in plants if p not in PLANTS]
    if bad or not plants:
        fail(PROG, f"--plants: unknown {bad}; allowed: {', '.join(PLANTS)}")
    configs = list(CONFIGS) if args.configs == ["all"] else args.configs
    try:
        overrides = parse_assignments(args.set, "--set")
        table = sim2sim_table(configs, plants, args.strides, overrides, None if args.quiet else _progress,
                              nominal=args.nominal)
    except ValueError as exc:  # --nominal: a configuration without sensors
        fail(PROG, str(exc))
    text = "\n".join(markdown_rows(table)) + "\n"
    if args.stability:
        rows = []
        for config_name in configs:  # the table's runs, in its order
            for plant in plants:
                rows.append(stability_one(config_name, plant, args.strides, overrides, nominal=args.nominal))
                if not args.quiet:
                    print(f"{PROG}: {config_name} on {rows[-1].plant}: stability in {rows[-1].wall:.1f} s",
                          file=sys.stderr, flush=True)
        text += "\n" + "\n".join(stability_markdown(rows)) + "\n"
    print(text, end="")
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(text)
    if args.figure:
        from slip_sim.figures.sim2sim import sim2sim_figure

        print(f"figure {sim2sim_figure(table, Path(args.figure))}")
    if not args.quiet:
        print(f"{PROG}: {len(table.rows)} runs in {table.wall:.0f} s", file=sys.stderr)
    return 0
