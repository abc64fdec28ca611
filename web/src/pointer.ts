// The view's pointer: drag to orbit (shift or right / middle button to pan), wheel to zoom,
// drag the object itself to move it on the floor, double-click to frame the scene again.
import { pixelRatio } from './page';
import type { SceneControls } from './scene_controls';
import type { ViewerHost } from './viewer_host';

export function wirePointer(host: ViewerHost, scene: SceneControls, onReframe: () => void): void {
  const canvas = host.canvas;
  // Canvas pixels (what the viewer's camera uses) of a pointer event.
  const canvasPixel = (ev: PointerEvent): [number, number] => [
    (ev.offsetX * canvas.width) / Math.max(1, canvas.clientWidth),
    (ev.offsetY * canvas.height) / Math.max(1, canvas.clientHeight),
  ];
  let last: { x: number; y: number } | null = null;
  let drag: { floor: [number, number]; x: number; z: number } | null = null;
  canvas.addEventListener('pointerdown', (ev) => {
    canvas.setPointerCapture(ev.pointerId);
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
    if (!last || ev.buttons === 0) return;
    const dpr = pixelRatio();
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
      host.viewer.zoom(Math.exp(ev.deltaY * 0.001));
      host.requestRender();
    },
    { passive: false },
  );
  // Reframe: the whole scene, and with a clip the camera follows the person and the part again.
  canvas.addEventListener('dblclick', () => {
    host.viewer.set_follow(true);
    host.viewer.frame_scene();
    onReframe();
    host.requestRender();
  });
}
