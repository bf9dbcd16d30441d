"""Benchmark: the hardware interface's timing, the estimator and the real-time law chained into the
controller manager's tick (``--chain estimator,real_time``) against each in its own process (``--chain
none``), interleaved REPEATS times on the same machine.

``slip-bringup config/biped_hardware.yaml`` records STRIDES strides:

* ``--mode real_time`` at 1 kHz (targets: real-time factor >= 0.995, >= 99.5 % of the ticks with a fresh
  effort command, command age p99 <= 2 ms, no safe-policy takeover, no fall). From the bag: the age of the
  effort in use every tick (``/slip/command_age``, the simulator's: fresh = at most one tick old), the safety
  events and falls, and the controller manager's own tick timing (its ``/diagnostics`` summaries: latency
  p99, overruns, CPU per tick);
* ``--mode lockstep`` (target: real-time factor >= 1.5): the real-time factor from the first stride on.

For each run, every process's CPU seconds per control tick from the first stride on (``/proc/PID/stat``).
Printed as a table and, with ``--json FILE``, written as JSON.

    .venv/bin/python bench/hardware_timing.py [--strides 60] [--repeats 3] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "config" / "biped_hardware.yaml"
CHAINS = ("estimator,real_time", "none")
CLOCK_TICKS = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int) -> float | None:
    """utime + stime of a live process (s), or None once it is gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS


def run(mode: str, chain: str, strides: int, domain: int) -> dict[str, object]:
    from rosbags.highlevel import AnyReader

    work = Path(tempfile.mkdtemp(prefix="slip_hw_bench_"))
    bag = work / "bag"
    env = {k: v for k, v in os.environ.items() if k not in ("_ROS_WHEELS_BOOTSTRAP_COMPLETE", "LD_LIBRARY_PATH")}
    command = [sys.executable, "-m", "slip_sim.cli.bringup", str(CONFIG), "--strides", str(strides), "--mode", mode,
               "--chain", chain, "--perturb-at", "-1", "--bag", str(bag), "--log-dir", str(work / "logs"),
               "--domain-id", str(domain)]
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT, env=env)
    assert proc.stdout is not None
    pids: dict[str, int] = {}
    cpu: dict[str, float] = {}
    at_first_stride: tuple[float, dict[str, float]] | None = None  # (its sim time, the CPU s then)
    lines: list[str] = []
    os.set_blocking(proc.stdout.fileno(), False)
    while proc.poll() is None:
        for line in iter(proc.stdout.readline, ""):
            lines.append(line)
            if "processes (PID):" in line:
                pids = {name: int(pid) for name, pid in re.findall(r"(\w+)=(\d+)", line.split("(PID):")[1])}
        for name, pid in pids.items():
            seconds = cpu_seconds(pid)
            if seconds is not None:
                cpu[name] = seconds
        first = next((m for line in lines if (m := re.match(r"\s+0\s+([0-9.]+)\s", line))), None)
        if first and at_first_stride is None:  # CPU from the first stride on: the start-up (imports) left out
            at_first_stride = (float(first.group(1)), dict(cpu))
        time.sleep(0.2)
    lines += proc.stdout.readlines()
    out = "".join(lines)
    if proc.returncode not in (0, 1):
        raise SystemExit(f"bring-up failed ({proc.returncode}): {out[-3000:]}")
    found = re.search(r"; ([0-9.]+) from the first stride on", out)
    rtf = float(found.group(1)) if found else float("nan")  # (no stride completed: a fall in the first)
    with AnyReader([bag]) as reader:
        def messages(topic: str) -> list[object]:
            return [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(
                connections=[c for c in reader.connections if c.topic == topic])]

        ages = np.array([m.data for m in messages("/slip/command_age")])  # type: ignore[attr-defined]
        ticks = sum(c.msgcount for c in reader.connections if c.topic == "/clock")
        safety = len(messages("/slip/events/safety"))
        falls = len(messages("/slip/truth/events/fall"))
        timing = [{kv.key: float(kv.value) for kv in s.values} for m in messages("/diagnostics")
                  for s in m.status if s.name == "slip_biped/controller_manager/timing"]  # type: ignore[attr-defined]
    result: dict[str, object] = {"mode": mode, "chain": chain, "rtf": rtf, "ticks": ticks, "safety_events": safety,
                                 "falls": falls, "fell": "FALL" in out,
                                 "cpu_ms_per_tick": {}}
    if at_first_stride is not None:
        t0, cpu0 = at_first_stride
        after = max(1, ticks - round(t0 / 1e-3))
        result["cpu_ms_per_tick"] = {k: round(1e3 * (v - cpu0.get(k, 0.0)) / after, 4) for k, v in cpu.items()}
    if mode == "real_time" and len(ages):
        used = ages[ages >= 0]
        result.update(fresh=float(np.mean((ages >= 0) & (ages <= 1.5e-3))),
                      age_p99_ms=1e3 * float(np.percentile(used, 99)) if len(used) else float("nan"),
                      age_max_ms=1e3 * float(used.max()) if len(used) else float("nan"))
    if timing:
        result.update(manager_latency_p99_ms=max(t["latency_p99_ms"] for t in timing),
                      manager_overruns=int(timing[-1]["total_overruns"]),
                      manager_cpu_ms_per_tick=statistics.median(t["cpu_per_tick_ms"] for t in timing))
    return result


def span(values: list[float]) -> str:
    return f"{min(values):.3f}-{max(values):.3f}" if values else "-"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--strides", type=int, default=60)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--modes", default="real_time,lockstep", help="comma-separated: real_time, lockstep")
    parser.add_argument("--json", default=None, help="also write the runs here")
    args = parser.parse_args()
    base = 150 + os.getpid() % 50
    runs: list[dict[str, object]] = []
    for _ in range(args.repeats):
        for mode in args.modes.split(","):
            for chain in CHAINS:  # interleaved: the same machine state for both
                result = run(mode, chain, args.strides, base + len(runs) % 40)
                runs.append(result)
                print(json.dumps(result), flush=True)
    print(f"\n{'mode':10} {'chain':20} {'RTF':>12} {'fresh %':>14} {'age p99 ms':>12} {'safety':>6} {'falls':>5}")
    for mode in args.modes.split(","):
        for chain in CHAINS:
            rows = [r for r in runs if r["mode"] == mode and r["chain"] == chain]
            rtf = [float(r["rtf"]) for r in rows]  # type: ignore[arg-type]
            fresh = [100 * float(r["fresh"]) for r in rows if "fresh" in r]  # type: ignore[arg-type]
            p99 = [float(r["age_p99_ms"]) for r in rows if "age_p99_ms" in r]  # type: ignore[arg-type]
            print(f"{mode:10} {chain:20} {span(rtf):>12} {span(fresh):>14} {span(p99):>12} "
                  f"{sum(int(r['safety_events']) for r in rows):>6} {sum(bool(r['fell']) for r in rows):>5}")  # type: ignore[call-overload]
    if args.json:
        Path(args.json).write_text(json.dumps(runs, indent=1))


if __name__ == "__main__":
    main()
