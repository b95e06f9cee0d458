#!/bin/bash
# make demo: the simulated mission (launch `sim`, record, judge, plot) -> artifacts/demo/.
# WORLD=<name|file> (default fig10) METHOD=<khatib|krogh|sfeir|sun_gauss|sun|robust> (default robust).
set -eo pipefail
cd "$(dirname "$0")/.."
# shellcheck disable=SC1091
source env.sh
exec python tools/demo.py "$@"
