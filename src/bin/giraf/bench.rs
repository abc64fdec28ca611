//! `giraf bench sample`: the printing of the sampling benchmark.
use std::path::Path;

use burn::tensor::Device;
use giraf::model::ModelBundle;
use giraf::Result;

pub fn bench(model: &Path, steps: Option<usize>, repeat: usize) -> Result<()> {
    let t = giraf::bench::sampling(model, Path::new("assets/body.glb"), steps, repeat)?;
    let bundle = ModelBundle::load_dir(model, &Device::flex())?;
    let d = &bundle.config.denoiser;
    let calls = if t.guided { 2 } else { 1 };
    let call_flops = giraf::model::flops::forward_flops(d, d.window_frames) as f64;
    println!(
        "model {}: {} parameters, {} layers, d_model {}, window {} frames; {:.1} MFLOP per denoiser call, {calls} calls per step (guidance {}) = {:.1} MFLOP per DDIM step",
        model.display(),
        t.parameters,
        d.n_layers,
        d.d_model,
        d.window_frames,
        call_flops / 1e6,
        bundle.config.diffusion.guidance_scale,
        call_flops * calls as f64 / 1e6
    );
    println!("one window, {} DDIM steps on the native CPU (flex): median {:.2} s over {} runs ({:.1} ms per step)", t.steps, t.median_secs, t.repeats, t.step_ms());
    Ok(())
}
