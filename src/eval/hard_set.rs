//! The harder test set: 44 prompts worded unlike the training templates, each with its own
//! scene, in four categories — walking with an object present (the part must stay put and the
//! body do what the text says), closings from several open states, compounds over 3–4 windows
//! (open then close, take out, put in), and openings at placements, yaws and scales off the
//! training distribution with a named hand. `giraf eval success --prompts hard` samples each
//! with three seeds and judges it with [`judge`]; the criteria are the constants below.
use glam::Vec3;
use serde::Serialize;

use crate::data::labels::Labeller;
use crate::data::sequence::MotionSequence;
use crate::error::Result;
use crate::eval::acceptance::{generate, DecoderCorrections};
use crate::eval::success::{self, Direction, CONTACT_FRAMES, CONTACT_M, MAX_UNHELD_TRAVEL};
use crate::features::bps::BpsConfig;
use crate::generate::{Decoding, Generated};
use crate::generator::{Generation, Generator};
use crate::object::ArticulatedObject;
use crate::request::{PlacementRequest, Request};
use crate::skeleton::{Hand, Pose, Skeleton};
use crate::text::TextEncoder;

/// A walking prompt fails if the part moves more than this share of its range.
pub const STILL_PART_FRACTION: f32 = 0.1;
/// "Stop in front": the pelvis ends this far from the object's front (metres)…
pub const STOP_DISTANCE_M: (f32, f32) = (0.4, 1.2);
/// …facing it within this many degrees…
pub const STOP_FACING_DEG: f32 = 30.0;
/// …no farther to either side of its centre than half its width plus this (metres)…
pub const STOP_LATERAL_MARGIN_M: f32 = 0.5;
/// …and moving less than this over the last second (metres, horizontal).
pub const STILL_END_M: f32 = 0.05;
/// "Walk past": the pelvis ends at least this far beyond the object's side (metres).
pub const PAST_SIDE_M: f32 = 1.0;
/// "Turn away": the body ends facing away from the object within this many degrees.
pub const AWAY_DEG: f32 = 45.0;
/// "Back up": the pelvis ends at least this much farther from the front than it started.
pub const BACK_UP_M: f32 = 0.5;
/// "Walk and stand": the pelvis ends at least this far from where it started.
pub const WALKED_M: f32 = 0.5;
/// A closing (alone or in a compound) must end within this share of the range from closed.
pub const CLOSED_FRACTION: f32 = 0.2;
/// A named hand does the work when it is the nearer one on more than this share of the frames
/// where the part moves.
pub const NAMED_HAND_SHARE: f32 = 0.5;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Category {
    Walking,
    Closing,
    Compound,
    Opening,
}

impl Category {
    pub const ALL: [Category; 4] =
        [Category::Walking, Category::Closing, Category::Compound, Category::Opening];

    pub fn from_name(name: &str) -> Result<Self> {
        Self::ALL.into_iter().find(|c| c.name() == name).ok_or_else(|| {
            crate::error::Error::invalid(format!(
                "hard-set category {name:?}: expected walking, closing, compound or opening"
            ))
        })
    }

    pub fn name(self) -> &'static str {
        match self {
            Category::Walking => "walking",
            Category::Closing => "closing",
            Category::Compound => "compound",
            Category::Opening => "opening",
        }
    }
}

/// What the prompt asks for, as [`judge`] checks it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Task {
    Open,
    Close,
    /// Open, then close again (take out and put in are judged the same way).
    OpenThenClose,
    StopInFront,
    WalkPast,
    TurnAway,
    BackUp,
    /// Walk some way and stand still, the object ahead untouched.
    WalkAndStand,
}

/// One prompt and its scene.
#[derive(Clone, Debug, Serialize)]
pub struct HardPrompt {
    pub category: Category,
    pub task: Task,
    pub object: &'static str,
    pub prompt: &'static str,
    /// The part's start state as a fraction of its range.
    pub start_fraction: f32,
    pub x: f32,
    pub z: f32,
    pub yaw_deg: f32,
    pub scale: f32,
    /// Metres from the object's front to the person at the start, who faces it.
    pub distance: f32,
    pub windows: usize,
    /// The hand the prompt names, if one.
    pub hand: Option<Hand>,
}

impl HardPrompt {
    /// The request of seed `seed`.
    pub fn request(
        &self,
        seed: u64,
        steps: Option<usize>,
        guidance: Option<f32>,
    ) -> Result<Request> {
        let category = crate::object::ObjectCategory::from_name(self.object)?;
        let (lo, hi) = ArticulatedObject::from_catalog(
            category,
            &crate::object::CatalogParams::default_for(category),
        )?
        .primary()
        .joint
        .limits;
        Ok(Request {
            prompt: self.prompt.into(),
            object: self.object.into(),
            placement: PlacementRequest { x: self.x, z: self.z, yaw_deg: self.yaw_deg },
            scale: self.scale,
            state: lo + (hi - lo) * self.start_fraction,
            distance: self.distance,
            seed,
            steps,
            windows: self.windows,
            guidance,
            ..Request::default()
        })
    }
}

/// The 44 prompts.
pub fn hard_prompts() -> Vec<HardPrompt> {
    use Category::*;
    use Task::*;
    let p = |category, task, object, prompt, start_fraction, windows| HardPrompt {
        category,
        task,
        object,
        prompt,
        start_fraction,
        x: 0.0,
        z: 0.0,
        yaw_deg: 0.0,
        scale: 1.0,
        distance: 2.0,
        windows,
        hand: None,
    };
    let at = |h: HardPrompt, x: f32, z: f32, yaw_deg: f32, scale: f32| HardPrompt {
        x,
        z,
        yaw_deg,
        scale,
        ..h
    };
    let far = |h: HardPrompt, distance: f32| HardPrompt { distance, ..h };
    let hand = |h: HardPrompt, hand: Hand| HardPrompt { hand: Some(hand), ..h };
    let (l, r) = (Hand::Left, Hand::Right);
    vec![
        // Walking with the object present: the part must not move.
        p(Walking, StopInFront, "refrigerator", "walk to the fridge and stop", 0.0, 2),
        p(Walking, StopInFront, "microwave", "go up to the microwave and stand there", 0.0, 2),
        p(
            Walking,
            StopInFront,
            "drawer",
            "walk over to the chest of drawers and wait in front of it",
            0.0,
            2,
        ),
        p(
            Walking,
            StopInFront,
            "washing_machine",
            "approach the washer and stop in front of it",
            0.0,
            2,
        ),
        p(Walking, StopInFront, "closet", "walk up to the wardrobe and halt", 0.0, 2),
        p(
            Walking,
            StopInFront,
            "refrigerator",
            "walk to the open fridge and just stand there",
            0.6,
            2,
        ),
        at(
            p(Walking, StopInFront, "microwave", "head over to the microwave and stop", 0.0, 2),
            0.5,
            -0.5,
            60.0,
            1.0,
        ),
        far(
            p(
                Walking,
                StopInFront,
                "drawer",
                "jog to the drawers and stop in front of them",
                0.0,
                2,
            ),
            3.5,
        ),
        p(Walking, WalkPast, "refrigerator", "walk past the fridge", 0.0, 2),
        p(Walking, WalkPast, "microwave", "stroll by the microwave without stopping", 0.0, 2),
        p(
            Walking,
            WalkPast,
            "washing_machine",
            "walk past the washing machine to the other side",
            0.0,
            2,
        ),
        p(Walking, WalkPast, "closet", "keep walking past the wardrobe", 0.0, 2),
        far(p(Walking, TurnAway, "refrigerator", "turn away from the fridge", 0.0, 2), 0.8),
        far(p(Walking, TurnAway, "microwave", "turn your back to the microwave", 0.0, 2), 0.8),
        far(
            p(Walking, TurnAway, "drawer", "turn around so you face away from the drawer", 0.0, 2),
            0.8,
        ),
        far(
            p(Walking, BackUp, "washing_machine", "take a few steps back from the washer", 0.0, 2),
            0.6,
        ),
        far(p(Walking, BackUp, "refrigerator", "back away from the refrigerator", 0.3, 2), 0.6),
        far(
            p(
                Walking,
                WalkAndStand,
                "microwave",
                "walk forward a few steps and stand still",
                0.0,
                2,
            ),
            3.0,
        ),
        // Closings from several open states.
        p(Closing, Close, "drawer", "shut the drawer", 1.0, 2),
        hand(
            p(
                Closing,
                Close,
                "drawer",
                "push the half-open drawer closed with your left hand",
                0.5,
                2,
            ),
            l,
        ),
        p(Closing, Close, "refrigerator", "close the refrigerator door", 1.0, 2),
        hand(
            p(
                Closing,
                Close,
                "refrigerator",
                "swing the fridge door shut using the right hand",
                0.5,
                2,
            ),
            r,
        ),
        p(Closing, Close, "microwave", "close the microwave", 0.8, 2),
        hand(
            p(
                Closing,
                Close,
                "microwave",
                "push the microwave door closed with your left hand",
                0.4,
                2,
            ),
            l,
        ),
        hand(
            p(
                Closing,
                Close,
                "washing_machine",
                "close the washing machine door with the right hand",
                1.0,
                2,
            ),
            r,
        ),
        p(Closing, Close, "washing_machine", "shut the washer", 0.6, 2),
        hand(p(Closing, Close, "closet", "close the wardrobe door with your left hand", 0.9, 2), l),
        p(Closing, Close, "closet", "push the closet door shut", 0.5, 2),
        // Compounds over several windows.
        p(
            Compound,
            OpenThenClose,
            "microwave",
            "open the microwave and then close it again",
            0.0,
            4,
        ),
        p(
            Compound,
            OpenThenClose,
            "refrigerator",
            "open the fridge, wait a moment, then shut it",
            0.0,
            4,
        ),
        p(Compound, OpenThenClose, "drawer", "pull the drawer out and push it back in", 0.0, 3),
        hand(
            p(
                Compound,
                OpenThenClose,
                "washing_machine",
                "open the washer door with your left hand and close it afterwards",
                0.0,
                4,
            ),
            l,
        ),
        p(Compound, OpenThenClose, "refrigerator", "get a drink out of the fridge", 0.0, 4),
        p(Compound, OpenThenClose, "microwave", "take your food out of the microwave", 0.0, 4),
        p(Compound, OpenThenClose, "drawer", "put something away in the drawer", 0.0, 3),
        p(Compound, OpenThenClose, "closet", "open the wardrobe and close it again", 0.0, 4),
        // Openings off the training placements and scales, the hand named.
        hand(
            at(
                p(Opening, Open, "drawer", "pull the drawer open with your right hand", 0.0, 2),
                0.0,
                0.0,
                90.0,
                0.9,
            ),
            r,
        ),
        hand(
            at(
                p(Opening, Open, "microwave", "open the microwave using your left hand", 0.0, 2),
                1.5,
                0.0,
                -45.0,
                1.0,
            ),
            l,
        ),
        hand(
            far(
                at(
                    p(
                        Opening,
                        Open,
                        "refrigerator",
                        "walk over to the fridge and open it with the right hand",
                        0.0,
                        2,
                    ),
                    0.0,
                    0.0,
                    135.0,
                    1.1,
                ),
                3.5,
            ),
            r,
        ),
        at(
            p(Opening, Open, "washing_machine", "open the washer door", 0.0, 2),
            0.0,
            0.0,
            200.0,
            0.9,
        ),
        hand(
            at(
                p(Opening, Open, "closet", "open the wardrobe with your left hand", 0.0, 2),
                0.0,
                0.0,
                35.0,
                1.0,
            ),
            l,
        ),
        hand(
            at(
                p(
                    Opening,
                    Open,
                    "refrigerator",
                    "open the refrigerator with the left hand",
                    0.0,
                    2,
                ),
                0.0,
                0.0,
                -90.0,
                0.88,
            ),
            l,
        ),
        at(
            p(Opening, Open, "drawer", "slide the drawer open using both hands", 0.0, 2),
            -1.2,
            0.8,
            30.0,
            1.12,
        ),
        hand(
            at(
                p(
                    Opening,
                    Open,
                    "microwave",
                    "pop the microwave open with your right hand",
                    0.0,
                    2,
                ),
                0.0,
                0.0,
                180.0,
                1.12,
            ),
            r,
        ),
    ]
}

/// One named check of a verdict, with the number it compared.
#[derive(Clone, Debug, Serialize)]
pub struct Check {
    pub name: &'static str,
    pub pass: bool,
    pub value: f32,
}

#[derive(Clone, Debug, Serialize)]
pub struct Verdict {
    pub pass: bool,
    pub checks: Vec<Check>,
}

/// Judges a generated clip against what `prompt` asks (the constants above).
pub fn judge(
    skeleton: &Skeleton,
    object: &ArticulatedObject,
    seq: &MotionSequence,
    prompt: &HardPrompt,
) -> Result<Verdict> {
    let mut checks = Vec::new();
    let mut check = |name, pass, value| checks.push(Check { name, pass, value });
    let (lo, hi) = object.primary().joint.limits;
    let range = (hi - lo).max(1e-6);
    let states = &seq.object_states;
    let s0 = states[0];
    let n = seq.num_frames();
    let frac = |s: f32| (s - lo) / range;
    let geometry = SceneGeometry::new(object);
    let root = |i: usize| seq.poses[i].root_translation;
    match prompt.task {
        Task::Open | Task::Close => {
            let direction =
                if prompt.task == Task::Open { Direction::Open } else { Direction::Close };
            let r = success::measure(skeleton, object, seq, direction)?;
            check("reach", r.reach, r.interaction_frames as f32);
            check("contact", r.contact, r.contact_frames as f32);
            check("moved", r.direction, r.moved_fraction);
            check("held", r.held, r.unheld_travel_fraction);
            if prompt.task == Task::Close {
                let end = frac(states[n - 1]);
                check("ends closed", end <= CLOSED_FRACTION, end);
            }
        }
        Task::OpenThenClose => {
            let (peak, top) =
                states
                    .iter()
                    .enumerate()
                    .fold((0, f32::MIN), |b, (i, &s)| if s > b.1 { (i, s) } else { b });
            let end = states[n - 1];
            check("opened", (top - s0) / range >= success::MOVE_FRACTION, (top - s0) / range);
            check(
                "closed after",
                (top - end) / range >= success::MOVE_FRACTION,
                (top - end) / range,
            );
            check("ends closed", frac(end) <= CLOSED_FRACTION, frac(end));
            let hands = hand_distances(skeleton, object, seq)?;
            let touching = |r: std::ops::Range<usize>| {
                hands[r].iter().filter(|d| d[0].min(d[1]) <= CONTACT_M).count()
            };
            let (before, after) = (touching(0..peak + 1), touching(peak..n));
            check("contact opening", before >= CONTACT_FRAMES, before as f32);
            check("contact closing", after >= CONTACT_FRAMES, after as f32);
            let measure = crate::decoding::hand_coupling::HandPartDistance::new(skeleton, object)?;
            let unheld = crate::decoding::hand_coupling::unheld_travel_fraction(
                &measure, &seq.poses, states,
            )?;
            check("held", unheld <= MAX_UNHELD_TRAVEL, unheld);
        }
        walking => {
            let moved = states.iter().map(|s| (s - s0).abs()).fold(0.0, f32::max) / range;
            check("part still", moved < STILL_PART_FRACTION, moved);
            let end = root(n - 1);
            let last_second = (seq.fps.round() as usize).min(n - 1);
            let drift = horizontal(end - root(n - 1 - last_second));
            let (front, lateral) = geometry.front_and_lateral(end);
            let facing = geometry.facing_error_deg(&seq.poses[n - 1]);
            match walking {
                Task::StopInFront => {
                    check(
                        "distance from the front",
                        (STOP_DISTANCE_M.0..=STOP_DISTANCE_M.1).contains(&front),
                        front,
                    );
                    check(
                        "in front",
                        lateral <= geometry.half_width + STOP_LATERAL_MARGIN_M,
                        lateral,
                    );
                    check("facing it", facing <= STOP_FACING_DEG, facing);
                    check("stopped", drift < STILL_END_M, drift);
                }
                Task::WalkPast => {
                    let beyond = lateral - geometry.half_width;
                    check("beyond its side", beyond >= PAST_SIDE_M, beyond);
                }
                Task::TurnAway => check("facing away", facing >= 180.0 - AWAY_DEG, facing),
                Task::BackUp => {
                    let (front0, _) = geometry.front_and_lateral(root(0));
                    check("backed up", front - front0 >= BACK_UP_M, front - front0);
                    check("facing it", facing <= AWAY_DEG, facing);
                }
                _ => {
                    let walked = horizontal(end - root(0));
                    check("walked", walked >= WALKED_M, walked);
                    check("stopped", drift < STILL_END_M, drift);
                }
            }
        }
    }
    if let Some(named) = prompt.hand {
        let hands = hand_distances(skeleton, object, seq)?;
        let moving: Vec<usize> =
            (1..n).filter(|&i| (states[i] - states[i - 1]).abs() > 1e-4 * range).collect();
        let k = named as usize;
        let share = if moving.is_empty() {
            0.0
        } else {
            moving.iter().filter(|&&i| hands[i][k] <= hands[i][1 - k]).count() as f32
                / moving.len() as f32
        };
        check("named hand", share > NAMED_HAND_SHARE, share);
    }
    let pass = checks.iter().all(|c| c.pass);
    Ok(Verdict { pass, checks })
}

/// Per frame, the [left, right] hand's nearest effector distance to the part (metres).
fn hand_distances(
    skeleton: &Skeleton,
    object: &ArticulatedObject,
    seq: &MotionSequence,
) -> Result<Vec<[f32; 2]>> {
    Ok(Labeller::new(
        skeleton,
        Some(object),
        &BpsConfig { num_points: 16, ..BpsConfig::default() },
    )?
    .label(seq)?
    .hand_part_distance)
}

fn horizontal(v: Vec3) -> f32 {
    (v.x * v.x + v.z * v.z).sqrt()
}

/// The object's base as the walking checks see it: its front face, its width and its centre.
struct SceneGeometry {
    base_from_world: glam::Affine3A,
    scale: f32,
    /// Base-local: the front face's z and the centre's x.
    front_z: f32,
    center_x: f32,
    /// Metres.
    half_width: f32,
    center_world: Vec3,
}

impl SceneGeometry {
    fn new(object: &ArticulatedObject) -> Self {
        let (lo, hi) = object.base.bounds();
        let scale = object.placement.scale;
        let world_from_base = object.world_from_base();
        Self {
            base_from_world: world_from_base.inverse(),
            scale,
            front_z: hi.z,
            center_x: 0.5 * (lo.x + hi.x),
            half_width: 0.5 * (hi.x - lo.x) * scale,
            center_world: world_from_base.transform_point3(0.5 * (lo + hi)),
        }
    }

    /// Metres in front of the front face, and to either side of the centre, of world point `p`.
    fn front_and_lateral(&self, p: Vec3) -> (f32, f32) {
        let q = self.base_from_world.transform_point3(p);
        ((q.z - self.front_z) * self.scale, (q.x - self.center_x).abs() * self.scale)
    }

    /// Degrees between the way `pose` faces and the way to the object's centre (0: facing it).
    fn facing_error_deg(&self, pose: &Pose) -> f32 {
        let f = pose.rotations[0] * Vec3::Z;
        let to = self.center_world - pose.root_translation;
        let (a, b) = (f.x.atan2(f.z), to.x.atan2(to.z));
        let d = (a - b).rem_euclid(std::f32::consts::TAU);
        d.min(std::f32::consts::TAU - d).to_degrees()
    }
}

#[derive(Clone, Debug)]
pub struct HardOptions {
    /// Each prompt is sampled with each seed (plus its index).
    pub seeds: Vec<u64>,
    /// Only the prompts of this category (all with `None`).
    pub category: Option<Category>,
    pub steps: Option<usize>,
    pub guidance: Option<f32>,
    pub decoding: Decoding,
}

pub struct HardSample {
    pub index: usize,
    pub prompt: HardPrompt,
    pub request: Request,
    pub generation: Generation,
    pub generated: Generated,
    pub verdict: Verdict,
    pub jitter_m_s2: f32,
}

pub struct HardReport {
    pub options: HardOptions,
    pub samples: Vec<HardSample>,
}

impl HardReport {
    /// (passed, total) in `category`, or overall with `None`.
    pub fn passed(&self, category: Option<Category>) -> (usize, usize) {
        let s: Vec<_> = self
            .samples
            .iter()
            .filter(|s| category.is_none_or(|c| s.prompt.category == c))
            .collect();
        (s.iter().filter(|s| s.verdict.pass).count(), s.len())
    }

    pub fn table_row(s: &HardSample) -> String {
        let failed: Vec<String> = s
            .verdict
            .checks
            .iter()
            .filter(|c| !c.pass)
            .map(|c| format!("{} ({:.2})", c.name, c.value))
            .collect();
        format!(
            "| {} | {} | {} | {} | {} | {} | {:.1} |",
            s.index,
            s.prompt.category.name(),
            s.prompt.object,
            s.prompt.prompt,
            s.request.seed,
            if s.verdict.pass {
                "pass".to_string()
            } else {
                format!("fail: {}", failed.join(", "))
            },
            s.jitter_m_s2
        )
    }

    pub const TABLE_HEADER: &'static str = "| # | category | object | prompt | seed | verdict | jitter (m/s²) |\n|---|---|---|---|---|---|---|";

    pub fn summary(&self) -> String {
        let pct = |(a, b): (usize, usize)| {
            format!("{a}/{b} = {:.0}%", 100.0 * a as f64 / b.max(1) as f64)
        };
        let mut s = format!("hard set: {}", pct(self.passed(None)));
        for c in Category::ALL {
            s += &format!("; {} {}", c.name(), pct(self.passed(Some(c))));
        }
        s + &format!(
            "; decoding: {}; {}",
            self.options.decoding.name(),
            DecoderCorrections::of(self.samples.iter().map(|s| &s.generated)).summary()
        )
    }

    pub fn to_json(&self, model: &str) -> serde_json::Value {
        let per: serde_json::Map<String, serde_json::Value> = Category::ALL
            .iter()
            .map(|c| {
                let (a, b) = self.passed(Some(*c));
                (c.name().to_string(), serde_json::json!({ "passed": a, "total": b }))
            })
            .collect();
        let (a, b) = self.passed(None);
        serde_json::json!({
            "model": model,
            "prompts": "hard",
            "seeds": self.options.seeds,
            "decoding": self.options.decoding,
            "passed": a,
            "total": b,
            "categories": per,
            "decoder_corrections": DecoderCorrections::of(self.samples.iter().map(|s| &s.generated)),
            "samples": self.samples.iter().map(|s| serde_json::json!({
                "index": s.index, "prompt": s.prompt, "request": s.request, "verdict": s.verdict,
                "jitter_m_s2": s.jitter_m_s2,
            })).collect::<Vec<_>>(),
        })
    }
}

/// Samples every prompt with every seed on the CPU and judges it; `on_sample` sees each sample
/// as soon as it is judged.
pub fn run(
    generator: &Generator,
    encoder: &TextEncoder,
    standing: &Pose,
    options: &HardOptions,
    mut on_sample: impl FnMut(&HardSample) -> Result<()>,
) -> Result<HardReport> {
    let body = generator.body;
    let mut samples = Vec::new();
    for &seed in &options.seeds {
        for (index, prompt) in hard_prompts().into_iter().enumerate() {
            if options.category.is_some_and(|c| c != prompt.category) {
                continue;
            }
            let request = prompt.request(seed + index as u64, options.steps, options.guidance)?;
            let (generation, generated) =
                generate(generator, encoder, standing, &request, options.decoding)?;
            let object =
                &generation.scene.object.as_ref().expect("a request scene has an object").1;
            let verdict = judge(&body.skeleton, object, &generated.sequence, &prompt)?;
            let jitter_m_s2 = crate::eval::physical::jitter(body, &generated.sequence);
            let sample =
                HardSample { index, prompt, request, generation, generated, verdict, jitter_m_s2 };
            on_sample(&sample)?;
            samples.push(sample);
        }
    }
    Ok(HardReport { options: options.clone(), samples })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::synth::{sample_interaction, Split};
    use giraf_core::test_support::test_rig;

    /// The hard set is worded unlike the training text: none of its prompts is a sentence the
    /// corpus can contain, so it measures generalisation, not recall.
    #[test]
    fn no_hard_set_prompt_is_a_training_sentence() {
        let all = crate::data::text::every_sentence();
        assert!(all.len() > 5000, "{} sentences", all.len());
        for p in hard_prompts() {
            assert!(!all.contains(p.prompt), "{:?} is a training sentence", p.prompt);
        }
    }

    /// The synthetic scene walks do what their text says, by this set's own judge: a stop stops
    /// in front, a walk past passes, a turn away turns away, a back-up backs up.
    #[test]
    fn synthetic_scene_walks_pass_the_judge() {
        use crate::data::limits::JointLimits;
        use crate::data::synth::sample_scene_locomotion;
        let rig = test_rig();
        let limits = JointLimits::new(&rig);
        let mut judged = 0;
        for seed in 0..80u64 {
            let (seq, obj) =
                sample_scene_locomotion(&rig, &limits, format!("s{seed}"), seed, Split::Train, 0.5)
                    .unwrap();
            let task = match seq.segments[0].label.as_str() {
                "scene_stop" => Some(Task::StopInFront),
                "scene_past" => Some(Task::WalkPast),
                "scene_turn_away" => Some(Task::TurnAway),
                "scene_back_up" => Some(Task::BackUp),
                _ => None,
            };
            if let Some(task) = task {
                let prompt = HardPrompt { task, hand: None, ..hard_prompts()[0].clone() };
                let v = judge(&rig.skeleton, &obj, &seq, &prompt).unwrap();
                assert!(v.pass, "{}: {:?} ({})", seq.id, v.checks, seq.text);
                judged += 1;
            }
        }
        assert!(judged >= 40, "only {judged} of 80 scene walks had a judged kind");
    }

    #[test]
    fn the_set_has_what_the_issue_asks_for() {
        let set = hard_prompts();
        assert!(set.len() >= 40, "{} prompts", set.len());
        let count = |c| set.iter().filter(|p| p.category == c).count();
        assert!(count(Category::Walking) >= 10 && count(Category::Closing) >= 8);
        assert!(count(Category::Compound) >= 6 && count(Category::Opening) >= 6);
        // Every request is valid and its scene builds; compounds run 3–4 windows.
        let standing = test_rig().skeleton.rest_pose();
        for p in &set {
            p.request(0, None, None).unwrap().scene(&standing, &[]).unwrap();
            assert!(
                p.category != Category::Compound || (3..=4).contains(&p.windows),
                "{}",
                p.prompt
            );
        }
        // Scales just outside the training range appear, and none inside the test ranges' gap.
        assert!(set.iter().any(|p| p.scale < crate::data::synth::TRAIN_SCALE_RANGE.0));
        assert!(set.iter().any(|p| p.scale > crate::data::synth::TRAIN_SCALE_RANGE.1));
    }

    /// A recorded opening passes as an opening, fails as a closing and as every walking task
    /// (its part moves); the same body with the part frozen passes "part still" but not
    /// "stop in front" unless it ends in front.
    #[test]
    fn the_judge_tells_recorded_tasks_apart() {
        let rig = test_rig();
        let limits = crate::data::limits::JointLimits::new(&rig);
        let (seq, obj) = (0..20)
            .map(|k| sample_interaction(&rig, &limits, "t".into(), k, Split::Train).unwrap())
            .find(|(s, _)| s.action == crate::data::sequence::Action::Open)
            .expect("an opening among 20 seeds");
        let prompt = |task, category| HardPrompt { task, category, ..hard_prompts()[0].clone() };
        let open =
            judge(&rig.skeleton, &obj, &seq, &prompt(Task::Open, Category::Opening)).unwrap();
        assert!(open.pass, "{:?}", open.checks);
        assert!(
            !judge(&rig.skeleton, &obj, &seq, &prompt(Task::Close, Category::Closing))
                .unwrap()
                .pass
        );
        let stop = judge(&rig.skeleton, &obj, &seq, &prompt(Task::StopInFront, Category::Walking))
            .unwrap();
        assert!(!stop.pass && !stop.checks[0].pass, "the part moved: {:?}", stop.checks);
        // Frozen part: still, and the recorded clip ends standing in front of the object.
        let mut frozen = seq.clone();
        frozen.object_states.iter_mut().for_each(|s| *s = seq.object_states[0]);
        let stop =
            judge(&rig.skeleton, &obj, &frozen, &prompt(Task::StopInFront, Category::Walking))
                .unwrap();
        assert!(stop.checks[0].pass, "{:?}", stop.checks);
        let away = judge(&rig.skeleton, &obj, &frozen, &prompt(Task::TurnAway, Category::Walking))
            .unwrap();
        assert!(
            !away.pass,
            "a clip that ends facing the object did not turn away: {:?}",
            away.checks
        );
        // Named hand: the recorded hand passes, the other fails (one-handed recordings).
        if seq.hands != crate::data::sequence::HandUse::Both {
            let used = if seq.hands == crate::data::sequence::HandUse::Left {
                Hand::Left
            } else {
                Hand::Right
            };
            let other = if used == Hand::Left { Hand::Right } else { Hand::Left };
            let with = |h| HardPrompt { hand: Some(h), ..prompt(Task::Open, Category::Opening) };
            assert!(judge(&rig.skeleton, &obj, &seq, &with(used)).unwrap().pass);
            assert!(!judge(&rig.skeleton, &obj, &seq, &with(other)).unwrap().pass);
        }
    }
}
