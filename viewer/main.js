// Plays a GLB written by `export --format gltf`: its animation (joint rotations, root translation
// and the correctives' morph weights), with the correctives on or off, and the skinning weights
// of one joint painted on the surface. Errors go to #errors, a summary to #status (the tests
// read both from the page).
import * as THREE from "three";
import { GLTFLoader } from "three/addons/loaders/GLTFLoader.js";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";

const status = document.getElementById("status");
const errors = document.getElementById("errors");
const report = (message) => { errors.textContent += message + "\n"; };
window.addEventListener("error", (e) => report(`error: ${e.message}`));
window.addEventListener("unhandledrejection", (e) => report(`error: ${e.reason}`));
const consoleError = console.error.bind(console);
console.error = (...args) => { report(`console.error: ${args.join(" ")}`); consoleError(...args); };

const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio);
renderer.setSize(window.innerWidth, window.innerHeight);
renderer.setClearColor(0x1e2630);
document.body.prepend(renderer.domElement);
const scene = new THREE.Scene();
scene.add(new THREE.HemisphereLight(0xffffff, 0x404040, 2.0));
const sun = new THREE.DirectionalLight(0xffffff, 1.5);
sun.position.set(2, 3, 4);
scene.add(sun);
const camera = new THREE.PerspectiveCamera(35, window.innerWidth / window.innerHeight, 0.01, 100);
const controls = new OrbitControls(camera, renderer.domElement);
const clock = new THREE.Clock();

let mixer = null, skinned = null, albedoColors = null, root = null;
const play = document.getElementById("play");
const correctives = document.getElementById("correctives");
const jointSelect = document.getElementById("joint");

function paintJoint(joint) {
  if (!skinned) return;
  const geometry = skinned.geometry;
  if (joint < 0) {
    if (albedoColors) geometry.setAttribute("color", albedoColors);
    else geometry.deleteAttribute("color");
  } else {
    const index = geometry.getAttribute("skinIndex"), weight = geometry.getAttribute("skinWeight");
    const colors = new Float32Array(index.count * 3);
    const low = new THREE.Color(0x2040a0), high = new THREE.Color(0xffd040), c = new THREE.Color();
    for (let i = 0; i < index.count; i++) {
      let w = 0;
      for (let k = 0; k < 4; k++) if (index.getComponent(i, k) === joint) w += weight.getComponent(i, k);
      c.lerpColors(low, high, w).toArray(colors, 3 * i);
    }
    geometry.setAttribute("color", new THREE.BufferAttribute(colors, 3));
  }
  skinned.material.vertexColors = true;
  skinned.material.needsUpdate = true;
}

function frame(object) {
  object.updateMatrixWorld(true);
  const box = new THREE.Box3().setFromObject(object, true);
  const size = box.getSize(new THREE.Vector3()), centre = box.getCenter(new THREE.Vector3());
  const distance = 0.9 * Math.max(size.x, size.y, size.z) / Math.tan((camera.fov * Math.PI) / 360);
  const up = new THREE.Vector3(0, 1, 0);
  if (size.z > size.y && size.z > size.x) up.set(0, 0, 1);
  camera.up.copy(up);
  const side = up.z === 1 ? new THREE.Vector3(0, -1, 0.15) : new THREE.Vector3(0, 0.15, 1);
  camera.position.copy(centre).addScaledVector(side.normalize(), distance);
  camera.near = distance / 100; camera.far = distance * 100;
  camera.updateProjectionMatrix();
  controls.target.copy(centre);
  controls.update();
}

function show(gltf, name) {
  if (root) scene.remove(root);
  root = gltf.scene;
  scene.add(root);
  skinned = null;
  root.traverse((o) => { if (o.isSkinnedMesh && !skinned) skinned = o; });
  if (!skinned) { report(`error: ${name} has no skinned mesh`); return; }
  albedoColors = skinned.geometry.getAttribute("color") || null;
  skinned.material = new THREE.MeshStandardMaterial({ vertexColors: !!albedoColors, roughness: 1, metalness: 0 });
  jointSelect.length = 1;
  skinned.skeleton.bones.forEach((bone, j) => jointSelect.add(new Option(bone.name || `joint ${j}`, String(j))));
  mixer = new THREE.AnimationMixer(root);
  const clip = gltf.animations[0];
  if (clip) mixer.clipAction(clip).play();
  const targets = skinned.morphTargetInfluences ? skinned.morphTargetInfluences.length : 0;
  frame(root);
  const joint = Number(params.get("joint") ?? -1);
  if (joint >= 0 && joint < skinned.skeleton.bones.length) {
    jointSelect.value = String(joint);
    paintJoint(joint);
  }
  status.textContent = `${name}: ${skinned.geometry.getAttribute("position").count} vertices, ` +
    `${skinned.skeleton.bones.length} joints, ${targets} correctives, ` +
    `${clip ? clip.duration.toFixed(2) + " s animation" : "no animation"}` +
    `${jointSelect.value !== "-1" ? ", painting " + jointSelect.selectedOptions[0].text : ""}` +
    `${correctives.checked ? "" : ", correctives off"}`;
  document.body.dataset.loaded = "true";
}

const loader = new GLTFLoader();
function load(url, name) {
  status.textContent = `loading ${name}`;
  loader.load(url, (gltf) => show(gltf, name), undefined, (e) => report(`error: cannot load ${name}: ${e.message || e}`));
}

// ?file=URL loads a GLB; ?joint=J paints joint J's weights; ?correctives=off starts without them.
const params = new URLSearchParams(location.search);
if (params.get("correctives") === "off") correctives.checked = false;
const file = params.get("file");
if (file) load(file, file);
const drop = document.getElementById("drop");
window.addEventListener("dragover", (e) => { e.preventDefault(); drop.style.display = "flex"; });
window.addEventListener("dragleave", () => { drop.style.display = "none"; });
window.addEventListener("drop", (e) => {
  e.preventDefault();
  drop.style.display = "none";
  const f = e.dataTransfer.files[0];
  if (f) f.arrayBuffer().then((bytes) => loader.parse(bytes, "", (gltf) => show(gltf, f.name), (err) => report(`error: ${err.message || err}`)));
});
jointSelect.addEventListener("change", () => paintJoint(Number(jointSelect.value)));
window.addEventListener("resize", () => {
  camera.aspect = window.innerWidth / window.innerHeight;
  camera.updateProjectionMatrix();
  renderer.setSize(window.innerWidth, window.innerHeight);
});

renderer.setAnimationLoop(() => {
  const dt = clock.getDelta();
  if (mixer && play.checked) mixer.update(dt);
  if (skinned && skinned.morphTargetInfluences && !correctives.checked) skinned.morphTargetInfluences.fill(0);
  renderer.render(scene, camera);
});
