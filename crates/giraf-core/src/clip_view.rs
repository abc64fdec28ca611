//! What the viewer shows about a whole generated clip rather than one frame: the charts under
//! the timeline (the part's state and each hand's distance to the part), the contact heatmap the
//! clip leaves on the part (where the hands were, and for how long), and the track a following
//! camera takes so the person and the moving part stay large in view.
//!
//! Computed once per clip from the 30 fps poses and states, natively testable; the page only
//! reads the arrays and asks for the heatmap at the frame shown.
use glam::{Mat4, Vec3};

use crate::error::{Error, Result};
use crate::geometry::Bvh;
use crate::object::{ArticulatedObject, ObjectState};
use crate::render::{OrbitCamera, SurfaceHeat, MAX_HEAT_POINTS};
use crate::skeleton::{forward_kinematics, Pose, Skeleton, EFFECTORS_PER_HAND};

/// A hand effector this close to the part's surface (metres) leaves a mark on the heatmap: the
/// acceptance check's contact distance plus a centimetre, so fingertips resting on a handle
/// (their sites sit a few mm under the skin) all count.
pub const CLIP_HEAT_CONTACT_M: f32 = 0.03;
/// How far (metres) one contact spot's glow reaches along the surface.
pub const CLIP_HEAT_RADIUS_M: f32 = 0.045;
/// The faintest spot's glow relative to the most-touched one: brushed once still shows.
pub const CLIP_HEAT_MIN_WEIGHT: f32 = 0.5;
/// Half-extent of the box the following camera keeps around the pelvis (a standing body), m.
pub const FOCUS_BODY_PAD: Vec3 = Vec3::new(0.5, 1.0, 0.5);
/// Time constant (seconds) of the camera's smoothing: it follows the walk, not its sway.
pub const FOCUS_SMOOTHING_S: f32 = 0.4;
/// A hand effector this close to the part (metres) is in the close-up's box, so the close-up
/// shows the hand arriving, not only the part.
pub const CLOSEUP_HAND_RADIUS_M: f32 = 0.35;
/// The clip's first contact: the first frame a hand comes this close to the part (metres), the
/// coupling's hold distance.
pub const FIRST_CONTACT_M: f32 = crate::decoding::hand_coupling::HOLD_DISTANCE_M;
/// Seconds before the first contact over which the automatic camera eases from the overview to
/// the close-up.
pub const CLOSEUP_LEAD_S: f32 = 0.8;

/// One clip's overview in the scene it was generated for. Serialisable: the page's model worker
/// computes it and posts it with the clip (`crate::clip_transfer`).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct ClipView {
    /// Per frame: the nearest left- and right-hand effector's distance to the part's surface at
    /// the frame's state (metres).
    pub hand_distances: Vec<[f32; 2]>,
    /// Per frame: the part's state as a fraction of its joint range (0 = lower limit).
    pub state_fractions: Vec<f32>,
    /// Per frame: the camera target that keeps the person and the part in view (smoothed).
    pub focus_targets: Vec<Vec3>,
    /// Per frame: the orbit distance that frames them (smoothed).
    pub focus_distances: Vec<f32>,
    /// Per frame: the close-up's camera target and orbit distance, framing the moving part
    /// and the hand effectors near it (smoothed).
    pub closeup_targets: Vec<Vec3>,
    pub closeup_distances: Vec<f32>,
    /// The first frame a hand is within [`FIRST_CONTACT_M`] of the part, if any.
    pub first_contact: Option<usize>,
    /// Frames per second of the clip (the easing into the close-up is timed in seconds).
    pub fps: f32,
    /// Contact spots in the primary part's own frame, with their weights in
    /// [`CLIP_HEAT_MIN_WEIGHT`], 1].
    heat_spots: Vec<(Vec3, f32)>,
    primary_part: usize,
}

impl ClipView {
    /// `poses` and `states` are the clip's frames (same length, at least one) at `fps`.
    pub fn new(
        skeleton: &Skeleton,
        object: &ArticulatedObject,
        poses: &[Pose],
        states: &[f32],
        fps: f32,
    ) -> Result<Self> {
        if poses.is_empty() || poses.len() != states.len() {
            return Err(Error::invalid(format!(
                "a clip view needs one part state per pose (got {} poses, {} states)",
                poses.len(),
                states.len()
            )));
        }
        if !(fps.is_finite() && fps > 0.0) {
            return Err(Error::invalid(format!(
                "a clip view needs a positive frame rate, got {fps}"
            )));
        }
        let part = object.primary();
        let bvh = Bvh::build(&part.mesh)?;
        let (lo, hi) = part.joint.limits;
        let scale = object.placement.scale;
        let mut hand_distances = Vec::with_capacity(poses.len());
        let mut contacts: Vec<Vec3> = Vec::new();
        let mut boxes = Vec::with_capacity(poses.len());
        let mut closeup_boxes = Vec::with_capacity(poses.len());
        for (pose, &state) in poses.iter().zip(states) {
            let joint_state = ObjectState::from_joint_value(part.joint.kind, state);
            let world_from_part = object.world_from_part(object.primary_part, &joint_state);
            let part_from_world = world_from_part.inverse();
            let effectors = forward_kinematics(skeleton, pose).hand_effectors(skeleton);
            let mut nearest = [f32::INFINITY; 2];
            let mut distances = Vec::with_capacity(effectors.len());
            for (i, p) in effectors.iter().enumerate() {
                let hit = bvh.closest_point(part_from_world.transform_point3(*p))?;
                let d = hit.distance * scale;
                distances.push(d);
                let hand = i / EFFECTORS_PER_HAND;
                nearest[hand] = nearest[hand].min(d);
                if d <= CLIP_HEAT_CONTACT_M {
                    contacts.push(hit.point);
                }
            }
            hand_distances.push(nearest);
            let (mut part_lo, mut part_hi) = (Vec3::INFINITY, Vec3::NEG_INFINITY);
            for v in &part.mesh.positions {
                let w = world_from_part.transform_point3(*v);
                part_lo = part_lo.min(w);
                part_hi = part_hi.max(w);
            }
            let (mut near_lo, mut near_hi) = (part_lo, part_hi);
            for (p, d) in effectors.iter().zip(&distances) {
                if *d <= CLOSEUP_HAND_RADIUS_M {
                    near_lo = near_lo.min(*p);
                    near_hi = near_hi.max(*p);
                }
            }
            closeup_boxes.push((near_lo, near_hi));
            let body_lo = pose.root_translation - FOCUS_BODY_PAD;
            let body_hi = pose.root_translation + FOCUS_BODY_PAD;
            let (mut box_lo, box_hi) = (part_lo.min(body_lo), part_hi.max(body_hi));
            box_lo.y = box_lo.y.min(0.0);
            boxes.push((box_lo, box_hi));
        }
        let range = (hi - lo).max(1e-6);
        let state_fractions = states.iter().map(|s| ((s - lo) / range).clamp(0.0, 1.0)).collect();
        let sigma = FOCUS_SMOOTHING_S * fps;
        let (focus_targets, focus_distances) = camera_track(&boxes, sigma);
        let (closeup_targets, closeup_distances) = camera_track(&closeup_boxes, sigma);
        let first_contact = hand_distances.iter().position(|[l, r]| l.min(*r) <= FIRST_CONTACT_M);
        Ok(Self {
            hand_distances,
            state_fractions,
            focus_targets,
            focus_distances,
            closeup_targets,
            closeup_distances,
            first_contact,
            fps,
            heat_spots: contact_spots(&contacts),
            primary_part: object.primary_part,
        })
    }

    /// Refuses an overview that does not fit a clip of `frames` frames with `object` (one entry
    /// per frame, the object's primary part) or that holds a non-finite number: a damaged
    /// transfer.
    pub fn check(&self, frames: usize, object: &ArticulatedObject) -> Result<()> {
        if self.primary_part != object.primary_part {
            return Err(Error::invalid(format!(
                "clip overview: made for part {}, the object's primary part is {}",
                self.primary_part, object.primary_part
            )));
        }
        let lens = [
            ("hand_distances", self.hand_distances.len()),
            ("state_fractions", self.state_fractions.len()),
            ("focus_targets", self.focus_targets.len()),
            ("focus_distances", self.focus_distances.len()),
            ("closeup_targets", self.closeup_targets.len()),
            ("closeup_distances", self.closeup_distances.len()),
        ];
        for (name, n) in lens {
            if n != frames {
                return Err(Error::invalid(format!(
                    "clip overview: {name} has {n} entries for {frames} frames"
                )));
            }
        }
        let finite = self.hand_distances.iter().flatten().all(|v| v.is_finite())
            && self.state_fractions.iter().all(|v| v.is_finite())
            && self.focus_targets.iter().all(|v| v.is_finite())
            && self.focus_distances.iter().all(|v| v.is_finite())
            && self.closeup_targets.iter().all(|v| v.is_finite())
            && self.closeup_distances.iter().all(|v| v.is_finite())
            && self.fps.is_finite()
            && self.fps > 0.0
            && self.first_contact.is_none_or(|f| f < frames)
            && self.heat_spots.iter().all(|(p, w)| p.is_finite() && w.is_finite());
        if !finite {
            return Err(Error::invalid("clip overview: a non-finite value".to_string()));
        }
        if self.heat_spots.len() > MAX_HEAT_POINTS {
            return Err(Error::invalid(format!(
                "clip overview: {} heat spots, at most {MAX_HEAT_POINTS}",
                self.heat_spots.len()
            )));
        }
        Ok(())
    }

    /// How far frame `frame`'s camera is into the close-up (0: the overview, 1: the close-up):
    /// `Auto` eases in over [`CLOSEUP_LEAD_S`] before the first contact and stays there.
    pub fn closeup_weight(&self, shot: CameraShot, frame: usize) -> f32 {
        match shot {
            CameraShot::Overview => 0.0,
            CameraShot::CloseUp => 1.0,
            CameraShot::Auto => match self.first_contact {
                None => 0.0,
                Some(c) => {
                    let lead = (CLOSEUP_LEAD_S * self.fps).max(1.0);
                    let t = ((frame as f32 - (c as f32 - lead)) / lead).clamp(0.0, 1.0);
                    t * t * (3.0 - 2.0 * t)
                }
            },
        }
    }

    /// The camera target and orbit distance for frame `frame` with `shot`: the overview's and
    /// the close-up's tracks blended by [`ClipView::closeup_weight`]. `None` past the clip.
    pub fn camera_at(&self, shot: CameraShot, frame: usize) -> Option<(Vec3, f32)> {
        let w = self.closeup_weight(shot, frame);
        let far = (*self.focus_targets.get(frame)?, *self.focus_distances.get(frame)?);
        let near = (*self.closeup_targets.get(frame)?, *self.closeup_distances.get(frame)?);
        Some((far.0.lerp(near.0, w), far.1 + (near.1 - far.1) * w))
    }

    /// Contact spots on the part (0 when no hand came within [`CLIP_HEAT_CONTACT_M`]).
    pub fn heat_spot_count(&self) -> usize {
        self.heat_spots.len()
    }

    /// The clip's heatmap with the part at `state` (its spots ride with the part); without
    /// spots it paints the part cold all over: no hand touched it.
    pub fn surface_heat(&self, object: &ArticulatedObject, state: f32) -> SurfaceHeat {
        let kind = object.parts[self.primary_part].joint.kind;
        let world_from_part = Mat4::from(
            object.world_from_part(self.primary_part, &ObjectState::from_joint_value(kind, state)),
        );
        SurfaceHeat {
            points: self
                .heat_spots
                .iter()
                .map(|(p, _)| world_from_part.transform_point3(*p))
                .collect(),
            weights: self.heat_spots.iter().map(|(_, w)| *w).collect(),
            radius_m: CLIP_HEAT_RADIUS_M,
        }
    }
}

/// Up to [`MAX_HEAT_POINTS`] spots that cover `contacts` (farthest-point picks, so a second
/// grasp far from the first keeps its own spot), each weighted by how many contacts lie nearest
/// to it: the share of the clip's touching that happened there.
fn contact_spots(contacts: &[Vec3]) -> Vec<(Vec3, f32)> {
    let Some(&first) = contacts.first() else { return Vec::new() };
    let mut centres = vec![first];
    let mut nearest: Vec<f32> = contacts.iter().map(|c| c.distance_squared(first)).collect();
    while centres.len() < MAX_HEAT_POINTS {
        let (far, d) =
            nearest
                .iter()
                .enumerate()
                .fold((0, 0.0f32), |best, (i, &d)| if d > best.1 { (i, d) } else { best });
        // Every contact already lies on a spot (closer than a millimetre): no more are needed.
        if d < 1e-6 {
            break;
        }
        centres.push(contacts[far]);
        for (n, c) in nearest.iter_mut().zip(contacts) {
            *n = n.min(c.distance_squared(contacts[far]));
        }
    }
    let mut counts = vec![0usize; centres.len()];
    for c in contacts {
        let (i, _) = centres.iter().enumerate().fold((0, f32::INFINITY), |best, (i, k)| {
            let d = c.distance_squared(*k);
            if d < best.1 {
                (i, d)
            } else {
                best
            }
        });
        counts[i] += 1;
    }
    let most = counts.iter().copied().max().unwrap_or(1).max(1) as f32;
    centres
        .into_iter()
        .zip(counts)
        .map(|(c, n)| (c, CLIP_HEAT_MIN_WEIGHT + (1.0 - CLIP_HEAT_MIN_WEIGHT) * n as f32 / most))
        .collect()
}

/// Which camera the viewer takes a clip with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CameraShot {
    /// The overview until just before the first contact, then the close-up.
    Auto,
    /// The person and the part together, the whole walk.
    Overview,
    /// The moving part and the hands near it.
    CloseUp,
}

impl CameraShot {
    pub fn parse(name: &str) -> Option<Self> {
        match name {
            "auto" => Some(Self::Auto),
            "overview" => Some(Self::Overview),
            "closeup" => Some(Self::CloseUp),
            _ => None,
        }
    }
}

/// Per frame, the camera target and orbit distance that frame each box (at the default view
/// direction; the viewer keeps the person's own yaw and pitch), smoothed over `sigma` frames.
fn camera_track(boxes: &[(Vec3, Vec3)], sigma: f32) -> (Vec<Vec3>, Vec<f32>) {
    let cameras: Vec<OrbitCamera> =
        boxes.iter().map(|(l, h)| OrbitCamera::framing(*l, *h, 0.0, 0.0)).collect();
    let targets = smooth(&cameras.iter().map(|c| c.target).collect::<Vec<_>>(), sigma);
    let distances =
        smooth(&cameras.iter().map(|c| Vec3::splat(c.distance)).collect::<Vec<_>>(), sigma)
            .iter()
            .map(|d| d.x)
            .collect();
    (targets, distances)
}

/// A Gaussian moving average along the frames (`sigma` in frames), renormalised at the ends so
/// the first and last frames are not pulled towards zero.
fn smooth(track: &[Vec3], sigma: f32) -> Vec<Vec3> {
    if sigma < 0.5 {
        return track.to_vec();
    }
    let half = (3.0 * sigma).ceil() as isize;
    let weights: Vec<f32> =
        (-half..=half).map(|k| (-0.5 * (k as f32 / sigma).powi(2)).exp()).collect();
    (0..track.len() as isize)
        .map(|i| {
            let (mut sum, mut total) = (Vec3::ZERO, 0.0);
            for (k, w) in (-half..=half).zip(&weights) {
                if let Some(p) = usize::try_from(i + k).ok().and_then(|j| track.get(j)) {
                    sum += *p * *w;
                    total += w;
                }
            }
            sum / total
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::rig::tests::test_rig;
    use crate::data::synth::{sample_interaction, Split};

    /// Brute force on a recorded (synthetic) opening: the chart's per-hand distances are the
    /// nearest effector of each hand to the part's exact surface, their minimum agrees with the
    /// acceptance check's hand measure, and the heatmap has spots exactly when a hand came
    /// within the contact distance. The spots ride with the part.
    #[test]
    fn a_recorded_opening_gives_charts_spots_and_a_track() {
        let rig = test_rig();
        let limits = crate::data::limits::JointLimits::new(&rig);
        let (seq, obj) = (0..12)
            .map(|s| sample_interaction(&rig, &limits, "t".into(), s, Split::Train).unwrap())
            .find(|(s, _)| s.action == crate::data::sequence::Action::Open)
            .expect("an opening among the seeds");
        let view =
            ClipView::new(&rig.skeleton, &obj, &seq.poses, &seq.object_states, seq.fps).unwrap();
        let n = seq.num_frames();
        assert_eq!(view.hand_distances.len(), n);
        assert_eq!(view.focus_targets.len(), n);
        let measure =
            crate::decoding::hand_coupling::HandPartDistance::new(&rig.skeleton, &obj).unwrap();
        let mut touched = false;
        for i in (0..n).step_by(7) {
            let [l, r] = view.hand_distances[i];
            let both = measure.distance(&seq.poses[i], seq.object_states[i]).unwrap();
            assert!((l.min(r) - both).abs() < 1e-4, "frame {i}: {l} {r} vs {both}");
            touched |= l.min(r) <= CLIP_HEAT_CONTACT_M;
        }
        let (lo, hi) = obj.primary().joint.limits;
        let opened = view.state_fractions.iter().copied().fold(0.0, f32::max);
        assert!(opened > 0.25, "the part opens: {opened}");
        assert!(view.state_fractions.iter().all(|f| (0.0..=1.0).contains(f)));
        assert!(touched && view.heat_spot_count() > 0, "the hand touched the part");
        assert!(view.heat_spot_count() <= MAX_HEAT_POINTS);
        // Each spot is on the part's surface and rides with it.
        for state in [lo, 0.5 * (lo + hi), hi] {
            let heat = view.surface_heat(&obj, state);
            assert_eq!(heat.points.len(), heat.weights.len());
            assert!(heat.weights.contains(&1.0));
            assert!(heat.weights.iter().all(|w| (CLIP_HEAT_MIN_WEIGHT..=1.0).contains(w)));
            let part_mesh =
                obj.world_mesh(&ObjectState::from_joint_value(obj.primary().joint.kind, state));
            let bvh = Bvh::build(&part_mesh).unwrap();
            for p in &heat.points {
                assert!(bvh.distance(*p) < 2e-3, "spot off the object at {state}");
            }
        }
        // The camera follows the walk-up: the target moves, smoothly.
        let travel = view.focus_targets[0].distance(view.focus_targets[n - 1]);
        assert!(travel > 0.2, "the focus moved {travel} m");
        let jump = view.focus_targets.windows(2).map(|w| w[0].distance(w[1])).fold(0.0, f32::max);
        assert!(jump < 0.05, "largest frame-to-frame camera move {jump} m");
        assert!(view.focus_distances.iter().all(|d| d.is_finite() && *d > 1.0));

        // The close-up: from the first contact on, the part fills at least a fifth of a
        // 976 × 600 canvas (the page's at 1280 × 760) seen from the page's default direction,
        // and the automatic shot eases into it before the contact.
        let c = view.first_contact.expect("a recorded opening touches the part");
        assert!(view.hand_distances[c].iter().any(|d| *d <= FIRST_CONTACT_M));
        assert!(view.hand_distances[..c].iter().flatten().all(|d| *d > FIRST_CONTACT_M));
        assert_eq!(view.closeup_weight(CameraShot::Auto, 0), 0.0);
        assert_eq!(view.closeup_weight(CameraShot::Auto, c), 1.0);
        assert_eq!(view.closeup_weight(CameraShot::Overview, c), 0.0);
        let (w, h) = (976, 600);
        for f in c..n {
            let (target, distance) = view.camera_at(CameraShot::Auto, f).unwrap();
            let camera = OrbitCamera {
                target,
                distance,
                ..OrbitCamera::framing(
                    Vec3::ZERO,
                    Vec3::ONE,
                    crate::demo_scene::VIEW_YAW,
                    crate::demo_scene::VIEW_PITCH,
                )
            };
            let st = ObjectState::from_joint_value(obj.primary().joint.kind, seq.object_states[f]);
            let ys: Vec<f32> = obj
                .world_part_mesh(obj.primary_part, &st)
                .positions
                .iter()
                .filter_map(|p| camera.project(*p, w, h))
                .map(|(_, y)| y.clamp(0.0, h as f32))
                .collect();
            let extent = ys.iter().copied().fold(f32::MIN, f32::max)
                - ys.iter().copied().fold(f32::MAX, f32::min);
            assert!(extent / h as f32 >= 0.2, "frame {f}: the part is {extent} of {h} px tall");
            assert!(distance < view.focus_distances[f], "frame {f}: the close-up is not closer");
        }
    }

    /// No contact, no spots; a hand far away leaves the heatmap empty.
    #[test]
    fn a_clip_that_never_touches_has_no_heat() {
        let rig = test_rig();
        let limits = crate::data::limits::JointLimits::new(&rig);
        let (mut seq, obj) =
            sample_interaction(&rig, &limits, "t".into(), 0, Split::Train).unwrap();
        for p in &mut seq.poses {
            p.root_translation.x += 20.0;
        }
        let view =
            ClipView::new(&rig.skeleton, &obj, &seq.poses, &seq.object_states, seq.fps).unwrap();
        assert_eq!(view.heat_spot_count(), 0);
        assert!(view.surface_heat(&obj, 0.0).points.is_empty());
        assert!(view.hand_distances.iter().all(|[l, r]| *l > 10.0 && *r > 10.0));
        let err = ClipView::new(&rig.skeleton, &obj, &seq.poses, &seq.object_states[1..], 30.0)
            .unwrap_err()
            .to_string();
        assert!(err.contains("one part state per pose"), "{err}");
    }

    /// Two grasps: the spot where the hand stayed longer is the hottest, the brief one keeps
    /// its own, fainter spot.
    #[test]
    fn spots_are_weighted_by_dwell() {
        let long = Vec3::new(0.0, 0.5, 0.0);
        let brief = Vec3::new(0.4, 0.5, 0.0);
        let mut contacts = vec![long; 40];
        contacts.extend(std::iter::repeat_n(brief, 4));
        let spots = contact_spots(&contacts);
        assert_eq!(spots.len(), 2);
        let w = |p: Vec3| spots.iter().find(|(c, _)| c.distance(p) < 1e-6).unwrap().1;
        assert_eq!(w(long), 1.0);
        assert!(
            (w(brief) - (CLIP_HEAT_MIN_WEIGHT + (1.0 - CLIP_HEAT_MIN_WEIGHT) * 0.1)).abs() < 1e-6
        );
        // Many distinct contacts are covered by at most MAX_HEAT_POINTS spots.
        let many: Vec<Vec3> = (0..500).map(|i| Vec3::new(i as f32 * 0.01, 0.0, 0.0)).collect();
        let s = contact_spots(&many);
        assert_eq!(s.len(), MAX_HEAT_POINTS);
        let max_gap = many
            .iter()
            .map(|c| s.iter().map(|(k, _)| c.distance(*k)).fold(f32::INFINITY, f32::min))
            .fold(0.0, f32::max);
        assert!(max_gap < 5.0 / MAX_HEAT_POINTS as f32, "uncovered by {max_gap} m");
    }
}
