// Animated sequence exports (crates/giraf-core/src/export/gltf_animation.rs) pass the Khronos glTF validator with
// zero errors. The files are written by the Rust test
// `export::gltf_animation::tests::writes_sample_with_times_and_pelvis_track`, which
// scripts/test.sh runs before the node tests; run `cargo test -p giraf-core --lib export::` first when running
// this file on its own. Missing files skip (with the reason) rather than fail, so this file can
// run before any cargo build.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { existsSync, readFileSync } from 'node:fs';
import { fileURLToPath } from 'node:url';
import { validateFile, errorLines } from './validate_gltf.mjs';

const artifacts = fileURLToPath(new URL('../../target/test-artifacts/', import.meta.url));
const samples = ['animation_sample.glb', 'animation_single_frame.glb'];

/** The JSON chunk of a GLB. */
function glbJson(path) {
  const b = readFileSync(path);
  assert.equal(b.toString('latin1', 0, 4), 'glTF');
  const len = b.readUInt32LE(12);
  assert.equal(b.toString('latin1', 16, 20), 'JSON');
  return JSON.parse(b.toString('utf8', 20, 20 + len));
}

for (const f of samples) {
  const path = `${artifacts}${f}`;
  const skip = existsSync(path)
    ? false
    : `${path} is missing: run \`cargo test -p giraf-core --lib export::gltf_animation\` first`;

  test(`${f} passes the glTF validator`, { skip }, async () => {
    const report = await validateFile(path);
    assert.equal(report.issues.numErrors, 0, `${path}:\n  ${errorLines(report).join('\n  ')}`);
    assert.equal(report.info.animationCount, 1);
    assert.ok(report.info.hasSkins);
  });

  test(`${f}: one LINEAR animation keyed at frame / fps`, { skip }, () => {
    const gltf = glbJson(path);
    const seq = gltf.asset.extras.giraf_sequence;
    assert.ok(seq.frames >= 1 && seq.fps > 0, JSON.stringify(seq));
    const [anim] = gltf.animations;
    assert.equal(anim.name, 'motion');
    const nodes = gltf.nodes;
    const pelvis = nodes.findIndex((n) => n.name === 'pelvis');
    const targets = anim.channels.map((c) => `${nodes[c.target.node].name}.${c.target.path}`);
    assert.ok(targets.includes('pelvis.translation'), targets.join(' '));
    assert.ok(targets.includes('pelvis.rotation'));
    assert.ok(targets.includes('right_wrist.rotation'));
    // 52 joint rotations + pelvis translation (+ the object's primary part).
    const hasObject = seq.object !== null;
    assert.equal(anim.channels.length, 52 + 1 + (hasObject ? 1 : 0));
    for (const s of anim.samplers) {
      assert.equal(s.interpolation, 'LINEAR');
      const input = gltf.accessors[s.input];
      assert.equal(input.count, seq.frames);
      assert.equal(input.min[0], 0);
      assert.ok(Math.abs(input.max[0] - (seq.frames - 1) / seq.fps) < 1e-6, `max time ${input.max[0]}`);
      assert.equal(gltf.accessors[s.output].count, seq.frames);
    }
    assert.ok(pelvis >= 0 && gltf.scenes[0].nodes.includes(pelvis), 'pelvis is a scene root');
  });
}
