//! Motion export: animated glTF, BVH, and world positions (JSON).
pub mod bvh;
pub mod gltf_animation;
pub mod positions;
