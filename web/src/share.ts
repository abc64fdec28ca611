// One generation's inputs, exactly as the crate's `Request` reads them (serde, unknown fields
// refused): read from the page's inputs, written into and read back from the share link (the
// crate serialises and checks both ways), and filled back into the inputs.
import { el, warn, describe } from './page';
import { errorKind } from './errors';

import type { Request } from './generated/Request';

export type { Request };

/** A catalog name, or "upload:<file name>" for an object the person uploaded. */
export type ObjectName = string;

export type Shared = Partial<Request>;

/** What the share functions need of the wasm module. */
export interface ShareCodec {
  share_fragment(request_json: string): string;
  request_from_share_fragment(fragment: string): string;
  dno_settings_with_iterations(iterations: number): string;
}

/** DNO's iterations when the box is left alone (`DnoConfig::default`): the request then says
 * only `dno: {}`. */
export const DEFAULT_DNO_ITERATIONS = 40;

/** The crate's codec, for the DNO settings of a changed iteration count. */
let codec: ShareCodec | null = null;
export const useCodec = (c: ShareCodec): void => {
  codec = c;
};

const num = (id: string): HTMLInputElement => el<HTMLInputElement>(id);

/** The request the page's inputs describe now. */
export function readRequest(): Request {
  const r: Request = {
    prompt: el<HTMLInputElement>('prompt').value.trim(),
    object: el<HTMLSelectElement>('object').value as ObjectName,
    placement: { x: Number(num('pos-x').value), z: Number(num('pos-z').value), yaw_deg: Number(num('yaw').value) },
    scale: Number(num('scale').value), state: Number(num('state').value), distance: Number(num('distance').value), seed: Math.max(0, Math.floor(Number(num('seed').value))),
    steps: Math.floor(Number(num('steps').value)), windows: Math.floor(Number(num('windows').value)),
    guidance: Number(num('guidance').value),
  };
  if (num('dno').checked) {
    const n = Math.floor(Number(num('dno-iterations').value));
    r.dno = n === DEFAULT_DNO_ITERATIONS || !codec ? {} : (JSON.parse(codec.dno_settings_with_iterations(n)) as NonNullable<Request['dno']>);
  }
  return r;
}

/** The share link's fragment for `r` (`Request::share_fragment`). */
export const toHash = (codec: ShareCodec, r: Request): string => '#' + codec.share_fragment(JSON.stringify(r));

/** The request in the page's link, if it has one the crate accepts. An uploaded object cannot
 * travel in a link: `isCatalog` tells which objects can, and the page's default stands in. */
export function fromHash(codec: ShareCodec, isCatalog: (name: string | null) => boolean): Shared | null {
  if (location.hash.length < 2) return null;
  try {
    const r = JSON.parse(codec.request_from_share_fragment(location.hash)) as Shared;
    if (!isCatalog(r.object ?? null)) delete r.object;
    return r;
  } catch (e) {
    warn(`share link not used (${errorKind(e)}): ${describe(e)}`);
    return null;
  }
}

/** Fills the inputs a shared request names (the object is the caller's: it must load). */
export function fillInputs(shared: Shared): void {
  const set = (id: string, v: number | undefined): void => {
    if (v !== undefined) num(id).value = String(v);
  };
  if (shared.prompt) el<HTMLInputElement>('prompt').value = shared.prompt;
  set('pos-x', shared.placement?.x); set('pos-z', shared.placement?.z); set('yaw', shared.placement?.yaw_deg); set('scale', shared.scale);
  set('distance', shared.distance); set('seed', shared.seed); set('steps', shared.steps); set('windows', shared.windows); set('guidance', shared.guidance);
  if (shared.state !== undefined) num('state').value = String(shared.state);
  num('dno').checked = !!shared.dno;
  const stages = shared.dno?.stages;
  num('dno-iterations').value = String(stages ? stages.reduce((n, s) => n + s.iterations, 0) : DEFAULT_DNO_ITERATIONS);
}
