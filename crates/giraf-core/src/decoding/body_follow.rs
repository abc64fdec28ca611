//! The body steps after a part that leaves the arm's reach.
//!
//! [`super::hand_reach`] holds a spot on the part while the shoulder can reach it. A standing
//! person closing a fridge door or pushing a drawer shut loses it after a fraction of the
//! travel (the eval's close prompts: the door after ~8 %, the drawer after ~18 %): the handle
//! swings or slides away and the person, as generated, stays put. A person would walk along.
//! So while a spot is held and only a horizontal shift of the body would keep it in reach, the
//! whole body moves towards it ([`shift_to_reach`]), no faster than a walk and no further
//! than [`MAX_FOLLOW_M`] in all, and keeps that shift for the rest of the clip. The feet then
//! do not glide with the pelvis: [`FootPlanter`] keeps each one where it stood and, once the
//! body has moved [`STEP_TRIGGER_M`] past it, steps it to where the shifted motion puts it
//! (leg IK, one foot at a time, lifted over [`SWING_FRAMES`]).
use glam::{Mat3, Vec3};

use crate::data::ik::{solve_leg, world_frames};
use crate::data::limits::JointLimits;
use crate::data::rig::Rig;
use crate::skeleton::{Pose, Skeleton};

/// The most the body moves per frame (30 fps) to keep a spot in reach: ~1 m/s, a slow walk.
pub const MAX_FOLLOW_STEP_M: f32 = 0.035;
/// The most the body moves in all after a part (a fridge door's handle swings ~1 m shut).
pub const MAX_FOLLOW_M: f32 = 1.0;
/// A planted foot stays while the body (its shifted place) is within this of it; further, it
/// steps.
pub const STEP_TRIGGER_M: f32 = 0.10;
/// Frames (30 fps) a step takes, and how high the foot lifts at its middle.
pub const SWING_FRAMES: usize = 9;
pub const STEP_LIFT_M: f32 = 0.05;
/// A step lands where the body will be this many frames after it lands, not where it is: ahead
/// of the pelvis, as in walking, so that a foot is never left more than about a step behind.
pub const STEP_LEAD_FRAMES: usize = 5;
/// How much the pelvis lowers while the body follows (knees bent, as in walking; a standing
/// body's straight legs could not reach a foot left behind), eased over [`CROUCH_EASE_FRAMES`].
pub const CROUCH_M: f32 = 0.04;
pub const CROUCH_EASE_FRAMES: usize = 8;
/// A planted foot this close to its shifted place when the body has stopped moving is left
/// there (it follows the generated motion again); further, it takes a last step.
const SETTLE_M: f32 = 0.01;

/// The horizontal (xz) shift of the body that brings `target` within `reach` of `shoulder`:
/// zero when it is already, `None` when no horizontal shift can (the target is more than
/// `reach` above or below the shoulder).
pub fn shift_to_reach(shoulder: Vec3, target: Vec3, reach: f32) -> Option<Vec3> {
    let d = target - shoulder;
    if d.length() <= reach {
        return Some(Vec3::ZERO);
    }
    if d.y.abs() >= reach {
        return None;
    }
    let flat = Vec3::new(d.x, 0.0, d.z);
    let horizontal = (reach * reach - d.y * d.y).sqrt();
    let len = flat.length();
    // `len > horizontal` since |d| > reach.
    Some(flat / len * (len - horizontal))
}

/// What the planter did to a clip.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepReport {
    /// Steps taken (both feet).
    pub steps: usize,
    /// Frames on which a foot was held or stepped by the IK.
    pub frames: usize,
    /// The largest distance left between an IK'd ankle and its target (metres).
    pub max_ankle_error_m: f32,
}

#[derive(Clone, Copy, Debug)]
enum Foot {
    /// Follows the (shifted) generated motion.
    Free,
    Planted(Vec3),
    Swing {
        from: Vec3,
        start: usize,
    },
}

/// Plants and steps the feet of a body that [`shift_to_reach`] moved.
pub struct FootPlanter {
    rig: Rig,
    limits: JointLimits,
}

impl FootPlanter {
    pub fn new(skeleton: &Skeleton) -> Self {
        let rig = Rig::new(skeleton);
        let limits = JointLimits::new(&rig);
        Self { rig, limits }
    }

    /// `poses` are the generated ones with `offsets[f]` (the body's horizontal shift, per
    /// frame) already added to their roots. Where the shift changes, each foot stays planted
    /// where it was and steps when the body has left it behind; where it stops changing, the
    /// feet settle onto the shifted motion (a last step where needed) and are left alone. A
    /// foot the generated motion itself moves (a step of its own) goes with it.
    pub fn plant(&self, poses: &mut [Pose], offsets: &[Vec3]) -> StepReport {
        assert_eq!(poses.len(), offsets.len(), "one offset per pose");
        let n = poses.len();
        let mut report = StepReport::default();
        let changes = |g: usize| g > 0 && offsets[g] != offsets[g - 1];
        // The crouch: 1 around the frames where the body moves, eased in and out.
        let active: Vec<f32> = (0..n)
            .map(|f| {
                let (a, b) = (f.saturating_sub(SWING_FRAMES), (f + SWING_FRAMES).min(n - 1));
                if (a..=b).any(changes) {
                    1.0
                } else {
                    0.0
                }
            })
            .collect();
        let crouch: Vec<f32> = (0..n)
            .map(|f| {
                let (a, b) =
                    (f.saturating_sub(CROUCH_EASE_FRAMES), (f + CROUCH_EASE_FRAMES).min(n - 1));
                let w = active[a..=b].iter().sum::<f32>() / (b - a + 1) as f32;
                w * w * (3.0 - 2.0 * w)
            })
            .collect();
        let mut feet = [Foot::Free; 2];
        // The shifted motion's ankle on the frame before (for its own stepping).
        let mut prev_ankle: [Option<Vec3>; 2] = [None; 2];
        for f in 0..n {
            let moving = changes(f);
            let upcoming = (f..(f + SWING_FRAMES).min(n)).any(changes);
            let (rot, pos) = world_frames(&self.rig, &poses[f]);
            // Where a step that started at `start` lands, for a foot the shifted motion has at
            // `here` now: the same place in the generated motion, carried by the shift the body
            // will have STEP_LEAD_FRAMES after the landing.
            let landing = |here: Vec3, start: usize| {
                here - offsets[f] + offsets[(start + SWING_FRAMES + STEP_LEAD_FRAMES).min(n - 1)]
            };
            let mut targets: [Option<Vec3>; 2] = [None; 2];
            for leg in 0..2 {
                let l = &self.rig.legs[leg];
                let here = pos[l.ankle];
                // Its own step: the generated foot moves (net of the shift) more than a
                // stance's wobble.
                let own_step = prev_ankle[leg].is_some_and(|p| {
                    let d = (here - offsets[f]) - (p - offsets[f - 1]);
                    Vec3::new(d.x, 0.0, d.z).length() > 0.01
                });
                prev_ankle[leg] = Some(here);
                let other_swinging = matches!(feet[1 - leg], Foot::Swing { .. });
                feet[leg] = match feet[leg] {
                    Foot::Free if moving || upcoming => {
                        if own_step {
                            Foot::Free
                        } else {
                            // Stays where it stood on the frame before.
                            Foot::Planted(if f > 0 {
                                here - (offsets[f] - offsets[f - 1])
                            } else {
                                here
                            })
                        }
                    }
                    Foot::Planted(at) => {
                        let behind = Vec3::new(here.x - at.x, 0.0, here.z - at.z).length();
                        let trigger = if moving || upcoming { STEP_TRIGGER_M } else { SETTLE_M };
                        if (behind > trigger || own_step) && !other_swinging {
                            report.steps += 1;
                            Foot::Swing { from: at, start: f }
                        } else if !(moving || upcoming) && behind <= SETTLE_M {
                            Foot::Free
                        } else {
                            Foot::Planted(at)
                        }
                    }
                    Foot::Swing { start, .. } if f - start >= SWING_FRAMES => {
                        let land = landing(here, start);
                        if moving || upcoming || land.distance(here) > SETTLE_M {
                            Foot::Planted(land)
                        } else {
                            Foot::Free
                        }
                    }
                    other => other,
                };
                targets[leg] = match feet[leg] {
                    // Under a crouching pelvis a free foot is held where the motion has it.
                    Foot::Free if crouch[f] > 0.0 => Some(here),
                    Foot::Free => None,
                    Foot::Planted(at) => Some(at),
                    Foot::Swing { from, start } => {
                        let u = ((f - start + 1) as f32 / SWING_FRAMES as f32).min(1.0);
                        let s = crate::data::trajectory::min_jerk(u);
                        Some(
                            from.lerp(landing(here, start), s)
                                + Vec3::Y * STEP_LIFT_M * (std::f32::consts::PI * u).sin(),
                        )
                    }
                };
            }
            if targets.iter().all(Option::is_none) {
                continue;
            }
            let drop = CROUCH_M * crouch[f];
            poses[f].root_translation.y -= drop;
            report.frames += 1;
            for (leg, target) in targets.iter().enumerate() {
                let Some(target) = *target else { continue };
                let l = &self.rig.legs[leg];
                let pole = rot[l.knee] * Vec3::Z;
                let foot: Mat3 = rot[l.ankle];
                // The leg IK is a hinge-kneed re-solve, not an exact inverse of every generated
                // leg: where it would land further from the target than leaving the leg as it
                // is (the pelvis's drop, the body's shift), the leg is left as it is.
                let unsolved = (pos[l.ankle] - Vec3::Y * drop).distance(target);
                let before = [l.hip, l.knee, l.ankle].map(|j| poses[f].rotations[j]);
                let err = solve_leg(
                    &self.rig,
                    &self.limits,
                    &mut poses[f],
                    leg,
                    target,
                    foot,
                    Vec3::new(pole.x, 0.0, pole.z),
                );
                let err = if err > unsolved {
                    for (j, r) in [l.hip, l.knee, l.ankle].into_iter().zip(before) {
                        poses[f].rotations[j] = r;
                    }
                    unsolved
                } else {
                    err
                };
                report.max_ankle_error_m = report.max_ankle_error_m.max(err);
            }
        }
        report
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::rig::tests::test_rig;

    #[test]
    fn the_shift_puts_the_target_at_arm_length() {
        let s = Vec3::new(0.0, 1.4, 0.0);
        assert_eq!(shift_to_reach(s, Vec3::new(0.3, 1.4, 0.0), 0.6), Some(Vec3::ZERO));
        let t = Vec3::new(1.0, 1.0, 0.5);
        let shift = shift_to_reach(s, t, 0.6).unwrap();
        assert_eq!(shift.y, 0.0);
        assert!(((s + shift).distance(t) - 0.6).abs() < 1e-5);
        // Towards the target, and no more than needed.
        assert!(shift.normalize().dot(Vec3::new(1.0, 0.0, 0.5).normalize()) > 0.9999);
        assert_eq!(shift_to_reach(s, Vec3::new(0.1, 2.2, 0.0), 0.6), None);
    }

    /// A standing body shifted 40 cm forward over a second: the feet do not glide; they stand,
    /// step (lifted, one at a time) and end where the shifted body puts them.
    #[test]
    fn a_shifted_standing_body_steps_instead_of_gliding() {
        let rig = test_rig();
        let sk = &rig.skeleton;
        let n = 60;
        let rest = sk.rest_pose();
        let offsets: Vec<Vec3> =
            (0..n).map(|f| Vec3::Z * (0.4 * ((f as f32 - 10.0) / 30.0).clamp(0.0, 1.0))).collect();
        let mut poses: Vec<Pose> = offsets
            .iter()
            .map(|o| {
                let mut p = rest.clone();
                p.root_translation += *o;
                p
            })
            .collect();
        let glide = poses.clone();
        let planter = FootPlanter::new(sk);
        let report = planter.plant(&mut poses, &offsets);
        assert!(report.steps >= 3, "both feet step, 40 cm takes three: {report:?}");
        assert!(report.max_ankle_error_m < 0.02, "{report:?}");
        let ankle = |p: &Pose, leg: usize| world_frames(&rig, p).1[rig.legs[leg].ankle];
        let ground = ankle(&rest, 0).y;
        for leg in 0..2 {
            // On the ground, a foot moves only while it is lifted: no glide.
            let mut lifted_max: f32 = 0.0;
            for f in 1..n {
                let (a, b) = (ankle(&poses[f - 1], leg), ankle(&poses[f], leg));
                lifted_max = lifted_max.max(b.y - ground);
                if a.y - ground < 0.005 && b.y - ground < 0.005 {
                    let slide = Vec3::new(b.x - a.x, 0.0, b.z - a.z).length();
                    assert!(slide < 0.012, "leg {leg} frame {f}: slides {slide} m on the ground");
                }
            }
            assert!(lifted_max > 0.03, "leg {leg} never lifted ({lifted_max})");
            // It ends where the shifted motion puts it.
            let end = ankle(&poses[n - 1], leg).distance(ankle(&glide[n - 1], leg));
            assert!(end < 0.02, "leg {leg} ends {end} m from the shifted motion");
        }
        // Both feet never swing together.
        // (A frame with both lifted would show both ankles off the ground.)
        for p in &poses {
            assert!((0..2).any(|leg| ankle(p, leg).y - ground < 0.01));
        }
        // Nothing moves: nothing changes.
        let mut still = vec![rest.clone(); 10];
        let r = planter.plant(&mut still, &[Vec3::ZERO; 10]);
        assert_eq!(r, StepReport::default());
        assert!(still.iter().all(|p| *p == rest));
    }
}
