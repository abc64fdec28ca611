// The headless-Chromium launch settings every browser test and page script shares.
export const CHROMIUM = process.env.GIRAF_CHROMIUM ?? '/usr/bin/chromium';

const BASE = ['--headless=new', '--no-sandbox', '--disable-gpu-sandbox', '--no-first-run',
  '--disable-background-networking', '--disable-component-update', '--disable-sync', '--disable-quic'];

/** WebGPU for compute only (no canvas is looked at). */
export const ARGS_WEBGPU_COMPUTE = [...BASE, '--enable-unsafe-webgpu'];

/**
 * WebGPU with a canvas that screenshots see. Without the ANGLE/Vulkan flags headless Chromium
 * composites in software and a WebGPU canvas comes out blank in screenshots (and in
 * drawImage/toDataURL); with them it composites through ANGLE on Chromium's own SwiftShader
 * Vulkan, and the canvas shows what WebGPU drew.
 */
export const ARGS_WEBGPU_CANVAS = [...ARGS_WEBGPU_COMPUTE, '--use-angle=vulkan', '--enable-features=Vulkan', '--use-vulkan=swiftshader'];

/** No WebGPU at all: WebGL2 through ANGLE on SwiftShader (the page's fallback path). */
export const ARGS_WEBGL_ONLY = [...BASE, '--use-angle=swiftshader', '--enable-unsafe-swiftshader'];

/**
 * Records what a page must never do: a request to another origin (the page is self-contained:
 * weights, meshes and the wasm all come from where the page came from) and a
 * Content-Security-Policy violation (index.html's policy). Call before the first `goto`; the
 * returned function lists both, as strings, for an `assert.deepEqual(…, [])`.
 */
export async function guardOrigin(page, url) {
  const origin = new URL(url).origin;
  const offences = [];
  page.on('request', (r) => {
    const u = new URL(r.url());
    if (!['data:', 'blob:'].includes(u.protocol) && u.origin !== origin) offences.push(`request to ${r.url()}`);
  });
  await page.addInitScript(() => {
    window.__cspViolations = [];
    document.addEventListener('securitypolicyviolation', (e) =>
      window.__cspViolations.push(`${e.effectiveDirective} blocked ${e.blockedURI || '(inline)'}`));
  });
  return async () => {
    const csp = await page.evaluate(() => window.__cspViolations ?? []).catch(() => []);
    return [...offences, ...csp.map((v) => `CSP: ${v}`)];
  };
}
