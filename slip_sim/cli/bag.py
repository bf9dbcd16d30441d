"""``slip-bag``: inspect recorded runs. ``slip-bag info BAG``: topics, counts, duration, the stored
configuration, and which layers were active when. ``slip-bag analyze BAG [--json] [--plots DIR]``:
from the bag alone, the per-stride table, the steady state, an empirical return map with its eigenvalues
(compared with the model when the bag stores a configuration), and the recovery after each perturbation.
``play``, ``plot`` and ``animate`` are in :mod:`slip_sim.ros.player` and :mod:`slip_sim.figures.bags`.
Bad input (missing, empty, truncated or foreign bags) gives one line and exit code 2."""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from slip_sim.cli.common import OneLineParser, exit_quietly_on_closed_pipe, fail

PROG = "slip-bag"


class BagError(RuntimeError):
    pass


def open_bag(path: str) -> Any:
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import ReaderError

    bag = Path(path)
    if not bag.exists():
        raise BagError(f"{bag}: no such bag")
    if bag.is_dir() and not (bag / "metadata.yaml").exists() and (any(bag.glob("*.mcap")) or any(bag.glob("*.db3"))):
        raise BagError(f"{bag}: no metadata.yaml (the recorder did not close it); recover it with "
                       f"`slip-bag repair {bag}`")
    try:
        reader = AnyReader([bag])
        reader.open()
    except (ReaderError, Exception) as exc:  # rosbags raises several types for foreign files
        raise BagError(f"{bag}: not a readable rosbag2 bag ({type(exc).__name__}: {str(exc)[:80]})") from None
    if not any(c.topic.startswith("/slip/") for c in reader.connections):
        reader.close()
        raise BagError(f"{bag}: has no /slip/ topics (not a slip_biped run)")
    return reader


def info(path: str) -> None:
    reader = open_bag(path)
    try:
        print(f"bag: {path}")
        print(f"duration: {reader.duration * 1e-9:.3f} s (sim time {reader.start_time * 1e-9:.3f} .. "
              f"{reader.end_time * 1e-9:.3f} s), {reader.message_count} messages")
        custom = stored_config(path)
        print(f"configuration: {custom.get('slip_biped.config_path', '(not stored)')}")
        print("topics:")
        for c in sorted(reader.connections, key=lambda c: c.topic):
            print(f"  {c.topic:36s} {c.msgtype:40s} {c.msgcount:8d}")
        layers = [c for c in reader.connections if c.topic == "/slip/active_layers"]
        if layers:
            print("active layers:")
            for connection, timestamp, raw in reader.messages(connections=layers):
                status = reader.deserialize(raw, connection.msgtype)
                print(f"  t={timestamp * 1e-9:8.3f} s  {status.message}")
    finally:
        reader.close()


def stored_config(path: str) -> dict[str, str]:
    import yaml

    metadata = Path(path) / "metadata.yaml"
    if not metadata.exists():
        return {}
    info_ = (yaml.safe_load(metadata.read_text()) or {}).get("rosbag2_bagfile_information", {})
    return dict(info_.get("custom_data", {}) or {})  # also in /slip/run_config (see writer.RUN_CONFIG_TOPIC)


def stored_model(custom: dict[str, str]) -> Any | None:
    """The model of the configuration stored in the bag, when there is one that loads."""
    import tempfile

    from slip_sim.config import ConfigError, load_config
    from slip_sim.models import registry

    text = custom.get("slip_biped.config")
    if not text:
        return None
    with tempfile.NamedTemporaryFile("w", suffix=".yaml") as handle:
        handle.write(text)
        handle.flush()
        try:
            config = load_config(handle.name)
            return config, registry.build(config)
        except ConfigError:
            return None


#: the longest bag whose perturbations are replayed on the model (accurate engine, ~30 ms a stride)
REPLAY_MAX_STRIDES = 1000


def model_stability(model: Any, series: Any = None, bootstrap: int = 400) -> dict[str, Any]:
    """The model's fixed point and eigenvalues (the thesis's analysis), for comparison with the bag; with
    ``series`` (the bag's), also the bag's estimator applied to the model under the bag's perturbations
    (``same_estimator``: max|eig| and the recovery after each perturbation)."""
    from slip_sim.analysis.return_map import FixedPointError, find_fixed_point
    from slip_sim.bags.analysis import model_series, stability
    from slip_sim.models import registry

    config, sim = model
    try:
        fp = find_fixed_point(sim.stride, registry.to_internal(sim, config.guess))
    except FixedPointError as exc:
        return {"error": str(exc)}
    eig = sorted(fp.eigenvalues, key=lambda e: -abs(e))
    report: dict[str, Any] = {
        "max_abs_eigenvalue": fp.max_abs_eigenvalue, "eigenvalues": [[e.real, e.imag] for e in eig],
        "fixed_point": dict(zip(sim.section_names, map(float, fp.section), strict=True))}
    if series is not None and len(series.sections) > REPLAY_MAX_STRIDES:
        report["same_estimator"] = {"skipped": f"{len(series.sections)} strides (the replay runs up to "
                                               f"{REPLAY_MAX_STRIDES}, ~30 ms a stride)"}
    elif series is not None:
        replay, fell = model_series(sim, np.asarray(fp.section, dtype=float), series)
        found = stability(replay, bootstrap=bootstrap)
        same: dict[str, Any] = {"sections": len(replay.sections), "fell": fell, "problems": found.problems,
                                "recovery_strides": [r.recovery_strides for r in found.recoveries]}
        if found.return_map is not None:
            rm = found.return_map
            same.update(max_abs_eigenvalue=rm.max_abs_eigenvalue, max_abs_eigenvalue_std=rm.max_abs_eigenvalue_std,
                        max_abs_eigenvalue_interval=list(rm.max_abs_eigenvalue_interval), pairs=rm.pairs)
        report["same_estimator"] = same
    return report


def read_run(path: str) -> tuple[list[Any], list[Any], dict[int, float]]:
    """(stride events, joint states, stride-layer desired-speed updates by stamp) of a bag."""
    from slip_msgs_py import biped_wire as wire

    reader = open_bag(path)
    wanted_topics = ("/slip/events/stride", "/slip/joint_states", "/slip/stride_layer/references")
    strides: list[Any] = []
    states: list[Any] = []
    updates: dict[int, float] = {}
    try:
        wanted = [c for c in reader.connections if c.topic in wanted_topics]
        for connection, _, raw in reader.messages(connections=wanted):
            msg = reader.deserialize(raw, connection.msgtype)
            if connection.topic == "/slip/events/stride":
                strides.append(msg)
            elif connection.topic == "/slip/joint_states":
                states.append(msg)
            elif "desired_speed" in msg.name:
                updates[wire.stamp_ns(msg.header.stamp)] = float(msg.position[list(msg.name).index("desired_speed")])
    except Exception as exc:  # a truncated file surfaces mid-iteration
        raise BagError(f"{path}: unreadable past {len(strides)} strides ({type(exc).__name__}: "
                       f"{str(exc)[:80]}); try slip-bag repair") from None
    finally:
        reader.close()
    if not strides or len(states) < 2:
        raise BagError(f"{path}: no complete stride recorded")
    return strides, states, updates


def analyze(path: str, as_json: bool, plots: str | None = None, bootstrap: int = 400) -> None:
    import json

    from slip_sim.bags.analysis import MAP_NAMES, as_dicts, section_series, stability, stride_table

    strides, states, updates = read_run(path)
    custom = stored_config(path)
    model = stored_model(custom)
    rows = stride_table(strides, states, float(model[1].weight) if model else None)
    series = section_series(strides, updates)
    found = stability(series, bootstrap=bootstrap)
    model_result = model_stability(model, series, bootstrap) if model and found.return_map is not None else None
    report: dict[str, Any] = {"bag": path, "strides": as_dicts(rows), "problems": found.problems}
    if found.steady is not None:
        st = found.steady
        report["steady_state"] = {"first_stride": rows[st.first].index, "last_stride": rows[st.last].index,
                                  "mean": dict(zip(MAP_NAMES, map(float, st.mean), strict=True)),
                                  "spread": dict(zip(MAP_NAMES, map(float, st.spread), strict=True))}
    if found.return_map is not None:
        report["return_map"] = found.return_map.summary()
    if model_result is not None:
        report["model"] = model_result
    report["recoveries"] = [
        {"stride": rows[r.stride].index, "perturbation": dict(zip(MAP_NAMES, r.perturbation, strict=True)),
         "recovery_strides": r.recovery_strides, "recovery_time_s": r.recovery_time, "overshoot": r.overshoot}
        for r in found.recoveries]
    if plots:
        from slip_sim.figures.bags import plot_perturbation_responses

        try:
            Path(plots).mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise BagError(f"--plots {plots}: {exc}") from None
        figure = plot_perturbation_responses(rows, [rows[r.stride].index for r in found.recoveries], Path(plots),
                                             steady=found.center_section())
        report["plots"] = [str(figure)]
    if as_json:
        print(json.dumps(finite_or_null(report), allow_nan=False))
        return
    print_report(rows, report)


def finite_or_null(value: Any) -> Any:
    """NaN / inf -> None, recursively: strict JSON (jq and friends reject NaN)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite_or_null(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_or_null(v) for v in value]
    return value


def print_report(rows: list[Any], report: dict[str, Any]) -> None:
    import math

    print(f"{'stride':>6} {'t[s]':>8} {'v[m/s]':>7} {'delta':>7} {'alpha':>7} {'T[s]':>6} {'L[m]':>6} "
          f"{'vavg':>6} {'W[J]':>7} {'CoT':>6} {'v_des':>6}")
    for r in rows:
        sec = r.section
        print(f"{r.index:6d} {r.time:8.3f} {sec['speed_mps']:7.4f} {sec['velocity_angle_deg']:7.3f} "
              f"{sec['trunk_angle_deg']:7.3f} {r.stride_time:6.4f} {r.stride_length:6.4f} {r.mean_speed:6.4f} "
              f"{r.hip_work:7.2f} {r.cost_of_transport:6.4f} {r.desired_speed:6.3f}")
    print("(angles in degrees)")
    if "steady_state" in report:
        st = report["steady_state"]
        m = st["mean"]
        print(f"steady state: strides {st['first_stride']}..{st['last_stride']}: v = {m['speed']:.4f} m/s, "
              f"delta = {math.degrees(m['velocity_angle']):.3f} deg, alpha = {math.degrees(m['trunk_angle']):.3f} "
              f"deg, alpha_dot = {math.degrees(m['trunk_rate']):.3f} deg/s (jitter in v {st['spread']['speed']:.1e})")
    if "return_map" in report:
        rm = report["return_map"]
        moduli = ", ".join(f"{math.hypot(*e):.3f}" for e in rm["eigenvalues"])
        lo, hi = rm["max_abs_eigenvalue_interval"]
        print(f"empirical return map ({rm['pairs']} stride pairs, {len(rm['names'])} coordinates, rank {rm['rank']}): "
              f"max|eig| = {rm['max_abs_eigenvalue']:.4f} +- {rm['max_abs_eigenvalue_std']:.4f} "
              f"(95 % bootstrap {lo:.3f}..{hi:.3f}); |eig| = {moduli}")
    if "model" in report:
        mo = report["model"]
        if "error" in mo:
            print(f"model (stored configuration): no fixed point ({mo['error']})")
        else:
            diff = report["return_map"]["max_abs_eigenvalue"] - mo["max_abs_eigenvalue"]
            print(f"model (stored configuration): max|eig| = {mo['max_abs_eigenvalue']:.4f}; bag - model = {diff:+.4f}")
            same = mo.get("same_estimator", {})
            if "skipped" in same:
                print(f"model through this estimator: skipped, {same['skipped']}")
            if "max_abs_eigenvalue" in same:
                diff = report["return_map"]["max_abs_eigenvalue"] - same["max_abs_eigenvalue"]
                print(f"model through this estimator (same perturbations, {same['pairs']} pairs): max|eig| = "
                      f"{same['max_abs_eigenvalue']:.4f} +- {same['max_abs_eigenvalue_std']:.4f}; bag - that = "
                      f"{diff:+.4f}" + (f" (the model fell: {same['fell']})" if same["fell"] else ""))
                bag = [r["recovery_strides"] for r in report["recoveries"]]
                if len(bag) == len(same["recovery_strides"]):
                    print("recovery strides, bag / model: " + ", ".join(
                        f"{'-' if b is None else b}/{'-' if m is None else m}"
                        for b, m in zip(bag, same["recovery_strides"], strict=True)))
    for r in report["recoveries"]:
        pert = r["perturbation"]
        what = (f"dv={pert['speed']:+.3f} m/s, d_alpha={math.degrees(pert['trunk_angle']):+.2f} deg, "
                f"d_alpha_dot={math.degrees(pert['trunk_rate']):+.2f} deg/s")
        over = ", ".join(f"{k} {v:.0%}" for k, v in r["overshoot"].items())
        if r["recovery_strides"] is None:
            print(f"perturbation at stride {r['stride']} ({what}): not back in the ch. 4 neighbourhood")
        else:
            print(f"perturbation at stride {r['stride']} ({what}): recovered in {r['recovery_strides']} strides "
                  f"({r['recovery_time_s']:.2f} s); overshoot {over or 'none'}")
    for problem in report["problems"]:
        print(f"note: {problem}")
    for plot in report.get("plots", []):
        print(f"plot: {plot}")


def main(argv: Sequence[str] | None = None) -> int:
    from slip_msgs_py.biped_wire import WireError

    parser = OneLineParser(prog=PROG, description="Inspect slip_biped bags (rosbag2, mcap or sqlite3).")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=OneLineParser)
    p_info = sub.add_parser("info", help="topics, counts, duration, configuration, active layers over time")
    p_info.add_argument("bag", help="bag directory")
    p_an = sub.add_parser("analyze", help="per-stride table from the bag alone: section state, stride time and "
                          "length, mean speed, hip work from recorded torques, cost of transport")
    p_an.add_argument("bag", help="bag directory")
    p_an.add_argument("--json", action="store_true", help="print one JSON object")
    p_an.add_argument("--plots", default=None, metavar="DIR", help="write perturbation-response figures here")
    p_an.add_argument("--bootstrap", type=int, default=400,
                      help="bootstrap resamples for the eigenvalue uncertainty (default 400)")
    p_play = sub.add_parser("play", help="republish every message with its original stamp (like ros2 bag play)")
    p_play.add_argument("bag", help="bag directory")
    p_play.add_argument("--rate", type=float, default=1.0, help="playback speed factor (default 1)")
    p_play.add_argument("--clock", action="store_true", help="publish /clock from the bag's time line")
    p_play.add_argument("--topics", default="", help="comma list of topics to play (default all)")
    p_play.add_argument("--domain-id", type=int, default=None, help="ROS domain id (default: ROS_DOMAIN_ID)")
    p_rep = sub.add_parser("repair", help="recover a bag whose recorder was killed into a new bag")
    p_rep.add_argument("bag", help="bag directory (or its .mcap / .db3 file)")
    p_rep.add_argument("--out", default=None, help="new bag directory (default BAG.repaired)")
    p_plot = sub.add_parser("plot", help="time-series figures: speed, trunk angle, leg angles, torques, events")
    p_plot.add_argument("bag", help="bag directory")
    p_plot.add_argument("--out", default=None, help="output directory (default BAG/plots)")
    p_anim = sub.add_parser("animate", help="stick-figure animation of the run (GIF)")
    p_anim.add_argument("bag", help="bag directory")
    p_anim.add_argument("--out", default="run.gif", help="GIF file to write (default run.gif)")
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
            from slip_sim.bags.repair import RepairError, repair

            try:
                print(repair(args.bag, args.out).summary())
            except RepairError as exc:
                raise BagError(str(exc)) from None
        elif args.command == "plot":
            from slip_sim.figures.bags import plot_bag

            for path in plot_bag(args.bag, args.out):
                print(path)
        elif args.command == "animate":
            from slip_sim.figures.bags import animate_bag

            print(animate_bag(args.bag, args.out, fps=args.fps, start=args.start, duration=args.duration))
    except BagError as exc:
        fail(PROG, str(exc))
    except WireError as exc:  # a message layout other than the biped's
        fail(PROG, f"{args.bag}: {exc} ({args.command} reads biped runs; a Trunk-SLIP / actuated-SLIP bag "
                   f"supports info, play and repair)")
    return 0


if __name__ == "__main__":
    # Run the imported module's main: under `python -m` this file is __main__, and BagError raised by
    # modules that import slip_sim.cli.bag (the player) would be another class than __main__.BagError.
    from slip_sim.cli import bag as cli

    sys.exit(cli.main())
