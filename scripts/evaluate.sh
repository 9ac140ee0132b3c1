#!/usr/bin/env bash
# One entry point for evaluation: full-throw campaigns, their report, and the
# benchmark scripts of every package.
#
#   scripts/evaluate.sh campaign [--n 200 --workers 2 --mode inprocess|ros --video 0 --report ...]
#   scripts/evaluate.sh report results/<campaign-dir>
#   scripts/evaluate.sh bench <sim|perception|release|swing|frontier|grasp|all>
#   scripts/evaluate.sh calibrate [--n 40 --seed 7]      # release residual (bench/calibrate_release.py)
#   scripts/evaluate.sh landing-window results/<campaign-dir> ...   # arm-thrown landing window
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
[ -f ros_ws/install/setup.bash ] || bash scripts/setup.sh
# shellcheck disable=SC1091
source scripts/env.sh
cmd="${1:-}"; shift || true
case "$cmd" in
  campaign) exec python bench/evaluate.py "$@";;
  report) exec python bench/report.py "$@";;
  calibrate) exec python bench/calibrate_release.py "$@";;
  landing-window) exec python bench/landing_window_arm.py "$@";;
  bench)
    which="${1:-all}"; shift || true
    if [ "$which" = all ]; then
      for b in sim perception release swing frontier grasp; do
        [ -f "bench/bench_$b.py" ] && { echo "=== bench_$b"; python "bench/bench_$b.py" "$@" || echo "bench_$b failed"; }
      done
    else
      [ -f "bench/bench_$which.py" ] || { echo "no benchmark bench/bench_$which.py" >&2; exit 2; }
      exec python "bench/bench_$which.py" "$@"
    fi;;
  *) sed -n '2,10p' "$0"; exit 2;;
esac
