#!/bin/bash
# The robot's set-up path and a plain install, run here (part of `make test`):
#  1. a stand-in for apt's /opt/ros/jazzy, assembled from the same PyPI wheels in apt's layout
#     (tools/robot_prefix.py), in a temporary directory;
#  2. `make build` in a clean environment with APF_ROS_PREFIX pointing at it: the robot branch of
#     tools/setup_venv.sh (a system-Python venv with --system-site-packages on top of the prefix,
#     plus requirements-robot.txt from PyPI) and env.sh, then colcon build of the workspace
#     WITHOUT --symlink-install (APF_SYMLINK_INSTALL=0) into a separate build/install base;
#  3. from that install: every module of every package imports, every console script starts
#     (tools/install_check.py smoke).
# APF_ROBOT_CHECK_DIR: where (default: a new directory in $TMPDIR, removed afterwards unless
# APF_KEEP_ROBOT_CHECK=1). Output of the build goes to its log.txt, printed on failure.
set -eo pipefail
cd "$(dirname "$0")/.."
root=$PWD
tmp=${APF_ROBOT_CHECK_DIR:-$(mktemp -d "${TMPDIR:-/tmp}/apf-robot-path.XXXXXX")}
mkdir -p "$tmp"
cleanup() { [ "${APF_KEEP_ROBOT_CHECK:-0}" = 1 ] || rm -rf "$tmp"; }
trap cleanup EXIT
log=$tmp/log.txt
start=$(date +%s)

"$root/.venv/bin/python" tools/robot_prefix.py --venv .venv \
  --exclude-from requirements-robot.txt "$tmp/opt/ros/jazzy"

# A clean environment, as on a robot's first login: nothing of this checkout's .venv or install.
clean_env=(env -i "HOME=$HOME" "PATH=/usr/local/bin:/usr/bin:/bin" "TMPDIR=${TMPDIR:-/tmp}"
  "LANG=${LANG:-C.UTF-8}" "APF_ROS_PREFIX=$tmp/opt/ros/jazzy" "APF_VENV=$tmp/venv"
  "APF_BUILD_BASE=$tmp/build" "APF_INSTALL_BASE=$tmp/install" "APF_LOG_BASE=$tmp/log"
  "APF_SYMLINK_INSTALL=0" "ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST")
for v in PIP_FIND_LINKS PIP_CERT PIP_DEFAULT_TIMEOUT PIP_DISABLE_PIP_VERSION_CHECK PIP_INDEX_URL \
    PIP_EXTRA_INDEX_URL http_proxy https_proxy HTTP_PROXY HTTPS_PROXY no_proxy NO_PROXY; do
  [ -n "${!v:-}" ] && clean_env+=("$v=${!v}")
done

echo "== robot path: make build against the stand-in prefix $tmp/opt/ros/jazzy (plain install)"
if ! "${clean_env[@]}" make -s build >"$log" 2>&1; then
  tail -n 60 "$log" >&2
  echo "error: the robot set-up path (tools/setup_venv.sh + make build with APF_ROS_PREFIX) failed; full log above" >&2
  exit 1
fi
grep -E '^== |Summary' "$log" || true
[ -d "$tmp/install/apf_bringup" ] || { echo "error: no install at $tmp/install" >&2; exit 1; }
if find "$tmp/install" -type l -lname "$root/src/*" | grep -q .; then
  echo "error: the plain install links into the source tree (was --symlink-install used?)" >&2
  exit 1
fi
echo "== robot path: import every module and start every console script from $tmp/install"
"${clean_env[@]}" bash -c "cd '$root' && source env.sh && python tools/install_check.py smoke \
  --install-base '$tmp/install' --log-dir '$tmp/smoke' src"
echo "== robot path: OK in $(( $(date +%s) - start )) s"
