// The generative model in headless Chromium on WebGPU (SwiftShader): MiniLM embeddings equal the
// sentence-transformers reference (tests/fixtures/minilm_reference.json), and a short DDIM
// sampling with the shipped weights equals the native CPU result for the same inputs and seed
// (tests/fixtures/sample_reference.json, written by `giraf sample --rows-out`).
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { mkdirSync, mkdtempSync, readFileSync, rmSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { fileURLToPath } from 'node:url';
import { serveStatic } from './static-server.mjs';
import { CHROMIUM, ARGS_WEBGPU_COMPUTE } from './chromium.mjs';

const { chromium } = await import('playwright-core');
const dist = fileURLToPath(new URL('../dist/', import.meta.url));
const fixtures = fileURLToPath(new URL('../../tests/fixtures/', import.meta.url));
const artifacts = fileURLToPath(new URL('../../artifacts/', import.meta.url));
const minilm = JSON.parse(readFileSync(join(fixtures, 'minilm_reference.json'), 'utf8'));
// The page ships the compact weights (crates/giraf-core/src/text/compact.rs): its embeddings are compared with the
// native ones of the same weights, and with sentence-transformers' f32 ones at cosine 0.999.
const compact = JSON.parse(readFileSync(join(fixtures, 'minilm_compact_reference.json'), 'utf8'));
const sample = JSON.parse(readFileSync(join(fixtures, 'sample_reference.json'), 'utf8'));
const dnoRef = JSON.parse(readFileSync(join(fixtures, 'dno_web_reference.json'), 'utf8'));

const cosine = (a, b) => {
  let d = 0, na = 0, nb = 0;
  for (let i = 0; i < a.length; i++) { d += a[i] * b[i]; na += a[i] * a[i]; nb += b[i] * b[i]; }
  return d / Math.sqrt(na * nb);
};

test('MiniLM and the denoiser on WebGPU match the native references', { timeout: 900_000 }, async (t) => {
  mkdirSync(artifacts, { recursive: true });
  const { server, url } = await serveStatic(dist);
  const profile = mkdtempSync(join(tmpdir(), 'giraf-chromium-'));
  const log = [];
  let context;
  t.after(async () => {
    writeFileSync(join(artifacts, 'model-console.log'), log.join('\n') + '\n');
    await context?.close().catch(() => {});
    server.close();
    rmSync(profile, { recursive: true, force: true });
  });
  context = await chromium.launchPersistentContext(profile, { executablePath: CHROMIUM, headless: true, args: ARGS_WEBGPU_COMPUTE });
  const page = context.pages()[0] ?? (await context.newPage());
  page.on('console', (m) => log.push(`[${m.type()}] ${m.text()}`));
  page.on('pageerror', (e) => log.push(`[pageerror] ${e.stack ?? e}`));
  // No warm-up: this test loads its own model on the main thread, and a worker warming up
  // beside it would only share the cores.
  await page.goto(`${url}?model=webgpu&warmup=0`, { waitUntil: 'load' });
  await page.waitForFunction(() => typeof window.__girafLoadModel === 'function' || !!window.__giraf?.error, null, { timeout: 180_000, polling: 250 });

  // Eight of the fixture's sentences, the short ones (SwiftShader runs MiniLM at seconds per
  // sentence; the long and the exotic ones are checked natively).
  const picked = [0, 1, 2, 3, 6, 8, 11, 13];
  const sentences = picked.map((i) => minilm.sentences[i]);
  const t0 = Date.now();
  const out = await page.evaluate(async ({ sentences, s, dno }) => {
    const t = performance.now();
    const model = await window.__girafLoadModel();
    const loaded = performance.now() - t;
    const emb = Array.from(await model.embed(sentences));
    const embedded = performance.now() - t - loaded;
    const rows = Array.from(await model.sample_rows(JSON.stringify(s)));
    const sampled = performance.now() - t - loaded - embedded;
    // DNO on WebGPU: the page's loop awaits each iteration's losses, nothing else.
    const reports = [];
    const t1 = performance.now();
    const refined = Array.from(await model.refine_rows(JSON.stringify(dno.request), (r) => reports.push(r)));
    return { emb, rows, width: model.width(), loaded, embedded, sampled, refined: refined.length, reports, refineMs: performance.now() - t1 };
  }, { sentences, s: sample.request, dno: dnoRef });
  t.diagnostic(`load ${out.loaded.toFixed(0)} ms, ${sentences.length} embeddings ${out.embedded.toFixed(0)} ms, sampling (${sample.request.steps} steps) ${out.sampled.toFixed(0)} ms, total ${Date.now() - t0} ms`);

  for (let i = 0; i < sentences.length; i++) {
    const got = out.emb.slice(i * 384, (i + 1) * 384);
    const want = compact.embeddings[picked[i]];
    const c = cosine(got, want);
    const maxAbs = Math.max(...got.map((v, k) => Math.abs(v - want[k])));
    assert.ok(c > 1 - 1e-4 && maxAbs < 1e-3, `sentence ${i} (${JSON.stringify(sentences[i])}): cosine ${c}, max |Δ| ${maxAbs} to the native compact embedding`);
    const f32 = cosine(got, minilm.embeddings[picked[i]]);
    assert.ok(f32 >= 0.999, `sentence ${i}: cosine ${f32} to the f32 embedding`);
  }

  assert.equal(out.width, sample.width);
  assert.equal(out.rows.length, sample.rows.length, 'frames × channels');
  let worst = 0;
  for (let i = 0; i < out.rows.length; i++) worst = Math.max(worst, Math.abs(out.rows[i] - sample.rows[i]));
  t.diagnostic(`WebGPU vs native sample: max |Δ| = ${worst.toExponential(2)} over ${out.rows.length} values`);
  assert.ok(worst < sample.tolerance, `WebGPU sample differs from native by ${worst} (tolerance ${sample.tolerance})`);

  // DNO: the first iteration scores the plain sample, so its losses are the native ones; the
  // loss falls over the iterations; the regenerated clip is one window.
  t.diagnostic(`DNO on WebGPU: ${out.reports.length} iterations in ${out.refineMs.toFixed(0)} ms; totals ${out.reports.map((r) => r.total.toFixed(5)).join(' ')}`);
  assert.equal(out.reports.length, dnoRef.iterations.length);
  assert.deepEqual(out.reports.map((r) => r.stage_name), dnoRef.iterations.map((r) => r.stage_name));
  for (const k of ['contact', 'collision', 'smooth']) {
    const got = out.reports[0][k], want = dnoRef.iterations[0][k];
    assert.ok(Math.abs(got - want) <= 0.02 * Math.abs(want) + 1e-7, `first-iteration ${k}: WebGPU ${got} vs native ${want}`);
  }
  assert.ok(out.reports.every((r) => Number.isFinite(r.total)), 'finite losses');
  const first = out.reports[0].total, last = out.reports[out.reports.length - 1].total;
  assert.ok(last < first, `DNO loss did not fall on WebGPU: ${first} → ${last}`);
  assert.equal(out.refined, 60 * sample.width, 'one regenerated window of rows');
});
