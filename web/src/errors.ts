// Errors by kind, never by message: the wasm's errors carry a `kind` (src/error.rs,
// `ErrorKind`; the list below is generated from it), the worker posts it beside the message,
// and the page decides what a failure means from it alone.
import { ERROR_KINDS, type ErrorKind } from './generated/error_kind';

export type { ErrorKind };

/** An Error with the kind the wasm gave it. */
export type KindedError = Error & { kind: ErrorKind };

/** The kind of `e`: the wasm's own, or 'internal' for anything else (a browser exception). */
export function errorKind(e: unknown): ErrorKind {
  const kind = typeof e === 'object' && e !== null ? (e as { kind?: unknown }).kind : undefined;
  return ERROR_KINDS.includes(kind as ErrorKind) ? (kind as ErrorKind) : 'internal';
}

/** A new Error of `kind` (the page's side of an error the worker posted). */
export function kindedError(kind: ErrorKind, message: string): KindedError {
  return Object.assign(new Error(message), { kind });
}

export function describe(e: unknown): string {
  if (e instanceof Error) return e.message;
  return String(e);
}
