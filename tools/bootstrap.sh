# Sourced by ./run.sh and ./test.sh: make sure the project-local virtual environment exists and holds
# the pinned dependencies (requirements.txt) and this package (editable install). Re-installs only
# when requirements.txt, setup.py, setup.cfg or package.xml changed since the last install.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${SLIP_VENV:-$ROOT/.venv}"
PY="${PYTHON:-python3}"
STAMP="$VENV/.slip_biped_installed"

_fingerprint() {
  (cd "$ROOT" && cat requirements.txt setup.py setup.cfg package.xml | sha256sum | cut -d' ' -f1)
}

_make_venv() {
  if ! command -v "$PY" >/dev/null 2>&1; then
    echo "slip_biped: $PY not found; install Python 3.10+ (Debian: apt-get install python3 python3-venv)" >&2
    exit 2
  fi
  if ! "$PY" -c 'import sys; sys.exit(sys.version_info < (3, 10))'; then
    echo "slip_biped: Python 3.10+ is required, found $("$PY" --version 2>&1)" >&2
    exit 2
  fi
  echo "slip_biped: creating the virtual environment $VENV" >&2
  if ! "$PY" -m venv "$VENV" 2>/dev/null; then
    rm -rf "$VENV"
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
      echo "slip_biped: python3 lacks venv; installing Debian's python3-venv" >&2
      apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq python3-venv >/dev/null
      "$PY" -m venv "$VENV"
    else
      echo "slip_biped: '$PY -m venv' failed; install python3-venv (Debian: sudo apt-get install python3-venv)" >&2
      exit 2
    fi
  fi
}

slip_bootstrap() {
  local want
  want="$(_fingerprint)"
  if [ -x "$VENV/bin/python" ] && [ -f "$STAMP" ] && [ "$(cat "$STAMP")" = "$want" ]; then
    return 0
  fi
  [ -x "$VENV/bin/python" ] || _make_venv
  echo "slip_biped: installing pinned dependencies into $VENV (first run or requirements changed)" >&2
  local log="$VENV/pip-install.log"
  if ! { "$VENV/bin/python" -m pip install --disable-pip-version-check -r "$ROOT/requirements.txt" &&
         "$VENV/bin/python" -m pip install --disable-pip-version-check --no-deps --no-build-isolation -e "$ROOT"; } \
       >"$log" 2>&1; then
    grep -v "^WARNING: Location" "$log" | tail -20 >&2
    echo "slip_biped: installation failed; full log in $log" >&2
    exit 2
  fi
  echo "$want" > "$STAMP"
}

# Localhost-only ROS 2 discovery and a writable log directory for everything we start.
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export ROS_LOG_DIR="${ROS_LOG_DIR:-$ROOT/.ros_log}"
