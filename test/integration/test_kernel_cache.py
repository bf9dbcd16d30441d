"""The fast engine's kernel cache across processes: a kernel compiled in one process is reused by the next, and
an edit to a compiled function in another file recompiles it."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from support import ROOT

TOY_KERNEL = """
from numba import njit
from numba.extending import register_jitable

import toy_model
from slip_sim.fast.cache import stamp_cache

register_jitable(toy_model.law)
stamp_cache(__file__, (__file__, toy_model.__file__))


@njit(cache=True)
def kernel(x):
    return toy_model.law(x)
"""


@pytest.mark.ros
def test_an_edit_to_a_compiled_function_in_another_file_recompiles(tmp_path: Path) -> None:
    """End to end, in fresh processes: a cached kernel compiling a function of another file loads the
    cache while nothing changed, and recompiles after an edit to that file (numba's own stamp, the
    hash of the kernel's file alone, would load the stale machine code). Before each call,
    ``compiles_on_call`` says which it will be (what slip-bag analyze tells the user before compiling)."""
    (tmp_path / "toy_kernel.py").write_text(TOY_KERNEL)
    model = tmp_path / "toy_model.py"
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env.update(PYTHONPATH=os.pathsep.join([str(ROOT), str(tmp_path)]), PYTHONDONTWRITEBYTECODE="1")

    def run() -> tuple[float, int]:
        code = ("import toy_kernel as k; from slip_sim.fast.cache import compiles_on_call as c; before = c(k.kernel); "
                "print(k.kernel(1.0), sum(k.kernel.stats.cache_hits.values()), before, c(k.kernel))")
        proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, env=env,
                              timeout=300, check=False)
        assert proc.returncode == 0, proc.stderr
        value, hits, compiles, again = proc.stdout.split()
        assert compiles == str(hits == "0") and again == "False"  # (once run, in memory)
        return float(value), int(hits)

    model.write_text("def law(x):\n    return x + 1.0\n")
    assert run() == (2.0, 0)  # compiled
    assert run() == (2.0, 1)  # from the cache
    model.write_text("def law(x):\n    return x + 10.0\n")
    assert run() == (11.0, 0)  # the edit recompiled the kernel
