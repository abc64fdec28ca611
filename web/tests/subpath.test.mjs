// The built page (web/dist) as a static site under a sub-path, the way a project page on a
// static host serves it (https://host/user/giraf/): it loads, renders, loads its object and
// the wasm, and asks for nothing outside its folder (the server answers 404 there).
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { mkdtempSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { fileURLToPath } from 'node:url';
import { serveStatic } from './static-server.mjs';
import { CHROMIUM, ARGS_WEBGPU_CANVAS } from './chromium.mjs';

const { chromium } = await import('playwright-core');
const dist = fileURLToPath(new URL('../dist/', import.meta.url));
const BASE = '/user/giraf/';

test('the page works from a sub-path and fetches only inside it', { timeout: 300_000 }, async (t) => {
  const { server, url } = await serveStatic(dist, { base: BASE });
  assert.ok(url.endsWith(BASE));
  const profile = mkdtempSync(join(tmpdir(), 'giraf-subpath-'));
  let context;
  t.after(async () => {
    await context?.close().catch(() => {});
    server.close();
    rmSync(profile, { recursive: true, force: true });
  });
  context = await chromium.launchPersistentContext(profile, { executablePath: CHROMIUM, headless: true, args: ARGS_WEBGPU_CANVAS });
  const page = context.pages()[0] ?? (await context.newPage());
  const requests = [];
  const failed = [];
  page.on('request', (r) => requests.push(r.url()));
  page.on('response', (r) => { if (r.status() >= 400) failed.push(`${r.status()} ${r.url()}`); });
  await page.goto(url, { waitUntil: 'load' });
  await page.waitForFunction(() => (window.__giraf?.ready && window.__giraf?.object) || !!window.__giraf?.error, null, { timeout: 180_000, polling: 250 });
  const s = await page.evaluate(() => JSON.parse(JSON.stringify(window.__giraf)));
  assert.equal(s.error, null, `the page failed under ${BASE}: ${s.error}`);
  assert.equal(s.object, 'microwave', 'the default object loaded');
  const origin = new URL(url).origin;
  const outside = requests.filter((r) => r.startsWith(origin) && !new URL(r).pathname.startsWith(BASE));
  t.diagnostic(`${requests.length} requests, all under ${BASE}: ${outside.length === 0}`);
  assert.deepEqual(outside, [], 'requests outside the sub-path');
  assert.deepEqual(failed, [], 'failed requests');
});
