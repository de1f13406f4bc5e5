// The live view's page: draws each state the server streams over /ws (view/state.py says the
// keys). The field: the carpet (field plus run-off) scaled uniformly to fit the canvas, centred,
// +x to the right, +y up. It reconnects by itself; "hold" keeps the picture still while the
// stream goes on. Nothing is fetched from anywhere but the server that served it.
"use strict";

const COLORS = { yellow: "#fdd835", blue: "#1e88e5", ball: "#ff6f00", carpet: "#2e7d32",
  line: "#ffffff", path: "#ffffff", action: "#e040fb" };
const BAD_LOSS_PCT = 10; // a radio row turns red above this loss (or on any fault)
const PANELS_EVERY_MS = 200; // the tables are rebuilt at most this often (the field: every state)
const view = { hello: null, shown: null, latest: null, hold: false, ws: null, retries: 0,
  received: 0, errors: [], dragging: false, panelsAt: -Infinity, panelsTimer: null, panelsShown: null };
window.view = view;

const $ = (id) => document.getElementById(id);
const canvas = $("field");

function fmt(value, digits) {
  return value === null || value === undefined ? "-" : Number(value).toFixed(digits);
}

function setStatus(text, kind) {
  const el = $("status");
  el.textContent = text;
  el.className = "status " + (kind || "");
}

function connect() {
  const ws = new WebSocket(`ws://${location.host}/ws`);
  view.ws = ws;
  setStatus("connecting");
  ws.onopen = () => { view.retries = 0; setStatus("connected", "connected"); };
  ws.onmessage = (event) => {
    let message;
    try { message = JSON.parse(event.data); } catch (e) { return; }
    handle(message);
  };
  ws.onclose = () => {
    view.ws = null;
    setStatus("connection lost, reconnecting", "lost");
    setTimeout(connect, Math.min(5000, 500 * 2 ** view.retries++));
  };
}

function send(command) {
  if (view.ws && view.ws.readyState === WebSocket.OPEN) view.ws.send(JSON.stringify(command));
}

function handle(message) {
  if (message.type === "hello") {
    view.hello = message;
    $("title").textContent = message.title;
    $("replay").hidden = message.mode !== "replay";
    if (message.replay) {
      $("slider").min = message.replay.t0;
      $("slider").max = message.replay.t1;
    }
    resize();
  } else if (message.type === "state") {
    view.latest = message;
    view.received += 1;
    if (!view.hold) show(message);
    send({ cmd: "ack", seq: message.seq }); // the server sends the next state once this one is read
  } else if (message.type === "error") {
    view.errors.push(message.error);
    $("errors").textContent = "server: " + message.error;
  }
}

function show(state) {
  view.shown = state;
  $("clock").textContent = `t = ${fmt(state.t, 2)} s`;
  draw(state);
  schedulePanels();
  if (state.replay && !view.dragging) {
    $("slider").value = state.t;
    $("replay-time").textContent = `${fmt(state.t, 2)} / ${fmt(state.replay.t1, 2)} s`;
    $("play").textContent = state.replay.playing ? "pause" : "play";
  }
}

// ----- the field -----
function geometry() {
  const f = view.hello.field;
  const w = canvas.clientWidth, h = canvas.clientHeight;
  const s = Math.min(w / (f.length_m + 2 * f.boundary_m), h / (f.width_m + 2 * f.boundary_m));
  return { s, cx: w / 2, cy: h / 2, f };
}

function resize() {
  const ratio = window.devicePixelRatio || 1;
  canvas.width = Math.round(canvas.clientWidth * ratio);
  canvas.height = Math.round(canvas.clientHeight * ratio);
  if (view.shown) draw(view.shown); else if (view.hello) draw(null);
}

function draw(state) {
  if (!view.hello) return;
  const ctx = canvas.getContext("2d");
  const ratio = window.devicePixelRatio || 1;
  ctx.setTransform(ratio, 0, 0, ratio, 0, 0);
  ctx.clearRect(0, 0, canvas.clientWidth, canvas.clientHeight);
  if (!view.hello.field) { // a tool without a field (basestation run): the panels alone
    ctx.fillStyle = "#888";
    ctx.font = "16px sans-serif";
    ctx.fillText("no field here: this tool sees the radio only", 20, 30);
    return;
  }
  const g = geometry();
  const f = g.f;
  const P = (x, y) => [g.cx + x * g.s, g.cy - y * g.s];
  const hl = f.length_m / 2, hw = f.width_m / 2;
  // carpet, lines, centre circle, defense areas, goals
  ctx.fillStyle = COLORS.carpet;
  const [cx0, cy0] = P(-hl - f.boundary_m, hw + f.boundary_m);
  ctx.fillRect(cx0, cy0, (f.length_m + 2 * f.boundary_m) * g.s, (f.width_m + 2 * f.boundary_m) * g.s);
  ctx.strokeStyle = COLORS.line;
  ctx.lineWidth = 1.5;
  const rect = (x0, y0, x1, y1) => { const [a, b] = P(x0, y1); ctx.strokeRect(a, b, (x1 - x0) * g.s, (y1 - y0) * g.s); };
  rect(-hl, -hw, hl, hw);
  ctx.beginPath(); ctx.moveTo(...P(0, -hw)); ctx.lineTo(...P(0, hw)); ctx.stroke();
  ctx.beginPath(); ctx.arc(...P(0, 0), f.centre_circle_radius_m * g.s, 0, 2 * Math.PI); ctx.stroke();
  const dw = f.defense_width_m / 2;
  rect(-hl, -dw, -hl + f.defense_depth_m, dw);
  rect(hl - f.defense_depth_m, -dw, hl, dw);
  ctx.fillStyle = "#cccccc";
  for (const sign of [-1, 1]) {
    const x0 = sign < 0 ? -hl - f.goal_depth_m : hl;
    const [a, b] = P(x0, f.goal_width_m / 2);
    ctx.fillRect(a, b, f.goal_depth_m * g.s, f.goal_width_m * g.s);
  }
  if (!state) return;
  // the AI's intent: planned paths, targets, the Active robot's action
  ctx.setLineDash([5, 4]);
  ctx.strokeStyle = COLORS.path;
  ctx.lineWidth = 1.2;
  for (const r of state.ours) {
    if (!r.path || r.path.length < 2) continue;
    ctx.beginPath();
    ctx.moveTo(...P(r.x, r.y));
    for (const p of r.path) ctx.lineTo(...P(p[0], p[1]));
    ctx.stroke();
  }
  ctx.setLineDash([]);
  for (const r of state.ours) {
    if (!r.target) continue;
    const [tx, ty] = P(r.target[0], r.target[1]);
    ctx.beginPath(); ctx.moveTo(tx - 4, ty - 4); ctx.lineTo(tx + 4, ty + 4);
    ctx.moveTo(tx - 4, ty + 4); ctx.lineTo(tx + 4, ty - 4); ctx.stroke();
  }
  if (state.active && state.active.target && state.ball) {
    ctx.strokeStyle = COLORS.action;
    ctx.lineWidth = 2;
    ctx.beginPath(); ctx.moveTo(...P(state.ball.x, state.ball.y));
    ctx.lineTo(...P(state.active.target[0], state.active.target[1])); ctx.stroke();
  }
  // robots
  const radius = Math.max(4, f.robot_radius_m * g.s);
  const robots = (list, color, ours) => {
    for (const r of list) {
      const [x, y] = P(r.x, r.y);
      ctx.fillStyle = color;
      ctx.beginPath(); ctx.arc(x, y, radius, 0, 2 * Math.PI); ctx.fill();
      ctx.strokeStyle = "#000"; ctx.lineWidth = 1; ctx.stroke();
      if (r.heading !== null) {
        ctx.beginPath(); ctx.moveTo(x, y);
        ctx.lineTo(x + radius * Math.cos(r.heading), y - radius * Math.sin(r.heading)); ctx.stroke();
      }
      ctx.fillStyle = "#fff";
      ctx.font = "11px sans-serif";
      ctx.fillText(ours && r.role ? `${r.id} ${r.role}` : `${r.id}`, x + radius + 2, y - radius - 1);
    }
  };
  robots(state.theirs, COLORS[view.hello.colors.theirs], false);
  robots(state.ours, COLORS[view.hello.colors.ours], true);
  // the ball and 0.5 s of its velocity
  if (state.ball) {
    const [bx, by] = P(state.ball.x, state.ball.y);
    if (state.ball.vx !== null) {
      ctx.strokeStyle = COLORS.ball; ctx.lineWidth = 2;
      ctx.beginPath(); ctx.moveTo(bx, by);
      ctx.lineTo(...P(state.ball.x + 0.5 * state.ball.vx, state.ball.y + 0.5 * state.ball.vy)); ctx.stroke();
    }
    ctx.fillStyle = COLORS.ball;
    ctx.beginPath(); ctx.arc(bx, by, Math.max(3, f.ball_radius_m * g.s), 0, 2 * Math.PI); ctx.fill();
  }
}

// ----- the panels -----
// Rebuilding the tables costs the browser far more than drawing the field, and nobody reads them
// at 30 Hz: they show the newest shown state at most every PANELS_EVERY_MS, the last one always.
function schedulePanels() {
  if (view.panelsTimer !== null) return;
  const wait = Math.max(0, PANELS_EVERY_MS - (performance.now() - view.panelsAt));
  view.panelsTimer = setTimeout(() => {
    view.panelsTimer = null;
    view.panelsAt = performance.now();
    view.panelsShown = view.shown;
    panels(view.shown);
  }, wait);
}

function rows(tbody, items) {
  tbody.replaceChildren(...items.map(([cells, attrs]) => {
    const tr = document.createElement("tr");
    for (const [k, v] of Object.entries(attrs || {})) tr.setAttribute(k, v);
    for (const cell of cells) { const td = document.createElement("td"); td.textContent = cell; tr.append(td); }
    return tr;
  }));
}

function panels(state) {
  const items = [["mode", view.hello.mode]];
  if (state.ai) {
    items.push(["AI frame", `mean ${fmt(state.ai.frame_ms, 2)} ms over ${state.ai.frames}, last ${fmt(state.ai.last_ms, 2)} ms`]);
    items.push(["late frames", state.ai.late === null ? "- (not paced)" : String(state.ai.late)]);
    items.push(["simulation speed", `${fmt(state.ai.sim_speed, 2)}x real time`]);
  }
  if (state.referee) {
    items.push(["referee", `${state.referee.stage} ${state.referee.command}`]);
    items.push(["score", `${state.referee.score[0]} : ${state.referee.score[1]}`]);
  }
  if (state.game) items.push(["game state", state.game]);
  if (state.fouls !== null && state.fouls !== undefined) items.push(["fouls (ground truth)", String(state.fouls)]);
  if (state.active) {
    items.push(["active", `robot ${state.active.id}: ${state.active.kind}` +
      (state.active.target ? ` to (${fmt(state.active.target[0], 2)}, ${fmt(state.active.target[1], 2)})` : "")]);
  }
  rows($("status-table").tBodies[0], items.map(([k, v]) => [[k, v]]));
  const roles = Object.fromEntries(state.ours.map((r) => [r.id, r.role]));
  if (state.radio) {
    $("radio-summary").textContent = `board cycle ${fmt(state.radio.cycle_hz, 1)} Hz, loss ${fmt(state.radio.loss_pct, 2)} %` +
      (state.radio.channel === null || state.radio.channel === undefined ? "" : `, channel ${state.radio.channel}`);
    rows($("radio-table").tBodies[0], state.radio.robots.map((r) => [
      [r.id, roles[r.id] || "", fmt(r.loss_pct, 1), fmt(r.rate_hz, 0), fmt(r.latency_p95_ms, 2), fmt(r.battery_v, 2), r.fault],
      { "data-robot": r.id, class: (r.fault !== "ok" && r.fault !== "-") || (r.loss_pct || 0) > BAD_LOSS_PCT ? "bad" : "" }]));
  } else {
    $("radio-summary").textContent = "no radio figures here";
    rows($("radio-table").tBodies[0], []);
  }
  $("camera-table").hidden = !state.cameras;
  $("camera-summary").textContent = state.cameras ? `${state.cameras.length} camera(s)` : "no camera figures here";
  rows($("camera-table").tBodies[0], (state.cameras || []).map((c) => [
    [c.camera_id, fmt(c.rate_hz, 1), fmt(c.latency_ms, 1), c.balls, `${c.robots_yellow}+${c.robots_blue}`]]));
}

// ----- controls -----
$("hold").addEventListener("click", () => {
  view.hold = !view.hold;
  $("hold").classList.toggle("on", view.hold);
  if (!view.hold && view.latest) show(view.latest);
});
$("play").addEventListener("click", () => send({ cmd: view.shown && view.shown.replay && view.shown.replay.playing ? "pause" : "play" }));
$("slider").addEventListener("pointerdown", () => { view.dragging = true; });
$("slider").addEventListener("pointerup", () => { view.dragging = false; });
$("slider").addEventListener("input", () => send({ cmd: "seek", t: Number($("slider").value) }));
$("speed").addEventListener("change", () => send({ cmd: "speed", x: Number($("speed").value) }));
window.addEventListener("resize", resize);
connect();
