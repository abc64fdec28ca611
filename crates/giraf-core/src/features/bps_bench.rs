//! Timing of dynamic BPS (`giraf bench bps`), native only: `std::time::Instant` does not exist
//! on wasm32, and the browser has its own timing path.
//!
//! What is timed, and why those: the one-off precompute (normalization + BVH + K nearest-surface
//! queries, paid once per part) against the same queries by brute force (the BVH's reason to
//! exist), and the per-frame cost (12 × K hand distances + K contact labels) on the CPU and as a
//! batched tensor op on `Device::flex()` — the per-frame cost is what data generation and the
//! model input pipeline pay for every frame of every sequence.

use std::fmt;
use std::time::Instant;

use burn::tensor::Device;
use glam::Vec3;

use super::bps::{BpsConfig, DynamicBps};
use super::bps_tensor::{contact_labels, hand_distances, points_tensor};
use crate::error::Result;
use crate::geometry::distance::point_triangle_distance_sq;
use crate::geometry::TriMesh;
use crate::rng::SplitMix64;
use crate::skeleton::joints::NUM_HAND_EFFECTORS;

/// Measured costs of dynamic BPS on one part mesh.
#[derive(Clone, Debug, PartialEq)]
pub struct BpsTiming {
    /// K.
    pub num_points: usize,
    /// Triangles of the part mesh.
    pub num_triangles: usize,
    /// Frames in the per-frame measurements.
    pub frames: usize,
    /// Building the `DynamicBps` (normalization, BVH, basis, o_d and nearest points), seconds.
    pub precompute_secs: f64,
    /// Of which the BVH build alone, seconds.
    pub bvh_build_secs: f64,
    /// The K nearest-surface queries through the BVH, seconds.
    pub bvh_queries_secs: f64,
    /// The same K queries by brute force over all triangles, seconds.
    pub brute_queries_secs: f64,
    /// Largest |BVH − brute force| distance seen, normalized units (a correctness check).
    pub max_abs_error: f32,
    /// CPU hand distances + contact labels, seconds per frame.
    pub cpu_per_frame_secs: f64,
    /// Tensor (flex) hand distances + contact labels for all frames in one batch, including the
    /// upload of the effectors and the readback, seconds per frame.
    pub tensor_per_frame_secs: f64,
}

impl fmt::Display for BpsTiming {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let ms = |s: f64| s * 1e3;
        writeln!(
            f,
            "dynamic BPS: K = {}, {} triangles, {} frames",
            self.num_points, self.num_triangles, self.frames
        )?;
        writeln!(
            f,
            "  precompute (once per part): {:.3} ms (BVH build {:.3} ms)",
            ms(self.precompute_secs),
            ms(self.bvh_build_secs)
        )?;
        writeln!(
            f,
            "  {} nearest-surface queries: BVH {:.3} ms, brute force {:.3} ms ({:.1}x), max |diff| {:.2e}",
            self.num_points,
            ms(self.bvh_queries_secs),
            ms(self.brute_queries_secs),
            self.brute_queries_secs / self.bvh_queries_secs.max(1e-12),
            self.max_abs_error
        )?;
        writeln!(
            f,
            "  per frame (12 x K distances + K labels): CPU {:.1} us",
            self.cpu_per_frame_secs * 1e6
        )?;
        write!(
            f,
            "  per frame, tensor batch on flex:         {:.1} us",
            self.tensor_per_frame_secs * 1e6
        )
    }
}

/// Times dynamic BPS on `mesh` (a movable part in its local frame) with `k` basis points over
/// `frames` frames of random effectors near the part. Panics on an invalid mesh; see
/// [`try_bench_dynamic_bps`].
pub fn bench_dynamic_bps(mesh: &TriMesh, k: usize, frames: usize) -> BpsTiming {
    try_bench_dynamic_bps(mesh, k, frames).expect("bench_dynamic_bps: invalid part mesh")
}

/// [`bench_dynamic_bps`], returning the mesh error instead of panicking.
pub fn try_bench_dynamic_bps(mesh: &TriMesh, k: usize, frames: usize) -> Result<BpsTiming> {
    let frames = frames.max(1);
    let config = BpsConfig { num_points: k.max(1), ..Default::default() };

    let t0 = Instant::now();
    let bps = DynamicBps::new(mesh, config)?;
    let precompute_secs = t0.elapsed().as_secs_f64();

    let t0 = Instant::now();
    let bvh = crate::geometry::Bvh::build(bps.normalized_part())?;
    let bvh_build_secs = t0.elapsed().as_secs_f64();

    let t0 = Instant::now();
    let via_bvh: Vec<f32> = bps.basis.points.iter().map(|&b| bvh.distance(b)).collect();
    let bvh_queries_secs = t0.elapsed().as_secs_f64();

    let part = bps.normalized_part();
    let t0 = Instant::now();
    let brute: Vec<f32> = bps
        .basis
        .points
        .iter()
        .map(|&b| {
            (0..part.triangles.len())
                .map(|i| point_triangle_distance_sq(b, part.triangle(i)))
                .fold(f32::INFINITY, f32::min)
                .sqrt()
        })
        .collect();
    let brute_queries_secs = t0.elapsed().as_secs_f64();
    let max_abs_error = via_bvh.iter().zip(&brute).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);

    let mut rng = SplitMix64::new(99);
    let effectors: Vec<[Vec3; NUM_HAND_EFFECTORS]> = (0..frames)
        .map(|_| {
            std::array::from_fn(|_| {
                Vec3::new(rng.uniform(-1.2, 1.2), rng.uniform(-1.2, 1.2), rng.uniform(-1.2, 1.2))
            })
        })
        .collect();

    let mut buf = vec![0.0; NUM_HAND_EFFECTORS * bps.num_points()];
    let mut checksum = 0usize;
    let t0 = Instant::now();
    for e in &effectors {
        bps.hand_distances_into(e, &mut buf);
        checksum += bps.contact_labels_default(e).iter().filter(|&&c| c).count();
        checksum += (buf[0] > 0.0) as usize;
    }
    let cpu_per_frame_secs = t0.elapsed().as_secs_f64() / frames as f64;
    std::hint::black_box(checksum);

    let device = Device::flex();
    let tensors = bps.to_tensors(&device);
    let flat: Vec<Vec3> = effectors.iter().flatten().copied().collect();
    // Warm-up (allocations, kernel setup), then the timed batch.
    let warm =
        points_tensor(&flat[..NUM_HAND_EFFECTORS], &device).reshape([1, NUM_HAND_EFFECTORS, 3]);
    let _ = contact_labels(tensors.nearest.clone(), warm, tensors.contact_threshold).into_data();
    let t0 = Instant::now();
    let eff = points_tensor(&flat, &device).reshape([frames, NUM_HAND_EFFECTORS, 3]);
    let h = hand_distances(tensors.basis.clone(), eff.clone()).into_data();
    let c = contact_labels(tensors.nearest.clone(), eff, tensors.contact_threshold).into_data();
    let tensor_per_frame_secs = t0.elapsed().as_secs_f64() / frames as f64;
    std::hint::black_box((h, c));

    Ok(BpsTiming {
        num_points: bps.num_points(),
        num_triangles: mesh.triangles.len(),
        frames,
        precompute_secs,
        bvh_build_secs,
        bvh_queries_secs,
        brute_queries_secs,
        max_abs_error,
        cpu_per_frame_secs,
        tensor_per_frame_secs,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::shapes::star_mesh;

    #[test]
    fn bench_runs_and_is_consistent() {
        let t = bench_dynamic_bps(&star_mesh(1, 3, 0.5, 1.0), 256, 8);
        assert_eq!((t.num_points, t.frames, t.num_triangles), (256, 8, 1280));
        assert!(t.max_abs_error < 1e-5);
        assert!(
            t.precompute_secs > 0.0 && t.cpu_per_frame_secs > 0.0 && t.tensor_per_frame_secs > 0.0
        );
        assert!(!t.to_string().is_empty());
    }
}
