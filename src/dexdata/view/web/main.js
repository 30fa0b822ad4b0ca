// dexdata release viewer (docs/viewer.md): lists a release's demonstrations and plays one with three.js.
// Server mode reads /api/*; static mode (dexdata view --static) reads data/demos.json and data/demos/<n>.json.
// Test hook: #status carries data-state, data-frame, data-frames-played, data-errors, data-demo;
// the query ?demo=<id>&play=1 (or ?first=1&play=1) picks and plays a demonstration at load.
import * as THREE from "three";
import { GLTFLoader } from "three/examples/jsm/loaders/GLTFLoader.js";
import { OrbitControls } from "three/examples/jsm/controls/OrbitControls.js";

const mode = document.querySelector('meta[name="dexview-mode"]').content;
const status = document.getElementById("status");
const errors = [];
function recordError(msg) {
  errors.push(String(msg));
  status.dataset.errors = errors.join(" | ");
}
const origError = console.error.bind(console);
console.error = (...args) => { recordError(args.join(" ")); origError(...args); };
window.addEventListener("error", (e) => recordError(e.message));
window.addEventListener("unhandledrejection", (e) => recordError(e.reason && e.reason.message ? e.reason.message : e.reason));

function showError(msg) {
  const box = document.getElementById("error");
  box.style.display = "block";
  box.textContent = msg;
  status.dataset.state = "error";
  status.dataset.message = msg;
}

async function getJSON(url) {
  const r = await fetch(url);
  let body;
  try { body = await r.json(); } catch (e) { throw new Error(`${url}: HTTP ${r.status}, not JSON`); }
  if (!r.ok || body.error) throw new Error(body.error || `${url}: HTTP ${r.status}`);
  return body;
}

// ---- data source (server or static) ----
let staticRows = null;
const FILTERS = ["task", "hand", "object_id", "split", "round", "outcome"];
async function releaseInfo() {
  return getJSON(mode === "static" ? "data/release.json" : "api/release");
}
async function listDemos(filters) {
  if (mode !== "static") {
    const q = new URLSearchParams(filters);
    return getJSON(`api/demos?${q}`);
  }
  if (staticRows === null) staticRows = await getJSON("data/demos.json");
  const rows = staticRows.rows.filter((r) => Object.entries(filters).every(([k, v]) => !v || String(r[k]) === v));
  return { total: rows.length, rows, choices: staticRows.choices };
}
function sceneUrl(row) {
  return mode === "static" ? `data/demos/${row.file}` : `api/demo?id=${encodeURIComponent(row.demo_id)}`;
}

// ---- three.js scene ----
const holder = document.getElementById("canvas");
const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(1);
holder.appendChild(renderer.domElement);
const scene = new THREE.Scene();
scene.background = new THREE.Color(0xf4f4f4);
const camera = new THREE.PerspectiveCamera(40, 1, 0.005, 20);
camera.up.set(0, 0, 1);
camera.position.set(0.45, -0.45, 0.35);
const controls = new OrbitControls(camera, renderer.domElement);
controls.target.set(0, 0, 0.08);
scene.add(new THREE.HemisphereLight(0xffffff, 0x666666, 2.2));
const sun = new THREE.DirectionalLight(0xffffff, 1.6);
sun.position.set(1, -1, 2);
scene.add(sun);
const table = new THREE.Mesh(new THREE.PlaneGeometry(1.2, 1.2), new THREE.MeshStandardMaterial({ color: 0xb9a98f }));
scene.add(table);
const grid = new THREE.GridHelper(1.2, 12, 0x888888, 0xaaaaaa);
grid.rotation.x = Math.PI / 2;
grid.position.z = 0.0005;
scene.add(grid);

function resize() {
  const w = holder.clientWidth, h = holder.clientHeight;
  renderer.setSize(w, h);
  camera.aspect = w / Math.max(h, 1);
  camera.updateProjectionMatrix();
  render();
}
function render() { renderer.render(scene, camera); }
window.addEventListener("resize", resize);
controls.addEventListener("change", render);

const loader = new GLTFLoader();
const glbCache = new Map();
function loadGLB(url) {
  if (!glbCache.has(url)) {
    glbCache.set(url, new Promise((resolve, reject) => loader.load(url, resolve, undefined,
      () => reject(new Error(`${url}: mesh could not be loaded`)))));
  }
  return glbCache.get(url);
}
function partsOf(gltf, names, url) {
  // one Object3D per named part, matrices set by us (matrixAutoUpdate off)
  const out = [];
  for (const name of names) {
    const node = gltf.scene.getObjectByName(name);
    if (!node) throw new Error(`${url}: no part named ${name}`);
    const holderNode = new THREE.Group();
    holderNode.matrixAutoUpdate = false;
    const copy = node.clone();
    copy.position.set(0, 0, 0); copy.quaternion.identity(); copy.scale.set(1, 1, 1);
    holderNode.add(copy);
    out.push(holderNode);
  }
  return out;
}

let current = null; // { demo, hand: [Group], object: [Group], frame, timer }
const m4 = new THREE.Matrix4();
function setPoses(groups, flat, n) {
  for (let i = 0; i < groups.length; i++) {
    const a = flat.slice(16 * i, 16 * i + 16);
    m4.set(...a); // row-major
    groups[i].matrix.copy(m4);
    groups[i].matrixWorldNeedsUpdate = true;
  }
}
function highlight(on) {
  for (const g of current.hand) g.traverse((o) => { if (o.isMesh) o.material.emissive?.setHex(on ? 0x882200 : 0x000000); });
}
function showFrame(f) {
  const d = current.demo;
  current.frame = f;
  setPoses(current.hand, d.hand_poses[f]);
  setPoses(current.object, d.object_poses[f]);
  highlight(f === d.key_frame);
  document.getElementById("scrub").value = f;
  document.getElementById("frame").textContent = `frame ${f}/${d.num_frames - 1}`;
  document.getElementById("keylabel").style.visibility = f === d.key_frame ? "visible" : "hidden";
  status.dataset.frame = f;
  render();
}
function stop() {
  if (current && current.timer) { clearInterval(current.timer); current.timer = null; }
  document.getElementById("play").textContent = "play";
  status.dataset.state = current ? "paused" : status.dataset.state;
}
function play() {
  if (!current) return;
  stop();
  const d = current.demo;
  document.getElementById("play").textContent = "pause";
  status.dataset.state = "playing";
  current.timer = setInterval(() => {
    const next = (current.frame + 1) % d.num_frames;
    status.dataset.framesPlayed = Number(status.dataset.framesPlayed) + 1;
    showFrame(next);
  }, 1000 / d.control_hz);
}

async function openDemo(row) {
  stop();
  status.dataset.state = "loading";
  status.dataset.demo = row.demo_id;
  const t0 = performance.now();
  const d = await getJSON(sceneUrl(row));
  const handUrl = `mesh/hand/${encodeURIComponent(d.info.hand)}.glb`;
  const objUrl = `mesh/object/${encodeURIComponent(d.info.task)}/${encodeURIComponent(d.info.object_id)}.glb`;
  const [handGltf, objGltf] = await Promise.all([loadGLB(handUrl), loadGLB(objUrl)]);
  if (current) for (const g of [...current.hand, ...current.object]) scene.remove(g);
  const hand = partsOf(handGltf, d.hand_links, handUrl);
  const object = partsOf(objGltf, d.object_parts, objUrl);
  for (const g of [...hand, ...object]) scene.add(g);
  hand.forEach((g) => g.traverse((o) => { if (o.isMesh) o.material = o.material.clone(); }));
  current = { demo: d, hand, object, frame: 0, timer: null };
  const scrub = document.getElementById("scrub");
  scrub.max = d.num_frames - 1; scrub.disabled = false;
  document.getElementById("play").disabled = false;
  document.getElementById("key").disabled = false;
  const i = d.info;
  document.getElementById("info").textContent =
    `${i.demo_id} | ${i.split} | round ${i.round} | ${i.source} | key frame ${i.key_frame} | ${d.control_hz} Hz` +
    (i.task === "lift" ? ` | lift ${i.lift_height_m?.toFixed(3)} m` : ` | opening ${i.opening?.toFixed(3)}`) +
    ` | loaded in ${(performance.now() - t0).toFixed(0)} ms`;
  status.dataset.loadMs = (performance.now() - t0).toFixed(1);
  showFrame(d.key_frame);
  frameCamera([...hand, ...object]);
  status.dataset.state = "paused";
}

function frameCamera(groups) {
  // look at the hand and object of the key pose from the front-right, far enough to see both
  scene.updateMatrixWorld(true);
  const box = new THREE.Box3();
  for (const g of groups) box.expandByObject(g);
  if (box.isEmpty()) return;
  const centre = box.getCenter(new THREE.Vector3());
  const radius = Math.max(box.getSize(new THREE.Vector3()).length() / 2, 0.05);
  controls.target.copy(centre);
  camera.position.copy(centre).add(new THREE.Vector3(1.0, -1.2, 0.8).normalize().multiplyScalar(radius * 3.2));
  camera.near = radius / 50; camera.far = radius * 50;
  camera.updateProjectionMatrix();
  controls.update();
  render();
}

// ---- the list ----
const filterValues = {};
async function refresh() {
  const res = await listDemos(filterValues);
  document.getElementById("count").textContent = `${res.total} demonstrations` + (res.total > res.rows.length ? ` (first ${res.rows.length} shown)` : "");
  const list = document.getElementById("list");
  list.replaceChildren();
  for (const row of res.rows) {
    const div = document.createElement("div");
    div.textContent = row.demo_id;
    div.title = `${row.split}, round ${row.round}, ${row.outcome}`;
    div.onclick = () => {
      list.querySelectorAll(".sel").forEach((e) => e.classList.remove("sel"));
      div.classList.add("sel");
      openDemo(row).catch((e) => showError(e.message));
    };
    list.appendChild(div);
  }
  return res;
}
function buildFilters(choices) {
  const box = document.getElementById("filters");
  for (const f of FILTERS) {
    const label = document.createElement("label"); label.textContent = f;
    const sel = document.createElement("select"); sel.id = `filter-${f}`;
    for (const v of ["", ...(choices[f] || [])]) { const o = document.createElement("option"); o.value = v; o.textContent = v || "(all)"; sel.appendChild(o); }
    sel.onchange = () => { filterValues[f] = sel.value; refresh().catch((e) => showError(e.message)); };
    box.append(label, sel);
  }
}

async function main() {
  resize();
  const rel = await releaseInfo();
  document.getElementById("title").textContent = `${rel.name} ${rel.version} (${rel.num_demos} demonstrations)`;
  const first = await listDemos({});
  buildFilters(first.choices || {});
  const res = await refresh();
  document.getElementById("play").onclick = () => (current && current.timer ? stop() : play());
  document.getElementById("key").onclick = () => { stop(); showFrame(current.demo.key_frame); };
  document.getElementById("scrub").oninput = (e) => { stop(); showFrame(Number(e.target.value)); };
  status.dataset.state = "ready";
  const q = new URLSearchParams(location.search);
  let row = null;
  if (q.get("demo")) row = res.rows.find((r) => r.demo_id === q.get("demo")) || { demo_id: q.get("demo"), file: q.get("demo") };
  else if (q.get("first") && res.rows.length) row = res.rows[0];
  if (q.get("first") && !res.rows.length) showError("this release holds no demonstrations");
  if (row) {
    await openDemo(row);
    if (q.get("frame")) showFrame(Number(q.get("frame")));
    if (q.get("play")) play();
  }
}
main().catch((e) => showError(e.message));
