"""``slip-bag``: inspect recorded runs. ``slip-bag info BAG``: topics, counts, duration, the stored
configuration, and which layers were active when. ``slip-bag analyze BAG [--json]``: the per-stride
table from the bag alone. Bad input (missing, empty, truncated or foreign
bags) gives one line and exit code 2."""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from slip_sim.cli_common import OneLineParser, fail

PROG = "slip-bag"


class BagError(RuntimeError):
    pass


def open_bag(path: str) -> Any:
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import ReaderError

    bag = Path(path)
    if not bag.exists():
        raise BagError(f"{bag}: no such bag")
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
    return dict(info_.get("custom_data", {}) or {})


def weight_from(custom: dict[str, str]) -> float | None:
    """(m_b + 2 m_l) g of the configuration stored in the bag, when there is one."""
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
            return float(registry.build(load_config(handle.name)).weight)
        except ConfigError:
            return None


def analyze(path: str, as_json: bool) -> None:
    import json

    from slip_sim.bags.analysis import as_dicts, stride_table

    reader = open_bag(path)
    try:
        wanted = [c for c in reader.connections if c.topic in ("/slip/events/stride", "/slip/joint_states")]
        strides: list[Any] = []
        states: list[Any] = []
        for connection, _, raw in reader.messages(connections=wanted):
            msg = reader.deserialize(raw, connection.msgtype)
            (strides if connection.topic == "/slip/events/stride" else states).append(msg)
    finally:
        reader.close()
    if not strides or len(states) < 2:
        raise BagError(f"{path}: no complete stride recorded")
    rows = stride_table(strides, states, weight_from(stored_config(path)))
    if as_json:
        print(json.dumps({"bag": path, "strides": as_dicts(rows)}))
        return
    print(f"{'stride':>6} {'t[s]':>8} {'v[m/s]':>7} {'delta':>7} {'alpha':>7} {'T[s]':>6} {'L[m]':>6} "
          f"{'vavg':>6} {'W[J]':>7} {'CoT':>6} {'v_des':>6}")
    for r in rows:
        sec = r.section
        print(f"{r.index:6d} {r.time:8.3f} {sec['speed_mps']:7.4f} {sec['velocity_angle_deg']:7.3f} "
              f"{sec['trunk_angle_deg']:7.3f} {r.stride_time:6.4f} {r.stride_length:6.4f} {r.mean_speed:6.4f} "
              f"{r.hip_work:7.2f} {r.cost_of_transport:6.4f} {r.desired_speed:6.3f}")


def main(argv: Sequence[str] | None = None) -> int:
    parser = OneLineParser(prog=PROG, description="Inspect slip_biped bags (rosbag2, mcap or sqlite3).")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=OneLineParser)
    p_info = sub.add_parser("info", help="topics, counts, duration, configuration, active layers over time")
    p_info.add_argument("bag", help="bag directory")
    p_an = sub.add_parser("analyze", help="per-stride table from the bag alone: section state, stride time and "
                          "length, mean speed, hip work from recorded torques, cost of transport")
    p_an.add_argument("bag", help="bag directory")
    p_an.add_argument("--json", action="store_true", help="print one JSON object")
    p_play = sub.add_parser("play", help="republish every message with its original stamp (like ros2 bag play)")
    p_play.add_argument("bag", help="bag directory")
    p_play.add_argument("--rate", type=float, default=1.0, help="playback speed factor (default 1)")
    p_play.add_argument("--clock", action="store_true", help="publish /clock from the bag's time line")
    p_play.add_argument("--topics", default="", help="comma list of topics to play (default all)")
    p_play.add_argument("--domain-id", type=int, default=None, help="ROS domain id (default: ROS_DOMAIN_ID)")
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
    try:
        if args.command == "info":
            info(args.bag)
        elif args.command == "analyze":
            analyze(args.bag, args.json)
        elif args.command == "play":
            from slip_sim.bags.player import play

            play(args.bag, rate=args.rate, clock=args.clock,
                 topics=[t for t in args.topics.split(",") if t], domain_id=args.domain_id)
        elif args.command == "plot":
            from slip_sim.bags.plots import plot_bag

            for path in plot_bag(args.bag, args.out):
                print(path)
        elif args.command == "animate":
            from slip_sim.bags.plots import animate_bag

            print(animate_bag(args.bag, args.out, fps=args.fps, start=args.start, duration=args.duration))
    except BagError as exc:
        fail(PROG, str(exc))
    return 0


if __name__ == "__main__":
    sys.exit(main())
