#!/usr/bin/env bash
# Start the whole bottleflip system headless on the default scenario:
# simulator, perception, planner and executive; wait until all are ready.
#
#   scripts/start_all.sh                 start and keep running (Ctrl-C stops all)
#   scripts/start_all.sh --throw         main job: set up if needed, start, throw once,
#                                        print the outcome, stop; exit 0 only on success
#   options: --scenario FILE  --gui  --seed N  --randomize  --log-dir DIR  --timeout S
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
SCENARIO=""; GUI=false; THROW=0; SEED=0; RANDOMIZE=false; TIMEOUT=240
LOG_DIR="${BOTTLEFLIP_LOG_DIR:-$ROOT/results/logs/$(date +%Y%m%d-%H%M%S)}"
while [ $# -gt 0 ]; do
  case "$1" in
    --scenario) SCENARIO="$(realpath "$2")"; shift 2;;
    --gui) GUI=true; shift;;
    --throw) THROW=1; shift;;
    --seed) SEED="$2"; shift 2;;
    --randomize) RANDOMIZE=true; shift;;
    --log-dir) LOG_DIR="$2"; shift 2;;
    --timeout) TIMEOUT="$2"; shift 2;;
    -h|--help) sed -n '2,10p' "$0"; exit 0;;
    *) echo "start_all.sh: unknown option '$1' (see --help)" >&2; exit 2;;
  esac
done
if [ -n "$SCENARIO" ] && [ ! -f "$SCENARIO" ]; then echo "start_all.sh: scenario file not found: $SCENARIO" >&2; exit 2; fi
if [ "$GUI" = true ] && [ -z "${DISPLAY:-}" ]; then echo "start_all.sh: --gui needs a display (DISPLAY is not set)" >&2; exit 2; fi

if [ ! -f ros_ws/install/setup.bash ] || [ "$THROW" = 1 ]; then bash scripts/setup.sh; fi
# shellcheck disable=SC1091
source scripts/env.sh
mkdir -p "$LOG_DIR"
PIDS=()
stop_all() {
  trap - INT TERM EXIT
  for ((i=${#PIDS[@]}-1; i>=0; i--)); do kill -INT "${PIDS[$i]}" 2>/dev/null || true; done
  for pid in "${PIDS[@]}"; do
    for _ in $(seq 1 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -KILL "$pid" 2>/dev/null || true
  done
  echo "[start_all] stopped (logs in $LOG_DIR)"
}
trap stop_all INT TERM EXIT

start() {  # name package executable args...
  local name=$1 pkg=$2 exe=$3; shift 3
  "$ROOT/ros_ws/install/$pkg/lib/$pkg/$exe" --ros-args "$@" > "$LOG_DIR/$name.log" 2>&1 &
  PIDS+=($!)
  echo "[start_all] $name started (pid $!, log $LOG_DIR/$name.log)"
}
SC_ARG=(); [ -n "$SCENARIO" ] && SC_ARG=(-p "scenario:=$SCENARIO")
start sim bottleflip_sim bottleflip_sim ${SC_ARG[@]+"${SC_ARG[@]}"} -p "gui:=$GUI" -p "seed:=$SEED"
start perception bottleflip_perception perception_node ${SC_ARG[@]+"${SC_ARG[@]}"} -p use_sim_time:=true
start planner bottleflip_planner planner_node ${SC_ARG[@]+"${SC_ARG[@]}"} -p use_sim_time:=true
start executive bottleflip_executive executive_node ${SC_ARG[@]+"${SC_ARG[@]}"} -p use_sim_time:=true

echo "[start_all] waiting for the nodes (planner warm-up takes a few seconds) ..."
WAIT_PIDS=(); for p in "${PIDS[@]}"; do WAIT_PIDS+=(--pid "$p"); done
if ! python scripts/ros2cli_lite/wait_ready.py --timeout "$TIMEOUT" "${WAIT_PIDS[@]}" \
     --service /sim/reset --service /sim/execute_trajectory --service /plan_throw --service /plan_grasp \
     --service /throw --topic /clock --topic /joint_states --topic /perception/detection; then
  echo "[start_all] the system did not come up; last log lines:" >&2
  for f in "$LOG_DIR"/*.log; do echo "--- $f" >&2; tail -n 15 "$f" >&2; done
  exit 1
fi
echo "[start_all] all nodes ready (ROS_DOMAIN_ID=$ROS_DOMAIN_ID, FASTDDS_BUILTIN_TRANSPORTS=$FASTDDS_BUILTIN_TRANSPORTS)"

if [ "$THROW" = 1 ]; then
  REQ="{reset_scene: true, randomize_bottle: $RANDOMIZE, seed: $SEED}"
  echo "[start_all] throwing: ros2 service call /throw bottleflip_interfaces/srv/Throw \"$REQ\""
  out=$(ros2 service call /throw bottleflip_interfaces/srv/Throw "$REQ" --timeout "$TIMEOUT") || { echo "$out"; exit 1; }
  echo "$out" | sed -n '/^response:/,$p'
  if echo "$out" | sed -n '/^response:/,$p' | grep -q '^success: true'; then
    echo "[start_all] THROW SUCCEEDED"; exit 0
  fi
  echo "[start_all] THROW FAILED"; exit 1
fi

cat <<EOT

  In another terminal:  source scripts/env.sh
  Throw once:           ros2 service call /throw bottleflip_interfaces/srv/Throw "{}"
  Plan only:            ros2 service call /plan_throw bottleflip_interfaces/srv/PlanThrow "{target: {header: {frame_id: world}, pose: {position: {x: 2.0}}}}"
  Watch:                ros2 topic echo /executive/phase    ros2 topic echo /sim/throw_outcome
                        ros2 topic hz /joint_states         ros2 topic echo /perception/cap_pose
  Ctrl-C here stops every node.
EOT
while true; do
  for pid in "${PIDS[@]}"; do
    kill -0 "$pid" 2>/dev/null || { echo "[start_all] a node (pid $pid) exited; stopping" >&2; exit 1; }
  done
  sleep 1
done
