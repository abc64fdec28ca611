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
/// A weight a config leaves out takes its default (below), so adding a loss term never breaks
/// a saved config; a misspelt one is refused.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LossWeights {
    pub root_translation: f32,
    pub rotations_6d: f32,
    pub effectors: f32,
    pub object_state: f32,
    pub locomotion: f32,
    pub hand_distances: f32,
    pub contacts: f32,
    /// Velocity term (MDM's geometric loss, in normalised units): the squared error of the
    /// frame-to-frame change of every kinematic group (`Group::is_kinematic`), each group a mean
    /// over its channels, the groups averaged. Off by default (configs written before it read
    /// as 0).
    pub velocity: f32,
}

impl Default for LossWeights {
    fn default() -> Self {
        Self {
            root_translation: 1.0,
            rotations_6d: 1.0,
            effectors: 1.0,
            object_state: 1.0,
            locomotion: 0.25,
            hand_distances: 0.5,
            contacts: 0.5,
            velocity: 0.0,
        }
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
    /// Frames each group averages over, where the host knows them (training batches); `None`
    /// sums the masks on the device. A sub-batch of a batch split over threads carries the
    /// whole batch's counts, so the sub-batch losses add up to the whole batch's.
    pub counts: Option<FrameCounts>,
}

/// How many frames each group of the loss averages over.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FrameCounts {
    /// Frames that belong to their window.
    pub valid: f32,
    /// Valid interaction frames of windows with an object (hand distances, contacts).
    pub interaction: f32,
    /// Valid frames of windows with an object (the object state).
    pub object: f32,
    /// Pairs of consecutive valid frames (the velocity term).
    pub pairs: f32,
}

/// Weighted sum of per-group masked MSEs, and the per-group values (for logging) as tensors.
///
/// # Shapes
/// - `predicted`, `target`: `[B, T, W]`
pub fn x0_loss(
    layout: &MotionLayout,
    weights: &LossWeights,
    predicted: Tensor<3>,
    target: Tensor<3>,
    masks: &LossMasks,
) -> (Tensor<1>, Vec<(Group, Tensor<1>)>) {
    let [b, t, _] = predicted.dims();
    let velocity = (weights.velocity != 0.0 && t > 1).then(|| {
        velocity_loss(layout, predicted.clone(), target.clone(), masks) * weights.velocity
    });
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
            Group::HandDistances | Group::Contacts => {
                masks.interaction.clone() * masks.valid.clone()
            }
            Group::ObjectState => masks.has_object.clone().expand([b, t, 1]) * masks.valid.clone(),
            _ => masks.valid.clone(),
        };
        let per_frame = sq.clone().narrow(2, ch.offset, ch.len).mean_dim(2); // [B, T, 1]
        let masked = (per_frame * mask.clone()).sum();
        let l = match masks.counts {
            Some(c) => {
                let n = match g {
                    Group::HandDistances | Group::Contacts => c.interaction,
                    Group::ObjectState => c.object,
                    _ => c.valid,
                };
                masked.div_scalar(n.max(1.0))
            }
            None => masked / mask.sum().clamp_min(1.0),
        };
        parts.push((g, l.clone()));
        if w != 0.0 {
            let wl = l * w;
            total = Some(match total {
                Some(x) => x + wl,
                None => wl,
            });
        }
    }
    let total = total.expect("at least one loss weight is non-zero");
    (
        match velocity {
            Some(v) => total + v,
            None => total,
        },
        parts,
    )
}

/// The velocity term of [`LossWeights::velocity`] (unweighted).
///
/// # Shapes
/// - `predicted`, `target`: `[B, T, W]` with T ≥ 2 → `[1]`
pub fn velocity_loss(
    layout: &MotionLayout,
    predicted: Tensor<3>,
    target: Tensor<3>,
    masks: &LossMasks,
) -> Tensor<1> {
    let t = predicted.dims()[1];
    let change = |x: Tensor<3>| x.clone().narrow(1, 1, t - 1) - x.narrow(1, 0, t - 1);
    let sq = (change(predicted) - change(target)).powi_scalar(2);
    let pairs = masks.valid.clone().narrow(1, 1, t - 1) * masks.valid.clone().narrow(1, 0, t - 1); // [B, T-1, 1]
    let groups: Vec<Group> =
        Group::ALL.into_iter().filter(|g| g.is_kinematic() && layout.group(*g).len > 0).collect();
    let mut sum: Option<Tensor<1>> = None;
    for &g in &groups {
        let ch = layout.group(g);
        let per_pair = (sq.clone().narrow(2, ch.offset, ch.len).mean_dim(2) * pairs.clone()).sum();
        sum = Some(match sum {
            Some(s) => s + per_pair,
            None => per_pair,
        });
    }
    let sum = sum.expect("every layout has kinematic groups").div_scalar(groups.len() as f32);
    match masks.counts {
        Some(c) => sum.div_scalar(c.pairs.max(1.0)),
        None => sum / pairs.sum().clamp_min(1.0),
    }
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
            counts: None,
        };
        let weights = LossWeights::default();
        let (total, _) = x0_loss(
            &layout,
            &weights,
            Tensor::from_data(TensorData::new(p.clone(), [b, t, w]), &device),
            Tensor::from_data(TensorData::new(q.clone(), [b, t, w]), &device),
            &masks,
        );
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

    /// With the whole batch's frame counts, the losses of two halves add up to the whole
    /// batch's loss (what the multi-threaded trainer relies on), and host counts equal the
    /// device-side mask sums.
    #[test]
    fn half_batch_losses_with_whole_counts_add_up() {
        let device = Device::flex();
        let layout = MotionLayout::new(2);
        let (b, t, w) = (4, 3, layout.width());
        let p: Vec<f32> = (0..b * t * w).map(|i| ((i * 37) % 11) as f32 * 0.1).collect();
        let q: Vec<f32> = (0..b * t * w).map(|i| ((i * 13) % 7) as f32 * 0.2).collect();
        let valid = vec![1.0f32, 1.0, 0.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0];
        let inter = vec![1.0f32, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0];
        let has = [1.0f32, 0.0, 1.0, 1.0];
        let dot = |a: &[f32], m: &[f32]| a.iter().zip(m).map(|(x, y)| x * y).sum::<f32>();
        let has_frames: Vec<f32> = (0..b * t).map(|i| has[i / t]).collect();
        let inter_obj: Vec<f32> = inter.iter().zip(&has_frames).map(|(a, h)| a * h).collect();
        let counts = FrameCounts {
            valid: valid.iter().sum(),
            interaction: dot(&valid, &inter_obj),
            object: dot(&valid, &has_frames),
            ..Default::default()
        };
        let part = |lo: usize, n: usize, counts: Option<FrameCounts>| {
            let t3 = |v: &[f32], c: usize| {
                Tensor::<3>::from_data(
                    TensorData::new(v[lo * t * c..(lo + n) * t * c].to_vec(), [n, t, c]),
                    &device,
                )
            };
            let masks = LossMasks {
                valid: t3(&valid, 1),
                interaction: t3(&inter_obj, 1),
                has_object: Tensor::from_data(
                    TensorData::new(has[lo..lo + n].to_vec(), [n, 1, 1]),
                    &device,
                ),
                counts,
            };
            x0_loss(&layout, &LossWeights::default(), t3(&p, w), t3(&q, w), &masks)
                .0
                .into_scalar::<f32>()
        };
        let whole = part(0, b, None);
        assert!((part(0, b, Some(counts)) - whole).abs() < 1e-6 * whole);
        let halves = part(0, 1, Some(counts)) + part(1, 3, Some(counts));
        assert!((halves - whole).abs() < 1e-5 * whole, "{halves} vs {whole}");
    }

    /// The velocity term equals a brute-force loop, and a prediction off by a constant has none.
    #[test]
    fn velocity_term_matches_brute_force() {
        let device = Device::flex();
        let layout = MotionLayout::new(2);
        let (b, t, w) = (2, 4, layout.width());
        let p: Vec<f32> = (0..b * t * w).map(|i| ((i * 37) % 11) as f32 * 0.1).collect();
        let q: Vec<f32> = (0..b * t * w).map(|i| ((i * 13) % 7) as f32 * 0.2).collect();
        let valid = vec![1.0f32, 1.0, 1.0, 0.0, 1.0, 1.0, 1.0, 1.0];
        let masks = LossMasks {
            valid: Tensor::from_data(TensorData::new(valid.clone(), [b, t, 1]), &device),
            interaction: Tensor::ones([b, t, 1], &device),
            has_object: Tensor::ones([b, 1, 1], &device),
            counts: None,
        };
        let t3 =
            |v: &[f32]| Tensor::<3>::from_data(TensorData::new(v.to_vec(), [b, t, w]), &device);
        let got = velocity_loss(&layout, t3(&p), t3(&q), &masks).into_scalar::<f32>() as f64;
        let groups: Vec<Group> = Group::ALL.into_iter().filter(|g| g.is_kinematic()).collect();
        let (mut num, mut pairs) = (0.0f64, 0.0f64);
        for bi in 0..b {
            for ti in 0..t - 1 {
                let m = (valid[bi * t + ti] * valid[bi * t + ti + 1]) as f64;
                pairs += m;
                for g in &groups {
                    let ch = layout.group(*g);
                    let mut s = 0.0;
                    for c in ch.range() {
                        let at = |v: &[f32], f: usize| v[(bi * t + f) * w + c] as f64;
                        s +=
                            ((at(&p, ti + 1) - at(&p, ti)) - (at(&q, ti + 1) - at(&q, ti))).powi(2);
                    }
                    num += m * s / ch.len as f64 / groups.len() as f64;
                }
            }
        }
        let expect = num / pairs;
        assert!((got - expect).abs() < 1e-4 * expect, "{got} vs {expect}");
        let shifted: Vec<f32> = q.iter().map(|v| v + 0.7).collect();
        assert!(velocity_loss(&layout, t3(&shifted), t3(&q), &masks).into_scalar::<f32>() < 1e-6);
    }

    /// Absent weights take their defaults (a config written before a term existed still
    /// reads); a misspelt weight is refused with its name.
    #[test]
    fn loss_weights_default_what_a_config_leaves_out() {
        let w: LossWeights = serde_json::from_str(r#"{"effectors": 2.0}"#).unwrap();
        assert_eq!(w, LossWeights { effectors: 2.0, ..LossWeights::default() });
        let e =
            serde_json::from_str::<LossWeights>(r#"{"efectors": 2.0}"#).unwrap_err().to_string();
        assert!(e.contains("efectors"), "{e}");
    }
}
