//! The 52-joint skeleton: joint table, 6D rotations, forward kinematics, linear blend skinning.
//! Each operation exists once on glam types and once on batched burn tensors; the tests below
//! hold the two to 1e-5.
pub mod forward_kinematics;
pub mod joints;
pub mod rotation6d;
#[allow(clippy::module_inception)] // skeleton::skeleton: the type's file, beside joints and FK
pub mod skeleton;
pub mod skinning;

pub use forward_kinematics::*;
pub use joints::*;
pub use rotation6d::*;
pub use skeleton::*;
pub use skinning::*;

#[cfg(test)]
mod tests;
