"""Compile (or load from numba's on-disk cache) the fast engine's kernels for every shipped
configuration and every scheme (the biped's opt-in RK8, basin-volume's default, too) before anything needs
them: ``./test.sh`` runs it ahead of the suite, so no test process, and no stability monitor in the middle
of a live run, compiles a kernel on first use (about two minutes for all of them on 2 cores; seconds once
cached).

    .venv/bin/python tools/compile_kernels.py
"""

from __future__ import annotations

import sys
import time

from slip_sim.closed_loop import registry
from slip_sim.config import config_dir, load_config
from slip_sim.fast import fast_engine_for


def main() -> int:
    start = time.perf_counter()
    compiled = 0
    for path in sorted(config_dir().glob("*.yaml")):
        config = load_config(path)
        sim = registry.build(config)
        section = registry.to_internal(sim, config.guess)
        for options in ({"exact": False}, {"exact": True}, {"scheme": "rk8"}):  # rk8: the biped's opt-in scheme
            engine = fast_engine_for(sim, **options)
            if engine is not None:
                engine.stride(section)
                engine.iterate(section[None, :], 1)
                compiled += 1
    print(f"slip_biped: fast-engine kernels ready ({compiled} engines, {time.perf_counter() - start:.1f} s)",
          file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
