"""``slip-check``: the thesis's checked numbers, as a table.

For every checked number (docs/conventions.md lists them with their sources): the thesis's printed value,
the value an independent implementation obtained (the reference), ours, the difference and the tolerance.
Exit code 1 if any check fails. ``slip-reproduce`` is the old name of this command.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from collections.abc import Sequence
from typing import Any

from slip_sim.analysis.thesis_checks import check_case, select
from slip_sim.cli.common import OneLineParser, exit_quietly_on_closed_pipe, fail
from slip_sim.config import ConfigError

PROG = "slip-check"


def main(argv: Sequence[str] | None = None, prog: str = PROG) -> int:
    parser = OneLineParser(
        prog=prog,
        description="Reproduce every checked number of the thesis (thesis value vs an independent "
        "implementation vs slip_biped; docs/conventions.md) and print the table. Exit code 1 if any check fails.",
    )
    parser.add_argument("--only", metavar="TEXT", help="run only the cases whose title contains TEXT")
    parser.add_argument("--json", action="store_true", help="print the rows as JSON")
    args = parser.parse_args(argv)
    exit_quietly_on_closed_pipe()
    cases = select(args.only)
    if not cases:
        fail(prog, f"no case title contains {args.only!r}")
    rows: list[dict[str, Any]] = []
    try:
        for number, case in enumerate(cases, 1):
            print(f"[{number}/{len(cases)}] {case.title} ...", file=sys.stderr, flush=True)
            rows.extend(dataclasses.asdict(row) for row in check_case(case))
    except ConfigError as exc:
        fail(prog, str(exc))
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    if args.json:
        print(json.dumps(rows))
    else:
        print_rows(rows)
    return 0 if all(row["ok"] for row in rows) else 1


def main_old_name(argv: Sequence[str] | None = None) -> int:
    """``slip-reproduce``: the old name; says so on stderr and runs ``slip-check``."""
    print("slip-reproduce: this command is now slip-check (same options); running it", file=sys.stderr)
    return main(argv, prog="slip-reproduce")


def print_rows(rows: list[dict[str, Any]]) -> None:
    current = ""
    header = (
        f"  {'quantity':24s} {'thesis':>9s} {'reference':>12s} {'ours':>12s} {'diff':>10s} {'tolerance':>10s}  ok"
    )
    for row in rows:
        if row["case"] != current:
            current = row["case"]
            print(f"\n{current}  ({row['seconds']:.1f} s)")
            if row["note"]:
                print(f"  FAILED: {row['note']}")
            print(header)
        ours, ref = row["ours"], row["reference"]
        if row["kind"] == "above":
            diff, tol = "", f"> {ref:g}"
        else:
            diff = f"{ours - ref:+.2e}"
            tol = f"{row['tolerance']:.0e}" + (" rel" if row["relative"] else "")
        print(f"  {row['quantity']:24s} {row['thesis']:>9s} {ref:12.6g} {ours:12.6g} {diff:>10s} {tol:>10s}  "
              f"{'yes' if row['ok'] else 'NO'}")
    passed = sum(r["ok"] for r in rows)
    print(f"\n{passed} of {len(rows)} checked numbers reproduced")


if __name__ == "__main__":
    sys.exit(main())
