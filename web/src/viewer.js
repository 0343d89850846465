// drivable's 3-D view: the labelled cloud and the grid of a `classify` output folder, served
// by `drivable view DIR` on localhost; or, served by `drivable run --view`, the robot live over
// a websocket: the map as it grows, the newest sweep's cloud, and the current 2-D scan with the
// robot's pose (thesis Fig. 4.10). Bundled (three.js included) into one static file.
import * as THREE from "three";
import { OrbitControls } from "three/examples/jsm/controls/OrbitControls.js";

// the thesis' GUI colours (Fig. 4.5): unknown blue, drivable green, obstacle red, out of range black
const COLOURS = [[40, 80, 230], [30, 180, 60], [220, 30, 30], [0, 0, 0]];
const NAMES = ["unknown", "drivable", "obstacle", "out of range"];

async function load(name, kind) {
  const res = await fetch(`data/${name}`);
  if (!res.ok) throw new Error(`${name}: HTTP ${res.status}`);
  return kind === "json" ? res.json() : res.arrayBuffer();
}

function pointsOfLabel(xyz, labels, label) {
  const idx = [];
  for (let i = 0; i < labels.length; i++) if (labels[i] === label) idx.push(i);
  const pos = new Float32Array(idx.length * 3);
  idx.forEach((p, k) => pos.set(xyz.subarray(3 * p, 3 * p + 3), 3 * k));
  const geom = new THREE.BufferGeometry();
  geom.setAttribute("position", new THREE.BufferAttribute(pos, 3));
  const [r, g, b] = COLOURS[label];
  const mat = new THREE.PointsMaterial({ size: 0.02, color: new THREE.Color(r / 255, g / 255, b / 255) });
  const obj = new THREE.Points(geom, mat);
  obj.userData.count = idx.length;
  return obj;
}

function gridMesh(grid, cells) {
  const [h, w] = grid.shape;
  const data = new Uint8Array(h * w * 4);
  for (let i = 0; i < h * w; i++) {
    const label = cells[i] < COLOURS.length ? cells[i] : 0;  // anything else: unknown
    const [r, g, b] = COLOURS[label];
    data.set([r, g, b, label === 0 ? 40 : 150], 4 * i);
  }
  const tex = new THREE.DataTexture(data, w, h, THREE.RGBAFormat);
  tex.magFilter = THREE.NearestFilter;
  tex.needsUpdate = true;
  const sx = w * grid.resolution, sy = h * grid.resolution;
  const mesh = new THREE.Mesh(new THREE.PlaneGeometry(sx, sy),
    new THREE.MeshBasicMaterial({ map: tex, transparent: true, depthWrite: false }));
  mesh.position.set(grid.origin[0] + sx / 2, grid.origin[1] + sy / 2, grid.z);
  return mesh;
}

async function main() {
  const status = document.getElementById("status");
  const [summary, grid, xyzBuf, labBuf, cellBuf] = await Promise.all([
    load("summary.json", "json"), load("grid.json", "json"),
    load("points.bin"), load("labels.bin"), load("grid_labels.bin")]);
  const xyz = new Float32Array(xyzBuf), labels = new Uint8Array(labBuf);
  const cells = new Uint8Array(cellBuf);  // one label per grid cell, row by row

  const { renderer, scene, camera, controls } = setup();
  const span = grid.resolution * Math.max(...grid.shape);
  camera.position.set(-0.4 * span, -0.5 * span, 0.45 * span);
  controls.target.set(grid.origin[0] + span / 2, grid.origin[1] + span / 2, grid.z);
  controls.update();

  const layers = [0, 1, 2, 3].map((l) => pointsOfLabel(xyz, labels, l));
  layers.forEach((p) => scene.add(p));
  const mesh = gridMesh(grid, cells);
  scene.add(mesh);

  const toggles = document.getElementById("toggles");
  const drawn = document.getElementById("drawn");
  const count = () => layers.reduce((n, p) => n + (p.visible ? p.userData.count : 0), 0);
  const render = () => {
    renderer.render(scene, camera);
    drawn.textContent = String(count());
    drawn.dataset.drawn = String(count());
  };
  NAMES.forEach((name, l) => {
    const lab = document.createElement("label");
    const box = document.createElement("input");
    box.type = "checkbox"; box.checked = true; box.id = `show-${l}`;
    box.onchange = () => { layers[l].visible = box.checked; render(); };
    lab.append(box, ` ${name} (${layers[l].userData.count})`);
    lab.style.color = `rgb(${COLOURS[l].join(",")})`;
    toggles.append(lab, document.createElement("br"));
  });
  const gbox = document.createElement("input");
  gbox.type = "checkbox"; gbox.checked = true; gbox.id = "show-grid";
  gbox.onchange = () => { mesh.visible = gbox.checked; render(); };
  const glab = document.createElement("label");
  glab.append(gbox, " grid cells");
  toggles.append(glab);

  const rows = [["input", summary.input], ["method", summary.method], ["profile", summary.profile],
    ["readings", summary.readings]];
  for (const [k, v] of Object.entries(summary.reading_labels || {})) rows.push([k, v]);
  // text only: the input's file name is the user's, and a name may look like HTML
  const table = document.getElementById("summary");
  for (const [k, v] of rows) {
    const tr = table.insertRow();
    tr.insertCell().textContent = String(k);
    tr.insertCell().textContent = String(v);
  }
  controls.addEventListener("change", render);
  window.addEventListener("resize", render);  // setup() resizes the renderer first
  render();
  status.textContent = "drawn";
  document.body.dataset.ready = "1";
}

// ---------------------------------------------------------------------------- live
// A message from `drivable run --view`: 4 bytes little-endian, the JSON header's length; the
// header ({kind, ...}); its payload (see src/drivable/runtime/live_view.py).
function unpack(buf) {
  const n = new DataView(buf).getUint32(0, true);
  const header = JSON.parse(new TextDecoder().decode(new Uint8Array(buf, 4, n)));
  return [header, buf.slice(4 + n)];
}

function setup() {
  const view = document.getElementById("view");
  const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(window.devicePixelRatio);
  renderer.setSize(view.clientWidth, view.clientHeight);
  renderer.setClearColor(0x202020);
  view.appendChild(renderer.domElement);
  const scene = new THREE.Scene();
  const camera = new THREE.PerspectiveCamera(60, view.clientWidth / view.clientHeight, 0.01, 1000);
  camera.up.set(0, 0, 1);  // REP 103: z up
  const controls = new OrbitControls(camera, renderer.domElement);
  scene.add(new THREE.AxesHelper(0.5));
  window.addEventListener("resize", () => {
    camera.aspect = view.clientWidth / view.clientHeight;
    camera.updateProjectionMatrix();
    renderer.setSize(view.clientWidth, view.clientHeight);
    renderer.render(scene, camera);
  });
  return { renderer, scene, camera, controls };
}

function replace(scene, old, made) {
  if (old) {
    scene.remove(old);
    old.traverse((o) => { if (o.geometry) o.geometry.dispose(); if (o.material) o.material.dispose(); });
  }
  scene.add(made);
  return made;
}

function live() {
  const status = document.getElementById("status");
  const { renderer, scene, camera, controls } = setup();
  const shown = { map: null, cloud: null, scan: null, robot: null };
  const seen = { sweeps: [], scans: 0, maps: 0 };
  let framed = false;
  const render = () => renderer.render(scene, camera);
  controls.addEventListener("change", render);
  const body = document.body;
  document.getElementById("toggles").textContent =
    "live: the map, the newest sweep, the current scan (yellow) and the robot (white)";

  const onMap = (h, payload) => {
    shown.map = replace(scene, shown.map, gridMesh(h, new Uint8Array(payload)));
    seen.maps += 1;
    if (!framed) {  // the camera once, over the first map; the user moves it after
      const span = h.resolution * Math.max(...h.shape);
      const cx = h.origin[0] + (h.resolution * h.shape[1]) / 2, cy = h.origin[1] + (h.resolution * h.shape[0]) / 2;
      camera.position.set(cx - 0.6 * span, cy - 0.7 * span, 0.6 * span);
      controls.target.set(cx, cy, 0);
      controls.update();
      framed = true;
    }
    body.dataset.maps = String(seen.maps);
    body.dataset.mapSweeps = String(h.sweeps);
  };
  const onCloud = (h, payload) => {
    const xyz = new Float32Array(payload, 0, 3 * h.count);
    const labels = new Uint8Array(payload, 12 * h.count, h.count);
    const group = new THREE.Group();
    [0, 1, 2, 3].forEach((l) => group.add(pointsOfLabel(xyz, labels, l)));
    shown.cloud = replace(scene, shown.cloud, group);
    if (!seen.sweeps.includes(h.sweep)) seen.sweeps.push(h.sweep);
    body.dataset.sweeps = seen.sweeps.join(",");
    document.getElementById("drawn").textContent = String(h.count);
    document.getElementById("drawn").dataset.drawn = String(h.count);
  };
  const onScan = (h, payload) => {
    const xyz = new Float32Array(payload);
    const geom = new THREE.BufferGeometry();
    geom.setAttribute("position", new THREE.BufferAttribute(xyz, 3));
    const line = new THREE.Points(geom, new THREE.PointsMaterial({ size: 0.06, color: 0xffee00 }));
    shown.scan = replace(scene, shown.scan, line);
    const [x, y, yaw] = h.pose;
    const robot = new THREE.Mesh(new THREE.ConeGeometry(0.12, 0.4, 12),
      new THREE.MeshBasicMaterial({ color: 0xffffff }));
    robot.rotation.z = yaw - Math.PI / 2;  // the cone's tip along the robot's heading
    robot.position.set(x, y, 0.05);
    shown.robot = replace(scene, shown.robot, robot);
    seen.scans += 1;
    body.dataset.scans = String(seen.scans);
  };
  const handlers = { map: onMap, cloud: onCloud, scan: onScan };
  const socket = new WebSocket(`ws://${location.host}/ws`);
  socket.binaryType = "arraybuffer";
  socket.onopen = () => { status.textContent = "live"; body.dataset.ready = "1"; };
  socket.onmessage = (event) => {
    const [header, payload] = unpack(event.data);
    const handle = handlers[header.kind];
    if (handle) handle(header, payload);
    status.textContent = `live: ${seen.sweeps.length} sweeps, ${seen.scans} scans`;
    render();
  };
  socket.onclose = () => { status.textContent = "the robot stopped"; body.dataset.closed = "1"; };
}

async function start() {
  // the live server answers data/mode with "live"; drivable view's has no such file
  const mode = await fetch("data/mode").then((r) => (r.ok ? r.text() : "static"), () => "static");
  if (mode.trim() === "live") return live();
  return main();
}

start().catch((err) => {
  document.getElementById("status").textContent = `error: ${err.message}`;
  document.body.dataset.ready = "error";
});
