// Chrome's MediaRecorder writes a WebM made for live streaming: the Segment's size is "unknown"
// and its Info has no Duration, so a saved recording shows no length and cannot be seeked in
// most players (the video element reports an infinite duration). `withDuration` adds the
// Duration element to Info; nothing else in such a file points at byte offsets (no SeekHead,
// no Cues), so inserting it moves nothing that is referenced. A file it does not understand is
// returned as it was.

const EBML = 0x1a45dfa3;
const SEGMENT = 0x18538067;
const INFO = 0x1549a966;
const SEEK_HEAD = 0x114d9b74;
const CUES = 0x1c53bb6b;
const TIMECODE_SCALE = 0x2ad7b1;
const DURATION = 0x4489;

interface Vint {
  /** Bytes the number takes. */
  len: number;
  value: number;
  /** All value bits set: the "unknown size" marker. */
  unknown: boolean;
}

/** An EBML variable-size integer at `at`; the marker bit is kept for IDs (`keepMarker`). */
function vint(b: Uint8Array, at: number, keepMarker: boolean): Vint | null {
  if (at >= b.length) return null;
  const first = b[at]!;
  let len = 1;
  let mask = 0x80;
  while (len <= 8 && !(first & mask)) {
    len += 1;
    mask >>= 1;
  }
  if (len > 8 || at + len > b.length) return null;
  let value = keepMarker ? first : first & (mask - 1);
  let unknown = (first & (mask - 1)) === mask - 1;
  for (let i = 1; i < len; i++) {
    value = value * 256 + b[at + i]!;
    unknown &&= b[at + i] === 0xff;
  }
  return { len, value, unknown };
}

interface Element {
  id: number;
  /** Offset of the element's first byte, of its size field, and of its data. */
  start: number;
  sizeAt: number;
  dataAt: number;
  size: Vint;
}

function element(b: Uint8Array, at: number): Element | null {
  const id = vint(b, at, true);
  if (!id) return null;
  const size = vint(b, at + id.len, false);
  if (!size) return null;
  return { id: id.value, start: at, sizeAt: at + id.len, dataAt: at + id.len + size.len, size };
}

/** `value` as an EBML size of exactly `len` bytes, or null when it does not fit. */
function sizeBytes(value: number, len: number): Uint8Array | null {
  if (value >= 2 ** (7 * len) - 1) return null;
  const out = new Uint8Array(len);
  let v = value;
  for (let i = len - 1; i >= 0; i--) {
    out[i] = v % 256;
    v = Math.floor(v / 256);
  }
  out[0]! |= 0x80 >> (len - 1);
  return out;
}

/** The WebM with a Duration of `durationMs` in its Info (or as it was, if it has one). */
export function withDuration(webm: Uint8Array<ArrayBuffer>, durationMs: number): Uint8Array<ArrayBuffer> {
  const header = element(webm, 0);
  if (!header || header.id !== EBML || header.size.unknown) return webm;
  const segment = element(webm, header.dataAt + header.size.value);
  if (!segment || segment.id !== SEGMENT) return webm;
  const segmentEnd = segment.size.unknown ? webm.length : segment.dataAt + segment.size.value;
  let info: Element | null = null;
  for (let at = segment.dataAt; at < segmentEnd; ) {
    const e = element(webm, at);
    if (!e || e.size.unknown) break;
    if (e.id === SEEK_HEAD || e.id === CUES) return webm;
    if (e.id === INFO) {
      info = e;
      break;
    }
    at = e.dataAt + e.size.value;
  }
  if (!info) return webm;
  const infoEnd = info.dataAt + info.size.value;
  let timecodeScale = 1_000_000;
  for (let at = info.dataAt; at < infoEnd; ) {
    const e = element(webm, at);
    if (!e) return webm;
    if (e.id === DURATION) return webm;
    if (e.id === TIMECODE_SCALE) {
      timecodeScale = 0;
      for (let i = 0; i < e.size.value; i++) timecodeScale = timecodeScale * 256 + webm[e.dataAt + i]!;
    }
    at = e.dataAt + e.size.value;
  }
  // Duration: ID 0x4489, size 8, a big-endian float64 in timecode units.
  const duration = new Uint8Array(11);
  duration.set([0x44, 0x89, 0x88]);
  new DataView(duration.buffer).setFloat64(3, (durationMs * 1e6) / timecodeScale);
  const infoSize = sizeBytes(info.size.value + duration.length, info.size.len);
  if (!infoSize) return webm;
  let segmentSize: Uint8Array | null = null;
  if (!segment.size.unknown) {
    segmentSize = sizeBytes(segment.size.value + duration.length, segment.size.len);
    if (!segmentSize) return webm;
  }
  const out = new Uint8Array(webm.length + duration.length);
  out.set(webm.subarray(0, infoEnd));
  out.set(duration, infoEnd);
  out.set(webm.subarray(infoEnd), infoEnd + duration.length);
  out.set(infoSize, info.sizeAt);
  if (segmentSize) out.set(segmentSize, segment.sizeAt);
  return out;
}

// ---- a WebM writer for frames encoded with WebCodecs ----

/** One encoded video frame: its bytes, presentation time and whether it is a key frame. */
export interface EncodedFrame {
  data: Uint8Array<ArrayBuffer>;
  timestampUs: number;
  key: boolean;
}

function concat(parts: Uint8Array[]): Uint8Array<ArrayBuffer> {
  const out = new Uint8Array(parts.reduce((n, p) => n + p.length, 0));
  let at = 0;
  for (const p of parts) {
    out.set(p, at);
    at += p.length;
  }
  return out;
}

/** An element ID's bytes (IDs keep their marker bits: 0x1A45DFA3 is four bytes). */
function idBytes(id: number): Uint8Array {
  const out: number[] = [];
  for (let v = id; v > 0; v = Math.floor(v / 256)) out.unshift(v % 256);
  return new Uint8Array(out);
}

/** A data size in the fewest bytes EBML allows. */
function sizeOf(n: number): Uint8Array {
  for (let len = 1; len <= 8; len++) {
    const b = sizeBytes(n, len);
    if (b) return b;
  }
  throw new Error(`EBML size ${n} too large`);
}

function el(id: number, ...children: Uint8Array[]): Uint8Array {
  const data = concat(children);
  return concat([idBytes(id), sizeOf(data.length), data]);
}

function uintEl(id: number, value: number): Uint8Array {
  const bytes: number[] = [];
  for (let v = value; v > 0 || bytes.length === 0; v = Math.floor(v / 256)) bytes.unshift(v % 256);
  return el(id, new Uint8Array(bytes));
}

function floatEl(id: number, value: number): Uint8Array {
  const b = new Uint8Array(8);
  new DataView(b.buffer).setFloat64(0, value);
  return el(id, b);
}

function stringEl(id: number, value: string): Uint8Array {
  return el(id, new TextEncoder().encode(value));
}

// Element IDs used below beside the named ones (Matroska/WebM spec): EBML header 4286 version,
// 42F7 read version, 42F2 max ID length, 42F3 max size length, 4282 doc type, 4287/4285 doc
// type (read) version; Info 4D80 muxing app, 5741 writing app; Tracks AE entry, D7 number,
// 73C5 UID, 83 type (1 = video), 86 codec ID, 23E383 default duration (ns), E0 video with B0/BA
// pixel width/height; Cluster E7 timecode, A3 SimpleBlock; Cues BB point, B3 time, B7 position
// with F7 track and F1 cluster position.
/**
 * A seekable WebM of `frames` (in presentation order, the first a key frame): one cluster per
 * key frame, cues pointing at each, and the duration of `frames.length` frames at `fps`.
 * `codecId` is Matroska's ("V_VP8", "V_VP9").
 */
export function muxWebm(frames: EncodedFrame[], width: number, height: number, fps: number, codecId: string): Uint8Array<ArrayBuffer> {
  if (frames.length === 0 || !frames[0]!.key) throw new Error('a WebM needs frames, the first a key frame');
  const ms = (us: number): number => Math.round(us / 1000);
  const header = el(EBML, uintEl(0x4286, 1), uintEl(0x42f7, 1), uintEl(0x42f2, 4), uintEl(0x42f3, 8), stringEl(0x4282, 'webm'), uintEl(0x4287, 2), uintEl(0x4285, 2));
  const info = el(INFO, uintEl(TIMECODE_SCALE, 1_000_000), floatEl(DURATION, (frames.length * 1000) / fps), stringEl(0x4d80, 'giraf'), stringEl(0x5741, 'giraf'));
  const video = el(0xe0, uintEl(0xb0, width), uintEl(0xba, height));
  const tracks = el(0x1654ae6b, el(0xae, uintEl(0xd7, 1), uintEl(0x73c5, 1), uintEl(0x83, 1), stringEl(0x86, codecId), uintEl(0x23e383, Math.round(1e9 / fps)), video));
  // Clusters, each starting at a key frame; block times are relative to the cluster's (int16 ms).
  const clusters: { time: number; bytes: Uint8Array }[] = [];
  let blocks: Uint8Array[] = [];
  let clusterTime = 0;
  const close = (): void => {
    if (blocks.length) clusters.push({ time: clusterTime, bytes: el(0x1f43b675, uintEl(0xe7, clusterTime), ...blocks) });
    blocks = [];
  };
  for (const f of frames) {
    const t = ms(f.timestampUs);
    if (f.key || t - clusterTime > 30_000) {
      close();
      clusterTime = t;
    }
    const head = new Uint8Array(4);
    head[0] = 0x81; // track 1
    new DataView(head.buffer).setInt16(1, t - clusterTime);
    head[3] = f.key ? 0x80 : 0x00;
    blocks.push(el(0xa3, head, f.data));
  }
  close();
  // Cue positions count from the Segment's data; the cues come after the clusters.
  let position = info.length + tracks.length;
  const points: Uint8Array[] = [];
  for (const c of clusters) {
    points.push(el(0xbb, uintEl(0xb3, c.time), el(0xb7, uintEl(0xf7, 1), uintEl(0xf1, position))));
    position += c.bytes.length;
  }
  const cues = el(CUES, ...points);
  const segment = el(SEGMENT, info, tracks, ...clusters.map((c) => c.bytes), cues);
  return concat([header, segment]);
}
