//! GIRAF's core: everything the browser runs (and the native CLI shares) — the body, objects,
//! features, the data engine, the network, diffusion, DNO, generation, the renderer and the
//! wasm-bindgen face. Training, evaluation, fuzzing, benchmarks and the CLI live in the `giraf`
//! crate above it, so the compiler keeps them out of the wasm and an edit there does not rebuild
//! it (docs/ARCHITECTURE.md, "Crates").
//!
//! Layout (one component per file; see docs/ARCHITECTURE.md):
//! - [`skeleton`]: the 52-joint SMPL-X-ordered skeleton, 6D rotations, FK and skinning (glam and burn).
//! - [`body`]: the skinned body asset (converted MakeHuman mesh) and the SMPL-X npz loader.
//! - [`object`]: articulated objects (base + movable part), the procedural catalog, glTF I/O.
//! - [`geometry`]: triangle meshes, BVH, exact distances, inside/outside, SDF grid.
//! - [`features`]: dynamic BPS and contact labels.
//! - [`gltf`]: GLB writing and reading shared by body, objects and export.
//! - [`data`]: the data engine (synthetic corpus, augmentation, ParaHome loader, shards).
//! - [`export`]: animated glTF and BVH export of motion sequences.
//! - [`model`]: the motion layout and the denoiser (transformer + FiLM).
//! - [`diffusion`]: noise schedule, x0 objective, DDIM sampling.
//! - [`dno`]: diffusion noise optimisation (contact, collision, smoothness) through DDIM.
//! - [`generate`]: prompt + object + start pose → motion clip (CLI and browser share it).
//! - [`render`]: the wgpu renderer (WGSL in shaders/), headless natively and on a canvas in the web.
// Joint, leg and hand indices address several parallel arrays at once; an index loop reads
// truer than a zip of iterators there.
#![allow(clippy::needless_range_loop)]
pub mod body;
pub mod clip_transfer;
pub mod clip_view;
pub mod data;
pub mod decoding;
pub mod demo_scene;
pub mod diffusion;
pub mod dno;
pub mod error;
pub mod export;
pub mod features;
pub mod fuzz_inputs;
pub mod generate;
pub mod generator;
pub mod geometry;
pub mod gltf;
pub mod model;
pub mod motion_file;
pub mod object;
pub mod progress;
pub mod render;
pub mod request;
pub mod rng;
pub mod skeleton;
#[cfg(any(test, feature = "test-support"))]
pub mod test_support;
pub mod text;
#[cfg(target_arch = "wasm32")]
pub mod web;

pub use error::{Error, Result};

/// The repository's root (assets/, shaders/, tests/fixtures/ …), two levels above this crate.
#[cfg(not(target_arch = "wasm32"))]
pub const REPO_ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
