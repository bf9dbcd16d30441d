"""``slip-analyze``: fixed points, parameter sweeps, basins of attraction and perturbation responses.

Examples::

    slip-analyze fixed-point actuated-slip
    slip-analyze fixed-point trunk-slip --config config/trunk_slip_case_c.yaml --json
    slip-analyze sweep actuated-slip --range relative_stiffness=10:30:41 --range landing_angle_deg=65:70:6
    slip-analyze min-cot --range relative_stiffness=10:30:21 --landing-angle 69 --mean-speed 1.1
    slip-analyze stability --range relative_stiffness=17:23:25 --landing-angle 69 --mean-speed 1 --cot 0.13
    slip-analyze basin trunk-slip --x speed=3.5:5.5:100 --y trunk_angle_deg=-20:40:100
    slip-analyze perturb biped --delta speed=-0.2 --strides 40

Studies (sweep, min-cot, stability, basin) write ``--out DIR``: ``study.json`` (the arguments),
``results.csv`` (appended as points finish; a rerun with the same arguments resumes), ``figure.png`` and,
with ``--json``, ``results.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from slip_sim.analysis import grid
from slip_sim.analysis.engines import ENGINES, EngineError, make_engine, resolve_engine
from slip_sim.analysis.parallel import ParallelError, SchedulerError, check_arguments
from slip_sim.analysis.reports import fixed_point_report
from slip_sim.analysis.return_map import FixedPoint, FixedPointError, find_fixed_point
from slip_sim.analysis.store import ResultStore, to_float
from slip_sim.cli.common import EXIT_FAILED, EXIT_USAGE, OneLineParser, exit_quietly_on_closed_pipe, fail
from slip_sim.config import MODELS, ConfigError, ModelConfig, load_config, parse_assignments
from slip_sim.models import registry
from slip_sim.progress import Progress

PROG = "slip-analyze"
EXIT_INTERRUPTED = 130

def _model_arguments(p: argparse.ArgumentParser, model: bool = True, engine: bool = True) -> None:
    if model:
        p.add_argument("model", choices=MODELS, metavar="MODEL", help=f"one of: {', '.join(MODELS)}")
    p.add_argument("--config", metavar="FILE", help="YAML configuration (default: the model's file in config/)")
    p.add_argument(
        "--set", action="append", default=[], metavar="NAME=VALUE",
        help="override a configuration key (the YAML key, e.g. relative_stiffness=12 or landing_angle_deg=66)",
    )
    p.add_argument(
        "--guess", action="append", default=[], metavar="NAME=VALUE",
        help="fixed-point guess component (e.g. speed=0.97); defaults come from the configuration",
    )
    if not engine:
        return
    p.add_argument("--engine", choices=ENGINES, default="auto",
                   help="stride engine: accurate (the models' own stride maps), fast (slip_sim.fast, numba), "
                   "auto (fast if slip_sim.fast imports and supports the model, else accurate; default)")


def _study_arguments(p: argparse.ArgumentParser, command: str) -> None:
    p.add_argument("--out", metavar="DIR", help=f"study directory (default: ./slip-{command}-MODEL); rerunning "
                   "the same command resumes from its results.csv")
    p.add_argument("--fresh", action="store_true", help="discard the results already in --out")
    p.add_argument("--workers", type=int, metavar="N",
                   help="local worker processes (default: every core; 1 = in this process)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on a Dask distributed cluster, e.g. tcp://127.0.0.1:8786 (instead of local processes)")
    p.add_argument("--json", action="store_true", help="also write results.json and print it")
    p.add_argument("--no-plot", action="store_true", help="no figure.png")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")


def _sweep_arguments(p: argparse.ArgumentParser, *, ranges_required: bool) -> None:
    p.add_argument("--range", action="append", default=[], required=ranges_required, metavar="KEY=START:STOP:N",
                   help="a configuration key over N values from START to STOP (or KEY=V1,V2,...); the first "
                   "range is the continuation axis (each point starts from the previous point's fixed point)")
    p.add_argument("--chain-length", type=int, default=0, metavar="N",
                   help="continuation chains of N points along the first axis (default 0: the whole axis; "
                   "1: every point starts from the configured guess). Chains run in parallel")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog=PROG,
        description="Periodic orbits and their stability for actuated-SLIP (thesis ch. 2-3), "
        "Trunk-SLIP (ch. 4) and the extended Trunk-SLIP biped (ch. 5): single fixed points, parameter "
        "sweeps, the thesis's constrained studies, basins of attraction and perturbation responses.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True, parser_class=OneLineParser)
    fp = sub.add_parser(
        "fixed-point",
        help="find a periodic orbit by Newton's method and report its eigenvalues, CoT and speed",
        description="Find the fixed point of the stride-to-stride (Poincare) map by Newton's method with a "
        "line search, then its central-difference Jacobian, eigenvalues, contraction constant (eq 3.4, "
        "2-D models), mechanical cost of transport, mean speed, stride time and length. "
        "Angles are in degrees at this interface except actuated-SLIP's velocity_angle_rad.",
        epilog="Examples: slip-analyze fixed-point actuated-slip --set relative_stiffness=12 ; "
        "slip-analyze fixed-point trunk-slip --config config/trunk_slip_case_c.yaml --json",
    )
    _model_arguments(fp, engine=False)  # the fixed point uses the model's own stride map
    fp.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    fp.add_argument("--quiet", action="store_true", help="no progress on stderr")

    sw = sub.add_parser(
        "sweep",
        help="fixed point, max|eig|, contraction, CoT and mean speed over a grid of configuration values",
        description="At every point of a grid of configuration values: the fixed point (Newton, continuation "
        "along the first --range), max |eigenvalue|, contraction (2-D models), mechanical CoT, mean speed. "
        "Constrained studies: --free KEY unknowns solved together with as many --target QUANTITY=VALUE "
        "equations (a ranged target is one more grid axis); --minimize QUANTITY --over KEY=START:STOP:N "
        "scans KEY at every grid point and keeps the smallest objective (--stable: among stable solutions), "
        "refined by bisection to the edge of the admissible set or by golden section. Quantities: "
        f"{', '.join(grid.STRIDE_QUANTITIES)}, a section component; --minimize also takes "
        f"{', '.join(grid.STABILITY_QUANTITIES)}.",
        epilog="Examples: slip-analyze sweep actuated-slip --range relative_stiffness=10:30:41 "
        "--range landing_angle_deg=65:70:6 ; slip-analyze sweep actuated-slip --range relative_stiffness=17:23:25 "
        "--set landing_angle_deg=69 --free hip_torque --free damping_ratio --target mean_speed=1 "
        "--target cost_of_transport=0.13",
    )
    _model_arguments(sw)
    _sweep_arguments(sw, ranges_required=False)
    sw.add_argument("--free", action="append", default=[], metavar="KEY",
                    help="a configuration key solved for (starts from its configured value)")
    sw.add_argument("--target", action="append", default=[], metavar="QUANTITY=VALUE",
                    help="an equation for the free keys, e.g. mean_speed=1.1 (or QUANTITY=START:STOP:N: a grid axis)")
    sw.add_argument("--minimize", metavar="QUANTITY", help="minimise this quantity over --over at every grid point")
    sw.add_argument("--over", metavar="KEY=START:STOP:N", help="the key scanned by --minimize (with continuation)")
    sw.add_argument("--stable", action="store_true", help="--minimize among stable solutions only (max|eig| < 1)")
    sw.add_argument("--refine", type=int, default=8, metavar="N",
                    help="refinement steps of the minimum (bisection / golden section; default 8)")
    _study_arguments(sw, "sweep")

    mc = sub.add_parser(
        "min-cot",
        help="actuated-SLIP: minimum CoT over stable (hip torque, damping) at fixed landing angle and mean speed "
        "(thesis Figs 2.3-2.6)",
        description="The lowest mechanical cost of transport of stable actuated-SLIP orbits at a fixed landing "
        "angle and mean forward speed, versus the --range keys (thesis Figs 2.3-2.6). At each grid point the "
        "damping ratio zeta is scanned (--over) and at each zeta the hip torque tau and the fixed point are "
        "solved so that the mean speed is the target; the minimum over the stable solutions is refined by "
        "bisection to the stability edge (where the thesis's minimisers sit). Equivalent to: sweep "
        "actuated-slip --free hip_torque --target mean_speed=U --minimize cost_of_transport --over ... "
        "--stable --chain-length 1.",
        epilog="Example (Fig 2.3): slip-analyze min-cot --range relative_stiffness=10:30:21 --landing-angle 69 "
        "--mean-speed 1.1 --set step=5e-3",
    )
    _model_arguments(mc, model=False)
    _sweep_arguments(mc, ranges_required=True)
    mc.add_argument("--landing-angle", type=float, metavar="DEG", help="beta (deg; default: the configuration's)")
    mc.add_argument("--mean-speed", required=True, metavar="U", help="mean forward speed (or START:STOP:N)")
    mc.add_argument("--over", default="damping_ratio=1.5:0.05:30", metavar="KEY=START:STOP:N",
                    help="the scanned key (default damping_ratio=1.5:0.05:30, from stable to unstable)")
    mc.add_argument("--refine", type=int, default=8, metavar="N", help="bisection steps to the edge (default 8)")
    _study_arguments(mc, "min-cot")

    st = sub.add_parser(
        "stability",
        help="actuated-SLIP: stability versus the --range keys at fixed landing angle, mean speed and CoT "
        "(thesis Figs 3.2-3.8)",
        description="max |eigenvalue| (the perturbation decay constant) and the contraction constant of the "
        "actuated-SLIP orbits with a given mean forward speed and mechanical CoT, versus the --range keys "
        "(thesis Figs 3.2-3.8): at each grid point the hip torque tau, the damping ratio zeta and the fixed "
        "point are solved together, with continuation along the first range. Equivalent to: sweep "
        "actuated-slip --free hip_torque --free damping_ratio --target mean_speed=U --target cost_of_transport=C.",
        epilog="Example (Fig 3.2): slip-analyze stability --range relative_stiffness=17:23:25 --landing-angle 69 "
        "--mean-speed 1 --cot 0.13",
    )
    _model_arguments(st, model=False)
    _sweep_arguments(st, ranges_required=True)
    st.add_argument("--landing-angle", type=float, metavar="DEG", help="beta (deg; default: the configuration's)")
    st.add_argument("--mean-speed", required=True, metavar="U", help="mean forward speed (or START:STOP:N)")
    st.add_argument("--cot", required=True, metavar="C", help="mechanical cost of transport (or START:STOP:N)")
    _study_arguments(st, "stability")

    ba = sub.add_parser(
        "basin",
        help="a 2-D slice of the basin of attraction (thesis Figs 4.8, 4.9, 5.7)",
        description="Initial conditions on a grid of two section components (user units; the others at the "
        "fixed point) are iterated; one is in the basin if it returns to the neighbourhood of the fixed "
        "point within --max-strides strides. Default neighbourhood (thesis ch. 4): |dv| < 0.05 m/s "
        "(actuated-SLIP: 0.05 in its dimensionless speed), |d delta| < 0.035 rad, |d alpha| < 0.018 rad, "
        "|d alpha_dot| < 0.018 rad/s; other components unbounded (--radius sets any, in user units).",
        epilog="Example: slip-analyze basin trunk-slip --x speed=3.5:5.5:100 --y trunk_angle_deg=-20:40:100",
    )
    _model_arguments(ba)
    ba.add_argument("--x", required=True, metavar="NAME=START:STOP:N", help="first section component and its grid")
    ba.add_argument("--y", required=True, metavar="NAME=START:STOP:N", help="second section component and its grid")
    ba.add_argument("--max-strides", type=int, default=300, metavar="N", help="strides to return (default 300)")
    ba.add_argument("--radius", action="append", default=[], metavar="NAME=VALUE",
                    help="neighbourhood half-width of a section component (user units)")
    ba.add_argument("--chunk", type=int, metavar="N",
                    help="initial conditions per task (default 8 accurate, 256 fast); results do not depend on it")
    _study_arguments(ba, "basin")

    pe = sub.add_parser(
        "perturb",
        help="the section states stride by stride after a perturbation of the fixed point (Figs 5.6, 5.9, 5.10)",
        description="From the fixed point: --at-stride unperturbed strides, the perturbation added to that "
        "section (user units), then strides until --strides or a fall. Writes results.csv and figure.png "
        "to --out and prints the table; recovery = the first section from which all later ones stay in "
        "the ch. 4 neighbourhood.",
        epilog="Example (Fig 5.6): slip-analyze perturb biped --delta speed=-0.2 --at-stride 2 --strides 30",
    )
    _model_arguments(pe)
    pe.add_argument("--delta", action="append", default=[], required=True, metavar="NAME=VALUE",
                    help="perturbation of a section component (user units), e.g. speed=-0.2")
    pe.add_argument("--strides", type=int, default=30, metavar="N", help="strides in all (default 30)")
    pe.add_argument("--at-stride", type=int, default=2, metavar="K",
                    help="perturb the section that ends stride K (default 2, as in Fig 5.6)")
    pe.add_argument("--radius", action="append", default=[], metavar="NAME=VALUE",
                    help="neighbourhood half-width of a section component (user units)")
    pe.add_argument("--out", metavar="DIR", help="output directory (default: ./slip-perturb-MODEL)")
    pe.add_argument("--json", action="store_true", help="also write results.json and print it")
    pe.add_argument("--no-plot", action="store_true", help="no figure.png")
    pe.add_argument("--quiet", action="store_true", help="no progress on stderr")

    re = sub.add_parser(
        "reproduce",
        help="regenerate the thesis figures the models support: PNG + CSV each (Figs 2.3-2.6, 3.2-3.8, 4.6-4.9, "
        "5.6-5.14)",
        description="Run the studies behind each named thesis figure (resumable, shared between figures, in "
        "OUT/studies/) and draw it with the thesis's axes, reference lines and biological shaded regions: "
        "OUT/fig_N_M.png, OUT/fig_N_M.csv (every row of its studies) and OUT/index.md (each figure with what "
        "the thesis claims and what the data say). A failed figure is reported and the others go on. "
        "`reproduce all` takes about half an hour on 2 cores; --quick runs coarse grids in a few minutes.",
        epilog="Examples: slip-analyze reproduce 2.3 ; slip-analyze reproduce all --out figures ; "
        "slip-analyze reproduce --list",
    )
    re.add_argument("figures", nargs="*", metavar="FIGURE", help="figure numbers such as 2.3 or 5.14, or all")
    re.add_argument("--list", action="store_true", help="list the supported figures and exit")
    re.add_argument("--out", default="slip-reproduce", metavar="DIR",
                    help="output directory (default ./slip-reproduce)")
    re.add_argument("--quick", action="store_true", help="coarse grids (minutes for all; for tests and a first look)")
    re.add_argument("--workers", type=int, metavar="N", help="local worker processes per study (default: every core)")
    re.add_argument("--fresh", action="store_true", help="recompute the studies instead of resuming them")
    return parser


def print_table(report: dict[str, Any]) -> None:
    print(f"{report['model']} fixed point ({report['config']})")
    print(f"  converged in {report['newton_iterations']} Newton steps, residual {report['residual']:.2e}")
    for name, value in report["fixed_point"].items():
        print(f"  {name:28s} {value: .6f}")
    eig = ", ".join(f"{re:+.5f}{im:+.5f}j" if im else f"{re:+.5f}" for re, im in report["eigenvalues"])
    print(f"  eigenvalues                  {eig}")
    print(f"  max |eigenvalue|             {report['max_abs_eigenvalue']:.5f}"
          f"  ({'stable' if report['max_abs_eigenvalue'] < 1 else 'UNSTABLE'})")
    if "contraction" in report:
        print(f"  contraction r (eq 3.4)       {report['contraction']:.5f}")
    print(f"  cost of transport            {report['cost_of_transport']:.5f}")
    print(f"  mean speed                   {report['mean_speed']:.5f}")
    print(f"  stride time / length         {report['stride_time']:.5f} / {report['stride_length']:.5f}")


def run_fixed_point(args: argparse.Namespace) -> int:
    overrides = parse_assignments(args.set, "--set")
    guesses = parse_assignments(args.guess, "--guess")
    config = load_config(args.config, model=args.model, overrides=overrides, guess_overrides=guesses)
    sim = registry.build(config)
    guess = registry.to_internal(sim, config.guess)

    def progress(iteration: int, norm: float) -> None:
        if not args.quiet:
            print(f"{PROG}: Newton step {iteration}: residual {norm:.3e}", file=sys.stderr)

    try:
        fp = find_fixed_point(sim.stride, guess, progress=progress)
    except FixedPointError as exc:
        if args.json:
            print(json.dumps({"model": config.model, "converged": False, "reason": str(exc)}))
        print(f"{PROG}: no fixed point: {exc}", file=sys.stderr)
        return EXIT_FAILED
    report = fixed_point_report(config, sim, fp)
    if args.json:
        print(json.dumps(report))
    else:
        print_table(report)
    return 0


# studies ----------------------------------------------------------------------------------------


class Prepared:
    """The loaded base configuration of a study: config, simulator, guess, configuration text, engine."""

    def __init__(self, args: argparse.Namespace, model: str, extra_sets: dict[str, object] | None = None) -> None:
        self.overrides: dict[str, object] = dict(parse_assignments(args.set, "--set"))
        for key, value in (extra_sets or {}).items():
            self.overrides.setdefault(key, value)
        guesses = parse_assignments(args.guess, "--guess")
        self.config: ModelConfig = load_config(args.config, model=model, overrides=self.overrides,
                                               guess_overrides=guesses)
        self.model = self.config.model
        self.sim: Any = registry.build(self.config)
        self.guess = registry.to_internal(self.sim, self.config.guess)
        try:
            self.config_text = Path(self.config.source).read_text()
        except OSError as exc:
            raise ConfigError(f"{self.config.source}: cannot read ({exc.strerror})") from None
        try:
            self.engine = resolve_engine(self.sim, args.engine)
        except EngineError as exc:
            raise ConfigError(str(exc)) from None
        self.names: tuple[str, ...] = tuple(self.sim.section_names)
        self.degrees: tuple[bool, ...] = tuple(self.sim.section_in_degrees)

    def sets(self) -> tuple[tuple[str, object], ...]:
        return tuple(sorted(self.overrides.items()))


def _out_dir(args: argparse.Namespace, command: str, model: str) -> Path:
    return Path(args.out) if args.out else Path(f"slip-{command}-{model}")


def _progress(args: argparse.Namespace, total: int, done: int, unit: str) -> Any:
    return Progress(f"{PROG} {args.command}", total, done, unit, quiet=args.quiet)


def _target_names(prep: Prepared) -> tuple[str, ...]:
    return (*grid.STRIDE_QUANTITIES, *prep.names)


def _resolve_quantity(prep: Prepared, name: str, flag: str, extra: tuple[str, ...] = ()) -> str:
    allowed = (*grid.STRIDE_QUANTITIES, *extra)
    if name in allowed:
        return name
    try:
        return grid.resolve_section_name(prep.names, name, flag)
    except ConfigError:
        raise ConfigError(
            f"{flag} {name}: unknown quantity; allowed: {', '.join((*allowed, *prep.names))}"
        ) from None


def build_sweep_spec(
    args: argparse.Namespace, prep: Prepared, *, command: str, free: Sequence[str], target_items: Sequence[str],
    minimize: str | None, over: str | None, stable: bool, refine: int,
) -> Any:
    from slip_sim.analysis.constrained import ModelFactory
    from slip_sim.analysis.sweep import SweepSpec

    config = prep.config
    axes: list[grid.Axis] = []
    kinds: list[str] = []
    used: set[str] = set()
    for item in args.range:
        axis = grid.parse_axis(item, "--range")
        grid.check_key(config, axis.name, "--range")
        if axis.name in used:
            raise ConfigError(f"--range {axis.name}: given twice")
        if axis.name in parse_assignments(args.set, "--set"):
            raise ConfigError(f"--range {axis.name}: also given with --set (give one)")
        used.add(axis.name)
        axes.append(axis)
        kinds.append("key")
    targets: list[tuple[str, float]] = []
    for item in target_items:
        name, value, axis_t = grid.parse_value_or_axis(item, "--target")
        name = _resolve_quantity(prep, name, "--target")
        if name in {t for t, _ in targets} or f"target:{name}" in used:
            raise ConfigError(f"--target {name}: given twice")
        used.add(f"target:{name}")
        if axis_t is not None:
            axes.append(grid.Axis(name, axis_t.values))
            kinds.append("target")
        else:
            assert value is not None
            targets.append((name, value))
    free = tuple(free)
    for key in free:
        grid.check_key(config, key, "--free")
        if key in used:
            raise ConfigError(f"--free {key}: is also a --range axis")
        if free.count(key) > 1:
            raise ConfigError(f"--free {key}: given twice")
    n_targets = len(targets) + kinds.count("target")
    if len(free) != n_targets:
        raise ConfigError(f"{len(free)} --free key(s) need as many --target equations (got {n_targets})")
    over_axis = None
    if minimize is not None:
        minimize = _resolve_quantity(prep, minimize, "--minimize", grid.STABILITY_QUANTITIES)
        if minimize in ("contraction", "area_ratio") and len(prep.names) != 2:
            raise ConfigError(f"--minimize {minimize}: only for 2-D section maps (actuated-slip)")
        if over is None:
            raise ConfigError("--minimize needs --over KEY=START:STOP:N")
        over_axis = grid.parse_axis(over, "--over")
        grid.check_key(config, over_axis.name, "--over")
        if over_axis.name in used or over_axis.name in free:
            raise ConfigError(f"--over {over_axis.name}: is also a --range axis or a --free key")
        if refine < 0:
            raise ConfigError(f"--refine {refine}: must be >= 0")
    elif over is not None:
        raise ConfigError("--over needs --minimize QUANTITY")
    if not axes:
        raise ConfigError("give at least one --range KEY=START:STOP:N (or a ranged --target)")
    if args.chain_length < 0:
        raise ConfigError(f"--chain-length {args.chain_length}: must be >= 0")
    factory = ModelFactory(prep.model, prep.config_text, prep.sets(), prep.engine)
    for axis, kind in zip(axes, kinds, strict=True):  # every value of every key axis must be valid
        if kind == "key":
            for value in axis.values:
                factory.config({axis.name: value})
    if over_axis is not None:
        for value in over_axis.values:
            factory.config({over_axis.name: value})
    current = grid.current_values(config)
    base_guess = (*(float(v) for v in prep.guess), *(float(current[k.split(".")[-1]]) for k in free))
    return SweepSpec(
        command=command, model=prep.model, config_text=prep.config_text, config_source=config.source,
        sets=prep.sets(), section_names=prep.names, section_in_degrees=prep.degrees, base_guess=base_guess,
        axes=tuple(axes), axis_kinds=tuple(kinds), free=free, targets=tuple(targets), minimize=minimize,
        over=over_axis, stable_only=stable, refine=refine, engine=prep.engine, chain_length=args.chain_length,
    )


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return "-" if math.isnan(value) else f"{value:.6g}"
    if value is None:
        return "-"
    return str(value)


def print_sweep(spec: Any, rows: Sequence[dict[str, Any]], summary: dict[str, Any]) -> None:
    cols = [spec.axis_column(a, k) for a, k in zip(spec.axes, spec.axis_kinds, strict=True)]
    if spec.over is not None:
        cols.append(spec.over.name)
    cols += list(spec.free)
    cols += ["max_abs_eigenvalue", *(["contraction"] if len(spec.section_names) == 2 else []),
             "cost_of_transport", "mean_speed", "status"]
    if spec.minimize is not None:
        cols.append("bound")
    width = max(12, *(len(c) for c in cols))
    limit = 200
    print("  ".join(f"{c:>{width}s}" for c in cols))
    for row in rows[:limit]:
        print("  ".join(f"{_fmt(row.get(c)):>{width}s}" for c in cols))
    if len(rows) > limit:
        print(f"... {len(rows) - limit} more rows in results.csv")
    print(f"{summary['points']} points: {summary['converged']} converged, {summary['stable']} stable")
    along = summary.get("along")
    for line in summary.get("lines", []):
        where = ", ".join(f"{k}={v:g}" for k, v in line["at"].items())
        prefix = f"  [{where}] " if where else "  "
        bands = line["stable_band"]
        if bands:
            text = ", ".join(f"{a:.4g} .. {b:.4g}" for a, b in bands)
            print(f"{prefix}stable (max|eig| < 1, interpolated) for {along} in {text}")
        else:
            print(f"{prefix}no stable point along {along}")
        if "min_max_abs_eigenvalue" in line:
            m = line["min_max_abs_eigenvalue"]
            print(f"{prefix}smallest max|eig| {m['value']:.5g} at {along}={m[along]:g}")
        if "min_contraction" in line:
            m = line["min_contraction"]
            print(f"{prefix}smallest contraction r {m['value']:.5g} at {along}={m[along]:g}")
        if "min_objective" in line:
            m = dict(line["min_objective"])
            value, x = m.pop("value"), m.pop(along)
            extra = ", ".join(f"{k}={v:.5g}" for k, v in m.items())
            print(f"{prefix}smallest {spec.minimize} {value:.5g} at {along}={x:g} ({extra})")


def _run_resumable(args: argparse.Namespace, store: Any, total: int, unit: str, out: Any,
                   work: Callable[[Any], Any]) -> tuple[Any, float] | None:
    """Open the study's store, run ``work(progress)``; on Ctrl-C close the store (the finished points
    are kept), say how to resume and return None; else (its result, wall seconds)."""
    store.open()
    progress = _progress(args, total, len(store.rows), unit)
    start = time.perf_counter()
    try:
        result = work(progress)
    except KeyboardInterrupt:
        store.close()
        print(f"{PROG}: interrupted: {len(store.rows)} of {total} {unit} saved in {out}; "
              "rerun the same command to resume", file=sys.stderr)
        return None
    return result, time.perf_counter() - start


def run_sweep_command(args: argparse.Namespace, spec: Any, prep: Prepared) -> int:
    from slip_sim.analysis.sweep import run_sweep, summarise

    check_arguments(args.workers, args.scheduler)
    out = _out_dir(args, args.command, prep.model)
    store = ResultStore(out, spec.study(), spec.columns(), fresh=args.fresh)
    outcome = _run_resumable(args, store, spec.size, "points", out, lambda progress: run_sweep(
        spec, store, workers=args.workers, scheduler=args.scheduler, progress=progress))
    if outcome is None:
        return EXIT_INTERRUPTED
    run, elapsed = outcome
    summary = summarise(spec, run.rows)
    summary.update({"computed": run.computed, "reused": run.reused, "seconds": elapsed, "ran_on": run.runner,
                    "engine": spec.engine})
    if not args.no_plot and spec.axes:
        from slip_sim.figures.studies import sweep_figure

        sweep_figure(spec, prep.config, run.rows, out / "figure.png")
    if args.json:
        report = {"study": spec.study(), "summary": summary, "rows": _jsonable(run.rows)}
        text = json.dumps(report, allow_nan=False)
        (out / "results.json").write_text(text + "\n")
        print(text)
    else:
        print_sweep(spec, run.rows, summary)
        print(f"computed {run.computed} points, reused {run.reused}, on {run.runner}, {elapsed:.1f} s "
              f"({spec.engine} engine); results in {out / 'results.csv'}"
              + ("" if args.no_plot else f", figure {out / 'figure.png'}"))
    return 0


def _jsonable(value: Any) -> Any:
    if isinstance(value, float):
        return None if not math.isfinite(value) else value
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return _jsonable(value.item())
    return value


def run_sweep_args(args: argparse.Namespace) -> int:
    prep = Prepared(args, args.model)
    spec = build_sweep_spec(args, prep, command="sweep", free=args.free, target_items=args.target,
                            minimize=args.minimize, over=args.over, stable=args.stable, refine=args.refine)
    return run_sweep_command(args, spec, prep)


def _preset_sets(args: argparse.Namespace) -> dict[str, object]:
    ranged = {grid.parse_axis(item, "--range").name for item in args.range}
    if args.landing_angle is not None:
        if "landing_angle_deg" in ranged:
            raise ConfigError("--landing-angle: landing_angle_deg is also a --range axis (give one)")
        return {"landing_angle_deg": args.landing_angle}
    return {}


def run_min_cot(args: argparse.Namespace) -> int:
    prep = Prepared(args, "actuated-slip", _preset_sets(args))
    spec = build_sweep_spec(
        args, prep, command="min-cot", free=("hip_torque",), target_items=(f"mean_speed={args.mean_speed}",),
        minimize="cost_of_transport", over=args.over, stable=True, refine=args.refine,
    )
    if not args.chain_length:
        from dataclasses import replace

        spec = replace(spec, chain_length=1)  # each point's zeta scan starts from the configured guess
    return run_sweep_command(args, spec, prep)


def run_stability(args: argparse.Namespace) -> int:
    prep = Prepared(args, "actuated-slip", _preset_sets(args))
    spec = build_sweep_spec(
        args, prep, command="stability", free=("hip_torque", "damping_ratio"),
        target_items=(f"mean_speed={args.mean_speed}", f"cost_of_transport={args.cot}"),
        minimize=None, over=None, stable=False, refine=0,
    )
    return run_sweep_command(args, spec, prep)


def _radius(prep: Prepared, items: Sequence[str]) -> tuple[float, ...]:
    from slip_sim.analysis.basin import default_radius

    radius = list(default_radius(prep.names))
    for name, value in grid.parse_named(items, "--radius").items():
        resolved = grid.resolve_section_name(prep.names, name, "--radius")
        if not value > 0:
            raise ConfigError(f"--radius {name}={value:g}: must be > 0")
        i = prep.names.index(resolved)
        radius[i] = grid.user_to_internal(prep.degrees[i], value)
    return tuple(radius)


def _fixed_point(prep: Prepared) -> FixedPoint | None:
    engine = make_engine(prep.sim, prep.engine)
    try:
        return find_fixed_point(engine.stride, prep.guess)
    except FixedPointError as exc:
        print(f"{PROG}: no fixed point: {exc}", file=sys.stderr)
        return None


def run_basin(args: argparse.Namespace) -> int:
    from slip_sim.analysis.basin import BasinSpec
    from slip_sim.analysis.basin import run_basin as basin_run

    prep = Prepared(args, args.model)
    axes = []
    for flag, item in (("--x", args.x), ("--y", args.y)):
        axis = grid.parse_axis(item, flag)
        axes.append(grid.Axis(grid.resolve_section_name(prep.names, axis.name, flag), axis.values))
    if axes[0].name == axes[1].name:
        raise ConfigError(f"--x and --y are both {axes[0].name}")
    if args.max_strides < 1:
        raise ConfigError(f"--max-strides {args.max_strides}: must be >= 1")
    chunk = args.chunk if args.chunk is not None else (256 if prep.engine == "fast" else 8)
    if chunk < 1:
        raise ConfigError(f"--chunk {chunk}: must be >= 1")
    radius = _radius(prep, args.radius)
    check_arguments(args.workers, args.scheduler)
    fp = _fixed_point(prep)
    if fp is None:
        return EXIT_FAILED
    spec = BasinSpec(
        model=prep.model, config_text=prep.config_text, sets=prep.sets(), section_names=prep.names,
        section_in_degrees=prep.degrees, x=axes[0], y=axes[1], center=tuple(float(v) for v in fp.section),
        radius=radius, max_strides=args.max_strides, engine=prep.engine, chunk=chunk,
    )
    out = _out_dir(args, "basin", prep.model)
    store = ResultStore(out, spec.study(), spec.columns(), fresh=args.fresh)
    outcome = _run_resumable(args, store, spec.size, "initial conditions", out, lambda progress: basin_run(
        spec, store, workers=args.workers, scheduler=args.scheduler, progress=progress))
    if outcome is None:
        return EXIT_INTERRUPTED
    result, elapsed = outcome
    rows = store.sorted_rows()
    fell = np.zeros_like(result.mask)
    for row in rows:
        if to_float(row["returned_at"]) < 0:
            fell[int(row["iy"]), int(row["ix"])] = True
    returned = result.returned_at[result.mask]
    ux, uy = grid.section_unit(prep.model, spec.x.name), grid.section_unit(prep.model, spec.y.name)
    fixed_user = registry.to_user(prep.sim, fp.section)
    summary: dict[str, Any] = {
        "fixed_point": fixed_user, "max_abs_eigenvalue": fp.max_abs_eigenvalue,
        "radius": {n: (grid.internal_to_user(d, r) if math.isfinite(r) else None)
                   for n, d, r in zip(prep.names, prep.degrees, radius, strict=True)},
        "area": result.area, "area_unit": f"{ux} x {uy}", "fraction": result.fraction, "cell": result.cell,
        "in_basin": int(result.mask.sum()), "fell": int(fell.sum()),
        "neither": int(result.mask.size - result.mask.sum() - fell.sum()),
        "median_strides_to_return": float(np.median(returned)) if returned.size else None,
        "computed": result.computed, "reused": result.reused, "seconds": elapsed, "ran_on": result.runner,
        "engine": prep.engine,
    }
    if not args.no_plot:
        from slip_sim.figures.studies import basin_figure

        basin_figure(spec, result, out / "figure.png", fell=fell)
    if args.json:
        report = {"study": spec.study(), "summary": summary, "x": spec.x.as_json(), "y": spec.y.as_json(),
                  "returned_at": result.returned_at.tolist()}
        text = json.dumps(_jsonable(report), allow_nan=False)
        (out / "results.json").write_text(text + "\n")
        print(text)
    else:
        print(f"{prep.model} basin slice {spec.x.name} x {spec.y.name} ({spec.x.size} x {spec.y.size} initial "
              f"conditions, {spec.max_strides} strides)")
        print("  fixed point " + ", ".join(f"{k}={v:.6g}" for k, v in fixed_user.items())
              + f"; max|eig| {fp.max_abs_eigenvalue:.4f}")
        print(f"  in basin {summary['in_basin']}, fell {summary['fell']}, neither {summary['neither']}")
        print(f"  basin area {result.area:.6g} {ux} x {uy} ({100 * result.fraction:.2f} % of the grid, "
              f"cell {result.cell:.4g})")
        print(f"computed {result.computed}, reused {result.reused}, on {result.runner}, {elapsed:.1f} s "
              f"({prep.engine} engine); results in {out / 'results.csv'}"
              + ("" if args.no_plot else f", figure {out / 'figure.png'}"))
    return 0


def run_perturb(args: argparse.Namespace) -> int:
    import csv

    from slip_sim.analysis.perturb import columns, perturbation_response
    from slip_sim.analysis.store import STUDY_FILE, cell

    prep = Prepared(args, args.model)
    deltas: dict[str, float] = {}
    for name, value in grid.parse_named(args.delta, "--delta").items():
        deltas[grid.resolve_section_name(prep.names, name, "--delta")] = value
    if args.strides < 1:
        raise ConfigError(f"--strides {args.strides}: must be >= 1")
    if not 0 <= args.at_stride <= args.strides:
        raise ConfigError(f"--at-stride {args.at_stride}: must be between 0 and --strides {args.strides}")
    radius = _radius(prep, args.radius)
    out = _out_dir(args, "perturb", prep.model)
    study = out / STUDY_FILE
    if study.exists():
        try:
            command = json.loads(study.read_text()).get("spec", {}).get("command")
        except (OSError, json.JSONDecodeError):
            command = None
        if command != "perturb":
            raise ConfigError(f"--out {out} holds a {command or 'different'} study; use another --out")
    fp = _fixed_point(prep)
    if fp is None:
        return EXIT_FAILED
    engine = make_engine(prep.sim, prep.engine)
    result = perturbation_response(engine, prep.sim, fp.section, deltas, strides=args.strides,
                                   at_stride=args.at_stride, radius=radius)
    out.mkdir(parents=True, exist_ok=True)
    spec = {"command": "perturb", "model": prep.model, "set": [list(kv) for kv in prep.sets()],
            "delta": deltas, "strides": args.strides, "at_stride": args.at_stride, "engine": prep.engine}
    study.write_text(json.dumps({"spec": spec}, indent=1, sort_keys=True) + "\n")
    cols = columns(prep.names)
    with (out / "results.csv").open("w", newline="") as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(cols)
        for row in result.rows:
            writer.writerow([cell(row.get(c)) for c in cols])
    center_user = [grid.internal_to_user(d, float(v)) for d, v in zip(prep.degrees, fp.section, strict=True)]
    radius_user = [grid.internal_to_user(d, r) if math.isfinite(r) else math.inf
                   for d, r in zip(prep.degrees, radius, strict=True)]
    if not args.no_plot:
        from slip_sim.figures.studies import perturb_figure

        perturb_figure(prep.model, prep.names, result.rows, center_user, radius_user, args.at_stride,
                       out / "figure.png", fell_at=result.fell_at,
                       title=", ".join(f"{k} {v:+g}" for k, v in deltas.items()))
    summary = {"fixed_point": registry.to_user(prep.sim, fp.section), "delta": deltas,
               "fell_at": result.fell_at, "fall_reason": result.fall_reason,
               "recovered_at": result.recovered_at, "recovery_time": result.recovery_time}
    if args.json:
        text = json.dumps(_jsonable({"study": spec, "summary": summary, "rows": result.rows}), allow_nan=False)
        (out / "results.json").write_text(text + "\n")
        print(text)
        return 0
    shown = ["stride", "time", *prep.names, "in_neighbourhood"]
    print("  ".join(f"{c:>14s}" for c in shown))
    for row in result.rows:
        print("  ".join(f"{_fmt(row.get(c)):>14s}" for c in shown))
    if result.fell_at is not None:
        print(f"fell in stride {result.fell_at} ({result.fall_reason})")
    elif result.recovered_at is not None:
        unit = "(dimensionless time)" if prep.model == "actuated-slip" else "s"
        print(f"recovered: in the neighbourhood from section {result.recovered_at} on, "
              f"{result.recovery_time:.4g} {unit} after the perturbation")
    else:
        print(f"not back in the neighbourhood within {args.strides} strides")
    print(f"results in {out / 'results.csv'}" + ("" if args.no_plot else f", figure {out / 'figure.png'}"))
    return 0


def run_reproduce(args: argparse.Namespace) -> int:
    from slip_sim.analysis.reproduce import RECIPES, reproduce, resolve

    if args.list or not args.figures:
        for recipe in RECIPES.values():
            print(f"{recipe.figure:>5s}  {recipe.title}")
        if not args.list:
            print("name figures (e.g. 2.3 5.7) or all", file=sys.stderr)
        return 0 if args.list else EXIT_USAGE
    recipes = resolve(args.figures)
    check_arguments(args.workers, None)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out}: not a directory")
    outcomes = reproduce(recipes, out, quick=args.quick, workers=args.workers, fresh=args.fresh)
    for o in outcomes:
        print(f"Fig {o.recipe.figure:5s} {'FAILED: ' + o.error if o.error else o.finding}")
    print(f"figures, data and index.md in {out}/")
    return EXIT_FAILED if any(o.error for o in outcomes) else 0


COMMANDS = {
    "sweep": run_sweep_args, "min-cot": run_min_cot, "stability": run_stability, "basin": run_basin,
    "perturb": run_perturb, "reproduce": run_reproduce,
}


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.command == "fixed-point":
            exit_quietly_on_closed_pipe()  # only prints; the studies keep Python's SIGPIPE handling (pools)
            return run_fixed_point(args)
        return COMMANDS[args.command](args)
    except (ConfigError, EngineError, SchedulerError) as exc:
        fail(PROG, str(exc))
    except ParallelError as exc:
        fail(PROG, str(exc), EXIT_FAILED)
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    return 0


if __name__ == "__main__":
    sys.exit(main())
