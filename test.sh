#!/usr/bin/env bash
# The test suite (pytest, with ruff and mypy as tests). Sets itself up on first use.
# Arguments are passed to pytest (e.g. ./test.sh -k biped -x). Two worker processes, a test file each at a
# time (pytest-xdist; SLIP_TEST_WORKERS=0 runs everything in this process, e.g. for a debugger).
source "$(dirname "${BASH_SOURCE[0]}")/tools/bootstrap.sh"
slip_bootstrap
cd "$ROOT"
# every fast-engine kernel compiled (a fresh checkout: ~70 s on 2 cores) or loaded (~2 s) before the tests: otherwise
# several test processes compile the same kernel, and a stability monitor compiles during its live run
"$VENV/bin/python" tools/compile_kernels.py
exec "$VENV/bin/python" -m pytest -n "${SLIP_TEST_WORKERS:-2}" --dist loadfile "$@"
