// The generation flow in headless Chromium on WebGPU (SwiftShader): type a prompt, pick an
// object, Generate with few steps, watch the progress reach 100 %, scrub the timeline (the canvas
// changes), export the .glb (valid per the Khronos validator) and open the share link (the same
// motion). Screenshots go to artifacts/.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { mkdirSync, mkdtempSync, rmSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { fileURLToPath } from 'node:url';
import { serveStatic } from './static-server.mjs';
import { decodePng } from './png.mjs';
import { validateFile, errorLines } from './validate_gltf.mjs';
import { CHROMIUM, ARGS_WEBGPU_CANVAS, guardOrigin } from './chromium.mjs';

const { chromium } = await import('playwright-core');
const dist = fileURLToPath(new URL('../dist/', import.meta.url));
const artifacts = fileURLToPath(new URL('../../artifacts/', import.meta.url));

function changed(a, b, tol = 60) {
  let n = 0;
  for (let i = 0; i < a.rgba.length; i += 4) {
    const d = Math.abs(a.rgba[i] - b.rgba[i]) + Math.abs(a.rgba[i + 1] - b.rgba[i + 1]) + Math.abs(a.rgba[i + 2] - b.rgba[i + 2]);
    if (d > tol) n++;
  }
  return n / (a.width * a.height);
}

test('prompt → Generate → progress → timeline → export → share link', { timeout: 900_000 }, async (t) => {
  mkdirSync(artifacts, { recursive: true });
  const { server, url } = await serveStatic(dist);
  const profile = mkdtempSync(join(tmpdir(), 'giraf-demo-'));
  const downloads = mkdtempSync(join(tmpdir(), 'giraf-downloads-'));
  const log = [];
  let context;
  t.after(async () => {
    writeFileSync(join(artifacts, 'demo-console.log'), log.join('\n') + '\n');
    await context?.close().catch(() => {});
    server.close();
    rmSync(profile, { recursive: true, force: true });
    rmSync(downloads, { recursive: true, force: true });
  });
  context = await chromium.launchPersistentContext(profile, { executablePath: CHROMIUM, headless: true, args: ARGS_WEBGPU_CANVAS, acceptDownloads: true, viewport: { width: 1280, height: 720 } });
  const watch = (page) => {
    page.on('console', (m) => log.push(`[${m.type()}] ${m.text()}`));
    page.on('pageerror', (e) => log.push(`[pageerror] ${e.stack ?? e}`));
  };
  const state = (page) => page.evaluate(() => JSON.parse(JSON.stringify(window.__giraf)));
  const shot = async (page, name) => {
    const png = await page.locator('canvas').first().screenshot();
    writeFileSync(join(artifacts, `demo-${name}.png`), png);
    return decodePng(png);
  };
  const untilDone = (page) =>
    page.waitForFunction(() => ['done', 'failed'].includes(window.__giraf.generation) || !!window.__giraf.error, null, { timeout: 600_000, polling: 500 });
  const redrawn = async (page, before) => {
    await page.waitForFunction((n) => window.__giraf.frames > n, before, { timeout: 60_000, polling: 100 });
    await page.waitForTimeout(500);
  };

  const page = context.pages()[0] ?? (await context.newPage());
  watch(page);
  const offences = await guardOrigin(page, url);
  // The model on WebGPU even on SwiftShader (where "auto" would pick the faster CPU path).
  // `warmup=0`: this test counts what a fresh profile's first Generate downloads and finds in
  // the Cache API; the warm-up would have fetched all but MiniLM's weights before it (its own
  // test, warmup.test.mjs, covers that path).
  await page.goto(`${url}?model=webgpu&warmup=0`, { waitUntil: 'load' });
  await page.waitForFunction(() => window.__giraf?.ready || !!window.__giraf?.error, null, { timeout: 180_000, polling: 250 });
  assert.equal((await state(page)).error, null);
  assert.equal((await state(page)).backend, 'webgpu+webgpu');
  // The object list comes from the crate's category table: every shipped object, the
  // held-out one marked.
  const options = await page.$$eval('#object option', (os) => os.map((o) => [o.value, o.textContent]));
  assert.deepEqual(options, [
    ['drawer', 'drawer'], ['microwave', 'microwave'], ['refrigerator', 'refrigerator'],
    ['washing_machine', 'washing machine'], ['closet', 'closet (unseen)'],
  ]);

  // An empty prompt is refused with a message, not a frozen page.
  await page.fill('#prompt', '   ');
  await page.click('#generate');
  await page.waitForFunction(() => window.__giraf.generation === 'failed', null, { timeout: 10_000 });
  assert.match(await page.textContent('#progress-label'), /prompt/);

  await page.fill('#prompt', 'a person opens the microwave with the right hand');
  await page.selectOption('#object', 'microwave');
  await page.fill('#steps', '2');
  await page.fill('#windows', '1');
  await page.fill('#guidance', '1');
  await page.fill('#seed', '3');
  const progress = [];
  await page.exposeFunction('__recordProgress', (p) => progress.push(p));
  await page.evaluate(() => {
    const bar = document.getElementById('progress');
    new MutationObserver(() => window.__recordProgress(bar.value)).observe(bar, { attributes: true });
    setInterval(() => window.__recordProgress(window.__giraf.progress), 200);
  });
  const t0 = Date.now();
  await page.click('#generate');
  await untilDone(page);
  const s = await state(page);
  t.diagnostic(`generated ${s.clipFrames} frames in ${Date.now() - t0} ms (model load included)`);
  assert.equal(s.generation, 'done', `generation: ${s.generationError}`);
  assert.equal(s.progress, 1);
  assert.ok(progress.some((p) => p > 0 && p < 1), `intermediate progress was reported: ${JSON.stringify(progress.slice(0, 20))}`);
  assert.equal(s.clipFrames, 119, 'one 60-frame window at 15 fps → 119 frames at 30 fps');
  // The share link is the request (`generate::Request`) the page generated from.
  const hash = new URL(page.url()).hash;
  assert.match(hash, /^#r=/);
  const shared = JSON.parse(decodeURIComponent(hash.slice(3)));
  assert.equal(shared.prompt, 'a person opens the microwave with the right hand');
  assert.equal(shared.object, 'microwave');
  assert.equal(shared.windows, 1);
  assert.equal(shared.seed, 3);
  assert.equal(shared.steps, 2);

  // A first impression at 1280×720: the clip plays by itself, the camera follows the person
  // and the part (the body fills a good part of the view), and the player — play button,
  // timeline, charts — is on screen without scrolling.
  assert.equal(s.autoplays, 1, 'the clip plays as soon as it is ready');
  await page.waitForFunction(() => window.__giraf.bodyScreenHeight > 0, null, { timeout: 60_000, polling: 100 });
  await page.screenshot({ path: join(artifacts, 'demo-first-impression.png') });
  const framed = await state(page);
  t.diagnostic(`body height on the canvas: ${(framed.bodyScreenHeight * 100).toFixed(0)} %, following: ${framed.following}`);
  assert.ok(framed.following, 'the camera follows the clip');
  assert.ok(framed.bodyScreenHeight > 0.3, `the person is framed large (${framed.bodyScreenHeight} of the canvas height)`);
  for (const id of ['#play', '#timeline', '#phase-strip', '#charts', '#frame-label']) {
    const b = await page.locator(id).boundingBox();
    assert.ok(b && b.width > 0 && b.y >= 0 && b.y + b.height <= 720 && b.x >= 0 && b.x + b.width <= 1280, `${id} is visible without scrolling at 1280×720: ${JSON.stringify(b)}`);
  }
  // The charts: the part's state and each hand's distance to the part, per frame.
  assert.equal(framed.clipStateFractions.length, 119);
  assert.ok(framed.clipStateFractions.every((v) => v >= 0 && v <= 1), 'state fractions in [0, 1]');
  assert.equal(framed.clipHandDistances.length, 2 * 119, '[left, right] per frame');
  assert.ok(framed.clipHandDistances.every((d) => Number.isFinite(d) && d >= 0), 'hand distances are finite metres');
  assert.ok(Number.isInteger(framed.clipHeatSpots) && framed.clipHeatSpots >= 0);
  await page.waitForFunction(() => !window.__giraf.playing, null, { timeout: 120_000, polling: 100 });
  const played = await state(page);
  assert.equal(played.clipFrame, 118, 'playback ends on the last frame');
  assert.equal(played.chartFrame, 118, 'the charts mark the frame shown');
  {
    const img = decodePng(await page.locator('#charts').screenshot({ path: join(artifacts, 'demo-charts.png') }));
    let blue = 0, green = 0, orange = 0;
    for (let i = 0; i < img.rgba.length; i += 4) {
      const [r, g, b] = [img.rgba[i], img.rgba[i + 1], img.rgba[i + 2]];
      if (b > r + 80 && b > g + 30) blue++;
      if (g > r + 60 && g > b + 40) green++;
      if (r > b + 100 && r > g + 50) orange++;
    }
    t.diagnostic(`chart pixels: part ${blue}, left hand ${green}, right hand ${orange}`);
    assert.ok(blue > 20 && green > 20 && orange > 20, `the three chart lines are drawn (${blue}, ${green}, ${orange})`);
  }

  // Scrub: the last frame looks different from the first; scrubbing takes over from playback.
  let before = (await state(page)).frames;
  await page.locator('#timeline').evaluate((e) => {
    e.value = '0';
    e.dispatchEvent(new Event('input'));
  });
  await redrawn(page, before);
  assert.match(await page.textContent('#frame-label'), /frame 1 \/ 119/);
  assert.equal((await state(page)).playing, false);
  const first = await shot(page, 'frame-first');
  before = (await state(page)).frames;
  await page.locator('#timeline').evaluate((e) => {
    e.value = e.max;
    e.dispatchEvent(new Event('input'));
  });
  await redrawn(page, before);
  assert.equal((await state(page)).clipFrame, 118);
  const last = await shot(page, 'frame-last');
  const diff = changed(first, last);
  t.diagnostic(`first vs last frame: ${(diff * 100).toFixed(2)} % of pixels changed`);
  assert.ok(diff > 0.002, `scrubbing did not change the canvas (${diff})`);
  await page.screenshot({ path: join(artifacts, 'demo-page.png') });

  // The locomotion mask is on the timeline, and each contact view changes the canvas.
  const phases = (await state(page)).phases;
  assert.equal(phases.length, 119);
  assert.ok(phases.every((p) => p === 'locomotion' || p === 'interaction'));
  assert.match(await page.locator('#phase-strip').evaluate((e) => e.style.background), /linear-gradient/);
  let previous = last;
  // ("clip" and "surface" both paint a never-touched part cold all over: "none" sits between.)
  for (const view of ['distance', 'contacts', 'hands', 'clip', 'none', 'surface']) {
    before = (await state(page)).frames;
    await page.selectOption('#contact-view', view);
    await redrawn(page, before);
    assert.equal((await state(page)).contactView, view);
    const img = await shot(page, `view-${view}`);
    const d = changed(previous, img);
    t.diagnostic(`contact view ${view}: ${(d * 100).toFixed(3)} % of pixels changed`);
    assert.ok(d > 0.0005, `the ${view} view did not change the canvas (${d})`);
    await page.screenshot({ path: join(artifacts, `demo-page-${view}.png`) });
    previous = img;
  }

  // A pan takes the camera off the clip; a double-click reframes and follows again.
  {
    const box = await page.locator('canvas').first().boundingBox();
    await page.keyboard.down('Shift');
    await page.mouse.move(box.x + 40, box.y + 40);
    await page.mouse.down();
    await page.mouse.move(box.x + 90, box.y + 60);
    await page.mouse.up();
    await page.keyboard.up('Shift');
    await page.waitForFunction(() => !window.__giraf.following, null, { timeout: 30_000, polling: 100 }).catch(() => assert.fail('a pan stops the follow'));
    await page.mouse.dblclick(box.x + 40, box.y + 40);
    await page.waitForFunction(() => window.__giraf.following, null, { timeout: 30_000, polling: 100 });
  }

  // Export: a valid animated glTF.
  const [download] = await Promise.all([page.waitForEvent('download'), page.click('#export-glb')]);
  const glb = join(downloads, 'giraf-motion.glb');
  await download.saveAs(glb);
  const report = await validateFile(glb);
  assert.equal(report.issues.numErrors, 0, errorLines(report).join('\n'));
  assert.ok(report.info.animationCount >= 1, 'the export is animated');

  // The share link of the first motion, opened at the end.
  const link = page.url();
  const roots = s.clipRoots;

  // Drag the object on the floor: the placement inputs follow and the canvas changes.
  {
    const box = await page.locator('canvas').first().boundingBox();
    const [ox, oy] = (await state(page)).objectScreen;
    assert.ok(Number.isFinite(ox) && Number.isFinite(oy), 'the object is on screen');
    before = (await state(page)).frames;
    const beforeDrag = await shot(page, 'before-drag');
    await page.mouse.move(box.x + ox, box.y + oy);
    await page.mouse.down();
    for (let k = 1; k <= 4; k++) await page.mouse.move(box.x + ox + 25 * k, box.y + oy + 10 * k);
    await page.mouse.up();
    await redrawn(page, before);
    const moved = (await state(page)).placement;
    t.diagnostic(`dragged the object to x ${moved[0]} m, z ${moved[1]} m`);
    assert.ok(Math.hypot(moved[0], moved[1]) > 0.1, `the drag moved the object: ${moved}`);
    assert.equal(Number(await page.inputValue('#pos-x')), moved[0]);
    assert.ok(changed(beforeDrag, await shot(page, 'after-drag')) > 0.005, 'the drag changed the canvas');
    await page.fill('#pos-x', '0');
    await page.fill('#pos-z', '0');
    await page.locator('#pos-z').dispatchEvent('input');
  }

  // Uploads: bad files get a message naming them, the page keeps working, a good one generates.
  const dist_ = (p) => join(dist, p);
  const { readFileSync } = await import('node:fs');
  for (const [name, buffer, why] of [
    ['broken.glb', Buffer.from('this is not a glTF file at all'), /broken\.glb was not loaded/],
    ['person.glb', readFileSync(dist_('assets/body.glb')), /person\.glb was not loaded/],
    ['empty.glb', Buffer.alloc(0), /empty\.glb was not loaded: the file is empty/],
  ]) {
    await page.setInputFiles('#object-file', { name, mimeType: 'model/gltf-binary', buffer });
    await page.waitForFunction((n) => window.__giraf.uploadError?.startsWith(n), name, { timeout: 30_000 });
    const message = await page.textContent('#upload-message');
    t.diagnostic(`upload ${name}: ${message}`);
    assert.match(message, why);
    const st = await state(page);
    assert.equal(st.error, null, 'a bad upload is not fatal');
    assert.equal(st.object, 'microwave', 'the previous object stays');
  }
  await page.setInputFiles('#object-file', { name: 'my_drawer.glb', mimeType: 'model/gltf-binary', buffer: readFileSync(dist_('assets/objects/drawer.glb')) });
  await page.waitForFunction(() => window.__giraf.upload === 'upload:my_drawer.glb', null, { timeout: 30_000 });
  assert.equal(await page.inputValue('#object'), 'upload:my_drawer.glb');
  assert.match(await page.textContent('#upload-message'), /my_drawer\.glb loaded/);
  await page.fill('#prompt', 'a person opens the drawer with the right hand');
  await page.click('#generate');
  await page.waitForFunction(() => window.__giraf.generation === 'sampling' || window.__giraf.generation === 'failed', null, { timeout: 60_000, polling: 100 });
  await untilDone(page);
  const up = await state(page);
  assert.equal(up.generation, 'done', `generation with the uploaded object: ${up.generationError}`);
  assert.equal(up.object, 'upload:my_drawer.glb');
  await shot(page, 'uploaded-drawer');

  // A lost GPU device: the page builds a new viewer, restores the scene and renders again.
  before = (await state(page)).frames;
  await page.evaluate(() => window.__girafLoseDevice());
  await page.waitForTimeout(300);
  await page.selectOption('#contact-view', 'contacts');
  await page.waitForFunction(() => window.__giraf.deviceRecoveries > 0 || !!window.__giraf.error, null, { timeout: 60_000, polling: 100 });
  const rec = await state(page);
  assert.equal(rec.error, null, `recovery failed: ${rec.error}`);
  assert.equal(rec.deviceLosses, 1);
  await redrawn(page, before);
  const recovered = await shot(page, 'after-device-loss');
  assert.equal((await state(page)).object, 'upload:my_drawer.glb', 'the scene came back');
  let lit = 0;
  for (let i = 0; i < recovered.rgba.length; i += 4) if (recovered.rgba[i] < 200) lit++;
  assert.ok(lit / (recovered.width * recovered.height) > 0.02, 'the recovered canvas shows the scene');

  // The share link reproduces the motion.
  const other = await context.newPage();
  watch(other);
  const otherOffences = await guardOrigin(other, link);
  await other.goto(link, { waitUntil: 'load' });
  await untilDone(other);
  const s2 = await state(other);
  assert.equal(s2.backend, 'webgpu+webgpu', 'the link keeps the model on WebGPU');
  assert.equal(s2.generation, 'done', `shared generation: ${s2.generationError}`);
  // The second tab loads the model from the Cache API.
  assert.equal(s.modelCachedFiles, 0, 'a fresh profile has nothing cached');
  // What a first Generate downloads: every file of models/manifest.json (MiniLM in its compact
  // form, the f16 denoiser, the body), about 28.6 MB where f32 weights made it 98 MB.
  const manifest = JSON.parse(readFileSync(dist_('models/manifest.json'), 'utf8'));
  const manifestBytes = Object.values(manifest.files).reduce((n, f) => n + f.size, 0);
  t.diagnostic(`first Generate downloaded ${s.modelBytes} bytes (manifest: ${manifestBytes})`);
  assert.equal(s.modelBytes, manifestBytes, 'the first Generate downloads each manifest file once');
  assert.ok(s.modelBytes <= 30e6, `model bytes ${s.modelBytes}`);
  assert.equal(s2.modelCachedFiles, 8, 'every model file from the cache the first tab filled');
  assert.equal(s2.clipRoots.length, roots.length);
  let worst = 0;
  for (let i = 0; i < roots.length; i++) worst = Math.max(worst, Math.abs(roots[i] - s2.clipRoots[i]));
  t.diagnostic(`share link: max root difference ${worst.toExponential(2)} m`);
  assert.ok(worst < 1e-4, `the share link gave another motion (max |Δ| ${worst} m)`);
  // Generating, exporting and opening the link touched no other origin and broke no CSP rule.
  assert.deepEqual([...(await offences()), ...(await otherOffences())], [], 'requests to other origins or CSP violations');

  // Hostile links: a malformed one is refused with a warning and generates nothing; markup in a
  // valid link's prompt stays text.
  const hostile = await context.newPage();
  watch(hostile);
  const base = link.split('#')[0];
  await hostile.goto(`${base}#prompt=open&object=drawer&x=NaN&evil=%3Cimg%20src%3Dx%3E`, { waitUntil: 'load' });
  await hostile.waitForFunction(() => window.__giraf.warnings.some((w) => /share link not used/.test(w)) || !!window.__giraf.error, null, { timeout: 120_000, polling: 200 });
  const h = await state(hostile);
  assert.equal(h.error, null);
  assert.equal(h.generation, 'idle', 'a refused link generates nothing');
  t.diagnostic(`refused link: ${h.warnings.find((w) => /share link/.test(w))}`);
  // The refusal is the wasm's typed error (crates/giraf-core/src/error.rs `ErrorKind`), not a message the page parsed.
  assert.ok(h.warnings.some((w) => /share link not used \(invalid_input\)/.test(w)), `the refusal's kind: ${h.warnings.join(' | ')}`);
  const markup = '<img src=x onerror="window.__pwned=1">';
  const frag = `r=${encodeURIComponent(JSON.stringify({ prompt: markup, object: 'drawer', steps: 1, windows: 1 }))}`;
  await hostile.close();
  // (A new tab: changing only the hash of an open page is not a load.)
  const marked = await context.newPage();
  watch(marked);
  await marked.goto(`${base}#${frag}`, { waitUntil: 'load' });
  await marked.waitForFunction((m) => document.querySelector('#prompt')?.value === m || !!window.__giraf.error, markup, { timeout: 120_000, polling: 200 });
  assert.equal(await marked.inputValue('#prompt'), markup, 'the prompt is the link\'s text');
  assert.equal(await marked.evaluate(() => document.querySelectorAll('img').length + (window.__pwned ?? 0)), 0, 'no markup from the link was rendered');
  await marked.close();
});
