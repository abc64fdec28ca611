//! The network: the motion layout, the denoiser (transformer + FiLM) and its configuration, and
//! the codec between scenes and the network's inputs ([`motion_features`]: sequences ⇄ motion
//! rows, object geometry, statistics; [`object_condition`]: the static object-shape token).
//! The diffusion process lives in [`crate::diffusion`], the training loop in `crate::train`.
pub mod activation;
pub mod bundle;
pub mod clip_history;
pub mod config;
pub mod denoiser;
pub mod dropout;
pub mod encoder_layer;
pub mod file_set;
pub mod film;
pub mod flops;
pub mod intent;
pub mod layout;
pub mod motion_features;
pub mod object_condition;
pub mod output_smoothing;
pub mod path_intent;

pub use bundle::{ModelBundle, ModelConfig};
pub use config::{DenoiserConfig, OBJECT_GEOMETRY_DIM};
pub use denoiser::{Denoiser, DenoiserInput};
pub use layout::{Group, MotionLayout};
