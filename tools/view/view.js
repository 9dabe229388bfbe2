// phasecast view: draws what `phasecast view` sends over its WebSocket.
//   {"type": "skeleton", joints, parents, up_axis}   once, at connect
//   {"type": "state", version, streams: [...]}        the latest state (view_state.h), a binary frame
// States are drawn one an animation frame, the oldest of at most two waiting: a one-state
// play-out buffer. States (60 a second) and frames (60) arrive each with its own jitter, so
// two often land between one frame and the next and none before the one after; drawing only
// the newest drew 31 of 60 a second (tools/view_cost.sh). A third arriving pushes out the
// oldest, so a slow page drops states and is never more than one state behind the newest. Every second the
// page reports its counters back ({"type": "counters", ...}) and shows them in #counters.
// window.phasecastView holds the counters, each stream's status changes, pause() and the
// screen regions of the followed stream's bones: what a test in a real browser reads.
"use strict";

const COLOURS = { now: 0x33ff66, ghost: 0xff33cc, sphere: 0x3399ff, path: 0xffd34d };
const STATUS_CSS = { warming: "warming", tracking: "tracking", lost: "lost" };

// clock_ms: the page's clock at the report; lag_ms: the most a state drawn in the last
// second was behind the bridge (its built_ms against this machine's clock, so meaningful
// when the browser runs where the bridge does): a page that falls behind shows here.
// skipped: states pushed out of the play-out buffer before they were drawn.
const counters = { received: 0, drawn: 0, skipped: 0, streams: 0, fps: 0, clock_ms: 0, lag_ms: 0 };
let lagMax = 0;
let skeleton = null;    // {joints, parents, up_axis}
const waiting = [];     // states not drawn yet, oldest first: at most kWaiting
const kWaiting = 2;
let picked = "";        // "" every stream, else one id
const drawn = new Map();  // stream id -> its three.js objects
const transitions = new Map();  // stream id -> [{seq, status, colour}], its last 64 status changes
let paused = false;     // states are counted but not drawn: the scene holds still to be looked at
let followed = null;    // the stream the camera follows (the picked one, or the only one)

// ---- The scene -----------------------------------------------------------------------

const host = document.getElementById("scene");
/// Whether WebGL runs in software (SwiftShader, llvmpipe: no GPU). Multisampling there took
/// a frame from 29 to 46 ms at 10 streams (tools/view_cost.sh), so it is left off.
function softwareGl() {
  const gl = document.createElement("canvas").getContext("webgl");
  const info = gl && gl.getExtension("WEBGL_debug_renderer_info");
  return Boolean(info) && /swiftshader|llvmpipe|software/i.test(gl.getParameter(info.UNMASKED_RENDERER_WEBGL));
}
const renderer = new THREE.WebGLRenderer({ antialias: !softwareGl() });
renderer.setPixelRatio(window.devicePixelRatio);
host.appendChild(renderer.domElement);
const scene = new THREE.Scene();
scene.background = new THREE.Color(0x101418);
const camera = new THREE.PerspectiveCamera(50, 1, 0.05, 200);
camera.position.set(3.5, 2.5, 3.5);
const controls = new THREE.OrbitControls(camera, renderer.domElement);  // orbit, pan, zoom
controls.target.set(0, 0.9, 0);
controls.update();
const world = new THREE.Group();  // the capture's world frame in millimetres, turned so that its up is three's +y
scene.add(world);
scene.add(new THREE.GridHelper(20, 40, 0x3d444d, 0x262c33));
scene.add(new THREE.HemisphereLight(0xffffff, 0x202020, 1.0));

function resize() {
  const w = host.clientWidth, h = host.clientHeight;
  renderer.setSize(w, h);
  camera.aspect = w / Math.max(1, h);
  camera.updateProjectionMatrix();
}
window.addEventListener("resize", resize);
resize();

function setUpAxis(up) {  // 0 x, 1 y, 2 z: the world's up onto three's +y
  world.rotation.set(0, 0, 0);
  world.scale.setScalar(0.001);  // the states' millimetres onto three's metres
  if (up === 2) world.rotation.x = -Math.PI / 2;
  if (up === 0) world.rotation.z = Math.PI / 2;
}

// ---- One stream's objects ------------------------------------------------------------

function bones(colour, opacity) {
  const n = Math.max(0, skeleton.joints.length - 1);
  const geometry = new THREE.BufferGeometry();
  geometry.setAttribute("position", new THREE.BufferAttribute(new Float32Array(6 * n), 3));
  const material = new THREE.LineBasicMaterial({ color: colour, transparent: opacity < 1, opacity });
  return new THREE.LineSegments(geometry, material);
}

function makeStream() {
  const group = new THREE.Group();
  const now = bones(COLOURS.now, 1.0);
  const ghosts = [0.18, 0.26, 0.34, 0.42, 0.9].map((o) => bones(COLOURS.ghost, o));
  // 80 even triangles: a 12 x 8 UV sphere's 192 at 380 spheres (10 streams) held software
  // WebGL to 50 frames a second, this 60 (tools/view_cost.sh, docs/decisions.md).
  const sphereGeometry = new THREE.IcosahedronBufferGeometry(1, 1);
  const sphereMaterial = new THREE.MeshBasicMaterial({ color: COLOURS.sphere, transparent: true, opacity: 0.18,
                                                       depthWrite: false });
  const spheres = new THREE.InstancedMesh(sphereGeometry, sphereMaterial, skeleton.joints.length);
  const path = new THREE.Line(new THREE.BufferGeometry(), new THREE.LineBasicMaterial({ color: COLOURS.path }));
  group.add(now, spheres, path, ...ghosts);
  world.add(group);
  return { group, now, ghosts, spheres, path };
}

/// The bones of flat positions p (joint j at 3j..3j+2) into a LineSegments' buffer.
function placeBones(lines, p) {
  const out = lines.geometry.attributes.position.array;
  let i = 0;
  skeleton.parents.forEach((parent, j) => {
    if (parent < 0) return;
    for (const k of [parent, j]) for (let a = 0; a < 3; ++a) out[i++] = p[3 * k + a] || 0;
  });
  lines.geometry.attributes.position.needsUpdate = true;
  lines.geometry.computeBoundingSphere();
  lines.visible = p.length === 3 * skeleton.joints.length;
}

function placeSpheres(spheres, p, sd) {
  const m = new THREE.Matrix4(), s = new THREE.Vector3(), t = new THREE.Vector3(), q = new THREE.Quaternion();
  const count = Math.min(skeleton.joints.length, p.length / 3, sd.length / 3);
  for (let j = 0; j < count; ++j) {
    t.set(p[3 * j], p[3 * j + 1], p[3 * j + 2]);
    s.set(2 * sd[3 * j] + 1, 2 * sd[3 * j + 1] + 1, 2 * sd[3 * j + 2] + 1);  // +-2 std, mm (1 mm at least)
    spheres.setMatrixAt(j, m.compose(t, q, s));
  }
  spheres.count = count;
  spheres.instanceMatrix.needsUpdate = true;
}

function placePath(line, path, up) {
  const floor = Float32Array.from(path, (v, i) => (i % 3 === up ? 5 : v));  // on the floor (5 mm above)
  line.geometry.setAttribute("position", new THREE.BufferAttribute(floor, 3));
  line.geometry.computeBoundingSphere();
}

function drawStream(objects, s) {
  objects.group.visible = picked === "" || picked === s.stream;
  placeBones(objects.now, s.now_mm);
  objects.ghosts.forEach((g, i) => {
    const ghost = s.ghosts[s.ghosts.length - objects.ghosts.length + i];  // the horizon's is the last
    if (ghost) placeBones(g, ghost.p_mm);
    g.visible = Boolean(ghost);
  });
  const horizon = s.ghosts.length ? s.ghosts[s.ghosts.length - 1].p_mm : [];
  placeSpheres(objects.spheres, horizon, s.sd_mm);
  placePath(objects.path, s.path_mm, skeleton.up_axis);
}

// ---- The panel -----------------------------------------------------------------------

function card(s) {
  let el = document.getElementById("card-" + s.stream);
  if (!el) {
    el = document.createElement("div");
    el.id = "card-" + s.stream;
    el.className = "card";
    el.innerHTML = '<span class="status"></span><div class="name"></div><div class="row facts"></div>' +
                   '<div class="row error"></div><div class="bars"></div><canvas class="plot"></canvas>';
    document.getElementById("cards").appendChild(el);
    const option = document.createElement("option");
    option.value = option.textContent = s.stream;
    document.getElementById("picker").appendChild(option);
  }
  return el;
}

function fill(el, s) {
  el.classList.toggle("picked", picked === s.stream);
  const badge = el.querySelector(".status");
  badge.className = "status " + (STATUS_CSS[s.status] || "");
  badge.textContent = s.status;
  noteStatus(s, badge);
  el.dataset.status = s.status;
  el.querySelector(".name").textContent = s.stream;
  el.querySelector(".facts").textContent =
      `period ${s.period_s.toFixed(2)} s · speed ${s.speed_m_s.toFixed(2)} m/s · seq ${s.seq}`;
  el.querySelector(".error").textContent = s.error_deg === null ? "0.5 s error: not yet due"
      : `0.5 s error ${s.error_deg.toFixed(1)} deg (zero velocity ${s.zero_velocity_deg.toFixed(1)})`;
  const bars = el.querySelector(".bars"), top = Math.max(1e-9, ...s.style.map(Math.abs));
  while (bars.children.length < s.style.length) bars.appendChild(document.createElement("div")).className = "bar";
  s.style.forEach((w, i) => {
    bars.children[i].style.height = `${Math.round(100 * Math.abs(w) / top)}%`;
    bars.children[i].style.opacity = w < 0 ? 0.5 : 1.0;
  });
  if (s.history) plot(el.querySelector(".plot"), s.history);  // sent when it gained a point
}

/// A change of a stream's status, with the colour its badge took (read only on a change:
/// a computed style costs a style pass).
function noteStatus(s, badge) {
  if (!transitions.has(s.stream)) transitions.set(s.stream, []);
  const log = transitions.get(s.stream);
  if (log.length && log[log.length - 1].status === s.status) return;
  log.push({ seq: s.seq, status: s.status, colour: getComputedStyle(badge).backgroundColor });
  if (log.length > 64) log.shift();
}

/// The 0.5 s error (line) beside zero velocity (grey) over the last 10 s, newest at the right.
function plot(canvas, history) {
  const w = (canvas.width = canvas.clientWidth), h = (canvas.height = 60), g = canvas.getContext("2d");
  g.clearRect(0, 0, w, h);
  const top = Math.max(1, ...history.map((d) => Math.max(d[1], d[2])));
  for (const [column, colour] of [[2, "#6e7681"], [1, "#33ff66"]]) {
    g.strokeStyle = colour;
    g.beginPath();
    history.forEach((d, i) => {
      const x = w * (1 - d[0] / 10), y = h - (h - 4) * d[column] / top;
      i ? g.lineTo(x, y) : g.moveTo(x, y);
    });
    g.stroke();
  }
}

// ---- The state -----------------------------------------------------------------------

function draw(state) {
  const seen = new Set();
  for (const s of state.streams) {
    seen.add(s.stream);
    if (!drawn.has(s.stream)) drawn.set(s.stream, makeStream());
    drawStream(drawn.get(s.stream), s);
    fill(card(s), s);
  }
  for (const [id, objects] of drawn) {  // a stream the daemon no longer holds
    if (seen.has(id)) continue;
    world.remove(objects.group);
    drawn.delete(id);
    document.getElementById("card-" + id)?.remove();
    document.querySelector(`#picker option[value="${CSS.escape(id)}"]`)?.remove();
  }
  const anyPositions = state.streams.some((s) => s.now_mm.length > 0);
  document.getElementById("note").textContent = state.streams.length && !anyPositions
      ? "no positions: set the daemon's [forecast] outputs to include \"positions\" and \"positions_std\"" : "";
  counters.streams = state.streams.length;
  counters.drawn += 1;
  followed = state.streams.find((s) => s.stream === picked) || (state.streams.length === 1 ? state.streams[0] : null);
  follow(followed);
}

/// The view follows the picked stream (or the only one) as it walks: the orbit's target
/// moves to its root, and the camera with it, so the orbit the user chose is kept.
function follow(s) {
  if (!s || s.now_mm.length < 3) return;
  const root = new THREE.Vector3(s.now_mm[0], s.now_mm[1], s.now_mm[2]).applyMatrix4(world.matrixWorld);
  const step = root.sub(controls.target).multiplyScalar(0.1);  // a tenth of the way each state: smooth
  controls.target.add(step);
  camera.position.add(step);
}

let frames = 0, frameClock = performance.now();
function animate() {
  requestAnimationFrame(animate);
  if (waiting.length && skeleton && !paused) {
    const state = waiting.shift();
    lagMax = Math.max(lagMax, Date.now() - state.built_ms);
    draw(state);
  }
  controls.update();
  renderer.render(scene, camera);
  frames += 1;
}
requestAnimationFrame(animate);

document.getElementById("picker").addEventListener("change", (e) => { picked = e.target.value; });
document.getElementById("pause").addEventListener("change", (e) => { paused = e.target.checked; });

/// The screen box [left, top, right, bottom] (CSS pixels) of a LineSegments' points, or null.
function screenBox(lines) {
  if (!lines.visible) return null;
  const rect = renderer.domElement.getBoundingClientRect(), p = lines.geometry.attributes.position, v = new THREE.Vector3();
  const box = [Infinity, Infinity, -Infinity, -Infinity];
  for (let i = 0; i < p.count; ++i) {
    v.fromBufferAttribute(p, i).applyMatrix4(lines.matrixWorld).project(camera);
    const x = rect.left + ((v.x + 1) / 2) * rect.width, y = rect.top + ((1 - v.y) / 2) * rect.height;
    box[0] = Math.min(box[0], x), box[1] = Math.min(box[1], y), box[2] = Math.max(box[2], x), box[3] = Math.max(box[3], y);
  }
  return box;
}

window.phasecastView = {
  counters,
  ready: () => skeleton !== null,  // the bridge sent the bones
  transitions: () => Object.fromEntries(transitions),
  pause(on) { paused = document.getElementById("pause").checked = on; },
  /// The followed stream's bones now and its ghost at the horizon, as drawn last.
  regions() {
    const objects = followed && drawn.get(followed.stream);
    if (!objects) return null;
    scene.updateMatrixWorld();
    return { stream: followed.stream, seq: followed.seq, now: screenBox(objects.now), ghost: screenBox(objects.ghosts[objects.ghosts.length - 1]),
             canvas: [renderer.domElement.width, renderer.domElement.height] };
  },
};

// ---- The bridge ----------------------------------------------------------------------

const utf8 = new TextDecoder();
function connect() {
  const socket = new WebSocket(`ws://${location.host}/ws`);
  socket.binaryType = "arraybuffer";  // the states: binary frames of UTF-8 JSON (web_server.h says why)
  socket.onmessage = (event) => {
    const message = JSON.parse(typeof event.data === "string" ? event.data : utf8.decode(event.data));
    if (message.type === "skeleton") {
      skeleton = message;
      setUpAxis(message.up_axis);
    } else if (message.type === "state") {
      counters.received += 1;
      waiting.push(message);
      if (waiting.length > kWaiting) {  // the oldest not drawn: dropped
        waiting.shift();
        counters.skipped += 1;
      }
    }
  };
  socket.onclose = () => setTimeout(connect, 1000);  // the bridge restarted: again
  const report = setInterval(() => {
    const now = performance.now();
    counters.fps = Math.round((1000 * frames) / Math.max(1, now - frameClock));
    counters.clock_ms = Math.round(now);
    counters.lag_ms = lagMax;
    lagMax = 0;
    frames = 0;
    frameClock = now;
    const el = document.getElementById("counters");
    Object.entries(counters).forEach(([k, v]) => { el.dataset[k] = v; });
    el.textContent = `${counters.received} states received, ${counters.drawn} drawn, ${counters.skipped} skipped, ${counters.fps} frames/s, ` +
                     `${counters.lag_ms} ms behind at most`;
    if (socket.readyState === WebSocket.OPEN) socket.send(JSON.stringify({ type: "counters", ...counters }));
    else if (socket.readyState === WebSocket.CLOSED) clearInterval(report);
  }, 1000);
}
connect();
