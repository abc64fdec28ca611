//! The part moves only while a hand holds it.
//!
//! The denoiser generates the object state as channels beside the body, so nothing in the
//! network ties the door's swing to the hand on it: a sample can swing the door open while both
//! hands hang a metre away. Decoding therefore treats the generated state as the *intended*
//! trajectory and lets the part follow it only on frames where a hand is within
//! [`HOLD_DISTANCE_M`] of the part's surface at the part's current (coupled) state; elsewhere
//! the part stays where it is. If the intent runs ahead while no hand is there, the part catches
//! up once a hand arrives, no faster than the intended trajectory's own fastest frame-to-frame
//! change, so a late hand opens the door at the pace the model meant, not in one jump; a door
//! that swings away from the hand stops as soon as it leaves the hand's reach. The measure the
//! acceptance check reports, the share of the part's travel with no hand within 5 cm, is zero
//! by construction for the coupled states (up to the decoder's interpolation).
use glam::Vec3;

use crate::error::Result;
use crate::geometry::Bvh;
use crate::object::{ArticulatedObject, ObjectState};
use crate::skeleton::{forward_kinematics, Pose, Skeleton};

/// A hand this close to the part's surface (metres) holds it.
pub const HOLD_DISTANCE_M: f32 = 0.05;

/// Measures how close the hands come to the primary part at a given state.
pub struct HandPartDistance<'a> {
    skeleton: &'a Skeleton,
    object: &'a ArticulatedObject,
    part_bvh: Bvh,
}

impl<'a> HandPartDistance<'a> {
    pub fn new(skeleton: &'a Skeleton, object: &'a ArticulatedObject) -> Result<Self> {
        Ok(Self { skeleton, object, part_bvh: Bvh::build(&object.primary().mesh)? })
    }

    /// Distance (metres) from the nearest hand effector of `pose` to the part's surface with
    /// the part at `state`. Fails only where the pose is too far from the part for an f32
    /// distance (a validated request never gets there).
    pub fn distance(&self, pose: &Pose, state: f32) -> Result<f32> {
        let effectors = forward_kinematics(self.skeleton, pose).hand_effectors(self.skeleton);
        self.distance_from(&effectors, state)
    }

    fn distance_from(&self, effectors: &[Vec3], state: f32) -> Result<f32> {
        let o = self.object;
        let part_from_world = o
            .world_from_part(
                o.primary_part,
                &ObjectState::from_joint_value(o.primary().joint.kind, state),
            )
            .inverse();
        effectors.iter().try_fold(f32::INFINITY, |nearest, p| {
            let hit = self.part_bvh.closest_point(part_from_world.transform_point3(*p))?;
            Ok(nearest.min(hit.distance * o.placement.scale))
        })
    }
}

/// One frame of the coupling, shared by [`couple_states`] and the hand reach (whose poses
/// change between frames, so it steps itself): a held part moves towards the intended state, no
/// faster than the intended trajectory's fastest frame-to-frame step, within its limits; an
/// unheld part stays where it is.
#[derive(Clone, Copy, Debug)]
pub struct CoupleStep {
    limits: (f32, f32),
    max_rate: f32,
}

impl CoupleStep {
    pub fn new(object: &ArticulatedObject, intended: &[f32]) -> Self {
        let max_rate = intended.windows(2).map(|w| (w[1] - w[0]).abs()).fold(0.0f32, f32::max);
        Self { limits: object.primary().joint.limits, max_rate }
    }

    /// Where the part starts: the intended first state, within its limits.
    pub fn start(&self, intended: f32) -> f32 {
        intended.clamp(self.limits.0, self.limits.1)
    }

    /// The next state from `state`, towards `intended`, if `held`.
    pub fn next(&self, state: f32, intended: f32, held: bool) -> f32 {
        if !held {
            return state;
        }
        let (lo, hi) = self.limits;
        (state + (intended.clamp(lo, hi) - state).clamp(-self.max_rate, self.max_rate))
            .clamp(lo, hi)
    }
}

/// The coupled state trajectory for `poses` given the intended one (same length).
pub fn couple_states(
    measure: &HandPartDistance,
    poses: &[Pose],
    intended: &[f32],
) -> Result<Vec<f32>> {
    assert_eq!(poses.len(), intended.len(), "one state per pose");
    let Some(&first) = intended.first() else { return Ok(Vec::new()) };
    let step = CoupleStep::new(measure.object, intended);
    let mut out = Vec::with_capacity(intended.len());
    let mut state = step.start(first);
    out.push(state);
    for (pose, &target) in poses.iter().zip(intended).skip(1) {
        state = step.next(state, target, measure.distance(pose, state)? <= HOLD_DISTANCE_M);
        out.push(state);
    }
    Ok(out)
}

/// Share of the part's travel (sum of |Δstate|) that happens on frames where no hand is within
/// [`HOLD_DISTANCE_M`] of the part, measured at the frame's start state; 0 when it never moves.
pub fn unheld_travel_fraction(
    measure: &HandPartDistance,
    poses: &[Pose],
    states: &[f32],
) -> Result<f32> {
    let (mut total, mut unheld) = (0.0f64, 0.0f64);
    for i in 1..states.len().min(poses.len()) {
        let step = (states[i] - states[i - 1]).abs() as f64;
        if step == 0.0 {
            continue;
        }
        total += step;
        if measure.distance(&poses[i], states[i - 1])? > HOLD_DISTANCE_M {
            unheld += step;
        }
    }
    Ok(if total > 0.0 { (unheld / total) as f32 } else { 0.0 })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::rig::tests::test_rig;
    use crate::data::synth::{sample_interaction, Split};

    fn synthetic() -> (Skeleton, crate::data::sequence::MotionSequence, ArticulatedObject) {
        let rig = test_rig();
        let limits = crate::data::limits::JointLimits::new(&rig);
        for seed in 0..12 {
            let (seq, object) =
                sample_interaction(&rig, &limits, "t".into(), seed, Split::Train).unwrap();
            if seq.action == crate::data::sequence::Action::Open {
                return (rig.skeleton.clone(), seq, object);
            }
        }
        panic!("no opening among the first synthetic interactions");
    }

    /// On recorded motion, where the hand drives the part, coupling keeps the recorded states
    /// (up to the few frames the hand is just past 5 cm) and the unheld share is small.
    #[test]
    fn recorded_motion_is_kept() {
        let (skeleton, seq, object) = synthetic();
        let m = HandPartDistance::new(&skeleton, &object).unwrap();
        let coupled = couple_states(&m, &seq.poses, &seq.object_states).unwrap();
        let (lo, hi) = object.primary().joint.limits;
        let range = hi - lo;
        let end_diff = (coupled.last().unwrap() - seq.object_states.last().unwrap()).abs();
        assert!(end_diff < 0.1 * range, "final state moved by {end_diff} of range {range}");
        assert!(unheld_travel_fraction(&m, &seq.poses, &seq.object_states).unwrap() < 0.15);
        assert!(unheld_travel_fraction(&m, &seq.poses, &coupled).unwrap() < 0.05);
    }

    /// A part that moves while the body stands far away is frozen, and its unheld share is 1.
    #[test]
    fn a_part_moving_without_a_hand_stays_put() {
        let (skeleton, seq, object) = synthetic();
        let m = HandPartDistance::new(&skeleton, &object).unwrap();
        let far: Vec<Pose> = seq
            .poses
            .iter()
            .map(|p| Pose {
                root_translation: p.root_translation + Vec3::new(5.0, 0.0, 5.0),
                ..p.clone()
            })
            .collect();
        let (lo, hi) = object.primary().joint.limits;
        let swing: Vec<f32> =
            (0..far.len()).map(|i| lo + (hi - lo) * i as f32 / (far.len() - 1) as f32).collect();
        assert!((unheld_travel_fraction(&m, &far, &swing).unwrap() - 1.0).abs() < 1e-6);
        let coupled = couple_states(&m, &far, &swing).unwrap();
        assert!(coupled.iter().all(|&s| s == coupled[0]), "the part moved without a hand");
    }
}
