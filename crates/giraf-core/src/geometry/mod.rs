//! Geometry: meshes and the distance queries behind BPS, contact labels and the collision loss.
//!
//! - [`distance`]: exact point–triangle closest points (the primitive every query bottoms out in).
//! - [`aabb`], [`bvh`]: the hierarchy that makes closest-point queries logarithmic.
//! - [`inside`]: inside/outside by the (hierarchical, exact) generalized winding number.
//! - [`sdf`]: a signed-distance grid with CPU and differentiable burn-tensor trilinear sampling.
//! - [`shapes`]: boxes, spheres and random closed meshes with known geometry, for tests.
pub mod aabb;
pub mod bvh;
pub mod distance;
pub mod inside;
pub mod mesh;
pub mod sdf;
pub mod shapes;

pub use aabb::Aabb;
pub use bvh::{Bvh, SurfaceHit};
pub use inside::WindingNumber;
pub use mesh::TriMesh;
pub use sdf::{SdfGrid, SdfGridConfig, SdfGridTensor};
