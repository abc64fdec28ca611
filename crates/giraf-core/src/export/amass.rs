//! A motion in the SMPL-X world: AMASS's npz layout, so that the tools built around AMASS and
//! the `smplx` package (renderers, retargeters, metric code, other people's models) read a
//! giraf clip, and an SMPL-X-layout model file of our own body, so that such a tool plays it on
//! our proportions exactly.
//!
//! ```text
//! m.amass.npz         (AMASS SMPL-X layout, Z up as in AMASS)
//!   poses             (T, 165) axis-angle per SMPL-X joint: root, 21 body, jaw, 2 eyes, 30 hand
//!   root_orient       (T, 3)   = poses[:, 0:3]
//!   pose_body         (T, 63)  = poses[:, 3:66]
//!   pose_jaw          (T, 3)   = poses[:, 66:69]   (zero: the body has no jaw)
//!   pose_eye          (T, 6)   = poses[:, 69:75]   (zero)
//!   pose_hand         (T, 90)  = poses[:, 75:165]  (full axis-angle, not PCA)
//!   trans             (T, 3)   pelvis = J_0 + trans (SMPL-X's convention), metres
//!   mocap_frame_rate  ()       frames per second
//!   betas             (16,)    zero: the shape is the one in m.smplx_body.npz, not SMPL-X's
//!   gender            ()       "neutral"
//!   surface_model_type ()      "smplx"
//! m.smplx_body.npz    (an SMPL-X model file of giraf's body in the T-pose, Y up as SMPL-X's)
//!   v_template (V+55, 3), f (F, 3), weights (V+55, 55), J_regressor (55, V+55),
//!   kintree_table (2, 55), shapedirs / posedirs zero
//! ```
//!
//! **Rest poses.** Our skeleton's rest is an A-pose with identity rest rotations; SMPL-X's is a
//! T-pose. [`TPoseRest`] defines our T-pose (each shoulder and elbow turned so that the upper
//! arm and the forearm point along ±x, everything else as at rest) and, per joint, `G_j`: the
//! A-pose rest orientation of joint j's frame seen from the T-pose. A joint rotation `R_j`
//! relative to our rest becomes `θ_j = G_parent⁻¹ · R_j · G_j` relative to the T-pose, which
//! puts every joint where ours is. **Axes**: AMASS is Z up; ours (and glTF, and SMPL-X's
//! template) Y up: the root orientation and the translation are turned by
//! [`ZUP_FROM_YUP`] (+90° about x).
//!
//! The extra 55 vertices of the model file sit at the T-pose joints and `J_regressor` picks
//! them, so the model's joints are ours exactly; each is skinned wholly to its joint and lies
//! on no triangle.
use std::io::Write as _;

use glam::{DMat3, DQuat, DVec3, Vec3};

use crate::body::smplx_npz::npy;
use crate::body::Body;
use crate::data::MotionSequence;
use crate::error::{Error, Result};
use crate::skeleton::{joint_index, Pose, Skeleton, NUM_JOINTS, PARENTS, SMPLX_INDEX};

/// SMPL-X's joint count (ours plus jaw and eyes).
pub const SMPLX_JOINTS: usize = 55;
/// AMASS's shape coefficients for SMPL-X.
pub const AMASS_BETAS: usize = 16;
/// Axis-angle numbers per frame in `poses`.
pub const POSE_DIM: usize = SMPLX_JOINTS * 3;
/// SMPL-X's head joint, the parent of its jaw and eyes (22–24), which our skeleton lacks.
const SMPLX_HEAD: usize = 15;

/// Y up (ours, glTF, SMPL-X's template) → Z up (AMASS): +90° about x, (x, y, z) → (x, −z, y).
pub const ZUP_FROM_YUP: DMat3 =
    DMat3::from_cols(DVec3::X, DVec3::new(0.0, 0.0, 1.0), DVec3::new(0.0, -1.0, 0.0));

/// SMPL-X's parent of each of its 55 joints (-1: the root).
pub fn smplx_parents() -> [i32; SMPLX_JOINTS] {
    let mut p = [SMPLX_HEAD as i32; SMPLX_JOINTS];
    for j in 0..NUM_JOINTS {
        p[SMPLX_INDEX[j]] =
            if PARENTS[j] < 0 { -1 } else { SMPLX_INDEX[PARENTS[j] as usize] as i32 };
    }
    p
}

/// Our rest against a T-pose (see the module doc).
#[derive(Clone, Debug)]
pub struct TPoseRest {
    /// `G_j`: joint j's A-pose rest frame, seen from the T-pose.
    pub a_from_t: Vec<DMat3>,
    /// The joints in the T-pose (Y up, metres; the pelvis where ours rests).
    pub positions: Vec<Vec3>,
}

impl TPoseRest {
    pub fn of(skeleton: &Skeleton) -> Result<Self> {
        let offsets = skeleton.rest_offsets();
        let child = |name: &str| -> Result<usize> {
            joint_index(name).ok_or_else(|| Error::invalid(format!("skeleton has no {name}")))
        };
        let mut local = vec![DMat3::IDENTITY; NUM_JOINTS];
        let mut a_from_t = vec![DMat3::IDENTITY; NUM_JOINTS];
        let arms = [
            ("left_shoulder", "left_elbow", 1.0),
            ("left_elbow", "left_wrist", 1.0),
            ("right_shoulder", "right_elbow", -1.0),
            ("right_elbow", "right_wrist", -1.0),
        ];
        for j in 0..NUM_JOINTS {
            let parent =
                if PARENTS[j] < 0 { DMat3::IDENTITY } else { a_from_t[PARENTS[j] as usize] };
            let name = crate::skeleton::JOINT_NAMES[j];
            if let Some(&(_, c, side)) = arms.iter().find(|a| a.0 == name) {
                // The bone to the child, in the T-pose frame of this joint before its own turn.
                let bone = parent.transpose() * offsets[child(c)?].as_dvec3();
                local[j] =
                    DMat3::from_quat(DQuat::from_rotation_arc(DVec3::X * side, bone.normalize()));
            }
            a_from_t[j] = parent * local[j];
        }
        let mut positions = vec![skeleton.rest_positions[0]; NUM_JOINTS];
        for j in 1..NUM_JOINTS {
            let p = PARENTS[j] as usize;
            positions[j] =
                positions[p] + (a_from_t[p].transpose() * offsets[j].as_dvec3()).as_vec3();
        }
        Ok(Self { a_from_t, positions })
    }

    /// The pose that shows our body in this T-pose: `R_j = G_parent · G_j⁻¹`.
    pub fn pose(&self, skeleton: &Skeleton) -> Pose {
        let rotations = (0..NUM_JOINTS)
            .map(|j| {
                let parent = if PARENTS[j] < 0 {
                    DMat3::IDENTITY
                } else {
                    self.a_from_t[PARENTS[j] as usize]
                };
                (parent * self.a_from_t[j].transpose()).as_mat3()
            })
            .collect();
        Pose { root_translation: skeleton.rest_positions[0], rotations }
    }
}

/// A motion in AMASS's layout (Z up), in memory.
#[derive(Clone, Debug, PartialEq)]
pub struct AmassMotion {
    pub fps: f64,
    /// `[frame][POSE_DIM]` axis-angle, SMPL-X joint order.
    pub poses: Vec<Vec<f64>>,
    /// `[frame]` pelvis − J_0, metres, Z up.
    pub trans: Vec<[f64; 3]>,
    /// The T-pose pelvis J_0 of the model the motion belongs to (Y up, template frame).
    pub pelvis_rest: [f64; 3],
}

fn axis_angle(m: DMat3) -> [f64; 3] {
    let (axis, angle) = DQuat::from_mat3(&m).normalize().to_axis_angle();
    (axis * angle).to_array()
}

fn from_axis_angle(v: &[f64]) -> DMat3 {
    let a = DVec3::new(v[0], v[1], v[2]);
    let angle = a.length();
    if angle < 1e-12 {
        DMat3::IDENTITY
    } else {
        DMat3::from_axis_angle(a / angle, angle)
    }
}

/// `seq` as an AMASS motion of our body in the T-pose of [`TPoseRest::of`] `skeleton`.
pub fn sequence_to_amass(skeleton: &Skeleton, seq: &MotionSequence) -> Result<AmassMotion> {
    seq.validate()?;
    let rest = TPoseRest::of(skeleton)?;
    let j0 = rest.positions[0].as_dvec3();
    let mut poses = Vec::with_capacity(seq.num_frames());
    let mut trans = Vec::with_capacity(seq.num_frames());
    for pose in &seq.poses {
        let mut row = vec![0.0; POSE_DIM];
        for j in 0..NUM_JOINTS {
            let parent =
                if PARENTS[j] < 0 { DMat3::IDENTITY } else { rest.a_from_t[PARENTS[j] as usize] };
            let mut theta = parent.transpose() * pose.rotations[j].as_dmat3() * rest.a_from_t[j];
            if PARENTS[j] < 0 {
                theta = ZUP_FROM_YUP * theta;
            }
            let s = SMPLX_INDEX[j];
            row[s * 3..s * 3 + 3].copy_from_slice(&axis_angle(theta));
        }
        poses.push(row);
        trans.push((ZUP_FROM_YUP * pose.root_translation.as_dvec3() - j0).to_array());
    }
    Ok(AmassMotion { fps: f64::from(seq.fps), poses, trans, pelvis_rest: j0.to_array() })
}

impl AmassMotion {
    /// Frame `f` as a pose of a body whose rest is the T-pose (e.g. the body an SMPL-X model
    /// file loads to: `body::smplx_npz`), back in Y up.
    pub fn pose(&self, f: usize) -> Pose {
        let yup_from_zup = ZUP_FROM_YUP.transpose();
        let row = &self.poses[f];
        let rotations = (0..NUM_JOINTS)
            .map(|j| {
                let s = SMPLX_INDEX[j];
                let r = from_axis_angle(&row[s * 3..s * 3 + 3]);
                (if PARENTS[j] < 0 { yup_from_zup * r } else { r }).as_mat3()
            })
            .collect();
        let pelvis = DVec3::from(self.pelvis_rest) + DVec3::from(self.trans[f]);
        Pose { root_translation: (yup_from_zup * pelvis).as_vec3(), rotations }
    }

    /// The AMASS npz (see the module doc).
    pub fn to_npz(&self) -> Result<Vec<u8>> {
        let t = self.poses.len();
        let flat = |range: std::ops::Range<usize>| -> Vec<f64> {
            self.poses.iter().flat_map(|r| r[range.clone()].iter().copied()).collect()
        };
        let trans: Vec<f64> = self.trans.iter().flatten().copied().collect();
        let members: Vec<(&str, Vec<u8>)> = vec![
            ("poses", npy_f64(&[t, POSE_DIM], &flat(0..POSE_DIM))),
            ("root_orient", npy_f64(&[t, 3], &flat(0..3))),
            ("pose_body", npy_f64(&[t, 63], &flat(3..66))),
            ("pose_jaw", npy_f64(&[t, 3], &flat(66..69))),
            ("pose_eye", npy_f64(&[t, 6], &flat(69..75))),
            ("pose_hand", npy_f64(&[t, 90], &flat(75..165))),
            ("trans", npy_f64(&[t, 3], &trans)),
            ("mocap_frame_rate", npy_f64(&[], &[self.fps])),
            ("betas", npy_f64(&[AMASS_BETAS], &[0.0; AMASS_BETAS])),
            ("gender", npy_str("neutral")),
            ("surface_model_type", npy_str("smplx")),
        ];
        write_npz(&members)
    }
}

/// An SMPL-X-layout model file of `body` in the T-pose (see the module doc).
pub fn body_model_npz(body: &Body) -> Result<Vec<u8>> {
    let rest = TPoseRest::of(&body.skeleton)?;
    let posed = body.posed_vertices(&rest.pose(&body.skeleton));
    let n = posed.len();
    let v = n + SMPLX_JOINTS;
    let head = joint_index("head").ok_or_else(|| Error::invalid("skeleton has no head"))?;
    let mut joints55 = vec![rest.positions[head]; SMPLX_JOINTS];
    for j in 0..NUM_JOINTS {
        joints55[SMPLX_INDEX[j]] = rest.positions[j];
    }
    let template: Vec<f64> =
        posed.iter().chain(&joints55).flat_map(|p| [p.x as f64, p.y as f64, p.z as f64]).collect();
    let faces: Vec<i32> = body.mesh.triangles.iter().flatten().map(|&i| i as i32).collect();
    let mut weights = vec![0.0f64; v * SMPLX_JOINTS];
    for (i, (js, ws)) in body.skin.joints.iter().zip(&body.skin.weights).enumerate() {
        for k in 0..4 {
            weights[i * SMPLX_JOINTS + SMPLX_INDEX[js[k] as usize]] += ws[k] as f64;
        }
    }
    let mut regressor = vec![0.0f64; SMPLX_JOINTS * v];
    for s in 0..SMPLX_JOINTS {
        weights[(n + s) * SMPLX_JOINTS + s] = 1.0;
        regressor[s * v + n + s] = 1.0;
    }
    let parents = smplx_parents();
    let mut kintree = vec![0i64; 2 * SMPLX_JOINTS];
    for s in 0..SMPLX_JOINTS {
        kintree[s] = parents[s] as i64;
        kintree[SMPLX_JOINTS + s] = s as i64;
    }
    // SMPL-X files store the root's parent as 2^32 − 1; -1 reads the same to every loader we
    // know (ours, `smplx`), and is what the table means.
    let faces_bytes: Vec<u8> = faces.iter().flat_map(|x| x.to_le_bytes()).collect();
    let kt_bytes: Vec<u8> = kintree.iter().flat_map(|x| x.to_le_bytes()).collect();
    write_npz(&[
        ("v_template", npy_f64(&[v, 3], &template)),
        ("f", npy("<i4", &[faces.len() / 3, 3], &faces_bytes)),
        ("weights", npy_f64(&[v, SMPLX_JOINTS], &weights)),
        ("J_regressor", npy_f64(&[SMPLX_JOINTS, v], &regressor)),
        ("kintree_table", npy("<i8", &[2, SMPLX_JOINTS], &kt_bytes)),
        ("shapedirs", npy_f64(&[v, 3, 0], &[])),
        ("posedirs", npy_f64(&[v, 3, 0], &[])),
    ])
}

/// Writes `seq` as `path` (….amass.npz) and its body model beside it (….smplx_body.npz).
pub fn write_sequence_amass(
    path: impl AsRef<std::path::Path>,
    body: &Body,
    seq: &MotionSequence,
) -> Result<std::path::PathBuf> {
    let path = path.as_ref();
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
    let stem = name.strip_suffix(AMASS_SUFFIX).ok_or_else(|| {
        Error::invalid(format!("{}: an AMASS export must end in {AMASS_SUFFIX}", path.display()))
    })?;
    let model = path.with_file_name(format!("{stem}{BODY_MODEL_SUFFIX}"));
    let io = |p: &std::path::Path, e| Error::io(p.display().to_string(), e);
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
    }
    std::fs::write(path, sequence_to_amass(&body.skeleton, seq)?.to_npz()?)
        .map_err(|e| io(path, e))?;
    std::fs::write(&model, body_model_npz(body)?).map_err(|e| io(&model, e))?;
    Ok(model)
}

/// What an output path ends with to be written as AMASS by `giraf export`.
pub const AMASS_SUFFIX: &str = ".amass.npz";
/// The body model written beside it.
pub const BODY_MODEL_SUFFIX: &str = ".smplx_body.npz";

fn npy_f64(shape: &[usize], data: &[f64]) -> Vec<u8> {
    npy("<f8", shape, &data.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>())
}

/// A 0-d unicode string array, as numpy writes `np.array("neutral")` (`<U7`, UTF-32 LE).
fn npy_str(s: &str) -> Vec<u8> {
    let data: Vec<u8> = s.chars().flat_map(|c| (c as u32).to_le_bytes()).collect();
    npy(&format!("<U{}", s.chars().count()), &[], &data)
}

fn write_npz(members: &[(&str, Vec<u8>)]) -> Result<Vec<u8>> {
    let mut buf = Vec::new();
    {
        let mut z = zip::ZipWriter::new(std::io::Cursor::new(&mut buf));
        let opts = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated);
        for (name, bytes) in members {
            let bad = |e: String| Error::invalid(format!("npz member {name}: {e}"));
            z.start_file(format!("{name}.npy"), opts).map_err(|e| bad(e.to_string()))?;
            z.write_all(bytes).map_err(|e| bad(e.to_string()))?;
        }
        z.finish().map_err(|e| Error::invalid(format!("npz: {e}")))?;
    }
    Ok(buf)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::smplx_npz::load_smplx_npz;
    use crate::export::gltf_animation::tests::{shipped_body, synthetic_sequence};
    use crate::skeleton::forward_kinematics;

    /// The T-pose has the arms along ±x and keeps every bone's length; showing the body in it
    /// puts the joints there.
    #[test]
    fn the_t_pose_straightens_the_arms() {
        let body = shipped_body();
        let rest = TPoseRest::of(&body.skeleton).unwrap();
        let j = |n: &str| joint_index(n).unwrap();
        for (a, b, side) in
            [("left_shoulder", "left_elbow", 1.0), ("right_elbow", "right_wrist", -1.0)]
        {
            let d = (rest.positions[j(b)] - rest.positions[j(a)]).normalize();
            assert!(d.abs_diff_eq(Vec3::X * side, 1e-5), "{a}→{b}: {d}");
        }
        let offsets = body.skeleton.rest_offsets();
        for c in 1..NUM_JOINTS {
            let p = PARENTS[c] as usize;
            let len = (rest.positions[c] - rest.positions[p]).length();
            assert!((len - offsets[c].length()).abs() < 1e-5);
        }
        let fk = forward_kinematics(&body.skeleton, &rest.pose(&body.skeleton)).positions();
        for c in 0..NUM_JOINTS {
            assert!(fk[c].abs_diff_eq(rest.positions[c], 1e-5), "joint {c}");
        }
        assert!(rest.positions[j("left_wrist")].x > 0.0, "left is +x, as in SMPL-X");
    }

    /// Exported and played back on the body our own SMPL-X loader reads from the model file,
    /// every joint lands where our forward kinematics puts it.
    #[test]
    fn amass_export_plays_back_through_our_smplx_loader() {
        let body = shipped_body();
        let seq = synthetic_sequence(&body, 12, None);
        let motion = sequence_to_amass(&body.skeleton, &seq).unwrap();
        assert_eq!((motion.poses.len(), motion.poses[0].len()), (12, POSE_DIM));
        let model = load_smplx_npz(&body_model_npz(&body).unwrap(), "body.npz").unwrap().body;
        let mut worst = 0.0f32;
        for f in 0..seq.num_frames() {
            let ours = forward_kinematics(&body.skeleton, &seq.poses[f]).positions();
            let back = forward_kinematics(&model.skeleton, &motion.pose(f)).positions();
            for j in 0..NUM_JOINTS {
                worst = worst.max(ours[j].distance(back[j]));
            }
        }
        assert!(worst < 1e-4, "{worst} m");
        // Z up: a person standing has the pelvis high in z.
        assert!(motion.trans[0][2] + motion.pelvis_rest[1] > 0.5, "{:?}", motion.trans[0]);
        let npz = motion.to_npz().unwrap();
        let mut zip = zip::ZipArchive::new(std::io::Cursor::new(&npz)).unwrap();
        for key in
            ["poses", "trans", "betas", "mocap_frame_rate", "gender", "root_orient", "pose_hand"]
        {
            assert!(zip.by_name(&format!("{key}.npy")).is_ok(), "{key}");
        }
    }
}
