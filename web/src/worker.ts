// The model worker: MiniLM, the denoiser, DDIM and DNO run here, in the worker's own instance of
// the wasm (its own WebGPU device or the CPU path), so the page's main thread only renders and
// answers input while a clip is generated. The page talks to it through model_client.ts; a
// finished clip crosses as bytes (`GeneratedClip::to_transfer`, read back by `ClipReader`).
import init, * as giraf from '../pkg/giraf.js';
import type { GirafModel } from '../pkg/giraf.js';
import { loadModel, loadWarmUpModel, type LoadProgress, type ModelBackend } from './model';
import type { ToWorker, FromWorker, TeachingViews } from './model_protocol';
import { describe, errorKind, kindedError } from './errors';
import type { Progress } from './generated/Progress';

const scope = self as unknown as {
  onmessage: ((e: MessageEvent<ToWorker>) => void) | null;
  postMessage(message: FromWorker, transfer?: Transferable[]): void;
};
const post = (m: FromWorker, transfer: Transferable[] = []): void => scope.postMessage(m, transfer);

/** The WebGPU work this worker asked for: queue submissions and buffer maps (each map is a
 * readback), counted from the prototypes so that every progress report carries the totals and
 * the page can tell them per step (docs/perf.md). Zero on the CPU path. */
const gpuCalls = { submits: 0, maps: 0 };
function countGpuCalls(): void {
  type Proto = Record<string, (...args: unknown[]) => unknown>;
  const g = self as unknown as { GPUQueue?: { prototype: Proto }; GPUBuffer?: { prototype: Proto } };
  const wrap = (proto: Proto | undefined, name: string, count: () => void): void => {
    const original = proto?.[name];
    if (!proto || !original) return;
    proto[name] = function (this: unknown, ...args: unknown[]): unknown {
      count();
      return original.apply(this, args);
    };
  };
  wrap(g.GPUQueue?.prototype, 'submit', () => (gpuCalls.submits += 1));
  wrap(g.GPUBuffer?.prototype, 'mapAsync', () => (gpuCalls.maps += 1));
}
countGpuCalls();

let wasm: Promise<typeof giraf> | null = null;
let model: GirafModel | null = null;
let modelBackend: ModelBackend | null = null;
/** The generation the page asked to stop (its id), read by the progress callback. */
let stopped = -1;
/** Messages run one at a time, in order (a Stop is handled at once: see onmessage). */
let queue: Promise<void> = Promise.resolve();
/** The newest generation whose clip the page says it shows, and who waits to hear it. */
let shown = -1;
let onShown: (() => void) | null = null;
/** Generate messages received and not yet started: a finished clip's teaching views give way
 * to them. */
let generatesWaiting = 0;

async function ensureModel(base: string, backend: ModelBackend): Promise<GirafModel> {
  if (model && modelBackend === backend) return model;
  model?.free();
  model = null;
  const w = await wasm!;
  const onProgress = (p: LoadProgress): void => post({ type: 'load-progress', progress: p });
  model = await loadModel(w, base, onProgress, backend);
  modelBackend = backend;
  return model;
}

async function handle(m: ToWorker): Promise<void> {
  switch (m.type) {
    case 'init':
      wasm = init(m.module ? { module_or_path: m.module } : undefined).then(() => giraf);
      try {
        await wasm;
        post({ type: 'ready' });
      } catch (e) {
        post({ type: 'fatal', message: `the model worker could not load the wasm: ${describe(e)}` });
      }
      return;
    case 'drop':
      model?.free();
      model = null;
      modelBackend = null;
      return;
    case 'generate': {
      const { id } = m;
      generatesWaiting -= 1;
      try {
        if (stopped === id) throw kindedError('stopped', 'stopped');
        const mdl = await ensureModel(m.base, m.backend);
        if (m.upload) mdl.add_object_glb(m.upload.bytes, m.upload.file);
        const clip = await mdl.generate(m.request, (p: Progress): boolean => {
          if (stopped === id) return false;
          post({ type: 'progress', id, progress: { ...p, gpu_submits: gpuCalls.submits, gpu_maps: gpuCalls.maps } });
          return true;
        });
        const bytes = clip.to_transfer();
        clip.free();
        post({ type: 'done', id, clip: bytes }, [bytes.buffer]);
        await postTeachingViews(mdl, id);
      } catch (e) {
        if (isTrap(e)) return reportTrap(e);
        const kind = errorKind(e);
        // A lost device cannot be reused: the next generation loads the model again.
        if (kind === 'device_lost') {
          model?.free();
          model = null;
          modelBackend = null;
        }
        post({ type: 'error', id, kind, message: describe(e) });
      }
      return;
    }
    case 'warm-up': {
      // Only worth it before the first WebGPU model exists: after that its kernels are built.
      if (model && modelBackend === 'webgpu') {
        post({ type: 'warmed-up', ms: 0, error: null });
        return;
      }
      const t0 = performance.now();
      let warm: GirafModel | null = null;
      try {
        warm = await loadWarmUpModel(await wasm!, m.base);
        const clip = await warm.generate(m.request, () => true);
        clip.free();
        post({ type: 'warmed-up', ms: performance.now() - t0, error: null });
      } catch (e) {
        if (isTrap(e)) reportTrap(e);
        post({ type: 'warmed-up', ms: performance.now() - t0, error: describe(e) });
      } finally {
        warm?.free();
      }
      return;
    }
    case 'trap-for-test':
      await (await wasm!).trap_for_test();
      return;
    case 'stop':
    case 'shown':
      return;
  }
}

/** Waits until the page shows clip `id` (a 'shown' message), a newer message asks for the
 * worker, or `SHOWN_WAIT_MS` passed (a page that failed to show it never says). */
const SHOWN_WAIT_MS = 5000;
async function untilShown(id: number, superseded: () => boolean): Promise<void> {
  const deadline = performance.now() + SHOWN_WAIT_MS;
  while (shown < id && !superseded() && performance.now() < deadline) {
    await new Promise<void>((resolve) => {
      onShown = resolve;
      setTimeout(resolve, 100);
    });
    onShown = null;
  }
}

/** The finished clip's teaching views (`GirafModel::denoising_clip`, `dno_before_clip`), decoded
 * once the page shows the clip: on two cores, decoding while the page shows it made one of the
 * page's tasks pass 50 ms. Each decode is a task of its own, and a Stop or a newer Generate ends
 * them (the page drops views of a clip it no longer shows). */
async function postTeachingViews(mdl: GirafModel, id: number): Promise<void> {
  const superseded = (): boolean => stopped === id || generatesWaiting > 0;
  await untilShown(id, superseded);
  const views: TeachingViews = { denoising: null, dno: null, error: null };
  const transfer: Transferable[] = [];
  const clipBytes = (clip: { to_transfer(): Uint8Array; free(): void }): Uint8Array => {
    const bytes = clip.to_transfer();
    clip.free();
    transfer.push(bytes.buffer);
    return bytes;
  };
  try {
    const steps = Array.from(mdl.denoising_steps());
    const clips: Uint8Array[] = [];
    for (let i = 0; i + 1 < steps.length; i++) {
      await new Promise((r) => setTimeout(r, 0));
      if (superseded()) return;
      clips.push(clipBytes(mdl.denoising_clip(i)));
    }
    if (steps.length > 1) views.denoising = { of: mdl.denoising_steps_per_window(), steps, clips };
    if (mdl.has_dno_comparison()) {
      await new Promise((r) => setTimeout(r, 0));
      if (superseded()) return;
      views.dno = { before: clipBytes(mdl.dno_before_clip()), losses: Array.from(mdl.dno_losses()) };
    }
  } catch (e) {
    if (isTrap(e)) throw e;
    views.error = describe(e);
  }
  post({ type: 'teaching', id, ...views }, transfer);
}

/** A trap (a Rust panic is one: `unreachable`) leaves the wasm instance in an unknown state, and
 * one inside a future leaves its promise unsettled for ever. Either way the page must replace
 * this worker; it is told here, once. */
let trapped = false;
const isTrap = (e: unknown): boolean => e instanceof WebAssembly.RuntimeError;
const reportTrap = (e: unknown): void => {
  if (trapped) return;
  trapped = true;
  post({ type: 'trapped', message: describe(e) });
};
self.addEventListener('error', (e: ErrorEvent) => {
  if (isTrap(e.error)) reportTrap(e.error);
});
self.addEventListener('unhandledrejection', (e: PromiseRejectionEvent) => {
  if (isTrap(e.reason)) reportTrap(e.reason);
});

scope.onmessage = (e: MessageEvent<ToWorker>): void => {
  const m = e.data;
  // A Stop takes effect between two steps of the generation in flight: it must not wait in
  // the queue behind it.
  if (m.type === 'stop') {
    stopped = m.id;
    return;
  }
  if (m.type === 'shown') {
    shown = Math.max(shown, m.id);
    onShown?.();
    return;
  }
  if (m.type === 'generate') generatesWaiting += 1;
  queue = queue.then(() => handle(m));
};
