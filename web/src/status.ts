// The page's status, exposed as `window.__giraf` for the Playwright tests (web/tests/).
// `ready` turns true after the first frame has been rendered; `error` holds a fatal error
// message (e.g. "webgpu-unavailable: …"); `frames` counts rendered frames.

export interface GirafStatus {
  ready: boolean;
  error: string | null;
  frames: number;
  /** Currently loaded object name, or null. */
  object: string | null;
  /** Whether the body asset loaded. */
  body: boolean;
  /** Current part state (radians for hinges, metres for sliders), or null without an object. */
  partState: number | null;
  /** Number of BPS points drawn. */
  points: number;
  /** Non-fatal problems (a missing asset, …). */
  warnings: string[];
  /** GPU adapter description, once known. */
  adapter: string | null;
  /** Generation: "idle", "starting" (pressed, the worker not heard from yet), "loading-model",
   * "text", "sampling", "dno", "done", "stopped" or "failed". */
  generation: string;
  /** Progress of the current generation, 0..1. */
  progress: number;
  /** The last generated clip: 30 fps frames, and the frame shown. */
  clipFrames: number;
  clipFrame: number;
  /** Root positions of the last clip (3 per frame), for the share-link test. */
  clipRoots: number[];
  /** The last clip's part state per frame (radians or metres). */
  clipStates: number[];
  /** Generations started, and how many ended stopped (Stop, or superseded by a newer one). */
  generationsStarted: number;
  generationsStopped: number;
  /** The request of the clip shown (JSON), and whether the inputs have changed since. */
  clipRequest: string | null;
  inputsChangedSinceClip: boolean;
  /** Milliseconds between the clip's bytes arriving and its first frame drawn, by part (the
   * worker test prints them: this is the one main-thread stretch of a Generate). `object` is
   * the reload of the clip's object where another was picked meanwhile (it awaits fetches). */
  clipShowMs: Record<string, number> | null;
  /** The last generation's error message, if it failed. */
  generationError: string | null;
  /** Model bytes loaded, and how many of its files came from the Cache API. */
  modelBytes: number;
  modelCachedFiles: number;
  /** Whether the clip is playing, and how many clips started playing on their own when ready. */
  playing: boolean;
  autoplays: number;
  /** Whether the camera follows the person and the part, and the shown body's height as a
   * fraction of the canvas height (0 without a clip frame). */
  following: boolean;
  bodyScreenHeight: number;
  /** The last clip's per-frame [left, right] hand-to-part distances (m), its part state as a
   * fraction of the range, its contact-heatmap spots, and the frame the charts mark. */
  clipHandDistances: number[];
  clipStateFractions: number[];
  clipHeatSpots: number;
  chartFrame: number | null;
  /** The contact view ("none", "distance", "contacts", "hands", "surface", "clip") and the
   * clip's phase per frame. */
  contactView: string;
  phases: string[];
  /** The last object upload: the name generation uses ("upload:<file>"), or its error. */
  upload: string | null;
  uploadError: string | null;
  /** GPU device losses seen, and how many the page recovered from. */
  deviceLosses: number;
  deviceRecoveries: number;
  /** The object's placement as shown: x, z (m), yaw (°), scale. */
  placement: [number, number, number, number];
  /** The object's centre on the canvas in CSS pixels ([] when off screen), after each frame. */
  objectScreen: number[];
  /** ms from navigation start to the first rendered frame. */
  firstFrameMs: number | null;
  /** "<renderer>+<model>": "webgpu+webgpu", or "webgl+cpu" without WebGPU. */
  backend: string;
  /** Whether the WebGPU adapter is a software one (SwiftShader, llvmpipe). */
  softwareGpu: boolean;
  /** The last generation's progress events with their time (ms since navigation start) and
   * the model worker's WebGPU queue submissions and buffer maps (readbacks) so far. */
  progressLog: { phase: string; step: number; t: number; gpuSubmits?: number; gpuMaps?: number }[];
  /** Main-thread tasks of 50 ms or more since the page loaded (PerformanceObserver
   * 'longtask'; start and duration in ms), and the last generation's span [press, done]: the
   * model runs in a worker, so none should fall inside it. */
  longTasks: { start: number; duration: number }[];
  generationSpan: [number, number] | null;
  /** Whether the model runs in a Web Worker (false: not started yet). */
  modelInWorker: boolean;
  /** The WebGPU warm-up before the first Generate: "off" (the CPU path, a share link that
   * generates at once, or `?warmup=0`), "running", "done" or "failed"; its time and error. */
  warmUp: string;
  warmUpMs: number | null;
  warmUpError: string | null;
  /** Model workers replaced after a trap in their wasm (model_client.ts). */
  modelRestarts: number;
  /** Where the body stands before a clip: its pelvis (world, m), the way it faces (degrees
   * about +y, 0 = +z) and the object's base centre on the floor (x, z): the start of the next
   * generation (`Request::scene`). */
  previewRoot: number[];
  previewHeadingDeg: number | null;
  objectCenter: number[];
  /** The camera: "auto" (the overview, then the close-up from the clip's first contact),
   * "overview" or "closeup"; which one the shown frame uses; the clip's first contact frame
   * (-1: none); and the moving part's height on the canvas as a fraction of it. */
  cameraMode: string;
  cameraShot: string;
  firstContactFrame: number;
  partScreenHeight: number;
  /** The video export: "idle", "recording", "done" or "failed"; the last recording (its size,
   * type, its length and the clip's, ms, the frames in it, and whether every frame was encoded
   * in turn (WebCodecs) rather than recorded in real time) and the last still image's size. */
  recording: string;
  lastRecording: { bytes: number; mimeType: string; durationMs: number; clipMs: number; frames: number; frameExact: boolean } | null;
  lastPngBytes: number;
  /** The teaching views of the clip shown (teaching.ts): the DDIM steps whose x̂0 it kept, of
   * how many per window ([] until the worker sent them); with DNO, `[contact, collision,
   * smooth]` before then after; and which view the player shows ("final", "step:<i>",
   * "before-dno"). */
  denoisingSteps: number[];
  denoisingOf: number;
  dnoLosses: number[];
  shownView: string;
}

declare global {
  interface Window {
    __giraf: GirafStatus;
    /** Destroys the viewer's GPU device, as a driver reset would (the recovery test). */
    __girafLoseDevice?: () => void;
    /** The view's camera: yaw, pitch (radians) and distance (m) (the touch test reads it). */
    __girafCamera?: () => number[];
    /** Makes the model worker's wasm panic (the trap-recovery test). */
    __girafTrapModel?: () => Promise<void>;
    /** The last video recording and still image (the export test plays and decodes them). */
    __girafLastRecording?: Blob;
    __girafLastPng?: Blob;
  }
}

export const status: GirafStatus = {
  ready: false,
  error: null,
  frames: 0,
  object: null,
  body: false,
  partState: null,
  points: 0,
  warnings: [],
  adapter: null,
  generation: 'idle',
  progress: 0,
  clipFrames: 0,
  clipFrame: 0,
  clipRoots: [],
  clipStates: [],
  clipShowMs: null,
  generationError: null,
  generationsStarted: 0,
  generationsStopped: 0,
  clipRequest: null,
  inputsChangedSinceClip: false,
  modelBytes: 0,
  modelCachedFiles: 0,
  playing: false,
  autoplays: 0,
  following: false,
  bodyScreenHeight: 0,
  clipHandDistances: [],
  clipStateFractions: [],
  clipHeatSpots: 0,
  chartFrame: null,
  contactView: 'none',
  phases: [],
  upload: null,
  uploadError: null,
  deviceLosses: 0,
  deviceRecoveries: 0,
  placement: [0, 0, 0, 1],
  objectScreen: [],
  firstFrameMs: null,
  backend: '',
  softwareGpu: false,
  progressLog: [],
  longTasks: [],
  generationSpan: null,
  modelInWorker: false,
  warmUp: 'off',
  warmUpMs: null,
  warmUpError: null,
  modelRestarts: 0,
  previewRoot: [],
  previewHeadingDeg: null,
  objectCenter: [],
  cameraMode: 'auto',
  cameraShot: 'overview',
  firstContactFrame: -1,
  partScreenHeight: 0,
  recording: 'idle',
  lastRecording: null,
  lastPngBytes: 0,
  denoisingSteps: [],
  denoisingOf: 0,
  dnoLosses: [],
  shownView: 'final',
};

window.__giraf = status;
