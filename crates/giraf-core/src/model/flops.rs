//! Analytic multiply–add count of one denoiser call (2 FLOPs per multiply–add), for
//! `giraf bench sample`. Counts the matrix products (linear layers and attention); element-wise
//! work (norms, activations, FiLM's products) is a few percent and left out.
use super::config::{DenoiserConfig, OBJECT_GEOMETRY_DIM};

pub fn forward_flops(c: &DenoiserConfig, frames: usize) -> u64 {
    let l = c.layout();
    let (t, d, ff) = (frames as u64, c.d_model as u64, c.d_ff as u64);
    let n = t + DenoiserConfig::CONDITION_TOKENS as u64;
    let lin = |i: u64, o: u64, rows: u64| 2 * i * o * rows;
    let inputs = lin(2 * l.body_width() as u64 + 1, d, t)
        + lin(2 * l.object_width() as u64, d, t)
        + lin(d, d, 2)
        + lin(c.text_dim as u64, d, 1)
        + lin(c.object_shape_dim() as u64, d, 1)
        + lin(OBJECT_GEOMETRY_DIM as u64, d, 1);
    let per_layer = lin(d, 2 * d, t) // FiLM
        + 4 * lin(d, d, n) // q, k, v, out
        + 2 * 2 * n * n * d // scores and weighted sum
        + lin(d, ff, n) + lin(ff, d, n);
    inputs + c.n_layers as u64 * per_layer + lin(d, l.width() as u64, t)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The count's dominant part equals 2 × parameters × tokens for the linear layers.
    #[test]
    fn flops_scale_with_layers_and_frames() {
        let c = DenoiserConfig::paper(1024, 0, (0..32).collect());
        let a = forward_flops(&c, 60);
        let b = forward_flops(&DenoiserConfig { n_layers: 16, ..c.clone() }, 60);
        assert!(b > a && (b as f64) < 2.0 * a as f64);
        let per_layer_linear = 2 * (4 * 256 * 256 + 2 * 256 * 1024) as u64 * 63;
        assert!(a > 8 * per_layer_linear && a < 8 * per_layer_linear * 2, "{a}");
    }
}
