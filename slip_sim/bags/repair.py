"""``slip-bag repair BAG [--out DIR]``: recover a bag whose recorder died (SIGKILL, power loss) into a
new, complete bag. The original is never modified.

What a killed recorder leaves, and what comes back:

- **mcap**: ``rosbags`` writes messages into 1 MiB chunks and each full chunk goes to the file at
  once; the summary, footer and ``metadata.yaml`` are written at close. Repair reads the file record by
  record (the ``mcap`` package's stream reader) and keeps every complete chunk: at most the last,
  incomplete chunk (< 1 MiB, about 1 s of a 1 kHz run) is lost.
- **sqlite3**: the recorder commits every :data:`slip_sim.bags.writer.COMMIT_EVERY` messages, so every
  committed row is recovered (SQLite rolls back only the open transaction): at most that many
  messages are lost.

The run's configuration is in the metadata (written at close) *and* in a ``/slip/run_config``
message written when the bag is opened, so a repaired bag still carries it.

The cut can fall inside a control tick (its ``/clock`` kept, its state lost, or the reverse), so the
repaired bag ends at the last tick whose every per-tick message survived (:data:`TICK_TOPICS` present in
the bag): the state and ``/clock`` counts match. A run directory (a recorder respawned into segments,
:func:`slip_sim.bags.reader.segments`) is repaired segment by segment: ``segment_NNN.killed`` into
``segment_NNN`` (:func:`repair_run`).
"""

from __future__ import annotations

import contextlib
import sqlite3
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from slip_msgs_py.topics import CLOCK, JOINT_STATES, SENSOR_TOPICS, TRUTH_JOINT_STATES
from slip_sim.bags.errors import RecordingError, RepairError
from slip_sim.bags.reader import KILLED_SUFFIX, SEGMENT_PATTERN
from slip_sim.bags.writer import RUN_CONFIG_TOPIC, BagRecorder, decode_run_config


@dataclass
class RepairReport:
    source: Path
    output: Path
    storage: str
    counts: Counter[str] = field(default_factory=Counter)
    end_time_ns: int = 0
    stopped_at: str = ""  # why reading stopped early ("" if the file was complete)
    last_tick_ns: int | None = None  # the stamp of the last complete control tick (None: no per-tick topic)
    trimmed: int = 0  # per-tick messages after it dropped (a tick cut in two)

    def summary(self) -> str:
        total = sum(self.counts.values())
        tail = f"; the rest was unreadable ({self.stopped_at})" if self.stopped_at else ""
        cut = f"; {self.trimmed} messages of an incomplete last tick dropped" if self.trimmed else ""
        return (f"recovered {total} messages on {len(self.counts)} topics up to sim time "
                f"{self.end_time_ns * 1e-9:.3f} s from {self.source} ({self.storage}) into {self.output}{tail}{cut}")


#: the topics published once per control tick, stamped with the tick (the repaired bag keeps whole ticks)
TICK_TOPICS = tuple(topic.name for topic in (CLOCK, JOINT_STATES, *SENSOR_TOPICS, TRUTH_JOINT_STATES))


Record = tuple[str, str, int, bytes]  # topic, type, timestamp ns, serialized message


def _storage_file(bag: Path) -> tuple[Path, str]:
    if bag.is_file():
        files = [bag]
    elif bag.is_dir():
        files = sorted(bag.glob("*.mcap")) + sorted(bag.glob("*.db3"))
    else:
        raise RepairError(f"{bag}: no such bag")
    if not files:
        raise RepairError(f"{bag}: no .mcap or .db3 file to recover")
    if len(files) > 1:
        raise RepairError(f"{bag}: {len(files)} storage files; repair one at a time (pass the file)")
    path = files[0]
    if path.suffix == ".mcap":
        return path, "mcap"
    if path.suffix == ".db3":
        return path, "sqlite3"
    raise RepairError(f"{path}: not an .mcap or .db3 file")


def _mcap_records(path: Path, report: RepairReport) -> Iterator[Record]:
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader

    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, str]] = {}
    with path.open("rb") as handle:
        try:
            for record in StreamReader(handle, validate_crcs=True).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record.name
                elif isinstance(record, Channel):
                    channels[record.id] = (record.topic, schemas.get(record.schema_id, ""))
                elif isinstance(record, Message) and record.channel_id in channels:
                    topic, msgtype = channels[record.channel_id]
                    yield topic, msgtype, record.log_time, bytes(record.data)
        except Exception as exc:  # a truncated record surfaces as one of several errors
            report.stopped_at = f"{type(exc).__name__}: {str(exc)[:60]}" if str(exc) else type(exc).__name__


def _sqlite_records(path: Path, report: RepairReport) -> Iterator[Record]:
    try:
        with contextlib.closing(sqlite3.connect(f"file:{path}?mode=ro", uri=True)) as conn:
            topics = {tid: (name, msgtype) for tid, name, msgtype in conn.execute("SELECT id, name, type FROM topics")}
            rows = conn.execute("SELECT topic_id, timestamp, data FROM messages ORDER BY id")
            for topic_id, timestamp, data in rows:
                if topic_id in topics:
                    name, msgtype = topics[topic_id]
                    yield name, msgtype, int(timestamp), bytes(data)
    except sqlite3.DatabaseError as exc:
        report.stopped_at = f"sqlite: {exc}"


def repair(bag: str | Path, out: str | Path | None = None) -> RepairReport:
    """Copy every recoverable message of ``bag`` into a new bag at ``out`` (default ``BAG.repaired``)."""
    source = Path(bag)
    path, storage = _storage_file(source)
    output = Path(out) if out is not None else source.with_name(source.name + ".repaired")
    if output.exists():
        raise RepairError(f"{output} exists; choose a new --out")
    report = RepairReport(source, output, storage)
    read = _mcap_records if storage == "mcap" else _sqlite_records
    last: dict[str, int] = {}  # first pass: the last stamp of each per-tick topic
    for topic, _, timestamp, _ in read(path, report):
        if topic in TICK_TOPICS:
            last[topic] = max(last.get(topic, timestamp), timestamp)
    report.last_tick_ns = min(last.values()) if last else None
    records = read(path, report)
    first = next(records, None)
    if first is None:
        raise RepairError(f"{path}: no complete message to recover"
                          + (f" ({report.stopped_at})" if report.stopped_at else ""))
    custom = decode_run_config(first[3]) if first[0] == RUN_CONFIG_TOPIC else {}
    try:
        with BagRecorder(output, storage, custom, config_message=False) as writer:
            for topic, msgtype, timestamp, data in _chain(first, records):
                if report.last_tick_ns is not None and topic in TICK_TOPICS and timestamp > report.last_tick_ns:
                    report.trimmed += 1
                    continue
                if topic not in writer.types:
                    writer.add_topic(topic, msgtype)
                writer.write(topic, data, timestamp)
                report.counts[topic] += 1
                report.end_time_ns = max(report.end_time_ns, timestamp)
    except RecordingError as exc:
        raise RepairError(str(exc)) from None
    return report


def repair_run(run: str | Path) -> list[RepairReport]:
    """Repair every killed segment of a run directory (``segment_NNN.killed`` without its
    ``segment_NNN``) into ``segment_NNN``; the reports, in order (empty: nothing to repair). A
    ``segment_NNN`` without ``metadata.yaml`` (its recorder and bring-up both killed) is first set aside as
    ``segment_NNN.killed``."""
    directory = Path(run)
    for unclosed in sorted(p for p in directory.iterdir() if SEGMENT_PATTERN.fullmatch(p.name)
                           and not (p / "metadata.yaml").exists()):
        target = unclosed.with_name(unclosed.name + KILLED_SUFFIX)
        if target.exists():
            raise RepairError(f"{unclosed}: no metadata.yaml, and {target.name} exists too; remove one")
        unclosed.rename(target)
    killed = sorted(p for p in directory.iterdir() if p.name.endswith(KILLED_SUFFIX)
                    and SEGMENT_PATTERN.fullmatch(p.name.removesuffix(KILLED_SUFFIX))
                    and not (directory / p.name.removesuffix(KILLED_SUFFIX)).exists())
    return [repair(p, directory / p.name.removesuffix(KILLED_SUFFIX)) for p in killed]


def _chain(first: Record, rest: Iterator[Record]) -> Iterator[Record]:
    yield first
    yield from rest
