//! Sampling synthetic sequences: which object (and its shape, size and placement), which
//! action, which hand(s), how the person walks in, and pure locomotion clips — all from one
//! seed per sequence, so any corpus entry can be regenerated alone.
use glam::Vec2;
use serde::{Deserialize, Serialize};

use super::gait::{solve, BodyStyle};
use super::interaction::{synthesize, InteractionSpec};
use super::limits::JointLimits;
use super::rig::Rig;
use super::sequence::{Action, HandUse, MotionSequence, ObjectSpec, Provenance, Segment, FPS};
use super::text::{interaction_text, locomotion_text};
use super::trajectory::{facing, heading_of, Facing, GaitKind, RootPlan};
use crate::error::Result;
use crate::object::CATEGORIES;
use crate::object::{ArticulatedObject, CatalogParams, ObjectCategory, Placement};
use crate::rng::SplitMix64;

/// Which distribution of shapes, sizes and placements to draw from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Split {
    Train,
    Val,
    /// Unseen placements and scales, and the held-out closet.
    Test,
}

impl Split {
    pub fn name(self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Val => "val",
            Split::Test => "test",
        }
    }
}

/// Object scales of the train/val distribution; test draws outside it.
pub const TRAIN_SCALE_RANGE: (f32, f32) = (0.92, 1.08);
pub const TEST_SCALE_RANGES: [(f32, f32); 2] = [(0.82, 0.9), (1.1, 1.18)];
/// Distance of the object from the world origin (train: near, test: farther).
pub const TRAIN_PLACEMENT_RADIUS: (f32, f32) = (0.0, 1.5);
pub const TEST_PLACEMENT_RADIUS: (f32, f32) = (1.8, 3.0);

/// Draws a catalog object for `split`. Held-out categories (the closet) only appear in the test
/// split, where each is drawn twice as often as a seen one (the paper's closet share).
pub fn sample_object(
    rng: &mut SplitMix64,
    split: Split,
) -> (ObjectCategory, CatalogParams, Placement) {
    use ObjectCategory::*;
    let seen = CATEGORIES.iter().filter(|c| !c.held_out).map(|c| c.category);
    let held_out = CATEGORIES.iter().filter(|c| c.held_out).map(|c| c.category);
    let cats: Vec<ObjectCategory> = match split {
        Split::Test => seen.chain(held_out.clone()).chain(held_out).collect(),
        _ => seen.collect(),
    };
    let cat = cats[(rng.next_u64() % cats.len() as u64) as usize];
    let mut p = CatalogParams::default_for(cat);
    let jitter = |rng: &mut SplitMix64, v: f32, r: f32| v * (1.0 + rng.uniform(-r, r));
    p.width = jitter(rng, p.width, 0.12);
    p.depth = jitter(rng, p.depth, 0.1);
    p.height = jitter(rng, p.height, 0.08);
    p.scale = match split {
        Split::Test => {
            let r = TEST_SCALE_RANGES[(rng.next_u64() % 2) as usize];
            rng.uniform(r.0, r.1)
        }
        _ => rng.uniform(TRAIN_SCALE_RANGE.0, TRAIN_SCALE_RANGE.1),
    };
    match cat {
        Drawer => {
            p.handle_height = rng.uniform(0.55, p.height - 0.16);
            p.max_opening = p.max_opening.min(p.depth - 0.06);
        }
        Microwave => {
            p.stand_height = rng.uniform(0.8, 1.0);
            p.handle_height = p.stand_height + p.height * 0.5;
        }
        Refrigerator | Closet => p.handle_height = rng.uniform(0.95, 1.2),
        WashingMachine => {
            // The round door (radius from the width) must fit between the floor and the panel.
            let r = (p.width * 0.34).min(0.3);
            let (lo, hi) = (r + 0.045, p.height - 0.135 - r);
            p.handle_height = rng.uniform(0.38, 0.48).clamp(lo, hi.max(lo));
        }
    }
    let (r0, r1) = match split {
        Split::Test => TEST_PLACEMENT_RADIUS,
        _ => TRAIN_PLACEMENT_RADIUS,
    };
    let r = rng.uniform(r0, r1);
    let a = rng.uniform(-std::f32::consts::PI, std::f32::consts::PI);
    let placement = Placement {
        position_xz: [r * a.cos(), r * a.sin()],
        yaw_rad: rng.uniform(-std::f32::consts::PI, std::f32::consts::PI),
        scale: 1.0,
    };
    (cat, p, placement)
}

fn pick<T: Copy>(rng: &mut SplitMix64, xs: &[(T, f32)]) -> T {
    let total: f32 = xs.iter().map(|x| x.1).sum();
    let mut u = rng.uniform(0.0, total);
    for &(x, w) in xs {
        if u < w {
            return x;
        }
        u -= w;
    }
    xs[xs.len() - 1].0
}

/// One synthetic interaction sequence.
pub fn sample_interaction(
    rig: &Rig,
    limits: &JointLimits,
    id: String,
    seed: u64,
    split: Split,
) -> Result<(MotionSequence, ArticulatedObject)> {
    let mut rng = SplitMix64::new(seed);
    let (cat, params, placement) = sample_object(&mut rng, split);
    let mut object = ArticulatedObject::from_catalog(cat, &params)?;
    object.placement = placement;
    let action = pick(
        &mut rng,
        &[
            (Action::Open, 3.0),
            (Action::Close, 2.0),
            (Action::OpenClose, 2.0),
            (Action::TakeOut, 1.5),
            (Action::PutIn, 1.5),
        ],
    );
    let hands =
        pick(&mut rng, &[(HandUse::Right, 0.45), (HandUse::Left, 0.35), (HandUse::Both, 0.2)]);
    let gait = pick(
        &mut rng,
        &[(GaitKind::Walk, 0.85), (GaitKind::Jog, 0.1), (GaitKind::CrouchWalk, 0.05)],
    );
    let (v0, v1) = gait.speed_range();
    let (lo, hi) = object.primary().joint.limits;
    let spec = InteractionSpec {
        action,
        hands,
        start_distance: rng.uniform(1.2, 4.0),
        start_angle: rng.uniform(-1.2, 1.2),
        start_heading_offset: rng.uniform(-0.8, 0.8),
        gait,
        speed: rng.uniform(v0, v1),
        // A closing starts from anywhere between a third open and fully open (people close
        // half-open drawers too); an opening goes at least 60 % of the way.
        open_value: lo
            + (hi - lo)
                * if action == Action::Close {
                    rng.uniform(0.3, 1.0)
                } else {
                    rng.uniform(0.6, 1.0)
                },
        initial_value: 0.0,
        move_secs: rng.uniform(1.1, 1.9),
        stand_distance: rng.uniform(0.4, 0.5),
        step_back: rng.next_f64() < 0.6,
    };
    let style = BodyStyle::sample(&mut rng);
    let syn = synthesize(rig, limits, &object, &spec, &style, &mut rng)?;
    let text = interaction_text(&mut rng, action, cat.name(), hands, spec.start_distance > 2.0);
    let seg = syn
        .segments
        .iter()
        .find(|g| g.start <= syn.worst_leg_frame && syn.worst_leg_frame < g.end)
        .map(|g| g.label.as_str())
        .unwrap_or("");
    let detail = format!(
        "action={} hands={} gait={} max_leg_error_m={:.4} (frame {} {seg}) max_hand_error_m={:.4}",
        action.name(),
        hands.name(),
        gait.name(),
        syn.max_leg_error_m,
        syn.worst_leg_frame,
        syn.max_hand_error_m
    );
    let seq = MotionSequence {
        id,
        fps: FPS,
        poses: syn.poses,
        object: Some((ObjectSpec::catalog(cat, params), placement)),
        object_states: syn.object_states,
        text,
        action,
        hands,
        hand_contact: syn.hand_contact,
        foot_contact: syn.foot_contact,
        segments: syn.segments,
        provenance: Provenance { generator: "synth".into(), seed, parent: None, detail },
    };
    Ok((seq, object))
}

/// Seconds a locomotion clip ends standing (scene locomotion and free locomotion alike). Long
/// enough that the second and later windows of a generation see what comes after the walk —
/// standing there — as often as the first: with the ~0.5 s it was, a clip "walk to the fridge
/// and stop" was shorter than two windows, its second window was never trained, and the network
/// walked back off or opened the door in it.
pub const STAND_AFTER_S: (f32, f32) = (3.0, 6.0);

/// The kinds of locomotion near an untouched object (keys of
/// `text::SCENE_LOCOMOTION_TEMPLATES`) and how often each is drawn. Walking up and stopping
/// is what people ask for most (the hard set's walking prompts are half stops).
/// Share of the walks past that start in front of the object, facing it — where every
/// generation starts (the others start to one side, already walking across). Without them a
/// "walk past" from in front had no clip to follow: stage 18 stepped sideways and walked back in
/// its second window (docs/training.md, stage 18).
pub const PAST_FROM_FRONT: f64 = 0.5;

/// Metres from the object's front at which a stop that starts in front stands still first
/// (`sample_scene_locomotion`'s `stops_from_front`): the generations' own start distances
/// (2 m; 3.5 m for the far placements) with room on either side. Stage 26 stopped such walks
/// 1.2-1.4 m out, short of the corpus's 0.55-1.0 m: every stop it had seen started oblique
/// and already walking, 1.6-4.2 m out (docs/training.md, stage 27).
pub const STOP_FROM_FRONT_M: (f32, f32) = (1.5, 3.6);

pub const SCENE_LOCOMOTION_KINDS: &[(&str, f32)] = &[
    ("stop", 0.36),
    ("past", 0.2),
    ("turn_away", 0.14),
    ("back_up", 0.12),
    ("side_step", 0.1),
    ("stand", 0.08),
];

/// One clip of locomotion with an object in the scene that the person never touches (its part
/// keeps its state, closed or open): walking up to it and stopping, walking past it, turning
/// away from it, backing away, stepping sideways in front of it, standing by it. Without these
/// the network had only ever seen an object it was meant to open.
///
/// `stops_from_front` is the share of the stops that start where every generation starts —
/// standing still in front of the object, facing it, [`STOP_FROM_FRONT_M`] out — instead of
/// walking in from an oblique start (0: none, and the clips are the ones corpora had before it
/// existed, byte for byte).
pub fn sample_scene_locomotion(
    rig: &Rig,
    limits: &JointLimits,
    id: String,
    seed: u64,
    split: Split,
    stops_from_front: f64,
) -> Result<(MotionSequence, ArticulatedObject)> {
    use std::f32::consts::PI;
    let mut rng = SplitMix64::new(seed);
    let (cat, params, placement) = sample_object(&mut rng, split);
    let mut object = ArticulatedObject::from_catalog(cat, &params)?;
    object.placement = placement;
    let (lo, hi) = object.primary().joint.limits;
    // Mostly closed; an open part must stay untouched too.
    let state = if rng.next_f64() < 0.75 { lo } else { lo + (hi - lo) * rng.uniform(0.3, 1.0) };
    let kind = pick(&mut rng, SCENE_LOCOMOTION_KINDS);
    let gait = match kind {
        "stop" | "past" => pick(
            &mut rng,
            &[(GaitKind::Walk, 0.8), (GaitKind::Jog, 0.12), (GaitKind::CrouchWalk, 0.08)],
        ),
        _ => GaitKind::Walk,
    };
    let style = BodyStyle::sample(&mut rng);
    // The object's front in the floor plane: its normal, the axis along its face, the centre
    // of the face, half its width (world metres).
    let world_from_base = object.world_from_base();
    let (blo, bhi) = object.base.bounds();
    let to_floor = |v: glam::Vec3| Vec2::new(v.x, v.z);
    let n = to_floor(world_from_base.transform_vector3(glam::Vec3::Z)).normalize();
    let along = Vec2::new(n.y, -n.x);
    let front = to_floor(world_from_base.transform_point3(glam::Vec3::new(
        0.5 * (blo.x + bhi.x),
        0.0,
        bhi.z,
    )));
    let half_width = 0.5 * (bhi.x - blo.x) * placement.scale;
    let face = heading_of(-n);
    let (v0, v1) = gait.speed_range();
    let speed = rng.uniform(v0, v1);
    let look = Some(world_from_base.transform_point3(0.5 * (blo + bhi)));
    let near =
        |rng: &mut SplitMix64| front + n * rng.uniform(0.5, 1.1) + along * rng.uniform(-0.2, 0.2);
    let mut plan;
    // Where a walk past starts ("side" or "front"), for the provenance.
    let mut past_start = "side";
    let mut stop_from_front = false;
    match kind {
        "stop" => {
            if stops_from_front > 0.0 && rng.next_f64() < stops_from_front {
                let start = front
                    + n * rng.uniform(STOP_FROM_FRONT_M.0, STOP_FROM_FRONT_M.1)
                    + along * rng.uniform(-0.3, 0.3);
                plan = RootPlan::start(start, face + rng.uniform(-0.15, 0.15));
                plan.hold(rng.uniform(0.2, 0.8), 0.0, 0.0, look);
                stop_from_front = true;
            } else {
                let dir = Vec2::from_angle(rng.uniform(-1.1, 1.1)).rotate(n);
                let start = front + dir * rng.uniform(1.6, 4.2);
                plan = RootPlan::start(start, heading_of(-dir) + rng.uniform(-0.7, 0.7));
            }
            let stand = front + n * rng.uniform(0.55, 1.0) + along * rng.uniform(-0.25, 0.25);
            plan.walk_to(
                stand,
                face + rng.uniform(-0.15, 0.15),
                gait,
                speed,
                Facing::Forward,
                look,
            );
            plan.hold(rng.uniform(STAND_AFTER_S.0, STAND_AFTER_S.1), 0.0, 0.0, look);
        }
        "past" => {
            let side = if rng.next_f64() < 0.5 { -1.0 } else { 1.0 };
            let off = n * rng.uniform(0.7, 1.8);
            let end = front + off - along * side * (half_width + rng.uniform(1.3, 2.2));
            if rng.next_f64() < PAST_FROM_FRONT {
                // From in front, facing the object as every generation starts: turn towards
                // the far side and walk by. Both ends lie in front of the face, so the straight
                // walk between them never reaches the object.
                let dir = Vec2::from_angle(rng.uniform(-0.8, 0.8)).rotate(n);
                let start = front + dir * rng.uniform(1.4, 3.2);
                plan = RootPlan::start(start, heading_of(-dir) + rng.uniform(-0.3, 0.3));
                plan.hold(rng.uniform(0.2, 0.8), 0.0, 0.0, None);
                let walk = heading_of(end - start);
                plan.turn_to(walk, 0.7, None);
                plan.walk_to(end, walk, gait, speed, Facing::Forward, None);
                past_start = "front";
            } else {
                // From one side, already walking across the front.
                let start = front + off + along * side * (half_width + rng.uniform(0.8, 2.0));
                let walk = heading_of(-along * side);
                plan = RootPlan::start(start, walk + rng.uniform(-0.4, 0.4));
                plan.walk_to(end, walk, gait, speed, Facing::Forward, None);
            }
            plan.hold(rng.uniform(STAND_AFTER_S.0, STAND_AFTER_S.1), 0.0, 0.0, None);
        }
        "turn_away" => {
            plan = RootPlan::start(near(&mut rng), face + rng.uniform(-0.3, 0.3));
            plan.hold(rng.uniform(0.4, 1.0), 0.0, 0.0, look);
            let away = face + PI + rng.uniform(-0.3, 0.3);
            if rng.next_f64() < 0.5 {
                plan.turn_to(away, 1.2, None);
                plan.hold(rng.uniform(STAND_AFTER_S.0, STAND_AFTER_S.1), 0.0, 0.0, None);
            } else {
                plan.turn_to(away, 1.0, None);
                let p = plan.last().pos + facing(away) * rng.uniform(1.0, 2.5);
                plan.walk_to(p, away, GaitKind::Walk, rng.uniform(0.9, 1.3), Facing::Forward, None);
                plan.hold(rng.uniform(STAND_AFTER_S.0, STAND_AFTER_S.1), 0.0, 0.0, None);
            }
        }
        "back_up" => {
            let start = near(&mut rng);
            let h = face + rng.uniform(-0.2, 0.2);
            plan = RootPlan::start(start, h);
            plan.hold(rng.uniform(0.4, 1.0), 0.0, 0.0, look);
            let back = start + n * rng.uniform(0.8, 1.6);
            plan.walk_to(back, h, GaitKind::Shuffle, rng.uniform(0.4, 0.6), Facing::Fixed(h), look);
            plan.hold(rng.uniform(STAND_AFTER_S.0, STAND_AFTER_S.1), 0.0, 0.0, look);
        }
        "side_step" => {
            let start = near(&mut rng);
            let h = face + rng.uniform(-0.2, 0.2);
            plan = RootPlan::start(start, h);
            plan.hold(rng.uniform(0.3, 0.8), 0.0, 0.0, look);
            let sign = if rng.next_f64() < 0.5 { -1.0 } else { 1.0 };
            let to = start + along * sign * rng.uniform(0.6, 1.4);
            plan.walk_to(to, h, GaitKind::Shuffle, rng.uniform(0.4, 0.6), Facing::Fixed(h), look);
            plan.hold(rng.uniform(STAND_AFTER_S.0, STAND_AFTER_S.1), 0.0, 0.0, look);
        }
        _ => {
            plan = RootPlan::start(near(&mut rng), face + rng.uniform(-0.3, 0.3));
            plan.hold(rng.uniform(STAND_AFTER_S.0 + 3.0, STAND_AFTER_S.1 + 3.0), 0.0, 0.0, look);
        }
    }
    let motion = solve(rig, limits, &plan, &style);
    let frames = motion.poses.len();
    let text = super::text::scene_locomotion_text(&mut rng, kind, gait, cat.name());
    Ok((
        MotionSequence {
            id,
            fps: FPS,
            poses: motion.poses,
            object: Some((ObjectSpec::catalog(cat, params), placement)),
            object_states: vec![state; frames],
            text,
            action: Action::Locomotion,
            hands: HandUse::None,
            hand_contact: vec![[false; 2]; frames],
            foot_contact: motion.foot_contact,
            segments: vec![Segment { start: 0, end: frames, label: format!("scene_{kind}") }],
            provenance: Provenance {
                generator: "synth".into(),
                seed,
                parent: None,
                detail: format!(
                    "scene locomotion kind={kind} gait={} max_leg_error_m={:.4}{}",
                    gait.name(),
                    motion.max_leg_error_m,
                    match kind {
                        "past" => format!(" from={past_start}"),
                        "stop" if stop_from_front => " from=front".to_string(),
                        _ => String::new(),
                    }
                ),
            },
        },
        object,
    ))
}

/// One synthetic locomotion clip (BABEL-like): a few legs of walking, jogging, running,
/// crouch-walking, side-stepping, turning and stopping.
pub fn sample_locomotion(
    rig: &Rig,
    limits: &JointLimits,
    id: String,
    seed: u64,
) -> Result<MotionSequence> {
    let mut rng = SplitMix64::new(seed);
    let mut plan = RootPlan::start(
        Vec2::new(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0)),
        rng.uniform(-3.1, 3.1),
    );
    let gait = pick(
        &mut rng,
        &[
            (GaitKind::Walk, 0.5),
            (GaitKind::Jog, 0.2),
            (GaitKind::Run, 0.15),
            (GaitKind::CrouchWalk, 0.15),
        ],
    );
    let style = BodyStyle::sample(&mut rng);
    let kind = pick(
        &mut rng,
        &[("straight", 0.3), ("curve", 0.3), ("turn", 0.15), ("side", 0.15), ("back", 0.1)],
    );
    let (v0, v1) = gait.speed_range();
    let speed = rng.uniform(v0, v1);
    let mut segments = Vec::new();
    let path_text;
    let start = plan.last();
    match kind {
        "straight" | "curve" => {
            let dist = rng.uniform(2.5, 6.0) * if gait == GaitKind::Run { 1.5 } else { 1.0 };
            let bend = if kind == "curve" {
                rng.uniform(0.6, 1.6) * if rng.next_f64() < 0.5 { -1.0 } else { 1.0 }
            } else {
                rng.uniform(-0.15, 0.15)
            };
            let dir = Vec2::from_angle(-bend * 0.5).rotate(facing(start.heading));
            let target = start.pos + dir * dist;
            plan.walk_to(target, start.heading - bend, gait, speed, Facing::Forward, None);
            path_text = if kind == "curve" {
                if bend > 0.0 {
                    " in a curve to the right and stops"
                } else {
                    " in a curve to the left and stops"
                }
            } else {
                [" forward and stops", " straight ahead", " forward, then comes to a stop"]
                    [(rng.next_u64() % 3) as usize]
            };
            if rng.next_f64() < 0.4 {
                let turn = rng.uniform(1.5, 3.1) * if rng.next_f64() < 0.5 { -1.0 } else { 1.0 };
                plan.hold(rng.uniform(0.2, 0.6), 0.0, 0.0, None);
                plan.turn_to(plan.last().heading + turn, 1.0, None);
            }
        }
        "turn" => {
            let turn = rng.uniform(1.5, 3.1) * if rng.next_f64() < 0.5 { -1.0 } else { 1.0 };
            plan.hold(rng.uniform(0.3, 0.8), 0.0, 0.0, None);
            plan.turn_to(start.heading + turn, 1.0, None);
            let h = plan.last().heading;
            plan.walk_to(
                plan.last().pos + facing(h) * rng.uniform(1.5, 3.0),
                h,
                GaitKind::Walk,
                rng.uniform(0.9, 1.4),
                Facing::Forward,
                None,
            );
            path_text = if turn > 0.0 {
                " after turning around to the left"
            } else {
                " after turning around to the right"
            };
        }
        "side" => {
            let f = facing(start.heading);
            let left = Vec2::new(f.y, -f.x);
            let sign = if rng.next_f64() < 0.5 { -1.0 } else { 1.0 };
            plan.walk_to(
                start.pos + left * sign * rng.uniform(1.0, 2.0),
                start.heading,
                GaitKind::Shuffle,
                rng.uniform(0.4, 0.6),
                Facing::Fixed(start.heading),
                None,
            );
            path_text = if sign > 0.0 { " sideways to the left" } else { " sideways to the right" };
        }
        _ => {
            let f = facing(start.heading);
            plan.walk_to(
                start.pos - f * rng.uniform(1.0, 2.0),
                start.heading,
                GaitKind::Shuffle,
                rng.uniform(0.4, 0.6),
                Facing::Fixed(start.heading),
                None,
            );
            path_text = " backwards";
        }
    }
    plan.hold(rng.uniform(STAND_AFTER_S.0, STAND_AFTER_S.1), 0.0, 0.0, None);
    let motion = solve(rig, limits, &plan, &style);
    let n = motion.poses.len();
    segments.push(Segment { start: 0, end: n, label: "locomotion".into() });
    let text_gait = if kind == "side" || kind == "back" { GaitKind::Walk } else { gait };
    let text = locomotion_text(&mut rng, text_gait, path_text);
    Ok(MotionSequence {
        id,
        fps: FPS,
        poses: motion.poses,
        object: None,
        object_states: Vec::new(),
        text,
        action: Action::Locomotion,
        hands: HandUse::None,
        hand_contact: vec![[false; 2]; n],
        foot_contact: motion.foot_contact,
        segments,
        provenance: Provenance {
            generator: "synth".into(),
            seed,
            parent: None,
            detail: format!(
                "locomotion kind={kind} gait={} max_leg_error_m={:.4}",
                gait.name(),
                motion.max_leg_error_m
            ),
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::Body;

    /// Every draw of every split builds a valid catalog object, and the closet is test-only.
    #[test]
    fn sampled_objects_are_valid() {
        for split in [Split::Train, Split::Val, Split::Test] {
            let mut rng = SplitMix64::new(split as u64);
            for _ in 0..1500 {
                let (cat, params, _) = sample_object(&mut rng, split);
                ArticulatedObject::from_catalog(cat, &params)
                    .unwrap_or_else(|e| panic!("{split:?}: {e}"));
                assert!(split == Split::Test || cat != ObjectCategory::Closet);
            }
        }
    }

    /// Scene locomotion: valid sequences with the object present and its part never moving,
    /// every kind drawn, and the stops end in front of the object facing it. (That each does
    /// what its text says, by the hard set's own judge, is tested beside the judge in giraf's
    /// `eval::hard_set`.)
    #[test]
    fn scene_locomotion_leaves_the_part_alone() {
        let rig = crate::data::rig::tests::test_rig();
        let limits = JointLimits::new(&rig);
        let mut kinds = std::collections::HashSet::new();
        let (mut front_pasts, mut front_stops) = (0, 0);
        for seed in 0..80u64 {
            let (seq, obj) =
                sample_scene_locomotion(&rig, &limits, format!("s{seed}"), seed, Split::Train, 0.5)
                    .unwrap();
            seq.validate().unwrap();
            assert!(seq.object.is_some() && seq.action == Action::Locomotion);
            assert!(seq.object_states.iter().all(|s| *s == seq.object_states[0]));
            assert!(seq.hand_contact.iter().all(|c| !c[0] && !c[1]));
            let kind = seq.segments[0].label.clone();
            if seq.provenance.detail.contains("from=front") {
                if kind == "scene_stop" {
                    front_stops += 1;
                    // It stands still first, as a generation's start frame does.
                    let moved =
                        seq.poses[0].root_translation.distance(seq.poses[3].root_translation);
                    assert!(moved < 0.02, "{}: a front stop moves {moved} m at once", seq.id);
                } else {
                    front_pasts += 1;
                }
                // It starts facing the object, 1.4 m or more out.
                let start = seq.poses[0].root_translation;
                let [ox, oz] = obj.placement.position_xz;
                let d = (start.x - ox).hypot(start.z - oz);
                assert!(d > 1.4, "{}: starts {d} m from the object", seq.id);
            }
            kinds.insert(kind);
        }
        assert!(kinds.len() >= 5, "{kinds:?}");
        assert!(front_pasts >= 1, "no walk past from in front in 80 seeds");
        assert!(front_stops >= 1, "no stop from in front in 80 seeds at a share of 0.5");
    }

    #[test]
    fn preview_some_sequences() {
        let bytes =
            std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/body.glb")).unwrap();
        let body = Body::from_glb(&bytes, "body").unwrap();
        let rig = Rig::new(&body.skeleton);
        let limits = JointLimits::new(&rig);
        let mut items = Vec::new();
        for k in 0..6u64 {
            let (seq, obj) =
                sample_interaction(&rig, &limits, format!("s{k}"), 1000 + k, Split::Train).unwrap();
            seq.validate().unwrap();
            eprintln!(
                "{}: {} frames, '{}', {}",
                seq.id,
                seq.num_frames(),
                seq.text,
                seq.provenance.detail
            );
            items.push((seq, Some(obj)));
        }
        let loco = sample_locomotion(&rig, &limits, "l0".into(), 77).unwrap();
        eprintln!(
            "{}: {} frames, '{}', {}",
            loco.id,
            loco.num_frames(),
            loco.text,
            loco.provenance.detail
        );
        items.push((loco, None));
        // Diagnostics: GIRAF_SCAN=1,2,3 prints each seed's IK errors and worst phase;
        // GIRAF_WRITE_PREVIEW=1 writes contact sheets to /tmp.
        if std::env::var("GIRAF_SCAN").is_ok() {
            for k in
                std::env::var("GIRAF_SCAN").unwrap().split(',').map(|x| x.parse::<u64>().unwrap())
            {
                let (seq, _) =
                    sample_interaction(&rig, &limits, format!("s{k}"), 5000 + k, Split::Train)
                        .unwrap();
                eprintln!(
                    "scan {}: {} | {}",
                    seq.id,
                    seq.provenance.detail,
                    seq.object.as_ref().unwrap().0.category()
                );
            }
        }
        if let Ok(path) = std::env::var("GIRAF_WRITE_GRASP") {
            // One large frame per interaction, a third of the way into its first grasp.
            let frames: Vec<_> = items
                .iter()
                .filter(|(s, _)| s.object.is_some())
                .take(3)
                .map(|(s, o)| {
                    let held: Vec<usize> = (0..s.num_frames())
                        .filter(|&i| s.hand_contact[i].iter().any(|c| *c))
                        .collect();
                    let i = held[held.len() / 3];
                    let mut c = s.clone();
                    c.poses = vec![s.poses[i].clone()];
                    c.object_states = vec![s.object_states[i]];
                    c.hand_contact = vec![s.hand_contact[i]];
                    c.foot_contact = vec![s.foot_contact[i]];
                    c.segments = vec![Segment { start: 0, end: 1, label: "grasp".into() }];
                    (c, o.clone())
                })
                .collect();
            crate::data::preview::write_contact_sheet(&path, &body, &frames, 1, (700, 800))
                .unwrap();
        }
        if std::env::var("GIRAF_WRITE_PREVIEW").is_ok() {
            crate::data::preview::write_contact_sheet(
                "/tmp/giraf_preview.png",
                &body,
                &items,
                8,
                (160, 200),
            )
            .unwrap();
            // Close-ups of the interaction part.
            let close: Vec<_> = items
                .iter()
                .filter(|(s, _)| s.object.is_some())
                .map(|(s, o)| {
                    let start = s
                        .segments
                        .iter()
                        .find(|g| g.label == "reach")
                        .map(|g| g.start.saturating_sub(5))
                        .unwrap_or(0);
                    let mut c = s.clone();
                    let r = start..s.num_frames();
                    c.poses = s.poses[r.clone()].to_vec();
                    c.object_states = s.object_states[r.clone()].to_vec();
                    c.hand_contact = s.hand_contact[r.clone()].to_vec();
                    c.foot_contact = s.foot_contact[r.clone()].to_vec();
                    c.segments = s
                        .segments
                        .iter()
                        .filter(|g| g.end > start)
                        .map(|g| Segment {
                            start: g.start.max(start) - start,
                            end: g.end - start,
                            label: g.label.clone(),
                        })
                        .collect();
                    (c, o.clone())
                })
                .collect();
            crate::data::preview::write_contact_sheet(
                "/tmp/giraf_close.png",
                &body,
                &close,
                6,
                (220, 260),
            )
            .unwrap();
        }
    }
}
