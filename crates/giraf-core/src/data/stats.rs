//! Normalisation statistics of the motion features, computed on the train split only, in
//! each sequence's *canonical frame*: the object's base frame (placement without scale) for
//! interactions — the model sees the human relative to the object — and, for locomotion, the
//! floor frame under the first frame's pelvis facing its heading.
use glam::{Affine3A, Mat3, Vec3};
use serde::{Deserialize, Serialize};

use super::labels::FrameLabels;
use super::sequence::MotionSequence;
use crate::skeleton::joints::{NUM_HAND_EFFECTORS, NUM_JOINTS};
use crate::skeleton::{matrix_to_6d, Pose};

/// A named slice of the feature vector.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FeatureRange {
    pub name: String,
    pub offset: usize,
    pub len: usize,
}

/// The per-frame feature layout the statistics describe (and the model's motion layout
/// starts from): root translation, root rotation and every local rotation in 6D, hand
/// effectors, object state.
pub fn feature_layout() -> Vec<FeatureRange> {
    let mut off = 0;
    let mut r = |name: &str, len: usize| {
        let f = FeatureRange { name: name.into(), offset: off, len };
        off += len;
        f
    };
    vec![
        r("root_translation", 3),
        r("rotations_6d", NUM_JOINTS * 6),
        r("effectors", NUM_HAND_EFFECTORS * 3),
        r("object_state", 1),
    ]
}

pub fn feature_len() -> usize {
    feature_layout().iter().map(|f| f.len).sum()
}

/// world ← canonical frame of a sequence ([`canonical_frame_of`] its object's placement).
pub fn canonical_frame(seq: &MotionSequence) -> Affine3A {
    canonical_frame_of(seq.object.as_ref().map(|(_, p)| p), &seq.poses[0])
}

/// world ← canonical: the object's base frame without scale, or (no object) the floor under
/// the first pelvis facing its heading. The one rule of the corpus statistics and the model's
/// inputs (`model::motion_features::canonical_frame`).
pub fn canonical_frame_of(
    placement: Option<&crate::object::Placement>,
    first_pose: &Pose,
) -> Affine3A {
    match placement {
        Some(p) => Affine3A::from_rotation_translation(
            glam::Quat::from_rotation_y(p.yaw_rad),
            Vec3::new(p.position_xz[0], 0.0, p.position_xz[1]),
        ),
        None => {
            let f = first_pose.rotations[0] * Vec3::Z;
            let yaw = f.x.atan2(f.z);
            Affine3A::from_rotation_translation(
                glam::Quat::from_rotation_y(yaw),
                Vec3::new(first_pose.root_translation.x, 0.0, first_pose.root_translation.z),
            )
        }
    }
}

/// The feature vector of every frame, in the canonical frame.
pub fn features(seq: &MotionSequence, labels: &FrameLabels) -> Vec<Vec<f32>> {
    let c_from_w = canonical_frame(seq).inverse();
    let r = Mat3::from(c_from_w.matrix3);
    (0..seq.num_frames())
        .map(|i| {
            let p = &seq.poses[i];
            let mut v = Vec::with_capacity(feature_len());
            v.extend(c_from_w.transform_point3(p.root_translation).to_array());
            for (j, m) in p.rotations.iter().enumerate() {
                v.extend(matrix_to_6d(if j == 0 { r * *m } else { *m }));
            }
            for e in &labels.effectors[i] {
                v.extend(c_from_w.transform_point3(*e).to_array());
            }
            v.push(seq.object_states.get(i).copied().unwrap_or(0.0));
            v
        })
        .collect()
}

/// Mean and standard deviation per feature channel.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FeatureStats {
    pub layout: Vec<FeatureRange>,
    pub mean: Vec<f32>,
    /// Floored at [`STD_FLOOR`] so constant channels do not blow up.
    pub std: Vec<f32>,
    pub frames: usize,
    pub sequences: usize,
    pub frame: String,
}

pub const STD_FLOOR: f32 = 1e-3;

/// Streaming accumulator (sums in f64).
pub struct StatsAccumulator {
    sum: Vec<f64>,
    sum_sq: Vec<f64>,
    frames: usize,
    sequences: usize,
}

impl Default for StatsAccumulator {
    fn default() -> Self {
        Self::new()
    }
}

impl StatsAccumulator {
    pub fn new() -> Self {
        let n = feature_len();
        Self { sum: vec![0.0; n], sum_sq: vec![0.0; n], frames: 0, sequences: 0 }
    }

    pub fn add(&mut self, seq: &MotionSequence, labels: &FrameLabels) {
        for f in features(seq, labels) {
            for (k, x) in f.iter().enumerate() {
                self.sum[k] += *x as f64;
                self.sum_sq[k] += (*x as f64) * (*x as f64);
            }
            self.frames += 1;
        }
        self.sequences += 1;
    }

    pub fn finish(&self) -> FeatureStats {
        let n = self.frames.max(1) as f64;
        let mean: Vec<f32> = self.sum.iter().map(|s| (s / n) as f32).collect();
        let std = self
            .sum_sq
            .iter()
            .zip(&self.sum)
            .map(|(q, s)| (((q / n) - (s / n).powi(2)).max(0.0).sqrt() as f32).max(STD_FLOOR))
            .collect();
        FeatureStats {
            layout: feature_layout(),
            mean,
            std,
            frames: self.frames,
            sequences: self.sequences,
            frame: "interactions: object base frame (placement without scale); locomotion: floor frame under the first pelvis, facing its heading".into(),
        }
    }
}
