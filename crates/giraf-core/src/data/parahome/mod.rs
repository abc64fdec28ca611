//! Loader for the real ParaHome release (Kim et al. 2024, 30 Hz): each capture sequence becomes
//! one [`MotionSequence`] on the GIRAF skeleton, so real interactions can sit beside synthetic
//! ones in a corpus. Native only: it reads files and Python pickles.
//!
//! # Why it works the way it does
//!
//! - **The body comes from the SMPL-X fits** (`smplx_pose.pkl`), not from ParaHome's own
//!   Xsens-style skeleton (`body_joint_orientations.pkl`, `hand_joint_orientations.pkl`): GIRAF's
//!   joint tree *is* SMPL-X's, so the fits map joint for joint; the Xsens tree (23 body joints,
//!   2×20 hand joints, other spine and hand topology) would need a second, lossy retargeting.
//!   `smplx_params.pkl` (β, gender) is not read: we retarget onto our own fixed skeleton.
//! - **Rest-pose difference.** SMPL-X rotations are relative to its T-pose, ours to the MakeHuman
//!   A-pose; copied as they are they would leave the arms 45° low. Each joint's world rotation
//!   is corrected by Q_j, the rotation taking its bone direction in an idealised SMPL-X T-pose to
//!   the same bone in our rest pose: G_ours = G_smplx · Q⁻¹, L = G_ours,parent⁻¹ · G_ours. That
//!   keeps every bone's world direction (what contact and the text–motion link depend on); bone
//!   lengths stay ours. The idealised T-pose has upper arm, forearm and hand (wrist → middle1)
//!   along ±x and everything else (legs, spine, neck, head, collars) as in our rest pose. Fingers
//!   turn rigidly with the hand (Q_finger = Q_wrist) instead of each being forced onto ±x: both
//!   rests hold a flat hand of the same internal shape (thumb splay included); only the arm's
//!   orientation differs. `hand_pose` is used as is (ParaHome fits use `flat_hand_mean`, no PCA).
//! - **Pelvis position** is `joint_positions.pkl` joint 0 (pHipOrigin) when that file exists: the
//!   captured pelvis itself. SMPL-X `transl` is only the model origin's offset (pelvis = transl +
//!   J_pelvis(β), which needs the SMPL-X model we don't ship), so without joint positions we use
//!   transl + the neutral template's pelvis joint (≈ (0.003, −0.351, 0.012) m; a few cm off for a
//!   real subject). Not "transl + our rest pelvis": SMPL-X adds J_pelvis unrotated in the *data*
//!   world, so in z-up data its −0.35 m is a horizontal shift, not a height.
//! - **The up axis is detected, not assumed.** ParaHome's viewer draws a z-up floor, but
//!   re-exports circulate in y-up too. Up is the signed world axis that head − pelvis
//!   (`joint_positions` 6 − 0) lies closest to on most frames, else the one that
//!   global_orient · ŷ (SMPL-X's body up) lies closest to; when both exist they must agree, or the
//!   fit and the capture do not share a world frame and we refuse. The data is turned about a
//!   fixed world axis to y-up (no yaw change), then lifted so that the lowest foot joint (ankles
//!   and feet of *our* FK) over the whole sequence sits at its rest height: our body, with our
//!   leg lengths, stands on y = 0. The objects get the same turn; they stand on y = 0 by
//!   construction ([`Placement`]).
//! - **One object per sequence**: the articulated object whose joint state (`joint_states.pkl`)
//!   spans the widest range (radians and metres compared as plain numbers); objects marked absent in `object_in_scene.json` are skipped. None
//!   moves by 1e-3 (rad or m) → no object, action `Locomotion`. Names map onto the catalog by
//!   the category table's labels (`ObjectCategory::from_dataset_label`: refrigerator/fridge/
//!   freezer, microwave, drawer, washing machine/washer, closet/wardrobe); any other name needs a GIRAF-convention `objects/<name>.glb` under the
//!   dataset root (or, for [`load_sequence`], under the sequence folder or one of its ancestors),
//!   else it is an error listing the supported names: a cabinet silently replaced by a fridge
//!   would be wrong training data.
//! - **Placement**: floor position from the `<obj>_base` transform on its first frame; yaw from
//!   that transform too, but which local axis is the object's *front* is not documented, so we
//!   take the local horizontal axis (perpendicular to the local axis closest to world up) that
//!   points most toward the person's mean pelvis while the state changes (all frames if it never
//!   does): people operate doors from the front. Scale 1; the catalog base origin (footprint
//!   centre) is assumed to coincide with ParaHome's base origin, which is unverified.
//! - **Object state**: the chosen channel per frame (missing frames hold the nearest known value).
//!   ParaHome's hinge sign depends on its axis convention, so a channel that is mostly negative
//!   is negated (GIRAF: opening is positive); 0 = closed as in ParaHome; values are clamped into
//!   the catalog (or GLB) limits and the count is written to [`Provenance::detail`].
//! - **Text**: the annotation covering the most frames, lowercased (ParaHome phrasing such as
//!   "open refrigerator" is kept, not rewritten to "a person opens …"); every annotation becomes a
//!   segment. Annotation keys are "start end" with `end` inclusive (ParaHome scripts iterate
//!   `range(start, end + 1)`), clipped to the sequence. Action and hands come from keyword rules
//!   (take out / put … in / open / close; left / right / both); with no verb match the action is
//!   read off the state curve (rises → open, falls → close, rises and falls → open_close).
//! - **Contacts** without meshes: a hand holds the part on frames where the state moves
//!   (> 1e-3 per frame) and it is the hand named by the text, or else the wrist nearer to the
//!   part's transform origin (ParaHome wrists when `joint_positions.pkl` exists, else ours).
//!   With no hand in the text, `hands` is the hand that held more frames (Right if none).
//!   A foot is planted where its ankle or foot joint is < 3 cm above its rest height and moves
//!   < 0.2 m/s horizontally (our FK after the floor shift; our foot joints never touch y = 0).
//!
//! # Layout and formats accepted
//!
//! A sequence folder holds `object_transformations.pkl`, `joint_states.pkl` and
//! `text_annotation.json` or `text_annotations.json` (required), `joint_positions.pkl`
//! (F, 73, 3) and `object_in_scene.json` (optional). The SMPL-X fit is found at
//! `<seq>/smplx_pose.pkl`, `<seq>/smplx_seq/[<name>/]smplx_pose.pkl` or
//! `<ancestor>/smplx_seq/<name>/smplx_pose.pkl` (the release's `data/seq/sN` beside
//! `data/smplx_seq/sN`). `joint_info.pkl` (obj → part → {axis, pivot, …}), in the folder or an
//! ancestor, is optional and only cross-checked (a joint type contradicting the category is an
//! error). Other files (`bone_vectors.pkl`, `body_global_transform.pkl`, `head_tips.pkl`, …) are
//! not needed.
//!
//! Arrays may be nested lists, numpy arrays (pickle protocols 2–5: `_reconstruct` or
//! `_frombuffer`, any byte order, C or Fortran order) or torch tensors pickled with `pickle.dump`
//! (third-party loaders call `.to(device)` on the release's SMPL-X fits, so they appear to be
//! torch tensors; `pickle.dump` embeds a tensor's storage as legacy `torch.save` bytes, which we
//! scan for the storage type and the trailing data block).
//! serde-pickle resolves only builtin globals and discards numpy's dtype string on `BUILD`, so a
//! dtype seen first in a file is known only by its byte order: the element size is then
//! bytes/count, and an 8- or 4-byte array whose values all read as small integers is taken as
//! integers, anything else as floats. `object_transformations.pkl` may be per frame (a list, or a
//! dict keyed by frame, of `"<obj>_<part>"` → 4×4, the form ParaHome's viewer indexes) or per key
//! (`"<obj>_<part>"` → (F, 4, 4)); `joint_states.pkl` per object ((F, 1), (F,) or (F, k) → k
//! channels `<obj>_part<i>`), per object and part, per object and frame, or per frame.
//! Every array must be finite and match the SMPL-X frame count; any violation is an
//! [`Error::InvalidInput`] naming the file and what was wrong.
#![cfg(not(target_arch = "wasm32"))]

use std::collections::BTreeMap;
use std::f64::consts::{FRAC_PI_2, PI};
use std::fmt::Display;
use std::path::{Path, PathBuf};

use glam::{DMat3, DMat4, DQuat, DVec3, Mat3, Vec3};
use serde_pickle::{DeOptions, HashableValue, Value};

use crate::data::sequence::{
    Action, HandUse, MotionSequence, ObjectSpec, Provenance, Segment, FPS,
};
use crate::error::{read_file, Error, Result};
use crate::object::{ArticulatedObject, CatalogParams, JointKind, ObjectCategory, Placement};
use crate::skeleton::joints::{Hand, NUM_JOINTS, PARENTS};
use crate::skeleton::{forward_kinematics, Pose, Skeleton};

mod arrays;
mod retarget;
#[cfg(test)]
mod tests;

use arrays::{
    check_finite, dict_keys, frame_key, frames_of, get, is_frame_keyed, key_str, kind_of,
    load_pickle, shape_str, to_array, Array,
};
use retarget::{axis_angle, floor_offset, foot_contacts, rest_difference, retarget_frame, UpAxis};

/// `joint_positions.pkl`: 23 body joints in Xsens order, then 25 left-hand and 25 right-hand
/// points.
const JP_JOINTS: usize = 73;
const JP_PELVIS: usize = 0;
const JP_HEAD: usize = 6;
const JP_RIGHT_WRIST: usize = 10;
const JP_LEFT_WRIST: usize = 14;

/// SMPL-X neutral template pelvis joint (model coordinates, metres), approximate.
const SMPLX_NEUTRAL_PELVIS: DVec3 = DVec3::new(0.0031, -0.3514, 0.0120);
/// A state change per frame above this counts as the part moving (rad or m).
const MOVING_PER_FRAME: f64 = 1e-3;
/// A channel must span at least this much (rad or m) to count as interacted with.
const MIN_STATE_RANGE: f64 = 1e-3;
const FOOT_HEIGHT_M: f32 = 0.03;
const FOOT_SPEED_MPS: f32 = 0.2;

// GIRAF joint indices used here (checked against the names in the tests).
const J_LEFT_ANKLE: usize = 7;
const J_RIGHT_ANKLE: usize = 8;
const J_LEFT_FOOT: usize = 10;
const J_RIGHT_FOOT: usize = 11;
const J_LEFT_SHOULDER: usize = 16;
const J_RIGHT_SHOULDER: usize = 17;
const J_LEFT_ELBOW: usize = 18;
const J_RIGHT_ELBOW: usize = 19;
const J_LEFT_WRIST: usize = 20;
const J_RIGHT_WRIST: usize = 21;
const J_LEFT_MIDDLE1: usize = 25;
const J_RIGHT_MIDDLE1: usize = 40;

// ---------------------------------------------------------------------------------------------
// Public API
// ---------------------------------------------------------------------------------------------

/// Loads one ParaHome sequence folder (see the module docs for the files it reads). The id is
/// `parahome-<folder name>`.
pub fn load_sequence(dir: &Path, body_skeleton: &Skeleton) -> Result<MotionSequence> {
    let name = dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "sequence".into());
    load(dir, None, &format!("parahome-{name}"), body_skeleton)
}

/// Loads every sequence under `root` (see [`sequence_dirs`]), in order, with ids from
/// [`sequence_id`]. The first sequence that fails to load fails the whole call; see
/// [`load_root_skipping`] for a corpus build that should survive unsupported sequences.
pub fn load_root(root: &Path, body_skeleton: &Skeleton) -> Result<Vec<MotionSequence>> {
    sequence_dirs(root)?
        .iter()
        .map(|dir| load(dir, Some(root), &sequence_id(root, dir), body_skeleton))
        .collect()
}

/// Like [`load_root`], but a sequence that fails (an object without a GIRAF category, a broken
/// file) is returned with its error instead of failing the rest.
#[allow(clippy::type_complexity)]
pub fn load_root_skipping(
    root: &Path,
    body_skeleton: &Skeleton,
) -> Result<(Vec<MotionSequence>, Vec<(PathBuf, Error)>)> {
    let mut ok = Vec::new();
    let mut failed = Vec::new();
    for dir in sequence_dirs(root)? {
        match load(&dir, Some(root), &sequence_id(root, &dir), body_skeleton) {
            Ok(s) => ok.push(s),
            Err(e) => failed.push((dir, e)),
        }
    }
    Ok((ok, failed))
}

/// Every sequence folder under `root` (recursively, following links up to 8 levels deep, hidden
/// folders skipped), naturally sorted (`s2` before `s10`). A sequence folder holds
/// `object_transformations.pkl`, or its own SMPL-X fit in `smplx_seq/` (`smplx_seq/smplx_pose.pkl`
/// or `smplx_seq/<folder name>/smplx_pose.pkl`). `smplx_seq` folders themselves are fit storage,
/// never sequences. Errors if there is none.
pub fn sequence_dirs(root: &Path) -> Result<Vec<PathBuf>> {
    if !root.is_dir() {
        return Err(err(root, "is not a directory"));
    }
    let mut out = Vec::new();
    walk(root, 0, &mut out)?;
    if out.is_empty() {
        return Err(err(
            root,
            "holds no ParaHome sequence folder (one with object_transformations.pkl or smplx_seq/)",
        ));
    }
    out.sort_by(|a, b| natural_cmp(&a.to_string_lossy(), &b.to_string_lossy()));
    Ok(out)
}

/// `parahome-<path of dir relative to root, '/' replaced by '_'>` (`parahome-seq_s1`).
pub fn sequence_id(root: &Path, dir: &Path) -> String {
    let rel: Vec<String> = dir
        .strip_prefix(root)
        .unwrap_or(dir)
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    let rel = if rel.is_empty() {
        dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "root".into())
    } else {
        rel.join("_")
    };
    format!("parahome-{rel}")
}

// ---------------------------------------------------------------------------------------------
// Sequence assembly
// ---------------------------------------------------------------------------------------------

fn err(path: &Path, problem: impl Display) -> Error {
    Error::invalid(format!("ParaHome {}: {problem}", path.display()))
}

fn require(path: &Path, why: &str) -> Result<()> {
    if path.is_file() {
        Ok(())
    } else {
        Err(err(path, format!("is missing ({why})")))
    }
}

fn file_name(path: &Path) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| path.display().to_string())
}

fn load(dir: &Path, root: Option<&Path>, id: &str, skel: &Skeleton) -> Result<MotionSequence> {
    if !dir.is_dir() {
        return Err(err(dir, "is not a directory"));
    }
    let dir_name = file_name(dir);

    // --- Body -------------------------------------------------------------------------------
    let pose_path = find_smplx_pose(dir, root)?;
    let fit = read_smplx_pose(&pose_path)?;
    let frames = fit.transl.len();
    if frames == 0 {
        return Err(err(&pose_path, "has no frames"));
    }
    let frames_from = (frames, file_name(&pose_path));

    let jp_path = dir.join("joint_positions.pkl");
    let jp =
        if jp_path.is_file() { Some(read_joint_positions(&jp_path, &frames_from)?) } else { None };

    let fit_up = UpAxis::vote(fit.aa.iter().map(|aa| axis_angle(aa[0]) * DVec3::Y));
    let up = match &jp {
        Some(jp) => {
            let jp_up =
                UpAxis::vote(jp.iter().map(|f| f[JP_HEAD] - f[JP_PELVIS])).ok_or_else(|| {
                    err(
                        &jp_path,
                        "head (6) and pelvis (0) coincide on every frame; the up axis is unknown",
                    )
                })?;
            if let Some(fu) = fit_up {
                if fu != jp_up {
                    return Err(err(
                        &pose_path,
                        format!(
                            "its global_orient puts the body's up along {} but {} puts head − pelvis along {}; the fit and \
                             the capture must share one world frame",
                            fu.name(),
                            jp_path.display(),
                            jp_up.name()
                        ),
                    ));
                }
            }
            jp_up
        }
        None => fit_up
            .ok_or_else(|| err(&pose_path, "global_orient is empty; the up axis is unknown"))?,
    };
    let c = up.to_y_up();

    let pelvis_data: Vec<DVec3> = match &jp {
        Some(jp) => jp.iter().map(|f| f[JP_PELVIS]).collect(),
        None => fit.transl.iter().map(|t| *t + SMPLX_NEUTRAL_PELVIS).collect(),
    };
    let q = rest_difference(skel);
    let mut poses: Vec<Pose> = (0..frames)
        .map(|f| Pose {
            root_translation: (c * pelvis_data[f]).as_vec3(),
            rotations: retarget_frame(&fit.aa[f], c, &q),
        })
        .collect();
    let mut joints: Vec<Vec<Vec3>> =
        poses.iter().map(|p| forward_kinematics(skel, p).positions()).collect();
    let dy = floor_offset(skel, &joints);
    for p in &mut poses {
        p.root_translation.y += dy;
    }
    for js in &mut joints {
        for j in js.iter_mut() {
            j.y += dy;
        }
    }
    let to_ours = |p: DVec3| (c * p).as_vec3() + Vec3::Y * dy;

    // --- Text -------------------------------------------------------------------------------
    let ann_path = ["text_annotation.json", "text_annotations.json"]
        .iter()
        .map(|n| dir.join(n))
        .find(|p| p.is_file())
        .ok_or_else(|| {
            err(&dir.join("text_annotation.json"), "is missing (and so is text_annotations.json)")
        })?;
    let annotations = read_annotations(&ann_path)?;
    let mut segments: Vec<Segment> = annotations
        .iter()
        .filter_map(|a| {
            let end = (a.end + 1).min(frames);
            (a.start < end).then(|| Segment { start: a.start, end, label: a.text.clone() })
        })
        .collect();
    segments.sort_by_key(|s| (s.start, s.end));
    let text = segments
        .iter()
        .fold(None::<&Segment>, |best, s| match best {
            Some(b) if b.end - b.start >= s.end - s.start => Some(b),
            _ => Some(s),
        })
        .map(|s| s.label.clone())
        .ok_or_else(|| {
            err(&ann_path, format!("no annotation overlaps the sequence's {frames} frames"))
        })?;
    let text_hands = parse_hands(&text);

    // --- Object -----------------------------------------------------------------------------
    let ot_path = dir.join("object_transformations.pkl");
    let js_path = dir.join("joint_states.pkl");
    require(&ot_path, "per-frame object transforms")?;
    require(&js_path, "per-frame object joint states")?;
    let tracks = read_object_transforms(&ot_path, &frames_from)?;
    let channels = read_joint_states(&js_path, &frames_from)?;
    let in_scene_path = dir.join("object_in_scene.json");
    let in_scene =
        if in_scene_path.is_file() { Some(read_object_in_scene(&in_scene_path)?) } else { None };

    let mut detail = format!("{}; up={}; floor_offset_m={dy:.4}", dir.display(), up.name());
    let mut hand_contact = vec![[false; 2]; frames];
    let (object, object_states, action, hands) = match choose_channel(&channels, in_scene.as_ref())
    {
        None => (None, Vec::new(), Action::Locomotion, HandUse::None),
        Some(ch) => {
            let (spec, obj) = resolve_object(&ch, dir, root, &js_path)?;
            check_joint_info(dir, root, &ch.object, &obj)?;
            let flip = {
                let (lo, hi) = min_max(&ch.values);
                lo < 0.0 && -lo > hi
            };
            let signed: Vec<f64> = ch.values.iter().map(|&v| if flip { -v } else { v }).collect();
            let joint = obj.primary().joint;
            let mut clamped = 0usize;
            let states: Vec<f32> = signed
                .iter()
                .map(|&v| {
                    let s = joint.clamp(v as f32);
                    if (f64::from(s) - v).abs() > 1e-6 {
                        clamped += 1;
                    }
                    s
                })
                .collect();
            let moving: Vec<bool> = (0..frames)
                .map(|f| match frames {
                    1 => false,
                    _ if f + 1 < frames => (signed[f + 1] - signed[f]).abs() > MOVING_PER_FRAME,
                    _ => (signed[f] - signed[f - 1]).abs() > MOVING_PER_FRAME,
                })
                .collect();

            let base_key = format!("{}_base", ch.object);
            let base = tracks
                .get(&base_key)
                .and_then(|t| t.iter().flatten().next().copied())
                .ok_or_else(|| {
                    err(
                        &ot_path,
                        format!(
                            "has no {base_key:?} transform on any frame (keys: {})",
                            list_keys(tracks.keys())
                        ),
                    )
                })?;
            let interacting: Vec<usize> = (0..frames).filter(|&f| moving[f]).collect();
            let around: Vec<usize> =
                if interacting.is_empty() { (0..frames).collect() } else { interacting };
            let person =
                around.iter().map(|&f| pelvis_data[f]).sum::<DVec3>() / around.len() as f64;
            let placement = placement_from_base(base, c, c.transpose() * DVec3::Y, person);

            let (part_key, part_track) = part_track(&tracks, &ch.object, ch.part.as_deref())
                .ok_or_else(|| err(&ot_path, format!("has no transform for {:?}", ch.object)))?;
            let origins: Vec<Vec3> = fill(part_track)
                .ok_or_else(|| err(&ot_path, format!("{part_key:?} is absent on every frame")))?
                .iter()
                .map(|m| to_ours(m.w_axis.truncate()))
                .collect();
            let wrists: Vec<[Vec3; 2]> = match &jp {
                Some(jp) => jp
                    .iter()
                    .map(|f| [to_ours(f[JP_LEFT_WRIST]), to_ours(f[JP_RIGHT_WRIST])])
                    .collect(),
                None => joints.iter().map(|j| [j[J_LEFT_WRIST], j[J_RIGHT_WRIST]]).collect(),
            };
            for f in 0..frames {
                if !moving[f] {
                    continue;
                }
                hand_contact[f] = match text_hands {
                    Some(HandUse::Both) => [true, true],
                    Some(HandUse::Left) => [true, false],
                    Some(HandUse::Right) => [false, true],
                    _ => {
                        let [l, r] = wrists[f].map(|w| w.distance(origins[f]));
                        [l < r, l >= r]
                    }
                };
            }
            let hands = text_hands.unwrap_or_else(|| {
                let left = hand_contact.iter().filter(|h| h[0]).count();
                let right = hand_contact.iter().filter(|h| h[1]).count();
                if left > right {
                    HandUse::Left
                } else {
                    HandUse::Right
                }
            });
            let action = parse_action(&text).unwrap_or_else(|| action_from_states(&signed));
            detail.push_str(&format!(
                "; object={} channel={} part={part_key} range={:.4}; sign_flipped={flip}; clamped_states={clamped}",
                ch.object, ch.key, ch.range
            ));
            (Some((spec, placement)), states, action, hands)
        }
    };

    let foot_contact = foot_contacts(skel, &joints);
    let seq = MotionSequence {
        id: id.to_string(),
        fps: FPS,
        poses,
        object,
        object_states,
        text,
        action,
        hands,
        hand_contact,
        foot_contact,
        segments,
        provenance: Provenance { generator: "parahome".into(), seed: 0, parent: None, detail },
    };
    seq.validate()
        .map_err(|e| err(dir, format!("{dir_name} produced an invalid sequence: {e}")))?;
    Ok(seq)
}

fn min_max(v: &[f64]) -> (f64, f64) {
    v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| (lo.min(x), hi.max(x)))
}

fn list_keys<'a>(keys: impl Iterator<Item = &'a String>) -> String {
    let keys: Vec<&str> = keys.map(|k| k.as_str()).collect();
    if keys.is_empty() {
        "none".into()
    } else {
        keys.join(", ")
    }
}

/// Holds the nearest earlier known value (the first known one before it); `None` if nothing is
/// known.
fn fill<T: Copy>(vals: &[Option<T>]) -> Option<Vec<T>> {
    let mut last = vals.iter().find_map(|v| *v)?;
    Some(
        vals.iter()
            .map(|v| {
                if let Some(x) = v {
                    last = *x;
                }
                last
            })
            .collect(),
    )
}

// ---------------------------------------------------------------------------------------------
// Locating files and sequences
// ---------------------------------------------------------------------------------------------

fn find_smplx_pose(dir: &Path, root: Option<&Path>) -> Result<PathBuf> {
    let name = file_name(dir);
    let mut candidates = vec![
        dir.join("smplx_pose.pkl"),
        dir.join("smplx_seq").join("smplx_pose.pkl"),
        dir.join("smplx_seq").join(&name).join("smplx_pose.pkl"),
    ];
    for a in ancestors(dir, root) {
        candidates.push(a.join("smplx_seq").join(&name).join("smplx_pose.pkl"));
    }
    candidates.iter().find(|p| p.is_file()).cloned().ok_or_else(|| {
        err(
            &dir.join("smplx_pose.pkl"),
            format!(
                "is missing: no SMPL-X fit for this sequence (looked for smplx_pose.pkl in the folder, in smplx_seq/ and \
                 smplx_seq/{name}/ inside it, and in <ancestor>/smplx_seq/{name}/)"
            ),
        )
    })
}

/// The parents of `dir`, nearest first: up to `root` (inclusive) if given, else up to 5 levels.
fn ancestors<'a>(dir: &'a Path, root: Option<&'a Path>) -> Vec<&'a Path> {
    let mut out = Vec::new();
    let mut cur = dir.parent();
    while let Some(a) = cur {
        if a.as_os_str().is_empty() {
            break;
        }
        out.push(a);
        if root.is_some_and(|r| a == r) || (root.is_none() && out.len() >= 5) {
            break;
        }
        cur = a.parent();
    }
    out
}

fn is_sequence_dir(d: &Path) -> bool {
    let name = file_name(d);
    d.join("object_transformations.pkl").is_file()
        || d.join("smplx_seq").join("smplx_pose.pkl").is_file()
        || d.join("smplx_seq").join(name).join("smplx_pose.pkl").is_file()
}

fn walk(d: &Path, depth: usize, out: &mut Vec<PathBuf>) -> Result<()> {
    if is_sequence_dir(d) {
        out.push(d.to_path_buf());
        return Ok(());
    }
    if depth >= 8 {
        return Ok(());
    }
    let entries = std::fs::read_dir(d).map_err(|e| Error::io(d.display().to_string(), e))?;
    for entry in entries {
        let entry = entry.map_err(|e| Error::io(d.display().to_string(), e))?;
        let path = entry.path();
        let name = entry.file_name().to_string_lossy().into_owned();
        if name.starts_with('.') || name == "smplx_seq" || !path.is_dir() {
            continue;
        }
        walk(&path, depth + 1, out)?;
    }
    Ok(())
}

/// Orders strings with digit runs compared as numbers.
fn natural_cmp(a: &str, b: &str) -> std::cmp::Ordering {
    fn chunks(s: &str) -> Vec<(bool, String)> {
        let mut out: Vec<(bool, String)> = Vec::new();
        for ch in s.chars() {
            let digit = ch.is_ascii_digit();
            match out.last_mut() {
                Some((d, run)) if *d == digit => run.push(ch),
                _ => out.push((digit, ch.to_string())),
            }
        }
        out
    }
    let (ca, cb) = (chunks(a), chunks(b));
    for (x, y) in ca.iter().zip(&cb) {
        let ord = match (x, y) {
            ((true, p), (true, q)) => {
                let (p, q) = (p.trim_start_matches('0'), q.trim_start_matches('0'));
                p.len().cmp(&q.len()).then_with(|| p.cmp(q))
            }
            ((_, p), (_, q)) => p.cmp(q),
        };
        if ord != std::cmp::Ordering::Equal {
            return ord;
        }
    }
    ca.len().cmp(&cb.len()).then_with(|| a.cmp(b))
}

// ---------------------------------------------------------------------------------------------
// Objects
// ---------------------------------------------------------------------------------------------

/// One joint-state channel: `key` as in the file, split into object and (optional) part.
struct Channel {
    key: String,
    object: String,
    part: Option<String>,
    values: Vec<f64>,
    range: f64,
}

fn split_channel(key: &str) -> (String, Option<String>) {
    match key.rsplit_once('_') {
        Some((obj, part)) if !obj.is_empty() && (part == "base" || part.starts_with("part")) => {
            (obj.to_string(), Some(part.to_string()))
        }
        _ => (key.to_string(), None),
    }
}

fn choose_channel(
    channels: &BTreeMap<String, Vec<Option<f64>>>,
    in_scene: Option<&BTreeMap<String, bool>>,
) -> Option<Channel> {
    let mut best: Option<Channel> = None;
    for (key, vals) in channels {
        let (object, part) = split_channel(key);
        if in_scene.is_some_and(|s| s.get(&object) == Some(&false)) {
            continue;
        }
        let Some(values) = fill(vals) else { continue };
        let (lo, hi) = min_max(&values);
        let range = hi - lo;
        if best.as_ref().is_none_or(|b| range > b.range) {
            best = Some(Channel { key: key.clone(), object, part, values, range });
        }
    }
    best.filter(|b| b.range >= MIN_STATE_RANGE)
}

/// The catalog category a ParaHome object name stands for.
fn catalog_category(name: &str) -> Option<ObjectCategory> {
    ObjectCategory::from_dataset_label(name)
}

/// The object spec and the object itself (for its joint limits).
fn resolve_object(
    ch: &Channel,
    dir: &Path,
    root: Option<&Path>,
    js_path: &Path,
) -> Result<(ObjectSpec, ArticulatedObject)> {
    if let Some(category) = catalog_category(&ch.object) {
        let params = CatalogParams::default_for(category);
        let obj = ArticulatedObject::from_catalog(category, &params)?;
        return Ok((ObjectSpec::catalog(category, params), obj));
    }
    let search: Vec<&Path> = match root {
        Some(r) => vec![r],
        None => std::iter::once(dir).chain(ancestors(dir, None)).collect(),
    };
    let names = [format!("{}.glb", ch.object), format!("{}.glb", ch.object.to_lowercase())];
    for base in &search {
        for n in &names {
            let file = base.join("objects").join(n);
            if file.is_file() {
                let bytes = read_file(&file)?;
                let obj = ArticulatedObject::from_glb(&bytes, &file.display().to_string())?;
                return Ok((
                    ObjectSpec::Glb { name: ch.object.clone(), path: format!("objects/{n}") },
                    obj,
                ));
            }
        }
    }
    Err(err(
        js_path,
        format!(
            "the most articulated object is {:?} (channel {:?}, range {:.4}), which has no GIRAF category; supported: \
             {}, or a GIRAF-convention objects/{}.glb under the dataset root",
            ch.object,
            ch.key,
            ch.range,
            ObjectCategory::dataset_label_summary(),
            ch.object
        ),
    ))
}

/// Cross-checks an optional `joint_info.pkl` entry for `object` against the object we built.
fn check_joint_info(
    dir: &Path,
    root: Option<&Path>,
    object: &str,
    obj: &ArticulatedObject,
) -> Result<()> {
    let Some(path) = std::iter::once(dir)
        .chain(ancestors(dir, root))
        .map(|d| d.join("joint_info.pkl"))
        .find(|p| p.is_file())
    else {
        return Ok(());
    };
    let v = load_pickle(&path)?;
    let Value::Dict(d) = &v else {
        return Err(err(
            &path,
            format!("top level is {} but a dict object → part → info was expected", kind_of(&v)),
        ));
    };
    let Some(entry) = get(d, object) else { return Ok(()) };
    let Value::Dict(parts) = entry else {
        return Err(err(
            &path,
            format!("{object}: {} where a dict part → info was expected", kind_of(entry)),
        ));
    };
    let want = obj.primary().joint.kind;
    for (pk, info) in parts {
        let part = key_str(pk).unwrap_or_default();
        let Value::Dict(info) = info else {
            return Err(err(
                &path,
                format!("{object}/{part}: {} where a dict was expected", kind_of(info)),
            ));
        };
        for field in ["axis", "pivot"] {
            if let Some(v) = get(info, field) {
                let a =
                    to_array(v).map_err(|e| err(&path, format!("{object}/{part}/{field}: {e}")))?;
                if a.data.len() != 3 || a.data.iter().any(|x| !x.is_finite()) {
                    return Err(err(
                        &path,
                        format!(
                            "{object}/{part}/{field} has shape {} (need 3 finite values)",
                            shape_str(&a.shape)
                        ),
                    ));
                }
            }
        }
        let kind = ["type", "joint_type", "kind"].iter().find_map(|k| match get(info, k) {
            Some(Value::String(s)) => Some(s.to_ascii_lowercase()),
            _ => None,
        });
        let parsed = kind.as_deref().and_then(|k| {
            if ["revolute", "rotation", "rotational", "hinge"].iter().any(|w| k.contains(w)) {
                Some(JointKind::Revolute)
            } else if ["prismatic", "slide", "sliding", "translation"].iter().any(|w| k.contains(w))
            {
                Some(JointKind::Prismatic)
            } else {
                None
            }
        });
        if parsed.is_some_and(|k| k != want) {
            return Err(err(
                &path,
                format!(
                    "{object}/{part} is a {} joint but GIRAF's {} moves a {} part",
                    kind.unwrap_or_default(),
                    obj.category,
                    want.as_str()
                ),
            ));
        }
    }
    Ok(())
}

/// The transform track whose origin stands for the moving part: the channel's own part, else the
/// object's part that moves most relative to its base, else the base.
fn part_track<'a>(
    tracks: &'a BTreeMap<String, Vec<Option<DMat4>>>,
    object: &str,
    part: Option<&str>,
) -> Option<(String, &'a [Option<DMat4>])> {
    if let Some(p) = part {
        let key = format!("{object}_{p}");
        if let Some(t) = tracks.get(&key) {
            return Some((key, t.as_slice()));
        }
    }
    let base_key = format!("{object}_base");
    let base = tracks.get(&base_key);
    let prefix = format!("{object}_");
    let motion = |t: &[Option<DMat4>]| -> f64 {
        let Some(base) = base else { return 0.0 };
        let rel: Vec<DMat4> = t
            .iter()
            .zip(base)
            .filter_map(|(p, b)| Some(b.as_ref()?.inverse() * *p.as_ref()?))
            .collect();
        let Some(first) = rel.first() else { return 0.0 };
        rel.iter()
            .map(|r| {
                let d = first.inverse() * *r;
                let rot = DMat3::from_mat4(d);
                let cos =
                    ((rot.x_axis.x + rot.y_axis.y + rot.z_axis.z - 1.0) * 0.5).clamp(-1.0, 1.0);
                d.w_axis.truncate().length() + cos.acos()
            })
            .fold(0.0, f64::max)
    };
    let best = tracks
        .iter()
        .filter(|(k, _)| k.starts_with(&prefix) && **k != base_key)
        .map(|(k, t)| (motion(t), k, t))
        .fold(None::<(f64, &String, &Vec<Option<DMat4>>)>, |best, cur| match best {
            Some(b) if b.0 >= cur.0 => Some(b),
            _ => Some(cur),
        });
    match best {
        Some((_, k, t)) => Some((k.clone(), t.as_slice())),
        None => base.map(|t| (base_key, t.as_slice())),
    }
}

/// Placement from the base transform (data world), `c` turning data to ours, `up` the data-world
/// up, `person` where the operator stands (data world).
fn placement_from_base(base: DMat4, c: DMat3, up: DVec3, person: DVec3) -> Placement {
    let r = DMat3::from_mat4(base);
    let cols = [r.x_axis, r.y_axis, r.z_axis].map(|a| a.normalize_or_zero());
    let k_up = (0..3)
        .max_by(|&a, &b| cols[a].dot(up).abs().total_cmp(&cols[b].dot(up).abs()))
        .unwrap_or(2);
    let origin = base.w_axis.truncate();
    let to_person = person - origin;
    let to_person = to_person - up * to_person.dot(up);
    let front = (0..3)
        .filter(|&k| k != k_up)
        .flat_map(|k| [cols[k], -cols[k]])
        .fold(None::<(f64, DVec3)>, |best, d| {
            let score = d.dot(to_person);
            match best {
                Some(b) if b.0 >= score => Some(b),
                _ => Some((score, d)),
            }
        })
        .map_or(DVec3::Z, |b| b.1);
    let d = c * front;
    let p = c * origin;
    let yaw = if d.x.abs() + d.z.abs() < 1e-9 { 0.0 } else { d.x.atan2(d.z) };
    Placement { position_xz: [p.x as f32, p.z as f32], yaw_rad: yaw as f32, scale: 1.0 }
}

// ---------------------------------------------------------------------------------------------
// Text
// ---------------------------------------------------------------------------------------------

fn words(text: &str) -> Vec<String> {
    text.to_lowercase()
        .split(|c: char| !c.is_alphanumeric())
        .filter(|w| !w.is_empty())
        .map(String::from)
        .collect()
}

/// Whether a word from `first` is followed (anywhere later) by a word from `then`.
fn followed(w: &[String], first: &[&str], then: &[&str]) -> bool {
    w.iter()
        .position(|x| first.contains(&x.as_str()))
        .is_some_and(|i| w[i + 1..].iter().any(|x| then.contains(&x.as_str())))
}

fn parse_action(text: &str) -> Option<Action> {
    let w = words(text);
    let has = |opts: &[&str]| w.iter().any(|x| opts.contains(&x.as_str()));
    if followed(
        &w,
        &["take", "takes", "taking", "took", "get", "gets", "getting", "pull", "pulls"],
        &["out"],
    ) || has(&["remove", "removes", "removing"])
    {
        return Some(Action::TakeOut);
    }
    if followed(
        &w,
        &["put", "puts", "putting", "place", "places", "placing", "load", "loads"],
        &["in", "into", "inside"],
    ) {
        return Some(Action::PutIn);
    }
    let open = has(&["open", "opens", "opening", "opened"]);
    let close = has(&["close", "closes", "closing", "closed", "shut", "shuts", "shutting"]);
    match (open, close) {
        (true, true) => Some(Action::OpenClose),
        (true, false) => Some(Action::Open),
        (false, true) => Some(Action::Close),
        _ => None,
    }
}

fn parse_hands(text: &str) -> Option<HandUse> {
    let w = words(text);
    let has = |opts: &[&str]| w.iter().any(|x| opts.contains(&x.as_str()));
    let (left, right) = (has(&["left"]), has(&["right"]));
    if (left && right) || (has(&["both", "two"]) && has(&["hands", "hand"])) {
        Some(HandUse::Both)
    } else if left {
        Some(HandUse::Left)
    } else if right {
        Some(HandUse::Right)
    } else {
        None
    }
}

fn action_from_states(s: &[f64]) -> Action {
    let (Some(&first), Some(&last)) = (s.first(), s.last()) else { return Action::Open };
    let (lo, hi) = min_max(s);
    let range = hi - lo;
    if hi - first.max(last) > 0.3 * range {
        Action::OpenClose
    } else if last >= first {
        Action::Open
    } else {
        Action::Close
    }
}

// ---------------------------------------------------------------------------------------------
// File readers
// ---------------------------------------------------------------------------------------------

struct SmplxFit {
    /// Axis-angles per frame in GIRAF joint order (global orient, 21 body, 15 left, 15 right).
    aa: Vec<[DVec3; NUM_JOINTS]>,
    transl: Vec<DVec3>,
}

fn read_smplx_pose(path: &Path) -> Result<SmplxFit> {
    let v = load_pickle(path)?;
    let Value::Dict(d) = &v else {
        return Err(err(
            path,
            format!("top level is {} but a dict with global_orient, body_pose, transl and hand_pose was expected", kind_of(&v)),
        ));
    };
    let field = |name: &str| -> Result<Array> {
        let v = get(d, name)
            .ok_or_else(|| err(path, format!("has no {name:?} entry (keys: {})", dict_keys(d))))?;
        to_array(v).map_err(|e| err(path, format!("{name}: {e}")))
    };
    let go = field("global_orient")?;
    let f = frames_of(&go, path, "global_orient", None, &[3])?;
    let n = (f, "global_orient".to_string());
    let body = field("body_pose")?;
    frames_of(&body, path, "body_pose", Some(&n), &[21, 3])?;
    let transl = field("transl")?;
    frames_of(&transl, path, "transl", Some(&n), &[3])?;
    let hands = if get(d, "hand_pose").is_some() {
        let h = field("hand_pose")?;
        frames_of(&h, path, "hand_pose", Some(&n), &[30, 3])?;
        h.data
    } else if get(d, "left_hand_pose").is_some() || get(d, "right_hand_pose").is_some() {
        let l = field("left_hand_pose")?;
        frames_of(&l, path, "left_hand_pose", Some(&n), &[15, 3])?;
        let r = field("right_hand_pose")?;
        frames_of(&r, path, "right_hand_pose", Some(&n), &[15, 3])?;
        (0..f)
            .flat_map(|i| {
                l.data[i * 45..(i + 1) * 45].iter().chain(&r.data[i * 45..(i + 1) * 45]).copied()
            })
            .collect()
    } else {
        return Err(err(path, format!("has no \"hand_pose\" entry (keys: {})", dict_keys(d))));
    };
    let v3 = |data: &[f64], i: usize| DVec3::new(data[i], data[i + 1], data[i + 2]);
    let aa = (0..f)
        .map(|i| {
            let mut a = [DVec3::ZERO; NUM_JOINTS];
            a[0] = v3(&go.data, i * 3);
            for (k, aj) in a[1..22].iter_mut().enumerate() {
                *aj = v3(&body.data, i * 63 + k * 3);
            }
            for (k, aj) in a[22..].iter_mut().enumerate() {
                *aj = v3(&hands, i * 90 + k * 3);
            }
            a
        })
        .collect();
    Ok(SmplxFit { aa, transl: (0..f).map(|i| v3(&transl.data, i * 3)).collect() })
}

fn read_joint_positions(path: &Path, frames: &(usize, String)) -> Result<Vec<Vec<DVec3>>> {
    let a = to_array(&load_pickle(path)?).map_err(|e| err(path, e))?;
    frames_of(&a, path, "the array", Some(frames), &[JP_JOINTS, 3])?;
    Ok(a.data
        .chunks_exact(JP_JOINTS * 3)
        .map(|f| f.chunks_exact(3).map(|p| DVec3::new(p[0], p[1], p[2])).collect())
        .collect())
}

fn read_object_transforms(
    path: &Path,
    frames: &(usize, String),
) -> Result<BTreeMap<String, Vec<Option<DMat4>>>> {
    let v = load_pickle(path)?;
    let n = frames.0;
    let mut out: BTreeMap<String, Vec<Option<DMat4>>> = BTreeMap::new();
    let per_frame =
        |out: &mut BTreeMap<String, Vec<Option<DMat4>>>, f: usize, fv: &Value| -> Result<()> {
            match fv {
                Value::None => Ok(()),
                Value::Dict(d) => {
                    for (k, m) in d {
                        let key = key_str(k).ok_or_else(|| {
                            err(path, format!("frame {f}: a non-string key {k:?}"))
                        })?;
                        let what = format!("frame {f}, {key}");
                        if let Some(m) = mat4(path, &what, m)? {
                            out.entry(key).or_insert_with(|| vec![None; n])[f] = Some(m);
                        }
                    }
                    Ok(())
                }
                other => Err(err(
                    path,
                    format!(
                        "frame {f}: {} where a dict \"<obj>_<part>\" → 4×4 was expected",
                        kind_of(other)
                    ),
                )),
            }
        };
    match &v {
        Value::Dict(d) if is_frame_keyed(d) => {
            for (k, fv) in d {
                let f = frame_key(k).unwrap_or(usize::MAX);
                if f >= n {
                    return Err(err(
                        path,
                        format!("has frame {f} but {} has {n} frames", frames.1),
                    ));
                }
                per_frame(&mut out, f, fv)?;
            }
        }
        Value::List(items) | Value::Tuple(items) => {
            if items.len() != n {
                return Err(err(
                    path,
                    format!("has {} frames but {} has {n}", items.len(), frames.1),
                ));
            }
            for (f, fv) in items.iter().enumerate() {
                per_frame(&mut out, f, fv)?;
            }
        }
        Value::Dict(d) => {
            for (k, t) in d {
                let key = key_str(k).ok_or_else(|| err(path, format!("a non-string key {k:?}")))?;
                let track = match t {
                    Value::List(items) if items.len() == n => items
                        .iter()
                        .enumerate()
                        .map(|(f, m)| mat4(path, &format!("{key}, frame {f}"), m))
                        .collect::<Result<Vec<_>>>()?,
                    _ => {
                        let a = to_array(t).map_err(|e| err(path, format!("{key}: {e}")))?;
                        frames_of(&a, path, &key, Some(frames), &[4, 4])?;
                        a.data.chunks_exact(16).map(|m| Some(row_major_mat4(m))).collect()
                    }
                };
                out.insert(key, track);
            }
        }
        other => {
            return Err(err(
                path,
                format!(
                    "top level is {} but per-frame or per-object transforms were expected",
                    kind_of(other)
                ),
            ))
        }
    }
    Ok(out)
}

fn row_major_mat4(m: &[f64]) -> DMat4 {
    let mut a = [0.0; 16];
    a.copy_from_slice(&m[..16]);
    DMat4::from_cols_array(&a).transpose()
}

/// A 4×4 transform (or `None` for an absent frame), finite.
fn mat4(path: &Path, what: &str, v: &Value) -> Result<Option<DMat4>> {
    if matches!(v, Value::None) {
        return Ok(None);
    }
    let a = to_array(v).map_err(|e| err(path, format!("{what}: {e}")))?;
    if a.data.len() != 16 {
        return Err(err(
            path,
            format!("{what} has shape {} but (4, 4) was expected", shape_str(&a.shape)),
        ));
    }
    check_finite(&a, path, what, 16)?;
    Ok(Some(row_major_mat4(&a.data)))
}

fn read_joint_states(
    path: &Path,
    frames: &(usize, String),
) -> Result<BTreeMap<String, Vec<Option<f64>>>> {
    let v = load_pickle(path)?;
    let n = frames.0;
    let mut out: BTreeMap<String, Vec<Option<f64>>> = BTreeMap::new();
    let scalar = |what: &str, v: &Value| -> Result<Option<f64>> {
        if matches!(v, Value::None) {
            return Ok(None);
        }
        let a = to_array(v).map_err(|e| err(path, format!("{what}: {e}")))?;
        if a.data.len() != 1 {
            return Err(err(
                path,
                format!("{what} has shape {} but one value was expected", shape_str(&a.shape)),
            ));
        }
        check_finite(&a, path, what, 1)?;
        Ok(Some(a.data[0]))
    };
    // A per-frame entry: object → value, or object → part → value.
    let per_frame = |out: &mut BTreeMap<String, Vec<Option<f64>>>,
                     f: usize,
                     fv: &Value|
     -> Result<()> {
        match fv {
            Value::None => Ok(()),
            Value::Dict(d) => {
                for (k, x) in d {
                    let obj = key_str(k)
                        .ok_or_else(|| err(path, format!("frame {f}: a non-string key {k:?}")))?;
                    let parts: Vec<(String, &Value)> = match x {
                        Value::Dict(p) => p
                            .iter()
                            .map(|(pk, pv)| {
                                (format!("{obj}_{}", key_str(pk).unwrap_or_default()), pv)
                            })
                            .collect(),
                        _ => vec![(obj.clone(), x)],
                    };
                    for (key, pv) in parts {
                        if let Some(s) = scalar(&format!("frame {f}, {key}"), pv)? {
                            out.entry(key).or_insert_with(|| vec![None; n])[f] = Some(s);
                        }
                    }
                }
                Ok(())
            }
            other => Err(err(
                path,
                format!("frame {f}: {} where a dict object → state was expected", kind_of(other)),
            )),
        }
    };
    // A whole series for `key`: (F,), (F, 1), (F, k) or a list with None for absent frames.
    let series =
        |out: &mut BTreeMap<String, Vec<Option<f64>>>, key: &str, t: &Value| -> Result<()> {
            if let Value::List(items) = t {
                if items.len() == n && items.iter().any(|x| matches!(x, Value::None)) {
                    let vals = items
                        .iter()
                        .enumerate()
                        .map(|(f, x)| scalar(&format!("{key}, frame {f}"), x))
                        .collect::<Result<_>>()?;
                    out.insert(key.to_string(), vals);
                    return Ok(());
                }
            }
            let a = to_array(t).map_err(|e| err(path, format!("{key}: {e}")))?;
            if a.shape.first() != Some(&n) {
                let found = a.shape.first().map_or("no".to_string(), |f| f.to_string());
                return Err(err(
                    path,
                    format!(
                        "{key} has shape {} ({found} frames) but {} has {n} frames",
                        shape_str(&a.shape),
                        frames.1
                    ),
                ));
            }
            let k = a.shape[1..].iter().product::<usize>();
            check_finite(&a, path, key, k)?;
            if k == 1 {
                out.insert(key.to_string(), a.data.iter().map(|&x| Some(x)).collect());
            } else {
                for c in 0..k {
                    out.insert(
                        format!("{key}_part{}", c + 1),
                        (0..n).map(|f| Some(a.data[f * k + c])).collect(),
                    );
                }
            }
            Ok(())
        };
    match &v {
        Value::Dict(d) if is_frame_keyed(d) => {
            for (k, fv) in d {
                let f = frame_key(k).unwrap_or(usize::MAX);
                if f >= n {
                    return Err(err(
                        path,
                        format!("has frame {f} but {} has {n} frames", frames.1),
                    ));
                }
                per_frame(&mut out, f, fv)?;
            }
        }
        Value::List(items) | Value::Tuple(items) => {
            if items.len() != n {
                return Err(err(
                    path,
                    format!("has {} frames but {} has {n}", items.len(), frames.1),
                ));
            }
            for (f, fv) in items.iter().enumerate() {
                per_frame(&mut out, f, fv)?;
            }
        }
        Value::Dict(d) => {
            for (k, t) in d {
                let obj = key_str(k).ok_or_else(|| err(path, format!("a non-string key {k:?}")))?;
                match t {
                    Value::Dict(inner) if is_frame_keyed(inner) => {
                        let mut vals = vec![None; n];
                        for (fk, x) in inner {
                            let f = frame_key(fk).unwrap_or(usize::MAX);
                            if f >= n {
                                return Err(err(
                                    path,
                                    format!("{obj} has frame {f} but {} has {n} frames", frames.1),
                                ));
                            }
                            vals[f] = scalar(&format!("{obj}, frame {f}"), x)?;
                        }
                        out.insert(obj, vals);
                    }
                    Value::Dict(parts) => {
                        for (pk, pv) in parts {
                            let part = key_str(pk).ok_or_else(|| {
                                err(path, format!("{obj}: a non-string key {pk:?}"))
                            })?;
                            series(&mut out, &format!("{obj}_{part}"), pv)?;
                        }
                    }
                    _ => series(&mut out, &obj, t)?,
                }
            }
        }
        other => {
            return Err(err(
                path,
                format!(
                    "top level is {} but joint states per object or per frame were expected",
                    kind_of(other)
                ),
            ))
        }
    }
    Ok(out)
}

struct Annotation {
    start: usize,
    /// Inclusive.
    end: usize,
    text: String,
}

fn read_json(path: &Path) -> Result<serde_json::Value> {
    let bytes = read_file(path)?;
    serde_json::from_slice(&bytes).map_err(|e| err(path, format!("is not valid JSON: {e}")))
}

fn read_annotations(path: &Path) -> Result<Vec<Annotation>> {
    let j = read_json(path)?;
    let obj = j
        .as_object()
        .ok_or_else(|| err(path, "top level is not an object {\"start end\": text}"))?;
    let mut out = Vec::new();
    for (k, v) in obj {
        let nums: Vec<&str> =
            k.split(|c: char| c.is_whitespace() || c == ',').filter(|s| !s.is_empty()).collect();
        let parsed: Option<Vec<usize>> = nums.iter().map(|s| s.parse().ok()).collect();
        let Some([start, end]) = parsed.as_deref().and_then(|p| <[usize; 2]>::try_from(p).ok())
        else {
            return Err(err(path, format!("key {k:?} is not \"<start> <end>\" frame numbers")));
        };
        if end < start {
            return Err(err(path, format!("key {k:?} ends before it starts")));
        }
        let text = match v {
            serde_json::Value::String(s) => s.clone(),
            serde_json::Value::Array(a) => {
                a.iter().find_map(|x| x.as_str().map(String::from)).unwrap_or_default()
            }
            _ => String::new(),
        };
        let text = text.trim().to_lowercase();
        if text.is_empty() {
            return Err(err(path, format!("{k:?} has no text")));
        }
        out.push(Annotation { start, end, text });
    }
    if out.is_empty() {
        return Err(err(path, "has no annotations"));
    }
    Ok(out)
}

/// `object_in_scene.json`: {name: bool} or [names].
fn read_object_in_scene(path: &Path) -> Result<BTreeMap<String, bool>> {
    match read_json(path)? {
        serde_json::Value::Object(m) => Ok(m
            .into_iter()
            .map(|(k, v)| {
                let present = v.as_bool().unwrap_or_else(|| v.as_i64().is_none_or(|i| i != 0));
                (k, present)
            })
            .collect()),
        serde_json::Value::Array(a) => {
            Ok(a.iter().filter_map(|x| x.as_str()).map(|s| (s.to_string(), true)).collect())
        }
        _ => Err(err(path, "is neither {name: bool} nor [names]")),
    }
}
