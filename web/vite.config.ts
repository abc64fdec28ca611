// Vite config for the GIRAF viewer. The wasm module comes from `wasm-bindgen --target web
// --out-dir web/pkg` (see README); the page fetches `assets/...` which is the repo's assets/
// folder: served by a middleware in dev/preview and copied into dist/assets on build.
import { defineConfig, type Plugin } from 'vite';
import { createReadStream, cpSync, existsSync, statSync } from 'node:fs';
import { resolve, normalize, sep } from 'node:path';
import type { IncomingMessage, ServerResponse } from 'node:http';

const here = import.meta.dirname;
const repoAssets = resolve(here, '..', 'assets');

function serveRepoAssets(): Plugin {
  const handler = (req: IncomingMessage, res: ServerResponse, next: () => void): void => {
    const url = decodeURIComponent((req.url ?? '/').split('?')[0] ?? '/');
    const file = normalize(resolve(repoAssets, '.' + url));
    if (!file.startsWith(repoAssets + sep) || !existsSync(file) || !statSync(file).isFile()) {
      next();
      return;
    }
    const type = file.endsWith('.glb') ? 'model/gltf-binary' : file.endsWith('.json') ? 'application/json' : 'application/octet-stream';
    res.setHeader('Content-Type', type);
    res.setHeader('Cache-Control', 'no-cache');
    createReadStream(file).pipe(res);
  };
  return {
    name: 'giraf-serve-repo-assets',
    configureServer(server) {
      server.middlewares.use('/assets', handler);
    },
    configurePreviewServer(server) {
      server.middlewares.use('/assets', handler);
    },
    closeBundle() {
      if (existsSync(repoAssets)) {
        cpSync(repoAssets, resolve(here, 'dist', 'assets'), { recursive: true });
      }
    },
  };
}

export default defineConfig({
  base: './',
  plugins: [serveRepoAssets()],
  // Bundled JS/wasm go to dist/static so that dist/assets is free for the repo's assets.
  build: { assetsDir: 'static', target: 'es2022' },
  // The model worker (src/worker.ts) imports the wasm-bindgen module: an ES-module worker.
  worker: { format: 'es' },
  server: { port: 5173, strictPort: false, fs: { allow: ['..'] } },
  preview: { port: 4173 },
});
