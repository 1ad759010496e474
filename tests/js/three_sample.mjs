// Load a GLB with three.js's GLTFLoader under Node, as an engine would, and sample it.
// Usage: node three_sample.mjs FILE NODE_INDEX ANIMATION_NAME T1 [T2 ...]
// Prints {nodes, animations: [{name, duration}], positions: [[x, y, z] per time]}: the world
// position of glTF node NODE_INDEX while the named animation plays, at each time.
import { readFileSync } from "node:fs";
import { join } from "node:path";
import { pathToFileURL } from "node:url";

// Minimal browser shims: GLTFLoader reads `self.URL`, and decodes textures with
// createImageBitmap, which Node lacks; the pixels do not matter for sampling joints.
globalThis.self = globalThis;
globalThis.createImageBitmap = async () => ({ width: 1, height: 1, close() {} });

const nodeModules = process.env.GAITWALK_NODE_MODULES;
const load = (rel) => import(pathToFileURL(join(nodeModules, rel)).href);
const THREE = await load("three/build/three.module.js");
const { GLTFLoader } = await load("three/examples/jsm/loaders/GLTFLoader.js");

const [file, nodeArg, animationName, ...timeArgs] = process.argv.slice(2);
const data = readFileSync(file);
const buffer = data.buffer.slice(data.byteOffset, data.byteOffset + data.byteLength);
const gltf = await new Promise((resolve, reject) => new GLTFLoader().parse(buffer, "", resolve, reject));

const nodeIndex = Number(nodeArg);
let target = null;
gltf.scene.traverse((obj) => {
  const assoc = gltf.parser.associations.get(obj);
  if (assoc && assoc.nodes === nodeIndex && !target) target = obj;
});
if (!target) throw new Error(`node ${nodeIndex} not in the loaded scene`);
const clip = gltf.animations.find((a) => a.name === animationName);
if (!clip) throw new Error(`no animation named ${animationName}`);

const mixer = new THREE.AnimationMixer(gltf.scene);
mixer.clipAction(clip).play();
const positions = timeArgs.map((t) => {
  mixer.setTime(Number(t));
  gltf.scene.updateMatrixWorld(true);
  return target.getWorldPosition(new THREE.Vector3()).toArray();
});
process.stdout.write(
  JSON.stringify({
    nodes: gltf.parser.json.nodes.length,
    animations: gltf.animations.map((a) => ({ name: a.name, duration: a.duration })),
    positions,
  }),
);
