//! [`Rig`]: the measurements of a rest skeleton that motion synthesis and IK need — bone
//! directions, limb lengths, foot and palm geometry — derived once from the skeleton so that
//! nothing downstream hard-codes the MakeHuman body's proportions.
use glam::{Mat3, Vec3};

use crate::skeleton::joints::{joint_index, Hand};
use crate::skeleton::Skeleton;

/// Joint indices by name, resolved once (the names are compile-time constants of the joint
/// table, checked by the rig test).
pub fn j(name: &str) -> usize {
    joint_index(name).unwrap_or_else(|| panic!("unknown joint {name}"))
}

/// One leg's rest geometry.
#[derive(Clone, Debug)]
pub struct LegRig {
    pub hip: usize,
    pub knee: usize,
    pub ankle: usize,
    pub toe: usize,
    pub thigh_length: f32,
    pub shin_length: f32,
    /// Rest ankle height above the floor (metres).
    pub ankle_height: f32,
    /// Ball of the foot (the `*_foot` joint) relative to the ankle, rest frame.
    pub ball_from_ankle: Vec3,
    /// Heel contact point relative to the ankle, rest frame (under and behind the ankle).
    pub heel_from_ankle: Vec3,
}

/// One arm's rest geometry.
#[derive(Clone, Debug)]
pub struct ArmRig {
    pub hand: Hand,
    pub collar: usize,
    pub shoulder: usize,
    pub elbow: usize,
    pub wrist: usize,
    pub upper_length: f32,
    pub fore_length: f32,
    /// Unit direction wrist → middle1 in the rest pose.
    pub hand_dir: Vec3,
    /// Unit normal out of the palm (the side the fingers curl toward) in the rest pose.
    pub palm_normal: Vec3,
    /// Unit elbow flexion axis in the rest frame (positive rotation bends the elbow).
    pub elbow_flex_axis: Vec3,
    /// Centre of the finger knuckles (index1…pinky1) relative to the wrist, rest frame.
    pub knuckles_from_wrist: Vec3,
}

/// Rest measurements of a skeleton.
#[derive(Clone, Debug)]
pub struct Rig {
    pub skeleton: Skeleton,
    /// Rest offset of each joint from its parent.
    pub offsets: Vec<Vec3>,
    /// Fingertip offsets in their distal phalanx frames.
    pub tip_offsets: Vec<Vec3>,
    pub legs: [LegRig; 2],
    pub arms: [ArmRig; 2],
    /// Rest pelvis height above the floor.
    pub pelvis_height: f32,
    /// Rest hip joint offsets from the pelvis.
    pub hip_from_pelvis: [Vec3; 2],
}

impl Rig {
    pub fn new(skeleton: &Skeleton) -> Self {
        let rp = &skeleton.rest_positions;
        let offsets = skeleton.rest_offsets();
        let leg = |side: &str| {
            let (hip, knee, ankle, toe) = (
                j(&format!("{side}_hip")),
                j(&format!("{side}_knee")),
                j(&format!("{side}_ankle")),
                j(&format!("{side}_foot")),
            );
            let ankle_height = rp[ankle].y - rp[toe].y.min(0.0);
            LegRig {
                hip,
                knee,
                ankle,
                toe,
                thigh_length: (rp[knee] - rp[hip]).length(),
                shin_length: (rp[ankle] - rp[knee]).length(),
                ankle_height,
                ball_from_ankle: rp[toe] - rp[ankle],
                heel_from_ankle: Vec3::new(0.0, -ankle_height, -0.055),
            }
        };
        let arm = |hand: Hand| {
            let side = hand.name();
            let (collar, shoulder, elbow, wrist) = (
                j(&format!("{side}_collar")),
                j(&format!("{side}_shoulder")),
                j(&format!("{side}_elbow")),
                hand.wrist(),
            );
            let upper = rp[elbow] - rp[shoulder];
            let fore = rp[wrist] - rp[elbow];
            let middle1 = rp[j(&format!("{side}_middle1"))];
            let hand_dir = (middle1 - rp[wrist]).normalize();
            let across = rp[j(&format!("{side}_index1"))] - rp[j(&format!("{side}_pinky1"))];
            let mut palm_normal = across.cross(hand_dir).normalize();
            // The rest fingers are slightly curled: the palm faces where they curl.
            let tip = skeleton.fingertip_rest_positions[if hand == Hand::Left { 1 } else { 6 }];
            let curl = tip - middle1;
            if (curl - hand_dir * curl.dot(hand_dir)).dot(palm_normal) < 0.0 {
                palm_normal = -palm_normal;
            }
            let knuckles = ["index", "middle", "ring", "pinky"]
                .iter()
                .map(|f| rp[j(&format!("{side}_{f}1"))])
                .fold(Vec3::ZERO, |a, b| a + b)
                / 4.0;
            ArmRig {
                hand,
                collar,
                shoulder,
                elbow,
                wrist,
                upper_length: upper.length(),
                fore_length: fore.length(),
                hand_dir,
                palm_normal,
                elbow_flex_axis: upper.cross(fore).normalize(),
                knuckles_from_wrist: knuckles - rp[wrist],
            }
        };
        let pelvis = rp[0];
        let legs = [leg("left"), leg("right")];
        let hip_from_pelvis = [rp[legs[0].hip] - pelvis, rp[legs[1].hip] - pelvis];
        Self {
            skeleton: skeleton.clone(),
            offsets,
            tip_offsets: skeleton.fingertip_offsets(),
            legs,
            arms: [arm(Hand::Left), arm(Hand::Right)],
            pelvis_height: pelvis.y,
            hip_from_pelvis,
        }
    }

    pub fn rest(&self, joint: usize) -> Vec3 {
        self.skeleton.rest_positions[joint]
    }

    /// Unit rest direction from `joint` to `child`.
    pub fn bone_dir(&self, joint: usize, child: usize) -> Vec3 {
        (self.rest(child) - self.rest(joint)).normalize()
    }

    /// The finger joints of `hand`, `[finger][phalanx]`, fingers in SMPL-X order
    /// (index, middle, pinky, ring, thumb).
    pub fn finger_joints(&self, hand: Hand) -> [[usize; 3]; 5] {
        let f0 = hand.first_finger_joint();
        std::array::from_fn(|f| std::array::from_fn(|k| f0 + f * 3 + k))
    }
}

/// The rotation that takes frame (a0, b0) onto (a1, b1): `a0 ↦ a1` exactly, and `b0`'s
/// component orthogonal to `a0` onto `b1`'s orthogonal to `a1` (the twist reference).
pub fn aim(a0: Vec3, b0: Vec3, a1: Vec3, b1: Vec3) -> Mat3 {
    let f = |a: Vec3, b: Vec3| {
        let x = a.normalize();
        let mut y = b - x * b.dot(x);
        if y.length_squared() < 1e-10 {
            y = x.any_orthonormal_vector();
        }
        let y = y.normalize();
        Mat3::from_cols(x, y, x.cross(y))
    };
    f(a1, b1) * f(a0, b0).transpose()
}

/// The nearest rotation (Gram–Schmidt on the columns), to stop drift from products.
pub fn orthonormalize(m: Mat3) -> Mat3 {
    let x = m.x_axis.normalize();
    let y = (m.y_axis - x * x.dot(m.y_axis)).normalize();
    Mat3::from_cols(x, y, x.cross(y))
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::skeleton::joints::NUM_JOINTS;

    pub use crate::test_support::test_rig;

    #[test]
    fn rig_measures_the_body() {
        let rig = test_rig();
        for leg in &rig.legs {
            assert!((0.35..0.5).contains(&leg.thigh_length), "{}", leg.thigh_length);
            assert!((0.3..0.5).contains(&leg.shin_length));
            assert!((0.03..0.12).contains(&leg.ankle_height));
            assert!(leg.ball_from_ankle.z > 0.05, "ball is in front of the ankle");
        }
        // Palms face each other across the body's midline (left palm toward -x).
        assert!(rig.arms[0].palm_normal.x < 0.0 && rig.arms[1].palm_normal.x > 0.0);
    }

    /// The IK's cached-offset FK equals the skeleton's FK.
    #[test]
    fn world_frames_match_fk() {
        let rig = test_rig();
        let mut rng = crate::rng::SplitMix64::new(3);
        let rotations: Vec<Mat3> = (0..NUM_JOINTS)
            .map(|_| {
                Mat3::from_axis_angle(
                    Vec3::new(rng.normal(), rng.normal(), rng.normal()).normalize(),
                    rng.uniform(-1.0, 1.0),
                )
            })
            .collect();
        let pose = crate::skeleton::Pose { root_translation: Vec3::new(0.3, 0.9, -0.2), rotations };
        let fk = crate::skeleton::forward_kinematics(&rig.skeleton, &pose).positions();
        for (a, b) in fk.iter().zip(crate::data::ik::world_frames(&rig, &pose).1) {
            assert!(a.distance(b) < 1e-5);
        }
    }

    #[test]
    fn aim_maps_frames() {
        let r = aim(Vec3::X, Vec3::Y, Vec3::Z, Vec3::X);
        assert!((r * Vec3::X).distance(Vec3::Z) < 1e-6);
        assert!((r * Vec3::Y).distance(Vec3::X) < 1e-6);
    }
}
