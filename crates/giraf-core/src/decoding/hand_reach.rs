//! The hand that is about to move the part takes hold of its handle.
//!
//! [`super::hand_coupling`] lets the part move only while a hand holds it, which removes doors
//! that swing by themselves but leaves the samples whose hand stops a few centimetres short:
//! the person walks up to an open drawer, the model means to close it (the generated state
//! falls), the hand hovers 5–10 cm from the front, and nothing moves. The eval's close prompts
//! fail this way far more often than the open ones (docs/training.md).
//!
//! Decoding therefore closes that last gap with the arm: on frames where the part is meant to
//! move (its intended state is ahead of where the part is) and one hand's finger pad is within
//! [`CAPTURE_RADIUS_M`] of the part — where it is, or where the model means it to be (a hand
//! that follows the generated door as it swings is holding it, as far as the model is
//! concerned) — a two-bone IK on shoulder and elbow puts the pad on it —
//! on the handle to pull it open, on the nearest point of its surface to push it shut — eased
//! in and out over [`RAMP_FRAMES`]; the part then follows its intended trajectory through the
//! coupling, because the hand now holds it. A hand further away than the capture
//! radius is left alone: reaching across half a metre would be the decoder inventing a motion
//! the model did not make. The wrist and fingers keep their generated local rotations.
use glam::{Mat3, Mat4, Quat, Vec3};

use super::body_follow::{shift_to_reach, FootPlanter, MAX_FOLLOW_M, MAX_FOLLOW_STEP_M};
use super::hand_coupling::{CoupleStep, HandPartDistance, HOLD_DISTANCE_M};
use crate::error::Result;
use crate::geometry::Bvh;
use crate::object::{ArticulatedObject, ObjectState};
use crate::skeleton::{
    forward_kinematics, hand_effector_offset, Hand, Pose, Skeleton, EFFECTORS_PER_HAND, PARENTS,
};

/// A finger pad this close to the part's surface (metres) is taken onto it when the part is
/// meant to move.
pub const CAPTURE_RADIUS_M: f32 = 0.15;
/// How far off the surface (metres) a pushing pad rests: the fingertip sites sit a few mm
/// under the skin, so this puts the skin on the surface, not through it.
pub const PUSH_STANDOFF_M: f32 = 0.008;
/// A held spot is followed while it stays within this share of the arm's length (shoulder to
/// finger pad) from the shoulder: the arm reaches, it does not lock straight.
pub const MAX_STRETCH: f32 = 0.97;
/// Frames (30 fps) over which the reach eases in before the part moves and out after it stops.
pub const RAMP_FRAMES: usize = 8;
/// The part counts as "meant to move" while its intended state is [`PENDING_FRACTION`] of its
/// range away from where it is and, [`RAMP_FRAMES`] later, [`PENDING_AHEAD_FRACTION`]: the start
/// of a real motion, not a wobble of the generated channel.
pub const PENDING_FRACTION: f32 = 0.005;
pub const PENDING_AHEAD_FRACTION: f32 = 0.02;
/// A hand already holding the part keeps it while the intended state at some frame of the next
/// this many (30 fps) is still [`PENDING_AHEAD_FRACTION`] of the range away: a part that has
/// caught up with a slow stretch or a pause of its generated trajectory is not let go (the
/// hand, no longer reached, drifting off beyond the capture radius) just before the motion
/// picks up again.
pub const HOLD_AHEAD_FRAMES: usize = 45;
/// The body follows until the held spot is this share of the arm's reach from the shoulder.
pub const FOLLOW_AIM: f32 = 0.95;
/// Solver passes per frame (one is exact up to rounding; the second mops that up).
const IK_PASSES: usize = 2;

/// What the reach did to a clip.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ReachReport {
    /// The hand that reached, if any frame was changed.
    pub hand: Option<Hand>,
    /// Frames whose arm was moved (any weight above zero).
    pub frames: usize,
    /// How far the body stepped after the part (metres, horizontal; `super::body_follow`), and
    /// what its feet did.
    pub followed_m: f32,
    pub steps: super::body_follow::StepReport,
    /// Per frame the reach acts on: how far it moved the reaching hand's finger pad from where
    /// the network put it (metres; with the body's follow shift taken out).
    pub hand_corrections_m: Vec<f32>,
    /// Per frame the body follows on: how far the follow shifted the body (metres).
    pub body_shifts_m: Vec<f32>,
}

/// The fingertips whose mean is the finger pad: the three long fingers that press on a door or
/// wrap a handle (offsets within one hand's effectors).
const PAD_TIPS: [usize; 3] = [
    hand_effector_offset("index_tip"),
    hand_effector_offset("middle_tip"),
    hand_effector_offset("ring_tip"),
];

/// The finger pad of `hand`: the mean of its index, middle and ring fingertips (world).
pub fn finger_pad(skeleton: &Skeleton, pose: &Pose, hand: Hand) -> Vec3 {
    let eff = forward_kinematics(skeleton, pose).hand_effectors(skeleton);
    let base = match hand {
        Hand::Left => 0,
        Hand::Right => EFFECTORS_PER_HAND,
    };
    PAD_TIPS.iter().map(|&t| eff[base + t]).sum::<Vec3>() / PAD_TIPS.len() as f32
}

/// Moves `hand`'s finger pad onto `target` by turning the shoulder and the elbow (the elbow
/// stays in its bending plane); a target out of reach leaves the arm stretched towards it.
/// The hand keeps its pose relative to the forearm, so elbow → pad is one rigid bone and the
/// two-bone solution is exact.
pub fn reach_with_arm(skeleton: &Skeleton, pose: &mut Pose, hand: Hand, target: Vec3) {
    let wrist = hand.wrist();
    let elbow = PARENTS[wrist] as usize;
    let shoulder = PARENTS[elbow] as usize;
    let joint_at = |pose: &Pose, j: usize| {
        Vec3::from(forward_kinematics(skeleton, pose).world_from_joint[j].translation)
    };
    for _ in 0..IK_PASSES {
        let (a, b) = (joint_at(pose, shoulder), joint_at(pose, elbow));
        let c = finger_pad(skeleton, pose, hand);
        let (lab, lcb) = ((b - a).length(), (c - b).length());
        let lat = (target - a).length().clamp(1e-4, lab + lcb - 1e-4);
        // Bend: the elbow's interior angle that puts the pad `lat` from the shoulder.
        let interior_now = (a - b).angle_between(c - b);
        let interior_want =
            ((lab * lab + lcb * lcb - lat * lat) / (2.0 * lab * lcb)).clamp(-1.0, 1.0).acos();
        let bend_axis = (a - b).cross(c - b).try_normalize().unwrap_or_else(|| {
            // A straight arm has no bending plane: bend it the way an elbow folds (about the
            // axis across the body, perpendicular to the arm and the vertical).
            (a - b).cross(Vec3::Y).try_normalize().unwrap_or(Vec3::X)
        });
        rotate_joint_in_world(
            skeleton,
            pose,
            elbow,
            Quat::from_axis_angle(bend_axis, interior_want - interior_now),
        );
        // Swing: turn the whole arm at the shoulder so the pad points at its target.
        let c = finger_pad(skeleton, pose, hand);
        if let (Some(from), Some(to)) = ((c - a).try_normalize(), (target - a).try_normalize()) {
            rotate_joint_in_world(skeleton, pose, shoulder, Quat::from_rotation_arc(from, to));
        }
    }
}

/// Applies a world-space rotation to joint `j` (about its own position), keeping its parent.
fn rotate_joint_in_world(skeleton: &Skeleton, pose: &mut Pose, j: usize, world: Quat) {
    let fk = forward_kinematics(skeleton, pose);
    let global = Mat3::from(fk.world_from_joint[j].matrix3);
    // local' = parent⁻¹ · R · global = local · (global⁻¹ · R · global)
    let change = global.transpose() * Mat3::from_quat(world) * global;
    pose.rotations[j] = orthonormal(pose.rotations[j] * change);
}

fn orthonormal(m: Mat3) -> Mat3 {
    Mat3::from_quat(Quat::from_mat3(&m).normalize())
}

/// Reaches for the part where it is meant to move (module docs), then couples the part's
/// states to the hands as [`super::hand_coupling::couple_states`] does. With `follow`, a held
/// spot that leaves the arm's reach is followed by the whole body, stepping
/// ([`super::body_follow`]). `poses` are changed in place; returns the coupled states (one per
/// pose) and what the reach did.
pub fn reach_and_couple(
    skeleton: &Skeleton,
    object: &ArticulatedObject,
    poses: &mut [Pose],
    intended: &[f32],
    follow: bool,
) -> Result<(Vec<f32>, ReachReport)> {
    assert_eq!(poses.len(), intended.len(), "one state per pose");
    let measure = HandPartDistance::new(skeleton, object)?;
    let part = object.primary();
    let surface = Bvh::build(&part.mesh)?;
    let (lo, hi) = part.joint.limits;
    let range = (hi - lo).max(1e-6);
    let scale = object.placement.scale;
    let world_from_part = |s: f32| {
        Mat4::from(object.world_from_part(
            object.primary_part,
            &ObjectState::from_joint_value(part.joint.kind, s),
        ))
    };
    // The nearest point of the part's surface to `p` with the part at `s`: part-local, and the
    // distance in metres.
    let nearest_on_part = |p: Vec3, s: f32| -> Result<(Vec3, f32)> {
        let hit = surface.closest_point(world_from_part(s).inverse().transform_point3(p))?;
        Ok((hit.point, hit.distance * scale))
    };
    let n = poses.len();
    if n < 2 {
        let states = super::hand_coupling::couple_states(&measure, poses, intended)?;
        return Ok((states, ReachReport::default()));
    }
    let coupling = CoupleStep::new(object, intended);

    // Which hand: the one whose pad comes nearest the part (the model's own choice of hand,
    // where it made one).
    let pads: Vec<[Vec3; 2]> = poses
        .iter()
        .map(|p| [finger_pad(skeleton, p, Hand::Left), finger_pad(skeleton, p, Hand::Right)])
        .collect();
    let nearest = |k: usize| {
        (0..n)
            .try_fold(f32::INFINITY, |d, f| Ok(d.min(nearest_on_part(pads[f][k], intended[f])?.1)))
    };
    let k = if nearest(0)? <= nearest(1)? { 0 } else { 1 };
    let hand = [Hand::Left, Hand::Right][k];

    // The spot a reach that starts at frame f holds (part-local): the handle to pull the part
    // open, the nearest point of its surface to push it shut (a door is closed by its face as
    // often as by its handle), just off the surface so the pad rests on it.
    let spot_for = |pad: Vec3, state: f32, ahead: f32| -> Result<Vec3> {
        let (point, _) = nearest_on_part(pad, state)?;
        Ok(match part.handle_center() {
            Some(h) if ahead > state => h,
            _ => {
                let local_pad = world_from_part(state).inverse().transform_point3(pad);
                point + (local_pad - point).normalize_or_zero() * (PUSH_STANDOFF_M / scale)
            }
        })
    };
    // The shoulder of frame f's reaching arm (world, as generated) and the arm's length.
    let shoulder_and_arm = |f: usize| {
        let fk = forward_kinematics(skeleton, &poses[f]);
        let elbow = PARENTS[hand.wrist()] as usize;
        let at = |j: usize| Vec3::from(fk.world_from_joint[j].translation);
        let shoulder = at(PARENTS[elbow] as usize);
        (shoulder, shoulder.distance(at(elbow)) + at(elbow).distance(pads[f][k]))
    };
    // Whether the arm of frame f, its body shifted by `offset`, can put its pad on `target`
    // (world) without overstretching.
    let reachable = |f: usize, target: Vec3, offset: Vec3| {
        let (shoulder, arm) = shoulder_and_arm(f);
        (shoulder + offset).distance(target) <= MAX_STRETCH * arm
    };
    let shifted = |f: usize, offset: Vec3| {
        let mut p = poses[f].clone();
        p.root_translation += offset;
        p
    };

    // Pass 1: where the reach is wanted and which spot it holds, simulating the part as the
    // coupling will move it once the hand is on it. A reach starts where the pad is within the
    // capture radius and goes on, following the spot as the part moves, while the part is
    // still meant to move and the arm can reach the spot.
    // With `follow`, a held spot about to leave the arm's reach moves the body after it (at
    // most MAX_FOLLOW_STEP_M a frame), and the spot stays held while the body catches up.
    let mut spots: Vec<Option<Vec3>> = vec![None; n];
    let mut offsets = vec![Vec3::ZERO; n];
    let mut offset = Vec3::ZERO;
    let mut holding: Option<Vec3> = None;
    let mut state = coupling.start(intended[0]);
    for f in 1..n {
        let ahead = intended[(f + RAMP_FRAMES).min(n - 1)].clamp(lo, hi);
        let pending = (intended[f].clamp(lo, hi) - state).abs() > PENDING_FRACTION * range
            && (ahead - state).abs() > PENDING_AHEAD_FRACTION * range;
        let pad = pads[f][k] + offset;
        let mut in_reach = false;
        let keeps = pending
            || intended[f..=(f + HOLD_AHEAD_FRAMES).min(n - 1)]
                .iter()
                .any(|&s| (s.clamp(lo, hi) - state).abs() > PENDING_AHEAD_FRACTION * range);
        holding = match holding {
            Some(spot) if keeps => {
                let target = world_from_part(state).transform_point3(spot);
                let mut catching_up = false;
                if follow && !reachable(f, target, offset) {
                    let (shoulder, arm) = shoulder_and_arm(f);
                    // A little inside the limit, so the shifted arm passes `reachable` despite
                    // rounding and the spot's motion over the next frame.
                    let aim = FOLLOW_AIM * MAX_STRETCH * arm;
                    if let Some(s) = shift_to_reach(shoulder + offset, target, aim) {
                        let next = offset + s.clamp_length_max(MAX_FOLLOW_STEP_M);
                        if next.length() <= MAX_FOLLOW_M {
                            catching_up = next != offset + s;
                            offset = next;
                        }
                    }
                }
                in_reach = reachable(f, target, offset);
                (in_reach || catching_up).then_some(spot)
            }
            _ => None,
        };
        // The pad is measured against the part where it is and where the model means it to
        // be: a hand that follows the generated part as it swings away (the model's own hold)
        // can be a door's width from the part the coupling has kept shut.
        // Only on frames where a capture can happen: these two closest-point queries are most
        // of the pass's cost.
        let captures = holding.is_none() && pending && {
            let meant = intended[f].clamp(lo, hi);
            nearest_on_part(pad, state)?.1.min(nearest_on_part(pad, meant)?.1) <= CAPTURE_RADIUS_M
        };
        if captures {
            holding = Some(spot_for(pad, state, ahead)?);
            in_reach = true;
        }
        spots[f] = holding;
        offsets[f] = offset;
        let held = (holding.is_some() && in_reach)
            || measure.distance(&shifted(f, offset), state)? <= HOLD_DISTANCE_M;
        state = coupling.next(state, intended[f], held);
    }
    // Eased weights: 1 on the reaching frames, a smoothstep over RAMP_FRAMES either side, each
    // eased frame aiming at the spot of the reaching frame nearest to it.
    let eased: Vec<Option<(f32, Vec3)>> = (0..n)
        .map(|f| {
            let lo_f = f.saturating_sub(RAMP_FRAMES);
            let hi_f = (f + RAMP_FRAMES).min(n - 1);
            (lo_f..=hi_f)
                .filter_map(|g| spots[g].map(|spot| (g, spot)))
                .map(|(g, spot)| {
                    let t = 1.0 - f.abs_diff(g) as f32 / (RAMP_FRAMES + 1) as f32;
                    (t * t * (3.0 - 2.0 * t), spot)
                })
                .fold(None, |best: Option<(f32, Vec3)>, c| match best {
                    Some(b) if b.0 >= c.0 => Some(b),
                    _ => Some(c),
                })
        })
        .collect();

    // Pass 2: the body shifted after the part, its feet planted and stepping, then the reach,
    // frame by frame, with the part coupled to the reaching hand.
    let mut report = ReachReport::default();
    let offsets = smooth_offsets(&offsets);
    if offsets.iter().any(|o| *o != Vec3::ZERO) {
        for (p, o) in poses.iter_mut().zip(&offsets) {
            p.root_translation += *o;
        }
        report.steps = FootPlanter::new(skeleton).plant(poses, &offsets);
        report.followed_m = offsets.iter().map(|o| o.length()).fold(0.0, f32::max);
        report.body_shifts_m = offsets.iter().map(|o| o.length()).filter(|d| *d > 0.0).collect();
    }
    let mut states = Vec::with_capacity(n);
    let mut state = coupling.start(intended[0]);
    states.push(state);
    for f in 1..n {
        if let Some((weight, spot)) = eased[f] {
            let target = world_from_part(state).transform_point3(spot);
            let pad = pads[f][k] + offsets[f];
            reach_with_arm(skeleton, &mut poses[f], hand, pad.lerp(target, weight));
            report.hand_corrections_m.push(finger_pad(skeleton, &poses[f], hand).distance(pad));
            report.frames += 1;
            report.hand = Some(hand);
        }
        state = coupling.next(
            state,
            intended[f],
            measure.distance(&poses[f], state)? <= HOLD_DISTANCE_M,
        );
        states.push(state);
    }
    Ok((states, report))
}

/// Frames (30 fps) either side over which the body's follow is averaged: it starts and stops
/// like a walk, not at full speed.
const FOLLOW_SMOOTHING_FRAMES: usize = 5;

fn smooth_offsets(offsets: &[Vec3]) -> Vec<Vec3> {
    let n = offsets.len();
    (0..n)
        .map(|f| {
            let (a, b) = (
                f.saturating_sub(FOLLOW_SMOOTHING_FRAMES),
                (f + FOLLOW_SMOOTHING_FRAMES).min(n - 1),
            );
            offsets[a..=b].iter().sum::<Vec3>() / (b - a + 1) as f32
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::rig::tests::test_rig;
    use crate::data::synth::{sample_interaction, Split};
    use crate::skeleton::NUM_JOINTS;

    fn positions(skeleton: &Skeleton, pose: &Pose) -> Vec<Vec3> {
        forward_kinematics(skeleton, pose).positions()
    }

    /// The arm IK puts the pad on reachable targets within a few millimetres, keeps every bone
    /// length (it only turns joints), and moves nothing but that arm.
    #[test]
    fn the_arm_reaches_reachable_targets_and_nothing_else_moves() {
        let rig = test_rig();
        let sk = &rig.skeleton;
        let rest = sk.rest_pose();
        for hand in Hand::BOTH {
            let pad0 = finger_pad(sk, &rest, hand);
            let fk = forward_kinematics(sk, &rest);
            let shoulder_at = Vec3::from(
                fk.world_from_joint[PARENTS[PARENTS[hand.wrist()] as usize] as usize].translation,
            );
            let side = if pad0.x > shoulder_at.x { 1.0 } else { -1.0 };
            for dir in [
                Vec3::new(0.0, 0.0, 1.0),
                Vec3::new(0.5 * side, -0.3, 0.8),
                Vec3::new(0.2 * side, -0.9, 0.3),
                Vec3::new(0.3 * side, 0.4, 0.7),
            ] {
                let offset = dir.normalize() * 0.4;
                let target = shoulder_at + offset;
                let mut pose = rest.clone();
                reach_with_arm(sk, &mut pose, hand, target);
                let got = finger_pad(sk, &pose, hand);
                assert!(
                    got.distance(target) < 0.005,
                    "{hand:?} {offset}: {}",
                    got.distance(target)
                );
                let (before, after) = (positions(sk, &rest), positions(sk, &pose));
                let wrist = hand.wrist();
                let elbow = PARENTS[wrist] as usize;
                // Only the elbow and what hangs from it may move.
                let below_elbow = |mut j: usize| loop {
                    if j == elbow {
                        break true;
                    }
                    match PARENTS[j] {
                        p if p < 0 => break false,
                        p => j = p as usize,
                    }
                };
                for j in 0..NUM_JOINTS {
                    if !below_elbow(j) {
                        assert!(before[j].distance(after[j]) < 1e-5, "joint {j} moved");
                    }
                }
                let bone = |p: &[Vec3], c: usize| p[c].distance(p[PARENTS[c] as usize]);
                for c in [elbow, wrist] {
                    assert!((bone(&before, c) - bone(&after, c)).abs() < 1e-4);
                }
            }
        }
    }

    /// A recorded closing with the body pulled back: the coupling alone leaves the part open,
    /// the reach pushes it shut from the nearest spot of its surface. (Measured: at 6–10 cm the
    /// coupling alone still closes 0.85–0.92 of the range, the reach 0.93–0.94; at 12–16 cm the
    /// coupling closes nothing and the reach 0.80–0.91; at 20 cm the pad is out of capture.)
    #[test]
    fn a_hand_short_of_an_open_part_pushes_it_shut() {
        let rig = test_rig();
        let sk = &rig.skeleton;
        let limits = crate::data::limits::JointLimits::new(&rig);
        let (seq, obj) = (0..40)
            .map(|s| sample_interaction(&rig, &limits, "t".into(), s, Split::Train).unwrap())
            .find(|(s, _)| s.action == crate::data::sequence::Action::Close)
            .expect("a closing among the seeds");
        let measure = HandPartDistance::new(sk, &obj).unwrap();
        let (lo, hi) = obj.primary().joint.limits;
        let closed = |s: &[f32]| (s[0] - s.iter().copied().fold(f32::MAX, f32::min)) / (hi - lo);
        let front = obj.world_from_base().transform_vector3(Vec3::Z).normalize();
        let (mut best_gain, mut tried) = (f32::MIN, Vec::new());
        for pull in [0.06f32, 0.08, 0.1, 0.12, 0.14, 0.16, 0.2] {
            let mut short = seq.poses.clone();
            for p in &mut short {
                p.root_translation += front * pull;
            }
            let coupled =
                crate::decoding::hand_coupling::couple_states(&measure, &short, &seq.object_states)
                    .unwrap();
            let (states, report) =
                reach_and_couple(sk, &obj, &mut short, &seq.object_states, false).unwrap();
            let unheld =
                crate::decoding::hand_coupling::unheld_travel_fraction(&measure, &short, &states)
                    .unwrap();
            assert!(unheld <= 0.2, "pull {pull}: unheld travel {unheld}");
            tried.push((pull, closed(&coupled), closed(&states), report.frames));
            best_gain = best_gain.max(closed(&states) - closed(&coupled));
        }
        assert!(best_gain > 0.2, "the reach closed no more than the coupling alone: {tried:?}");
    }

    /// Recorded closings whose body stands still from the moment the part starts to move (the
    /// eval's failure: the person, as generated, does not walk along): the reach alone loses
    /// the part once it leaves the arm's reach; with the follow the body steps after it, the
    /// part closes (held all the way), and the feet step rather than glide.
    #[test]
    fn a_body_that_stands_still_steps_after_the_part_it_closes() {
        let rig = test_rig();
        let sk = &rig.skeleton;
        let limits = crate::data::limits::JointLimits::new(&rig);
        let mut cases = 0;
        let mut tried = Vec::new();
        for seed in 0..60 {
            let (seq, obj) =
                sample_interaction(&rig, &limits, "t".into(), seed, Split::Train).unwrap();
            if seq.action != crate::data::sequence::Action::Close {
                continue;
            }
            let (lo, hi) = obj.primary().joint.limits;
            let range = hi - lo;
            let st = &seq.object_states;
            let Some(start) = st.iter().position(|&v| v < st[0] - 0.02 * range) else { continue };
            let f0 = start.saturating_sub(2);
            let mut frozen = seq.poses.clone();
            for f in f0..frozen.len() {
                frozen[f] = seq.poses[f0].clone();
            }
            let closed = |s: &[f32]| (s[0] - s.iter().copied().fold(f32::MAX, f32::min)) / range;
            let mut still = frozen.clone();
            let (alone, _) = reach_and_couple(sk, &obj, &mut still, st, false).unwrap();
            let mut walked = frozen.clone();
            let (followed, report) = reach_and_couple(sk, &obj, &mut walked, st, true).unwrap();
            tried.push((
                obj.name.clone(),
                closed(st),
                closed(&alone),
                closed(&followed),
                report.followed_m,
            ));
            if closed(&alone) > 0.6 * closed(st) {
                continue; // within reach standing: nothing to follow
            }
            cases += 1;
            assert!(
                closed(&followed) >= closed(&alone) + 0.25 || closed(&followed) >= 0.9 * closed(st),
                "{}: the follow closed {} (reach alone {}, recorded {}): {report:?}",
                obj.name,
                closed(&followed),
                closed(&alone),
                closed(st)
            );
            assert!(
                report.followed_m > 0.05 && report.followed_m <= MAX_FOLLOW_M + 1e-4,
                "{report:?}"
            );
            assert!(report.steps.steps >= 1, "{report:?}");
            assert!(report.steps.max_ankle_error_m < 0.03, "{report:?}");
            let measure = HandPartDistance::new(sk, &obj).unwrap();
            let unheld = crate::decoding::hand_coupling::unheld_travel_fraction(
                &measure, &walked, &followed,
            )
            .unwrap();
            assert!(unheld <= 0.2, "{}: unheld travel {unheld}", obj.name);
            // Feet on the ground do not glide while the body follows.
            for leg in 0..2 {
                let ankle =
                    |p: &Pose| crate::data::ik::world_frames(&rig, p).1[rig.legs[leg].ankle];
                let ground = ankle(&frozen[f0]).y;
                for f in f0 + 1..walked.len() {
                    let (a, b) = (ankle(&walked[f - 1]), ankle(&walked[f]));
                    if a.y - ground < 0.005 && b.y - ground < 0.005 {
                        let slide = Vec3::new(b.x - a.x, 0.0, b.z - a.z).length();
                        assert!(
                            slide < 0.015,
                            "{} leg {leg} frame {f}: glides {slide} m",
                            obj.name
                        );
                    }
                }
            }
            if cases >= 3 {
                break;
            }
        }
        assert!(cases >= 1, "no closing left the standing arm's reach: {tried:?}");
    }

    /// A recorded opening whose reaching arm is pulled 8 cm back from the handle: the coupling
    /// alone then leaves the part shut (no hand within 5 cm), the reach restores the grasp and
    /// the opening, and a clip whose hands stay half a metre away is left untouched.
    #[test]
    fn a_hand_short_of_the_handle_takes_hold_and_the_part_moves() {
        let rig = test_rig();
        let sk = &rig.skeleton;
        let limits = crate::data::limits::JointLimits::new(&rig);
        let (seq, obj) = (0..12)
            .map(|s| sample_interaction(&rig, &limits, "t".into(), s, Split::Train).unwrap())
            .find(|(s, o)| {
                s.action == crate::data::sequence::Action::Open
                    && o.primary().handle_center().is_some()
            })
            .expect("an opening of a part with a handle");
        let measure = HandPartDistance::new(sk, &obj).unwrap();
        let (lo, hi) = obj.primary().joint.limits;
        let travel = |s: &[f32]| (s.iter().copied().fold(f32::MIN, f32::max) - s[0]) / (hi - lo);
        // Pull the root back 8 cm from the object on every frame: hands short of the handle.
        // (At 3–6.5 cm the coupling alone still opens it; at 10 cm the pad is beyond the
        // capture radius when the opening starts.)
        let front = obj.world_from_base().transform_vector3(Vec3::Z).normalize();
        let mut short = seq.clone();
        for p in &mut short.poses {
            p.root_translation += front * 0.08;
        }
        let coupled_only = crate::decoding::hand_coupling::couple_states(
            &measure,
            &short.poses,
            &seq.object_states,
        )
        .unwrap();
        let mut reached = short.poses.clone();
        let (states, report) =
            reach_and_couple(sk, &obj, &mut reached, &seq.object_states, false).unwrap();
        assert!(report.frames > 0 && report.hand.is_some(), "{report:?}");
        assert!(
            travel(&states) > travel(&coupled_only) + 0.2,
            "reach {} vs coupling only {}",
            travel(&states),
            travel(&coupled_only)
        );
        assert!(travel(&states) > 0.25);
        let unheld =
            crate::decoding::hand_coupling::unheld_travel_fraction(&measure, &reached, &states)
                .unwrap();
        assert!(unheld <= 0.2, "unheld travel {unheld}");
        // The body away from the arm is as generated.
        for (a, b) in short.poses.iter().zip(&reached) {
            assert_eq!(a.root_translation, b.root_translation);
        }
        // Hands half a metre away: nothing is reached, the states are the coupling's.
        let mut far = seq.clone();
        for p in &mut far.poses {
            p.root_translation += front * 0.6;
        }
        let mut far_poses = far.poses.clone();
        let (far_states, far_report) =
            reach_and_couple(sk, &obj, &mut far_poses, &seq.object_states, false).unwrap();
        assert_eq!(far_report, ReachReport::default());
        assert_eq!(far_poses, far.poses);
        assert_eq!(
            far_states,
            crate::decoding::hand_coupling::couple_states(&measure, &far.poses, &seq.object_states)
                .unwrap()
        );
        // No motion intended: nothing changes.
        let still = vec![seq.object_states[0]; seq.num_frames()];
        let mut poses = short.poses.clone();
        let (_, r) = reach_and_couple(sk, &obj, &mut poses, &still, false).unwrap();
        assert_eq!(r.frames, 0);
        assert_eq!(poses, short.poses);
    }

    /// The eval's other near miss: the generated hand follows the generated door as it swings
    /// open, but the coupling kept the door shut (no hand was within 5 cm of it shut), so the
    /// hand is a door's swing away from the real part. A recorded opening whose person stands
    /// half a metre back until the door is a third open, then holds the moving handle as
    /// recorded: no pad comes within the capture radius of the shut door, yet the hand takes
    /// hold (it is on the part where the model means it to be) and the door opens, held.
    #[test]
    fn a_hand_on_the_part_where_the_model_means_it_takes_hold() {
        let rig = test_rig();
        let sk = &rig.skeleton;
        let limits = crate::data::limits::JointLimits::new(&rig);
        let mut tried = Vec::new();
        let mut cases = 0;
        for seed in 0..60 {
            let (seq, obj) =
                sample_interaction(&rig, &limits, "t".into(), seed, Split::Train).unwrap();
            let part = obj.primary();
            if seq.action != crate::data::sequence::Action::Open
                || part.joint.kind != crate::object::JointKind::Revolute
                || part.handle_center().is_none()
            {
                continue;
            }
            let measure = HandPartDistance::new(sk, &obj).unwrap();
            let (lo, hi) = part.joint.limits;
            let st = &seq.object_states;
            let travel =
                |s: &[f32]| (s.iter().copied().fold(f32::MIN, f32::max) - s[0]) / (hi - lo);
            let Some(g) = st.iter().position(|&v| v > st[0] + 0.33 * (hi - lo)) else { continue };
            let front = obj.world_from_base().transform_vector3(Vec3::Z).normalize();
            let mut poses = seq.poses.clone();
            for p in &mut poses[..g] {
                p.root_translation += front * 0.5;
            }
            // The case only counts where nothing comes near the shut door and the recorded
            // hand is on the moving one.
            let nearest_shut = poses
                .iter()
                .map(|p| measure.distance(p, st[0]).unwrap())
                .fold(f32::INFINITY, f32::min);
            let held_recorded = measure.distance(&poses[g], st[g]).unwrap();
            tried.push((obj.name.clone(), nearest_shut, held_recorded));
            if nearest_shut <= CAPTURE_RADIUS_M + 0.02 || held_recorded > HOLD_DISTANCE_M {
                continue;
            }
            cases += 1;
            let coupled =
                crate::decoding::hand_coupling::couple_states(&measure, &poses, st).unwrap();
            assert!(travel(&coupled) < 0.05, "{}: the coupling alone opened it", obj.name);
            let mut reached = poses.clone();
            let (states, report) = reach_and_couple(sk, &obj, &mut reached, st, true).unwrap();
            assert!(report.frames > 0 && report.hand.is_some(), "{}: {report:?}", obj.name);
            assert!(travel(&states) > 0.25, "{}: opened {}", obj.name, travel(&states));
            let unheld =
                crate::decoding::hand_coupling::unheld_travel_fraction(&measure, &reached, &states)
                    .unwrap();
            assert!(unheld <= 0.2, "{}: unheld travel {unheld}", obj.name);
            if cases >= 2 {
                break;
            }
        }
        assert!(cases >= 1, "no opening kept its hand off the shut door: {tried:?}");
    }
}
