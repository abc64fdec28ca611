// The view's pointer: drag to orbit (shift or right / middle button to pan), wheel to zoom,
// drag the object itself to move it on the floor, double-click to frame the scene again. On a
// touch screen: one finger orbits (or drags the object), two pinch to zoom and move together
// to pan, a double tap reframes.
import { pixelRatio } from './page';
import type { SceneControls } from './scene_controls';
import type { ViewerHost } from './viewer_host';

/** Two taps at most this far apart in time (ms) and space (CSS px) are a double tap. */
const DOUBLE_TAP_MS = 350;
const DOUBLE_TAP_PX = 24;
/** A touch that moved further than this (CSS px) is a drag, not a tap. */
const TAP_SLOP_PX = 10;

export function wirePointer(host: ViewerHost, scene: SceneControls, onReframe: () => void): void {
  const canvas = host.canvas;
  // Canvas pixels (what the viewer's camera uses) of a pointer event.
  const canvasPixel = (ev: PointerEvent): [number, number] => [
    (ev.offsetX * canvas.width) / Math.max(1, canvas.clientWidth),
    (ev.offsetY * canvas.height) / Math.max(1, canvas.clientHeight),
  ];
  let last: { x: number; y: number } | null = null;
  let drag: { floor: [number, number]; x: number; z: number } | null = null;
  // The fingers on the view (touch pointers), and the pinch they make when there are two.
  const touches = new Map<number, { x: number; y: number }>();
  let pinch: { spread: number; mid: { x: number; y: number } } | null = null;
  let tap: { x: number; y: number; moved: boolean } | null = null;
  let lastTap: { x: number; y: number; t: number } | null = null;
  const measurePinch = (): { spread: number; mid: { x: number; y: number } } => {
    const [a, b] = [...touches.values()] as [{ x: number; y: number }, { x: number; y: number }];
    return { spread: Math.max(1, Math.hypot(a.x - b.x, a.y - b.y)), mid: { x: (a.x + b.x) / 2, y: (a.y + b.y) / 2 } };
  };
  const reframe = (): void => {
    host.viewer.set_follow(true);
    host.viewer.frame_scene();
    onReframe();
    host.requestRender();
  };

  canvas.addEventListener('pointerdown', (ev) => {
    canvas.setPointerCapture(ev.pointerId);
    if (ev.pointerType === 'touch') {
      touches.set(ev.pointerId, { x: ev.clientX, y: ev.clientY });
      if (touches.size === 2) {
        // A second finger: the one-finger orbit or object drag ends, the pinch begins.
        drag = null;
        last = null;
        tap = null;
        canvas.classList.remove('dragging-object');
        pinch = measurePinch();
        return;
      }
      if (touches.size > 2) return;
      tap = { x: ev.clientX, y: ev.clientY, moved: false };
    }
    last = { x: ev.clientX, y: ev.clientY };
    drag = null;
    if (ev.button === 0 && !ev.shiftKey) {
      const [px, py] = canvasPixel(ev);
      const floor = host.viewer.floor_point(px, py);
      if (floor.length === 2 && host.viewer.hits_object(px, py)) {
        const [x, z] = scene.placement();
        drag = { floor: [floor[0]!, floor[1]!], x, z };
        canvas.classList.add('dragging-object');
      }
    }
  });
  canvas.addEventListener('pointermove', (ev) => {
    const dpr = pixelRatio();
    if (ev.pointerType === 'touch' && touches.has(ev.pointerId)) {
      touches.set(ev.pointerId, { x: ev.clientX, y: ev.clientY });
      if (tap && Math.hypot(ev.clientX - tap.x, ev.clientY - tap.y) > TAP_SLOP_PX) tap.moved = true;
      if (pinch && touches.size === 2) {
        const now = measurePinch();
        // Fingers apart: closer (the zoom factor scales the camera's distance).
        host.viewer.zoom(pinch.spread / now.spread);
        host.viewer.pan((now.mid.x - pinch.mid.x) * dpr, (now.mid.y - pinch.mid.y) * dpr);
        pinch = now;
        host.requestRender();
        return;
      }
    }
    if (!last || ev.buttons === 0) return;
    const dx = ev.clientX - last.x;
    const dy = ev.clientY - last.y;
    last = { x: ev.clientX, y: ev.clientY };
    if (drag) {
      const [px, py] = canvasPixel(ev);
      const floor = host.viewer.floor_point(px, py);
      if (floor.length === 2) scene.moveTo(drag.x + floor[0]! - drag.floor[0], drag.z + floor[1]! - drag.floor[1]);
      return;
    }
    if (ev.shiftKey || (ev.buttons & 2) !== 0 || (ev.buttons & 4) !== 0) {
      host.viewer.pan(dx * dpr, dy * dpr);
    } else {
      host.viewer.orbit(dx, dy);
    }
    host.requestRender();
  });
  const endDrag = (ev: PointerEvent): void => {
    if (ev.pointerType === 'touch') {
      touches.delete(ev.pointerId);
      if (touches.size < 2) pinch = null;
      if (touches.size === 1) {
        // The finger left after a pinch orbits on from where it is, without a jump.
        const [rest] = [...touches.values()] as [{ x: number; y: number }];
        last = { ...rest };
        drag = null;
        canvas.classList.remove('dragging-object');
        return;
      }
      if (ev.type === 'pointerup' && tap && !tap.moved) {
        const now = performance.now();
        if (lastTap && now - lastTap.t < DOUBLE_TAP_MS && Math.hypot(tap.x - lastTap.x, tap.y - lastTap.y) < DOUBLE_TAP_PX) {
          lastTap = null;
          reframe();
        } else {
          lastTap = { x: tap.x, y: tap.y, t: now };
        }
      }
      tap = null;
    }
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
      host.viewer.zoom(Math.exp(ev.deltaY * 0.001));
      host.requestRender();
    },
    { passive: false },
  );
  // Reframe: the whole scene, and with a clip the camera follows the person and the part again.
  canvas.addEventListener('dblclick', reframe);
}
