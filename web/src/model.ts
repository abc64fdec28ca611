// Loading the generative model in the page: the bundle in assets/model/ and MiniLM in
// models/minilm/ (extracted from the PyPI wheel at build time), handed to the wasm as bytes.
// Files are kept in the Cache API under their sha256 (from models/manifest.json, written at
// build time), so a second visit loads ~100 MB from disk and a rebuilt file is fetched again.
import type { GirafModel, ModelFiles } from '../pkg/giraf.js';

type Wasm = typeof import('../pkg/giraf.js');

const FILES = [
  'assets/model/config.json',
  'assets/model/stats.json',
  'assets/model/denoiser.bpk',
  'assets/model/start_pose.json',
  'models/minilm/config.json',
  'models/minilm/tokenizer.json',
  'models/minilm/model.safetensors',
  'assets/body.glb',
] as const;
const CACHE = 'giraf-model-files';

export interface LoadProgress {
  /** Bytes loaded so far (network or cache) and in all. */
  loaded: number;
  total: number;
  /** Files that came from the Cache API. */
  cached: number;
  files: number;
}

interface Manifest {
  files: Record<string, { size: number; sha256: string }>;
}

async function readAll(res: Response, onBytes: (n: number) => void): Promise<Uint8Array> {
  if (!res.body) {
    const b = new Uint8Array(await res.arrayBuffer());
    onBytes(b.length);
    return b;
  }
  const reader = res.body.getReader();
  const parts: Uint8Array[] = [];
  let n = 0;
  for (;;) {
    const { done, value } = await reader.read();
    if (done) break;
    parts.push(value);
    n += value.length;
    onBytes(value.length);
  }
  const out = new Uint8Array(n);
  let at = 0;
  for (const p of parts) {
    out.set(p, at);
    at += p.length;
  }
  return out;
}

async function openCache(): Promise<Cache | null> {
  try {
    return 'caches' in self ? await caches.open(CACHE) : null;
  } catch {
    return null; // e.g. an opaque origin: just fetch
  }
}

/** "webgpu", or "cpu" (burn's flex device inside the wasm) where the browser has no WebGPU. */
export type ModelBackend = 'webgpu' | 'cpu';

type ModelFile = (typeof FILES)[number];

/** A reader of the model files `files` (checked against the manifest, through the cache). */
async function modelFiles(base: string, files: readonly ModelFile[], onProgress?: (p: LoadProgress) => void) {
  const manifestRes = await fetch(`${base}/models/manifest.json`, { cache: 'no-cache' });
  if (!manifestRes.ok) throw new Error(`${base}/models/manifest.json: HTTP ${manifestRes.status} (rebuild the page)`);
  const manifest = (await manifestRes.json()) as Manifest;
  const cache = await openCache();
  const progress: LoadProgress = { loaded: 0, total: 0, cached: 0, files: files.length };
  for (const f of files) {
    const m = manifest.files[f];
    if (!m) throw new Error(`models/manifest.json does not list ${f}`);
    progress.total += m.size;
  }
  const report = (): void => onProgress?.({ ...progress });
  const one = async (f: ModelFile): Promise<Uint8Array> => {
    const m = manifest.files[f]!;
    const url = `${base}/${f}`;
    const key = `${new URL(url, location.href).href}?sha256=${m.sha256}`;
    const hit = cache ? await cache.match(key) : undefined;
    if (hit) {
      const b = await readAll(hit, (n) => {
        progress.loaded += n;
        report();
      });
      if (b.length === m.size) {
        progress.cached += 1;
        report();
        return b;
      }
      progress.loaded -= b.length; // a damaged entry: fetch again
    }
    const res = await fetch(url);
    if (!res.ok) throw new Error(`${url}: HTTP ${res.status}`);
    const b = await readAll(res, (n) => {
      progress.loaded += n;
      report();
    });
    if (b.length !== m.size) throw new Error(`${url}: ${b.length} bytes, the manifest says ${m.size}`);
    if (cache) {
      // Drop older versions of this file, then keep this one.
      for (const req of await cache.keys()) {
        if (req.url.split('?')[0] === key.split('?')[0] && req.url !== key) await cache.delete(req);
      }
      await cache.put(key, new Response(b.slice().buffer)).catch(() => {});
    }
    return b;
  };
  return { one, report, progress };
}

/** The fetched files as the wasm takes them: each under the path it came from
 * (crates/giraf-core/src/model/file_set.rs checks the names and that none is missing). */
function handOver(wasm: Wasm, paths: readonly ModelFile[], bytes: Uint8Array[]): ModelFiles {
  const set = new wasm.ModelFiles();
  paths.forEach((p, i) => set.add(p, bytes[i]!));
  return set;
}

export async function loadModel(wasm: Wasm, base = '.', onProgress?: (p: LoadProgress) => void, backend: ModelBackend = 'webgpu'): Promise<GirafModel> {
  const { one } = await modelFiles(base, FILES, onProgress);
  return wasm.GirafModel.new(handOver(wasm, FILES, await Promise.all(FILES.map(one))), backend);
}

/** The files of the warm-up's model: all but MiniLM's weights (`GirafModel.for_warm_up`). They
 * go into the cache like any, so the real model then reads them from disk. */
const WARM_UP_FILES = FILES.filter((f) => f !== 'models/minilm/model.safetensors');

export async function loadWarmUpModel(wasm: Wasm, base = '.'): Promise<GirafModel> {
  const { one } = await modelFiles(base, WARM_UP_FILES);
  return wasm.GirafModel.for_warm_up(handOver(wasm, WARM_UP_FILES, await Promise.all(WARM_UP_FILES.map(one))));
}

declare global {
  interface Window {
    /** Loads the model (tests and the generation UI call it). */
    __girafLoadModel?: () => Promise<GirafModel>;
  }
}
