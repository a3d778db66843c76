// helimap-ground over the Foxglove WebSocket protocol, with the official
// client (@foxglove/ws-protocol, from the npm registry): it connects, lists
// the channels, subscribes and decodes; once the flights are over and the
// shared map stands still, what it decoded must equal the merger's map at the
// same version (asked over DDS with helimap-mapctl --live). Then hostile
// messages (each answered with a status, the connection kept) and a
// reconnect (a full state again).
//
// usage: node protocol_test.js URL MAPCTL [--timeout-s N]
'use strict';
const { FoxgloveClient } = require('@foxglove/ws-protocol');
const WebSocket = require('ws');
const { execFileSync } = require('child_process');

const [url, mapctl] = process.argv.slice(2);
const timeoutS = Number((process.argv.join(' ').match(/--timeout-s (\d+)/) || [])[1] || 240);
const wsUrl = url.replace(/^http/, 'ws');
const td = new TextDecoder();
const started = Date.now();
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
function fail(msg) { console.error(`FAIL: ${msg}`); process.exit(1); }
function check(cond, msg) { if (!cond) fail(msg); console.log(`ok: ${msg}`); }

function connect() {
  const st = { channels: new Map(), topics: new Map(), tiles: new Map(), status: null, statuses: [], changes: 0, map: 0, tf: null, info: null };
  const ws = new WebSocket(wsUrl, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
  const client = new FoxgloveClient({ ws });
  st.ws = ws;
  st.client = client;
  client.on('serverInfo', (i) => { st.info = i; });
  client.on('status', (s) => { st.statuses.push(s); });
  client.on('advertise', (chs) => {
    for (const ch of chs) {
      st.channels.set(ch.id, ch);
      const sub = client.subscribe(ch.id);
      st.topics.set(sub, ch.topic);
    }
  });
  client.on('message', ({ subscriptionId, data }) => {
    const topic = st.topics.get(subscriptionId);
    const m = JSON.parse(td.decode(data));
    if (topic === '/helimap/map') {
      st.map++;
      for (const d of m.deletions) st.tiles.delete(d.id);
      for (const e of m.entities) st.tiles.set(e.id, e.cubes);
    } else if (topic === '/helimap/status') st.status = m;
    else if (topic === '/helimap/changes') st.changes++;
    else if (topic === '/tf') st.tf = m;
  });
  return st;
}
function cubesOf(st) {
  const all = [];
  for (const cubes of st.tiles.values()) all.push(...cubes);
  return all;
}
function mapctlJson(args) {
  try {
    return JSON.parse(execFileSync(mapctl, [...args, '--live', '--json', '--timeout-ms', '5000'], { encoding: 'utf8' }));
  } catch (e) {
    // exit 1 with a JSON error (no answer, not found): the answer is still on stdout
    if (e.stdout) try { return JSON.parse(e.stdout); } catch (_) { /* fall through */ }
    fail(`helimap-mapctl ${args.join(' ')}: ${e.message}`);
  }
}

(async () => {
  const a = connect();
  while (!a.status && Date.now() - started < 30000) await sleep(100);
  check(a.info && a.info.name === 'helimap-ground', `serverInfo from helimap-ground (session ${a.info && a.info.sessionId})`);
  const byTopic = new Map([...a.channels.values()].map((c) => [c.topic, c]));
  for (const [topic, schema] of [['/helimap/map', 'foxglove.SceneUpdate'], ['/helimap/vehicles', 'foxglove.SceneUpdate'],
    ['/helimap/status', 'helimap.GroundStatus'], ['/helimap/changes', 'helimap.MapChangeEvent'], ['/tf', 'foxglove.FrameTransform']])
    check(byTopic.has(topic) && byTopic.get(topic).schemaName === schema && byTopic.get(topic).encoding === 'json',
      `channel ${topic} advertised as ${schema} (json)`);
  check(a.tf && a.tf.parent_frame_id === 'enu' && a.tf.child_frame_id === 'ned', 'the frame transform enu -> ned was sent on subscribe');

  // the flights end (poses stop) and the shared map stands still for 4 s
  let lastVersion = -1, stillSince = Date.now(), sawVehicles = false;
  for (;;) {
    if ((Date.now() - started) / 1000 > timeoutS) fail(`the shared map did not settle within ${timeoutS} s`);
    await sleep(250);
    const s = a.status;
    if (!s || !s.shared.ready) continue;
    if (s.shared.version !== lastVersion) { lastVersion = s.shared.version; stillSince = Date.now(); }
    sawVehicles = sawVehicles || s.vehicles.some((v) => v.has_pose);
    const flown = s.vehicles.length >= 2 && s.vehicles.every((v) => v.has_pose && v.pose_age_s > 2);
    if (flown && Date.now() - stillSince > 4000) break;
  }
  check(sawVehicles, `the vehicles' poses arrived (${a.status.vehicles.map((v) => `heli ${v.id}`).join(', ')})`);
  console.log(`settled after ${((Date.now() - started) / 1000).toFixed(1)} s at version ${lastVersion}, ${a.map} map updates`);

  // what it decoded equals the merger's map at the same version
  let cmp = null;
  for (let attempt = 0; attempt < 5 && !cmp; ++attempt) {
    const v0 = a.status.shared.version;
    const west = mapctlJson(['box', '-91.44', '-91.44', '-26', '-0.001', '91.44', '2']);
    const east = mapctlJson(['box', '0.001', '-91.44', '-26', '91.44', '91.44', '2']);
    if (west.error || east.error) fail(`mapctl box --live: ${west.error_text || east.error_text}`);
    if (west.map_version === v0 && east.map_version === v0 && a.status.shared.version === v0) cmp = { v0, west, east };
    else await sleep(1000);
  }
  if (!cmp) fail('the merger and the ground station never showed the same version');
  const cubes = cubesOf(a);
  const volume = cubes.reduce((s, c) => s + c.size.x * c.size.y * c.size.z, 0);
  const mOcc = cmp.west.occupied + cmp.east.occupied;
  const mVol = cmp.west.occupied_volume_m3 + cmp.east.occupied_volume_m3;
  console.log(`version ${cmp.v0}: decoded ${cubes.length} occupied cells (${volume.toFixed(2)} m^3), merger ${mOcc} (${mVol.toFixed(2)} m^3)`);
  check(cubes.length > 100, `the map shows the flights' walls (${cubes.length} occupied cells)`);
  // the replica holds the merger's map as a function (Set semantics), not always with the same leaf
  // boundaries (a conglomerated parent arrives as one box over two leaves): compare occupied space
  check(Math.abs(volume - mVol) <= 1e-3 * mVol, 'the decoded cells cover the merger\'s occupied volume (within 0.1 %: sizes travel to 0.1 mm)');
  // the count is only a sanity bound: deltas now reach the replica as they are applied (every 50 ms), so it
  // holds some leaves split where the merger later conglomerated them (the volume above is the exact check)
  check(Math.abs(cubes.length - mOcc) <= 0.1 * mOcc, `about as many cells as the merger's occupied leaves (${cubes.length} / ${mOcc}, within 10 %)`);
  check(cubes.length === a.status.shared.occupied_cubes, 'the status counts the cells the channel carried');
  // a sample of the decoded cells, each asked of the merger: occupied, inside one of its leaves
  const step = Math.max(1, Math.floor(cubes.length / 12));
  let same = 0, asked = 0;
  for (let i = 0; i < cubes.length; i += step) {
    const c = cubes[i];
    const r = mapctlJson(['at', String(c.pose.position.x), String(c.pose.position.y), String(c.pose.position.z)]);
    ++asked;
    const lo = r.leaf[0], hi = r.leaf[1], p = c.pose.position, h = c.size;
    const inside = [['x', 0], ['y', 1], ['z', 2]].every(([k, j]) => p[k] - h[k] / 2 >= lo[j] - 1e-3 && p[k] + h[k] / 2 <= hi[j] + 1e-3);
    if (r.value > 0 && inside) ++same;
    else console.log(`  cell at ${JSON.stringify(p)}: merger says ${JSON.stringify(r)}`);
  }
  check(same === asked, `${asked} sampled cells are occupied in the merger's map, each inside one of its leaves`);

  // hostile messages: each answered with a status naming it; the connection stays
  const nStatus = a.statuses.length, nMap = a.map;
  a.ws.send('this is not json');
  a.ws.send(JSON.stringify({ op: 'subscribe', subscriptions: [{ id: 9, channelId: 999 }] }));
  a.ws.send(JSON.stringify({ op: 'getParameters', parameterNames: [] }));
  a.ws.send(Buffer.from([1, 2, 3, 4]));
  a.ws.send('x'.repeat(100000));
  await sleep(1500);
  const said = a.statuses.slice(nStatus).map((s) => s.message);
  console.log(`statuses: ${JSON.stringify(said)}`);
  check(said.some((m) => /malformed.*not JSON/.test(m)), 'not-JSON is answered "malformed message: not JSON"');
  check(said.some((m) => /no channel 999/.test(m)), 'a subscription to an unknown channel is refused by name');
  check(said.some((m) => /does not support "getParameters"/.test(m)), 'an unsupported op is named');
  check(said.some((m) => /Client Message Data/.test(m)), 'a binary client frame is named');
  check(said.some((m) => /100000 bytes/.test(m)), 'an oversized text frame is refused with its size');
  const before = a.status.stamp_ns;
  await sleep(1000);
  check(a.ws.readyState === WebSocket.OPEN && a.status.stamp_ns > before, 'the connection still streams after them');

  // a new connection starts from a full state: the same cells at once
  a.ws.close();
  const b = connect();
  const t0 = Date.now();
  while ((!b.status || cubesOf(b).length < cubes.length) && Date.now() - t0 < 15000) await sleep(100);
  check(cubesOf(b).length === cubes.length, `a reconnecting client gets the whole map again (${cubesOf(b).length} cells in ${Date.now() - t0} ms)`);
  b.ws.close();
  console.log('PASS');
  process.exit(0);
})().catch((e) => fail(e.stack || String(e)));
