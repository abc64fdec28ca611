//! GIRAF: text-conditioned diffusion of full-body human interactions with articulated objects,
//! one code path for the browser (wasm32 + WebGPU) and the native CLI.
//!
//! Two crates (docs/ARCHITECTURE.md, "Crates"): `giraf-core` (crates/giraf-core) holds everything
//! the browser runs — body, objects, features, the data engine, the network, diffusion, DNO,
//! generation, the renderer and the wasm-bindgen face — and is re-exported here module by module,
//! so `giraf::model`, `giraf::generate` … name the same items as ever. This crate adds what only
//! runs natively and must never reach the wasm:
//! - [`train`]: the trainer (dataset windows, losses, the fitted heads, checkpoints).
//! - [`eval`]: task success, the hard set, the protocol, the evaluator, DNO and seed sweeps.
//! - [`bench`]: sampling and training timings, ours beside a PyTorch replica.
//! - [`fuzz`]: every decoder of outside bytes as a fuzz target (docs/reliability.md).
//! - the `giraf` CLI (src/bin/giraf).
#![allow(clippy::needless_range_loop)]
pub use giraf_core::{
    body, clip_transfer, clip_view, data, decoding, demo_scene, diffusion, dno, error, export,
    features, generate, generator, geometry, gltf, model, motion_file, object, progress, render,
    request, rng, skeleton, text, Error, Result, REPO_ROOT,
};

pub mod bench;
pub mod eval;
pub mod fuzz;
pub mod train;
