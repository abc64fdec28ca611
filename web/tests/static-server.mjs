// A tiny static file server for web/dist (no dependencies), used by scripts/serve.sh and by the
// browser test. Serves only files under `root`, on 127.0.0.1, with the MIME types the demo needs
// (application/wasm matters: WebAssembly.instantiateStreaming insists on it).
//
//   node web/tests/static-server.mjs [ROOT] [--port N] [--base /PATH/]   (ROOT defaults to web/dist)
//
// --base serves ROOT under a sub-path (e.g. /user/giraf/, as a project page on a static host
// would) and answers 404 outside it: the page must fetch only relative to where it is.
import { createServer } from 'node:http';
import { createReadStream, statSync } from 'node:fs';
import { extname, join, normalize, resolve, sep } from 'node:path';
import { fileURLToPath } from 'node:url';

const MIME = {
  '.html': 'text/html; charset=utf-8',
  '.js': 'text/javascript; charset=utf-8',
  '.mjs': 'text/javascript; charset=utf-8',
  '.css': 'text/css; charset=utf-8',
  '.json': 'application/json',
  '.map': 'application/json',
  '.wasm': 'application/wasm',
  '.wgsl': 'text/plain; charset=utf-8',
  '.txt': 'text/plain; charset=utf-8',
  '.glb': 'model/gltf-binary',
  '.gltf': 'model/gltf+json',
  '.bin': 'application/octet-stream',
  '.bpk': 'application/octet-stream',
  '.safetensors': 'application/octet-stream',
  '.png': 'image/png',
  '.jpg': 'image/jpeg',
  '.svg': 'image/svg+xml',
  '.ico': 'image/x-icon',
};

function fileFor(root, urlPath) {
  let p;
  try {
    p = decodeURIComponent(urlPath.split('?')[0].split('#')[0]);
  } catch {
    return null;
  }
  const full = normalize(join(root, p));
  if (full !== root && !full.startsWith(root + sep)) return null;
  try {
    const st = statSync(full);
    if (st.isDirectory()) return fileFor(root, join(p, 'index.html'));
    if (st.isFile()) return { path: full, size: st.size };
  } catch {}
  return null;
}

/** Serve `root` on 127.0.0.1:`port` (0 = any free port). Resolves to { server, url }. */
export function serveStatic(root, { port = 0, host = '127.0.0.1', quiet = true, base = '/' } = {}) {
  root = resolve(root);
  if (!base.startsWith('/') || !base.endsWith('/')) throw new Error(`base ${base} must start and end with /`);
  statSync(join(root, 'index.html')); // throws early when the page was not built
  const server = createServer((req, res) => {
    const inside = req.url.startsWith(base);
    const rel = inside ? '/' + req.url.slice(base.length) : null;
    const f = (req.method === 'GET' || req.method === 'HEAD') && rel !== null ? fileFor(root, rel) : null;
    if (!quiet) console.log(`${req.method} ${req.url} ${f ? 200 : 404}`);
    if (!f && (req.url === '/favicon.ico' || req.url === base + 'favicon.ico')) {
      res.writeHead(204); // no icon; keeps a 404 out of the console
      res.end();
      return;
    }
    if (!f) {
      res.writeHead(404, { 'content-type': 'text/plain' });
      res.end('not found\n');
      return;
    }
    res.writeHead(200, {
      'content-type': MIME[extname(f.path).toLowerCase()] ?? 'application/octet-stream',
      'content-length': f.size,
      'cache-control': 'no-cache',
    });
    if (req.method === 'HEAD') res.end();
    else createReadStream(f.path).pipe(res);
  });
  return new Promise((ok, fail) => {
    server.once('error', fail);
    server.listen(port, host, () => {
      server.off('error', fail);
      ok({ server, url: `http://${host}:${server.address().port}${base}` });
    });
  });
}

if (process.argv[1] && resolve(process.argv[1]) === fileURLToPath(import.meta.url)) {
  const args = process.argv.slice(2);
  let root = fileURLToPath(new URL('../dist', import.meta.url));
  let port = 8080;
  let base = '/';
  for (let i = 0; i < args.length; i++) {
    if (args[i] === '--port') port = Number(args[++i]);
    else if (args[i] === '--base') base = args[++i];
    else root = args[i];
  }
  // Try the requested port, then the next few if it is taken.
  for (let p = port; ; p++) {
    try {
      const { url } = await serveStatic(root, { port: p, quiet: false, base });
      console.log(`GIRAF demo: ${url}  (serving ${resolve(root)}; Ctrl-C to stop)`);
      break;
    } catch (e) {
      if (e.code !== 'EADDRINUSE' || p >= port + 20 || port === 0) throw e;
    }
  }
}
