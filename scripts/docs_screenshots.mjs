// The screenshots in docs/demo.md, made with the real page in headless Chromium: a full-quality
// Generate (default steps and windows, the model on the wasm CPU path, which is fast on a
// machine without a GPU), then each contact view at a frame where a hand is at the part, the
// upload message, and the no-WebGPU notice. Writes docs/images/demo-*.png.
//
//   node scripts/docs_screenshots.mjs [--prompt "..."] [--object refrigerator] [--seed 0] [--dno] [--zoom 0.6]
import { mkdtempSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { fileURLToPath } from 'node:url';
import { serveStatic } from '../web/tests/static-server.mjs';
import { CHROMIUM, ARGS_WEBGPU_CANVAS } from '../web/tests/chromium.mjs';

const { chromium } = await import('../web/node_modules/playwright-core/index.mjs');
const args = process.argv.slice(2);
const opt = (name, fallback) => {
  const i = args.indexOf(`--${name}`);
  return i >= 0 ? args[i + 1] : fallback;
};
const PROMPT = opt('prompt', 'a person walks over and opens the fridge with the right hand');
const OBJECT = opt('object', 'refrigerator');
const SEED = opt('seed', '0');
const DNO = args.includes('--dno');
const ZOOM = Number(opt('zoom', '0.6'));
const dist = fileURLToPath(new URL('../web/dist/', import.meta.url));
const images = fileURLToPath(new URL('../docs/images/', import.meta.url));

const { server, url } = await serveStatic(dist);
const profile = mkdtempSync(join(tmpdir(), 'giraf-shots-'));
const context = await chromium.launchPersistentContext(profile, { executablePath: CHROMIUM, headless: true, args: ARGS_WEBGPU_CANVAS, viewport: { width: 1280, height: 760 } });
const state = (page) => page.evaluate(() => JSON.parse(JSON.stringify(window.__giraf)));
const redrawn = async (page, before) => {
  await page.waitForFunction((n) => window.__giraf.frames > n, before, { timeout: 60_000, polling: 100 });
  await page.waitForTimeout(300);
};
try {
  const page = context.pages()[0] ?? (await context.newPage());
  await page.goto(`${url}?model=cpu`, { waitUntil: 'load' });
  await page.waitForFunction(() => window.__giraf?.ready || !!window.__giraf?.error, null, { timeout: 180_000, polling: 100 });
  await page.fill('#prompt', PROMPT);
  await page.selectOption('#object', OBJECT);
  await page.fill('#seed', SEED);
  if (DNO) await page.check('#dno');
  await page.click('#generate');
  await page.waitForFunction(() => ['done', 'failed'].includes(window.__giraf.generation), null, { timeout: 900_000, polling: 200 });
  const s = await state(page);
  if (s.generation !== 'done') throw new Error(s.generationError);
  // A frame where the part is moving under the hand: the first at half the clip's largest
  // opening (else 40 % into the interaction phase).
  const frames = s.clipFrames;
  const phases = s.phases;
  const start = s.clipStates[0];
  const reach = Math.max(...s.clipStates.map((v) => Math.abs(v - start)));
  const interaction = phases.map((p, i) => (p === 'interaction' ? i : -1)).filter((i) => i >= 0);
  const pick = reach > 0.05
    ? s.clipStates.findIndex((v) => Math.abs(v - start) >= 0.5 * reach)
    : interaction.length ? interaction[Math.floor(interaction.length * 0.4)] : Math.floor(frames / 2);
  const show = async (frame) => {
    const before = (await state(page)).frames;
    await page.locator('#timeline').evaluate((e, f) => {
      e.value = String(f);
      e.dispatchEvent(new Event('input'));
    }, frame);
    await redrawn(page, before);
  };
  await show(pick);
  // Closer than the clip's framing (which holds the whole walk-up).
  const box = await page.locator('canvas').first().boundingBox();
  await page.mouse.move(box.x + box.width / 2, box.y + box.height / 2);
  await page.mouse.wheel(0, Math.log(ZOOM) / 0.001);
  for (const view of ['distance', 'contacts', 'hands', 'surface']) {
    const before = (await state(page)).frames;
    await page.selectOption('#contact-view', view);
    await redrawn(page, before);
    await page.screenshot({ path: join(images, `demo-view-${view}.png`) });
  }
  await page.selectOption('#contact-view', 'distance');
  await show(0);
  await page.screenshot({ path: join(images, 'demo-page.png') });
  // A bad upload's message.
  await page.setInputFiles('#object-file', { name: 'not-an-object.glb', mimeType: 'model/gltf-binary', buffer: Buffer.from('hello') });
  await page.waitForFunction(() => !!window.__giraf.uploadError, null, { timeout: 30_000 });
  await page.locator('#panel').screenshot({ path: join(images, 'demo-upload-error.png') });
  console.log(`frames ${frames}, views at frame ${pick} (${phases[pick]}), written to docs/images/`);

  // Without WebGPU: the notice.
  const other = await context.newPage();
  await other.addInitScript(() => Object.defineProperty(Navigator.prototype, 'gpu', { get: () => undefined, configurable: true }));
  await other.goto(url, { waitUntil: 'load' });
  await other.waitForFunction(() => window.__giraf?.ready || !!window.__giraf?.error, null, { timeout: 180_000, polling: 100 });
  await other.screenshot({ path: join(images, 'demo-no-webgpu.png') });
} finally {
  await context.close().catch(() => {});
  server.close();
  rmSync(profile, { recursive: true, force: true });
}
