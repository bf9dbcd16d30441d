"""Benchmark: how long a bring-up takes to start and stop, with and without slip_biped's Fast DDS
discovery profile (``config/ros/fastdds_discovery.xml``, docs/runtime.md#discovery).

Runs ``slip-bringup CONFIG --strides 1 --quiet`` (five node processes, recorded) REPEATS times each way,
alternating: with the profile (the default) and with an empty Fast DDS profile in its place (Fast DDS's
own settings). Prints, per way, the median and range of the whole command (start to exit), and the
ratio of the medians.

    .venv/bin/python bench/startup.py [--repeats 5] [--config config/biped_speed_regulator.yaml]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from slip_msgs_py.discovery import PROFILE_VARIABLES

ROOT = Path(__file__).resolve().parent.parent
EMPTY_PROFILE = ('<?xml version="1.0" encoding="UTF-8"?>\n'
                 '<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"><profiles/></dds>\n')


def bringup_seconds(config: str, work: Path, domain: int, profile: Path | None) -> float:
    """Wall seconds of one 1-stride recorded bring-up; ``profile``: the Fast DDS profile file it gets
    (None: the default, slip_biped's own)."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("_ROS_WHEELS_BOOTSTRAP_COMPLETE", "LD_LIBRARY_PATH", *PROFILE_VARIABLES)}
    env.setdefault("ROS_LOG_DIR", str(work / "ros"))
    if profile is not None:
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(profile)
    bag = work / f"bag_{time.monotonic_ns()}"
    start = time.monotonic()
    proc = subprocess.run([sys.executable, "-m", "slip_sim.cli.bringup", config, "--strides", "1", "--quiet",
                           "--bag", str(bag), "--log-dir", str(work / "logs"), "--domain-id", str(domain)],
                          capture_output=True, text=True, cwd=ROOT, env=env, timeout=300)
    seconds = time.monotonic() - start
    if proc.returncode != 0:
        raise SystemExit(f"startup: slip-bringup failed: {proc.stdout[-1000:]}{proc.stderr[-1000:]}")
    return seconds


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=5, help="runs each way (default 5)")
    parser.add_argument("--config", default=str(ROOT / "config" / "biped_speed_regulator.yaml"))
    parser.add_argument("--domain-id", type=int, default=int(os.environ.get("ROS_DOMAIN_ID", "0") or 0) % 200 + 20)
    args = parser.parse_args()
    if args.repeats < 1:
        parser.error("--repeats must be >= 1")
    times: dict[str, list[float]] = {"with the profile": [], "Fast DDS defaults": []}
    with tempfile.TemporaryDirectory(prefix="slip_startup_") as tmp:
        work = Path(tmp)
        empty = work / "empty_profile.xml"
        empty.write_text(EMPTY_PROFILE)
        for k in range(args.repeats):
            for label, profile in (("with the profile", None), ("Fast DDS defaults", empty)):
                times[label].append(bringup_seconds(args.config, work, args.domain_id, profile))
            print(f"run {k + 1}/{args.repeats}: " + ", ".join(f"{label} {v[-1]:.2f} s" for label, v in times.items()),
                  file=sys.stderr, flush=True)
    for label, values in times.items():
        print(f"{label:18s} median {statistics.median(values):.2f} s (range {min(values):.2f}-{max(values):.2f} s, "
              f"{len(values)} runs)")
    ratio = statistics.median(times["with the profile"]) / statistics.median(times["Fast DDS defaults"])
    print(f"ratio with / without the profile: {ratio:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
