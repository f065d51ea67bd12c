// vehicle-sim's view: the process's vehicles live (server-sent events from /events), or a
// .tlog replayed (/replay.json), drawn on a top-down map (metres from the first vehicle's home,
// north up) and a side view (east, altitude). Positions arrive ENU (east, north, up), local to
// each vehicle's home; `home` places that frame on the map. Read-only: nothing is sent back.
"use strict";

const state = {
  mode: null,            // "live" | "replay"
  vehicles: new Map(),   // id -> { frame, trail: [[t, e, n, u]], ref: [[t, e, n, u]] }
  plans: new Map(),      // id -> plan (mission, fence, rally; local ENU)
  selected: null,
  frames: 0,             // frames received (live) or shown (replay)
  shown: [],             // what the last draw put on the map (for tests and people)
  time: 0,               // the shown vehicles' clock, s
  trailSeconds: 10,
  replay: null,          // { frames, plans, duration, t, playing, speed }
};

const $ = (id) => document.getElementById(id);
const map = $("map"), side = $("side");
const hue = (id) => (id * 47) % 360;
const mapPos = (f) => [f.home[0] + f.pos[0], f.home[1] + f.pos[1], f.pos[2]];
const deg = (r) => (r * 180 / Math.PI).toFixed(1);
const fixName = (f) => ["no GPS", "no fix", "2D", "3D", "DGPS", "RTK float", "RTK fixed", "static", "PPP"][f] || String(f);

// ---- data in ------------------------------------------------------------------------------

function takeFrame(vehicles) {
  const seen = new Set();
  for (const f of vehicles) {
    seen.add(f.id);
    let v = state.vehicles.get(f.id);
    if (!v) { v = { frame: f, trail: [], ref: [] }; state.vehicles.set(f.id, v); }
    v.frame = f;
    const [e, n, u] = mapPos(f);
    const last = v.trail[v.trail.length - 1];
    if (last && f.t < last[0]) { v.trail = []; v.ref = []; }   // its clock went back: restarted
    if (!last || Math.hypot(e - last[1], n - last[2], u - last[3]) > 0.02 || f.t - last[0] > 1) v.trail.push([f.t, e, n, u]);
    if (f.reference) v.ref.push([f.t, f.home[0] + f.reference[0], f.home[1] + f.reference[1], f.reference[2]]);
    prune(v, f.t);
  }
  if (state.selected === null && vehicles.length) state.selected = vehicles[0].id;
  state.time = vehicles.length ? Math.max(...vehicles.map((f) => f.t)) : state.time;
  state.frames += 1;
}

function prune(v, now) {
  const keep = state.trailSeconds;
  const cut = (a) => { if (keep > 0) { let i = 0; while (i < a.length && a[i][0] < now - keep) i++; if (i) a.splice(0, i); } if (a.length > 20000) a.splice(0, a.length - 20000); };
  cut(v.trail); cut(v.ref);
}

function startLive(info) {
  $("source").textContent = `live · ${info.vehicles} vehicle${info.vehicles === 1 ? "" : "s"} in this process`;
  const es = new EventSource("/events");
  es.addEventListener("plan", (e) => { const p = JSON.parse(e.data); state.plans.set(p.id, p); schedule(); });
  es.addEventListener("frame", (e) => { takeFrame(JSON.parse(e.data).vehicles); schedule(); });
  es.onerror = () => { $("source").textContent = "live · reconnecting…"; };
  es.onopen = () => { $("source").textContent = `live · ${info.vehicles} vehicle${info.vehicles === 1 ? "" : "s"} in this process`; };
}

async function startReplay(info) {
  $("source").textContent = `replay · ${info.file}`;
  const r = await (await fetch("/replay.json")).json();
  state.replay = { frames: r.frames, plans: r.plans, duration: r.duration, t: 0, playing: true, speed: 1, wall: null };
  state.trailSeconds = 0;
  $("trail").value = "0";
  $("controls").classList.add("on");
  $("play").onclick = () => { state.replay.playing = !state.replay.playing; $("play").textContent = state.replay.playing ? "pause" : "play"; };
  $("speed").onchange = () => { state.replay.speed = Number($("speed").value); };
  $("slider").oninput = () => { seek(Number($("slider").value) / 1000 * state.replay.duration); };
  seek(0);
  requestAnimationFrame(playback);
}

// Index of the last replay frame at or before t (binary search).
function frameAt(t) {
  const f = state.replay.frames;
  let lo = 0, hi = f.length - 1;
  while (lo < hi) { const mid = (lo + hi + 1) >> 1; if (f[mid].t <= t) lo = mid; else hi = mid - 1; }
  return lo;
}

// Rebuilds what is shown at replay time t: the frame, trails from the frames before it.
function seek(t) {
  const r = state.replay;
  r.t = Math.max(0, Math.min(t, r.duration));
  const at = frameAt(r.t);
  const from = state.trailSeconds > 0 ? frameAt(r.t - state.trailSeconds) : 0;
  const step = Math.max(1, Math.floor((at - from) / 4000));
  state.vehicles = new Map();
  const keep = state.trailSeconds;
  state.trailSeconds = 0;
  for (let i = from; i <= at; i += step) takeFrame(r.frames[i].vehicles);
  if ((at - from) % step) takeFrame(r.frames[at].vehicles);
  state.trailSeconds = keep;
  state.frames = at + 1;
  state.time = r.frames[at].t;
  state.plans = new Map();
  for (const p of r.plans) if (p.t <= r.t) state.plans.set(p.plan.id, p.plan);
  $("slider").value = String(Math.round(r.duration > 0 ? r.t / r.duration * 1000 : 0));
  $("at").textContent = `${r.t.toFixed(1)} / ${r.duration.toFixed(1)} s`;
  schedule();
}

function playback(now) {
  const r = state.replay;
  if (r.wall !== null && r.playing && r.t < r.duration) seek(r.t + (now - r.wall) / 1000 * r.speed);
  r.wall = now;
  requestAnimationFrame(playback);
}

// ---- drawing ------------------------------------------------------------------------------

let pending = false;
function schedule() { if (!pending) { pending = true; requestAnimationFrame(() => { pending = false; draw(); }); } }

function fit(canvas) {
  const r = canvas.getBoundingClientRect(), dpr = window.devicePixelRatio || 1;
  if (canvas.width !== Math.round(r.width * dpr) || canvas.height !== Math.round(r.height * dpr)) {
    canvas.width = Math.round(r.width * dpr); canvas.height = Math.round(r.height * dpr);
  }
  const g = canvas.getContext("2d");
  g.setTransform(dpr, 0, 0, dpr, 0, 0);
  return [g, r.width, r.height];
}

function niceStep(span) {
  const raw = span / 8, p = Math.pow(10, Math.floor(Math.log10(raw)));
  return [1, 2, 5, 10].map((k) => k * p).find((s) => s >= raw);
}

// Everything the map must hold, east/north.
function bounds() {
  let x0 = Infinity, x1 = -Infinity, y0 = Infinity, y1 = -Infinity;
  const add = (e, n) => { if (isFinite(e) && isFinite(n)) { x0 = Math.min(x0, e); x1 = Math.max(x1, e); y0 = Math.min(y0, n); y1 = Math.max(y1, n); } };
  for (const v of state.vehicles.values()) {
    const [e, n] = mapPos(v.frame); add(e, n);
    for (const p of v.trail) add(p[1], p[2]);
    for (const p of v.ref) add(p[1], p[2]);
  }
  for (const [id, p] of state.plans) {
    const h = homeOf(id);
    for (const w of p.mission) add(h[0] + w[0], h[1] + w[1]);
    for (const w of p.rally) add(h[0] + w[0], h[1] + w[1]);
    for (const s of p.fence) {
      if (s.shape === "circle") { add(h[0] + s.center[0] - s.radius, h[1] + s.center[1] - s.radius); add(h[0] + s.center[0] + s.radius, h[1] + s.center[1] + s.radius); }
      else for (const q of s.points) add(h[0] + q[0], h[1] + q[1]);
    }
  }
  if (!isFinite(x0)) { x0 = -5; x1 = 5; y0 = -5; y1 = 5; }
  return { cx: (x0 + x1) / 2, cy: (y0 + y1) / 2, sx: Math.max(x1 - x0, 6) * 1.15, sy: Math.max(y1 - y0, 6) * 1.15 };
}

function homeOf(id) { const v = state.vehicles.get(id); return v ? v.frame.home : [0, 0]; }

function drawMap() {
  const [g, w, h] = fit(map);
  g.fillStyle = "#111418"; g.fillRect(0, 0, w, h);
  const b = bounds(), s = Math.min(w / b.sx, h / b.sy);
  b.span = Math.max(w, h) / s;
  const X = (e) => w / 2 + (e - b.cx) * s, Y = (n) => h / 2 - (n - b.cy) * s;
  // Grid, metres.
  const step = niceStep(b.span);
  g.strokeStyle = "#22282f"; g.fillStyle = "#5c6670"; g.lineWidth = 1; g.font = "11px system-ui";
  const e0 = Math.floor((b.cx - w / 2 / s) / step) * step, n0 = Math.floor((b.cy - h / 2 / s) / step) * step;
  for (let e = e0; X(e) < w; e += step) { g.beginPath(); g.moveTo(X(e), 0); g.lineTo(X(e), h); g.stroke(); g.fillText(`${+e.toFixed(6)} m`, X(e) + 2, h - 4); }
  for (let n = n0; Y(n) > 0; n += step) { g.beginPath(); g.moveTo(0, Y(n)); g.lineTo(w, Y(n)); g.stroke(); g.fillText(`${+n.toFixed(6)} m`, 2, Y(n) - 2); }
  g.fillText("N ↑   E →", w - 70, 14);
  // Lists.
  for (const [id, p] of state.plans) {
    const o = homeOf(id), sel = id === state.selected;
    for (const f of p.fence) {
      g.lineWidth = sel ? 2 : 1;
      g.strokeStyle = f.inclusion ? "#3fb950" : "#f85149";
      g.fillStyle = f.inclusion ? "rgba(63,185,80,0.06)" : "rgba(248,81,73,0.15)";
      g.beginPath();
      if (f.shape === "circle") g.arc(X(o[0] + f.center[0]), Y(o[1] + f.center[1]), f.radius * s, 0, 2 * Math.PI);
      else f.points.forEach((q, i) => (i ? g.lineTo : g.moveTo).call(g, X(o[0] + q[0]), Y(o[1] + q[1])));
      g.closePath(); g.fill(); g.stroke();
    }
    if (p.mission.length) {
      g.strokeStyle = sel ? "#d2a8ff" : "rgba(210,168,255,0.4)"; g.lineWidth = 1.5; g.setLineDash([]);
      g.beginPath(); p.mission.forEach((q, i) => (i ? g.lineTo : g.moveTo).call(g, X(o[0] + q[0]), Y(o[1] + q[1]))); g.stroke();
      g.fillStyle = "#d2a8ff";
      p.mission.forEach((q, i) => { g.beginPath(); g.arc(X(o[0] + q[0]), Y(o[1] + q[1]), 3, 0, 7); g.fill(); if (sel) g.fillText(String(i + 1), X(o[0] + q[0]) + 5, Y(o[1] + q[1]) - 5); });
    }
    g.fillStyle = "#e3b341";
    for (const q of p.rally) { const x = X(o[0] + q[0]), y = Y(o[1] + q[1]); g.beginPath(); g.moveTo(x, y - 6); g.lineTo(x + 6, y); g.lineTo(x, y + 6); g.lineTo(x - 6, y); g.fill(); g.fillText("R", x + 8, y + 4); }
  }
  // References (dashed), trails, then vehicles on top.
  const many = state.vehicles.size > 20;
  let references = false;
  for (const [id, v] of state.vehicles) {
    const sel = id === state.selected;
    if (v.trail.length > 1) {
      g.strokeStyle = `hsla(${hue(id)}, 80%, 60%, ${sel ? 0.95 : many ? 0.35 : 0.6})`; g.lineWidth = sel ? 2 : 1;
      g.beginPath(); v.trail.forEach((p, i) => (i ? g.lineTo : g.moveTo).call(g, X(p[1]), Y(p[2]))); g.stroke();
    }
    if (v.ref.length > 1) {
      references = true;
      g.strokeStyle = "rgba(255,255,255,0.7)"; g.lineWidth = 1; g.setLineDash([5, 5]);
      g.beginPath(); v.ref.forEach((p, i) => (i ? g.lineTo : g.moveTo).call(g, X(p[1]), Y(p[2]))); g.stroke(); g.setLineDash([]);
    }
    const sp = v.frame.setpoint;
    if (sel && sp && sp.kind === "position" && sp.pos[0] !== null && sp.pos[1] !== null) {
      const x = X(v.frame.home[0] + sp.pos[0]), y = Y(v.frame.home[1] + sp.pos[1]);
      g.strokeStyle = "#58a6ff"; g.lineWidth = 1.5; g.beginPath(); g.moveTo(x - 6, y); g.lineTo(x + 6, y); g.moveTo(x, y - 6); g.lineTo(x, y + 6); g.stroke();
    }
  }
  if (references) {
    g.font = "12px system-ui"; g.fillStyle = "#d8dee4"; g.fillText("— flown    - - - reference (offboard)", 12, 18); g.font = "11px system-ui";
  }
  const shown = [];
  for (const [id, v] of state.vehicles) {
    const f = v.frame, [e, n, u] = mapPos(f), x = X(e), y = Y(n), sel = id === state.selected;
    const r = sel ? 11 : many ? 5 : 7;
    g.save(); g.translate(x, y); g.rotate(f.yaw);
    g.fillStyle = f.armed ? `hsl(${hue(id)}, 85%, 60%)` : "#6e7681";
    g.strokeStyle = sel ? "#ffffff" : "#0d1117"; g.lineWidth = sel ? 2 : 1;
    g.beginPath(); g.moveTo(0, -r); g.lineTo(r * 0.7, r * 0.8); g.lineTo(0, r * 0.4); g.lineTo(-r * 0.7, r * 0.8); g.closePath(); g.fill(); g.stroke();
    g.restore();
    if (sel || !many) { g.fillStyle = "#d8dee4"; g.fillText(String(id), x + r + 2, y - r); }
    shown.push({ id, east: e, north: n, up: u, x: f.pos[0], y: f.pos[1], z: f.pos[2], t: f.t, px: x, py: y, armed: f.armed, mode: f.mode, trail: v.trail.length, reference: v.ref.length });
  }
  state.shown = shown;
  return { b, s };
}

function drawSide(view) {
  const [g, w, h] = fit(side);
  g.fillStyle = "#0d1014"; g.fillRect(0, 0, w, h);
  let top = 5;
  for (const v of state.vehicles.values()) { top = Math.max(top, v.frame.pos[2]); for (const p of v.trail) top = Math.max(top, p[3]); }
  top *= 1.2;
  const X = (e) => w / 2 + (e - view.b.cx) * view.s, Y = (u) => h - 14 - u / top * (h - 28);
  g.strokeStyle = "#3b434c"; g.beginPath(); g.moveTo(0, Y(0)); g.lineTo(w, Y(0)); g.stroke();
  g.fillStyle = "#5c6670"; g.font = "11px system-ui";
  const step = niceStep(top);
  for (let u = step; u < top; u += step) { g.fillText(`${+u.toFixed(6)} m`, 2, Y(u) + 4); g.strokeStyle = "#1c2228"; g.beginPath(); g.moveTo(40, Y(u)); g.lineTo(w, Y(u)); g.stroke(); }
  g.fillText("side view: east →, altitude ↑", w - 170, 12);
  for (const [id, v] of state.vehicles) {
    const sel = id === state.selected;
    if (sel && v.trail.length > 1) { g.strokeStyle = `hsla(${hue(id)}, 80%, 60%, 0.8)`; g.beginPath(); v.trail.forEach((p, i) => (i ? g.lineTo : g.moveTo).call(g, X(p[1]), Y(p[3]))); g.stroke(); }
    const [e, , u] = mapPos(v.frame);
    g.fillStyle = v.frame.armed ? `hsl(${hue(id)}, 85%, 60%)` : "#6e7681";
    g.beginPath(); g.arc(X(e), Y(u), sel ? 5 : 3, 0, 7); g.fill();
    const s = state.shown.find((q) => q.id === id);
    if (s) { s.sx = X(e); s.sy = Y(u); }
  }
}

function setpointText(sp) {
  if (!sp) return "none";
  const n = (x) => (x === null ? "–" : x.toFixed(2));
  if (sp.kind === "position") return `pos E ${n(sp.pos[0])} N ${n(sp.pos[1])} U ${n(sp.pos[2])} m`;
  if (sp.kind === "attitude") return sp.euler ? `att ${deg(sp.euler[0])}° ${deg(sp.euler[1])}° ${deg(sp.euler[2])}°, thrust ${sp.thrust.toFixed(2)}` : `rates, thrust ${sp.thrust.toFixed(2)}`;
  return `rotors ${sp.normalized.map((x) => x.toFixed(2)).join(" ")}`;
}

function drawPanel() {
  const v = state.vehicles.get(state.selected);
  if (!v) return;
  const f = v.frame, td = (k, val) => `<tr><td>${k}</td><td>${val}</td></tr>`;
  const p = state.plans.get(f.id);
  $("panel").innerHTML = `<h2>system ${f.id}</h2><table>` +
    td("mode", f.mode) + td("armed", f.armed ? "armed" : "disarmed") +
    td("battery", f.battery === null ? "–" : `${f.battery} %` + (f.voltage === null ? "" : `, ${f.voltage.toFixed(2)} V`)) +
    td("GPS", `${fixName(f.fix)}, ${f.sats} sats`) +
    td("position", `E ${f.pos[0].toFixed(2)} N ${f.pos[1].toFixed(2)} U ${f.pos[2].toFixed(2)} m`) +
    td("velocity", `${Math.hypot(f.vel[0], f.vel[1]).toFixed(2)} m/s, climb ${f.vel[2].toFixed(2)}`) +
    td("attitude", `roll ${deg(f.roll)}° pitch ${deg(f.pitch)}° hdg ${deg(f.yaw)}°`) +
    td("setpoint", setpointText(f.setpoint)) +
    (f.reference ? td("reference", `E ${f.reference[0].toFixed(2)} N ${f.reference[1].toFixed(2)} U ${f.reference[2].toFixed(2)} m`) : "") +
    (p ? td("lists", `${p.mission.length} waypoints, ${p.fence.length} fences, ${p.rally.length} rally`) : "") +
    td("time", `${f.t.toFixed(2)} s`) + "</table>";
}

function drawList() {
  const list = $("vehicles");
  const rows = list.children;
  let i = 0;
  for (const [id, v] of state.vehicles) {
    let row = rows[i];
    if (!row) { row = document.createElement("div"); row.className = "row"; row.setAttribute("role", "listitem"); row.onclick = () => { state.selected = Number(row.dataset.id); schedule(); }; list.appendChild(row); }
    row.dataset.id = String(id);
    row.classList.toggle("selected", id === state.selected);
    const f = v.frame;
    row.innerHTML = `<span>${id}</span><span>${f.mode}</span><span class="${f.armed ? "armed" : ""}">${f.armed ? "A" : "–"}</span><span>${f.pos[2].toFixed(1)} m</span>`;
    i++;
  }
  while (rows.length > i) list.removeChild(rows[rows.length - 1]);
  $("count").textContent = `${state.vehicles.size} shown`;
  $("clock").textContent = `t = ${state.time.toFixed(2)} s`;
}

function draw() {
  const view = drawMap();
  drawSide(view);
  drawPanel();
  drawList();
}

// ---- start --------------------------------------------------------------------------------

$("trail").onchange = () => {
  state.trailSeconds = Number($("trail").value);
  if (state.replay) seek(state.replay.t); else for (const v of state.vehicles.values()) prune(v, v.frame.t);
  schedule();
};
window.addEventListener("resize", schedule);

// For tests and scripts: what the page shows (read-only).
window.zuoView = {
  mode: () => state.mode,
  frames: () => state.frames,
  shown: () => state.shown,
  time: () => state.time,
  selected: () => state.selected,
  // Where the canvases sit in the window (CSS pixels), for screenshots.
  layout: () => { const m = map.getBoundingClientRect(), s = side.getBoundingClientRect(); return { map: [m.left, m.top, m.width, m.height], side: [s.left, s.top, s.width, s.height], dpr: window.devicePixelRatio || 1 }; },
  select: (id) => { state.selected = id; schedule(); },
  seek: (t) => { if (state.replay) { state.replay.playing = false; $("play").textContent = "play"; seek(t); draw(); } },
  duration: () => (state.replay ? state.replay.duration : null),
};

fetch("/info").then((r) => r.json()).then((info) => {
  state.mode = info.mode;
  if (info.mode === "replay") startReplay(info); else startLive(info);
});
