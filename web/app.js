// helimap-ground's page: a Foxglove WebSocket protocol client (subprotocol
// foxglove.websocket.v1) drawing the channels with three.js (Debian's r111).
//
//   /helimap/map       foxglove.SceneUpdate: map tiles of occupied cubes (NED)
//   /helimap/vehicles  foxglove.SceneUpdate: arrows, trails, routes, windows
//   /helimap/status    helimap.GroundStatus: the side panel
//   /helimap/changes   helimap.MapChangeEvent: highlighted as they arrive
//   /helimap/free      foxglove.SceneUpdate: free space, coarse (shown on request)
//
// URL parameters: view=3d|top, center=N,E (m), span=S (m shown top to bottom
// in the top view), hmin, hmax (height slice, m above ground), panel=0,
// vehicles=0 (the map alone), free=1 (free space shown), ws=URL.
// window.helimap exposes what the page holds (the tests read it).
'use strict';
(function () {
  const params = new URLSearchParams(location.search);
  const num = (k, d) => (params.has(k) && isFinite(parseFloat(params.get(k))) ? parseFloat(params.get(k)) : d);
  const pair = (k, d) => {
    const v = (params.get(k) || '').split(',').map(parseFloat);
    return v.length === 2 && v.every(isFinite) ? v : d;
  };
  if (params.get('panel') === '0') document.body.classList.add('nopanel');

  const state = {
    connected: false, connections: 0, version: 0, tiles: 0, cubes: 0, statusAt: 0, mapUpdates: 0,
    view: params.get('view') === 'top' ? 'top' : '3d', center: pair('center', [0, 0]), span: num('span', 160),
    hmin: num('hmin', -5), hmax: num('hmax', 100), groundDown: 0, lastMapUpdateAt: 0, frames: 0,
    latencies: [],  // ms from the oldest vehicle change in a map update to the frame that drew it
    pendingSource: 0, fitted: params.has('center'),
  };
  window.helimap = state;
  document.getElementById('hmin').value = state.hmin;
  document.getElementById('hmax').value = state.hmax;

  // ---- three.js scene: everything in NED under a z-up root ----
  const viewEl = document.getElementById('view');
  const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(1);
  viewEl.appendChild(renderer.domElement);
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0x10141c);
  scene.add(new THREE.AmbientLight(0xffffff, 0.55));
  const sun = new THREE.DirectionalLight(0xffffff, 0.6);
  sun.position.set(0.4, -0.6, 1.0);
  scene.add(sun);
  const ned = new THREE.Group();  // x_enu = y_ned, y_enu = x_ned, z_enu = -z_ned
  ned.quaternion.set(Math.SQRT1_2, Math.SQRT1_2, 0, 0);
  scene.add(ned);
  const mapGroup = new THREE.Group(), vehGroup = new THREE.Group(), changeGroup = new THREE.Group();
  const freeGroup = new THREE.Group();
  ned.add(mapGroup, vehGroup, changeGroup, freeGroup);
  freeGroup.visible = params.get('free') === '1';
  vehGroup.visible = params.get('vehicles') !== '0';

  const persp = new THREE.PerspectiveCamera(50, 1, 0.5, 5000);
  persp.up.set(0, 0, 1);
  persp.position.set(state.center[1] - 90, state.center[0] - 120, 110);
  const ortho = new THREE.OrthographicCamera(-1, 1, 1, -1, 0.1, 5000);
  const controls = new THREE.OrbitControls(persp, renderer.domElement);
  controls.target.set(state.center[1], state.center[0], 0);
  controls.update();

  function resize() {
    const w = viewEl.clientWidth, h = viewEl.clientHeight;
    renderer.setSize(w, h);
    persp.aspect = w / h;
    persp.updateProjectionMatrix();
    const half = state.span / 2, aspect = w / h;
    ortho.left = -half * aspect; ortho.right = half * aspect; ortho.top = half; ortho.bottom = -half;
    ortho.position.set(state.center[1], state.center[0], 1000);
    ortho.up.set(0, 1, 0);
    ortho.lookAt(state.center[1], state.center[0], 0);
    ortho.updateProjectionMatrix();
    state.canvas = { width: w, height: h };
    drawScale();
  }
  window.addEventListener('resize', resize);

  // ---- map tiles: one InstancedMesh per SceneEntity ----
  const unitBox = new THREE.BoxBufferGeometry(1, 1, 1);
  const tiles = new Map();  // id -> { cubes, mesh }
  function heightOf(c) { return state.groundDown - c.pose.position.z; }
  function buildTile(id) {
    const t = tiles.get(id);
    if (t.mesh) { mapGroup.remove(t.mesh); t.mesh.geometry.dispose(); t.mesh.material.dispose(); t.mesh = null; }
    const shown = t.cubes.filter((c) => { const h = heightOf(c); return h >= state.hmin && h <= state.hmax; });
    if (!shown.length) return;
    const geo = new THREE.InstancedBufferGeometry().copy(unitBox);
    const colours = new Float32Array(shown.length * 3);
    shown.forEach((c, i) => { colours[3 * i] = c.color.r; colours[3 * i + 1] = c.color.g; colours[3 * i + 2] = c.color.b; });
    geo.setAttribute('color', new THREE.InstancedBufferAttribute(colours, 3));
    const mat = new THREE.MeshLambertMaterial({ vertexColors: THREE.VertexColors });
    const mesh = new THREE.InstancedMesh(geo, mat, shown.length);
    const m = new THREE.Matrix4(), q = new THREE.Quaternion(), p = new THREE.Vector3(), s = new THREE.Vector3();
    shown.forEach((c, i) => {
      p.set(c.pose.position.x, c.pose.position.y, c.pose.position.z);
      s.set(c.size.x, c.size.y, c.size.z);
      m.compose(p, q, s);
      mesh.setMatrixAt(i, m);
    });
    mesh.instanceMatrix.needsUpdate = true;
    t.mesh = mesh;
    mapGroup.add(mesh);
  }
  function countCubes() {
    let n = 0;
    tiles.forEach((t) => { n += t.cubes.length; });
    state.tiles = tiles.size;
    state.cubes = n;
    document.getElementById('map-cubes').textContent = n.toLocaleString();
  }
  function onMap(u) {
    for (const d of u.deletions || []) {
      const t = tiles.get(d.id);
      if (t) { t.cubes = []; buildTile(d.id); tiles.delete(d.id); }
    }
    for (const e of u.entities || []) {
      for (const kv of e.metadata || [])
        if (kv.key === 'source_unix_ns') {
          const ms = Number(kv.value) / 1e6;
          if (!state.pendingSource || ms < state.pendingSource) state.pendingSource = ms;
        }
      if (!tiles.has(e.id)) tiles.set(e.id, { cubes: [], mesh: null });
      tiles.get(e.id).cubes = e.cubes || [];
      buildTile(e.id);
    }
    state.mapUpdates++;
    state.lastMapUpdateAt = performance.now();
    countCubes();
    if (!state.fitted && state.cubes > 0) fitCamera();
  }
  // the 3D camera onto what the map holds (once, when no center= was given)
  function fitCamera() {
    const box = new THREE.Box3();  // in the z-up frame: (east, north, up)
    tiles.forEach((t) => t.cubes.forEach((c) =>
      box.expandByPoint(new THREE.Vector3(c.pose.position.y, c.pose.position.x, -c.pose.position.z))));
    if (box.isEmpty()) return;
    state.fitted = true;
    const c = box.getCenter(new THREE.Vector3()), size = box.getSize(new THREE.Vector3()).length();
    controls.target.copy(c);
    persp.position.set(c.x - 0.45 * size, c.y - 0.6 * size, c.z + 0.55 * size);
    controls.update();
  }
  function rebuildAll() { tiles.forEach((t, id) => buildTile(id)); }

  // ---- free space: coarse translucent cubes, one mesh per tile ----
  const freeTiles = new Map();
  function onFree(u) {
    const drop = (id) => {
      const m = freeTiles.get(id);
      if (m) { freeGroup.remove(m); m.material.dispose(); freeTiles.delete(id); }
    };
    for (const d of u.deletions || []) drop(d.id);
    for (const e of u.entities || []) {
      drop(e.id);
      const cubes = e.cubes || [];
      if (!cubes.length) continue;
      const mesh = new THREE.InstancedMesh(unitBox, new THREE.MeshBasicMaterial({ color: 0x8cc0f0, transparent: true,
        opacity: 0.08, depthWrite: false }), cubes.length);
      const m = new THREE.Matrix4(), q = new THREE.Quaternion(), p = new THREE.Vector3(), s = new THREE.Vector3();
      cubes.forEach((c, i) => {
        p.set(c.pose.position.x, c.pose.position.y, c.pose.position.z);
        s.set(c.size.x * 0.96, c.size.y * 0.96, c.size.z * 0.96);
        mesh.setMatrixAt(i, m.compose(p, q, s));
      });
      mesh.instanceMatrix.needsUpdate = true;
      freeTiles.set(e.id, mesh);
      freeGroup.add(mesh);
    }
  }

  // ---- vehicles: arrows, lines and labels of their SceneEntities ----
  const vehicles = new Map();  // entity id -> Group
  function colourOf(c) { return new THREE.Color(c.r, c.g, c.b); }
  function onVehicles(u) {
    for (const e of u.entities || []) {
      let g = vehicles.get(e.id);
      if (g) { vehGroup.remove(g); g.traverse((o) => { if (o.geometry) o.geometry.dispose(); }); }
      g = new THREE.Group();
      for (const l of e.lines || []) {
        const pts = l.points.map((p) => new THREE.Vector3(p.x, p.y, p.z));
        if (pts.length < 2) continue;
        const geo = new THREE.BufferGeometry().setFromPoints(pts);
        const mat = new THREE.LineBasicMaterial({ color: colourOf(l.color), transparent: l.color.a < 1, opacity: l.color.a });
        g.add(l.type === 2 ? new THREE.LineSegments(geo, mat) : new THREE.Line(geo, mat));
      }
      for (const a of e.arrows || []) {
        const dir = new THREE.Vector3(1, 0, 0).applyQuaternion(
          new THREE.Quaternion(a.pose.orientation.x, a.pose.orientation.y, a.pose.orientation.z, a.pose.orientation.w));
        const origin = new THREE.Vector3(a.pose.position.x, a.pose.position.y, a.pose.position.z);
        const arrow = new THREE.ArrowHelper(dir, origin, a.shaft_length + a.head_length, colourOf(a.color).getHex(),
          a.head_length, a.head_diameter);
        g.add(arrow);
        const body = new THREE.Mesh(new THREE.SphereBufferGeometry(1.2, 12, 8), new THREE.MeshBasicMaterial({ color: colourOf(a.color) }));
        body.position.copy(origin);
        g.add(body);
      }
      vehicles.set(e.id, g);
      vehGroup.add(g);
    }
  }

  // ---- change events: a box that fades ----
  const flashes = [];
  function onChange(c) {
    const size = [c.hi[0] - c.lo[0], c.hi[1] - c.lo[1], c.hi[2] - c.lo[2]];
    const mesh = new THREE.Mesh(new THREE.BoxBufferGeometry(size[0] * 1.6, size[1] * 1.6, size[2] * 1.6),
      new THREE.MeshBasicMaterial({ color: c.kind === 'new' ? 0xffa030 : 0x40a0ff, transparent: true, opacity: 0.9 }));
    mesh.position.set((c.lo[0] + c.hi[0]) / 2, (c.lo[1] + c.hi[1]) / 2, (c.lo[2] + c.hi[2]) / 2);
    changeGroup.add(mesh);
    flashes.push({ mesh, born: performance.now() });
    const li = document.createElement('li');
    li.className = c.kind;
    li.textContent = `heli ${c.vehicle_id} ${c.kind} at N ${mesh.position.x.toFixed(1)} E ${mesh.position.y.toFixed(1)} D ${mesh.position.z.toFixed(1)}`;
    const ul = document.getElementById('changes');
    ul.insertBefore(li, ul.firstChild);
    while (ul.children.length > 30) ul.removeChild(ul.lastChild);
  }
  function fadeFlashes(now) {
    for (let i = flashes.length - 1; i >= 0; --i) {
      const f = flashes[i], age = (now - f.born) / 1000;
      if (age > 8) { changeGroup.remove(f.mesh); f.mesh.geometry.dispose(); flashes.splice(i, 1); continue; }
      f.mesh.material.opacity = 0.9 * (1 - age / 8);
    }
  }

  // ---- status panel ----
  const fmtBytes = (b) => (b > 1 << 20 ? (b / (1 << 20)).toFixed(1) + ' MiB' : (b / 1024).toFixed(0) + ' KiB');
  const levelClass = (l) => (l === 0 ? 'ok' : l === 1 ? 'warn' : 'bad');
  function onStatus(s) {
    state.statusAt = performance.now();
    state.version = s.shared.version;
    if (s.legend.ground_down_m !== undefined && s.legend.ground_down_m !== state.groundDown) {
      state.groundDown = s.legend.ground_down_m;
      rebuildAll();
    }
    state.status = s;
    const v = document.getElementById('map-version');
    v.textContent = s.shared.ready ? `${s.shared.epoch}:${s.shared.tree_version}` : 'waiting for a snapshot';
    v.dataset.version = String(s.shared.version);
    document.getElementById('map-leaves').textContent = s.shared.leaves.toLocaleString();
    document.getElementById('map-memory').textContent = fmtBytes(s.shared.memory_bytes);
    document.getElementById('lock-holder').textContent = s.lock.holder ? `heli ${s.lock.holder}` : 'free';
    const site = document.getElementById('site-diag');
    site.textContent = s.site.diag_level === 0 ? 'ok' : s.site.diag_message;
    site.className = levelClass(s.site.diag_level);
    const tb = document.querySelector('#vehicles tbody');
    tb.innerHTML = '';
    for (const x of s.vehicles) {
      const tr = document.createElement('tr');
      const cells = [x.id, Math.round(x.samples_per_s), x.map_leaves.toLocaleString(), Math.round(x.delta_bytes_per_s),
        x.delta_age_s < 0 ? '—' : x.delta_age_s.toFixed(1) + ' s', x.lock, x.diag_level === 0 ? 'ok' : x.diag_message];
      cells.forEach((c, i) => {
        const td = document.createElement('td');
        td.textContent = c;
        if (i === 6) { td.className = levelClass(x.diag_level); td.title = x.diag_message; }
        tr.appendChild(td);
      });
      tb.appendChild(tr);
    }
    const lg = s.legend;
    document.querySelector('#legend .ramp').style.background =
      `linear-gradient(to right, ${lg.stops.map((c) => `rgb(${c[0]},${c[1]},${c[2]})`).join(',')})`;
    document.getElementById('leg-lo').textContent = `${lg.height_min_m} m`;
    document.getElementById('leg-hi').textContent = `${lg.height_max_m} m`;
  }

  // ---- the Foxglove WebSocket protocol ----
  const wsUrl = params.get('ws') || `ws://${location.host}/`;
  const handlers = { '/helimap/map': onMap, '/helimap/vehicles': onVehicles, '/helimap/status': onStatus,
    '/helimap/changes': onChange, '/helimap/free': onFree };
  let ws = null, retryMs = 250;
  const subs = new Map();  // subscription id -> topic
  function setConn(ok, text) {
    state.connected = ok;
    const el = document.getElementById('conn');
    el.textContent = text;
    el.className = ok ? 'ok' : 'bad';
  }
  function clearState() {
    tiles.forEach((t, id) => { t.cubes = []; buildTile(id); });
    tiles.clear();
    onFree({ deletions: [...freeTiles.keys()].map((id) => ({ id })) });
    vehicles.forEach((g) => vehGroup.remove(g));
    vehicles.clear();
    flashes.forEach((f) => changeGroup.remove(f.mesh));
    flashes.length = 0;
    countCubes();
  }
  function connect() {
    ws = new WebSocket(wsUrl, ['foxglove.websocket.v1']);
    ws.binaryType = 'arraybuffer';
    const decoder = new TextDecoder();
    ws.onopen = () => { retryMs = 250; state.connections++; setConn(true, 'live'); };
    ws.onclose = () => {
      setConn(false, `reconnecting in ${(retryMs / 1000).toFixed(1)} s…`);
      subs.clear();
      setTimeout(connect, retryMs);
      retryMs = Math.min(5000, retryMs * 2);
    };
    ws.onmessage = (ev) => {
      if (typeof ev.data === 'string') {
        const m = JSON.parse(ev.data);
        if (m.op === 'serverInfo') {
          clearState();  // a (re)connection: the subscriptions start from full states
        } else if (m.op === 'advertise') {
          const list = [];
          for (const ch of m.channels)
            if (handlers[ch.topic]) { const id = ch.id; subs.set(id, ch.topic); list.push({ id, channelId: ch.id }); }
          if (list.length) ws.send(JSON.stringify({ op: 'subscribe', subscriptions: list }));
        } else if (m.op === 'status' && m.level > 0) {
          console.warn('helimap-ground:', m.message);
        }
        return;
      }
      const dv = new DataView(ev.data);
      if (dv.getUint8(0) !== 1) return;
      const topic = subs.get(dv.getUint32(1, true));
      if (!topic) return;
      handlers[topic](JSON.parse(decoder.decode(new Uint8Array(ev.data, 13))));
    };
  }

  // ---- view controls, scale bar, north arrow ----
  function setView(v) {
    state.view = v;
    document.getElementById('btn-3d').className = v === '3d' ? 'on' : '';
    document.getElementById('btn-top').className = v === 'top' ? 'on' : '';
    controls.enabled = v === '3d';
    drawScale();
  }
  document.getElementById('btn-3d').onclick = () => setView('3d');
  document.getElementById('btn-top').onclick = () => setView('top');
  const freeBox = document.getElementById('free');
  freeBox.checked = freeGroup.visible;
  freeBox.onchange = () => { freeGroup.visible = freeBox.checked; };
  for (const id of ['hmin', 'hmax'])
    document.getElementById(id).onchange = (e) => { state[id] = parseFloat(e.target.value); rebuildAll(); };
  function drawScale() {
    const sc = document.getElementById('scale');
    if (!state.canvas) return;
    if (state.view !== 'top') { sc.style.display = 'none'; return; }
    sc.style.display = '';
    const mPerPx = state.span / state.canvas.height;
    const nice = [1, 2, 5, 10, 20, 50, 100, 200, 500, 1000].find((m) => m / mPerPx >= 60) || 1000;
    sc.querySelector('.bar').style.width = `${nice / mPerPx}px`;
    sc.querySelector('.label').textContent = `${nice} m`;
  }
  function drawNorth() {
    let deg = 0;
    if (state.view === '3d') {
      // the screen direction of north (+y in the z-up frame)
      const a = new THREE.Vector3().copy(controls.target).project(persp);
      const b = new THREE.Vector3().copy(controls.target).add(new THREE.Vector3(0, 10, 0)).project(persp);
      deg = Math.atan2(b.x - a.x, b.y - a.y) * 180 / Math.PI;
    }
    document.querySelector('#north .needle').style.transform = `rotate(${deg}deg)`;
  }

  function frame(now) {
    fadeFlashes(now);
    if (state.view === '3d') controls.update();
    renderer.render(scene, state.view === 'top' ? ortho : persp);
    if (state.pendingSource) {
      state.latencies.push(Date.now() - state.pendingSource);
      if (state.latencies.length > 20000) state.latencies.shift();
      state.pendingSource = 0;
    }
    drawNorth();
    state.frames++;
    requestAnimationFrame(frame);
  }
  resize();
  setView(state.view);
  connect();
  requestAnimationFrame(frame);
})();
