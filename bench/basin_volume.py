"""Benchmark: basin-volume samples per second of each engine, against the scipy reference, in one run.

The samples of ``slip-analyze basin-volume`` (default box, scrambled Sobol, seed 0) of one configuration,
each iterated until it returns, falls or reaches ``--max-strides`` (30: the issue's target is 10^5 biped
samples in <= 5 min on this 2-core machine). Printed per engine: samples per second (median of
``--repeats`` interleaved runs, and the spread), the speed-up over the scipy reference
(``bench/scipy_reference.py``, DOP853 at rtol 1e-10, a Python loop over its first ``--scipy-samples``
samples), and the time 10^5 samples would take at that rate. Then the whole study (``run_volume_study``,
``--workers`` processes, a fresh directory: task overhead, the store and the engine together).

    .venv/bin/python bench/basin_volume.py [--config biped.yaml] [--samples 2048] [--max-strides 30]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench.scipy_reference import scipy_stride_map  # noqa: E402
from slip_sim.analysis import basin_volume as bv  # noqa: E402
from slip_sim.analysis.engines import exact_engine, make_engine  # noqa: E402
from slip_sim.analysis.studies import ModelRequest, Prepared  # noqa: E402
from slip_sim.config import config_dir, load_config  # noqa: E402

TARGET_SAMPLES = 100_000
TARGET_SECONDS = 300.0


def scipy_iterate(stride: Any, x: np.ndarray, max_strides: int, center: np.ndarray, radius: np.ndarray) -> int:
    """The basin rule with the scipy stride map, one sample after another; the samples that returned."""
    returned = 0
    for row in x:
        s = row.copy()
        for _ in range(max_strides):
            result = stride(s)
            if result.fell or not np.all(np.isfinite(result.section)):
                break
            s = result.section
            if np.all(np.abs(s - center) < radius):
                returned += 1
                break
    return returned


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", default="biped.yaml")
    parser.add_argument("--samples", type=int, default=2048)
    parser.add_argument("--max-strides", type=int, default=30)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--scipy-samples", type=int, default=8)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    path = str(config_dir() / args.config) if not Path(args.config).exists() else args.config
    model = load_config(path).model
    prep = Prepared(ModelRequest(model, path, engine="rk8"))
    spec = bv.build_spec(bv.VolumeRequest(ModelRequest(model, path, engine="rk8"), samples=args.samples,
                                          max_strides=args.max_strides), prep, prep.fixed_point().section)
    x = spec.to_internal(spec.user_samples(0, args.samples))
    center, radius = np.array(spec.center), np.array(spec.radius)
    engines = {"rk8": make_engine(prep.sim, "rk8"), "replica": exact_engine(prep.sim)}
    for engine in engines.values():
        engine.iterate(x[:4], 2, center, radius)  # load the kernels
    rates: dict[str, list[float]] = {name: [] for name in engines}
    shares: dict[str, float] = {}
    for _ in range(args.repeats):
        for name, engine in engines.items():
            start = time.perf_counter()
            result = engine.iterate(x, args.max_strides, center, radius)
            rates[name].append(args.samples / (time.perf_counter() - start))
            shares[name] = float(np.mean(result.returned_at > 0))
    stride = scipy_stride_map(prep.sim)
    start = time.perf_counter()
    scipy_returned = scipy_iterate(stride, x[: args.scipy_samples], args.max_strides, center, radius)
    scipy_rate = args.scipy_samples / (time.perf_counter() - start)
    print(f"{args.config}: {args.samples} samples, {args.max_strides}-stride cap, {len(spec.sampled)}-D box; "
          f"scipy reference {scipy_rate:.3g} samples/s ({scipy_returned} of its {args.scipy_samples} returned)")
    for name, values in rates.items():
        median = statistics.median(values)
        print(f"  {name:8s} {median:8.0f} samples/s (spread {min(values):.0f}-{max(values):.0f}), "
              f"{median / scipy_rate:6.0f}x scipy, returned {100 * shares[name]:.2f} %; 10^5 samples in "
              f"{TARGET_SAMPLES / median:.0f} s (target {TARGET_SECONDS:.0f} s)")
    walls = {}
    small = max(1, args.samples // 8)
    for count in (small, args.samples):  # the difference is the marginal cost, without the pool's start-up
        with tempfile.TemporaryDirectory(prefix="bench_volume_") as tmp:
            request = bv.VolumeRequest(ModelRequest(model, path, engine="rk8"), samples=count,
                                       max_strides=args.max_strides, chunk=max(1, min(256, count // 4)))
            start = time.perf_counter()
            outcome = bv.run_volume_study(request, Path(tmp) / "study", workers=args.workers)
            walls[count] = time.perf_counter() - start
    marginal = (args.samples - small) / max(1e-9, walls[args.samples] - walls[small])
    startup = walls[small] - small / marginal
    print(f"  study (run_volume_study, {args.workers} workers, rk8): {args.samples} samples in "
          f"{walls[args.samples]:.1f} s, {small} in {walls[small]:.1f} s: {marginal:.0f} samples/s after a start-up "
          f"of {startup:.1f} s; 10^5 samples in {startup + TARGET_SAMPLES / marginal:.0f} s "
          f"(target {TARGET_SECONDS:.0f} s); {100 * outcome.result.estimate.fraction:.2f} % returned")


if __name__ == "__main__":
    main()
