// DiRAC fleet view: draws the fleet model's pictures on a canvas. The server
// sends "meta" once, then "full" pictures and "delta"s (changed rows only);
// rows are documented in dirac/viz/model.py. Everything is in window.dirac,
// which the browser tests and the frame-time bench read back.
"use strict";

const STATE_COLOURS = ["#2e7d32", "#1565c0", "#ef6c00", "#757575", "#c62828", "#111111"];
const ZONE_COLOURS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
  "#7f7f7f", "#bcbd22", "#17becf"];
const JOB_COLOURS = ["#d81b60", "#fb8c00", "#9e9e9e"]; // open, assigned, done
const ANIM_MS = 120; // a robot glides to its new cell in this long

const D = window.dirac = {
  meta: null, mode: null, robots: new Map(), zones: [], jobs: new Map(), mandates: [],
  tick: -1, t: 0, frame: 0, frames: 0, playing: false, speed: 1, superLeader: [-1, -1],
  error: null, problem: null, updates: 0, drawn: { robots: 0, zones: 0, jobs: 0, mandates: 0, leaders: 0 },
  frameTimes: [], drawTimes: [], msgTimes: [], colourBy: "state", selected: null, connected: false, cell: 8,
};

const $ = (id) => document.getElementById(id);
const canvas = $("map");
// Two canvases: the map, drawn once (base), under the fleet, redrawn every frame
// (map). CPU-backed: without a GPU an "accelerated" canvas is emulated, and slower;
// desynchronized: its frames skip the page's compositing (a third of the main thread
// with 1,000 robots in headless Chromium, bench/viz_bench.py).
const ctx = canvas.getContext("2d", { willReadFrequently: true, desynchronized: true });
const base = $("base");
let cell = 8, staticLayer = null, ws = null, dirty = true, animUntil = 0; // redraw only while something changes

function message(text, kind) {
  const m = $("message");
  m.textContent = text;
  m.className = kind;
  m.hidden = !text;
}

function connect() {
  ws = new WebSocket(`ws://${location.host}/ws`);
  D.ws = ws;
  ws.onopen = () => { D.connected = true; };
  ws.onmessage = (e) => {
    const t0 = performance.now();
    onMessage(JSON.parse(e.data));
    D.msgTimes.push(performance.now() - t0);
    if (D.msgTimes.length > 5000) D.msgTimes.shift();
  };
  ws.onclose = () => {
    D.connected = false;
    if (!D.error) message("connection to the dirac viz server lost", "error");
  };
}

function send(cmd) { if (ws && ws.readyState === 1) ws.send(JSON.stringify(cmd)); }

function onMessage(msg) {
  switch (msg.type) {
    case "meta": return onMeta(msg);
    case "error":
      D.error = msg.message;
      message(msg.message, "error");
      return;
    case "full": return onPicture(msg, true);
    case "delta": return onPicture(msg, false);
    case "state": return onPlayState(msg);
  }
}

function onMeta(m) {
  D.meta = m; D.mode = m.mode; D.frames = m.frames;
  $("source").textContent = `${m.mode}: ${m.source}` + (m.map ? ` · map ${m.map}` : "");
  if (m.error) { D.error = m.error; message(m.error, "error"); }
  else if (m.problem) { D.problem = m.problem; message(m.problem, "warning"); }
  cell = D.cell = Math.max(2, Math.floor(Math.min(720 / m.width, 720 / m.height)));
  canvas.width = base.width = m.width * cell; canvas.height = base.height = m.height * cell;
  staticLayer = drawStatic(m);
  const sp = $("speed");
  sp.innerHTML = "";
  for (const s of m.speeds) {
    const o = document.createElement("option");
    o.value = s; o.textContent = `${s}x`; if (s === 1) o.selected = true;
    sp.appendChild(o);
  }
  const live = m.mode === "live";
  $("seek").max = Math.max(0, m.frames - 1);
  $("seek").disabled = live; sp.disabled = live; $("play").disabled = live;
  D.zones = m.zones.map((z) => [z[0], -1, -1, -1, 0, 0, 0, 0]);
  if (live && !m.error && !m.problem) message(`listening on ${m.source}: no DiRAC traffic yet`, "warning");
  legend();
  dirty = true;
}

function drawStatic(m) {
  const off = base;
  const c = off.getContext("2d");
  c.fillStyle = "#ffffff"; c.fillRect(0, 0, off.width, off.height);
  c.fillStyle = "#4a4a4a";
  for (let i = 0; i < m.cells.length; i++) {
    if (m.cells.charCodeAt(i) === 49) c.fillRect((i % m.width) * cell, Math.floor(i / m.width) * cell, cell, cell);
  }
  // each zone's band shaded: where bands overlap (the overlap bands) it is darker; cores dashed
  c.fillStyle = "rgba(30,120,220,0.07)";
  for (const z of m.zones) {
    const [br0, br1, bc0, bc1] = z.slice(5);
    c.fillRect(bc0 * cell, br0 * cell, (bc1 - bc0 + 1) * cell, (br1 - br0 + 1) * cell);
  }
  c.setLineDash([5, 4]); c.strokeStyle = "#1e6fd0"; c.lineWidth = 1.5;
  c.font = "bold 12px sans-serif";
  for (const z of m.zones) {
    const [id, r0, r1, c0, c1] = z;
    c.strokeRect(c0 * cell + 0.5, r0 * cell + 0.5, (c1 - c0 + 1) * cell - 1, (r1 - r0 + 1) * cell - 1);
    c.fillStyle = "#1e6fd0"; c.fillText(`z${id}`, c0 * cell + 3, r0 * cell + 13);
  }
  c.setLineDash([]);
  return off;
}

function onPicture(p, full) {
  const now = performance.now();
  if (full) { D.robots.clear(); D.jobs.clear(); }
  if (D.updates === 0 && D.mode === "live" && !D.error && !D.problem) message("", "");
  for (const r of p.robots) {
    const old = D.robots.get(r[0]);
    const fromX = old && !full ? old.x : r[1] % D.meta.width;
    const fromY = old && !full ? old.y : Math.floor(r[1] / D.meta.width);
    D.robots.set(r[0], { row: r, fx: fromX, fy: fromY, x: fromX, y: fromY, t0: now });
  }
  for (const j of p.jobs) D.jobs.set(j[0], j);
  D.zones = p.zones; D.mandates = p.mandates; D.tick = p.tick; D.t = p.t; D.superLeader = p.super;
  if (p.i !== undefined && p.i !== null) D.frame = p.i;
  D.counts = p.counts;
  onPlayState(p);
  D.updates++;
  panel();
  dirty = true;
  animUntil = now + ANIM_MS;
}

function onPlayState(s) {
  if (s.playing !== undefined) D.playing = s.playing;
  if (s.speed !== undefined) D.speed = s.speed;
  if (s.i !== undefined && s.i !== null) D.frame = s.i;
  $("play").textContent = D.playing ? "pause" : "play";
  $("speed").value = String(D.speed);
  if (D.mode === "replay") {
    if (document.activeElement !== $("seek")) $("seek").value = D.frame;
    $("frame-label").textContent = `frame ${D.frame + 1}/${D.frames}`;
  } else {
    $("frame-label").textContent = `live · update ${D.updates}`;
  }
}

function robotColour(row) {
  if (row[3] === 5) return STATE_COLOURS[5];
  return D.colourBy === "zone" ? ZONE_COLOURS[Math.max(0, row[4]) % ZONE_COLOURS.length] : STATE_COLOURS[row[3]] || "#000";
}

function leaderSet() {
  const s = new Set();
  for (const z of D.zones) if (z[1] >= 0) s.add(z[1]);
  return s;
}

function draw(now) {
  const t0 = performance.now();
  const w = D.meta.width;
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  const half = cell / 2;
  // jobs: a cross per cell, one path per state (no Path2D: nothing native to collect)
  let nj = 0;
  ctx.lineWidth = Math.max(1, cell / 6);
  for (let k = 2; k >= 0; k--) {
    ctx.strokeStyle = JOB_COLOURS[k];
    ctx.beginPath();
    for (const j of D.jobs.values()) {
      if (j[1] < 0 || j[2] !== k) continue;
      const x = (j[1] % w) * cell, y = Math.floor(j[1] / w) * cell;
      ctx.moveTo(x + 1, y + 1); ctx.lineTo(x + cell - 1, y + cell - 1);
      ctx.moveTo(x + cell - 1, y + 1); ctx.lineTo(x + 1, y + cell - 1);
      nj++;
    }
    ctx.stroke();
  }
  // robots: positions glide; intents first (one path), then squares batched by colour
  const byColour = new Map();
  let nr = 0;
  ctx.strokeStyle = "rgba(0,0,0,0.45)"; ctx.lineWidth = Math.max(1, cell / 8);
  ctx.beginPath();
  for (const r of D.robots.values()) {
    const row = r.row;
    if (row[1] < 0) continue;
    const tx = row[1] % w, ty = Math.floor(row[1] / w);
    const a = Math.min(1, (now - r.t0) / (ANIM_MS / Math.max(1, D.speed / 2)));
    r.x = r.fx + (tx - r.fx) * a; r.y = r.fy + (ty - r.fy) * a;
    const col = robotColour(row);
    let list = byColour.get(col);
    if (!list) byColour.set(col, (list = []));
    list.push(r);
    if (row[2] >= 0 && row[2] !== row[1] && row[3] !== 5) {
      ctx.moveTo(r.x * cell + half, r.y * cell + half);
      ctx.lineTo((row[2] % w) * cell + half, Math.floor(row[2] / w) * cell + half);
    }
    nr++;
  }
  ctx.stroke();
  const pad = Math.max(0.5, cell * 0.12), side = cell - 2 * pad;
  for (const [col, list] of byColour) {
    ctx.fillStyle = col;
    for (const r of list) ctx.fillRect(r.x * cell + pad, r.y * cell + pad, side, side);
  }
  // leaders: a gold ring; the super-leader: a red one outside it
  let nl = 0;
  const ring = (id, colour, rad) => {
    const r = D.robots.get(id);
    if (!r || r.row[1] < 0) return;
    ctx.strokeStyle = colour; ctx.lineWidth = Math.max(1.5, cell / 5);
    ctx.beginPath(); ctx.arc(r.x * cell + half, r.y * cell + half, rad, 0, 2 * Math.PI); ctx.stroke();
    nl++;
  };
  for (const id of leaderSet()) ring(id, "#f9a825", cell * 0.75);
  if (D.superLeader[0] >= 0) ring(D.superLeader[0], "#d50000", cell * 1.1);
  // each zone's tick and robots, under its name
  ctx.fillStyle = "#1e6fd0"; ctx.font = "11px sans-serif";
  for (const z of D.zones) {
    const mz = D.meta.zones[z[0]];
    if (mz) ctx.fillText(`tick ${z[3]} · ${z[4]} robots`, mz[3] * cell + 3, mz[1] * cell + 26);
  }
  // mandates: an arrow from zone centre to zone centre
  ctx.strokeStyle = "#8e24aa"; ctx.fillStyle = "#8e24aa"; ctx.lineWidth = Math.max(2, cell / 3);
  for (const md of D.mandates) arrow(md);
  // selection
  if (D.selected !== null && D.robots.has(D.selected)) {
    const r = D.robots.get(D.selected);
    ctx.strokeStyle = "#000"; ctx.lineWidth = 2;
    ctx.strokeRect(r.x * cell - 2, r.y * cell - 2, cell + 4, cell + 4);
  }
  D.drawn = { robots: nr, zones: D.meta.zones.length, jobs: nj, mandates: D.mandates.length, leaders: nl };
  D.drawTimes.push(performance.now() - t0);
  if (D.drawTimes.length > 5000) D.drawTimes.shift();
}

function centre(zid) {
  const z = D.meta.zones[zid];
  return z ? [((z[3] + z[4] + 1) / 2) * cell, ((z[1] + z[2] + 1) / 2) * cell] : null;
}

function arrow(md) {
  const a = centre(md[0]), b = centre(md[1]);
  if (!a || !b) return;
  const dx = b[0] - a[0], dy = b[1] - a[1], len = Math.hypot(dx, dy) || 1;
  const ux = dx / len, uy = dy / len, hx = b[0] - ux * len * 0.25, hy = b[1] - uy * len * 0.25;
  const sx = a[0] + ux * len * 0.25, sy = a[1] + uy * len * 0.25, head = Math.max(8, cell * 1.2);
  ctx.beginPath(); ctx.moveTo(sx, sy); ctx.lineTo(hx, hy); ctx.stroke();
  ctx.beginPath(); ctx.moveTo(hx + ux * head, hy + uy * head);
  ctx.lineTo(hx - uy * head * 0.6, hy + ux * head * 0.6); ctx.lineTo(hx + uy * head * 0.6, hy - ux * head * 0.6);
  ctx.closePath(); ctx.fill();
  ctx.font = "bold 13px sans-serif";
  ctx.fillText(`${md[2]}`, (sx + hx) / 2 + 4, (sy + hy) / 2 - 4);
}

let lastFrame = null;
function loop(now) {
  if (lastFrame !== null) {
    D.frameTimes.push(now - lastFrame);
    if (D.frameTimes.length > 5000) D.frameTimes.shift();
  }
  lastFrame = now;
  if (D.meta && staticLayer && (dirty || now < animUntil + 20)) {
    dirty = false;
    draw(now);
  }
  requestAnimationFrame(loop);
}

function panel() {
  const body = $("zones").tBodies[0];
  const rows = D.zones.map((z) =>
    `<tr data-zone="${z[0]}"><td>z${z[0]}</td><td>${z[1] >= 0 ? "r" + z[1] : "-"}</td><td>${z[3]}</td>` +
    `<td>${z[4]}</td><td>${z[5]}</td><td>${z[6]}</td><td>${Number(z[7]).toFixed(1)}</td></tr>`);
  body.innerHTML = rows.join("");
  $("tick").textContent = D.tick;
  $("time").textContent = (D.t / 1000).toFixed(1);
  $("super").textContent = D.superLeader[0] >= 0 ? `r${D.superLeader[0]} (term ${D.superLeader[1]})` : "-";
  const js = [0, 0, 0];
  for (const j of D.jobs.values()) js[j[2]]++;
  const st = [0, 0, 0, 0, 0, 0];
  for (const r of D.robots.values()) st[r.row[3]]++;
  const names = D.meta ? D.meta.status : [];
  $("totals").textContent = `${D.robots.size} robots (` + names.map((n, k) => `${st[k]} ${n}`).join(", ") +
    `) · jobs: ${js[0]} open, ${js[1]} assigned, ${js[2]} done · ${D.mandates.length} mandates`;
  if (D.selected !== null) showSelected();
}

function legend() {
  const items = D.meta.status.map((n, k) => `<span><i style="background:${STATE_COLOURS[k]}"></i>${n}</span>`);
  items.push(`<span><i style="border:2px solid #f9a825;border-radius:50%"></i>zone leader</span>`);
  items.push(`<span><i style="border:2px solid #d50000;border-radius:50%"></i>super-leader</span>`);
  items.push(`<span style="color:${JOB_COLOURS[0]}">✕ open job</span>`, `<span style="color:${JOB_COLOURS[1]}">✕ assigned</span>`,
    `<span style="color:${JOB_COLOURS[2]}">✕ done</span>`, `<span style="color:#8e24aa">→ migration mandate</span>`);
  $("legend").innerHTML = items.join("");
}

function describe(id) {
  const r = D.robots.get(id);
  if (!r) return "";
  const [rid, c, intent, status, zone, job, goal] = r.row, w = D.meta.width;
  const at = (x) => (x >= 0 ? `${x} (row ${Math.floor(x / w)}, col ${x % w})` : "-");
  const roles = [];
  for (const z of D.zones) if (z[1] === rid) roles.push(`leader of z${z[0]}`);
  if (D.superLeader[0] === rid) roles.push("super-leader");
  return `robot ${rid}${roles.length ? " · " + roles.join(", ") : ""}\nstate  ${D.meta.status[status]}\n` +
    `cell   ${at(c)}\nzone   z${zone}\nintent ${at(intent)}\njob    ${job >= 0 ? job : job < -1 ? "migration" : "-"}\ngoal   ${at(goal)}`;
}

function robotAt(ev) {
  const b = canvas.getBoundingClientRect();
  const x = (ev.clientX - b.left) / cell, y = (ev.clientY - b.top) / cell;
  let best = null, bd = 0.8;
  for (const r of D.robots.values()) {
    const d = Math.hypot(r.x + 0.5 - x, r.y + 0.5 - y);
    if (d < bd) { bd = d; best = r.row[0]; }
  }
  return best;
}

function showSelected() { $("selected").textContent = describe(D.selected); }

canvas.addEventListener("mousemove", (ev) => {
  const id = robotAt(ev), tip = $("tip");
  if (id === null) { tip.hidden = true; return; }
  tip.textContent = describe(id);
  tip.style.left = `${ev.offsetX + 14}px`; tip.style.top = `${ev.offsetY + 10}px`;
  tip.hidden = false;
});
canvas.addEventListener("mouseleave", () => { $("tip").hidden = true; });
canvas.addEventListener("click", (ev) => { D.selected = robotAt(ev); showSelected(); dirty = true; });
$("play").addEventListener("click", () => send({ cmd: D.playing ? "pause" : "play" }));
$("speed").addEventListener("change", (e) => send({ cmd: "speed", value: Number(e.target.value) }));
$("seek").addEventListener("change", (e) => send({ cmd: "seek", frame: Number(e.target.value) }));
$("colour").addEventListener("change", (e) => { D.colourBy = e.target.value; dirty = true; });

D.send = send; // for the tests: the same commands the controls send
connect();
requestAnimationFrame(loop);
