"""Benchmark: wall time per simulated 1 ms control tick of the MuJoCo biped plant (target <= 60 us median).

From config/biped.yaml's fixed point, the plant alone (zero hip torque: the same MuJoCo work per step; a
run ends with the fall), per contact mode, interleaved in every repeat with two baselines timed in the
same run on the same model:

(a) ``mj_step x N``: MuJoCo's own ``mj_step`` the tick's N substeps (no event detection, sensors one
    step old): the engine's floor;
(b) ``plant.step``: :meth:`slip_sim.plants.mujoco.plant.MujocoBipedPlant.step` (step2/step1 per substep,
    the gait events, the acceleration sensors refreshed at the tick's end, the fall checks);
(c) ``plant.step + readings``: (b) and the tick's sensor readings, what the ROS node and the hardware
    interface do per tick;
and, for scale, the project's own tick plant (``BipedPlant.step``, RK4) over the same ticks.

Printed: per variant the median, min and max over the repeats of us per tick, and the ratio of the
medians against (a).

Measured (2-core AMD EPYC VM at a load average of 8-9.5 from other jobs, 2026-12-22, three runs): ratio of
medians to ``mj_step x 4`` for ``plant.step`` 1.60-2.38 (physical) and 1.76-2.28 (model), with readings
2.17-4.98 and 2.39-3.50; ``mj_step x 4`` itself 48-267 us there (~23 us idle). docs/sim2sim.md, "Speed".

    .venv/bin/python bench/mujoco_plant.py [--ticks 300] [--repeats 7]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import mujoco  # noqa: E402

from slip_sim.closed_loop import registry  # noqa: E402
from slip_sim.config import load_config  # noqa: E402
from slip_sim.plants.mujoco.params import CONTACT_MODES, MujocoParameters  # noqa: E402
from slip_sim.plants.mujoco.plant import MujocoBipedPlant  # noqa: E402
from slip_sim.runtime.biped_plant import BipedPlant  # noqa: E402


def timed(ticks: int, reset: Callable[[], None], tick: Callable[[], None]) -> float:
    """us per tick over ``ticks`` ticks after ``reset``."""
    reset()
    start = time.perf_counter()
    for _ in range(ticks):
        tick()
    return (time.perf_counter() - start) / ticks * 1e6


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=300, help="ticks per timing (from the fixed point)")
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    config = load_config(ROOT / "config/biped.yaml")
    biped = registry.build(config)
    section = registry.to_internal(biped, config.guess)
    period = config.integrator.control_period
    zero = (0.0, 0.0)
    variants: dict[str, list[float]] = {}
    project = BipedPlant(biped, section, period)
    for mode in CONTACT_MODES:
        plant = MujocoBipedPlant(biped, section, period, MujocoParameters(contact=mode))
        m, d = plant.model, plant.data

        def substeps(plant: MujocoBipedPlant = plant, m: object = m, d: object = d) -> None:
            for _ in range(plant.substeps):
                mujoco.mj_step(m, d)

        def with_readings(plant: MujocoBipedPlant = plant) -> None:
            plant.step(zero)
            plant.readings()

        runs = {
            f"{mode}: mj_step x {plant.substeps}": (lambda plant=plant: plant.reset(section), substeps),
            f"{mode}: plant.step": (lambda plant=plant: plant.reset(section), lambda plant=plant: plant.step(zero)),
            f"{mode}: plant.step + readings": (lambda plant=plant: plant.reset(section), with_readings),
        }
        for _ in range(args.repeats):
            for name, (reset, tick) in runs.items():
                variants.setdefault(name, []).append(timed(args.ticks, reset, tick))
    for _ in range(args.repeats):
        variants.setdefault("project BipedPlant.step (RK4)", []).append(
            timed(args.ticks, lambda: project.reset(section), lambda: project.step(zero)))
    print(f"us per simulated {period * 1e3:g} ms tick, {args.ticks} ticks x {args.repeats} repeats "
          "(median, min .. max; ratio of medians to the mode's mj_step baseline)")
    baseline = {}
    for name, values in variants.items():
        mode = name.split(":")[0]
        median = statistics.median(values)
        baseline.setdefault(mode, median)
        ratio = f"  x{median / baseline[mode]:.2f}" if ":" in name else ""
        print(f"  {name:36s} {median:8.1f}  ({min(values):.1f} .. {max(values):.1f}){ratio}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
