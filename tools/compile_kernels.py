"""Compile (or load from numba's on-disk cache) the fast engine's kernels for every shipped
configuration and every scheme (the biped's opt-in RK8, basin-volume's default, too) before anything needs
them: ``./test.sh`` runs it ahead of the suite, so no test process, and no stability monitor in the middle
of a live run, compiles a kernel on first use. The kernels that need compiling (six from an empty cache:
one per model and scheme) are compiled side by side, a process per core (about 70 s on 2 cores, 120 s in
one process); then every configuration's engine is loaded from the cache (seconds).

    .venv/bin/python tools/compile_kernels.py
"""

from __future__ import annotations

import multiprocessing
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from slip_sim.closed_loop import registry
from slip_sim.config import config_dir, load_config
from slip_sim.fast import fast_engine_for

#: fast_engine_for's options: the default engines, the replicas, RK8 (the biped's opt-in scheme)
SCHEMES: tuple[dict[str, Any], ...] = ({"exact": False}, {"exact": True}, {"scheme": "rk8"})

Job = tuple[str, int]  # a configuration's path, an index into SCHEMES


def _engine(job: Job) -> tuple[Any, Any]:
    """The job's fast engine (None if the configuration has none in that scheme) and its section."""
    config = load_config(Path(job[0]))
    sim = registry.build(config)
    return fast_engine_for(sim, **SCHEMES[job[1]]), registry.to_internal(sim, config.guess)


def _run(job: Job) -> bool:
    """One stride and one iteration of the job's engine (compiles both kernels, or loads them); False if
    the configuration has no engine in that scheme."""
    engine, section = _engine(job)
    if engine is None:
        return False
    engine.stride(section)
    engine.iterate(section[None, :], 1)
    return True


def _to_compile(jobs: list[Job]) -> list[Job]:
    """One job per stride kernel that is neither in this process nor in the on-disk cache (the same
    kernel serves every configuration of its model and scheme; its iterate kernel goes with it)."""
    first: dict[str, Job] = {}
    for job in jobs:
        engine, _ = _engine(job)
        if engine is not None and engine.stride_compiles:
            first.setdefault(engine.kernel_name, job)
    # the biped's (the longest compiles) first, so the last to start is a short one
    return sorted(first.values(), key=lambda job: "biped" not in job[0])


def main() -> int:
    start = time.perf_counter()
    jobs = [(str(path), scheme) for path in sorted(config_dir().glob("*.yaml")) for scheme in range(len(SCHEMES))]
    pending = _to_compile(jobs)
    workers = min(len(pending), os.cpu_count() or 1)
    if workers > 1:  # numba compiles in one thread: a process per core
        with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
            list(pool.map(_run, pending))
    compiled = sum(_run(job) for job in jobs)  # every engine, from the cache (or compiled here, one core)
    print(f"slip_biped: fast-engine kernels ready ({compiled} engines, {len(pending)} kernels compiled, "
          f"{time.perf_counter() - start:.1f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
