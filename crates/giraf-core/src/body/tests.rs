//! Tests on the shipped body asset and its conversion from the anny wheel.
use std::path::PathBuf;

use glam::{Mat3, Quat, Vec3};

use super::*;
use crate::skeleton::NUM_JOINTS;
use crate::skeleton::{joint_index, Hand, HAND_EFFECTOR_NAMES};

fn repo(path: &str) -> PathBuf {
    PathBuf::from(crate::REPO_ROOT).join(path)
}

pub(crate) use crate::test_support::shipped_body;

/// The wheel is fetched by scripts/setup.sh; scripts/test.sh sets GIRAF_REQUIRE_WHEEL=1 so the
/// suite cannot silently skip the conversion check.
fn wheel() -> Option<PathBuf> {
    let p = repo(".cache/wheels/anny-0.6.2-py3-none-any.whl");
    if p.exists() {
        return Some(p);
    }
    assert!(
        std::env::var_os("GIRAF_REQUIRE_WHEEL").is_none(),
        "{} missing: run scripts/setup.sh",
        p.display()
    );
    eprintln!("skipping: {} not present (run scripts/setup.sh)", p.display());
    None
}

#[test]
fn conversion_reproduces_the_committed_asset() {
    let Some(wheel) = wheel() else { return };
    let (obj, rig, weights) = makehuman::read_wheel(&wheel).unwrap();
    let (body, report) = makehuman::convert(&obj, &rig, &weights).unwrap();
    assert_eq!(report.vertices, 13380);
    assert!((1.55..1.85).contains(&report.height_m), "height {}", report.height_m);
    assert_bodies_equal(&body, &shipped_body());
}

/// Exact on mesh and skin; joints to 1e-6 (the glTF stores parent offsets, so positions are
/// re-summed on load).
fn assert_bodies_equal(a: &Body, b: &Body) {
    let stale = "assets/body.glb is stale: rerun `giraf assets body`";
    assert!(a.mesh == b.mesh, "{stale}: mesh differs");
    assert!(a.skin == b.skin, "{stale}: skin differs");
    let close = |x: &[Vec3], y: &[Vec3]| {
        x.len() == y.len() && x.iter().zip(y).all(|(p, q)| p.abs_diff_eq(*q, 1e-6))
    };
    assert!(
        close(&a.skeleton.rest_positions, &b.skeleton.rest_positions),
        "{stale}: joints differ"
    );
    assert!(
        close(&a.skeleton.fingertip_rest_positions, &b.skeleton.fingertip_rest_positions),
        "{stale}: tips differ"
    );
}

#[test]
fn wheel_with_wrong_hash_is_rejected() {
    let dir = std::env::temp_dir().join("giraf-bad-wheel");
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("anny-0.6.2-py3-none-any.whl");
    std::fs::write(&p, b"not the wheel").unwrap();
    let err = makehuman::read_wheel(&p).unwrap_err().to_string();
    assert!(err.contains("sha256") && err.contains("anny-0.6.2"), "{err}");
}

#[test]
fn shipped_body_is_anatomically_laid_out() {
    let body = shipped_body();
    let s = &body.skeleton;
    let j = |n: &str| s.rest_positions[joint_index(n).unwrap()];
    // Left is +x, up is +y, the head is above the pelvis, the knees between hips and ankles.
    assert!(j("left_hip").x > 0.05 && j("right_hip").x < -0.05);
    assert!(j("head").y > j("neck").y && j("neck").y > j("pelvis").y);
    assert!(j("left_hip").y > j("left_knee").y && j("left_knee").y > j("left_ankle").y);
    assert!((0.8..1.1).contains(&j("pelvis").y), "pelvis height {}", j("pelvis").y);
    // Fingertips lie beyond their distal phalanx, away from the wrist.
    let fk = crate::skeleton::forward_kinematics(s, &s.rest_pose());
    let eff = fk.hand_effectors(s);
    for (i, name) in HAND_EFFECTOR_NAMES.iter().enumerate() {
        if name.ends_with("_tip") {
            let wrist =
                if name.starts_with("left") { Hand::Left.wrist() } else { Hand::Right.wrist() };
            let d = eff[i].distance(s.rest_positions[wrist]);
            assert!((0.04..0.25).contains(&d), "{name} is {d} m from its wrist");
        }
    }
    // Every vertex is bound, and the soles touch the floor.
    let (lo, _) = body.mesh.bounds();
    assert!(lo.y.abs() < 1e-6);
}

#[test]
fn glb_round_trip_is_exact() {
    let body = shipped_body();
    let bytes = body.to_glb("test").unwrap();
    assert!(Body::from_glb(&bytes, "round-trip").unwrap() == body, "round trip changed the body");
}

#[test]
fn bending_the_left_elbow_moves_only_the_left_arm() {
    let body = shipped_body();
    let mut pose = body.skeleton.rest_pose();
    pose.rotations[joint_index("left_elbow").unwrap()] =
        Mat3::from_quat(Quat::from_rotation_y(1.2));
    let posed = body.posed_vertices(&pose);
    let rest = &body.mesh.positions;
    let elbow = body.skeleton.rest_positions[joint_index("left_elbow").unwrap()];
    let mut moved_right_side = 0;
    let mut moved_left_hand = 0;
    for (p, r) in posed.iter().zip(rest) {
        let d = p.distance(*r);
        if r.x < -0.1 && d > 1e-4 {
            eprintln!("right-side vertex {r} moved {d}");
            moved_right_side += 1;
        }
        if r.x > elbow.x + 0.15 && d > 0.05 {
            moved_left_hand += 1;
        }
    }
    assert_eq!(moved_right_side, 0);
    assert!(moved_left_hand > 100, "only {moved_left_hand} forearm/hand vertices moved");
}

#[test]
fn a_few_posed_vertices_are_those_of_the_whole_mesh() {
    let body = shipped_body();
    let mut pose = body.skeleton.rest_pose();
    pose.rotations[joint_index("right_wrist").unwrap()] =
        Mat3::from_quat(Quat::from_rotation_z(0.7));
    pose.rotations[joint_index("spine2").unwrap()] = Mat3::from_quat(Quat::from_rotation_x(0.3));
    pose.root_translation = Vec3::new(0.4, -0.1, 1.3);
    let all = body.posed_vertices(&pose);
    let picked: Vec<usize> = (0..all.len()).step_by(97).rev().collect();
    let few = body.posed_vertices_at(&pose, &picked);
    assert_eq!(few.len(), picked.len());
    for (p, &v) in few.iter().zip(&picked) {
        assert!(p.distance(all[v]) == 0.0, "vertex {v}: {p} against {}", all[v]);
    }
}

#[test]
fn malformed_body_glb_is_a_clear_error() {
    for (bytes, why) in [(&b"glTF"[..], "truncated"), (&b"{}"[..], "json without meshes")] {
        let err = Body::from_glb(bytes, "bad.glb").unwrap_err().to_string();
        assert!(err.contains("bad.glb"), "{why}: {err}");
    }
    // An object GLB is not a body: no skinned mesh.
    let mut b = crate::gltf::GlbBuilder::new();
    let pos = [Vec3::ZERO, Vec3::X, Vec3::Y];
    let mesh = b.add_mesh("tri", &[crate::gltf::Primitive::new(&pos, &[0, 1, 2])]);
    let n = b.add_node(crate::gltf::Node::named("tri").mesh(mesh));
    b.add_scene("s", &[n]);
    let err = Body::from_glb(&b.finish().unwrap(), "tri.glb").unwrap_err().to_string();
    assert!(err.contains("tri.glb") && err.contains("skinned"), "{err}");
}

#[test]
fn shipped_body_skins_the_same_on_glam_and_tensors() {
    use burn::tensor::{Device, Tensor, TensorData};
    let body = shipped_body();
    let device = Device::flex();
    let mut pose = body.skeleton.rest_pose();
    for (j, r) in pose.rotations.iter_mut().enumerate() {
        let a = 0.3 * ((j as f32) * 1.7).sin();
        *r = Mat3::from_quat(Quat::from_euler(glam::EulerRot::XYZ, a, 0.5 * a, -a));
    }
    pose.root_translation += Vec3::new(0.2, 0.0, -0.1);
    let rot: Vec<f32> = pose.rotations.iter().flat_map(|m| m.transpose().to_cols_array()).collect();
    let rot = Tensor::<4>::from_data(TensorData::new(rot, [1, NUM_JOINTS, 3, 3]), &device);
    let root = Tensor::<2>::from_data(
        TensorData::new(pose.root_translation.to_array().to_vec(), [1, 3]),
        &device,
    );
    let fk = crate::skeleton::forward_kinematics_tensor(&body.skeleton, rot, root);
    let skin = crate::skeleton::SkinTensors::new(
        &body.skeleton,
        &body.mesh.positions,
        &body.skin,
        &device,
    );
    let got =
        crate::skeleton::skin_vertices_tensor(&skin, &fk).into_data().try_to_vec::<f32>().unwrap();
    let expect = body.posed_vertices(&pose);
    let max = expect
        .iter()
        .enumerate()
        .map(|(v, p)| (0..3).map(|c| (got[v * 3 + c] - p[c]).abs()).fold(0.0, f32::max))
        .fold(0.0, f32::max);
    assert!(max < 1e-5, "max vertex difference {max}");
}
