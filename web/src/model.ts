// Loading the generative model in the page: the bundle in assets/model/ and MiniLM in
// models/minilm/ (extracted from the PyPI wheel at build time), handed to the wasm as bytes.
import type { GirafModel } from '../pkg/giraf.js';

type Wasm = typeof import('../pkg/giraf.js');

async function bytes(url: string): Promise<Uint8Array> {
  const res = await fetch(url);
  if (!res.ok) throw new Error(`${url}: HTTP ${res.status}`);
  return new Uint8Array(await res.arrayBuffer());
}

export async function loadModel(wasm: Wasm, base = '.'): Promise<GirafModel> {
  const files = await Promise.all([
    bytes(`${base}/assets/model/config.json`),
    bytes(`${base}/assets/model/stats.json`),
    bytes(`${base}/assets/model/denoiser.bpk`),
    bytes(`${base}/assets/model/start_pose.json`),
    bytes(`${base}/models/minilm/config.json`),
    bytes(`${base}/models/minilm/tokenizer.json`),
    bytes(`${base}/models/minilm/model.safetensors`),
    bytes(`${base}/assets/body.glb`),
  ]);
  const [config, stats, weights, start, tConfig, tTok, tWeights, body] = files;
  return wasm.GirafModel.new(config!, stats!, weights!, start!, tConfig!, tTok!, tWeights!, body!);
}

declare global {
  interface Window {
    /** Loads the model (tests and the generation UI call it). */
    __girafLoadModel?: () => Promise<GirafModel>;
  }
}
