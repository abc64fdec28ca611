// The page under a person who does not wait: Stop mid-sampling, Generate pressed again while a
// generation runs, the object changed mid-generation, the model backend switched mid-generation,
// and the GPU device lost during a DNO run. Each must end in a consistent state: the clip shown
// is the one the last finished request made, in its own scene; no step runs after a stop; no
// uncaught error. Headless Chromium, the model on the CPU path (SwiftShader: the page's "auto").
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { mkdirSync, mkdtempSync, rmSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { fileURLToPath } from 'node:url';
import { serveStatic } from './static-server.mjs';
import { CHROMIUM, ARGS_WEBGPU_CANVAS, guardOrigin } from './chromium.mjs';

const { chromium } = await import('playwright-core');
const dist = fileURLToPath(new URL('../dist/', import.meta.url));
const artifacts = fileURLToPath(new URL('../../artifacts/', import.meta.url));

/** A headless Chromium on a fresh profile over the built page, its console kept in
 * artifacts/<name>-console.log and its uncaught errors in `pageErrors`; closed after the test. */
async function launch(t, name) {
  mkdirSync(artifacts, { recursive: true });
  const { server, url } = await serveStatic(dist);
  const profile = mkdtempSync(join(tmpdir(), `giraf-${name}-`));
  const log = [];
  const pageErrors = [];
  let context;
  t.after(async () => {
    writeFileSync(join(artifacts, `${name}-console.log`), log.join('\n') + '\n');
    await context?.close().catch(() => {});
    server.close();
    rmSync(profile, { recursive: true, force: true });
  });
  context = await chromium.launchPersistentContext(profile, { executablePath: CHROMIUM, headless: true, args: ARGS_WEBGPU_CANVAS, viewport: { width: 1280, height: 720 } });
  const page = context.pages()[0] ?? (await context.newPage());
  page.on('console', (m) => log.push(`[${m.type()}] ${m.text()}`));
  page.on('pageerror', (e) => { log.push(`[pageerror] ${e.stack ?? e}`); pageErrors.push(String(e)); });
  return { url, page, pageErrors };
}

test('Stop, Generate twice, inputs and backend changed mid-generation, device lost during DNO', { timeout: 900_000 }, async (t) => {
  const { url, page, pageErrors } = await launch(t, 'concurrency');
  const offences = await guardOrigin(page, url);
  const state = () => page.evaluate(() => JSON.parse(JSON.stringify(window.__giraf)));
  const until = (fn, arg, timeout = 300_000) => page.waitForFunction(fn, arg, { timeout, polling: 50 });
  const sampled = () => page.evaluate(() => window.__giraf.progressLog.filter((p) => p.phase === 'sampling' || p.phase === 'dno').length);
  const ended = () => until(() => ['done', 'failed', 'stopped'].includes(window.__giraf.generation) || !!window.__giraf.error);

  await page.goto(url, { waitUntil: 'load' });
  await until(() => window.__giraf?.ready || !!window.__giraf?.error, null, 180_000);
  assert.equal((await state()).error, null);
  assert.ok((await state()).backend.endsWith('+cpu'), `the CPU path on a software GPU: ${(await state()).backend}`);
  assert.equal(await page.isDisabled('#stop'), true, 'Stop is off while nothing runs');

  // 1. Stop mid-sampling: no step after the one in flight, no clip, the page ready again.
  await page.fill('#prompt', 'open the microwave with the right hand');
  await page.fill('#steps', '200');
  await page.fill('#seed', '1');
  await page.click('#generate');
  await until(() => window.__giraf.progressLog.filter((p) => p.phase === 'sampling').length >= 3);
  assert.equal(await page.isDisabled('#stop'), false, `Stop is on while generating (${(await state()).generation})`);
  await page.click('#stop');
  const atStop = await sampled();
  await ended();
  let s = await state();
  assert.equal(s.generation, 'stopped', `stopped: ${s.generationError}`);
  assert.ok(s.progressLog.length - 1 <= atStop + 1, `at most the step in flight ran after Stop (${atStop} → ${s.progressLog.length - 1})`);
  assert.ok(s.progressLog.filter((p) => p.phase === 'sampling').length < 200, 'the sampling did not run to the end');
  assert.equal(s.clipFrames, 0, 'a stopped generation shows no clip');
  assert.equal(s.generationsStopped, 1);
  assert.equal(await page.isDisabled('#stop'), true);
  assert.match(await page.textContent('#progress-label'), /stopped/);

  // 2. Generate pressed again mid-generation: the first stops, the second runs with the inputs
  // as they were at the second press; one clip, from the second request.
  await page.fill('#seed', '2');
  await page.click('#generate');
  await until(() => window.__giraf.progressLog.filter((p) => p.phase === 'sampling').length >= 2);
  await page.fill('#prompt', 'close the microwave');
  await page.fill('#seed', '3');
  await page.fill('#steps', '6');
  await page.click('#generate');
  await until(() => window.__giraf.generation === 'done' || window.__giraf.generation === 'failed' || !!window.__giraf.error);
  s = await state();
  assert.equal(s.generation, 'done', `the second press: ${s.generationError}`);
  assert.equal(s.generationsStarted, 3);
  assert.equal(s.generationsStopped, 2, 'the first press was stopped by the second');
  const shown = JSON.parse(s.clipRequest);
  assert.equal(shown.seed, 3);
  assert.equal(shown.prompt, 'close the microwave');
  assert.equal(shown.steps, 6);
  assert.ok(s.clipFrames > 0);
  assert.equal(s.inputsChangedSinceClip, false);
  const hash = await page.evaluate(() => decodeURIComponent(location.hash));
  assert.match(hash, /"seed":3/, `the share link names the shown clip: ${hash}`);

  // 3. The object changed mid-generation: the clip is shown with the object it was made for,
  // and the page says the inputs changed.
  await page.fill('#steps', '200');
  await page.fill('#seed', '4');
  await page.click('#generate');
  await until(() => window.__giraf.progressLog.filter((p) => p.phase === 'sampling').length >= 2);
  await page.selectOption('#object', 'drawer');
  await ended();
  s = await state();
  assert.equal(s.generation, 'done', `with the object changed: ${s.generationError}`);
  assert.equal(JSON.parse(s.clipRequest).object, 'microwave');
  assert.equal(s.object, 'microwave', 'the viewer shows the clip with its own object');
  assert.equal(s.inputsChangedSinceClip, true);
  assert.match(await page.textContent('#progress-label'), /inputs changed/);
  const clipStates = s.clipStates;

  // 4. The model backend switched mid-generation: the running one finishes on the old model
  // (freeing it under a running generation used to throw), which is dropped afterwards.
  await page.selectOption('#object', 'microwave');
  await until(() => window.__giraf.object === 'microwave');
  await page.fill('#steps', '200');
  await page.fill('#seed', '5');
  await page.click('#generate');
  await until(() => window.__giraf.progressLog.filter((p) => p.phase === 'sampling').length >= 2);
  await page.selectOption('#model-backend', 'webgpu');
  await ended();
  s = await state();
  assert.equal(s.generation, 'done', `with the backend switched: ${s.generationError}`);
  assert.equal(s.backend.split('+')[1], 'webgpu');
  await page.selectOption('#model-backend', 'cpu');
  assert.notDeepEqual(s.clipStates, clipStates, 'a new clip replaced the old');

  // 5. The GPU device lost during a DNO run: the viewer recovers while DNO goes on; Stop ends
  // the run within an iteration; the next Generate works and draws.
  await page.check('#dno');
  await page.fill('#seed', '6');
  await page.click('#generate');
  await until(() => window.__giraf.progressLog.filter((p) => p.phase === 'dno').length >= 1);
  await page.evaluate(() => window.__girafLoseDevice());
  // The loss shows at the next frame the viewer draws (rendering is on demand).
  await page.waitForTimeout(300);
  await page.selectOption('#contact-view', 'contacts');
  await until(() => window.__giraf.deviceRecoveries > 0 || !!window.__giraf.error, null, 120_000);
  const afterLoss = await sampled();
  await until((n) => window.__giraf.progressLog.filter((p) => p.phase === 'dno').length > n || window.__giraf.generation !== 'dno', afterLoss);
  s = await state();
  assert.equal(s.error, null, `recovery: ${s.error}`);
  assert.equal(s.deviceLosses, 1);
  if (s.generation === 'dno') {
    // (a disabled button ignores the click: the run may end on its own meanwhile)
    await page.evaluate(() => document.getElementById('stop').click());
    await ended();
    s = await state();
    assert.ok(['stopped', 'done'].includes(s.generation), `DNO after the loss: ${s.generation} ${s.generationError}`);
  }
  await page.uncheck('#dno');
  await page.fill('#steps', '4');
  await page.fill('#seed', '7');
  const framesBefore = s.frames;
  await page.click('#generate');
  await ended();
  s = await state();
  assert.equal(s.generation, 'done', `after the device loss: ${s.generationError}`);
  assert.equal(JSON.parse(s.clipRequest).seed, 7);
  await until((n) => window.__giraf.frames > n, framesBefore, 60_000);
  writeFileSync(join(artifacts, 'concurrency-end.png'), await page.locator('canvas').first().screenshot());

  assert.deepEqual(pageErrors, [], 'no uncaught errors');
  assert.deepEqual(await offences(), []);
});

// A device loss can come while the page is still fetching its assets: recovery must rebuild
// what exists at that moment and the boot must go on (it once reached for controls wired later,
// which threw, and the page died with "device-lost … could not be made").
test('the GPU device lost while the assets load', { timeout: 300_000 }, async (t) => {
  const { url, page, pageErrors } = await launch(t, 'early-loss');
  // Hold the standing pose back until the device has been lost and the loss seen.
  let release;
  const held = new Promise((resolve) => (release = resolve));
  let asked = false;
  await page.route('**/assets/model/start_pose.json', async (route) => {
    asked = true;
    await held;
    await route.continue();
  });
  await page.goto(url, { waitUntil: 'load' });
  const until = (fn, arg, timeout = 180_000) => page.waitForFunction(fn, arg, { timeout, polling: 50 });
  await until(() => typeof window.__girafLoseDevice === 'function' || !!window.__giraf?.error);
  await until(() => window.__giraf.body || window.__giraf.warnings.length > 0 || !!window.__giraf.error);
  for (let i = 0; i < 100 && !asked; i++) await page.waitForTimeout(100);
  assert.ok(asked, 'the page is waiting for its standing pose');
  await page.evaluate(() => window.__girafLoseDevice());
  // The loss shows at the next frame drawn: resizing the view asks for one.
  await page.setViewportSize({ width: 1200, height: 700 });
  // Recovered (or failed) while the boot still waits: what it rebuilds is what exists now.
  await until(() => window.__giraf.deviceRecoveries > 0 || !!window.__giraf.error, null, 60_000);
  const during = await page.evaluate(() => ({ error: window.__giraf.error, object: window.__giraf.object }));
  assert.equal(during.error, null, `recovery during the boot: ${during.error}`);
  assert.equal(during.object, null, 'the recovery ran before the object was loaded');
  release();
  await until(() => window.__giraf.object === 'microwave' || !!window.__giraf.error);
  const s = await page.evaluate(() => JSON.parse(JSON.stringify(window.__giraf)));
  t.diagnostic(`losses ${s.deviceLosses}, recoveries ${s.deviceRecoveries}, object ${s.object}, frames ${s.frames}`);
  assert.equal(s.error, null, `recovery during the boot: ${s.error}`);
  assert.equal(s.deviceLosses, 1);
  assert.equal(s.deviceRecoveries, 1);
  assert.ok(s.body, 'the body came back');
  const frames = s.frames;
  await page.selectOption('#contact-view', 'contacts');
  await until((n) => window.__giraf.frames > n, frames, 60_000);
  assert.deepEqual(pageErrors, [], 'no uncaught errors');
});
