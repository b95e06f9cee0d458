#!/bin/bash
# Make sure Debian's headless-capable Chromium (`chromium`) and its `chromium-driver` are
# installed, for the live page's browser test (test/test_view_browser.py drives /usr/bin/chromium
# through Playwright's executable_path; Playwright's own browser download is never used).
# Installs the Debian packages with apt-get when running as root; otherwise fails with a message
# saying what to install. Prints the browser's path on success.
#   tools/ensure_chromium.sh            # install if missing, print the path
#   tools/ensure_chromium.sh --check    # only check (exit 1 if missing, nothing installed)
set -eo pipefail

want=(chromium chromium-driver)
check_only=0
[ "${1:-}" = --check ] && check_only=1

browser() {
  for b in /usr/bin/chromium /usr/bin/chromium-browser; do
    [ -x "$b" ] && { echo "$b"; return 0; }
  done
  return 1
}

installed() {
  if command -v dpkg-query >/dev/null 2>&1; then
    [ "$(dpkg-query -W -f='${db:Status-Status}' "$1" 2>/dev/null)" = installed ]
  else
    case "$1" in
      chromium) browser >/dev/null ;;
      chromium-driver) command -v chromedriver >/dev/null ;;
      *) true ;;
    esac
  fi
}

pkgs=()
for p in "${want[@]}"; do installed "$p" || pkgs+=("$p"); done

if [ ${#pkgs[@]} -eq 0 ] && browser >/dev/null; then
  browser
  exit 0
fi
if [ "$check_only" = 1 ]; then
  echo "error: missing ${pkgs[*]:-chromium}: run tools/ensure_chromium.sh as root" >&2
  exit 1
fi
if [ "$(id -u)" != 0 ]; then
  echo "error: missing browser packages: ${pkgs[*]}" >&2
  echo "       install them with: sudo apt-get install -y ${pkgs[*]}" >&2
  exit 1
fi
if ! command -v apt-get >/dev/null 2>&1; then
  echo "error: missing ${pkgs[*]} and no apt-get on this machine: install Chromium by hand" >&2
  echo "       (the browser test looks for /usr/bin/chromium)" >&2
  exit 1
fi
echo "== installing ${pkgs[*]} (apt-get)" >&2
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends "${pkgs[@]}" >/dev/null
browser || { echo "error: ${pkgs[*]} installed but no /usr/bin/chromium" >&2; exit 1; }
