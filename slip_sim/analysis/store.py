"""Resumable results: a study directory (progress is :mod:`slip_sim.progress`).

A study directory (``--out DIR``) holds

- ``study.json``: what was asked (model, configuration text hash, every argument that changes a
  result; not the worker count or the scheduler, which do not) and, for information, when;
- ``results.csv``: one row per finished grid point, appended (and flushed) as points finish, sorted by
  point index when the study completes. Floats are written with ``repr`` so they read back bit-exact
  (a resumed continuation starts from exactly the stored fixed point).

Opening a directory that holds a different study is a :class:`StudyMismatchError` (one line naming what
differs); ``fresh=True`` discards it instead. A row cut short by a kill (the last line) is dropped.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import time
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, TextIO

from slip_sim.config import ConfigError

STUDY_FILE = "study.json"
RESULTS_FILE = "results.csv"
FORMAT_VERSION = 1


class StudyMismatchError(ConfigError):
    """The directory holds results of different arguments."""


def cell(value: object) -> str:
    """A CSV cell: floats bit-exact (repr), bools as 0/1, None as empty."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return " ".join(cell(v) for v in value)
    return str(value)


def to_float(text: str | None) -> float:
    if text is None or text == "":
        return math.nan
    try:
        return float(text)
    except ValueError:
        return math.nan


def floats(text: str | None) -> tuple[float, ...]:
    if not text:
        return ()
    return tuple(float(v) for v in text.split())


class ResultStore:
    """The rows of one study, in memory and in ``DIR/results.csv``."""

    def __init__(self, directory: Path, spec: Mapping[str, Any], columns: Sequence[str], *,
                 fresh: bool = False) -> None:
        self.directory = Path(directory)
        self.spec = json.loads(json.dumps(spec, sort_keys=True))
        self.columns = list(columns)
        self.rows: dict[int, dict[str, str]] = {}
        self.fresh = fresh
        self._handle: TextIO | None = None

    @property
    def results_path(self) -> Path:
        return self.directory / RESULTS_FILE

    def open(self) -> None:
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ConfigError(f"--out {self.directory}: cannot create ({exc.strerror})") from None
        study = self.directory / STUDY_FILE
        if self.fresh:
            for name in (STUDY_FILE, RESULTS_FILE):
                (self.directory / name).unlink(missing_ok=True)
        if study.exists():
            try:
                stored = json.loads(study.read_text())
            except (OSError, json.JSONDecodeError):
                raise StudyMismatchError(
                    f"--out {self.directory}: {STUDY_FILE} is unreadable; use --fresh or another --out"
                ) from None
            old = stored.get("spec", {})
            if old != self.spec:
                keys = sorted(k for k in set(old) | set(self.spec) if old.get(k) != self.spec.get(k))
                raise StudyMismatchError(
                    f"--out {self.directory} holds a different study (differs in: {', '.join(keys)}); "
                    "use another --out, or --fresh to discard it"
                )
            self._read_rows()
        else:
            record = {"format": FORMAT_VERSION, "spec": self.spec, "created": time.strftime("%Y-%m-%d %H:%M:%S")}
            study.write_text(json.dumps(record, indent=1, sort_keys=True) + "\n")
            self.results_path.unlink(missing_ok=True)
        self._rewrite()

    def _read_rows(self) -> None:
        path = self.results_path
        if not path.exists():
            return
        text = path.read_text()
        lines = text.splitlines(keepends=True)
        if lines and not lines[-1].endswith("\n"):
            lines = lines[:-1]  # cut short by a kill
        reader = csv.reader(io.StringIO("".join(lines)))
        header = next(reader, None)
        if header is None:
            return
        if header != self.columns:
            raise StudyMismatchError(
                f"--out {self.directory}: {RESULTS_FILE} has other columns (an older version?); "
                "use another --out, or --fresh to discard it"
            )
        for record in reader:
            if len(record) != len(self.columns):
                continue
            row = dict(zip(self.columns, record, strict=True))
            try:
                index = int(row["index"])
            except ValueError:
                continue
            self.rows[index] = row

    def _rewrite(self) -> None:
        """Write every known row (sorted by index) and reopen for appending."""
        self.close()
        tmp = self.results_path.with_suffix(".csv.tmp")
        with tmp.open("w", newline="") as handle:
            writer = csv.writer(handle, lineterminator="\n")
            writer.writerow(self.columns)
            for index in sorted(self.rows):
                writer.writerow([self.rows[index].get(c, "") for c in self.columns])
        os.replace(tmp, self.results_path)
        self._handle = self.results_path.open("a", newline="")

    def done(self, index: int) -> bool:
        return index in self.rows

    def add(self, rows: Iterable[Mapping[str, object]]) -> None:
        assert self._handle is not None, "open() first"
        writer = csv.writer(self._handle, lineterminator="\n")
        for row in rows:
            text = {c: cell(row.get(c)) for c in self.columns}
            self.rows[int(text["index"])] = text
            writer.writerow([text[c] for c in self.columns])
        self._handle.flush()

    def finish(self) -> None:
        self._rewrite()
        self.close()

    def close(self) -> None:
        if self._handle is not None:
            self._handle.close()
            self._handle = None

    def sorted_rows(self) -> list[dict[str, str]]:
        return [self.rows[i] for i in sorted(self.rows)]
