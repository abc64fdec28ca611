//! The start-pose JSON layout a request, a file or the page gives a start pose in.
use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::data::sequence::MotionSequence;
use crate::error::{Error, Result};
use crate::skeleton::Pose;

/// A start pose in the start-pose JSON layout (world frame, the skeleton's joint order).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(test, derive(ts_rs::TS))]
#[serde(deny_unknown_fields)]
pub struct StartPose {
    pub root_translation: [f32; 3],
    /// 6 values per joint.
    pub rotations_6d: Vec<f32>,
}

impl StartPose {
    pub fn from_pose(pose: &Pose) -> Self {
        Self {
            root_translation: pose.root_translation.to_array(),
            rotations_6d: pose
                .rotations
                .iter()
                .flat_map(|m| crate::skeleton::matrix_to_6d(*m))
                .collect(),
        }
    }

    pub fn to_pose(&self, source: &str) -> Result<Pose> {
        let n = crate::skeleton::joints::NUM_JOINTS;
        if self.rotations_6d.len() != n * 6 {
            return Err(Error::invalid(format!(
                "start pose {source}: rotations_6d has {} values, expected {}",
                self.rotations_6d.len(),
                n * 6
            )));
        }
        if self.rotations_6d.iter().chain(&self.root_translation).any(|v| !v.is_finite()) {
            return Err(Error::invalid(format!("start pose {source}: values must be finite")));
        }
        let pose = Pose {
            root_translation: Vec3::from_array(self.root_translation),
            rotations: (0..n)
                .map(|j| {
                    crate::skeleton::matrix_from_6d(
                        self.rotations_6d[j * 6..j * 6 + 6].try_into().expect("6 values"),
                    )
                })
                .collect(),
        };
        MotionSequence::validate_pose(&pose, &format!("start pose {source}"))?;
        Ok(pose)
    }
}
