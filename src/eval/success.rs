//! Task success of generated interactions, from the motion alone: the labeller measures, per
//! frame, the exact distance from each hand's effectors to the movable part's surface and the
//! locomotion mask; the object state says how far the part moved.
//!
//! A sample succeeds when all three hold:
//! - **reach**: some frame is an interaction frame (a joint within 0.5 m of the object);
//! - **contact**: a hand's effectors are within [`CONTACT_M`] of the part on at least
//!   [`CONTACT_FRAMES`] frames;
//! - **direction**: the part moves at least [`MOVE_FRACTION`] of its range the requested way
//!   (open: above the start; close: below it);
//! - **held**: at most [`MAX_UNHELD_TRAVEL`] of the part's travel happens on frames where no
//!   hand is within 5 cm of it (`decoding::hand_coupling::unheld_travel_fraction`): a door that
//!   swings open while the hands hang by the body has not been opened by the person.
use serde::Serialize;

use crate::data::labels::Labeller;
use crate::data::sequence::MotionSequence;
use crate::error::Result;
use crate::features::bps::BpsConfig;
use crate::object::ArticulatedObject;
use crate::skeleton::Skeleton;

pub const CONTACT_M: f32 = 0.02;
pub const CONTACT_FRAMES: usize = 6;
pub const MOVE_FRACTION: f32 = 0.25;
pub const MAX_UNHELD_TRAVEL: f32 = 0.2;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    Open,
    Close,
}

#[derive(Clone, Debug, Serialize, serde::Deserialize)]
pub struct SuccessReport {
    pub reach: bool,
    pub contact: bool,
    pub direction: bool,
    /// Share of the part's travel with no hand within 5 cm is at most [`MAX_UNHELD_TRAVEL`].
    #[serde(default = "yes")]
    pub held: bool,
    pub success: bool,
    /// Closest any hand came to the part, metres.
    #[serde(deserialize_with = "crate::eval::f32_or_nan")]
    pub min_hand_distance_m: f32,
    pub contact_frames: usize,
    /// Signed part motion in the requested direction, as a fraction of the part's range.
    #[serde(deserialize_with = "crate::eval::f32_or_nan")]
    pub moved_fraction: f32,
    /// Share of the part's travel with no hand within 5 cm (reports written before it read 0).
    #[serde(default)]
    pub unheld_travel_fraction: f32,
    pub interaction_frames: usize,
}

fn yes() -> bool {
    true
}

pub fn measure(
    skeleton: &Skeleton,
    object: &ArticulatedObject,
    seq: &MotionSequence,
    direction: Direction,
) -> Result<SuccessReport> {
    let labels = Labeller::new(
        skeleton,
        Some(object),
        &BpsConfig { num_points: 16, ..BpsConfig::default() },
    )?
    .label(seq)?;
    let per_frame: Vec<f32> = labels.hand_part_distance.iter().map(|h| h[0].min(h[1])).collect();
    let min_hand = per_frame.iter().copied().fold(f32::INFINITY, f32::min);
    let contact_frames = per_frame.iter().filter(|&&d| d <= CONTACT_M).count();
    let interaction_frames = labels.locomotion.iter().filter(|l| !**l).count();
    let (lo, hi) = object.primary().joint.limits;
    let range = (hi - lo).max(1e-6);
    let s0 = seq.object_states[0];
    let moved = match direction {
        Direction::Open => seq.object_states.iter().copied().fold(f32::MIN, f32::max) - s0,
        Direction::Close => s0 - seq.object_states.iter().copied().fold(f32::MAX, f32::min),
    } / range;
    let hands = crate::decoding::hand_coupling::HandPartDistance::new(skeleton, object)?;
    let unheld = crate::decoding::hand_coupling::unheld_travel_fraction(
        &hands,
        &seq.poses,
        &seq.object_states,
    )?;
    let (reach, contact, dir, held) = (
        interaction_frames > 0,
        contact_frames >= CONTACT_FRAMES,
        moved >= MOVE_FRACTION,
        unheld <= MAX_UNHELD_TRAVEL,
    );
    Ok(SuccessReport {
        reach,
        contact,
        direction: dir,
        held,
        success: reach && contact && dir && held,
        min_hand_distance_m: min_hand,
        contact_frames,
        moved_fraction: moved,
        unheld_travel_fraction: unheld,
        interaction_frames,
    })
}

/// 16 prompts worded unlike the training templates (imperatives, other verbs and nouns, the
/// hand named differently), four per training object in the same roles as
/// [`acceptance_prompts`]: open right, open left, open with both hands, close right from 70 %.
pub fn paraphrase_prompts() -> Vec<(&'static str, String, Direction, f32)> {
    let rows: [(&str, [&str; 4]); 4] = [
        (
            "drawer",
            [
                "pull the drawer out using your right hand",
                "slide the drawer open with the left hand",
                "go to the drawer and pull it open with both hands",
                "push the drawer shut with your right hand",
            ],
        ),
        (
            "microwave",
            [
                "swing the microwave door open with your right hand",
                "use the left hand to open up the microwave",
                "step up to the microwave and open its door with both hands",
                "shut the microwave door using the right hand",
            ],
        ),
        (
            "refrigerator",
            [
                "swing the fridge door open with your right hand",
                "pull the refrigerator door open with your left hand",
                "approach the refrigerator and open it using both hands",
                "push the fridge door closed with your right hand",
            ],
        ),
        (
            "washing_machine",
            [
                "open the washer door with your right hand",
                "with the left hand, pull the washing machine door open",
                "walk up to the washer and open its door with both hands",
                "shut the washer door with your right hand",
            ],
        ),
    ];
    let mut v = Vec::new();
    for (obj, prompts) in rows {
        for (k, p) in prompts.into_iter().enumerate() {
            let (direction, start) =
                if k == 3 { (Direction::Close, 0.7) } else { (Direction::Open, 0.0) };
            v.push((obj, p.to_string(), direction, start));
        }
    }
    v
}

/// The 16 acceptance prompts: four per training object (open right, open left, walk-up-and-open
/// with both hands, close right from 70 % open). `(object, prompt, direction, start fraction)`.
pub fn acceptance_prompts() -> Vec<(&'static str, String, Direction, f32)> {
    let mut v = Vec::new();
    for (obj, phrase) in [
        ("drawer", "the drawer"),
        ("microwave", "the microwave"),
        ("refrigerator", "the fridge"),
        ("washing_machine", "the washing machine"),
    ] {
        v.push((obj, format!("a person opens {phrase} with the right hand"), Direction::Open, 0.0));
        v.push((
            obj,
            format!("a person opening {phrase} with the left hand"),
            Direction::Open,
            0.0,
        ));
        v.push((
            obj,
            format!("a person walks over and opens {phrase} with both hands"),
            Direction::Open,
            0.0,
        ));
        v.push((
            obj,
            format!("a person closes {phrase} with the right hand"),
            Direction::Close,
            0.7,
        ));
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::synth::{sample_interaction, Split};
    use giraf_core::test_support::test_rig;

    /// The synthetic ground truth succeeds on its own task; the same motion with a frozen part
    /// fails the direction check, and a body kept far away fails reach and contact.
    #[test]
    fn ground_truth_succeeds_and_broken_motion_fails() {
        let rig = test_rig();
        let limits = crate::data::limits::JointLimits::new(&rig);
        let mut found = false;
        for seed in 0..12 {
            let (seq, obj) =
                sample_interaction(&rig, &limits, "t".into(), seed, Split::Train).unwrap();
            if seq.action != crate::data::sequence::Action::Open {
                continue;
            }
            found = true;
            let r = measure(&rig.skeleton, &obj, &seq, Direction::Open).unwrap();
            assert!(r.success, "{r:?}");
            let mut frozen = seq.clone();
            frozen.object_states.iter_mut().for_each(|s| *s = 0.0);
            assert!(!measure(&rig.skeleton, &obj, &frozen, Direction::Open).unwrap().direction);
            assert!(!measure(&rig.skeleton, &obj, &seq, Direction::Close).unwrap().direction);
            let mut away = seq.clone();
            for p in &mut away.poses {
                p.root_translation.x += 20.0;
            }
            let a = measure(&rig.skeleton, &obj, &away, Direction::Open).unwrap();
            assert!(!a.reach && !a.contact && !a.success, "{a:?}");
            break;
        }
        assert!(found, "no open sequence among the seeds");
        assert_eq!(acceptance_prompts().len(), 16);
    }
}
