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
//!   substring (refrigerator/fridge/freezer, microwave, drawer, washing machine/washer,
//!   closet/wardrobe); any other name needs a GIRAF-convention `objects/<name>.glb` under the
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
// Retargeting
// ---------------------------------------------------------------------------------------------

/// Axis-angle vector → rotation.
fn axis_angle(v: DVec3) -> DMat3 {
    let angle = v.length();
    if angle < 1e-12 {
        DMat3::IDENTITY
    } else {
        DMat3::from_axis_angle(v / angle, angle)
    }
}

/// The rotation taking unit `from` to the direction of `to` (identity for a zero `to`).
fn arc(from: DVec3, to: DVec3) -> DMat3 {
    let to = to.normalize_or_zero();
    if to == DVec3::ZERO {
        DMat3::IDENTITY
    } else {
        DMat3::from_quat(DQuat::from_rotation_arc(from, to))
    }
}

/// Q_j per joint: idealised SMPL-X T-pose bone direction → our rest bone direction (module docs).
fn rest_difference(skel: &Skeleton) -> Vec<DMat3> {
    let p = |j: usize| skel.rest_positions[j].as_dvec3();
    let mut q = vec![DMat3::IDENTITY; NUM_JOINTS];
    let arms = [
        (Hand::Left, DVec3::X, [J_LEFT_SHOULDER, J_LEFT_ELBOW, J_LEFT_WRIST, J_LEFT_MIDDLE1]),
        (Hand::Right, -DVec3::X, [J_RIGHT_SHOULDER, J_RIGHT_ELBOW, J_RIGHT_WRIST, J_RIGHT_MIDDLE1]),
    ];
    for (hand, t_pose_dir, chain) in arms {
        for k in 0..3 {
            q[chain[k]] = arc(t_pose_dir, p(chain[k + 1]) - p(chain[k]));
        }
        let (first, q_hand) = (hand.first_finger_joint(), q[chain[2]]);
        for qf in &mut q[first..first + 15] {
            *qf = q_hand;
        }
    }
    q
}

/// Local rotations on our skeleton (y-up world) from one frame of SMPL-X axis-angles (GIRAF
/// order) in the data world; `c` turns the data world to ours.
fn retarget_frame(aa: &[DVec3; NUM_JOINTS], c: DMat3, q: &[DMat3]) -> Vec<Mat3> {
    let mut g_smplx = [DMat3::IDENTITY; NUM_JOINTS];
    let mut g_ours = [DMat3::IDENTITY; NUM_JOINTS];
    let mut local = Vec::with_capacity(NUM_JOINTS);
    for j in 0..NUM_JOINTS {
        let r = axis_angle(aa[j]);
        let parent = usize::try_from(PARENTS[j]).ok();
        g_smplx[j] = parent.map_or(r, |p| g_smplx[p] * r);
        g_ours[j] = c * g_smplx[j] * q[j].transpose();
        let l = parent.map_or(g_ours[j], |p| g_ours[p].transpose() * g_ours[j]);
        local.push(l.as_mat3());
    }
    local
}

/// Lift that puts the lowest foot joint of the sequence at its rest height.
fn floor_offset(skel: &Skeleton, joints: &[Vec<Vec3>]) -> f32 {
    let feet = [J_LEFT_ANKLE, J_RIGHT_ANKLE, J_LEFT_FOOT, J_RIGHT_FOOT];
    let lowest = joints
        .iter()
        .flat_map(|js| feet.iter().map(move |&j| js[j].y - skel.rest_positions[j].y))
        .fold(f32::INFINITY, f32::min);
    if lowest.is_finite() {
        -lowest
    } else {
        0.0
    }
}

fn foot_contacts(skel: &Skeleton, joints: &[Vec<Vec3>]) -> Vec<[bool; 2]> {
    let n = joints.len();
    let speed = |f: usize, j: usize| -> f32 {
        let (a, b) = match (f + 1 < n, f > 0) {
            (true, _) => (f, f + 1),
            (false, true) => (f - 1, f),
            _ => return 0.0,
        };
        let d = joints[b][j] - joints[a][j];
        (d.x * d.x + d.z * d.z).sqrt() * FPS
    };
    (0..n)
        .map(|f| {
            [[J_LEFT_ANKLE, J_LEFT_FOOT], [J_RIGHT_ANKLE, J_RIGHT_FOOT]].map(|side| {
                side.iter().any(|&j| {
                    joints[f][j].y - skel.rest_positions[j].y < FOOT_HEIGHT_M
                        && speed(f, j) < FOOT_SPEED_MPS
                })
            })
        })
        .collect()
}

/// A signed world axis taken as "up".
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct UpAxis {
    axis: usize,
    positive: bool,
}

impl UpAxis {
    /// The signed axis that most of `dirs` lie closest to (ties: x before y before z, + before −).
    fn vote(dirs: impl Iterator<Item = DVec3>) -> Option<Self> {
        let mut counts = [0usize; 6];
        for d in dirs {
            if !d.is_finite() || d.length_squared() < 1e-12 {
                continue;
            }
            let a = d.abs();
            let k = if a.x >= a.y && a.x >= a.z {
                0
            } else if a.y >= a.z {
                1
            } else {
                2
            };
            counts[2 * k + usize::from(d[k] < 0.0)] += 1;
        }
        let (best, &n) =
            counts.iter().enumerate().max_by_key(|&(i, &n)| (n, std::cmp::Reverse(i)))?;
        (n > 0).then_some(UpAxis { axis: best / 2, positive: best % 2 == 0 })
    }

    /// A quarter or half turn about a horizontal world axis taking this axis to +y.
    fn to_y_up(self) -> DMat3 {
        match (self.axis, self.positive) {
            (0, true) => DMat3::from_rotation_z(FRAC_PI_2),
            (0, false) => DMat3::from_rotation_z(-FRAC_PI_2),
            (1, true) => DMat3::IDENTITY,
            (1, false) => DMat3::from_rotation_x(PI),
            (_, true) => DMat3::from_rotation_x(-FRAC_PI_2),
            (_, false) => DMat3::from_rotation_x(FRAC_PI_2),
        }
    }

    fn name(self) -> String {
        format!("{}{}", if self.positive { '+' } else { '-' }, ['x', 'y', 'z'][self.axis])
    }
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
    let n: String =
        name.chars().filter(|c| c.is_ascii_alphanumeric()).collect::<String>().to_ascii_lowercase();
    if n.contains("refrigerator") || n.contains("fridge") || n.contains("freezer") {
        Some(ObjectCategory::Refrigerator)
    } else if n.contains("microwave") {
        Some(ObjectCategory::Microwave)
    } else if n.contains("washingmachine") || n.starts_with("washer") {
        Some(ObjectCategory::WashingMachine)
    } else if n.contains("drawer") {
        Some(ObjectCategory::Drawer)
    } else if n.contains("closet") || n.contains("wardrobe") {
        Some(ObjectCategory::Closet)
    } else {
        None
    }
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
             refrigerator (fridge, freezer), microwave, drawer, washing machine (washer), closet (wardrobe), or a \
             GIRAF-convention objects/{}.glb under the dataset root",
            ch.object, ch.key, ch.range, ch.object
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

// ---------------------------------------------------------------------------------------------
// Pickles and arrays
// ---------------------------------------------------------------------------------------------

/// A dense array in C order.
#[derive(Clone, Debug, PartialEq)]
struct Array {
    shape: Vec<usize>,
    data: Vec<f64>,
}

fn shape_str(shape: &[usize]) -> String {
    match shape {
        [d] => format!("({d},)"),
        _ => format!("({})", shape.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(", ")),
    }
}

fn load_pickle(path: &Path) -> Result<Value> {
    let bytes = read_file(path)?;
    if bytes.starts_with(b"PK\x03\x04") {
        return Err(err(
            path,
            "is a zip archive (a torch.save file?), not a plain pickle; re-save it with pickle.dump of numpy arrays or lists",
        ));
    }
    serde_pickle::value_from_slice(
        &bytes,
        DeOptions::new().replace_unresolved_globals().keep_restore_state(),
    )
    .map_err(|e| err(path, format!("cannot be decoded as a pickle: {e}")))
}

/// Checks `a` is (F, *inner) — any shape whose first axis is frames and whose other axes
/// multiply to the same count, so (F, 63) and (F, 21, 3) both pass — finite, with F matching
/// `expect` (count, where it comes from). Returns F.
fn frames_of(
    a: &Array,
    path: &Path,
    what: &str,
    expect: Option<&(usize, String)>,
    inner: &[usize],
) -> Result<usize> {
    let want: usize = inner.iter().product();
    let expected =
        format!("(F, {})", inner.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(", "));
    if a.shape.is_empty() || a.shape[1..].iter().product::<usize>() != want {
        return Err(err(
            path,
            format!("{what} has shape {} but {expected} was expected", shape_str(&a.shape)),
        ));
    }
    let f = a.shape[0];
    if let Some((n, from)) = expect {
        if f != *n {
            return Err(err(path, format!("{what} has {f} frames but {from} has {n}")));
        }
    }
    check_finite(a, path, what, want)?;
    Ok(f)
}

fn check_finite(a: &Array, path: &Path, what: &str, per_frame: usize) -> Result<()> {
    if let Some(i) = a.data.iter().position(|x| !x.is_finite()) {
        let kind = if a.data[i].is_nan() { "NaN" } else { "Inf" };
        let per = per_frame.max(1);
        return Err(err(
            path,
            format!("{what} has a {kind} at frame {} (value {} of that frame)", i / per, i % per),
        ));
    }
    Ok(())
}

fn kind_of(v: &Value) -> &'static str {
    match v {
        Value::None => "None (an unsupported Python object decodes to None)",
        Value::Bool(_) => "a bool",
        Value::I64(_) | Value::Int(_) => "an int",
        Value::F64(_) => "a float",
        Value::Bytes(_) => "bytes",
        Value::String(_) => "a string",
        Value::List(_) => "a list",
        Value::Tuple(_) => "a tuple (of an unsupported object)",
        Value::Set(_) | Value::FrozenSet(_) => "a set",
        Value::Dict(_) => "a dict",
    }
}

fn key_str(k: &HashableValue) -> Option<String> {
    match k {
        HashableValue::String(s) => Some(s.clone()),
        HashableValue::Bytes(b) => Some(String::from_utf8_lossy(b).into_owned()),
        HashableValue::I64(i) => Some(i.to_string()),
        _ => None,
    }
}

fn frame_key(k: &HashableValue) -> Option<usize> {
    match k {
        HashableValue::I64(i) => usize::try_from(*i).ok(),
        HashableValue::String(s) => s.trim().parse().ok(),
        _ => None,
    }
}

fn is_frame_keyed(d: &BTreeMap<HashableValue, Value>) -> bool {
    !d.is_empty() && d.keys().all(|k| frame_key(k).is_some())
}

fn get<'a>(d: &'a BTreeMap<HashableValue, Value>, key: &str) -> Option<&'a Value> {
    d.get(&HashableValue::String(key.to_string()))
        .or_else(|| d.get(&HashableValue::Bytes(key.as_bytes().to_vec())))
}

fn dict_keys(d: &BTreeMap<HashableValue, Value>) -> String {
    let keys: Vec<String> = d.keys().filter_map(key_str).collect();
    list_keys(keys.iter())
}

fn number(v: &Value) -> Option<f64> {
    match v {
        Value::F64(x) => Some(*x),
        Value::I64(i) => Some(*i as f64),
        Value::Bool(b) => Some(f64::from(u8::from(*b))),
        Value::Int(i) => i.to_string().parse().ok(),
        _ => None,
    }
}

/// Any array-like pickle value → dense array. Errors describe what was found.
fn to_array(v: &Value) -> std::result::Result<Array, String> {
    if let Some(x) = number(v) {
        return Ok(Array { shape: vec![], data: vec![x] });
    }
    match v {
        Value::Tuple(items) => match special_array(items)? {
            Some(a) => Ok(a),
            None => nested(items),
        },
        Value::List(items) => nested(items),
        other => Err(format!("{} where an array was expected", kind_of(other))),
    }
}

fn nested(items: &[Value]) -> std::result::Result<Array, String> {
    let flat: Option<Vec<f64>> = items.iter().map(number).collect();
    if let Some(data) = flat {
        return Ok(Array { shape: vec![items.len()], data });
    }
    let mut inner: Option<Vec<usize>> = None;
    let mut data = Vec::new();
    for (i, it) in items.iter().enumerate() {
        let a = to_array(it).map_err(|e| format!("item {i}: {e}"))?;
        match &inner {
            None => inner = Some(a.shape),
            Some(s) if *s != a.shape => {
                return Err(format!(
                    "ragged nesting: item {i} has shape {} but item 0 has {}",
                    shape_str(&a.shape),
                    shape_str(s)
                ))
            }
            _ => {}
        }
        data.extend(a.data);
    }
    let mut shape = vec![items.len()];
    shape.extend(inner.unwrap_or_default());
    Ok(Array { shape, data })
}

fn shape_of(v: &Value) -> Option<Vec<usize>> {
    match v {
        Value::Tuple(items) | Value::List(items) => items
            .iter()
            .map(|x| match x {
                Value::I64(i) => usize::try_from(*i).ok(),
                _ => None,
            })
            .collect(),
        _ => None,
    }
}

fn strides_of(v: &Value) -> Option<Vec<i64>> {
    match v {
        Value::Tuple(items) | Value::List(items) => items
            .iter()
            .map(|x| match x {
                Value::I64(i) => Some(*i),
                _ => None,
            })
            .collect(),
        _ => None,
    }
}

/// The numpy and torch structures serde-pickle leaves behind (with `keep_restore_state`):
/// - ndarray `__setstate__` state `(version, shape, dtype, is_fortran, raw)` (protocols 2–4);
/// - `_frombuffer(buffer, dtype, shape, order)` arguments (protocol 5);
/// - `_rebuild_tensor_v2(storage, offset, size, stride, …)` arguments, storage `(legacy bytes,)`;
/// - numpy scalar `(dtype, raw)`.
fn special_array(items: &[Value]) -> std::result::Result<Option<Array>, String> {
    match items {
        [Value::I64(_), shape @ Value::Tuple(_), dtype, Value::Bool(fortran), raw @ (Value::Bytes(_) | Value::List(_))]
        | [shape @ Value::Tuple(_), dtype, Value::Bool(fortran), raw @ (Value::Bytes(_) | Value::List(_))] =>
        {
            let shape =
                shape_of(shape).ok_or("a numpy array whose shape is not a tuple of ints")?;
            numpy_array(shape, &parse_dtype(dtype), *fortran, raw).map(Some)
        }
        [raw @ Value::Bytes(_), dtype, shape @ Value::Tuple(_), Value::String(order)] => {
            let shape =
                shape_of(shape).ok_or("a numpy buffer whose shape is not a tuple of ints")?;
            numpy_array(shape, &parse_dtype(dtype), order == "F", raw).map(Some)
        }
        [Value::Tuple(storage), Value::I64(offset), size @ Value::Tuple(_), stride @ Value::Tuple(_), Value::Bool(_), ..] =>
        {
            let [Value::Bytes(bytes)] = storage.as_slice() else {
                return Err("a torch tensor whose storage is not embedded bytes (persistent storage is not supported)".into());
            };
            let shape = shape_of(size).ok_or("a torch tensor whose size is not a tuple of ints")?;
            let strides =
                strides_of(stride).ok_or("a torch tensor whose stride is not a tuple of ints")?;
            let offset = usize::try_from(*offset)
                .map_err(|_| "a torch tensor with a negative storage offset")?;
            let storage = torch_storage(bytes)?;
            gather(&storage, offset, &shape, &strides).map(|data| Some(Array { shape, data }))
        }
        [dtype @ (Value::Tuple(_) | Value::None), Value::Bytes(raw)] => {
            let data = decode_raw(raw, 1, &parse_dtype(dtype))?;
            Ok(Some(Array { shape: vec![], data }))
        }
        _ => Ok(None),
    }
}

#[derive(Clone, Copy, Debug, Default)]
struct Dtype {
    kind: Option<char>,
    size: Option<usize>,
    big_endian: bool,
}

/// A dtype as serde-pickle leaves it: the `dtype('f8', False, True)` arguments (seen when the
/// dtype is memoised), its `BUILD` state `(3, '<', …)` (first sighting: byte order only), or
/// nothing.
fn parse_dtype(v: &Value) -> Dtype {
    fn from_str(s: &str) -> Dtype {
        let s = s.trim();
        let (big_endian, rest) = match s.chars().next() {
            Some('>') => (true, &s[1..]),
            Some('<' | '|' | '=') => (false, &s[1..]),
            _ => (false, s),
        };
        Dtype {
            kind: rest.chars().next(),
            size: rest.get(1..).and_then(|d| d.parse().ok()),
            big_endian,
        }
    }
    match v {
        Value::String(s) => from_str(s),
        Value::Tuple(items) | Value::List(items) => match items.as_slice() {
            [Value::String(s), ..] => from_str(s),
            [Value::Bytes(b), ..] => from_str(&String::from_utf8_lossy(b)),
            [Value::I64(_), Value::String(order), ..] => {
                Dtype { big_endian: order == ">", ..Dtype::default() }
            }
            _ => Dtype::default(),
        },
        _ => Dtype::default(),
    }
}

fn numpy_array(
    shape: Vec<usize>,
    dtype: &Dtype,
    fortran: bool,
    raw: &Value,
) -> std::result::Result<Array, String> {
    let count: usize = shape.iter().product();
    let data = match raw {
        Value::Bytes(b) => decode_raw(b, count, dtype)?,
        Value::List(items) => {
            let d: Option<Vec<f64>> = items.iter().map(number).collect();
            let d = d.ok_or("a numpy object array holding non-numbers")?;
            if d.len() != count {
                return Err(format!(
                    "a numpy object array of {} items for shape {}",
                    d.len(),
                    shape_str(&shape)
                ));
            }
            d
        }
        other => return Err(format!("a numpy array whose data is {}", kind_of(other))),
    };
    let data = if fortran && shape.len() > 1 {
        let mut strides = Vec::with_capacity(shape.len());
        let mut s = 1i64;
        for &d in &shape {
            strides.push(s);
            s *= d as i64;
        }
        gather(&data, 0, &shape, &strides)?
    } else {
        data
    };
    Ok(Array { shape, data })
}

/// Elements of a strided view, in C order.
fn gather(
    data: &[f64],
    offset: usize,
    shape: &[usize],
    strides: &[i64],
) -> std::result::Result<Vec<f64>, String> {
    if shape.len() != strides.len() {
        return Err(format!("{} sizes but {} strides", shape.len(), strides.len()));
    }
    let count: usize = shape.iter().product();
    let mut out = Vec::with_capacity(count);
    let mut idx = vec![0usize; shape.len()];
    for _ in 0..count {
        let at = offset as i64 + idx.iter().zip(strides).map(|(&i, &s)| i as i64 * s).sum::<i64>();
        let v = usize::try_from(at).ok().and_then(|a| data.get(a)).ok_or_else(|| {
            format!("a strided view reaching element {at} of a storage of {} elements", data.len())
        })?;
        out.push(*v);
        for k in (0..shape.len()).rev() {
            idx[k] += 1;
            if idx[k] < shape[k] {
                break;
            }
            idx[k] = 0;
        }
    }
    Ok(out)
}

/// Raw array bytes → values. An unknown element size is bytes / count; an unknown kind is
/// float, unless every value reads as a small integer (module docs).
fn decode_raw(raw: &[u8], count: usize, dt: &Dtype) -> std::result::Result<Vec<f64>, String> {
    if count == 0 {
        return Ok(Vec::new());
    }
    let size = match dt.size {
        Some(s) => s,
        None if raw.len().is_multiple_of(count) => raw.len() / count,
        None => return Err(format!("{} bytes of array data for {count} elements", raw.len())),
    };
    if !matches!(size, 1 | 2 | 4 | 8) || raw.len() != size * count {
        return Err(format!(
            "{} bytes of array data for {count} elements of {size} bytes",
            raw.len()
        ));
    }
    let words: Vec<u64> = raw
        .chunks_exact(size)
        .map(|w| {
            let mut a = [0u8; 8];
            for (i, slot) in a.iter_mut().take(size).enumerate() {
                *slot = if dt.big_endian { w[size - 1 - i] } else { w[i] };
            }
            u64::from_le_bytes(a)
        })
        .collect();
    let bits = 8 * size as u32;
    let signed = |u: u64| ((u << (64 - bits)) as i64) >> (64 - bits);
    let kind = dt.kind.unwrap_or_else(|| {
        let small = |u: u64| signed(u).unsigned_abs() < 1u64 << (bits / 2);
        if size == 1 {
            'u'
        } else if words.iter().any(|&u| u != 0) && words.iter().all(|&u| small(u)) {
            'i'
        } else {
            'f'
        }
    });
    let value = |u: u64| -> Option<f64> {
        Some(match (kind, size) {
            ('f', 8) => f64::from_bits(u),
            ('f', 4) => f64::from(f32::from_bits(u as u32)),
            ('f', 2) => half_to_f64(u as u16),
            ('B', 2) => f64::from(f32::from_bits((u as u32) << 16)),
            ('i', _) => signed(u) as f64,
            ('u' | 'b', _) => u as f64,
            _ => return None,
        })
    };
    words
        .iter()
        .map(|&u| value(u))
        .collect::<Option<Vec<f64>>>()
        .ok_or_else(|| format!("an array of dtype kind {kind:?} with {size}-byte elements (only numbers are supported)"))
}

fn half_to_f64(h: u16) -> f64 {
    let sign = if h & 0x8000 != 0 { -1.0 } else { 1.0 };
    let exp = i32::from((h >> 10) & 0x1f);
    let frac = f64::from(h & 0x3ff);
    sign * match exp {
        0 => frac * 2f64.powi(-24),
        31 if frac == 0.0 => f64::INFINITY,
        31 => f64::NAN,
        e => (1.0 + frac / 1024.0) * 2f64.powi(e - 15),
    }
}

/// torch storage classes and their element kinds and sizes.
const TORCH_STORAGES: [(&str, char, usize); 10] = [
    ("DoubleStorage", 'f', 8),
    ("FloatStorage", 'f', 4),
    ("HalfStorage", 'f', 2),
    ("BFloat16Storage", 'B', 2),
    ("LongStorage", 'i', 8),
    ("IntStorage", 'i', 4),
    ("ShortStorage", 'i', 2),
    ("CharStorage", 'i', 1),
    ("ByteStorage", 'u', 1),
    ("BoolStorage", 'b', 1),
];

/// Values of a storage serialised by legacy `torch.save` (what `pickle.dump` of a tensor embeds):
/// a few small pickles naming the storage class, then the element count (i64) and the raw
/// little-endian elements.
fn torch_storage(b: &[u8]) -> std::result::Result<Vec<f64>, String> {
    let contains = |needle: &[u8]| b.windows(needle.len()).any(|w| w == needle);
    let &(_, kind, size) = TORCH_STORAGES
        .iter()
        .find(|(name, _, _)| contains(name.as_bytes()))
        .ok_or("a torch tensor whose storage type is not one of the numeric torch storages")?;
    let start = (1..b.len().saturating_sub(7))
        .find(|&p| {
            let mut n = [0u8; 8];
            n.copy_from_slice(&b[p..p + 8]);
            let n = u64::from_le_bytes(n);
            b[p - 1] == b'.' && n.checked_mul(size as u64) == Some((b.len() - p - 8) as u64)
        })
        .ok_or("a torch tensor whose storage bytes do not end in a data block (not the legacy torch.save layout)")?;
    let raw = &b[start + 8..];
    decode_raw(
        raw,
        raw.len() / size,
        &Dtype { kind: Some(kind), size: Some(size), big_endian: false },
    )
}

#[cfg(test)]
mod tests {
    use std::collections::HashMap;
    use std::sync::atomic::{AtomicUsize, Ordering};

    use serde_pickle::SerOptions;

    use super::*;
    use crate::rng::SplitMix64;
    use crate::skeleton::joints::{joint_index, JOINT_NAMES};

    const F: usize = 8;

    fn skeleton() -> Skeleton {
        let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/body.glb");
        let bytes = read_file(&path).expect("assets/body.glb is committed");
        crate::body::Body::from_glb(&bytes, "assets/body.glb").unwrap().skeleton
    }

    /// A fresh, empty temp folder; removed by `Drop`.
    struct TempDir(PathBuf);
    impl TempDir {
        fn new(name: &str) -> Self {
            static N: AtomicUsize = AtomicUsize::new(0);
            let p = std::env::temp_dir().join(format!(
                "giraf-parahome-{}-{name}-{}",
                std::process::id(),
                N.fetch_add(1, Ordering::Relaxed)
            ));
            let _ = std::fs::remove_dir_all(&p);
            std::fs::create_dir_all(&p).unwrap();
            TempDir(p)
        }
    }
    impl Drop for TempDir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    // ---- pickle writers -----------------------------------------------------------------

    fn fv(x: f64) -> Value {
        Value::F64(x)
    }
    fn list(items: impl IntoIterator<Item = Value>) -> Value {
        Value::List(items.into_iter().collect())
    }
    fn dict(entries: impl IntoIterator<Item = (String, Value)>) -> Value {
        Value::Dict(entries.into_iter().map(|(k, v)| (HashableValue::String(k), v)).collect())
    }
    fn mat_value(m: DMat4) -> Value {
        let t = m.transpose().to_cols_array(); // rows of m
        list((0..4).map(|r| list((0..4).map(|c| fv(t[r * 4 + c])))))
    }
    fn write_plain(path: &Path, v: &Value) {
        crate::error::write_file(path, &serde_pickle::value_to_vec(v, SerOptions::new()).unwrap())
            .unwrap();
    }

    /// Hand-assembled pickles as CPython writes numpy arrays: protocol 2 (`GLOBAL`, `BINPUT`,
    /// raw data as `_codecs.encode(latin-1 text)`) or protocol 4 (`STACK_GLOBAL`, `MEMOIZE`,
    /// `BINBYTES`); memoised globals, strings and dtypes are referenced with `BINGET`.
    struct Pk {
        out: Vec<u8>,
        memo: HashMap<String, u32>,
        next: u32,
        proto4: bool,
    }

    impl Pk {
        fn new(proto4: bool) -> Self {
            let mut out = vec![0x80, if proto4 { 4 } else { 2 }];
            if proto4 {
                out.push(0x95); // FRAME (length ignored by readers)
                out.extend(0u64.to_le_bytes());
            }
            Pk { out, memo: HashMap::new(), next: 0, proto4 }
        }
        fn finish(mut self) -> Vec<u8> {
            self.out.push(b'.');
            self.out
        }
        fn put(&mut self) -> u32 {
            let id = self.next;
            self.next += 1;
            if self.proto4 {
                self.out.push(0x94);
            } else if id < 256 {
                self.out.extend([b'q', id as u8]);
            } else {
                self.out.push(b'r');
                self.out.extend(id.to_le_bytes());
            }
            id
        }
        fn recall(&mut self, key: &str) -> bool {
            match self.memo.get(key).copied() {
                Some(id) if id < 256 => self.out.extend([b'h', id as u8]),
                Some(id) => {
                    self.out.push(b'j');
                    self.out.extend(id.to_le_bytes());
                }
                None => return false,
            }
            true
        }
        fn remember(&mut self, key: &str) {
            let id = self.put();
            self.memo.insert(key.into(), id);
        }
        fn raw_str(&mut self, s: &str) {
            if self.proto4 && s.len() < 256 {
                self.out.extend([0x8c, s.len() as u8]);
            } else {
                self.out.push(b'X');
                self.out.extend((s.len() as u32).to_le_bytes());
            }
            self.out.extend(s.as_bytes());
        }
        fn str(&mut self, s: &str) {
            let key = format!("s:{s}");
            if !self.recall(&key) {
                self.raw_str(s);
                self.remember(&key);
            }
        }
        fn global(&mut self, module: &str, name: &str) {
            let key = format!("g:{module}.{name}");
            if self.recall(&key) {
                return;
            }
            if self.proto4 {
                self.str(module);
                self.str(name);
                self.out.push(0x93);
            } else {
                self.out.push(b'c');
                self.out.extend(format!("{module}\n{name}\n").as_bytes());
            }
            self.remember(&key);
        }
        fn int(&mut self, i: i64) {
            match i {
                0..=255 => self.out.extend([b'K', i as u8]),
                256..=65535 => {
                    self.out.push(b'M');
                    self.out.extend((i as u16).to_le_bytes());
                }
                _ => {
                    self.out.push(b'J');
                    self.out.extend((i as i32).to_le_bytes());
                }
            }
        }
        fn ints_tuple(&mut self, v: &[i64]) {
            match v.len() {
                0 => self.out.push(b')'),
                1..=3 => {
                    for &i in v {
                        self.int(i);
                    }
                    self.out.push(0x84 + v.len() as u8);
                }
                _ => {
                    self.out.push(b'(');
                    for &i in v {
                        self.int(i);
                    }
                    self.out.push(b't');
                }
            }
            self.put();
        }
        fn bytes(&mut self, raw: &[u8]) {
            if self.proto4 {
                if raw.len() < 256 {
                    self.out.extend([b'C', raw.len() as u8]);
                } else {
                    self.out.push(b'B');
                    self.out.extend((raw.len() as u32).to_le_bytes());
                }
                self.out.extend(raw);
            } else {
                self.global("_codecs", "encode");
                let latin1: String = raw.iter().map(|&b| char::from(b)).collect();
                self.raw_str(&latin1);
                self.put();
                self.str("latin1");
                self.out.push(0x86);
                self.put();
                self.out.push(b'R');
            }
            self.put();
        }
        fn ndarray(&mut self, shape: &[usize], dtype: &str, raw: &[u8]) {
            self.global("numpy.core.multiarray", "_reconstruct");
            self.global("numpy", "ndarray");
            self.ints_tuple(&[0]);
            if !self.recall("b:b") {
                self.bytes(b"b");
                self.memo.insert("b:b".into(), self.next - 1);
            }
            self.out.push(0x87);
            self.put();
            self.out.push(b'R');
            self.put();
            self.out.push(b'(');
            self.int(1);
            self.ints_tuple(&shape.iter().map(|&d| d as i64).collect::<Vec<_>>());
            let key = format!("d:{dtype}");
            if !self.recall(&key) {
                self.global("numpy", "dtype");
                self.str(dtype);
                self.out.extend([0x89, 0x88, 0x87]); // False, True, TUPLE3
                self.put();
                self.out.push(b'R');
                self.remember(&key);
                self.out.push(b'(');
                self.int(3);
                self.str("<");
                self.out.extend(b"NNN");
                for _ in 0..2 {
                    self.out.push(b'J');
                    self.out.extend((-1i32).to_le_bytes());
                }
                self.int(0);
                self.out.push(b't');
                self.put();
                self.out.push(b'b');
            }
            self.out.push(0x89); // not Fortran order
            self.bytes(raw);
            self.out.push(b't');
            self.put();
            self.out.push(b'b');
        }
        fn f64_array(&mut self, shape: &[usize], data: &[f64]) {
            let raw: Vec<u8> = data.iter().flat_map(|x| x.to_le_bytes()).collect();
            self.ndarray(shape, "f8", &raw);
        }
        fn f32_array(&mut self, shape: &[usize], data: &[f32]) {
            let raw: Vec<u8> = data.iter().flat_map(|x| x.to_le_bytes()).collect();
            self.ndarray(shape, "f4", &raw);
        }
        fn dict_of_f32(mut self, entries: &[(&str, Vec<usize>, Vec<f32>)]) -> Vec<u8> {
            self.out.push(b'}');
            self.put();
            self.out.push(b'(');
            for (k, shape, data) in entries {
                self.str(k);
                self.f32_array(shape, data);
            }
            self.out.push(b'u');
            self.finish()
        }
    }

    // ---- the fixture ----------------------------------------------------------------------

    /// How the fixture's data world relates to ours (y-up) and how its object frames are laid out.
    #[derive(Clone, Copy)]
    struct Frame {
        /// data ← ours.
        d: DMat3,
        /// The object's local up and front axes in its own frame.
        local_up: DVec3,
        local_front: DVec3,
    }

    const Z_UP: Frame = Frame {
        d: DMat3::from_cols(DVec3::X, DVec3::Z, DVec3::NEG_Y), // Rx(+90°): y → z
        local_up: DVec3::Z,
        local_front: DVec3::NEG_Y,
    };
    const Y_UP: Frame = Frame { d: DMat3::IDENTITY, local_up: DVec3::Y, local_front: DVec3::X };

    struct Fixture {
        frame: Frame,
        object: String,
        states: Vec<f64>,
        /// object_transformations.pkl per key ("<obj>_<part>" → (F, 4, 4) numpy) instead of per
        /// frame (plain lists).
        transforms_per_key: bool,
    }

    /// What the fixture encodes, in our y-up frame.
    struct Truth {
        dir: PathBuf,
        /// Axis-angles per frame in GIRAF order, as written (f32-rounded); the root's is in the
        /// data world.
        aa: Vec<[DVec3; NUM_JOINTS]>,
        pelvis: Vec<DVec3>,
        yaw: f64,
        base_xz: [f64; 2],
    }

    impl Fixture {
        fn new(frame: Frame) -> Self {
            Fixture {
                frame,
                object: "refrigerator".into(),
                states: (0..F).map(|f| f as f64 / (F - 1) as f64).collect(), // 0 → 1 rad
                transforms_per_key: false,
            }
        }

        /// Writes `<root>/seq/<name>/…`, `<root>/smplx_seq/<name>/…`, `<root>/joint_info.pkl`.
        fn write(&self, root: &Path, name: &str) -> Truth {
            let d = self.frame.d;
            let seq = root.join("seq").join(name);
            let fit = root.join("smplx_seq").join(name);
            std::fs::create_dir_all(&seq).unwrap();
            std::fs::create_dir_all(&fit).unwrap();

            // Body: fixed random pose per joint with a slow drift; root turning slowly about up.
            let mut rng = SplitMix64::new(7);
            let base: Vec<DVec3> = (0..NUM_JOINTS)
                .map(|_| {
                    let axis =
                        DVec3::new(rng.normal() as f64, rng.normal() as f64, rng.normal() as f64)
                            .normalize();
                    axis * rng.uniform(0.05, 0.4) as f64
                })
                .collect();
            let round = |v: DVec3| v.as_vec3().as_dvec3();
            let aa: Vec<[DVec3; NUM_JOINTS]> = (0..F)
                .map(|f| {
                    let mut a = [DVec3::ZERO; NUM_JOINTS];
                    for j in 1..NUM_JOINTS {
                        a[j] = round(base[j] * (1.0 + 0.002 * f as f64));
                    }
                    let g0 = d * DMat3::from_rotation_y(0.3 + 0.002 * f as f64);
                    let (axis, angle) = DQuat::from_mat3(&g0).to_axis_angle();
                    a[0] = round(axis * angle);
                    a
                })
                .collect();
            let pelvis: Vec<DVec3> =
                (0..F).map(|f| DVec3::new(0.1, 0.93, 0.3 + 0.004 * f as f64)).collect();

            // The fridge 1.2 m ahead, its front turned 0.35 rad off facing the person.
            let psi = PI - 0.35;
            let front = DVec3::new(psi.sin(), 0.0, psi.cos());
            let mean = pelvis.iter().sum::<DVec3>() / F as f64;
            let origin = DVec3::new(mean.x, 0.0, mean.z) - front * 1.2;
            let (lu, lf) = (self.frame.local_up, self.frame.local_front);
            let world = DMat3::from_cols(d * front, d * DVec3::Y, d * front.cross(DVec3::Y));
            let local = DMat3::from_cols(lf, lu, lf.cross(lu));
            let r_base = world * local.transpose();
            let base_m = DMat4::from_mat3_translation(r_base, d * origin);
            let door = |s: f64| {
                DMat4::from_mat3_translation(
                    r_base * DMat3::from_axis_angle(lu, s),
                    d * (origin + DVec3::Y * 1.0),
                )
            };
            let mw_base = DMat4::from_translation(d * DVec3::new(-1.5, 0.9, 1.0));
            let cup =
                |f: usize| DMat4::from_translation(d * DVec3::new(0.5, 0.8, 0.2 + 0.01 * f as f64));
            let mw_states: Vec<f64> = (0..F).map(|f| if f % 2 == 0 { 0.0 } else { 0.05 }).collect();

            // SMPL-X fit: a dict of float32 numpy arrays, protocol 2.
            let flat = |r: std::ops::Range<usize>| -> Vec<f32> {
                aa.iter()
                    .flat_map(|a| a[r.clone()].iter().flat_map(|v| v.as_vec3().to_array()))
                    .collect()
            };
            let transl: Vec<f32> = pelvis
                .iter()
                .flat_map(|p| (d * *p - SMPLX_NEUTRAL_PELVIS).as_vec3().to_array())
                .collect();
            let pose = Pk::new(false).dict_of_f32(&[
                ("body_pose", vec![F, 63], flat(1..22)),
                ("global_orient", vec![F, 3], flat(0..1)),
                ("hand_pose", vec![F, 30, 3], flat(22..NUM_JOINTS)),
                ("transl", vec![F, 3], transl),
            ]);
            crate::error::write_file(fit.join("smplx_pose.pkl"), &pose).unwrap();
            write_plain(
                &fit.join("smplx_params.pkl"),
                &dict([
                    ("beta".into(), list((0..10).map(|_| fv(0.0)))),
                    ("gender".into(), Value::String("male".into())),
                ]),
            );

            // Joint positions: a float64 numpy array, protocol 4. Pelvis, head above it, the right
            // wrist reaching toward the fridge, the left one back; the rest at the pelvis.
            let mut jp = Vec::with_capacity(F * JP_JOINTS * 3);
            for &p in &pelvis {
                for j in 0..JP_JOINTS {
                    let q = match j {
                        JP_HEAD => p + DVec3::Y * 0.55,
                        JP_RIGHT_WRIST => p + (origin - p).normalize() * 0.6,
                        JP_LEFT_WRIST => p + DVec3::new(0.3, -0.2, -0.3),
                        _ => p,
                    };
                    jp.extend((d * q).to_array());
                }
            }
            let mut pk = Pk::new(true);
            pk.f64_array(&[F, JP_JOINTS, 3], &jp);
            crate::error::write_file(seq.join("joint_positions.pkl"), &pk.finish()).unwrap();

            // Object transforms.
            let obj = &self.object;
            let keyed: Vec<(String, Vec<DMat4>)> = vec![
                (format!("{obj}_base"), vec![base_m; F]),
                (format!("{obj}_part1"), self.states.iter().map(|&s| door(s)).collect()),
                ("microwave_base".into(), vec![mw_base; F]),
                ("microwave_part1".into(), vec![mw_base; F]),
                ("cup_base".into(), (0..F).map(cup).collect()),
            ];
            let ot = seq.join("object_transformations.pkl");
            if self.transforms_per_key {
                let mut pk = Pk::new(true);
                pk.out.push(b'}');
                pk.put();
                pk.out.push(b'(');
                for (k, ms) in &keyed {
                    pk.str(k);
                    let data: Vec<f64> =
                        ms.iter().flat_map(|m| m.transpose().to_cols_array()).collect();
                    pk.f64_array(&[F, 4, 4], &data);
                }
                pk.out.push(b'u');
                crate::error::write_file(&ot, &pk.finish()).unwrap();
            } else {
                let frames =
                    (0..F).map(|f| dict(keyed.iter().map(|(k, ms)| (k.clone(), mat_value(ms[f])))));
                write_plain(&ot, &list(frames));
            }

            // Joint states: object → (F, 1) nested lists.
            let col = |v: &[f64]| list(v.iter().map(|&x| list([fv(x)])));
            write_plain(
                &seq.join("joint_states.pkl"),
                &dict([
                    (obj.clone(), col(&self.states)),
                    ("microwave".into(), col(&mw_states)),
                    ("cabinet".into(), col(&[0.0; F])),
                ]),
            );
            crate::error::write_file(
                seq.join("object_in_scene.json"),
                format!(r#"{{"{obj}": true, "microwave": true, "cup": true, "cabinet": true}}"#)
                    .as_bytes(),
            )
            .unwrap();
            crate::error::write_file(
                seq.join("text_annotation.json"),
                br#"{"0 4": "Open refrigerator", "5 7": "Take out ingredients from refrigerator"}"#,
            )
            .unwrap();
            let info = |axis: [f64; 3]| {
                dict([(
                    "part1".into(),
                    dict([
                        ("axis".into(), list(axis.map(fv))),
                        ("pivot".into(), list([0.3, 0.3, 0.0].map(fv))),
                        ("type".into(), Value::String("revolute".into())),
                    ]),
                )])
            };
            write_plain(
                &root.join("joint_info.pkl"),
                &dict([
                    ("refrigerator".into(), info([0.0, 0.0, 1.0])),
                    ("microwave".into(), info([0.0, 0.0, 1.0])),
                ]),
            );

            Truth {
                dir: seq,
                aa,
                pelvis,
                yaw: front.x.atan2(front.z),
                base_xz: [origin.x, origin.z],
            }
        }
    }

    /// World rotations of the SMPL-X fit in our frame (C · G_smplx, C = D⁻¹).
    fn smplx_world(aa: &[DVec3; NUM_JOINTS], d: DMat3) -> Vec<DMat3> {
        let mut g = vec![DMat3::IDENTITY; NUM_JOINTS];
        for j in 0..NUM_JOINTS {
            let r = axis_angle(aa[j]);
            g[j] = match PARENTS[j] {
                p if p < 0 => r,
                p => g[p as usize] * r,
            };
        }
        g.into_iter().map(|m| d.transpose() * m).collect()
    }

    fn j(name: &str) -> usize {
        joint_index(name).unwrap()
    }

    fn check_round_trip(frame: Frame, transforms_per_key: bool) {
        let tmp = TempDir::new("roundtrip");
        let mut fx = Fixture::new(frame);
        fx.transforms_per_key = transforms_per_key;
        let truth = fx.write(&tmp.0, "s1");
        let skel = skeleton();
        let seq = load_sequence(&truth.dir, &skel).unwrap();

        assert_eq!(seq.id, "parahome-s1");
        assert_eq!(seq.num_frames(), F);
        assert_eq!(seq.fps, 30.0);
        assert_eq!(seq.provenance.generator, "parahome");
        assert!(
            seq.provenance.detail.starts_with(&truth.dir.display().to_string()),
            "{}",
            seq.provenance.detail
        );

        // Pelvis path: xz as captured, y shifted by one constant, the lowest foot at rest height.
        let dy = seq.poses[0].root_translation.y as f64 - truth.pelvis[0].y;
        for (p, t) in seq.poses.iter().zip(&truth.pelvis) {
            let p = p.root_translation.as_dvec3();
            assert!((p.x - t.x).abs() < 1e-4 && (p.z - t.z).abs() < 1e-4, "{p} vs {t}");
            assert!((p.y - t.y - dy).abs() < 1e-4, "{p} vs {t} (+{dy})");
        }
        let lowest = seq
            .poses
            .iter()
            .flat_map(|p| {
                let pos = forward_kinematics(&skel, p).positions();
                [J_LEFT_ANKLE, J_RIGHT_ANKLE, J_LEFT_FOOT, J_RIGHT_FOOT]
                    .map(|k| pos[k].y - skel.rest_positions[k].y)
            })
            .fold(f32::INFINITY, f32::min);
        assert!(lowest.abs() < 1e-4, "lowest foot {lowest}");

        // Retargeting keeps world bone directions: arms along ±x in the T-pose, legs and spine as
        // ours, fingers rigid with the hand.
        let rest = |a: usize, b: usize| {
            (skel.rest_positions[b] - skel.rest_positions[a]).as_dvec3().normalize()
        };
        let left_hand =
            DQuat::from_rotation_arc(DVec3::X, rest(j("left_wrist"), j("left_middle1")));
        let right_hand =
            DQuat::from_rotation_arc(-DVec3::X, rest(j("right_wrist"), j("right_middle1")));
        let bones: Vec<(usize, usize, DVec3)> = vec![
            (j("left_shoulder"), j("left_elbow"), DVec3::X),
            (j("left_elbow"), j("left_wrist"), DVec3::X),
            (j("right_shoulder"), j("right_elbow"), -DVec3::X),
            (j("right_elbow"), j("right_wrist"), -DVec3::X),
            (j("left_wrist"), j("left_middle1"), DVec3::X),
            (
                j("right_wrist"),
                j("right_index1"),
                right_hand.inverse() * rest(j("right_wrist"), j("right_index1")),
            ),
            (
                j("left_index2"),
                j("left_index3"),
                left_hand.inverse() * rest(j("left_index2"), j("left_index3")),
            ),
            (
                j("right_thumb1"),
                j("right_thumb2"),
                right_hand.inverse() * rest(j("right_thumb1"), j("right_thumb2")),
            ),
            (j("left_knee"), j("left_ankle"), rest(j("left_knee"), j("left_ankle"))),
            (j("right_hip"), j("right_knee"), rest(j("right_hip"), j("right_knee"))),
            (j("spine1"), j("spine2"), rest(j("spine1"), j("spine2"))),
            (j("neck"), j("head"), rest(j("neck"), j("head"))),
        ];
        for (f, pose) in seq.poses.iter().enumerate() {
            let pos = forward_kinematics(&skel, pose).positions();
            let g = smplx_world(&truth.aa[f], frame.d);
            for &(a, b, t_pose_dir) in &bones {
                let got = (pos[b] - pos[a]).as_dvec3().normalize();
                let want = g[a] * t_pose_dir;
                assert!(got.distance(want) < 1e-3, "frame {f} {}: {got} vs {want}", JOINT_NAMES[a]);
            }
        }

        // Object: the refrigerator, placed where the fixture put it, opening 0 → 1 rad.
        let (spec, placement) = seq.object.as_ref().unwrap();
        assert_eq!(spec.category(), "refrigerator");
        assert!((placement.position_xz[0] as f64 - truth.base_xz[0]).abs() < 1e-4);
        assert!((placement.position_xz[1] as f64 - truth.base_xz[1]).abs() < 1e-4);
        let dyaw = (placement.yaw_rad as f64 - truth.yaw + PI).rem_euclid(2.0 * PI) - PI;
        assert!(dyaw.abs() < 1e-4, "yaw {} vs {}", placement.yaw_rad, truth.yaw);
        assert_eq!(placement.scale, 1.0);
        for (s, t) in seq.object_states.iter().zip(&fx.states) {
            assert!((*s as f64 - t).abs() < 1e-6, "{:?}", seq.object_states);
        }
        assert!(seq.provenance.detail.contains("clamped_states=0"), "{}", seq.provenance.detail);

        // Text, segments, labels.
        assert_eq!(seq.text, "open refrigerator");
        assert_eq!(seq.action, Action::Open);
        assert_eq!(seq.hands, HandUse::Right);
        let labels: Vec<_> =
            seq.segments.iter().map(|s| (s.start, s.end, s.label.as_str())).collect();
        assert_eq!(
            labels,
            [(0, 5, "open refrigerator"), (5, 8, "take out ingredients from refrigerator")]
        );
        assert_eq!(seq.hand_contact, vec![[false, true]; F]);
        assert_eq!(seq.foot_contact.len(), F);
        assert!(seq.foot_contact.iter().flatten().any(|&c| c), "{:?}", seq.foot_contact);
    }

    #[test]
    fn round_trip_z_up_numpy_and_plain_pickles() {
        check_round_trip(Z_UP, false);
    }

    #[test]
    fn round_trip_y_up_transforms_per_key() {
        check_round_trip(Y_UP, true);
    }

    #[test]
    fn joint_constants_match_names() {
        for (i, name) in [
            (J_LEFT_ANKLE, "left_ankle"),
            (J_RIGHT_ANKLE, "right_ankle"),
            (J_LEFT_FOOT, "left_foot"),
            (J_RIGHT_FOOT, "right_foot"),
            (J_LEFT_SHOULDER, "left_shoulder"),
            (J_RIGHT_SHOULDER, "right_shoulder"),
            (J_LEFT_ELBOW, "left_elbow"),
            (J_RIGHT_ELBOW, "right_elbow"),
            (J_LEFT_WRIST, "left_wrist"),
            (J_RIGHT_WRIST, "right_wrist"),
            (J_LEFT_MIDDLE1, "left_middle1"),
            (J_RIGHT_MIDDLE1, "right_middle1"),
        ] {
            assert_eq!(JOINT_NAMES[i], name);
        }
    }

    #[test]
    fn load_root_finds_sequences_in_natural_order() {
        let tmp = TempDir::new("root");
        let fx = Fixture::new(Z_UP);
        fx.write(&tmp.0, "s10");
        fx.write(&tmp.0, "s2");
        let skel = skeleton();
        let seqs = load_root(&tmp.0, &skel).unwrap();
        let ids: Vec<_> = seqs.iter().map(|s| s.id.as_str()).collect();
        assert_eq!(ids, ["parahome-seq_s2", "parahome-seq_s10"]);

        // One unsupported sequence fails load_root but not load_root_skipping.
        let mut bad = Fixture::new(Z_UP);
        bad.object = "gasstove".into();
        bad.write(&tmp.0, "s3");
        let e = load_root(&tmp.0, &skel).unwrap_err().to_string();
        assert!(e.contains("s3") && e.contains("gasstove"), "{e}");
        let (ok, failed) = load_root_skipping(&tmp.0, &skel).unwrap();
        assert_eq!(ok.len(), 2);
        assert_eq!(failed.len(), 1);
        assert!(failed[0].0.ends_with("seq/s3"));

        let empty = TempDir::new("empty");
        assert!(sequence_dirs(&empty.0).unwrap_err().to_string().contains("no ParaHome sequence"));
    }

    #[test]
    fn states_beyond_the_limit_are_clamped_and_counted() {
        let tmp = TempDir::new("clamp");
        let mut fx = Fixture::new(Z_UP);
        // Negative (ParaHome axis convention) and past the refrigerator's 110° on the last frame.
        fx.states = (0..F).map(|f| -0.3 * f as f64).collect();
        let truth = fx.write(&tmp.0, "s1");
        let seq = load_sequence(&truth.dir, &skeleton()).unwrap();
        let hi = 110f32.to_radians();
        assert!(seq.object_states.iter().all(|&s| (0.0..=hi + 1e-6).contains(&s)));
        assert!((seq.object_states[3] - 0.9).abs() < 1e-6);
        assert!((seq.object_states[F - 1] - hi).abs() < 1e-6);
        let clamped = (0..F).filter(|&f| 0.3 * f as f64 > hi as f64 + 1e-6).count();
        assert!(seq.provenance.detail.contains("sign_flipped=true"), "{}", seq.provenance.detail);
        assert!(
            seq.provenance.detail.contains(&format!("clamped_states={clamped}")),
            "{}",
            seq.provenance.detail
        );
    }

    #[test]
    fn unknown_object_with_a_glb_loads_as_glb() {
        let tmp = TempDir::new("glb");
        let mut fx = Fixture::new(Z_UP);
        fx.object = "cabinet2".into();
        fx.states = (0..F).map(|f| 0.05 * f as f64).collect();
        let truth = fx.write(&tmp.0, "s1");
        let drawer = ArticulatedObject::catalog(ObjectCategory::Drawer);
        crate::error::write_file(tmp.0.join("objects/cabinet2.glb"), &drawer.to_glb().unwrap())
            .unwrap();
        let seqs = load_root(&tmp.0, &skeleton()).unwrap();
        let (spec, _) = seqs[0].object.as_ref().unwrap();
        assert_eq!(
            spec,
            &ObjectSpec::Glb { name: "cabinet2".into(), path: "objects/cabinet2.glb".into() }
        );
        let hi = drawer.primary().joint.limits.1;
        assert!(seqs[0].object_states.iter().all(|&s| s <= hi + 1e-6));
        let _ = truth;
    }

    fn load_err(dir: &Path) -> String {
        load_sequence(dir, &skeleton()).unwrap_err().to_string()
    }

    #[test]
    fn missing_file_is_named() {
        let tmp = TempDir::new("missing");
        let truth = Fixture::new(Z_UP).write(&tmp.0, "s1");
        std::fs::remove_file(truth.dir.join("joint_states.pkl")).unwrap();
        let e = load_err(&truth.dir);
        assert!(e.contains("joint_states.pkl") && e.contains("missing"), "{e}");

        std::fs::remove_file(tmp.0.join("smplx_seq/s1/smplx_pose.pkl")).unwrap();
        let e = load_err(&truth.dir);
        assert!(e.contains("smplx_pose.pkl") && e.contains("missing"), "{e}");
    }

    #[test]
    fn wrong_shape_is_named() {
        let tmp = TempDir::new("shape");
        let truth = Fixture::new(Z_UP).write(&tmp.0, "s1");
        let frame = list((0..72).map(|_| list([fv(0.0), fv(0.0), fv(1.0)])));
        write_plain(&truth.dir.join("joint_positions.pkl"), &list((0..F).map(|_| frame.clone())));
        let e = load_err(&truth.dir);
        assert!(
            e.contains("joint_positions.pkl")
                && e.contains("(8, 72, 3)")
                && e.contains("(F, 73, 3)"),
            "{e}"
        );
    }

    #[test]
    fn mismatched_frame_count_is_named() {
        let tmp = TempDir::new("frames");
        let truth = Fixture::new(Z_UP).write(&tmp.0, "s1");
        let frame = list((0..JP_JOINTS).map(|_| list([fv(0.0), fv(0.0), fv(1.0)])));
        write_plain(
            &truth.dir.join("joint_positions.pkl"),
            &list((0..F - 1).map(|_| frame.clone())),
        );
        let e = load_err(&truth.dir);
        assert!(
            e.contains("joint_positions.pkl")
                && e.contains("7 frames")
                && e.contains("smplx_pose.pkl"),
            "{e}"
        );
    }

    #[test]
    fn nan_is_named() {
        let tmp = TempDir::new("nan");
        let truth = Fixture::new(Z_UP).write(&tmp.0, "s1");
        let mut body = vec![0.1f32; F * 63];
        body[63 * 2 + 5] = f32::NAN;
        let pose = Pk::new(false).dict_of_f32(&[
            ("body_pose", vec![F, 63], body),
            ("global_orient", vec![F, 3], vec![0.0; F * 3]),
            ("hand_pose", vec![F, 90], vec![0.0; F * 90]),
            ("transl", vec![F, 3], vec![0.0; F * 3]),
        ]);
        crate::error::write_file(tmp.0.join("smplx_seq/s1/smplx_pose.pkl"), &pose).unwrap();
        let e = load_err(&truth.dir);
        assert!(
            e.contains("smplx_pose.pkl") && e.contains("body_pose") && e.contains("NaN at frame 2"),
            "{e}"
        );
    }

    #[test]
    fn unknown_object_is_named_with_supported_list() {
        let tmp = TempDir::new("unknown");
        let mut fx = Fixture::new(Z_UP);
        fx.object = "cabinet2".into();
        let truth = fx.write(&tmp.0, "s1");
        let e = load_err(&truth.dir);
        assert!(
            e.contains("joint_states.pkl")
                && e.contains("\"cabinet2\"")
                && e.contains("refrigerator"),
            "{e}"
        );
    }

    #[test]
    fn undecodable_files_are_named() {
        let tmp = TempDir::new("garbage");
        let truth = Fixture::new(Z_UP).write(&tmp.0, "s1");
        let ot = truth.dir.join("object_transformations.pkl");
        crate::error::write_file(&ot, b"not a pickle").unwrap();
        let e = load_err(&truth.dir);
        assert!(e.contains("object_transformations.pkl") && e.contains("pickle"), "{e}");

        // An object the decoder cannot resolve (here a custom class) where a 4×4 is expected.
        let mut pk = Pk::new(false);
        pk.out.push(b']');
        pk.put();
        pk.out.push(b'(');
        for _ in 0..F {
            pk.out.push(b'}');
            pk.put();
            pk.str("refrigerator_base");
            pk.global("mylib", "Transform");
            pk.out.push(b')');
            pk.out.push(0x81); // NEWOBJ
            pk.put();
            pk.out.push(b's');
        }
        pk.out.push(b'e');
        crate::error::write_file(&ot, &pk.finish()).unwrap();
        let e = load_err(&truth.dir);
        assert!(e.contains("object_transformations.pkl") && e.contains("refrigerator_base"), "{e}");
    }

    // ---- the array decoder ----------------------------------------------------------------

    fn decode(bytes: &[u8]) -> Array {
        let v = serde_pickle::value_from_slice(
            bytes,
            DeOptions::new().replace_unresolved_globals().keep_restore_state(),
        )
        .unwrap();
        to_array(&v).unwrap()
    }

    #[test]
    fn numpy_protocol_2_and_4_decode() {
        let data: Vec<f64> = (0..6).map(|i| i as f64 * 0.5 - 1.0).collect();
        for proto4 in [false, true] {
            let mut pk = Pk::new(proto4);
            pk.f64_array(&[2, 3], &data);
            assert_eq!(decode(&pk.finish()), Array { shape: vec![2, 3], data: data.clone() });
        }
        // A list of float32 arrays: the second reuses the memoised dtype.
        let mut pk = Pk::new(false);
        pk.out.push(b']');
        pk.put();
        pk.out.push(b'(');
        pk.f32_array(&[2], &[1.5, -2.0]);
        pk.f32_array(&[2], &[3.0, 4.25]);
        pk.out.push(b'e');
        assert_eq!(
            decode(&pk.finish()),
            Array { shape: vec![2, 2], data: vec![1.5, -2.0, 3.0, 4.25] }
        );
    }

    #[test]
    fn numpy_states_fortran_big_endian_and_ints() {
        let state = |dtype: Value, fortran: bool, raw: Vec<u8>| {
            Value::Tuple(vec![
                Value::I64(1),
                Value::Tuple(vec![Value::I64(2), Value::I64(3)]),
                dtype,
                Value::Bool(fortran),
                Value::Bytes(raw),
            ])
        };
        let order3 = |o: &str| {
            Value::Tuple(vec![
                Value::I64(3),
                Value::String(o.into()),
                Value::None,
                Value::None,
                Value::None,
            ])
        };
        // Fortran order: column-major bytes of [[0, 1, 2], [3, 4, 5]].
        let raw: Vec<u8> =
            [0.0f64, 3.0, 1.0, 4.0, 2.0, 5.0].iter().flat_map(|x| x.to_le_bytes()).collect();
        let a = to_array(&state(order3("<"), true, raw)).unwrap();
        assert_eq!(a.data, [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
        // Big-endian float32 from a memoised dtype ('>f4', False, True).
        let raw: Vec<u8> = (0..6).flat_map(|i| (i as f32 + 0.5).to_be_bytes()).collect();
        let dt =
            Value::Tuple(vec![Value::String(">f4".into()), Value::Bool(false), Value::Bool(true)]);
        assert_eq!(to_array(&state(dt, false, raw)).unwrap().data, [0.5, 1.5, 2.5, 3.5, 4.5, 5.5]);
        // An int64 array with an unknown dtype reads as integers, not denormal floats.
        let raw: Vec<u8> = [0i64, 1, -2, 3, 4, 5].iter().flat_map(|x| x.to_le_bytes()).collect();
        assert_eq!(
            to_array(&state(order3("<"), false, raw)).unwrap().data,
            [0.0, 1.0, -2.0, 3.0, 4.0, 5.0]
        );
        // A size mismatch is an error, not a panic.
        assert!(to_array(&state(order3("<"), false, vec![0; 7])).unwrap_err().contains("7 bytes"));
        // Protocol 5: _frombuffer(buffer, dtype, shape, order) arguments.
        let raw: Vec<u8> = [1.0f64, 2.0].iter().flat_map(|x| x.to_le_bytes()).collect();
        let buf = Value::Tuple(vec![
            Value::Bytes(raw.clone()),
            order3("<"),
            Value::Tuple(vec![Value::I64(2)]),
            Value::String("C".into()),
        ]);
        assert_eq!(to_array(&buf).unwrap(), Array { shape: vec![2], data: vec![1.0, 2.0] });
        // A numpy scalar: scalar(dtype, raw).
        let scalar = Value::Tuple(vec![order3("<"), Value::Bytes(raw[..8].to_vec())]);
        assert_eq!(to_array(&scalar).unwrap(), Array { shape: vec![], data: vec![1.0] });
    }

    #[test]
    fn torch_tensor_pickle_decodes() {
        // Legacy torch.save bytes of a FloatStorage [0, 1, …, 5]: magic, protocol, sys info,
        // the storage's persistent id, the storage keys, then count + data.
        let mut legacy = Vec::new();
        legacy.extend(b"\x80\x02\x8a\x0a\x6c\xfc\x9c\x46\xf9\x20\x6a\xa8\x50\x19.");
        legacy.extend(b"\x80\x02M\xe9\x03.");
        legacy.extend(b"\x80\x02}q\x00(X\x0d\x00\x00\x00little_endianq\x01\x88u.");
        legacy.extend(b"\x80\x02(X\x07\x00\x00\x00storageq\x00ctorch\nFloatStorage\nq\x01X\x01\x00\x00\x000q\x02");
        legacy.extend(b"X\x03\x00\x00\x00cpuq\x03K\x06Ntq\x04Q.");
        legacy.extend(b"\x80\x02]q\x00X\x01\x00\x00\x000q\x01a.");
        legacy.extend(6u64.to_le_bytes());
        legacy.extend((0..6).flat_map(|i| (i as f32).to_le_bytes()));
        // pickle.dump of a transposed 2×2 view at offset 1: _rebuild_tensor_v2(storage, 1,
        // (2, 2), (1, 2), False, OrderedDict()).
        let mut pk = Pk::new(false);
        pk.global("torch._utils", "_rebuild_tensor_v2");
        pk.out.push(b'(');
        pk.global("torch.storage", "_load_from_bytes");
        pk.bytes(&legacy);
        pk.out.push(0x85);
        pk.put();
        pk.out.push(b'R');
        pk.put();
        pk.int(1);
        pk.ints_tuple(&[2, 2]);
        pk.ints_tuple(&[1, 2]);
        pk.out.push(0x89);
        pk.global("collections", "OrderedDict");
        pk.out.push(b')');
        pk.out.push(b'R');
        pk.put();
        pk.out.push(b't');
        pk.put();
        pk.out.push(b'R');
        pk.put();
        assert_eq!(
            decode(&pk.finish()),
            Array { shape: vec![2, 2], data: vec![1.0, 3.0, 2.0, 4.0] }
        );
    }

    #[test]
    fn text_rules() {
        assert_eq!(parse_action("take out ingredients from refrigerator"), Some(Action::TakeOut));
        assert_eq!(parse_action("put ingredients in microwave"), Some(Action::PutIn));
        assert_eq!(parse_action("put pan on gas stove"), None);
        assert_eq!(
            parse_action("a person opens the fridge and closes it"),
            Some(Action::OpenClose)
        );
        assert_eq!(parse_action("close drawer"), Some(Action::Close));
        assert_eq!(parse_hands("open the door with the left hand"), Some(HandUse::Left));
        assert_eq!(parse_hands("open it with both hands"), Some(HandUse::Both));
        assert_eq!(parse_hands("open refrigerator"), None);
        assert_eq!(action_from_states(&[0.0, 0.5, 1.0, 0.1]), Action::OpenClose);
        assert_eq!(action_from_states(&[1.0, 0.5, 0.0]), Action::Close);
        assert_eq!(catalog_category("washingmachine"), Some(ObjectCategory::WashingMachine));
        assert_eq!(catalog_category("Freezer"), Some(ObjectCategory::Refrigerator));
        assert_eq!(catalog_category("dishwasher"), None);
        assert_eq!(catalog_category("cabinet"), None);
        assert!(natural_cmp("seq/s2", "seq/s10").is_lt());
    }
}
