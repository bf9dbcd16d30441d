"""``slip-bag``: inspect recorded runs. ``slip-bag info BAG``: topics, counts, duration, the stored
configuration, and which layers were active when. ``slip-bag analyze BAG [--json] [--plots DIR]``:
from the bag alone, the per-stride table, the steady state, an empirical return map with its eigenvalues
(compared with the model when the bag stores a configuration), and the recovery after each perturbation.
``play``, ``plot`` and ``animate`` are in :mod:`slip_sim.ros.player` and :mod:`slip_sim.figures.bags`,
``repair`` in :mod:`slip_sim.bags.repair`; reading and analysis in :mod:`slip_sim.bags`. Bad input
(missing, empty, truncated or foreign bags) gives one line and exit code 2."""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from slip_msgs_py.topics import JOINT_STATES
from slip_sim.bags.errors import BagError
from slip_sim.bags.reader import bag_info
from slip_sim.cli.common import OneLineParser, exit_quietly_on_closed_pipe, fail
from slip_sim.progress import Progress

if TYPE_CHECKING:
    from slip_sim.bags.analysis import StrideRecord
    from slip_sim.bags.layouts import RunLayout

PROG = "slip-bag"
BAG_HELP = "bag directory, or a run directory of segments (a respawned recorder) read as one run"


def info(path: str) -> None:
    """Print the topics, counts, duration, configuration and layer switches of a bag."""
    found = bag_info(path)
    print(f"bag: {path}")
    print(f"duration: {found.duration * 1e-9:.3f} s (sim time {found.start_time * 1e-9:.3f} .. "
          f"{found.end_time * 1e-9:.3f} s), {found.message_count} messages")
    print(f"configuration: {found.config_path if found.config_path is not None else '(not stored)'}")
    if found.segments:
        print(f"segments: {len(found.segments)} ({', '.join(found.segments)}; the recorder was respawned)")
    for fall in found.falls:
        print(f"FALL at t={fall.time:.3f} in stride {fall.stride_index}: {fall.reason or '(reason not recorded)'}")
    print("topics:")
    for topic in found.topics:
        print(f"  {topic.topic:36s} {topic.msgtype:40s} {topic.count:8d}")
    if found.switches:
        print("layer switches (the active set from that tick on; the command's jump at that tick):")
        for s in found.switches:
            print(f"  t={s.time:8.3f} tick {s.tick:7d} stride {s.stride_index:4d}  {s.active_text()}  "
                  f"jump {s.jump_text()} (typical per tick {s.typical_change:.3g}; {s.source})")
    elif found.active_layers is not None:
        print("active layers:")
        for timestamp, message in found.active_layers:
            print(f"  t={timestamp * 1e-9:8.3f} s  {message}")


def reading_progress(what: str) -> Progress:
    """The progress line of a long read (the reader sets its total): after 3 s, every 5 s, on stderr; its
    notes (the model's fast engine about to compile) at once."""
    return Progress(f"{PROG}: reading {what}", 0, unit="messages", delay=3.0, interval=5.0, prefix=f"{PROG}: ")


def analyze(path: str, as_json: bool, plots: str | None = None, bootstrap: int = 400) -> None:
    """Print the analysis of a bag (the table and summary lines, or one JSON object); ``plots``: also
    write the perturbation-response figure to that directory."""

    from slip_sim.bags.report import analyze_bag, report_json

    progress = reading_progress(f"{JOINT_STATES.name} and the stride events")
    try:
        result = analyze_bag(path, bootstrap, progress)
    finally:
        progress.end_line()
    report = result.report
    if plots:
        from slip_sim.figures.bags import plot_perturbation_responses

        try:
            Path(plots).mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise BagError(f"--plots {plots}: {exc}") from None
        figure = plot_perturbation_responses(result.rows, result.perturbed_strides, Path(plots),
                                             steady=result.stability.center_section(result.layout))
        report["plots"] = [str(figure)]
    if as_json:
        print(report_json(report))
        return
    print_report(result.rows, report, result.layout)


def plot(path: str, out: str | None) -> None:
    """Write the run figures and print their paths."""
    from slip_sim.figures.bags import plot_bag

    progress = reading_progress(JOINT_STATES.name)
    try:
        written = plot_bag(path, out, progress)
    finally:
        progress.end_line()
    for figure in written:
        print(figure)


def repair_command(path: str, out: str | None) -> None:
    """Repair a bag into a new one, or every killed segment of a run directory in place."""
    from slip_sim.bags.reader import is_run_directory
    from slip_sim.bags.repair import repair, repair_run

    if not is_run_directory(Path(path)):
        print(repair(path, out).summary())  # RepairError is a BagError
        return
    if out is not None:
        raise BagError(f"{path} is a run directory: its killed segments are repaired in place (no --out)")
    reports = repair_run(path)
    for report in reports:
        print(report.summary())
    if not reports:
        print(f"{path}: every segment is complete; nothing to repair")


#: the stride table's section columns: key -> (header, format)
TABLE_COLUMNS = {"speed_mps": ("v[m/s]", "7.4f"), "speed": ("v", "7.4f"), "velocity_angle_deg": ("delta", "7.3f"),
                 "trunk_angle_deg": ("alpha", "7.3f")}
#: the steady state's coordinates: name -> (symbol, in degrees)
STEADY_TERMS = {"speed": ("v", False), "velocity_angle": ("delta", True), "trunk_angle": ("alpha", True),
                "trunk_rate": ("alpha_dot", True)}


def print_report(rows: list[StrideRecord], report: dict[str, Any], layout: RunLayout) -> None:
    """The per-stride table, then one line per finding of ``report`` (``layout``: the run's model)."""
    columns = [key for key in layout.section_keys if key in TABLE_COLUMNS]
    time_unit = f"[{layout.time_unit}]" if layout.time_unit else ""
    carried = bool(layout.carried_names)
    print(f"{'stride':>6} {'t' + time_unit:>8} " + " ".join(f"{TABLE_COLUMNS[k][0]:>7}" for k in columns)
          + f" {'T' + time_unit:>6} {'L':>6} {'vavg':>6} {'W':>7} {'CoT':>6}" + (f" {'v_des':>6}" if carried else ""))
    for r in rows:
        sec = r.section
        print(f"{r.index:6d} {r.time:8.3f} " + " ".join(f"{sec[k]:{TABLE_COLUMNS[k][1]}}" for k in columns)
              + f" {r.stride_time:6.4f} {r.stride_length:6.4f} {r.mean_speed:6.4f} {r.hip_work:7.2f} "
              f"{r.cost_of_transport:6.4f}" + (f" {r.desired_speed:6.3f}" if carried else ""))
    print(f"({layout.model}; angles in degrees; L in {'m' if layout.time_unit else 'l0'}, W hip work in "
          f"{'J' if layout.time_unit else 'm g l0'})")
    speed_unit = f" {layout.speed_unit}" if layout.speed_unit else ""
    if "steady_state" in report:
        st = report["steady_state"]
        m = st["mean"]
        terms = ", ".join(f"{symbol} = {math.degrees(m[name]) if degrees else m[name]:.4g}"
                          f"{' deg' if degrees else speed_unit}{'/s' if name.endswith('rate') else ''}"
                          for name, (symbol, degrees) in STEADY_TERMS.items() if name in m)
        print(f"steady state: strides {st['first_stride']}..{st['last_stride']}: {terms} "
              f"(jitter in v {st['spread']['speed']:.1e})")
    if "return_map" in report:
        rm = report["return_map"]
        moduli = ", ".join(f"{math.hypot(*e):.3f}" for e in rm["eigenvalues"])
        lo, hi = rm["max_abs_eigenvalue_interval"]
        verdict = "" if rm["identifiable"] else " NOT IDENTIFIABLE (see the note below)"
        print(f"empirical return map ({rm['pairs']} stride pairs, {len(rm['names'])} coordinates, rank {rm['rank']}): "
              f"max|eig| = {rm['max_abs_eigenvalue']:.4f} +- {rm['max_abs_eigenvalue_std']:.4f} "
              f"(95 % interval {lo:.3f}..{hi:.3f}: bootstrap {rm['bootstrap_interval'][0]:.3f}.."
              f"{rm['bootstrap_interval'][1]:.3f}, first order +-{1.96 * rm['first_order_std']:.3f}; "
              f"eigenvalue sensitivity {rm['eigenvalue_condition']:.3g})"
              f"{verdict}; |eig| = {moduli}")
    if "model" in report:
        mo = report["model"]
        if "error" in mo:
            print(f"model (stored configuration): no fixed point ({mo['error']})")
        else:
            diff = report["return_map"]["max_abs_eigenvalue"] - mo["max_abs_eigenvalue"]
            print(f"model (stored configuration; {mo['engine']} engine): max|eig| = {mo['max_abs_eigenvalue']:.4f}; "
                  f"bag - model = {diff:+.4f}")
            same = mo.get("same_estimator", {})
            if "skipped" in same:
                print(f"model through this estimator: skipped, {same['skipped']}")
            if "max_abs_eigenvalue" in same:
                diff = report["return_map"]["max_abs_eigenvalue"] - same["max_abs_eigenvalue"]
                print(f"model through this estimator (same perturbations, {same['pairs']} pairs): max|eig| = "
                      f"{same['max_abs_eigenvalue']:.4f} +- {same['max_abs_eigenvalue_std']:.4f}; bag - that = "
                      f"{diff:+.4f}" + (f" (the model fell: {same['fell']})" if same["fell"] else "")
                      + ("" if same["identifiable"] else "; not identifiable either from these perturbations"))
                bag = [r["recovery_strides"] for r in report["recoveries"]]
                if bag and len(bag) == len(same["recovery_strides"]):  # (none: no line)
                    print("recovery strides, bag / model: " + ", ".join(
                        f"{'-' if b is None else b}/{'-' if m is None else m}"
                        for b, m in zip(bag, same["recovery_strides"], strict=True)))
    for r in report["recoveries"]:
        pert = r["perturbation"]
        what = f"dv={pert['speed']:+.3f}{speed_unit}" + (
            f", d_alpha={math.degrees(pert['trunk_angle']):+.2f} deg, d_alpha_dot="
            f"{math.degrees(pert['trunk_rate']):+.2f} deg/s" if "trunk_angle" in pert else "") + (
            f", ground step {pert['ground_step']:+.3f}{' m' if speed_unit.strip() == 'm/s' else ' l0'}"
            if pert.get("ground_step") else "")
        over = ", ".join(f"{k} {v:.0%}" for k, v in r["overshoot"].items())
        if r["recovery_strides"] is None:
            print(f"perturbation at stride {r['stride']} ({what}): not back in the ch. 4 neighbourhood")
        else:
            print(f"perturbation at stride {r['stride']} ({what}): recovered in {r['recovery_strides']} strides "
                  f"({r['recovery_time_s']:.2f}{' ' + layout.time_unit if layout.time_unit else ''}); overshoot "
                  f"{over or 'none'}")
    if "estimation" in report:
        print_estimation(report["estimation"])
    for problem in report["problems"]:
        print(f"note: {problem}")
    for plot in report.get("plots", []):
        print(f"plot: {plot}")


def print_estimation(est: dict[str, Any]) -> None:
    """The estimator against the truth (a hardware-interface bag from the simulator)."""
    from slip_sim.bags.estimation_error import MAX_DELAY

    print(f"estimation error (the estimator's events above against the simulator's truth, {est['strides']} strides; "
          "estimated - true: mean / rms / max|.|):")
    units = {"speed_mps": "m/s", "velocity_angle_deg": "deg", "trunk_angle_deg": "deg", "trunk_rate_deg_s": "deg/s",
             "left_leg_angle_deg": "deg", "right_leg_angle_deg": "deg", "right_leg_rate_deg_s": "deg/s"}
    rows = [(key, est["section"][key], units[key]) for key in units] + [("mean_speed", est["mean_speed"], "m/s")]
    for key, s, unit in rows:
        print(f"  {key:22s} {s['mean']:+10.4g} / {s['rms']:9.4g} / {s['max_abs']:9.4g} {unit}")
    delays = ", ".join(f"{kind} {s['mean']:.2f} (max {s['max_abs']:.2f})" for kind, s in est["delay_ms"].items())
    print(f"  detection delay, ms: {delays}")
    missing = {k: n for k, n in est["unpaired"].items() if n}
    if missing:
        print(f"  estimated events with no true one within {MAX_DELAY:g} s: {missing}")


def main(argv: Sequence[str] | None = None) -> int:
    from slip_msgs_py.biped_wire import WireError

    parser = OneLineParser(prog=PROG, description="Inspect slip_biped bags (rosbag2, mcap or sqlite3).")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=OneLineParser)
    p_info = sub.add_parser("info", help="topics, counts, duration, configuration, active layers over time")
    p_info.add_argument("bag", help=BAG_HELP)
    p_an = sub.add_parser("analyze", help="per-stride table from the bag alone: section state, stride time and "
                          "length, mean speed, hip work from recorded torques, cost of transport")
    p_an.add_argument("bag", help=BAG_HELP)
    p_an.add_argument("--json", action="store_true", help="print one JSON object")
    p_an.add_argument("--plots", default=None, metavar="DIR", help="write perturbation-response figures here")
    p_an.add_argument("--bootstrap", type=int, default=400,
                      help="bootstrap resamples for the eigenvalue uncertainty (default 400)")
    p_play = sub.add_parser("play", help="republish every message with its original stamp (like ros2 bag play)")
    p_play.add_argument("bag", help=BAG_HELP)
    p_play.add_argument("--rate", type=float, default=1.0, help="playback speed factor (default 1)")
    p_play.add_argument("--clock", action="store_true", help="publish /clock from the bag's time line")
    p_play.add_argument("--topics", default="", help="comma list of topics to play (default all)")
    p_play.add_argument("--domain-id", type=int, default=None, help="ROS domain id (default: ROS_DOMAIN_ID)")
    p_rep = sub.add_parser("repair", help="recover a bag whose recorder was killed into a new bag (a run "
                           "directory: each killed segment_NNN.killed into segment_NNN)")
    p_rep.add_argument("bag", help="bag directory (or its .mcap / .db3 file), or a run directory of segments")
    p_rep.add_argument("--out", default=None, help="new bag directory (default BAG.repaired)")
    p_plot = sub.add_parser("plot", help="time-series figures: speed, trunk angle, leg angles, torques, events")
    p_plot.add_argument("bag", help=BAG_HELP)
    p_plot.add_argument("--out", default=None, help="output directory (default BAG/plots)")
    p_anim = sub.add_parser("animate", help="stick-figure animation of the run (GIF)")
    p_anim.add_argument("bag", help=BAG_HELP)
    p_anim.add_argument("--out", default=None, help="GIF file to write (default BAG/plots/run.gif, beside the "
                        "figures of slip-bag plot)")
    p_anim.add_argument("--fps", type=float, default=25.0, help="frames per second of sim time (default 25)")
    p_anim.add_argument("--start", type=float, default=None, help="first sim second to show (default start)")
    p_anim.add_argument("--duration", type=float, default=None, help="sim seconds to show (default 4)")
    args = parser.parse_args(argv)
    if args.command != "play":
        exit_quietly_on_closed_pipe()
    try:
        if args.command == "info":
            info(args.bag)
        elif args.command == "analyze":
            if args.bootstrap < 0:
                raise BagError(f"--bootstrap {args.bootstrap}: must be >= 0")
            analyze(args.bag, args.json, args.plots, args.bootstrap)
        elif args.command == "play":
            from slip_sim.ros.player import play

            play(args.bag, rate=args.rate, clock=args.clock,
                 topics=[t for t in args.topics.split(",") if t], domain_id=args.domain_id)
        elif args.command == "repair":
            repair_command(args.bag, args.out)
        elif args.command == "plot":
            plot(args.bag, args.out)
        elif args.command == "animate":
            from slip_sim.figures.bags import animate_bag

            out = args.out if args.out is not None else str(Path(args.bag) / "plots" / "run.gif")
            print(animate_bag(args.bag, out, fps=args.fps, start=args.start, duration=args.duration))
    except BagError as exc:
        fail(PROG, str(exc))
    except WireError as exc:  # messages that do not keep one model's layout
        fail(PROG, f"{args.bag}: {exc}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
