//! Per-frame features: dynamic BPS and contact labels.
//!
//! - [`bps`]: the CPU reference (basis, part normalization, o_d, hand distances, contact labels).
//! - [`bps_tensor`]: the same as batched, differentiable burn tensor ops (WebGPU-safe).
//! - [`bps_bench`]: timing of the per-frame and one-off costs (native only; `giraf bench bps`).
pub mod bps;
#[cfg(not(target_arch = "wasm32"))]
pub mod bps_bench;
pub mod bps_tensor;

pub use bps::{hand_distance_index, BpsBasis, BpsConfig, DynamicBps, PartNormalization};
pub use bps_tensor::DynamicBpsTensors;
