// Run the Khronos glTF validator (npm gltf-validator) on glTF/GLB files.
//
//   node web/tests/validate_gltf.mjs FILE...   prints "<numErrors> <numWarnings> FILE" per file
//                                                and the errors; exits 1 if any file has errors.
import { readFile } from 'node:fs/promises';
import { basename, resolve } from 'node:path';
import { fileURLToPath } from 'node:url';
import { createRequire } from 'node:module';

const require = createRequire(import.meta.url);
let validator;
try {
  validator = require('gltf-validator');
} catch {
  throw new Error('gltf-validator is not installed in web/node_modules: run scripts/test.sh');
}

/** Validate one file; resolves to the validator's report (report.issues.numErrors etc.). */
export async function validateFile(path) {
  const bytes = new Uint8Array(await readFile(path));
  return validator.validateBytes(bytes, {
    uri: basename(path),
    maxIssues: 0, // 0 = no limit
    externalResourceFunction: async (uri) =>
      new Uint8Array(await readFile(resolve(path, '..', decodeURIComponent(uri)))),
  });
}

/** The error-severity messages of a report, one line each. */
export function errorLines(report) {
  return report.issues.messages
    .filter((m) => m.severity === 0)
    .map((m) => `${m.code} ${m.pointer ?? ''}: ${m.message}`);
}

if (process.argv[1] && resolve(process.argv[1]) === fileURLToPath(import.meta.url)) {
  let bad = 0;
  for (const f of process.argv.slice(2)) {
    const r = await validateFile(f);
    console.log(`${r.issues.numErrors} ${r.issues.numWarnings} ${f}`);
    for (const l of errorLines(r)) console.log(`  ${l}`);
    if (r.issues.numErrors > 0) bad++;
  }
  process.exit(bad ? 1 : 0);
}
