//! The DNO settings: one named tree, saved beside every refined clip (`giraf sample --dno`
//! writes it into the motion JSON) so a result can be reproduced.
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// The most stages one DNO run may have.
pub const MAX_STAGES: usize = 8;

/// The most iterations one DNO run may take over all its stages. An iteration is a
/// differentiable DDIM solve forward and back: about 1 s natively and 3.5 s on the page's CPU
/// path with the defaults (docs/perf.md), so this bounds a run at about a quarter of an hour
/// natively. The defaults take 40; DNO's paper 300–800.
pub const MAX_TOTAL_ITERATIONS: usize = 1000;

/// Most DDIM steps of the final regeneration.
pub const MAX_FINAL_STEPS: usize = 1000;
/// Largest loss weight: the shipped stages use at most 100; beyond 1e6 Adam's first steps are
/// all that is left of the schedule.
pub const MAX_LOSS_WEIGHT: f32 = 1e6;
/// Largest learning rate on the unit-variance noise (the default is 0.05; at 10 one step
/// replaces the noise).
pub const MAX_LEARNING_RATE: f32 = 10.0;
/// The fewest iterations a warm-up lasts (see [`DnoConfig::learning_rate_at`]).
pub const MIN_WARMUP_ITERATIONS: usize = 2;
/// Widest contact radius, metres (a hand a metre off the part is not touching it).
pub const MAX_CONTACT_RADIUS_M: f32 = 1.0;
/// Most body-mesh vertices the collision loss skins (the body has ~14,000).
pub const MAX_COLLISION_VERTICES: usize = 20_000;
/// Longest stage name, in characters (names are labels in reports).
pub const MAX_STAGE_NAME_CHARS: usize = 64;

/// Weights of the three losses in one stage (0 switches a loss off).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(test, derive(ts_rs::TS))]
#[serde(deny_unknown_fields)]
pub struct LossWeights {
    /// L_contact: squared distance (m²) from the object's predicted contact vertices to the hands.
    pub contact: f32,
    /// L_collision: penetration depth (m) of body vertices into base and part, per vertex.
    pub collision: f32,
    /// L_smooth: distance (m) each global joint moves from one model frame to the next.
    pub smooth: f32,
}

/// One optimisation stage: its iterations and loss weights.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(test, derive(ts_rs::TS))]
#[serde(deny_unknown_fields)]
pub struct DnoStage {
    pub name: String,
    pub iterations: usize,
    pub weights: LossWeights,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(test, derive(ts_rs::TS))]
#[serde(deny_unknown_fields, default)]
pub struct DnoConfig {
    /// DDIM steps of the differentiable solver used while optimising (the paper: 10). Memory
    /// grows linearly with it: every step's activations stay alive for the backward pass.
    pub ddim_steps: usize,
    /// DDIM steps of the final regeneration from the optimised noise; `None`: `ddim_steps`, so
    /// the result is exactly the motion whose losses were optimised.
    pub final_steps: Option<usize>,
    /// Stages in order (the paper: contact, then collision + smoothness).
    pub stages: Vec<DnoStage>,
    /// Adam's peak learning rate on the (unit-variance) noise.
    pub learning_rate: f32,
    /// Fraction of each stage's iterations spent warming the learning rate up linearly.
    pub warmup_fraction: f32,
    /// Cosine decay ends at `learning_rate * final_lr_fraction`.
    pub final_lr_fraction: f32,
    pub adam_beta1: f32,
    pub adam_beta2: f32,
    pub adam_epsilon: f32,
    /// After every update, rescale each window's noise to the norm it started with, keeping it
    /// on the shell where Gaussian noise lives (the denoiser has never seen anything else).
    pub keep_noise_norm: bool,
    /// A basis point's nearest surface point is a contact vertex of a hand at a frame when the
    /// hand's *predicted* effectors (the model's effector channels) are within this distance
    /// (metres). Wider than the data's 2 cm label so that a hand the model places a few
    /// centimetres off the handle still gets pulled onto it.
    pub contact_radius_m: f32,
    /// Body-mesh vertices the collision loss skins (a farthest-point subset of the mesh).
    pub collision_vertices: usize,
    /// Grid nodes along the longest axis of each baked SDF (base, part).
    pub sdf_resolution: usize,
}

impl Default for DnoConfig {
    fn default() -> Self {
        Self {
            ddim_steps: 10,
            final_steps: None,
            stages: vec![
                DnoStage {
                    name: "contact".into(),
                    iterations: 20,
                    weights: LossWeights { contact: 1.0, collision: 0.0, smooth: 0.0 },
                },
                // Stage 2 keeps the contact term (else it undoes stage 1); the collision weight
                // lifts a mean per-vertex penetration of ~1e-4 m to the contact term's ~1e-2 m²
                // scale; smoothness at 0.05 keeps jitter below the plain sample's (docs/dno.md).
                DnoStage {
                    name: "collision".into(),
                    iterations: 20,
                    weights: LossWeights { contact: 1.0, collision: 100.0, smooth: 0.05 },
                },
            ],
            learning_rate: 0.05,
            warmup_fraction: 0.1,
            final_lr_fraction: 0.05,
            adam_beta1: 0.9,
            adam_beta2: 0.999,
            adam_epsilon: 1e-8,
            keep_noise_norm: true,
            contact_radius_m: 0.05,
            collision_vertices: 1024,
            sdf_resolution: 48,
        }
    }
}

impl DnoConfig {
    pub fn parse(bytes: &[u8], source: &str) -> Result<Self> {
        let c: Self = serde_json::from_slice(bytes)
            .map_err(|e| Error::invalid(format!("DNO config {source}: {e}")))?;
        c.validate().map_err(|e| Error::invalid(format!("DNO config {source}: {e}")))?;
        Ok(c)
    }

    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(Error::invalid(m));
        if self.ddim_steps == 0 || self.ddim_steps > 200 {
            return bad(format!(
                "ddim_steps {} must be in 1..=200 (memory grows with it)",
                self.ddim_steps
            ));
        }
        if let Some(f) = self.final_steps {
            if f == 0 || f > MAX_FINAL_STEPS {
                return bad(format!("final_steps {f} must be in 1..={MAX_FINAL_STEPS}"));
            }
        }
        if self.stages.is_empty() || self.stages.len() > MAX_STAGES {
            return bad(format!("{} stages; need 1..={MAX_STAGES}", self.stages.len()));
        }
        if self.total_iterations() > MAX_TOTAL_ITERATIONS {
            return bad(format!(
                "{} iterations in all; at most {MAX_TOTAL_ITERATIONS}",
                self.total_iterations()
            ));
        }
        for s in &self.stages {
            if s.name.chars().count() > MAX_STAGE_NAME_CHARS {
                return bad(format!(
                    "a stage name is longer than {MAX_STAGE_NAME_CHARS} characters"
                ));
            }
            let w = s.weights;
            let (lo, hi) = (0.0, MAX_LOSS_WEIGHT);
            if [w.contact, w.collision, w.smooth].iter().any(|v| !(lo..=hi).contains(v)) {
                return bad(format!("stage {:?}: loss weights must be in [{lo}, {hi}]", s.name));
            }
        }
        for (name, v, hi) in [
            ("learning_rate", self.learning_rate, MAX_LEARNING_RATE),
            ("adam_epsilon", self.adam_epsilon, 1.0),
            ("contact_radius_m", self.contact_radius_m, MAX_CONTACT_RADIUS_M),
        ] {
            if !(v > 0.0 && v <= hi) {
                return bad(format!("{name} {v} must be in (0, {hi}]"));
            }
        }
        let unit = [self.warmup_fraction, self.final_lr_fraction, self.adam_beta1, self.adam_beta2];
        if unit.iter().any(|v| !v.is_finite() || !(0.0..1.0).contains(v)) {
            return bad(
                "warmup_fraction, final_lr_fraction and the Adam betas must be in [0, 1)".into()
            );
        }
        if !(1..=MAX_COLLISION_VERTICES).contains(&self.collision_vertices)
            || !(4..=160).contains(&self.sdf_resolution)
        {
            return bad(format!(
                "collision_vertices must be in 1..={MAX_COLLISION_VERTICES} and sdf_resolution in 4..=160 (got {}, {})",
                self.collision_vertices, self.sdf_resolution
            ));
        }
        Ok(())
    }

    pub fn total_iterations(&self) -> usize {
        self.stages.iter().map(|s| s.iterations).sum()
    }

    /// The same settings with `n` iterations in all, shared among the stages in the proportion
    /// they have now (largest remainder; each stage keeps at least one): the page's "DNO
    /// iterations" box, for a comparison that fits a class.
    pub fn with_total_iterations(mut self, n: usize) -> Result<Self> {
        let k = self.stages.len();
        let total = self.total_iterations();
        if n < k || n > MAX_TOTAL_ITERATIONS || total == 0 {
            return Err(Error::invalid(format!(
                "DNO iterations {n}: need {k}..={MAX_TOTAL_ITERATIONS} (one per stage at least)"
            )));
        }
        // Each stage's share of the n - k iterations left after its one, by largest remainder.
        let spare = (n - k) as f64;
        let exact: Vec<f64> =
            self.stages.iter().map(|s| spare * s.iterations as f64 / total as f64).collect();
        let mut counts: Vec<usize> = exact.iter().map(|e| e.floor() as usize).collect();
        let mut order: Vec<usize> = (0..k).collect();
        order.sort_by(|&a, &b| {
            (exact[b] - exact[b].floor()).total_cmp(&(exact[a] - exact[a].floor()))
        });
        let left = (n - k) - counts.iter().sum::<usize>();
        for &i in order.iter().take(left) {
            counts[i] += 1;
        }
        for (stage, c) in self.stages.iter_mut().zip(counts) {
            stage.iterations = c + 1;
        }
        Ok(self)
    }

    /// Stage and iteration within it of global iteration `i`.
    pub fn locate(&self, i: usize) -> Option<(usize, usize)> {
        let mut start = 0;
        for (k, s) in self.stages.iter().enumerate() {
            if i < start + s.iterations {
                return Some((k, i - start));
            }
            start += s.iterations;
        }
        None
    }

    /// Learning rate at iteration `i` of a stage of `n`: linear warm-up, then cosine decay.
    /// A warm-up (any `warmup_fraction` above 0) lasts at least [`MIN_WARMUP_ITERATIONS`]: a
    /// short stage's fraction rounds to one iteration, which is a first step at the full rate,
    /// and that step throws a nearly-touching sample off (the page's 2 + 2 iterations on the
    /// microwave, seed 0: contact loss 0.0043 → 0.0134 m², and no later iterate beat the start).
    pub fn learning_rate_at(&self, i: usize, n: usize) -> f32 {
        let warm = if self.warmup_fraction > 0.0 {
            ((self.warmup_fraction * n as f32).round() as usize).max(MIN_WARMUP_ITERATIONS)
        } else {
            1
        };
        if i < warm {
            return self.learning_rate * (i + 1) as f32 / warm as f32;
        }
        let span = (n - warm).max(1) as f32;
        let progress = ((i - warm) as f32 / span).min(1.0);
        let floor = self.learning_rate * self.final_lr_fraction;
        floor + (self.learning_rate - floor) * 0.5 * (1.0 + (std::f32::consts::PI * progress).cos())
    }
}

#[cfg(test)]
mod tests {
    /// Shares against a hand count: 40 → 20 + 20 (the defaults), 6 → 3 + 3, 5 → 3 + 2
    /// (largest remainder, the tie to the first), 2 → 1 + 1, an unequal split kept in
    /// proportion; too few or too many refused.
    #[test]
    fn total_iterations_are_shared_in_proportion() {
        let counts = |c: &DnoConfig| c.stages.iter().map(|s| s.iterations).collect::<Vec<_>>();
        let d = DnoConfig::default();
        assert_eq!(counts(&d.clone().with_total_iterations(40).unwrap()), vec![20, 20]);
        assert_eq!(counts(&d.clone().with_total_iterations(6).unwrap()), vec![3, 3]);
        assert_eq!(counts(&d.clone().with_total_iterations(5).unwrap()), vec![3, 2]);
        assert_eq!(counts(&d.clone().with_total_iterations(2).unwrap()), vec![1, 1]);
        let mut uneven = d.clone();
        uneven.stages[0].iterations = 30;
        uneven.stages[1].iterations = 10;
        let got = uneven.with_total_iterations(12).unwrap();
        assert_eq!(counts(&got), vec![9, 3], "1 + 7.5 and 1 + 2.5: the tie's spare to the first");
        assert_eq!(got.total_iterations(), 12);
        assert!(got.validate().is_ok());
        assert!(d.clone().with_total_iterations(1).is_err());
        assert!(d.with_total_iterations(MAX_TOTAL_ITERATIONS + 1).is_err());
    }

    use super::*;

    #[test]
    fn schedule_warms_up_then_decays() {
        let c = DnoConfig::default();
        let n = 30;
        let lr: Vec<f32> = (0..n).map(|i| c.learning_rate_at(i, n)).collect();
        let warm = 3;
        assert!(lr[..warm].windows(2).all(|w| w[1] > w[0]));
        assert!((lr[warm - 1] - c.learning_rate).abs() < 1e-6);
        assert!(lr[warm..].windows(2).all(|w| w[1] <= w[0] + 1e-7));
        assert!(lr[n - 1] >= c.learning_rate * c.final_lr_fraction - 1e-7);
        // Short stages warm up over two iterations too (0.1 × 2 and 0.1 × 10 round to one),
        // the default's 20 as before (0.1 × 20); no warm-up asked, none given.
        for n in [1, 2, 10, 20] {
            assert!((c.learning_rate_at(0, n) - 0.5 * c.learning_rate).abs() < 1e-7, "n = {n}");
        }
        assert!((c.learning_rate_at(1, 2) - c.learning_rate).abs() < 1e-7);
        assert!((c.learning_rate_at(1, 20) - c.learning_rate).abs() < 1e-7);
        let cold = DnoConfig { warmup_fraction: 0.0, ..c.clone() };
        assert!((cold.learning_rate_at(0, 10) - c.learning_rate).abs() < 1e-7);
        assert_eq!(c.locate(0), Some((0, 0)));
        assert_eq!(c.locate(20), Some((1, 0)));
        assert_eq!(c.locate(39), Some((1, 19)));
        assert_eq!(c.locate(40), None);
    }

    #[test]
    fn bad_configs_are_named_errors() {
        assert!(DnoConfig::parse(br#"{"ddim_steps": 0}"#, "x.json")
            .unwrap_err()
            .to_string()
            .contains("x.json"));
        assert!(DnoConfig::parse(br#"{"learning_rate": -1}"#, "x.json").is_err());
        assert!(DnoConfig::parse(br#"{"stages": []}"#, "x.json").is_err());
        assert!(DnoConfig::parse(br#"{"typo": 1}"#, "x.json")
            .unwrap_err()
            .to_string()
            .contains("typo"));
        let stage = |n: usize| {
            format!(
                r#"{{"name": "s", "iterations": {n}, "weights": {{"contact": 1, "collision": 0, "smooth": 0}}}}"#
            )
        };
        let with_stages = |stages: Vec<String>| format!(r#"{{"stages": [{}]}}"#, stages.join(","));
        let e = DnoConfig::parse(with_stages(vec![stage(10_000)]).as_bytes(), "x.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("10000 iterations in all; at most 1000"), "{e}");
        let e = DnoConfig::parse(with_stages(vec![stage(600), stage(600)]).as_bytes(), "x.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("1200 iterations in all"), "{e}");
        let e = DnoConfig::parse(with_stages(vec![stage(1); 9]).as_bytes(), "x.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("9 stages; need 1..=8"), "{e}");
        DnoConfig::parse(with_stages(vec![stage(500), stage(500)]).as_bytes(), "x.json").unwrap();
        let c = DnoConfig::parse(br#"{"ddim_steps": 4}"#, "x.json").unwrap();
        assert_eq!(c.stages.len(), 2);
    }
}
