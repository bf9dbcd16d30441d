#!/usr/bin/env bash
# The main job. Sets itself up on first use (project-local .venv, pinned dependencies, this package).
#   ./run.sh              bring up the full ROS 2 system (simulator + three control layers, separate
#                         processes, lockstep): the biped with all three layers on its orbit, 30 strides,
#                         -0.2 m/s speed perturbation at stride 10, per-stride table and summary
#   ./run.sh reproduce    the thesis-reproduction table (every checked number of conventions.md)
# Other arguments go to slip-bringup (./run.sh --help).
source "$(dirname "${BASH_SOURCE[0]}")/tools/bootstrap.sh"
slip_bootstrap
if [ "${1:-}" = "reproduce" ]; then
  shift
  exec "$VENV/bin/slip-reproduce" "$@"
fi
exec "$VENV/bin/slip-bringup" "$@"
