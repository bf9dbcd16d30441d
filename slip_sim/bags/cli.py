"""``slip-bag``: inspect recorded runs. ``slip-bag info BAG``: topics, counts, duration, the stored
configuration, and which layers were active when. Bad input (missing, empty, truncated or foreign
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
    import yaml

    reader = open_bag(path)
    try:
        print(f"bag: {path}")
        print(f"duration: {reader.duration * 1e-9:.3f} s (sim time {reader.start_time * 1e-9:.3f} .. "
              f"{reader.end_time * 1e-9:.3f} s), {reader.message_count} messages")
        metadata = Path(path) / "metadata.yaml"
        custom: dict[str, str] = {}
        if metadata.exists():
            custom = (yaml.safe_load(metadata.read_text()) or {}).get("rosbag2_bagfile_information", {}).get(
                "custom_data", {}) or {}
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


def main(argv: Sequence[str] | None = None) -> int:
    parser = OneLineParser(prog=PROG, description="Inspect slip_biped bags (rosbag2, mcap or sqlite3).")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=OneLineParser)
    p_info = sub.add_parser("info", help="topics, counts, duration, configuration, active layers over time")
    p_info.add_argument("bag", help="bag directory")
    args = parser.parse_args(argv)
    try:
        if args.command == "info":
            info(args.bag)
    except BagError as exc:
        fail(PROG, str(exc))
    return 0


if __name__ == "__main__":
    sys.exit(main())
