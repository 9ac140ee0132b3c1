#!/usr/bin/env bash
# Start the whole bottleflip system headless on the default scenario:
# simulator, perception, planner and executive; wait until all are warm and
# answering; then supervise them: a node that dies (a non-zero exit code or a
# signal) is restarted, at most --max-restarts times each, logged with its exit
# code; the others keep running. A node that exits cleanly (code 0: it was
# stopped on purpose) stops the whole stack.
#
#   scripts/start_all.sh                 start and keep running (Ctrl-C stops all)
#   scripts/start_all.sh --throw         main job: set up if needed, start, throw once,
#                                        print the outcome, stop; exit 0 only on success
#   options: --scenario FILE  --gui  --seed N  --randomize  --log-dir DIR  --timeout S
#            --max-restarts N (per node, default 3; 0 = a dead node stops everything)
#            --viewer [--viewer-port P]  live 3-D view in a browser on 127.0.0.1:P (default 8080)
#            --record DIR  start the recorder node; with --throw the throw is recorded to DIR/*.mcap
#            --recorder    start the recorder node (idle: /throw with record_dir records)
#            --no-viz      without the viz node (no /viz/markers)
#            --param NODE:NAME:=VALUE   a ROS parameter of one node (repeatable), e.g.
#                          --param sim:clock_rate_hz:=250  --param planner:planner_config:=my.yaml
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
SCENARIO=""; GUI=false; THROW=0; SEED=0; RANDOMIZE=false; TIMEOUT=240; MAX_RESTARTS=3
VIEWER=false; VIEWER_PORT=8080; RECORD_DIR=""; RECORDER=0; VIZ=1
declare -A EXTRA=()   # node -> extra "-p NAME:=VALUE" arguments (--param)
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
    --max-restarts) MAX_RESTARTS="$2"; shift 2;;
    --viewer) VIEWER=true; shift;;
    --viewer-port) VIEWER_PORT="$2"; shift 2;;
    --record) [ -n "${2:-}" ] || { echo "start_all.sh: --record needs a directory" >&2; exit 2; }
              RECORD_DIR="$(realpath -m "$2")"; RECORDER=1; shift 2;;
    --recorder) RECORDER=1; shift;;
    --no-viz) VIZ=0; shift;;
    --param) [[ "${2:-}" =~ ^(sim|perception|planner|executive|viz|recorder):([A-Za-z_][A-Za-z0-9_.]*):=(.*)$ ]] || {
               echo "start_all.sh: --param needs NODE:NAME:=VALUE with NODE one of sim perception planner" \
                    "executive viz recorder (got '${2:-}')" >&2; exit 2; }
             EXTRA[${BASH_REMATCH[1]}]+="${BASH_REMATCH[2]}:=${BASH_REMATCH[3]}"$'\n'; shift 2;;
    -h|--help) sed -n '2,19p' "$0"; exit 0;;
    *) echo "start_all.sh: unknown option '$1' (see --help)" >&2; exit 2;;
  esac
done
if [ -n "$SCENARIO" ] && [ ! -f "$SCENARIO" ]; then echo "start_all.sh: scenario file not found: $SCENARIO" >&2; exit 2; fi
if [ "$GUI" = true ] && [ -z "${DISPLAY:-}" ]; then echo "start_all.sh: --gui needs a display (DISPLAY is not set)" >&2; exit 2; fi
case "$MAX_RESTARTS" in ''|*[!0-9]*) echo "start_all.sh: --max-restarts needs a whole number >= 0" >&2; exit 2;; esac
case "$VIEWER_PORT" in ''|*[!0-9]*) echo "start_all.sh: --viewer-port needs a port number" >&2; exit 2;; esac
if [ "$VIEWER" = true ] && [ "$VIZ" = 0 ]; then echo "start_all.sh: --viewer needs the viz node (drop --no-viz)" >&2; exit 2; fi

if [ ! -f ros_ws/install/setup.bash ] || [ "$THROW" = 1 ]; then bash scripts/setup.sh; fi
# shellcheck disable=SC1091
source scripts/env.sh
mkdir -p "$LOG_DIR"
NAMES=(sim perception planner executive)
[ "$VIZ" = 1 ] && NAMES+=(viz)
[ "$RECORDER" = 1 ] && NAMES+=(recorder)
declare -A PID=() RESTARTS=() WAITER=()
log() { echo "[start_all] $*"; }

stop_all() {
  trap - INT TERM EXIT
  for w in "${WAITER[@]}"; do kill "$w" 2>/dev/null || true; done
  for ((i=${#NAMES[@]}-1; i>=0; i--)); do
    local p=${PID[${NAMES[$i]}]:-}; [ -n "$p" ] && kill -INT "$p" 2>/dev/null || true
  done
  for name in "${NAMES[@]}"; do
    local p=${PID[$name]:-}; [ -n "$p" ] || continue
    for _ in $(seq 1 50); do kill -0 "$p" 2>/dev/null || break; sleep 0.1; done
    kill -KILL "$p" 2>/dev/null || true
  done
  log "stopped (logs in $LOG_DIR)"
}
trap 'stop_all; exit 130' INT
trap 'stop_all; exit 143' TERM
trap stop_all EXIT

SC_ARG=(); [ -n "$SCENARIO" ] && SC_ARG=(-p "scenario:=$SCENARIO")
launch() {  # name: start (or restart) one node, its output appended to LOG_DIR/name.log
  local name=$1 pkg exe args=()
  case "$name" in
    sim) pkg=bottleflip_sim; exe=bottleflip_sim; args=(-p "gui:=$GUI" -p "seed:=$SEED");;
    perception) pkg=bottleflip_perception; exe=perception_node; args=(-p use_sim_time:=true);;
    planner) pkg=bottleflip_planner; exe=planner_node; args=(-p use_sim_time:=true);;
    executive) pkg=bottleflip_executive; exe=executive_node; args=(-p use_sim_time:=true);;
    viz) pkg=bottleflip_viz; exe=viz_node; args=(-p use_sim_time:=true -p "viewer:=$VIEWER" -p "viewer_port:=$VIEWER_PORT");;
    recorder) pkg=bottleflip_viz; exe=recorder_node; args=(-p use_sim_time:=true);;
  esac
  local kv
  while IFS= read -r kv; do [ -n "$kv" ] && args+=(-p "$kv"); done <<< "${EXTRA[$name]:-}"
  "$ROOT/ros_ws/install/$pkg/lib/$pkg/$exe" --ros-args ${SC_ARG[@]+"${SC_ARG[@]}"} "${args[@]}" \
    >> "$LOG_DIR/$name.log" 2>&1 &
  PID[$name]=$!
  log "$name started (pid $!, log $LOG_DIR/$name.log)"
}

# Readiness = warm and answering, each checked by a real request or message
# (scripts/ros2cli_lite/wait_ready.py): the planner by a /plan_release on the
# default target (the first stage of /plan_throw, a real solve; it advertises
# its services only after its warm-up), the
# others by their parameter service, a message on their streams and their
# liveliness topic.
PLAN_PROBE=$(python - "$SCENARIO" <<'EOF'
import sys
from bottleflip_core.scenario import load_scenario
x, y, z = (float(v) for v in load_scenario(sys.argv[1] or None).p_W_target)
print(f'{{target: {{header: {{frame_id: world}}, pose: {{position: {{x: {x!r}, y: {y!r}, z: {z!r}}}, '
      'orientation: {w: 1.0}}}}')
EOF
)
GETP=rcl_interfaces/srv/GetParameters
add_ready_args() {  # name: append that node's wait_ready.py arguments to RA
  case "$1" in
    sim) RA+=(--alive sim --service /sim/reset --service /sim/execute_trajectory --topic /clock --topic /joint_states
              --call /bottleflip_sim/get_parameters "$GETP" "{names: [seed]}");;
    perception) RA+=(--alive perception --topic /perception/detection
              --call /perception_node/get_parameters "$GETP" "{names: [process_rate_hz]}");;
    planner) RA+=(--alive planner --service /plan_grasp --service /plan_throw
              --call /plan_release bottleflip_interfaces/srv/PlanRelease "$PLAN_PROBE");;
    executive) RA+=(--service /throw --call /bottleflip_executive/get_parameters "$GETP" "{names: [perceive_attempts]}");;
    viz) RA+=(--topic /viz/markers --call /bottleflip_viz/get_parameters "$GETP" "{names: [viewer]}");;
    recorder) RA+=(--service /recorder/start --call /bottleflip_recorder/get_parameters "$GETP" "{names: [output_dir]}");;
  esac
  RA+=(--pid "${PID[$1]}")
}
wait_ready() {  # node names: wait until each is warm and answering (or one exits, or TIMEOUT)
  RA=(); local name; for name in "$@"; do add_ready_args "$name"; done
  python scripts/ros2cli_lite/wait_ready.py --timeout "$TIMEOUT" "${RA[@]}"
}

# Shared-memory files of dead Fast DDS participants (a node killed with SIGKILL leaves
# them): with many of them new nodes came up but were never discovered. The tool
# removes only files whose lock no live process holds.
fastdds shm clean >/dev/null 2>&1 || log "fastdds shm clean failed (stale shared-memory files stay)"
for name in "${NAMES[@]}"; do launch "$name"; done
log "waiting until every node is warm and answering (the planner's warm-up takes a few seconds) ..."
if ! wait_ready "${NAMES[@]}"; then
  log "the system did not come up; last log lines:" >&2
  for f in "$LOG_DIR"/*.log; do echo "--- $f" >&2; tail -n 15 "$f" >&2; done
  exit 1
fi
log "all nodes ready (ROS_DOMAIN_ID=$ROS_DOMAIN_ID, FASTDDS_BUILTIN_TRANSPORTS=$FASTDDS_BUILTIN_TRANSPORTS)"
[ "$VIEWER" = true ] && log "viewer: open http://127.0.0.1:$VIEWER_PORT/ in a browser (loopback only)"

supervise() {  # one pass: restart each node that exited, or stop everything past the limit
  local name p rc how n
  for name in "${NAMES[@]}"; do
    p=${PID[$name]}
    kill -0 "$p" 2>/dev/null && continue
    rc=0; wait "$p" 2>/dev/null || rc=$?
    if [ "$rc" = 0 ]; then   # a clean exit is a stop on purpose (its own Ctrl-C), not a death
      log "$name (pid $p) exited cleanly (exit code 0): stopping everything" >&2
      exit 0
    fi
    how="exit code $rc"; [ "$rc" -gt 128 ] && how="exit code $rc, signal $(kill -l $((rc - 128)) 2>/dev/null || echo ?)"
    n=$(( ${RESTARTS[$name]:-0} + 1 ))
    if [ "$n" -gt "$MAX_RESTARTS" ]; then
      log "$name (pid $p) died ($how); restarted $((n - 1)) times already (--max-restarts $MAX_RESTARTS): stopping everything" >&2
      exit 1
    fi
    RESTARTS[$name]=$n
    log "$name (pid $p) died ($how); restarting it ($n/$MAX_RESTARTS)" >&2
    echo "----- [start_all] restart $n/$MAX_RESTARTS after $how, $(date -u +%FT%TZ) -----" >> "$LOG_DIR/$name.log"
    launch "$name"
    ( if wait_ready "$name" > /dev/null 2>> "$LOG_DIR/$name.log"; then log "$name ready again (pid ${PID[$name]})";
      else log "$name did not become ready after its restart (see $LOG_DIR/$name.log)" >&2; fi ) &
    WAITER[$name]=$!
  done
}

if [ "$THROW" = 1 ]; then
  REQ="{reset_scene: true, randomize_bottle: $RANDOMIZE, seed: $SEED}"
  [ -n "$RECORD_DIR" ] && REQ="{reset_scene: true, randomize_bottle: $RANDOMIZE, seed: $SEED, record_dir: '$RECORD_DIR'}"
  log "throwing: ros2 service call /throw bottleflip_interfaces/srv/Throw \"$REQ\""
  ros2 service call /throw bottleflip_interfaces/srv/Throw "$REQ" --timeout "$TIMEOUT" > "$LOG_DIR/throw.out" 2>&1 &
  CALL=$!
  while kill -0 "$CALL" 2>/dev/null; do supervise; sleep 0.2; done
  rc=0; wait "$CALL" || rc=$?
  out=$(cat "$LOG_DIR/throw.out")
  [ "$rc" = 0 ] || { echo "$out"; exit 1; }
  echo "$out" | sed -n '/^response:/,$p'
  if echo "$out" | sed -n '/^response:/,$p' | grep -q '^success: true'; then
    log "THROW SUCCEEDED"; exit 0
  fi
  log "THROW FAILED"; exit 1
fi

cat <<EOT

  In another terminal:  source scripts/env.sh
  Throw once:           ros2 service call /throw bottleflip_interfaces/srv/Throw "{}"
  Plan only:            ros2 service call /plan_throw bottleflip_interfaces/srv/PlanThrow "{target: {header: {frame_id: world}, pose: {position: {x: 2.0}}}}"
  Watch:                ros2 topic echo /executive/phase    ros2 topic echo /sim/throw_outcome
                        ros2 topic hz /joint_states         ros2 topic echo /perception/cap_pose
  A node that dies is restarted (at most $MAX_RESTARTS times each). Ctrl-C here stops every node.
EOT
while true; do supervise; sleep 0.2; done
