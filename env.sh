# Source from the repository root (bash): `source env.sh`.
# Gives a shell where every node, tool and `python -m` module of the stack runs.
# shellcheck shell=bash
APF_ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
export APF_ROOT
if [ -f /opt/ros/jazzy/setup.bash ]; then
  # shellcheck disable=SC1091
  source /opt/ros/jazzy/setup.bash
fi
if [ -f "$APF_ROOT/.venv/bin/activate" ]; then
  # shellcheck disable=SC1091
  source "$APF_ROOT/.venv/bin/activate"
  if [ ! -f /opt/ros/jazzy/setup.bash ]; then
    # The PyPI wheels install ROS into the venv prefix but set no AMENT_PREFIX_PATH.
    case ":${AMENT_PREFIX_PATH:-}:" in
      *":$VIRTUAL_ENV:"*) ;;
      *) export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;;
    esac
  fi
else
  echo "env.sh: $APF_ROOT/.venv missing: run 'make build' first" >&2
fi
if [ -f "$APF_ROOT/install/setup.bash" ]; then
  # shellcheck disable=SC1091
  source "$APF_ROOT/install/setup.bash"
fi
# Keep DDS discovery on loopback: Fast DDS otherwise multicasts out of every interface.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
# Faster discovery, large images in shared memory, UDP on loopback only (see the file).
export FASTRTPS_DEFAULT_PROFILES_FILE="$APF_ROOT/config/fastdds.xml"
