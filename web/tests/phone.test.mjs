// The page at a phone's size (390 × 844 CSS px, touch, 2 device pixels per CSS pixel) in
// headless Chromium, the model on the wasm CPU path: nothing is wider than the screen, the view
// keeps most of the width and over a third of the height, the settings start collapsed so the
// prompt and Generate sit under the view; Generate by tap brings the view back on screen; one
// finger orbits, two pinch (zoom) and a double tap reframes, all with real touch events; the
// timeline scrubs by touch, the denoising scrubber fits, and the .glb export and the still
// image work from there.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { mkdtempSync, readFileSync, rmSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { decodePng } from './png.mjs';
import { artifacts, generate, openPage } from './harness.mjs';

const WIDTH = 390;
const HEIGHT = 844;

test('the page works on a phone: layout, touch orbit and pinch, generate, scrub, export', { timeout: 900_000 }, async (t) => {
  const { page, context, state } = await openPage(t, {
    name: 'phone',
    query: '?model=cpu',
    context: { viewport: { width: WIDTH, height: HEIGHT }, deviceScaleFactor: 2, isMobile: true, hasTouch: true, acceptDownloads: true },
  });
  const downloads = mkdtempSync(join(tmpdir(), 'giraf-phone-downloads-'));
  t.after(() => rmSync(downloads, { recursive: true, force: true }));
  const camera = () => page.evaluate(() => window.__girafCamera());
  const cdp = await context.newCDPSession(page);
  const touch = (type, points) => cdp.send('Input.dispatchTouchEvent', { type, touchPoints: points.map(([x, y], id) => ({ x, y, id })) });
  const frameDrawn = async () => {
    const n = await page.evaluate(() => window.__giraf.frames);
    await page.waitForFunction((m) => window.__giraf.frames > m, n, { timeout: 30_000, polling: 50 }).catch(() => {});
  };

  // Layout: nothing sideways, a usable view, the settings folded away.
  const layout = await page.evaluate(() => {
    const box = (id) => document.getElementById(id).getBoundingClientRect().toJSON();
    return {
      scrollWidth: document.scrollingElement.scrollWidth,
      view: box('view'),
      prompt: box('prompt'),
      generate: box('generate'),
      open: [...document.querySelectorAll('details.settings')].map((d) => d.open),
    };
  });
  t.diagnostic(`view ${layout.view.width.toFixed(0)}×${layout.view.height.toFixed(0)}, prompt at y ${layout.prompt.y.toFixed(0)}, Generate at y ${layout.generate.y.toFixed(0)}, page ${layout.scrollWidth} wide`);
  assert.ok(layout.scrollWidth <= WIDTH, `the page is ${layout.scrollWidth} px wide on a ${WIDTH} px screen`);
  assert.ok(layout.view.width >= WIDTH - 2 && layout.view.height >= HEIGHT / 3, `the view is ${layout.view.width}×${layout.view.height}`);
  assert.deepEqual(layout.open, [false, false], 'the settings start collapsed');
  assert.ok(layout.generate.y - layout.view.y < 2.2 * HEIGHT, 'Generate is within two screens of the top');
  await page.screenshot({ path: join(artifacts, 'phone-start.png'), fullPage: true });

  // One finger orbits the camera.
  const view = layout.view;
  const at = (fx, fy) => [view.x + fx * view.width, view.y + fy * view.height];
  const before = await camera();
  await touch('touchStart', [at(0.2, 0.15)]);
  for (let k = 1; k <= 6; k++) await touch('touchMove', [at(0.2 + 0.08 * k, 0.15)]);
  await touch('touchEnd', []);
  const orbited = await camera();
  t.diagnostic(`orbit: yaw ${before[0].toFixed(3)} → ${orbited[0].toFixed(3)}`);
  assert.ok(Math.abs(orbited[0] - before[0]) > 0.05, 'a one-finger drag turns the camera');
  // Two fingers moving apart zoom in.
  await touch('touchStart', [at(0.45, 0.2), at(0.55, 0.2)]);
  for (let k = 1; k <= 6; k++) await touch('touchMove', [at(0.45 - 0.05 * k, 0.2), at(0.55 + 0.05 * k, 0.2)]);
  await touch('touchEnd', []);
  const pinched = await camera();
  t.diagnostic(`pinch: distance ${orbited[2].toFixed(2)} → ${pinched[2].toFixed(2)} m`);
  assert.ok(pinched[2] < orbited[2] * 0.8, 'spreading two fingers brings the camera closer');
  assert.ok(Math.abs(pinched[0] - orbited[0]) < 1e-6, 'a pinch does not orbit');
  // A double tap frames the scene again.
  for (let k = 0; k < 2; k++) {
    await touch('touchStart', [at(0.5, 0.1)]);
    await touch('touchEnd', []);
  }
  const reframed = await camera();
  t.diagnostic(`double tap: distance ${pinched[2].toFixed(2)} → ${reframed[2].toFixed(2)} m`);
  assert.ok(Math.abs(reframed[2] - pinched[2]) > 0.1, 'a double tap reframes');

  // The sampling settings open with a tap; a short clip generates from a tap on Generate.
  await page.tap('#sampling-settings > summary');
  assert.equal(await page.evaluate(() => document.getElementById('sampling-settings').open), true);
  await page.fill('#steps', '10');
  await page.fill('#windows', '1');
  await generate(page, state, () => page.tap('#generate'));
  const shown = await page.evaluate(() => document.getElementById('view').getBoundingClientRect().toJSON());
  assert.ok(shown.y > -shown.height / 2 && shown.y < HEIGHT / 2, `the view is back on screen after Generate (top at ${shown.y.toFixed(0)})`);
  await page.waitForFunction(() => window.__giraf.denoisingSteps.length > 1, null, { timeout: 120_000, polling: 200 });
  if ((await state()).playing) await page.tap('#play');

  // Scrub by touch: a tap on the timeline's right part jumps there.
  const timeline = await page.locator('#timeline').boundingBox();
  const frames = (await state()).clipFrames;
  assert.ok(timeline.width >= 0.6 * WIDTH, `the timeline keeps most of the width (${timeline.width.toFixed(0)} px)`);
  await touch('touchStart', [[timeline.x + timeline.width * 0.8, timeline.y + timeline.height / 2]]);
  await touch('touchEnd', []);
  const scrubbed = (await state()).clipFrame;
  t.diagnostic(`touch on the timeline at 80 %: frame ${scrubbed} of ${frames}`);
  assert.ok(scrubbed > frames * 0.6 && scrubbed < frames, 'the timeline scrubs by touch');
  // The denoising scrubber fits the screen and works by touch too.
  const denoise = await page.locator('#denoise').boundingBox();
  assert.ok(denoise.x >= 0 && denoise.x + denoise.width <= WIDTH && denoise.width >= 80, `the denoising scrubber fits (${JSON.stringify(denoise)})`);
  await touch('touchStart', [[denoise.x + 2, denoise.y + denoise.height / 2]]);
  await touch('touchEnd', []);
  assert.equal((await state()).shownView, 'step:0', 'a touch at its left end shows the first step');
  await frameDrawn();
  await page.screenshot({ path: join(artifacts, 'phone-clip.png') });

  // Export from the phone: the .glb and a still image.
  const [glb] = await Promise.all([page.waitForEvent('download'), page.tap('#export-glb')]);
  const glbPath = join(downloads, 'clip.glb');
  await glb.saveAs(glbPath);
  const bytes = readFileSync(glbPath);
  assert.equal(bytes.subarray(0, 4).toString('latin1'), 'glTF', 'the export is a binary glTF');
  assert.equal(bytes.readUInt32LE(8), bytes.length, 'its header names its length');
  const [still] = await Promise.all([page.waitForEvent('download'), page.tap('#save-png')]);
  const pngPath = join(downloads, 'frame.png');
  await still.saveAs(pngPath);
  const png = decodePng(readFileSync(pngPath));
  const canvasSize = await page.evaluate(() => [document.getElementById('view').width, document.getElementById('view').height]);
  assert.deepEqual([png.width, png.height], canvasSize, 'the still is the canvas at its device resolution');
  assert.ok(png.width >= 2 * WIDTH - 4, `the canvas renders at the phone's pixel ratio (${png.width} px wide)`);
  writeFileSync(join(artifacts, 'phone-still.png'), readFileSync(pngPath));
  assert.ok((await page.evaluate(() => document.scrollingElement.scrollWidth)) <= WIDTH, 'still no sideways scroll with a clip and its controls');
});
