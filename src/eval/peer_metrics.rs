//! The stricter interaction metrics the peers report, beside our own (docs/metrics.md, "The
//! peers' metrics", gives each definition's source):
//!
//! - **hand contact ratio** (CoDA): the share of a hand's skinned mesh vertices within 5 mm of
//!   the part's surface, per frame, averaged over the interaction frames; also at looser
//!   thresholds, because what a recording supports depends on how its grasps were made.
//! - **hand–part interpenetration** (CoDA's penetration depth; a vertex count in place of its
//!   volume): hand vertices inside the part, as a share, and the deepest one.
//! - **articulation success** (ArtiGrasp): the part moved at least 0.3 rad or 10 cm in the
//!   asked direction, and it did not travel without a hand on it.
//! - **foot sliding** (CHOIS, after OMOMO): the horizontal displacement of the ankles and toes
//!   on frames where they are near the floor, weighted by `2 − 2^(h/H)`, per frame, in mm.
//!
//! "Interaction frames" are the frames on which the part moves (more than
//! [`physical::moving_threshold`] from the previous frame): a hand must be on it then, in a
//! recording and in a generated clip alike, and no contact label is needed to find them.
use glam::Vec3;
use serde::{Deserialize, Serialize};

use super::physical::{moving_threshold, ObjectGeometry};
use crate::body::Body;
use crate::data::sequence::MotionSequence;
use crate::error::{Error, Result};
use crate::object::{ArticulatedObject, JointKind, ObjectState};
use crate::skeleton::joints::Hand;

/// CoDA's contact threshold: a hand vertex within 5 mm of the object touches it.
pub const HAND_CONTACT_THRESHOLD_M: f32 = 0.005;
/// The thresholds the contact ratio is reported at: CoDA's 5 mm first, then looser ones.
pub const HAND_CONTACT_THRESHOLDS_M: [f32; 4] = [0.005, 0.01, 0.02, 0.05];
/// ArtiGrasp's articulation success: a hinge must turn this far (radians) …
pub const ARTICULATION_MIN_RAD: f32 = 0.3;
/// … and a slide must travel this far (metres; the 10 cm for drawers).
pub const ARTICULATION_MIN_M: f32 = 0.10;
/// At most this share of the part's travel may happen with no hand within 5 cm.
pub const ARTICULATION_MAX_UNHELD: f32 = 0.1;
/// CHOIS's foot-sliding height thresholds (metres above the floor): ankles, toes.
pub const FOOT_SLIDE_HEIGHT_ANKLE_M: f32 = 0.08;
pub const FOOT_SLIDE_HEIGHT_TOE_M: f32 = 0.04;

/// The body-mesh vertices of each hand (left, right): those whose largest skin weight is on
/// that hand's wrist or one of its fingers.
pub fn hand_vertices(body: &Body) -> [Vec<usize>; 2] {
    let of_hand = |hand: Hand, j: usize| {
        j == hand.wrist()
            || (hand.first_finger_joint()..hand.first_finger_joint() + 15).contains(&j)
    };
    let mut out = [Vec::new(), Vec::new()];
    for (v, (joints, weights)) in body.skin.joints.iter().zip(&body.skin.weights).enumerate() {
        let k = (0..4).max_by(|&a, &b| weights[a].total_cmp(&weights[b])).unwrap_or(0);
        let j = joints[k] as usize;
        for (h, hand) in Hand::BOTH.iter().enumerate() {
            if of_hand(*hand, j) {
                out[h].push(v);
            }
        }
    }
    out
}

/// A clip's hand–part contact and interpenetration over its interaction frames.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct HandPartContact {
    /// Frames the part moves on (the averages' denominator).
    pub interaction_frames: usize,
    /// Per threshold of [`HAND_CONTACT_THRESHOLDS_M`]: the mean, over interaction frames, of
    /// the larger of the two hands' shares of vertices within the threshold of the part.
    #[serde(deserialize_with = "crate::eval::vec_f32_or_nan")]
    pub contact_ratio: Vec<f32>,
    /// Mean over interaction frames of the share of both hands' vertices inside the part.
    #[serde(deserialize_with = "crate::eval::f32_or_nan")]
    pub penetrating_share: f32,
    /// The deepest hand vertex inside the part over the interaction frames, cm.
    #[serde(deserialize_with = "crate::eval::f32_or_nan")]
    pub deepest_cm: f32,
}

impl HandPartContact {
    /// The ratio at CoDA's 5 mm.
    pub fn at_5mm(&self) -> Option<f32> {
        self.contact_ratio.first().copied()
    }
}

/// Frames (≥ 1) on which the part's state differs from the previous frame's by more than the
/// moving threshold of `kind`.
pub fn interaction_frames(states: &[f32], kind: JointKind) -> Vec<usize> {
    let t = moving_threshold(kind);
    (1..states.len()).filter(|&i| (states[i] - states[i - 1]).abs() > t).collect()
}

/// Hand contact ratio and interpenetration of `seq` with the primary part of `object`, on
/// every `stride`-th interaction frame. A clip whose part never moves has no interaction
/// frames: every field is 0 (the tables count such clips apart, as failures to articulate).
pub fn hand_part_contact(
    body: &Body,
    hands: &[Vec<usize>; 2],
    object: &ArticulatedObject,
    geometry: &ObjectGeometry,
    seq: &MotionSequence,
    stride: usize,
) -> Result<HandPartContact> {
    if seq.object_states.len() != seq.num_frames() {
        return Err(Error::invalid(format!(
            "sequence {:?}: {} object states for {} frames",
            seq.id,
            seq.object_states.len(),
            seq.num_frames()
        )));
    }
    if hands.iter().any(|h| h.is_empty()) {
        return Err(Error::invalid("hand_part_contact: a hand has no vertices"));
    }
    let kind = object.primary().joint.kind;
    let frames: Vec<usize> =
        interaction_frames(&seq.object_states, kind).into_iter().step_by(stride.max(1)).collect();
    let scale = object.placement.scale;
    let mut out = HandPartContact {
        interaction_frames: frames.len(),
        contact_ratio: vec![0.0; HAND_CONTACT_THRESHOLDS_M.len()],
        ..Default::default()
    };
    if frames.is_empty() {
        return Ok(out);
    }
    let (mut sums, mut inside_sum, mut deepest) =
        (vec![0.0f64; HAND_CONTACT_THRESHOLDS_M.len()], 0.0f64, 0.0f32);
    let total = hands[0].len() + hands[1].len();
    for &i in &frames {
        let state = ObjectState::from_joint_value(kind, seq.object_states[i]);
        let part_from_world = object.world_from_part(object.primary_part, &state).inverse();
        let mut best = vec![0.0f64; HAND_CONTACT_THRESHOLDS_M.len()];
        let mut inside = 0usize;
        for hand in hands {
            let mut within = vec![0usize; HAND_CONTACT_THRESHOLDS_M.len()];
            // Only the hand's vertices are skinned: a tenth of the mesh or less.
            for vertex in body.posed_vertices_at(&seq.poses[i], hand) {
                let (distance, is_inside) =
                    geometry.part_surface(part_from_world.transform_point3(vertex));
                let d = distance * scale;
                if is_inside {
                    inside += 1;
                    deepest = deepest.max(d);
                }
                // A vertex inside the part touches it too (its distance is to the surface).
                for (k, &t) in HAND_CONTACT_THRESHOLDS_M.iter().enumerate() {
                    within[k] += (is_inside || d < t) as usize;
                }
            }
            for k in 0..best.len() {
                best[k] = best[k].max(within[k] as f64 / hand.len() as f64);
            }
        }
        for k in 0..sums.len() {
            sums[k] += best[k];
        }
        inside_sum += inside as f64 / total as f64;
    }
    let n = frames.len() as f64;
    out.contact_ratio = sums.iter().map(|s| (s / n) as f32).collect();
    out.penetrating_share = (inside_sum / n) as f32;
    out.deepest_cm = deepest * 100.0;
    Ok(out)
}

/// Whether the part was articulated, ArtiGrasp's way.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArticulationSuccess {
    /// Largest travel in the asked direction from the start state (rad or m; ≥ 0).
    #[serde(deserialize_with = "crate::eval::f32_or_nan")]
    pub moved: f32,
    pub moved_enough: bool,
    /// Share of the travel with no hand within 5 cm (`decoding::hand_coupling`).
    #[serde(deserialize_with = "crate::eval::f32_or_nan")]
    pub unheld_travel_fraction: f32,
    pub success: bool,
}

/// ArtiGrasp's articulation success on the states of a clip: opened (`opening`) or closed by
/// at least [`ARTICULATION_MIN_RAD`] / [`ARTICULATION_MIN_M`] from where it started, with at
/// most [`ARTICULATION_MAX_UNHELD`] of the travel unheld.
pub fn articulation_success(
    states: &[f32],
    kind: JointKind,
    opening: bool,
    unheld_travel_fraction: f32,
) -> Result<ArticulationSuccess> {
    let first = *states.first().ok_or_else(|| Error::invalid("articulation_success: no states"))?;
    if states.iter().any(|s| !s.is_finite()) || !unheld_travel_fraction.is_finite() {
        return Err(Error::invalid("articulation_success: a state is not finite"));
    }
    let sign = if opening { 1.0 } else { -1.0 };
    let moved = states.iter().map(|&s| sign * (s - first)).fold(0.0f32, f32::max);
    let need = match kind {
        JointKind::Revolute => ARTICULATION_MIN_RAD,
        JointKind::Prismatic => ARTICULATION_MIN_M,
    };
    let moved_enough = moved >= need;
    Ok(ArticulationSuccess {
        moved,
        moved_enough,
        unheld_travel_fraction,
        success: moved_enough && unheld_travel_fraction <= ARTICULATION_MAX_UNHELD,
    })
}

/// CHOIS's foot sliding (its `compute_foot_sliding_for_smpl`, from OMOMO), in mm per frame:
/// for each of the left/right ankle and foot (toe) joints, the sum over frames t < T−1 with
/// height h_t < H of |Δxz| · (2 − 2^(h_t/H)), divided by T; the mean of the four. Heights are
/// above `floor_y` (our floor is y = 0; CHOIS estimates it by clustering), H = 8 cm for the
/// ankles and 4 cm for the toes. `joints` is `[frame][joint]`, world metres, Y up.
pub fn foot_sliding_chois_mm(joints: &[Vec<Vec3>], floor_y: f32) -> Result<f32> {
    use crate::skeleton::joint_index;
    let t = joints.len();
    if t < 2 {
        return Err(Error::invalid("foot sliding needs at least 2 frames"));
    }
    let sites = [
        ("left_ankle", FOOT_SLIDE_HEIGHT_ANKLE_M),
        ("left_foot", FOOT_SLIDE_HEIGHT_TOE_M),
        ("right_ankle", FOOT_SLIDE_HEIGHT_ANKLE_M),
        ("right_foot", FOOT_SLIDE_HEIGHT_TOE_M),
    ];
    let mut total = 0.0f64;
    for (name, h_max) in sites {
        let j = joint_index(name).ok_or_else(|| Error::invalid(format!("no joint {name}")))?;
        let mut sum = 0.0f64;
        for f in 0..t - 1 {
            let (a, b) = (joints[f][j], joints[f + 1][j]);
            let h = a.y - floor_y;
            if h < h_max {
                let disp = Vec3::new(b.x - a.x, 0.0, b.z - a.z).length();
                sum += (disp * (2.0 - 2f32.powf(h / h_max))).abs() as f64;
            }
        }
        total += sum / t as f64 * 1000.0;
    }
    Ok((total / sites.len() as f64) as f32)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::sequence::ObjectSpec;
    use crate::object::{CatalogParams, ObjectCategory, Placement};
    use crate::skeleton::{forward_kinematics, joint_index, NUM_JOINTS};

    /// Joints at rest everywhere but the four foot sites, which follow `feet(frame)`.
    fn walk(frames: usize, feet: impl Fn(usize) -> (f32, f32)) -> Vec<Vec<Vec3>> {
        let ids: Vec<usize> = ["left_ankle", "left_foot", "right_ankle", "right_foot"]
            .iter()
            .map(|n| joint_index(n).unwrap())
            .collect();
        (0..frames)
            .map(|f| {
                let mut j = vec![Vec3::new(0.0, 1.0, 0.0); NUM_JOINTS];
                let (x, y) = feet(f);
                for &i in &ids {
                    j[i] = Vec3::new(x, y, 0.0);
                }
                j
            })
            .collect()
    }

    /// Feet planted: 0. Feet gliding 1 cm per frame on the floor: weight 1 on every step, so
    /// (T−1)/T · 10 mm. Gliding at 2 cm height: ankles weigh 2 − 2^(1/4), toes 2 − 2^(1/2).
    /// Gliding in the air above both thresholds: 0.
    #[test]
    fn foot_sliding_matches_chois_on_constructed_walks() {
        let t = 11;
        assert_eq!(foot_sliding_chois_mm(&walk(t, |_| (0.3, 0.0)), 0.0).unwrap(), 0.0);
        let on_floor = foot_sliding_chois_mm(&walk(t, |f| (0.01 * f as f32, 0.0)), 0.0).unwrap();
        assert!((on_floor - 10.0 * 10.0 / 11.0).abs() < 1e-3, "{on_floor}");
        let low = foot_sliding_chois_mm(&walk(t, |f| (0.01 * f as f32, 0.02)), 0.0).unwrap();
        let want = 10.0 * 10.0 / 11.0 * ((2.0 - 2f32.powf(0.25)) + (2.0 - 2f32.powf(0.5))) / 2.0;
        assert!((low - want).abs() < 1e-3, "{low} vs {want}");
        let air = foot_sliding_chois_mm(&walk(t, |f| (0.01 * f as f32, 0.09)), 0.0).unwrap();
        assert_eq!(air, 0.0);
        // A raised floor is subtracted.
        let raised = foot_sliding_chois_mm(&walk(t, |f| (0.01 * f as f32, 0.5)), 0.5).unwrap();
        assert!((raised - on_floor).abs() < 1e-4);
        assert!(foot_sliding_chois_mm(&walk(1, |_| (0.0, 0.0)), 0.0).is_err());
    }

    /// 0.3 rad / 10 cm in the asked direction, held: success; short of it, the wrong way, or
    /// unheld: not.
    #[test]
    fn articulation_success_needs_the_asked_travel_and_a_hand() {
        let open = [0.0, 0.1, 0.25, 0.31];
        let s = articulation_success(&open, JointKind::Revolute, true, 0.0).unwrap();
        assert!(s.success && (s.moved - 0.31).abs() < 1e-6);
        assert!(!articulation_success(&open[..3], JointKind::Revolute, true, 0.0).unwrap().success);
        assert!(!articulation_success(&open, JointKind::Revolute, false, 0.0).unwrap().success);
        assert!(!articulation_success(&open, JointKind::Revolute, true, 0.5).unwrap().success);
        // A drawer closed from 0.3 m to 0.15 m: 15 cm closing.
        let close = [0.3, 0.25, 0.15];
        let s = articulation_success(&close, JointKind::Prismatic, false, 0.0).unwrap();
        assert!(s.success && (s.moved - 0.15).abs() < 1e-6);
        assert!(
            !articulation_success(&[0.0, 0.09], JointKind::Prismatic, true, 0.0).unwrap().success
        );
        assert!(articulation_success(&[], JointKind::Prismatic, true, 0.0).is_err());
        assert!(articulation_success(&[0.0, f32::NAN], JointKind::Prismatic, true, 0.0).is_err());
    }

    /// A body whose rest pose is moved so that its right hand's vertices sit at known places
    /// against a drawer front: contact ratio and interpenetration have known answers.
    #[test]
    fn hand_contact_ratio_and_interpenetration_on_a_placed_hand() {
        let body = giraf_core::test_support::shipped_body();
        let hands = hand_vertices(&body);
        assert!(
            hands[0].len() > 100 && hands[1].len() > 100,
            "{} / {}",
            hands[0].len(),
            hands[1].len()
        );
        // The hands are where their wrists are.
        let rest = body.skeleton.rest_pose();
        let fk = forward_kinematics(&body.skeleton, &rest).positions();
        for (h, hand) in Hand::BOTH.iter().enumerate() {
            let mean: Vec3 = hands[h].iter().map(|&v| body.mesh.positions[v]).sum::<Vec3>()
                / hands[h].len() as f32;
            assert!(mean.distance(fk[hand.wrist()]) < 0.15, "{} hand at {mean}", hand.name());
        }

        let spec = ObjectSpec::catalog(
            ObjectCategory::Drawer,
            CatalogParams::default_for(ObjectCategory::Drawer),
        );
        let object = spec.build_catalog(Placement::default()).unwrap();
        let geometry = ObjectGeometry::new(&object).unwrap();
        // The right hand's lowest vertex (rest pose), and the part's top surface below it.
        let verts = &body.mesh.positions;
        let low = *hands[1].iter().min_by(|&&a, &&b| verts[a].y.total_cmp(&verts[b].y)).unwrap();
        let state = ObjectState::from_joint_value(JointKind::Prismatic, 0.2);
        let part_mesh = object.world_part_mesh(object.primary_part, &state);
        // A point inside the part's largest upward-facing triangle at its top (a drawer is an
        // open tray: the middle of its bounding box's top is empty air).
        let (_, hi) = part_mesh.bounds();
        let top_centre = (0..part_mesh.triangles.len())
            .map(|t| part_mesh.triangle(t))
            .filter(|t| t.iter().all(|p| (p.y - hi.y).abs() < 1e-4))
            .max_by(|a, b| {
                let area = |t: &[Vec3; 3]| (t[1] - t[0]).cross(t[2] - t[0]).length();
                area(a).total_cmp(&area(b))
            })
            .map(|t| (t[0] + t[1] + t[2]) / 3.0)
            .expect("the drawer has a flat top");
        // Frames: the part still (no interaction), then moving 1 cm per frame with the hand's
        // lowest vertex placed `gap` above the part's top centre (the part moves under it; the
        // hand follows the part's slide axis so the gap stays).
        let rig = crate::data::rig::Rig::new(&body.skeleton);
        let limits = crate::data::limits::JointLimits::new(&rig);
        let (recorded, recorded_object) = crate::data::synth::sample_interaction(
            &rig,
            &limits,
            "t".into(),
            5,
            crate::data::synth::Split::Train,
        )
        .unwrap();
        let clip = |gap: f32| {
            let mut seq = recorded.clone();
            let axis = object.world_from_base().transform_vector3(object.primary().joint.axis);
            seq.poses = (0..8)
                .map(|i| {
                    let mut pose = rest.clone();
                    let slide = axis.normalize() * 0.01 * i as f32;
                    pose.root_translation += top_centre + Vec3::Y * gap - verts[low] + slide;
                    pose
                })
                .collect();
            seq.object = Some((spec.clone(), Placement::default()));
            seq.object_states = (0..8).map(|i| 0.2 + 0.01 * i as f32).collect();
            seq.hand_contact.truncate(8);
            seq.foot_contact.truncate(8);
            seq.segments.clear();
            seq
        };
        let above = hand_part_contact(&body, &hands, &object, &geometry, &clip(0.003), 1).unwrap();
        assert_eq!(above.interaction_frames, 7);
        // 3 mm above the surface: the lowest vertex is within 5 mm, the hand mostly is not;
        // nothing inside; the looser thresholds count more.
        let r = &above.contact_ratio;
        assert!(r[0] > 0.0 && r[0] < 0.5, "{r:?}");
        assert!(r.windows(2).all(|w| w[0] <= w[1]), "monotone in the threshold: {r:?}");
        assert_eq!(above.penetrating_share, 0.0);
        assert_eq!(above.deepest_cm, 0.0);
        // 2 mm into the part: the lowest vertex is inside, 2 mm deep (the top face is nearer
        // than any other).
        let into = hand_part_contact(&body, &hands, &object, &geometry, &clip(-0.002), 1).unwrap();
        assert!(into.penetrating_share > 0.0, "{into:?}");
        assert!((into.deepest_cm - 0.2).abs() < 0.02, "deepest {}", into.deepest_cm);
        // Far above: no contact at all.
        let far = hand_part_contact(&body, &hands, &object, &geometry, &clip(0.5), 1).unwrap();
        assert!(far.contact_ratio.iter().all(|&x| x == 0.0), "{far:?}");
        // A clip whose part never moves has no interaction frames.
        let mut still = clip(0.0);
        still.object_states = vec![0.2; 8];
        let s = hand_part_contact(&body, &hands, &object, &geometry, &still, 1).unwrap();
        assert_eq!((s.interaction_frames, s.at_5mm()), (0, Some(0.0)));
        // A data-engine recording: its hand is on the part while the part moves (within 5 cm
        // on some vertices), and not deep inside it.
        let g = ObjectGeometry::new(&recorded_object).unwrap();
        let rec = hand_part_contact(&body, &hands, &recorded_object, &g, &recorded, 4).unwrap();
        assert!(rec.interaction_frames > 5 && rec.contact_ratio[3] > 0.05, "{rec:?}");
        assert!(rec.deepest_cm < 2.0, "{rec:?}");
    }
}
