"""Benchmark: real-time mode at 1 kHz with the recorder on, a process per node and composed.

``slip-bringup CONFIG --mode real_time`` records STRIDES strides, once per process per node and once
with ``--compose`` (interleaved REPEATS times). From each run: the real-time factor bring-up prints
from the first stride on (simulated s per wall s, the start-up left out), and from its bag the age of
the command in use every tick (``/slip/command_age``: median, 99th percentile, maximum), the ticks
whose command was more than one tick old (late ticks), the watchdog trips (``/slip/events/safety``)
and the falls (a run that falls is reported, not an error). Targets: real-time factor >= 0.995, 99th
percentile <= 3 ms, no watchdog trip, no fall.

    .venv/bin/python bench/real_time.py [--strides 100] [--repeats 1] [--config biped_speed_regulator.yaml]
                                        [--runtimes both|per-node|composed]
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def run(config: str, strides: int, compose: bool, domain: int) -> dict[str, float]:
    from rosbags.highlevel import AnyReader

    work = Path(tempfile.mkdtemp(prefix="slip_rt_bench_"))
    bag = work / "bag"
    env = {k: v for k, v in os.environ.items() if k not in ("_ROS_WHEELS_BOOTSTRAP_COMPLETE", "LD_LIBRARY_PATH")}
    command = [sys.executable, "-m", "slip_sim.cli.bringup", str(ROOT / "config" / config), "--strides", str(strides),
               "--mode", "real_time", "--perturb-at", "-1", "--quiet", "--bag", str(bag), "--log-dir",
               str(work / "logs"), "--domain-id", str(domain), *(["--compose"] if compose else [])]
    proc = subprocess.run(command, capture_output=True, text=True, cwd=ROOT, env=env, timeout=3600)
    if proc.returncode != 0 and "FALL:" not in proc.stdout:  # a fall is a result (counted below), not a failure
        raise SystemExit(f"bring-up failed: {proc.stdout[-2000:]}{proc.stderr[-2000:]}")
    fell = re.search(r"FALL: (.*)", proc.stdout)
    # from the first stride on: the start (the recorder's matching, the first command) left out
    rtf = float(re.search(r"; ([0-9.]+) from the first stride on", proc.stdout).group(1))  # type: ignore[union-attr]
    with AnyReader([bag]) as reader:
        ages = np.array([reader.deserialize(raw, c.msgtype).data for c, _, raw in reader.messages(
            connections=[c for c in reader.connections if c.topic == "/slip/command_age"])])
        trips = sum(c.msgcount for c in reader.connections if c.topic == "/slip/events/safety")
        falls = sum(c.msgcount for c in reader.connections if c.topic == "/slip/events/fall")
    used = ages[ages >= 0]
    return {"rtf": rtf, "median_ms": 1e3 * float(np.median(used)), "p99_ms": 1e3 * float(np.percentile(used, 99)),
            "max_ms": 1e3 * float(used.max()), "late_ticks": int(np.sum(used > 1.5e-3)), "ticks": len(ages),
            "safety_events": trips, "falls": falls, "fall": fell.group(1) if fell else ""}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--strides", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--config", default="biped_speed_regulator.yaml")
    parser.add_argument("--runtimes", choices=("both", "per-node", "composed"), default="both",
                        help="a process per node, composed, or both interleaved (default)")
    args = parser.parse_args()
    base = 150 + os.getpid() % 50
    runtimes = {"both": (False, True), "per-node": (False,), "composed": (True,)}[args.runtimes]
    for i in range(args.repeats):
        for compose in runtimes:
            r = run(args.config, args.strides, compose, base + (2 * i + compose) % 40)
            label = "composed (1 process)   " if compose else "a process per node (5) "
            ok = r["rtf"] >= 0.995 and r["p99_ms"] <= 3.0 and r["safety_events"] == 0 and not r["falls"]
            print(f"{label}: real-time factor {r['rtf']:.3f}; command age median {r['median_ms']:.1f} ms, "
                  f"p99 {r['p99_ms']:.1f} ms, max {r['max_ms']:.1f} ms; late ticks {r['late_ticks']} of "
                  f"{r['ticks']}; safety events {r['safety_events']}; falls {r['falls']} {r['fall']}; targets "
                  f"{'met' if ok else 'NOT met'}", flush=True)


if __name__ == "__main__":
    main()
