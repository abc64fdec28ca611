//! The forward (noising) process: a cosine ᾱ schedule (Nichol & Dhariwal 2021) over
//! `train_steps` steps. Cosine keeps more signal at mid steps than the linear schedule, which
//! matters for motion whose channels (rotations, contacts) saturate early under heavy noise.
use burn::tensor::Tensor;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DiffusionConfig {
    /// Steps of the training process (t = 0 … train_steps − 1).
    pub train_steps: usize,
    /// DDIM steps at inference (the paper: 100).
    pub sample_steps: usize,
    /// Classifier-free guidance scale w: x̂ = x̂_∅ + w (x̂_text − x̂_∅); 1 = conditional only.
    pub guidance_scale: f32,
    /// How the first window's locomotion mask starts, before the first prediction (left out of
    /// the saved config at its default, so older bundles load and hash as before).
    #[serde(default, skip_serializing_if = "MaskInit::is_start")]
    pub mask_init: MaskInit,
}

/// The locomotion mask is an input of every DDIM step, taken from the previous step's x̂0; the
/// first step has no x̂0 and needs a guess. In training the mask is the data's own, so a task
/// clip's first window always shows the switch to interaction where the person arrives, and a
/// window whose every frame is locomotion is one that never gets near the object — since corpus12
/// the scene walks that stop short, pass or turn away. Told "locomotion throughout" by the
/// `Start` guess, stages 15–20 drifted on every opening; told that a person walking up would
/// arrive, they walk up and open (docs/training.md, "The locomotion mask's first guess").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MaskInit {
    /// Every frame takes the start frame's mask (away from the object: locomotion throughout).
    #[default]
    Start,
    /// Locomotion until a person walking straight at [`ARRIVAL_SPEED_M_S`] from the start would
    /// come within the near distance of the object, interaction after (for the window that knows
    /// only the scene's start; chained windows keep `Start`, their prefix says where they are).
    Arrival,
}

/// The walking pace of [`MaskInit::Arrival`]: the corpus's openings from 1.6–2.3 m cover about
/// 0.9 m in their first 2 s, accelerating from standing.
pub const ARRIVAL_SPEED_M_S: f32 = 0.8;

impl MaskInit {
    pub fn is_start(&self) -> bool {
        *self == MaskInit::Start
    }
}

impl Default for DiffusionConfig {
    fn default() -> Self {
        Self {
            train_steps: 1000,
            sample_steps: 100,
            guidance_scale: 2.0,
            mask_init: MaskInit::Start,
        }
    }
}

impl DiffusionConfig {
    pub fn validate(&self) -> Result<()> {
        if self.train_steps < 2 || self.sample_steps == 0 || self.sample_steps > self.train_steps {
            return Err(Error::invalid(format!("diffusion config: need train_steps ≥ 2 and 1 ≤ sample_steps ≤ train_steps (got {} / {})", self.train_steps, self.sample_steps)));
        }
        if !self.guidance_scale.is_finite()
            || self.guidance_scale < 0.0
            || self.guidance_scale > 20.0
        {
            return Err(Error::invalid(format!(
                "diffusion config: guidance_scale {} must be in [0, 20]",
                self.guidance_scale
            )));
        }
        Ok(())
    }
}

/// ᾱ_t for every training step.
#[derive(Clone, Debug)]
pub struct NoiseSchedule {
    pub alpha_bar: Vec<f64>,
}

impl NoiseSchedule {
    pub fn cosine(train_steps: usize) -> Self {
        let s = 0.008;
        let f = |t: f64| {
            ((t / train_steps as f64 + s) / (1.0 + s) * std::f64::consts::FRAC_PI_2).cos().powi(2)
        };
        let mut alpha_bar = Vec::with_capacity(train_steps);
        let mut prod = 1.0;
        for t in 0..train_steps {
            // β_t clipped at 0.999 as in the paper that introduced the schedule.
            let beta = (1.0 - f(t as f64 + 1.0) / f(t as f64)).clamp(0.0, 0.999);
            prod *= 1.0 - beta;
            alpha_bar.push(prod);
        }
        Self { alpha_bar }
    }

    pub fn len(&self) -> usize {
        self.alpha_bar.len()
    }

    pub fn is_empty(&self) -> bool {
        self.alpha_bar.is_empty()
    }

    /// x_t = √ᾱ_t x0 + √(1 − ᾱ_t) ε, with a per-window step.
    ///
    /// # Shapes
    /// - `x0`, `noise`: `[B, T, W]`; `steps.len() == B`
    pub fn add_noise(&self, x0: Tensor<3>, noise: Tensor<3>, steps: &[usize]) -> Tensor<3> {
        let [b, t, w] = x0.dims();
        let device = x0.device();
        let a: Vec<f32> = steps.iter().map(|&s| self.alpha_bar[s].sqrt() as f32).collect();
        let s: Vec<f32> = steps.iter().map(|&s| (1.0 - self.alpha_bar[s]).sqrt() as f32).collect();
        let a = Tensor::<3>::from_data(burn::tensor::TensorData::new(a, [b, 1, 1]), &device)
            .expand([b, t, w]);
        let s = Tensor::<3>::from_data(burn::tensor::TensorData::new(s, [b, 1, 1]), &device)
            .expand([b, t, w]);
        x0 * a + noise * s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cosine_schedule_decreases_from_one_to_near_zero() {
        let s = NoiseSchedule::cosine(1000);
        assert_eq!(s.len(), 1000);
        assert!(s.alpha_bar[0] > 0.999 && s.alpha_bar[0] < 1.0);
        assert!(s.alpha_bar[999] < 1e-4);
        assert!(s.alpha_bar.windows(2).all(|w| w[1] < w[0]));
        // Half-way the signal and noise are of similar size for cosine (≈ 0.49).
        assert!((s.alpha_bar[500] - 0.49).abs() < 0.03, "{}", s.alpha_bar[500]);
    }

    #[test]
    fn config_validation() {
        DiffusionConfig::default().validate().unwrap();
        assert!(DiffusionConfig { sample_steps: 0, ..Default::default() }.validate().is_err());
        assert!(DiffusionConfig { guidance_scale: f32::NAN, ..Default::default() }
            .validate()
            .is_err());
        let e = serde_json::from_str::<DiffusionConfig>(
            r#"{"train_steps":10,"sample_steps":2,"guidance_scale":1,"eta":0}"#,
        )
        .unwrap_err();
        assert!(e.to_string().contains("eta"));
    }
}
