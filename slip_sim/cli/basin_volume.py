"""``slip-analyze basin-volume CONFIG ... | all``: the basin's volume in the full section by Monte Carlo.

The study is :mod:`slip_sim.analysis.basin_volume`; this module adds its subcommand to ``slip-analyze``
(:func:`add_parser`), runs it for each configuration, draws (:mod:`slip_sim.figures.basin_volume`) and
prints.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path
from typing import Any

from slip_sim.analysis.basin_cuts import check_points, parse_cuts, study_views, views_report
from slip_sim.analysis.basin_volume import (
    ALL_CONFIGS,
    HALF_WIDTHS,
    OUTSIDE,
    SAMPLERS,
    VolumeOutcome,
    VolumeRequest,
    markdown,
    parse_half_widths,
    run_volume_study,
)
from slip_sim.analysis.engines import ENGINES
from slip_sim.analysis.return_map import FixedPointError
from slip_sim.analysis.studies import ModelRequest, StudyInterrupted
from slip_sim.analysis.tick_loops import LOOPS
from slip_sim.closed_loop import registry
from slip_sim.config import config_dir, default_output, load_config
from slip_sim.progress import Progress

COMMAND = "basin-volume"
DEFAULT_ENGINE = "rk8"
MODEL_CHUNK, TICK_CHUNK = 256, 8  # samples per task: the stride engines' batches; a tick loop's ~1 s samples


def add_parser(sub: Any) -> None:
    """The ``basin-volume`` subcommand of ``slip-analyze``."""
    widths = ", ".join(f"{k} {v:g}" for k, v in HALF_WIDTHS.items())
    p = sub.add_parser(
        COMMAND,
        help="the basin of attraction's volume in the full section state space (Monte Carlo, 95 %% interval)",
        description="Samples in a box around the fixed point (every section component +- its half-width, user "
        "units; the layers' memory held at the fixed point unless given one) are iterated until they return to "
        "the fixed point's neighbourhood (the basin command's rule), fall, or reach --max-strides. Prints and "
        "writes the share that returns with its Wilson 95 %% interval, the volume in the box's units, the "
        "convergence with N and the return-time distribution: per configuration OUT/NAME/ (results.csv, "
        "summary.md, results.json), and OUT/summary.{md,csv,json}, OUT/figure.png. Resumable; a rerun with a "
        f"larger --samples computes only the new samples. Default half-widths: {widths}.",
        epilog="Examples: slip-analyze basin-volume config/biped.yaml --samples 4096 ; "
        "slip-analyze basin-volume all --samples 10000 --out runs/volumes",
    )
    p.add_argument("configs", nargs="+", metavar="CONFIG",
                   help="configuration files (or names in config/), or 'all': the four layered biped "
                   "configurations and Trunk-SLIP cases a-d and combined")
    p.add_argument("--samples", type=int, default=10_000, metavar="N", help="samples per configuration (default 10000)")
    p.add_argument("--max-strides", type=int, default=300, metavar="N",
                   help="strides to return (default 300, the basin command's and the thesis's rule)")
    p.add_argument("--half-width", action="append", default=[], metavar="NAME=VALUE",
                   help="box half-width of a section component (user units, > 0); also samples a held component")
    p.add_argument("--radius", action="append", default=[], metavar="NAME=VALUE",
                   help="neighbourhood half-width of a section component (user units; default the ch. 4 one)")
    p.add_argument("--sampler", choices=SAMPLERS, default="sobol",
                   help="sobol (scrambled, default: even coverage, unbiased) or uniform (independent points)")
    p.add_argument("--seed", type=int, default=0, help="sampler seed (default 0)")
    p.add_argument("--outside-domain", choices=OUTSIDE, default="reject",
                   help="a box reaching outside the model's domain (speed <= 0, a leg angle outside (0, 180) deg): "
                   "reject it (default, exit 2) or count its samples there as 'outside' (not in the basin)")
    p.add_argument("--engine", choices=ENGINES, default=DEFAULT_ENGINE,
                   help=f"stride engine (default {DEFAULT_ENGINE}: the fast RK8 scheme, whose verdicts agree with the "
                   "replica's on >= 99.5 %% of samples; fast = the biped's replica)")
    p.add_argument("--loop", choices=LOOPS, default="model",
                   help="what carries a sample from section to section: model (default: the stride map, --engine), "
                   "ticks (the biped's 1 kHz closed loop, torques held per tick, the layers fed the truth) or "
                   "sensed (that loop through the sensor models and the state estimator); the tick loops step the "
                   "accurate plant in Python, about 0.1 s a stride: use a few hundred samples and a lower "
                   "--max-strides. The box's centre is the model's fixed point in every case")
    p.add_argument("--sensors-from", metavar="CONFIG", default="",
                   help="--loop sensed: the sensors and estimator of this configuration (e.g. "
                   "config/biped_sensed.yaml, the nominal sensors) instead of the study configuration's own")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="override a configuration key")
    p.add_argument("--chunk", type=int, metavar="N",
                   help=f"samples per task (default {MODEL_CHUNK}; {TICK_CHUNK} with a tick --loop)")
    p.add_argument("--out", metavar="DIR", help=f"output directory (default {default_output('slip-basin-volume')})")
    p.add_argument("--fresh", action="store_true", help="discard the results already in --out")
    p.add_argument("--workers", type=int, metavar="N", help="local worker processes (default: every core)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="a Dask distributed cluster, e.g. tcp://127.0.0.1:8786")
    p.add_argument("--cut", action="append", default=[], metavar="X,Y",
                   help="a 2-D view to draw (OUT/NAME/cuts.png, cuts.json): the cut through the fixed point (the "
                   "basin command's slice, in this box, engine and rule) beside the projection of the samples; "
                   "default speed_mps,velocity_angle_deg and trunk_angle_deg,trunk_rate_deg_s; --loop model only")
    p.add_argument("--cut-points", type=int, default=40, metavar="N", help="the cut's grid, N x N (default 40)")
    p.add_argument("--json", action="store_true", help="print the summaries as JSON")
    p.add_argument("--no-plot", action="store_true", help="no figure.png")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")


def config_paths(items: list[str]) -> list[str]:
    if items == ["all"]:
        return [str(config_dir() / name) for name in ALL_CONFIGS]
    return items


def run(args: argparse.Namespace, prog: str) -> int:
    out = Path(args.out) if args.out else default_output("slip-basin-volume")
    done: list[tuple[str, VolumeOutcome]] = []
    for path in config_paths(args.configs):
        config = load_config(path)
        name = Path(config.source).stem
        names = registry.build(config).section_names
        cuts = parse_cuts(names, parse_half_widths(names, args.half_width), args.cut)  # checked before the study
        check_points(args.cut_points)
        request = VolumeRequest(
            ModelRequest(config.model, str(config.source), tuple(args.set), (), args.engine), samples=args.samples,
            max_strides=args.max_strides, half_widths=tuple(args.half_width), radius=tuple(args.radius),
            sampler=args.sampler, seed=args.seed, outside=args.outside_domain, loop=args.loop,
            chunk=args.chunk or (MODEL_CHUNK if args.loop == "model" else TICK_CHUNK), sensors_from=args.sensors_from)

        def progress(total: int, already: int, unit: str, name: str = name) -> Progress:
            return Progress(f"{prog} {COMMAND} {name}", total, already, unit, quiet=args.quiet)

        try:
            outcome = run_volume_study(request, out / name, fresh=args.fresh, workers=args.workers,
                                       scheduler=args.scheduler, progress=progress)
        except StudyInterrupted as exc:
            print(f"{prog}: interrupted: {exc.saved} of {exc.total} {exc.unit} saved in {exc.out}; "
                  "rerun the same command to resume", file=sys.stderr)
            return 130
        except FixedPointError as exc:
            print(f"{prog}: {name}: no fixed point ({exc}); skipped", file=sys.stderr)
            continue
        done.append((name, outcome))
        if not args.no_plot and args.loop == "model":
            _draw_cuts(name, outcome, cuts, args.cut_points)
        if not args.quiet:
            s = outcome.result.summary()
            print(f"{prog}: {name}: {100 * s['fraction']:.2f} % returned ({100 * s['fraction_95'][0]:.2f}-"
                  f"{100 * s['fraction_95'][1]:.2f}) of {s['samples']}, {outcome.seconds:.1f} s, {s['engine']} engine",
                  file=sys.stderr)
    if not done:
        return 1
    write_summaries(out, done)
    if not args.no_plot:
        from slip_sim.figures.basin_volume import volume_figure

        volume_figure([(name, o.result) for name, o in done], out / "figure.png")
    if args.json:
        print(json.dumps({name: o.report()["summary"] for name, o in done}, allow_nan=False))
        return 0
    print(markdown(done))
    engines = sorted({o.result.spec.engine_label for _, o in done})
    print(f"engine {', '.join(engines)}; per configuration {out}/NAME/results.csv; summary {out}/summary.md, "
          f"summary.csv, summary.json" + ("" if args.no_plot else f", figure {out / 'figure.png'}"))
    return 0


def _draw_cuts(name: str, outcome: VolumeOutcome, cuts: list[tuple[str, str]], points: int) -> None:
    """OUT/NAME/cuts.png and cuts.json: each cut beside the projection of the samples."""
    from slip_sim.figures.basin_volume import cuts_figure

    spec = outcome.result.spec
    views = study_views(spec, outcome.out, cuts, points)
    if views:
        cuts_figure(f"{name}: {spec.samples} samples, {spec.engine_label}", views, outcome.out / "cuts.png")
        (outcome.out / "cuts.json").write_text(json.dumps(views_report(views)) + "\n")


def write_summaries(out: Path, done: list[tuple[str, VolumeOutcome]]) -> None:
    """OUT/summary.md, summary.csv (one row per configuration) and summary.json."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.md").write_text(markdown(done) + "\n")
    reports = {name: o.report() for name, o in done}
    (out / "summary.json").write_text(json.dumps(reports, allow_nan=False) + "\n")
    fields = ["configuration", "samples", "returned", "fell", "neither", "outside", "fraction", "fraction_low",
              "fraction_high", "volume", "volume_low", "volume_high", "box_unit", "median_strides_to_return",
              "max_strides", "sampler", "seed", "engine", "max_abs_eigenvalue"]
    with (out / "summary.csv").open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=fields, lineterminator="\n")
        writer.writeheader()
        for name, report in reports.items():
            s = report["summary"]
            writer.writerow({"configuration": name, **{k: s.get(k) for k in fields if k in s},
                             "fraction_low": s["fraction_95"][0], "fraction_high": s["fraction_95"][1],
                             "volume_low": s["volume_95"][0], "volume_high": s["volume_95"][1]})
