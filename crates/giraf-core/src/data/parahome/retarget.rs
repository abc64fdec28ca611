//! Retargeting SMPL-X fits onto the GIRAF skeleton: the rest-pose difference, the up axis, the
//! floor and the foot contacts (see the parent module's notes).
use super::*;

/// Axis-angle vector → rotation.
pub(super) fn axis_angle(v: DVec3) -> DMat3 {
    let angle = v.length();
    if angle < 1e-12 {
        DMat3::IDENTITY
    } else {
        DMat3::from_axis_angle(v / angle, angle)
    }
}

/// The rotation taking unit `from` to the direction of `to` (identity for a zero `to`).
pub(super) fn arc(from: DVec3, to: DVec3) -> DMat3 {
    let to = to.normalize_or_zero();
    if to == DVec3::ZERO {
        DMat3::IDENTITY
    } else {
        DMat3::from_quat(DQuat::from_rotation_arc(from, to))
    }
}

/// Q_j per joint: idealised SMPL-X T-pose bone direction → our rest bone direction (module docs).
pub(super) fn rest_difference(skel: &Skeleton) -> Vec<DMat3> {
    let p = |j: usize| skel.rest_positions[j].as_dvec3();
    let mut q = vec![DMat3::IDENTITY; NUM_JOINTS];
    let arms = [
        (Hand::Left, DVec3::X, [J_LEFT_SHOULDER, J_LEFT_ELBOW, J_LEFT_WRIST, J_LEFT_MIDDLE1]),
        (Hand::Right, -DVec3::X, [J_RIGHT_SHOULDER, J_RIGHT_ELBOW, J_RIGHT_WRIST, J_RIGHT_MIDDLE1]),
    ];
    for (hand, t_pose_dir, chain) in arms {
        for k in 0..3 {
            q[chain[k]] = arc(t_pose_dir, p(chain[k + 1]) - p(chain[k]));
        }
        let (first, q_hand) = (hand.first_finger_joint(), q[chain[2]]);
        for qf in &mut q[first..first + 15] {
            *qf = q_hand;
        }
    }
    q
}

/// Local rotations on our skeleton (y-up world) from one frame of SMPL-X axis-angles (GIRAF
/// order) in the data world; `c` turns the data world to ours.
pub(super) fn retarget_frame(aa: &[DVec3; NUM_JOINTS], c: DMat3, q: &[DMat3]) -> Vec<Mat3> {
    let mut g_smplx = [DMat3::IDENTITY; NUM_JOINTS];
    let mut g_ours = [DMat3::IDENTITY; NUM_JOINTS];
    let mut local = Vec::with_capacity(NUM_JOINTS);
    for j in 0..NUM_JOINTS {
        let r = axis_angle(aa[j]);
        let parent = usize::try_from(PARENTS[j]).ok();
        g_smplx[j] = parent.map_or(r, |p| g_smplx[p] * r);
        g_ours[j] = c * g_smplx[j] * q[j].transpose();
        let l = parent.map_or(g_ours[j], |p| g_ours[p].transpose() * g_ours[j]);
        local.push(l.as_mat3());
    }
    local
}

/// Lift that puts the lowest foot joint of the sequence at its rest height.
pub(super) fn floor_offset(skel: &Skeleton, joints: &[Vec<Vec3>]) -> f32 {
    let feet = [J_LEFT_ANKLE, J_RIGHT_ANKLE, J_LEFT_FOOT, J_RIGHT_FOOT];
    let lowest = joints
        .iter()
        .flat_map(|js| feet.iter().map(move |&j| js[j].y - skel.rest_positions[j].y))
        .fold(f32::INFINITY, f32::min);
    if lowest.is_finite() {
        -lowest
    } else {
        0.0
    }
}

pub(super) fn foot_contacts(skel: &Skeleton, joints: &[Vec<Vec3>]) -> Vec<[bool; 2]> {
    let n = joints.len();
    let speed = |f: usize, j: usize| -> f32 {
        let (a, b) = match (f + 1 < n, f > 0) {
            (true, _) => (f, f + 1),
            (false, true) => (f - 1, f),
            _ => return 0.0,
        };
        let d = joints[b][j] - joints[a][j];
        (d.x * d.x + d.z * d.z).sqrt() * FPS
    };
    (0..n)
        .map(|f| {
            [[J_LEFT_ANKLE, J_LEFT_FOOT], [J_RIGHT_ANKLE, J_RIGHT_FOOT]].map(|side| {
                side.iter().any(|&j| {
                    joints[f][j].y - skel.rest_positions[j].y < FOOT_HEIGHT_M
                        && speed(f, j) < FOOT_SPEED_MPS
                })
            })
        })
        .collect()
}

/// A signed world axis taken as "up".
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct UpAxis {
    pub(super) axis: usize,
    pub(super) positive: bool,
}

impl UpAxis {
    /// The signed axis that most of `dirs` lie closest to (ties: x before y before z, + before −).
    pub(super) fn vote(dirs: impl Iterator<Item = DVec3>) -> Option<Self> {
        let mut counts = [0usize; 6];
        for d in dirs {
            if !d.is_finite() || d.length_squared() < 1e-12 {
                continue;
            }
            let a = d.abs();
            let k = if a.x >= a.y && a.x >= a.z {
                0
            } else if a.y >= a.z {
                1
            } else {
                2
            };
            counts[2 * k + usize::from(d[k] < 0.0)] += 1;
        }
        let (best, &n) =
            counts.iter().enumerate().max_by_key(|&(i, &n)| (n, std::cmp::Reverse(i)))?;
        (n > 0).then_some(UpAxis { axis: best / 2, positive: best % 2 == 0 })
    }

    /// A quarter or half turn about a horizontal world axis taking this axis to +y.
    pub(super) fn to_y_up(self) -> DMat3 {
        match (self.axis, self.positive) {
            (0, true) => DMat3::from_rotation_z(FRAC_PI_2),
            (0, false) => DMat3::from_rotation_z(-FRAC_PI_2),
            (1, true) => DMat3::IDENTITY,
            (1, false) => DMat3::from_rotation_x(PI),
            (_, true) => DMat3::from_rotation_x(-FRAC_PI_2),
            (_, false) => DMat3::from_rotation_x(FRAC_PI_2),
        }
    }

    pub(super) fn name(self) -> String {
        format!("{}{}", if self.positive { '+' } else { '-' }, ['x', 'y', 'z'][self.axis])
    }
}
