// The page's small shared helpers: its elements, how it reports errors and warnings, fetching,
// yielding to the event loop, canvas sizing and downloads.
import { status } from './status';

export function el<T extends HTMLElement>(id: string): T {
  const e = document.getElementById(id);
  if (!e) throw new Error(`missing #${id}`);
  return e as T;
}

/** A fatal error: shown in the error box, the status line says "error". */
export function fail(message: string): void {
  status.error = message;
  const box = el<HTMLDivElement>('error');
  box.textContent = message;
  box.hidden = false;
  el<HTMLParagraphElement>('status').textContent = 'error';
  console.error(message);
}

/** A problem the page goes on after (a missing asset, a refused input, …). */
export function warn(message: string): void {
  status.warnings.push(message);
  console.warn(message);
}

export { describe } from './errors';

export async function fetchBytes(url: string): Promise<Uint8Array> {
  const res = await fetch(url);
  if (!res.ok) throw new Error(`${url}: HTTP ${res.status}`);
  return new Uint8Array(await res.arrayBuffer());
}

/** Resolves in a new task, after the browser has had the chance to handle input and paint. */
export function nextTask(): Promise<void> {
  return new Promise((resolve) => {
    const channel = new MessageChannel();
    channel.port1.onmessage = () => resolve();
    channel.port2.postMessage(null);
  });
}

/** Device pixels per CSS pixel the page draws at (at most 2). */
export const pixelRatio = (): number => Math.min(window.devicePixelRatio || 1, 2);

/** Sizes a canvas's pixels to its CSS box (device pixels, at most 2 per CSS pixel). */
export function fitToCss(c: HTMLCanvasElement): [number, number] {
  const dpr = pixelRatio();
  const w = Math.max(1, Math.round(c.clientWidth * dpr));
  const h = Math.max(1, Math.round(c.clientHeight * dpr));
  if (c.width !== w || c.height !== h) {
    c.width = w;
    c.height = h;
  }
  return [w, h];
}

export function download(data: BlobPart, name: string, type: string): void {
  const url = URL.createObjectURL(new Blob([data], { type }));
  const a = document.createElement('a');
  a.href = url;
  a.download = name;
  a.click();
  setTimeout(() => URL.revokeObjectURL(url), 10_000);
}

/** The folder the page (and its model files) is served from, without a trailing slash. */
export const pageBase = (): string => new URL('.', location.href).href.replace(/\/$/, '');
