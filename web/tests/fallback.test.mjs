// A browser without WebGPU (navigator.gpu hidden, and Chromium started without the WebGPU
// flag): the page says so, draws with WebGL2, and runs the model on the CPU inside the wasm
// (burn's flex device). That CPU path must give the native numbers: MiniLM (compact weights) against the
// native compact embeddings, and a DDIM sample against tests/fixtures/sample_reference.json.
// Then a Generate through the UI completes. Screenshot: artifacts/fallback-page.png.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { mkdirSync, mkdtempSync, readFileSync, rmSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { fileURLToPath } from 'node:url';
import { serveStatic } from './static-server.mjs';
import { decodePng } from './png.mjs';
import { CHROMIUM, ARGS_WEBGL_ONLY } from './chromium.mjs';

const { chromium } = await import('playwright-core');
const dist = fileURLToPath(new URL('../dist/', import.meta.url));
const fixtures = fileURLToPath(new URL('../../tests/fixtures/', import.meta.url));
const artifacts = fileURLToPath(new URL('../../artifacts/', import.meta.url));
const minilm = JSON.parse(readFileSync(join(fixtures, 'minilm_reference.json'), 'utf8'));
// The page's MiniLM is the compact form (crates/giraf-core/src/text/compact.rs): compared with the native
// compact embeddings, to the same tolerance as before.
const compact = JSON.parse(readFileSync(join(fixtures, 'minilm_compact_reference.json'), 'utf8'));
const sample = JSON.parse(readFileSync(join(fixtures, 'sample_reference.json'), 'utf8'));

test('without WebGPU: a clear notice, WebGL2 rendering and the model on the CPU with native numbers', { timeout: 900_000 }, async (t) => {
  mkdirSync(artifacts, { recursive: true });
  const { server, url } = await serveStatic(dist);
  const profile = mkdtempSync(join(tmpdir(), 'giraf-fallback-'));
  const log = [];
  let context;
  t.after(async () => {
    writeFileSync(join(artifacts, 'fallback-console.log'), log.join('\n') + '\n');
    await context?.close().catch(() => {});
    server.close();
    rmSync(profile, { recursive: true, force: true });
  });
  context = await chromium.launchPersistentContext(profile, { executablePath: CHROMIUM, headless: true, args: ARGS_WEBGL_ONLY, viewport: { width: 1100, height: 700 } });
  // Whatever this Chromium build ships, the page must see a browser without WebGPU.
  await context.addInitScript(() => {
    Object.defineProperty(Navigator.prototype, 'gpu', { get: () => undefined, configurable: true });
  });
  const page = context.pages()[0] ?? (await context.newPage());
  page.on('console', (m) => log.push(`[${m.type()}] ${m.text()}`));
  page.on('pageerror', (e) => log.push(`[pageerror] ${e.stack ?? e}`));
  await page.goto(url, { waitUntil: 'load' });
  await page.waitForFunction(() => window.__giraf?.ready || !!window.__giraf?.error, null, { timeout: 180_000, polling: 250 });
  const state = () => page.evaluate(() => JSON.parse(JSON.stringify(window.__giraf)));
  const s0 = await state();
  assert.equal(s0.error, null, `the page failed instead of falling back: ${s0.error}`);
  assert.equal(s0.backend, 'webgl+cpu');
  assert.match(s0.adapter, /Gl/, `renderer adapter ${s0.adapter}`);
  assert.ok(await page.isVisible('#notice'), 'the notice is shown');
  const notice = await page.textContent('#notice');
  t.diagnostic(`notice: ${notice}`);
  assert.match(notice, /No WebGPU/);
  assert.match(notice, /WebGL2/);
  assert.match(notice, /CPU/);

  // The scene is drawn: the object and the body cover a good part of the canvas.
  const png = await page.locator('canvas').first().screenshot();
  writeFileSync(join(artifacts, 'fallback-canvas.png'), png);
  const img = decodePng(png);
  let drawn = 0;
  for (let i = 0; i < img.rgba.length; i += 4) if (img.rgba[i] < 200 || img.rgba[i + 2] < 200) drawn++;
  t.diagnostic(`WebGL2 canvas: ${((drawn / (img.width * img.height)) * 100).toFixed(1)} % of pixels are scene`);
  assert.ok(drawn / (img.width * img.height) > 0.03, 'the WebGL2 canvas shows the scene');

  // The CPU model equals the native one.
  const picked = [0, 1, 2];
  const out = await page.evaluate(async ({ sentences, s }) => {
    const t = performance.now();
    const model = await window.__girafLoadModel();
    const loaded = performance.now() - t;
    const emb = Array.from(await model.embed(sentences));
    const t1 = performance.now();
    const rows = Array.from(await model.sample_rows(JSON.stringify(s)));
    const sampled = performance.now() - t1;
    model.free();
    return { emb, rows, loaded, sampled };
  }, { sentences: picked.map((i) => minilm.sentences[i]), s: sample.request });
  t.diagnostic(`CPU (wasm flex): load ${out.loaded.toFixed(0)} ms, ${sample.request.steps} DDIM steps ${out.sampled.toFixed(0)} ms`);
  for (let i = 0; i < picked.length; i++) {
    const got = out.emb.slice(i * 384, (i + 1) * 384);
    const want = compact.embeddings[picked[i]];
    const maxAbs = Math.max(...got.map((v, k) => Math.abs(v - want[k])));
    assert.ok(maxAbs < 1e-3, `sentence ${i}: max |Δ| ${maxAbs} to the native compact embedding`);
  }
  assert.equal(out.rows.length, sample.rows.length);
  let worst = 0;
  for (let i = 0; i < out.rows.length; i++) worst = Math.max(worst, Math.abs(out.rows[i] - sample.rows[i]));
  t.diagnostic(`CPU wasm vs native sample: max |Δ| = ${worst.toExponential(2)}`);
  assert.ok(worst < sample.tolerance, `the CPU sample differs from native by ${worst}`);

  // And the page's own flow completes on the fallback.
  await page.fill('#prompt', 'a person opens the microwave with the right hand');
  await page.fill('#steps', '4');
  await page.fill('#windows', '1');
  await page.click('#generate');
  await page.waitForFunction(() => ['done', 'failed'].includes(window.__giraf.generation), null, { timeout: 600_000, polling: 250 });
  const s1 = await state();
  assert.equal(s1.generation, 'done', `fallback generation: ${s1.generationError}`);
  assert.equal(s1.progress, 1);
  await page.screenshot({ path: join(artifacts, 'fallback-page.png') });
});

test('a browser whose WebAssembly has no SIMD gets a clear error before the wasm is fetched', { timeout: 120_000 }, async (t) => {
  const { server, url } = await serveStatic(dist);
  const profile = mkdtempSync(join(tmpdir(), 'giraf-nosimd-'));
  let context;
  t.after(async () => {
    await context?.close().catch(() => {});
    server.close();
    rmSync(profile, { recursive: true, force: true });
  });
  context = await chromium.launchPersistentContext(profile, { executablePath: CHROMIUM, headless: true, args: ARGS_WEBGL_ONLY, viewport: { width: 1100, height: 700 } });
  // A validator without the SIMD opcode prefix (0xfd): what Safari before 16.4 does with it.
  await context.addInitScript(() => {
    const validate = WebAssembly.validate;
    WebAssembly.validate = (bytes) => (new Uint8Array(bytes.buffer ?? bytes).includes(0xfd) ? false : validate(bytes));
  });
  const page = context.pages()[0] ?? (await context.newPage());
  const wasmRequests = [];
  page.on('request', (r) => {
    if (r.url().endsWith('.wasm')) wasmRequests.push(r.url());
  });
  await page.goto(url, { waitUntil: 'load' });
  await page.waitForFunction(() => window.__giraf?.ready || !!window.__giraf?.error, null, { timeout: 60_000, polling: 100 });
  const s = await page.evaluate(() => JSON.parse(JSON.stringify(window.__giraf)));
  assert.match(s.error ?? '', /^wasm-simd-unavailable: .*SIMD.*Safari 16\.4\+/);
  assert.ok(await page.isVisible('#error'), 'the error is shown on the page');
  assert.deepEqual(wasmRequests, [], 'the 18 MB wasm is not downloaded for nothing');
});
