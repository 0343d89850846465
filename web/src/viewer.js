// drivable's 3-D view: the labelled cloud and the grid of a `classify` output folder, served
// by `drivable view DIR` on localhost. Bundled (three.js included) into one static file.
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

  const view = document.getElementById("view");
  const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(window.devicePixelRatio);
  renderer.setSize(view.clientWidth, view.clientHeight);
  renderer.setClearColor(0x202020);
  view.appendChild(renderer.domElement);
  const scene = new THREE.Scene();
  const camera = new THREE.PerspectiveCamera(60, view.clientWidth / view.clientHeight, 0.01, 1000);
  camera.up.set(0, 0, 1);  // REP 103: z up
  const span = grid.resolution * Math.max(...grid.shape);
  camera.position.set(-0.4 * span, -0.5 * span, 0.45 * span);
  const controls = new OrbitControls(camera, renderer.domElement);
  controls.target.set(grid.origin[0] + span / 2, grid.origin[1] + span / 2, grid.z);
  controls.update();

  const layers = [0, 1, 2, 3].map((l) => pointsOfLabel(xyz, labels, l));
  layers.forEach((p) => scene.add(p));
  const mesh = gridMesh(grid, cells);
  scene.add(mesh);
  scene.add(new THREE.AxesHelper(0.5));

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
  window.addEventListener("resize", () => {
    camera.aspect = view.clientWidth / view.clientHeight;
    camera.updateProjectionMatrix();
    renderer.setSize(view.clientWidth, view.clientHeight);
    render();
  });
  render();
  status.textContent = "drawn";
  document.body.dataset.ready = "1";
}

main().catch((err) => {
  document.getElementById("status").textContent = `error: ${err.message}`;
  document.body.dataset.ready = "error";
});
