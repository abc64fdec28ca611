// The screenshots in docs/demo.md, made with the real page in headless Chromium: a full-quality
// Generate (default steps and windows, the model on the wasm CPU path, which is fast on a
// machine without a GPU), then each contact view at a frame where a hand is at the part, the
// upload message, and the no-WebGPU notice; the teaching views (the denoising at three of its
// steps, with --dno the clip before and after DNO) and the page at a phone's size. Writes
// docs/images/demo-*.png.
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
  // The denoising at this frame: x̂0 after the first kept step, one in the middle, the clip.
  await page.waitForFunction(() => window.__giraf.denoisingSteps.length > 1, null, { timeout: 120_000, polling: 200 });
  const steps = (await state(page)).denoisingSteps;
  const denoiseAt = async (i) => {
    const before = (await state(page)).frames;
    await page.locator('#denoise').evaluate((e, v) => {
      e.value = String(v);
      e.dispatchEvent(new Event('input'));
    }, i);
    await redrawn(page, before);
  };
  for (const [i, name] of [[0, 'first'], [Math.floor((steps.length - 1) / 2), 'middle'], [steps.length - 1, 'final']]) {
    await denoiseAt(i);
    await page.locator('#stage').screenshot({ path: join(images, `demo-denoise-${name}.png`) });
  }
  if (DNO) {
    for (const [button, name] of [['#dno-before', 'before'], ['#dno-after', 'after']]) {
      const before = (await state(page)).frames;
      await page.click(button);
      await redrawn(page, before);
      await page.locator('#stage').screenshot({ path: join(images, `demo-dno-${name}.png`) });
    }
  }
  console.log(`denoising kept x̂0 after steps ${steps.join(', ')}; DNO losses ${(await state(page)).dnoLosses.map((v) => v.toExponential(2)).join(' ')}`);
  await page.selectOption('#contact-view', 'distance');
  await show(0);
  await page.screenshot({ path: join(images, 'demo-page.png') });
  // A bad upload's message.
  await page.setInputFiles('#object-file', { name: 'not-an-object.glb', mimeType: 'model/gltf-binary', buffer: Buffer.from('hello') });
  await page.waitForFunction(() => !!window.__giraf.uploadError, null, { timeout: 30_000 });
  await page.locator('#panel').screenshot({ path: join(images, 'demo-upload-error.png') });
  console.log(`frames ${frames}, views at frame ${pick} (${phases[pick]}), written to docs/images/`);

  // A phone: 390 × 844, touch, the settings collapsed; a Generate, then the clip at its pick.
  const phone = await chromium.launchPersistentContext(mkdtempSync(join(tmpdir(), 'giraf-shots-phone-')), { executablePath: CHROMIUM, headless: true, args: ARGS_WEBGPU_CANVAS, viewport: { width: 390, height: 844 }, deviceScaleFactor: 2, isMobile: true, hasTouch: true });
  try {
    const p = phone.pages()[0] ?? (await phone.newPage());
    await p.goto(`${url}?model=cpu`, { waitUntil: 'load' });
    await p.waitForFunction(() => window.__giraf?.ready || !!window.__giraf?.error, null, { timeout: 180_000, polling: 100 });
    await p.screenshot({ path: join(images, 'demo-phone-start.png') });
    await p.fill('#prompt', PROMPT);
    await p.selectOption('#object', OBJECT);
    await p.tap('#generate');
    await p.waitForFunction(() => ['done', 'failed'].includes(window.__giraf.generation), null, { timeout: 900_000, polling: 200 });
    await p.locator('#timeline').evaluate((e, f) => {
      e.value = String(f);
      e.dispatchEvent(new Event('input'));
    }, pick);
    await p.waitForTimeout(800);
    await p.screenshot({ path: join(images, 'demo-phone-clip.png') });
  } finally {
    await phone.close().catch(() => {});
  }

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
