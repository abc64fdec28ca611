//! A [`MotionSequence`] as BVH, for the animation tools (MotionBuilder, Blender, most mocap
//! retargeters) that still want the plain-text skeleton + Euler-channel format rather than glTF.
//!
//! Conventions, chosen for what BVH readers assume:
//! - **Centimetres.** OFFSETs and root positions are the skeleton's metres × 100, as in CMU and
//!   most mocap BVH; [`BVH_UNITS_PER_METRE`] says so in code.
//! - **Root OFFSET 0 0 0**, the pelvis world position entirely in its position channels. Readers
//!   disagree on whether the root OFFSET is added to the position channels; with a zero OFFSET both
//!   readings give the same pelvis.
//! - **Rest frames with world axes** (as the GIRAF skeleton): OFFSET = rest offset from the parent,
//!   and a joint's Euler angles are exactly its local rotation, `R = Rz(z)·Rx(x)·Ry(y)` for the
//!   channel order `Zrotation Xrotation Yrotation` (degrees). Angles are extracted so that near
//!   gimbal lock (x → ±90°) the first angle absorbs the noise and the last one compensates, which
//!   keeps the reconstructed rotation exact to float precision there too.
//! - **End Sites** on every leaf: the fingertip sites of the distal phalanges, 15 cm above the head
//!   joint and 5 cm ahead (+z) of the feet (the skeleton has no head-top or toe-tip sites).
//! - Joints are written depth-first, so the MOTION columns follow that order, not GIRAF's.
use std::fmt::Write as _;

use glam::{DMat3, Mat3, Vec3};

use crate::data::MotionSequence;
use crate::error::{Error, Result};
use crate::skeleton::{
    hand_effector_sites, joint_index, EffectorSite, Skeleton, JOINT_NAMES, NUM_JOINTS, PARENTS,
};

/// BVH length units per metre (centimetres).
pub const BVH_UNITS_PER_METRE: f32 = 100.0;

/// End-site offset of the head (metres, joint frame = world axes at rest).
const HEAD_END: Vec3 = Vec3::new(0.0, 0.15, 0.0);
/// End-site offset of each foot (metres): forwards, towards the toe tips.
const FOOT_END: Vec3 = Vec3::new(0.0, 0.0, 0.05);

/// The sequence as BVH text (HIERARCHY + MOTION, `Frame Time` = 1 / fps).
///
/// Errors (never panics) when the sequence is invalid ([`MotionSequence::validate`]).
pub fn sequence_to_bvh(skeleton: &Skeleton, seq: &MotionSequence) -> Result<String> {
    seq.validate()?;
    if skeleton.rest_positions.len() != NUM_JOINTS {
        return Err(Error::invalid(format!(
            "skeleton has {} joints, expected {NUM_JOINTS}",
            skeleton.rest_positions.len()
        )));
    }
    let offsets = skeleton.rest_offsets();
    let ends = end_sites(skeleton);
    let children: Vec<Vec<usize>> = (0..NUM_JOINTS)
        .map(|p| (1..NUM_JOINTS).filter(|&j| PARENTS[j] as usize == p).collect())
        .collect();

    let mut out = String::from("HIERARCHY\n");
    let mut order = Vec::with_capacity(NUM_JOINTS);
    write_joint(&mut out, 0, 0, &offsets, &ends, &children, &mut order);

    let f = seq.num_frames();
    let _ = writeln!(out, "MOTION\nFrames: {f}\nFrame Time: {:.9}", 1.0 / f64::from(seq.fps));
    let mut line = String::new();
    for pose in &seq.poses {
        line.clear();
        let p = pose.root_translation * BVH_UNITS_PER_METRE;
        let _ = write!(line, "{:.6} {:.6} {:.6}", p.x, p.y, p.z);
        for &j in &order {
            let [z, x, y] = euler_zxy_degrees(pose.rotations[j]);
            let _ = write!(line, " {z:.6} {x:.6} {y:.6}");
        }
        out.push_str(&line);
        out.push('\n');
    }
    Ok(out)
}

/// [`sequence_to_bvh`] written to `path` (parent folders are created).
#[cfg(not(target_arch = "wasm32"))]
pub fn write_sequence_bvh(
    path: impl AsRef<std::path::Path>,
    skeleton: &Skeleton,
    seq: &MotionSequence,
) -> Result<()> {
    crate::error::write_file(path, sequence_to_bvh(skeleton, seq)?.as_bytes())
}

/// End-site offset of every leaf joint (metres), `None` for inner joints.
fn end_sites(skeleton: &Skeleton) -> Vec<Option<Vec3>> {
    let mut ends = vec![None; NUM_JOINTS];
    let tips = skeleton.fingertip_offsets();
    for site in hand_effector_sites() {
        if let EffectorSite::Fingertip { tip, phalanx } = site {
            ends[phalanx] = Some(tips[tip]);
        }
    }
    for (name, off) in [("head", HEAD_END), ("left_foot", FOOT_END), ("right_foot", FOOT_END)] {
        ends[joint_index(name).expect("SMPL-X joint name")] = Some(off);
    }
    ends
}

fn write_joint(
    out: &mut String,
    j: usize,
    depth: usize,
    offsets: &[Vec3],
    ends: &[Option<Vec3>],
    children: &[Vec<usize>],
    order: &mut Vec<usize>,
) {
    let pad = "\t".repeat(depth);
    let v = |o: Vec3| {
        let o = o * BVH_UNITS_PER_METRE;
        format!("{:.6} {:.6} {:.6}", o.x, o.y, o.z)
    };
    order.push(j);
    if j == 0 {
        let _ =
            writeln!(out, "ROOT {}\n{{\n{pad}\tOFFSET 0.000000 0.000000 0.000000", JOINT_NAMES[j]);
        let _ = writeln!(
            out,
            "{pad}\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"
        );
    } else {
        let _ = writeln!(
            out,
            "{pad}JOINT {}\n{pad}{{\n{pad}\tOFFSET {}",
            JOINT_NAMES[j],
            v(offsets[j])
        );
        let _ = writeln!(out, "{pad}\tCHANNELS 3 Zrotation Xrotation Yrotation");
    }
    for &c in &children[j] {
        write_joint(out, c, depth + 1, offsets, ends, children, order);
    }
    // Every leaf gets an End Site (a joint with no children and no End Site is not valid BVH).
    if children[j].is_empty() {
        let end = ends[j].unwrap_or(Vec3::ZERO);
        let _ = writeln!(out, "{pad}\tEnd Site\n{pad}\t{{\n{pad}\t\tOFFSET {}\n{pad}\t}}", v(end));
    }
    let _ = writeln!(out, "{pad}}}");
}

/// Angles `[z, x, y]` in degrees with `r = Rz(z)·Rx(x)·Ry(y)`.
///
/// z comes from the well-conditioned pair when x is away from ±90°; y is then solved from the
/// rotation that remains after removing Rz(z)·Rx(x), so any error in z (large near gimbal lock,
/// where only z ± y is defined) is compensated instead of propagated.
pub fn euler_zxy_degrees(r: Mat3) -> [f32; 3] {
    let m = DMat3::from_cols(r.x_axis.as_dvec3(), r.y_axis.as_dvec3(), r.z_axis.as_dvec3());
    let e = |row: usize, col: usize| m.col(col)[row];
    // Rz·Rx·Ry has m21 = sin x, m01 = −sin z cos x, m11 = cos z cos x.
    let z = (-e(0, 1)).atan2(e(1, 1));
    let x = e(2, 1).atan2(e(0, 1).hypot(e(1, 1)));
    let rest = DMat3::from_rotation_x(-x) * DMat3::from_rotation_z(-z) * m; // = Ry(y)
    let y = rest.col(2)[0].atan2(rest.col(0)[0]);
    [z.to_degrees() as f32, x.to_degrees() as f32, y.to_degrees() as f32]
}

#[cfg(all(test, not(target_arch = "wasm32")))]
mod tests {
    use std::collections::HashMap;
    use std::f32::consts::FRAC_PI_2;

    use glam::Affine3A;

    use super::*;
    use crate::export::gltf_animation::tests::{random_rotation, shipped_body, synthetic_sequence};
    use crate::rng::SplitMix64;
    use crate::skeleton::{forward_kinematics, FINGERTIP_NAMES};

    /// One parsed BVH joint (End Sites are joints with no channels, named `<parent>/end`).
    struct BvhJoint {
        name: String,
        parent: Option<usize>,
        offset: Vec3,
        channels: Vec<String>,
    }

    struct Bvh {
        joints: Vec<BvhJoint>,
        frame_time: f32,
        frames: Vec<Vec<f32>>,
    }

    /// A strict little BVH parser: any structural surprise panics the test.
    fn parse(text: &str) -> Bvh {
        let mut t = text.split_whitespace();
        let mut next = || t.next().expect("unexpected end of BVH");
        assert_eq!(next(), "HIERARCHY");
        let mut joints: Vec<BvhJoint> = Vec::new();
        let mut stack: Vec<usize> = Vec::new();
        loop {
            let tok = next();
            match tok {
                "ROOT" | "JOINT" | "End" => {
                    let name = match tok {
                        "End" => {
                            assert_eq!(next(), "Site");
                            format!("{}/end", joints[*stack.last().unwrap()].name)
                        }
                        _ => next().to_string(),
                    };
                    assert_eq!(tok == "ROOT", joints.is_empty(), "ROOT comes first and once");
                    assert_eq!(next(), "{");
                    assert_eq!(next(), "OFFSET");
                    let offset = Vec3::new(
                        next().parse().unwrap(),
                        next().parse().unwrap(),
                        next().parse().unwrap(),
                    );
                    let mut channels = Vec::new();
                    if tok != "End" {
                        assert_eq!(next(), "CHANNELS");
                        let n: usize = next().parse().unwrap();
                        channels = (0..n).map(|_| next().to_string()).collect();
                    }
                    joints.push(BvhJoint { name, parent: stack.last().copied(), offset, channels });
                    stack.push(joints.len() - 1);
                }
                "}" => {
                    stack.pop().expect("unbalanced }");
                    if stack.is_empty() {
                        break;
                    }
                }
                other => panic!("unexpected token {other:?}"),
            }
        }
        assert_eq!(next(), "MOTION");
        assert_eq!(next(), "Frames:");
        let n: usize = next().parse().unwrap();
        assert_eq!((next(), next()), ("Frame", "Time:"));
        let frame_time: f32 = next().parse().unwrap();
        let per_frame: usize = joints.iter().map(|j| j.channels.len()).sum();
        let frames = (0..n)
            .map(|_| (0..per_frame).map(|_| next().parse::<f32>().unwrap()).collect())
            .collect();
        assert!(t.next().is_none(), "trailing data after the last frame");
        Bvh { joints, frame_time, frames }
    }

    impl Bvh {
        /// World transform (metres) of every parsed joint at frame `k`, applying the channels
        /// in the order they are listed (the BVH convention).
        fn world(&self, k: usize) -> Vec<Affine3A> {
            let mut values = self.frames[k].iter();
            let mut world: Vec<Affine3A> = Vec::with_capacity(self.joints.len());
            for j in &self.joints {
                let mut local = Affine3A::from_translation(j.offset / BVH_UNITS_PER_METRE);
                for c in &j.channels {
                    let v = *values.next().unwrap();
                    local *= match c.as_str() {
                        "Xposition" => {
                            Affine3A::from_translation(Vec3::X * v / BVH_UNITS_PER_METRE)
                        }
                        "Yposition" => {
                            Affine3A::from_translation(Vec3::Y * v / BVH_UNITS_PER_METRE)
                        }
                        "Zposition" => {
                            Affine3A::from_translation(Vec3::Z * v / BVH_UNITS_PER_METRE)
                        }
                        "Xrotation" => Affine3A::from_rotation_x(v.to_radians()),
                        "Yrotation" => Affine3A::from_rotation_y(v.to_radians()),
                        "Zrotation" => Affine3A::from_rotation_z(v.to_radians()),
                        other => panic!("unknown channel {other}"),
                    };
                }
                world.push(match j.parent {
                    Some(p) => world[p] * local,
                    None => local,
                });
            }
            world
        }
    }

    /// Rotations at and near gimbal lock of the ZXY decomposition, plus random ones.
    fn tricky_rotation(rng: &mut SplitMix64, i: usize) -> Mat3 {
        let (a, b) = (rng.uniform(-3.1, 3.1), rng.uniform(-3.1, 3.1));
        let x = match i % 6 {
            0 => FRAC_PI_2,
            1 => -FRAC_PI_2,
            2 => FRAC_PI_2 - 1e-4,
            3 => -FRAC_PI_2 + 3e-6,
            _ => return random_rotation(rng),
        };
        Mat3::from_rotation_z(a) * Mat3::from_rotation_x(x) * Mat3::from_rotation_y(b)
    }

    #[test]
    fn euler_decomposition_reproduces_rotations_even_at_gimbal_lock() {
        let mut rng = SplitMix64::new(3);
        for i in 0..600 {
            let r = tricky_rotation(&mut rng, i);
            let [z, x, y] = euler_zxy_degrees(r);
            let back = Mat3::from_rotation_z(z.to_radians())
                * Mat3::from_rotation_x(x.to_radians())
                * Mat3::from_rotation_y(y.to_radians());
            assert!(back.abs_diff_eq(r, 2e-5), "case {i}: {r} -> {z} {x} {y} -> {back}");
        }
        assert_eq!(euler_zxy_degrees(Mat3::IDENTITY), [0.0, 0.0, 0.0]);
    }

    #[test]
    fn bvh_round_trips_through_forward_kinematics() {
        let body = shipped_body();
        let skel = &body.skeleton;
        let mut seq = synthetic_sequence(&body, 8, None);
        let mut rng = SplitMix64::new(21);
        for (k, p) in seq.poses.iter_mut().enumerate() {
            if k > 0 {
                for (j, r) in p.rotations.iter_mut().enumerate() {
                    *r = tricky_rotation(&mut rng, j + k);
                }
                p.root_translation += Vec3::new(rng.normal(), 0.1 * rng.normal(), rng.normal());
            }
        }
        let text = sequence_to_bvh(skel, &seq).unwrap();
        let bvh = parse(&text);
        assert!((bvh.frame_time - 1.0 / seq.fps).abs() < 1e-7);
        assert_eq!(bvh.frames.len(), seq.num_frames());
        let by_name: HashMap<&str, usize> =
            bvh.joints.iter().enumerate().map(|(i, j)| (j.name.as_str(), i)).collect();
        // 52 joints + 13 end sites (10 fingertips, head, two feet).
        assert_eq!(bvh.joints.len(), NUM_JOINTS + 13);
        assert_eq!(bvh.joints[0].channels.len(), 6);
        assert_eq!(bvh.joints[0].offset, Vec3::ZERO);
        for j in 1..NUM_JOINTS {
            let b = &bvh.joints[by_name[JOINT_NAMES[j]]];
            assert_eq!(b.channels, ["Zrotation", "Xrotation", "Yrotation"]);
            assert_eq!(bvh.joints[b.parent.unwrap()].name, JOINT_NAMES[PARENTS[j] as usize]);
        }
        for (k, pose) in seq.poses.iter().enumerate() {
            let world = bvh.world(k);
            let fk = forward_kinematics(skel, pose);
            for (j, want) in fk.positions().iter().enumerate() {
                let got = Vec3::from(world[by_name[JOINT_NAMES[j]]].translation);
                assert!(
                    got.distance(*want) < 1e-3,
                    "frame {k} {}: {got} vs {want}",
                    JOINT_NAMES[j]
                );
            }
            // The fingertip End Sites are the skeleton's fingertips.
            let effectors = fk.hand_effectors(skel);
            for (i, site) in hand_effector_sites().iter().enumerate() {
                if let EffectorSite::Fingertip { phalanx, tip } = *site {
                    let got = world[by_name[format!("{}/end", JOINT_NAMES[phalanx]).as_str()]]
                        .translation;
                    assert!(
                        Vec3::from(got).distance(effectors[i]) < 1e-3,
                        "frame {k} {}",
                        FINGERTIP_NAMES[tip]
                    );
                }
            }
        }
        // The rest pose is the rest skeleton (in centimetres).
        let rest_world = bvh.world(0);
        let hip = Vec3::from(rest_world[by_name["left_hip"]].translation);
        assert!(hip.distance(skel.rest_positions[1]) < 1e-4);
    }

    #[test]
    fn invalid_sequences_are_errors() {
        let body = shipped_body();
        let mut seq = synthetic_sequence(&body, 3, None);
        seq.poses[1].rotations[7] = Mat3::ZERO;
        assert!(sequence_to_bvh(&body.skeleton, &seq)
            .unwrap_err()
            .to_string()
            .contains("left_ankle"));
        let mut seq = synthetic_sequence(&body, 3, None);
        seq.foot_contact.pop();
        assert!(sequence_to_bvh(&body.skeleton, &seq).is_err());
        let mut seq = synthetic_sequence(&body, 3, None);
        seq.fps = f32::NAN;
        assert!(sequence_to_bvh(&body.skeleton, &seq).is_err());
    }
}
