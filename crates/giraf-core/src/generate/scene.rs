//! What a generation starts from ([`Scene`]) and how it samples ([`SampleOptions`]).

use crate::data::sequence::ObjectSpec;
use crate::error::{Error, Result};
use crate::model::bundle::ModelBundle;
use crate::object::ArticulatedObject;
use crate::skeleton::Pose;

/// Objects uploaded in the page are named `upload:<file name>`, never a catalog name.
pub const UPLOAD_PREFIX: &str = "upload:";

/// Most chained windows a generation may ask for.
pub const MAX_WINDOWS: usize = 64;

/// What the person starts from.
#[derive(Clone, Debug)]
pub struct Scene {
    /// The object (its spec is kept for the output sequence) and its placement inside.
    pub object: Option<(ObjectSpec, ArticulatedObject)>,
    /// Joint value of the movable part at the start (radians or metres).
    pub initial_state: f32,
    pub start_pose: Pose,
}

/// Sampling settings.
#[derive(Clone, Debug)]
pub struct SampleOptions {
    pub seed: u64,
    pub sample_steps: usize,
    pub guidance_scale: f32,
    /// Number of chained windows (1 = one window).
    pub windows: usize,
    /// Frames each window inherits from the previous one.
    pub chain_overlap: usize,
    /// The first window's locomotion mask before the first prediction (the model's own,
    /// `DiffusionConfig::mask_init`).
    pub mask_init: crate::diffusion::MaskInit,
}

impl SampleOptions {
    pub fn from_bundle(bundle: &ModelBundle, seed: u64) -> Self {
        let c = &bundle.config;
        Self {
            seed,
            sample_steps: c.diffusion.sample_steps,
            guidance_scale: c.diffusion.guidance_scale,
            windows: 1,
            chain_overlap: c.denoiser.max_prefix_frames.min(8),
            mask_init: c.diffusion.mask_init,
        }
    }

    pub fn validate(&self, bundle: &ModelBundle) -> Result<()> {
        let d = &bundle.config.denoiser;
        if self.sample_steps == 0 || self.sample_steps > bundle.config.diffusion.train_steps {
            return Err(Error::invalid(format!(
                "sample steps {} must be in 1..={}",
                self.sample_steps, bundle.config.diffusion.train_steps
            )));
        }
        if !self.guidance_scale.is_finite() || !(0.0..=20.0).contains(&self.guidance_scale) {
            return Err(Error::invalid(format!(
                "guidance scale {} must be in [0, 20]",
                self.guidance_scale
            )));
        }
        if self.windows == 0 || self.windows > MAX_WINDOWS {
            return Err(Error::invalid(format!(
                "windows {} must be in 1..={MAX_WINDOWS}",
                self.windows
            )));
        }
        if self.chain_overlap == 0 || self.chain_overlap > d.max_prefix_frames {
            return Err(Error::invalid(format!(
                "chain overlap {} must be in 1..={}",
                self.chain_overlap, d.max_prefix_frames
            )));
        }
        Ok(())
    }

    /// Model frames of the whole clip.
    pub fn total_frames(&self, window_frames: usize) -> usize {
        window_frames + (self.windows - 1) * (window_frames - self.chain_overlap)
    }
}
