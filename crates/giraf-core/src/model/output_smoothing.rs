//! How the head's per-frame outputs become the denoiser's x̂0. Each frame's output comes from its
//! own token, so nothing in a plain transformer head stops neighbouring frames from disagreeing
//! by a little: the sampled clips carried most of their acceleration power between 6 and
//! 7.5 Hz (the 15 fps Nyquist band), where the recorded clips have almost none (docs/training.md,
//! "Jitter"). A fixed binomial stencil over time, inside the network and trained with it, makes
//! that band unreachable instead of filtering the sample afterwards: the network learns to
//! produce the motion *through* it, and a frequency it cannot emit is a frequency no DDIM step
//! can accumulate.
use burn::tensor::Tensor;
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OutputSmoothing {
    /// Each frame's output as its token gives it (the models up to stage 8).
    #[default]
    None,
    /// x̂0[t] = (y[t−1] + 2·y[t] + y[t+1]) / 4 over the head's outputs y, the edge frames
    /// repeated past the window's ends. Its gain is cos²(π f / fps): 1 at rest, 0.83 at 2 Hz,
    /// 0.45 at 4 Hz, 0 at the Nyquist rate.
    Binomial3,
    /// The same stencil on the pose channels only (root translation, 6D rotations, effectors:
    /// the joints' motion), leaving the part's state, the flags and the per-frame BPS field
    /// as each frame's token gives them.
    PoseBinomial3,
    /// Two thirds of the way from none to [`OutputSmoothing::Binomial3`]: x̂0[t] = (y[t−1] +
    /// 4·y[t] + y[t+1]) / 6, gain (2 + cos(2π f / fps)) / 3: 1 at rest, 0.92 at 2 Hz, 0.70 at
    /// 4 Hz, 1/3 at the Nyquist rate. For weights trained without a stencil, it takes the
    /// Nyquist band down without moving the DDIM trajectory as far as the full stencil does.
    LightBinomial3,
    /// A third of the stencil: x̂0[t] = (y[t−1] + 10·y[t] + y[t+1]) / 12, 2/3 at the Nyquist
    /// rate (0.96 at 2 Hz, 0.85 at 4 Hz).
    FaintBinomial3,
}

impl OutputSmoothing {
    pub fn is_none(&self) -> bool {
        *self == OutputSmoothing::None
    }

    /// Applies the stencil along the frame axis of `[B, T, W]` outputs whose first
    /// `pose_channels` channels are the pose (`MotionLayout::pose_channels`).
    pub fn apply(self, y: Tensor<3>, pose_channels: usize) -> Tensor<3> {
        match self {
            OutputSmoothing::None => y,
            OutputSmoothing::Binomial3 => binomial3_over_frames(y),
            OutputSmoothing::LightBinomial3 => partial_binomial3_over_frames(y, 2.0 / 3.0),
            OutputSmoothing::FaintBinomial3 => partial_binomial3_over_frames(y, 1.0 / 3.0),
            OutputSmoothing::PoseBinomial3 => {
                let w = y.dims()[2];
                let pose = binomial3_over_frames(y.clone().narrow(2, 0, pose_channels));
                if pose_channels == w {
                    pose
                } else {
                    Tensor::cat(vec![pose, y.narrow(2, pose_channels, w - pose_channels)], 2)
                }
            }
        }
    }
}

/// `share` of the way from the outputs to the full stencil (y[t−1] + 2y[t] + y[t+1]) / 4, i.e.
/// one stencil with neighbour weight share / 4; its Nyquist gain is 1 − share.
fn partial_binomial3_over_frames(y: Tensor<3>, share: f32) -> Tensor<3> {
    neighbour_weighted_over_frames(y, 0.25 * share)
}

fn binomial3_over_frames(y: Tensor<3>) -> Tensor<3> {
    partial_binomial3_over_frames(y, 1.0)
}

/// (y[t−1] + y[t+1]) · w + y[t] · (1 − 2w), the end frames repeated past the window.
fn neighbour_weighted_over_frames(y: Tensor<3>, w: f32) -> Tensor<3> {
    let t = y.dims()[1];
    if t < 2 {
        return y;
    }
    let previous = Tensor::cat(vec![y.clone().narrow(1, 0, 1), y.clone().narrow(1, 0, t - 1)], 1);
    let next = Tensor::cat(vec![y.clone().narrow(1, 1, t - 1), y.clone().narrow(1, t - 1, 1)], 1);
    (previous + next) * w + y * (1.0 - 2.0 * w)
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::{Device, Distribution, TensorData};

    fn values(y: Tensor<3>) -> Vec<f32> {
        y.into_data().try_to_vec::<f32>().unwrap()
    }

    /// Against a direct loop over frames, edges clamped.
    #[test]
    fn matches_the_stencil_written_out() {
        let device = Device::flex();
        let (b, t, w) = (2, 7, 3);
        let y = Tensor::<3>::random([b, t, w], Distribution::Normal(0.0, 1.0), &device);
        let v = values(y.clone());
        let got = values(OutputSmoothing::Binomial3.apply(y.clone(), w));
        let pose_only = values(OutputSmoothing::PoseBinomial3.apply(y.clone(), 2));
        let light = values(OutputSmoothing::LightBinomial3.apply(y.clone(), w));
        let faint = values(OutputSmoothing::FaintBinomial3.apply(y, w));
        let at = |bi: usize, ti: isize, wi: usize| {
            let ti = ti.clamp(0, t as isize - 1) as usize;
            v[(bi * t + ti) * w + wi]
        };
        for bi in 0..b {
            for ti in 0..t as isize {
                for wi in 0..w {
                    let want =
                        (at(bi, ti - 1, wi) + 2.0 * at(bi, ti, wi) + at(bi, ti + 1, wi)) / 4.0;
                    let g = got[(bi * t + ti as usize) * w + wi];
                    assert!((g - want).abs() < 1e-6, "b {bi} t {ti} w {wi}: {g} vs {want}");
                    let p = pose_only[(bi * t + ti as usize) * w + wi];
                    let raw = at(bi, ti, wi);
                    assert!((p - if wi < 2 { want } else { raw }).abs() < 1e-6);
                    let light_want =
                        (at(bi, ti - 1, wi) + 4.0 * at(bi, ti, wi) + at(bi, ti + 1, wi)) / 6.0;
                    let l = light[(bi * t + ti as usize) * w + wi];
                    assert!((l - light_want).abs() < 1e-5, "light: {l} vs {light_want}");
                    let faint_want =
                        (at(bi, ti - 1, wi) + 10.0 * at(bi, ti, wi) + at(bi, ti + 1, wi)) / 12.0;
                    let f = faint[(bi * t + ti as usize) * w + wi];
                    assert!((f - faint_want).abs() < 1e-5, "faint: {f} vs {faint_want}");
                }
            }
        }
    }

    /// The property the stencil is there for: a frame-to-frame alternation (the Nyquist rate)
    /// vanishes inside the window, a constant and a ramp pass unchanged.
    #[test]
    fn removes_alternation_and_keeps_constants_and_ramps() {
        let device = Device::flex();
        let t = 9;
        let rows: Vec<f32> = (0..t)
            .flat_map(|i| {
                let alternating = if i % 2 == 0 { 1.0 } else { -1.0 };
                [alternating, 3.5, 0.25 * i as f32]
            })
            .collect();
        let y = Tensor::<3>::from_data(TensorData::new(rows, [1, t, 3]), &device);
        let got = values(OutputSmoothing::Binomial3.apply(y, 3));
        for i in 1..t - 1 {
            assert!(got[i * 3].abs() < 1e-6, "alternation at {i}: {}", got[i * 3]);
            assert!((got[i * 3 + 1] - 3.5).abs() < 1e-6);
            assert!((got[i * 3 + 2] - 0.25 * i as f32).abs() < 1e-6);
        }
        assert_eq!(
            values(OutputSmoothing::None.apply(Tensor::<3>::ones([1, 1, 2], &device), 2)),
            [1.0; 2]
        );
    }
}
