// GIRAF page: loads the wasm renderer, fetches the body and object GLBs, wires the viewer, and
// generates motion from a prompt (model loaded on first use), with a timeline, exports and a
// share link that reproduces the motion.
import { status } from './status';
import { loadModel, type ModelBackend } from './model';
import { ModelClient } from './model_client';
import { canvasPng, encodeFrames, recordCanvas, recordingFormat } from './recording';
import type { ClipReader, GeneratedClip, GirafViewer } from '../pkg/giraf.js';

/** A catalog name, or "upload:<file name>" for an object the person uploaded. */
type ObjectName = string;
/** The catalog's names, from the crate's category table once the wasm has loaded. */
let catalogNames: readonly string[] = [];

/** Resolves in a new task, after the browser has had the chance to handle input and paint. */
function nextTask(): Promise<void> {
  return new Promise((resolve) => {
    const channel = new MessageChannel();
    channel.port1.onmessage = () => resolve();
    channel.port2.postMessage(null);
  });
}

const isCatalog = (name: string | null): boolean => !!name && catalogNames.includes(name);
/** Uploads larger than this are refused before parsing (the catalog objects are < 100 kB). */
// The same limit as the loader's (MAX_OBJECT_GLB_BYTES in src/object/gltf_io.rs), checked before reading.
const MAX_UPLOAD_BYTES = 64 * 1024 * 1024;
const UPLOAD_PREFIX = 'upload:';

function el<T extends HTMLElement>(id: string): T {
  const e = document.getElementById(id);
  if (!e) throw new Error(`missing #${id}`);
  return e as T;
}

const canvas = el<HTMLCanvasElement>('view');
const errorBox = el<HTMLDivElement>('error');
const notice = el<HTMLParagraphElement>('notice');
const statusLine = el<HTMLParagraphElement>('status');
const objectSelect = el<HTMLSelectElement>('object');
const stateSlider = el<HTMLInputElement>('state');
const stateValue = el<HTMLOutputElement>('state-value');
const showPoints = el<HTMLInputElement>('show-points');
const showBody = el<HTMLInputElement>('show-body');
const legendBar = el<HTMLDivElement>('legend-bar');
const legend = el<HTMLElement>('legend');
const legendMax = el<HTMLSpanElement>('legend-max');

/** The viewer's contact view for the page's choice: "none" is the distance view with its
 * points hidden (no heatmap painted). */
const viewerContactView = (v: string): string => (v === 'none' ? 'distance' : v);

/** Sizes a canvas's pixels to its CSS box (device pixels, at most 2 per CSS pixel). */
function fitToCss(c: HTMLCanvasElement): [number, number] {
  const dpr = Math.min(window.devicePixelRatio || 1, 2);
  const w = Math.max(1, Math.round(c.clientWidth * dpr));
  const h = Math.max(1, Math.round(c.clientHeight * dpr));
  if (c.width !== w || c.height !== h) {
    c.width = w;
    c.height = h;
  }
  return [w, h];
}

function fail(message: string): void {
  status.error = message;
  errorBox.textContent = message;
  errorBox.hidden = false;
  statusLine.textContent = 'error';
  console.error(message);
}

function warn(message: string): void {
  status.warnings.push(message);
  console.warn(message);
}

function describe(e: unknown): string {
  if (e instanceof Error) return e.message;
  return String(e);
}

async function fetchBytes(url: string): Promise<Uint8Array> {
  const res = await fetch(url);
  if (!res.ok) throw new Error(`${url}: HTTP ${res.status}`);
  return new Uint8Array(await res.arrayBuffer());
}

function webgpuAvailable(): boolean {
  return 'gpu' in navigator && (navigator as Navigator & { gpu?: unknown }).gpu != null;
}

/** Whether WebGPU is usable here (exposed, and offering an adapter), and whether that adapter is
 * a software one (SwiftShader, llvmpipe: the model is then faster on the wasm CPU path). */
async function webgpuUsable(): Promise<{ ok: boolean; software: boolean; why: string }> {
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
function observeLongTasks(): void {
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

/** The page's wasm, compiled (streaming where the server sends application/wasm). */
async function compileWasm(url: URL): Promise<WebAssembly.Module> {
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

async function main(): Promise<void> {
  observeLongTasks();
  // Without WebGPU the page still works: WebGL2 draws, and the model runs on the CPU inside the
  // wasm (burn's flex device), which is much slower. Say so, with the reason.
  const gpu = await webgpuUsable();
  const renderBackend = gpu.ok ? 'webgpu' : 'webgl';
  // The model's device: WebGPU where usable, unless the person (or `?model=cpu`) picks the CPU,
  // which is exact (the same flex code as native) and on weak or emulated GPUs even faster.
  const backendSelect = el<HTMLSelectElement>('model-backend');
  const asked = new URLSearchParams(location.search).get('model');
  if (asked === 'cpu' || asked === 'webgpu' || asked === 'auto') backendSelect.value = asked;
  if (!gpu.ok) {
    backendSelect.value = 'cpu';
    backendSelect.disabled = true;
  }
  const pickBackend = (): ModelBackend => (backendSelect.value === 'cpu' || (backendSelect.value === 'auto' && gpu.software) ? 'cpu' : 'webgpu');
  let modelBackend: ModelBackend = pickBackend();
  status.softwareGpu = gpu.software;
  status.backend = `${renderBackend}+${modelBackend}`;
  if (!gpu.ok) {
    notice.textContent =
      `No WebGPU: ${gpu.why}. Rendering with WebGL2 and running the model on the CPU in WebAssembly, ` +
      'slower than a GPU: keep DDIM steps low. For the full speed use a recent Chrome/Edge (113+), ' +
      'Safari 26+ or Firefox 141+ on a supported GPU.';
    notice.hidden = false;
    warn(`webgpu-unavailable: ${gpu.why}; falling back to WebGL2 + CPU`);
  }

  let wasm: typeof import('../pkg/giraf.js');
  let wasmModule: WebAssembly.Module;
  if (!WebAssembly.validate(SIMD_PROBE)) {
    fail(
      'wasm-simd-unavailable: this browser\'s WebAssembly has no SIMD, which the page needs. ' +
        'Use Chrome/Edge 91+, Firefox 89+ or Safari 16.4+ (on iOS, 16.4+).',
    );
    return;
  }
  try {
    wasm = await import('../pkg/giraf.js');
    // Compiled here and instantiated twice: by the page and by the model worker, which gets
    // this module instead of fetching and compiling 21 MB again.
    wasmModule = await compileWasm(new URL('../pkg/giraf_bg.wasm', import.meta.url));
    await wasm.default({ module_or_path: wasmModule });
    // The object list is the crate's category table (`object::CATEGORIES`), not a copy of it.
    const categories = JSON.parse(wasm.object_categories()) as { name: string; label: string; held_out: boolean }[];
    catalogNames = categories.map((c) => c.name);
    objectSelect.replaceChildren(...categories.map((c) => new Option(c.held_out ? `${c.label} (unseen)` : c.label, c.name)));
    window.__girafLoadModel = () => loadModel(wasm, '.', undefined, modelBackend);
  } catch (e) {
    fail(`wasm-load-failed: could not load the giraf wasm module (web/pkg/). Build it first (see web/README.md).\n${describe(e)}`);
    return;
  }

  resizeCanvas();
  // Replaced by a fresh one when the GPU device is lost (see `recoverFromDeviceLoss`).
  let viewer: GirafViewer;
  try {
    viewer = await wasm.GirafViewer.new(canvas, renderBackend);
  } catch (e) {
    fail(
      gpu.ok
        ? `webgpu-init-failed: ${describe(e)}`
        : `webgpu-unavailable: ${gpu.why}, and the WebGL2 fallback failed too (${describe(e)}).\n\n` +
            'Use a recent Chrome/Edge (113+), Safari 26+ or Firefox 141+ on a supported GPU, or start Chromium with --enable-unsafe-webgpu.',
    );
    return;
  }
  status.adapter = viewer.adapter_info();
  window.__girafLoseDevice = () => viewer.lose_device_for_test();
  legendBar.style.background = wasm.GirafViewer.legend_gradient_css();

  // ---- rendering on demand (SwiftShader in CI is slow: never spin) ----
  let pending = false;
  // Run in the task of each frame drawn, right after it (the video recording copies it).
  let afterRender: (() => void) | null = null;
  // Whether something changed since the last frame drawn: a frame drawn at once (`renderNow`,
  // the video export's) makes the one already requested for the next animation frame redundant.
  let dirty = false;
  const renderNow = (): void => {
    dirty = false;
    try {
      viewer.render();
      afterRender?.();
      status.frames += 1;
      status.points = viewer.point_count();
      const scale = canvas.clientWidth / Math.max(1, canvas.width);
      status.objectScreen = Array.from(viewer.object_screen_position(), (v) => v * scale);
      status.following = viewer.following();
      status.bodyScreenHeight = viewer.body_screen_height();
      status.partScreenHeight = viewer.part_screen_height();
      status.cameraShot = viewer.closeup_weight() >= 0.5 ? 'closeup' : 'overview';
      status.firstContactFrame = viewer.first_contact_frame();
      const preview = Array.from(viewer.preview_root());
      status.previewRoot = preview.slice(0, 3);
      status.previewHeadingDeg = preview.length === 4 ? preview[3]! : null;
      status.objectCenter = Array.from(viewer.object_center());
      if (!status.ready) {
        status.firstFrameMs = performance.now();
        status.ready = true;
        statusLine.textContent = `ready · ${status.adapter ?? ''}`;
      }
    } catch (e) {
      if (describe(e).startsWith('device-lost')) void recoverFromDeviceLoss(describe(e));
      else fail(`render-failed: ${describe(e)}`);
    }
  };
  const requestRender = (): void => {
    if (status.error) return;
    dirty = true;
    if (pending) return;
    pending = true;
    requestAnimationFrame(() => {
      pending = false;
      if (dirty && !status.error) renderNow();
    });
  };

  // What the viewer shows, kept so that a new viewer can rebuild it after a device loss.
  let bodyBytes: Uint8Array | null = null;
  // Reads the clips the model worker posts (made with the body, while the page loads: parsing
  // it takes longer than a frame).
  let reader: ClipReader | null = null;
  let objectBytes: { bytes: Uint8Array; source: string } | null = null;
  // The model's standing pose (assets/model/start_pose.json): before a clip the body stands in
  // it where the next generation starts, the start distance in front of the object.
  let standingBytes: Uint8Array | null = null;
  const distanceInput = el<HTMLInputElement>('distance');
  const startDistance = (): number => {
    const d = Number(distanceInput.value);
    return Number.isFinite(d) ? Math.min(20, Math.max(0, d)) : 2;
  };
  let recovering = false;
  const recoverFromDeviceLoss = async (why: string): Promise<void> => {
    if (recovering) return;
    recovering = true;
    status.deviceLosses += 1;
    statusLine.textContent = 'the GPU device was lost: restoring the view…';
    warn(why);
    try {
      const fresh = await wasm.GirafViewer.new(canvas, renderBackend);
      const [w, h] = resizeCanvas();
      fresh.resize(w, h);
      if (bodyBytes) fresh.set_body_glb(bodyBytes);
      if (objectBytes) fresh.set_object_glb(objectBytes.bytes, objectBytes.source);
      fresh.set_show_points(showPoints.checked);
      fresh.set_show_body(showBody.checked);
      // Read from the DOM: this can run before the generation controls below are wired.
      fresh.set_contact_view(viewerContactView(el<HTMLSelectElement>('contact-view').value));
      fresh.set_camera_shot(el<HTMLSelectElement>('camera').value);
      if (standingBytes) fresh.set_standing_pose_json(standingBytes);
      fresh.set_start_distance(startDistance());
      const camera = [viewer.camera_yaw(), viewer.camera_pitch(), viewer.camera_distance()] as const;
      const target = Array.from(viewer.camera_target());
      viewer.free();
      viewer = fresh;
      applyPlacement();
      viewer.set_part_state(Number(stateSlider.value));
      const following = viewer.following();
      if (clip) {
        viewer.frame_clip(clip);
        viewer.set_follow(following);
      }
      viewer.set_camera(...camera);
      viewer.set_camera_target(target[0] ?? 0, target[1] ?? 0, target[2] ?? 0);
      if (clip) showFrame(status.clipFrame);
      status.deviceRecoveries += 1;
      statusLine.textContent = `ready · recovered from a lost GPU device · ${status.adapter ?? ''}`;
      recovering = false;
      requestRender();
    } catch (e) {
      fail(`device-lost: the GPU device was lost (${why}) and a new one could not be made: ${describe(e)}.\n\nReload the page to start again.`);
    }
  };

  function resizeCanvas(): [number, number] {
    return fitToCss(canvas);
  }
  new ResizeObserver(() => {
    const [w, h] = resizeCanvas();
    viewer.resize(w, h);
    requestRender();
  }).observe(canvas);

  // ---- body ----
  try {
    bodyBytes = await fetchBytes('assets/body.glb');
    viewer.set_body_glb(bodyBytes);
    status.body = true;
    reader = new wasm.ClipReader(bodyBytes);
  } catch (e) {
    warn(`body not shown: ${describe(e)}`);
  }
  try {
    standingBytes = await fetchBytes('assets/model/start_pose.json');
    viewer.set_standing_pose_json(standingBytes);
  } catch (e) {
    standingBytes = null;
    warn(`the body stands in its rest pose: ${describe(e)}`);
  }
  const applyStartDistance = (): void => {
    try {
      viewer.set_start_distance(startDistance());
    } catch (e) {
      warn(describe(e));
    }
    requestRender();
  };
  applyStartDistance();
  distanceInput.addEventListener('input', applyStartDistance);
  const cameraSelect = el<HTMLSelectElement>('camera');
  cameraSelect.addEventListener('change', () => {
    try {
      viewer.set_camera_shot(cameraSelect.value);
      status.cameraMode = cameraSelect.value;
      viewer.set_follow(true);
    } catch (e) {
      warn(describe(e));
    }
    if (clip) showFrame(status.clipFrame);
    requestRender();
  });

  // ---- object + part slider ----
  const updateStateLabel = (): void => {
    const s = viewer.part_state();
    status.partState = viewer.has_object() ? s : null;
    stateValue.textContent = !viewer.has_object()
      ? '–'
      : viewer.part_is_revolute()
        ? `${((s * 180) / Math.PI).toFixed(0)}°`
        : `${(s * 100).toFixed(1)} cm`;
    legendMax.textContent = `≥ ${(viewer.bps_max_distance() * 100).toFixed(0)} cm`;
  };

  const uploads = new Map<string, { bytes: Uint8Array; file: string }>();
  let loadToken = 0;
  const loadObject = async (name: ObjectName): Promise<void> => {
    const token = ++loadToken;
    statusLine.textContent = `loading ${name}…`;
    const upload = uploads.get(name);
    let bytes: Uint8Array;
    try {
      bytes = upload ? upload.bytes : await fetchBytes(`assets/objects/${name}.glb`);
    } catch (e) {
      warn(`object ${name} not loaded: ${describe(e)}`);
      statusLine.textContent = `object ${name} unavailable`;
      return;
    }
    if (token !== loadToken) return; // a newer pick won
    try {
      const source = upload ? upload.file : `${name}.glb`;
      viewer.set_object_glb(bytes, source);
      objectBytes = { bytes, source };
      status.object = name;
      applyPlacement();
      stateSlider.min = String(viewer.part_state_min());
      stateSlider.max = String(viewer.part_state_max());
      stateSlider.step = String((viewer.part_state_max() - viewer.part_state_min()) / 200 || 0.001);
      stateSlider.value = String(viewer.part_state());
      stateSlider.disabled = false;
      viewer.frame_scene();
      statusLine.textContent = status.ready ? `ready · ${status.adapter ?? ''}` : 'rendering…';
    } catch (e) {
      warn(`object ${name} rejected: ${describe(e)}`);
      statusLine.textContent = `object ${name} rejected`;
    }
    updateStateLabel();
    requestRender();
  };

  objectSelect.addEventListener('change', () => {
    void loadObject(objectSelect.value);
  });

  // ---- upload: a GIRAF-convention object GLB, checked by the same loader generation uses ----
  const objectFile = el<HTMLInputElement>('object-file');
  const uploadMessage = el<HTMLParagraphElement>('upload-message');
  const uploadSays = (message: string, bad: boolean): void => {
    uploadMessage.textContent = message;
    uploadMessage.hidden = false;
    uploadMessage.classList.toggle('bad', bad);
  };
  const uploadObject = async (file: File): Promise<void> => {
    status.upload = null;
    status.uploadError = null;
    const refuse = (problem: string): void => {
      status.uploadError = `${file.name}: ${problem}`;
      uploadSays(`${file.name} was not loaded: ${problem}`, true);
      warn(status.uploadError);
    };
    if (file.size > MAX_UPLOAD_BYTES) return refuse(`${(file.size / 1e6).toFixed(1)} MB is over the ${MAX_UPLOAD_BYTES / 1e6 | 0} MB limit`);
    if (file.size === 0) return refuse('the file is empty');
    let bytes: Uint8Array;
    try {
      bytes = new Uint8Array(await file.arrayBuffer());
    } catch (e) {
      return refuse(`could not be read (${describe(e)})`);
    }
    // The viewer parses and checks it (GLB structure, the convention, a movable part, its BPS);
    // on failure it keeps showing the previous object.
    try {
      viewer.set_object_glb(bytes, file.name);
    } catch (e) {
      return refuse(describe(e));
    }
    const name = `${UPLOAD_PREFIX}${file.name}`;
    uploads.set(name, { bytes, file: file.name });
    if (![...objectSelect.options].some((o) => o.value === name)) {
      objectSelect.add(new Option(`${file.name} (uploaded)`, name));
    }
    objectSelect.value = name;
    await loadObject(name);
    status.upload = name;
    uploadSays(`${file.name} loaded: generation uses it. A share link cannot carry an uploaded object.`, false);
  };
  objectFile.addEventListener('change', () => {
    const file = objectFile.files?.[0];
    objectFile.value = '';
    if (file) void uploadObject(file);
  });
  stateSlider.addEventListener('input', () => {
    try {
      viewer.set_part_state(Number(stateSlider.value));
    } catch (e) {
      warn(describe(e));
    }
    updateStateLabel();
    requestRender();
  });
  showPoints.addEventListener('change', () => {
    viewer.set_show_points(showPoints.checked);
    requestRender();
  });
  showBody.addEventListener('change', () => {
    viewer.set_show_body(showBody.checked);
    requestRender();
  });

  // ---- placement: the x / z / yaw / scale inputs, or dragging the object on the floor ----
  const placementInputs = ['pos-x', 'pos-z', 'yaw', 'scale'].map((id) => el<HTMLInputElement>(id));
  const placementHint = el<HTMLParagraphElement>('placement-hint');
  function applyPlacement(): void {
    const [x, z, yaw, scale] = placementInputs.map((i) => Number(i.value)) as [number, number, number, number];
    try {
      viewer.set_object_placement(x, z, yaw, scale);
      status.placement = [x, z, yaw, scale];
      placementHint.textContent = 'Drag the object on the floor to move it.';
      placementHint.classList.remove('bad');
    } catch (e) {
      placementHint.textContent = `placement not applied: ${describe(e)}`;
      placementHint.classList.add('bad');
    }
    requestRender();
  }
  for (const i of placementInputs) i.addEventListener('input', applyPlacement);

  // Canvas pixels (what the viewer's camera uses) of a pointer event.
  const canvasPixel = (ev: PointerEvent): [number, number] => [
    (ev.offsetX * canvas.width) / Math.max(1, canvas.clientWidth),
    (ev.offsetY * canvas.height) / Math.max(1, canvas.clientHeight),
  ];

  // ---- orbit camera, or drag the object ----
  let last: { x: number; y: number } | null = null;
  let drag: { floor: [number, number]; x: number; z: number } | null = null;
  canvas.addEventListener('pointerdown', (ev) => {
    canvas.setPointerCapture(ev.pointerId);
    last = { x: ev.clientX, y: ev.clientY };
    drag = null;
    if (ev.button === 0 && !ev.shiftKey) {
      const [px, py] = canvasPixel(ev);
      const floor = viewer.floor_point(px, py);
      if (floor.length === 2 && viewer.hits_object(px, py)) {
        drag = { floor: [floor[0]!, floor[1]!], x: Number(placementInputs[0]!.value), z: Number(placementInputs[1]!.value) };
        canvas.classList.add('dragging-object');
      }
    }
  });
  canvas.addEventListener('pointermove', (ev) => {
    if (!last || ev.buttons === 0) return;
    const dpr = Math.min(window.devicePixelRatio || 1, 2);
    const dx = ev.clientX - last.x;
    const dy = ev.clientY - last.y;
    last = { x: ev.clientX, y: ev.clientY };
    if (drag) {
      const [px, py] = canvasPixel(ev);
      const floor = viewer.floor_point(px, py);
      if (floor.length === 2) {
        placementInputs[0]!.value = (drag.x + floor[0]! - drag.floor[0]).toFixed(2);
        placementInputs[1]!.value = (drag.z + floor[1]! - drag.floor[1]).toFixed(2);
        applyPlacement();
      }
      return;
    }
    if (ev.shiftKey || (ev.buttons & 2) !== 0 || (ev.buttons & 4) !== 0) {
      viewer.pan(dx * dpr, dy * dpr);
    } else {
      viewer.orbit(dx, dy);
    }
    requestRender();
  });
  const endDrag = (): void => {
    last = null;
    drag = null;
    canvas.classList.remove('dragging-object');
  };
  canvas.addEventListener('pointerup', endDrag);
  canvas.addEventListener('pointercancel', endDrag);
  canvas.addEventListener('contextmenu', (ev) => ev.preventDefault());
  canvas.addEventListener(
    'wheel',
    (ev) => {
      ev.preventDefault();
      viewer.zoom(Math.exp(ev.deltaY * 0.001));
      requestRender();
    },
    { passive: false },
  );
  // Reframe: the whole scene, and with a clip the camera follows the person and the part again.
  canvas.addEventListener('dblclick', () => {
    viewer.set_follow(true);
    viewer.frame_scene();
    if (clip) showFrame(status.clipFrame);
    requestRender();
  });


  // ---- generation: prompt → clip (model loaded on first use), timeline, export, share ----
  const input = <T extends HTMLElement>(id: string): T => el<T>(id);
  const promptBox = input<HTMLInputElement>('prompt');
  const num = (id: string): HTMLInputElement => input<HTMLInputElement>(id);
  const generateButton = input<HTMLButtonElement>('generate');
  const progressBar = input<HTMLProgressElement>('progress');
  const progressLabel = input<HTMLParagraphElement>('progress-label');
  const timeline = input<HTMLInputElement>('timeline');
  const playButton = input<HTMLButtonElement>('play');
  const frameLabel = input<HTMLParagraphElement>('frame-label');
  const exportGlb = input<HTMLButtonElement>('export-glb');
  const exportBvh = input<HTMLButtonElement>('export-bvh');
  const copyLink = input<HTMLButtonElement>('copy-link');
  const recordVideo = input<HTMLButtonElement>('record-video');
  const savePng = input<HTMLButtonElement>('save-png');
  savePng.disabled = false;
  const dnoBox = input<HTMLInputElement>('dno');
  // The model runs in a worker (model_client.ts); the page reads its clips back (ClipReader).
  let models: ModelClient | null = null;
  /** The worker, made on first use; after a trap in its wasm it is replaced by a fresh one,
   * whose model loads again (from the cache) on the next Generate. */
  const modelClient = (): ModelClient => {
    if (models) return models;
    const client = new ModelClient(wasmModule);
    client.onRestart = (why) => {
      status.modelRestarts = client.restarts;
      modelLoaded = null;
      warn(`model-restarted: the model's wasm trapped (${why}); a fresh worker replaced it`);
    };
    status.modelInWorker = true;
    models = client;
    return client;
  };
  window.__girafTrapModel = () => modelClient().trapForTest();
  let modelLoaded: ModelBackend | null = null;
  let clip: GeneratedClip | null = null;
  const contactView = input<HTMLSelectElement>('contact-view');
  const legendText = input<HTMLElement>('legend-text');
  const phaseStrip = input<HTMLDivElement>('phase-strip');
  // One sentence per view: what its colours mean (shown beside the legend bar, under the view).
  const LEGENDS: Record<string, string> = {
    distance: 'Each dot is a basis point of the dynamic BPS, fixed to the moving part, coloured by its distance to the part\'s surface (o_d).',
    contacts: 'Lit (orange) basis points are this frame\'s contact labels, the part points within 2 cm of a wrist or fingertip: what the model learns to predict.',
    hands: 'Each basis point coloured by its distance to the nearest hand effector (the per-frame BPS feature); white dots join each effector to its nearest point.',
    surface: 'The part painted by how close this frame\'s hands are: yellow-white where a wrist or fingertip touches, red within a few cm, dark blue beyond 15 cm.',
    clip: 'The whole clip at once: every spot of the part a wrist or fingertip came within 3 cm of, brighter the longer the hands stayed.',
  };
  // sRGB stops of the surface heatmap's ramp (shaders/static_mesh.wgsl: heat_color).
  const SURFACE_GRADIENT = 'linear-gradient(to right, rgb(255, 238, 160) 0%, rgb(239, 79, 39) 29%, rgb(52, 63, 124) 100%)';
  // The basis points are a teaching view: picking one of their views shows them, the heatmaps
  // and "none" hide them (the checkbox still toggles them by hand).
  const POINT_VIEWS = new Set(['distance', 'contacts', 'hands']);
  contactView.addEventListener('change', () => {
    const v = contactView.value;
    try {
      viewer.set_contact_view(viewerContactView(v));
      showPoints.checked = POINT_VIEWS.has(v);
      viewer.set_show_points(showPoints.checked);
      status.contactView = v;
    } catch (e) {
      warn(describe(e));
    }
    legend.hidden = v === 'none';
    legendText.textContent = LEGENDS[v] ?? '';
    const heat = v === 'surface' || v === 'clip';
    legendMax.textContent = v === 'hands' ? '≥ 50 cm' : v === 'surface' ? '≥ 15 cm' : v === 'clip' ? 'not touched' : `≥ ${(viewer.bps_max_distance() * 100).toFixed(0)} cm`;
    legendBar.style.background = heat ? SURFACE_GRADIENT : wasm.GirafViewer.legend_gradient_css();
    requestRender();
  });
  // The locomotion mask along the clip, as a strip under the timeline.
  // One gradient stop per run of frames in the same phase: a stop per frame (hundreds) made
  // the browser's style pass take ~0.3 s.
  const paintPhases = (c: GeneratedClip): void => {
    const n = c.frames();
    const phases = Array.from(c.locomotion_mask(), (m) => (m ? 'locomotion' : 'interaction'));
    const stops: string[] = [];
    for (let a = 0; a < n; ) {
      let b = a + 1;
      while (b < n && phases[b] === phases[a]) b++;
      const colour = phases[a] === 'locomotion' ? '#5b8def' : '#f08a3c';
      stops.push(`${colour} ${((a / n) * 100).toFixed(2)}% ${((b / n) * 100).toFixed(2)}%`);
      a = b;
    }
    phaseStrip.style.background = `linear-gradient(to right, ${stops.join(', ')})`;
    status.phases = phases;
  };

  // One generation, exactly as the crate's `generate::Request` reads it (serde, unknown fields
  // refused): the page, the share link and the motion JSON all carry this.
  interface Request {
    prompt: string; object: ObjectName; placement: { x: number; z: number; yaw_deg: number }; scale: number;
    state: number; distance: number; seed: number; steps: number; windows: number; guidance: number;
    dno?: Record<string, never>;
  }
  const readRequest = (): Request => {
    const r: Request = {
      prompt: promptBox.value.trim(),
      object: objectSelect.value as ObjectName,
      placement: { x: Number(num('pos-x').value), z: Number(num('pos-z').value), yaw_deg: Number(num('yaw').value) },
      scale: Number(num('scale').value), state: Number(stateSlider.value), distance: Number(num('distance').value), seed: Math.max(0, Math.floor(Number(num('seed').value))),
      steps: Math.floor(Number(num('steps').value)), windows: Math.floor(Number(num('windows').value)),
      guidance: Number(num('guidance').value),
    };
    if (dnoBox.checked) r.dno = {};
    return r;
  };
  // The share link: the request, serialised by the crate (`Request::share_fragment`).
  const toHash = (r: Request): string => '#' + wasm.share_fragment(JSON.stringify(r));
  type Shared = Partial<Request>;
  const fromHash = (): Shared | null => {
    if (location.hash.length < 2) return null;
    try {
      const r = JSON.parse(wasm.request_from_share_fragment(location.hash)) as Shared;
      // An uploaded object cannot travel in a link: the page's default object stands in.
      if (!isCatalog(r.object ?? null)) delete r.object;
      return r;
    } catch (e) {
      warn(`share link not used: ${describe(e)}`);
      return null;
    }
  };

  // ---- charts under the timeline: the part's state and each hand's distance to the part ----
  const charts = input<HTMLCanvasElement>('charts');
  const chartKey = input<HTMLParagraphElement>('chart-key');
  /** Hand distances above this (m) are drawn at the top of their band. */
  const CHART_HAND_MAX_M = 0.4;
  /** The acceptance check's contact distance (eval::success::CONTACT_M). */
  const CHART_TOUCH_M = 0.02;
  let chartData: { states: number[]; hands: number[] } | null = null;
  const drawCharts = (frame: number): void => {
    if (!chartData || charts.hidden) return;
    const dpr = Math.min(window.devicePixelRatio || 1, 2);
    const [w, h] = fitToCss(charts);
    const g = charts.getContext('2d');
    if (!g) return;
    const { states, hands } = chartData;
    const n = states.length;
    const x = (i: number): number => (n > 1 ? (i / (n - 1)) * (w - 1) : 0);
    // Top band: the part's state (0 at its bottom, fully open at its top); bottom band: the
    // hands' distance (0 = touching at its bottom).
    const gap = 4 * dpr;
    const top = { y0: 0, h: Math.round(h * 0.42) };
    const bottom = { y0: top.h + gap, h: h - top.h - gap };
    g.clearRect(0, 0, w, h);
    g.fillStyle = '#f0f2f6';
    g.fillRect(0, top.y0, w, top.h);
    g.fillRect(0, bottom.y0, w, bottom.h);
    const line = (colour: string, value: (i: number) => number, band: { y0: number; h: number }): void => {
      g.strokeStyle = colour;
      g.lineWidth = 1.5 * dpr;
      g.beginPath();
      for (let i = 0; i < n; i++) {
        const y = band.y0 + band.h - Math.min(1, Math.max(0, value(i))) * (band.h - 2 * dpr) - dpr;
        if (i === 0) g.moveTo(x(i), y);
        else g.lineTo(x(i), y);
      }
      g.stroke();
    };
    const touchY = bottom.y0 + bottom.h - (CHART_TOUCH_M / CHART_HAND_MAX_M) * (bottom.h - 2 * dpr) - dpr;
    g.strokeStyle = '#9aa1ad';
    g.setLineDash([3 * dpr, 3 * dpr]);
    g.lineWidth = dpr;
    g.beginPath();
    g.moveTo(0, touchY);
    g.lineTo(w, touchY);
    g.stroke();
    g.setLineDash([]);
    line('#3566c8', (i) => states[i] ?? 0, top);
    if (hands.length === 2 * n) {
      line('#2a9d55', (i) => (hands[2 * i] ?? 0) / CHART_HAND_MAX_M, bottom);
      line('#e0702a', (i) => (hands[2 * i + 1] ?? 0) / CHART_HAND_MAX_M, bottom);
    }
    g.strokeStyle = '#1d2330';
    g.lineWidth = 1.5 * dpr;
    g.beginPath();
    g.moveTo(x(frame), 0);
    g.lineTo(x(frame), h);
    g.stroke();
    status.chartFrame = frame;
  };
  new ResizeObserver(() => drawCharts(status.clipFrame)).observe(charts);

  const showFrame = (i: number): void => {
    if (!clip) return;
    const frame = Math.max(0, Math.min(clip.frames() - 1, i));
    try {
      viewer.show_clip_frame(clip, frame);
    } catch (e) {
      warn(`frame ${frame}: ${describe(e)}`);
    }
    status.clipFrame = frame;
    timeline.value = String(frame);
    const part = viewer.part_is_revolute() ? `${((clip.object_state(frame) * 180) / Math.PI).toFixed(0)}°` : `${(clip.object_state(frame) * 100).toFixed(1)} cm`;
    frameLabel.textContent = `frame ${frame + 1} / ${clip.frames()} · ${(frame / clip.fps()).toFixed(2)} s · ${clip.phase(frame)} · part ${part}`;
    drawCharts(frame);
    requestRender();
  };

  // Playback at the clip's own rate (frames skipped when rendering is slower); it stops on the
  // last frame, with the part where the person left it.
  let playStart = 0;
  let playFrom = 0;
  const setPlaying = (on: boolean): void => {
    status.playing = on && !!clip;
    playButton.textContent = status.playing ? '❚❚' : '▶';
    playButton.setAttribute('aria-label', status.playing ? 'pause' : 'play');
    if (!status.playing || !clip) return;
    playFrom = status.clipFrame >= clip.frames() - 1 ? 0 : status.clipFrame;
    playStart = performance.now();
    requestAnimationFrame(tick);
  };
  const tick = (now: number): void => {
    if (!status.playing || !clip) return;
    const f = playFrom + Math.floor(((now - playStart) / 1000) * clip.fps());
    if (f >= clip.frames()) {
      showFrame(clip.frames() - 1);
      setPlaying(false);
      return;
    }
    if (f !== status.clipFrame) showFrame(f);
    requestAnimationFrame(tick);
  };
  // Scrubbing takes over from playback.
  timeline.addEventListener('input', () => {
    setPlaying(false);
    showFrame(Number(timeline.value));
  });
  playButton.addEventListener('click', () => setPlaying(!status.playing));

  const download = (data: BlobPart, name: string, type: string): void => {
    const url = URL.createObjectURL(new Blob([data], { type }));
    const a = document.createElement('a');
    a.href = url;
    a.download = name;
    a.click();
    setTimeout(() => URL.revokeObjectURL(url), 10_000);
  };
  exportGlb.addEventListener('click', () => {
    if (clip) download(clip.to_glb().buffer as ArrayBuffer, 'giraf-motion.glb', 'model/gltf-binary');
  });
  exportBvh.addEventListener('click', () => {
    if (clip) download(clip.to_bvh(), 'giraf-motion.bvh', 'text/plain');
  });
  copyLink.addEventListener('click', () => {
    void navigator.clipboard?.writeText(location.href).catch(() => warn('clipboard unavailable'));
  });
  // The video: every frame of the clip drawn and encoded in turn (WebCodecs), or, where the
  // browser has no VP8 encoder, the clip played once and recorded as the view draws it.
  const canRecord = (): boolean => !!recordingFormat() || typeof VideoEncoder !== 'undefined';
  if (!canRecord()) recordVideo.title = 'this browser cannot record video (no MediaRecorder or WebCodecs)';
  const record = async (shown: GeneratedClip): Promise<void> => {
    const frames = shown.frames();
    const lengthMs = (frames / shown.fps()) * 1000;
    setPlaying(false);
    const drawFrame = (f: number): void => {
      showFrame(f);
      renderNow();
    };
    const exact = await encodeFrames(canvas, frames, shown.fps(), drawFrame, (done, of) => {
      recordVideo.textContent = `Recording… ${Math.round((100 * done) / of)} %`;
    });
    const start = (): void => {
      showFrame(0);
      setPlaying(true);
    };
    const r = exact ?? (await recordCanvas(canvas, lengthMs, shown.fps(), { start, stop: () => setPlaying(false), onRendered: (copy) => (afterRender = copy) }));
    status.lastRecording = { bytes: r.blob.size, mimeType: r.blob.type, durationMs: r.durationMs, clipMs: lengthMs, frames: r.frames, frameExact: !!exact };
    window.__girafLastRecording = r.blob;
    download(r.blob, `giraf-motion.${r.format.extension}`, r.blob.type);
  };
  recordVideo.addEventListener('click', () => {
    if (!clip || status.recording === 'recording') return;
    status.recording = 'recording';
    recordVideo.disabled = true;
    recordVideo.textContent = 'Recording…';
    record(clip)
      .then(() => {
        status.recording = 'done';
      })
      .catch((e) => {
        status.recording = 'failed';
        warn(`video recording failed: ${describe(e)}`);
      })
      .finally(() => {
        recordVideo.disabled = !clip || !canRecord();
        recordVideo.textContent = 'Record video';
      });
  });
  savePng.addEventListener('click', () => {
    canvasPng(canvas, renderNow)
      .then((png) => {
        status.lastPngBytes = png.size;
        window.__girafLastPng = png;
        download(png, 'giraf-frame.png', 'image/png');
      })
      .catch((e) => warn(`saving the image failed: ${describe(e)}`));
  });

  const setProgress = (value: number, label: string): void => {
    status.progress = value;
    progressBar.value = value;
    progressLabel.textContent = label;
  };

  // One generation runs at a time. Generate pressed while one runs stops it after the step in
  // flight and starts again with the inputs as they are then (the newest press wins); Stop ends
  // it. The model runs in a worker (worker.ts): a stop is a message that its progress callback
  // answers `false` to after the step in flight (src/web/model.rs: `stop_if_asked`), so no
  // further step runs.
  const stopButton = input<HTMLButtonElement>('stop');
  let generating = false;
  let stopRequested = false;
  let rerun = false;
  // The worker's id of the generation in flight (to stop it).
  let runningId: number | null = null;
  const stopRunning = (): void => {
    stopRequested = true;
    if (runningId !== null) models?.stop(runningId);
  };

  const generate = async (): Promise<void> => {
    if (generating) {
      stopRunning();
      rerun = true;
      setProgress(status.progress, 'stopping, then starting again with the new inputs…');
      return;
    }
    const r = readRequest();
    status.generationError = null;
    if (!r.prompt) {
      status.generation = 'failed';
      status.generationError = 'the prompt is empty';
      setProgress(0, 'type a prompt first');
      return;
    }
    generating = true;
    stopRequested = false;
    rerun = false;
    const pressed = performance.now();
    status.generationSpan = null;
    // The worker's first report comes a task later: until then the status must not still say
    // the previous clip's "done" (a waiter would take it for this generation's end).
    status.generation = 'starting';
    status.generationsStarted += 1;
    stopButton.disabled = false;
    try {
      if (r.object !== status.object) await loadObject(r.object);
      viewer.set_object_placement(r.placement.x, r.placement.z, r.placement.yaw_deg, r.scale);
      viewer.set_part_state(r.state);
      const models = modelClient();
      if (!reader) throw new Error('the body (assets/body.glb) did not load: nothing to generate with');
      if (modelLoaded !== modelBackend) {
        status.generation = 'loading-model';
        setProgress(0, status.warmUp === 'running' ? 'preparing the GPU kernels, then loading the model…' : 'loading the model and the text encoder…');
      }
      models.onLoadProgress = (p) => {
        status.modelBytes = p.loaded;
        status.modelCachedFiles = p.cached;
        setProgress(p.total ? p.loaded / p.total : 0, `loading the model: ${(p.loaded / 1e6).toFixed(1)} of ${(p.total / 1e6).toFixed(1)} MB${p.cached ? ` (${p.cached} of ${p.files} files from the cache)` : ''}`);
      };
      status.progressLog = [];
      const upload = uploads.get(r.object) ?? null;
      if (upload) reader.add_object_glb(upload.bytes, upload.file);
      const t0 = performance.now();
      const backend = modelBackend;
      // The model files sit beside the page, whatever folder the worker's script is in.
      const base = new URL('.', location.href).href.replace(/\/$/, '');
      const job = await models.generate(JSON.stringify(r), backend, base, upload, (p) => {
        if (stopRequested) return;
        const phase = String(p.phase);
        const step = Number(p.step ?? p.iteration ?? 0);
        const of = Number(p.of ?? 1);
        modelLoaded = backend;
        status.generation = phase;
        status.progressLog.push({ phase, step, t: performance.now(), gpuSubmits: Number(p.gpu_submits ?? 0), gpuMaps: Number(p.gpu_maps ?? 0) });
        if (phase === 'text') setProgress(0, 'encoding the prompt…');
        else if (phase === 'sampling') setProgress(step / of, `sampling: step ${step} of ${of}`);
        else if (phase === 'dno') setProgress((step + 1) / of, `DNO: iteration ${step + 1} of ${of}, loss ${Number(p.total ?? 0).toFixed(5)}`);
      });
      runningId = job.id;
      if (stopRequested) models.stop(job.id);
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
      // Showing a clip is three pieces of ~20 ms each on a slow machine (decode, the arrays, the
      // first frame): the event loop runs between them, so no one task holds the page ≥ 50 ms.
      await nextTask();
      lapStart = performance.now();
      setPlaying(false);
      clip?.free();
      clip = next;
      // The clip is shown in the scene it was made for, whatever was picked meanwhile.
      if (r.object !== status.object) await loadObject(r.object);
      lap('object');
      viewer.set_object_placement(r.placement.x, r.placement.z, r.placement.yaw_deg, r.scale);
      status.clipRequest = JSON.stringify(r);
      status.inputsChangedSinceClip = JSON.stringify(readRequest()) !== status.clipRequest;
      // An uploaded object cannot travel in a link: the hash then names no object.
      history.replaceState(null, '', toHash(r));
      status.clipFrames = clip.frames();
      status.clipRoots = Array.from(clip.root_translations());
      // One call per array: a call into the wasm costs ~0.5 ms here, a per-frame loop 0.1 s.
      status.clipStates = Array.from(clip.object_states());
      status.clipHandDistances = Array.from(clip.hand_distances());
      status.clipStateFractions = Array.from(clip.state_fractions());
      status.clipHeatSpots = clip.heat_spots();
      lap('arrays');
      chartData = { states: status.clipStateFractions, hands: status.clipHandDistances };
      charts.hidden = chartKey.hidden = status.clipStateFractions.length === 0;
      timeline.max = String(clip.frames() - 1);
      timeline.disabled = false;
      playButton.disabled = exportGlb.disabled = exportBvh.disabled = copyLink.disabled = false;
      recordVideo.disabled = !canRecord();
      paintPhases(clip);
      lap('ui');
      viewer.frame_clip(clip);
      lap('frame_clip');
      await nextTask();
      lapStart = performance.now();
      const changed = status.inputsChangedSinceClip ? ' · the inputs changed while it was generating: Generate again to use them' : '';
      setProgress(1, `done: ${clip.frames()} frames (${(clip.frames() / clip.fps()).toFixed(1)} s) in ${((performance.now() - t0) / 1000).toFixed(1)} s${changed}`);
      status.generation = 'done';
      showFrame(0);
      lap('first_frame');
      status.clipShowMs = showMs;
      status.generationSpan = [pressed, performance.now()];
      // The clip plays as soon as it is ready, framed on the person and the part.
      status.autoplays += 1;
      setPlaying(true);
    } catch (e) {
      if (describe(e) === 'stopped') {
        status.generation = 'stopped';
        status.generationsStopped += 1;
        setProgress(0, rerun ? 'stopped: starting again with the new inputs…' : `stopped${clip ? ': the previous clip is kept' : ''}`);
      } else {
        status.generation = 'failed';
        status.generationError = describe(e);
        setProgress(0, `failed: ${describe(e)}`);
        warn(`generation failed: ${describe(e)}`);
        // A lost model device cannot be reused: the next Generate loads the model again (its
        // files come from the cache).
        if (/device (was )?lost|DeviceLost|Lost/i.test(describe(e))) modelLoaded = null;
      }
    } finally {
      generating = false;
      stopButton.disabled = true;
      runningId = null;
      if (rerun) {
        rerun = false;
        void generate();
      }
    }
  };
  generateButton.addEventListener('click', () => void generate());
  stopButton.addEventListener('click', () => {
    if (!generating) return;
    stopRunning();
    rerun = false;
    stopButton.disabled = true;
    setProgress(status.progress, 'stopping after this step…');
  });
  backendSelect.addEventListener('change', () => {
    modelBackend = pickBackend();
    status.backend = `${renderBackend}+${modelBackend}`;
    // Loaded again on the next Generate, on the new device (its files come from the cache).
    // The worker runs its messages in order: a running generation keeps the old model until
    // it ends, then the drop frees it.
    models?.drop();
    modelLoaded = null;
  });

  const shared = fromHash();
  const initial = (shared?.object ?? new URLSearchParams(location.search).get('object') ?? 'microwave') as ObjectName;
  objectSelect.value = isCatalog(initial) ? initial : 'microwave';
  await loadObject(objectSelect.value as ObjectName);
  if (!status.object) {
    // Still render the body/ground so the page is usable.
    viewer.frame_scene();
  }
  updateStateLabel();
  requestRender();
  if (shared) {
    // A share link: fill every input from it and generate the same motion.
    const set = (id: string, v: number | undefined): void => {
      if (v !== undefined) num(id).value = String(v);
    };
    if (shared.prompt) promptBox.value = shared.prompt;
    set('pos-x', shared.placement?.x); set('pos-z', shared.placement?.z); set('yaw', shared.placement?.yaw_deg); set('scale', shared.scale);
    set('distance', shared.distance); applyStartDistance(); set('seed', shared.seed); set('steps', shared.steps); set('windows', shared.windows); set('guidance', shared.guidance);
    if (shared.state !== undefined) stateSlider.value = String(shared.state);
    dnoBox.checked = !!shared.dno;
    void generate();
  } else if (modelBackend === 'webgpu' && new URLSearchParams(location.search).get('warmup') !== '0') {
    // The first Generate on a GPU would otherwise spend its first seconds compiling shaders and
    // tuning kernels. The worker does that now, with a one-step generation on an untrained
    // MiniLM (its 24 MB of weights stay unfetched until Generate), while the person types.
    const models = modelClient();
    status.warmUp = 'running';
    models.onWarmedUp = (ms, error) => {
      status.warmUp = error ? 'failed' : 'done';
      status.warmUpMs = ms;
      status.warmUpError = error;
      if (error) warn(`warm-up failed (the first Generate compiles the GPU kernels itself): ${error}`);
    };
    const base = new URL('.', location.href).href.replace(/\/$/, '');
    const warm = { ...readRequest(), prompt: 'a person opens the door', steps: 1, windows: 1, dno: undefined };
    void models.warmUp(JSON.stringify(warm), base);
  }
}

main().catch((e: unknown) => fail(`unexpected: ${describe(e)}`));
