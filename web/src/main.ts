// GIRAF viewer page: loads the wasm renderer, fetches the body and object GLBs, wires the UI.
import { status } from './status';
import { loadModel } from './model';
import type { GirafViewer } from '../pkg/giraf.js';

const OBJECTS = ['drawer', 'microwave', 'refrigerator', 'washing_machine', 'closet'] as const;
type ObjectName = (typeof OBJECTS)[number];

function el<T extends HTMLElement>(id: string): T {
  const e = document.getElementById(id);
  if (!e) throw new Error(`missing #${id}`);
  return e as T;
}

const canvas = el<HTMLCanvasElement>('view');
const errorBox = el<HTMLDivElement>('error');
const statusLine = el<HTMLParagraphElement>('status');
const objectSelect = el<HTMLSelectElement>('object');
const stateSlider = el<HTMLInputElement>('state');
const stateValue = el<HTMLOutputElement>('state-value');
const showPoints = el<HTMLInputElement>('show-points');
const showBody = el<HTMLInputElement>('show-body');
const legendBar = el<HTMLDivElement>('legend-bar');
const legendMax = el<HTMLSpanElement>('legend-max');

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

async function main(): Promise<void> {
  if (!webgpuAvailable()) {
    fail(
      'webgpu-unavailable: this browser does not expose WebGPU (navigator.gpu is missing).\n\n' +
        'Use a recent Chrome/Edge (113+), Safari 26+ or Firefox 141+ on a supported GPU, or ' +
        'start Chromium with --enable-unsafe-webgpu.',
    );
    return;
  }

  const gpu = (navigator as Navigator & { gpu?: { requestAdapter(): Promise<unknown> } }).gpu;
  if (gpu && (await gpu.requestAdapter().catch(() => null)) == null) {
    fail(
      'webgpu-unavailable: this browser exposes WebGPU but offers no GPU adapter ' +
        '(the GPU may be blocklisted or WebGPU disabled: see chrome://gpu).\n\n' +
        'Try another browser, update the GPU driver, or start Chromium with --enable-unsafe-webgpu.',
    );
    return;
  }

  let wasm: typeof import('../pkg/giraf.js');
  try {
    wasm = await import('../pkg/giraf.js');
    await wasm.default();
    window.__girafLoadModel = () => loadModel(wasm);
  } catch (e) {
    fail(`wasm-load-failed: could not load the giraf wasm module (web/pkg/). Build it first (see web/README.md).\n${describe(e)}`);
    return;
  }

  resizeCanvas();
  let viewer: GirafViewer;
  try {
    viewer = await wasm.GirafViewer.new(canvas);
  } catch (e) {
    fail(`webgpu-init-failed: ${describe(e)}`);
    return;
  }
  status.adapter = viewer.adapter_info();
  legendBar.style.background = wasm.GirafViewer.legend_gradient_css();

  // ---- rendering on demand (SwiftShader in CI is slow: never spin) ----
  let pending = false;
  const requestRender = (): void => {
    if (pending || status.error) return;
    pending = true;
    requestAnimationFrame(() => {
      pending = false;
      try {
        viewer.render();
        status.frames += 1;
        status.points = viewer.point_count();
        if (!status.ready) {
          status.ready = true;
          statusLine.textContent = `ready · ${status.adapter ?? ''}`;
        }
      } catch (e) {
        fail(`render-failed: ${describe(e)}`);
      }
    });
  };

  function resizeCanvas(): [number, number] {
    const dpr = Math.min(window.devicePixelRatio || 1, 2);
    const w = Math.max(1, Math.round(canvas.clientWidth * dpr));
    const h = Math.max(1, Math.round(canvas.clientHeight * dpr));
    if (canvas.width !== w || canvas.height !== h) {
      canvas.width = w;
      canvas.height = h;
    }
    return [w, h];
  }
  new ResizeObserver(() => {
    const [w, h] = resizeCanvas();
    viewer.resize(w, h);
    requestRender();
  }).observe(canvas);

  // ---- body ----
  try {
    viewer.set_body_glb(await fetchBytes('assets/body.glb'));
    status.body = true;
  } catch (e) {
    warn(`body not shown: ${describe(e)}`);
  }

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

  let loadToken = 0;
  const loadObject = async (name: ObjectName): Promise<void> => {
    const token = ++loadToken;
    statusLine.textContent = `loading ${name}…`;
    let bytes: Uint8Array;
    try {
      bytes = await fetchBytes(`assets/objects/${name}.glb`);
    } catch (e) {
      warn(`object ${name} not loaded: ${describe(e)}`);
      statusLine.textContent = `object ${name} unavailable`;
      return;
    }
    if (token !== loadToken) return; // a newer pick won
    try {
      viewer.set_object_glb(bytes, `${name}.glb`);
      status.object = name;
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
    void loadObject(objectSelect.value as ObjectName);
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

  // ---- orbit camera ----
  let last: { x: number; y: number } | null = null;
  canvas.addEventListener('pointerdown', (ev) => {
    canvas.setPointerCapture(ev.pointerId);
    last = { x: ev.clientX, y: ev.clientY };
  });
  canvas.addEventListener('pointermove', (ev) => {
    if (!last || ev.buttons === 0) return;
    const dpr = Math.min(window.devicePixelRatio || 1, 2);
    const dx = ev.clientX - last.x;
    const dy = ev.clientY - last.y;
    last = { x: ev.clientX, y: ev.clientY };
    if (ev.shiftKey || (ev.buttons & 2) !== 0 || (ev.buttons & 4) !== 0) {
      viewer.pan(dx * dpr, dy * dpr);
    } else {
      viewer.orbit(dx, dy);
    }
    requestRender();
  });
  const endDrag = (): void => {
    last = null;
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
  canvas.addEventListener('dblclick', () => {
    viewer.frame_scene();
    requestRender();
  });

  const initial = (new URLSearchParams(location.search).get('object') ?? 'microwave') as ObjectName;
  objectSelect.value = OBJECTS.includes(initial) ? initial : 'microwave';
  await loadObject(objectSelect.value as ObjectName);
  if (!status.object) {
    // Still render the body/ground so the page is usable.
    viewer.frame_scene();
  }
  updateStateLabel();
  requestRender();
}

main().catch((e: unknown) => fail(`unexpected: ${describe(e)}`));
