// The WebGPU warm-up (issue 19, item 5): on a page that will run the model on WebGPU, the worker
// compiles and tunes every kernel of a Generate while the page idles — a one-step generation
// with an untrained MiniLM, whose 24 MB of weights it does not fetch. Measured on SwiftShader
// (a CPU emulation: compiles cost more than on a GPU driver, but there are as many): from the
// press to the first DDIM step of the first Generate, with the warm-up (waited for) and without
// it (`?warmup=0`), each in a fresh browser profile so that no shader cache is shared.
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

test('the WebGPU kernels are compiled before the first Generate, without fetching MiniLM', { timeout: 900_000 }, async (t) => {
  mkdirSync(artifacts, { recursive: true });
  const { server, url } = await serveStatic(dist);
  const log = [];
  t.after(() => {
    writeFileSync(join(artifacts, 'warmup-console.log'), log.join('\n') + '\n');
    server.close();
  });
  const rows = {};
  for (const warm of [true, false]) {
    const profile = mkdtempSync(join(tmpdir(), 'giraf-warmup-'));
    const context = await chromium.launchPersistentContext(profile, { executablePath: CHROMIUM, headless: true, args: ARGS_WEBGPU_CANVAS, viewport: { width: 1280, height: 720 } });
    try {
      const fetched = [];
      context.on('request', (r) => fetched.push(r.url()));
      const page = await context.newPage();
      page.on('console', (m) => log.push(`[warm ${warm}] [${m.type()}] ${m.text()}`));
      page.on('pageerror', (e) => log.push(`[warm ${warm}] [pageerror] ${e.stack ?? e}`));
      const offences = await guardOrigin(page, url);
      const state = () => page.evaluate(() => JSON.parse(JSON.stringify(window.__giraf)));
      const until = (fn, arg, timeout = 600_000) => page.waitForFunction(fn, arg, { timeout, polling: 100 });
      await page.goto(`${url}?model=webgpu${warm ? '' : '&warmup=0'}`, { waitUntil: 'load' });
      await until(() => window.__giraf?.ready || !!window.__giraf?.error, null, 180_000);
      let s = await state();
      assert.equal(s.error, null);
      if (warm) {
        // `ready` is the first rendered frame, which can come before the page has loaded its
        // object and started the warm-up: the page must start it on its own soon after.
        await until(() => window.__giraf.warmUp !== 'off', null, 60_000);
        s = await state();
        assert.ok(['running', 'done'].includes(s.warmUp), `a WebGPU page starts warming up on its own: ${s.warmUp} ${s.warmUpError}`);
        await until(() => window.__giraf.warmUp !== 'running');
        s = await state();
        assert.equal(s.warmUp, 'done', `warm-up: ${s.warmUpError}`);
        const minilm = fetched.filter((u) => u.includes('model.safetensors'));
        assert.deepEqual(minilm, [], 'the warm-up does not fetch MiniLM\'s weights');
        assert.ok(fetched.some((u) => u.includes('denoiser.bpk')), 'the warm-up ran the denoiser');
        t.diagnostic(`warm-up: ${s.warmUpMs.toFixed(0)} ms`);
      } else {
        assert.equal(s.warmUp, 'off');
      }
      await page.fill('#prompt', 'open the microwave with the right hand');
      await page.fill('#steps', '3');
      const pressed = await page.evaluate(() => { document.getElementById('generate').click(); return performance.now(); });
      await until(() => ['done', 'failed', 'stopped'].includes(window.__giraf.generation) || !!window.__giraf.error);
      s = await state();
      assert.equal(s.generation, 'done', s.generationError);
      const at = (phase, step) => s.progressLog.find((p) => p.phase === phase && p.step === step)?.t;
      const text = at('text', 0);
      const first = at('sampling', 1);
      const second = at('sampling', 2);
      assert.ok(text && first && second, JSON.stringify(s.progressLog));
      rows[warm ? 'warm' : 'cold'] = {
        // The model files load before the text phase: from there on it is kernels and work.
        textToFirstStepMs: first - text,
        secondStepMs: second - first,
        pressToFirstStepMs: first - pressed,
        warmUpMs: s.warmUpMs,
      };
      t.diagnostic(`${warm ? 'with' : 'without'} the warm-up: text phase → first DDIM step ${(first - text).toFixed(0)} ms, the second step ${(second - first).toFixed(0)} ms, press → first step ${(first - pressed).toFixed(0)} ms`);
      assert.deepEqual(await offences(), []);
    } finally {
      await context.close().catch(() => {});
      rmSync(profile, { recursive: true, force: true });
    }
  }
  writeFileSync(join(artifacts, 'warmup.json'), JSON.stringify(rows, null, 2) + '\n');
  // Warmed, the first step costs about what a warm step does; cold, it also compiles.
  const { warm, cold } = rows;
  t.diagnostic(`text → first step: ${(warm.textToFirstStepMs / cold.textToFirstStepMs).toFixed(2)}× the cold time`);
  assert.ok(warm.textToFirstStepMs < 0.75 * cold.textToFirstStepMs, JSON.stringify(rows));
});
