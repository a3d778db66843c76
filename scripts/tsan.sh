#!/usr/bin/env bash
# The multi-threaded parts of helimap under ThreadSanitizer (docs/reliability.md, "Sanitizers"):
# builds the `tsan` preset (-O1) into build-tsan/ and runs the tests whose processes use threads
# of their own — the background file writer, the Foxglove server's sender, the scanner driver's
# simulated laser and device watcher, the executor's post() from another thread, the stepped
# mission clock's follower, the container — and a two-vehicle mission. Every process writes its
# reports to $OUT/tsan.<pid>; the script fails when any report is there. Reports inside Debian's
# Cyclone DDS, which is not built with TSan, are suppressed (scripts/tsan.supp says why).
#   bash scripts/tsan.sh            # build and run (about 40 min on 2 cores, most of it the build)
#   bash scripts/tsan.sh --run      # run only (build-tsan/ already built)
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
OUT=${OUT:-/tmp/helimap-tsan}
if [[ "${1:-}" != "--run" ]]; then
  bash scripts/setup.sh >/dev/null
  cmake --preset tsan >/dev/null
  cmake --build build-tsan --target helimap_journal_tests helimap_web_tests helimap-scanner-driver \
    helimap-nav-source helimap-local-mapper helimap-global-mapper helimap-map-merger helimap-container \
    helimap-launch helimap-ground helimap-pki helimap-test-probe helimap-map-replica helimap-mapctl \
    helimap_integration_tests
fi
rm -rf "$OUT"
mkdir -p "$OUT"
export TSAN_OPTIONS="log_path=$OUT/tsan halt_on_error=0 second_deadlock_stack=1 suppressions=$ROOT/scripts/tsan.supp"
export CYCLONEDDS_URI=file://$ROOT/config/dds/loopback.xml
export HELIMAP_DOMAIN=${HELIMAP_DOMAIN:-$((40 + RANDOM % 100))}
failed=0
run() {
  echo "== $*"
  if ! timeout 900 "$@" > "$OUT/last.log" 2>&1; then
    failed=$((failed + 1))
    tail -20 "$OUT/last.log"
  else
    tail -1 "$OUT/last.log"
  fi
}
run build-tsan/bin/helimap_journal_tests
run build-tsan/bin/helimap_web_tests
for t in "every topic type crosses*" "liveliness loss*" "the simulated laser feeds a pty*" \
  "a stalled nav source*" "scanner_driver publishes a batch*" "scanner_driver with the simulated laser on 8-sample*" \
  "scanner_driver reads a serial device*" "executor: post()*" "container: components are*" \
  "three vehicles contend for the lock*" "a stepped mission*" "a process started by hand*" "two vehicles end to end*"; do
  run build-tsan/bin/helimap_integration_tests "$t"
done
reports=$(cat "$OUT"/tsan.* 2>/dev/null | grep -c "WARNING: ThreadSanitizer" || true)
echo "tsan: $reports report(s) in $OUT/tsan.*; $failed test run(s) failed"
[[ "$reports" == 0 && "$failed" == 0 ]]
