#!/bin/bash
# colcon build of the whole workspace, serialised with a lock so parallel invocations do not collide.
# APF_BUILD_BASE / APF_INSTALL_BASE (default build / install) build elsewhere; APF_SYMLINK_INSTALL=0
# builds the plain way (copies, as a robot image or a release package gets: tools/check_robot_path.sh).
set -eo pipefail
cd "$(dirname "$0")/.."
# shellcheck disable=SC1091
source env.sh
build_base=${APF_BUILD_BASE:-build}
install_base=${APF_INSTALL_BASE:-install}
symlink=(--symlink-install)
[ "${APF_SYMLINK_INSTALL:-1}" = 0 ] && symlink=()
lock_name=$(printf '%s' "$(realpath -m "$build_base")" | md5sum | cut -c1-12)
exec 9>"${TMPDIR:-/tmp}/apf-colcon-build-$lock_name.lock"
flock 9
# A source file deleted since the last --symlink-install build leaves a dangling symlink in build/
# that makes setuptools fail ("can't copy ... doesn't exist"): drop those first.
find "$build_base" "$install_base" -xtype l -delete 2>/dev/null || true
colcon --log-base "${APF_LOG_BASE:-log}" build --base-paths src --build-base "$build_base" \
  --install-base "$install_base" "${symlink[@]}" --event-handlers console_cohesion- summary+ "$@"
