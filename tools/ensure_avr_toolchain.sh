#!/bin/bash
# Make sure the AVR toolchain (avr-gcc, avr-libc, binutils-avr) and simavr (with its headers and
# the "parts" library that has uart_pty) are installed. Installs the Debian packages with apt-get
# when running as root; otherwise fails with a message saying what to install.
#   tools/ensure_avr_toolchain.sh            # compiler + simulator
#   tools/ensure_avr_toolchain.sh --compiler # compiler only (enough for `make firmware`)
set -eo pipefail

want_sim=1
[ "${1:-}" = --compiler ] && want_sim=0

pkgs=()
command -v avr-gcc >/dev/null 2>&1 || pkgs+=(gcc-avr)
command -v avr-size >/dev/null 2>&1 || pkgs+=(binutils-avr)
[ -f /usr/lib/avr/include/avr/io.h ] || pkgs+=(avr-libc)
if [ "$want_sim" = 1 ]; then
  command -v simavr >/dev/null 2>&1 || pkgs+=(simavr)
  [ -f /usr/include/simavr/sim_avr.h ] || pkgs+=(libsimavr-dev)
  ls /usr/lib/*/libsimavrparts.so* /usr/lib/libsimavrparts.so* >/dev/null 2>&1 \
    || pkgs+=(libsimavrparts1)
  command -v cc >/dev/null 2>&1 || pkgs+=(gcc)
  command -v pkg-config >/dev/null 2>&1 || pkgs+=(pkg-config)
fi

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
