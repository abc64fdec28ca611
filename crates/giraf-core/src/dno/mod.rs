//! Diffusion noise optimisation (DNO, after Karunratanakul et al. 2023) — GIRAF's refinement
//! stage: sample with a short differentiable DDIM solver, score the final x̂0 with
//! scene-aware losses, back-propagate through every solver step to the initial noise, update the
//! noise with Adam, and finally regenerate the clip from the optimised noise.
//!
//! - [`config`]: the named settings (stages, loss weights, optimiser, solver steps).
//! - [`scene`]: constants on the device (SDF grids, skeleton, skin subset, contact vertices) and
//!   the differentiable decoding of a clip.
//! - [`losses`]: L_contact, L_collision, L_smooth.
//! - [`optimizer`]: Adam on the noise with per-sample gradient normalisation.
//! - [`run`]: the loop, one iteration per call, for the CLI and the page.
pub mod config;
pub mod losses;
pub mod optimizer;
pub mod run;
pub mod scene;
#[cfg(test)]
mod tests;

pub use config::{DnoConfig, DnoStage, LossWeights};
#[cfg(not(target_arch = "wasm32"))]
pub use run::{refine, Refined};
pub use run::{DnoRun, IterationReport};
