//! GIRAF: text-conditioned diffusion of full-body human interactions with articulated objects,
//! one code path for the browser (wasm32 + WebGPU) and the native CLI.
//!
//! Layout (one component per file; see docs/ARCHITECTURE.md):
//! - [`skeleton`]: the 52-joint SMPL-X-ordered skeleton, 6D rotations, FK and skinning (glam and burn).
//! - [`body`]: the skinned body asset (converted MakeHuman mesh) and the SMPL-X npz loader.
//! - [`object`]: articulated objects (base + movable part), the procedural catalog, glTF I/O.
//! - [`geometry`]: triangle meshes, BVH, exact distances, inside/outside, SDF grid.
//! - [`features`]: dynamic BPS and contact labels.
//! - [`gltf`]: GLB writing and reading shared by body, objects and export.
//! - [`data`]: the data engine (synthetic corpus, augmentation, ParaHome loader, shards).
//! - [`eval`]: task success of generated interactions.
//! - [`export`]: animated glTF and BVH export of motion sequences.
//! - [`model`]: the motion layout and the denoiser (transformer + FiLM).
//! - [`diffusion`]: noise schedule, x0 objective, DDIM sampling.
//! - [`dno`]: diffusion noise optimisation (contact, collision, smoothness) through DDIM.
//! - [`generate`]: prompt + object + start pose → motion clip (CLI and browser share it).
//! - [`render`]: the wgpu renderer (WGSL in shaders/), headless natively and on a canvas in the web.
//! - `bench` (native): sampling and training timings, ours beside a PyTorch replica.
//! - `fuzz` (native): every decoder of outside bytes as a fuzz target (docs/reliability.md).
// Joint, leg and hand indices address several parallel arrays at once; an index loop reads
// truer than a zip of iterators there.
#![allow(clippy::needless_range_loop)]
#[cfg(not(target_arch = "wasm32"))]
pub mod bench;
pub mod body;
pub mod clip_view;
pub mod data;
pub mod decoding;
pub mod demo_scene;
pub mod diffusion;
pub mod dno;
pub mod error;
pub mod eval;
pub mod export;
pub mod features;
#[cfg(not(target_arch = "wasm32"))]
pub mod fuzz;
pub mod generate;
pub mod generator;
pub mod geometry;
pub mod gltf;
pub mod model;
pub mod object;
pub mod progress;
pub mod render;
pub mod request;
pub mod rng;
pub mod skeleton;
pub mod text;
#[cfg(not(target_arch = "wasm32"))]
pub mod train;
#[cfg(target_arch = "wasm32")]
pub mod web;

pub use error::{Error, Result};
