// The page's handle on the model worker (worker.ts): generations as promises, their progress
// and model-loading reports as callbacks, Stop as a message. The main thread never runs the
// networks; it only turns the finished clip's bytes into a `GeneratedClip` (`ClipReader`).
//
// A trap in the worker's wasm (a Rust panic, out of memory) leaves that instance unusable, and
// a trap inside a future leaves the generation's promise unsettled for ever, with every later
// message queued behind it. So a trap replaces the whole worker: the generation in flight fails
// with a message saying so, `onRestart` tells the page, and the next one runs in a fresh worker
// (the same compiled module; the model files come from the cache).
import type { LoadProgress, ModelBackend } from './model';
import type { FromWorker, TeachingViews, ToWorker, WorkerProgress } from './model_protocol';
import { kindedError } from './errors';

interface Pending {
  resolve: (clip: Uint8Array) => void;
  reject: (e: Error) => void;
  onProgress: (p: WorkerProgress) => void;
}

export class ModelClient {
  private worker!: Worker;
  private ready!: Promise<void>;
  private readonly pending = new Map<number, Pending>();
  private nextId = 1;
  /** Workers replaced after a trap. */
  restarts = 0;
  /** Called with model-file loading progress (the first generation on a backend). */
  onLoadProgress: ((p: LoadProgress) => void) | null = null;
  /** Called when a warm-up ([`warmUp`]) ends. */
  onWarmedUp: ((ms: number, error: string | null) => void) | null = null;
  /** Called with a finished generation's teaching views (after its clip resolved). */
  onTeaching: ((id: number, views: TeachingViews) => void) | null = null;
  /** Called after a trapped worker was replaced (its model is gone: the next generation loads
   * it again), with what the worker reported. */
  onRestart: ((why: string) => void) | null = null;

  /** `module`: the page's compiled wasm, which the worker instantiates too. */
  constructor(private readonly module: WebAssembly.Module) {
    this.start();
  }

  private start(): void {
    const worker = new Worker(new URL('./worker.ts', import.meta.url), { type: 'module', name: 'giraf-model' });
    this.worker = worker;
    let ready!: () => void;
    let fatal!: (e: Error) => void;
    this.ready = new Promise<void>((res, rej) => {
      ready = res;
      fatal = rej;
    });
    this.ready.catch(() => {});
    const failAll = (message: string): void => {
      for (const p of this.pending.values()) p.reject(new Error(message));
      this.pending.clear();
    };
    let started = false;
    worker.onmessage = (e: MessageEvent<FromWorker>): void => {
      const m = e.data;
      switch (m.type) {
        case 'ready':
          started = true;
          ready();
          return;
        case 'fatal':
          fatal(new Error(m.message));
          failAll(m.message);
          return;
        case 'trapped':
          this.replace(worker, m.message);
          return;
        case 'load-progress':
          this.onLoadProgress?.(m.progress);
          return;
        case 'progress':
          this.pending.get(m.id)?.onProgress(m.progress);
          return;
        case 'done':
          this.pending.get(m.id)?.resolve(m.clip);
          this.pending.delete(m.id);
          return;
        case 'teaching':
          this.onTeaching?.(m.id, m);
          return;
        case 'error':
          this.pending.get(m.id)?.reject(kindedError(m.kind, m.message));
          this.pending.delete(m.id);
          return;
        case 'warmed-up':
          this.onWarmedUp?.(m.ms, m.error);
          return;
      }
    };
    worker.onerror = (e: ErrorEvent): void => {
      if (!started) {
        const message = `the model worker failed: ${e.message || 'it could not start (a browser without module workers?)'}`;
        fatal(new Error(message));
        failAll(message);
        return;
      }
      // An uncaught error after start: a trap the worker could not report itself.
      this.replace(worker, e.message || 'an uncaught error in the model worker');
    };
    this.post({ type: 'init', module: this.module });
  }

  /** Replaces `worker` (if it is still the current one) after a trap. */
  private replace(worker: Worker, why: string): void {
    if (worker !== this.worker) return;
    worker.terminate();
    const message = `the model crashed (${why}) and was restarted: press Generate again`;
    for (const p of this.pending.values()) p.reject(new Error(message));
    this.pending.clear();
    this.restarts += 1;
    this.start();
    this.onRestart?.(why);
  }

  private post(m: ToWorker, transfer: Transferable[] = []): void {
    this.worker.postMessage(m, transfer);
  }

  /** Generates a clip for a request JSON; resolves to its transfer bytes, rejects with the
   * model's error ("stopped" after [`stop`]). `base`: the page's URL folder (absolute), where
   * the model files are. */
  async generate(request: string, backend: ModelBackend, base: string, upload: { bytes: Uint8Array; file: string } | null, onProgress: (p: WorkerProgress) => void): Promise<{ id: number; clip: Promise<Uint8Array> }> {
    await this.ready;
    const id = this.nextId++;
    const clip = new Promise<Uint8Array>((resolve, reject) => this.pending.set(id, { resolve, reject, onProgress }));
    // The upload is copied, not transferred: the page keeps it for the viewer and the reader.
    this.post({ type: 'generate', id, base, backend, request, upload: upload ? { bytes: upload.bytes.slice(), file: upload.file } : null });
    return { id, clip };
  }

  /** Compiles the WebGPU kernels in the worker while the page idles (WebGPU only). A Generate
   * posted meanwhile waits behind it in the worker, and finds the kernels ready. */
  async warmUp(request: string, base: string): Promise<void> {
    await this.ready;
    this.post({ type: 'warm-up', base, request });
  }

  /** Ends generation `id` after the step in flight. */
  stop(id: number): void {
    this.post({ type: 'stop', id });
  }

  /** Tells the worker that generation `id`'s clip is on screen (its teaching views wait for it). */
  shown(id: number): void {
    this.post({ type: 'shown', id });
  }

  /** Frees the worker's model (loaded again, from the cache, by the next generation). */
  drop(): void {
    this.post({ type: 'drop' });
  }

  /** Makes the worker's wasm panic (tests only: web/tests/trap.test.mjs). */
  async trapForTest(): Promise<void> {
    await this.ready;
    this.post({ type: 'trap-for-test' });
  }
}
