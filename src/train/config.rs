//! `giraf train --config FILE`: the training configuration. Every field is named; unknown
//! fields are an error. The network fields become the saved [`DenoiserConfig`] once the corpus's
//! basis is known.
use serde::{Deserialize, Serialize};

use super::loss::LossWeights;
use crate::diffusion::DiffusionConfig;
use crate::error::{Error, Result};
use crate::model::config::{farthest_point_subset, DenoiserConfig};

/// The network part of a training config (the basis fields come from the corpus).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelShape {
    pub d_model: usize,
    pub n_layers: usize,
    pub n_heads: usize,
    pub d_ff: usize,
    pub dropout: f64,
    pub window_frames: usize,
    pub fps: f32,
    pub max_prefix_frames: usize,
    /// M: basis points per frame (farthest-point subset of the corpus's K).
    pub bps_motion_points: usize,
    pub text_dropout: f64,
    /// FiLM's input on locomotion frames (learned: GIRAF; zeros: the "without FiLM" ablation).
    #[serde(default)]
    pub locomotion_embedding: crate::model::config::LocomotionEmbedding,
    /// GIRAF, or a baseline's object condition (`chois`, `lingo`; these need
    /// `bps_motion_points: 0`).
    #[serde(default)]
    pub conditioning: crate::model::config::ObjectConditioning,
    /// Append the hand goal (handle centre) to the static shape condition (giraf, chois).
    #[serde(default)]
    pub hand_goal: bool,
    /// `binomial3`: x̂0 through a fixed temporal stencil (`model::output_smoothing`).
    #[serde(default, skip_serializing_if = "crate::model::config::OutputSmoothing::is_none")]
    pub output_smoothing: crate::model::config::OutputSmoothing,
    /// Condition each window on the clip so far (`model::clip_history`).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub clip_history: bool,
    /// Scale of the clip-history projection (`DenoiserConfig::clip_history_gain`).
    #[serde(
        default = "crate::model::config::unit_gain",
        skip_serializing_if = "crate::model::config::is_unit_gain"
    )]
    pub clip_history_gain: f32,
    /// The clip history's time since the part's peak too (`DenoiserConfig::clip_history_since_peak`).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub clip_history_since_peak: bool,
    /// Give the text token the intent head's reading of the sentence (`model::intent`).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub intent: bool,
    /// FiLM every frame from the text token too (`DenoiserConfig::text_film`).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub text_film: bool,
    /// Give the text token the path head's reading too (`DenoiserConfig::path_intent`).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub path_intent: bool,
}

impl Default for ModelShape {
    /// The paper's network: 8 layers, latent 256.
    fn default() -> Self {
        Self {
            d_model: 256,
            n_layers: 8,
            n_heads: 4,
            d_ff: 1024,
            dropout: 0.1,
            window_frames: 60,
            fps: 15.0,
            max_prefix_frames: 10,
            bps_motion_points: 32,
            text_dropout: 0.1,
            locomotion_embedding: Default::default(),
            conditioning: Default::default(),
            hand_goal: false,
            output_smoothing: Default::default(),
            clip_history: false,
            clip_history_gain: 1.0,
            clip_history_since_peak: false,
            intent: false,
            text_film: false,
            path_intent: false,
        }
    }
}

impl ModelShape {
    /// The network for a corpus: its basis points and its labels' near-object distance.
    pub fn resolve(&self, corpus: &crate::data::corpus::CorpusConfig) -> Result<DenoiserConfig> {
        let bps = &corpus.bps;
        let basis = crate::features::bps::BpsBasis::sample(bps.num_points, bps.seed);
        if self.conditioning.has_dynamic_bps()
            && (self.bps_motion_points == 0 || self.bps_motion_points > bps.num_points)
        {
            return Err(Error::invalid(format!(
                "bps_motion_points {} must be in 1..={}",
                self.bps_motion_points, bps.num_points
            )));
        }
        if !self.conditioning.has_dynamic_bps() && self.bps_motion_points != 0 {
            return Err(Error::invalid(format!("conditioning {:?} has no per-frame basis points: set bps_motion_points to 0 (got {})", self.conditioning.name(), self.bps_motion_points)));
        }
        let c = DenoiserConfig {
            d_model: self.d_model,
            n_layers: self.n_layers,
            n_heads: self.n_heads,
            d_ff: self.d_ff,
            dropout: self.dropout,
            window_frames: self.window_frames,
            fps: self.fps,
            max_prefix_frames: self.max_prefix_frames,
            text_dim: 384,
            bps_points: bps.num_points,
            bps_seed: bps.seed,
            bps_motion_indices: farthest_point_subset(&basis.points, self.bps_motion_points),
            bps_contact_threshold_m: bps.contact_threshold_m,
            near_object_m: corpus.near_object_m,
            text_dropout: self.text_dropout,
            locomotion_embedding: self.locomotion_embedding,
            conditioning: self.conditioning,
            hand_goal: self.hand_goal,
            output_smoothing: self.output_smoothing,
            clip_history: self.clip_history,
            clip_history_gain: self.clip_history_gain,
            clip_history_since_peak: self.clip_history_since_peak,
            intent: self.intent,
            text_film: self.text_film,
            path_intent: self.path_intent,
        };
        c.validate()?;
        Ok(c)
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// Corpus directory (`giraf data synth --out`); `--data` overrides it.
    pub data: String,
    pub model: ModelShape,
    pub diffusion: DiffusionConfig,
    pub loss: LossWeights,
    pub batch_size: usize,
    /// Optimiser steps in total (a resumed run continues up to this).
    pub steps: usize,
    /// Cosine schedule from `lr_max` to `lr_min` over `steps`, after `warmup_steps` linear.
    pub lr_max: f64,
    pub lr_min: f64,
    pub warmup_steps: usize,
    /// Interaction-batch probability at the first and the last step (linear in between).
    pub p_interaction_start: f64,
    pub p_interaction_end: f64,
    /// Model frames between the starts of consecutive training windows of a sequence.
    pub window_hop: usize,
    pub val_every: usize,
    pub val_batches: usize,
    pub checkpoint_every: usize,
    pub log_every: usize,
    pub seed: u64,
    /// The training-side ablations (all off: the method as the paper trains it).
    #[serde(default)]
    pub ablation: TrainingAblation,
    /// Decay of the moving average of the weights that the run ships and validates
    /// (`train::ema`); 0 ships the last step's weights (configs written before it read as 0).
    #[serde(default)]
    pub ema_decay: f64,
    /// A model bundle directory (config.json, stats.json, denoiser.bpk; e.g. `assets/model`)
    /// that a fresh run starts from: its weights (and weight average), its normalisation
    /// statistics; the optimiser and the schedule start afresh. This is how a shipped model is
    /// trained further from what the repository holds. Ignored when the run resumes from its
    /// own checkpoint.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub init_from: Option<String>,
    /// How interaction windows are drawn (`train::dataset::WindowSampling`; default uniform).
    #[serde(default, skip_serializing_if = "is_uniform_sampling")]
    pub window_sampling: crate::train::dataset::WindowSampling,
    /// Show some high-noise windows the sampler's first guess of the locomotion mask
    /// (`train::dataset::MaskGuess`; off by default).
    #[serde(default, skip_serializing_if = "crate::train::dataset::MaskGuess::is_off")]
    pub mask_guess: crate::train::dataset::MaskGuess,
    /// Give some windows exactly the prefix the sampler chains with
    /// (`train::dataset::ChainPrefix`; off by default).
    #[serde(default, skip_serializing_if = "crate::train::dataset::ChainPrefix::is_off")]
    pub chain_prefix: crate::train::dataset::ChainPrefix,
    /// With `init_from`: fit the intent and path heads afresh to this run's corpus instead of
    /// keeping the parent's. The heads' outputs are detached from the denoising loss, so a kept
    /// head never learns a new corpus's sentences (stage 22 read "get the milk out of the
    /// fridge", a sentence corpus20 added, as locomotion at 0.54). Ignored on resume.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub refit_heads: bool,
}

fn is_uniform_sampling(s: &crate::train::dataset::WindowSampling) -> bool {
    *s == crate::train::dataset::WindowSampling::default()
}

/// Training choices the paper ablates. Each `true` turns one of its ideas off.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainingAblation {
    /// Draw every batch from all windows alike instead of homogeneous (all-locomotion or
    /// all-interaction) batches annealed towards interaction ("without mixed-domain batching").
    pub mixed_batches: bool,
    /// Leave the contact-based augmented sequences (provenance generator "augment") out of the
    /// training and validation windows ("without augmentation").
    pub no_augmentation: bool,
}

impl Default for TrainConfig {
    /// The paper's optimisation: Adam, cosine 1e-4 → 1e-5, batch 64.
    fn default() -> Self {
        Self {
            data: "corpus".into(),
            model: ModelShape::default(),
            diffusion: DiffusionConfig::default(),
            loss: LossWeights::default(),
            batch_size: 64,
            steps: 100_000,
            lr_max: 1e-4,
            lr_min: 1e-5,
            warmup_steps: 500,
            p_interaction_start: 0.5,
            p_interaction_end: 0.8,
            window_hop: 4,
            val_every: 500,
            val_batches: 8,
            checkpoint_every: 250,
            log_every: 10,
            seed: 0,
            ablation: TrainingAblation::default(),
            ema_decay: 0.0,
            init_from: None,
            window_sampling: Default::default(),
            mask_guess: Default::default(),
            chain_prefix: Default::default(),
            refit_heads: false,
        }
    }
}

impl TrainConfig {
    pub fn parse(bytes: &[u8], source: &str) -> Result<Self> {
        let c: Self =
            serde_json::from_slice(bytes).map_err(|e| Error::invalid(format!("{source}: {e}")))?;
        c.validate().map_err(|e| Error::invalid(format!("{source}: {e}")))?;
        Ok(c)
    }

    pub fn validate(&self) -> Result<()> {
        self.diffusion.validate()?;
        let p = |x: f64| (0.0..=1.0).contains(&x);
        if self.batch_size == 0
            || self.steps == 0
            || self.val_every == 0
            || self.checkpoint_every == 0
            || self.log_every == 0
            || self.window_hop == 0
        {
            return Err(Error::invalid("batch_size, steps, val_every, checkpoint_every, log_every and window_hop must be positive"));
        }
        if !(self.lr_max > 0.0 && self.lr_min > 0.0 && self.lr_min <= self.lr_max) {
            return Err(Error::invalid(format!(
                "need 0 < lr_min ≤ lr_max (got {} / {})",
                self.lr_min, self.lr_max
            )));
        }
        if !(0.0..1.0).contains(&self.ema_decay) {
            return Err(Error::invalid(format!(
                "ema_decay must be in [0, 1) (got {})",
                self.ema_decay
            )));
        }
        self.window_sampling.validate()?;
        self.mask_guess.validate()?;
        self.chain_prefix.validate(self.model.max_prefix_frames)?;
        if !p(self.p_interaction_start) || !p(self.p_interaction_end) {
            return Err(Error::invalid(
                "p_interaction_start and p_interaction_end must be probabilities",
            ));
        }
        Ok(())
    }

    /// Learning rate at `step`: linear warm-up, then cosine from `lr_max` to `lr_min`.
    pub fn learning_rate(&self, step: usize) -> f64 {
        if step < self.warmup_steps {
            return self.lr_max * (step + 1) as f64 / self.warmup_steps as f64;
        }
        let span = (self.steps.saturating_sub(self.warmup_steps)).max(1) as f64;
        let a = ((step - self.warmup_steps) as f64 / span).clamp(0.0, 1.0);
        self.lr_min + 0.5 * (self.lr_max - self.lr_min) * (1.0 + (std::f64::consts::PI * a).cos())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Formats stay loadable: every committed training config parses and validates, and every
    /// committed model bundle (the shipped one and each checkpoint a continue config starts
    /// from) loads with its weights.
    #[test]
    fn every_committed_config_and_bundle_loads() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let mut configs = 0;
        for e in std::fs::read_dir(root.join("scripts/configs")).unwrap() {
            let path = e.unwrap().path();
            if path.extension().is_some_and(|x| x == "json") {
                let bytes = std::fs::read(&path).unwrap();
                TrainConfig::parse(&bytes, &path.display().to_string()).unwrap();
                configs += 1;
            }
        }
        TrainConfig::parse(
            &std::fs::read(root.join("assets/model/train.json")).unwrap(),
            "train.json",
        )
        .unwrap();
        let mut bundles = vec![root.join("assets/model")];
        for e in std::fs::read_dir(root.join("checkpoints")).into_iter().flatten() {
            bundles.push(e.unwrap().path());
        }
        let device = burn::tensor::Device::flex();
        for dir in &bundles {
            crate::model::ModelBundle::load_dir(dir, &device)
                .unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
        }
        assert!(
            configs >= 10 && bundles.len() >= 2,
            "{configs} configs, {} bundles",
            bundles.len()
        );
    }

    #[test]
    fn cosine_schedule_runs_from_max_to_min() {
        let c = TrainConfig { steps: 1000, warmup_steps: 100, ..TrainConfig::default() };
        assert!((c.learning_rate(0) - 1e-6).abs() < 1e-12);
        assert!((c.learning_rate(99) - 1e-4).abs() < 1e-12);
        assert!((c.learning_rate(100) - 1e-4).abs() < 1e-12);
        assert!((c.learning_rate(550) - 5.5e-5).abs() < 1e-9);
        assert!((c.learning_rate(1000) - 1e-5).abs() < 1e-12);
    }

    #[test]
    fn unknown_fields_are_named() {
        let mut v = serde_json::to_value(TrainConfig::default()).unwrap();
        v["batchsize"] = 3.into();
        let e = TrainConfig::parse(&serde_json::to_vec(&v).unwrap(), "run.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("run.json") && e.contains("batchsize"), "{e}");
        let mut v = serde_json::to_value(TrainConfig::default()).unwrap();
        v["lr_min"] = 1.0.into();
        assert!(TrainConfig::parse(&serde_json::to_vec(&v).unwrap(), "run.json")
            .unwrap_err()
            .to_string()
            .contains("lr_min"));
    }
}
