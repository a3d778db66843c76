#!/usr/bin/env bash
# The ground station end to end: a two-vehicle mission with helimap-ground
# (tests/data/mission-test-ground.yaml), then the official Foxglove client
# (protocol_test.js) and the page in headless Chromium (browser_test.js)
# against it while the site is up. Runs in a private network namespace (only
# lo) when it can, so nothing leaves the machine.
# usage: ground_test.sh BIN_DIR SOURCE_DIR
set -euo pipefail
bin=$1
src=$2
if [ -z "${HELIMAP_IN_NETNS:-}" ] && [ "$(id -u)" = 0 ] && unshare --net true 2>/dev/null; then
  export HELIMAP_IN_NETNS=1
  exec unshare --net -- sh -c 'ip link set lo up && exec "$0" "$@"' "$0" "$@"
fi
web="$src/tests/web"
if [ ! -d "$web/node_modules/@foxglove/ws-protocol" ] || [ ! -d "$web/node_modules/puppeteer-core" ]; then
  echo "SKIP: npm packages missing: run 'npm ci' in $web (scripts/setup.sh does)"
  exit 77
fi
if ! command -v node >/dev/null; then echo "SKIP: no node"; exit 77; fi
chromium=${HELIMAP_CHROMIUM:-$(command -v chromium || true)}
if [ -z "$chromium" ]; then echo "SKIP: no chromium (apt-get install chromium)"; exit 77; fi

work=$(mktemp -d /tmp/helimap-ground-test.XXXXXX)
export CYCLONEDDS_URI="file://$src/config/dds/loopback.xml"
export PATH="$bin:$PATH"
cd "$src"
# the mission is secured: helimap-mapctl --live (called by the clients below) needs an identity of its PKI
"$bin/helimap-pki" mission "$work/out/pki" observer=reader > /dev/null
export HELIMAP_IDENTITY="$work/out/pki/identities/observer"
"$bin/helimap-launch" tests/data/mission-test-ground.yaml --out "$work/out" > "$work/launch.log" 2>&1 &
launch=$!
cleanup() {
  kill -INT "$launch" 2>/dev/null || true
  wait "$launch" 2>/dev/null || true
  if [ "${keep:-0}" = 1 ]; then echo "kept $work"; else rm -rf "$work"; fi
}
trap cleanup EXIT
for _ in $(seq 1 300); do
  [ -s "$work/out/ground.url" ] && break
  sleep 0.1
done
if [ ! -s "$work/out/ground.url" ]; then
  echo "FAIL: helimap-ground wrote no URL"; tail -40 "$work/launch.log"; keep=1; exit 1
fi
url=$(cat "$work/out/ground.url")
echo "helimap-ground at $url"
# both clients from the start of the flights (the browser measures change -> pixels while they fly)
node "$web/protocol_test.js" "$url" "$bin/helimap-mapctl" > "$work/protocol.log" 2>&1 &
p1=$!
node "$web/browser_test.js" "$url" "$bin/helimap-mapctl" "$src/config/worlds/urban.yaml" "$chromium" "$work" \
  > "$work/browser.log" 2>&1 &
p2=$!
rc=0
wait "$p1" || rc=1
echo "---- Foxglove client (protocol_test.js)"; cat "$work/protocol.log"
wait "$p2" || rc=1
echo "---- Chromium (browser_test.js)"; cat "$work/browser.log"
if [ "$rc" != 0 ]; then
  keep=1
  echo "---- launch log (tail)"; tail -60 "$work/launch.log"
fi
exit "$rc"
