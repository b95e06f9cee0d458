#!/bin/bash
# colcon build of the whole workspace, serialised with a lock so parallel invocations do not collide.
set -eo pipefail
cd "$(dirname "$0")/.."
# shellcheck disable=SC1091
source env.sh
exec 9>"${TMPDIR:-/tmp}/apf-colcon-build.lock"
flock 9
# A source file deleted since the last --symlink-install build leaves a dangling symlink in build/
# that makes setuptools fail ("can't copy ... doesn't exist"): drop those first.
find build install -xtype l -delete 2>/dev/null || true
colcon --log-base log build --base-paths src --symlink-install --event-handlers console_cohesion- summary+ "$@"
