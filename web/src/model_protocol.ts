// The messages between the page (model_client.ts) and the model worker (worker.ts).
import type { LoadProgress, ModelBackend } from './model';
import type { ErrorKind } from './errors';
import type { Progress } from './generated/Progress';

/** A generation's progress (src/progress.rs) and the worker's count of GPU calls so far. */
export type WorkerProgress = Progress & { gpu_submits: number; gpu_maps: number };

export type ToWorker =
  /** Instantiate the wasm (the page's compiled module, or fetch it when absent). */
  | { type: 'init'; module: WebAssembly.Module | null }
  /** Generate a clip for a request JSON on `backend`, loading the model files from `base`
   * first when needed; `upload` is the uploaded object the request names, if any. */
  | { type: 'generate'; id: number; base: string; backend: ModelBackend; request: string; upload: { bytes: Uint8Array; file: string } | null }
  /** End generation `id` after the step in flight. */
  | { type: 'stop'; id: number }
  /** The page shows generation `id`'s clip: its teaching views may be decoded now (before,
   * they would take the cores the page needs to show it). */
  | { type: 'shown'; id: number }
  /** Free the model (a backend change): the next generation loads it again. */
  | { type: 'drop' }
  /** Compile and tune the WebGPU kernels before the first Generate: a one-step generation of
   * `request` with an untrained MiniLM (its weights are not fetched), thrown away after. */
  | { type: 'warm-up'; base: string; request: string }
  /** Panic inside the wasm (`trap_for_test`): the tests' way to prove a trapped worker is
   * replaced. */
  | { type: 'trap-for-test' };

export type FromWorker =
  | { type: 'ready' }
  | { type: 'fatal'; message: string }
  /** The wasm trapped (a Rust panic, out of memory): this instance is unusable and the page
   * replaces the whole worker. */
  | { type: 'trapped'; message: string }
  | { type: 'load-progress'; progress: LoadProgress }
  /** A progress report of generation `id` (src/web/model.rs: `GirafModel::generate`). */
  | { type: 'progress'; id: number; progress: WorkerProgress }
  /** Generation `id` finished: its clip's transfer bytes. */
  | { type: 'done'; id: number; clip: Uint8Array }
  /** After generation `id`'s 'done': its teaching views (`TeachingViews`), unless a newer
   * generation or a Stop came first. */
  | ({ type: 'teaching'; id: number } & TeachingViews)
  /** Generation `id` failed, or was stopped (kind 'stopped'). */
  | { type: 'error'; id: number; kind: ErrorKind; message: string }
  /** The warm-up ended: how long it took, or why it failed (the first Generate then compiles
   * the kernels itself, as without a warm-up). */
  | { type: 'warmed-up'; ms: number; error: string | null };

/** What the page's teaching views show of a finished clip, as transfer bytes (`ClipReader`). */
export interface TeachingViews {
  /** The clip as the network predicted it (x̂0) after some of the DDIM steps of each window
   * (`steps`, ascending, of `of`): `clips[i]` after `steps[i]`. The last step is the clip itself,
   * which the page already has: `clips` is one shorter than `steps`. */
  denoising: { of: number; steps: number[]; clips: Uint8Array[] } | null;
  /** With DNO: the clip the seed's own noise gives before any iteration, and
   * `[contact, collision, smooth]` of it, then of the refined clip. */
  dno: { before: Uint8Array; losses: number[] } | null;
  /** Why the views could not be made (the clip itself is fine). */
  error: string | null;
}
