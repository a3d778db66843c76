// helimap-ground's page in a real browser: Debian's Chromium, headless,
// driven over the DevTools protocol (puppeteer-core). The page connects, the
// version it shows reaches the merger's shared version, and a top-down
// screenshot (the test sets the camera: north up, centre 0,0, 160 m top to
// bottom, heights 2..100 m so the ground is not drawn) has occupied-cell
// colour where the world's buildings stand and none in the courtyard. It also
// measures the time from a change on a vehicle to the frame that drew it.
//
// usage: node browser_test.js URL MAPCTL WORLD.yaml CHROMIUM OUT_DIR
'use strict';
const puppeteer = require('puppeteer-core');
const fs = require('fs');
const path = require('path');
const { execFileSync } = require('child_process');

const [url, mapctl, worldFile, chromium, outDir] = process.argv.slice(2);
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
function fail(msg) { console.error(`FAIL: ${msg}`); process.exit(1); }
function check(cond, msg) { if (!cond) fail(msg); console.log(`ok: ${msg}`); }
const W = 960, H = 800, SPAN = 160;  // the camera the page is told to use
const BG = [16, 20, 28];             // the page's background

// the world's buildings: "- {name: x, center: [n, e], size: [len, width, h], yaw_deg: d, ...}"
function buildings(file) {
  const out = [];
  for (const line of fs.readFileSync(file, 'utf8').split('\n')) {
    const m = line.match(/name:\s*([\w-]+).*center:\s*\[([-\d.]+),\s*([-\d.]+)\].*size:\s*\[([-\d.]+),\s*([-\d.]+),\s*([-\d.]+)\].*yaw_deg:\s*([-\d.]+)/);
    if (m) out.push({ name: m[1], n: +m[2], e: +m[3], len: +m[4], wid: +m[5], h: +m[6], yaw: (+m[7] * Math.PI) / 180 });
  }
  return out;
}
// distance from (n, e) to a building's footprint (0 inside)
function distTo(b, n, e) {
  const dn = n - b.n, de = e - b.e;
  const u = dn * Math.cos(b.yaw) + de * Math.sin(b.yaw), v = -dn * Math.sin(b.yaw) + de * Math.cos(b.yaw);
  const du = Math.max(0, Math.abs(u) - b.len / 2), dv = Math.max(0, Math.abs(v) - b.wid / 2);
  return Math.hypot(du, dv);
}
const toPixel = (n, e) => [Math.round(W / 2 + (e * H) / SPAN), Math.round(H / 2 - (n * H) / SPAN)];
const toWorld = (px, py) => [((H / 2 - py) * SPAN) / H, ((px - W / 2) * SPAN) / H];

function mergerVersion() {
  try {
    return JSON.parse(execFileSync(mapctl, ['at', '0', '0', '-50', '--live', '--json', '--timeout-ms', '3000'], { encoding: 'utf8' })).map_version;
  } catch (e) {
    try { return JSON.parse(e.stdout).map_version; } catch (_) { return undefined; }
  }
}
function pct(a, q) {
  if (!a.length) return NaN;
  const s = [...a].sort((x, y) => x - y);
  return s[Math.min(s.length - 1, Math.floor(q * s.length))];
}

(async () => {
  const world = buildings(worldFile);
  check(world.length >= 5, `read ${world.length} buildings from ${path.basename(worldFile)}`);
  const browser = await puppeteer.launch({
    executablePath: chromium,
    headless: true,
    args: ['--no-sandbox', '--use-angle=swiftshader', '--enable-unsafe-swiftshader', '--disable-gpu-sandbox', '--no-first-run'],
  });
  try {
    const page = await browser.newPage();
    await page.setViewport({ width: W, height: H });
    const errors = [];
    page.on('pageerror', (e) => errors.push(e.message));
    page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
    await page.goto(`${url}?view=top&center=0,0&span=${SPAN}&hmin=2&hmax=100&panel=0&vehicles=0`);
    await page.waitForFunction(() => window.helimap && window.helimap.connected, { timeout: 20000 });
    check(true, 'the page connected over the Foxglove WebSocket protocol');

    // the version the page shows reaches the merger's, once the map stands still
    const t0 = Date.now();
    let same = false, shown = 0, merger = 0;
    while (Date.now() - t0 < 240000) {
      await sleep(1000);
      shown = await page.evaluate(() => Number(document.getElementById('map-version').dataset.version || 0));
      merger = mergerVersion();
      const flown = await page.evaluate(() => {
        const s = window.helimap.status;
        return !!s && s.vehicles.length >= 2 && s.vehicles.every((v) => v.has_pose && v.pose_age_s > 2);
      });
      if (flown && merger && shown === merger) {
        await sleep(1500);  // the version held: not a passing coincidence
        const again = mergerVersion();
        const shownAgain = await page.evaluate(() => Number(document.getElementById('map-version').dataset.version || 0));
        if (again === merger && shownAgain === merger) { same = true; break; }
      }
    }
    check(same, `the version the page shows (${shown}) reached the merger's shared version (${merger})`);
    await sleep(600);  // a frame or two after the last update

    const shot = path.join(outDir, 'ground-top.png');
    await page.screenshot({ path: shot });
    console.log(`screenshot: ${shot}`);
    // the screenshot's pixels (the canvas fills the viewport: panel=0)
    const px = await page.evaluate((w, h) => {
      const c = document.querySelector('#view canvas');
      const t = document.createElement('canvas');
      t.width = w; t.height = h;
      const x = t.getContext('2d');
      x.drawImage(c, 0, 0, w, h);
      return Array.from(x.getImageData(0, 0, w, h).data);
    }, W, H);
    const coloured = (x, y) => {
      const i = 4 * (y * W + x);
      return Math.abs(px[i] - BG[0]) + Math.abs(px[i + 1] - BG[1]) + Math.abs(px[i + 2] - BG[2]) > 60;
    };
    let total = 0, nearBuilding = 0;
    const perBuilding = new Map(world.map((b) => [b.name, 0]));
    for (let y = 0; y < H; ++y)
      for (let x = 0; x < W; ++x) {
        if (!coloured(x, y)) continue;
        ++total;
        const [n, e] = toWorld(x + 0.5, y + 0.5);
        let best = null, bd = 1e9;
        for (const b of world) { const d = distTo(b, n, e); if (d < bd) { bd = d; best = b; } }
        if (bd <= 1.5) { ++nearBuilding; perBuilding.set(best.name, perBuilding.get(best.name) + 1); }
      }
    console.log(`coloured pixels: ${total}, within 1.5 m of a building: ${nearBuilding}; per building ${JSON.stringify([...perBuilding])}`);
    check(total > 400, `the top view draws the map (${total} coloured pixels)`);
    check(nearBuilding / total >= 0.85, `${(100 * nearBuilding / total).toFixed(1)} % of them lie on the buildings (>= 85 %; the rest: isolated spurious cells)`);
    for (const name of ['office_a', 'court_west', 'court_east'])
      check(perBuilding.get(name) >= 40, `${name}'s walls are drawn where it stands (${perBuilding.get(name)} pixels)`);
    // the courtyard: open ground between the wings, >= 2 m from any building
    let inside = 0, lit = 0;
    for (let n = -6; n <= 11; n += 0.5)
      for (let e = 2.5; e <= 13.5; e += 0.5) {
        if (world.some((b) => distTo(b, n, e) < 2)) continue;
        const [x, y] = toPixel(n, e);
        ++inside;
        if (coloured(x, y)) ++lit;
      }
    check(inside > 50 && lit / inside <= 0.03, `the courtyard stays empty (${lit} of ${inside} sampled pixels coloured, <= 3 %)`);

    const lat = await page.evaluate(() => window.helimap.latencies);
    if (lat.length) {
      console.log(`change on a vehicle -> its frame in the browser: n=${lat.length}, p50 ${pct(lat, 0.5).toFixed(0)} ms, p99 ${pct(lat, 0.99).toFixed(0)} ms, max ${Math.max(...lat).toFixed(0)} ms`);
      fs.writeFileSync(path.join(outDir, 'latency.json'), JSON.stringify({ n: lat.length, p50_ms: pct(lat, 0.5), p99_ms: pct(lat, 0.99), max_ms: Math.max(...lat) }));
    }
    check(errors.length === 0, `no errors in the page (${errors.join(' | ') || 'none'})`);
    console.log('PASS');
  } finally {
    await browser.close();
  }
  process.exit(0);
})().catch((e) => fail(e.stack || String(e)));
