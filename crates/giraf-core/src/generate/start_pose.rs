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

/// Reads a start pose: `{"root_translation": [x, y, z], "rotations_6d": [52 × 6]}` (world frame,
/// root rotation included, the skeleton's joint order).
pub fn read_start_pose(bytes: &[u8], source: &str) -> Result<Pose> {
    let p: StartPose = serde_json::from_slice(bytes)
        .map_err(|e| Error::invalid(format!("start pose {source}: {e}")))?;
    p.to_pose(source)
}

/// The standing pose a model bundle's generations start from: `<model_dir>/start_pose.json`.
#[cfg(not(target_arch = "wasm32"))]
pub fn read_start_pose_of(model_dir: &std::path::Path) -> Result<Pose> {
    let p = model_dir.join(crate::model::bundle::START_POSE_FILE);
    read_start_pose(&crate::error::read_file(&p)?, &p.display().to_string())
}

/// The start-pose JSON of a pose (inverse of [`read_start_pose`]).
pub fn start_pose_json(pose: &Pose) -> serde_json::Value {
    serde_json::to_value(StartPose::from_pose(pose)).expect("a pose serialises")
}
