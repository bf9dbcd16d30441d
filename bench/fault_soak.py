"""Fault soak: ``slip-bringup`` in lockstep with the recorder on (all three layers, 1 kHz), the
real-time layer SIGKILLed by PID every KILL_EVERY strides. Bring-up respawns it and switches it back in
while the lockstep tick waits (docs/reliability.md). Printed:

- each kill: the stride, the downtime until the respawned layer was active again;
- falls (there should be none) and the ticks under the safe policy (there should be none);
- the bag's /clock, /slip/joint_states and /slip/hip_torque_cmd counts (every tick accounted for);
- the largest difference of every recorded section from the offline run of the same configuration
  (0 to rounding: the respawned layer answers the very tick the dead one missed).

    .venv/bin/python bench/fault_soak.py [--strides 1000] [--kill-every 100] [--out DIR]

With --out DIR it writes DIR/fault_soak.csv (one row per kill). 1,000 strides take about 15 min on a
2-core machine.
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--strides", type=int, default=1000)
    parser.add_argument("--kill-every", type=int, default=100)
    parser.add_argument("--config", default=str(ROOT / "config" / "biped_speed_regulator.yaml"))
    parser.add_argument("--out", default=None)
    args = parser.parse_args()

    import numpy as np

    from slip_msgs_py import biped_wire as wire
    from slip_sim.bags.reader import bag_info, read_run
    from slip_sim.config import load_config
    from slip_sim.models import registry
    from slip_sim.runtime.offline import run_layered

    work = Path(tempfile.mkdtemp(prefix="fault_soak_"))
    bag = work / "bag"
    env = {k: v for k, v in os.environ.items() if k not in ("_ROS_WHEELS_BOOTSTRAP_COMPLETE", "LD_LIBRARY_PATH")}
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    limit = args.strides // args.kill_every + 1
    command = [sys.executable, "-m", "slip_sim.cli.bringup", args.config, "--strides", str(args.strides),
               "--perturb-at", str(args.strides + 1), "--bag", str(bag), "--log-dir", str(work / "logs"),
               "--respawn-limit", str(limit)]
    started = time.monotonic()
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT, env=env,
                            start_new_session=True)
    assert proc.stdout is not None
    pid = 0
    kills: list[dict[str, float]] = []
    output: list[str] = []
    for line in proc.stdout:
        output.append(line)
        if (found := re.search(r"processes \(PID\):.* real_time=(\d+)", line)) is not None:
            pid = int(found.group(1))
        elif (found := re.search(r"respawned as PID (\d+)", line)) is not None:
            pid = int(found.group(1))
        elif (found := re.search(r"is back and active, ([\d.]+) s after", line)) is not None:
            kills[-1]["downtime_s"] = float(found.group(1))
            print(f"stride {kills[-1]['stride']:.0f}: killed, back in {found.group(1)} s", flush=True)
        elif (row := re.match(r"\s+(\d+)\s", line)) is not None:
            stride = int(row.group(1)) + 1
            if stride % args.kill_every == 0 and stride < args.strides and pid:
                os.kill(pid, signal.SIGKILL)
                kills.append({"stride": stride, "downtime_s": float("nan")})
                pid = 0
    code = proc.wait()
    wall = time.monotonic() - started
    text = "".join(output)
    print(f"bring-up exit code {code}, {wall:.0f} s wall; {len(kills)} kills")
    if "FALL" in text:
        print("FALL:", [line for line in output if "FALL" in line])
    counts = {t.topic: t.count for t in bag_info(str(bag)).topics}
    print(f"bag: /clock {counts['/clock']}, /slip/joint_states {counts['/slip/joint_states']}, "
          f"/slip/hip_torque_cmd {counts['/slip/hip_torque_cmd']}, safety events {counts['/slip/events/safety']}")
    strides = read_run(str(bag)).strides
    config = load_config(args.config)
    sim = registry.build(config)
    offline = run_layered(sim, config.control.controller(), registry.to_internal(sim, config.guess), 1e-3,
                          len(strides))
    worst = max(float(np.max(np.abs(np.subtract(wire.state_from(m), e.state))))
                for m, e in zip(strides, offline.strides, strict=True))
    downtimes = [k["downtime_s"] for k in kills]
    print(f"{len(strides)} strides recorded; largest section difference from the offline run {worst:.3g}")
    print(f"downtime per kill: median {np.nanmedian(downtimes):.2f} s, max {np.nanmax(downtimes):.2f} s")
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        lines = ["stride,downtime_s"] + [f"{k['stride']:.0f},{k['downtime_s']:.3f}" for k in kills]
        (out / "fault_soak.csv").write_text("\n".join(lines) + "\n")
        print(f"wrote {out / 'fault_soak.csv'}")


if __name__ == "__main__":
    main()
