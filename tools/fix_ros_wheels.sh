#!/bin/bash
# Repoint the Python and numpy include dirs that the ROS 2 PyPI wheels baked into their CMake export
# files (they were built in a manylinux container under /opt/python/cp3XX-cp3XX) to this venv's.
# Without it, building any interface package fails with "Imported target
# std_msgs::std_msgs__rosidl_generator_py includes non-existent path /opt/python/...". Idempotent.
set -euo pipefail
venv=${1:?usage: fix_ros_wheels.sh VENV}
py="$venv/bin/python"
pyinc=$("$py" -c "import sysconfig; print(sysconfig.get_paths()['include'])")
npinc=$("$py" -c "import numpy; print(numpy.get_include())")
[ -f "$pyinc/Python.h" ] || { echo "error: $pyinc/Python.h missing: install the Python headers (Debian: python3-dev)" >&2; exit 1; }
grep -rlE "/opt/python/cp3[0-9]+-cp3[0-9]+" "$venv/share" --include='*.cmake' 2>/dev/null | while read -r f; do
  sed -i -E "s#/opt/python/cp3[0-9]+-cp3[0-9]+/include/python3\.[0-9]+#${pyinc}#g; s#/opt/python/cp3[0-9]+-cp3[0-9]+/lib/python3\.[0-9]+/site-packages/numpy/_core/include#${npinc}#g" "$f"
done
if grep -rqE "/opt/python/cp3" "$venv/share" --include='*.cmake'; then
  echo "error: baked-in /opt/python paths remain in $venv/share/*.cmake" >&2; exit 1
fi
