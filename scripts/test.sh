#!/usr/bin/env bash
# Run the whole test suite: unit tests of every package (ros_ws/src/*/test) and
# the integration tests across node processes (tests/). Sets up on first use.
# Extra arguments go to pytest (e.g. scripts/test.sh -k perception -x).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
bash scripts/setup.sh
# The viewer test's headless browser: Debian's chromium, installed once (quick when present).
if ! command -v chromium >/dev/null 2>&1; then
  SUDO=""; [ "$(id -u)" = 0 ] || SUDO="sudo -n"
  if command -v apt-get >/dev/null 2>&1; then
    echo "[test] installing chromium (Debian package) for tests/test_viz_record.py"
    $SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends chromium \
      || echo "[test] could not install chromium; the browser view test will fail" >&2
  fi
fi
# shellcheck disable=SC1091
source scripts/env.sh
export FASTDDS_BUILTIN_TRANSPORTS=SHM
t0=$(date +%s)
set +e
python -m pytest -ra --durations=15 "$@"
rc=$?
set -e
echo "[test] suite finished in $(( $(date +%s) - t0 )) s with exit code $rc"
exit $rc
