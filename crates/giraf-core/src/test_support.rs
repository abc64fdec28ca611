//! Fixtures the tests of this crate and of the crates above it share (feature `test-support`,
//! which `giraf`'s dev-dependency turns on): the committed body, the rig built from it, a tiny
//! denoiser config.
use crate::body::Body;
use crate::data::rig::Rig;
use crate::model::config::DenoiserConfig;

/// The committed body asset (assets/body.glb).
pub fn shipped_body() -> Body {
    let path = std::path::Path::new(crate::REPO_ROOT).join("assets/body.glb");
    let bytes = crate::error::read_file(path).expect("assets/body.glb is committed");
    Body::from_glb(&bytes, "assets/body.glb").unwrap()
}

/// The rig of the committed body.
pub fn test_rig() -> Rig {
    Rig::new(&shipped_body().skeleton)
}

/// A denoiser small enough to run a step in milliseconds in a debug build.
pub fn tiny_config() -> DenoiserConfig {
    DenoiserConfig {
        d_model: 32,
        n_layers: 2,
        n_heads: 4,
        d_ff: 64,
        dropout: 0.0,
        window_frames: 12,
        fps: 15.0,
        max_prefix_frames: 3,
        text_dim: 8,
        bps_points: 16,
        bps_seed: 0,
        bps_motion_indices: vec![0, 3, 7, 11],
        bps_contact_threshold_m: 0.02,
        near_object_m: crate::data::labels::PAPER_NEAR_OBJECT_M,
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
