#!/usr/bin/env bash
# Install the Debian packages fastlo's build needs, only those missing. Source or run it:
#   scripts/deps.sh [extra-package ...]
set -euo pipefail
pkgs=(build-essential cmake libeigen3-dev libnanoflann-dev catch2 libyaml-cpp-dev libcli11-dev
      robin-map-dev libbenchmark-dev "$@")
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "fastlo: installing missing Debian packages: ${missing[*]}"
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
