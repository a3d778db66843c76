// A measurement, not a test: watches helimap-ground over the Foxglove
// WebSocket protocol during a mission and records, every second, each
// vehicle's delta payload bytes/s (and its budget) and how many wall cells
// (occupied, above 1 m, within 1 m of a footprint) the ground view shows per
// building. When the site stops (or after --max-s), writes OUT/radio.json and
// draws OUT/radio-bytes.png and OUT/radio-walls.png with headless Chromium.
// Used by scripts/bench_radio.sh (docs/benchmarks.md).
//
// usage: node watch_walls.js URL WORLD.yaml OUT_DIR CHROMIUM [--max-s N]
//        node watch_walls.js --draw WORLD.yaml OUT_DIR CHROMIUM   (the charts again from OUT_DIR/radio.json)
'use strict';
const { FoxgloveClient } = require('@foxglove/ws-protocol');
const WebSocket = require('ws');
const puppeteer = require('puppeteer-core');
const fs = require('fs');
const path = require('path');

const [url, worldFile, outDir, chromium] = process.argv.slice(2);
const maxS = Number((process.argv.join(' ').match(/--max-s (\d+)/) || [])[1] || 900);
const td = new TextDecoder();

function buildings(file) {
  const out = [];
  for (const line of fs.readFileSync(file, 'utf8').split('\n')) {
    const m = line.match(/name:\s*([\w-]+).*center:\s*\[([-\d.]+),\s*([-\d.]+)\].*size:\s*\[([-\d.]+),\s*([-\d.]+),\s*([-\d.]+)\].*yaw_deg:\s*([-\d.]+)/);
    if (m) out.push({ name: m[1], n: +m[2], e: +m[3], len: +m[4], wid: +m[5], yaw: (+m[7] * Math.PI) / 180 });
  }
  return out;
}
function distTo(b, n, e) {
  const dn = n - b.n, de = e - b.e;
  const u = dn * Math.cos(b.yaw) + de * Math.sin(b.yaw), v = -dn * Math.sin(b.yaw) + de * Math.cos(b.yaw);
  return Math.hypot(Math.max(0, Math.abs(u) - b.len / 2), Math.max(0, Math.abs(v) - b.wid / 2));
}

const world = buildings(worldFile);
if (url === '--draw') {
  const r = JSON.parse(fs.readFileSync(path.join(outDir, 'radio.json'), 'utf8'));
  const ids = [...new Set(r.samples.flatMap((s) => Object.keys(s.bytes)))];
  draw(r, ids).then(() => process.exit(0));
  return;
}
const tiles = new Map();
let status = null;
const samples = [];  // { t, bytes: {id: B/s}, budget: {id}, walls: {name: cells}, version }
const t0 = Date.now();
const client = new FoxgloveClient({ ws: new WebSocket(url.replace(/^http/, 'ws'), [FoxgloveClient.SUPPORTED_SUBPROTOCOL]) });
const topics = new Map();
client.on('advertise', (chs) => {
  for (const ch of chs) if (ch.topic === '/helimap/map' || ch.topic === '/helimap/status') topics.set(client.subscribe(ch.id), ch.topic);
});
client.on('message', ({ subscriptionId, data }) => {
  const m = JSON.parse(td.decode(data));
  if (topics.get(subscriptionId) === '/helimap/map') {
    for (const d of m.deletions) tiles.delete(d.id);
    for (const e of m.entities) tiles.set(e.id, e.cubes);
  } else status = m;
});
function walls() {
  const w = Object.fromEntries(world.map((b) => [b.name, 0]));
  for (const cubes of tiles.values())
    for (const c of cubes) {
      if (-c.pose.position.z < 1) continue;  // the ground
      for (const b of world) if (distTo(b, c.pose.position.x, c.pose.position.y) <= 1) { w[b.name]++; break; }
    }
  return w;
}
let closed = false;
client.on('close', () => { closed = true; });
const timer = setInterval(async () => {
  const t = (Date.now() - t0) / 1000;
  if (status) {
    const bytes = {}, budget = {};
    for (const v of status.vehicles) { bytes[v.id] = v.delta_bytes_per_s; budget[v.id] = v.link_budget_bytes_per_s || 0; }
    samples.push({ t, bytes, budget, walls: walls(), version: status.shared.version });
  }
  if (closed || t > maxS) { clearInterval(timer); await finish(); }
}, 1000);

async function finish() {
  const last = samples[samples.length - 1] || { walls: {} };
  // when each building's walls were shown: 90 % of the cells the view held at the end
  const shownAt = {};
  for (const b of world) {
    const final = last.walls[b.name] || 0;
    if (final < 20) { shownAt[b.name] = null; continue; }
    const s = samples.find((x) => x.walls[b.name] >= 0.9 * final);
    shownAt[b.name] = s ? s.t : null;
  }
  const result = { samples, shown_at_s: shownAt, final_walls: last.walls };
  fs.writeFileSync(path.join(outDir, 'radio.json'), JSON.stringify(result, null, 1));
  console.log('walls shown (90 % of their final cells) at, s:', JSON.stringify(shownAt));
  const ids = [...new Set(samples.flatMap((s) => Object.keys(s.bytes)))];
  for (const id of ids) {
    const r = samples.map((s) => s.bytes[id] || 0).filter((x) => x > 0);
    const mean = r.reduce((a, b) => a + b, 0) / Math.max(1, r.length);
    console.log(`vehicle ${id}: payload mean ${mean.toFixed(0)} B/s, max ${Math.max(0, ...r).toFixed(0)} B/s, budget ${samples[samples.length - 1].budget[id]} B/s`);
  }
  await draw(result, ids);
  process.exit(0);
}

async function draw(result, ids) {
  const html = `<html><body style="margin:0;background:#fff"><canvas id="c" width="900" height="420"></canvas><script>
  const R = ${JSON.stringify(result)}, ids = ${JSON.stringify(ids)}, names = ${JSON.stringify(world.map((b) => b.name))};
  function chart(kind) {
    const c = document.getElementById('c'), g = c.getContext('2d');
    g.clearRect(0, 0, c.width, c.height); g.font = '13px sans-serif';
    const L = 70, B = 360, W = 800, H = 320, tmax = Math.max(...R.samples.map((s) => s.t), 1);
    // bytes: 5 s means (a piece lands in one 1 s sample: the raw series is spiky)
    const mean5 = (xs) => xs.map(([t], i) => [t, xs.slice(Math.max(0, i - 4), i + 1).reduce((a, p) => a + p[1], 0) / Math.min(5, i + 1)]);
    const series = kind === 'bytes' ? ids.map((id) => mean5(R.samples.map((s) => [s.t, s.bytes[id] || 0])))
                                    : names.map((n) => R.samples.map((s) => [s.t, s.walls[n] || 0]));
    let ymax = Math.max(1, ...series.flat().map((p) => p[1]));
    if (kind === 'bytes') ymax = Math.max(ymax, ...R.samples.map((s) => Math.max(0, ...Object.values(s.budget))));
    g.strokeStyle = '#000'; g.beginPath(); g.moveTo(L, B - H); g.lineTo(L, B); g.lineTo(L + W, B); g.stroke();
    for (let i = 0; i <= 5; ++i) { const y = B - (H * i) / 5; g.fillText(((ymax * i) / 5).toFixed(0), 8, y + 4); }
    for (let i = 0; i <= 6; ++i) { const x = L + (W * i) / 6; g.fillText(((tmax * i) / 6).toFixed(0) + ' s', x - 10, B + 18); }
    const cols = ['#d04030', '#3070d0', '#30a050', '#c0a020', '#9040c0', '#20a0a0', '#808080', '#e07020', '#4040a0', '#a06040'];
    series.forEach((s, k) => {
      g.strokeStyle = cols[k % cols.length]; g.beginPath();
      s.forEach(([t, y], i) => { const X = L + (W * t) / tmax, Y = B - (H * y) / ymax; i ? g.lineTo(X, Y) : g.moveTo(X, Y); });
      g.stroke(); g.fillStyle = cols[k % cols.length];
      g.fillText(kind === 'bytes' ? 'vehicle ' + ids[k] : names[k], L + W - 110, B - H + 16 * k);
    });
    if (kind === 'bytes') {
      const bud = Math.max(0, ...R.samples.map((s) => Math.max(0, ...Object.values(s.budget))));
      g.setLineDash([6, 4]); g.strokeStyle = '#000'; g.beginPath(); g.moveTo(L, B - (H * bud) / ymax); g.lineTo(L + W, B - (H * bud) / ymax); g.stroke();
      g.setLineDash([]); g.fillStyle = '#000'; g.fillText('budget ' + bud + ' B/s (dashed)', L + 10, B - (H * bud) / ymax - 6);
    }
    g.fillStyle = '#000'; g.font = 'bold 14px sans-serif';
    g.fillText(kind === 'bytes' ? 'delta payload per vehicle, bytes/s, 5 s means (57.6 kbit/s budget; 1500 B/s of it reserved for DDS, 1000 B per piece for headers)' : 'wall cells the ground view shows, per building', L, 20);
  }
  window.chart = chart;
  </script></body></html>`;
  const file = path.resolve(outDir, 'radio-chart.html');
  fs.writeFileSync(file, html);
  const b = await puppeteer.launch({ executablePath: chromium, headless: true, args: ['--no-sandbox'] });
  const p = await b.newPage();
  await p.setViewport({ width: 900, height: 420 });
  await p.goto('file://' + file);
  for (const k of ['bytes', 'walls']) {
    await p.evaluate((x) => window.chart(x), k);
    await (await p.$('#c')).screenshot({ path: path.resolve(outDir, `radio-${k}.png`) });
  }
  await b.close();
}
