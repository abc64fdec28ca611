//! Object interactions: approach, stance, reach, finger grasp, open/close with the hand on the
//! handle while the part follows its hinge arc or slide, optional take-out / put-in, release,
//! step back.
//!
//! The interaction is written as a root plan (so the legs step whenever the body moves,
//! including the shuffle that keeps the body clear of a swinging door) plus a per-frame goal for
//! each hand; the gait solver makes the locomotion body and then the arms are re-solved with
//! CCD IK toward the hand goals. The object state on every frame is a function of the
//! script, and while a hand holds the handle the wrist target *is* the handle's grasp frame at
//! that state — the hand cannot drift off the handle unless the target is out of reach (which
//! is measured: `max_hand_error_m`).
//!
//! Doors: the stance is beside the handle on the free-edge side. While the door opens by θ the
//! pelvis keeps its distance from the hinge and stays at a polar angle of at least θ + δ from
//! the closed door plane (δ: the body's radius seen from the hinge), i.e. it backs around the
//! door's outer face instead of being swept by it. Drawers: the body steps back as the drawer
//! comes out.
use glam::{Mat3, Quat, Vec2, Vec3};

use super::gait::{solve, BodyStyle};
use super::ik::{
    arm_chain, grasp_surface, set_finger, solve_ccd, world_frames, CcdGoal, CcdSettings, Effector,
};
use super::limits::JointLimits;
use super::rig::{aim, Rig};
use super::sequence::{Action, HandUse, Segment, FPS};
use super::trajectory::{facing, heading_of, min_jerk, Facing, GaitKind, RootPlan};
use crate::error::{Error, Result};
use crate::geometry::{Bvh, TriMesh};
use crate::object::{ArticulatedObject, JointKind, ObjectState};
use crate::rng::SplitMix64;
use crate::skeleton::joints::Hand;
use crate::skeleton::Pose;

/// The handle bar of the primary part, in the part's rest frame.
#[derive(Clone, Debug)]
pub struct HandleGeometry {
    /// Centre of the bar (not of the standoffs).
    pub center: Vec3,
    /// Unit long axis of the bar.
    pub axis: Vec3,
    /// Unit normal pointing away from the part's front face (toward the user).
    pub outward: Vec3,
    /// Half the bar's thickness.
    pub half_thickness: f32,
    pub half_length: f32,
    /// The handle triangles as a mesh (for finger contact).
    pub mesh: TriMesh,
}

impl HandleGeometry {
    pub fn of(object: &ArticulatedObject) -> Result<Self> {
        let part = object.primary();
        let mesh = part.handle_mesh();
        if mesh.triangles.is_empty() {
            return Err(Error::invalid(format!(
                "object {:?}: primary part {:?} has no handle triangles",
                object.name, part.name
            )));
        }
        let (lo, hi) = mesh
            .triangles
            .iter()
            .flatten()
            .map(|&i| mesh.positions[i as usize])
            .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), p| (lo.min(p), hi.max(p)));
        let ext = hi - lo;
        let (axis, half_length, thickness) = if ext.y >= ext.x {
            (Vec3::Y, ext.y * 0.5, ext.x)
        } else {
            (Vec3::X, ext.x * 0.5, ext.y)
        };
        let c = (lo + hi) * 0.5;
        Ok(Self {
            center: Vec3::new(c.x, c.y, hi.z - thickness * 0.5),
            axis,
            outward: Vec3::Z,
            half_thickness: thickness * 0.5,
            half_length,
            mesh,
        })
    }
}

/// What a hand is doing on a frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum HandMode {
    /// Free arm (locomotion swing / relaxed).
    Free,
    /// Moving from the free pose toward the handle grasp; `u` in 0..=1.
    ToHandle(f32),
    /// Holding the handle.
    OnHandle,
    /// Letting go and returning to the free pose; `u` in 0..=1.
    FromHandle(f32),
    /// Reaching into the object toward the inside point; `u` in 0..=1 (1: inside).
    ToInside(f32),
    /// Coming back out from the inside point; `u` in 0..=1.
    FromInside(f32),
}

/// How a sequence is scripted.
#[derive(Clone, Debug)]
pub struct InteractionSpec {
    pub action: Action,
    pub hands: HandUse,
    /// Start of the approach, in the object's frame: distance from the front (m) and angle
    /// from its front normal (radians).
    pub start_distance: f32,
    pub start_angle: f32,
    /// Initial heading offset from facing the object (radians).
    pub start_heading_offset: f32,
    pub gait: GaitKind,
    pub speed: f32,
    /// Joint value reached when opening (closing goes to 0).
    pub open_value: f32,
    /// Joint value at the start (`Close` starts open).
    pub initial_value: f32,
    /// Seconds to open / close.
    pub move_secs: f32,
    /// Distance from the handle to stand at (m).
    pub stand_distance: f32,
    pub step_back: bool,
}

/// A synthesised interaction before labelling.
#[derive(Clone, Debug)]
pub struct Synthesized {
    pub poses: Vec<Pose>,
    pub object_states: Vec<f32>,
    pub hand_contact: Vec<[bool; 2]>,
    pub foot_contact: Vec<[bool; 2]>,
    pub segments: Vec<Segment>,
    pub max_leg_error_m: f32,
    /// Largest wrist-to-target distance while a hand holds the handle.
    pub max_hand_error_m: f32,
    pub worst_leg_frame: usize,
}

fn secs(s: f32) -> usize {
    (s * FPS).round().max(1.0) as usize
}

/// Angle of the grasping hand's direction from the part's inward normal.
pub const GRASP_BETA_RAD: f32 = 1.15;

/// World grasp frame (wrist position, wrist world rotation) for `hand` holding the handle at
/// `grasp` (part rest frame) under `state`.
fn grasp_frame(
    rig: &Rig,
    object: &ArticulatedObject,
    h: &HandleGeometry,
    grasp: Vec3,
    state: &ObjectState,
    hand: Hand,
    shoulder: Vec3,
) -> (Vec3, Mat3) {
    let t = object.world_from_part(object.primary_part, state);
    let g = t.transform_point3(grasp);
    let a = t.transform_vector3(h.axis).normalize();
    let n = t.transform_vector3(h.outward).normalize();
    let scale = t.transform_vector3(Vec3::X).length();
    let mut e = a.cross(n).normalize();
    if e.dot(g - shoulder) < 0.0 {
        e = -e;
    }
    // Hook grip: knuckle line along the bar, the hand pointing past the bar's side and partly
    // toward the part (β from the part's normal), palm toward the bar, so the curling fingers
    // pass behind it. A flatter hand (β → 90°) clears the part better but needs more wrist
    // deviation than the limits give.
    let beta: f32 = GRASP_BETA_RAD;
    let d = (-n * beta.cos() + e * beta.sin()).normalize();
    let p = (e - d * e.dot(d)).normalize();
    let arm = &rig.arms[hand as usize];
    let r = aim(arm.hand_dir, arm.palm_normal, d, p);
    let knuckles = g - p * (h.half_thickness * scale + 0.017) - d * 0.004;
    (knuckles - r * arm.knuckles_from_wrist, r)
}

/// Script state shared by the builder steps.
struct Script {
    plan: RootPlan,
    states: Vec<f32>,
    modes: [Vec<HandMode>; 2],
    segments: Vec<Segment>,
}

impl Script {
    fn sync(&mut self) {
        let n = self.plan.len();
        let last_state = *self.states.last().unwrap();
        self.states.resize(n, last_state);
        for m in &mut self.modes {
            let last = *m.last().unwrap();
            // Transitional modes settle into their end state.
            let settle = match last {
                HandMode::ToHandle(_) => HandMode::OnHandle,
                HandMode::FromHandle(_) | HandMode::FromInside(_) => HandMode::Free,
                HandMode::ToInside(_) => HandMode::ToInside(1.0),
                other => other,
            };
            m.resize(n, settle);
        }
    }

    fn segment(&mut self, start: usize, label: &str) {
        let end = self.plan.len();
        if end > start {
            self.segments.push(Segment { start, end, label: label.into() });
        }
    }

    /// Sets `hands` to a transitional mode over the frames `[from, len)`.
    fn ramp(&mut self, hands: [bool; 2], from: usize, f: impl Fn(f32) -> HandMode) {
        let n = self.plan.len();
        for (h, m) in self.modes.iter_mut().enumerate() {
            if !hands[h] {
                continue;
            }
            for i in from..n {
                m[i] = f((i + 1 - from) as f32 / (n - from) as f32);
            }
        }
    }
}

/// Builds the interaction. The object must be a catalog-like object with a handle on its
/// primary part.
pub fn synthesize(
    rig: &Rig,
    limits: &JointLimits,
    object: &ArticulatedObject,
    spec: &InteractionSpec,
    style: &BodyStyle,
    rng: &mut SplitMix64,
) -> Result<Synthesized> {
    if spec.action == Action::Locomotion || spec.hands == HandUse::None {
        return Err(Error::invalid("interaction spec needs an object action and a hand"));
    }
    let h = HandleGeometry::of(object)?;
    let part = object.primary();
    let kind = part.joint.kind;
    let (lo, hi) = part.joint.limits;
    let open_value = spec.open_value.clamp(lo, hi);
    let state = |v: f32| ObjectState::from_joint_value(kind, v);
    let hands_used = spec.hands.uses();
    // Grasp points on the bar, per hand.
    let spread = (h.half_length * 0.45).min(0.075);
    let grasp_points: [Vec3; 2] = match spec.hands {
        // Facing the object, the body's left is the object's −x (and the lower end of a
        // vertical bar goes to the left hand).
        HandUse::Both => [h.center - h.axis * spread, h.center + h.axis * spread],
        _ => [h.center, h.center],
    };
    let world_from_base = object.world_from_base();
    let front_n = world_from_base.transform_vector3(Vec3::Z).normalize();
    let n_xz = Vec2::new(front_n.x, front_n.z).normalize();
    let grasp_world = |v: f32, hand: usize| {
        object.world_from_part(object.primary_part, &state(v)).transform_point3(grasp_points[hand])
    };
    let grasp_mid = |v: f32| {
        let used: Vec<Vec3> =
            (0..2).filter(|&k| hands_used[k]).map(|k| grasp_world(v, k)).collect();
        used.iter().fold(Vec3::ZERO, |a, b| a + *b) / used.len() as f32
    };
    let handle_height = grasp_mid(0.0).y;
    // Low handles: crouch and lean in.
    // People bend at the hips for a waist-high handle and squat only for a low one.
    let crouch = ((0.8 - handle_height) * 1.1).clamp(0.0, 0.42);
    let lean = ((1.05 - handle_height) * 0.6).clamp(0.0, 0.4);
    let face_heading = heading_of(-n_xz);
    // Which side of the body the working hand is on: its shoulder goes beside the handle.
    let body_left = |heading: f32| {
        let f = facing(heading);
        Vec2::new(f.y, -f.x)
    };
    let lateral = match spec.hands {
        HandUse::Left => -0.19,
        HandUse::Right => 0.19,
        _ => 0.0,
    };
    let stand = spec.stand_distance + lean * 0.1;
    let closed_stance = {
        let g = grasp_mid(0.0);
        Vec2::new(g.x, g.z) + n_xz * stand + body_left(face_heading) * lateral
    };
    // Door geometry in the floor plane: polar coordinates about the hinge.
    let pivot_w = world_from_base.transform_point3(part.joint.pivot);
    let pivot = Vec2::new(pivot_w.x, pivot_w.z);
    let g0 = grasp_mid(0.0);
    let e0 = (Vec2::new(g0.x, g0.z) - pivot).normalize_or(Vec2::X);
    let g1 = grasp_mid((0.1f32).min(hi));
    let mut e_perp = Vec2::new(-e0.y, e0.x);
    if e_perp.dot(Vec2::new(g1.x, g1.z) - pivot) < 0.0 {
        e_perp = -e_perp;
    }
    let rel0 = closed_stance - pivot;
    let rho = rel0.length();
    let phi0 = rel0.dot(e_perp).atan2(rel0.dot(e0));
    // The body's radius seen from the hinge (0.36 m: shoulders, a leaning head, bent knees).
    let delta = (0.36 / rho.max(0.37)).asin();
    let stance_at = |v: f32| -> (Vec2, f32) {
        match kind {
            JointKind::Revolute => {
                let phi = phi0.max(v + delta);
                let pos = pivot + (e0 * phi.cos() + e_perp * phi.sin()) * rho;
                let g = grasp_mid(v);
                let to_g = Vec2::new(g.x, g.z) - pos;
                // Face the handle, turned so it sits on the working hand's side.
                let turn = match spec.hands {
                    HandUse::Left => 0.3,
                    HandUse::Right => -0.3,
                    _ => 0.0,
                };
                (pos, heading_of(to_g) + turn)
            }
            JointKind::Prismatic => (closed_stance + n_xz * (v * 0.8), face_heading),
        }
    };
    // For revolute doors the body cannot follow past ~70° around the hinge.
    let open_value = if kind == JointKind::Revolute {
        open_value.min(phi0 + 1.22 - delta).max(0.5f32.min(hi))
    } else {
        open_value
    };
    // Reaching inside needs the door well out of the way.
    let open_value =
        if matches!(spec.action, Action::TakeOut | Action::PutIn) && kind == JointKind::Revolute {
            open_value.max((1.5f32).min(hi))
        } else {
            open_value
        };
    let initial =
        if spec.action == Action::Close { open_value } else { spec.initial_value.clamp(lo, hi) };

    // Start of the approach.
    let front_point = {
        let c = world_from_base.transform_point3(Vec3::new(0.0, 0.0, 0.3));
        Vec2::new(c.x, c.z)
    };
    let dir = Vec2::from_angle(spec.start_angle).rotate(n_xz);
    let start = front_point + dir * spec.start_distance;
    let start_heading = heading_of(-dir) + spec.start_heading_offset;
    let mut s = Script {
        plan: RootPlan::start(start, start_heading),
        states: vec![initial],
        modes: [vec![HandMode::Free], vec![HandMode::Free]],
        segments: Vec::new(),
    };
    let look = |v: f32| Some(grasp_mid(v));

    // Approach.
    let (stance0, heading0) = stance_at(initial);
    s.plan.walk_to(stance0, heading0, spec.gait, spec.speed, Facing::Forward, look(initial));
    s.sync();
    s.segment(0, "approach");
    let mut t;
    s.plan.hold(rng.uniform(0.15, 0.4), crouch, lean, look(initial));
    s.sync();

    // Grasp, move the part, release: reused for open and close.
    let grab_move_release =
        |s: &mut Script, rng: &mut SplitMix64, from: f32, to: f32, label: &str| {
            let t0 = s.plan.len();
            s.plan.hold(rng.uniform(0.55, 0.85), crouch, lean, look(from));
            s.sync();
            s.ramp(hands_used, t0, HandMode::ToHandle);
            s.segment(t0, "reach");
            let t1 = s.plan.len();
            // Long enough for the part's travel and for the feet to follow the stance path at a
            // comfortable shuffle (≤ 0.55 m/s).
            let path_len: f32 = (0..20)
                .map(|k| {
                    let a = stance_at(from + (to - from) * k as f32 / 20.0).0;
                    let b = stance_at(from + (to - from) * (k + 1) as f32 / 20.0).0;
                    a.distance(b)
                })
                .sum();
            // A minimum-jerk profile peaks at 1.875× its mean speed.
            let move_secs = (spec.move_secs * ((to - from).abs() / (hi - lo).max(1e-3)).max(0.35))
                .max(path_len * 1.875 / 0.55);
            let n = secs(move_secs);
            let mut targets = Vec::with_capacity(n);
            let mut values = Vec::with_capacity(n);
            for k in 1..=n {
                let v = from + (to - from) * min_jerk(k as f32 / n as f32);
                let (p, hd) = stance_at(v);
                targets.push((p, hd, crouch, lean));
                values.push(v);
            }
            s.plan.follow(&targets, look(to));
            s.states.extend(values);
            s.sync();
            s.segment(t1, label);
            let t2 = s.plan.len();
            s.plan.hold(rng.uniform(0.1, 0.3), crouch, lean, look(to));
            s.sync();
            let t3 = s.plan.len();
            s.plan.hold(rng.uniform(0.45, 0.7), crouch * 0.5, lean * 0.5, look(to));
            s.sync();
            s.ramp(hands_used, t3, HandMode::FromHandle);
            s.segment(t2, "release");
        };

    match spec.action {
        Action::Open => {
            grab_move_release(&mut s, rng, initial, open_value, "open");
        }
        Action::Close => {
            grab_move_release(&mut s, rng, initial, 0.0, "close");
        }
        Action::OpenClose => {
            grab_move_release(&mut s, rng, initial, open_value, "open");
            t = s.plan.len();
            s.plan.hold(rng.uniform(0.3, 1.2), crouch * 0.5, lean * 0.5, look(open_value));
            s.sync();
            s.segment(t, "pause");
            grab_move_release(&mut s, rng, open_value, 0.0, "close");
        }
        Action::TakeOut | Action::PutIn => {
            grab_move_release(&mut s, rng, initial, open_value, "open");
            // Step in front of the opening and reach in with one hand.
            let reach_hand = match spec.hands {
                HandUse::Left => Hand::Left,
                _ => Hand::Right,
            };
            let mut which = [false; 2];
            which[reach_hand as usize] = true;
            let inside = inside_point(object, open_value);
            let (door_pos, door_heading) = stance_at(open_value);
            let front = Vec2::new(inside.x, inside.z) + n_xz * (0.55 + lean * 0.1);
            // An open door stands out from the front: walk around its free edge, not through it.
            let around = if kind == JointKind::Revolute {
                let edge = grasp_mid(open_value);
                let out = (Vec2::new(edge.x, edge.z) - pivot).normalize_or(n_xz);
                Some(Vec2::new(edge.x, edge.z) + out * 0.55)
            } else {
                None
            };
            t = s.plan.len();
            if let Some(w) = around {
                // Upright while walking round the door (a low door would catch bent knees).
                s.plan.shift_to(w, heading_of(front - w), 0.5, 0.0, 0.0, Some(inside));
            }
            s.plan.shift_to(front, face_heading, rng.uniform(0.8, 1.2), crouch, lean, Some(inside));
            s.sync();
            s.segment(t, "step_to_opening");
            t = s.plan.len();
            s.plan.hold(rng.uniform(0.7, 0.9), crouch, lean + 0.1, Some(inside));
            s.sync();
            s.ramp(which, t, HandMode::ToInside);
            s.segment(t, if spec.action == Action::TakeOut { "reach_in" } else { "put_in" });
            t = s.plan.len();
            s.plan.hold(rng.uniform(0.3, 0.6), crouch, lean + 0.1, Some(inside));
            s.sync();
            s.segment(t, if spec.action == Action::TakeOut { "take" } else { "place" });
            t = s.plan.len();
            s.plan.hold(rng.uniform(0.7, 0.9), crouch * 0.5, lean * 0.5, Some(inside));
            s.sync();
            s.ramp(which, t, HandMode::FromInside);
            s.segment(t, "withdraw");
            t = s.plan.len();
            if let Some(w) = around {
                s.plan.shift_to(w, heading_of(door_pos - w), 0.5, 0.0, 0.0, look(open_value));
            }
            s.plan.shift_to(
                door_pos,
                door_heading,
                rng.uniform(0.8, 1.2),
                crouch,
                lean,
                look(open_value),
            );
            s.sync();
            s.segment(t, "step_to_door");
            grab_move_release(&mut s, rng, open_value, 0.0, "close");
        }
        Action::Locomotion => unreachable!(),
    }
    if spec.step_back {
        t = s.plan.len();
        let last = s.plan.last();
        let back = last.pos
            + n_xz * rng.uniform(0.35, 0.8)
            + body_left(last.heading) * rng.uniform(-0.3, 0.3);
        s.plan.walk_to(
            back,
            last.heading + rng.uniform(-0.4, 0.4),
            GaitKind::Walk,
            0.6,
            Facing::Fixed(last.heading),
            None,
        );
        s.sync();
        s.segment(t, "step_back");
    }
    // Standing idle after the task (1.5–5 s), long enough that a window near the end of a clip shows
    // what comes once it is done: nothing. Without it the network had never seen a finished
    // task, and the fourth window of "open it and close it again" opened it a second time.
    t = s.plan.len();
    s.plan.hold(rng.uniform(1.5, 5.0), 0.0, 0.0, None);
    s.sync();
    s.segment(t, "idle");

    // Body from the root plan, then the arms.
    let motion = solve(rig, limits, &s.plan, style);
    let mut poses = motion.poses;
    let n = poses.len();
    let part_bvh = Bvh::build(&object.primary().mesh)?;
    let handle_bvh = Bvh::build(&h.mesh)?;
    let inside_open = inside_point(object, open_value);
    let mut grasp_curls: [Option<[f32; 5]>; 2] = [None, None];
    let mut max_hand_error_m: f32 = 0.0;
    let both = hands_used[0] && hands_used[1];
    let mut hand_contact = vec![[false; 2]; n];
    for i in 0..n {
        let st = state(s.states[i]);
        let free_pose = poses[i].clone();
        let (free_rot, free_pos) = world_frames(rig, &free_pose);
        for pass in 0..if both { 2 } else { 1 } {
            for hand in Hand::BOTH {
                let hi_ = hand as usize;
                let mode = s.modes[hi_][i];
                if mode == HandMode::Free {
                    continue;
                }
                let arm = &rig.arms[hi_];
                let (_, pos_now) = world_frames(rig, &poses[i]);
                let (grasp_pos, grasp_rot) = grasp_frame(
                    rig,
                    object,
                    &h,
                    grasp_points[hi_],
                    &st,
                    hand,
                    pos_now[arm.shoulder],
                );
                let outward = object
                    .world_from_part(object.primary_part, &st)
                    .transform_vector3(h.outward)
                    .normalize();
                let (free_w, free_r) = (free_pos[arm.wrist], free_rot[arm.wrist]);
                let inside_target = {
                    let d = (-outward).normalize();
                    let r = aim(
                        arm.hand_dir,
                        arm.palm_normal,
                        (d - Vec3::Y * 0.3).normalize(),
                        -Vec3::Y,
                    );
                    (inside_open - r * arm.knuckles_from_wrist, r)
                };
                let pre = |target: Vec3| target + outward * 0.08;
                let blend = |a: (Vec3, Mat3), b: (Vec3, Mat3), via: Vec3, u: f32| -> (Vec3, Mat3) {
                    // Through a pre-grasp point in front of the target, then straight in.
                    let (p, w) = if u < 0.75 {
                        let e = min_jerk(u / 0.75);
                        (a.0.lerp(via, e), e)
                    } else {
                        (via.lerp(b.0, min_jerk((u - 0.75) / 0.25)), 1.0)
                    };
                    let q = Quat::from_mat3(&a.1).slerp(Quat::from_mat3(&b.1), w);
                    (p, Mat3::from_quat(q))
                };
                let (target, finger_w, fist) = match mode {
                    HandMode::ToHandle(u) => (
                        blend((free_w, free_r), (grasp_pos, grasp_rot), pre(grasp_pos), u),
                        ((u - 0.7) / 0.3).clamp(0.0, 1.0),
                        false,
                    ),
                    HandMode::OnHandle => ((grasp_pos, grasp_rot), 1.0, false),
                    HandMode::FromHandle(u) => (
                        blend((free_w, free_r), (grasp_pos, grasp_rot), pre(grasp_pos), 1.0 - u),
                        1.0 - (u / 0.3).clamp(0.0, 1.0),
                        false,
                    ),
                    HandMode::ToInside(u) => (
                        blend((free_w, free_r), inside_target, pre(inside_target.0), u),
                        ((u - 0.8) / 0.2).clamp(0.0, 1.0),
                        true,
                    ),
                    HandMode::FromInside(u) => (
                        blend((free_w, free_r), inside_target, pre(inside_target.0), 1.0 - u),
                        1.0,
                        true,
                    ),
                    HandMode::Free => unreachable!(),
                };
                let chain = arm_chain(rig, hand);
                // Both hands: a first pass lets the spine help each reach, a second pass with
                // arms only puts each hand back on its target.
                let chain: Vec<(usize, f32)> =
                    if both && pass == 1 { chain[..3].to_vec() } else { chain.to_vec() };
                let err = solve_ccd(
                    rig,
                    limits,
                    &mut poses[i],
                    &chain,
                    CcdGoal {
                        effector: Effector { joint: arm.wrist, offset: Vec3::ZERO },
                        target: target.0,
                        end_world_rotation: Some(target.1),
                    },
                    CcdSettings { iterations: 45, tolerance_m: 5e-4 },
                );
                if pass + 1 < if both { 2 } else { 1 } {
                    continue;
                }
                if mode == HandMode::OnHandle {
                    max_hand_error_m = max_hand_error_m.max(err);
                    hand_contact[i][hi_] = true;
                }
                // Fingers: wrap the handle (found once, at the first full grasp), or a loose fist
                // around an object taken from inside.
                let curls = if fist {
                    [0.55, 0.6, 0.65, 0.65, 0.4]
                } else {
                    match grasp_curls[hi_] {
                        Some(c) if mode != HandMode::ToHandle(1.0) => c,
                        _ => {
                            let mut probe = poses[i].clone();
                            let part_from_world =
                                object.world_from_part(object.primary_part, &st).inverse();
                            let scale = object.placement.scale;
                            // Fingers stop on whatever they meet first: the bar or the part
                            // behind and beside it.
                            let dist = |p: Vec3| {
                                part_bvh.distance(part_from_world.transform_point3(p)) * scale
                            };
                            let to_handle = |p: Vec3| {
                                handle_bvh.distance(part_from_world.transform_point3(p)) * scale
                            };
                            let mut probe_pose = probe.clone();
                            // Solve the grasp at the grasp target (not the blended pose).
                            solve_ccd(
                                rig,
                                limits,
                                &mut probe_pose,
                                &chain,
                                CcdGoal {
                                    effector: Effector { joint: arm.wrist, offset: Vec3::ZERO },
                                    target: grasp_pos,
                                    end_world_rotation: Some(grasp_rot),
                                },
                                CcdSettings { iterations: 45, tolerance_m: 5e-4 },
                            );
                            probe = probe_pose;
                            let c = grasp_surface(
                                rig,
                                limits,
                                &mut probe,
                                hand,
                                (&dist, &to_handle),
                                0.0..=0.95,
                            );
                            if matches!(mode, HandMode::OnHandle | HandMode::ToHandle(_)) {
                                grasp_curls[hi_] = Some(c);
                            }
                            c
                        }
                    }
                };
                for (f, &c) in curls.iter().enumerate() {
                    let relaxed = if f == 4 { style.finger_curl * 0.5 } else { style.finger_curl };
                    // Open the hand on the way in, then close onto the target.
                    let open = relaxed * 0.2;
                    let cf = if finger_w <= 0.0 {
                        relaxed
                            + (open - relaxed)
                                * min_jerk(match mode {
                                    HandMode::ToHandle(u) | HandMode::ToInside(u) => {
                                        (u / 0.7).min(1.0)
                                    }
                                    HandMode::FromHandle(u) | HandMode::FromInside(u) => {
                                        1.0 - ((u - 0.3) / 0.7).clamp(0.0, 1.0)
                                    }
                                    _ => 1.0,
                                })
                    } else {
                        open + (c - open) * finger_w
                    };
                    set_finger(rig, limits, &mut poses[i], hand, f, cf, 0.0);
                }
            }
        }
    }
    if let Some((i, _)) = s.states.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(Error::invalid(format!(
            "interaction produced a non-finite object state at frame {i}"
        )));
    }
    Ok(Synthesized {
        poses,
        object_states: s.states,
        hand_contact,
        foot_contact: motion.foot_contact,
        segments: s.segments,
        max_leg_error_m: motion.max_leg_error_m,
        max_hand_error_m,
        worst_leg_frame: motion.worst_leg_frame,
    })
}

/// A point inside the object to reach for (take out / put in), world frame, with the part at
/// joint value `open_value`.
pub fn inside_point(object: &ArticulatedObject, open_value: f32) -> Vec3 {
    let part = object.primary();
    let st = ObjectState::from_joint_value(part.joint.kind, open_value);
    match part.joint.kind {
        JointKind::Prismatic => {
            // Above the middle of the pulled-out tray.
            let (lo, hi) = part.mesh.bounds();
            let c = Vec3::new((lo.x + hi.x) * 0.5, hi.y - 0.02, (lo.z + hi.z) * 0.5 + 0.05);
            object.world_from_part(object.primary_part, &st).transform_point3(c)
        }
        JointKind::Revolute => {
            let (lo, hi) = object.base.bounds();
            let handle_y = part.handle_center().map(|c| c.y).unwrap_or((lo.y + hi.y) * 0.5);
            let (plo, phi) = part.mesh.bounds();
            let y = handle_y.clamp(plo.y + 0.1, phi.y - 0.1);
            let c = Vec3::new((plo.x + phi.x) * 0.5, y, hi.z - 0.12);
            object.world_from_base().transform_point3(c)
        }
    }
}
