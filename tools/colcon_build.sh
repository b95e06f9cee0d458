#!/bin/bash
# colcon build of the whole workspace, serialised with a lock so parallel invocations do not collide.
set -eo pipefail
cd "$(dirname "$0")/.."
# shellcheck disable=SC1091
source env.sh
exec 9>"${TMPDIR:-/tmp}/apf-colcon-build.lock"
flock 9
colcon --log-base log build --base-paths src --symlink-install --event-handlers console_cohesion- summary+ "$@"
