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
  /** Generation: "idle", "loading-model", "text", "sampling", "dno", "done" or "failed". */
  generation: string;
  /** Progress of the current generation, 0..1. */
  progress: number;
  /** The last generated clip: 30 fps frames, and the frame shown. */
  clipFrames: number;
  clipFrame: number;
  /** Root positions of the last clip (3 per frame), for the share-link test. */
  clipRoots: number[];
  /** The last generation's error message, if it failed. */
  generationError: string | null;
  /** Model bytes loaded, and how many of its files came from the Cache API. */
  modelBytes: number;
  modelCachedFiles: number;
  /** The basis-point view ("distance", "contacts", "hands") and the clip's phase per frame. */
  contactView: string;
  phases: string[];
}

declare global {
  interface Window {
    __giraf: GirafStatus;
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
  generationError: null,
  modelBytes: 0,
  modelCachedFiles: 0,
  contactView: 'distance',
  phases: [],
};

window.__giraf = status;
