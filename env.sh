# Source from the repository root (bash): `source env.sh`.
# Gives a shell where every node, tool and `python -m` module of the stack runs.
# shellcheck shell=bash
# APF_ROS_PREFIX (default /opt/ros/jazzy), APF_VENV (default .venv) and APF_INSTALL_BASE (default
# install) select another ROS prefix, venv or install tree (tools/check_robot_path.sh uses them).
APF_ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
export APF_ROOT
_apf_ros_prefix=${APF_ROS_PREFIX:-/opt/ros/jazzy}
_apf_venv=${APF_VENV:-.venv}
case "$_apf_venv" in /*) ;; *) _apf_venv="$APF_ROOT/$_apf_venv" ;; esac
_apf_install=${APF_INSTALL_BASE:-install}
case "$_apf_install" in /*) ;; *) _apf_install="$APF_ROOT/$_apf_install" ;; esac
if [ -f "$_apf_ros_prefix/setup.bash" ]; then
  # shellcheck disable=SC1091
  source "$_apf_ros_prefix/setup.bash"
fi
if [ -f "$_apf_venv/bin/activate" ]; then
  # shellcheck disable=SC1091
  source "$_apf_venv/bin/activate"
  if [ ! -f "$_apf_ros_prefix/setup.bash" ]; then
    # The PyPI wheels install ROS into the venv prefix but set no AMENT_PREFIX_PATH.
    case ":${AMENT_PREFIX_PATH:-}:" in
      *":$VIRTUAL_ENV:"*) ;;
      *) export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;;
    esac
  fi
else
  echo "env.sh: $_apf_venv missing: run 'make build' first" >&2
fi
if [ -f "$_apf_install/setup.bash" ]; then
  # shellcheck disable=SC1091
  source "$_apf_install/setup.bash"
fi
unset _apf_ros_prefix _apf_venv _apf_install
# Keep DDS discovery on loopback: Fast DDS otherwise multicasts out of every interface.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
# Faster discovery, large images in shared memory, UDP on loopback only (see the file).
export FASTRTPS_DEFAULT_PROFILES_FILE="$APF_ROOT/config/fastdds.xml"
