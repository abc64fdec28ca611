//! Per-frame labels derived from a [`MotionSequence`]: hand end-effector positions (world and in
//! the part's normalized canonical frame), dynamic-BPS contact labels, the locomotion mask and
//! hand-to-part distances. Hand distances (12 × K per frame) are *not* stored: they are a pure
//! function of the canonical effectors and the basis (`features::bps_tensor::hand_distances`), and
//! storing them would make a 2,000-sequence corpus ~25 GB instead of ~200 MB.
use glam::{Affine3A, Vec3};

use super::sequence::MotionSequence;
use crate::error::{Error, Result};
use crate::features::bps::{BpsConfig, DynamicBps};
use crate::geometry::Bvh;
use crate::object::{ArticulatedObject, ObjectState};
use crate::skeleton::joints::NUM_HAND_EFFECTORS;
use crate::skeleton::{forward_kinematics, Skeleton};

/// The paper's near-object distance: a frame is locomotion when every joint is farther than
/// this from the object. Corpora and models made before the distance was a setting used it, so
/// it is their serde default.
pub const PAPER_NEAR_OBJECT_M: f32 = 0.5;

/// The near-object distance of new corpora and of the models trained on them. At 0.5 m the
/// mask flips to interaction only once a hand is almost at the object, so every stop, walk-up
/// and close began "as locomotion" until arm's length, and the sampler (which must use the
/// same distance) gave the object to the network too late to stop in front of it: stops ended
/// 1.2-1.4 m out or walked past (docs/training.md, "The mask does it"). 1.2 m is a step and a
/// reach: the object enters the condition while the person can still plan the last step.
pub const DEFAULT_NEAR_OBJECT_M: f32 = 1.2;

/// Past this the "near the object" frames would include most of every walk-up: the mask would
/// say interaction where the person is still crossing the room.
pub const MAX_NEAR_OBJECT_M: f32 = 3.0;

/// Checks a near-object distance: `Err` says what is wrong with it (the caller names the file).
pub fn check_near_object_m(m: f32) -> std::result::Result<(), String> {
    if m > 0.0 && m <= MAX_NEAR_OBJECT_M {
        Ok(())
    } else {
        Err(format!("near_object_m must be in (0, {MAX_NEAR_OBJECT_M}] m (got {m})"))
    }
}

/// Serde default of the near-object distance fields (corpus and model configs).
pub fn paper_near_object_m() -> f32 {
    PAPER_NEAR_OBJECT_M
}

pub fn is_paper_near_object_m(m: &f32) -> bool {
    *m == PAPER_NEAR_OBJECT_M
}

/// Labels of one sequence.
#[derive(Clone, Debug)]
pub struct FrameLabels {
    /// World positions of the 12 hand effectors per frame.
    pub effectors: Vec<[Vec3; NUM_HAND_EFFECTORS]>,
    /// The same in the primary part's normalized canonical frame (zeros without an object).
    pub effectors_canonical: Vec<[Vec3; NUM_HAND_EFFECTORS]>,
    /// K contact labels per frame (all false without an object).
    pub contact: Vec<Vec<bool>>,
    /// True where the body is more than the labeller's near-object distance from the object (all true
    /// without an object).
    pub locomotion: Vec<bool>,
    /// Per frame, [left, right]: distance (m) from the hand's nearest effector to the primary
    /// part's surface (infinite without an object).
    pub hand_part_distance: Vec<[f32; 2]>,
    /// world ← part-rest transform of the primary part per frame (identity without an object).
    pub world_from_part: Vec<Affine3A>,
    /// o_d of the part (K values, normalized units; zeros without an object).
    pub object_distances: Vec<f32>,
}

/// A labeller for one object (BPS and BVHs are built once and reused for every frame).
pub struct Labeller<'a> {
    pub skeleton: &'a Skeleton,
    pub bps: Option<DynamicBps>,
    object: Option<&'a ArticulatedObject>,
    base_bvh: Option<Bvh>,
    part_bvh: Option<Bvh>,
    num_points: usize,
    near_object_m: f32,
}

impl<'a> Labeller<'a> {
    pub fn new(
        skeleton: &'a Skeleton,
        object: Option<&'a ArticulatedObject>,
        config: &BpsConfig,
    ) -> Result<Self> {
        let (bps, base_bvh, part_bvh) = match object {
            Some(o) => {
                let part = &o.primary().mesh;
                (
                    Some(DynamicBps::new(part, config.clone())?),
                    Some(Bvh::build(&o.world_base_mesh())?),
                    Some(Bvh::build(part)?),
                )
            }
            None => (None, None, None),
        };
        Ok(Self {
            skeleton,
            bps,
            object,
            base_bvh,
            part_bvh,
            num_points: config.num_points,
            near_object_m: PAPER_NEAR_OBJECT_M,
        })
    }

    /// Labels locomotion with this near-object distance instead of the paper's
    /// [`PAPER_NEAR_OBJECT_M`] (a corpus's `near_object_m`, a model's for its start row).
    pub fn with_near_object_m(mut self, near_object_m: f32) -> Self {
        self.near_object_m = near_object_m;
        self
    }

    pub fn label(&self, seq: &MotionSequence) -> Result<FrameLabels> {
        seq.validate()?;
        if seq.object.is_some() != self.object.is_some() {
            return Err(Error::invalid(format!(
                "sequence {:?}: labeller object does not match the sequence",
                seq.id
            )));
        }
        let n = seq.num_frames();
        let k = self.num_points;
        let mut out = FrameLabels {
            effectors: Vec::with_capacity(n),
            effectors_canonical: Vec::with_capacity(n),
            contact: Vec::with_capacity(n),
            locomotion: Vec::with_capacity(n),
            hand_part_distance: Vec::with_capacity(n),
            world_from_part: Vec::with_capacity(n),
            object_distances: self
                .bps
                .as_ref()
                .map(|b| b.object_distances())
                .unwrap_or_else(|| vec![0.0; k]),
        };
        for (i, pose) in seq.poses.iter().enumerate() {
            let fk = forward_kinematics(self.skeleton, pose);
            let eff = fk.hand_effectors(self.skeleton);
            out.effectors.push(eff);
            let (Some(obj), Some(bps)) = (self.object, &self.bps) else {
                out.effectors_canonical.push([Vec3::ZERO; NUM_HAND_EFFECTORS]);
                out.contact.push(vec![false; k]);
                out.locomotion.push(true);
                out.hand_part_distance.push([f32::INFINITY; 2]);
                out.world_from_part.push(Affine3A::IDENTITY);
                continue;
            };
            let state =
                ObjectState::from_joint_value(obj.primary().joint.kind, seq.object_states[i]);
            let world_from_part = obj.world_from_part(obj.primary_part, &state);
            let part_from_world = world_from_part.inverse();
            let scale = obj.placement.scale;
            let canon =
                eff.map(|p| bps.normalization.normalize(part_from_world.transform_point3(p)));
            out.contact.push(bps.contact_labels(&canon, bps.config.contact_threshold_m / scale));
            out.effectors_canonical.push(canon);
            let part_bvh = self.part_bvh.as_ref().expect("built with the object");
            let mut hand = [f32::INFINITY; 2];
            for (e, p) in eff.iter().enumerate() {
                let d = part_bvh.distance(part_from_world.transform_point3(*p)) * scale;
                let h = e / (NUM_HAND_EFFECTORS / 2);
                hand[h] = hand[h].min(d);
            }
            out.hand_part_distance.push(hand);
            // Locomotion: every joint farther than the near distance from base and part.
            let base_bvh = self.base_bvh.as_ref().expect("built with the object");
            let near = fk.positions().iter().any(|&p| {
                base_bvh.closest_point_within(p, self.near_object_m).is_some()
                    || part_bvh
                        .closest_point_within(
                            part_from_world.transform_point3(p),
                            self.near_object_m / scale,
                        )
                        .is_some()
            });
            out.locomotion.push(!near);
            out.world_from_part.push(world_from_part);
        }
        Ok(out)
    }
}

/// Packs booleans 8 per byte, least significant bit first (the shard's `contact_bits` layout).
pub fn pack_bits(bits: &[bool]) -> Vec<u8> {
    bits.chunks(8)
        .map(|c| c.iter().enumerate().fold(0u8, |acc, (i, &b)| acc | ((b as u8) << i)))
        .collect()
}

/// Inverse of [`pack_bits`] for `len` booleans.
pub fn unpack_bits(bytes: &[u8], len: usize) -> Vec<bool> {
    (0..len).map(|i| bytes[i / 8] >> (i % 8) & 1 == 1).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::limits::JointLimits;
    use crate::data::rig::tests::test_rig;
    use crate::data::synth::{sample_interaction, Split};
    use crate::geometry::distance::point_triangle_distance_sq;

    #[test]
    fn bits_round_trip() {
        let bits: Vec<bool> = (0..1027).map(|i| (i * 7 + i / 3) % 5 == 0).collect();
        assert_eq!(unpack_bits(&pack_bits(&bits), bits.len()), bits);
    }

    /// Contact labels and hand distances equal a brute-force evaluation over every triangle.
    #[test]
    fn labels_agree_with_brute_force() {
        let rig = test_rig();
        let limits = JointLimits::new(&rig);
        let (seq, obj) = sample_interaction(&rig, &limits, "t".into(), 4, Split::Train).unwrap();
        let cfg = BpsConfig::default();
        let labeller = Labeller::new(&rig.skeleton, Some(&obj), &cfg).unwrap();
        let labels = labeller.label(&seq).unwrap();
        let part = &obj.primary().mesh;
        let bps = labeller.bps.as_ref().unwrap();
        let mut contacts = 0;
        for i in (0..seq.num_frames()).step_by(9) {
            let state =
                ObjectState::from_joint_value(obj.primary().joint.kind, seq.object_states[i]);
            let world_part = obj.world_part_mesh(obj.primary_part, &state);
            // Hand distance by brute force over the world part mesh.
            for h in 0..2 {
                let brute = labels.effectors[i][h * 6..h * 6 + 6]
                    .iter()
                    .map(|p| {
                        (0..world_part.triangles.len())
                            .map(|t| point_triangle_distance_sq(*p, world_part.triangle(t)))
                            .fold(f32::INFINITY, f32::min)
                            .sqrt()
                    })
                    .fold(f32::INFINITY, f32::min);
                assert!(
                    (brute - labels.hand_part_distance[i][h]).abs() < 1e-4,
                    "frame {i} hand {h}: {brute} vs {}",
                    labels.hand_part_distance[i][h]
                );
            }
            // Contact label k: the nearest part point of basis point k (brute force in the
            // normalized frame) within 2 cm of any effector (world units).
            let norm_part = part.transformed(|p| bps.normalization.normalize(p));
            for (kk, b) in bps.basis.points.iter().enumerate().step_by(4) {
                let (mut best, mut best_p) = (f32::INFINITY, Vec3::ZERO);
                for t in 0..norm_part.triangles.len() {
                    let tri = norm_part.triangle(t);
                    let q = crate::geometry::distance::closest_point_on_triangle(*b, tri);
                    let d = q.distance_squared(*b);
                    if d < best {
                        best = d;
                        best_p = q;
                    }
                }
                let world_near = obj
                    .world_from_part(obj.primary_part, &state)
                    .transform_point3(bps.normalization.denormalize(best_p));
                let brute = labels.effectors[i]
                    .iter()
                    .any(|e| e.distance(world_near) <= cfg.contact_threshold_m);
                // Ties between equidistant triangles can pick different nearest points; allow
                // a disagreement only within 1 mm of the threshold.
                if brute != labels.contact[i][kk] {
                    let d = labels.effectors[i]
                        .iter()
                        .map(|e| e.distance(world_near))
                        .fold(f32::INFINITY, f32::min);
                    assert!(
                        (d - cfg.contact_threshold_m).abs() < 1e-3,
                        "frame {i} point {kk}: brute {brute}, labels {}",
                        labels.contact[i][kk]
                    );
                }
            }
        }
        let hc = &seq.hand_contact;
        let grasp: Vec<f32> = (0..seq.num_frames())
            .flat_map(|i| (0..2usize).filter(move |&h| hc[i][h]).map(move |h| (i, h)))
            .map(|(i, h)| labels.hand_part_distance[i][h])
            .collect();
        eprintln!(
            "{} grasp frames, hand-part distance mean {:.4} max {:.4}; text {}",
            grasp.len(),
            grasp.iter().sum::<f32>() / grasp.len().max(1) as f32,
            grasp.iter().cloned().fold(0.0, f32::max),
            seq.text
        );
        contacts += labels.contact.iter().flatten().filter(|c| **c).count();
        assert!(contacts > 0, "the sequence has contact frames");
        assert!(labels.locomotion[0], "starts far from the object");
        assert!(labels.locomotion.iter().any(|l| !l), "reaches the object");
    }

    /// The locomotion mask at a chosen near-object distance equals "every joint farther than
    /// that from the base and the primary part" by brute force over every triangle, and a
    /// wider distance only ever turns locomotion frames into interaction frames.
    #[test]
    fn locomotion_follows_the_near_distance() {
        let rig = test_rig();
        let limits = JointLimits::new(&rig);
        let (seq, obj) = sample_interaction(&rig, &limits, "t".into(), 5, Split::Train).unwrap();
        let cfg = BpsConfig { num_points: 16, ..BpsConfig::default() };
        let label = |m: f32| {
            Labeller::new(&rig.skeleton, Some(&obj), &cfg)
                .unwrap()
                .with_near_object_m(m)
                .label(&seq)
                .unwrap()
                .locomotion
        };
        let (paper, wide) = (label(PAPER_NEAR_OBJECT_M), label(DEFAULT_NEAR_OBJECT_M));
        assert_eq!(label(0.7), label(0.7), "deterministic");
        let base = obj.world_base_mesh();
        for i in (0..seq.num_frames()).step_by(7) {
            let state =
                ObjectState::from_joint_value(obj.primary().joint.kind, seq.object_states[i]);
            let part = obj.world_part_mesh(obj.primary_part, &state);
            let nearest = forward_kinematics(&rig.skeleton, &seq.poses[i])
                .positions()
                .iter()
                .flat_map(|p| {
                    [&base, &part].into_iter().flat_map(move |m| {
                        (0..m.triangles.len())
                            .map(move |t| point_triangle_distance_sq(*p, m.triangle(t)))
                    })
                })
                .fold(f32::INFINITY, f32::min)
                .sqrt();
            for (m, got) in [(PAPER_NEAR_OBJECT_M, paper[i]), (DEFAULT_NEAR_OBJECT_M, wide[i])] {
                if (nearest - m).abs() > 1e-4 {
                    assert_eq!(
                        got,
                        nearest > m,
                        "frame {i}: nearest joint {nearest} m, distance {m}"
                    );
                }
            }
        }
        assert!(paper.iter().zip(&wide).all(|(p, w)| *p || !*w), "wider is never more locomotion");
        let count = |v: &[bool]| v.iter().filter(|l| !**l).count();
        assert!(count(&wide) > count(&paper), "1.2 m flags the last steps of the approach too");
    }
}
