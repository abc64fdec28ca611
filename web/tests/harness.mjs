// What a page test sets up, once: the built page served, a fresh Chromium profile, the console
// kept in artifacts/<name>-console.log, the page opened and ready, everything closed after.
import assert from 'node:assert/strict';
import { mkdirSync, mkdtempSync, rmSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { fileURLToPath } from 'node:url';
import { serveStatic } from './static-server.mjs';
import { CHROMIUM, ARGS_WEBGPU_CANVAS } from './chromium.mjs';

const { chromium } = await import('playwright-core');
const dist = fileURLToPath(new URL('../dist/', import.meta.url));
export const artifacts = fileURLToPath(new URL('../../artifacts/', import.meta.url));

/**
 * Opens the page at `query` (e.g. "?model=cpu") in a new headless Chromium for test `t`.
 * `context`: Playwright's context options (viewport, touch, downloads) over the defaults.
 * Returns the page, its context, the served URL and `state()`, the page's `window.__giraf`.
 */
export async function openPage(t, { name, query = '', args = ARGS_WEBGPU_CANVAS, context: options = {} }) {
  mkdirSync(artifacts, { recursive: true });
  const { server, url } = await serveStatic(dist);
  const profile = mkdtempSync(join(tmpdir(), `giraf-${name}-`));
  const log = [];
  let context;
  t.after(async () => {
    writeFileSync(join(artifacts, `${name}-console.log`), log.join('\n') + '\n');
    await context?.close().catch(() => {});
    server.close();
    rmSync(profile, { recursive: true, force: true });
  });
  context = await chromium.launchPersistentContext(profile, { executablePath: CHROMIUM, headless: true, args, viewport: { width: 1280, height: 760 }, ...options });
  const page = context.pages()[0] ?? (await context.newPage());
  page.on('console', (m) => log.push(`[${m.type()}] ${m.text()}`));
  page.on('pageerror', (e) => log.push(`[pageerror] ${e.stack ?? e}`));
  const state = () => page.evaluate(() => JSON.parse(JSON.stringify(window.__giraf)));
  await page.goto(`${url}${query}`, { waitUntil: 'load' });
  await page.waitForFunction(() => window.__giraf?.ready || !!window.__giraf?.error, null, { timeout: 180_000, polling: 200 });
  assert.equal((await state()).error, null);
  return { page, context, url, state };
}

/** Presses Generate (`press`: how, a click by default) and waits for the clip; fails with the
 * generation's error. */
export async function generate(page, state, press = () => page.click('#generate')) {
  await press();
  await page.waitForFunction(() => ['done', 'failed'].includes(window.__giraf.generation) || !!window.__giraf.error, null, { timeout: 600_000, polling: 200 });
  const s = await state();
  assert.equal(s.generation, 'done', `generation: ${s.generationError}`);
}
