# Shared by the scripts in scripts/: where things are, and how to enter the workspace environment.
# Source it; it defines functions and variables only.

VSFUZZY_ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
VSFUZZY_VENV="$VSFUZZY_ROOT/.venv"
VSFUZZY_INSTALL="$VSFUZZY_ROOT/install"

vsfuzzy_die() { echo "error: $*" >&2; exit 1; }
vsfuzzy_log() { echo "[vsfuzzy] $*" >&2; }

# True when an apt install of ROS 2 Jazzy is sourced in this shell (then it is used, not the wheels).
vsfuzzy_apt_ros() {
  [ "${ROS_DISTRO:-}" = "jazzy" ] && [ -n "${AMENT_PREFIX_PATH:-}" ] && [[ "${AMENT_PREFIX_PATH}" == */opt/ros/jazzy* ]]
}

# Enter the environment: the venv, the ROS prefix and the workspace overlay; sane ROS defaults.
vsfuzzy_activate() {
  [ -x "$VSFUZZY_VENV/bin/python" ] || vsfuzzy_die "no .venv; run scripts/setup first"
  # The venv's and colcon's setup files are not written for `set -u`.
  local had_u=0
  [[ $- == *u* ]] && had_u=1 && set +u
  # shellcheck disable=SC1091
  VIRTUAL_ENV_DISABLE_PROMPT=1 source "$VSFUZZY_VENV/bin/activate"
  if ! vsfuzzy_apt_ros; then
    # The wheels install the ROS prefix into the venv itself.
    export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
    export CMAKE_PREFIX_PATH="$VIRTUAL_ENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
  fi
  if [ -f "$VSFUZZY_INSTALL/setup.bash" ]; then
    # shellcheck disable=SC1091
    source "$VSFUZZY_INSTALL/setup.bash"
  fi
  [ $had_u = 1 ] && set -u
  # One host unless the user says otherwise (a set ROS_AUTOMATIC_DISCOVERY_RANGE or ROS_STATIC_PEERS
  # is kept: README "Running across machines"); logs inside the repository unless the user chose a place.
  if [ -z "${ROS_AUTOMATIC_DISCOVERY_RANGE:-}" ] && [ -z "${ROS_STATIC_PEERS:-}" ]; then
    export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
  fi
  # Across hosts: Fast DDS reliability timers that repair a lost datagram in milliseconds
  # (vsfuzzy_ros/config/fastdds_profiles.xml; on one host nothing is lost and they only cost time).
  local profile="$VSFUZZY_INSTALL/vsfuzzy_ros/share/vsfuzzy_ros/config/fastdds_profiles.xml"
  if [ "${ROS_AUTOMATIC_DISCOVERY_RANGE:-}" != LOCALHOST ] && [ -z "${FASTRTPS_DEFAULT_PROFILES_FILE:-}" ] && [ -f "$profile" ]; then
    export FASTRTPS_DEFAULT_PROFILES_FILE="$profile"
  fi
  export ROS_LOG_DIR="${ROS_LOG_DIR:-$VSFUZZY_ROOT/log/ros}"
  export VSFUZZY_ROOT
  export PYTHONUNBUFFERED=1
}

# Run scripts/setup quietly when something it manages is out of date.
vsfuzzy_ensure_setup() {
  "$VSFUZZY_ROOT/scripts/setup" --if-needed || exit 1
}
