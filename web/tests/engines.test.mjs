// The .glb in the web engines people build on: in headless Chromium, three.js (GLTFLoader +
// AnimationMixer) and Babylon.js (its glTF loader + animation groups, on a NullEngine) load
// what `giraf export` wrote for a sampled refrigerator opening (a hinge) and drawer opening (a
// slide), play it to several frames, and every joint's world position and the part's world
// transform must equal giraf's own forward kinematics (`giraf export --out m.positions.json`)
// within 1 cm. three.js also reads the .bvh (its BVHLoader), root and joints the same way.
//
// The motions come from the giraf binary the cargo tests built (target/debug or target/release).
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { execFileSync } from 'node:child_process';
import { existsSync, mkdtempSync, readFileSync, rmSync, statSync, symlinkSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { fileURLToPath } from 'node:url';
import { serveStatic } from './static-server.mjs';
import { CHROMIUM, ARGS_WEBGPU_COMPUTE } from './chromium.mjs';

const { chromium } = await import('playwright-core');

const repo = fileURLToPath(new URL('../../', import.meta.url));
const web = fileURLToPath(new URL('../', import.meta.url));

/** The newest giraf binary cargo built; the test command builds target/debug/giraf first. */
function girafBinary() {
  const found = ['target/debug/giraf', 'target/release/giraf']
    .map((p) => join(repo, p))
    .filter((p) => existsSync(p))
    .sort((a, b) => statSync(b).mtimeMs - statSync(a).mtimeMs);
  assert.ok(found.length > 0, 'no target/{debug,release}/giraf: run `cargo build --bin giraf` (the test command does)');
  return found[0];
}

const CASES = [
  { name: 'fridge', prompt: 'open the refrigerator with the left hand', object: 'refrigerator' },
  { name: 'drawer', prompt: 'pull the drawer open with the right hand', object: 'drawer' },
];

const PAGE = `<!doctype html><meta charset="utf-8"><title>engines</title>
<script type="importmap">{"imports": {"three": "./node_modules/three/build/three.module.js",
  "three/addons/": "./node_modules/three/examples/jsm/"}}</script>
<script src="node_modules/babylonjs/babylon.js"></script>
<script src="node_modules/babylonjs-loaders/babylonjs.loaders.min.js"></script>
<body>engines</body>`;

/** Runs in the page: what three.js and Babylon.js say at the probe frames. */
async function readInEngines({ name, probes }) {
  const ref = await (await fetch(`files/${name}.positions.json`)).json();
  const glb = await (await fetch(`files/${name}.glb`)).arrayBuffer();
  const bvhText = await (await fetch(`files/${name}.bvh`)).text();
  const THREE = await import('three');
  const { GLTFLoader } = await import('three/addons/loaders/GLTFLoader.js');
  const { BVHLoader } = await import('three/addons/loaders/BVHLoader.js');
  const dist = (a, b) => Math.hypot(a[0] - b[0], a[1] - b[1], a[2] - b[2]);
  // The part's world matrix, compared as the points it moves (its origin and three 30 cm
  // offsets), so a rotation error shows in metres.
  const points = [[0, 0, 0], [0.3, 0, 0], [0, 0.3, 0], [0, 0, 0.3]];
  const apply = (m, p) => [0, 1, 2].map((r) => m[r] * p[0] + m[4 + r] * p[1] + m[8 + r] * p[2] + m[12 + r]);
  const partError = (colMajor, f) =>
    Math.max(...points.map((p) => dist(apply(colMajor, p), apply(ref.object.world_from_part[f], p))));

  const out = { frames: ref.positions.length, fps: ref.fps };

  // three.js
  {
    const gltf = await new Promise((res, rej) => new GLTFLoader().parse(glb, '', res, rej));
    const root = gltf.scene;
    const mixer = new THREE.AnimationMixer(root);
    const clip = gltf.animations[0];
    mixer.clipAction(clip).play();
    const r = { clips: gltf.animations.length, duration: clip.duration, missing: [], joint: 0, part: 0, late: 0 };
    const v = new THREE.Vector3();
    const at = (f, g) => {
      mixer.setTime(f / ref.fps);
      root.updateMatrixWorld(true);
      return ref.joint_names.map((n, j) => {
        const o = root.getObjectByName(n);
        if (!o) {
          if (!r.missing.includes(n)) r.missing.push(n);
          return 0;
        }
        return dist(o.getWorldPosition(v).toArray(), ref.positions[g][j]);
      });
    };
    for (const f of probes) {
      r.joint = Math.max(r.joint, ...at(f, f));
      const part = root.getObjectByName(ref.object.mesh_node);
      r.partFound = !!part;
      if (part) r.part = Math.max(r.part, partError(part.matrixWorld.elements, f));
    }
    // One step out of time must show: the probes tell frames apart.
    for (const f of probes.slice(0, -1)) r.late = Math.max(r.late, ...at(f + 5, f));
    out.three = r;

    const bvh = new BVHLoader().parse(bvhText);
    const skel = new THREE.Group();
    skel.add(bvh.skeleton.bones[0]);
    const bm = new THREE.AnimationMixer(skel);
    bm.clipAction(bvh.clip).play();
    const b = { tracks: bvh.clip.tracks.length, duration: bvh.clip.duration, bones: bvh.skeleton.bones.length, joint: 0, root: 0, missing: [] };
    for (const f of probes) {
      bm.setTime(f / ref.fps);
      skel.updateMatrixWorld(true);
      ref.joint_names.forEach((n, j) => {
        const o = bvh.skeleton.bones.find((x) => x.name === n);
        if (!o) {
          if (!b.missing.includes(n)) b.missing.push(n);
          return;
        }
        // centimetres → metres
        const p = o.getWorldPosition(v).toArray().map((x) => x / 100);
        const e = dist(p, ref.positions[f][j]);
        b.joint = Math.max(b.joint, e);
        if (j === 0) b.root = Math.max(b.root, e);
      });
    }
    out.threeBvh = b;
  }

  // Babylon.js, right-handed so that its world is glTF's (no flip under __root__).
  {
    const B = globalThis.BABYLON;
    const engine = new B.NullEngine();
    const scene = new B.Scene(engine);
    scene.useRightHandedSystem = true;
    const file = new File([glb], `${name}.glb`, { type: 'model/gltf-binary' });
    await B.AppendSceneAsync(file, scene, { pluginExtension: '.glb' });
    const group = scene.animationGroups[0];
    const r = { groups: scene.animationGroups.length, missing: [], joint: 0, part: 0, late: 0, version: B.Engine.Version };
    group.stop();
    group.start(false, 1.0);
    group.pause();
    // Every node's world matrix, parents before children.
    const depth = (n) => (n.parent ? 1 + depth(n.parent) : 0);
    const nodes = [...scene.transformNodes, ...scene.meshes].sort((a, b) => depth(a) - depth(b));
    const fpsOf = group.targetedAnimations[0].animation.framePerSecond;
    const at = (f, g) => {
      group.goToFrame((f / ref.fps) * fpsOf);
      for (const n of nodes) n.computeWorldMatrix(true);
      return ref.joint_names.map((n, j) => {
        const o = scene.getTransformNodeByName(n);
        if (!o) {
          if (!r.missing.includes(n)) r.missing.push(n);
          return 0;
        }
        return dist(o.getAbsolutePosition().asArray(), ref.positions[g][j]);
      });
    };
    for (const f of probes) {
      r.joint = Math.max(r.joint, ...at(f, f));
      const part = scene.getNodeByName(ref.object.mesh_node);
      r.partFound = !!part;
      if (part) r.part = Math.max(r.part, partError(Array.from(part.getWorldMatrix().m), f));
    }
    for (const f of probes.slice(0, -1)) r.late = Math.max(r.late, ...at(f + 5, f));
    out.babylon = r;
    scene.dispose();
    engine.dispose();
  }
  return out;
}

test('three.js and Babylon.js play the exported glTF where giraf puts it', { timeout: 300_000 }, async () => {
  const giraf = girafBinary();
  const root = mkdtempSync(join(tmpdir(), 'giraf-engines-'));
  symlinkSync(join(web, 'node_modules'), join(root, 'node_modules'));
  const files = join(root, 'files');
  writeFileSync(join(root, 'index.html'), PAGE);
  const run = (args) => execFileSync(giraf, args, { cwd: repo, stdio: ['ignore', 'pipe', 'pipe'] });
  // The check needs a clip whose part moves (a still part would pass however it were placed):
  // the first seed of 1-6 whose 10-step sample moves it, as the Blender check takes
  // (tests/export_tools.rs), so the test asks the exports, not one seed of whatever weights
  // are shipped, to be right.
  const travel = (stem) => {
    const states = JSON.parse(readFileSync(`${stem}.positions.json`, 'utf8')).object.state;
    return Math.max(...states) - Math.min(...states);
  };
  for (const c of CASES) {
    const stem = join(files, c.name);
    let moved = 0;
    for (let seed = 1; seed <= 6 && moved <= 0.05; seed++) {
      run(['sample', '--prompt', c.prompt, '--object', c.object, '--placement', '0.3,-1.2,25', '--seed', String(seed),
        '--steps', '10', '--windows', '3', '--out', `${stem}.sample.glb`]);
      for (const ext of ['.glb', '.bvh', '.positions.json']) run(['export', '--motion', `${stem}.sample.json`, '--out', stem + ext]);
      moved = travel(stem);
      console.log(`${c.name}: seed ${seed} moves the part by ${moved.toFixed(3)}`);
    }
  }
  const { server, url } = await serveStatic(root);
  const browser = await chromium.launch({ executablePath: CHROMIUM, args: ARGS_WEBGPU_COMPUTE });
  try {
    const page = await browser.newPage();
    const errors = [];
    page.on('pageerror', (e) => errors.push(String(e)));
    await page.goto(url);
    for (const c of CASES) {
      const ref = JSON.parse(readFileSync(join(files, `${c.name}.positions.json`), 'utf8'));
      const n = ref.positions.length;
      const states = ref.object.state;
      assert.ok(Math.max(...states) - Math.min(...states) > 0.05, `${c.name}: no seed of 1-6 moves the part: the check would mean nothing`);
      const probes = [0, n >> 2, n >> 1, (3 * n) >> 2, n - 1];
      const got = await page.evaluate(readInEngines, { name: c.name, probes });
      console.log(`${c.name}: ${JSON.stringify(got)}`);
      const duration = (n - 1) / ref.fps;
      for (const [engine, r] of [['three.js', got.three], ['Babylon.js', got.babylon]]) {
        assert.deepEqual(r.missing, [], `${c.name} in ${engine}: every joint by name`);
        assert.ok(r.joint < 0.01, `${c.name} in ${engine}: joints within 1 cm (${r.joint} m)`);
        assert.ok(r.partFound, `${c.name} in ${engine}: node ${ref.object.mesh_node}`);
        assert.ok(r.part < 0.01, `${c.name} in ${engine}: part within 1 cm (${r.part} m)`);
        assert.ok(r.late > 0.02, `${c.name} in ${engine}: five frames late is off by more (${r.late} m)`);
      }
      assert.equal(got.three.clips, 1);
      assert.ok(Math.abs(got.three.duration - duration) < 1e-3, `three.js clip ${got.three.duration} s, want ${duration}`);
      assert.equal(got.babylon.groups, 1);
      const b = got.threeBvh;
      assert.deepEqual(b.missing, [], `${c.name} bvh: every joint by name`);
      assert.ok(b.root < 0.001, `${c.name} bvh root within 1 mm (${b.root} m)`);
      assert.ok(b.joint < 0.01, `${c.name} bvh joints within 1 cm (${b.joint} m)`);
    }
    assert.deepEqual(errors, []);
  } finally {
    await browser.close();
    server.close();
    rmSync(root, { recursive: true, force: true });
  }
});
