// The teaching views of the clip shown: the denoising itself (the clip as the network predicted
// it, x̂0, after some of the DDIM steps, scrubbed or played from noise to motion) and, when the
// clip was refined with DNO, the clip before the optimisation beside it with the losses that
// changed. The worker sends each as clip bytes after the clip (model_protocol.ts:
// `TeachingViews`); a view is read into a clip only when it is first shown, so none of this
// costs the main thread anything until someone looks.
import type { ClipReader, GeneratedClip } from '../pkg/giraf.js';
import type { TeachingViews } from './model_protocol';
import { status } from './status';
import { describe, el, warn } from './page';
import type { Player } from './player';

/** Which clip the player shows: the generated one, x̂0 after a kept step, or DNO's start. */
export type ShownView = 'final' | `step:${number}` | 'before-dno';

/** Seconds each step is held while the denoising plays. */
const DENOISE_PLAY_STEP_S = 0.45;

const LOSS_NAMES = ['contact', 'collision', 'smooth'];

export class TeachingControls {
  private views: TeachingViews | null = null;
  /** Views read into clips so far, by `ShownView`. */
  private readonly decoded = new Map<ShownView, GeneratedClip>();
  private readonly box = el<HTMLDivElement>('teach-box');
  private readonly slider = el<HTMLInputElement>('denoise');
  private readonly stepLabel = el<HTMLOutputElement>('denoise-value');
  private readonly playButton = el<HTMLButtonElement>('denoise-play');
  private readonly dnoBox = el<HTMLSpanElement>('dno-compare');
  private readonly beforeButton = el<HTMLButtonElement>('dno-before');
  private readonly afterButton = el<HTMLButtonElement>('dno-after');
  private readonly caption = el<HTMLParagraphElement>('teach-caption');
  private playTimer: number | null = null;

  constructor(
    private readonly player: Player,
    private readonly reader: ClipReader,
  ) {
    player.onTake = () => this.clear();
    this.slider.addEventListener('input', () => {
      this.stopPlaying();
      this.showStep(Number(this.slider.value));
    });
    this.playButton.addEventListener('click', () => (this.playTimer === null ? this.playDenoising() : this.stopPlaying()));
    this.beforeButton.addEventListener('click', () => this.show('before-dno'));
    this.afterButton.addEventListener('click', () => this.showStep(this.lastStep()));
  }

  /** The views of the clip the player has just taken (the worker sends them after it). */
  take(views: TeachingViews): void {
    this.clear();
    if (views.error) warn(`the teaching views could not be made: ${views.error}`);
    const denoising = views.denoising;
    if (!denoising && !views.dno) return;
    this.views = views;
    status.denoisingSteps = denoising?.steps ?? [];
    status.denoisingOf = denoising?.of ?? 0;
    status.dnoLosses = views.dno?.losses ?? [];
    this.slider.max = String(Math.max(0, (denoising?.steps.length ?? 1) - 1));
    this.slider.value = this.slider.max;
    this.slider.disabled = !denoising;
    this.playButton.disabled = !denoising;
    this.dnoBox.hidden = !views.dno;
    this.box.hidden = false;
    this.caption.hidden = false;
    this.describe('final');
  }

  /** Forgets the views (a new clip was taken): frees the clips read from them. */
  private clear(): void {
    this.stopPlaying();
    for (const clip of this.decoded.values()) clip.free();
    this.decoded.clear();
    this.views = null;
    this.box.hidden = true;
    this.caption.hidden = true;
    status.denoisingSteps = [];
    status.denoisingOf = 0;
    status.dnoLosses = [];
    status.shownView = 'final';
  }

  private lastStep(): number {
    return Math.max(0, (this.views?.denoising?.steps.length ?? 1) - 1);
  }

  private showStep(i: number): void {
    this.slider.value = String(i);
    this.show(i >= this.lastStep() ? 'final' : `step:${i}`);
  }

  /** Shows view `v` in the player at the frame shown now (playback goes on). */
  private show(v: ShownView): void {
    const views = this.views;
    if (!views) return;
    let clip: GeneratedClip | null = null;
    if (v !== 'final') {
      clip = this.decoded.get(v) ?? null;
      if (!clip) {
        const bytes = v === 'before-dno' ? views.dno?.before : views.denoising?.clips[Number(v.slice(5))];
        if (!bytes) return;
        try {
          clip = this.reader.read(bytes);
        } catch (e) {
          warn(`the teaching view ${v} could not be read: ${describe(e)}`);
          return;
        }
        this.decoded.set(v, clip);
      }
    }
    if (v === 'before-dno') this.slider.value = this.slider.max;
    this.player.showView(clip);
    status.shownView = v;
    this.describe(v);
  }

  /** The caption and the pressed states for view `v`. */
  private describe(v: ShownView): void {
    const d = this.views?.denoising;
    const dno = this.views?.dno;
    const i = v.startsWith('step:') ? Number(v.slice(5)) : this.lastStep();
    this.beforeButton.setAttribute('aria-pressed', String(v === 'before-dno'));
    this.afterButton.setAttribute('aria-pressed', String(v !== 'before-dno'));
    const parts: string[] = [];
    if (v === 'before-dno') {
      this.stepLabel.value = '–';
      parts.push('Before DNO: the clip the seed\'s own noise gives, before any optimisation step.');
    } else if (d) {
      const step = d.steps[i] ?? d.of;
      this.stepLabel.value = `${step} / ${d.of}`;
      parts.push(
        step >= d.of
          ? `The finished clip: x̂0 after all ${d.of} DDIM steps of each window.`
          : `x̂0 after DDIM step ${step} of ${d.of} in each window: the clean motion the network predicts from the still-noisy sample at that point. Earlier steps are blurrier guesses; each step feeds the next.`,
      );
    }
    if (dno && dno.losses.length === 6) {
      const change = LOSS_NAMES.map((n, k) => `${n} ${fmt(dno.losses[k]!)} → ${fmt(dno.losses[k + 3]!)}`).join(', ');
      parts.push(`DNO changed the losses (before → after): ${change}.`);
    }
    this.caption.textContent = parts.join(' ');
  }

  /** Plays the denoising at the frame shown: each kept step in turn, from the first to the
   * finished clip. */
  private playDenoising(): void {
    if (!this.views?.denoising) return;
    let i = 0;
    this.playButton.textContent = '❚❚ denoising';
    const next = (): void => {
      this.showStep(i);
      i += 1;
      this.playTimer = i > this.lastStep() ? null : window.setTimeout(next, DENOISE_PLAY_STEP_S * 1000);
      if (this.playTimer === null) this.playButton.textContent = '▶ denoising';
    };
    next();
  }

  private stopPlaying(): void {
    if (this.playTimer !== null) window.clearTimeout(this.playTimer);
    this.playTimer = null;
    this.playButton.textContent = '▶ denoising';
  }
}

const fmt = (x: number): string => (Math.abs(x) >= 0.01 || x === 0 ? x.toFixed(3) : x.toExponential(2));
