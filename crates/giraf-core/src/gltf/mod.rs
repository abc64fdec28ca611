//! GLB writing and reading shared by the body, the objects and motion export.
//!
//! - [`writer`]: [`GlbBuilder`], a small serde_json-based GLB 2.0 writer (meshes, materials,
//!   nodes with extras, skins, LINEAR animations, scenes).
//! - [`reader`]: [`GlbDocument`], bounds-checked accessor decoding and node transforms on top of
//!   the `gltf` crate; malformed input always gives [`crate::Error::Gltf`], never a panic.
//!
//! Inside this crate the external crate is `::gltf` (this module shadows it).
pub mod reader;
pub mod writer;

pub use reader::{read_glb, GlbDocument};
pub use writer::{Channel, ChannelValues, GlbBuilder, Material, Node, Primitive};

#[cfg(test)]
pub(crate) mod tests;
