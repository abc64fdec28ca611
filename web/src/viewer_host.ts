// The viewer and its canvas: frames drawn on demand (SwiftShader in CI is slow: never spin), the
// status read after each frame, the canvas kept at its CSS size, and a lost GPU device replaced.
//
// A device loss can come at any moment of the boot, so recovery cannot know what the page has
// wired so far: each part of the page registers, once it is wired, how to rebuild what it put
// into the viewer (`onRestore`), and a loss replays exactly those.
import type { GirafViewer } from '../pkg/giraf.js';
import { status } from './status';
import { describe, el, fail, fitToCss, warn } from './page';
import { errorKind } from './errors';

type ViewerModule = { GirafViewer: { new: (canvas: HTMLCanvasElement, backend: string) => Promise<GirafViewer> } };

/** Rebuilds one part of the scene in a fresh viewer (already the host's `viewer`); `old` is the
 * lost one, still readable. */
export type Restorer = (fresh: GirafViewer, old: GirafViewer) => void;

export class ViewerHost {
  private pending = false;
  // Whether something changed since the last frame drawn: a frame drawn at once (`renderNow`,
  // the video export's) makes the one already requested for the next animation frame redundant.
  private dirty = false;
  private recovering = false;
  private readonly sceneRestorers: Restorer[] = [];
  private readonly viewRestorers: (() => void)[] = [];
  /** Run in the task of each frame drawn, right after it (the video recording copies it). */
  afterRender: (() => void) | null = null;

  private constructor(
    private readonly wasm: ViewerModule,
    readonly canvas: HTMLCanvasElement,
    private readonly backend: string,
    public viewer: GirafViewer,
  ) {
    new ResizeObserver(() => {
      const [w, h] = fitToCss(canvas);
      this.viewer.resize(w, h);
      this.requestRender();
    }).observe(canvas);
  }

  static async create(wasm: ViewerModule, canvas: HTMLCanvasElement, backend: string): Promise<ViewerHost> {
    fitToCss(canvas);
    return new ViewerHost(wasm, canvas, backend, await wasm.GirafViewer.new(canvas, backend));
  }

  /** `scene` restorers rebuild what the viewer shows (in the order registered), before the
   * camera is put back; `view` ones run after it (the clip's frame). */
  onRestore(restore: Restorer): void {
    this.sceneRestorers.push(restore);
  }

  onViewRestored(restore: () => void): void {
    this.viewRestorers.push(restore);
  }

  renderNow(): void {
    this.dirty = false;
    const { viewer, canvas } = this;
    try {
      viewer.render();
      this.afterRender?.();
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
        el<HTMLParagraphElement>('status').textContent = `ready · ${status.adapter ?? ''}`;
      }
    } catch (e) {
      if (errorKind(e) === 'device_lost') void this.recover(describe(e));
      else fail(`render-failed: ${describe(e)}`);
    }
  }

  requestRender(): void {
    if (status.error) return;
    this.dirty = true;
    if (this.pending) return;
    this.pending = true;
    requestAnimationFrame(() => {
      this.pending = false;
      if (this.dirty && !status.error) this.renderNow();
    });
  }

  /** Replaces a lost viewer with a fresh one showing the same scene from the same camera. */
  async recover(why: string): Promise<void> {
    if (this.recovering) return;
    this.recovering = true;
    status.deviceLosses += 1;
    const line = el<HTMLParagraphElement>('status');
    line.textContent = 'the GPU device was lost: restoring the view…';
    warn(why);
    try {
      const fresh = await this.wasm.GirafViewer.new(this.canvas, this.backend);
      const [w, h] = fitToCss(this.canvas);
      fresh.resize(w, h);
      const old = this.viewer;
      const camera = [old.camera_yaw(), old.camera_pitch(), old.camera_distance()] as const;
      const target = Array.from(old.camera_target());
      // The restorers may go through `this.viewer` (the page's own setters): it is the fresh one.
      this.viewer = fresh;
      for (const restore of this.sceneRestorers) restore(fresh, old);
      old.free();
      fresh.set_camera(...camera);
      fresh.set_camera_target(target[0] ?? 0, target[1] ?? 0, target[2] ?? 0);
      for (const restore of this.viewRestorers) restore();
      status.deviceRecoveries += 1;
      line.textContent = `ready · recovered from a lost GPU device · ${status.adapter ?? ''}`;
      this.recovering = false;
      this.requestRender();
    } catch (e) {
      fail(`device-lost: the GPU device was lost (${why}) and a new one could not be made: ${describe(e)}.\n\nReload the page to start again.`);
    }
  }
}
