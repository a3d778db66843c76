#!/usr/bin/env bash
# Runs the main job: the three-helicopter urban mission (config/missions/urban-3.yaml)
# with every component as its own process over Cyclone DDS on loopback, then
# `helimap-mapctl report` draws and exports what it left in out/. Installs
# what is missing and builds first. Extra arguments go to helimap-launch
# (e.g. --max-duration 60).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export CYCLONEDDS_URI="file://$PWD/config/dds/loopback.xml"
echo "demo: while it flies, the live view is at http://127.0.0.1:8765/ (Foxglove: ws://127.0.0.1:8765/)"
rc=0
build/bin/helimap-launch config/missions/urban-3.yaml --out out "$@" || rc=$?
# exit 4: the --max-duration given ran out; the maps are still worth a report
if [ "$rc" -ne 0 ] && [ "$rc" -ne 4 ]; then exit "$rc"; fi
build/bin/helimap-mapctl report out --world config/worlds/urban.yaml --flights 'config/flights/heli{vehicle}.yaml'
exit "$rc"
