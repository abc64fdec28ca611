//! Motion export: animated glTF, BVH, world positions (JSON) and, natively, AMASS's SMPL-X npz.
#[cfg(not(target_arch = "wasm32"))]
pub mod amass;
pub mod bvh;
pub mod gltf_animation;
pub mod positions;
