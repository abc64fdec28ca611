// Sharing without a link, in headless Chromium (the model on the wasm CPU path, the view on
// WebGPU): "Record video" encodes every frame of the clip (WebCodecs) into a WebM that holds
// all of them, that the browser's own video element opens with a duration about the clip's
// length (within 10 %), plays, and whose late frames differ from its early ones; "Save image"
// downloads a PNG of the view that decodes to the canvas's size and shows the scene.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { mkdirSync, mkdtempSync, readFileSync, rmSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { fileURLToPath } from 'node:url';
import { serveStatic } from './static-server.mjs';
import { decodePng } from './png.mjs';
import { CHROMIUM, ARGS_WEBGPU_CANVAS } from './chromium.mjs';

const { chromium } = await import('playwright-core');

/** The video frames (SimpleBlocks and Blocks) of a WebM, read by walking its EBML elements. */
function webmFrames(b) {
  const vint = (at, keepMarker) => {
    const first = b[at];
    let len = 1;
    let mask = 0x80;
    while (len <= 8 && !(first & mask)) {
      len++;
      mask >>= 1;
    }
    let value = keepMarker ? first : first & (mask - 1);
    let unknown = (first & (mask - 1)) === mask - 1;
    for (let i = 1; i < len; i++) {
      value = value * 256 + b[at + i];
      unknown &&= b[at + i] === 0xff;
    }
    return { len, value, unknown };
  };
  let frames = 0;
  const walk = (at, end) => {
    while (at < end) {
      const id = vint(at, true);
      const size = vint(at + id.len, false);
      const data = at + id.len + size.len;
      const n = size.unknown ? end - data : size.value;
      if ([0x18538067, 0x1f43b675, 0xa0].includes(id.value)) walk(data, data + n);
      else if (id.value === 0xa3 || id.value === 0xa1) frames++;
      at = data + n;
    }
  };
  walk(0, b.length);
  return frames;
}
const dist = fileURLToPath(new URL('../dist/', import.meta.url));
const artifacts = fileURLToPath(new URL('../../artifacts/', import.meta.url));

test('the clip exports as a video that plays and the view as an image', { timeout: 600_000 }, async (t) => {
  mkdirSync(artifacts, { recursive: true });
  const { server, url } = await serveStatic(dist);
  const profile = mkdtempSync(join(tmpdir(), 'giraf-export-'));
  const downloads = mkdtempSync(join(tmpdir(), 'giraf-export-downloads-'));
  const log = [];
  let context;
  t.after(async () => {
    writeFileSync(join(artifacts, 'export-console.log'), log.join('\n') + '\n');
    await context?.close().catch(() => {});
    server.close();
    rmSync(profile, { recursive: true, force: true });
    rmSync(downloads, { recursive: true, force: true });
  });
  context = await chromium.launchPersistentContext(profile, { executablePath: CHROMIUM, headless: true, args: ARGS_WEBGPU_CANVAS, acceptDownloads: true, viewport: { width: 800, height: 560 } });
  const page = context.pages()[0] ?? (await context.newPage());
  page.on('console', (m) => log.push(`[${m.type()}] ${m.text()}`));
  page.on('pageerror', (e) => log.push(`[pageerror] ${e.stack ?? e}`));
  const state = () => page.evaluate(() => JSON.parse(JSON.stringify(window.__giraf)));

  await page.goto(`${url}?model=cpu`, { waitUntil: 'load' });
  await page.waitForFunction(() => window.__giraf?.ready || !!window.__giraf?.error, null, { timeout: 180_000, polling: 200 });
  assert.equal((await state()).error, null);

  // The still needs no clip: the scene as it stands.
  const [still] = await Promise.all([page.waitForEvent('download'), page.click('#save-png')]);
  assert.equal(still.suggestedFilename(), 'giraf-frame.png');
  const pngPath = join(downloads, 'frame.png');
  await still.saveAs(pngPath);
  const png = decodePng(readFileSync(pngPath));
  const canvasSize = await page.evaluate(() => {
    const c = document.getElementById('view');
    return [c.width, c.height];
  });
  t.diagnostic(`PNG ${png.width}×${png.height}, canvas ${canvasSize.join('×')}`);
  assert.deepEqual([png.width, png.height], canvasSize, 'the PNG is the canvas at its own resolution');
  const colours = new Set();
  for (let i = 0; i < png.rgba.length; i += 4 * 97) colours.add((png.rgba[i] << 16) | (png.rgba[i + 1] << 8) | png.rgba[i + 2]);
  assert.ok(colours.size > 50, `the PNG shows the scene (${colours.size} colours sampled), not a blank buffer`);
  assert.equal((await state()).lastPngBytes, readFileSync(pngPath).length);

  // A short clip, then its video.
  await page.fill('#prompt', 'a person opens the microwave with the right hand');
  await page.selectOption('#object', 'microwave');
  await page.waitForFunction(() => window.__giraf.object === 'microwave', null, { timeout: 60_000 });
  await page.fill('#steps', '10');
  await page.fill('#windows', '1');
  await page.click('#generate');
  await page.waitForFunction(() => ['done', 'failed'].includes(window.__giraf.generation) || !!window.__giraf.error, null, { timeout: 300_000, polling: 200 });
  let s = await state();
  assert.equal(s.generation, 'done', `generation: ${s.generationError}`);
  await page.waitForFunction(() => !window.__giraf.playing, null, { timeout: 120_000, polling: 200 });
  assert.equal(await page.isDisabled('#record-video'), false, 'Record video is offered once a clip exists');

  const recordStart = Date.now();
  const [video] = await Promise.all([page.waitForEvent('download', { timeout: 420_000 }), page.click('#record-video')]);
  t.diagnostic(`recording took ${Date.now() - recordStart} ms`);
  const webmPath = join(downloads, video.suggestedFilename());
  await video.saveAs(webmPath);
  writeFileSync(join(artifacts, 'export-recording.webm'), readFileSync(webmPath));
  s = await state();
  assert.equal(s.recording, 'done', `recording: ${s.warnings.join('; ')}`);
  const bytes = readFileSync(webmPath);
  const viewSize = await page.evaluate(() => {
    const c = document.getElementById('view');
    return [c.width, c.height];
  });
  t.diagnostic(`${video.suggestedFilename()}: ${bytes.length} bytes, ${s.lastRecording.mimeType}, ${s.lastRecording.durationMs.toFixed(0)} ms of a ${s.lastRecording.clipMs.toFixed(0)} ms clip, ${s.lastRecording.frames} frames`);
  assert.match(video.suggestedFilename(), /^giraf-motion\.webm$/);
  assert.equal(bytes.subarray(0, 4).toString('hex'), '1a45dfa3', 'an EBML (WebM) file');
  assert.equal(bytes.length, s.lastRecording.bytes);
  // Chromium has WebCodecs: every frame of the clip is in the video, none skipped.
  const inFile = webmFrames(bytes);
  t.diagnostic(`frames in the WebM: ${inFile} (the clip: ${s.clipFrames}); frame-exact: ${s.lastRecording.frameExact}`);
  assert.equal(s.lastRecording.frameExact, true, 'Chromium encodes every frame with WebCodecs');
  assert.equal(inFile, s.clipFrames, 'every frame of the clip is in the video');

  // The downloaded file in the browser's own video element, on a blank page (the app's
  // Content-Security-Policy has no media-src): a finite duration (MediaRecorder alone leaves it
  // infinite; the page writes it in), about the clip's length; it plays, and a frame near its
  // end differs from one near its start (the person moved).
  const player = await context.newPage();
  const played = await player.evaluate(async (b64) => {
    const bin = atob(b64);
    const data = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) data[i] = bin.charCodeAt(i);
    const v = document.createElement('video');
    v.muted = true;
    v.src = URL.createObjectURL(new Blob([data], { type: 'video/webm' }));
    await new Promise((resolve, reject) => {
      v.onloadeddata = resolve;
      v.onerror = () => reject(new Error(`the video element cannot open the recording: error ${v.error?.code}: ${v.error?.message}`));
    });
    const duration = v.duration;
    const shots = [];
    const frameAt = async (time) => {
      await new Promise((resolve) => {
        v.onseeked = resolve;
        v.currentTime = time;
      });
      const c = document.createElement('canvas');
      c.width = 160;
      c.height = 120;
      const g = c.getContext('2d');
      g.drawImage(v, 0, 0, c.width, c.height);
      shots.push(c.toDataURL('image/png'));
      return g.getImageData(0, 0, c.width, c.height).data;
    };
    const early = await frameAt(duration * 0.05);
    const late = await frameAt(duration * 0.9);
    let differing = 0;
    for (let i = 0; i < early.length; i += 4) {
      if (Math.abs(early[i] - late[i]) + Math.abs(early[i + 1] - late[i + 1]) + Math.abs(early[i + 2] - late[i + 2]) > 60) differing++;
    }
    v.currentTime = 0;
    await v.play();
    const t0 = performance.now();
    while (v.currentTime < Math.min(0.5, duration / 2) && performance.now() - t0 < 20_000) await new Promise((r) => setTimeout(r, 50));
    const { videoWidth, videoHeight, currentTime } = v;
    v.pause();
    return { duration, currentTime, videoWidth, videoHeight, differing: differing / (early.length / 4), shots };
  }, bytes.toString('base64'));
  await player.close();
  played.shots.forEach((d, i) => writeFileSync(join(artifacts, `export-video-${i === 0 ? 'start' : 'end'}.png`), Buffer.from(d.split(',')[1], 'base64')));
  delete played.shots;
  t.diagnostic(`the video element: ${JSON.stringify(played)}`);
  const clipS = s.lastRecording.clipMs / 1000;
  assert.ok(Number.isFinite(played.duration), `the WebM has a duration: ${played.duration}`);
  assert.ok(Math.abs(played.duration - clipS) <= 0.1 * clipS, `the video lasts ${played.duration.toFixed(2)} s, the clip ${clipS.toFixed(2)} s`);
  assert.ok(played.currentTime > 0, 'the video plays');
  assert.ok(played.differing > 0.005, `the video shows motion: ${(played.differing * 100).toFixed(2)} % of pixels differ between 5 % and 90 % of it`);
  assert.deepEqual([played.videoWidth, played.videoHeight], viewSize, 'the video is the canvas at its own resolution');
  assert.equal((await state()).error, null);
});
