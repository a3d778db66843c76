#!/usr/bin/env bash
# The three-helicopter mission over the thesis' 57.6 kbit/s radio
# (config/missions/urban-3-radio.yaml) with a watcher on the ground station
# (tests/web/watch_walls.js): bytes per vehicle per second against the budget
# and when each building's walls show on the ground, as out-radio/radio.json
# and two PNG charts. Installs what is missing and builds first.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh --tests
export CYCLONEDDS_URI="file://$PWD/config/dds/loopback.xml"
rm -rf out-radio
mkdir -p out-radio
build/bin/helimap-launch config/missions/urban-3-radio.yaml --out out-radio > out-radio/launch.log 2>&1 &
launch=$!
for _ in $(seq 1 300); do [ -s out-radio/ground.url ] && break; sleep 0.1; done
url=$(cat out-radio/ground.url)
echo "bench_radio: mission running, ground station at $url (log: out-radio/launch.log)"
node tests/web/watch_walls.js "$url" config/worlds/urban.yaml out-radio "$(command -v chromium)" --max-s 900
wait "$launch" || true
grep -h "link:" out-radio/launch.log || true
echo "bench_radio: out-radio/radio.json, out-radio/radio-bytes.png, out-radio/radio-walls.png"
