#!/usr/bin/env bash
# One entry point: set up (venv, requirements, colcon build) and run a job.
#   ./run.sh demo [args]   closed-loop sea-state run (wave, sim, controller), summary and plots
#   ./run.sh test [args]   the test suite (what CI runs)
#   ./run.sh setup         only set up
#   ./run.sh shell         a shell with the environment sourced
#   ./run.sh gyropto ...   the batch command line (reproduce, evaluate, analyze, ...)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cd "$root"
stamps="$root/.stamps"
mkdir -p "$stamps"

pick_python() {
  for p in python3.11 python3; do
    if command -v "$p" >/dev/null 2>&1 && "$p" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))'; then
      echo "$p"; return 0
    fi
  done
  echo "run.sh: Python 3.11 is required (the ROS 2 Jazzy wheels are built for it)" >&2
  return 1
}

setup() {
  if [ ! -x .venv/bin/python ]; then
    py="$(pick_python)"
    echo "[setup] creating .venv with $py"
    "$py" -m venv .venv || { echo "run.sh: venv failed; on Debian: apt-get install python3-venv" >&2; exit 1; }
    rm -f "$stamps/requirements"
  fi
  # shellcheck disable=SC1091
  source .venv/bin/activate
  if [ ! -f "$stamps/requirements" ] || [ requirements.txt -nt "$stamps/requirements" ]; then
    echo "[setup] installing requirements.txt"
    python -m pip install -q --upgrade pip
    python -m pip install -q -r requirements.txt
    touch "$stamps/requirements"
  fi
  export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
  # Rebuild only when a packaged file changed, came or went since the last build (the stamp lists them). The
  # package's old build and install trees go first: colcon leaves a file deleted from the sources installed,
  # still importable.
  local sources=(package.xml setup.py setup.cfg resource gyropto_ros config launch) packaged
  packaged="$(find "${sources[@]}" -type f -not -path '*/__pycache__/*' 2>/dev/null | LC_ALL=C sort || true)"
  if [ ! -f "$stamps/build" ] || [ ! -f install/setup.bash ] || [ "$packaged" != "$(cat "$stamps/build")" ] || \
     [ -n "$(find "${sources[@]}" -newer "$stamps/build" -type f -not -path '*/__pycache__/*' 2>/dev/null \
             | head -n 1)" ]; then
    echo "[setup] colcon build"
    rm -rf build/gyropto_ros install/gyropto_ros
    colcon build --packages-select gyropto_ros --event-handlers console_cohesion- >log/colcon_build.txt 2>&1 \
      || { mkdir -p log; cat log/colcon_build.txt >&2; echo "run.sh: colcon build failed" >&2; exit 1; }
    printf '%s\n' "$packaged" >"$stamps/build"
  fi
  # setup.bash reads unset variables: relax -u while sourcing it.
  set +u
  # shellcheck disable=SC1091
  source install/setup.bash
  set -u
  # the package's executables (as `ros2 run gyropto_ros <exe>` finds them) on PATH for this shell
  export PATH="$root/install/gyropto_ros/lib/gyropto_ros:$PATH"
}

# install_extra FILE WHY: pip-install an extra requirements set on first use (again when the file changes)
install_extra() {
  local file="$1" stamp="$stamps/$1"
  if [ ! -f "$stamp" ] || [ "$file" -nt "$stamp" ] || { [ "$file" = requirements-sweep.txt ] && \
       [ requirements-sweep-core.txt -nt "$stamp" ]; }; then
    echo "[setup] installing $file ($2)"
    python -m pip install -q -r "$file"
    touch "$stamp"
  fi
}

cmd="${1:-help}"
shift || true
mkdir -p log
case "$cmd" in
  setup) setup ;;
  demo) setup; exec gyropto demo "$@" ;;
  test)
    setup
    install_extra requirements-sweep-core.txt "Dask, pyarrow, xarray, netCDF4, tqdm: the sweep engine's tests"
    # pytest exits 5 when it collected nothing: that is a failure here, never a pass.
    set +e
    python -m pytest "$@"
    rc=$?
    set -e
    if [ "$rc" -eq 5 ]; then echo "run.sh: pytest collected no tests" >&2; exit 1; fi
    exit "$rc"
    ;;
  gyropto)
    setup
    if [ "${1:-}" = sweep ]; then
      install_extra requirements-sweep.txt "first use of gyropto sweep: Dask, pyarrow, xarray, netCDF4, tqdm, MHKiT; ~600 MB"
    fi
    exec gyropto "$@"
    ;;
  shell)
    setup
    # An interactive bash reads /etc/bash.bashrc and ~/.bashrc, which may put another Python first on PATH (pyenv,
    # conda): the shell reads them, then the environment's own directories go back in front.
    printf '%s\n' '[ -f /etc/bash.bashrc ] && . /etc/bash.bashrc' '[ -f ~/.bashrc ] && . ~/.bashrc' \
      "export PATH=$(printf %q "$root/install/gyropto_ros/lib/gyropto_ros:$VIRTUAL_ENV/bin"):\"\$PATH\"" \
      >"$stamps/shellrc"
    exec bash --rcfile "$stamps/shellrc" -i
    ;;
  *) sed -n '2,8p' "$0"; [ "$cmd" = help ] || exit 2 ;;
esac
