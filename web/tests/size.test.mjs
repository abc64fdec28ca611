// What a visitor downloads before the first frame: the built page's wasm, gzipped as a static
// host sends it, stays within the page issue's 4 MB (docs/perf.md, "SIMD128 where it counts":
// 3,963,905 bytes with this test's gzip level 9 when set). A dependency or a profile change that grows it past that
// should be a decision, not an accident.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readdirSync, readFileSync } from 'node:fs';
import { join } from 'node:path';
import { fileURLToPath } from 'node:url';
import { gzipSync, brotliCompressSync, constants } from 'node:zlib';

const dist = fileURLToPath(new URL('../dist/', import.meta.url));
const LIMIT_GZIP = 4_000_000;

test('the page wasm is at most 4 MB gzipped', (t) => {
  const files = readdirSync(join(dist, 'static')).filter((f) => f.endsWith('.wasm'));
  assert.equal(files.length, 1, `one wasm in web/dist/static, found ${files.join(', ') || 'none'}`);
  const wasm = readFileSync(join(dist, 'static', files[0]));
  assert.ok(WebAssembly.validate(wasm), `${files[0]} does not validate`);
  const gz = gzipSync(wasm, { level: 9 }).length;
  const br = brotliCompressSync(wasm, { params: { [constants.BROTLI_PARAM_QUALITY]: 11 } }).length;
  t.diagnostic(`${files[0]}: ${wasm.length} bytes raw, ${gz} gzip -9, ${br} brotli 11`);
  assert.ok(gz <= LIMIT_GZIP, `${files[0]} is ${gz} bytes gzipped, over ${LIMIT_GZIP} (docs/perf.md)`);
});
