// The clip shown: its frames on the timeline, playback at the clip's own rate, the charts and
// phase strip under it, and its exports (glTF, BVH, the share link, a video, a still image).
import type { GeneratedClip } from '../pkg/giraf.js';
import { status } from './status';
import { ClipCharts, phaseStrip } from './charts';
import { describe, download, el, warn } from './page';
import { canvasPng, encodeFrames, recordCanvas, recordingFormat } from './recording';
import type { ViewerHost } from './viewer_host';

export class Player {
  /** The clip shown: the generated one, or one of its teaching views (teaching.ts). */
  clip: GeneratedClip | null = null;
  /** The clip generated (owned here; the teaching views own theirs). */
  private generated: GeneratedClip | null = null;
  /** Called when a new clip is taken, before the old one is freed. */
  onTake: (() => void) | null = null;
  private playStart = 0;
  private playFrom = 0;
  private readonly timeline = el<HTMLInputElement>('timeline');
  private readonly playButton = el<HTMLButtonElement>('play');
  private readonly frameLabel = el<HTMLParagraphElement>('frame-label');
  private readonly recordVideo = el<HTMLButtonElement>('record-video');
  private readonly exportButtons = ['export-glb', 'export-bvh', 'copy-link'].map((id) => el<HTMLButtonElement>(id));
  private readonly charts = new ClipCharts(el<HTMLCanvasElement>('charts'), el<HTMLParagraphElement>('chart-key'));

  constructor(private readonly host: ViewerHost) {
    // Scrubbing takes over from playback.
    this.timeline.addEventListener('input', () => {
      this.setPlaying(false);
      this.showFrame(Number(this.timeline.value));
    });
    this.playButton.addEventListener('click', () => this.setPlaying(!status.playing));
    const [glb, bvh, link] = this.exportButtons as [HTMLButtonElement, HTMLButtonElement, HTMLButtonElement];
    glb.addEventListener('click', () => {
      if (this.clip) download(this.clip.to_glb().buffer as ArrayBuffer, 'giraf-motion.glb', 'model/gltf-binary');
    });
    bvh.addEventListener('click', () => {
      if (this.clip) download(this.clip.to_bvh(), 'giraf-motion.bvh', 'text/plain');
    });
    link.addEventListener('click', () => {
      void navigator.clipboard?.writeText(location.href).catch(() => warn('clipboard unavailable'));
    });
    if (!canRecord()) this.recordVideo.title = 'this browser cannot record video (no MediaRecorder or WebCodecs)';
    this.recordVideo.addEventListener('click', () => this.startRecording());
    const savePng = el<HTMLButtonElement>('save-png');
    savePng.disabled = false;
    savePng.addEventListener('click', () => {
      canvasPng(host.canvas, () => host.renderNow())
        .then((png) => {
          status.lastPngBytes = png.size;
          window.__girafLastPng = png;
          download(png, 'giraf-frame.png', 'image/png');
        })
        .catch((e) => warn(`saving the image failed: ${describe(e)}`));
    });
    host.onRestore((fresh, old) => {
      if (!this.clip) return;
      const following = old.following();
      fresh.frame_clip(this.clip);
      fresh.set_follow(following);
    });
    host.onViewRestored(() => this.showFrameAgain());
  }

  /** Shows the current frame again (after the camera or the viewer changed). */
  showFrameAgain(): void {
    if (this.clip) this.showFrame(status.clipFrame);
  }

  showFrame(i: number): void {
    const clip = this.clip;
    if (!clip) return;
    const frame = Math.max(0, Math.min(clip.frames() - 1, i));
    try {
      this.host.viewer.show_clip_frame(clip, frame);
    } catch (e) {
      warn(`frame ${frame}: ${describe(e)}`);
    }
    status.clipFrame = frame;
    this.timeline.value = String(frame);
    const part = this.host.viewer.part_is_revolute() ? `${((clip.object_state(frame) * 180) / Math.PI).toFixed(0)}°` : `${(clip.object_state(frame) * 100).toFixed(1)} cm`;
    this.frameLabel.textContent = `frame ${frame + 1} / ${clip.frames()} · ${(frame / clip.fps()).toFixed(2)} s · ${clip.phase(frame)} · part ${part}`;
    this.charts.draw(frame);
    this.host.requestRender();
  }

  /** Playback at the clip's own rate (frames skipped when rendering is slower); it stops on the
   * last frame, with the part where the person left it. */
  setPlaying(on: boolean): void {
    status.playing = on && !!this.clip;
    this.playButton.textContent = status.playing ? '❚❚' : '▶';
    this.playButton.setAttribute('aria-label', status.playing ? 'pause' : 'play');
    if (!status.playing || !this.clip) return;
    this.playFrom = status.clipFrame >= this.clip.frames() - 1 ? 0 : status.clipFrame;
    this.playStart = performance.now();
    requestAnimationFrame(this.tick);
  }

  private readonly tick = (now: number): void => {
    const clip = this.clip;
    if (!status.playing || !clip) return;
    const f = this.playFrom + Math.floor(((now - this.playStart) / 1000) * clip.fps());
    if (f >= clip.frames()) {
      this.showFrame(clip.frames() - 1);
      this.setPlaying(false);
      return;
    }
    if (f !== status.clipFrame) this.showFrame(f);
    requestAnimationFrame(this.tick);
  };

  /** Makes `next` the clip shown, freeing the previous one. The caller then reads its arrays,
   * shows the controls, frames it and shows its first frame (in separate tasks: each is ~20 ms
   * on a slow machine). */
  take(next: GeneratedClip): void {
    this.setPlaying(false);
    this.onTake?.();
    this.generated?.free();
    this.generated = next;
    this.clip = next;
  }

  /** Shows `view` (a teaching view of the generated clip, or `null`: the clip itself) at the
   * frame shown now, with its charts and phases; playback goes on. Exports take what is shown. */
  showView(view: GeneratedClip | null): void {
    const clip = view ?? this.generated;
    if (!clip || clip === this.clip) return;
    this.clip = clip;
    this.readArrays();
    this.showClipViews();
    this.showFrame(status.clipFrame);
  }

  /** The clip's arrays into the status. */
  readArrays(): void {
    const next = this.clip;
    if (!next) return;
    status.clipFrames = next.frames();
    status.clipRoots = Array.from(next.root_translations());
    // One call per array: a call into the wasm costs ~0.5 ms here, a per-frame loop 0.1 s.
    status.clipStates = Array.from(next.object_states());
    status.clipHandDistances = Array.from(next.hand_distances());
    status.clipStateFractions = Array.from(next.state_fractions());
    status.clipHeatSpots = next.heat_spots();
  }

  /** The controls and the charts for the clip taken. */
  showControls(): void {
    const clip = this.clip;
    if (!clip) return;
    this.showClipViews();
    this.timeline.max = String(clip.frames() - 1);
    this.timeline.disabled = false;
    this.playButton.disabled = false;
    for (const b of this.exportButtons) b.disabled = false;
    this.recordVideo.disabled = !canRecord();
  }

  /** The charts and the phase strip of the clip shown. */
  private showClipViews(): void {
    const clip = this.clip;
    if (!clip) return;
    this.charts.show(status.clipStateFractions, status.clipHandDistances);
    const strip = phaseStrip(clip.locomotion_mask());
    el<HTMLDivElement>('phase-strip').style.background = strip.background;
    status.phases = strip.phases;
  }

  // The video: every frame of the clip drawn and encoded in turn (WebCodecs), or, where the
  // browser has no VP8 encoder, the clip played once and recorded as the view draws it.
  private startRecording(): void {
    const clip = this.clip;
    const button = this.recordVideo;
    if (!clip || status.recording === 'recording') return;
    status.recording = 'recording';
    button.disabled = true;
    button.textContent = 'Recording…';
    this.record(clip)
      .then(() => {
        status.recording = 'done';
      })
      .catch((e) => {
        status.recording = 'failed';
        warn(`video recording failed: ${describe(e)}`);
      })
      .finally(() => {
        button.disabled = !this.clip || !canRecord();
        button.textContent = 'Record video';
      });
  }

  private async record(shown: GeneratedClip): Promise<void> {
    const frames = shown.frames();
    const lengthMs = (frames / shown.fps()) * 1000;
    const host = this.host;
    this.setPlaying(false);
    const drawFrame = (f: number): void => {
      this.showFrame(f);
      host.renderNow();
    };
    const exact = await encodeFrames(host.canvas, frames, shown.fps(), drawFrame, (done, of) => {
      this.recordVideo.textContent = `Recording… ${Math.round((100 * done) / of)} %`;
    });
    const start = (): void => {
      this.showFrame(0);
      this.setPlaying(true);
    };
    const r = exact ?? (await recordCanvas(host.canvas, lengthMs, shown.fps(), { start, stop: () => this.setPlaying(false), onRendered: (copy) => (host.afterRender = copy) }));
    status.lastRecording = { bytes: r.blob.size, mimeType: r.blob.type, durationMs: r.durationMs, clipMs: lengthMs, frames: r.frames, frameExact: !!exact };
    window.__girafLastRecording = r.blob;
    download(r.blob, `giraf-motion.${r.format.extension}`, r.blob.type);
  }
}

const canRecord = (): boolean => !!recordingFormat() || typeof VideoEncoder !== 'undefined';
