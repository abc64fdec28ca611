//! Inverse kinematics under joint limits: an analytic hinge-knee solver for the legs (foot
//! plants must be exact, or the feet skate), CCD for the arm-and-spine chain (the paper's choice
//! for re-solving augmented motion), and a curl search that closes fingers onto a surface.
//!
//! All solvers edit a [`Pose`] (local rotations) and clamp every joint they touch with
//! [`JointLimits`], so their output never violates a limit; reaching a target is then a
//! question of whether it is reachable, which the callers arrange.
use glam::{Mat3, Quat, Vec3};

use super::limits::{JointAngles, JointLimits};
use super::rig::{aim, orthonormalize, Rig};
use crate::skeleton::joints::{Hand, NUM_JOINTS, PARENTS};
use crate::skeleton::Pose;

/// World rotation and position of every joint of `pose`.
pub fn world_frames(rig: &Rig, pose: &Pose) -> (Vec<Mat3>, Vec<Vec3>) {
    let mut rot: Vec<Mat3> = Vec::with_capacity(NUM_JOINTS);
    let mut pos: Vec<Vec3> = Vec::with_capacity(NUM_JOINTS);
    for jt in 0..NUM_JOINTS {
        match PARENTS[jt] {
            p if p < 0 => {
                rot.push(pose.rotations[jt]);
                pos.push(pose.root_translation);
            }
            p => {
                let p = p as usize;
                rot.push(rot[p] * pose.rotations[jt]);
                pos.push(pos[p] + rot[p] * rig.offsets[jt]);
            }
        }
    }
    (rot, pos)
}

/// World rotation of `joint`'s parent.
fn parent_world(pose: &Pose, joint: usize) -> Mat3 {
    let mut chain = Vec::new();
    let mut jt = PARENTS[joint];
    while jt >= 0 {
        chain.push(jt as usize);
        jt = PARENTS[jt as usize];
    }
    chain.iter().rev().fold(Mat3::IDENTITY, |acc, &c| acc * pose.rotations[c])
}

/// Sets `joint`'s local rotation so that its world rotation is `world` (as far as its limits
/// allow). Returns the clamped local rotation.
pub fn set_world_rotation(
    limits: &JointLimits,
    pose: &mut Pose,
    joint: usize,
    world: Mat3,
) -> Mat3 {
    let local = orthonormalize(parent_world(pose, joint).transpose() * world);
    let clamped = limits.clamp(joint, local);
    pose.rotations[joint] = clamped;
    clamped
}

/// Two-bone leg IK with the knee as a true hinge (about its flexion axis, so knee side-bend and
/// twist stay 0): places the ankle at `ankle_target`, the knee toward `pole` (a world direction,
/// typically the foot's forward), and the foot at world rotation `foot_world`. The pelvis
/// rotation must already be set. Returns the remaining ankle error in metres.
pub fn solve_leg(
    rig: &Rig,
    limits: &JointLimits,
    pose: &mut Pose,
    leg: usize,
    ankle_target: Vec3,
    foot_world: Mat3,
    pole: Vec3,
) -> f32 {
    let l = &rig.legs[leg];
    let knee_lim = limits.limits[l.knee].expect("knees are limited");
    let hip_world_pos = pose.root_translation + pose.rotations[0] * rig.hip_from_pelvis[leg];
    let knee_rel = rig.rest(l.knee) - rig.rest(l.hip);
    let shin = rig.rest(l.ankle) - rig.rest(l.knee);
    let ankle_rel = |theta: f32| {
        knee_rel + knee_lim.compose(JointAngles { flex: theta, side: 0.0, twist: 0.0 }) * shin
    };
    let want = (ankle_target - hip_world_pos).length();
    let (lo_t, hi_t) = (knee_lim.flex.0.max(0.0), knee_lim.flex.1);
    // d(theta) falls monotonically from (nearly) straight to fully bent.
    let (mut a, mut b) = (lo_t, hi_t);
    let theta = if want >= ankle_rel(a).length() {
        a
    } else if want <= ankle_rel(b).length() {
        b
    } else {
        for _ in 0..40 {
            let m = 0.5 * (a + b);
            if ankle_rel(m).length() > want {
                a = m;
            } else {
                b = m;
            }
        }
        0.5 * (a + b)
    };
    let knee_local = knee_lim.compose(JointAngles { flex: theta, side: 0.0, twist: 0.0 });
    let hip_world = aim(ankle_rel(theta), Vec3::Z, ankle_target - hip_world_pos, pole);
    let hip_local = set_world_rotation(limits, pose, l.hip, hip_world);
    pose.rotations[l.knee] = knee_local;
    let knee_world = pose.rotations[0] * hip_local * knee_local;
    pose.rotations[l.ankle] =
        limits.clamp(l.ankle, orthonormalize(knee_world.transpose() * foot_world));
    let (_, pos) = world_frames(rig, pose);
    pos[l.ankle].distance(ankle_target)
}

/// A point fixed in a joint's frame: what an IK chain moves to its target.
#[derive(Clone, Copy, Debug)]
pub struct Effector {
    pub joint: usize,
    /// Offset in the joint's rest frame.
    pub offset: Vec3,
}

impl Effector {
    pub fn position(&self, rot: &[Mat3], pos: &[Vec3]) -> Vec3 {
        pos[self.joint] + rot[self.joint] * self.offset
    }
}

/// Settings of the CCD solver.
#[derive(Clone, Copy, Debug)]
pub struct CcdSettings {
    pub iterations: usize,
    /// Stop when the effector is this close (metres).
    pub tolerance_m: f32,
}

impl Default for CcdSettings {
    fn default() -> Self {
        Self { iterations: 40, tolerance_m: 5e-4 }
    }
}

/// Where [`solve_ccd`] takes an effector: to `target`, optionally held at a world rotation.
#[derive(Clone, Copy, Debug)]
pub struct CcdGoal {
    pub effector: Effector,
    pub target: Vec3,
    pub end_world_rotation: Option<Mat3>,
}

/// Cyclic coordinate descent: for each joint of `chain` from the tip inward, rotate it (scaled by
/// its weight, then clamped to its limits) to swing the effector toward `target`. Joints are
/// `(joint, weight)`; a weight below 1 spreads the work over the chain (the spine should help a
/// reach, not do it). If `end_world_rotation` is given, the effector's joint is held at that world
/// rotation (within its limits) throughout — a hand that must keep its grasp orientation.
/// Returns the final distance to the target.
pub fn solve_ccd(
    rig: &Rig,
    limits: &JointLimits,
    pose: &mut Pose,
    chain: &[(usize, f32)],
    goal: CcdGoal,
    settings: CcdSettings,
) -> f32 {
    let CcdGoal { effector, target, end_world_rotation } = goal;
    let mut err = f32::INFINITY;
    for iteration in 0..settings.iterations {
        // Orientation sub-steps in the first two thirds; the last third is position only, so
        // the effector always converges onto a reachable target.
        let orient = iteration < settings.iterations * 2 / 3;
        for &(jt, weight) in chain {
            if let Some(r) = end_world_rotation {
                set_world_rotation(limits, pose, effector.joint, r);
            }
            let (rot, pos) = world_frames(rig, pose);
            let e = effector.position(&rot, &pos);
            let (to_e, to_t) = (e - pos[jt], target - pos[jt]);
            if to_e.length_squared() < 1e-10 || to_t.length_squared() < 1e-10 {
                continue;
            }
            let full = Quat::from_rotation_arc(to_e.normalize(), to_t.normalize());
            let delta = Mat3::from_quat(Quat::IDENTITY.slerp(full, weight));
            let new_world = delta * rot[jt];
            set_world_rotation(limits, pose, jt, new_world);
            // Orientation sub-step: when the end joint's limits keep it from the wanted world
            // rotation, let the chain turn part of the remainder (6-DOF CCD).
            if let (Some(r), true) = (end_world_rotation, orient) {
                set_world_rotation(limits, pose, effector.joint, r);
                let (rot, _) = world_frames(rig, pose);
                let residual = Quat::from_mat3(&(r * rot[effector.joint].transpose())).normalize();
                if residual.angle_between(Quat::IDENTITY) > 1e-3 {
                    let turn = Mat3::from_quat(Quat::IDENTITY.slerp(residual, 0.5 * weight));
                    set_world_rotation(limits, pose, jt, turn * rot[jt]);
                }
            }
        }
        if let Some(r) = end_world_rotation {
            set_world_rotation(limits, pose, effector.joint, r);
        }
        let (rot, pos) = world_frames(rig, pose);
        err = effector.position(&rot, &pos).distance(target);
        if err < settings.tolerance_m {
            break;
        }
    }
    err
}

/// The arm chain used for reaching with `hand`, tip first: elbow and shoulder do the work, the
/// collar and the upper spine help.
pub fn arm_chain(rig: &Rig, hand: Hand) -> [(usize, f32); 5] {
    let a = &rig.arms[hand as usize];
    let spine3 = super::rig::j("spine3");
    let spine2 = super::rig::j("spine2");
    [(a.elbow, 1.0), (a.shoulder, 0.8), (a.collar, 0.25), (spine3, 0.12), (spine2, 0.08)]
}

/// Flexion of the three joints of a finger at curl `c` (0 relaxed-straight, 1 a fist), radians:
/// the distal joints follow the proximal one as real fingers do (DIP ≈ ⅔ PIP).
fn finger_curl(c: f32, thumb: bool) -> [f32; 3] {
    let d = std::f32::consts::PI / 180.0;
    if thumb {
        [c * 40.0 * d, c * 55.0 * d, c * 60.0 * d]
    } else {
        [c * 88.0 * d, c * 100.0 * d, c * 67.0 * d]
    }
}

/// Sets finger `finger` (index in FINGERS order) of `hand` to curl `c` with `spread` radians of
/// side rotation at its base.
pub fn set_finger(
    rig: &Rig,
    limits: &JointLimits,
    pose: &mut Pose,
    hand: Hand,
    finger: usize,
    c: f32,
    spread: f32,
) {
    let joints = rig.finger_joints(hand)[finger];
    let flex = finger_curl(c, finger == 4);
    for (k, &jt) in joints.iter().enumerate() {
        let l = limits.limits[jt].expect("fingers are limited");
        let side = if k == 0 { spread } else { 0.0 };
        let twist = if finger == 4 && k == 0 { 0.35 * c } else { 0.0 };
        pose.rotations[jt] = l.clamp(l.compose(JointAngles { flex: flex[k], side, twist }));
    }
}

/// World positions of a finger's three joints and its tip.
fn finger_points(rig: &Rig, pose: &Pose, hand: Hand, finger: usize) -> [Vec3; 4] {
    let joints = rig.finger_joints(hand)[finger];
    let (rot, pos) = world_frames(rig, pose);
    let tip_index = hand as usize * 5 + finger;
    let tip = pos[joints[2]] + rot[joints[2]] * rig.tip_offsets[tip_index];
    [pos[joints[0]], pos[joints[1]], pos[joints[2]], tip]
}

/// Skin thickness over a finger joint centre, and over the fingertip site (metres).
pub const FINGER_SKIN_M: f32 = 0.007;
pub const TIP_SKIN_M: f32 = 0.004;

/// Closes each finger of `hand` onto a handle: per finger, among the `curls` at which no
/// phalanx joint comes closer than its skin depth to `obstacle` (the first distance field: the
/// whole part, handle included) — i.e. the skin touches but does not sink in — pick the one
/// whose fingertip is nearest to `target` (the second: the handle). If no curl is clear of the obstacle,
/// the one nearest the target is used. Returns each finger's curl.
pub fn grasp_surface(
    rig: &Rig,
    limits: &JointLimits,
    pose: &mut Pose,
    hand: Hand,
    (obstacle, target): (&dyn Fn(Vec3) -> f32, &dyn Fn(Vec3) -> f32),
    curls: std::ops::RangeInclusive<f32>,
) -> [f32; 5] {
    let (start, max_curl) = curls.into_inner();
    let mut out = [max_curl; 5];
    let steps = 40;
    for (finger, curl) in out.iter_mut().enumerate() {
        let mut best_clear: Option<(f32, f32)> = None;
        let mut best_any = (f32::INFINITY, max_curl);
        for k in 0..=steps {
            let c = start + (max_curl - start) * k as f32 / steps as f32;
            set_finger(rig, limits, pose, hand, finger, c, 0.0);
            let pts = finger_points(rig, pose, hand, finger);
            // Joints and the middle of every phalanx keep their skin depth off the surface.
            let mids = [(pts[0] + pts[1]) * 0.5, (pts[1] + pts[2]) * 0.5, (pts[2] + pts[3]) * 0.5];
            let clear =
                pts[1..3].iter().chain(mids.iter()).all(|p| obstacle(*p) >= FINGER_SKIN_M - 1e-4)
                    && obstacle(pts[3]) >= TIP_SKIN_M - 1e-4;
            let d = target(pts[3]);
            if clear && best_clear.is_none_or(|(bd, _)| d < bd) {
                best_clear = Some((d, c));
            }
            if d < best_any.0 {
                best_any = (d, c);
            }
        }
        let c = best_clear.map(|(_, c)| c).unwrap_or(best_any.1);
        set_finger(rig, limits, pose, hand, finger, c, 0.0);
        *curl = c;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::rig::tests::test_rig;
    use crate::rng::SplitMix64;

    #[test]
    fn ccd_reaches_reachable_targets_within_limits() {
        let rig = test_rig();
        let limits = JointLimits::new(&rig);
        let mut rng = SplitMix64::new(5);
        let mut worst: f32 = 0.0;
        for trial in 0..60 {
            let hand = if trial % 2 == 0 { Hand::Left } else { Hand::Right };
            // A target made by a random, within-limits arm pose: reachable by construction.
            let mut goal_pose = rig.skeleton.rest_pose();
            for (jt, w) in arm_chain(&rig, hand) {
                let l = limits.limits[jt].unwrap();
                let a = JointAngles {
                    flex: rng.uniform(l.flex.0, l.flex.1) * w.min(0.6),
                    side: rng.uniform(l.side.0, l.side.1) * w.min(0.6),
                    twist: rng.uniform(l.twist.0, l.twist.1) * 0.3,
                };
                goal_pose.rotations[jt] = l.compose(a);
            }
            let (_, gp) = world_frames(&rig, &goal_pose);
            let wrist = rig.arms[hand as usize].wrist;
            let target = gp[wrist];
            let mut pose = rig.skeleton.rest_pose();
            let err = solve_ccd(
                &rig,
                &limits,
                &mut pose,
                &arm_chain(&rig, hand),
                CcdGoal {
                    effector: Effector { joint: wrist, offset: Vec3::ZERO },
                    target,
                    end_world_rotation: None,
                },
                CcdSettings { iterations: 200, tolerance_m: 1e-4 },
            );
            worst = worst.max(err);
            assert!(
                limits.violations(&pose).is_empty(),
                "limits violated: {:?}",
                limits.violations(&pose)
            );
        }
        assert!(worst < 0.005, "worst CCD error {worst} m");
    }

    #[test]
    fn leg_ik_places_the_ankle() {
        let rig = test_rig();
        let limits = JointLimits::new(&rig);
        let mut rng = SplitMix64::new(9);
        for _ in 0..100 {
            let mut pose = rig.skeleton.rest_pose();
            pose.root_translation = Vec3::new(0.0, rng.uniform(0.62, 0.86), 0.0);
            let leg = (rng.next_u64() % 2) as usize;
            let side = if leg == 0 { 1.0 } else { -1.0 };
            let target = Vec3::new(
                side * rng.uniform(0.06, 0.16),
                rig.legs[leg].ankle_height,
                rng.uniform(-0.25, 0.3),
            );
            let err = solve_leg(&rig, &limits, &mut pose, leg, target, Mat3::IDENTITY, Vec3::Z);
            assert!(err < 0.005, "ankle error {err}");
            assert!(
                limits.violations(&pose).is_empty(),
                "{:?}",
                limits
                    .violations(&pose)
                    .iter()
                    .map(|(j, _)| limits.describe(*j, pose.rotations[*j]))
                    .collect::<Vec<_>>()
            );
        }
    }
}
