#!/usr/bin/env bash
# The main job. Sets itself up on first use (project-local .venv, pinned dependencies, this package).
# Today: the thesis-reproduction table (thesis value vs ours for every checked number in
# conventions.md). Arguments are passed to slip-reproduce (try ./run.sh --help).
source "$(dirname "${BASH_SOURCE[0]}")/tools/bootstrap.sh"
slip_bootstrap
exec "$VENV/bin/slip-reproduce" "$@"
