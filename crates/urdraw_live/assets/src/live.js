// urdraw's live view: the arm, the board, the safety box, the planned strokes and the ink in
// 3-D (three.js), the board from above at a readable scale, live charts and a STOP button,
// fed by the server-sent events of /events. Every length is in metres in the robot's `base`
// frame (z up) unless it says `board`. Bundled by ../build.sh.

import * as THREE from "three";
import { OrbitControls } from "three/examples/jsm/controls/OrbitControls.js";

const $ = (id) => document.getElementById(id);
const status = { frames: 0, rendered: 0, inkPoints: 0, hellos: 0, ended: null };
window.__urdraw = status;

// --- 3-D scene ------------------------------------------------------------------------
const canvas = $("view");
const renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio || 1);
const scene = new THREE.Scene();
scene.background = new THREE.Color(0xf2f3f5);
const camera = new THREE.PerspectiveCamera(45, 1, 0.01, 20);
camera.up.set(0, 0, 1);
camera.position.set(1.1, -1.3, 0.9);
const controls = new OrbitControls(camera, canvas);
controls.target.set(0, 0, 0.2);
scene.add(new THREE.HemisphereLight(0xffffff, 0x8890a0, 2.2));
const sun = new THREE.DirectionalLight(0xffffff, 1.6);
sun.position.set(1, -1, 2);
scene.add(sun);
const grid = new THREE.GridHelper(2, 20, 0xb0b4bc, 0xd4d7dc);
grid.rotation.x = Math.PI / 2;
scene.add(grid);

let world = new THREE.Group(); // everything a hello builds
scene.add(world);
let arm = null; // { links: [Mesh], radii }
let framedPoints = []; // the arm's base, 0.6 m above it, the board's corners: in view at the start
let inkLines = []; // per line: { line, positions, count }
let sceneInfo = null;

function resize() {
  const w = canvas.clientWidth, h = canvas.clientHeight;
  if (canvas.width !== Math.floor(w * renderer.getPixelRatio()) || canvas.height !== Math.floor(h * renderer.getPixelRatio())) {
    renderer.setSize(w, h, false);
    camera.aspect = w / Math.max(h, 1);
    camera.updateProjectionMatrix();
    return true;
  }
  return false;
}

function matrixOf(rows) {
  const m = new THREE.Matrix4();
  m.set(...rows.flat());
  return m;
}

function polyline(points, material) {
  const g = new THREE.BufferGeometry().setFromPoints(points.map((p) => new THREE.Vector3(...p)));
  const line = new THREE.Line(g, material);
  if (material.isLineDashedMaterial) line.computeLineDistances();
  return line;
}

function build(info) {
  dirty = true;
  scene.remove(world);
  world = new THREE.Group();
  scene.add(world);
  sceneInfo = info;
  // The board: its extent around the planned strokes, in its own frame.
  const [[x0, y0], [x1, y1]] = info.board_extent_m;
  const board = new THREE.Mesh(
    new THREE.PlaneGeometry(x1 - x0, y1 - y0),
    new THREE.MeshStandardMaterial({ color: 0xffffff, side: THREE.DoubleSide, roughness: 0.9 })
  );
  board.matrixAutoUpdate = false;
  board.matrix.copy(matrixOf(info.base_from_board)).multiply(
    new THREE.Matrix4().makeTranslation((x0 + x1) / 2, (y0 + y1) / 2, -0.0005)
  );
  world.add(board);
  // The safety box: the twelve edges of its eight corners (bit k of the index: axis k high).
  const c = info.box_corners_m;
  const edges = [];
  for (let i = 0; i < 8; i++) for (const bit of [1, 2, 4]) if (!(i & bit)) edges.push(...c[i], ...c[i | bit]);
  const boxGeometry = new THREE.BufferGeometry();
  boxGeometry.setAttribute("position", new THREE.Float32BufferAttribute(edges, 3));
  world.add(new THREE.LineSegments(boxGeometry, new THREE.LineBasicMaterial({ color: 0xd08a2c })));
  // The planned strokes, dashed.
  const planned = new THREE.LineDashedMaterial({ color: 0x6f8fb8, dashSize: 0.003, gapSize: 0.002 });
  for (const s of info.strokes_m) if (s.length > 1) world.add(polyline(s, planned));
  // The arm: a capsule per link between consecutive frame origins, the pen a thin rod.
  const linkMaterial = new THREE.MeshStandardMaterial({ color: 0x9aa5b1, metalness: 0.3, roughness: 0.45 });
  const jointMaterial = new THREE.MeshStandardMaterial({ color: 0x2b6cb0, metalness: 0.2, roughness: 0.5 });
  const penMaterial = new THREE.MeshStandardMaterial({ color: 0x222222 });
  const radii = [...info.joint_radii_m, 0.006];
  arm = { links: [], joints: [], radii };
  for (let i = 0; i < 7; i++) {
    const link = new THREE.Mesh(new THREE.CapsuleGeometry(radii[i] * 0.8, 1, 4, 16), i === 6 ? penMaterial : linkMaterial);
    link.visible = false;
    world.add(link);
    arm.links.push(link);
    if (i < 6) {
      const joint = new THREE.Mesh(new THREE.SphereGeometry(radii[i], 20, 12), jointMaterial);
      joint.visible = false;
      world.add(joint);
      arm.joints.push(joint);
    }
  }
  inkLines = [];
  status.inkPoints = 0;
  // The board panel's geometry: the planned strokes in the board's own frame.
  boardFromBase = matrixOf(info.base_from_board).invert();
  plannedOnBoard = info.strokes_m.map((s) => s.map((p) => onBoard(p)));
  inkOnBoard = [];
  inkColours = [];
  layerStale = true;
  // Look at the arm and the board together: the box around the arm's base, 0.6 m above it,
  // and the board's corners, all in view from the usual side.
  const baseFromBoard = matrixOf(info.base_from_board);
  const around = new THREE.Box3().setFromPoints([
    new THREE.Vector3(0, 0, 0),
    new THREE.Vector3(0, 0, 0.6),
    ...[[x0, y0], [x1, y0], [x0, y1], [x1, y1]].map(([x, y]) => new THREE.Vector3(x, y, 0).applyMatrix4(baseFromBoard)),
  ]);
  const centre = around.getCenter(new THREE.Vector3());
  const radius = around.getSize(new THREE.Vector3()).length() / 2;
  // The narrower of the view's two angles (the canvas may be tall and thin).
  const aspect = canvas.clientWidth / Math.max(canvas.clientHeight, 1);
  const halfV = THREE.MathUtils.degToRad(camera.fov / 2);
  const half = Math.min(halfV, Math.atan(Math.tan(halfV) * aspect));
  const distance = (1.05 * radius) / Math.sin(half);
  controls.target.copy(centre);
  camera.position.copy(centre).add(new THREE.Vector3(0.85, -1.05, 0.75).normalize().multiplyScalar(distance));
  controls.update();
  framedPoints = [
    new THREE.Vector3(0, 0, 0),
    new THREE.Vector3(0, 0, 0.6),
    ...[[x0, y0], [x1, y0], [x0, y1], [x1, y1]].map(([x, y]) => new THREE.Vector3(x, y, 0).applyMatrix4(baseFromBoard)),
  ];
  $("task").textContent = `${info.task} · ${info.model}${info.mode === "replay" ? " · replay" : ""}`;
}

const up = new THREE.Vector3(0, 1, 0);
function pose(frame) {
  dirty = true;
  if (!arm) return;
  status.pen = frame.points[frame.points.length - 1];
  const p = frame.points.map((v) => new THREE.Vector3(...v));
  for (let i = 0; i < 7; i++) {
    const a = p[i], b = p[i + 1], link = arm.links[i];
    const d = new THREE.Vector3().subVectors(b, a);
    const length = d.length();
    link.visible = length > 1e-6;
    if (!link.visible) continue;
    link.position.copy(a).addScaledVector(d, 0.5);
    link.quaternion.setFromUnitVectors(up, d.divideScalar(length));
    // The capsule's straight part is 1 long: scale it to the link (the caps stay round enough).
    link.scale.set(1, Math.max(length - 2 * arm.radii[i] * 0.8, 1e-4), 1);
  }
  for (let i = 0; i < 6; i++) {
    arm.joints[i].visible = true;
    arm.joints[i].position.copy(p[i + 1]);
  }
}

// A drawing of several pens: each ink line's pen colour ("#rrggbb"), as the frames say when
// the line begins; the page's own ink colour otherwise.
let inkColours = [];
const inkMaterials = new Map();
function inkColour(id) {
  const c = inkColours[id];
  return typeof c === "string" && /^#[0-9a-fA-F]{6}$/.test(c) ? c : INK;
}
function inkMaterial(id) {
  const c = inkColour(id);
  if (!inkMaterials.has(c)) inkMaterials.set(c, new THREE.LineBasicMaterial({ color: new THREE.Color(c) }));
  return inkMaterials.get(c);
}
function setInkColours(pairs) {
  for (const [id, c] of pairs || []) inkColours[id] = c;
}
function inkLine(id) {
  while (inkLines.length <= id) {
    const positions = new Float32Array(3 * 256);
    const g = new THREE.BufferGeometry();
    g.setAttribute("position", new THREE.BufferAttribute(positions, 3));
    g.setDrawRange(0, 0);
    const line = new THREE.Line(g, inkMaterial(inkLines.length));
    line.frustumCulled = false;
    world.add(line);
    inkLines.push({ line, positions, count: 0 });
  }
  return inkLines[id];
}
function addInk(id, x, y, z) {
  addInkOnBoard(id, onBoard([x, y, z]));
  const l = inkLine(id);
  if (3 * (l.count + 1) > l.positions.length) {
    const bigger = new Float32Array(l.positions.length * 2);
    bigger.set(l.positions);
    l.positions = bigger;
    l.line.geometry.setAttribute("position", new THREE.BufferAttribute(bigger, 3));
  }
  // A hair above the board, so that it is not hidden in it.
  l.positions.set([x, y, z + 0.0004], 3 * l.count);
  l.count += 1;
  l.line.geometry.attributes.position.needsUpdate = true;
  l.line.geometry.setDrawRange(0, l.count);
  status.inkPoints += 1;
  dirty = true;
}

// --- the board from above ----------------------------------------------------------------
// The board's own frame, x right and y up, fitted to the panel around the planned strokes'
// extent: the planned strokes and the ink in a layer of their own (the ink drawn onto it as
// it comes), the stroke being drawn and the pen on top at every render.
const boardCanvas = $("board");
let boardFromBase = new THREE.Matrix4();
let plannedOnBoard = []; // per stroke: [[x, y, z]], board m
let inkOnBoard = []; // per ink line: [[x, y, z]], board m
let strokesDrawn = 0;
const layer = document.createElement("canvas");
let layerStale = true;
let panel = null; // board m → panel px: px = ox + scale·x, py = oy − scale·y
const INK = "#1a2f8a", PLANNED = "#b9c6d8", CURRENT = "#e8912c", PEN = "#d50000";
function onBoard(p) {
  const v = new THREE.Vector3(...p).applyMatrix4(boardFromBase);
  return [v.x, v.y, v.z];
}
const px = (p) => [panel.ox + panel.scale * p[0], panel.oy - panel.scale * p[1]];
function inkWidth() {
  return Math.max(1.5 * panel.dpr, 0.5e-3 * panel.scale); // a 0.5 mm pen, at least 1.5 px
}
function strokePath(g, points) {
  g.beginPath();
  const [a0, a1] = px(points[0]);
  g.moveTo(a0, a1);
  if (points.length === 1) g.lineTo(a0 + 0.01, a1); // a tap: a dot by the round cap
  for (let i = 1; i < points.length; i++) g.lineTo(...px(points[i]));
  g.stroke();
}
function addInkOnBoard(id, p) {
  while (inkOnBoard.length <= id) inkOnBoard.push([]);
  const line = inkOnBoard[id];
  line.push(p);
  if (layerStale || !panel) return;
  const g = layer.getContext("2d");
  g.strokeStyle = inkColour(id);
  g.lineWidth = inkWidth();
  g.lineCap = "round";
  strokePath(g, line.slice(-2));
}
function drawBoard() {
  if (!sceneInfo) return;
  const dpr = window.devicePixelRatio || 1;
  const w = Math.max(Math.floor(boardCanvas.clientWidth * dpr), 1);
  const h = Math.max(Math.floor(boardCanvas.clientHeight * dpr), 1);
  if (boardCanvas.width !== w || boardCanvas.height !== h) {
    boardCanvas.width = w;
    boardCanvas.height = h;
    layerStale = true;
  }
  const [[x0, y0], [x1, y1]] = sceneInfo.board_extent_m;
  const pad = 24 * dpr;
  const scale = Math.min((w - 2 * pad) / Math.max(x1 - x0, 1e-6), (h - 2 * pad) / Math.max(y1 - y0, 1e-6));
  panel = { scale, ox: (w - scale * (x1 - x0)) / 2 - scale * x0, oy: (h + scale * (y1 - y0)) / 2 + scale * y0, dpr };
  status.panel = { ...panel, px_per_mm: scale / 1000 };
  if (layerStale) {
    layer.width = w;
    layer.height = h;
    const g = layer.getContext("2d");
    g.fillStyle = "#f2f3f5";
    g.fillRect(0, 0, w, h);
    g.fillStyle = "#ffffff";
    g.fillRect(panel.ox + scale * x0, panel.oy - scale * y1, scale * (x1 - x0), scale * (y1 - y0));
    g.lineCap = "round";
    g.lineJoin = "round";
    g.strokeStyle = PLANNED;
    g.lineWidth = 1 * dpr;
    for (const s of plannedOnBoard) if (s.length) strokePath(g, s);
    g.lineWidth = inkWidth();
    inkOnBoard.forEach((line, id) => {
      if (!line.length) return;
      g.strokeStyle = inkColour(id);
      strokePath(g, line);
    });
    layerStale = false;
  }
  const g = boardCanvas.getContext("2d");
  g.drawImage(layer, 0, 0);
  g.lineCap = "round";
  g.lineJoin = "round";
  const current = plannedOnBoard[strokesDrawn];
  if (current && current.length) {
    g.strokeStyle = CURRENT;
    g.lineWidth = 1.5 * dpr;
    g.globalAlpha = 0.8;
    strokePath(g, current);
    g.globalAlpha = 1;
  }
  if (status.pen) {
    const p = onBoard(status.pen);
    const [a, b] = px(p);
    g.beginPath();
    g.arc(a, b, 5 * dpr, 0, 2 * Math.PI);
    g.lineWidth = 2 * dpr;
    g.strokeStyle = PEN;
    g.stroke();
    if (p[2] < 0.5e-3) {
      g.fillStyle = PEN;
      g.fill();
    }
  }
  const mm = (10e-3 * scale) / dpr;
  g.fillStyle = "#5a6270";
  g.font = `${11 * dpr}px sans-serif`;
  g.fillText(`10 mm = ${mm.toFixed(0)} px`, 10 * dpr, h - 8 * dpr);
}

// --- charts ---------------------------------------------------------------------------
const WINDOW_S = 10;
let history = [];
const colours = ["#d1495b", "#edae49", "#66a182", "#00798c", "#30638e", "#6b4e9b"];
function chart(id, series, lo, hi, limits, unit) {
  const el = $(id);
  const w = (el.width = el.clientWidth * (window.devicePixelRatio || 1));
  const h = (el.height = el.clientHeight * (window.devicePixelRatio || 1));
  const g = el.getContext("2d");
  g.clearRect(0, 0, w, h);
  if (!history.length) return;
  const t1 = history[history.length - 1].t, t0 = t1 - WINDOW_S;
  const X = (t) => ((t - t0) / WINDOW_S) * w;
  const Y = (v) => h - ((v - lo) / (hi - lo)) * h;
  g.lineWidth = 1;
  g.strokeStyle = "#c9ccd1";
  g.beginPath();
  g.moveTo(0, Y(0));
  g.lineTo(w, Y(0));
  g.stroke();
  g.setLineDash([6, 4]);
  g.strokeStyle = "#b00020";
  for (const l of limits) {
    g.beginPath();
    g.moveTo(0, Y(l));
    g.lineTo(w, Y(l));
    g.stroke();
  }
  g.setLineDash([]);
  g.lineWidth = 1.5 * (window.devicePixelRatio || 1);
  series.forEach((pick, k) => {
    g.strokeStyle = colours[k % colours.length];
    g.beginPath();
    history.forEach((f, i) => (i ? g.lineTo(X(f.t), Y(pick(f))) : g.moveTo(X(f.t), Y(pick(f)))));
    g.stroke();
  });
  g.fillStyle = "#444";
  g.font = `${11 * (window.devicePixelRatio || 1)}px sans-serif`;
  g.fillText(`${hi} ${unit}`, 4, 12 * (window.devicePixelRatio || 1));
  g.fillText(`${lo}`, 4, h - 4);
}
function charts() {
  if (!sceneInfo) return;
  const six = [0, 1, 2, 3, 4, 5];
  const qMax = Math.max(...sceneInfo.joint_limits_rad.map((l) => Math.max(-l[0], l[1])));
  chart("chart-q", six.map((i) => (f) => f.q[i]), -Math.ceil(qMax), Math.ceil(qMax), [], "rad");
  const vMax = Math.max(...sceneInfo.joint_speed_limit_rad_per_s);
  chart("chart-qd", six.map((i) => (f) => f.qd[i]), 0, +(vMax * 1.25).toFixed(2), [vMax], "rad/s");
  const pMax = sceneInfo.tcp_speed_limit_m_per_s;
  chart("chart-pen", [(f) => f.pen_speed], 0, +(pMax * 1.25).toFixed(3), [pMax], "m/s");
  // The pen's contact force, when the run models a surface: dashed, the ink's 0.2 N.
  const forces = history.some((f) => f.f_n != null);
  $("force-panel").hidden = !forces;
  if (forces) {
    const fMax = Math.max(5, ...history.map((f) => f.f_n ?? 0));
    chart("chart-force", [(f) => f.f_n ?? 0], 0, Math.ceil(fMax), [0.2], "N");
  }
}

// --- progress, messages, STOP -----------------------------------------------------------
function progress(frame) {
  const n = sceneInfo ? sceneInfo.strokes_m.length : 0;
  strokesDrawn = frame.strokes_drawn;
  $("stroke").textContent = `stroke ${Math.min(frame.strokes_drawn, n)} of ${n}`;
  const planned = sceneInfo && sceneInfo.planned_duration_s;
  $("time").textContent =
    planned != null ? `${frame.elapsed.toFixed(1)} s of ${planned.toFixed(1)} s · ${Math.max(planned - frame.elapsed, 0).toFixed(1)} s left` : `${frame.elapsed.toFixed(1)} s`;
  $("waypoint").textContent = frame.waypoint ? `last waypoint: ${frame.waypoint}` : "";
}
function say(text, error) {
  const li = document.createElement("li");
  li.textContent = text;
  if (error) li.className = "error";
  $("messages").prepend(li);
  while ($("messages").children.length > 8) $("messages").lastChild.remove();
}
function ended(end) {
  if (end.status === "replay") return;
  status.ended = end;
  $("state").textContent = end.status === "ok" ? "finished" : end.status === "stopped" ? "stopped by user" : "failed";
  $("state").className = end.status;
  if (end.message) say(end.message, end.status !== "ok");
  $("stop").disabled = true;
}
$("stop").addEventListener("click", () => {
  $("stop").disabled = true;
  $("stop").textContent = "STOPPING…";
  fetch("/stop", { method: "POST" }).catch(() => say("STOP could not reach urdraw", true));
});

// --- replay: a finished run, scrubbed (urdraw report --serve) ------------------------------
let replay = null; // { frames, k, playing }
function clearInk() {
  for (const l of inkLines) world.remove(l.line);
  inkLines = [];
  status.inkPoints = 0;
  inkOnBoard = [];
  inkColours = [];
  layerStale = true;
}
function firstAtOrAfter(frames, t) {
  let lo = 0, hi = frames.length;
  while (lo < hi) {
    const mid = (lo + hi) >> 1;
    if (frames[mid].t < t) lo = mid + 1;
    else hi = mid;
  }
  return lo;
}
function show(k) {
  const frames = replay.frames;
  k = Math.max(0, Math.min(k, frames.length - 1));
  if (k < replay.k) {
    clearInk();
    replay.k = -1;
  }
  for (let i = replay.k + 1; i <= k; i++) {
    setInkColours(frames[i].ink_colours);
    for (const [id, x, y, z] of frames[i].ink) addInk(id, x, y, z);
  }
  replay.k = k;
  const f = frames[k];
  pose(f);
  progress(f);
  history = frames.slice(firstAtOrAfter(frames, f.t - WINDOW_S), k + 1);
  $("scrub").value = String(k);
  $("scrub-time").textContent = `${f.elapsed.toFixed(2)} s of ${frames[frames.length - 1].elapsed.toFixed(2)} s`;
  status.shown = k;
}
async function loadReplay(method) {
  const doc = await (await fetch(`/replay?method=${encodeURIComponent(method)}`)).json();
  replay = { frames: doc.frames, k: -1, playing: false };
  status.replayFrames = doc.frames.length;
  $("method").textContent = method;
  $("scrub").max = String(Math.max(doc.frames.length - 1, 0));
  for (const b of $("replay-methods").children) b.className = b.textContent === method ? "on" : "";
  clearInk();
  if (doc.frames.length) show(0);
  $("state").textContent = doc.status === "ok" ? "finished" : "failed";
  $("state").className = doc.status === "ok" ? "ok" : "failed";
  if (doc.error) say(doc.error, true);
}
function startReplay(info) {
  $("replay").hidden = false;
  $("stop").hidden = true;
  $("stop-note").hidden = true;
  $("replay-methods").replaceChildren(
    ...info.methods.map((m) => {
      const b = document.createElement("button");
      b.type = "button";
      b.textContent = m;
      b.addEventListener("click", () => loadReplay(m));
      return b;
    })
  );
  if (info.methods.length) loadReplay(info.methods[0]);
}
$("scrub").addEventListener("input", () => replay && show(+$("scrub").value));
$("play").addEventListener("click", () => {
  if (!replay || !replay.frames.length) return;
  replay.playing = !replay.playing;
  $("play").textContent = replay.playing ? "pause" : "play";
  if (!replay.playing) return;
  if (replay.k >= replay.frames.length - 1) show(0);
  const t0 = replay.frames[replay.k].t, wall0 = performance.now();
  const tick = () => {
    if (!replay.playing) return;
    const k = firstAtOrAfter(replay.frames, t0 + (performance.now() - wall0) / 1000);
    show(k);
    if (k >= replay.frames.length - 1) {
      replay.playing = false;
      $("play").textContent = "play";
      return;
    }
    requestAnimationFrame(tick);
  };
  requestAnimationFrame(tick);
});

// --- pendant: the virtual controller (urdraw sim-server --pendant) --------------------------
const act = (query) =>
  fetch(`/pendant?${query}`, { method: "POST" })
    .then((r) => r.json())
    .then((r) => (r.error ? say(r.error, true) : null))
    .catch(() => say("the pendant cannot reach the sim-server", true));
let controllerStatus = null;
let press = Math.floor(Date.now()); // increasing across reloads too
function showStatus(st) {
  controllerStatus = st;
  $("robot-mode").textContent = st.robot_mode;
  $("safety-mode").textContent = st.safety_mode;
  $("freedrive").className = st.free_drive ? "on" : "";
  status.controller = st;
}
function startPendant() {
  $("pendant").hidden = false;
  $("stop").hidden = true;
  $("stop-note").textContent =
    "This is the virtual controller's pendant. Its emergency stop stops the simulation only; a real cell's is the red button on its pendant.";
  $("state").textContent = "pendant";
  for (const b of document.querySelectorAll("#pendant [data-action]"))
    b.addEventListener("click", () => act(`action=${b.dataset.action}`));
  $("freedrive").addEventListener("click", () => act(`action=freedrive&on=${controllerStatus && controllerStatus.free_drive ? 0 : 1}`));
  $("speed").addEventListener("input", () => {
    $("speed-value").textContent = `${$("speed").value}%`;
    act(`action=speed&fraction=${$("speed").value / 100}`);
  });
  const jog = $("jog");
  jog.replaceChildren();
  for (const axis of ["j1", "j2", "j3", "j4", "j5", "j6", "x", "y", "z", "rx", "ry", "rz"]) {
    const label = document.createElement("span");
    label.textContent = axis.toUpperCase();
    jog.append(label);
    for (const direction of [-1, 1]) {
      const b = document.createElement("button");
      b.type = "button";
      b.id = `jog-${axis}${direction > 0 ? "+" : "-"}`;
      b.textContent = direction > 0 ? "+" : "−";
      // Held down: a heartbeat every 50 ms; the controller stops 200 ms after the last.
      // Each press is numbered: a heartbeat overtaken by its release is ignored.
      let beat = null;
      let mine = 0;
      const stop = () => {
        if (beat === null) return;
        clearInterval(beat);
        beat = null;
        act(`action=release&press=${mine}`);
      };
      b.addEventListener("pointerdown", (e) => {
        e.preventDefault();
        if (beat !== null) return;
        press += 1;
        mine = press;
        const send = () => act(`action=jog&axis=${axis}&direction=${direction}&press=${mine}`);
        send();
        beat = setInterval(send, 50);
      });
      for (const ev of ["pointerup", "pointerleave", "pointercancel", "blur"]) b.addEventListener(ev, stop);
      jog.append(b);
    }
  }
}
window.addEventListener("blur", () => act(`action=release&press=${press}`));

// --- the stream -------------------------------------------------------------------------
function frame(f) {
  status.frames += 1;
  status.lastT = f.t;
  if (f.f_n != null) status.maxForce = Math.max(status.maxForce ?? 0, f.f_n);
  pose(f);
  setInkColours(f.ink_colours);
  for (const [id, x, y, z] of f.ink) addInk(id, x, y, z);
  history.push(f);
  while (history.length && history[0].t < f.t - WINDOW_S) history.shift();
  progress(f);
}
const events = new EventSource("/events");
events.addEventListener("hello", (e) => {
  const hello = JSON.parse(e.data);
  status.hellos += 1;
  build(hello.scene);
  history = [];
  setInkColours((hello.ink_colours || []).map((c, id) => [id, c]));
  hello.ink.forEach((line, id) => line.forEach(([x, y, z]) => addInk(id, x, y, z)));
  if (hello.method) $("method").textContent = hello.method;
  if (hello.frame) frame({ ...hello.frame, ink: [] });
  if (hello.end) ended(hello.end);
  $("state").textContent = hello.end ? $("state").textContent : "drawing";
  $("link").textContent = "connected";
  if (hello.scene.mode === "pendant" && $("pendant").hidden) startPendant();
  if (hello.status) showStatus(hello.status);
  if (hello.scene.mode === "replay") {
    events.close(); // everything is in the replay
    $("link").textContent = "a finished run";
    startReplay(hello.scene);
  }
});
events.addEventListener("frame", (e) => frame(JSON.parse(e.data)));
events.addEventListener("method", (e) => {
  const m = JSON.parse(e.data).method;
  $("method").textContent = m;
  clearInk();
  history = [];
  say(`method ${m}`);
});
events.addEventListener("message", (e) => {
  const m = JSON.parse(e.data);
  say(m.text, m.error);
});
events.addEventListener("end", (e) => ended(JSON.parse(e.data)));
events.addEventListener("status", (e) => showStatus(JSON.parse(e.data)));
events.onerror = () => {
  $("link").textContent = status.ended ? "run over: urdraw has exited" : "reconnecting…";
};

// Rendered only when something changed (a frame, a scrub, the camera, the window): a page
// beside a cell should not keep a laptop's CPU busy, nor take it from urdraw.
let dirty = true;
controls.addEventListener("change", () => (dirty = true));
window.addEventListener("resize", () => (dirty = true));
function loop() {
  const sized = resize();
  if (dirty || sized) {
    dirty = false;
    renderer.render(scene, camera);
    status.rendered += 1;
    status.framed = framedPoints.length > 0 && framedPoints.every((p) => {
      const v = p.clone().project(camera);
      return Math.abs(v.x) <= 1 && Math.abs(v.y) <= 1 && v.z < 1;
    });
    drawBoard();
    charts();
  }
  requestAnimationFrame(loop);
}
requestAnimationFrame(loop);
