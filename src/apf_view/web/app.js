// The APF robot's live page: one WebSocket to view_node (/ws), reconnecting when it drops.
// Server → page: {"op":"hello"}, {"op":"state"} at the page rate, {"op":"result"} per button,
// binary messages = the newest JPEG frame. Page → server: {"op":"call", id, action, token}.
'use strict';

(function () {
  const $ = (id) => document.getElementById(id);
  const view = {             // what the page shows now; read by the browser test
    connected: false, hello: null, last: null, frames: 0, statesSeen: [], robotPx: null,
    connects: 0, results: [],
  };
  window.apfView = view;

  const COLORS = {
    robot: '#3366ff', robotFill: 'rgba(51,102,255,0.18)', path: '#6b8cff',
    attractive: '#2f5cff', repulsive: '#ff7a00', total: '#c9a400',
    target: '#d92020', obstacle: '#1a9e3a', grid: '#e6e8ee', axis: '#b8bdc9',
  };
  const FORCE_ARROW_M = 0.4;   // the largest force is drawn this long (as the planner's markers)

  let ws = null;
  let backoffMs = 500;
  let lastMsgAt = 0;
  let nextId = 1;
  const pending = new Map();
  let path = { epoch: -1, pts: [] };
  let box = null;              // the top view's world box, grown to fit, never shrunk
  let imageUrl = null;

  // --- connection ---------------------------------------------------------------------------
  function setConn(state, text) {
    const el = $('conn');
    el.dataset.state = state;
    el.textContent = text;
    el.className = 'badge ' + (state === 'connected' ? 'ok' : state === 'stale' ? 'warn' : 'bad');
  }

  function connect() {
    const url = (location.protocol === 'https:' ? 'wss://' : 'ws://') + location.host + '/ws';
    setConn('connecting', view.connects ? 'reconnecting…' : 'connecting…');
    try {
      ws = new WebSocket(url);
    } catch (e) {
      scheduleReconnect();
      return;
    }
    ws.binaryType = 'blob';
    ws.onopen = () => { lastMsgAt = Date.now(); };
    ws.onmessage = (ev) => {
      lastMsgAt = Date.now();
      if (typeof ev.data === 'string') onText(JSON.parse(ev.data));
      else onImage(ev.data);
    };
    ws.onclose = () => {
      view.connected = false;
      for (const [, p] of pending) showResult(p.action, false, 'connection lost before the answer');
      pending.clear();
      setButtons();
      scheduleReconnect();
    };
    ws.onerror = () => { /* onclose follows */ };
  }

  function scheduleReconnect() {
    setConn('disconnected', 'disconnected — reconnecting in ' + (backoffMs / 1000).toFixed(1) + ' s');
    setTimeout(connect, backoffMs);
    backoffMs = Math.min(5000, backoffMs * 2);
  }

  // A link that silently stops delivering (Wi-Fi gone) may not close for a long time: after 3 s
  // without any message the page closes it and reconnects.
  setInterval(() => {
    if (ws && ws.readyState === WebSocket.OPEN && Date.now() - lastMsgAt > 3000) {
      setConn('stale', 'no data for 3 s — reconnecting');
      ws.close();
    }
  }, 1000);

  // --- messages -----------------------------------------------------------------------------
  function onText(msg) {
    if (msg.op === 'hello') onHello(msg);
    else if (msg.op === 'state') onState(msg);
    else if (msg.op === 'result') onResult(msg);
    else if (msg.op === 'error') showResult('request', false, msg.message);
  }

  function onHello(h) {
    view.hello = h;
    view.connected = true;
    view.connects += 1;
    backoffMs = 500;
    path = { epoch: -1, pts: [] };
    setConn('connected', 'connected');
    $('node').textContent = h.node || '';
    $('image-topic').textContent = h.image_topic || '';
    const tokenRow = $('token-row');
    tokenRow.hidden = !h.token_required;
    const note = $('controls-note');
    if (!h.controls) note.textContent = 'read-only: this page is open to the network without a ' +
      'token (start the view with view_token:=SECRET to enable the buttons)';
    else if (h.token_required) note.textContent = 'the buttons need the token (from the command line)';
    else note.textContent = 'buttons call ' + Object.values(h.actions || {}).join(', ');
    setButtons();
  }

  function onState(s) {
    view.last = s;
    if (s.path) mergePath(s.path);
    renderStatus(s);
    renderBase(s);
    drawTop(s);
  }

  function mergePath(p) {
    if (p.epoch !== path.epoch || p.start === 0) path = { epoch: p.epoch, pts: p.pts.slice() };
    else if (p.start === path.pts.length) path.pts.push(...p.pts);
    else path = { epoch: -1, pts: [] };      // out of step: the next state resends everything
  }

  function onImage(blob) {
    const url = URL.createObjectURL(blob);
    const img = $('image');
    img.onload = () => {
      if (imageUrl) URL.revokeObjectURL(imageUrl);
      imageUrl = url;
      view.frames += 1;
      img.dataset.frames = String(view.frames);
      $('image-info').textContent = img.naturalWidth + '×' + img.naturalHeight + ', frame ' +
        view.frames + ', ' + new Date().toLocaleTimeString();
    };
    img.src = url;
  }

  // --- panels -------------------------------------------------------------------------------
  const fmt = (v, d = 2) => (v === null || v === undefined || !isFinite(v) ? '–' : Number(v).toFixed(d));

  function renderStatus(s) {
    const st = s.status;
    const stateEl = $('state');
    if (!st) { stateEl.textContent = 'no status yet'; return; }
    stateEl.textContent = st.state_name;
    stateEl.dataset.state = st.state_name;
    if (view.statesSeen[view.statesSeen.length - 1] !== st.state_name) {
      view.statesSeen.push(st.state_name);
      $('states-seen').textContent = 'states seen: ' + view.statesSeen.slice(-8).join(' → ');
    }
    const age = s.age_s && s.age_s.status;
    $('status-age').textContent = age > 1.0 ? '(stale: ' + age.toFixed(1) + ' s old)' : '';
    $('detail').textContent = st.detail || '–';
    $('method').textContent = st.method || '–';
    $('distance').textContent = st.distance_m === null ? '–' : fmt(st.distance_m) + ' m';
    $('obstacles').textContent = String(st.obstacles_tracked);
    const f = st.forces;
    const mag = (v) => {
      if (v[0] === null) return '–';
      const m = Math.hypot(v[0], v[1]);
      return m !== 0 && (m >= 1e4 || m < 1e-2) ? m.toExponential(2) : m.toFixed(2);
    };
    $('forces').textContent = mag(f.attractive) + ' / ' + mag(f.repulsive) + ' / ' + mag(f.total);
    const p = s.pose;
    $('pose').textContent = p ? fmt(p.x) + ', ' + fmt(p.y) + ' m, ' + fmt(p.yaw * 180 / Math.PI, 0) + '°' : '–';
  }

  function badge(id, text, cls) {
    const el = $(id);
    el.textContent = text;
    el.className = 'badge ' + cls;
  }

  function renderBase(s) {
    const b = s.base;
    if (!b) return;
    const rows = b.rates.map((r, i) => '<tr><td>' + (i + 1) + '</td><td>' + fmt(r, 0) +
      '</td><td>' + fmt(b.commanded[i], 0) + '</td></tr>');
    $('wheels').innerHTML = rows.join('');
    badge('link', b.link_up ? 'link up' : 'link down', b.link_up ? 'ok' : 'bad');
    badge('enabled', b.enabled ? 'motors enabled' : 'motors off', b.enabled ? 'ok' : 'warn');
    badge('estop', b.estop ? 'E-STOP latched' : 'no e-stop', b.estop ? 'bad' : 'ok');
    badge('watchdog', b.watchdog_tripped ? 'watchdog tripped' : 'watchdog ok',
      b.watchdog_tripped ? 'bad' : 'ok');
    const age = s.age_s && s.age_s.base;
    $('base-extra').textContent = 'CRC errors ' + b.crc_errors + ', reconnects ' + b.reconnects +
      (age > 1.0 ? ', stale: ' + age.toFixed(1) + ' s old' : '');
  }

  // --- top view -----------------------------------------------------------------------------
  function grow(b, x, y, margin) {
    if (x === null || y === null || !isFinite(x) || !isFinite(y)) return b;
    if (!b) return { x0: x - margin, x1: x + margin, y0: y - margin, y1: y + margin };
    return { x0: Math.min(b.x0, x - margin), x1: Math.max(b.x1, x + margin),
      y0: Math.min(b.y0, y - margin), y1: Math.max(b.y1, y + margin) };
  }

  function drawTop(s) {
    const cv = $('topview');
    const g = cv.getContext('2d');
    const W = cv.width, H = cv.height;
    // World box: everything seen so far plus a margin, at least 3 m wide, canvas aspect.
    let b = box;
    if (s.pose) b = grow(b, s.pose.x, s.pose.y, 0.6);
    for (const p of path.pts) b = grow(b, p[0], p[1], 0.4);
    for (const m of s.markers) for (const p of m.pts) if (m.ns !== 'influence') b = grow(b, p[0], p[1], 0.4 + m.r);
    for (const d of s.detections) b = grow(b, d.x, d.y, 0.4);
    if (!b) b = { x0: -0.5, x1: 2.5, y0: -1.125, y1: 1.125 };
    box = b;
    let w = Math.max(3, b.x1 - b.x0), h = Math.max(3 * H / W, b.y1 - b.y0);
    if (w / h > W / H) h = w * H / W; else w = h * W / H;
    const cx = (b.x0 + b.x1) / 2, cy = (b.y0 + b.y1) / 2;
    const k = W / w;                                    // [px/m]
    const X = (x) => (x - (cx - w / 2)) * k;             // +x to the right
    const Y = (y) => H - (y - (cy - h / 2)) * k;         // +y up
    g.clearRect(0, 0, W, H);
    // grid every 0.5 m, axes through the odom origin
    g.lineWidth = 1;
    g.strokeStyle = COLORS.grid;
    g.beginPath();
    for (let gx = Math.ceil((cx - w / 2) / 0.5) * 0.5; gx < cx + w / 2; gx += 0.5) { g.moveTo(X(gx), 0); g.lineTo(X(gx), H); }
    for (let gy = Math.ceil((cy - h / 2) / 0.5) * 0.5; gy < cy + h / 2; gy += 0.5) { g.moveTo(0, Y(gy)); g.lineTo(W, Y(gy)); }
    g.stroke();
    g.strokeStyle = COLORS.axis;
    g.beginPath(); g.moveTo(X(0), 0); g.lineTo(X(0), H); g.moveTo(0, Y(0)); g.lineTo(W, Y(0)); g.stroke();
    // the planner's markers (tracked target and obstacles, influence rings)
    for (const m of s.markers) drawMarker(g, m, X, Y, k);
    // what the camera sees now
    g.setLineDash([4, 3]);
    g.lineWidth = 2;
    for (const d of s.detections) {
      g.strokeStyle = d.kind === 'target' ? COLORS.target : COLORS.obstacle;
      g.beginPath(); g.arc(X(d.x), Y(d.y), Math.max(3, d.r * k), 0, 2 * Math.PI); g.stroke();
    }
    g.setLineDash([]);
    // driven path
    if (path.pts.length > 1) {
      g.strokeStyle = COLORS.path; g.lineWidth = 2;
      g.beginPath();
      path.pts.forEach((p, i) => (i ? g.lineTo(X(p[0]), Y(p[1])) : g.moveTo(X(p[0]), Y(p[1]))));
      g.stroke();
    }
    if (s.pose) drawRobot(g, s, X, Y, k);
  }

  function drawMarker(g, m, X, Y, k) {
    g.strokeStyle = m.color; g.fillStyle = m.color; g.lineWidth = 1.5;
    if (m.kind === 'circle') {
      g.beginPath(); g.arc(X(m.pts[0][0]), Y(m.pts[0][1]), Math.max(2, m.r * k), 0, 2 * Math.PI); g.fill();
    } else if (m.kind === 'line' || m.kind === 'segments') {
      g.beginPath();
      m.pts.forEach((p, i) => {
        const move = m.kind === 'segments' ? i % 2 === 0 : i === 0;
        if (move) g.moveTo(X(p[0]), Y(p[1])); else g.lineTo(X(p[0]), Y(p[1]));
      });
      g.stroke();
    } else if (m.kind === 'arrow') {
      arrow(g, X(m.pts[0][0]), Y(m.pts[0][1]), X(m.pts[1][0]), Y(m.pts[1][1]), m.color, 2);
    }
  }

  function arrow(g, x0, y0, x1, y1, color, width) {
    const a = Math.atan2(y1 - y0, x1 - x0), L = Math.hypot(x1 - x0, y1 - y0);
    if (L < 1) return;
    const hd = Math.min(10, 0.35 * L);
    g.strokeStyle = color; g.fillStyle = color; g.lineWidth = width;
    g.beginPath(); g.moveTo(x0, y0); g.lineTo(x1, y1); g.stroke();
    g.beginPath(); g.moveTo(x1, y1);
    g.lineTo(x1 - hd * Math.cos(a - 0.45), y1 - hd * Math.sin(a - 0.45));
    g.lineTo(x1 - hd * Math.cos(a + 0.45), y1 - hd * Math.sin(a + 0.45));
    g.closePath(); g.fill();
  }

  function drawRobot(g, s, X, Y, k) {
    const p = s.pose;
    const dims = (view.hello && view.hello.robot) || { length_m: 0.32, width_m: 0.36 };
    const px = X(p.x), py = Y(p.y);
    g.save();
    g.translate(px, py);
    g.rotate(-p.yaw);                                   // canvas y points down
    const L = dims.length_m * k, Wd = dims.width_m * k;
    g.fillStyle = COLORS.robotFill; g.strokeStyle = COLORS.robot; g.lineWidth = 2;
    g.fillRect(-L / 2, -Wd / 2, L, Wd); g.strokeRect(-L / 2, -Wd / 2, L, Wd);
    g.beginPath(); g.moveTo(0, 0); g.lineTo(L / 2, 0); g.stroke();   // heading
    g.restore();
    const st = s.status;
    if (st && st.forces) {
      const f = st.forces;
      const norm = Math.max(...['attractive', 'repulsive', 'total'].map(
        (n) => (f[n][0] === null ? 0 : Math.hypot(f[n][0], f[n][1]))));
      if (norm > 0 && isFinite(norm)) {
        // Directions matter most (the magnitudes are in the planner panel and can differ by
        // many orders near an obstacle): every non-zero force gets at least a quarter of the
        // largest one's length.
        for (const n of ['attractive', 'repulsive', 'total']) {
          if (f[n][0] === null) continue;
          const m = Math.hypot(f[n][0], f[n][1]);
          if (!(m > 0)) continue;
          const len = FORCE_ARROW_M * (0.25 + 0.75 * m / norm);
          arrow(g, px, py, X(p.x + len * f[n][0] / m), Y(p.y + len * f[n][1] / m), COLORS[n],
            n === 'total' ? 3 : 2);
        }
      }
    }
    g.fillStyle = COLORS.robot;                         // the robot's centre, on top
    g.beginPath(); g.arc(px, py, 4, 0, 2 * Math.PI); g.fill();
    view.robotPx = [px, py];
    $('topview').dataset.robotPx = px.toFixed(1) + ',' + py.toFixed(1);
  }

  // --- buttons ------------------------------------------------------------------------------
  function tokenValue() { return $('token').value.trim(); }

  function setButtons() {
    const h = view.hello;
    const enabled = view.connected && h && h.controls && (!h.token_required || tokenValue() !== '');
    for (const b of document.querySelectorAll('button[data-action]')) {
      b.disabled = !enabled || [...pending.values()].some((p) => p.action === b.dataset.action);
    }
  }

  function press(action) {
    if (!ws || ws.readyState !== WebSocket.OPEN) return;
    const id = nextId++;
    pending.set(id, { action });
    const req = { op: 'call', id, action };
    const tok = tokenValue();
    if (tok) req.token = tok;
    ws.send(JSON.stringify(req));
    $('result').textContent = action + ': calling ' + ((view.hello.actions || {})[action] || '') + '…';
    $('result').dataset.ok = '';
    setButtons();
  }

  function onResult(r) {
    pending.delete(r.id);
    showResult(r.action, r.ok, r.message);
    setButtons();
  }

  function showResult(action, ok, message) {
    const text = action + ': ' + (ok ? 'done' : 'refused/failed') + (message ? ' — ' + message : '');
    const el = $('result');
    el.textContent = text;
    el.dataset.ok = String(ok);
    view.results.push({ action, ok, message });
    const li = document.createElement('li');
    li.textContent = new Date().toLocaleTimeString() + ' ' + text;
    const list = $('results');
    list.prepend(li);
    while (list.children.length > 5) list.lastChild.remove();
  }

  for (const b of document.querySelectorAll('button[data-action]')) {
    b.addEventListener('click', () => press(b.dataset.action));
  }
  // ?token=... fills the token field; it is kept for this tab only and removed from the URL.
  const params = new URLSearchParams(location.search);
  const tok = params.get('token') || sessionStorage.getItem('apf-token') || '';
  $('token').value = tok;
  if (params.has('token')) history.replaceState(null, '', location.pathname);
  $('token').addEventListener('input', () => {
    sessionStorage.setItem('apf-token', tokenValue());
    setButtons();
  });
  if (tok) sessionStorage.setItem('apf-token', tok);
  connect();
})();
