//! [`RootPlan`]: where the body's ground point is, which way it faces, how fast it moves and in
//! what gait, on every frame. Locomotion and interactions are both written as a root plan; the
//! gait solver (`super::gait`) turns it into stepping legs, so every root motion — a walk across
//! the room or a half step back while a door swings — gets planted feet.
use glam::{Vec2, Vec3};
use serde::{Deserialize, Serialize};

use super::sequence::FPS;

/// The gait a frame is in; sets cadence, bob, arm swing and posture (see `super::gait`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GaitKind {
    Walk,
    Jog,
    Run,
    CrouchWalk,
    /// Short, slow repositioning steps during an interaction.
    Shuffle,
}

impl GaitKind {
    pub fn name(self) -> &'static str {
        match self {
            GaitKind::Walk => "walk",
            GaitKind::Jog => "jog",
            GaitKind::Run => "run",
            GaitKind::CrouchWalk => "crouch_walk",
            GaitKind::Shuffle => "shuffle",
        }
    }

    /// Typical speed range (m/s) for sampling.
    pub fn speed_range(self) -> (f32, f32) {
        match self {
            GaitKind::Walk => (0.8, 1.45),
            GaitKind::Jog => (2.0, 2.8),
            GaitKind::Run => (3.0, 4.2),
            GaitKind::CrouchWalk => (0.4, 0.8),
            GaitKind::Shuffle => (0.2, 0.6),
        }
    }

    /// Comfortable acceleration (m/s²) when starting and stopping.
    pub fn acceleration(self) -> f32 {
        match self {
            GaitKind::Walk => 1.4,
            GaitKind::Jog => 2.2,
            GaitKind::Run => 3.0,
            GaitKind::CrouchWalk => 1.0,
            GaitKind::Shuffle => 1.0,
        }
    }
}

/// Facing direction for a heading (yaw about +y): yaw 0 faces +z, the body's rest facing.
pub fn facing(yaw: f32) -> Vec2 {
    Vec2::new(yaw.sin(), yaw.cos())
}

/// Heading that faces `dir` (xz).
pub fn heading_of(dir: Vec2) -> f32 {
    dir.x.atan2(dir.y)
}

/// Shortest signed angle from `a` to `b`.
pub fn angle_diff(a: f32, b: f32) -> f32 {
    let mut d = (b - a) % std::f32::consts::TAU;
    if d > std::f32::consts::PI {
        d -= std::f32::consts::TAU;
    } else if d < -std::f32::consts::PI {
        d += std::f32::consts::TAU;
    }
    d
}

pub fn to_vec3(p: Vec2, y: f32) -> Vec3 {
    Vec3::new(p.x, y, p.y)
}

/// One frame of a root plan.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RootFrame {
    /// Ground point under the pelvis (x, z), metres.
    pub pos: Vec2,
    /// Facing yaw (radians, 0 faces +z).
    pub heading: f32,
    /// Gait for this frame.
    pub gait: GaitKind,
    /// Nominal gait speed (m/s) that sets cadence; 0 when standing.
    pub speed: f32,
    /// How far the pelvis is lowered from standing (metres; crouching to a low handle).
    pub crouch: f32,
    /// Extra forward trunk bend (radians; leaning in to reach).
    pub lean: f32,
    /// Where the head looks (world), if anywhere in particular.
    pub look_at: Option<Vec3>,
}

/// A per-frame root plan at [`FPS`].
#[derive(Clone, Debug, Default)]
pub struct RootPlan {
    pub frames: Vec<RootFrame>,
}

/// Minimum-jerk ease 0 → 1.
pub fn min_jerk(u: f32) -> f32 {
    let u = u.clamp(0.0, 1.0);
    u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)
}

/// How the facing evolves while walking a path.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Facing {
    /// Face along the path (normal walking), turning to the final heading over the last steps.
    Forward,
    /// Keep a fixed heading (side-stepping, backing up) blending to the final heading.
    Fixed(f32),
}

impl RootPlan {
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    pub fn last(&self) -> RootFrame {
        *self.frames.last().expect("a root plan starts with a frame")
    }

    /// A plan starting at `pos` facing `heading`, standing.
    pub fn start(pos: Vec2, heading: f32) -> Self {
        Self {
            frames: vec![RootFrame {
                pos,
                heading,
                gait: GaitKind::Walk,
                speed: 0.0,
                crouch: 0.0,
                lean: 0.0,
                look_at: None,
            }],
        }
    }

    fn push(&mut self, f: RootFrame) {
        self.frames.push(f);
    }

    /// Stands still for `secs`, optionally easing crouch/lean/look to new values.
    pub fn hold(&mut self, secs: f32, crouch: f32, lean: f32, look_at: Option<Vec3>) {
        let last = self.last();
        let n = (secs * FPS).round().max(1.0) as usize;
        for i in 1..=n {
            let u = min_jerk(i as f32 / n as f32);
            self.push(RootFrame {
                speed: 0.0,
                crouch: last.crouch + (crouch - last.crouch) * u,
                lean: last.lean + (lean - last.lean) * u,
                look_at: look_at.or(last.look_at),
                ..last
            });
        }
    }

    /// Walks along a smooth (cubic Hermite) path to `target`, ending facing `final_heading`
    /// and standing still: accelerates at the gait's comfortable rate to `cruise` m/s, then
    /// decelerates to stop on the target.
    pub fn walk_to(
        &mut self,
        target: Vec2,
        final_heading: f32,
        gait: GaitKind,
        cruise: f32,
        facing_mode: Facing,
        look_at: Option<Vec3>,
    ) {
        let start = self.last();
        let chord = target - start.pos;
        let dist = chord.length();
        if dist < 1e-3 {
            self.turn_to(final_heading, 0.6, look_at);
            return;
        }
        let move_dir0 = match facing_mode {
            Facing::Forward => facing(start.heading),
            Facing::Fixed(_) => chord / dist,
        };
        let move_dir1 = match facing_mode {
            Facing::Forward => facing(final_heading),
            Facing::Fixed(_) => chord / dist,
        };
        // Tangents a bit shorter than the chord keep the path from looping on short walks.
        let k = dist * 0.9;
        let (t0, t1) = (move_dir0 * k, move_dir1 * k);
        let hermite = |u: f32| {
            let (u2, u3) = (u * u, u * u * u);
            start.pos * (2.0 * u3 - 3.0 * u2 + 1.0)
                + t0 * (u3 - 2.0 * u2 + u)
                + target * (-2.0 * u3 + 3.0 * u2)
                + t1 * (u3 - u2)
        };
        // Arc-length table.
        let samples = 200;
        let mut pts = Vec::with_capacity(samples + 1);
        let mut arc = vec![0.0f32; samples + 1];
        for s in 0..=samples {
            pts.push(hermite(s as f32 / samples as f32));
            if s > 0 {
                arc[s] = arc[s - 1] + pts[s].distance(pts[s - 1]);
            }
        }
        let total = arc[samples];
        let at_arc = |d: f32| -> (Vec2, Vec2) {
            let d = d.clamp(0.0, total);
            let i = arc.partition_point(|&a| a < d).clamp(1, samples);
            let w = ((d - arc[i - 1]) / (arc[i] - arc[i - 1]).max(1e-9)).clamp(0.0, 1.0);
            let p = pts[i - 1].lerp(pts[i], w);
            let tangent = (pts[i] - pts[i - 1]).normalize_or(move_dir0);
            (p, tangent)
        };
        // Trapezoidal speed profile, triangular if the walk is too short to reach cruise.
        let acc = gait.acceleration();
        let v0 = start.speed.min(cruise);
        let vmax = cruise.min(((2.0 * acc * total + v0 * v0) / 2.0).sqrt());
        let dt = 1.0 / FPS;
        let (mut d, mut v) = (0.0f32, v0);
        loop {
            let remaining = total - d;
            let v_stop = (2.0 * acc * remaining.max(0.0)).sqrt();
            v = (v + acc * dt).min(vmax).min(v_stop);
            if remaining < 0.004 || (v < 0.02 && remaining < 0.03) {
                break;
            }
            d = (d + v.max(0.03) * dt).min(total);
            let (p, tangent) = at_arc(d);
            let progress = d / total;
            let heading = match facing_mode {
                Facing::Forward => {
                    // Face along the path, and over the last 0.6 m turn to the final heading.
                    let path_heading = heading_of(tangent);
                    let blend = min_jerk(1.0 - (remaining / 0.6).min(1.0));
                    path_heading + angle_diff(path_heading, final_heading) * blend
                }
                Facing::Fixed(h) => h + angle_diff(h, final_heading) * min_jerk(progress),
            };
            self.push(RootFrame {
                pos: p,
                heading,
                gait,
                speed: v,
                crouch: start.crouch * (1.0 - min_jerk(progress)),
                lean: start.lean * (1.0 - min_jerk(progress)),
                look_at: look_at.or(start.look_at),
            });
        }
        let last = self.last();
        if angle_diff(last.heading, final_heading).abs() > 0.05 {
            self.turn_to(final_heading, 0.5, look_at);
        }
        let end = self.frames.last_mut().expect("a root plan starts with a frame");
        end.pos = target;
        end.speed = 0.0;
    }

    /// Turns in place to `heading` over about `secs` (the gait solver adds the steps).
    pub fn turn_to(&mut self, heading: f32, secs: f32, look_at: Option<Vec3>) {
        let last = self.last();
        let diff = angle_diff(last.heading, heading);
        let secs = secs.max(diff.abs() / 1.3);
        let n = (secs * FPS).round().max(1.0) as usize;
        for i in 1..=n {
            let u = min_jerk(i as f32 / n as f32);
            self.push(RootFrame {
                heading: last.heading + diff * u,
                speed: 0.0,
                gait: GaitKind::Shuffle,
                look_at: look_at.or(last.look_at),
                ..last
            });
        }
    }

    /// Moves the root along explicit per-frame targets (an interaction that follows a door),
    /// in the shuffle gait.
    pub fn follow(&mut self, targets: &[(Vec2, f32, f32, f32)], look_at: Option<Vec3>) {
        let mut prev = self.last().pos;
        for &(pos, heading, crouch, lean) in targets {
            let speed = pos.distance(prev) * FPS;
            prev = pos;
            // Faster repositioning is walking, not shuffling.
            let gait = if speed > 0.45 { GaitKind::Walk } else { GaitKind::Shuffle };
            self.push(RootFrame {
                pos,
                heading,
                gait,
                speed,
                crouch,
                lean,
                look_at: look_at.or(self.last().look_at),
            });
        }
    }

    /// Moves to `pos` / `heading` with a minimum-jerk profile over `secs` (small repositioning).
    pub fn shift_to(
        &mut self,
        pos: Vec2,
        heading: f32,
        secs: f32,
        crouch: f32,
        lean: f32,
        look_at: Option<Vec3>,
    ) {
        let last = self.last();
        // Slow enough for the feet: the minimum-jerk peak (1.875× mean) stays under 0.55 m/s.
        let secs = secs.max(last.pos.distance(pos) * 1.875 / 0.55);
        let n = (secs * FPS).round().max(1.0) as usize;
        let diff = angle_diff(last.heading, heading);
        let targets: Vec<_> = (1..=n)
            .map(|i| {
                let u = min_jerk(i as f32 / n as f32);
                (
                    last.pos.lerp(pos, u),
                    last.heading + diff * u,
                    last.crouch + (crouch - last.crouch) * u,
                    last.lean + (lean - last.lean) * u,
                )
            })
            .collect();
        self.follow(&targets, look_at);
    }
}
