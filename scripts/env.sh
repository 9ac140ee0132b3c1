# Sourced by every script and test: the one place that sets the Python venv,
# library paths, the RMW and its transport, the domain id and the overlay.
# Usage: source scripts/env.sh
# Sourced scripts of ROS/colcon are not nounset-clean: relax -u while sourcing.
case $- in *u*) _bf_nounset=1; set +u;; *) _bf_nounset=0;; esac
_bf_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export BOTTLEFLIP_ROOT="$_bf_root"
export BOTTLEFLIP_VENV="${BOTTLEFLIP_VENV:-$_bf_root/.venv}"

if [ -f /opt/ros/jazzy/setup.bash ] && [ "${BOTTLEFLIP_USE_WHEELS:-0}" != 1 ]; then
  # apt ROS (e.g. the docker image): its own environment and real ros2 CLI.
  # shellcheck disable=SC1091
  source /opt/ros/jazzy/setup.bash
  export BOTTLEFLIP_ROS=apt
else
  export BOTTLEFLIP_ROS=wheels
  export AMENT_PREFIX_PATH="$BOTTLEFLIP_VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
  export CMAKE_PREFIX_PATH="$BOTTLEFLIP_VENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
  export LD_LIBRARY_PATH="$BOTTLEFLIP_VENV/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
fi
if [ -f "$BOTTLEFLIP_VENV/bin/activate" ]; then
  VIRTUAL_ENV_DISABLE_PROMPT=1 source "$BOTTLEFLIP_VENV/bin/activate"
fi

export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
# All DDS traffic on shared memory: nothing leaves this machine and no UDP socket
# is opened. To spread nodes over several machines, set this to UDPv4 here (the one place).
export FASTDDS_BUILTIN_TRANSPORTS="${FASTDDS_BUILTIN_TRANSPORTS:-SHM}"
# Faster discovery and a 5 s lease for every participant (scripts/fastdds_profile.xml
# says why; measured in bench/results/discovery.json). Fast DDS 2.x reads the first
# name, 3.x the second; the profile leaves the transport to the line above.
export FASTRTPS_DEFAULT_PROFILES_FILE="${FASTRTPS_DEFAULT_PROFILES_FILE:-$_bf_root/scripts/fastdds_profile.xml}"
export FASTDDS_DEFAULT_PROFILES_FILE="${FASTDDS_DEFAULT_PROFILES_FILE:-$FASTRTPS_DEFAULT_PROFILES_FILE}"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-42}"
export PYTHONUNBUFFERED=1
export PYTHONDONTWRITEBYTECODE=1

# Workspace overlay (colcon's install space).
if [ -f "$_bf_root/ros_ws/install/setup.bash" ]; then
  # shellcheck disable=SC1091
  COLCON_TRACE= source "$_bf_root/ros_ws/install/setup.bash" 2>/dev/null || true
fi
# The project's ros2 command subset where no real ros2cli is installed.
if ! command -v ros2 >/dev/null 2>&1 || [ "$(command -v ros2)" = "$_bf_root/scripts/bin/ros2" ]; then
  case ":$PATH:" in *":$_bf_root/scripts/bin:"*) ;; *) export PATH="$_bf_root/scripts/bin:$PATH";; esac
fi
[ "$_bf_nounset" = 1 ] && set -u
unset _bf_root _bf_nounset
