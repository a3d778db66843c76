#!/usr/bin/env bash
# Runs the whole test suite: installs what is missing, builds, then ctest
# (unit and integration). Integration tests bind Cyclone DDS to loopback only.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh --tests
export CYCLONEDDS_URI="file://$PWD/config/dds/loopback.xml"
cd build
ctest --output-on-failure -j 2 --timeout 600 "$@"
