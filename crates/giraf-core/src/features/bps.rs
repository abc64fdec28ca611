//! Dynamic BPS — GIRAF's object-centric feature (the paper's first idea), CPU reference.
//!
//! A fixed set of K basis points, uniform in the unit ball, lives in the *normalized canonical
//! frame of the movable part*: the part mesh in its own (local) frame, shifted by the centre of
//! its bounds and divided by its radius so that it fits the unit sphere. Because the basis moves
//! with the part, the same basis point keeps describing the same bit of handle while the door
//! swings; because the part is scale-normalized, one basis serves a drawer front and a
//! refrigerator door.
//!
//! Per basis point `k`:
//! - `o_d[k]`: unsigned distance to the normalized part surface (constant over a sequence,
//!   computed once, exactly, with a BVH);
//! - hand distances `h[e][k]`: distance from basis point `k` to hand effector `e` (12 of them,
//!   see [`HAND_EFFECTOR_NAMES`](crate::skeleton::joints::HAND_EFFECTOR_NAMES)) per frame;
//! - contact label `c[k]`: 1 when the part-surface point nearest to basis point `k` lies within
//!   the contact threshold of any hand effector, per frame.
//!
//! **Units.** Everything the struct returns is in *normalized units* (1 = the part's radius
//! [`PartNormalization::scale`] metres), except thresholds, which the API takes in metres and
//! converts with `threshold_normalized = threshold_m / scale` so that "2 cm" means 2 cm on every
//! object.
//!
//! **Frames.** A world point maps to the canonical frame as
//! `p_canon = (R_partᵀ (p_world − t_part) − center) / scale`, with `(R_part, t_part)` the
//! world-from-part rotation and translation of the movable part at that frame
//! ([`PartNormalization::world_to_canonical`]).
//!
//! The batched, differentiable tensor version is in [`super::bps_tensor`]; the two agree to 1e-5.

use glam::{Quat, Vec3};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::geometry::{Bvh, TriMesh};
use crate::rng::SplitMix64;
use crate::skeleton::joints::NUM_HAND_EFFECTORS;

/// Settings of the dynamic BPS feature; saved with the model (the basis is derived from them).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct BpsConfig {
    /// Number of basis points K (the paper's setting is 1024).
    pub num_points: usize,
    /// Seed of the basis sampler ([`BpsBasis::sample`]); changing it changes the model's input.
    pub seed: u64,
    /// A basis point is in contact when its nearest part-surface point is within this distance
    /// of a hand effector, metres (world units, converted to normalized units per part).
    /// 2 cm: the effectors are joint centres and fingertip sites, which sit ~0.5–1 cm under the
    /// skin for fingertips and ~2–3 cm for the wrist, so a fingertip on the surface reads
    /// 0.5–1 cm; 2 cm accepts that plus the surface-following slack of generated and retargeted
    /// motion, while staying well under a finger length (~7 cm) so that a hand hovering in
    /// front of a handle is not labelled as grasping.
    pub contact_threshold_m: f32,
}

impl Default for BpsConfig {
    fn default() -> Self {
        Self { num_points: 1024, seed: 0x6769_7261_665f_6270, contact_threshold_m: 0.02 }
    }
}

/// K basis points uniform in the unit ball, in the part's normalized canonical frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BpsBasis {
    /// The basis points, each with `|p| <= 1`.
    pub points: Vec<Vec3>,
}

impl BpsBasis {
    /// Deterministic sample of `k` points uniform in the unit ball: a Gaussian direction times a
    /// radius `u^(1/3)` (the ball's volume grows as r³). SplitMix64 makes it bit-identical on
    /// every platform, wasm included.
    pub fn sample(k: usize, seed: u64) -> Self {
        let mut rng = SplitMix64::new(seed);
        let points = (0..k)
            .map(|_| {
                let dir = loop {
                    let v = Vec3::new(rng.normal(), rng.normal(), rng.normal());
                    let l = v.length();
                    if l > 1e-6 {
                        break v / l;
                    }
                };
                dir * (rng.next_f64().cbrt() as f32).min(1.0)
            })
            .collect();
        Self { points }
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
}

/// Maps the part's local frame to its normalized frame: `q = (p − center) / scale`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PartNormalization {
    /// Centre of the part mesh's bounds, part-local metres.
    pub center: Vec3,
    /// Largest distance of a part vertex from `center`, metres: the part fits the unit sphere.
    pub scale: f32,
}

impl PartNormalization {
    /// The normalization of a part mesh given in its local frame.
    pub fn from_mesh(part_local: &TriMesh) -> Result<Self> {
        part_local.validate("BPS part mesh")?;
        let (lo, hi) = part_local.bounds();
        let center = (lo + hi) * 0.5;
        let scale = part_local.positions.iter().map(|p| p.distance(center)).fold(0.0f32, f32::max);
        if scale.is_nan() || scale <= 1e-9 {
            return Err(Error::invalid("BPS part mesh has zero extent"));
        }
        Ok(Self { center, scale })
    }

    /// Part-local point (metres) → normalized frame.
    pub fn normalize(&self, p_part: Vec3) -> Vec3 {
        (p_part - self.center) / self.scale
    }

    /// Normalized frame → part-local point (metres).
    pub fn denormalize(&self, q: Vec3) -> Vec3 {
        q * self.scale + self.center
    }

    /// World point → normalized canonical frame, given the world-from-part rotation and
    /// translation of the movable part: `(R_partᵀ (p_world − t_part) − center) / scale`.
    pub fn world_to_canonical(
        &self,
        p_world: Vec3,
        part_rotation: Quat,
        part_translation: Vec3,
    ) -> Vec3 {
        self.normalize(part_rotation.inverse() * (p_world - part_translation))
    }

    /// Normalized canonical frame → world point (the inverse of [`Self::world_to_canonical`]).
    pub fn canonical_to_world(&self, q: Vec3, part_rotation: Quat, part_translation: Vec3) -> Vec3 {
        part_rotation * self.denormalize(q) + part_translation
    }

    /// A length in metres expressed in normalized units.
    pub fn metres_to_normalized(&self, d_m: f32) -> f32 {
        d_m / self.scale
    }
}

/// Index of hand distance `(effector, k)` in the flat per-frame hand-distance vector: the layout
/// is effector-major, `[effector][k]`, `NUM_HAND_EFFECTORS × K` values, effectors in
/// [`HAND_EFFECTOR_NAMES`](crate::skeleton::joints::HAND_EFFECTOR_NAMES) order. The tensor version's `[F, 12, K]` is the same layout per frame.
pub fn hand_distance_index(effector: usize, k: usize, num_points: usize) -> usize {
    effector * num_points + k
}

/// The dynamic BPS of one movable part: basis, normalized part mesh and its BVH, and the
/// per-basis-point quantities that do not change over a sequence (o_d and nearest surface points).
#[derive(Clone, Debug)]
pub struct DynamicBps {
    /// Settings it was built with (its contact threshold is the default for [`Self::contact_labels_default`]).
    pub config: BpsConfig,
    pub basis: BpsBasis,
    pub normalization: PartNormalization,
    normalized_part: TriMesh,
    bvh: Bvh,
    /// Nearest normalized-part-surface point of each basis point.
    nearest: Vec<Vec3>,
    /// Distance of each basis point to the normalized part surface (normalized units).
    object_distances: Vec<f32>,
}

impl DynamicBps {
    /// Samples the basis from `config` and precomputes o_d for `part_local` (the movable part's
    /// mesh in its own frame, metres).
    pub fn new(part_local: &TriMesh, config: BpsConfig) -> Result<Self> {
        let basis = BpsBasis::sample(config.num_points, config.seed);
        Self::with_basis(part_local, basis, config)
    }

    /// Same with a given basis (e.g. the one stored with a model); `config.num_points` is set to
    /// the basis size, `config.seed` is kept as given.
    pub fn with_basis(
        part_local: &TriMesh,
        basis: BpsBasis,
        mut config: BpsConfig,
    ) -> Result<Self> {
        if basis.is_empty() {
            return Err(Error::invalid("BPS basis has no points"));
        }
        if !(config.contact_threshold_m.is_finite() && config.contact_threshold_m >= 0.0) {
            return Err(Error::invalid(format!(
                "BPS contact threshold {} m",
                config.contact_threshold_m
            )));
        }
        config.num_points = basis.len();
        let normalization = PartNormalization::from_mesh(part_local)?;
        let normalized_part = part_local.transformed(|p| normalization.normalize(p));
        let bvh = Bvh::build(&normalized_part)?;
        let hits =
            basis.points.iter().map(|&b| bvh.closest_point(b)).collect::<Result<Vec<_>>>()?;
        let (nearest, object_distances) = hits.iter().map(|h| (h.point, h.distance)).unzip();
        Ok(Self { config, basis, normalization, normalized_part, bvh, nearest, object_distances })
    }

    /// K, the number of basis points.
    pub fn num_points(&self) -> usize {
        self.basis.len()
    }

    /// The part mesh in the normalized frame (fits the unit sphere).
    pub fn normalized_part(&self) -> &TriMesh {
        &self.normalized_part
    }

    /// The BVH over [`Self::normalized_part`].
    pub fn bvh(&self) -> &Bvh {
        &self.bvh
    }

    /// o_d: per basis point, the distance to the normalized part surface, normalized units
    /// (multiply by `normalization.scale` for metres). K values.
    pub fn object_distances(&self) -> Vec<f32> {
        self.object_distances.clone()
    }

    /// Per basis point, the nearest point of the normalized part surface. K points.
    pub fn nearest_surface_points(&self) -> &[Vec3] {
        &self.nearest
    }

    /// Maps the 12 world-space effectors of one frame into the normalized canonical frame.
    pub fn canonicalize_effectors(
        &self,
        effectors_world: &[Vec3; NUM_HAND_EFFECTORS],
        part_rotation: Quat,
        part_translation: Vec3,
    ) -> [Vec3; NUM_HAND_EFFECTORS] {
        effectors_world
            .map(|p| self.normalization.world_to_canonical(p, part_rotation, part_translation))
    }

    /// Hand distances of one frame: distance from every basis point to every effector,
    /// normalized units, layout `[effector][k]` ([`hand_distance_index`]), 12 × K values.
    /// `effectors_canon` are in the normalized canonical frame.
    pub fn hand_distances(&self, effectors_canon: &[Vec3; NUM_HAND_EFFECTORS]) -> Vec<f32> {
        let mut out = vec![0.0; NUM_HAND_EFFECTORS * self.num_points()];
        self.hand_distances_into(effectors_canon, &mut out);
        out
    }

    /// [`Self::hand_distances`] into a caller-owned buffer of 12 × K values (no allocation per frame).
    pub fn hand_distances_into(
        &self,
        effectors_canon: &[Vec3; NUM_HAND_EFFECTORS],
        out: &mut [f32],
    ) {
        let k = self.num_points();
        assert_eq!(
            out.len(),
            NUM_HAND_EFFECTORS * k,
            "hand distance buffer must hold 12 × K values"
        );
        for (e, row) in effectors_canon.iter().zip(out.chunks_exact_mut(k)) {
            for (d, b) in row.iter_mut().zip(&self.basis.points) {
                *d = b.distance(*e);
            }
        }
    }

    /// Contact labels of one frame, K values: basis point `k` is in contact when its nearest
    /// part-surface point is within `contact_threshold_m` metres of any effector (compared in
    /// normalized units as `threshold_m / scale`). `effectors_canon` in the normalized frame.
    pub fn contact_labels(
        &self,
        effectors_canon: &[Vec3; NUM_HAND_EFFECTORS],
        contact_threshold_m: f32,
    ) -> Vec<bool> {
        let t = self.normalization.metres_to_normalized(contact_threshold_m);
        let t_sq = t * t;
        self.nearest
            .iter()
            .map(|n| effectors_canon.iter().any(|e| n.distance_squared(*e) <= t_sq))
            .collect()
    }

    /// [`Self::contact_labels`] with the configured `contact_threshold_m`.
    pub fn contact_labels_default(
        &self,
        effectors_canon: &[Vec3; NUM_HAND_EFFECTORS],
    ) -> Vec<bool> {
        self.contact_labels(effectors_canon, self.config.contact_threshold_m)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::geometry::distance::point_triangle_distance_sq;
    use crate::geometry::shapes::{box_mesh, star_mesh};

    /// Test parts: a box, a thin door slab with a handle box attached, a random closed blob.
    pub(crate) fn test_parts() -> Vec<TriMesh> {
        let slab_lo = Vec3::new(0.0, 0.0, -0.02);
        let slab_hi = Vec3::new(0.6, 1.6, 0.02);
        let mut door = box_mesh(slab_lo, slab_hi);
        door.append(&box_mesh(Vec3::new(0.5, 0.6, 0.02), Vec3::new(0.53, 1.0, 0.06)));
        vec![
            box_mesh(Vec3::new(-0.2, -0.1, -0.3), Vec3::new(0.3, 0.2, 0.1)),
            door,
            star_mesh(17, 2, 0.2, 0.45).transformed(|p| p + Vec3::new(1.0, 0.5, -0.2)),
        ]
    }

    #[test]
    fn basis_is_deterministic_uniform_and_serialisable() {
        let a = BpsBasis::sample(4096, 7);
        assert_eq!(a, BpsBasis::sample(4096, 7));
        assert_ne!(a, BpsBasis::sample(4096, 8));
        assert!(a.points.iter().all(|p| p.length() <= 1.0 + 1e-6));
        // Uniform in the ball: P(|p| < 0.5) = 1/8, mean ≈ 0.
        let inner = a.points.iter().filter(|p| p.length() < 0.5).count() as f32 / 4096.0;
        assert!((inner - 0.125).abs() < 0.02, "{inner}");
        let mean = a.points.iter().copied().sum::<Vec3>() / 4096.0;
        assert!(mean.length() < 0.05);
        let json = serde_json::to_string(&a).unwrap();
        assert_eq!(serde_json::from_str::<BpsBasis>(&json).unwrap(), a);
        let cfg: BpsConfig = serde_json::from_str("{}").unwrap();
        assert_eq!(cfg, BpsConfig::default());
    }

    #[test]
    fn normalization_fits_unit_sphere_and_round_trips() {
        for part in test_parts() {
            let n = PartNormalization::from_mesh(&part).unwrap();
            let max = part.positions.iter().map(|&p| n.normalize(p).length()).fold(0.0, f32::max);
            assert!((max - 1.0).abs() < 1e-6);
            let rot = Quat::from_axis_angle(Vec3::new(0.3, 1.0, -0.2).normalize(), 1.1);
            let t = Vec3::new(0.4, -1.0, 2.0);
            let p = Vec3::new(0.1, 0.7, -0.3);
            let q = n.world_to_canonical(p, rot, t);
            assert!((n.canonical_to_world(q, rot, t) - p).length() < 1e-5);
            // A part vertex placed in the world lands on its normalized position.
            let v = part.positions[3];
            assert!((n.world_to_canonical(rot * v + t, rot, t) - n.normalize(v)).length() < 1e-5);
        }
        assert!(PartNormalization::from_mesh(&TriMesh::new(vec![Vec3::ONE; 3], vec![[0, 1, 2]]))
            .is_err());
    }

    #[test]
    fn object_distances_equal_brute_force() {
        for part in test_parts() {
            let bps = DynamicBps::new(&part, BpsConfig { num_points: 1024, ..Default::default() })
                .unwrap();
            let mesh = bps.normalized_part();
            let od = bps.object_distances();
            assert_eq!(od.len(), 1024);
            for (k, b) in bps.basis.points.iter().enumerate() {
                let brute = (0..mesh.triangles.len())
                    .map(|i| point_triangle_distance_sq(*b, mesh.triangle(i)))
                    .fold(f32::INFINITY, f32::min)
                    .sqrt();
                assert!((od[k] - brute).abs() < 1e-5, "k={k}: {} vs {brute}", od[k]);
                assert!((bps.nearest_surface_points()[k].distance(*b) - od[k]).abs() < 1e-5);
            }
        }
    }

    #[test]
    fn hand_distances_equal_naive() {
        let part = &test_parts()[1];
        let bps =
            DynamicBps::new(part, BpsConfig { num_points: 256, ..Default::default() }).unwrap();
        let mut rng = SplitMix64::new(5);
        let eff: [Vec3; 12] = std::array::from_fn(|_| {
            Vec3::new(rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5))
        });
        let h = bps.hand_distances(&eff);
        assert_eq!(h.len(), 12 * 256);
        for (e, pe) in eff.iter().enumerate() {
            for (k, b) in bps.basis.points.iter().enumerate() {
                let naive =
                    ((pe.x - b.x).powi(2) + (pe.y - b.y).powi(2) + (pe.z - b.z).powi(2)).sqrt();
                assert!((h[hand_distance_index(e, k, 256)] - naive).abs() < 1e-6);
            }
        }
    }

    #[test]
    fn contact_labels_on_hand_made_cases() {
        // A 1 m cube part (scale = √3/2 m): put one effector 1 cm off the +x face centre.
        let part = box_mesh(Vec3::splat(-0.5), Vec3::splat(0.5));
        let basis = BpsBasis {
            points: vec![
                Vec3::new(0.9, 0.0, 0.0),   // nearest surface point: +x face centre
                Vec3::new(-0.9, 0.0, 0.0),  // −x face centre
                Vec3::new(-0.1, 0.05, 0.0), // nearest: the −x face
                Vec3::new(0.9, 0.9, 0.9),   // nearest: the (+,+,+) corner
            ],
        };
        let bps = DynamicBps::with_basis(&part, basis, BpsConfig::default()).unwrap();
        let s = bps.normalization.scale;
        assert!((s - 3f32.sqrt() / 2.0).abs() < 1e-6);
        let face_x = bps.nearest_surface_points()[0];
        assert!((face_x - Vec3::new(0.5 / s, 0.0, 0.0)).length() < 1e-6);
        let far = Vec3::splat(10.0);
        let mut eff = [far; 12];
        // Right index tip 1 cm off the +x face, in world metres, part at a pose.
        let rot = Quat::from_rotation_y(0.7);
        let t = Vec3::new(1.0, 0.0, 2.0);
        let tip_world = rot * Vec3::new(0.51, 0.0, 0.0) + t;
        let mut eff_world = [rot * far + t; 12];
        eff_world[7] = tip_world;
        let canon = bps.canonicalize_effectors(&eff_world, rot, t);
        eff[7] = canon[7];
        assert_eq!(bps.contact_labels(&eff, 0.02), vec![true, false, false, false]);
        assert_eq!(bps.contact_labels_default(&eff), vec![true, false, false, false]);
        // 1 cm is beyond a 5 mm threshold.
        assert_eq!(bps.contact_labels(&eff, 0.005), vec![false; 4]);
        // An effector at the corner touches only the corner basis point; two effectors add up.
        eff[0] = bps.normalization.normalize(Vec3::splat(0.5) + Vec3::new(0.0, 0.0, 0.015));
        assert_eq!(bps.contact_labels(&eff, 0.02), vec![true, false, false, true]);
        // No effector near: nothing in contact.
        assert!(bps.contact_labels(&[far; 12], 0.02).iter().all(|c| !c));
    }

    #[test]
    fn rejects_bad_input() {
        let part = box_mesh(Vec3::ZERO, Vec3::ONE);
        assert!(DynamicBps::with_basis(&part, BpsBasis { points: vec![] }, BpsConfig::default())
            .is_err());
        let cfg = BpsConfig { contact_threshold_m: -1.0, ..Default::default() };
        assert!(DynamicBps::new(&part, cfg).is_err());
        assert!(DynamicBps::new(&TriMesh::default(), BpsConfig::default()).is_err());
    }
}
