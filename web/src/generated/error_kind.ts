// Generated from crates/giraf-core/src/error.rs (`ErrorKind::typescript`); do not edit. The test
// `error::tests::the_page_error_kinds_are_the_rust_ones` keeps it equal.
/** What kind of failure an error from the wasm is (its `kind` property). */
export type ErrorKind = 'io' | 'gltf' | 'asset' | 'invalid_input' | 'render' | 'stopped' | 'device_lost' | 'internal';

export const ERROR_KINDS: readonly ErrorKind[] = ['io', 'gltf', 'asset', 'invalid_input', 'render', 'stopped', 'device_lost', 'internal'];
