"""What the stability monitor costs a real-time run: ``slip-bringup --mode real_time`` at 1 kHz (all three
layers, recorder on), alternately without and with ``--monitor``, ROUNDS times each. Per run, from the bag's
``/slip/command_age`` (the age of the command the simulator applied, every tick): the median, 99th
percentile and maximum age, and the share of ticks whose command answered the previous tick or this one
(age <= one period). Printed: each run, then per setting the median over its runs and the ratio with /
without.

    .venv/bin/python bench/monitor_cost.py [--rounds 3] [--strides 20]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def command_ages(bag: Path) -> list[float]:
    """The recorded command ages (s), the -1 of ticks without a command dropped."""
    from slip_sim.bags.reader import open_bag, topic_connections

    reader = open_bag(bag)
    try:
        connections, _ = topic_connections(reader, "/slip/command_age")
        ages = [float(reader.deserialize(raw, c.msgtype).data)
                for c, _, raw in reader.messages(connections=connections)]
    finally:
        reader.close()
    return [a for a in ages if a >= 0]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--strides", type=int, default=20)
    parser.add_argument("--config", default=str(ROOT / "config" / "biped_speed_regulator.yaml"))
    args = parser.parse_args()

    import numpy as np

    work = Path(tempfile.mkdtemp(prefix="monitor_cost_"))
    env = {k: v for k, v in os.environ.items() if k not in ("_ROS_WHEELS_BOOTSTRAP_COMPLETE", "LD_LIBRARY_PATH")}
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    results: dict[str, list[tuple[float, float, float, float]]] = {"without": [], "with": []}
    for round_ in range(args.rounds):
        for setting in ("without", "with"):
            bag = work / f"{setting}_{round_}"
            command = [sys.executable, "-m", "slip_sim.cli.bringup", args.config, "--mode", "real_time", "--strides",
                       str(args.strides), "--quiet", "--bag", str(bag), "--log-dir",
                       str(work / f"logs_{setting}_{round_}"), *(["--monitor"] if setting == "with" else [])]
            proc = subprocess.run(command, capture_output=True, text=True, cwd=ROOT, env=env, timeout=600)
            if proc.returncode != 0:
                print(f"{setting} run {round_}: exit {proc.returncode}: {proc.stdout[-300:]} {proc.stderr[-300:]}")
                continue
            ages = np.array(command_ages(bag)) * 1e3
            row = (float(np.median(ages)), float(np.percentile(ages, 99)), float(ages.max()),
                   float(np.mean(ages <= 1.0 + 1e-9)))
            results[setting].append(row)
            print(f"{setting:7s} monitor, run {round_}: command age median {row[0]:.2f} ms, p99 {row[1]:.2f} ms, "
                  f"max {row[2]:.2f} ms; {100 * row[3]:.1f} % of ticks within one period", flush=True)
    summary = {k: tuple(statistics.median(r[i] for r in v) for i in range(4)) for k, v in results.items() if v}
    for setting, (median, p99, worst, fresh) in summary.items():
        print(f"{setting} the monitor (median of {len(results[setting])} runs): median {median:.2f} ms, p99 "
              f"{p99:.2f} ms, max {worst:.2f} ms, {100 * fresh:.1f} % within one period")
    if len(summary) == 2:
        print(f"ratio with / without: p99 {summary['with'][1] / summary['without'][1]:.2f}, share within one "
              f"period {summary['with'][3] / summary['without'][3]:.3f}")


if __name__ == "__main__":
    main()
