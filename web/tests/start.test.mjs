// What a newcomer meets first, in headless Chromium (the model on the wasm CPU path, fast
// enough for real step counts): a hostile share link is refused without harming the model; the
// body stands where the generation will start, facing the object, and moves with the start
// distance; a trap in the model worker's wasm replaces the worker (the page says so, and the
// next Generate works and gives the same motion); and the camera closes in on the part and the
// hands from the first contact, the part at least a fifth of the canvas tall.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { mkdirSync, mkdtempSync, rmSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { fileURLToPath } from 'node:url';
import { serveStatic } from './static-server.mjs';
import { CHROMIUM, ARGS_WEBGPU_CANVAS } from './chromium.mjs';

const { chromium } = await import('playwright-core');
const dist = fileURLToPath(new URL('../dist/', import.meta.url));
const artifacts = fileURLToPath(new URL('../../artifacts/', import.meta.url));

test('hostile link, start pose, a trapped worker replaced, the close-up', { timeout: 900_000 }, async (t) => {
  mkdirSync(artifacts, { recursive: true });
  const { server, url } = await serveStatic(dist);
  const profile = mkdtempSync(join(tmpdir(), 'giraf-start-'));
  const log = [];
  let context;
  t.after(async () => {
    writeFileSync(join(artifacts, 'start-console.log'), log.join('\n') + '\n');
    await context?.close().catch(() => {});
    server.close();
    rmSync(profile, { recursive: true, force: true });
  });
  context = await chromium.launchPersistentContext(profile, { executablePath: CHROMIUM, headless: true, args: ARGS_WEBGPU_CANVAS, viewport: { width: 1280, height: 760 } });
  const page = context.pages()[0] ?? (await context.newPage());
  page.on('console', (m) => log.push(`[${m.type()}] ${m.text()}`));
  page.on('pageerror', (e) => log.push(`[pageerror] ${e.stack ?? e}`));
  const state = () => page.evaluate(() => JSON.parse(JSON.stringify(window.__giraf)));
  const untilEnd = () =>
    page.waitForFunction(() => ['done', 'failed'].includes(window.__giraf.generation) || !!window.__giraf.error, null, { timeout: 300_000, polling: 200 });
  const scrub = async (frame) => {
    const before = (await state()).frames;
    await page.locator('#timeline').evaluate((e, f) => {
      e.value = String(f);
      e.dispatchEvent(new Event('input'));
    }, frame);
    await page.waitForFunction((n) => window.__giraf.frames > n, before, { timeout: 60_000, polling: 50 });
    return state();
  };

  // 1. The link from the report: a fridge 1e30 m away. Refused, naming the field; nothing runs.
  const hostile = { prompt: 'open the fridge', object: 'refrigerator', placement: { x: 1e30, z: 0, yaw_deg: 0 } };
  await page.goto(`${url}?model=cpu#r=${encodeURIComponent(JSON.stringify(hostile))}`, { waitUntil: 'load' });
  // Ready, with the body placed in front of the loaded object (the object arrives after the first frame).
  await page.waitForFunction(() => (window.__giraf?.ready && window.__giraf.previewRoot.length === 3 && window.__giraf.objectCenter.length === 2) || !!window.__giraf?.error, null, { timeout: 180_000, polling: 200 });
  let s = await state();
  assert.equal(s.error, null);
  const refusal = s.warnings.find((w) => /share link not used/.test(w));
  t.diagnostic(`hostile link: ${refusal}`);
  assert.match(refusal ?? '', /placement\.x/);
  assert.equal(s.generation, 'idle', 'a refused link generates nothing');

  // 2. The body stands where the generation will start: the start distance in front of the
  // object, facing it, and it moves there when the distance changes.
  const facingError = (st) => {
    const [x, , z] = st.previewRoot;
    const [cx, cz] = st.objectCenter;
    const want = (Math.atan2(cx - x, cz - z) * 180) / Math.PI;
    return Math.abs(((st.previewHeadingDeg - want + 540) % 360) - 180);
  };
  s = await state();
  t.diagnostic(`preview: root ${s.previewRoot.map((v) => v.toFixed(3))}, heading ${s.previewHeadingDeg.toFixed(1)}°, object ${s.objectCenter.map((v) => v.toFixed(3))}`);
  assert.ok(facingError(s) <= 10, `the body faces the object (off by ${facingError(s).toFixed(1)}°)`);
  const at2 = s.previewRoot;
  await page.fill('#distance', '3');
  await page.waitForFunction((r) => window.__giraf.previewRoot[0] !== r[0] || window.__giraf.previewRoot[2] !== r[2], at2, { timeout: 30_000, polling: 100 });
  const at3 = (await state()).previewRoot;
  const moved = Math.hypot(at3[0] - at2[0], at3[2] - at2[2]);
  assert.ok(Math.abs(moved - 1) <= 0.05, `a metre more start distance moved the body ${moved.toFixed(3)} m`);
  assert.ok(facingError(await state()) <= 10);
  await page.fill('#distance', '2');
  await page.waitForFunction((r) => Math.hypot(window.__giraf.previewRoot[0] - r[0], window.__giraf.previewRoot[2] - r[2]) < 1e-4, at2, { timeout: 30_000, polling: 100 });

  // A real clip: the generation starts exactly where the body stood.
  await page.fill('#prompt', 'a person opens the microwave with the right hand');
  await page.selectOption('#object', 'microwave');
  await page.waitForFunction(() => window.__giraf.object === 'microwave', null, { timeout: 60_000 });
  const preview = (await state()).previewRoot;
  await page.fill('#steps', '20');
  await page.fill('#windows', '2');
  await page.fill('#seed', '1');
  await page.click('#generate');
  await untilEnd();
  s = await state();
  assert.equal(s.generation, 'done', `generation: ${s.generationError}`);
  const start = s.clipRoots.slice(0, 3);
  const off = Math.hypot(start[0] - preview[0], start[2] - preview[2]);
  t.diagnostic(`clip starts ${(off * 100).toFixed(2)} cm from where the body stood`);
  assert.ok(off <= 0.05, `the clip starts ${off} m from the preview`);
  const roots = s.clipRoots;

  // 3. A trap in the worker's wasm, with a Generate queued behind it (the hang of the report):
  // the worker is replaced, the queued generation fails saying so, and the next one works and
  // gives the same motion.
  await page.evaluate(() => {
    void window.__girafTrapModel();
    document.getElementById('generate').click();
  });
  await untilEnd();
  s = await state();
  t.diagnostic(`after the trap: ${s.generation}: ${s.generationError}`);
  assert.equal(s.generation, 'failed');
  assert.match(s.generationError ?? '', /crashed.*restarted/);
  assert.match(await page.textContent('#progress-label'), /crashed/);
  assert.equal(s.modelRestarts, 1);
  assert.ok(s.warnings.some((w) => /model-restarted/.test(w)));
  await page.click('#generate');
  await untilEnd();
  s = await state();
  assert.equal(s.generation, 'done', `the Generate after the trap: ${s.generationError}`);
  assert.equal(s.error, null);
  let worst = 0;
  for (let i = 0; i < roots.length; i++) worst = Math.max(worst, Math.abs(roots[i] - s.clipRoots[i]));
  assert.ok(s.clipRoots.length === roots.length && worst < 1e-5, `the fresh worker gave another motion (max |Δ| ${worst} m)`);

  // 4. The camera: the overview for the walk, the close-up from the first contact on (by
  // default), where the part is at least a fifth of the canvas tall; the close-up can also be
  // chosen for the whole clip, the overview too.
  await page.waitForFunction(() => !window.__giraf.playing, null, { timeout: 120_000, polling: 200 });
  s = await state();
  const contact = s.firstContactFrame;
  t.diagnostic(`first contact at frame ${contact} of ${s.clipFrames}`);
  assert.ok(contact > 0, 'the opening clip has a first contact');
  assert.equal((await scrub(0)).cameraShot, 'overview');
  const heights = [];
  for (const f of [contact, Math.round((contact + s.clipFrames - 1) / 2), s.clipFrames - 1]) {
    const at = await scrub(f);
    assert.equal(at.cameraShot, 'closeup', `frame ${f}`);
    heights.push(at.partScreenHeight);
    if (f === contact) await page.screenshot({ path: join(artifacts, 'start-closeup.png') });
  }
  t.diagnostic(`part height in the close-up: ${heights.map((h) => `${(h * 100).toFixed(0)} %`).join(', ')}`);
  assert.ok(heights.every((h) => h >= 0.2), `the part is at least a fifth of the canvas tall: ${heights}`);
  await page.selectOption('#camera', 'overview');
  const wide = await scrub(contact);
  assert.equal(wide.cameraShot, 'overview');
  assert.ok(wide.partScreenHeight < heights[0], 'the overview shows the part smaller');
  // Each contact view's legend and its one-sentence caption are on screen with the view, not
  // below the panel's fold.
  for (const view of ['distance', 'contacts', 'hands', 'surface', 'clip']) {
    await page.selectOption('#contact-view', view);
    const box = await page.locator('#legend').boundingBox();
    const caption = (await page.textContent('#legend-text')).trim();
    assert.ok(box && box.y >= 0 && box.y + box.height <= 760 && box.x + box.width <= 1280, `${view}: the legend is on screen at 1280×760: ${JSON.stringify(box)}`);
    assert.ok(caption.length > 20 && caption.split(/[.:;]\s+[A-Z]/).length === 1, `${view}: one sentence: ${caption}`);
  }
  await page.selectOption('#contact-view', 'none');
  assert.equal(await page.locator('#legend').isVisible(), false, 'no legend without a contact view');
  await page.selectOption('#camera', 'closeup');
  const near = await scrub(0);
  assert.equal(near.cameraShot, 'closeup');
  assert.ok(near.partScreenHeight >= 0.2, `close-up from the start: ${near.partScreenHeight}`);
  assert.equal((await state()).error, null);
});
