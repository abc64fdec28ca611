// The page's sizes and times, measured in headless Chromium (WebGPU on SwiftShader unless the
// machine has a GPU Chromium can use): wasm size raw and gzipped, what a first visit downloads,
// time to the first rendered frame, the first Generate (model load included), and the time per
// DDIM step once the model is loaded, unguided and guided. Prints one JSON object.
//
//   node scripts/bench_page.mjs [--steps 10] [--windows 1] [--cpu | --webgpu] [--dist DIR]
//
// --dist measures another build of the page (default web/dist), e.g. a copy of the previous one,
// so two builds compare in one sitting.
//
// --cpu runs the model on the CPU inside the wasm (the page's `?model=cpu`; rendering stays on
// WebGPU). --webgpu keeps the model on WebGPU even on a software adapter (the page's
// `?model=webgpu`); without either the page's "auto" picks, which is the CPU on SwiftShader.
//
// Not a test (it asserts nothing and takes minutes on SwiftShader); docs/perf.md quotes it.
import { mkdtempSync, readFileSync, readdirSync, rmSync, statSync } from 'node:fs';
import { gzipSync } from 'node:zlib';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { fileURLToPath } from 'node:url';
import { serveStatic } from '../web/tests/static-server.mjs';
import { CHROMIUM, ARGS_WEBGPU_CANVAS } from '../web/tests/chromium.mjs';

const { chromium } = await import('../web/node_modules/playwright-core/index.mjs');
const args = process.argv.slice(2);
const opt = (name, fallback) => {
  const i = args.indexOf(`--${name}`);
  return i >= 0 ? Number(args[i + 1]) : fallback;
};
const STEPS = opt('steps', 10);
const WINDOWS = opt('windows', 1);
const CPU = args.includes('--cpu');
const WEBGPU = args.includes('--webgpu');
const distArg = args.indexOf('--dist');
const dist = distArg >= 0 ? args[distArg + 1] : fileURLToPath(new URL('../web/dist/', import.meta.url));

const wasmFile = readdirSync(join(dist, 'static')).find((f) => f.endsWith('.wasm'));
const wasm = readFileSync(join(dist, 'static', wasmFile));
const manifest = JSON.parse(readFileSync(join(dist, 'models', 'manifest.json'), 'utf8'));
const modelFiles = manifest.files ?? manifest;
const modelBytes = Object.values(modelFiles).reduce((n, f) => n + (f.bytes ?? f.size ?? 0), 0);
const sizeOf = (p) => statSync(join(dist, p)).size;

const { server, url } = await serveStatic(dist);
const profile = mkdtempSync(join(tmpdir(), 'giraf-bench-'));
const context = await chromium.launchPersistentContext(profile, { executablePath: CHROMIUM, headless: true, args: ARGS_WEBGPU_CANVAS, viewport: { width: 1100, height: 700 } });
const state = (page) => page.evaluate(() => JSON.parse(JSON.stringify(window.__giraf)));
const median = (xs) => {
  const s = [...xs].sort((a, b) => a - b);
  return s.length ? (s.length % 2 ? s[(s.length - 1) / 2] : 0.5 * (s[s.length / 2 - 1] + s[s.length / 2])) : null;
};
try {
  const page = context.pages()[0] ?? (await context.newPage());
  await page.goto(CPU ? `${url}?model=cpu` : WEBGPU ? `${url}?model=webgpu` : url, { waitUntil: 'load' });
  await page.waitForFunction(() => window.__giraf?.ready || !!window.__giraf?.error, null, { timeout: 180_000, polling: 100 });
  const ready = await state(page);
  if (ready.error) throw new Error(ready.error);

  const generate = async (guidance) => {
    await page.fill('#prompt', 'a person opens the microwave with the right hand');
    await page.fill('#steps', String(STEPS));
    await page.fill('#windows', String(WINDOWS));
    await page.fill('#guidance', String(guidance));
    // The previous clip plays when ready: let it end, so its frames do not share the CPU with
    // the steps being timed.
    await page.waitForFunction(() => !window.__giraf.playing, null, { timeout: 120_000, polling: 100 });
    const started = (await state(page)).generationsStarted;
    const clicked = await page.evaluate(() => performance.now());
    await page.click('#generate');
    await page.waitForFunction((n) => window.__giraf.generationsStarted > n && ['done', 'failed'].includes(window.__giraf.generation), started, { timeout: 1_800_000, polling: 100 });
    const s = await state(page);
    if (s.generation !== 'done') throw new Error(s.generationError);
    const steps = s.progressLog.filter((p) => p.phase === 'sampling');
    const text = s.progressLog.find((p) => p.phase === 'text');
    const gaps = steps.slice(1).map((p, i) => p.t - steps[i].t);
    const shown = await page.evaluate(() => performance.now());
    return {
      guidance,
      click_to_done_ms: Math.round(shown - clicked),
      text_to_first_step_ms: text && steps[0] ? Math.round(steps[0].t - text.t) : null,
      step_ms_median: median(gaps),
      steps: steps.length,
    };
  };
  const first = await generate(1); // loads the model: its download + upload + shader compiles
  const unguided = await generate(1);
  const guided = await generate(2);
  const after = await state(page);
  console.log(JSON.stringify({
    browser: await context.browser()?.version?.() ?? 'chromium',
    adapter: ready.adapter,
    backend: ready.backend,
    wasm_file: wasmFile,
    wasm_bytes: wasm.length,
    wasm_gzip_bytes: gzipSync(wasm, { level: 9 }).length,
    model_files_bytes: modelBytes,
    model_bytes_fetched: after.modelBytes,
    first_visit_assets_bytes: { body_glb: sizeOf('assets/body.glb'), microwave_glb: sizeOf('assets/objects/microwave.glb') },
    first_frame_ms: Math.round(ready.firstFrameMs),
    first_generate: first,
    warm_unguided: unguided,
    warm_guided: guided,
    steps: STEPS,
    windows: WINDOWS,
  }, null, 2));
} finally {
  await context.close().catch(() => {});
  server.close();
  rmSync(profile, { recursive: true, force: true });
}
