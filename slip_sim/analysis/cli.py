"""``slip-analyze``: fixed points and local stability of the thesis models.

Examples::

    slip-analyze fixed-point actuated-slip
    slip-analyze fixed-point trunk-slip --config config/trunk_slip_case_c.yaml --json
    slip-analyze fixed-point actuated-slip --set relative_stiffness=12 --guess speed=0.97
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from typing import Any

from slip_sim.analysis.return_map import FixedPoint, FixedPointError, find_fixed_point
from slip_sim.cli_common import EXIT_FAILED, OneLineParser, exit_quietly_on_closed_pipe, fail
from slip_sim.config import MODELS, ConfigError, load_config, parse_assignments
from slip_sim.models import registry

PROG = "slip-analyze"


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog=PROG,
        description="Periodic orbits and their stability for actuated-SLIP (thesis ch. 2-3), "
        "Trunk-SLIP (ch. 4) and the extended Trunk-SLIP biped (ch. 5).",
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
    fp.add_argument("model", choices=MODELS, metavar="MODEL", help=f"one of: {', '.join(MODELS)}")
    fp.add_argument("--config", metavar="FILE", help="YAML configuration (default: the model's file in config/)")
    fp.add_argument(
        "--set", action="append", default=[], metavar="NAME=VALUE",
        help="override a configuration key (the YAML key, e.g. relative_stiffness=12 or landing_angle_deg=66)",
    )
    fp.add_argument(
        "--guess", action="append", default=[], metavar="NAME=VALUE",
        help="fixed-point guess component (e.g. speed=0.97); defaults come from the configuration",
    )
    fp.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    fp.add_argument("--quiet", action="store_true", help="no progress on stderr")
    return parser


def fixed_point_report(config: Any, sim: Any, fp: FixedPoint) -> dict[str, Any]:
    """The JSON-ready summary of a fixed point."""
    stride = fp.stride
    weight = sim.weight
    report: dict[str, Any] = {
        "model": config.model,
        "config": config.source,
        "converged": True,
        "residual": fp.residual,
        "newton_iterations": fp.iterations,
        "fixed_point": registry.to_user(sim, fp.section),
        "eigenvalues": [[float(e.real), float(e.imag)] for e in fp.eigenvalues],
        "max_abs_eigenvalue": fp.max_abs_eigenvalue,
        "cost_of_transport": stride.hip_work / (weight * stride.stride_length),
        "mean_speed": stride.mean_speed,
        "stride_time": stride.stride_time,
        "stride_length": stride.stride_length,
        "hip_work_per_stride": stride.hip_work,
    }
    if len(fp.section) == 2:
        report["contraction"] = fp.contraction
        report["singular_values"] = [float(s) for s in fp.singular_values]
        report["area_ratio"] = fp.area_ratio
    return report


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


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    exit_quietly_on_closed_pipe()
    try:
        if args.command == "fixed-point":
            return run_fixed_point(args)
    except ConfigError as exc:
        fail(PROG, str(exc))
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
