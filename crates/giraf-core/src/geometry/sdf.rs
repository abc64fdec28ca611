//! A signed-distance grid over a mesh, sampled trilinearly on the CPU or as differentiable burn
//! tensor ops.
//!
//! Why: the DNO collision loss (stage 2) evaluates the object SDF at every body-mesh vertex of
//! every frame inside an autodiff graph that also runs in the browser. Exact BVH queries cannot
//! live in a tensor graph, so the SDF is baked once per object state into a grid (exact distance
//! at every node, sign from the winding number, negative inside) and interpolated with tensor
//! ops: indices are computed *as tensors* (floor → int → gather), never read back, so it runs on
//! WebGPU where any synchronous readback panics.
//!
//! Grid convention: nodes at `origin + spacing * (i, j, k)` for `i < dims[0]`, etc., cubic cells;
//! `values` is x-major: index `(i * dims[1] + j) * dims[2] + k`. Query points are clamped to the
//! grid box first, so outside the box a sample returns the value at the nearest box point (still
//! positive: the box is the mesh bounds plus padding) and has zero gradient along clamped axes.

use burn::tensor::{Int, Tensor, TensorData};
use glam::Vec3;
use serde::{Deserialize, Serialize};

use super::bvh::Bvh;
use super::inside::WindingNumber;
use super::mesh::TriMesh;
use crate::error::{Error, Result};

/// How to lay the grid over a mesh.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SdfGridConfig {
    /// Number of nodes along the longest axis of the padded bounds (≥ 2). 64 gives ~3 cm cells
    /// on a 2 m refrigerator door, finer than a body-vertex penetration worth penalising.
    pub resolution: usize,
    /// Padding added to every side of the mesh bounds, metres, so that points near the surface
    /// on the outside are inside the grid and get real (positive) distances.
    pub padding_m: f32,
}

impl Default for SdfGridConfig {
    fn default() -> Self {
        Self { resolution: 64, padding_m: 0.05 }
    }
}

/// Signed distances (negative inside) at the nodes of a regular grid.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SdfGrid {
    /// Position of node (0, 0, 0), metres.
    pub origin: Vec3,
    /// Edge length of a (cubic) cell, metres.
    pub spacing: f32,
    /// Number of nodes along x, y, z (each ≥ 2).
    pub dims: [usize; 3],
    /// Signed distance at each node, metres, x-major (see the module doc).
    pub values: Vec<f32>,
}

impl SdfGrid {
    /// Bakes the SDF of a closed mesh: exact distance (BVH) and sign (winding number) per node.
    pub fn from_mesh(mesh: &TriMesh, config: &SdfGridConfig) -> Result<Self> {
        let wn = WindingNumber::new(mesh)?;
        Self::from_winding(&wn, config)
    }

    /// Same, reusing an already built winding-number structure (and its BVH).
    pub fn from_winding(wn: &WindingNumber, config: &SdfGridConfig) -> Result<Self> {
        if config.resolution < 2 {
            return Err(Error::invalid(format!("SDF resolution {} < 2", config.resolution)));
        }
        if !(config.padding_m.is_finite() && config.padding_m >= 0.0) {
            return Err(Error::invalid(format!("SDF padding {} m", config.padding_m)));
        }
        let bvh: &Bvh = wn.bvh();
        let b = bvh.bounds();
        let lo = b.min - Vec3::splat(config.padding_m);
        let ext = b.max + Vec3::splat(config.padding_m) - lo;
        let spacing = (ext.max_element() / (config.resolution - 1) as f32).max(1e-6);
        let dims = ext.to_array().map(|e| ((e / spacing).ceil() as usize + 1).max(2));
        let mut grid = SdfGrid {
            origin: lo,
            spacing,
            dims,
            values: Vec::with_capacity(dims.iter().product()),
        };
        // Along each z row, the previous node q (one `spacing` away) bounds the work at p:
        // - distance: d(p) <= |d(q)| + spacing, which prunes the BVH search from the start;
        // - sign: the open ball of radius |d(q)| around q holds no surface, so if it contains p
        //   the segment q→p crosses no surface and p has q's winding number, hence q's sign.
        //   This skips the winding number everywhere except within one cell of the surface.
        // Both are exact; a 64³ grid costs a fraction of the naive per-node queries.
        let step = spacing * (1.0 + 1e-4);
        for i in 0..dims[0] {
            for j in 0..dims[1] {
                let mut prev: Option<f32> = None;
                for k in 0..dims[2] {
                    let p = grid.node_position(i, j, k);
                    let hit = match prev.and_then(|q| bvh.closest_point_within(p, q.abs() + step)) {
                        Some(hit) => hit,
                        None => bvh.closest_point(p)?,
                    };
                    let d = hit.distance;
                    let inside = match prev {
                        Some(q) if q.abs() > step => q < 0.0,
                        _ => wn.is_inside(p),
                    };
                    let v = if inside { -d } else { d };
                    grid.values.push(v);
                    prev = Some(v);
                }
            }
        }
        Ok(grid)
    }

    /// Position of node `(i, j, k)`.
    pub fn node_position(&self, i: usize, j: usize, k: usize) -> Vec3 {
        self.origin + Vec3::new(i as f32, j as f32, k as f32) * self.spacing
    }

    /// Signed distance stored at node `(i, j, k)`.
    pub fn value(&self, i: usize, j: usize, k: usize) -> f32 {
        self.values[self.flat(i, j, k)]
    }

    fn flat(&self, i: usize, j: usize, k: usize) -> usize {
        (i * self.dims[1] + j) * self.dims[2] + k
    }

    /// Grid coordinates of `p` after clamping to the box: the cell `(i0, j0, k0)` (each ≤ dims−2),
    /// the fractions in [0, 1] within it, and which axes were clamped.
    fn locate(&self, p: Vec3) -> ([usize; 3], [f32; 3], [bool; 3]) {
        let u = (p - self.origin) / self.spacing;
        let mut cell = [0; 3];
        let mut frac = [0.0; 3];
        let mut clamped = [false; 3];
        for a in 0..3 {
            let hi = (self.dims[a] - 1) as f32;
            let ua = u[a].clamp(0.0, hi);
            clamped[a] = u[a] < 0.0 || u[a] > hi;
            let i0 = ua.floor().min(hi - 1.0);
            cell[a] = i0 as usize;
            frac[a] = ua - i0;
        }
        (cell, frac, clamped)
    }

    fn corners(&self, [i, j, k]: [usize; 3]) -> [f32; 8] {
        std::array::from_fn(|c| self.value(i + (c >> 2), j + ((c >> 1) & 1), k + (c & 1)))
    }

    /// Trilinearly interpolated signed distance at `p`, metres (clamped to the grid box).
    pub fn sample(&self, p: Vec3) -> f32 {
        let (cell, [fx, fy, fz], _) = self.locate(p);
        let v = self.corners(cell);
        let lerp = |a: f32, b: f32, t: f32| a + (b - a) * t;
        let x00 = lerp(v[0b000], v[0b100], fx);
        let x01 = lerp(v[0b001], v[0b101], fx);
        let x10 = lerp(v[0b010], v[0b110], fx);
        let x11 = lerp(v[0b011], v[0b111], fx);
        lerp(lerp(x00, x10, fy), lerp(x01, x11, fy), fz)
    }

    /// Gradient of [`Self::sample`] (the exact derivative of the trilinear interpolant, zero
    /// along axes where `p` is clamped), metres per metre. Not unit length: it is the
    /// interpolant's gradient, which is what the tensor version differentiates.
    pub fn gradient(&self, p: Vec3) -> Vec3 {
        let (cell, f, clamped) = self.locate(p);
        let v = self.corners(cell);
        let mut g = [0.0f32; 3];
        for (a, ga) in g.iter_mut().enumerate() {
            if clamped[a] {
                continue;
            }
            // Sum over corners of value × ∂weight/∂f_a, with weight = Π_b (f_b or 1 − f_b).
            for (c, &vc) in v.iter().enumerate() {
                let bits = [(c >> 2) & 1, (c >> 1) & 1, c & 1];
                let mut w = if bits[a] == 1 { 1.0 } else { -1.0 };
                for b in 0..3 {
                    if b != a {
                        w *= if bits[b] == 1 { f[b] } else { 1.0 - f[b] };
                    }
                }
                *ga += vc * w;
            }
            *ga /= self.spacing;
        }
        Vec3::from_array(g)
    }

    /// Uploads the node values to `device`, for repeated tensor sampling (a DNO loop).
    pub fn to_tensor(&self, device: &burn::tensor::Device) -> SdfGridTensor {
        let values = Tensor::<1>::from_data(
            TensorData::new(self.values.clone(), [self.values.len()]),
            device,
        );
        SdfGridTensor { values, origin: self.origin, spacing: self.spacing, dims: self.dims }
    }

    /// Differentiable trilinear sampling of a batch of points (uploads the grid on every call;
    /// use [`Self::to_tensor`] once in loops).
    ///
    /// # Shapes
    /// - `points`: `[N, 3]`, metres, same frame as the mesh
    /// - output: `[N]`, signed distance in metres
    pub fn sample_tensor(&self, points: Tensor<2>) -> Tensor<1> {
        self.to_tensor(&points.device()).sample(points)
    }
}

/// An [`SdfGrid`] whose values live on a burn device.
#[derive(Clone, Debug)]
pub struct SdfGridTensor {
    /// Node values `[dims[0] * dims[1] * dims[2]]`, x-major.
    pub values: Tensor<1>,
    pub origin: Vec3,
    pub spacing: f32,
    pub dims: [usize; 3],
}

impl SdfGridTensor {
    /// Trilinear sampling as tensor ops, differentiable w.r.t. `points` (the node values are
    /// constants). No synchronous reads: cell indices are `floor` of the detached, clamped grid
    /// coordinates, cast to int and gathered with `select`. `points` must be on the device the
    /// values were uploaded to (use the autodiff device for gradients).
    ///
    /// # Shapes
    /// - `points`: `[N, 3]`, metres
    /// - output: `[N]`, signed distance in metres
    pub fn sample(&self, points: Tensor<2>) -> Tensor<1> {
        let [n, _] = points.dims();
        let strides = [(self.dims[1] * self.dims[2]) as i64, self.dims[2] as i64, 1];
        let mut base: Option<Tensor<1, Int>> = None;
        let mut frac: Vec<Tensor<1>> = Vec::with_capacity(3);
        for (a, &stride) in strides.iter().enumerate() {
            let col: Tensor<1> = points.clone().narrow(1, a, 1).reshape([n]);
            let u = col
                .sub_scalar(self.origin[a])
                .div_scalar(self.spacing)
                .clamp(0.0, (self.dims[a] - 1) as f32);
            let i0 = u.clone().detach().floor().clamp(0.0, (self.dims[a] - 2) as f32);
            frac.push(u - i0.clone());
            let term = i0.int().mul_scalar(stride);
            base = Some(match base {
                None => term,
                Some(b) => b + term,
            });
        }
        let base = base.expect("three axes");
        let offsets: Vec<Tensor<1, Int>> = (0..8)
            .map(|c| {
                let off = ((c >> 2) & 1) as i64 * strides[0]
                    + ((c >> 1) & 1) as i64 * strides[1]
                    + (c & 1) as i64;
                base.clone().add_scalar(off)
            })
            .collect();
        let corner_values = self.values.clone().select(0, Tensor::cat(offsets, 0)).reshape([8, n]);
        let one_minus: Vec<Tensor<1>> =
            frac.iter().map(|f| f.clone().neg().add_scalar(1.0)).collect();
        let weights: Vec<Tensor<1>> = (0..8)
            .map(|c| {
                let pick = |a: usize, bit: usize| {
                    if bit == 1 {
                        frac[a].clone()
                    } else {
                        one_minus[a].clone()
                    }
                };
                pick(0, (c >> 2) & 1) * pick(1, (c >> 1) & 1) * pick(2, c & 1)
            })
            .collect();
        let weights: Tensor<2> = Tensor::stack(weights, 0);
        (corner_values * weights).sum_dim(0).reshape([n])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::distance::point_triangle_distance_sq;
    use crate::geometry::shapes::{box_mesh, icosphere, star_mesh};
    use crate::rng::SplitMix64;
    use burn::tensor::Device;

    fn brute_distance(mesh: &TriMesh, p: Vec3) -> f32 {
        (0..mesh.triangles.len())
            .map(|i| point_triangle_distance_sq(p, mesh.triangle(i)))
            .fold(f32::INFINITY, f32::min)
            .sqrt()
    }

    fn small() -> SdfGridConfig {
        SdfGridConfig { resolution: 20, padding_m: 0.1 }
    }

    fn to_vec(t: Tensor<1>) -> Vec<f32> {
        t.into_data().try_to_vec::<f32>().unwrap()
    }

    #[test]
    fn nodes_hold_exact_signed_distance() {
        let lo = Vec3::new(-0.4, -0.3, -0.2);
        let hi = Vec3::new(0.5, 0.3, 0.25);
        for mesh in [box_mesh(lo, hi), star_mesh(9, 2, 0.3, 0.6)] {
            let grid = SdfGrid::from_mesh(&mesh, &small()).unwrap();
            let wn = WindingNumber::new(&mesh).unwrap();
            assert!(
                grid.dims.iter().all(|&d| d >= 2)
                    && grid.values.len() == grid.dims.iter().product::<usize>()
            );
            for i in 0..grid.dims[0] {
                for j in 0..grid.dims[1] {
                    for k in 0..grid.dims[2] {
                        let p = grid.node_position(i, j, k);
                        let v = grid.value(i, j, k);
                        assert!((v.abs() - brute_distance(&mesh, p)).abs() < 1e-5, "{p}");
                        if v.abs() > 1e-4 {
                            assert_eq!(v < 0.0, wn.is_inside(p), "{p}");
                        }
                    }
                }
            }
        }
        // And against the analytic box: the sign is inside-ness, the value the box SDF.
        let grid = SdfGrid::from_mesh(&box_mesh(lo, hi), &small()).unwrap();
        for (idx, &v) in grid.values.iter().enumerate() {
            let (i, j, k) = (
                idx / (grid.dims[1] * grid.dims[2]),
                (idx / grid.dims[2]) % grid.dims[1],
                idx % grid.dims[2],
            );
            let p = grid.node_position(i, j, k);
            let q = (lo - p).max(p - hi);
            let analytic = q.max(Vec3::ZERO).length() + q.max_element().min(0.0);
            assert!((v - analytic).abs() < 1e-5, "{p}: {v} vs {analytic}");
        }
    }

    #[test]
    fn sample_interpolates_and_clamps() {
        let mesh = icosphere(Vec3::ZERO, 0.5, 2);
        let grid = SdfGrid::from_mesh(&mesh, &small()).unwrap();
        assert_eq!(grid.sample(grid.node_position(3, 4, 5)), grid.value(3, 4, 5));
        let last = grid.dims.map(|d| d - 1);
        let corner = grid.node_position(last[0], last[1], last[2]);
        assert_eq!(grid.sample(corner), grid.value(last[0], last[1], last[2]));
        assert_eq!(grid.sample(corner + Vec3::splat(1.0)), grid.sample(corner));
        // Halfway in, the sphere SDF is close to r − 0.5 (grid + faceting error).
        assert!((grid.sample(Vec3::new(0.25, 0.0, 0.0)) + 0.25).abs() < 0.02);
        assert!(grid.sample(Vec3::new(0.7, 0.0, 0.0)) > 0.1);
        assert_eq!(grid.gradient(corner + Vec3::new(1.0, 1.0, 1.0)), Vec3::ZERO);
    }

    #[test]
    fn tensor_sample_matches_cpu() {
        let mesh = star_mesh(4, 2, 0.3, 0.6);
        let grid = SdfGrid::from_mesh(&mesh, &small()).unwrap();
        let mut rng = SplitMix64::new(31);
        let pts: Vec<Vec3> = (0..2000)
            .map(|_| {
                Vec3::new(rng.uniform(-0.9, 0.9), rng.uniform(-0.9, 0.9), rng.uniform(-0.9, 0.9))
            })
            .collect();
        let device = Device::flex();
        let flat: Vec<f32> = pts.iter().flat_map(|p| p.to_array()).collect();
        let t = Tensor::<2>::from_data(TensorData::new(flat, [pts.len(), 3]), &device);
        let got = to_vec(grid.sample_tensor(t));
        for (p, g) in pts.iter().zip(&got) {
            assert!((grid.sample(*p) - g).abs() < 1e-5, "{p}: {} vs {g}", grid.sample(*p));
        }
    }

    #[test]
    fn gradient_matches_autodiff_and_finite_differences() {
        let mesh = star_mesh(6, 2, 0.3, 0.6);
        let grid = SdfGrid::from_mesh(&mesh, &small()).unwrap();
        let mut rng = SplitMix64::new(32);
        // Points strictly inside cells (fractions in [0.3, 0.7]) so that ±h stays in the cell,
        // where the trilinear interpolant is linear along each axis: central differences exact.
        let pts: Vec<Vec3> = (0..300)
            .map(|_| {
                let c =
                    [0, 1, 2].map(|a| rng.uniform(0.0, (grid.dims[a] - 1) as f32).floor() as usize);
                let f =
                    Vec3::new(rng.uniform(0.3, 0.7), rng.uniform(0.3, 0.7), rng.uniform(0.3, 0.7));
                grid.node_position(c[0], c[1], c[2]) + f * grid.spacing
            })
            .collect();
        let h = 0.2 * grid.spacing;
        for p in &pts {
            let g = grid.gradient(*p);
            for a in 0..3 {
                let e = Vec3::AXES[a] * h;
                let fd = (grid.sample(*p + e) - grid.sample(*p - e)) / (2.0 * h);
                assert!(
                    (fd - g[a]).abs() < 2e-3 * (1.0 + g[a].abs()),
                    "{p} axis {a}: fd {fd} vs {}",
                    g[a]
                );
            }
        }
        let ad = Device::flex().autodiff();
        let sdf = grid.to_tensor(&ad);
        let flat: Vec<f32> = pts.iter().flat_map(|p| p.to_array()).collect();
        let x = Tensor::<2>::from_data(TensorData::new(flat, [pts.len(), 3]), &ad).require_grad();
        let grads = sdf.sample(x.clone()).sum().backward();
        let gx = x
            .grad(&grads)
            .expect("gradient w.r.t. points")
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        for (n, p) in pts.iter().enumerate() {
            let g = grid.gradient(*p);
            for a in 0..3 {
                assert!(
                    (gx[3 * n + a] - g[a]).abs() < 1e-4,
                    "{p} axis {a}: {} vs {}",
                    gx[3 * n + a],
                    g[a]
                );
            }
        }
    }

    #[test]
    fn rejects_bad_config() {
        let mesh = box_mesh(Vec3::ZERO, Vec3::ONE);
        assert!(
            SdfGrid::from_mesh(&mesh, &SdfGridConfig { resolution: 1, padding_m: 0.0 }).is_err()
        );
        assert!(SdfGrid::from_mesh(&mesh, &SdfGridConfig { resolution: 8, padding_m: f32::NAN })
            .is_err());
        let g =
            SdfGrid::from_mesh(&mesh, &SdfGridConfig { resolution: 8, padding_m: 0.0 }).unwrap();
        let json = serde_json::to_string(&g).unwrap();
        assert_eq!(serde_json::from_str::<SdfGrid>(&json).unwrap(), g);
    }
}
