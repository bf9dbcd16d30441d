#!/usr/bin/env bash
# The test suite (pytest, with ruff and mypy as tests). Sets itself up on first use.
# Arguments are passed to pytest (e.g. ./test.sh -k biped -x).
source "$(dirname "${BASH_SOURCE[0]}")/tools/bootstrap.sh"
slip_bootstrap
cd "$ROOT"
exec "$VENV/bin/python" -m pytest "$@"
