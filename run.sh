#!/usr/bin/env bash
# The main job. Sets itself up on first use (project-local .venv, pinned dependencies, this package).
#   ./run.sh              bring up the full ROS 2 system (simulator + three control layers, separate
#                         processes, lockstep): the biped with all three layers on its orbit, 30 strides,
#                         -0.2 m/s speed perturbation at stride 10, per-stride table and summary
#   ./run.sh check        the thesis's checked numbers as a table (slip-check; `./run.sh reproduce` is the
#                         old name of the same)
# Other arguments go to slip-bringup (./run.sh --help).
source "$(dirname "${BASH_SOURCE[0]}")/tools/bootstrap.sh"
slip_bootstrap
case "${1:-}" in
  check) shift; exec "$VENV/bin/slip-check" "$@" ;;
  reproduce) shift; exec "$VENV/bin/slip-reproduce" "$@" ;;
esac
exec "$VENV/bin/slip-bringup" "$@"
