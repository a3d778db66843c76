#!/usr/bin/env bash
# The user's example of docs/testing.md: cmake --install of the build tree into
# a fresh prefix, then examples/mission_test (a separate project) finds it with
# find_package(helimap), builds against helimap::testing and runs its test
# (the urban mission under the harness, the merger killed, the map recovered).
# usage: check_example.sh SOURCE_DIR BUILD_DIR WORK_DIR
set -eu
src=$1 build=$2 work=$3
rm -rf "$work" && mkdir -p "$work"
cmake --install "$build" --prefix "$work/prefix" > "$work/install.log"
test -f "$work/prefix/include/helimap/testing/harness.hpp"
test -f "$work/prefix/include/helimap/msgs/helimap.h"
test -f "$work/prefix/share/helimap/config/missions/urban-3.yaml"
test -x "$work/prefix/bin/helimap-launch"
cmake -S "$src/examples/mission_test" -B "$work/example" -G Ninja -DCMAKE_PREFIX_PATH="$work/prefix" > "$work/configure.log"
cmake --build "$work/example" > "$work/build.log"
# the example's own test, with its logs kept next to it
mkdir -p "$work/logs"
touch "$work/started"
if ! HELIMAP_TEST_LOG_DIR="$work/logs" "$work/example/mission_test" --durations yes; then
  # the processes' own logs say why: the harness' logs in $work/logs, the mission's launch.log in
  # its /tmp/helimap_mission_* folder (a flake once left nothing to read)
  echo "check_example: the mission test failed; the last lines of its logs:"
  { find "$work/logs" -type f -name '*.log'; find /tmp -maxdepth 2 -path '/tmp/helimap_mission_*/launch.log' -newer "$work/started"; } |
    sort | while read -r f; do
      echo "---- $f"
      tail -n 40 "$f"
    done
  exit 1
fi
rm -rf "$work"
