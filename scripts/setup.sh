#!/usr/bin/env bash
# One-command set-up: Python 3.12 venv with ROS 2 Jazzy wheels (or apt ROS where
# /opt/ros/jazzy exists), the project's pinned requirements, the wheel fixes, and
# a colcon build of ros_ws. Idempotent: a second run with nothing changed only
# checks stamps (seconds).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
VENV="${BOTTLEFLIP_VENV:-$ROOT/.venv}"
log() { printf '[setup] %s\n' "$*"; }
die() { printf '[setup] ERROR: %s\n' "$*" >&2; exit 1; }
t0=$(date +%s)

find_python312() {
  local c
  for c in "${BOTTLEFLIP_PYTHON:-}" python3.12 /usr/bin/python3.12 /usr/local/bin/python3.12 \
           $(ls -d "$(pyenv root 2>/dev/null || echo "$HOME/.pyenv")"/versions/3.12.*/bin/python3.12 2>/dev/null | sort -V -r); do
    [ -n "$c" ] || continue
    if "$c" -c 'import sys, venv; assert sys.version_info[:2] == (3, 12)' >/dev/null 2>&1; then
      command -v "$c" 2>/dev/null || echo "$c"; return 0
    fi
  done
  return 1
}

APT_ROS=0
if [ -f /opt/ros/jazzy/setup.bash ] && [ "${BOTTLEFLIP_USE_WHEELS:-0}" != 1 ]; then APT_ROS=1; fi

# 1. venv
if [ ! -x "$VENV/bin/python" ] || ! "$VENV/bin/python" -c 'import sys; assert sys.version_info[:2]==(3,12)' 2>/dev/null; then
  PY=$(find_python312) || die "no working Python 3.12 found. The ROS 2 Jazzy wheels are built for CPython 3.12 only. Install one (e.g. 'pyenv install 3.12') or set BOTTLEFLIP_PYTHON=/path/to/python3.12."
  log "creating $VENV with $PY"
  rm -rf "$VENV"
  if [ "$APT_ROS" = 1 ]; then "$PY" -m venv --system-site-packages "$VENV"; else "$PY" -m venv "$VENV"; fi
  "$VENV/bin/python" -m pip install -q --upgrade pip
fi
PIP=("$VENV/bin/python" -m pip install -q --disable-pip-version-check)

# 2. requirements (stamped by their content so a warm run skips pip entirely)
REQS=(requirements.txt)
[ "$APT_ROS" = 1 ] || REQS+=(requirements-ros.txt)
stamp_want=$(cat "${REQS[@]}" | sha256sum | cut -c1-16)
stamp_file="$VENV/.bottleflip-reqs"
if [ "$(cat "$stamp_file" 2>/dev/null)" != "$stamp_want" ]; then
  log "installing ${REQS[*]} (pybullet builds from source on first use: ~4 min on 2 cores)"
  # PyBullet built with numpy: its setup.py looks for numpy, which pip's isolated build
  # environment lacks; without it getCameraImage returns tuples of Python numbers, whose
  # making and conversion cost ~25 ms of each rendered frame (ARCHITECTURE.md, time).
  if ! "$VENV/bin/python" -c 'import sys, pybullet; sys.exit(0 if pybullet.isNumpyEnabled() else 1)' >/dev/null 2>&1; then
    "${PIP[@]}" "$(grep -E '^numpy==' requirements.txt)" "$(grep -E '^setuptools==' requirements.txt)" \
        "$(grep -E '^wheel==' requirements.txt)"
    "${PIP[@]}" --no-build-isolation --no-cache-dir --force-reinstall --no-deps \
        "$(grep -E '^pybullet==' requirements.txt)"
  fi
  for r in "${REQS[@]}"; do "${PIP[@]}" -r "$r"; done
  "$VENV/bin/python" -c 'import sys, pybullet; sys.exit(0 if pybullet.isNumpyEnabled() else 1)' >/dev/null 2>&1 \
    || die "pybullet was built without numpy (see scripts/setup.sh)"
  # Fix 1 (ENVIRONMENT.md): the wheels' exported CMake targets name the Python
  # and numpy include dirs of the image they were built in.
  if [ "$APT_ROS" = 0 ]; then
    "$VENV/bin/python" - "$VENV" <<'PY'
import glob, sys, sysconfig, numpy
venv = sys.argv[1]
inc, npinc = sysconfig.get_paths()['include'], numpy.get_include()
n = 0
for f in glob.glob(f'{venv}/share/*/cmake/*__rosidl_generator_pyExport*.cmake'):
    s = open(f).read()
    t = s.replace('/opt/python/cp312-cp312/include/python3.12', inc)
    t = t.replace('/opt/python/cp312-cp312/lib/python3.12/site-packages/numpy/_core/include', npinc)
    if t != s:
        open(f, 'w').write(t); n += 1
print(f'[setup] patched include paths in {n} CMake export files')
PY
  fi
  echo "$stamp_want" > "$stamp_file"
else
  log "requirements up to date"
fi

# 3. colcon build of ros_ws (skipped when no source file is newer than the stamp)
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"
build_stamp="$ROOT/ros_ws/install/.bottleflip-build"
src_hash=$(cd ros_ws/src && find . -type f ! -name '*.pyc' ! -path '*/__pycache__/*' -print0 | sort -z | xargs -0 sha256sum | sha256sum | cut -c1-16)
if [ "$(cat "$build_stamp" 2>/dev/null)" != "$src_hash" ]; then
  log "colcon build (ros_ws)"
  # A source file deleted since the last build (e.g. a rebuilt envelope table replacing the
  # old one) leaves a dangling symlink in build/ that makes colcon's copy fail: drop them.
  [ -d ros_ws/build ] && find ros_ws/build ros_ws/install -xtype l -delete 2>/dev/null || true
  (cd ros_ws && colcon build --symlink-install --event-handlers console_direct- \
      --cmake-args -DBUILD_TESTING=OFF -DPython3_EXECUTABLE="$VENV/bin/python" > "$ROOT/ros_ws/colcon_build.log" 2>&1) \
    || { tail -40 "$ROOT/ros_ws/colcon_build.log" >&2; die "colcon build failed (full log: ros_ws/colcon_build.log)"; }
  echo "$src_hash" > "$build_stamp"
else
  log "ros_ws build up to date"
fi
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"
python -c 'import rclpy, pybullet, pinocchio, casadi, cv2, bottleflip_interfaces.srv' \
  || die "import check failed after set-up"
log "done in $(( $(date +%s) - t0 )) s. Use: source scripts/env.sh"
