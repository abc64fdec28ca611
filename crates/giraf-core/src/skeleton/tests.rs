//! glam vs tensor agreement for FK, hand effectors and skinning.
use burn::tensor::{Device, Tensor, TensorData};
use glam::{Mat3, Quat, Vec3};

use super::*;
use crate::rng::SplitMix64;

/// A skeleton with random (but tree-consistent) rest positions; no asset needed.
pub(crate) fn random_skeleton(rng: &mut SplitMix64) -> Skeleton {
    let mut rest = vec![Vec3::ZERO; NUM_JOINTS];
    rest[0] = Vec3::new(0.0, 0.9, 0.0);
    for j in 1..NUM_JOINTS {
        let p = PARENTS[j] as usize;
        rest[j] = rest[p] + Vec3::new(rng.normal(), rng.normal(), rng.normal()) * 0.1;
    }
    let tips = hand_effector_sites()
        .iter()
        .filter_map(|s| match *s {
            EffectorSite::Fingertip { phalanx, .. } => {
                Some(rest[phalanx] + Vec3::new(0.0, -0.02, 0.01))
            }
            _ => None,
        })
        .collect();
    Skeleton::new(rest, tips).unwrap()
}

fn random_pose(rng: &mut SplitMix64) -> Pose {
    Pose {
        root_translation: Vec3::new(rng.normal(), 0.9 + 0.1 * rng.normal(), rng.normal()),
        rotations: (0..NUM_JOINTS)
            .map(|_| {
                let axis = Vec3::new(rng.normal(), rng.normal(), rng.normal()).normalize();
                Mat3::from_quat(Quat::from_axis_angle(axis, rng.uniform(-1.5, 1.5)))
            })
            .collect(),
    }
}

fn poses_to_tensors(poses: &[Pose], device: &Device) -> (Tensor<4>, Tensor<2>) {
    let rot: Vec<f32> = poses
        .iter()
        .flat_map(|p| p.rotations.iter().flat_map(|m| m.transpose().to_cols_array()))
        .collect();
    let root: Vec<f32> = poses.iter().flat_map(|p| p.root_translation.to_array()).collect();
    (
        Tensor::from_data(TensorData::new(rot, [poses.len(), NUM_JOINTS, 3, 3]), device),
        Tensor::from_data(TensorData::new(root, [poses.len(), 3]), device),
    )
}

#[test]
fn rest_pose_fk_returns_rest_positions() {
    let mut rng = SplitMix64::new(10);
    let skel = random_skeleton(&mut rng);
    let fk = forward_kinematics(&skel, &skel.rest_pose());
    for (a, b) in fk.positions().iter().zip(&skel.rest_positions) {
        assert!(a.abs_diff_eq(*b, 1e-6));
    }
    for m in fk.skinning_matrices(&skel) {
        assert!(m.abs_diff_eq(glam::Mat4::IDENTITY, 1e-6));
    }
}

#[test]
fn fk_and_effectors_glam_equal_tensor() {
    let device = Device::flex();
    let mut rng = SplitMix64::new(11);
    let skel = random_skeleton(&mut rng);
    let poses: Vec<Pose> = (0..6).map(|_| random_pose(&mut rng)).collect();
    let (rot, root) = poses_to_tensors(&poses, &device);
    let fk_t = forward_kinematics_tensor(&skel, rot, root);
    let eff_t = hand_effectors_tensor(&skel, &fk_t).into_data().try_to_vec::<f32>().unwrap();
    let pos_t = fk_t.positions.into_data().try_to_vec::<f32>().unwrap();
    let rot_t = fk_t.rotations.into_data().try_to_vec::<f32>().unwrap();
    for (b, pose) in poses.iter().enumerate() {
        let fk = forward_kinematics(&skel, pose);
        for j in 0..NUM_JOINTS {
            let p = fk.world_from_joint[j].translation;
            for c in 0..3 {
                assert!((pos_t[(b * NUM_JOINTS + j) * 3 + c] - p[c]).abs() < 1e-5, "joint {j}");
            }
            let m = Mat3::from(fk.world_from_joint[j].matrix3);
            for r in 0..3 {
                for c in 0..3 {
                    assert!(
                        (rot_t[((b * NUM_JOINTS + j) * 3 + r) * 3 + c] - m.row(r)[c]).abs() < 1e-5
                    );
                }
            }
        }
        let eff = fk.hand_effectors(&skel);
        for (e, p) in eff.iter().enumerate() {
            for c in 0..3 {
                assert!((eff_t[(b * NUM_HAND_EFFECTORS + e) * 3 + c] - p[c]).abs() < 1e-5);
            }
        }
    }
}

#[test]
fn skinning_glam_equals_tensor() {
    let device = Device::flex();
    let mut rng = SplitMix64::new(12);
    let skel = random_skeleton(&mut rng);
    let n = 300;
    let rest: Vec<Vec3> =
        (0..n).map(|_| Vec3::new(rng.normal(), rng.normal() + 1.0, rng.normal()) * 0.5).collect();
    let skin = SkinWeights {
        joints: (0..n)
            .map(|_| std::array::from_fn(|_| (rng.next_u64() % NUM_JOINTS as u64) as u16))
            .collect(),
        weights: (0..n)
            .map(|_| {
                let w: [f32; 4] = std::array::from_fn(|_| rng.uniform(0.0, 1.0));
                let s: f32 = w.iter().sum();
                w.map(|x| x / s)
            })
            .collect(),
    };
    let poses: Vec<Pose> = (0..3).map(|_| random_pose(&mut rng)).collect();
    let (rot, root) = poses_to_tensors(&poses, &device);
    let fk_t = forward_kinematics_tensor(&skel, rot, root);
    let skin_t = SkinTensors::new(&skel, &rest, &skin, &device);
    let verts_t = skin_vertices_tensor(&skin_t, &fk_t).into_data().try_to_vec::<f32>().unwrap();
    for (b, pose) in poses.iter().enumerate() {
        let mats = forward_kinematics(&skel, pose).skinning_matrices(&skel);
        let verts = skin_vertices(&rest, &skin, &mats);
        for (v, p) in verts.iter().enumerate() {
            for c in 0..3 {
                let d = (verts_t[(b * n + v) * 3 + c] - p[c]).abs();
                assert!(d < 1e-5, "vertex {v}: {d}");
            }
        }
    }
}

#[test]
fn skinning_is_differentiable() {
    let ad = Device::flex().autodiff();
    let mut rng = SplitMix64::new(13);
    let skel = random_skeleton(&mut rng);
    let poses: Vec<Pose> = (0..2).map(|_| random_pose(&mut rng)).collect();
    let (rot, root) = poses_to_tensors(&poses, &ad);
    let root = root.require_grad();
    let rest = vec![Vec3::new(0.1, 1.0, 0.0), Vec3::new(-0.2, 0.5, 0.1)];
    let skin = SkinWeights { joints: vec![[0, 1, 2, 3]; 2], weights: vec![[0.25; 4]; 2] };
    let skin_t = SkinTensors::new(&skel, &rest, &skin, &ad);
    let verts = skin_vertices_tensor(&skin_t, &forward_kinematics_tensor(&skel, rot, root.clone()));
    let grads = verts.sum().backward();
    // Every vertex moves one-for-one with the root translation: d(sum)/d(root) = V per axis.
    let g = root.grad(&grads).unwrap().into_data().try_to_vec::<f32>().unwrap();
    for x in g {
        assert!((x - 2.0).abs() < 1e-5, "{x}");
    }
}

#[test]
fn bad_poses_and_skeletons_are_clear_errors() {
    let mut rng = SplitMix64::new(14);
    let skel = random_skeleton(&mut rng);
    let mut pose = skel.rest_pose();
    pose.rotations[20] = Mat3::from_cols(Vec3::NAN, Vec3::Y, Vec3::Z);
    assert!(pose.validate().unwrap_err().to_string().contains("left_wrist"));
    pose = skel.rest_pose();
    pose.root_translation.y = f32::INFINITY;
    assert!(pose.validate().unwrap_err().to_string().contains("root"));
    pose.rotations.pop();
    assert!(pose.validate().is_err());
    assert!(Skeleton::new(vec![Vec3::ZERO; 3], vec![Vec3::ZERO; 10]).is_err());
}
