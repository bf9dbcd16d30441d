"""``slip-analyze``: fixed points, parameter sweeps, basins of attraction and perturbation responses.

Examples::

    slip-analyze fixed-point actuated-slip
    slip-analyze fixed-point trunk-slip --config config/trunk_slip_case_c.yaml --json
    slip-analyze sweep actuated-slip --range relative_stiffness=10:30:41 --range landing_angle_deg=65:70:6
    slip-analyze min-cot --range relative_stiffness=10:30:21 --landing-angle 69 --mean-speed 1.1
    slip-analyze stability --range relative_stiffness=17:23:25 --landing-angle 69 --mean-speed 1 --cot 0.13
    slip-analyze basin trunk-slip --x speed=3.5:5.5:100 --y trunk_angle_deg=-20:40:100
    slip-analyze basin-volume all --samples 10000
    slip-analyze perturb biped --delta speed=-0.2 --strides 40
    slip-analyze figures 2.3 5.7 --quick
    slip-analyze story --basin-grid 0

Studies (sweep, min-cot, stability, basin) write ``--out DIR`` (default ``runs/slip-COMMAND-MODEL``; every
default output is under ``runs/``, :func:`slip_sim.config.default_output`): ``study.json`` (the arguments),
``results.csv`` (appended as points finish; a rerun with the same arguments resumes), ``figure.png`` and,
with ``--json``, ``results.json``. The studies themselves are :mod:`slip_sim.analysis.studies`; this module
parses the arguments, calls them, draws (:mod:`slip_sim.figures`) and prints.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any, TypeAlias

from slip_sim.analysis import grid
from slip_sim.analysis.engines import ENGINES, EngineError
from slip_sim.analysis.impact import ImpactFeasibility
from slip_sim.analysis.parallel import ParallelError, SchedulerError, check_arguments
from slip_sim.analysis.reports import fixed_point_report
from slip_sim.analysis.return_map import FixedPointError, find_fixed_point
from slip_sim.analysis.robustness import CONFIGS as ROBUSTNESS_CONFIGS
from slip_sim.analysis.robustness import csv_rows, markdown_table, run_benchmark
from slip_sim.analysis.story import CONFIGS as STORY_CONFIGS
from slip_sim.analysis.story import markdown
from slip_sim.analysis.story import story as layer_story
from slip_sim.analysis.studies import (
    BasinRequest,
    ModelRequest,
    PerturbRequest,
    StudyInterrupted,
    StudyProgress,
    SweepRequest,
    min_cot_request,
    run_basin_study,
    run_perturb_study,
    run_sweep_study,
    stability_request,
)
from slip_sim.analysis.thesis_figures import RECIPES, FigureError, resolve
from slip_sim.analysis.thesis_figures import make_figures as run_figure_recipes
from slip_sim.cli import basin_volume as basin_volume_command
from slip_sim.cli import sim2sim
from slip_sim.cli.common import EXIT_FAILED, EXIT_USAGE, OneLineParser, exit_quietly_on_closed_pipe, fail
from slip_sim.closed_loop import registry
from slip_sim.config import MODELS, ConfigError, config_dir, default_output, load_config, parse_assignments
from slip_sim.figures.robustness import robustness_figure
from slip_sim.figures.studies import basin_figure, perturb_figure, sweep_figure
from slip_sim.figures.thesis import draw as draw_figure
from slip_sim.progress import Progress

PROG = "slip-analyze"
#: what ``add_subparsers`` returns: each subcommand's parser builder adds its parser to it
Subcommands: TypeAlias = "argparse._SubParsersAction[OneLineParser]"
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
                   "auto (fast if slip_sim.fast imports and supports the model, else accurate; default), "
                   "rk8 (the fast engine's RK8 scheme for every model, the biped's included: ~3x its replica)")


def _study_arguments(p: argparse.ArgumentParser, command: str) -> None:
    default = default_output(f"slip-{command}-MODEL")
    p.add_argument("--out", metavar="DIR", help=f"study directory (default: {default}); rerunning the same command "
                   "resumes from its results.csv")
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
    _fixed_point_parser(sub)
    _sweep_parser(sub)
    _min_cot_parser(sub)
    _stability_parser(sub)
    _basin_parser(sub)
    basin_volume_command.add_parser(sub)
    _perturb_parser(sub)
    _figures_parser(sub)
    _sensed_parser(sub)
    _story_parser(sub)
    sim2sim.add_parser(sub)
    _robustness_parser(sub)
    return parser


# One builder per subcommand. They are alike in shape (add_parser with its texts, then add_argument
# lines), as argparse declarations are; what they share is in _model_arguments, the rest is each
# subcommand's own interface.
def _fixed_point_parser(sub: Subcommands) -> None:
    """The ``fixed-point`` subcommand."""
    fp = sub.add_parser(
        "fixed-point",
        help="find a periodic orbit by Newton's method and report its eigenvalues, CoT and speed",
        description="Find the fixed point of the stride-to-stride (Poincare) map by Newton's method with a "
        "line search, then its central-difference Jacobian, eigenvalues, contraction constant (eq 3.4, "
        "2-D models), mechanical cost of transport, mean speed, stride time and length; for the biped each "
        "touchdown's impulse on the foot and whether a one-sided ground with the configuration's friction "
        "(mujoco: friction, --set friction=MU) can deliver it (docs/conventions.md). "
        "Angles are in degrees at this interface except actuated-SLIP's velocity_angle_rad.",
        epilog="Examples: slip-analyze fixed-point actuated-slip --set relative_stiffness=12 ; "
        "slip-analyze fixed-point trunk-slip --config config/trunk_slip_case_c.yaml --json",
    )
    _model_arguments(fp, engine=False)  # the fixed point uses the model's own stride map
    fp.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    fp.add_argument("--quiet", action="store_true", help="no progress on stderr")


def _sweep_parser(sub: Subcommands) -> None:
    """The ``sweep`` subcommand."""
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


def _min_cot_parser(sub: Subcommands) -> None:
    """The ``min-cot`` subcommand."""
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


def _stability_parser(sub: Subcommands) -> None:
    """The ``stability`` subcommand."""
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


def _basin_parser(sub: Subcommands) -> None:
    """The ``basin`` subcommand."""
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


def _perturb_parser(sub: Subcommands) -> None:
    """The ``perturb`` subcommand."""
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
    pe.add_argument("--out", metavar="DIR", help=f"output directory (default: {default_output('slip-perturb-MODEL')})")
    pe.add_argument("--json", action="store_true", help="also write results.json and print it")
    pe.add_argument("--no-plot", action="store_true", help="no figure.png")
    pe.add_argument("--quiet", action="store_true", help="no progress on stderr")


def _figures_parser(sub: Subcommands) -> None:
    """The ``figures`` subcommand."""
    fg = sub.add_parser(
        "figures", aliases=["reproduce"],
        help="regenerate the thesis figures the models support: PNG + CSV each (Figs 2.3-2.6, 3.2-3.8, 4.6-4.9, "
        "5.6-5.14); 'reproduce' is its old name",
        description="Run the studies behind each named thesis figure (resumable, shared between figures, in "
        "OUT/studies/) and draw it with the thesis's axes, reference lines and biological shaded regions: "
        "OUT/fig_N_M.png, OUT/fig_N_M.csv (every row of its studies) and OUT/index.md (each figure with what "
        "the thesis claims and what the data say). A failed figure is reported and the others go on. "
        "`figures all` takes about 3 minutes on 2 cores; --quick runs coarse grids in under a minute.",
        epilog="Examples: slip-analyze figures 2.3 ; slip-analyze figures all --out runs/all-figures ; "
        "slip-analyze figures --list",
    )
    fg.add_argument("figures", nargs="*", metavar="FIGURE", help="figure numbers such as 2.3 or 5.14, or all")
    fg.add_argument("--list", action="store_true", help="list the supported figures and exit")
    fg.add_argument("--out", default=str(default_output("figures")), metavar="DIR",
                    help=f"output directory (default {default_output('figures')})")
    fg.add_argument("--quick", action="store_true",
                    help="coarse grids (about 20 s for all; for tests and a first look)")
    fg.add_argument("--workers", type=int, metavar="N",
                    help="local worker processes (default: every core): a basin study shares them; a figure's "
                    "sweeps run side by side, one study per process")
    fg.add_argument("--fresh", action="store_true", help="recompute the studies instead of resuming them")


def _sensed_parser(sub: Subcommands) -> None:
    """The ``sensed`` subcommand."""
    se = sub.add_parser(
        "sensed",
        help="the biped run from sensors through the state estimator, next to the same run from the truth",
        description="Run a biped configuration with a 'sensors' section (default config/biped_sensed.yaml: the "
        "three layers with nominal sensors) offline, tick by tick at 1 kHz: the sensor models (noise, bias, "
        "quantisation, latency; seeded) feed the state estimator, whose observation and events feed the "
        "unchanged control layers. Prints a row per stride (true and estimated mean speed), whether it fell, "
        "the same run from the truth, and the estimation error per observed quantity (docs/sensing.md).",
        epilog="Example: slip-analyze sensed --set imu_pitch_bias_deg=1.0 --strides 50",
    )
    se.add_argument("--config", default=None, metavar="FILE",
                    help="biped YAML with a sensors section (default config/biped_sensed.yaml)")
    se.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override a key of any section (e.g. gyro_bias_deg_s=0.5, latency_ticks=5)")
    se.add_argument("--strides", type=int, default=30, metavar="N", help="strides to run (default 30)")
    se.add_argument("--perturb-at", type=int, default=-1, metavar="K",
                    help="perturb the speed at the section ending stride K (default: no perturbation)")
    se.add_argument("--perturb-speed", type=float, default=-0.2, help="the speed change, m/s (default -0.2)")
    se.add_argument("--robustness", action="store_true",
                    help="instead: strides to recover from --perturb-speed (at stride 5) and the largest survivable "
                    "speed drop (bisection to 0.02 m/s), from sensors and from the truth (about a minute)")
    se.add_argument("--figure", default=None, metavar="PNG",
                    help="also draw the estimator's observation against the truth over the last stride "
                    "(trunk pitch, left leg angle, hip speed) into this PNG (not with --robustness)")
    se.add_argument("--settling", default=None, metavar="PNG",
                    help="instead: does the sensed loop settle? --strides (at least 80) from the truth, from ideal "
                    "sensors with events at the tick and with sub-tick events, and from the configured sensors; "
                    "prints the stride mean-speed spread over strides 61-80 and draws this PNG (about a minute)")


def _story_parser(sub: Subcommands) -> None:
    """The ``story`` subcommand."""
    sy = sub.add_parser(
        "story",
        help="does each control layer help? the layered biped configurations measured (thesis ch. 5)",
        description="For each layered biped configuration: the fixed point, max |eig|, recovery (strides) and "
        "speed overshoot after -0.2 m/s, -0.5 m/s and -10 deg trunk perturbations, the largest survivable "
        "speed drop and trunk perturbation (bisection), the steady-state speed error against the commanded "
        "speed, and the areas of the (v, delta) and (alpha, alpha_dot) basin slices. 'Survives' = returns to "
        "the ch. 4 neighbourhood within --horizon strides without a fall, and stays. Prints a markdown table.",
        epilog="Example: slip-analyze story --basin-grid 0",
    )
    sy.add_argument("--config", action="append", default=[], metavar="FILE",
                    help="configurations (default: the four layered ones in config/)")
    sy.add_argument("--horizon", type=int, default=60, help="strides allowed to return (default 60)")
    sy.add_argument("--json", default=None, metavar="FILE", help="also write the rows as JSON here")
    sy.add_argument("--basin-grid", type=int, default=60, metavar="N",
                    help="N x N initial conditions per basin slice (default 60; 0: no basins)")


def _robustness_parser(sub: Subcommands) -> None:
    """The ``robustness`` subcommand."""
    ro = sub.add_parser(
        "robustness",
        help="how large a disturbance of each kind a configuration survives, and how fast it recovers",
        description="The robustness benchmark: from the flat-ground fixed point, the largest single "
        "disturbance survived in each direction (speed up/down, trunk angle forward/back, trunk rate "
        "forward/back, a step down/up of the ground at the stance foot: the next touchdown lands on the new "
        "level), by a scan and bisection, with the strides to recover from a reference size; the survival "
        "rate over SEEDS random rough-ground courses per roughness, and over SEEDS random kick sequences per "
        "kick size, each swept until fewer than 10 %% survive. 'Survives' = back in the ch. 4 neighbourhood "
        "within --horizon strides for good, no fall (the tuner's and the layer story's rule). Writes "
        "robustness.csv, robustness.md and robustness.png to --out; prints the table. Fast engine where the "
        "model has one.",
        epilog="Examples: slip-analyze robustness config/biped_transition.yaml ; "
        "slip-analyze robustness all --out docs/figures/robustness",
    )
    ro.add_argument("configs", nargs="+", metavar="CONFIG",
                    help="configuration files, or 'all' (every shipped model configuration the benchmark covers)")
    ro.add_argument("--out", default=str(default_output("robustness")), help=f"output directory (default "
                    f"{default_output('robustness')})")
    ro.add_argument("--horizon", type=int, default=30, help="strides allowed to recover (default 30)")
    ro.add_argument("--seeds", type=int, default=100, help="random courses / kick sequences per level (default 100)")
    ro.add_argument("--course-strides", type=int, default=20, help="strides of a rough-ground course (default 20)")
    ro.add_argument("--kick-strides", type=int, default=60, help="strides of a kick sequence (default 60)")
    ro.add_argument("--kick-every", type=int, default=6, help="strides between kicks (default 6)")
    ro.add_argument("--no-plot", action="store_true", help="no figure")
    ro.add_argument("--quiet", action="store_true", help="no progress on stderr")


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
    for impact in report.get("touchdown_impacts", []):
        feasibility = ImpactFeasibility(impact["leg"], impact["impulse_x"], impact["impulse_y"], impact["friction"])
        print(f"  {impact['leg'] + ' touchdown impulse':28s} ({impact['impulse_x']:+.3f}, {impact['impulse_y']:+.3f})"
              f" N s: {feasibility.verdict()}")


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


def model_request(args: argparse.Namespace, model: str | None = None) -> ModelRequest:
    """The base configuration of a study from its --config/--set/--guess/--engine options."""
    return ModelRequest(model or args.model, args.config, tuple(args.set), tuple(args.guess),
                        getattr(args, "engine", "auto"))


def sweep_request(args: argparse.Namespace) -> SweepRequest:
    """The request of a ``sweep``, ``min-cot`` or ``stability`` command line."""
    if args.command == "min-cot":
        return min_cot_request(model_request(args, "actuated-slip"), args.range, args.mean_speed,
                               landing_angle=args.landing_angle, over=args.over, refine=args.refine,
                               chain_length=args.chain_length)
    if args.command == "stability":
        return stability_request(model_request(args, "actuated-slip"), args.range, args.mean_speed, args.cot,
                                 landing_angle=args.landing_angle, chain_length=args.chain_length)
    return SweepRequest(model_request(args), tuple(args.range), free=tuple(args.free), targets=tuple(args.target),
                        minimize=args.minimize, over=args.over, stable=args.stable, refine=args.refine,
                        chain_length=args.chain_length)


def basin_request(args: argparse.Namespace) -> BasinRequest:
    return BasinRequest(model_request(args), args.x, args.y, max_strides=args.max_strides, radius=tuple(args.radius),
                        chunk=args.chunk)


def perturb_request(args: argparse.Namespace) -> PerturbRequest:
    return PerturbRequest(model_request(args), tuple(args.delta), strides=args.strides, at_stride=args.at_stride,
                          radius=tuple(args.radius))


def _progress(args: argparse.Namespace) -> StudyProgress:
    def make(total: int, done: int, unit: str) -> Progress:
        return Progress(f"{PROG} {args.command}", total, done, unit, quiet=args.quiet)
    return make


def _interrupted(exc: StudyInterrupted) -> int:
    print(f"{PROG}: interrupted: {exc.saved} of {exc.total} {exc.unit} saved in {exc.out}; "
          "rerun the same command to resume", file=sys.stderr)
    return EXIT_INTERRUPTED


def _no_fixed_point(exc: FixedPointError) -> int:
    print(f"{PROG}: no fixed point: {exc}", file=sys.stderr)
    return EXIT_FAILED


def _written(out: Path, no_plot: bool) -> str:
    return f"results in {out / 'results.csv'}" + ("" if no_plot else f", figure {out / 'figure.png'}")


def run_sweep_command(args: argparse.Namespace) -> int:
    """``sweep``, ``min-cot`` and ``stability``."""
    try:
        result = run_sweep_study(sweep_request(args), args.out, fresh=args.fresh, workers=args.workers,
                                 scheduler=args.scheduler, progress=_progress(args), write_json=args.json)
    except StudyInterrupted as exc:
        return _interrupted(exc)
    spec, summary = result.spec, result.summary
    if not args.no_plot and spec.axes:
        sweep_figure(spec, result.config, result.rows, result.out / "figure.png")
    if args.json:
        print(json.dumps(result.report(), allow_nan=False))
    else:
        print_sweep(spec, result.rows, summary)
        print(f"computed {summary['computed']} points, reused {summary['reused']}, on {summary['ran_on']}, "
              f"{summary['seconds']:.1f} s ({spec.engine_label} engine); " + _written(result.out, args.no_plot))
    return 0


def run_basin(args: argparse.Namespace) -> int:
    try:
        result = run_basin_study(basin_request(args), args.out, fresh=args.fresh, workers=args.workers,
                                 scheduler=args.scheduler, progress=_progress(args), write_json=args.json)
    except StudyInterrupted as exc:
        return _interrupted(exc)
    except FixedPointError as exc:
        return _no_fixed_point(exc)
    spec, basin, summary = result.spec, result.result, result.summary
    if not args.no_plot:
        basin_figure(spec, basin, result.out / "figure.png", fell=result.fell)
    if args.json:
        print(json.dumps(result.report(), allow_nan=False))
        return 0
    ux, uy = result.units
    print(f"{spec.model} basin slice {spec.x.name} x {spec.y.name} ({spec.x.size} x {spec.y.size} initial "
          f"conditions, {spec.max_strides} strides)")
    print("  fixed point " + ", ".join(f"{k}={v:.6g}" for k, v in result.fixed_user.items())
          + f"; max|eig| {result.fixed_point.max_abs_eigenvalue:.4f}")
    print(f"  in basin {summary['in_basin']}, fell {summary['fell']}, neither {summary['neither']}")
    print(f"  basin area {basin.area:.6g} {ux} x {uy} ({100 * basin.fraction:.2f} % of the grid, "
          f"cell {basin.cell:.4g})")
    print(f"computed {basin.computed}, reused {basin.reused}, on {basin.runner}, {summary['seconds']:.1f} s "
          f"({spec.engine_label} engine); " + _written(result.out, args.no_plot))
    return 0


def run_perturb(args: argparse.Namespace) -> int:
    try:
        result = run_perturb_study(perturb_request(args), args.out, write_json=args.json)
    except FixedPointError as exc:
        return _no_fixed_point(exc)
    response = result.result
    if not args.no_plot:
        perturb_figure(result.model, result.names, response.rows, result.center_user, result.radius_user,
                       args.at_stride, result.out / "figure.png", fell_at=response.fell_at,
                       title=", ".join(f"{k} {v:+g}" for k, v in result.deltas.items()))
    if args.json:
        print(json.dumps(result.report(), allow_nan=False))
        return 0
    shown = ["stride", "time", *result.names, "in_neighbourhood"]
    print("  ".join(f"{c:>14s}" for c in shown))
    for row in response.rows:
        print("  ".join(f"{_fmt(row.get(c)):>14s}" for c in shown))
    if response.fell_at is not None:
        print(f"fell in stride {response.fell_at} ({response.fall_reason})")
    elif response.recovered_at is not None:
        unit = "(dimensionless time)" if result.time_unit == "dimensionless" else result.time_unit
        print(f"recovered: in the neighbourhood from section {response.recovered_at} on, "
              f"{response.recovery_time:.4g} {unit} after the perturbation")
    else:
        print(f"not back in the neighbourhood within {args.strides} strides")
    print(_written(result.out, args.no_plot))
    return 0


def _log(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def run_figures(args: argparse.Namespace) -> int:
    """``figures`` (and its old name ``reproduce``)."""
    if args.command == "reproduce":
        print(f"{PROG}: 'reproduce' is now 'figures' (same arguments); running it", file=sys.stderr)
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

    def progress(command: str, total: int, done: int, unit: str) -> Progress:
        return Progress(f"{PROG} {command}", total, done, unit)

    outcomes = run_figure_recipes(recipes, out, draw_figure, quick=args.quick, workers=args.workers,
                                  fresh=args.fresh, log=_log, progress=progress)
    for o in outcomes:
        print(f"Fig {o.recipe.figure:5s} {'FAILED: ' + o.error if o.error else o.finding}")
    print(f"figures, data and index.md in {out}/")
    return EXIT_FAILED if any(o.error for o in outcomes) else 0


def run_story(args: argparse.Namespace) -> int:
    """``story``: the layer-by-layer table of the biped configurations."""
    if args.basin_grid < 0 or args.horizon < 1:
        fail(f"{PROG} story", "--basin-grid must be >= 0 and --horizon >= 1")
    paths = [Path(p) for p in args.config] or [config_dir() / name for name in STORY_CONFIGS]
    rows = []
    for path in paths:
        print(f"{path.name} ...", file=sys.stderr, flush=True)
        try:
            rows.append(layer_story(path, args.horizon, args.basin_grid))
        except FixedPointError as exc:
            print(f"{path.name}: no fixed point ({exc})", file=sys.stderr)
        except (ConfigError, OSError) as exc:
            fail(f"{PROG} story", str(exc))
        except FigureError as exc:  # a basin slice failed
            print(f"{PROG} story: {path.name}: {exc}", file=sys.stderr)
            return EXIT_FAILED
    print("(recovery: strides back into the ch. 4 neighbourhood; in brackets the speed overshoot, m/s)")
    print(markdown(rows))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps([asdict(r) for r in rows], indent=1, default=float))
        print(f"rows written to {args.json}")
    return 0 if rows else EXIT_FAILED


def run_robustness(args: argparse.Namespace) -> int:
    """``robustness``: the benchmark of each configuration, its table, CSV and figure."""
    prog = f"{PROG} robustness"
    for flag in ("horizon", "seeds", "course_strides", "kick_strides", "kick_every"):
        if getattr(args, flag) < 1:
            fail(prog, f"--{flag.replace('_', '-')} must be >= 1")
    paths = [config_dir() / name for name in ROBUSTNESS_CONFIGS] if args.configs == ["all"] else args.configs
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    reports = []
    for path in paths:
        if not args.quiet:
            _log(f"{Path(path).name} ...")
        try:
            report = run_benchmark(
                str(path), horizon=args.horizon, seeds=args.seeds, course_strides=args.course_strides,
                kick_strides=args.kick_strides, kick_every=args.kick_every,
                progress=None if args.quiet else (lambda line: _log(f"  {line}")))
        except FixedPointError as exc:
            fail(prog, f"{path}: no fixed point to start from ({exc})", EXIT_FAILED)
        reports.append(report)
        if not args.quiet:
            _log(f"  {report.engine} engine, {report.seconds:.1f} s")
    table = markdown_table(reports)
    (out / "robustness.md").write_text(table)
    rows = [row for report in reports for row in csv_rows(report)]
    with (out / "robustness.csv").open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    if not args.no_plot:
        robustness_figure(reports, out / "robustness.png")
    print("(largest disturbance survived; in brackets the strides to recover from the reference size: "
          "0.1 m/s or sqrt(g l0), 2 deg, 20 deg/s, 5 % of the leg length; '+': survived the whole range)")
    print(table, end="")
    print(f"wrote {out / 'robustness.md'}, {out / 'robustness.csv'}" + ("" if args.no_plot else
                                                                         f", {out / 'robustness.png'}"))
    return 0


def _sensed_settling(config: Any, path: Path, args: argparse.Namespace) -> int:
    """``sensed --settling PNG``: the settling study (docs/sensing.md) and its figure."""
    from slip_sim.analysis.sensing import SETTLING_WINDOW, settling
    from slip_sim.figures.sensing import settling_figure

    if args.strides < SETTLING_WINDOW[1] or args.robustness or args.figure:
        fail(f"{PROG} sensed", f"--settling needs --strides >= {SETTLING_WINDOW[1]} and neither --robustness "
             "nor --figure")
    runs = settling(config, args.strides)
    first, last = SETTLING_WINDOW
    for run in runs:
        worst = max((abs(float(e)) for e in run.liftoff_errors), default=math.nan) * 1e3
        window = [float(v) for v in run.mean_speeds[first - 1:last]]
        print(f"{run.label}: stride mean-speed spread {run.spread():.4f} m/s over strides {first}-{last} "
              f"({min(window, default=math.nan):.3f}-{max(window, default=math.nan):.3f}); "
              f"largest liftoff error {worst:.3g} ms" + (f"; fell: {run.fallen}" if run.fallen else ""))
    settling_figure(runs, Path(args.settling), f"{path.name}: does the sensed loop settle?")
    print(f"figure {args.settling}")
    return 0


def run_sensed_command(args: argparse.Namespace) -> int:
    """``sensed``: a run from sensors next to the run from the truth."""
    from slip_sim.analysis.sensing import sensed_run

    if args.strides < 1 or not math.isfinite(args.perturb_speed):
        fail(f"{PROG} sensed", "--strides must be >= 1 and --perturb-speed a finite number")
    path = Path(args.config) if args.config else config_dir() / "biped_sensed.yaml"
    config = load_config(path, overrides=parse_assignments(args.set, "--set"))
    if args.robustness and args.figure:
        fail(f"{PROG} sensed", "--figure draws a run, not --robustness")
    if args.settling:
        return _sensed_settling(config, path, args)
    if args.robustness:
        from slip_sim.analysis.sensing import robustness

        measured = robustness(config, args.perturb_speed)

        def strides(n: int | None) -> str:
            return "does not recover" if n is None else f"{n} strides"

        print(f"{path.name}: after {args.perturb_speed:+g} m/s: from the truth {strides(measured.truth_recovery)}, "
              f"from sensors {strides(measured.sensed_recovery)}")
        print(f"{path.name}: largest survivable speed drop: from the truth {measured.truth_drop:.2f} m/s, "
              f"from sensors {measured.sensed_drop:.2f} m/s")
        return 0
    perturbations = {args.perturb_at: (args.perturb_speed, 0.0, 0.0)} if args.perturb_at >= 0 else None
    outcome = sensed_run(config, args.strides, perturbations)
    print(f"{'stride':>6} {'t[s]':>8} {'vavg[m/s]':>10} {'estimated':>10}")
    for row in outcome.strides:
        estimated = "-" if math.isnan(row.estimated_mean_speed) else f"{row.estimated_mean_speed:.4f}"
        print(f"{row.index:6d} {row.time:8.3f} {row.mean_speed:10.4f} {estimated:>10s}")
    ran = f"{len(outcome.strides)} strides" + (f", FELL: {outcome.fallen}" if outcome.fallen else "")
    truth = f"{outcome.truth_strides} strides" + (f", fell: {outcome.truth_fallen}" if outcome.truth_fallen
                                                   else f", final speed {outcome.truth_final_speed:.4f} m/s")
    print(f"from sensors: {ran}; from the truth: {truth}")
    print(f"estimation error over {outcome.ticks} ticks (RMS / largest; deg, deg/s, m/s), stance leg wrong on "
          f"{outcome.stance_mismatch_ticks} ticks:")
    for name, (rms, worst) in outcome.errors.items():
        print(f"  {name:10s} {rms:10.4g} {worst:10.4g}")
    if args.figure and outcome.last_stride is not None:
        from slip_sim.figures.sensing import observation_figure

        observation_figure(outcome.last_stride, Path(args.figure),
                           f"{path.name}: the observation over stride {len(outcome.strides)}, from sensors")
        print(f"figure {args.figure}")
    return EXIT_FAILED if outcome.fallen else 0


COMMANDS = {
    "sweep": run_sweep_command, "min-cot": run_sweep_command, "stability": run_sweep_command, "basin": run_basin,
    "perturb": run_perturb, "figures": run_figures, "reproduce": run_figures, "story": run_story,
    "sensed": run_sensed_command, "robustness": run_robustness, "sim2sim": sim2sim.run,
    "basin-volume": lambda args: basin_volume_command.run(args, PROG),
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
