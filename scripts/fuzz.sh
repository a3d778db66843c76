#!/usr/bin/env bash
# Fuzzes one of helimap's parsers with libFuzzer (Debian's clang 14, ASan +
# UBSan); docs/reliability.md lists the targets and the figures.
#
#   scripts/fuzz.sh TARGET SECONDS [RUNS]  run TARGET that long, or RUNS inputs if fewer
#                                    (from its corpus; new inputs kept)
#   scripts/fuzz.sh TARGET --regress run TARGET once over its seeds and kept regression inputs
#   scripts/fuzz.sh --list           the targets
#   scripts/fuzz.sh --build          only build them (and the seeds)
#   FUZZ_TIMEOUT=S                   an input's time limit (default 20 s; wall time)
#
# A campaign beside a latency measurement (a mission, the demo) spoils it, at
# nice 19 and even under SCHED_IDLE (driver, nav and local mapper at 500
# batches/s: stamp -> local p99 4 ms alone, 190-245 ms beside two campaigns;
# the demo's 4 ms became ~1 s). Run campaigns as
# `chrt -i 0 env FUZZ_TIMEOUT=600 scripts/fuzz.sh ...` and SIGSTOP them for a
# measurement shorter than that (SIGCONT after): SCHED_IDLE keeps them out of
# the builds' way, the long timeout keeps a stop or a starved stretch from
# ending the campaign on a false "timeout".
#
# Installs clang and libFuzzer when missing, builds into build-fuzz/. The
# corpus grows in build-fuzz/corpus/TARGET; a crash is written to
# build-fuzz/crashes/TARGET/ and the run exits non-zero: fix it, then copy the
# input to tests/fuzz/regressions/TARGET/ so that it is replayed for ever.
set -euo pipefail
cd "$(dirname "$0")/.."
TARGETS=(ascii binary map_codec journal bt nav_log calibration config world_flight mission packed_leaves delta)
usage() { sed -n '2,23p' "$0" | sed 's/^# \{0,1\}//'; exit 2; }
[ $# -ge 1 ] || usage
if [ "$1" = "--list" ]; then printf '%s\n' "${TARGETS[@]}"; exit 0; fi
if [ "$1" = "-h" ] || [ "$1" = "--help" ]; then usage; fi
target=$1
mode=${2:-}
runs=${3:--1}
if [ "$target" != "--build" ]; then
  [[ " ${TARGETS[*]} " == *" $target "* ]] || { echo "fuzz.sh: unknown target '$target' (--list)" >&2; exit 2; }
  [ -n "$mode" ] || usage
  if [ "$mode" != "--regress" ] && ! [[ "$mode" =~ ^[0-9]+$ ]]; then echo "fuzz.sh: SECONDS must be a number" >&2; exit 2; fi
fi

PKGS=(clang libclang-rt-14-dev cmake ninja-build pkg-config libeigen3-dev libyaml-cpp-dev libzstd-dev)
missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "fuzz.sh: installing ${missing[*]}"
  if [ "$(id -u)" -ne 0 ]; then SUDO=sudo; else SUDO=; fi
  $SUDO apt-get update -q
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
fi
# one build at a time (the suite runs several targets in parallel)
exec 9>build-fuzz.lock
flock 9
if [ ! -f build-fuzz/build.ninja ]; then
  CC=clang CXX=clang++ cmake -S tests/fuzz -B build-fuzz -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
fi
cmake --build build-fuzz -j "$(nproc)" >/dev/null
seeds=build-fuzz/seeds
if [ ! -d "$seeds" ] || [ build-fuzz/fuzz_seeds -nt "$seeds" ]; then
  rm -rf "$seeds"
  build-fuzz/fuzz_seeds "$seeds"
  mkdir -p "$seeds"/{calibration,config,world_flight,mission}
  seed() { for f in "${@:2}"; do cp "$f" "$seeds/$1/${f//\//_}"; done; }
  seed calibration config/laser_calib.yaml
  seed config config/local_mapper.yaml config/thesis.yaml
  seed world_flight config/worlds/*.yaml config/flights/*.yaml tests/data/flight*.yaml
  seed mission config/missions/*.yaml tests/data/mission-test*.yaml
  mkdir -p "$seeds/delta"
  head -c 600 /dev/zero > "$seeds/delta/zeros"
  touch "$seeds"
fi
flock -u 9
if [ "$target" = "--build" ]; then echo "fuzz.sh: built ${#TARGETS[@]} targets in build-fuzz/"; exit 0; fi
corpus=build-fuzz/corpus/$target
crashes=build-fuzz/crashes/$target
mkdir -p "$corpus" "$crashes" "$seeds/$target"
regress=tests/fuzz/regressions/$target
bin=build-fuzz/fuzz_$target
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:allocator_may_return_null=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
if [ "$mode" = "--regress" ]; then
  files=("$seeds/$target"/*)
  [ -d "$regress" ] && files+=("$regress"/*)
  echo "fuzz.sh: $target: ${#files[@]} seed and regression inputs"
  exec "$bin" -rss_limit_mb=2048 -timeout=20 "${files[@]}"
fi
dirs=("$corpus" "$seeds/$target")
[ -d "$regress" ] && dirs+=("$regress")
# libFuzzer's -timeout is wall time: a campaign that the scheduler starves (SCHED_IDLE beside a busy
# machine, a SIGSTOP) reports a false "timeout". FUZZ_TIMEOUT raises it for such runs.
timeout=${FUZZ_TIMEOUT:-20}
# the suite's short runs log apart, so that a campaign running beside the suite keeps its log
log=build-fuzz/$target.log
[ "$mode" -ge 60 ] || log=build-fuzz/$target.smoke.log
echo "fuzz.sh: $bin -max_total_time=$mode -timeout=$timeout ${dirs[*]}"
set +e
"$bin" -max_total_time="$mode" -runs="$runs" -max_len=8192 -rss_limit_mb=2048 -timeout="$timeout" -print_final_stats=1 \
  -artifact_prefix="$crashes/" "${dirs[@]}" 2>"$log"
rc=$?
set -e
grep -a -E "^stat::|^#[0-9]+ +DONE|ERROR|SUMMARY" "$log" | tail -12 || true
execs=$(grep -a -E "^stat::number_of_executed_units" "$log" | awk '{print $2}')
echo "fuzz.sh: $target: ${execs:-?} executions in $mode s, rc $rc, corpus $(ls "$corpus" | wc -l) inputs"
[ $rc -eq 0 ] || { echo "fuzz.sh: $target: crash; input in $crashes/, log $log" >&2; tail -40 "$log" >&2; }
exit $rc
