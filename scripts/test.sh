#!/usr/bin/env bash
# Run the whole test suite: unit tests of every package (ros_ws/src/*/test) and
# the integration tests across node processes (tests/). Sets up on first use.
# Extra arguments go to pytest (e.g. scripts/test.sh -k perception -x).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
bash scripts/setup.sh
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
