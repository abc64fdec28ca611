//! Forward kinematics, once on glam types (renderer, data engine) and once on batched burn
//! tensors (model decoding and the differentiable DNO losses). Both follow the same recursion:
//! `R_j = R_parent · L_j`, `t_j = t_parent + R_parent · offset_j`, root `t_0 = root_translation`.
use burn::tensor::{Tensor, TensorData};
use glam::{Affine3A, Mat3, Mat4, Vec3};

use super::joints::{hand_effector_sites, EffectorSite, NUM_HAND_EFFECTORS, NUM_JOINTS, PARENTS};
use super::skeleton::{Pose, Skeleton};

/// World transforms of every joint for one pose.
#[derive(Clone, Debug)]
pub struct JointTransforms {
    /// `world_from_joint[j]` maps joint j's local frame to world.
    pub world_from_joint: Vec<Affine3A>,
}

impl JointTransforms {
    pub fn positions(&self) -> Vec<Vec3> {
        self.world_from_joint.iter().map(|t| Vec3::from(t.translation)).collect()
    }

    /// Skinning matrices `world_from_joint · joint_from_bind` for the renderer and LBS. With
    /// identity rest rotations, `joint_from_bind` is a translation by minus the rest position.
    pub fn skinning_matrices(&self, skeleton: &Skeleton) -> Vec<Mat4> {
        self.world_from_joint
            .iter()
            .zip(&skeleton.rest_positions)
            .map(|(w, &rest)| Mat4::from(*w) * Mat4::from_translation(-rest))
            .collect()
    }

    /// The 12 hand end-effector positions (`HAND_EFFECTOR_NAMES` order).
    pub fn hand_effectors(&self, skeleton: &Skeleton) -> [Vec3; NUM_HAND_EFFECTORS] {
        let tips = skeleton.fingertip_offsets();
        let sites = hand_effector_sites();
        std::array::from_fn(|i| match sites[i] {
            EffectorSite::Joint(j) => Vec3::from(self.world_from_joint[j].translation),
            EffectorSite::Fingertip { tip, phalanx } => {
                self.world_from_joint[phalanx].transform_point3(tips[tip])
            }
        })
    }
}

/// Forward kinematics for one pose.
pub fn forward_kinematics(skeleton: &Skeleton, pose: &Pose) -> JointTransforms {
    let offsets = skeleton.rest_offsets();
    let mut rot: Vec<Mat3> = Vec::with_capacity(NUM_JOINTS);
    let mut pos: Vec<Vec3> = Vec::with_capacity(NUM_JOINTS);
    for j in 0..NUM_JOINTS {
        match PARENTS[j] {
            p if p < 0 => {
                rot.push(pose.rotations[j]);
                pos.push(pose.root_translation);
            }
            p => {
                let p = p as usize;
                rot.push(rot[p] * pose.rotations[j]);
                pos.push(pos[p] + rot[p] * offsets[j]);
            }
        }
    }
    JointTransforms {
        world_from_joint: rot
            .iter()
            .zip(&pos)
            .map(|(r, t)| Affine3A::from_mat3_translation(*r, *t))
            .collect(),
    }
}

/// World joint frames for a batch of poses.
#[derive(Clone, Debug)]
pub struct JointTransformsTensor {
    /// World rotation of each joint. Shape `[B, NUM_JOINTS, 3, 3]`, row-major.
    pub rotations: Tensor<4>,
    /// World position of each joint. Shape `[B, NUM_JOINTS, 3]`.
    pub positions: Tensor<3>,
}

fn vec3s_tensor(v: &[Vec3], device: &burn::tensor::Device) -> Tensor<2> {
    let flat: Vec<f32> = v.iter().flat_map(|p| p.to_array()).collect();
    Tensor::from_data(TensorData::new(flat, [v.len(), 3]), device)
}

/// The skeleton's constants on a device (rest offsets, fingertip offsets), uploaded once:
/// the DNO loop runs forward kinematics on every iteration and must not rebuild them.
#[derive(Clone, Debug)]
pub struct SkeletonTensors {
    /// Rest offset of each joint from its parent. Shape `[NUM_JOINTS, 3]`.
    pub offsets: Tensor<2>,
    /// Fingertip site offsets in their distal phalanx frames. Shape `[10, 3]`.
    pub fingertips: Tensor<2>,
}

impl SkeletonTensors {
    pub fn new(skeleton: &Skeleton, device: &burn::tensor::Device) -> Self {
        Self {
            offsets: vec3s_tensor(&skeleton.rest_offsets(), device),
            fingertips: vec3s_tensor(&skeleton.fingertip_offsets(), device),
        }
    }

    /// Batched, differentiable forward kinematics.
    ///
    /// # Shapes
    /// - `local_rotations`: `[B, NUM_JOINTS, 3, 3]` (row-major local rotations)
    /// - `root_translation`: `[B, 3]` (pelvis world position)
    pub fn forward_kinematics(
        &self,
        local_rotations: Tensor<4>,
        root_translation: Tensor<2>,
    ) -> JointTransformsTensor {
        let [b, _, _, _] = local_rotations.dims();
        let mut rot: Vec<Tensor<3>> = Vec::with_capacity(NUM_JOINTS);
        let mut pos: Vec<Tensor<2>> = Vec::with_capacity(NUM_JOINTS);
        for j in 0..NUM_JOINTS {
            let local = local_rotations.clone().narrow(1, j, 1).reshape([b, 3, 3]);
            match PARENTS[j] {
                p if p < 0 => {
                    rot.push(local);
                    pos.push(root_translation.clone());
                }
                p => {
                    let p = p as usize;
                    let offset = self.offsets.clone().narrow(0, j, 1);
                    let t = pos[p].clone() + rotate_broadcast(rot[p].clone(), offset);
                    rot.push(rot[p].clone().matmul(local));
                    pos.push(t);
                }
            }
        }
        JointTransformsTensor { rotations: Tensor::stack(rot, 1), positions: Tensor::stack(pos, 1) }
    }

    /// The 12 hand end-effectors from batched joint frames.
    ///
    /// # Shapes
    /// - output: `[B, NUM_HAND_EFFECTORS, 3]`
    pub fn hand_effectors(&self, joints: &JointTransformsTensor) -> Tensor<3> {
        let [b, _, _] = joints.positions.dims();
        let sites: Vec<Tensor<2>> = hand_effector_sites()
            .iter()
            .map(|site| match *site {
                EffectorSite::Joint(j) => joints.positions.clone().narrow(1, j, 1).reshape([b, 3]),
                EffectorSite::Fingertip { tip, phalanx } => {
                    let r = joints.rotations.clone().narrow(1, phalanx, 1).reshape([b, 3, 3]);
                    let t = joints.positions.clone().narrow(1, phalanx, 1).reshape([b, 3]);
                    t + rotate_broadcast(r, self.fingertips.clone().narrow(0, tip, 1))
                }
            })
            .collect();
        Tensor::stack(sites, 1)
    }
}

/// Batched, differentiable forward kinematics (uploads the skeleton's constants on every call;
/// use [`SkeletonTensors`] in loops).
///
/// # Shapes
/// - `local_rotations`: `[B, NUM_JOINTS, 3, 3]` (row-major local rotations)
/// - `root_translation`: `[B, 3]` (pelvis world position)
pub fn forward_kinematics_tensor(
    skeleton: &Skeleton,
    local_rotations: Tensor<4>,
    root_translation: Tensor<2>,
) -> JointTransformsTensor {
    SkeletonTensors::new(skeleton, &local_rotations.device())
        .forward_kinematics(local_rotations, root_translation)
}

/// `R · v` for rotations `[B, 3, 3]` and a single vector `[1, 3]` shared by the batch.
fn rotate_broadcast(r: Tensor<3>, v: Tensor<2>) -> Tensor<2> {
    let [b, _, _] = r.dims();
    (r * v.reshape([1, 1, 3])).sum_dim(2).reshape([b, 3])
}

/// The 12 hand end-effectors from batched joint frames (see [`SkeletonTensors::hand_effectors`]).
///
/// # Shapes
/// - output: `[B, NUM_HAND_EFFECTORS, 3]`
pub fn hand_effectors_tensor(skeleton: &Skeleton, joints: &JointTransformsTensor) -> Tensor<3> {
    SkeletonTensors::new(skeleton, &joints.positions.device()).hand_effectors(joints)
}
