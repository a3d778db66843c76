#!/usr/bin/env bash
# Runs the main job: the three-helicopter urban mission (config/missions/urban-3.yaml)
# with every component as its own process over Cyclone DDS on loopback, and
# writes the results to out/. Installs what is missing and builds first.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export CYCLONEDDS_URI="file://$PWD/config/dds/loopback.xml"
exec build/bin/helimap-launch config/missions/urban-3.yaml --out out "$@"
