#!/usr/bin/env bash
# Installs the Debian/Ubuntu packages convey needs, before anything compiles; the demo
# script and .ci/run both call it. `build`: what compiling needs (the gamepad library
# links libudev). `test`: that plus what the tests use — python3 and its venv module
# for the independent Python clients (ur-rtde, rerun, selenium), chromium and its
# driver for the dashboard's browser test, openssl for the secure
# profile's certificates, iproute2 for the multi-host tests' network namespaces.
# As root it installs what is missing; otherwise it uses `sudo -n` when that works,
# and else stops at once with one line naming the packages and the command.
set -euo pipefail

case "${1:-build}" in
  build) packages=(pkg-config libudev-dev) ;;
  test) packages=(pkg-config libudev-dev python3 python3-venv openssl iproute2 chromium chromium-driver) ;;
  *) echo "usage: $0 [build|test]" >&2; exit 2 ;;
esac

if ! command -v dpkg-query >/dev/null; then
  echo "not a Debian/Ubuntu system: install the equivalents of ${packages[*]} yourself" >&2
  exit 0
fi

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0

if [ "$(id -u)" -eq 0 ]; then
  as_root=()
elif command -v sudo >/dev/null && sudo -n true 2>/dev/null; then
  as_root=(sudo -n)
else
  echo "missing system packages: ${missing[*]}; install them with: sudo apt-get install -y ${missing[*]}" >&2
  exit 1
fi
echo "installing system packages: ${missing[*]}" >&2
"${as_root[@]}" apt-get update -qq
"${as_root[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}"
