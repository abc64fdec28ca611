// The built page (web/dist) in headless Debian Chromium with WebGPU (SwiftShader): it becomes
// ready without console errors and its canvas shows the body and the object.
// Contract with the page (web/src/status.ts): window.__giraf = { ready, error, frames, body, object,
// points, warnings, ... }; it renders on demand, so a change is drawn when `frames` goes up. The
// pixel checks use the page's own controls: hiding the body must change the canvas (the body is
// drawn), moving the part slider must change it (the object is drawn and articulates), showing
// the BPS points (off by default) must change it (points are drawn). Screenshots and the console log go to artifacts/.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { mkdirSync, mkdtempSync, rmSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { fileURLToPath } from 'node:url';
import { serveStatic } from './static-server.mjs';
import { decodePng } from './png.mjs';
import { CHROMIUM, ARGS_WEBGPU_CANVAS, guardOrigin } from './chromium.mjs';

const { chromium } = await import('playwright-core').catch(() => {
  throw new Error('playwright-core is not installed in web/node_modules: run scripts/test.sh');
});

const dist = fileURLToPath(new URL('../dist/', import.meta.url));
const artifacts = fileURLToPath(new URL('../../artifacts/', import.meta.url));
const READY_MS = Number(process.env.GIRAF_BROWSER_READY_MS ?? 180_000);

/** Fraction of pixels whose colours differ by more than `tol` (sum of |dr|+|dg|+|db|). */
function changed(a, b, tol = 60) {
  assert.equal(a.width, b.width);
  assert.equal(a.height, b.height);
  let n = 0;
  for (let i = 0; i < a.rgba.length; i += 4) {
    const d = Math.abs(a.rgba[i] - b.rgba[i]) + Math.abs(a.rgba[i + 1] - b.rgba[i + 1]) + Math.abs(a.rgba[i + 2] - b.rgba[i + 2]);
    if (d > tol) n++;
  }
  return n / (a.width * a.height);
}

/** Fraction of pixels that differ from the most common colour of the top rows (the sky). */
function nonBackground(img, tol = 60) {
  const { width: w, height: h, rgba } = img;
  const counts = new Map();
  for (let i = 0; i < w * Math.max(1, Math.floor(h * 0.02)) * 4; i += 4) {
    const k = (rgba[i] << 16) | (rgba[i + 1] << 8) | rgba[i + 2];
    counts.set(k, (counts.get(k) ?? 0) + 1);
  }
  const [key] = [...counts.entries()].sort((x, y) => y[1] - x[1])[0];
  const bg = { rgba: new Uint8Array(rgba.length), width: w, height: h };
  for (let i = 0; i < bg.rgba.length; i += 4) bg.rgba.set([key >> 16, (key >> 8) & 255, key & 255, 255], i);
  return changed(img, bg, tol);
}

const pct = (f) => `${(f * 100).toFixed(2)}%`;

test('the page renders the body and the object with WebGPU', { timeout: READY_MS + 180_000 }, async (t) => {
  mkdirSync(artifacts, { recursive: true });
  const { server, url } = await serveStatic(dist);
  const profile = mkdtempSync(join(tmpdir(), 'giraf-chromium-'));
  const log = [];
  const errors = [];
  let context;
  t.after(async () => {
    writeFileSync(join(artifacts, 'browser-console.log'), log.join('\n') + '\n');
    await context?.close().catch(() => {});
    server.close();
    rmSync(profile, { recursive: true, force: true });
  });

  context = await chromium.launchPersistentContext(profile, {
    executablePath: CHROMIUM,
    headless: true,
    args: ARGS_WEBGPU_CANVAS,
    viewport: { width: 1280, height: 800 },
  });
  const page = context.pages()[0] ?? (await context.newPage());
  page.on('console', (m) => {
    const line = `[${m.type()}] ${m.text()}`;
    log.push(line);
    if (m.type() === 'error') errors.push(line);
  });
  page.on('pageerror', (e) => {
    log.push(`[pageerror] ${e.stack ?? e}`);
    errors.push(`[pageerror] ${e.message}`);
  });
  page.on('requestfailed', (r) => log.push(`[requestfailed] ${r.url()} ${r.failure()?.errorText}`));

  const state = () => page.evaluate(() => JSON.parse(JSON.stringify(window.__giraf ?? null)));
  const canvasShot = async (name) => {
    const png = await page.locator('canvas').first().screenshot();
    writeFileSync(join(artifacts, `browser-${name}.png`), png);
    return decodePng(png);
  };
  // Run `action`, then wait until the page has drawn at least one more frame and presented it.
  const redraw = async (what, action) => {
    const before = (await state()).frames;
    await action();
    await page
      .waitForFunction((n) => window.__giraf.frames > n || !!window.__giraf.error, before, { timeout: 60_000, polling: 100 })
      .catch(() => assert.fail(`no new frame after: ${what}`));
    await page.waitForTimeout(500);
  };

  const offences = await guardOrigin(page, url);
  const t0 = Date.now();
  await page.goto(url, { waitUntil: 'load' });
  const adapter = await page.evaluate(async () => {
    if (!navigator.gpu) return 'navigator.gpu is missing';
    const a = await navigator.gpu.requestAdapter();
    return a ? 'ok' : 'requestAdapter() returned null';
  });
  assert.equal(adapter, 'ok', 'WebGPU is not available in this Chromium');
  // "auto" puts the model on the wasm CPU path exactly when the adapter is a software one.
  const picked = await page.evaluate(async () => {
    const a = await navigator.gpu.requestAdapter();
    const i = a.info ?? {};
    const software = !!(i.isFallbackAdapter ?? a.isFallbackAdapter) || /swiftshader|llvmpipe|lavapipe|software/i.test(`${i.vendor} ${i.architecture} ${i.description}`);
    for (let k = 0; k < 100 && !window.__giraf?.backend; k++) await new Promise((r) => setTimeout(r, 50));
    return { software, status: window.__giraf.softwareGpu, backend: window.__giraf.backend };
  });
  t.diagnostic(`adapter is software: ${picked.software}; model backend ${picked.backend}`);
  assert.equal(picked.status, picked.software);
  assert.equal(picked.backend, picked.software ? 'webgpu+cpu' : 'webgpu+webgpu');

  // Ready, with the body and the object loaded (or failed), and no render still pending.
  try {
    await page.waitForFunction(
      () => {
        const g = window.__giraf;
        return !!g && (!!g.error || (g.ready === true && g.body === true && g.object !== null));
      },
      null,
      { timeout: READY_MS, polling: 500 },
    );
  } catch {
    await page.screenshot({ path: join(artifacts, 'browser-page.png') }).catch(() => {});
    assert.fail(
      `page not ready after ${READY_MS} ms; window.__giraf = ${JSON.stringify(await state().catch(() => '?'))}; ` +
        `console errors:\n${errors.join('\n')}`,
    );
  }
  // Let the frame that follows the object load land.
  for (let last = -1, s = await state(); s.frames !== last && !s.error; s = await state()) {
    last = s.frames;
    await page.waitForTimeout(1000);
  }
  const s0 = await state();
  t.diagnostic(`ready after ${Date.now() - t0} ms: ${JSON.stringify(s0)}`);
  await page.screenshot({ path: join(artifacts, 'browser-page.png') });
  assert.equal(s0.error, null, `the page reported an error: ${s0.error}`);
  assert.deepEqual(s0.warnings, [], 'the page reported warnings');
  assert.ok(s0.frames > 0, 'no frame drawn');
  assert.deepEqual(errors, [], 'console errors');

  const full = await canvasShot('canvas');
  t.diagnostic(`canvas ${full.width}x${full.height}, ${pct(nonBackground(full))} not background`);
  assert.ok(nonBackground(full) > 0.01, `the canvas is (almost) all background: ${pct(nonBackground(full))}`);

  // The basis points are a teaching view, off at first: picking a point view draws them, and
  // "none" hides them again.
  assert.equal(s0.points, 0, 'no BPS points veil the object by default');
  assert.equal(await page.isChecked('#show-points'), false);
  assert.equal(s0.contactView, 'none');
  await redraw('showing the BPS distance view', () => page.selectOption('#contact-view', 'distance'));
  const withPoints = await canvasShot('canvas-points');
  const shown = (await state()).points;
  const f = changed(full, withPoints);
  t.diagnostic(`BPS points (${shown}): ${pct(f)} of the canvas`);
  assert.ok(shown > 0 && (await page.isChecked('#show-points')), 'the distance view shows the points');
  assert.ok(f > 0.0005, `showing ${shown} BPS points changed only ${pct(f)} of the canvas`);
  await redraw('hiding the BPS points', () => page.selectOption('#contact-view', 'none'));
  const noPoints = await canvasShot('canvas-no-points');
  assert.equal((await state()).points, 0);
  assert.ok(changed(full, noPoints) < 0.0005, 'the "none" view is the default view again');

  await redraw('hiding the body', () => page.uncheck('#show-body'));
  const noBody = await canvasShot('canvas-no-body');
  const body = changed(noPoints, noBody);
  t.diagnostic(`body: ${pct(body)} of the canvas`);
  assert.ok(body > 0.005, `hiding the body changed only ${pct(body)} of the canvas`);

  await redraw('moving the part to the other end of its range', () =>
    page.evaluate(() => {
      const r = document.getElementById('state');
      r.value = Number(r.value) > (Number(r.min) + Number(r.max)) / 2 ? r.min : r.max;
      r.dispatchEvent(new Event('input', { bubbles: true }));
    }),
  );
  const moved = await canvasShot('canvas-part-moved');
  const part = changed(noBody, moved);
  t.diagnostic(`object part moved (${s0.object}, state ${s0.partState} -> ${(await state()).partState}): ${pct(part)} of the canvas`);
  assert.ok(part > 0.002, `moving the ${s0.object}'s part changed only ${pct(part)} of the canvas`);
  assert.ok(nonBackground(noBody) > 0.005, 'with the body hidden the canvas is (almost) all background: no object');

  assert.equal((await state()).error, null);
  assert.deepEqual(errors, [], 'console errors');
  assert.deepEqual(await offences(), [], 'requests to other origins or CSP violations');
});
