//! Dynamic BPS as burn tensor ops: batched over frames, differentiable where that means something,
//! and free of synchronous reads so it runs unchanged on WebGPU.
//!
//! Why a second implementation: the CPU version ([`super::bps`]) labels training data; this one
//! runs inside the model's input pipeline and the DNO loop, where effectors come out of the
//! network (forward kinematics of generated motion) and gradients must flow back to them.
//!
//! Units and frames are those of [`super::bps`]: inputs already canonicalised (normalized units)
//! except where a function says it takes world points; thresholds are passed in normalized units
//! (`PartNormalization::metres_to_normalized`).

use burn::tensor::activation::sigmoid;
use burn::tensor::{Device, Tensor, TensorData};
use glam::Vec3;

use super::bps::{DynamicBps, PartNormalization};

/// Squared distances below this are clamped before the square root, so that the gradient of a
/// distance stays finite when an effector sits exactly on a basis point (changes values only
/// below 1e-6 normalized units).
pub(crate) const MIN_DIST_SQ: f32 = 1e-12;

/// The per-part constants of a [`DynamicBps`] on a device.
#[derive(Clone, Debug)]
pub struct DynamicBpsTensors {
    /// Basis points `[K, 3]`, normalized canonical frame.
    pub basis: Tensor<2>,
    /// Nearest part-surface point of each basis point `[K, 3]`, normalized frame.
    pub nearest: Tensor<2>,
    /// o_d `[K]`, normalized units.
    pub object_distances: Tensor<1>,
    /// The part normalization, for [`canonicalize_points`].
    pub normalization: PartNormalization,
    /// The configured contact threshold in normalized units.
    pub contact_threshold: f32,
}

impl DynamicBps {
    /// Uploads basis, nearest surface points and o_d to `device`.
    pub fn to_tensors(&self, device: &Device) -> DynamicBpsTensors {
        DynamicBpsTensors {
            basis: points_tensor(&self.basis.points, device),
            nearest: points_tensor(self.nearest_surface_points(), device),
            object_distances: Tensor::from_data(
                TensorData::new(self.object_distances(), [self.num_points()]),
                device,
            ),
            normalization: self.normalization,
            contact_threshold: self
                .normalization
                .metres_to_normalized(self.config.contact_threshold_m),
        }
    }
}

/// `[N, 3]` tensor of points.
pub fn points_tensor(points: &[Vec3], device: &Device) -> Tensor<2> {
    let flat: Vec<f32> = points.iter().flat_map(|p| p.to_array()).collect();
    Tensor::from_data(TensorData::new(flat, [points.len(), 3]), device)
}

/// World points → the part's normalized canonical frame, per frame:
/// `p_canon = (R_partᵀ (p_world − t_part) − center) / scale`, as `((p − t) · R − center) / scale`
/// on row vectors. Differentiable w.r.t. points, rotations and translations.
///
/// # Shapes
/// - `points_world`: `[F, N, 3]` (e.g. N = 12 effectors), metres
/// - `part_rotation`: `[F, 3, 3]`, world-from-part rotation matrices (columns = part axes)
/// - `part_translation`: `[F, 3]`, world-from-part translation, metres
/// - output: `[F, N, 3]`, normalized units
pub fn canonicalize_points(
    points_world: Tensor<3>,
    part_rotation: Tensor<3>,
    part_translation: Tensor<2>,
    normalization: &PartNormalization,
) -> Tensor<3> {
    let [f, n, _] = points_world.dims();
    let device = points_world.device();
    let local = (points_world - part_translation.unsqueeze_dim::<3>(1).expand([f, n, 3]))
        .matmul(part_rotation);
    let center = Tensor::<1>::from_data(
        TensorData::new(normalization.center.to_array().to_vec(), [3]),
        &device,
    )
    .reshape([1, 1, 3])
    .expand([f, n, 3]);
    (local - center).div_scalar(normalization.scale)
}

/// Distance from every query point to every basis point.
///
/// # Shapes
/// - `basis`: `[K, 3]`
/// - `points`: `[F, E, 3]`
/// - output: `[F, E, K]`
pub fn pairwise_distances(basis: Tensor<2>, points: Tensor<3>) -> Tensor<3> {
    let [f, e, _] = points.dims();
    let [k, _] = basis.dims();
    let p = points.unsqueeze_dim::<4>(2).expand([f, e, k, 3]);
    let b = basis.reshape([1, 1, k, 3]).expand([f, e, k, 3]);
    (p - b).powi_scalar(2).sum_dim(3).reshape([f, e, k]).clamp_min(MIN_DIST_SQ).sqrt()
}

/// Hand distances of a batch of frames, layout `[frame][effector][k]` (per frame the same
/// effector-major layout as the CPU `hand_distances`), normalized units. Differentiable w.r.t.
/// the effectors.
///
/// # Shapes
/// - `basis`: `[K, 3]`, normalized canonical frame
/// - `effectors`: `[F, 12, 3]`, already canonicalised ([`canonicalize_points`])
/// - output: `[F, 12, K]`
pub fn hand_distances(basis: Tensor<2>, effectors: Tensor<3>) -> Tensor<3> {
    pairwise_distances(basis, effectors)
}

/// Distance from each basis point's nearest surface point to the closest effector.
///
/// # Shapes
/// - `nearest`: `[K, 3]`; `effectors`: `[F, 12, 3]`; output: `[F, K]`
pub fn nearest_effector_distances(nearest: Tensor<2>, effectors: Tensor<3>) -> Tensor<2> {
    let [f, _, _] = effectors.dims();
    let [k, _] = nearest.dims();
    pairwise_distances(nearest, effectors).min_dim(1).reshape([f, k])
}

/// Binary contact labels (float 0/1): basis point k is in contact at frame f when its nearest
/// surface point is within `threshold` (normalized units) of any effector. A step function, so
/// it carries no useful gradient; use [`soft_contact_labels`] inside a loss.
///
/// # Shapes
/// - `nearest`: `[K, 3]`; `effectors`: `[F, 12, 3]`; output: `[F, K]`
pub fn contact_labels(nearest: Tensor<2>, effectors: Tensor<3>, threshold: f32) -> Tensor<2> {
    nearest_effector_distances(nearest, effectors).lower_equal_elem(threshold).float()
}

/// A differentiable relaxation of [`contact_labels`]: `sigmoid((threshold − d) / temperature)`
/// with `d` the nearest-effector distance (normalized units); tends to the labels as
/// `temperature → 0` and is 0.5 exactly at the threshold.
///
/// # Shapes
/// - `nearest`: `[K, 3]`; `effectors`: `[F, 12, 3]`; output: `[F, K]`
pub fn soft_contact_labels(
    nearest: Tensor<2>,
    effectors: Tensor<3>,
    threshold: f32,
    temperature: f32,
) -> Tensor<2> {
    let d = nearest_effector_distances(nearest, effectors);
    sigmoid(d.neg().add_scalar(threshold).div_scalar(temperature))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::bps::tests::test_parts;
    use crate::features::bps::BpsConfig;
    use crate::rng::SplitMix64;
    use glam::{Mat3, Quat};

    fn to_vec<const D: usize>(t: Tensor<D>) -> Vec<f32> {
        t.into_data().try_to_vec::<f32>().unwrap()
    }

    fn rand_effectors(rng: &mut SplitMix64, frames: usize, s: f32) -> Vec<[Vec3; 12]> {
        (0..frames)
            .map(|_| {
                std::array::from_fn(|_| {
                    Vec3::new(rng.uniform(-s, s), rng.uniform(-s, s), rng.uniform(-s, s))
                })
            })
            .collect()
    }

    #[test]
    fn hand_distances_and_contacts_match_cpu() {
        let device = Device::flex();
        let mut rng = SplitMix64::new(41);
        for part in test_parts() {
            let bps = DynamicBps::new(&part, BpsConfig { num_points: 300, ..Default::default() })
                .unwrap();
            let t = bps.to_tensors(&device);
            let k = bps.num_points();
            let mut frames = rand_effectors(&mut rng, 6, 1.2);
            // Put some effectors right at nearest-surface points so that contacts occur.
            for (f, fr) in frames.iter_mut().enumerate() {
                fr[f] = bps.nearest_surface_points()[f * 7] + Vec3::splat(0.001);
            }
            let eff = points_tensor(&frames.concat(), &device).reshape([frames.len(), 12, 3]);
            let h = to_vec(hand_distances(t.basis.clone(), eff.clone()));
            let c = to_vec(contact_labels(t.nearest.clone(), eff.clone(), t.contact_threshold));
            let n_contacts = c.iter().filter(|&&x| x > 0.5).count();
            assert!(n_contacts >= frames.len(), "test should exercise contacts");
            for (f, fr) in frames.iter().enumerate() {
                let hc = bps.hand_distances(fr);
                for (i, v) in hc.iter().enumerate() {
                    assert!((h[f * 12 * k + i] - v).abs() < 1e-5);
                }
                let cc = bps.contact_labels_default(fr);
                for (i, &v) in cc.iter().enumerate() {
                    assert_eq!(c[f * k + i], if v { 1.0 } else { 0.0 }, "frame {f} point {i}");
                }
            }
            assert_eq!(to_vec(t.object_distances.clone()), bps.object_distances());
        }
    }

    #[test]
    fn canonicalization_matches_cpu() {
        let device = Device::flex();
        let part = &test_parts()[1];
        let bps =
            DynamicBps::new(part, BpsConfig { num_points: 16, ..Default::default() }).unwrap();
        let mut rng = SplitMix64::new(42);
        let frames = rand_effectors(&mut rng, 4, 2.0);
        let poses: Vec<(Quat, Vec3)> = (0..4)
            .map(|i| {
                let axis = Vec3::new(rng.normal(), rng.normal(), rng.normal()).normalize();
                (
                    Quat::from_axis_angle(axis, 0.4 * i as f32 + 0.1),
                    Vec3::new(rng.normal(), rng.normal(), rng.normal()),
                )
            })
            .collect();
        let rot: Vec<f32> = poses
            .iter()
            .flat_map(|(q, _)| Mat3::from_quat(*q).transpose().to_cols_array())
            .collect();
        // Mat3 is column-major; its transpose's columns are the rows of R: row-major R.
        let rot = Tensor::<3>::from_data(TensorData::new(rot, [4, 3, 3]), &device);
        let trans = points_tensor(&poses.iter().map(|p| p.1).collect::<Vec<_>>(), &device);
        let pts = points_tensor(&frames.concat(), &device).reshape([4, 12, 3]);
        let got = to_vec(canonicalize_points(pts, rot, trans, &bps.normalization));
        for (f, fr) in frames.iter().enumerate() {
            let want = bps.canonicalize_effectors(fr, poses[f].0, poses[f].1);
            for (e, w) in want.iter().enumerate() {
                for a in 0..3 {
                    assert!((got[(f * 12 + e) * 3 + a] - w[a]).abs() < 1e-5);
                }
            }
        }
    }

    #[test]
    fn gradients_flow_to_effectors() {
        let ad = Device::flex().autodiff();
        let basis = points_tensor(&[Vec3::ZERO, Vec3::X], &ad);
        let eff =
            Tensor::<3>::from_data(TensorData::new([0.0f32, 2.0, 0.0].repeat(12), [1, 12, 3]), &ad)
                .require_grad();
        let grads = hand_distances(basis.clone(), eff.clone()).sum().backward();
        let g = to_vec(eff.grad(&grads).unwrap());
        // d/de (|e − 0| + |e − x̂|) at e = (0, 2, 0): (0,1,0) + (−1, 2, 0)/√5.
        let s5 = 5f32.sqrt();
        assert!(
            (g[0] + 1.0 / s5).abs() < 1e-5
                && (g[1] - (1.0 + 2.0 / s5)).abs() < 1e-5
                && g[2].abs() < 1e-6
        );
        // The soft labels are differentiable and tend to the hard ones.
        let soft = soft_contact_labels(basis.clone(), eff.clone(), 1.5, 1e-3);
        let hard = contact_labels(basis, eff.clone(), 1.5);
        assert_eq!(
            to_vec(soft.clone()).iter().map(|x| x.round()).collect::<Vec<_>>(),
            to_vec(hard)
        );
        let grads = soft_contact_labels(points_tensor(&[Vec3::ZERO], &ad), eff.clone(), 2.0, 0.5)
            .sum()
            .backward();
        assert!(to_vec(eff.grad(&grads).unwrap()).iter().any(|g| g.abs() > 1e-3));
    }
}
