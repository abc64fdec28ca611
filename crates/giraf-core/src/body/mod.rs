//! The skinned body: rest mesh, skeleton and skin weights. The shipped body is the CC0 MakeHuman
//! mesh converted by [`makehuman`] into `assets/body.glb` ([`gltf_io`]); a user with an SMPL-X
//! model file can load it instead ([`smplx_npz`]).
pub mod gltf_io;
pub mod makehuman;
#[cfg(not(target_arch = "wasm32"))]
pub mod smplx_npz;

use glam::{Mat4, Vec3};

use crate::error::{Error, Result};
use crate::geometry::TriMesh;
use crate::skeleton::{forward_kinematics, Pose, Skeleton, SkinWeights, NUM_JOINTS};

#[derive(Clone, Debug, PartialEq)]
pub struct Body {
    pub skeleton: Skeleton,
    /// Rest-pose mesh (metres, world axes, soles on y = 0).
    pub mesh: TriMesh,
    /// Rest-pose vertex normals.
    pub normals: Vec<Vec3>,
    pub skin: SkinWeights,
}

impl Body {
    pub fn new(skeleton: Skeleton, mesh: TriMesh, skin: SkinWeights) -> Result<Self> {
        mesh.validate("body mesh")?;
        let n = mesh.positions.len();
        if skin.joints.len() != n || skin.weights.len() != n {
            return Err(Error::invalid(format!(
                "body: {n} vertices but {} skin joint and {} weight entries",
                skin.joints.len(),
                skin.weights.len()
            )));
        }
        for (v, (js, ws)) in skin.joints.iter().zip(&skin.weights).enumerate() {
            if js.iter().any(|&j| j as usize >= NUM_JOINTS) {
                return Err(Error::invalid(format!(
                    "body: vertex {v} names a joint past {NUM_JOINTS}"
                )));
            }
            let s: f32 = ws.iter().sum();
            if !s.is_finite() || (s - 1.0).abs() > 1e-3 || ws.iter().any(|&w| w < 0.0) {
                return Err(Error::invalid(format!(
                    "body: vertex {v} skin weights {ws:?} do not sum to 1"
                )));
            }
        }
        let normals = mesh.vertex_normals();
        Ok(Self { skeleton, mesh, normals, skin })
    }

    /// Skinning matrices of the rest pose (all identity), for the renderer's first frame.
    pub fn rest_skinning_matrices(&self) -> Vec<Mat4> {
        self.skinning_matrices(&self.skeleton.rest_pose())
    }

    pub fn skinning_matrices(&self, pose: &Pose) -> Vec<Mat4> {
        forward_kinematics(&self.skeleton, pose).skinning_matrices(&self.skeleton)
    }

    /// Posed vertices on the CPU.
    pub fn posed_vertices(&self, pose: &Pose) -> Vec<Vec3> {
        crate::skeleton::skin_vertices(
            &self.mesh.positions,
            &self.skin,
            &self.skinning_matrices(pose),
        )
    }

    /// The posed positions of the vertices `indices` only, in their order (the hands of every
    /// frame cost a fraction of the whole mesh).
    pub fn posed_vertices_at(&self, pose: &Pose, indices: &[usize]) -> Vec<Vec3> {
        let matrices = self.skinning_matrices(pose);
        indices
            .iter()
            .map(|&v| crate::skeleton::skin_vertex(&self.mesh.positions, &self.skin, &matrices, v))
            .collect()
    }
}

#[cfg(all(test, not(target_arch = "wasm32")))]
pub(crate) mod tests;
