// Sharing a clip without a link: a video of the view as the clip plays (MediaRecorder on the
// canvas) and a still of the current frame. Both record what the viewer draws, at the camera
// the person chose, so the file shows what the page showed.
import { muxWebm, withDuration, type EncodedFrame } from './webm';

export interface RecordingFormat {
  mimeType: string;
  extension: string;
}

/** The first format this browser's MediaRecorder writes (WebM where it can; Safari: MP4). */
export function recordingFormat(): RecordingFormat | null {
  if (typeof MediaRecorder === 'undefined') return null;
  const formats: RecordingFormat[] = [
    // VP8 before VP9: its software encoder keeps up on a slow machine, where VP9's dropped
    // frames; at this bitrate the difference in quality does not show.
    { mimeType: 'video/webm;codecs=vp8', extension: 'webm' },
    { mimeType: 'video/webm;codecs=vp9', extension: 'webm' },
    { mimeType: 'video/webm', extension: 'webm' },
    { mimeType: 'video/mp4', extension: 'mp4' },
  ];
  return formats.find((f) => MediaRecorder.isTypeSupported(f.mimeType)) ?? null;
}

export interface Recording {
  blob: Blob;
  format: RecordingFormat;
  /** How long the recording ran (the playback's wall-clock time), and the frames drawn in it. */
  durationMs: number;
  frames: number;
}

/**
 * Records the view for `lengthMs` (and one frame more, so the last frame is in) while the clip
 * plays: `start` starts the playback, `stop` ends it if it is still running. Every frame the
 * page draws is copied, in the task that drew it, onto a 2D canvas whose stream is recorded
 * (`onRendered` installs the copy; `null` removes it): read in the task that drew it, the copy
 * is the frame drawn whichever backend drew it (WebGPU, or the WebGL fallback whose drawing
 * buffer is cleared once shown). The playback keeps to the clip's clock (it skips frames when drawing
 * is slow) and the recording to the same clock, so the video lasts as long as the clip. A WebM
 * gets its duration written in (`withDuration`), so players can seek it.
 */
export async function recordCanvas(
  canvas: HTMLCanvasElement,
  lengthMs: number,
  fps: number,
  playback: { start: () => void; stop: () => void; onRendered: (copy: (() => void) | null) => void },
): Promise<Recording> {
  const format = recordingFormat();
  if (!format) throw new Error('this browser cannot record video (no MediaRecorder)');
  const mirror = document.createElement('canvas');
  mirror.width = canvas.width;
  mirror.height = canvas.height;
  // A software canvas: the encoder reads every frame on the CPU anyway.
  const g = mirror.getContext('2d', { willReadFrequently: true });
  if (!g) throw new Error('no 2D canvas to record from');
  // Captured whenever the copy changes, at most `fps` times a second (`requestFrame` on a
  // zero-rate stream kept fewer of the frames on a loaded machine).
  const stream = mirror.captureStream(fps);
  const track = stream.getVideoTracks()[0];
  if (!track) throw new Error('the canvas gave no video track');
  const recorder = new MediaRecorder(stream, { mimeType: format.mimeType, videoBitsPerSecond: 8_000_000 });
  const chunks: Blob[] = [];
  recorder.ondataavailable = (e) => {
    if (e.data.size > 0) chunks.push(e.data);
  };
  const stopped = new Promise<void>((resolve, reject) => {
    recorder.onstop = () => resolve();
    recorder.onerror = (e) => reject(new Error(`recording failed: ${String((e as ErrorEvent).error ?? e.type)}`));
  });
  let frames = 0;
  playback.onRendered(() => {
    g.drawImage(canvas, 0, 0, mirror.width, mirror.height);
    frames += 1;
  });
  recorder.start(1000);
  const t0 = performance.now();
  let durationMs = 0;
  try {
    playback.start();
    await new Promise((r) => setTimeout(r, lengthMs + 1000 / fps));
  } finally {
    durationMs = performance.now() - t0;
    playback.onRendered(null);
    recorder.stop();
    playback.stop();
  }
  // The track stops only once the recorder has flushed: stopped with it, the frames still in
  // the encoder can be lost (on a loaded machine the video kept only its first frame).
  await stopped.finally(() => track.stop());
  const recorded = new Uint8Array(await new Blob(chunks).arrayBuffer());
  const bytes = format.extension === 'webm' ? withDuration(recorded, durationMs) : recorded;
  const type = format.mimeType.split(';')[0] ?? format.mimeType;
  return { blob: new Blob([bytes], { type }), format, durationMs, frames };
}

/** The VP8 encoder settings for WebCodecs at this size, or null where it cannot encode them. */
async function vp8Config(width: number, height: number, fps: number): Promise<VideoEncoderConfig | null> {
  if (typeof VideoEncoder === 'undefined' || typeof VideoFrame === 'undefined') return null;
  const config: VideoEncoderConfig = { codec: 'vp8', width, height, bitrate: 8_000_000, framerate: fps };
  try {
    return (await VideoEncoder.isConfigSupported(config)).supported ? config : null;
  } catch {
    return null;
  }
}

/**
 * Frame-exact: every one of the clip's `frames` drawn in turn by `drawFrame` (synchronously,
 * onto `canvas`), copied and encoded with WebCodecs at exactly `fps`, then written as a
 * seekable WebM (`muxWebm`): no frame skipped however slow the drawing, and the video lasts
 * exactly as long as the clip. The event loop runs between frames; `progress(done, of)` after
 * each. Null where WebCodecs cannot encode VP8 (then `recordCanvas` records in real time).
 */
export async function encodeFrames(
  canvas: HTMLCanvasElement,
  frames: number,
  fps: number,
  drawFrame: (frame: number) => void,
  progress: (done: number, of: number) => void,
): Promise<Recording | null> {
  const [width, height] = [canvas.width, canvas.height];
  const config = await vp8Config(width, height, fps);
  if (!config) return null;
  const mirror = document.createElement('canvas');
  mirror.width = width;
  mirror.height = height;
  const g = mirror.getContext('2d', { willReadFrequently: true });
  if (!g) throw new Error('no 2D canvas to record from');
  const encoded: EncodedFrame[] = [];
  let failure: Error | null = null;
  const encoder = new VideoEncoder({
    output: (chunk) => {
      const data = new Uint8Array(chunk.byteLength);
      chunk.copyTo(data);
      encoded.push({ data, timestampUs: chunk.timestamp, key: chunk.type === 'key' });
    },
    error: (e) => {
      failure = e instanceof Error ? e : new Error(String(e));
    },
  });
  encoder.configure(config);
  const frameUs = 1e6 / fps;
  try {
    for (let f = 0; f < frames && !failure; f++) {
      drawFrame(f);
      g.drawImage(canvas, 0, 0, width, height);
      const frame = new VideoFrame(mirror, { timestamp: Math.round(f * frameUs), duration: Math.round(frameUs) });
      // A key frame a second, so a player seeks within a second.
      encoder.encode(frame, { keyFrame: f % Math.max(1, Math.round(fps)) === 0 });
      frame.close();
      progress(f + 1, frames);
      // Let the encoder keep up, and the page answer input, between frames.
      do await new Promise((r) => setTimeout(r, 0));
      while (encoder.encodeQueueSize > 4 && !failure);
    }
    await encoder.flush();
  } finally {
    if (encoder.state !== 'closed') encoder.close();
  }
  if (failure) throw new Error(`video encoding failed: ${(failure as Error).message}`);
  encoded.sort((a, b) => a.timestampUs - b.timestampUs);
  const webm = muxWebm(encoded, width, height, fps, 'V_VP8');
  return {
    blob: new Blob([webm], { type: 'video/webm' }),
    format: { mimeType: 'video/webm;codecs=vp8', extension: 'webm' },
    durationMs: (frames * 1000) / fps,
    frames,
  };
}

/** A PNG of the canvas as `draw` leaves it: drawn and read in one task, so a WebGL canvas
 * (whose drawing buffer is cleared once shown) is read before it is cleared. */
export function canvasPng(canvas: HTMLCanvasElement, draw: () => void): Promise<Blob> {
  return new Promise((resolve, reject) => {
    draw();
    canvas.toBlob((b) => (b ? resolve(b) : reject(new Error('the canvas gave no image'))), 'image/png');
  });
}
