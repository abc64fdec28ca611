//! Articulated objects: a static base and a movable part on a revolute or prismatic joint.
//!
//! - [`joint`]: [`JointKind`], [`ArticulationJoint`] (axis, pivot, limits in the base frame) and
//!   the paper's object state [`ObjectState`] = {hinge angle, translation}.
//! - [`articulated`]: [`ArticulatedObject`] (base, parts, placement), part and world transforms.
//!   GIRAF interacts with one movable part, [`ArticulatedObject::primary_part`]: the part dynamic
//!   BPS is canonicalised to and the object state drives. The closet has two doors (`part_1`,
//!   `part_2`); `part_1` (left door) is its primary part, the other stays closed unless posed.
//! - [`catalog`]: procedural drawer, microwave, refrigerator, washing machine, closet.
//! - [`gltf_io`]: GLB writing/reading following docs/objects.md, and `write_catalog`.
//!
//! Frames: the base frame is y up, front +z, the base standing on y = 0 around the origin
//! (metres); [`Placement`] maps it into the world.
pub mod articulated;
pub mod catalog;
pub mod gltf_io;
pub mod joint;

pub use articulated::{ArticulatedObject, Part, Placement};
pub use catalog::{check_closed, CatalogParams, CategoryInfo, ObjectCategory, CATEGORIES};
#[cfg(not(target_arch = "wasm32"))]
pub use gltf_io::write_catalog;
pub use gltf_io::{MAX_OBJECT_GLB_BYTES, MAX_OBJECT_TRIANGLES};
pub use joint::{ArticulationJoint, JointKind, ObjectState};

#[cfg(test)]
mod tests;
