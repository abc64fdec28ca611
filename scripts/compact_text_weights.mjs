// node scripts/compact_text_weights.mjs IN.safetensors OUT.safetensors
// Writes the compact form of a text-encoder checkpoint (i8 matrices with per-row scales,
// crates/giraf-core/src/text/compact.rs) with the crate's own code, run from the page's wasm build (web/pkg), so
// the page ships exactly what the native loader is tested on. Writes OUT atomically.
import { readFileSync, renameSync, writeFileSync } from 'node:fs';
import { dirname, join } from 'node:path';
import { fileURLToPath } from 'node:url';

const [input, output] = process.argv.slice(2);
if (!input || !output) {
  console.error('usage: node scripts/compact_text_weights.mjs IN.safetensors OUT.safetensors');
  process.exit(2);
}
const pkg = join(dirname(fileURLToPath(import.meta.url)), '..', 'web', 'pkg');
const wasm = await import(join(pkg, 'giraf.js'));
wasm.initSync({ module: readFileSync(join(pkg, 'giraf_bg.wasm')) });
const source = readFileSync(input);
const compact = wasm.compact_text_weights(source, input);
writeFileSync(`${output}.tmp`, compact);
renameSync(`${output}.tmp`, output);
console.error(`${output}: ${source.length} → ${compact.length} bytes`);
