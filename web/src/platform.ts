// What this browser can do: WebGPU (and whether its adapter is a software one), wasm SIMD, long
// main-thread tasks; and compiling the page's wasm once for the page and the model worker.
import { status } from './status';

function webgpuAvailable(): boolean {
  return 'gpu' in navigator && (navigator as Navigator & { gpu?: unknown }).gpu != null;
}

/** Whether WebGPU is usable here (exposed, and offering an adapter), and whether that adapter is
 * a software one (SwiftShader, llvmpipe: the model is then faster on the wasm CPU path). */
export async function webgpuUsable(): Promise<{ ok: boolean; software: boolean; why: string }> {
  if (!webgpuAvailable()) return { ok: false, software: false, why: 'this browser does not expose WebGPU (navigator.gpu is missing)' };
  type Info = { vendor?: string; architecture?: string; description?: string; isFallbackAdapter?: boolean };
  const gpu = (navigator as Navigator & { gpu?: { requestAdapter(): Promise<{ info?: Info; isFallbackAdapter?: boolean } | null> } }).gpu;
  const adapter = gpu ? await gpu.requestAdapter().catch(() => null) : null;
  if (adapter == null) {
    return { ok: false, software: false, why: 'this browser exposes WebGPU but offers no GPU adapter (the GPU may be blocklisted or WebGPU disabled: see chrome://gpu)' };
  }
  const info = adapter.info ?? {};
  const software = !!(info.isFallbackAdapter ?? adapter.isFallbackAdapter) || /swiftshader|llvmpipe|lavapipe|software/i.test(`${info.vendor} ${info.architecture} ${info.description}`);
  return { ok: true, software, why: '' };
}

/** Records main-thread tasks of 50 ms or more (`status.longTasks`) where the browser reports them. */
export function observeLongTasks(): void {
  try {
    new PerformanceObserver((list) => {
      for (const e of list.getEntries()) status.longTasks.push({ start: e.startTime, duration: e.duration });
    }).observe({ type: 'longtask', buffered: true });
  } catch {
    // Not reported by this browser (Firefox, Safari): nothing to record.
  }
}

/** The smallest module using a SIMD128 instruction (`i8x16.splat; i8x16.popcnt`, as in the
 * wasm-feature-detect package): the page's wasm is built with `+simd128` (its CPU path runs
 * 3× faster, docs/perf.md), so a browser that cannot validate this cannot compile the page. */
const SIMD_PROBE = new Uint8Array([0, 97, 115, 109, 1, 0, 0, 0, 1, 5, 1, 96, 0, 1, 123, 3, 2, 1, 0, 10, 10, 1, 8, 0, 65, 0, 253, 15, 253, 98, 11]);

export const wasmSimdAvailable = (): boolean => WebAssembly.validate(SIMD_PROBE);

/** The page's wasm, compiled (streaming where the server sends application/wasm). */
export async function compileWasm(url: URL): Promise<WebAssembly.Module> {
  const res = await fetch(url);
  if (!res.ok) throw new Error(`${url.pathname}: HTTP ${res.status}`);
  if (res.headers.get('Content-Type')?.startsWith('application/wasm')) {
    try {
      return await WebAssembly.compileStreaming(res.clone());
    } catch {
      // fall through: compile from the bytes
    }
  }
  return WebAssembly.compile(await res.arrayBuffer());
}
