//! The gait solver: turns a [`RootPlan`] into a full-body motion with planted feet.
//!
//! 1. **Footsteps** (pass 1). Each foot has a *home* beside the ground point under the pelvis.
//!    While the plan moves, the feet alternate at the gait's cadence; a swing that lifts off at
//!    `t0` lands at `t1 = t0 + swing` on the home the foot will have at *mid-stance*, so the foot
//!    passes under the hip half-way through its stance, as in human walking. Standing still, a
//!    foot steps only when its home has drifted (turning on the spot, shuffling at a door), and
//!    never across the other foot.
//! 2. **Feet** (pass 2). A planted foot never slides: it rolls from heel strike to flat about
//!    the heel and lifts its heel about the ball before toe-off, with the toes staying flat.
//!    Swings follow a minimum-jerk arc between the exact lift-off and landing ankle positions.
//! 3. **Pelvis and legs**. The pelvis bobs (walk: up in single support; run: down in stance),
//!    sways over the support foot, twists with the swinging leg and leans with speed; its height
//!    is capped so every planted ankle stays reachable, then the hinge-knee IK places the legs.
//! 4. **Upper body**. Spine counter-rotation, a head that stabilises toward a look target, arms
//!    swinging against the legs with gait-dependent elbow bend, relaxed fingers.
use glam::{Mat3, Vec2, Vec3};

use super::ik::{set_finger, set_world_rotation, solve_leg, world_frames};
use super::limits::{JointAngles, JointLimits};
use super::rig::{aim, j, Rig};
use super::sequence::FPS;
use super::trajectory::{angle_diff, facing, min_jerk, to_vec3, GaitKind, RootPlan};
use crate::rng::SplitMix64;
use crate::skeleton::joints::Hand;
use crate::skeleton::Pose;

/// Per-sequence variation of how a person moves (sampled per sequence, so the corpus is not
/// one person's gait).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BodyStyle {
    pub arm_swing: f32,
    /// Half the lateral distance between the feet, metres.
    pub foot_half_width: f32,
    /// Extra forward lean, radians.
    pub lean: f32,
    /// Extra elbow bend, radians.
    pub elbow: f32,
    pub cadence_scale: f32,
    /// Relaxed finger curl (0 straight … 1 fist).
    pub finger_curl: f32,
    /// Toe-out angle of the planted feet, radians.
    pub toe_out: f32,
}

impl Default for BodyStyle {
    fn default() -> Self {
        Self {
            arm_swing: 1.0,
            foot_half_width: 0.095,
            lean: 0.0,
            elbow: 0.0,
            cadence_scale: 1.0,
            finger_curl: 0.3,
            toe_out: 0.1,
        }
    }
}

impl BodyStyle {
    pub fn sample(rng: &mut SplitMix64) -> Self {
        Self {
            arm_swing: rng.uniform(0.6, 1.35),
            foot_half_width: rng.uniform(0.08, 0.115),
            lean: rng.uniform(-0.03, 0.06),
            elbow: rng.uniform(-0.1, 0.25),
            cadence_scale: rng.uniform(0.92, 1.08),
            finger_curl: rng.uniform(0.2, 0.42),
            toe_out: rng.uniform(0.03, 0.18),
        }
    }
}

/// Gait parameters for a frame (blended over time so gait changes are smooth).
#[derive(Clone, Copy, Debug, Default)]
struct GaitParams {
    /// Steps per second.
    cadence: f32,
    /// Swing duration as a fraction of one stride (two steps).
    swing_fraction: f32,
    /// Peak ankle lift in swing, metres.
    step_height: f32,
    /// Walk-style rise in single support (metres; negative = run-style stance compression).
    bob: f32,
    /// Pelvis drop from rest height, metres.
    pelvis_drop: f32,
    lean: f32,
    arm_amplitude: f32,
    elbow_bend: f32,
    sway: f32,
    twist_gain: f32,
    foot_half_width: f32,
}

fn params_for(kind: GaitKind, speed: f32, style: &BodyStyle) -> GaitParams {
    let moving = (speed / 0.6).min(1.0);
    let p = match kind {
        GaitKind::Walk => GaitParams {
            cadence: 1.6 + 0.33 * speed,
            swing_fraction: 0.38,
            step_height: 0.05 + 0.02 * speed,
            bob: 0.022 * (speed / 1.3).min(1.3),
            pelvis_drop: 0.025 + 0.01 * speed,
            lean: 0.03 + 0.035 * speed,
            arm_amplitude: 0.32 * (speed / 1.3).min(1.25),
            elbow_bend: 0.3 + 0.12 * speed,
            sway: 0.3,
            twist_gain: 0.14,
            foot_half_width: style.foot_half_width,
        },
        GaitKind::Jog => GaitParams {
            cadence: 2.55 + 0.1 * (speed - 2.0),
            swing_fraction: 0.58,
            step_height: 0.11,
            bob: -0.035,
            pelvis_drop: 0.05,
            lean: 0.12,
            arm_amplitude: 0.55,
            elbow_bend: 1.35,
            sway: 0.12,
            twist_gain: 0.12,
            foot_half_width: style.foot_half_width * 0.7,
        },
        GaitKind::Run => GaitParams {
            cadence: 2.75 + 0.12 * (speed - 3.0),
            swing_fraction: 0.64,
            step_height: 0.16,
            bob: -0.05,
            pelvis_drop: 0.06,
            lean: 0.2,
            arm_amplitude: 0.75,
            elbow_bend: 1.55,
            sway: 0.08,
            twist_gain: 0.1,
            foot_half_width: style.foot_half_width * 0.6,
        },
        GaitKind::CrouchWalk => GaitParams {
            cadence: 1.4 + 0.5 * speed,
            swing_fraction: 0.36,
            step_height: 0.07,
            bob: 0.01,
            pelvis_drop: 0.24,
            lean: 0.42,
            arm_amplitude: 0.15,
            elbow_bend: 0.6,
            sway: 0.25,
            twist_gain: 0.1,
            foot_half_width: style.foot_half_width * 1.25,
        },
        GaitKind::Shuffle => GaitParams {
            cadence: 2.0,
            swing_fraction: 0.36,
            step_height: 0.045,
            bob: 0.008,
            pelvis_drop: 0.02,
            lean: 0.03,
            arm_amplitude: 0.06,
            elbow_bend: 0.28,
            sway: 0.35,
            twist_gain: 0.1,
            foot_half_width: style.foot_half_width,
        },
    };
    // Standing (speed → 0) relaxes toward a neutral stance.
    GaitParams {
        cadence: p.cadence * style.cadence_scale,
        lean: p.lean * (0.4 + 0.6 * moving) + style.lean,
        arm_amplitude: p.arm_amplitude * style.arm_swing * moving,
        elbow_bend: p.elbow_bend * (0.5 + 0.5 * moving) + style.elbow,
        pelvis_drop: if kind == GaitKind::CrouchWalk {
            p.pelvis_drop
        } else {
            0.015 + (p.pelvis_drop - 0.015) * moving
        },
        ..p
    }
}

/// Exponential smoothing forward and backward (zero phase), time constant `tau` seconds.
fn smooth_series(values: &mut [f32], tau: f32) {
    let a = 1.0 - (-1.0 / (FPS * tau)).exp();
    for i in 1..values.len() {
        values[i] = values[i - 1] + a * (values[i] - values[i - 1]);
    }
    for i in (0..values.len().saturating_sub(1)).rev() {
        values[i] = values[i + 1] + a * (values[i] - values[i + 1]);
    }
}

/// One planned step of one foot.
#[derive(Clone, Copy, Debug)]
pub struct Step {
    pub foot: usize,
    pub lift: usize,
    pub land: usize,
    pub from: Vec2,
    pub from_yaw: f32,
    pub to: Vec2,
    pub to_yaw: f32,
}

/// The result of the gait solver.
#[derive(Clone, Debug)]
pub struct BodyMotion {
    pub poses: Vec<Pose>,
    /// [left, right] foot planted, per frame.
    pub foot_contact: Vec<[bool; 2]>,
    pub steps: Vec<Step>,
    /// Largest distance between an ankle and its target (metres): 0 unless a plant was out
    /// of reach.
    pub max_leg_error_m: f32,
    /// Frame of the largest leg error.
    pub worst_leg_frame: usize,
}

/// Home of foot `foot` (0 left, 1 right) for a root frame: beside the ground point, toed out.
fn home(pos: Vec2, heading: f32, half_width: f32, toe_out: f32, foot: usize) -> (Vec2, f32) {
    let side = if foot == 0 { 1.0 } else { -1.0 };
    // The body's left (+x at heading 0) is facing rotated by +90° about y.
    let f = facing(heading);
    let left = Vec2::new(f.y, -f.x);
    (pos + left * side * half_width, heading + side * toe_out)
}

/// Pass 1: plan the footsteps of `plan`.
pub fn plan_steps(plan: &RootPlan, style: &BodyStyle) -> Vec<Step> {
    let n = plan.len();
    let params: Vec<GaitParams> =
        plan.frames.iter().map(|f| params_for(f.gait, f.speed, style)).collect();
    let home_at = |i: usize, foot: usize| {
        let i = i.min(n - 1);
        let f = &plan.frames[i];
        home(f.pos, f.heading, params[i].foot_half_width, style.toe_out, foot)
    };
    let mut plant = [home_at(0, 0), home_at(0, 1)];
    let mut swing_until = [0usize; 2];
    let mut next_step = 0usize;
    let mut last_foot: Option<usize> = None;
    let mut last_step_frame = 0usize;
    let mut steps = Vec::new();
    for i in 0..n {
        if i < next_step {
            continue;
        }
        // Cadence from the speed the body will have during this step, not the current one, so
        // the first step out of a standstill is a real step.
        let ahead = (i + (0.3 * FPS) as usize).min(n - 1);
        let p = params_for(
            plan.frames[ahead].gait,
            plan.frames[i..=ahead].iter().map(|f| f.speed).fold(0.0, f32::max),
            style,
        );
        let period = 1.0 / p.cadence;
        let period_frames = (period * FPS).round() as usize;
        let swing_frames = ((p.swing_fraction * 2.0 * period * FPS).round() as usize).max(7);
        let land = i + swing_frames;
        let mid = land + (2 * period_frames).saturating_sub(swing_frames) / 2;
        let drift = |foot: usize| {
            let (h, yaw) = home_at(mid, foot);
            (h.distance(plant[foot].0), angle_diff(plant[foot].1, yaw).abs())
        };
        let moving = plan.frames[i..(i + period_frames).min(n)].iter().any(|f| f.speed > 0.08);
        let needs = |foot: usize| {
            let (d, a) = drift(foot);
            d > 0.05 || a > 0.2
        };
        if !(moving || needs(0) || needs(1)) {
            continue;
        }
        // Alternate while in rhythm; after a pause lead with the foot that has drifted more
        // (the one on the side of the motion).
        let foot = match last_foot {
            Some(f) if i - last_step_frame <= 2 * period_frames => 1 - f,
            _ => {
                let (d0, a0) = drift(0);
                let (d1, a1) = drift(1);
                if d0 + 0.3 * a0 >= d1 + 0.3 * a1 {
                    0
                } else {
                    1
                }
            }
        };
        if swing_until[foot] > i {
            continue;
        }
        // Walking keeps one foot down: wait for the other foot to land.
        if p.swing_fraction < 0.5 && swing_until[1 - foot] > i {
            continue;
        }
        let (mut to, to_yaw) = home_at(mid, foot);
        // Never cross over: keep the landing at least 6 cm to the foot's own side of the other.
        let f = facing(plan.frames[mid.min(n - 1)].heading);
        let left = Vec2::new(f.y, -f.x);
        let side = if foot == 0 { 1.0 } else { -1.0 };
        let other = plant[1 - foot].0;
        let lateral = (to - other).dot(left) * side;
        if lateral < 0.06 {
            to += left * side * (0.06 - lateral);
        }
        let land = land.min(n.saturating_sub(1).max(i + 1));
        // Land within reach of where the pelvis will be at landing: a leg is only so long.
        let (h_land, _) = home_at(land, foot);
        let reach = if p.swing_fraction > 0.5 { 0.55 } else { 0.38 };
        let off = to - h_land;
        if off.length() > reach {
            to = h_land + off.normalize() * reach;
        }
        steps.push(Step {
            foot,
            lift: i,
            land,
            from: plant[foot].0,
            from_yaw: plant[foot].1,
            to,
            to_yaw,
        });
        plant[foot] = (to, to_yaw);
        swing_until[foot] = land + 2;
        last_foot = Some(foot);
        last_step_frame = i;
        next_step = i + period_frames.max(6);
    }
    steps
}

/// Heel-strike toe-up pitch and toe-off heel-rise pitch (radians) for a gait.
fn roll_angles(kind: GaitKind, speed: f32) -> (f32, f32) {
    match kind {
        GaitKind::Walk => (0.12 + 0.05 * speed, 0.35 + 0.1 * speed),
        GaitKind::Jog | GaitKind::Run => (0.05, 0.6),
        GaitKind::CrouchWalk => (0.08, 0.45),
        GaitKind::Shuffle => (0.03, 0.15),
    }
}

/// World rotation of a foot at yaw `yaw` pitched toe-up by `pitch`.
fn foot_rotation(yaw: f32, pitch: f32) -> Mat3 {
    Mat3::from_rotation_y(yaw) * Mat3::from_rotation_x(-pitch)
}

/// Per-frame ankle target and foot orientation of one foot.
#[derive(Clone, Copy, Debug)]
struct FootFrame {
    ankle: Vec3,
    rot: Mat3,
    /// Toe joint world rotation (flat on the ground while the heel is up).
    toe: Mat3,
    planted: bool,
}

/// Pass 2: foot trajectories for all frames.
fn foot_frames(
    rig: &Rig,
    plan: &RootPlan,
    steps: &[Step],
    style: &BodyStyle,
    foot: usize,
) -> Vec<FootFrame> {
    let n = plan.len();
    let leg = &rig.legs[foot];
    let ball = leg.ball_from_ankle;
    let heel = leg.heel_from_ankle;
    let ankle_h = leg.ankle_height;
    // Ankle of a foot pivoting about its heel (strike) or ball (toe-off) at a ground point.
    let ankle_heel_pivot = |g: Vec2, yaw: f32, pitch: f32| {
        let flat = Mat3::from_rotation_y(yaw);
        let heel_world = to_vec3(g, 0.0) + flat * Vec3::new(heel.x, 0.0, heel.z);
        heel_world - foot_rotation(yaw, pitch) * heel
    };
    let ankle_ball_pivot = |g: Vec2, yaw: f32, pitch: f32| {
        let flat = Mat3::from_rotation_y(yaw);
        let ball_world = to_vec3(g, ankle_h) + flat * ball;
        ball_world - foot_rotation(yaw, pitch) * ball
    };
    let my: Vec<&Step> = steps.iter().filter(|s| s.foot == foot).collect();
    let (first_pos, first_yaw) = my.first().map(|s| (s.from, s.from_yaw)).unwrap_or_else(|| {
        let f = plan.frames[0];
        home(f.pos, f.heading, style.foot_half_width, style.toe_out, foot)
    });
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let f = plan.frames[i];
        let (strike, toe_off) = roll_angles(f.gait, f.speed);
        // Which step are we in or after?
        let current = my.iter().position(|s| i >= s.lift && i < s.land);
        if let Some(k) = current {
            let s = my[k];
            let u = (i - s.lift) as f32 / (s.land - s.lift) as f32;
            let a0 = ankle_ball_pivot(s.from, s.from_yaw, -toe_off);
            let a1 = ankle_heel_pivot(s.to, s.to_yaw, strike);
            let e = min_jerk(u);
            let params = params_for(f.gait, f.speed, style);
            let step_len = s.from.distance(s.to);
            let lift_h = params.step_height * (0.35 + 0.65 * (step_len / 0.5).min(1.0));
            // Peak lift early in the swing (toe clearance matters most right after toe-off).
            let lift = lift_h * (std::f32::consts::PI * u.powf(0.8)).sin().max(0.0);
            let ankle = a0.lerp(a1, e) + Vec3::Y * lift;
            let yaw = s.from_yaw + angle_diff(s.from_yaw, s.to_yaw) * e;
            // Pitch: heel-up at lift-off → slightly toe-up mid-swing → strike pitch at landing.
            let pitch = if u < 0.5 {
                -toe_off + (toe_off + 0.1) * min_jerk(u / 0.5)
            } else {
                0.1 + (strike - 0.1) * min_jerk((u - 0.5) / 0.5)
            };
            out.push(FootFrame {
                ankle,
                rot: foot_rotation(yaw, pitch),
                toe: foot_rotation(yaw, pitch * 0.5),
                planted: false,
            });
            continue;
        }
        // Planted: on the last landed step's target (or the start).
        let prev = my.iter().rev().find(|s| s.land <= i);
        let next = my.iter().find(|s| s.lift > i);
        let (g, yaw, landed_at) = match prev {
            Some(s) => (s.to, s.to_yaw, Some(s.land)),
            None => (first_pos, first_yaw, None),
        };
        let rollin = 4usize;
        let heel_off =
            ((0.18 * 2.0 / params_for(f.gait, f.speed, style).cadence) * FPS).round() as usize;
        let (ankle, rot, toe) = match (landed_at, next) {
            (Some(l), _) if i < l + rollin => {
                let pitch = strike * (1.0 - min_jerk((i - l) as f32 / rollin as f32));
                (
                    ankle_heel_pivot(g, yaw, pitch),
                    foot_rotation(yaw, pitch),
                    foot_rotation(yaw, pitch),
                )
            }
            (_, Some(nx)) if nx.lift <= i + heel_off && nx.lift > i => {
                let w = 1.0 - (nx.lift - i) as f32 / heel_off.max(1) as f32;
                let pitch = -toe_off * min_jerk(w);
                (
                    ankle_ball_pivot(g, yaw, pitch),
                    foot_rotation(yaw, pitch),
                    Mat3::from_rotation_y(yaw),
                )
            }
            _ => (to_vec3(g, ankle_h), Mat3::from_rotation_y(yaw), Mat3::from_rotation_y(yaw)),
        };
        out.push(FootFrame { ankle, rot, toe, planted: true });
    }
    out
}

/// Solves the full body for a root plan. `upper` can override the upper body per frame (the
/// interaction layer uses it to reach and grasp); it runs after the locomotion upper body.
pub fn solve(rig: &Rig, limits: &JointLimits, plan: &RootPlan, style: &BodyStyle) -> BodyMotion {
    let n = plan.len();
    let steps = plan_steps(plan, style);
    let feet = [foot_frames(rig, plan, &steps, style, 0), foot_frames(rig, plan, &steps, style, 1)];
    let params: Vec<GaitParams> =
        plan.frames.iter().map(|f| params_for(f.gait, f.speed, style)).collect();
    let series = |f: &dyn Fn(&GaitParams) -> f32, tau: f32| {
        let mut v: Vec<f32> = params.iter().map(f).collect();
        smooth_series(&mut v, tau);
        v
    };
    let drop = series(&|p| p.pelvis_drop, 0.2);
    let lean = series(&|p| p.lean, 0.25);
    let arm_amp = series(&|p| p.arm_amplitude, 0.2);
    let elbow = series(&|p| p.elbow_bend, 0.25);
    let sway_gain = series(&|p| p.sway, 0.3);
    let twist_gain = series(&|p| p.twist_gain, 0.3);
    let bob_amp = series(&|p| p.bob, 0.2);
    let mut crouch: Vec<f32> = plan.frames.iter().map(|f| f.crouch).collect();
    smooth_series(&mut crouch, 0.1);
    let mut extra_lean: Vec<f32> = plan.frames.iter().map(|f| f.lean).collect();
    smooth_series(&mut extra_lean, 0.1);

    // Pelvis ground position with sway toward the support foot, low-passed.
    let mut sway_x = vec![0.0f32; n];
    let mut sway_z = vec![0.0f32; n];
    for i in 0..n {
        let f = plan.frames[i];
        let support: Vec<Vec3> =
            (0..2).filter(|&ft| feet[ft][i].planted).map(|ft| feet[ft][i].ankle).collect();
        if support.is_empty() {
            continue;
        }
        let c = support.iter().fold(Vec3::ZERO, |a, b| a + *b) / support.len() as f32;
        let fwd = facing(f.heading);
        let left = Vec2::new(fwd.y, -fwd.x);
        let lateral = (Vec2::new(c.x, c.z) - f.pos).dot(left) * sway_gain[i];
        sway_x[i] = left.x * lateral;
        sway_z[i] = left.y * lateral;
    }
    smooth_series(&mut sway_x, 0.12);
    smooth_series(&mut sway_z, 0.12);

    // Bob from each foot's swing / stance progress.
    let mut bob = vec![0.0f32; n];
    for s in &steps {
        for i in s.lift..s.land.min(n) {
            let u = (i - s.lift) as f32 / (s.land - s.lift) as f32;
            let a = bob_amp[i];
            if a >= 0.0 {
                bob[i] += a * (std::f32::consts::PI * u).sin();
            }
        }
    }
    for i in 0..n {
        let a = bob_amp[i];
        if a < 0.0 {
            // Runs: lowest at mid-stance of a single-supporting foot.
            for ft in 0..2 {
                if feet[ft][i].planted && !feet[1 - ft][i].planted {
                    let (mut a0, mut b0) = (i, i);
                    while a0 > 0 && feet[ft][a0 - 1].planted {
                        a0 -= 1;
                    }
                    while b0 + 1 < n && feet[ft][b0 + 1].planted {
                        b0 += 1;
                    }
                    let u = (i - a0) as f32 / (b0 - a0).max(1) as f32;
                    bob[i] += a * (std::f32::consts::PI * u).sin();
                }
            }
        }
    }
    smooth_series(&mut bob, 0.05);

    // Pelvis yaw twist from the feet's fore-aft split.
    let fwd_split: Vec<f32> = (0..n)
        .map(|i| {
            let fwd = facing(plan.frames[i].heading);
            let d = feet[0][i].ankle - feet[1][i].ankle;
            Vec2::new(d.x, d.z).dot(fwd)
        })
        .collect();

    // Pelvis height, capped so both ankles stay reachable.
    let reach = |leg: usize| 0.995 * (rig.legs[leg].thigh_length + rig.legs[leg].shin_length);
    let mut height = vec![0.0f32; n];
    let mut cap = vec![f32::INFINITY; n];
    for i in 0..n {
        let f = plan.frames[i];
        height[i] = rig.pelvis_height - drop[i] - crouch[i] + bob[i];
        let rot = Mat3::from_rotation_y(f.heading);
        for leg in 0..2 {
            let hip = rot * rig.hip_from_pelvis[leg];
            let a = feet[leg][i].ankle;
            let p = Vec2::new(f.pos.x + sway_x[i] + hip.x, f.pos.y + sway_z[i] + hip.z);
            let dxz = p.distance(Vec2::new(a.x, a.z));
            let r = reach(leg);
            let hy = a.y + (r * r - dxz * dxz).max(0.0).sqrt();
            cap[i] = cap[i].min(hy - hip.y);
        }
    }
    // Soft cap: blend into the cap a little before reaching it, then hard-clamp.
    // A cap far below standing means a plant is out of reach; accept the foot error rather
    // than sink the body to the floor (the leg error is reported).
    for c in cap.iter_mut() {
        *c = c.max(rig.pelvis_height - 0.35);
    }
    for i in 0..n {
        height[i] = height[i].min(cap[i] - 0.004);
    }
    let mut smoothed = height.clone();
    smooth_series(&mut smoothed, 0.04);
    for i in 0..n {
        height[i] = smoothed[i].min(cap[i] - 0.002);
    }

    let mut poses = Vec::with_capacity(n);
    let mut max_leg_error_m: f32 = 0.0;
    let mut worst_leg_frame = 0;
    let spine = [j("spine1"), j("spine2"), j("spine3")];
    let (neck, head) = (j("neck"), j("head"));
    for i in 0..n {
        let f = plan.frames[i];
        let mut pose = rig.skeleton.rest_pose();
        pose.root_translation = Vec3::new(f.pos.x + sway_x[i], height[i], f.pos.y + sway_z[i]);
        // The pelvis turns partly toward where the feet point (turning on the spot), so the
        // hips need not twist past their range.
        let planted_yaws: Vec<f32> = (0..2)
            .filter(|&ft| feet[ft][i].planted)
            .map(|ft| {
                let fw = feet[ft][i].rot * Vec3::Z;
                fw.x.atan2(fw.z)
            })
            .collect();
        let feet_yaw = match planted_yaws.len() {
            0 => f.heading,
            1 => planted_yaws[0],
            _ => planted_yaws[0] + angle_diff(planted_yaws[0], planted_yaws[1]) * 0.5,
        };
        let twist = -twist_gain[i] * fwd_split[i] + 0.5 * angle_diff(f.heading, feet_yaw);
        let list = 0.25
            * (bob[i] / 0.03).clamp(-1.0, 1.0)
            * 0.05
            * if fwd_split[i] > 0.0 { 1.0 } else { -1.0 };
        let total_lean = lean[i] + extra_lean[i];
        pose.rotations[0] = Mat3::from_rotation_y(f.heading + twist)
            * Mat3::from_rotation_x(total_lean * 0.25)
            * Mat3::from_rotation_z(list);
        for leg in 0..2 {
            let ff = feet[leg][i];
            let pole = ff.rot * Vec3::Z + pose.rotations[0] * Vec3::Z;
            let err = solve_leg(
                rig,
                limits,
                &mut pose,
                leg,
                ff.ankle,
                ff.rot,
                Vec3::new(pole.x, 0.0, pole.z),
            );
            if err > max_leg_error_m {
                max_leg_error_m = err;
                worst_leg_frame = i;
            }
            set_world_rotation(limits, &mut pose, rig.legs[leg].toe, ff.toe);
        }
        // Spine: finish the lean and counter-rotate the chest against the pelvis twist.
        let shares = [0.4, 0.3, 0.3];
        for (k, &s) in spine.iter().enumerate() {
            pose.rotations[s] = limits.clamp(
                s,
                Mat3::from_rotation_y(-twist * 0.9 * shares[k] - 0.0)
                    * Mat3::from_rotation_x(total_lean * 0.75 * shares[k])
                    * Mat3::from_rotation_z(-list * shares[k]),
            );
        }
        // Head: keep the gaze level (or on the look target).
        let (rot, pos) = world_frames(rig, &pose);
        let look = f.look_at.unwrap_or_else(|| to_vec3(f.pos + facing(f.heading) * 3.0, 1.0));
        let to = look - pos[head];
        let yaw = to.x.atan2(to.z);
        let yaw = f.heading + angle_diff(f.heading, yaw).clamp(-1.2, 1.2);
        let pitch = (-to.y).atan2(Vec2::new(to.x, to.z).length()).clamp(-0.5, 0.9);
        let want = Mat3::from_rotation_y(yaw) * Mat3::from_rotation_x(pitch);
        let chest = rot[spine[2]];
        let delta = chest.transpose() * want;
        let neck_part = glam::Quat::IDENTITY.slerp(glam::Quat::from_mat3(&delta), 0.4);
        pose.rotations[neck] = limits.clamp(neck, Mat3::from_quat(neck_part));
        set_world_rotation(limits, &mut pose, head, want);
        // Arms.
        for hand in Hand::BOTH {
            let swing = arm_amp[i]
                * (fwd_split[i] / 0.3).clamp(-1.0, 1.0)
                * if hand == Hand::Left { -1.0 } else { 1.0 };
            relaxed_arm(rig, limits, &mut pose, hand, swing, elbow[i], style.finger_curl);
        }
        poses.push(pose);
    }
    let foot_contact = (0..n).map(|i| [feet[0][i].planted, feet[1][i].planted]).collect();
    BodyMotion { poses, foot_contact, steps, max_leg_error_m, worst_leg_frame }
}

/// A hanging, swinging arm: shoulder flexion `swing` (radians, + forward), total elbow bend
/// `elbow` (radians from straight), palm toward the thigh, relaxed fingers.
pub fn relaxed_arm(
    rig: &Rig,
    limits: &JointLimits,
    pose: &mut Pose,
    hand: Hand,
    swing: f32,
    elbow: f32,
    finger_curl: f32,
) {
    let a = &rig.arms[hand as usize];
    let (rot, _) = world_frames(rig, pose);
    let chest = rot[j("spine3")];
    let side = if hand == Hand::Left { 1.0 } else { -1.0 };
    let (down, fwd, out) = (chest * Vec3::NEG_Y, chest * Vec3::Z, chest * Vec3::X * side);
    let abduct: f32 = 0.16;
    let dir0 = down * abduct.cos() + out * abduct.sin();
    let upper = (dir0 * swing.cos() + fwd * swing.sin()).normalize();
    let flex_axis = chest * Vec3::NEG_X;
    let u0 = rig.rest(a.elbow) - rig.rest(a.shoulder);
    let shoulder_world = aim(u0, a.elbow_flex_axis, upper, flex_axis);
    set_world_rotation(limits, pose, a.shoulder, shoulder_world);
    let rest_angle = u0.angle_between(rig.rest(a.wrist) - rig.rest(a.elbow));
    let el = limits.elbow(hand);
    let local = el.compose(JointAngles { flex: elbow - rest_angle, side: 0.0, twist: 0.0 });
    pose.rotations[a.elbow] = el.clamp(local);
    // Palm toward the thigh: hand continues the forearm, palm medial and a little back. The
    // forearm carries the pronation (the wrist barely twists).
    let (rot, pos) = world_frames(rig, pose);
    let fore = (pos[a.wrist] - pos[a.elbow]).normalize();
    let palm_target = -out * 0.9 - fwd * 0.3;
    let want = aim(a.hand_dir, a.palm_normal, (fore + fwd * 0.08).normalize(), palm_target);
    let need = rot[a.elbow].transpose() * want;
    if let Some(wl) = limits.limits[a.wrist] {
        let t = wl.angles(need).twist;
        let mut ang = el.angles(pose.rotations[a.elbow]);
        ang.twist += t;
        pose.rotations[a.elbow] = el.clamp(el.compose(ang));
    }
    set_world_rotation(limits, pose, a.wrist, want);
    for finger in 0..5 {
        let c = if finger == 4 {
            finger_curl * 0.5
        } else {
            finger_curl * (1.0 + 0.25 * (finger as f32 - 1.0).max(0.0) / 2.0)
        };
        let spread = [0.05, 0.0, -0.1, -0.05, 0.0][finger];
        set_finger(rig, limits, pose, hand, finger, c.min(1.0), spread);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::rig::tests::test_rig;
    use crate::data::trajectory::Facing;

    fn check_plan(plan: &RootPlan, what: &str) -> (f32, usize) {
        let rig = test_rig();
        let limits = JointLimits::new(&rig);
        let m = solve(&rig, &limits, plan, &BodyStyle::default());
        let mut worst_slide: f32 = 0.0;
        for i in 1..m.poses.len() {
            for leg in 0..2 {
                if m.foot_contact[i][leg] && m.foot_contact[i - 1][leg] {
                    let (_, p0) = world_frames(&rig, &m.poses[i - 1]);
                    let (_, p1) = world_frames(&rig, &m.poses[i]);
                    let l = &rig.legs[leg];
                    // Ball or heel: at least one of them is fixed on every stance frame.
                    let ball =
                        Vec2::new(p1[l.toe].x - p0[l.toe].x, p1[l.toe].z - p0[l.toe].z).length();
                    let ank =
                        Vec2::new(p1[l.ankle].x - p0[l.ankle].x, p1[l.ankle].z - p0[l.ankle].z)
                            .length();
                    worst_slide = worst_slide.max(ball.min(ank + 0.0));
                }
            }
        }
        let violations: usize = m.poses.iter().map(|p| limits.violations(p).len()).sum();
        eprintln!("{what}: leg err {:.2} cm, {} frames, {} steps, worst stance slide {:.2} cm, {violations} limit violations", m.max_leg_error_m * 100.0, m.poses.len(), m.steps.len(), worst_slide * 100.0);
        (worst_slide, violations)
    }

    #[test]
    fn walks_and_turns_with_planted_feet() {
        for (gait, speed) in [
            (GaitKind::Walk, 1.3),
            (GaitKind::Run, 3.5),
            (GaitKind::CrouchWalk, 0.6),
            (GaitKind::Jog, 2.4),
        ] {
            let mut plan = RootPlan::start(Vec2::ZERO, 0.0);
            plan.walk_to(Vec2::new(2.0, 4.0), 1.2, gait, speed, Facing::Forward, None);
            plan.hold(0.5, 0.0, 0.0, None);
            plan.turn_to(-1.5, 1.0, None);
            let (slide, violations) = check_plan(&plan, gait.name());
            assert!(slide < 0.01, "{}: stance foot slid {slide} m in one frame", gait.name());
            assert_eq!(violations, 0);
        }
    }
}
