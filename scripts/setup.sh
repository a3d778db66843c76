#!/usr/bin/env bash
# Installs the Debian packages helimap needs (when missing), then configures
# and builds incrementally into build/. Used by scripts/demo.sh and
# scripts/test.sh; safe to run again. --tests: also what the tests need
# beyond the build (Chromium, Node and the npm packages of tests/web, from
# its lock file).
set -euo pipefail
cd "$(dirname "$0")/.."
tests=0
[ "${1:-}" = "--tests" ] && tests=1
PKGS=(build-essential cmake ninja-build pkg-config
      cyclonedds-dev cyclonedds-tools libeigen3-dev libyaml-cpp-dev catch2
      liboctomap-dev iproute2 util-linux procps clang-format git
      libcivetweb-dev nlohmann-json3-dev libjs-three libzstd-dev
      python3-dev pybind11-dev python3-numpy
      libcairo2-dev libpango1.0-dev libgif-dev fonts-dejavu-core)
if [ "$tests" = 1 ]; then
  # nftables: the radio tests' packet loss and partition; python3: the README options check
  PKGS+=(chromium nftables python3)
  # pytest: the Python module's tests (tests/python)
  PKGS+=(python3-pytest)
  # clang and libFuzzer: the fuzz targets' smoke runs (scripts/fuzz.sh, docs/reliability.md)
  PKGS+=(clang libclang-rt-14-dev)
  # the image may bring its own Node; a bare Debian 12 gets Debian's
  command -v node >/dev/null || PKGS+=(nodejs)
  command -v npm >/dev/null || PKGS+=(npm)
fi
missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}"
  if [ "$(id -u)" -ne 0 ]; then SUDO=sudo; else SUDO=; fi
  $SUDO apt-get update -q
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
fi
if [ ! -f build/build.ninja ]; then
  cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo
fi
cmake --build build -j "$(nproc)"
if [ "$tests" = 1 ]; then
  # the official Foxglove WebSocket client and puppeteer-core, pinned by package-lock.json
  if [ ! -f tests/web/node_modules/.package-lock.json ] ||
     [ tests/web/package-lock.json -nt tests/web/node_modules/.package-lock.json ]; then
    (cd tests/web && npm ci --no-audit --no-fund)
  fi
fi
