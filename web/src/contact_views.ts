// The contact views' teaching text: what each view's colours mean, its legend ramp and range,
// and which views show the basis points.
import { status } from './status';
import { describe, el, warn } from './page';
import type { ViewerHost } from './viewer_host';

/** One sentence per view: what its colours mean (shown beside the legend bar, over the view). */
export const LEGENDS: Record<string, string> = {
  distance: 'Each dot is a basis point of the dynamic BPS, fixed to the moving part, coloured by its distance to the part\'s surface (o_d).',
  contacts: 'Lit (orange) basis points are this frame\'s contact labels, the part points within 2 cm of a wrist or fingertip: what the model learns to predict.',
  hands: 'Each basis point coloured by its distance to the nearest hand effector (the per-frame BPS feature); white dots join each effector to its nearest point.',
  surface: 'The part painted by how close this frame\'s hands are: yellow-white where a wrist or fingertip touches, red within a few cm, dark blue beyond 15 cm.',
  clip: 'The whole clip at once: every spot of the part a wrist or fingertip came within 3 cm of, brighter the longer the hands stayed.',
};

/** sRGB stops of the surface heatmap's ramp (shaders/static_mesh.wgsl: heat_color). */
export const SURFACE_GRADIENT = 'linear-gradient(to right, rgb(255, 238, 160) 0%, rgb(239, 79, 39) 29%, rgb(52, 63, 124) 100%)';

/** The basis points are a teaching view: picking one of their views shows them, the heatmaps
 * and "none" hide them (the checkbox still toggles them by hand). */
export const POINT_VIEWS = new Set(['distance', 'contacts', 'hands']);

/** The viewer's contact view for the page's choice: "none" is the distance view with its
 * points hidden (no heatmap painted). */
export const viewerContactView = (v: string): string => (v === 'none' ? 'distance' : v);

/** Whether the view paints the part (the heat ramp) rather than the points. */
export const isHeatView = (v: string): boolean => v === 'surface' || v === 'clip';

/** The legend's far end for view `v`; `bpsMaxM` is the distance view's range (metres). */
export function legendMaxText(v: string, bpsMaxM: number): string {
  if (v === 'hands') return '≥ 50 cm';
  if (v === 'surface') return '≥ 15 cm';
  if (v === 'clip') return 'not touched';
  return `≥ ${(bpsMaxM * 100).toFixed(0)} cm`;
}

/** Wires the contact-view picker: the viewer's view, the points shown, the legend's text, ramp
 * and range; `bpsGradient` is the distance views' ramp (the viewer's own). */
export function wireContactView(host: ViewerHost, showPoints: HTMLInputElement, bpsGradient: string): void {
  const picker = el<HTMLSelectElement>('contact-view');
  const legend = el<HTMLElement>('legend');
  const legendText = el<HTMLElement>('legend-text');
  const legendBar = el<HTMLDivElement>('legend-bar');
  const legendMax = el<HTMLSpanElement>('legend-max');
  legendBar.style.background = bpsGradient;
  picker.addEventListener('change', () => {
    const v = picker.value;
    try {
      host.viewer.set_contact_view(viewerContactView(v));
      showPoints.checked = POINT_VIEWS.has(v);
      host.viewer.set_show_points(showPoints.checked);
      status.contactView = v;
    } catch (e) {
      warn(describe(e));
    }
    legend.hidden = v === 'none';
    legendText.textContent = LEGENDS[v] ?? '';
    legendMax.textContent = legendMaxText(v, host.viewer.bps_max_distance());
    legendBar.style.background = isHeatView(v) ? SURFACE_GRADIENT : bpsGradient;
    host.requestRender();
  });
  host.onRestore((fresh) => fresh.set_contact_view(viewerContactView(picker.value)));
}
