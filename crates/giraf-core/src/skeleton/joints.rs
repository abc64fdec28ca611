//! The GIRAF skeleton: SMPL-X's 22 body joints and 30 finger joints (SMPL-X indices 0–21 and 25–54;
//! jaw and eyes are dropped), in SMPL-X order, plus ten fingertip sites that are not joints but fixed
//! offsets in the frame of the last phalanx.

/// Number of joints in the GIRAF skeleton (22 body + 30 finger).
pub const NUM_JOINTS: usize = 52;
/// Number of body (non-finger) joints.
pub const NUM_BODY_JOINTS: usize = 22;

/// Joint names in GIRAF order (= SMPL-X order without jaw and eyes).
pub const JOINT_NAMES: [&str; NUM_JOINTS] = [
    "pelvis",
    "left_hip",
    "right_hip",
    "spine1",
    "left_knee",
    "right_knee",
    "spine2",
    "left_ankle",
    "right_ankle",
    "spine3",
    "left_foot",
    "right_foot",
    "neck",
    "left_collar",
    "right_collar",
    "head",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
    "left_index1",
    "left_index2",
    "left_index3",
    "left_middle1",
    "left_middle2",
    "left_middle3",
    "left_pinky1",
    "left_pinky2",
    "left_pinky3",
    "left_ring1",
    "left_ring2",
    "left_ring3",
    "left_thumb1",
    "left_thumb2",
    "left_thumb3",
    "right_index1",
    "right_index2",
    "right_index3",
    "right_middle1",
    "right_middle2",
    "right_middle3",
    "right_pinky1",
    "right_pinky2",
    "right_pinky3",
    "right_ring1",
    "right_ring2",
    "right_ring3",
    "right_thumb1",
    "right_thumb2",
    "right_thumb3",
];

/// Parent of each joint in GIRAF indices (-1 for the root). Derived from SMPL-X's kinematic tree
/// by dropping jaw/eyes and shifting the finger indices down by 3.
pub const PARENTS: [i32; NUM_JOINTS] = [
    -1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, //
    20, 22, 23, 20, 25, 26, 20, 28, 29, 20, 31, 32, 20, 34, 35, //
    21, 37, 38, 21, 40, 41, 21, 43, 44, 21, 46, 47, 21, 49, 50,
];

/// SMPL-X joint index of each GIRAF joint (for loading SMPL-X models and ParaHome fits).
pub const SMPLX_INDEX: [usize; NUM_JOINTS] = {
    let mut idx = [0usize; NUM_JOINTS];
    let mut i = 0;
    while i < NUM_JOINTS {
        idx[i] = if i < NUM_BODY_JOINTS { i } else { i + 3 };
        i += 1;
    }
    idx
};

pub const PELVIS: usize = 0;
pub const LEFT_WRIST: usize = 20;
pub const RIGHT_WRIST: usize = 21;

/// The five fingers in SMPL-X order.
pub const FINGERS: [&str; 5] = ["index", "middle", "pinky", "ring", "thumb"];

/// Which hand.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Hand {
    Left,
    Right,
}

impl Hand {
    pub const BOTH: [Hand; 2] = [Hand::Left, Hand::Right];

    pub fn wrist(self) -> usize {
        match self {
            Hand::Left => LEFT_WRIST,
            Hand::Right => RIGHT_WRIST,
        }
    }

    /// GIRAF index of the first finger joint of this hand.
    pub fn first_finger_joint(self) -> usize {
        match self {
            Hand::Left => NUM_BODY_JOINTS,
            Hand::Right => NUM_BODY_JOINTS + 15,
        }
    }

    /// The last phalanx (…3) of each finger of this hand, in SMPL-X finger order.
    pub fn distal_phalanges(self) -> [usize; 5] {
        let f = self.first_finger_joint();
        [f + 2, f + 5, f + 8, f + 11, f + 14]
    }

    pub fn name(self) -> &'static str {
        match self {
            Hand::Left => "left",
            Hand::Right => "right",
        }
    }
}

/// Number of hand end-effectors: wrist + 5 fingertips, for each hand.
pub const NUM_HAND_EFFECTORS: usize = 12;

/// One hand end-effector: a wrist joint or a fingertip site.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EffectorSite {
    /// The origin of a joint.
    Joint(usize),
    /// The tip of a finger: the tip offset (see `Skeleton::fingertip_offsets`) in the frame of
    /// this distal phalanx joint. The usize is the index into the ten fingertip sites.
    Fingertip { tip: usize, phalanx: usize },
}

/// Hand end-effectors per hand: the wrist and five fingertips.
pub const EFFECTORS_PER_HAND: usize = NUM_HAND_EFFECTORS / 2;

/// Index of the effector named `name` within one hand's block of [`HAND_EFFECTOR_NAMES`]
/// (the left hand's names, without the `left_` prefix: "wrist", "index_tip", ...).
pub const fn hand_effector_offset(name: &str) -> usize {
    let mut i = 0;
    while i < EFFECTORS_PER_HAND {
        let full = HAND_EFFECTOR_NAMES[i].as_bytes();
        let want = name.as_bytes();
        // "left_" + name
        if full.len() == want.len() + 5 {
            let mut k = 0;
            while k < want.len() && full[k + 5] == want[k] {
                k += 1;
            }
            if k == want.len() {
                return i;
            }
        }
        i += 1;
    }
    panic!("no hand effector of that name");
}

/// Names of the 12 hand end-effectors, in feature order: left wrist, left tips (SMPL-X finger
/// order), right wrist, right tips.
pub const HAND_EFFECTOR_NAMES: [&str; NUM_HAND_EFFECTORS] = [
    "left_wrist",
    "left_index_tip",
    "left_middle_tip",
    "left_pinky_tip",
    "left_ring_tip",
    "left_thumb_tip",
    "right_wrist",
    "right_index_tip",
    "right_middle_tip",
    "right_pinky_tip",
    "right_ring_tip",
    "right_thumb_tip",
];

/// Names of the ten fingertip sites (the tips of the distal phalanges), left hand first.
pub const FINGERTIP_NAMES: [&str; 10] = [
    "left_index_tip",
    "left_middle_tip",
    "left_pinky_tip",
    "left_ring_tip",
    "left_thumb_tip",
    "right_index_tip",
    "right_middle_tip",
    "right_pinky_tip",
    "right_ring_tip",
    "right_thumb_tip",
];

/// The 12 hand end-effectors in feature order (see `HAND_EFFECTOR_NAMES`).
pub fn hand_effector_sites() -> [EffectorSite; NUM_HAND_EFFECTORS] {
    let mut out = [EffectorSite::Joint(0); NUM_HAND_EFFECTORS];
    for (h, hand) in Hand::BOTH.iter().enumerate() {
        out[h * EFFECTORS_PER_HAND] = EffectorSite::Joint(hand.wrist());
        for (f, &phalanx) in hand.distal_phalanges().iter().enumerate() {
            out[h * EFFECTORS_PER_HAND + 1 + f] =
                EffectorSite::Fingertip { tip: h * 5 + f, phalanx };
        }
    }
    out
}

/// GIRAF index of a joint by SMPL-X name.
pub fn joint_index(name: &str) -> Option<usize> {
    JOINT_NAMES.iter().position(|&n| n == name)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The named offsets find each name in both hands' blocks.
    #[test]
    fn hand_effector_offsets_name_both_hands() {
        for (side, base) in [("left", 0), ("right", EFFECTORS_PER_HAND)] {
            for tip in ["wrist", "index_tip", "middle_tip", "pinky_tip", "ring_tip", "thumb_tip"] {
                assert_eq!(
                    HAND_EFFECTOR_NAMES[base + hand_effector_offset(tip)],
                    format!("{side}_{tip}")
                );
            }
        }
    }

    /// SMPL-X's full 55-joint parent table, as published.
    const SMPLX_PARENTS: [i32; 55] = [
        -1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 15, 15, 15, 20,
        25, 26, 20, 28, 29, 20, 31, 32, 20, 34, 35, 20, 37, 38, 21, 40, 41, 21, 43, 44, 21, 46, 47,
        21, 49, 50, 21, 52, 53,
    ];

    #[test]
    fn parents_match_smplx_tree() {
        for j in 0..NUM_JOINTS {
            let p = PARENTS[j];
            let sp = SMPLX_PARENTS[SMPLX_INDEX[j]];
            if p < 0 {
                assert_eq!(sp, -1);
            } else {
                assert_eq!(SMPLX_INDEX[p as usize] as i32, sp, "joint {}", JOINT_NAMES[j]);
                assert!((p as usize) < j, "parents come before children");
            }
        }
    }

    #[test]
    fn effector_names_match_sites() {
        let sites = hand_effector_sites();
        for (i, s) in sites.iter().enumerate() {
            match *s {
                EffectorSite::Joint(j) => assert_eq!(JOINT_NAMES[j], HAND_EFFECTOR_NAMES[i]),
                EffectorSite::Fingertip { tip, phalanx } => {
                    assert_eq!(FINGERTIP_NAMES[tip], HAND_EFFECTOR_NAMES[i]);
                    let finger = HAND_EFFECTOR_NAMES[i].trim_end_matches("_tip");
                    assert_eq!(JOINT_NAMES[phalanx], format!("{finger}3"));
                }
            }
        }
    }
}
