//! Sequences ⇄ the model's per-frame motion vectors ([`MotionLayout`]) and the per-sequence
//! object conditions. Shared by training (from stored labels) and generation (from a start
//! pose and an object), so both see exactly the same features.
use glam::{Affine3A, Mat3, Vec3};
use serde::{Deserialize, Serialize};

use crate::data::labels::FrameLabels;
use crate::data::sequence::MotionSequence;
use crate::data::stats;
use crate::error::{Error, Result};
use crate::features::bps::{BpsBasis, PartNormalization};
use crate::model::config::OBJECT_GEOMETRY_DIM;
use crate::model::layout::MotionLayout;
use crate::object::{ArticulatedObject, JointKind, ObjectState};
use crate::skeleton::joints::{NUM_HAND_EFFECTORS, NUM_JOINTS};
use crate::skeleton::{matrix_from_6d, Pose};

/// Converts labelled frames into motion vectors.
#[derive(Clone, Debug)]
pub struct MotionFeaturizer {
    pub layout: MotionLayout,
    /// The M per-frame basis points (normalised part frame).
    pub motion_points: Vec<Vec3>,
    pub motion_indices: Vec<usize>,
}

impl MotionFeaturizer {
    pub fn new(bps_points: usize, bps_seed: u64, motion_indices: &[usize]) -> Self {
        let basis = BpsBasis::sample(bps_points, bps_seed);
        Self {
            layout: MotionLayout::new(motion_indices.len()),
            motion_points: motion_indices.iter().map(|&i| basis.points[i]).collect(),
            motion_indices: motion_indices.to_vec(),
        }
    }

    /// Motion vectors of the given frames of a labelled sequence, flat `frames.len() × W`.
    pub fn features(
        &self,
        seq: &MotionSequence,
        labels: &FrameLabels,
        frames: &[usize],
    ) -> Vec<f32> {
        let l = &self.layout;
        let w = l.width();
        let body = stats::features(seq, labels);
        let mut out = vec![0.0f32; frames.len() * w];
        let has_object = seq.object.is_some();
        for (r, &f) in frames.iter().enumerate() {
            let row = &mut out[r * w..(r + 1) * w];
            row[..body[f].len()].copy_from_slice(&body[f]);
            let loco = !has_object || labels.locomotion[f];
            row[l.locomotion.offset] = if loco { 1.0 } else { -1.0 };
            if has_object {
                for e in 0..NUM_HAND_EFFECTORS {
                    let p = labels.effectors_canonical[f][e];
                    for (m, b) in self.motion_points.iter().enumerate() {
                        row[l.hand_distance_channel(e, m)] = b.distance(p);
                    }
                }
            }
            for (m, &k) in self.motion_indices.iter().enumerate() {
                row[l.contacts.offset + m] =
                    if has_object && labels.contact[f][k] { 1.0 } else { -1.0 };
            }
        }
        out
    }
}

/// world ← canonical for a scene: the object's base frame without scale, or (no object) the
/// floor under the first pelvis facing its heading. The one rule of the model's inputs and of
/// the corpus statistics (`data::stats`).
pub fn canonical_frame(object: Option<&ArticulatedObject>, first_pose: &Pose) -> Affine3A {
    crate::data::stats::canonical_frame_of(object.map(|o| &o.placement), first_pose)
}

/// The object condition vector, all in the canonical frame:
///
/// ```text
/// 0..9    canonical ← normalised-part rotation·scale at the initial state (column-major 3×3)
/// 9..12   its translation (metres)
/// 12..14  joint kind one-hot (revolute, prismatic)
/// 14..17  joint axis        17..20 joint pivot (metres)
/// 20..22  joint limits      22 part normalisation scale (metres)   23 initial joint value
/// ```
pub fn object_geometry(
    object: &ArticulatedObject,
    initial_state: f32,
) -> Result<[f32; OBJECT_GEOMETRY_DIM]> {
    let part = object.primary();
    let norm = PartNormalization::from_mesh(&part.mesh)?;
    let state = ObjectState::from_joint_value(part.joint.kind, initial_state);
    let world_from_canonical = canonical_frame(
        Some(object),
        &Pose { root_translation: Vec3::ZERO, rotations: vec![Mat3::IDENTITY; NUM_JOINTS] },
    );
    let c_from_norm = world_from_canonical.inverse()
        * object.world_from_part(object.primary_part, &state)
        * Affine3A::from_scale_rotation_translation(
            Vec3::splat(norm.scale),
            glam::Quat::IDENTITY,
            norm.center,
        );
    let s = object.placement.scale;
    let mut g = [0.0f32; OBJECT_GEOMETRY_DIM];
    g[0..9].copy_from_slice(&Mat3::from(c_from_norm.matrix3).to_cols_array());
    g[9..12].copy_from_slice(&Vec3::from(c_from_norm.translation).to_array());
    g[12] = (part.joint.kind == JointKind::Revolute) as u8 as f32;
    g[13] = (part.joint.kind == JointKind::Prismatic) as u8 as f32;
    g[14..17].copy_from_slice(&part.joint.axis.to_array());
    g[17..20].copy_from_slice(&(part.joint.pivot * s).to_array());
    g[20] = part.joint.limits.0;
    g[21] = part.joint.limits.1;
    g[22] = norm.scale * s;
    g[23] = initial_state;
    Ok(g)
}

/// Per-channel mean and standard deviation of the motion vectors (train split).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotionStats {
    pub mean: Vec<f32>,
    pub std: Vec<f32>,
    pub frames: usize,
}

impl MotionStats {
    /// Streams rows of width `w`; std floored at [`stats::STD_FLOOR`].
    pub fn from_rows<'a>(w: usize, rows: impl Iterator<Item = &'a [f32]>) -> Self {
        let (mut s, mut q, mut n) = (vec![0.0f64; w], vec![0.0f64; w], 0usize);
        for r in rows {
            for (k, &x) in r.iter().enumerate() {
                s[k] += x as f64;
                q[k] += (x as f64) * (x as f64);
            }
            n += 1;
        }
        let nf = n.max(1) as f64;
        let mean: Vec<f32> = s.iter().map(|v| (v / nf) as f32).collect();
        let std = q
            .iter()
            .zip(&s)
            .map(|(q, s)| {
                (((q / nf) - (s / nf).powi(2)).max(0.0).sqrt() as f32).max(stats::STD_FLOOR)
            })
            .collect();
        Self { mean, std, frames: n }
    }

    pub fn validate(&self, width: usize, what: &str) -> Result<()> {
        if self.mean.len() != width || self.std.len() != width {
            return Err(Error::invalid(format!(
                "{what}: statistics have {} / {} channels, the layout has {width}",
                self.mean.len(),
                self.std.len()
            )));
        }
        if self.mean.iter().chain(&self.std).any(|v| !v.is_finite())
            || self.std.iter().any(|&v| v <= 0.0)
        {
            return Err(Error::invalid(format!(
                "{what}: statistics contain non-finite or non-positive std values"
            )));
        }
        Ok(())
    }

    pub fn normalize(&self, rows: &mut [f32]) {
        let w = self.mean.len();
        for (i, v) in rows.iter_mut().enumerate() {
            *v = (*v - self.mean[i % w]) / self.std[i % w];
        }
    }

    pub fn denormalize(&self, rows: &mut [f32]) {
        let w = self.mean.len();
        for (i, v) in rows.iter_mut().enumerate() {
            *v = *v * self.std[i % w] + self.mean[i % w];
        }
    }
}

/// A decoded frame: the pose in world coordinates and the object's joint value.
#[derive(Clone, Debug)]
pub struct DecodedFrame {
    pub pose: Pose,
    pub object_state: f32,
    pub locomotion: bool,
    /// Canonical-frame effectors → world.
    pub effectors: [Vec3; NUM_HAND_EFFECTORS],
    /// Per motion point, contact predicted.
    pub contacts: Vec<bool>,
}

/// Denormalised motion vector rows → world-space frames (6D rotations re-orthonormalised).
pub fn decode(
    layout: &MotionLayout,
    rows: &[f32],
    world_from_canonical: Affine3A,
) -> Vec<DecodedFrame> {
    let w = layout.width();
    let r = Mat3::from(world_from_canonical.matrix3);
    rows.chunks_exact(w)
        .map(|row| {
            let t = &row[layout.root_translation.range()];
            let rot = &row[layout.rotations_6d.range()];
            let rotations = (0..NUM_JOINTS)
                .map(|j| {
                    let m = matrix_from_6d(rot[j * 6..j * 6 + 6].try_into().unwrap());
                    if j == 0 {
                        r * m
                    } else {
                        m
                    }
                })
                .collect();
            let e = &row[layout.effectors.range()];
            DecodedFrame {
                pose: Pose {
                    root_translation: world_from_canonical
                        .transform_point3(Vec3::new(t[0], t[1], t[2])),
                    rotations,
                },
                object_state: row[layout.object_state.offset],
                locomotion: row[layout.locomotion.offset] > 0.0,
                effectors: std::array::from_fn(|k| {
                    world_from_canonical.transform_point3(Vec3::new(
                        e[k * 3],
                        e[k * 3 + 1],
                        e[k * 3 + 2],
                    ))
                }),
                contacts: row[layout.contacts.range()].iter().map(|&c| c > 0.0).collect(),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::labels::Labeller;
    use crate::data::rig::tests::test_rig;
    use crate::data::synth::{sample_interaction, Split};
    use crate::features::bps::BpsConfig;

    /// Encoding a labelled interaction and decoding it gives back the poses and states; the
    /// hand-distance channels equal brute-force distances to the chosen basis points.
    #[test]
    fn features_round_trip_through_decode() {
        let rig = test_rig();
        let limits = crate::data::limits::JointLimits::new(&rig);
        let (seq, obj) = sample_interaction(&rig, &limits, "t".into(), 7, Split::Train).unwrap();
        let cfg = BpsConfig { num_points: 64, ..BpsConfig::default() };
        let labels = Labeller::new(&rig.skeleton, Some(&obj), &cfg).unwrap().label(&seq).unwrap();
        let idx =
            crate::model::config::farthest_point_subset(&BpsBasis::sample(64, cfg.seed).points, 8);
        let f = MotionFeaturizer::new(64, cfg.seed, &idx);
        let frames: Vec<usize> = (0..seq.num_frames()).step_by(7).collect();
        let rows = f.features(&seq, &labels, &frames);
        let w = f.layout.width();
        assert_eq!(rows.len(), frames.len() * w);
        let world = canonical_frame(Some(&obj), &seq.poses[0]);
        let dec = decode(&f.layout, &rows, world);
        for (r, &fi) in frames.iter().enumerate() {
            let d = &dec[r];
            assert!(d.pose.root_translation.distance(seq.poses[fi].root_translation) < 1e-4);
            for j in 0..NUM_JOINTS {
                assert!(d.pose.rotations[j].abs_diff_eq(seq.poses[fi].rotations[j], 1e-4));
            }
            assert!((d.object_state - seq.object_states[fi]).abs() < 1e-6);
            assert_eq!(d.locomotion, labels.locomotion[fi]);
            for e in 0..NUM_HAND_EFFECTORS {
                assert!(d.effectors[e].distance(labels.effectors[fi][e]) < 1e-4);
                for m in 0..8 {
                    let want = BpsBasis::sample(64, cfg.seed).points[idx[m]]
                        .distance(labels.effectors_canonical[fi][e]);
                    assert!(
                        (rows[r * w + f.layout.hand_distance_channel(e, m)] - want).abs() < 1e-6
                    );
                }
            }
            for m in 0..8 {
                assert_eq!(d.contacts[m], labels.contact[fi][idx[m]]);
            }
        }
        // The geometry condition's normalised-part transform maps the basis into the part's
        // world placement: a basis point through it lands where the labeller's frame puts it.
        let g = object_geometry(&obj, seq.object_states[0]).unwrap();
        let m = Mat3::from_cols_array(&g[0..9].try_into().unwrap());
        let t = Vec3::from_slice(&g[9..12]);
        let state = ObjectState::from_joint_value(obj.primary().joint.kind, seq.object_states[0]);
        let norm = PartNormalization::from_mesh(&obj.primary().mesh).unwrap();
        let q = Vec3::new(0.3, -0.2, 0.5);
        let via_g = world.transform_point3(m * q + t);
        let direct =
            obj.world_from_part(obj.primary_part, &state).transform_point3(norm.denormalize(q));
        assert!(via_g.distance(direct) < 1e-4, "{via_g} vs {direct}");
    }

    #[test]
    fn stats_normalise_and_invert() {
        let rows: Vec<f32> = (0..30).map(|i| (i as f32 * 0.37).sin()).collect();
        let s = MotionStats::from_rows(3, rows.chunks(3));
        let mut x = rows.clone();
        s.normalize(&mut x);
        let m0: f32 = x.iter().step_by(3).sum::<f32>() / 10.0;
        assert!(m0.abs() < 1e-5);
        s.denormalize(&mut x);
        assert!(x.iter().zip(&rows).all(|(a, b)| (a - b).abs() < 1e-5));
        assert!(s.validate(4, "t").is_err());
    }
}
