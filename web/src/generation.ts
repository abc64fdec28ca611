// One generation at a time: prompt → clip, with progress, Stop, and Generate-while-running
// (the running one stops after the step in flight and a new one starts with the inputs as they
// are then: the newest press wins). The model runs in a worker (worker.ts): a stop is a message
// that its progress callback answers `false` to after the step in flight (src/web/model.rs:
// `stop_if_asked`), so no further step runs.
import type { ClipReader } from '../pkg/giraf.js';
import { status } from './status';
import type { ModelBackend } from './model';
import { ModelClient } from './model_client';
import { describe, el, nextTask, pageBase, warn } from './page';
import { errorKind } from './errors';
import { readRequest, toHash, type Request, type ShareCodec } from './share';
import type { Player } from './player';
import type { SceneControls } from './scene_controls';
import type { ViewerHost } from './viewer_host';
import type { TeachingControls } from './teaching';
import type { TeachingViews } from './model_protocol';

/** Where the controller is: no run; a run going; a run asked to stop; a run asked to stop and
 * be started again with the inputs as they are when it has. */
export type RunState = 'idle' | 'running' | 'stopping' | 'restarting';

export class GenerationController {
  private state: RunState = 'idle';
  /** The worker's id of the generation in flight (to stop it). */
  private runningId: number | null = null;
  private models: ModelClient | null = null;
  /** The device the worker's model is loaded on, if it is. */
  private modelLoaded: ModelBackend | null = null;
  private readonly progressBar = el<HTMLProgressElement>('progress');
  private readonly progressLabel = el<HTMLParagraphElement>('progress-label');
  private readonly stopButton = el<HTMLButtonElement>('stop');
  /** The worker's id of the generation whose clip is shown (its teaching views follow it), and
   * views that came for the generation in flight before its clip was shown. */
  private shownId: number | null = null;
  private earlyViews: { id: number; views: TeachingViews } | null = null;

  constructor(
    private readonly host: ViewerHost,
    private readonly scene: SceneControls,
    private readonly player: Player,
    private readonly teaching: TeachingControls | null,
    private readonly reader: ClipReader | null,
    private readonly wasmModule: WebAssembly.Module,
    private readonly codec: ShareCodec,
    /** The model's device the page's setting picks now. */
    private readonly backend: () => ModelBackend,
  ) {
    el<HTMLButtonElement>('generate').addEventListener('click', () => void this.generate());
    this.stopButton.addEventListener('click', () => {
      if (this.state === 'idle') return;
      this.askStop('stopping');
      this.stopButton.disabled = true;
      this.setProgress(status.progress, 'stopping after this step…');
    });
    window.__girafTrapModel = () => this.client().trapForTest();
  }

  /** The worker, made on first use; after a trap in its wasm it is replaced by a fresh one,
   * whose model loads again (from the cache) on the next Generate. */
  client(): ModelClient {
    if (this.models) return this.models;
    const client = new ModelClient(this.wasmModule);
    client.onRestart = (why) => {
      status.modelRestarts = client.restarts;
      this.modelLoaded = null;
      warn(`model-restarted: the model's wasm trapped (${why}); a fresh worker replaced it`);
    };
    // Views of a clip no longer shown are dropped; those of the clip about to be shown wait.
    client.onTeaching = (id, views) => {
      if (id === this.shownId) this.teaching?.take(views);
      else if (id === this.runningId) this.earlyViews = { id, views };
    };
    status.modelInWorker = true;
    this.models = client;
    return client;
  }

  /** The model's device changed: loaded again on the next Generate, on the new device (its
   * files come from the cache). The worker runs its messages in order: a running generation
   * keeps the old model until it ends, then the drop frees it. */
  dropModel(): void {
    this.models?.drop();
    this.modelLoaded = null;
  }

  private setProgress(value: number, label: string): void {
    status.progress = value;
    this.progressBar.value = value;
    this.progressLabel.textContent = label;
  }

  private askStop(next: 'stopping' | 'restarting'): void {
    this.state = next;
    if (this.runningId !== null) this.models?.stop(this.runningId);
  }

  private get stopAsked(): boolean {
    return this.state === 'stopping' || this.state === 'restarting';
  }

  /** Whether the run in flight is to start again when it ends. (A method, not a field read: the
   * state changes across the awaits of a run, which TypeScript's narrowing does not see.) */
  private restartAsked(): boolean {
    return this.state === 'restarting';
  }

  async generate(): Promise<void> {
    if (this.state !== 'idle') {
      this.askStop('restarting');
      this.setProgress(status.progress, 'stopping, then starting again with the new inputs…');
      return;
    }
    const r = readRequest();
    status.generationError = null;
    if (!r.prompt) {
      status.generation = 'failed';
      status.generationError = 'the prompt is empty';
      this.setProgress(0, 'type a prompt first');
      return;
    }
    this.state = 'running';
    const pressed = performance.now();
    status.generationSpan = null;
    // The worker's first report comes a task later: until then the status must not still say
    // the previous clip's "done" (a waiter would take it for this generation's end).
    status.generation = 'starting';
    status.generationsStarted += 1;
    this.stopButton.disabled = false;
    try {
      await this.run(r, pressed);
    } catch (e) {
      const kind = errorKind(e);
      if (kind === 'stopped') {
        status.generation = 'stopped';
        status.generationsStopped += 1;
        this.setProgress(0, this.restartAsked() ? 'stopped: starting again with the new inputs…' : `stopped${this.player.clip ? ': the previous clip is kept' : ''}`);
      } else {
        status.generation = 'failed';
        status.generationError = describe(e);
        this.setProgress(0, `failed: ${describe(e)}`);
        warn(`generation failed: ${describe(e)}`);
        // A lost model device cannot be reused: the next Generate loads the model again (its
        // files come from the cache).
        if (kind === 'device_lost') this.modelLoaded = null;
      }
    } finally {
      const again = this.restartAsked();
      this.state = 'idle';
      this.stopButton.disabled = true;
      this.runningId = null;
      if (again) void this.generate();
    }
  }

  private async run(r: Request, pressed: number): Promise<void> {
    const { host, scene, player } = this;
    if (r.object !== status.object) await scene.loadObject(r.object);
    host.viewer.set_object_placement(r.placement.x, r.placement.z, r.placement.yaw_deg, r.scale);
    host.viewer.set_part_state(r.state);
    const models = this.client();
    const reader = this.reader;
    if (!reader) throw new Error('the body (assets/body.glb) did not load: nothing to generate with');
    const backend = this.backend();
    if (this.modelLoaded !== backend) {
      status.generation = 'loading-model';
      this.setProgress(0, status.warmUp === 'running' ? 'preparing the GPU kernels, then loading the model…' : 'loading the model and the text encoder…');
    }
    models.onLoadProgress = (p) => {
      status.modelBytes = p.loaded;
      status.modelCachedFiles = p.cached;
      this.setProgress(p.total ? p.loaded / p.total : 0, `loading the model: ${(p.loaded / 1e6).toFixed(1)} of ${(p.total / 1e6).toFixed(1)} MB${p.cached ? ` (${p.cached} of ${p.files} files from the cache)` : ''}`);
    };
    status.progressLog = [];
    const upload = scene.uploads.get(r.object) ?? null;
    if (upload) reader.add_object_glb(upload.bytes, upload.file);
    const t0 = performance.now();
    // The model files sit beside the page, whatever folder the worker's script is in.
    const job = await models.generate(JSON.stringify(r), backend, pageBase(), upload, (p) => {
      if (this.stopAsked) return;
      this.modelLoaded = backend;
      status.generation = p.phase;
      const step = p.phase === 'sampling' ? p.step : p.phase === 'dno' ? p.iteration : 0;
      status.progressLog.push({ phase: p.phase, step, t: performance.now(), gpuSubmits: p.gpu_submits, gpuMaps: p.gpu_maps });
      if (p.phase === 'text') this.setProgress(0, 'encoding the prompt…');
      else if (p.phase === 'sampling') this.setProgress(p.step / p.of, `sampling: step ${p.step} of ${p.of}`);
      else this.setProgress((p.iteration + 1) / p.of, `DNO: iteration ${p.iteration + 1} of ${p.of}, loss ${p.total.toFixed(5)}`);
    });
    this.runningId = job.id;
    if (this.stopAsked) models.stop(job.id);
    const bytes = await job.clip;
    const showMs: Record<string, number> = {};
    let lapStart = performance.now();
    const lap = (part: string): void => {
      const now = performance.now();
      showMs[part] = now - lapStart;
      lapStart = now;
    };
    const next = reader.read(bytes);
    lap('read');
    // Showing a clip is four pieces of ~20 ms each on a slow machine (decode, the arrays, the
    // controls, the first frame): the event loop runs between them, so no one task holds the
    // page ≥ 50 ms.
    await nextTask();
    lapStart = performance.now();
    player.take(next);
    this.shownId = job.id;
    if (this.earlyViews?.id === job.id) this.teaching?.take(this.earlyViews.views);
    this.earlyViews = null;
    // The clip is shown in the scene it was made for, whatever was picked meanwhile.
    if (r.object !== status.object) await scene.loadObject(r.object);
    lap('object');
    host.viewer.set_object_placement(r.placement.x, r.placement.z, r.placement.yaw_deg, r.scale);
    status.clipRequest = JSON.stringify(r);
    status.inputsChangedSinceClip = JSON.stringify(readRequest()) !== status.clipRequest;
    // An uploaded object cannot travel in a link: the hash then names no object.
    history.replaceState(null, '', toHash(this.codec, r));
    lap('link');
    player.readArrays();
    lap('arrays');
    await nextTask();
    lapStart = performance.now();
    player.showControls();
    lap('ui');
    host.viewer.frame_clip(next);
    lap('frame_clip');
    await nextTask();
    lapStart = performance.now();
    const changed = status.inputsChangedSinceClip ? ' · the inputs changed while it was generating: Generate again to use them' : '';
    this.setProgress(1, `done: ${next.frames()} frames (${(next.frames() / next.fps()).toFixed(1)} s) in ${((performance.now() - t0) / 1000).toFixed(1)} s${changed}`);
    status.generation = 'done';
    player.showFrame(0);
    lap('first_frame');
    status.clipShowMs = showMs;
    status.generationSpan = [pressed, performance.now()];
    models.shown(job.id);
    // The clip plays as soon as it is ready, framed on the person and the part.
    status.autoplays += 1;
    player.setPlaying(true);
  }

  /** The first Generate on a GPU would otherwise spend its first seconds compiling shaders and
   * tuning kernels. The worker does that now, with a one-step generation on an untrained MiniLM
   * (its 24 MB of weights stay unfetched until Generate), while the person types. */
  warmUp(): void {
    const models = this.client();
    status.warmUp = 'running';
    models.onWarmedUp = (ms, error) => {
      status.warmUp = error ? 'failed' : 'done';
      status.warmUpMs = ms;
      status.warmUpError = error;
      if (error) warn(`warm-up failed (the first Generate compiles the GPU kernels itself): ${error}`);
    };
    const warm = { ...readRequest(), prompt: 'a person opens the door', steps: 1, windows: 1, dno: undefined };
    void models.warmUp(JSON.stringify(warm), pageBase());
  }
}
