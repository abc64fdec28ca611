// The committed assets pass the Khronos glTF validator with zero errors:
// assets/body.glb and every assets/objects/*.glb.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { existsSync, readdirSync } from 'node:fs';
import { fileURLToPath } from 'node:url';
import { validateFile, errorLines } from './validate_gltf.mjs';

const assets = fileURLToPath(new URL('../../assets/', import.meta.url));
const objectsDir = `${assets}objects/`;
const objects = existsSync(objectsDir)
  ? readdirSync(objectsDir).filter((f) => f.endsWith('.glb')).sort()
  : [];

async function check(path) {
  assert.ok(existsSync(path), `${path} is missing`);
  const report = await validateFile(path);
  const errs = errorLines(report);
  assert.equal(report.issues.numErrors, 0, `${path}:\n  ${errs.join('\n  ')}`);
}

test('assets/body.glb passes the glTF validator', () => check(`${assets}body.glb`));

test('assets/objects has at least one .glb', () => {
  assert.ok(objects.length > 0, `no .glb files in ${objectsDir}`);
});

for (const f of objects) {
  test(`assets/objects/${f} passes the glTF validator`, () => check(`${objectsDir}${f}`));
}
