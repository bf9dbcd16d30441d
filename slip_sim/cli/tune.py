"""``slip-tune``: tune the parameters of the control layer being added, the layers below fixed.

Examples::

    slip-tune config/biped_speed_feedback.yaml --param flight_speed_gain=0:10 --out runs/tuned.yaml
    slip-tune config/biped_transition.yaml --param trunk_regulator_gain_deg=0:3 \\
        --param leg_regulator_gain_deg=0:3 --objective recovery --perturb speed_mps=-0.2
    slip-tune config/biped_speed_regulator.yaml --param speed_integral_gain=0:0.5
    slip-tune config/biped_speed_feedback.yaml --param flight_speed_gain=0:10 --objective basin-volume
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence

from slip_sim.analysis.plant_names import PLANTS
from slip_sim.analysis.tune import MODEL_PLANT, OBJECTIVES, TuneError, Tuner, parse_bound, write_config
from slip_sim.cli.common import OneLineParser, exit_quietly_on_closed_pipe, fail
from slip_sim.closed_loop import registry
from slip_sim.config import ConfigError, parse_assignments

PROG = "slip-tune"


def stderr_progress(line: str) -> None:
    """One tuning evaluation's line on stderr."""
    print(line, file=sys.stderr, flush=True)


#: ``--plant``'s values: the model, or a sim-to-sim plant with its space as a hyphen
PLANT_CHOICES = (MODEL_PLANT, *(p.replace(" ", "-") for p in PLANTS))


def build_parser() -> OneLineParser:
    parser = OneLineParser(
        prog=PROG,
        description="Layer-by-layer tuning (thesis ch. 5): optimise only the given control keys of one biped "
        "configuration for one objective with seeded differential evolution (bounded, reproducible). "
        "Transition-regulator gains are re-based (trunk_base_deg, leg_base_deg) so the orbit stays put.",
        epilog="Example: slip-tune config/biped_speed_feedback.yaml --param flight_speed_gain=0:10 "
        "--out runs/tuned.yaml",
    )
    parser.add_argument("config", help="biped configuration YAML (the layers below are kept as they are)")
    parser.add_argument("--param", action="append", default=[], metavar="KEY=LOW:HIGH",
                        help="a control key of the YAML (its units) and its bounds; repeat for several")
    parser.add_argument("--objective", choices=OBJECTIVES, default="max-eig",
                        help="max-eig (default): max |eigenvalue|; recovery: strides back into the ch. 4 "
                        "neighbourhood after --perturb; speed-drop: largest survivable speed drop (maximised); "
                        "step-down: largest survivable step down of the ground (maximised; up to --max-step); "
                        "basin-volume: the share of the basin-volume box that returns (maximised, "
                        "--volume-samples seeded Sobol samples, RK8); basin-volume+max-eig: "
                        "--weight * max|eig| - (1 - --weight) * that share")
    parser.add_argument("--plant", choices=PLANT_CHOICES, default=MODEL_PLANT,
                        help="where the objective is measured: model (default: the stride map's fixed point and "
                        "linearisation), or from runs through the estimator and the hardware interface on the "
                        "project's tick plant (project) or the biped in MuJoCo (mujoco-model, mujoco-physical; "
                        "docs/sim2sim.md): max-eig of the empirical return map of an excited --plant-strides run, "
                        "recovery from a --perturb speed_mps drop at stride 20; 10-60 s an evaluation")
    parser.add_argument("--plant-strides", type=int, default=60, metavar="N",
                        help="with --plant other than model: strides of the excited run (default 60)")
    parser.add_argument("--volume-samples", type=int, default=1024, metavar="N",
                        help="for the basin-volume objectives: samples per trial (default 1024)")
    parser.add_argument("--volume-strides", type=int, default=300, metavar="N",
                        help="for the basin-volume objectives: strides to return (default 300)")
    parser.add_argument("--weight", type=float, default=0.5, metavar="W",
                        help="for basin-volume+max-eig: the weight of max|eig| in [0, 1] (default 0.5)")
    parser.add_argument("--max-step", type=float, default=0.45, metavar="M",
                        help="for --objective step-down: the largest step tried, m (default 0.45, half the leg)")
    parser.add_argument("--perturb", action="append", default=[], metavar="NAME=DELTA",
                        help="for --objective recovery: section change, e.g. speed_mps=-0.2 or trunk_angle_deg=-10")
    parser.add_argument("--horizon", type=int, default=40, help="strides allowed for a recovery (default 40)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--maxiter", type=int, default=6, help="differential-evolution generations (default 6)")
    parser.add_argument("--popsize", type=int, default=4, help="population per parameter (default 4)")
    parser.add_argument("--out", default=None, help="write the tuned configuration here (YAML, ready for bring-up)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    exit_quietly_on_closed_pipe()
    if args.horizon < 1 or args.maxiter < 1 or args.popsize < 2:
        fail(PROG, "--horizon and --maxiter must be >= 1, --popsize >= 2")
    if not 0.0 < args.max_step < 10.0:
        fail(PROG, f"--max-step {args.max_step}: must be in (0, 10) m")
    try:
        bounds = [parse_bound(text) for text in args.param]
        perturbation = {k: float(v) for k, v in parse_assignments(args.perturb, "--perturb").items()}  # type: ignore[arg-type]
        tuner = Tuner(args.config, bounds, args.objective, perturbation or None, args.horizon,
                      progress=None if args.quiet else stderr_progress, max_step=args.max_step,
                      volume_samples=args.volume_samples, volume_strides=args.volume_strides, weight=args.weight,
                      plant=args.plant.replace("-", " "), plant_strides=args.plant_strides)
        result = tuner.run(seed=args.seed, maxiter=args.maxiter, popsize=args.popsize)
    except (TuneError, ConfigError, ValueError) as exc:
        fail(PROG, str(exc))
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    fp = result.after.fixed_point
    config = tuner.base
    guess = registry.to_user(registry.build(config), fp.section) if fp is not None else {}
    written = None
    if args.out and fp is not None:
        try:
            written = str(write_config(args.out, args.config, result, guess))
        except (TuneError, OSError) as exc:
            fail(PROG, str(exc))
    report = {
        "config": args.config, "objective": result.objective, "evaluations": result.evaluations,
        "before": {"values": result.before.values, "objective": result.before.objective},
        "after": {"values": result.after.values, "objective": result.after.objective,
                  "max_abs_eigenvalue": fp.max_abs_eigenvalue if fp is not None else None, "fixed_point": guess},
        "written": written,
    }
    if args.json:
        print(json.dumps(report))
        return 0
    print(f"{PROG}: {result.objective} {result.before.objective:.4f} -> {result.after.objective:.4f} "
          f"in {result.evaluations} evaluations (seed {args.seed})")
    for key, value in result.after.values.items():
        print(f"  {key:28s} {result.before.values.get(key, float('nan')):10.5g} -> {value:10.5g}")
    if fp is not None:
        print("  fixed point: " + ", ".join(f"{k}={v:.4f}" for k, v in guess.items()))
        print(f"  max |eig| {fp.max_abs_eigenvalue:.4f}")
    if written:
        print(f"  written to {written} (run it: slip-bringup {written})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
