//! A pre-norm transformer encoder layer, numerically burn-nn's `TransformerEncoderLayer` with
//! `norm_first = true` and GELU, with the same parameter names (so checkpoints of either load
//! into the other) but with the seeded dropout of [`super::dropout`] and one fused
//! query/key/value projection.
//!
//! Why not burn-nn's: its dropout uses the backend's global generator (see `dropout.rs`), and
//! its three separate projections are three small matrix products where one three-times-wider
//! product keeps the CPU's gemm busier (forward and backward).
use burn::module::Module;
use burn::nn::{LayerNorm, LayerNormConfig, Linear, LinearConfig};
use burn::tensor::{Device, Tensor};

use super::activation::{gelu, softmax};
use super::dropout::{dropout, DropoutKind, DropoutSeed, DropoutSite};

/// Multi-head self-attention; field names follow burn-nn's `MultiHeadAttention`.
#[derive(Module, Debug)]
pub struct SelfAttention {
    pub query: Linear,
    pub key: Linear,
    pub value: Linear,
    pub output: Linear,
    pub n_heads: usize,
}

/// The position-wise feed-forward block; field names follow burn-nn's.
#[derive(Module, Debug)]
pub struct FeedForward {
    pub linear_inner: Linear,
    pub linear_outer: Linear,
}

#[derive(Module, Debug)]
pub struct EncoderLayer {
    pub mha: SelfAttention,
    pub pwff: FeedForward,
    /// Before the feed-forward block (burn-nn's naming: `norm_2` is the attention's).
    pub norm_1: LayerNorm,
    /// Before the attention.
    pub norm_2: LayerNorm,
    pub dropout: f64,
    pub index: usize,
}

/// Shape of one layer.
#[derive(Clone, Copy, Debug)]
pub struct EncoderLayerConfig {
    pub d_model: usize,
    pub d_ff: usize,
    pub n_heads: usize,
    pub dropout: f64,
}

impl EncoderLayerConfig {
    /// `index` names the layer's dropout masks.
    pub fn init(&self, index: usize, device: &Device) -> EncoderLayer {
        // burn-nn's attention initialiser, so fresh networks start where burn-nn's did.
        let attention_init =
            burn::nn::Initializer::KaimingUniform { gain: 1.0 / 3f64.sqrt(), fan_out_only: false };
        let proj = || {
            LinearConfig::new(self.d_model, self.d_model)
                .with_initializer(attention_init.clone())
                .init(device)
        };
        EncoderLayer {
            mha: SelfAttention {
                query: proj(),
                key: proj(),
                value: proj(),
                output: proj(),
                n_heads: self.n_heads,
            },
            pwff: FeedForward {
                linear_inner: LinearConfig::new(self.d_model, self.d_ff).init(device),
                linear_outer: LinearConfig::new(self.d_ff, self.d_model).init(device),
            },
            norm_1: LayerNormConfig::new(self.d_model).init(device),
            norm_2: LayerNormConfig::new(self.d_model).init(device),
            dropout: self.dropout,
            index,
        }
    }
}

fn linear_bias(l: &Linear) -> Tensor<1> {
    l.bias.as_ref().expect("attention projections have a bias").val()
}

impl SelfAttention {
    /// # Shapes
    /// - `x`: `[B, S, d]` → `[B, S, d]`
    fn forward(&self, x: Tensor<3>, p: f64, seed: Option<DropoutSeed>, layer: usize) -> Tensor<3> {
        let [b, s, d] = x.dims();
        let (h, dk) = (self.n_heads, d / self.n_heads);
        let w = Tensor::cat(
            vec![self.query.weight.val(), self.key.weight.val(), self.value.weight.val()],
            1,
        ); // [d, 3d]
        let bias = Tensor::cat(
            vec![linear_bias(&self.query), linear_bias(&self.key), linear_bias(&self.value)],
            0,
        );
        // burn's `linear` folds the batch into the rows, so the weight's gradient is one
        // `[d, B·S] × [B·S, 3d]` product; a broadcast `matmul` would make B small ones and sum.
        let qkv = burn::tensor::module::linear(x, w, Some(bias)); // [B, S, 3d]
        let heads =
            |i: usize| qkv.clone().narrow(2, i * d, d).reshape([b, s, h, dk]).swap_dims(1, 2); // [B, h, S, dk]
        let (q, k, v) = (heads(0), heads(1), heads(2));
        let scores = q.matmul(k.transpose()).div_scalar((dk as f32).sqrt());
        let weights = dropout(
            softmax(scores, 3),
            p,
            seed,
            DropoutSite { layer, kind: DropoutKind::AttentionWeights },
        );
        let context = weights.matmul(v).swap_dims(1, 2).reshape([b, s, d]);
        self.output.forward(context)
    }
}

impl EncoderLayer {
    /// # Shapes
    /// - `x`: `[B, S, d_model]` → `[B, S, d_model]`
    pub fn forward(&self, x: Tensor<3>, seed: Option<DropoutSeed>) -> Tensor<3> {
        let (p, i) = (self.dropout, self.index);
        let a = self.mha.forward(self.norm_2.forward(x.clone()), p, seed, i);
        let x =
            x + dropout(a, p, seed, DropoutSite { layer: i, kind: DropoutKind::AttentionOutput });
        let inner = gelu(self.pwff.linear_inner.forward(self.norm_1.forward(x.clone())));
        let inner =
            dropout(inner, p, seed, DropoutSite { layer: i, kind: DropoutKind::FeedForwardInner });
        let f = self.pwff.linear_outer.forward(inner);
        x + dropout(f, p, seed, DropoutSite { layer: i, kind: DropoutKind::FeedForwardOutput })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::module::Param;
    use burn::nn::transformer::{TransformerEncoderConfig, TransformerEncoderLayer};
    use burn::tensor::Distribution;

    /// Without dropout the layer is burn-nn's pre-norm layer: same weights, same outputs, and
    /// burn-nn's weights load into it by name.
    #[test]
    fn equals_burn_nn_pre_norm_layer() {
        let device = Device::flex();
        let (d, ff, heads) = (16, 40, 4);
        let reference = TransformerEncoderLayer::new(
            &TransformerEncoderConfig::new(d, ff, heads, 1).with_dropout(0.0).with_norm_first(true),
            &device,
        );
        let mut ours = EncoderLayerConfig { d_model: d, d_ff: ff, n_heads: heads, dropout: 0.1 }
            .init(0, &device);
        // Give the norms non-trivial parameters so a swapped norm_1 / norm_2 would show.
        let rand = |dims: [usize; 1]| {
            Param::from_tensor(Tensor::<1>::random(dims, Distribution::Normal(1.0, 0.3), &device))
        };
        let mut reference = reference;
        reference.norm_1.gamma = rand([d]);
        reference.norm_2.gamma = rand([d]);
        let bytes = crate::model::bundle::weights_bytes(&reference, "reference layer").unwrap();
        crate::model::bundle::load_weights(&mut ours, bytes, "reference layer").unwrap();
        let x = Tensor::<3>::random([3, 7, d], Distribution::Normal(0.0, 1.0), &device);
        let expect = reference.forward(x.clone(), None, None);
        let got = ours.forward(x, None);
        let diff = (expect - got).abs().max().into_scalar::<f32>();
        assert!(diff < 1e-5, "{diff}");
    }

    /// With a seed, dropout changes the output, deterministically, and window b's output
    /// depends only on window b's masks (a split batch computes the same).
    #[test]
    fn seeded_dropout_is_deterministic_and_per_window() {
        let device = Device::flex();
        let layer =
            EncoderLayerConfig { d_model: 8, d_ff: 16, n_heads: 2, dropout: 0.2 }.init(0, &device);
        let x = Tensor::<3>::random([3, 5, 8], Distribution::Normal(0.0, 1.0), &device);
        let seed = DropoutSeed { seed: 5, first_window: 0 };
        let a = layer.forward(x.clone(), Some(seed)).into_data().try_to_vec::<f32>().unwrap();
        let b = layer.forward(x.clone(), Some(seed)).into_data().try_to_vec::<f32>().unwrap();
        assert_eq!(a, b);
        let plain = layer.forward(x.clone(), None).into_data().try_to_vec::<f32>().unwrap();
        assert_ne!(a, plain);
        let tail = layer
            .forward(x.narrow(0, 1, 2), Some(DropoutSeed { seed: 5, first_window: 1 }))
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        let worst = a[40..].iter().zip(&tail).map(|(p, q)| (p - q).abs()).fold(0.0f32, f32::max);
        assert!(worst < 1e-5, "{worst}");
    }
}
