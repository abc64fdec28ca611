// GIRAF page: boots the wasm renderer, fetches the body and object GLBs, and wires the parts of
// the page — the viewer (viewer_host.ts), the scene's inputs (scene_controls.ts, pointer.ts),
// the contact views (contact_views.ts), the clip player (player.ts), its teaching views (teaching.ts) and the generation
// controller (generation.ts), whose model runs in a worker — then follows a share link, if the
// page was opened with one, or warms the GPU up for the first Generate.
import { status } from './status';
import { loadModel, type ModelBackend } from './model';
import { describe, el, fail, fetchBytes, warn } from './page';
import { compileWasm, observeLongTasks, wasmSimdAvailable, webgpuUsable } from './platform';
import { ViewerHost } from './viewer_host';
import { SceneControls } from './scene_controls';
import { wirePointer } from './pointer';
import { wireContactView } from './contact_views';
import { Player } from './player';
import { GenerationController } from './generation';
import { TeachingControls } from './teaching';
import { fillInputs, fromHash, useCodec, type ObjectName } from './share';
import type { ClipReader } from '../pkg/giraf.js';

type Wasm = typeof import('../pkg/giraf.js');

/** The wasm module, loaded and compiled once (the model worker gets the compiled module instead
 * of fetching and compiling 21 MB again), and the catalog's object names (the crate's category
 * table, `object::CATEGORIES`, not a copy of it). */
async function loadWasm(): Promise<{ wasm: Wasm; module: WebAssembly.Module; catalog: string[] }> {
  const wasm = await import('../pkg/giraf.js');
  const module = await compileWasm(new URL('../pkg/giraf_bg.wasm', import.meta.url));
  await wasm.default({ module_or_path: module });
  const categories = JSON.parse(wasm.object_categories()) as { name: string; label: string; held_out: boolean }[];
  el<HTMLSelectElement>('object').replaceChildren(...categories.map((c) => new Option(c.held_out ? `${c.label} (unseen)` : c.label, c.name)));
  return { wasm, module, catalog: categories.map((c) => c.name) };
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
    const notice = el<HTMLParagraphElement>('notice');
    notice.textContent =
      `No WebGPU: ${gpu.why}. Rendering with WebGL2 and running the model on the CPU in WebAssembly, ` +
      'slower than a GPU: keep DDIM steps low. For the full speed use a recent Chrome/Edge (113+), ' +
      'Safari 26+ or Firefox 141+ on a supported GPU.';
    notice.hidden = false;
    warn(`webgpu-unavailable: ${gpu.why}; falling back to WebGL2 + CPU`);
  }

  if (!wasmSimdAvailable()) {
    fail(
      'wasm-simd-unavailable: this browser\'s WebAssembly has no SIMD, which the page needs. ' +
        'Use Chrome/Edge 91+, Firefox 89+ or Safari 16.4+ (on iOS, 16.4+).',
    );
    return;
  }
  let loaded: Awaited<ReturnType<typeof loadWasm>>;
  try {
    loaded = await loadWasm();
  } catch (e) {
    fail(`wasm-load-failed: could not load the giraf wasm module (web/pkg/). Build it first (see web/README.md).\n${describe(e)}`);
    return;
  }
  const { wasm, module: wasmModule, catalog } = loaded;
  useCodec(wasm);
  window.__girafLoadModel = () => loadModel(wasm, '.', undefined, modelBackend);

  let host: ViewerHost;
  try {
    host = await ViewerHost.create(wasm, el<HTMLCanvasElement>('view'), renderBackend);
  } catch (e) {
    fail(
      gpu.ok
        ? `webgpu-init-failed: ${describe(e)}`
        : `webgpu-unavailable: ${gpu.why}, and the WebGL2 fallback failed too (${describe(e)}).\n\n` +
            'Use a recent Chrome/Edge (113+), Safari 26+ or Firefox 141+ on a supported GPU, or start Chromium with --enable-unsafe-webgpu.',
    );
    return;
  }
  status.adapter = host.viewer.adapter_info();
  window.__girafLoseDevice = () => host.viewer.lose_device_for_test();
  window.__girafCamera = () => [host.viewer.camera_yaw(), host.viewer.camera_pitch(), host.viewer.camera_distance()];

  // ---- the body, and the model's standing pose (assets/model/start_pose.json): before a clip
  // the body stands in it where the next generation starts, the start distance in front of the
  // object. The reader parses the clips the worker posts (made now: parsing the body takes
  // longer than a frame). ----
  let reader: ClipReader | null = null;
  try {
    const bodyBytes = await fetchBytes('assets/body.glb');
    host.viewer.set_body_glb(bodyBytes);
    host.onRestore((fresh) => fresh.set_body_glb(bodyBytes));
    status.body = true;
    reader = new wasm.ClipReader(bodyBytes);
  } catch (e) {
    warn(`body not shown: ${describe(e)}`);
  }
  try {
    const standingBytes = await fetchBytes('assets/model/start_pose.json');
    host.viewer.set_standing_pose_json(standingBytes);
    host.onRestore((fresh) => fresh.set_standing_pose_json(standingBytes));
  } catch (e) {
    warn(`the body stands in its rest pose: ${describe(e)}`);
  }

  const scene = new SceneControls(host, catalog);
  scene.applyStartDistance();
  const player = new Player(host);
  scene.onReframe = () => player.showFrameAgain();
  wirePointer(host, scene, () => player.showFrameAgain());
  wireContactView(host, scene.showPoints, wasm.GirafViewer.legend_gradient_css());
  const teaching = reader ? new TeachingControls(player, reader) : null;
  const generation = new GenerationController(host, scene, player, teaching, reader, wasmModule, wasm, () => modelBackend);
  backendSelect.addEventListener('change', () => {
    modelBackend = pickBackend();
    status.backend = `${renderBackend}+${modelBackend}`;
    generation.dropModel();
  });

  // On a phone the settings start collapsed, so the prompt and Generate sit right under the
  // view; pressing Generate brings the view back on screen to watch the clip arrive.
  const phone = window.matchMedia('(max-width: 720px)');
  if (phone.matches) for (const d of document.querySelectorAll<HTMLDetailsElement>('details.settings')) d.open = false;
  el<HTMLButtonElement>('generate').addEventListener('click', () => {
    if (phone.matches) el<HTMLDivElement>('stage').scrollIntoView({ block: 'start' });
  });

  const shared = fromHash(wasm, (n) => scene.isCatalog(n));
  const initial = (shared?.object ?? new URLSearchParams(location.search).get('object') ?? 'microwave') as ObjectName;
  const objectSelect = el<HTMLSelectElement>('object');
  objectSelect.value = scene.isCatalog(initial) ? initial : 'microwave';
  await scene.loadObject(objectSelect.value as ObjectName);
  // Without an object the body and ground still render, so the page is usable.
  if (!status.object) host.viewer.frame_scene();
  scene.updateStateLabel();
  host.requestRender();
  if (shared) {
    // A share link: fill every input from it and generate the same motion.
    fillInputs(shared);
    scene.applyStartDistance();
    void generation.generate();
  } else if (modelBackend === 'webgpu' && new URLSearchParams(location.search).get('warmup') !== '0') {
    generation.warmUp();
  }
}

main().catch((e: unknown) => fail(`unexpected: ${describe(e)}`));
