// The quadfmu view: a three.js scene of the vehicles (ENU: x east, y north, z up, as quad.fmu's
// outputs), a HUD and small plots; live from /events (server-sent events) or a replay of
// /replay.json. Everything it loads comes from the local server: no network is needed.
import * as THREE from 'three';
import { OrbitControls } from '/static/OrbitControls.js';

const COLOURS = ['#ff7f0e', '#1f77b4', '#2ca02c', '#d62728', '#9467bd', '#8c564b', '#e377c2', '#17becf'];
const PLOT_COLOURS = ['#d62728', '#2ca02c', '#1f77b4', '#9467bd'];
const WINDOW = 30; // s of history in the plots
const TRAIL = 4000; // points of trail per vehicle (live)
const DEG = 180 / Math.PI;
const SPIN_TURNS = 4; // rotor turns a second drawn at full speed (true speeds would only alias)

const params = new URLSearchParams(location.search);
const $ = (id) => document.getElementById(id);
const config = await (await fetch('/scene.json')).json();

// The hook tests and scripts read: frames drawn, each vehicle's state and where it is on the screen.
const hook = { frames: 0, messages: 0, ready: false, mode: config.mode, time: null };
window.quadview = hook;

THREE.Object3D.DEFAULT_UP.set(0, 0, 1);
const canvas = $('scene');
// Software WebGL (SwiftShader, llvmpipe: no GPU) draws every pixel on the CPU, the CPU the flight
// runs on: there, no multisampling, a quarter of the pixels, and at most 10 frames a second.
function softwareWebGL() {
  const gl = document.createElement('canvas').getContext('webgl2');
  const info = gl && gl.getExtension('WEBGL_debug_renderer_info');
  const name = info ? String(gl.getParameter(info.UNMASKED_RENDERER_WEBGL)) : '';
  gl?.getExtension('WEBGL_lose_context')?.loseContext();
  return /swiftshader|llvmpipe|software/i.test(name);
}
const SOFTWARE = softwareWebGL();
const FRAME_MS = SOFTWARE ? 100 : 0;  // the shortest time between two drawn frames
const renderer = new THREE.WebGLRenderer({ canvas, antialias: !SOFTWARE, preserveDrawingBuffer: true });
renderer.setPixelRatio((SOFTWARE ? 0.5 : 1) * window.devicePixelRatio);
const scene = new THREE.Scene();
scene.background = new THREE.Color('#dfe6ee');
scene.add(new THREE.HemisphereLight('#ffffff', '#667766', 2.2));
const sun = new THREE.DirectionalLight('#ffffff', 1.5);
sun.position.set(3, -4, 10);
scene.add(sun);
// ?camera=X,Y,Z&target=X,Y,Z (m, ENU): where the camera starts and what it looks at; when it
// follows, it keeps that offset from the vehicle.
function vectorParam(name, fallback) {
  const v = (params.get(name) || '').split(',').map(Number);
  return v.length === 3 && v.every(Number.isFinite) ? new THREE.Vector3(...v) : fallback;
}
const startTarget = vectorParam('target', new THREE.Vector3(0, 0, 0.5));
const startOffset = vectorParam('camera', new THREE.Vector3(-2.2, -3.2, 2.2)).sub(startTarget);
const camera = new THREE.PerspectiveCamera(50, 1, 0.02, 2000);
camera.position.copy(startTarget).add(startOffset);
const controls = new OrbitControls(camera, canvas);
controls.target.copy(startTarget);
controls.update();

function label(text, colour, size) {
  const c = document.createElement('canvas');
  c.width = c.height = 64;
  const g = c.getContext('2d');
  g.font = 'bold 48px sans-serif';
  g.fillStyle = colour;
  g.textAlign = 'center';
  g.textBaseline = 'middle';
  g.fillText(text, 32, 34);
  const sprite = new THREE.Sprite(new THREE.SpriteMaterial({ map: new THREE.CanvasTexture(c), depthWrite: false }));
  sprite.scale.set(size, size, 1);
  return sprite;
}

// --- the world: ground, grid, north and east, home ---------------------------------------------
// The ground: one textured plane, a 10 m tile of 1 m cells repeated. (Long grid lines would be
// simpler, but software WebGL drops a line that starts behind the camera.)
function groundTexture() {
  const c = document.createElement('canvas');
  c.width = c.height = 1000;
  const g = c.getContext('2d');
  g.fillStyle = '#cfd9c8';
  g.fillRect(0, 0, 1000, 1000);
  g.strokeStyle = '#a3b09f';
  g.lineWidth = 3;
  for (let k = 0; k < 1000; k += 100) {
    g.beginPath(); g.moveTo(k, 0); g.lineTo(k, 1000); g.moveTo(0, k); g.lineTo(1000, k); g.stroke();
  }
  g.strokeStyle = '#71806e';
  g.lineWidth = 8;
  g.strokeRect(0, 0, 1000, 1000);
  const texture = new THREE.CanvasTexture(c);
  texture.wrapS = texture.wrapT = THREE.RepeatWrapping;
  texture.repeat.set(GROUND / 10, GROUND / 10);
  texture.anisotropy = renderer.capabilities.getMaxAnisotropy();
  texture.colorSpace = THREE.SRGBColorSpace;
  return texture;
}
const GROUND = 400; // m, centred on home
const ground = new THREE.Mesh(new THREE.PlaneGeometry(GROUND, GROUND), new THREE.MeshBasicMaterial({ map: groundTexture() }));
ground.position.z = -0.003;
scene.add(ground);
const north = new THREE.ArrowHelper(new THREE.Vector3(0, 1, 0), new THREE.Vector3(0, 0, 0.002), 4, '#2a7a2a', 0.3, 0.15);
const east = new THREE.ArrowHelper(new THREE.Vector3(1, 0, 0), new THREE.Vector3(0, 0, 0.002), 4, '#a02a2a', 0.3, 0.15);
scene.add(north, east);
const n = label('N', '#2a7a2a', 0.7); n.position.set(0, 4.5, 0.3); scene.add(n);
const e = label('E', '#a02a2a', 0.7); e.position.set(4.5, 0, 0.3); scene.add(e);
const home = new THREE.Mesh(new THREE.RingGeometry(0.25, 0.32, 40), new THREE.MeshBasicMaterial({ color: '#444' }));
home.position.z = 0.001;
scene.add(home);
const h = label('H', '#444', 0.45); h.position.set(0.45, -0.45, 0.2); scene.add(h);

// --- the vehicles --------------------------------------------------------------------------
function makeVehicle(geometry, index) {
  const colour = COLOURS[index % COLOURS.length];
  const arm = geometry.arm;
  const body = new THREE.MeshBasicMaterial({ color: colour });
  const group = new THREE.Group();
  group.rotation.order = 'ZYX'; // quad.fmu: B = Rz(psi) Ry(theta) Rx(phi)
  const hub = new THREE.Mesh(new THREE.BoxGeometry(arm * 0.8, arm * 0.6, arm * 0.3), body);
  group.add(hub);
  const nose = new THREE.Mesh(new THREE.ConeGeometry(arm * 0.09, arm * 0.3, 12), new THREE.MeshBasicMaterial({ color: '#d00' }));
  nose.rotation.z = -Math.PI / 2; // the cone points along +y; the nose along body +x
  nose.position.x = arm * 0.55;
  group.add(nose);
  const rotors = [];
  for (const r of geometry.rotors) {
    const length = Math.hypot(r.x, r.y);
    const beam = new THREE.Mesh(new THREE.BoxGeometry(length, arm * 0.09, arm * 0.07), body);
    beam.position.set(r.x / 2, r.y / 2, 0);
    beam.rotation.z = Math.atan2(r.y, r.x);
    group.add(beam);
    const disc = new THREE.Mesh(new THREE.CylinderGeometry(geometry.rotor_radius, geometry.rotor_radius, arm * 0.02, 32),
      new THREE.MeshLambertMaterial({ color: '#888', transparent: true, opacity: 0.55 }));
    disc.rotation.x = Math.PI / 2; // the cylinder's axis is y; a rotor's is body z
    const spinner = new THREE.Group();
    spinner.position.set(r.x, r.y, arm * 0.17);
    spinner.add(disc);
    const blade = new THREE.Mesh(new THREE.BoxGeometry(geometry.rotor_radius * 1.9, arm * 0.06, arm * 0.02),
      new THREE.MeshLambertMaterial({ color: '#333' }));
    blade.position.z = arm * 0.02;
    spinner.add(blade);
    group.add(spinner);
    rotors.push({ spinner, disc, spin: r.spin, angle: 0 });
  }
  const axes = [[1, 0, 0, '#e00000'], [0, 1, 0, '#00a000'], [0, 0, 1, '#0000e0']].map(([x, y, z, c]) =>
    new THREE.ArrowHelper(new THREE.Vector3(x, y, z), new THREE.Vector3(), arm * 1.7, c, arm * 0.3, arm * 0.15));
  axes.forEach((a) => group.add(a));
  scene.add(group);
  const trailGeometry = new THREE.BufferGeometry();
  const trailPoints = new Float32Array(TRAIL * 3);
  trailGeometry.setAttribute('position', new THREE.BufferAttribute(trailPoints, 3));
  trailGeometry.setDrawRange(0, 0);
  // lighter than the body, so the body's own colour marks where the vehicle is (docs/view.md)
  const trail = new THREE.Line(trailGeometry, new THREE.LineBasicMaterial({ color: new THREE.Color(colour).lerp(new THREE.Color('#ffffff'), 0.5) }));
  trail.frustumCulled = false;
  scene.add(trail);
  const wind = new THREE.ArrowHelper(new THREE.Vector3(1, 0, 0), new THREE.Vector3(), 1, '#00b5c8', 0.2, 0.1);
  wind.visible = false;
  scene.add(wind);
  const target = new THREE.Mesh(new THREE.OctahedronGeometry(arm * 0.35),
    new THREE.MeshBasicMaterial({ color: colour, wireframe: true }));
  target.visible = false;
  scene.add(target);
  return { index, geometry, colour, group, rotors, trail, trailGeometry, wind, target, state: null,
    history: [], rtf: [], trailPoints, trailCount: 0, lastT: -Infinity };
}

const vehicles = config.vehicles.map(makeVehicle);
const select = $('vehicle');
vehicles.forEach((v, i) => select.add(new Option(v.geometry.name ? `${i}: ${v.geometry.name}` : `vehicle ${i}`, i)));
select.hidden = vehicles.length < 2;
let followed = Math.min(Number(params.get('vehicle') || 0), vehicles.length - 1);
select.value = followed;
const follow = $('follow');
follow.checked = params.get('follow') !== '0';
$('title').textContent = config.title || 'quadfmu';
const meanWind = config.wind || [0, 0, 0];
const rotorColour = new THREE.Color();

function place(v, s) {
  v.state = s;
  v.group.position.set(s.x, s.y, s.z);
  v.group.rotation.set(s.phi, s.theta, s.psi);
  const omegas = [s.omega1_out, s.omega2_out, s.omega3_out, s.omega4_out];
  v.rotors.forEach((r, i) => {
    const share = Math.min(1, Math.max(0, (omegas[i] || 0) / v.geometry.omega_max));
    rotorColour.setHSL(0.62 + 0.2 * share, share > 0.01 ? 0.85 : 0, 0.35 + 0.25 * share);
    r.disc.material.color.copy(rotorColour);
    r.share = share;
  });
  const w = [meanWind[0] + (s.gust_x || 0), meanWind[1] + (s.gust_y || 0), meanWind[2] + (s.gust_z || 0)];
  const speed = Math.hypot(...w);
  v.wind.visible = speed > 0.01;
  if (v.wind.visible) {
    const length = Math.min(3, 0.25 * speed + 0.3);
    v.wind.position.set(s.x - w[0] / speed * length, s.y - w[1] / speed * length, s.z + v.geometry.arm * 2.5);
    v.wind.setDirection(new THREE.Vector3(w[0] / speed, w[1] / speed, w[2] / speed));
    v.wind.setLength(length, 0.2, 0.1);
  }
  v.target.visible = Array.isArray(s.target);
  if (v.target.visible) v.target.position.set(...s.target);
}

function spin(v, dt) {
  for (const r of v.rotors) {
    r.angle += r.spin * -1 * (r.share || 0) * SPIN_TURNS * 2 * Math.PI * dt; // clockwise from above: -z
    r.spinner.rotation.z = r.angle;
  }
}

// --- HUD and plots ---------------------------------------------------------------------------
function fixed(x, digits) { return x === null || x === undefined || Number.isNaN(x) ? '–' : x.toFixed(digits); }

function showHud(v, rtf) {
  const s = v.state;
  if (!s) return;
  $('hud-time').textContent = `${fixed(s.t ?? s.time, 2)} s`;
  $('hud-rtf').textContent = rtf === null ? '–' : `${fixed(rtf, 2)}× real time`;
  $('hud-height').textContent = `${fixed(s.z, 2)} m`;
  $('hud-attitude').textContent = `${fixed(s.phi * DEG, 1)}° ${fixed(s.theta * DEG, 1)}° ${fixed(s.psi * DEG, 1)}°`;
  const armed = s.armed === undefined || s.armed === null ? '' : (s.armed ? 'armed' : 'disarmed');
  $('hud-mode').textContent = [s.mode, armed].filter(Boolean).join(', ') || '–';
}

function plot(id, rows, columns, now) {
  const c = $(id);
  const g = c.getContext('2d');
  g.clearRect(0, 0, c.width, c.height);
  if (rows.length < 2) return;
  let lo = Infinity, hi = -Infinity;
  for (const row of rows) for (const k of columns) { const y = row[k]; if (y !== null && y !== undefined) { lo = Math.min(lo, y); hi = Math.max(hi, y); } }
  if (!(hi >= lo)) return;
  if (hi - lo < 1e-6) { hi += 0.5; lo -= 0.5; }
  const pad = (hi - lo) * 0.08;
  lo -= pad; hi += pad;
  const start = Math.max(rows[0].t, now - WINDOW);
  const X = (t) => (t - start) / Math.max(now - start, 1) * c.width;
  const Y = (y) => c.height - (y - lo) / (hi - lo) * c.height;
  g.strokeStyle = '#ddd';
  if (lo < 0 && hi > 0) { g.beginPath(); g.moveTo(0, Y(0)); g.lineTo(c.width, Y(0)); g.stroke(); }
  columns.forEach((k, j) => {
    g.strokeStyle = columns.length === 1 ? '#1f77b4' : PLOT_COLOURS[j];
    g.beginPath();
    rows.forEach((row, i) => { const y = row[k] ?? 0; if (i) g.lineTo(X(row.t), Y(y)); else g.moveTo(X(row.t), Y(y)); });
    g.stroke();
  });
  g.fillStyle = '#666';
  g.font = '10px sans-serif';
  g.fillText(hi.toFixed(1), 2, 10);
  g.fillText(lo.toFixed(1), 2, c.height - 3);
}

function showPlots(rows, now) {
  plot('plot-height', rows, ['z'], now);
  plot('plot-attitude', rows, ['roll', 'pitch', 'yaw'], now);
  plot('plot-rotors', rows, ['w1', 'w2', 'w3', 'w4'], now);
}

function row(t, s) {
  return { t, z: s.z, roll: s.phi * DEG, pitch: s.theta * DEG, yaw: s.psi * DEG, w1: s.omega1_out, w2: s.omega2_out,
    w3: s.omega3_out, w4: s.omega4_out };
}

// --- the camera --------------------------------------------------------------------------------
const followedAt = new THREE.Vector3();
let followStarted = false;
let following = false; // the camera moves with the vehicle: not a change that asks for another frame
function moveCamera() {
  const v = vehicles[followed];
  if (!v.state) return;
  following = true;
  const p = v.group.position;
  if (follow.checked && followStarted) {
    const d = p.clone().sub(followedAt);
    camera.position.add(d);
    controls.target.add(d);
    controls.update();
  } else if (follow.checked) {
    camera.position.sub(controls.target).add(p); // the offset the user chose, from the vehicle
    controls.target.copy(p);
    controls.update();
  }
  followStarted = follow.checked;
  followedAt.copy(p);
  following = false;
}
select.addEventListener('change', () => { followed = Number(select.value); followStarted = false; dirty = true; });
follow.addEventListener('change', () => { followStarted = false; dirty = true; });

let dirty = true;
controls.addEventListener('change', () => { if (!following) dirty = true; });

function resize() {
  const w = canvas.clientWidth, hgt = canvas.clientHeight;
  if (canvas.width !== Math.floor(w * renderer.getPixelRatio()) || canvas.height !== Math.floor(hgt * renderer.getPixelRatio())) {
    renderer.setSize(w, hgt, false);
    camera.aspect = w / hgt;
    camera.updateProjectionMatrix();
    dirty = true;
  }
}

function onScreen(v) {
  const p = v.group.position.clone().project(camera);
  return { x: (p.x + 1) / 2 * canvas.clientWidth, y: (1 - p.y) / 2 * canvas.clientHeight, visible: Math.abs(p.z) < 1 };
}
// Where vehicle i was in the last frame drawn (CSS px from the canvas's top left), and its state then.
hook.drawn = (i) => vehicles[i].drawn;
hook.state = (i) => vehicles[i].state;
hook.colour = (i) => vehicles[i].colour;

// --- live ------------------------------------------------------------------------------------
function live() {
  const stream = new EventSource('/events');
  stream.onopen = () => { $('status').textContent = 'live'; };
  stream.onerror = () => { $('status').textContent = 'disconnected: the flight has ended or the server is gone'; };
  stream.onmessage = (event) => {
    const message = JSON.parse(event.data);
    hook.messages += 1;
    message.vehicles.forEach((s, i) => {
      if (!s || i >= vehicles.length) return;
      const v = vehicles[i];
      if (s.t < v.lastT) { v.history = []; v.rtf = []; v.trailCount = 0; } // a new flight from t = 0
      v.lastT = s.t;
      place(v, s);
      v.history.push(row(s.t, s));
      while (v.history.length && v.history[0].t < s.t - WINDOW) v.history.shift();
      v.rtf.push([s.wall, s.t]);
      while (v.rtf.length > 2 && v.rtf[0][0] < s.wall - 2) v.rtf.shift();
      const k = v.trailCount;
      const last = k ? v.trailPoints.subarray(3 * (k - 1), 3 * k) : null;
      if (!last || Math.hypot(s.x - last[0], s.y - last[1], s.z - last[2]) > 0.01) {
        if (k === TRAIL) { v.trailPoints.copyWithin(0, 3); v.trailCount -= 1; }
        v.trailPoints.set([s.x, s.y, s.z], 3 * v.trailCount);
        v.trailCount += 1;
        v.trailGeometry.attributes.position.needsUpdate = true;
        v.trailGeometry.setDrawRange(0, v.trailCount);
      }
    });
    const v = vehicles[followed];
    if (v.state) {
      const [first, lastRtf] = [v.rtf[0], v.rtf[v.rtf.length - 1]];
      const rtf = v.rtf.length > 1 && lastRtf[0] > first[0] ? (lastRtf[1] - first[1]) / (lastRtf[0] - first[0]) : null;
      showHud(v, rtf);
      plotsDue = true;
      hook.time = v.state.t;
    }
    dirty = true;
  };
}

// --- replay ----------------------------------------------------------------------------------
let replay = null;
let playing = true;
let cursor = 0;
const slider = $('slider');

function sampleAt(series, t) {
  const times = series.time;
  let lo = 0, hi = times.length - 1;
  if (t <= times[0]) return 0;
  if (t >= times[hi]) return hi;
  while (hi - lo > 1) { const mid = (lo + hi) >> 1; if (times[mid] <= t) lo = mid; else hi = mid; }
  return lo;
}

function stateOf(series, i) {
  const s = {};
  for (const k of Object.keys(series)) if (Array.isArray(series[k])) s[k] = series[k][i];
  s.t = s.time;
  return s;
}

function showReplay() {
  vehicles.forEach((v, j) => {
    const series = replay.vehicles[j];
    const i = sampleAt(series, cursor);
    place(v, stateOf(series, i));
    v.trailGeometry.setDrawRange(0, i + 1);
  });
  const series = replay.vehicles[followed];
  const i = sampleAt(series, cursor);
  let first = sampleAt(series, cursor - WINDOW);
  const step = Math.max(1, Math.floor((i - first) / 600));
  const rows = [];
  for (let k = first; k <= i; k += step) rows.push(row(series.time[k], stateOf(series, k)));
  showHud(vehicles[followed], null);
  $('hud-rtf').textContent = playing ? 'replay, 1× real time' : 'replay, paused';
  showPlots(rows, cursor);
  $('replay-time').textContent = `${cursor.toFixed(2)} / ${replay.end.toFixed(2)} s`;
  slider.value = Math.round((cursor - replay.start) / Math.max(replay.end - replay.start, 1e-9) * 1000);
  hook.time = cursor;
  dirty = true;
}

async function startReplay() {
  replay = await (await fetch('/replay.json')).json();
  vehicles.forEach((v, j) => {
    const s = replay.vehicles[j];
    const points = new Float32Array(s.time.length * 3);
    s.time.forEach((_, i) => points.set([s.x[i], s.y[i], s.z[i]], 3 * i));
    v.trailGeometry.setAttribute('position', new THREE.BufferAttribute(points, 3));
  });
  cursor = replay.start;
  $('replay').hidden = false;
  $('status').textContent = `replay of ${replay.file}${replay.run !== null ? `, run ${replay.run}` : ''}`;
  const play = $('play');
  play.addEventListener('click', () => {
    if (!playing && cursor >= replay.end) cursor = replay.start;
    playing = !playing;
    play.textContent = playing ? 'pause' : 'play';
    showReplay();
  });
  slider.addEventListener('input', () => {
    cursor = replay.start + Number(slider.value) / 1000 * (replay.end - replay.start);
    showReplay();
  });
  if (params.get('play') === '0') { playing = false; play.textContent = 'play'; }
  showReplay();
}

// --- the frame loop --------------------------------------------------------------------------
let previous = performance.now();
let drawnAt = previous;
let plotsDue = false;  // new live data: the plots are drawn with the next frame
function frame(now) {
  const dt = Math.min(0.1, (now - previous) / 1000);
  previous = now;
  resize();
  if (replay && playing) {
    cursor = Math.min(replay.end, cursor + dt);
    if (cursor >= replay.end) { playing = false; $('play').textContent = 'play'; }
    showReplay();
  }
  if (dirty && now - drawnAt >= FRAME_MS) {
    const sinceDrawn = Math.min(0.1, (now - drawnAt) / 1000);
    drawnAt = now;
    vehicles.forEach((v) => spin(v, sinceDrawn));
    moveCamera();
    renderer.render(scene, camera);
    vehicles.forEach((v) => { v.drawn = { ...onScreen(v), state: v.state }; });
    if (plotsDue && vehicles[followed].state) showPlots(vehicles[followed].history, vehicles[followed].state.t);
    plotsDue = false;
    hook.frames += 1;
    dirty = false;
  }
  requestAnimationFrame(frame);
}

if (config.mode === 'live') live(); else await startReplay();
hook.ready = true;
requestAnimationFrame(frame);
