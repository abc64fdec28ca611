//! Joint-rotation limits: one row per joint in [`LIMIT_TABLE`], in each joint's anatomical frame,
//! so that IK, synthesis and augmentation produce poses a human body can take, and so that the
//! corpus can be checked for violations.
//!
//! A local rotation is split swing–twist about the joint's bone axis (rest direction to its
//! child): `q = q_swing · q_twist`. The twist angle is limited to a range, and the swing
//! rotation vector (perpendicular to the bone) is limited per component along a *flexion* axis
//! `f` and a *side* axis `s = t × f` (abduction / lateral bend / deviation). Angles are relative to
//! the rest pose (the MakeHuman A-pose), which is why the shoulders, for instance, can adduct by
//! 85° (the arm rests 50° out from the body).
//!
//! Rows are written for the left side and the midline; right-side joints use the mirror image
//! (a rotation axis is a pseudo-vector: mirroring x ↦ −x maps an axis (x, y, z) to (x, −y, −z)).
use glam::{Mat3, Quat, Vec3};

use super::rig::{j, Rig};
use crate::skeleton::joints::{Hand, JOINT_NAMES, NUM_JOINTS};
use crate::skeleton::Pose;

/// How a row picks its flexion axis.
#[derive(Clone, Copy, Debug)]
enum Flex {
    /// A fixed rest-frame axis (left-side convention).
    Axis(Vec3),
    /// The elbow's rest hinge axis ([`super::rig::ArmRig::elbow_flex_axis`]).
    Elbow,
    /// Curling toward the palm: `bone × palm_normal`.
    Palm,
}

/// One row: joint name, child that defines the bone axis (`None`: a fixed rest axis), flexion
/// axis, side-axis sign, and (flex, side, twist) ranges in degrees.
struct Row {
    joint: &'static str,
    child: Option<&'static str>,
    fallback_bone: Vec3,
    flex_axis: Flex,
    flex: (f32, f32),
    side: (f32, f32),
    twist: (f32, f32),
}

const fn row(
    joint: &'static str,
    child: Option<&'static str>,
    fallback_bone: Vec3,
    flex_axis: Flex,
    flex: (f32, f32),
    side: (f32, f32),
    twist: (f32, f32),
) -> Row {
    Row { joint, child, fallback_bone, flex_axis, flex, side, twist }
}

const X: Vec3 = Vec3::X;
const NX: Vec3 = Vec3::NEG_X;
const Z: Vec3 = Vec3::Z;
const UP: Vec3 = Vec3::Y;
const FWD: Vec3 = Vec3::Z;

/// The limits table (degrees, relative to the rest pose). Sources: standard clinical ranges of
/// motion (e.g. AAOS), narrowed where a generated or retargeted pose should never go.
#[rustfmt::skip]
const LIMIT_TABLE: &[Row] = &[
    //  joint            child           bone if none  flexion axis         flex          side          twist
    row("spine1",        Some("spine2"),  UP,  Flex::Axis(X),     (-25.0, 45.0),  (-25.0, 25.0), (-30.0, 30.0)),
    row("spine2",        Some("spine3"),  UP,  Flex::Axis(X),     (-20.0, 35.0),  (-20.0, 20.0), (-25.0, 25.0)),
    row("spine3",        Some("neck"),    UP,  Flex::Axis(X),     (-20.0, 30.0),  (-20.0, 20.0), (-25.0, 25.0)),
    row("neck",          Some("head"),    UP,  Flex::Axis(X),     (-40.0, 50.0),  (-30.0, 30.0), (-50.0, 50.0)),
    row("head",          None,            UP,  Flex::Axis(X),     (-40.0, 40.0),  (-30.0, 30.0), (-50.0, 50.0)),
    row("left_hip",      Some("left_knee"),   UP, Flex::Axis(NX), (-45.0, 125.0), (-35.0, 60.0), (-45.0, 45.0)),
    row("left_knee",     Some("left_ankle"),  UP, Flex::Axis(X),  (-5.0, 150.0),  (-12.0, 12.0), (-30.0, 30.0)),
    row("left_ankle",    Some("left_foot"),   UP, Flex::Axis(X),  (-35.0, 55.0),  (-30.0, 30.0), (-30.0, 30.0)),
    row("left_foot",     None,            FWD, Flex::Axis(X),     (-60.0, 30.0),  (-10.0, 10.0), (-10.0, 10.0)),
    row("left_collar",   Some("left_shoulder"), UP, Flex::Axis(Z), (-15.0, 35.0), (-30.0, 30.0), (-20.0, 20.0)),
    row("left_shoulder", Some("left_elbow"),    UP, Flex::Axis(NX), (-70.0, 170.0), (-85.0, 130.0), (-95.0, 95.0)),
    row("left_elbow",    Some("left_wrist"),    UP, Flex::Elbow,   (-48.0, 105.0), (-15.0, 15.0), (-85.0, 85.0)),
    row("left_wrist",    Some("left_middle1"),  UP, Flex::Palm,    (-70.0, 80.0),  (-35.0, 30.0), (-25.0, 25.0)),
    row("left_index1",   Some("left_index2"),   UP, Flex::Palm,    (-20.0, 95.0),  (-20.0, 20.0), (-15.0, 15.0)),
    row("left_index2",   Some("left_index3"),   UP, Flex::Palm,    (-5.0, 110.0),  (-8.0, 8.0),   (-10.0, 10.0)),
    row("left_index3",   None,            FWD, Flex::Palm,         (-5.0, 90.0),   (-8.0, 8.0),   (-10.0, 10.0)),
    row("left_middle1",  Some("left_middle2"),  UP, Flex::Palm,    (-20.0, 95.0),  (-20.0, 20.0), (-15.0, 15.0)),
    row("left_middle2",  Some("left_middle3"),  UP, Flex::Palm,    (-5.0, 110.0),  (-8.0, 8.0),   (-10.0, 10.0)),
    row("left_middle3",  None,            FWD, Flex::Palm,         (-5.0, 90.0),   (-8.0, 8.0),   (-10.0, 10.0)),
    row("left_pinky1",   Some("left_pinky2"),   UP, Flex::Palm,    (-20.0, 95.0),  (-25.0, 20.0), (-15.0, 15.0)),
    row("left_pinky2",   Some("left_pinky3"),   UP, Flex::Palm,    (-5.0, 110.0),  (-8.0, 8.0),   (-10.0, 10.0)),
    row("left_pinky3",   None,            FWD, Flex::Palm,         (-5.0, 90.0),   (-8.0, 8.0),   (-10.0, 10.0)),
    row("left_ring1",    Some("left_ring2"),    UP, Flex::Palm,    (-20.0, 95.0),  (-20.0, 20.0), (-15.0, 15.0)),
    row("left_ring2",    Some("left_ring3"),    UP, Flex::Palm,    (-5.0, 110.0),  (-8.0, 8.0),   (-10.0, 10.0)),
    row("left_ring3",    None,            FWD, Flex::Palm,         (-5.0, 90.0),   (-8.0, 8.0),   (-10.0, 10.0)),
    row("left_thumb1",   Some("left_thumb2"),   UP, Flex::Palm,    (-35.0, 75.0),  (-45.0, 45.0), (-45.0, 45.0)),
    row("left_thumb2",   Some("left_thumb3"),   UP, Flex::Palm,    (-15.0, 80.0),  (-15.0, 15.0), (-20.0, 20.0)),
    row("left_thumb3",   None,            FWD, Flex::Palm,         (-15.0, 90.0),  (-10.0, 10.0), (-15.0, 15.0)),
];

/// Limits of one joint in its anatomical frame (radians).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimit {
    /// Unit bone (twist) axis, rest frame.
    pub twist_axis: Vec3,
    /// Unit flexion axis ⊥ twist axis.
    pub flex_axis: Vec3,
    /// Unit side axis = twist × flex.
    pub side_axis: Vec3,
    pub flex: (f32, f32),
    pub side: (f32, f32),
    pub twist: (f32, f32),
}

/// Swing–twist angles of a local rotation in a joint's frame (radians).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointAngles {
    pub flex: f32,
    pub side: f32,
    pub twist: f32,
}

impl JointLimit {
    pub fn angles(&self, local: Mat3) -> JointAngles {
        let q = Quat::from_mat3(&local).normalize();
        let q = if q.w < 0.0 { -q } else { q };
        let v = Vec3::new(q.x, q.y, q.z);
        let p = self.twist_axis * v.dot(self.twist_axis);
        let twist_q = Quat::from_xyzw(p.x, p.y, p.z, q.w);
        let (twist_q, twist) = if twist_q.length_squared() < 1e-12 {
            (Quat::IDENTITY, 0.0)
        } else {
            let t = twist_q.normalize();
            (t, 2.0 * v.dot(self.twist_axis).atan2(q.w))
        };
        let swing = (q * twist_q.inverse()).to_scaled_axis();
        JointAngles {
            flex: swing.dot(self.flex_axis),
            side: swing.dot(self.side_axis),
            twist: wrap(twist),
        }
    }

    pub fn compose(&self, a: JointAngles) -> Mat3 {
        let swing = Quat::from_scaled_axis(self.flex_axis * a.flex + self.side_axis * a.side);
        Mat3::from_quat(swing * Quat::from_axis_angle(self.twist_axis, a.twist))
    }

    /// The local rotation with each angle clamped into its range.
    pub fn clamp(&self, local: Mat3) -> Mat3 {
        let a = self.angles(local);
        let c = JointAngles {
            flex: a.flex.clamp(self.flex.0, self.flex.1),
            side: a.side.clamp(self.side.0, self.side.1),
            twist: a.twist.clamp(self.twist.0, self.twist.1),
        };
        if c == a {
            local
        } else {
            self.compose(c)
        }
    }

    /// How far (radians) the rotation lies outside the ranges (0 if inside).
    pub fn violation(&self, local: Mat3) -> f32 {
        let a = self.angles(local);
        let over = |v: f32, (lo, hi): (f32, f32)| (lo - v).max(v - hi).max(0.0);
        over(a.flex, self.flex).max(over(a.side, self.side)).max(over(a.twist, self.twist))
    }
}

fn wrap(a: f32) -> f32 {
    let t = std::f32::consts::TAU;
    let mut a = a % t;
    if a > t / 2.0 {
        a -= t;
    } else if a < -t / 2.0 {
        a += t;
    }
    a
}

/// Limits of every joint of a skeleton (`None` for the free root).
#[derive(Clone, Debug)]
pub struct JointLimits {
    pub limits: Vec<Option<JointLimit>>,
}

/// Violations beyond this (radians, ~0.06°) count; below it is float noise of a clamp.
pub const VIOLATION_TOLERANCE_RAD: f32 = 1e-3;

impl JointLimits {
    pub fn new(rig: &Rig) -> Self {
        let mut limits = vec![None; NUM_JOINTS];
        let deg = std::f32::consts::PI / 180.0;
        for r in LIMIT_TABLE {
            for side in ["left", "right"] {
                let name = if r.joint.starts_with("left_") {
                    r.joint.replacen("left", side, 1)
                } else if side == "left" {
                    r.joint.to_string()
                } else {
                    continue;
                };
                let mirror = side == "right";
                let jt = j(&name);
                let child = r.child.map(|c| j(&c.replacen("left", side, 1)));
                let mut bone = match child {
                    Some(c) => rig.bone_dir(jt, c),
                    None => r.fallback_bone,
                };
                let hand = if side == "left" { &rig.arms[0] } else { &rig.arms[1] };
                let mut flex = match r.flex_axis {
                    Flex::Axis(a) => {
                        if mirror {
                            Vec3::new(a.x, -a.y, -a.z)
                        } else {
                            a
                        }
                    }
                    Flex::Elbow => hand.elbow_flex_axis,
                    Flex::Palm => {
                        // Fingers past the last joint: the parent bone's direction.
                        if child.is_none() {
                            let parent = crate::skeleton::joints::PARENTS[jt] as usize;
                            bone = rig.bone_dir(parent, jt);
                        }
                        bone.cross(hand.palm_normal)
                    }
                };
                // A pseudo-vector twist axis mirrors to minus the mirrored bone, so the same
                // ranges describe the same anatomical motion on both sides.
                let twist_axis = if mirror { -bone } else { bone };
                flex = (flex - twist_axis * flex.dot(twist_axis)).normalize();
                let side_axis = twist_axis.cross(flex);
                let rad = |(lo, hi): (f32, f32)| (lo * deg, hi * deg);
                limits[jt] = Some(JointLimit {
                    twist_axis,
                    flex_axis: flex,
                    side_axis,
                    flex: rad(r.flex),
                    side: rad(r.side),
                    twist: rad(r.twist),
                });
            }
        }
        Self { limits }
    }

    pub fn clamp(&self, joint: usize, local: Mat3) -> Mat3 {
        match &self.limits[joint] {
            Some(l) => l.clamp(local),
            None => local,
        }
    }

    /// Clamps every joint of `pose` in place.
    pub fn clamp_pose(&self, pose: &mut Pose) {
        for (jt, r) in pose.rotations.iter_mut().enumerate() {
            *r = self.clamp(jt, *r);
        }
    }

    /// (joint, radians outside) of every joint beyond [`VIOLATION_TOLERANCE_RAD`].
    pub fn violations(&self, pose: &Pose) -> Vec<(usize, f32)> {
        pose.rotations
            .iter()
            .enumerate()
            .filter_map(|(jt, r)| {
                let v = self.limits[jt].as_ref()?.violation(*r);
                (v > VIOLATION_TOLERANCE_RAD).then_some((jt, v))
            })
            .collect()
    }

    /// A readable description of a violation.
    pub fn describe(&self, joint: usize, rotation: Mat3) -> String {
        match &self.limits[joint] {
            Some(l) => {
                let a = l.angles(rotation);
                let d = 180.0 / std::f32::consts::PI;
                format!(
                    "{}: flex {:.1}° side {:.1}° twist {:.1}° (limits flex {:.0}..{:.0}, side {:.0}..{:.0}, twist {:.0}..{:.0})",
                    JOINT_NAMES[joint], a.flex * d, a.side * d, a.twist * d, l.flex.0 * d, l.flex.1 * d, l.side.0 * d, l.side.1 * d, l.twist.0 * d, l.twist.1 * d
                )
            }
            None => format!("{}: unlimited", JOINT_NAMES[joint]),
        }
    }

    /// The limit of `hand`'s elbow (used by the arm IK as its hinge).
    pub fn elbow(&self, hand: Hand) -> &JointLimit {
        let name = format!("{}_elbow", hand.name());
        self.limits[j(&name)].as_ref().expect("elbows are limited")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::rig::tests::test_rig;

    #[test]
    fn every_joint_but_the_root_is_limited() {
        let lim = JointLimits::new(&test_rig());
        assert!(lim.limits[0].is_none());
        for jt in 1..NUM_JOINTS {
            let l = lim.limits[jt]
                .as_ref()
                .unwrap_or_else(|| panic!("{} has no limit", JOINT_NAMES[jt]));
            assert!(l.twist_axis.dot(l.flex_axis).abs() < 1e-5 && l.side_axis.is_normalized());
        }
    }

    #[test]
    fn angles_round_trip_and_clamp_projects_inside() {
        let lim = JointLimits::new(&test_rig());
        let mut rng = crate::rng::SplitMix64::new(11);
        for _ in 0..500 {
            let jt = 1 + (rng.next_u64() % (NUM_JOINTS as u64 - 1)) as usize;
            let l = lim.limits[jt].unwrap();
            let a = JointAngles {
                flex: rng.uniform(-1.0, 1.0),
                side: rng.uniform(-0.8, 0.8),
                twist: rng.uniform(-1.5, 1.5),
            };
            let m = l.compose(a);
            let b = l.angles(m);
            assert!(
                (a.flex - b.flex).abs() < 1e-4
                    && (a.side - b.side).abs() < 1e-4
                    && (a.twist - b.twist).abs() < 1e-4,
                "{a:?} {b:?}"
            );
            let c = l.clamp(m);
            assert!(l.violation(c) < 1e-4, "{}", lim.describe(jt, c));
        }
    }

    #[test]
    fn anatomical_signs() {
        // Knee flexion is positive when the shin swings backward; hip flexion when the thigh
        // swings forward; the same on both sides.
        let rig = test_rig();
        let lim = JointLimits::new(&rig);
        for (knee, hip) in [("left_knee", "left_hip"), ("right_knee", "right_hip")] {
            let k = lim.limits[j(knee)].unwrap();
            let back = Mat3::from_rotation_x(0.5);
            assert!(k.angles(back).flex > 0.4, "{knee}");
            let h = lim.limits[j(hip)].unwrap();
            assert!(h.angles(Mat3::from_rotation_x(-0.5)).flex > 0.4, "{hip}");
        }
        // Left abduction (+z) and right abduction (−z) are the same "side" sign.
        let l = lim.limits[j("left_hip")].unwrap().angles(Mat3::from_rotation_z(0.3)).side;
        let r = lim.limits[j("right_hip")].unwrap().angles(Mat3::from_rotation_z(-0.3)).side;
        assert!((l - r).abs() < 0.05 && l.abs() > 0.25, "{l} {r}");
        // The rest pose is inside every limit.
        let rest = rig.skeleton.rest_pose();
        assert!(lim.violations(&rest).is_empty());
    }
}
