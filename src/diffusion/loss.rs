//! The training objective: the denoiser predicts x0 and is scored by a masked, per-group mean
//! squared error against the clean motion.
//!
//! Why x0 and not ε: every downstream consumer works on the clean motion — the loss masks
//! (object-centric channels only count on interaction frames), prefix inpainting during
//! sampling, and diffusion noise optimisation, whose contact and collision losses are taken on
//! the final x̂0 and differentiated back to the noise. Predicting x0 (as MDM does) gives those a
//! direct handle; with ε they would go through 1/√ᾱ, which explodes at the noisiest steps.
use burn::tensor::Tensor;
use serde::{Deserialize, Serialize};

use crate::model::layout::{Group, MotionLayout};

/// Per-group weights: each group's loss is a mean over its own channels, so a group's weight
/// does not depend on how many channels it has (hand distances are 12·M wide, the object state 1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LossWeights {
    pub root_translation: f32,
    pub rotations_6d: f32,
    pub effectors: f32,
    pub object_state: f32,
    pub locomotion: f32,
    pub hand_distances: f32,
    pub contacts: f32,
}

impl Default for LossWeights {
    fn default() -> Self {
        Self { root_translation: 1.0, rotations_6d: 1.0, effectors: 1.0, object_state: 1.0, locomotion: 0.25, hand_distances: 0.5, contacts: 0.5 }
    }
}

impl LossWeights {
    pub fn weight(&self, g: Group) -> f32 {
        match g {
            Group::RootTranslation => self.root_translation,
            Group::Rotations6d => self.rotations_6d,
            Group::Effectors => self.effectors,
            Group::ObjectState => self.object_state,
            Group::Locomotion => self.locomotion,
            Group::HandDistances => self.hand_distances,
            Group::Contacts => self.contacts,
        }
    }
}

/// Frame masks the loss needs (1.0 = counts).
pub struct LossMasks {
    /// Frames that belong to the window (padding is 0): `[B, T, 1]`.
    pub valid: Tensor<3>,
    /// Interaction frames of windows with an object: `[B, T, 1]`.
    pub interaction: Tensor<3>,
    /// Windows with an object: `[B, 1, 1]`.
    pub has_object: Tensor<3>,
}

/// Weighted sum of per-group masked MSEs, and the per-group values (for logging) as tensors.
///
/// # Shapes
/// - `predicted`, `target`: `[B, T, W]`
pub fn x0_loss(layout: &MotionLayout, weights: &LossWeights, predicted: Tensor<3>, target: Tensor<3>, masks: &LossMasks) -> (Tensor<1>, Vec<(Group, Tensor<1>)>) {
    let [b, t, _] = predicted.dims();
    let sq = (predicted - target).powi_scalar(2);
    let mut total: Option<Tensor<1>> = None;
    let mut parts = Vec::new();
    for g in Group::ALL {
        let ch = layout.group(g);
        if ch.len == 0 {
            // The baselines' layouts have no object-centric channels.
            continue;
        }
        let w = weights.weight(g);
        let mask = match g {
            Group::HandDistances | Group::Contacts => masks.interaction.clone() * masks.valid.clone(),
            Group::ObjectState => masks.has_object.clone().expand([b, t, 1]) * masks.valid.clone(),
            _ => masks.valid.clone(),
        };
        let per_frame = sq.clone().narrow(2, ch.offset, ch.len).mean_dim(2); // [B, T, 1]
        let denom = mask.clone().sum().clamp_min(1.0);
        let l = (per_frame * mask).sum() / denom;
        parts.push((g, l.clone()));
        if w != 0.0 {
            let wl = l * w;
            total = Some(match total {
                Some(x) => x + wl,
                None => wl,
            });
        }
    }
    (total.expect("at least one loss weight is non-zero"), parts)
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::{Device, TensorData};

    /// The masked loss equals a brute-force loop over frames and channels.
    #[test]
    fn masked_group_loss_matches_brute_force() {
        let device = Device::flex();
        let layout = MotionLayout::new(2);
        let (b, t, w) = (2, 3, layout.width());
        let p: Vec<f32> = (0..b * t * w).map(|i| ((i * 37) % 11) as f32 * 0.1).collect();
        let q: Vec<f32> = (0..b * t * w).map(|i| ((i * 13) % 7) as f32 * 0.2).collect();
        let inter = vec![1.0f32, 0.0, 1.0, 0.0, 0.0, 1.0];
        let has = vec![1.0f32, 0.0];
        let masks = LossMasks {
            valid: Tensor::ones([b, t, 1], &device),
            interaction: Tensor::from_data(TensorData::new(inter.clone(), [b, t, 1]), &device),
            has_object: Tensor::from_data(TensorData::new(has.clone(), [b, 1, 1]), &device),
        };
        let weights = LossWeights::default();
        let (total, _) = x0_loss(&layout, &weights, Tensor::from_data(TensorData::new(p.clone(), [b, t, w]), &device), Tensor::from_data(TensorData::new(q.clone(), [b, t, w]), &device), &masks);
        let mut expect = 0.0f64;
        for g in Group::ALL {
            let ch = layout.group(g);
            let (mut num, mut den) = (0.0f64, 0.0f64);
            for bi in 0..b {
                for ti in 0..t {
                    let m = match g {
                        Group::HandDistances | Group::Contacts => inter[bi * t + ti],
                        Group::ObjectState => has[bi],
                        _ => 1.0,
                    } as f64;
                    let mut s = 0.0;
                    for c in ch.range() {
                        let i = (bi * t + ti) * w + c;
                        s += ((p[i] - q[i]) as f64).powi(2);
                    }
                    num += m * s / ch.len as f64;
                    den += m;
                }
            }
            expect += weights.weight(g) as f64 * num / den.max(1.0);
        }
        let got = total.into_scalar::<f32>() as f64;
        assert!((got - expect).abs() < 1e-4 * expect.max(1.0), "{got} vs {expect}");
    }
}
