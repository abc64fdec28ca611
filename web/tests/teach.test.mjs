// The teaching views in headless Chromium (the model on the wasm CPU path, the view on WebGPU):
// after a clip, the denoising scrubber shows the clip as the network predicted it (x̂0) after
// each kept DDIM step — every step a different motion, the last one exactly the clip — with the
// view and the charts following; with DNO on, "before DNO" shows the clip the seed's own noise
// gives, a different motion, and the caption the losses DNO changed. The contact view's legend
// and caption lie inside the view at 1280 × 760.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { writeFileSync } from 'node:fs';
import { join } from 'node:path';
import { decodePng } from './png.mjs';
import { artifacts, generate as generateClip, openPage } from './harness.mjs';

/** Largest difference between two equally long number arrays (Infinity when the lengths differ). */
const maxDiff = (a, b) => (a.length !== b.length ? Infinity : a.reduce((m, v, i) => Math.max(m, Math.abs(v - b[i])), 0));

function changedPixels(a, b, tol = 60) {
  let n = 0;
  for (let i = 0; i < a.rgba.length; i += 4) {
    const d = Math.abs(a.rgba[i] - b.rgba[i]) + Math.abs(a.rgba[i + 1] - b.rgba[i + 1]) + Math.abs(a.rgba[i + 2] - b.rgba[i + 2]);
    if (d > tol) n++;
  }
  return n / (a.width * a.height);
}

test('the denoising scrubber and the DNO before/after show the steps of one clip', { timeout: 900_000 }, async (t) => {
  const { page, state } = await openPage(t, { name: 'teach', query: '?model=cpu' });
  const shot = async (name) => {
    const png = await page.locator('#view').screenshot();
    writeFileSync(join(artifacts, `teach-${name}.png`), png);
    return decodePng(png);
  };
  const settle = async () => {
    const n = await page.evaluate(() => window.__giraf.frames);
    await page.waitForFunction((m) => window.__giraf.frames > m, n, { timeout: 30_000, polling: 50 }).catch(() => {});
    await page.waitForTimeout(200);
  };
  const generate = () => generateClip(page, state);

  assert.equal(await page.isHidden('#teach-box'), true, 'no teaching views before a clip');

  // The contact view explains itself where it is seen: the legend and its caption inside the view.
  await page.selectOption('#contact-view', 'contacts');
  const [legend, view] = await Promise.all([page.locator('#legend').boundingBox(), page.locator('#view').boundingBox()]);
  assert.ok(legend && view, 'the legend is shown');
  assert.ok(legend.y >= view.y && legend.y + legend.height <= view.y + view.height && legend.x + legend.width <= view.x + view.width, `the legend ${JSON.stringify(legend)} lies inside the view ${JSON.stringify(view)}`);
  assert.match(await page.textContent('#legend-text'), /contact labels/);

  // 1. The denoising of a two-window clip.
  await page.fill('#prompt', 'a person opens the microwave with the right hand');
  await page.fill('#steps', '10');
  await page.fill('#windows', '2');
  await generate();
  await page.waitForFunction(() => window.__giraf.denoisingSteps.length > 1, null, { timeout: 120_000, polling: 200 });
  if ((await state()).playing) await page.click('#play'); // pause the autoplay: compare views at one frame
  await page.waitForFunction(() => !window.__giraf.playing, null, { timeout: 10_000 });
  await page.fill('#timeline', '90');
  await page.dispatchEvent('#timeline', 'input');
  let s = await state();
  t.diagnostic(`kept x̂0 after steps ${s.denoisingSteps.join(', ')} of ${s.denoisingOf}`);
  assert.equal(s.denoisingOf, 10);
  assert.deepEqual(s.denoisingSteps, [1, 2, 3, 4, 6, 10], 'geometric steps ending at the clip');
  assert.equal(await page.inputValue('#denoise'), String(s.denoisingSteps.length - 1), 'the scrubber starts at the finished clip');
  const final = { roots: s.clipRoots, states: s.clipStates, hands: s.clipHandDistances };
  const finalShot = await shot('denoise-final');
  const byStep = [];
  for (let i = 0; i < s.denoisingSteps.length; i++) {
    await page.fill('#denoise', String(i));
    await page.dispatchEvent('#denoise', 'input');
    const v = await state();
    byStep.push({ view: v.shownView, roots: v.clipRoots, states: v.clipStates, hands: v.clipHandDistances, frame: v.clipFrame, caption: await page.textContent('#teach-caption') });
    if (i === 0) {
      await settle();
      const first = await shot('denoise-step1');
      const frac = changedPixels(first, finalShot);
      t.diagnostic(`step 1 against the clip: ${(100 * frac).toFixed(1)} % of the view's pixels differ`);
      assert.ok(frac > 0.002, 'the view shows the step, not the clip');
    }
  }
  for (let i = 0; i + 1 < byStep.length; i++) {
    const a = byStep[i];
    const b = byStep[i + 1];
    assert.equal(a.view, `step:${i}`);
    assert.equal(a.frame, 90, 'the frame stays where it was');
    assert.match(a.caption, new RegExp(`x̂0 after DDIM step ${s.denoisingSteps[i]} of 10`));
    const d = maxDiff(a.roots, b.roots);
    t.diagnostic(`root path, step ${s.denoisingSteps[i]} → ${s.denoisingSteps[i + 1]}: up to ${(100 * d).toFixed(1)} cm apart`);
    assert.ok(d > 1e-3, `x̂0 after step ${s.denoisingSteps[i]} and ${s.denoisingSteps[i + 1]} differ`);
    assert.ok(maxDiff(a.hands, final.hands) > 0, 'the charts follow the step');
  }
  const last = byStep.at(-1);
  assert.equal(last.view, 'final');
  assert.deepEqual(last.roots, final.roots, 'the last step is the clip');
  assert.deepEqual(last.states, final.states);
  assert.match(last.caption, /finished clip/);
  // Playing the denoising ends at the clip.
  await page.fill('#denoise', '0');
  await page.dispatchEvent('#denoise', 'input');
  await page.click('#denoise-play');
  await page.waitForFunction(() => window.__giraf.shownView === 'final', null, { timeout: 30_000, polling: 50 });
  assert.deepEqual((await state()).clipRoots, final.roots);
  assert.equal(await page.isHidden('#dno-compare'), true, 'no DNO comparison without DNO');

  // 2. Before and after DNO (a few iterations: the comparison, not the best refinement).
  await page.check('#dno');
  await page.fill('#dno-iterations', '4');
  await page.fill('#windows', '1');
  // Seed 1: with stage 30's weights seed 0's one-window microwave is already where 2 + 2 (and
  // 4 + 4) iterations find nothing better, so DNO keeps the plain clip and the comparison shows
  // it twice (native `giraf sample --seed 0 --windows 1 --steps 10 --dno --dno-iterations 2`:
  // contact 0.00216 → 0.00216 m²; seed 1: 0.00605 → 0.00288).
  await page.fill('#seed', '1');
  await generate();
  const request = JSON.parse((await state()).clipRequest);
  assert.deepEqual(request.dno.stages.map((st) => st.iterations), [2, 2], 'the box sets the iterations');
  const dnoLog = (await state()).progressLog.filter((p) => p.phase === 'dno');
  assert.equal(dnoLog.length, 4);
  t.diagnostic(`DNO on the CPU path: ${((dnoLog.at(-1).t - dnoLog[0].t) / 3).toFixed(0)} ms per iteration`);
  await page.waitForFunction(() => window.__giraf.dnoLosses.length === 6, null, { timeout: 120_000, polling: 200 });
  assert.equal(await page.isVisible('#dno-compare'), true);
  if ((await state()).playing) await page.click('#play');
  s = await state();
  const after = s.clipRoots;
  t.diagnostic(`DNO losses before → after: ${s.dnoLosses.slice(0, 3).map((v, k) => `${v.toExponential(3)} → ${s.dnoLosses[k + 3].toExponential(3)}`).join(', ')}`);
  assert.ok(s.dnoLosses.every(Number.isFinite));
  await shot('dno-after');
  await page.click('#dno-before');
  s = await state();
  assert.equal(s.shownView, 'before-dno');
  assert.equal(await page.getAttribute('#dno-before', 'aria-pressed'), 'true');
  const d = maxDiff(s.clipRoots, after);
  t.diagnostic(`before against after DNO: roots up to ${(100 * d).toFixed(1)} cm apart`);
  assert.ok(d > 1e-4, 'DNO changed the clip');
  assert.match(await page.textContent('#teach-caption'), /Before DNO.*contact .* → /);
  await settle();
  await shot('dno-before');
  await page.click('#dno-after');
  s = await state();
  assert.equal(s.shownView, 'final');
  assert.deepEqual(s.clipRoots, after);
  await page.screenshot({ path: join(artifacts, 'teach-page.png') });
  assert.deepEqual((await state()).warnings.filter((w) => /teaching/.test(w)), []);
});
