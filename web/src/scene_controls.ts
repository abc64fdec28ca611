// The scene's inputs: the object (catalog or uploaded), its part state, its placement, the
// start distance, the camera shot and what the view shows. Each input goes to the viewer as it
// changes, and is rebuilt from the inputs after a device loss.
import { status } from './status';
import { describe, el, fetchBytes, warn } from './page';
import type { ObjectName } from './share';
import type { ViewerHost } from './viewer_host';

/** Uploads larger than this are refused before parsing (the catalog objects are < 100 kB).
 * The same limit as the loader's (MAX_OBJECT_GLB_BYTES in src/object/gltf_io.rs). */
const MAX_UPLOAD_BYTES = 64 * 1024 * 1024;
const UPLOAD_PREFIX = 'upload:';

export interface Upload {
  bytes: Uint8Array;
  file: string;
}

export class SceneControls {
  readonly uploads = new Map<string, Upload>();
  private loadToken = 0;
  /** The object shown, as the viewer got it (rebuilt after a device loss). */
  private objectBytes: { bytes: Uint8Array; source: string } | null = null;
  private readonly objectSelect = el<HTMLSelectElement>('object');
  private readonly stateSlider = el<HTMLInputElement>('state');
  private readonly distanceInput = el<HTMLInputElement>('distance');
  private readonly placementInputs = ['pos-x', 'pos-z', 'yaw', 'scale'].map((id) => el<HTMLInputElement>(id));
  readonly showPoints = el<HTMLInputElement>('show-points');
  private readonly showBody = el<HTMLInputElement>('show-body');
  /** Called when the view must show the clip's frame again (a new camera shot). */
  onReframe: () => void = () => {};

  constructor(
    private readonly host: ViewerHost,
    private readonly catalogNames: readonly string[],
  ) {
    const request = (): void => host.requestRender();
    this.distanceInput.addEventListener('input', () => this.applyStartDistance());
    const cameraSelect = el<HTMLSelectElement>('camera');
    cameraSelect.addEventListener('change', () => {
      try {
        host.viewer.set_camera_shot(cameraSelect.value);
        status.cameraMode = cameraSelect.value;
        host.viewer.set_follow(true);
      } catch (e) {
        warn(describe(e));
      }
      this.onReframe();
      request();
    });
    this.objectSelect.addEventListener('change', () => void this.loadObject(this.objectSelect.value));
    const objectFile = el<HTMLInputElement>('object-file');
    objectFile.addEventListener('change', () => {
      const file = objectFile.files?.[0];
      objectFile.value = '';
      if (file) void this.uploadObject(file);
    });
    this.stateSlider.addEventListener('input', () => {
      try {
        host.viewer.set_part_state(Number(this.stateSlider.value));
      } catch (e) {
        warn(describe(e));
      }
      this.updateStateLabel();
      request();
    });
    this.showPoints.addEventListener('change', () => {
      host.viewer.set_show_points(this.showPoints.checked);
      request();
    });
    this.showBody.addEventListener('change', () => {
      host.viewer.set_show_body(this.showBody.checked);
      request();
    });
    for (const i of this.placementInputs) i.addEventListener('input', () => this.applyPlacement());
    host.onRestore((fresh) => {
      if (this.objectBytes) fresh.set_object_glb(this.objectBytes.bytes, this.objectBytes.source);
      fresh.set_show_points(this.showPoints.checked);
      fresh.set_show_body(this.showBody.checked);
      fresh.set_camera_shot(cameraSelect.value);
      fresh.set_start_distance(this.startDistance());
      this.applyPlacement();
      fresh.set_part_state(Number(this.stateSlider.value));
    });
  }

  isCatalog(name: string | null): boolean {
    return !!name && this.catalogNames.includes(name);
  }

  startDistance(): number {
    const d = Number(this.distanceInput.value);
    return Number.isFinite(d) ? Math.min(20, Math.max(0, d)) : 2;
  }

  applyStartDistance(): void {
    try {
      this.host.viewer.set_start_distance(this.startDistance());
    } catch (e) {
      warn(describe(e));
    }
    this.host.requestRender();
  }

  /** The placement inputs' values: x, z, yaw (degrees), scale. */
  placement(): [number, number, number, number] {
    return this.placementInputs.map((i) => Number(i.value)) as [number, number, number, number];
  }

  /** Moves the object to floor point (x, z) (dragging it). */
  moveTo(x: number, z: number): void {
    this.placementInputs[0]!.value = x.toFixed(2);
    this.placementInputs[1]!.value = z.toFixed(2);
    this.applyPlacement();
  }

  applyPlacement(): void {
    const [x, z, yaw, scale] = this.placement();
    const hint = el<HTMLParagraphElement>('placement-hint');
    try {
      this.host.viewer.set_object_placement(x, z, yaw, scale);
      status.placement = [x, z, yaw, scale];
      hint.textContent = 'Drag the object on the floor to move it.';
      hint.classList.remove('bad');
    } catch (e) {
      hint.textContent = `placement not applied: ${describe(e)}`;
      hint.classList.add('bad');
    }
    this.host.requestRender();
  }

  updateStateLabel(): void {
    const viewer = this.host.viewer;
    const s = viewer.part_state();
    status.partState = viewer.has_object() ? s : null;
    el<HTMLOutputElement>('state-value').textContent = !viewer.has_object()
      ? '–'
      : viewer.part_is_revolute()
        ? `${((s * 180) / Math.PI).toFixed(0)}°`
        : `${(s * 100).toFixed(1)} cm`;
    el<HTMLSpanElement>('legend-max').textContent = `≥ ${(viewer.bps_max_distance() * 100).toFixed(0)} cm`;
  }

  /** Shows object `name` (a catalog name or an upload's); the newest pick wins a race. */
  async loadObject(name: ObjectName): Promise<void> {
    const token = ++this.loadToken;
    const line = el<HTMLParagraphElement>('status');
    line.textContent = `loading ${name}…`;
    const upload = this.uploads.get(name);
    let bytes: Uint8Array;
    try {
      bytes = upload ? upload.bytes : await fetchBytes(`assets/objects/${name}.glb`);
    } catch (e) {
      warn(`object ${name} not loaded: ${describe(e)}`);
      line.textContent = `object ${name} unavailable`;
      return;
    }
    if (token !== this.loadToken) return; // a newer pick won
    const viewer = this.host.viewer;
    const slider = this.stateSlider;
    try {
      const source = upload ? upload.file : `${name}.glb`;
      viewer.set_object_glb(bytes, source);
      this.objectBytes = { bytes, source };
      status.object = name;
      this.applyPlacement();
      slider.min = String(viewer.part_state_min());
      slider.max = String(viewer.part_state_max());
      slider.step = String((viewer.part_state_max() - viewer.part_state_min()) / 200 || 0.001);
      slider.value = String(viewer.part_state());
      slider.disabled = false;
      viewer.frame_scene();
      line.textContent = status.ready ? `ready · ${status.adapter ?? ''}` : 'rendering…';
    } catch (e) {
      warn(`object ${name} rejected: ${describe(e)}`);
      line.textContent = `object ${name} rejected`;
    }
    this.updateStateLabel();
    this.host.requestRender();
  }

  /** A GIRAF-convention object GLB, checked by the same loader generation uses. */
  private async uploadObject(file: File): Promise<void> {
    const message = el<HTMLParagraphElement>('upload-message');
    const says = (text: string, bad: boolean): void => {
      message.textContent = text;
      message.hidden = false;
      message.classList.toggle('bad', bad);
    };
    status.upload = null;
    status.uploadError = null;
    const refuse = (problem: string): void => {
      status.uploadError = `${file.name}: ${problem}`;
      says(`${file.name} was not loaded: ${problem}`, true);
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
      this.host.viewer.set_object_glb(bytes, file.name);
    } catch (e) {
      return refuse(describe(e));
    }
    const name = `${UPLOAD_PREFIX}${file.name}`;
    this.uploads.set(name, { bytes, file: file.name });
    if (![...this.objectSelect.options].some((o) => o.value === name)) {
      this.objectSelect.add(new Option(`${file.name} (uploaded)`, name));
    }
    this.objectSelect.value = name;
    await this.loadObject(name);
    status.upload = name;
    says(`${file.name} loaded: generation uses it. A share link cannot carry an uploaded object.`, false);
  }
}
