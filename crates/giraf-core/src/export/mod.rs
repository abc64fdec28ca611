//! Motion export: animated glTF (and BVH).
pub mod bvh;
pub mod gltf_animation;
