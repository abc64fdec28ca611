// Under the timeline: the part's state and each hand's distance to the part over the clip, with
// the frame shown marked, and the strip of locomotion / interaction phases.
import { status } from './status';
import { fitToCss, pixelRatio } from './page';

/** Hand distances above this (m) are drawn at the top of their band. */
const CHART_HAND_MAX_M = 0.4;
/** The acceptance check's contact distance (eval::success::CONTACT_M). */
const CHART_TOUCH_M = 0.02;

export class ClipCharts {
  private data: { states: number[]; hands: number[] } | null = null;

  constructor(
    private readonly canvas: HTMLCanvasElement,
    private readonly key: HTMLElement,
  ) {
    new ResizeObserver(() => this.draw(status.clipFrame)).observe(canvas);
    // A canvas's first 2D context and first stroke cost ~60 ms on a software rasteriser: paid
    // here, at page load, not in the task that shows the first clip.
    const g = canvas.getContext('2d');
    if (g) {
      fitToCss(canvas);
      g.beginPath();
      g.moveTo(0, 0);
      g.lineTo(1, 1);
      g.stroke();
      g.clearRect(0, 0, canvas.width, canvas.height);
    }
  }

  /** A clip's part state per frame (fraction of the range) and hand distances (2 per frame). */
  show(states: number[], hands: number[]): void {
    this.data = { states, hands };
    this.canvas.hidden = this.key.hidden = states.length === 0;
  }

  draw(frame: number): void {
    if (!this.data || this.canvas.hidden) return;
    const dpr = pixelRatio();
    const [w, h] = fitToCss(this.canvas);
    const g = this.canvas.getContext('2d');
    if (!g) return;
    const { states, hands } = this.data;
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
  }
}

/** The locomotion mask along the clip as a CSS gradient, and the phase of every frame. One
 * gradient stop per run of frames in the same phase: a stop per frame (hundreds) made the
 * browser's style pass take ~0.3 s. */
export function phaseStrip(mask: ArrayLike<number>): { background: string; phases: string[] } {
  const n = mask.length;
  const phases = Array.from(mask, (m) => (m ? 'locomotion' : 'interaction'));
  const stops: string[] = [];
  for (let a = 0; a < n; ) {
    let b = a + 1;
    while (b < n && phases[b] === phases[a]) b++;
    const colour = phases[a] === 'locomotion' ? '#5b8def' : '#f08a3c';
    stops.push(`${colour} ${((a / n) * 100).toFixed(2)}% ${((b / n) * 100).toFixed(2)}%`);
    a = b;
  }
  return { background: `linear-gradient(to right, ${stops.join(', ')})`, phases };
}
