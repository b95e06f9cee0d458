#!/bin/bash
# Every test of the stack: lint and types, colcon test over all packages, integration tests in test/.
# Exits non-zero on any failure, and on any package or suite that ran zero tests.
set -eo pipefail
cd "$(dirname "$0")/.."
# shellcheck disable=SC1091
source env.sh
lint_only=${1:-}

echo "== ruff"
ruff check src test tools
echo "== mypy"
mypy

echo "== package layout (every directory with .py files is installed by a plain colcon build)"
python tools/install_check.py layout src

[ "$lint_only" = --lint-only ] && exit 0

# The robot's set-up path and a plain (non-symlink) install, on a stand-in for /opt/ros/jazzy
# (tools/check_robot_path.sh). It runs beside the unit tests at the lowest CPU priority, so it
# only takes idle time, and must pass before the integration tests start.
robot_log=$(mktemp "${TMPDIR:-/tmp}/apf-robot-path-log.XXXXXX")
setsid nice -n 19 tools/check_robot_path.sh >"$robot_log" 2>&1 &
robot_pid=$!
trap 'kill -- -"$robot_pid" 2>/dev/null || true' EXIT  # a failed step stops it too

echo "== colcon test (unit and node tests of every package)"
t_unit=$SECONDS
rm -rf build/*/pytest.xml build/*/test_results
colcon --log-base log test --base-paths src --return-code-on-test-failure \
  --event-handlers console_direct+ --pytest-args -q -p no:cacheprovider
colcon test-result --test-result-base build --verbose
python tools/check_test_counts.py build src
echo "-- colcon test: $((SECONDS - t_unit)) s"

echo "== robot set-up path and plain install (tools/check_robot_path.sh)"
if ! wait "$robot_pid"; then
  cat "$robot_log" >&2
  echo "== FAILED: the robot set-up path / plain install (tools/check_robot_path.sh)" >&2
  exit 1
fi
cat "$robot_log"

echo "== integration tests (separate processes over DDS on loopback)"
# One pytest process per file: in-process rclpy state (contexts, executors) never leaks from one
# file's tests into another's, and a crash is pinned to its file. Every file runs; any failure fails.
# APF_TEST_JOBS (default 2) files at a time, each in its own ROS domain (tools/run_integration.py).
# The set-up installs every tool these tests need (gcc, simavr, chromium): here a missing one
# fails its test instead of skipping it (test/procs.py: missing()).
export APF_REQUIRE_ALL_TESTS=${APF_REQUIRE_ALL_TESTS:-1}
python tools/run_integration.py
echo "== all tests passed"
