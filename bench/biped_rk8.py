"""Benchmark: the biped's RK8 fast scheme against its replica and a refined reference, in one run.

``BipedEngine(sim, "rk8")``: the biped's stance and flight on the 8th-order DOP853 tableau at a fixed
step of 0.2 / omega (omega the fastest rate of its dynamics, ~17 1/s for config/biped.yaml: the step is
~12 ms), events by the same Brent scheme to 1e-15. Printed: the fixed point's distance to the accurate
engine (= the replica, bit for bit) and to a refined reference (RK8 at 1 ms), the eigenvalue moduli's
distance to the reference, and the median wall time per stride, for the default step and coarser ones.

    .venv/bin/python bench/biped_rk8.py [--config biped.yaml] [--repeats 5]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from slip_sim.analysis.return_map import find_fixed_point  # noqa: E402
from slip_sim.closed_loop import registry  # noqa: E402
from slip_sim.config import load_config  # noqa: E402
from slip_sim.fast import fast_engine_for  # noqa: E402
from slip_sim.fast import kernels as kn  # noqa: E402
from slip_sim.fast.jit_engines import BipedEngine  # noqa: E402


def per_stride(engine: object, section: np.ndarray, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(20):
            engine.stride(section)  # type: ignore[attr-defined]
        times.append((time.perf_counter() - start) / 20)
    return float(np.median(times))


def moduli(fp: object) -> np.ndarray:
    return np.sort(np.abs(fp.eigenvalues))  # type: ignore[attr-defined]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", default="biped.yaml")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    config = load_config(args.config)
    sim = registry.build(config)
    guess = registry.to_internal(sim, config.guess)
    replica = fast_engine_for(sim)
    accurate = find_fixed_point(replica.stride, guess)  # type: ignore[union-attr]
    reference = BipedEngine(sim, "rk8")
    reference.params[kn.P_STEP] = reference.params[kn.P_FLIGHT_STEP] = 1e-3
    refined = find_fixed_point(reference.stride, guess)
    base = per_stride(replica, accurate.section, args.repeats)
    print(f"replica (the accurate engine's numbers): {base * 1e6:.0f} us a stride; its fixed point vs the "
          f"reference {np.max(np.abs(accurate.section - refined.section)):.1e}, eigenvalue moduli "
          f"{np.max(np.abs(moduli(accurate) - moduli(refined))):.1e}")
    default = BipedEngine(sim, "rk8").params[kn.P_STEP]
    for step in (default, 0.02, 0.03):
        engine = BipedEngine(sim, "rk8")
        engine.params[kn.P_STEP] = engine.params[kn.P_FLIGHT_STEP] = step
        fp = find_fixed_point(engine.stride, guess)
        wall = per_stride(engine, fp.section, args.repeats)
        print(f"rk8 step {step * 1e3:.1f} ms{' (default)' if step == default else ''}: {wall * 1e6:.0f} us a stride "
              f"({base / wall:.1f}x the replica); fixed point vs accurate "
              f"{np.max(np.abs(fp.section - accurate.section)):.1e} (target 1e-8), vs reference "
              f"{np.max(np.abs(fp.section - refined.section)):.1e}; eigenvalue moduli vs reference "
              f"{np.max(np.abs(moduli(fp) - moduli(refined))):.1e}, vs accurate "
              f"{np.max(np.abs(moduli(fp) - moduli(accurate))):.1e}")


if __name__ == "__main__":
    main()
