#!/usr/bin/env bash
# cmake --install of the build tree into a fresh prefix, then a separate
# project (tests/consumer) finds it with find_package(helimap), builds and runs.
# usage: check_consumer.sh SOURCE_DIR BUILD_DIR WORK_DIR
set -eu
src=$1 build=$2 work=$3
rm -rf "$work" && mkdir -p "$work"
cmake --install "$build" --prefix "$work/prefix" > "$work/install.log"
test -f "$work/prefix/lib/cmake/helimap/helimapConfig.cmake"
test -f "$work/prefix/include/helimap/core/pipeline.hpp"
test -x "$work/prefix/bin/helimap-container"
cmake -S "$src/tests/consumer" -B "$work/consumer" -G Ninja -DCMAKE_PREFIX_PATH="$work/prefix" > "$work/configure.log"
cmake --build "$work/consumer" > "$work/build.log"
"$work/consumer/consumer"
rm -rf "$work"
