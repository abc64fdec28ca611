//! Linear blend skinning, once on glam types (CPU reference, export) and once on batched burn
//! tensors (differentiable body vertices for the DNO collision loss). The GPU renderer does the
//! same sum in `shaders/skinned_mesh.wgsl`.
use burn::tensor::{Tensor, TensorData};
use glam::{Mat4, Vec3};

use super::forward_kinematics::JointTransformsTensor;
use super::joints::NUM_JOINTS;
use super::skeleton::Skeleton;

/// Up to four joint influences per vertex, weights summing to one.
#[derive(Clone, Debug, PartialEq)]
pub struct SkinWeights {
    pub joints: Vec<[u16; 4]>,
    pub weights: Vec<[f32; 4]>,
}

impl SkinWeights {
    /// Dense `[V, NUM_JOINTS]` weight matrix for the tensor path.
    pub fn dense(&self) -> Vec<f32> {
        let mut w = vec![0.0; self.joints.len() * NUM_JOINTS];
        for (v, (js, ws)) in self.joints.iter().zip(&self.weights).enumerate() {
            for k in 0..4 {
                w[v * NUM_JOINTS + js[k] as usize] += ws[k];
            }
        }
        w
    }
}

/// Skins rest vertices with skinning matrices (`JointTransforms::skinning_matrices`).
pub fn skin_vertices(rest: &[Vec3], skin: &SkinWeights, skinning_matrices: &[Mat4]) -> Vec<Vec3> {
    (0..rest.len()).map(|v| skin_vertex(rest, skin, skinning_matrices, v)).collect()
}

/// Rest vertex `v` skinned (one vertex of [`skin_vertices`]): for code that needs a few
/// vertices of every frame (the hands), not the whole mesh.
pub fn skin_vertex(
    rest: &[Vec3],
    skin: &SkinWeights,
    skinning_matrices: &[Mat4],
    v: usize,
) -> Vec3 {
    let (js, ws) = (&skin.joints[v], &skin.weights[v]);
    (0..4)
        .filter(|&k| ws[k] != 0.0)
        .map(|k| ws[k] * skinning_matrices[js[k] as usize].transform_point3(rest[v]))
        .sum()
}

/// Constant tensors of a skinned mesh, built once and reused every DNO iteration.
#[derive(Clone, Debug)]
pub struct SkinTensors {
    /// Rest vertices. Shape `[V, 3]`.
    pub rest_vertices: Tensor<2>,
    /// Dense skin weights. Shape `[V, NUM_JOINTS]`.
    pub weights: Tensor<2>,
    /// Rest joint positions. Shape `[NUM_JOINTS, 3]`.
    pub rest_joints: Tensor<2>,
}

impl SkinTensors {
    pub fn new(
        skeleton: &Skeleton,
        rest: &[Vec3],
        skin: &SkinWeights,
        device: &burn::tensor::Device,
    ) -> Self {
        let flat = |v: &[Vec3]| v.iter().flat_map(|p| p.to_array()).collect::<Vec<f32>>();
        Self {
            rest_vertices: Tensor::from_data(TensorData::new(flat(rest), [rest.len(), 3]), device),
            weights: Tensor::from_data(
                TensorData::new(skin.dense(), [rest.len(), NUM_JOINTS]),
                device,
            ),
            rest_joints: Tensor::from_data(
                TensorData::new(flat(&skeleton.rest_positions), [NUM_JOINTS, 3]),
                device,
            ),
        }
    }
}

/// Batched, differentiable linear blend skinning:
/// `v' = Σ_k w_vk (R_k (v − rest_k) + t_k)`, the weights blending the 3×4 transforms first.
///
/// # Shapes
/// - joints: rotations `[B, J, 3, 3]`, positions `[B, J, 3]`
/// - output: `[B, V, 3]`
pub fn skin_vertices_tensor(skin: &SkinTensors, joints: &JointTransformsTensor) -> Tensor<3> {
    let [b, j, _, _] = joints.rotations.dims();
    let [v, _] = skin.rest_vertices.dims();
    // Translation part of world_from_joint · joint_from_bind: t_k − R_k · rest_k.
    let r_rest =
        (joints.rotations.clone() * skin.rest_joints.clone().reshape([1, j, 1, 3])).sum_dim(3);
    let t = joints.positions.clone() - r_rest.reshape([b, j, 3]);
    let per_joint = Tensor::cat(vec![joints.rotations.clone().reshape([b, j, 9]), t], 2); // [B, J, 12]
    let blended = skin.weights.clone().reshape([1, v, j]).matmul(per_joint); // [B, V, 12]
    let rot = blended.clone().narrow(2, 0, 9).reshape([b, v, 3, 3]);
    let trans = blended.narrow(2, 9, 3);
    let rotated =
        (rot * skin.rest_vertices.clone().reshape([1, v, 1, 3])).sum_dim(3).reshape([b, v, 3]);
    rotated + trans
}
