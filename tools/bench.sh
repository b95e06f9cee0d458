#!/bin/bash
# make bench: one table for the whole stack (APF core, detector, planner tick, command round trip,
# end-to-end latency over separate processes), then each package's own tables, then the cost of
# the live view (tools/bench_view.py: planner tick and latency with and without it). --quick: shorter.
set -eo pipefail
cd "$(dirname "$0")/.."
# shellcheck disable=SC1091
source env.sh
python tools/bench.py "$@"
exec python tools/bench_view.py "$@"
