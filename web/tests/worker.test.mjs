// The model in a Web Worker: while the page generates a clip, on the CPU path and on WebGPU
// (SwiftShader here), no main-thread task reaches 50 ms (PerformanceObserver 'longtask', from
// the Generate press to the clip shown), the networks run in the worker (one is running, and
// the clip arrives through it), and Stop ends a generation within about a step.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { mkdtempSync, rmSync, writeFileSync, mkdirSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { fileURLToPath } from 'node:url';
import { serveStatic } from './static-server.mjs';
import { CHROMIUM, ARGS_WEBGPU_CANVAS, guardOrigin } from './chromium.mjs';

const { chromium } = await import('playwright-core');
const dist = fileURLToPath(new URL('../dist/', import.meta.url));
const artifacts = fileURLToPath(new URL('../../artifacts/', import.meta.url));

/** The page's budget for one main-thread task during a generation (issue 19: under 50 ms). */
const LONG_TASK_MS = 50;

test('the model runs in a worker: no long main-thread task during Generate, on the CPU and on WebGPU; Stop within a step', { timeout: 900_000 }, async (t) => {
  mkdirSync(artifacts, { recursive: true });
  const { server, url } = await serveStatic(dist);
  const profile = mkdtempSync(join(tmpdir(), 'giraf-worker-'));
  const log = [];
  const pageErrors = [];
  let context;
  t.after(async () => {
    writeFileSync(join(artifacts, 'worker-console.log'), log.join('\n') + '\n');
    await context?.close().catch(() => {});
    server.close();
    rmSync(profile, { recursive: true, force: true });
  });
  context = await chromium.launchPersistentContext(profile, { executablePath: CHROMIUM, headless: true, args: ARGS_WEBGPU_CANVAS, viewport: { width: 1280, height: 720 } });
  const rows = [];
  for (const backend of ['cpu', 'webgpu']) {
    const page = await context.newPage();
    page.on('console', (m) => log.push(`[${backend}] [${m.type()}] ${m.text()}`));
    page.on('pageerror', (e) => { log.push(`[${backend}] [pageerror] ${e.stack ?? e}`); pageErrors.push(String(e)); });
    const offences = await guardOrigin(page, url);
    const state = () => page.evaluate(() => JSON.parse(JSON.stringify(window.__giraf)));
    const until = (fn, arg, timeout = 600_000) => page.waitForFunction(fn, arg, { timeout, polling: 100 });
    const ended = () => until(() => ['done', 'failed', 'stopped'].includes(window.__giraf.generation) || !!window.__giraf.error);

    // `warmup=0`: the Generate's own main-thread budget, with nothing else in the worker
    // (warmup.test.mjs runs the warm-up; a Generate pressed during it waits behind it).
    await page.goto(`${url}?model=${backend}&warmup=0`, { waitUntil: 'load' });
    await until(() => window.__giraf?.ready || !!window.__giraf?.error, null, 180_000);
    assert.equal((await state()).error, null);
    assert.equal((await state()).backend.split('+')[1], backend);

    // A whole Generate (the first: it loads the model files too) with the main thread watched.
    await page.fill('#prompt', 'open the microwave with the right hand');
    await page.fill('#steps', backend === 'cpu' ? '40' : '6');
    await page.fill('#seed', '3');
    await page.click('#generate');
    await ended();
    // Long-task entries are delivered after the task: give the observer a moment.
    await page.waitForTimeout(500);
    let s = await state();
    assert.equal(s.generation, 'done', `${backend}: ${s.generationError}`);
    assert.equal(s.modelInWorker, true);
    assert.ok(s.clipFrames > 0);
    assert.ok(page.workers().some((w) => /worker/.test(w.url())), `a model worker runs: ${page.workers().map((w) => w.url())}`);
    const [from, to] = s.generationSpan;
    const inside = s.longTasks.filter((l) => l.start + l.duration > from && l.start < to);
    const longest = Math.max(0, ...inside.map((l) => l.duration));
    const steps = s.progressLog.filter((p) => p.phase === 'sampling');
    t.diagnostic(`${backend}: Generate ${(to - from).toFixed(0)} ms, ${steps.length} steps, longest main-thread task ${longest.toFixed(0)} ms (${inside.length} ≥ ${LONG_TASK_MS} ms; page load: ${s.longTasks.length - inside.length}); showing the clip took ${JSON.stringify(s.clipShowMs, (k, v) => (typeof v === 'number' ? Math.round(v * 10) / 10 : v))} ms`);
    // The WebGPU work per DDIM step, counted in the worker: queue submissions, and buffer
    // maps (readbacks), of which a step needs one, the progress report's.
    const per = steps.slice(1).map((p, i) => ({ submits: p.gpuSubmits - steps[i].gpuSubmits, maps: p.gpuMaps - steps[i].gpuMaps }));
    const median = (xs) => [...xs].sort((a, b) => a - b)[Math.floor(xs.length / 2)] ?? 0;
    const gpu = { submitsPerStep: median(per.map((p) => p.submits)), mapsPerStep: median(per.map((p) => p.maps)), maxMapsPerStep: Math.max(0, ...per.map((p) => p.maps)) };
    t.diagnostic(`${backend}: per DDIM step ${gpu.submitsPerStep} GPU submissions (median), ${gpu.mapsPerStep} readbacks (median; max ${gpu.maxMapsPerStep})`);
    if (backend === 'webgpu') {
      assert.ok(gpu.submitsPerStep > 0, 'the WebGPU path submits work');
      assert.equal(gpu.maxMapsPerStep, 1, 'one readback per step: the progress report');
    } else {
      assert.equal(gpu.submitsPerStep + gpu.maxMapsPerStep, 0, 'the CPU path does not touch WebGPU');
    }
    rows.push({ backend, ms: to - from, longest, long: inside.length, ...gpu });
    if (inside.length) t.diagnostic(`${backend}: long tasks at ${inside.map((l) => `${(l.start - from).toFixed(0)} ms after the press (${l.duration.toFixed(0)} ms)`).join(', ')}; the clip was shown ${(to - from).toFixed(0)} ms after it`);
    assert.equal(inside.length, 0, `${backend}: main-thread tasks ≥ ${LONG_TASK_MS} ms during Generate: ${JSON.stringify(inside)}`);

    // Stop mid-sampling ends the generation after about the step in flight.
    await page.fill('#steps', '400');
    await page.fill('#seed', '4');
    await page.click('#generate');
    await until(() => window.__giraf.progressLog.filter((p) => p.phase === 'sampling').length >= 4);
    const log0 = (await state()).progressLog.filter((p) => p.phase === 'sampling');
    const stepMs = (log0.at(-1).t - log0[0].t) / (log0.length - 1);
    const pressedAt = await page.evaluate(() => { document.getElementById('stop').click(); return performance.now(); });
    await ended();
    const endedAt = await page.evaluate(() => performance.now());
    s = await state();
    assert.equal(s.generation, 'stopped', `${backend}: ${s.generationError}`);
    const latency = endedAt - pressedAt;
    t.diagnostic(`${backend}: Stop took ${latency.toFixed(0)} ms; a step takes ${stepMs.toFixed(0)} ms`);
    assert.ok(latency < 3 * stepMs + 1000, `${backend}: Stop within about a step (${latency.toFixed(0)} ms, a step ${stepMs.toFixed(0)} ms)`);
    assert.ok(s.progressLog.filter((p) => p.phase === 'sampling').length < 400);
    assert.deepEqual(await offences(), []);
    await page.close();
  }
  writeFileSync(join(artifacts, 'worker-long-tasks.json'), JSON.stringify(rows, null, 2) + '\n');
  assert.deepEqual(pageErrors, [], 'no uncaught errors');
});
