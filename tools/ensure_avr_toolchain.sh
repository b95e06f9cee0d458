#!/bin/bash
# Make sure the AVR toolchain (avr-gcc, avr-libc, binutils-avr) and simavr (with its headers and
# the "parts" library that has uart_pty) are installed. Installs the Debian packages with apt-get
# when running as root; otherwise fails with a message saying what to install.
#   tools/ensure_avr_toolchain.sh            # compiler + simulator
#   tools/ensure_avr_toolchain.sh --compiler # compiler only (enough for `make firmware`)
set -eo pipefail

want_sim=1
[ "${1:-}" = --compiler ] && want_sim=0

want=(gcc-avr binutils-avr avr-libc)
# simavr: the simulator and its library with headers (the runner, firmware/sim/apf_simavr.c,
# links libsimavr); libsimavrparts1 has simavr's own parts (uart_pty) for ad-hoc use.
[ "$want_sim" = 1 ] && want+=(simavr libsimavr-dev libsimavrparts1 gcc libc6-dev pkg-config)

installed() {
  if command -v dpkg-query >/dev/null 2>&1; then
    [ "$(dpkg-query -W -f='${db:Status-Status}' "$1" 2>/dev/null)" = installed ]
  else
    case "$1" in
      gcc-avr) command -v avr-gcc >/dev/null ;;
      binutils-avr) command -v avr-size >/dev/null ;;
      avr-libc) [ -f /usr/lib/avr/include/avr/io.h ] ;;
      simavr) command -v simavr >/dev/null ;;
      libsimavr-dev) [ -f /usr/include/simavr/sim_avr.h ] ;;
      gcc) command -v cc >/dev/null ;;
      pkg-config) command -v pkg-config >/dev/null ;;
      *) true ;;
    esac
  fi
}

pkgs=()
for p in "${want[@]}"; do installed "$p" || pkgs+=("$p"); done

[ ${#pkgs[@]} -eq 0 ] && exit 0

if [ "$(id -u)" != 0 ]; then
  echo "error: missing AVR toolchain packages: ${pkgs[*]}" >&2
  echo "       install them with: sudo apt-get install -y ${pkgs[*]}" >&2
  exit 1
fi
if ! command -v apt-get >/dev/null 2>&1; then
  echo "error: missing ${pkgs[*]} and no apt-get on this machine: install gcc-avr, avr-libc," >&2
  echo "       binutils-avr, simavr, libsimavr-dev and libsimavrparts1 by hand" >&2
  exit 1
fi
echo "== installing ${pkgs[*]} (apt-get)"
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends "${pkgs[@]}" >/dev/null
