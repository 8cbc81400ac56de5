#!/usr/bin/env bash
# The system packages hacaudit's test suite needs beyond pip:
#   mesa-vulkan-drivers libvulkan1  Vulkan on the CPU (lavapipe), for the headless Rerun viewer test
#   chromium fonts-dejavu-core      a headless browser and a font, for the HTML report test
# Installs the missing ones with apt-get when it can (as root, or with password-less sudo).
# When it cannot, it prints the one command to run and exits 0: the tests that need them are then
# reported as skipped, with that command. Under CI=true a failed install is an error (exit 1).
set -uo pipefail
PKGS=(mesa-vulkan-drivers libvulkan1 chromium fonts-dejavu-core)

missing=()
if command -v dpkg-query >/dev/null; then
  for p in "${PKGS[@]}"; do
    [ "$(dpkg-query -W -f='${Status}' "$p" 2>/dev/null)" = "install ok installed" ] || missing+=("$p")
  done
else
  missing=("${PKGS[@]}")
fi
[ ${#missing[@]} -eq 0 ] && exit 0

sudo=""
[ "$(id -u)" = 0 ] || { command -v sudo >/dev/null && sudo -n true 2>/dev/null && sudo="sudo -n"; }
if command -v apt-get >/dev/null && { [ "$(id -u)" = 0 ] || [ -n "$sudo" ]; }; then
  echo "hacaudit: installing system packages for the tests: ${missing[*]}" >&2
  if $sudo apt-get update -qq >/dev/null \
     && DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${missing[@]}" >/dev/null; then
    exit 0
  fi
  echo "hacaudit: apt-get could not install ${missing[*]}" >&2
  [ "${CI:-}" = "true" ] && exit 1
  exit 0
fi
echo "hacaudit: the viewer and browser tests will be skipped; to run them: sudo apt-get install -y ${missing[*]}" >&2
[ "${CI:-}" = "true" ] && exit 1
exit 0
