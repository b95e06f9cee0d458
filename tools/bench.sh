#!/bin/bash
# make bench: one table for the whole stack (APF core, detector, planner tick, command round trip,
# end-to-end latency over separate processes), then each package's own tables. --quick: shorter.
set -eo pipefail
cd "$(dirname "$0")/.."
# shellcheck disable=SC1091
source env.sh
exec python tools/bench.py "$@"
