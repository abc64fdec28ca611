//! The continuous 6D rotation representation of Zhou et al. (CVPR 2019), in the convention of
//! PyTorch3D's `matrix_to_rotation_6d` (the first two *rows* of the matrix), which MDM, CHOIS and
//! most motion-diffusion code use — so features stay interchangeable with theirs.
//!
//! Layout of one 6D vector: `[r00, r01, r02, r10, r11, r12]`.
use burn::tensor::Tensor;
use glam::{Mat3, Vec3};

/// Rotation matrix → 6D (first two rows).
pub fn matrix_to_6d(m: Mat3) -> [f32; 6] {
    let r0 = m.row(0);
    let r1 = m.row(1);
    [r0.x, r0.y, r0.z, r1.x, r1.y, r1.z]
}

/// 6D → rotation matrix by Gram–Schmidt; any non-degenerate 6D vector maps to a proper rotation.
pub fn matrix_from_6d(d6: [f32; 6]) -> Mat3 {
    let a1 = Vec3::new(d6[0], d6[1], d6[2]);
    let a2 = Vec3::new(d6[3], d6[4], d6[5]);
    let b1 = a1.normalize_or(Vec3::X);
    let b2 = (a2 - b1.dot(a2) * b1).normalize_or(b1.any_orthonormal_vector());
    let b3 = b1.cross(b2);
    // b1, b2, b3 are the rows.
    Mat3::from_cols(b1, b2, b3).transpose()
}

/// Batched 6D → rotation matrices, differentiable.
///
/// # Shapes
/// - `d6`: `[N, 6]`
/// - output: `[N, 3, 3]` (row-major: `out[n, i, j]` = row i, column j)
pub fn matrix_from_6d_tensor(d6: Tensor<2>) -> Tensor<3> {
    let [n, _] = d6.dims();
    let a1 = d6.clone().narrow(1, 0, 3);
    let a2 = d6.narrow(1, 3, 3);
    let b1 = normalize_rows(a1);
    let proj = (b1.clone() * a2.clone()).sum_dim(1);
    let b2 = normalize_rows(a2 - b1.clone() * proj);
    let b3 = b1.clone().cross(b2.clone(), 1);
    Tensor::stack::<3>(vec![b1, b2, b3], 1).reshape([n, 3, 3])
}

/// Batched rotation matrices → 6D.
///
/// # Shapes
/// - `m`: `[N, 3, 3]` → `[N, 6]`
pub fn matrix_to_6d_tensor(m: Tensor<3>) -> Tensor<2> {
    let [n, _, _] = m.dims();
    m.narrow(1, 0, 2).reshape([n, 6])
}

fn normalize_rows(x: Tensor<2>) -> Tensor<2> {
    // The epsilon keeps the gradient finite for a (measure-zero) zero vector.
    let norm = (x.clone() * x.clone()).sum_dim(1).add_scalar(1e-12).sqrt();
    x / norm
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;
    use burn::tensor::{Device, TensorData};
    use glam::Quat;

    fn random_rotation(rng: &mut SplitMix64) -> Mat3 {
        let axis = Vec3::new(rng.normal(), rng.normal(), rng.normal()).normalize();
        Mat3::from_quat(Quat::from_axis_angle(axis, rng.uniform(-3.1, 3.1)))
    }

    #[test]
    fn round_trip_glam() {
        let mut rng = SplitMix64::new(1);
        for _ in 0..200 {
            let m = random_rotation(&mut rng);
            let back = matrix_from_6d(matrix_to_6d(m));
            assert!(back.abs_diff_eq(m, 1e-5), "{m:?} vs {back:?}");
        }
    }

    #[test]
    fn arbitrary_6d_gives_rotation() {
        let mut rng = SplitMix64::new(2);
        for _ in 0..100 {
            let d6: [f32; 6] = std::array::from_fn(|_| rng.normal());
            let m = matrix_from_6d(d6);
            assert!((m.determinant() - 1.0).abs() < 1e-5);
            assert!((m * m.transpose()).abs_diff_eq(Mat3::IDENTITY, 1e-5));
        }
    }

    #[test]
    fn tensor_matches_glam() {
        let device = Device::flex();
        let mut rng = SplitMix64::new(3);
        let d6s: Vec<[f32; 6]> = (0..50).map(|_| std::array::from_fn(|_| rng.normal())).collect();
        let flat: Vec<f32> = d6s.iter().flatten().copied().collect();
        let t = Tensor::<2>::from_data(TensorData::new(flat, [50, 6]), &device);
        let m = matrix_from_6d_tensor(t);
        let back = matrix_to_6d_tensor(m.clone()).into_data().try_to_vec::<f32>().unwrap();
        let m = m.into_data().try_to_vec::<f32>().unwrap();
        for (n, d6) in d6s.iter().enumerate() {
            let g = matrix_from_6d(*d6);
            for i in 0..3 {
                for j in 0..3 {
                    assert!((m[n * 9 + i * 3 + j] - g.row(i)[j]).abs() < 1e-5);
                }
            }
            let g6 = matrix_to_6d(g);
            for k in 0..6 {
                assert!((back[n * 6 + k] - g6[k]).abs() < 1e-5);
            }
        }
    }
}
