//! Inside/outside for closed meshes by the generalized winding number, evaluated hierarchically.
//!
//! Why the winding number and not ray parity: the procedural objects are unions of boxes that
//! touch and overlap (a door slab with a handle box, shelves inside a cabinet). Ray parity calls a
//! point inside two overlapping boxes "outside" (two crossings); the winding number there is 2,
//! and it needs no welded topology, no ray/edge tie-breaking and no majority vote.
//!
//! `w(p) = Σ Ω_t(p) / 4π` over triangles, with `Ω_t` the signed solid angle (Van Oosterom &
//! Strackee). For an outward-wound closed surface `w = 1` inside and `0` outside.
//!
//! Speed (the SDF grid asks for ~262k points): for every BVH node we precompute the boundary of
//! its patch of triangles — the directed edges left after opposite edges cancel — and a fan "cap"
//! over that boundary from one of its vertices. When `p` lies outside the node's box (hence
//! outside the convex hull of patch ∪ cap), the patch and the cap have the same winding number
//! exactly (they differ by a closed surface not enclosing `p`), so the whole subtree costs one
//! solid angle per boundary edge; a closed sub-patch costs nothing. This is exact, not the
//! dipole approximation of the "fast winding number"; see Jacobson et al. 2013, §3.3.

use std::collections::HashMap;
use std::f64::consts::PI;

use glam::{DVec3, Vec3};

use super::bvh::Bvh;
use super::mesh::TriMesh;
use crate::error::Result;

/// Winding number of a closed mesh at any point, plus the BVH it was built on (shared with the
/// distance queries of the SDF grid).
#[derive(Clone, Debug)]
pub struct WindingNumber {
    bvh: Bvh,
    /// Per BVH node: `(start, len)` into `cap_edges`.
    caps: Vec<(u32, u32)>,
    /// Per BVH node: the fan apex of its cap.
    apex: Vec<Vec3>,
    /// Boundary edges of every node's patch, oriented as in the patch, apex-incident ones dropped.
    cap_edges: Vec<[Vec3; 2]>,
    /// Per BVH node: number of triangles below it.
    subtree_triangles: Vec<u32>,
    /// Points closer than this to a node's box count as inside the box (the cap identity needs
    /// `p` strictly outside).
    margin: f32,
}

impl WindingNumber {
    /// Builds the BVH and the per-node boundary caps. Fails on an invalid mesh.
    pub fn new(mesh: &TriMesh) -> Result<Self> {
        Ok(Self::from_bvh(Bvh::build(mesh)?))
    }

    /// Builds the caps over an existing BVH. Vertices are welded by exact position, so meshes
    /// with per-face duplicated vertices (flat-shaded glTF boxes) still get empty caps for their
    /// closed parts.
    pub fn from_bvh(bvh: Bvh) -> Self {
        let mut weld: HashMap<[u32; 3], u32> = HashMap::new();
        let mut welded_pos: Vec<Vec3> = Vec::new();
        let mut id = |p: Vec3| -> u32 {
            let key = (p + Vec3::ZERO).to_array().map(f32::to_bits); // + 0 turns -0.0 into 0.0
            *weld.entry(key).or_insert_with(|| {
                welded_pos.push(p);
                welded_pos.len() as u32 - 1
            })
        };
        let tri_ids: Vec<[u32; 3]> =
            (0..bvh.num_triangles()).map(|i| bvh.leaf_triangle(i).map(&mut id)).collect();

        let n_nodes = bvh.nodes().len();
        let mut subtree_triangles = vec![0u32; n_nodes];
        let mut node_edges: Vec<Vec<(u32, u32)>> = vec![Vec::new(); n_nodes];
        // Children have larger indices than their parent (depth-first order): go backwards.
        for ni in (0..n_nodes).rev() {
            let raw: Vec<(u32, u32)> = match bvh.children(ni) {
                None => bvh.nodes()[ni]
                    .leaf_range()
                    .expect("leaf")
                    .flat_map(|pos| {
                        let [a, b, c] = tri_ids[pos];
                        [(a, b), (b, c), (c, a)]
                    })
                    .collect(),
                Some((l, r)) => {
                    let mut e = node_edges[l].clone();
                    e.extend_from_slice(&node_edges[r]);
                    e
                }
            };
            subtree_triangles[ni] = match bvh.children(ni) {
                None => bvh.nodes()[ni].leaf_range().expect("leaf").len() as u32,
                Some((l, r)) => subtree_triangles[l] + subtree_triangles[r],
            };
            node_edges[ni] = cancel_opposite(raw);
        }

        let mut caps = Vec::with_capacity(n_nodes);
        let mut apex = Vec::with_capacity(n_nodes);
        let mut cap_edges = Vec::new();
        for edges in &node_edges {
            let start = cap_edges.len() as u32;
            let a = edges.first().map(|e| e.0);
            apex.push(a.map(|a| welded_pos[a as usize]).unwrap_or(Vec3::ZERO));
            for &(u, v) in edges {
                if Some(u) != a && Some(v) != a && u != v {
                    cap_edges.push([welded_pos[u as usize], welded_pos[v as usize]]);
                }
            }
            caps.push((start, cap_edges.len() as u32 - start));
        }
        let margin = 1e-5 * bvh.bounds().extent().max_element().max(1e-6);
        Self { bvh, caps, apex, cap_edges, subtree_triangles, margin }
    }

    /// The BVH the winding number was built on.
    pub fn bvh(&self) -> &Bvh {
        &self.bvh
    }

    /// The generalized winding number at `p`: 1 inside an outward-wound closed mesh, 0 outside,
    /// n inside n overlapping closed components, fractional near holes of an open mesh.
    pub fn winding_number(&self, p: Vec3) -> f64 {
        let pd = p.as_dvec3();
        let nodes = self.bvh.nodes();
        let mut total = 0.0f64;
        let mut stack: Vec<usize> = Vec::with_capacity(64);
        stack.push(0);
        while let Some(ni) = stack.pop() {
            let node = &nodes[ni];
            let (start, len) = self.caps[ni];
            let outside = node.bounds.distance_sq(p) > self.margin * self.margin;
            // The cap is exact whenever p is outside the box; use it when it is no more work
            // than the triangles it stands for.
            if outside && len <= self.subtree_triangles[ni] {
                let a = self.apex[ni];
                for e in &self.cap_edges[start as usize..(start + len) as usize] {
                    total += solid_angle(pd, a, e[0], e[1]);
                }
                continue;
            }
            match self.bvh.children(ni) {
                Some((l, r)) => {
                    stack.push(l);
                    stack.push(r);
                }
                None => {
                    for pos in node.leaf_range().expect("leaf") {
                        let [a, b, c] = self.bvh.leaf_triangle(pos);
                        total += solid_angle(pd, a, b, c);
                    }
                }
            }
        }
        total / (4.0 * PI)
    }

    /// Inside when `|w| >= 0.5`: the absolute value makes inward-wound meshes work too, and
    /// overlapping closed components (w = 2) stay inside.
    pub fn is_inside(&self, p: Vec3) -> bool {
        self.winding_number(p).abs() >= 0.5
    }
}

/// The signed solid angle subtended at `p` by triangle `(a, b, c)`, in f64 (Van Oosterom &
/// Strackee 1983), in steradians: positive when the triangle's right-hand normal points away
/// from `p` (as for a point inside an outward-wound closed mesh).
pub fn solid_angle(p: DVec3, a: Vec3, b: Vec3, c: Vec3) -> f64 {
    let a = a.as_dvec3() - p;
    let b = b.as_dvec3() - p;
    let c = c.as_dvec3() - p;
    let (la, lb, lc) = (a.length(), b.length(), c.length());
    let det = a.dot(b.cross(c));
    let den = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
    2.0 * det.atan2(den)
}

/// Cancels each directed edge against its reverse, keeping multiplicities: what is left is the
/// boundary of the patch, oriented as in the patch.
fn cancel_opposite(edges: Vec<(u32, u32)>) -> Vec<(u32, u32)> {
    let mut count: HashMap<(u32, u32), i32> = HashMap::with_capacity(edges.len());
    let mut first_seen: Vec<(u32, u32)> = Vec::new();
    for (a, b) in edges {
        let (key, s) = if a < b { ((a, b), 1) } else { ((b, a), -1) };
        let c = count.entry(key).or_insert_with(|| {
            first_seen.push(key);
            0
        });
        *c += s;
    }
    let mut out = Vec::new();
    for key in first_seen {
        let c = count[&key];
        let e = if c > 0 { key } else { (key.1, key.0) };
        out.extend(std::iter::repeat_n(e, c.unsigned_abs() as usize));
    }
    out
}

/// Brute-force winding number (every triangle), the reference for tests.
pub fn winding_number_brute(mesh: &TriMesh, p: Vec3) -> f64 {
    let pd = p.as_dvec3();
    (0..mesh.triangles.len())
        .map(|i| {
            let [a, b, c] = mesh.triangle(i);
            solid_angle(pd, a, b, c)
        })
        .sum::<f64>()
        / (4.0 * PI)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::shapes::{box_mesh, icosphere, star_mesh};
    use crate::rng::SplitMix64;

    fn rand_point(rng: &mut SplitMix64, s: f32) -> Vec3 {
        Vec3::new(rng.uniform(-s, s), rng.uniform(-s, s), rng.uniform(-s, s))
    }

    /// Each triangle with its own three vertices: no shared topology at all.
    fn soup(mesh: &TriMesh) -> TriMesh {
        let mut out = TriMesh::default();
        for i in 0..mesh.triangles.len() {
            let b = out.positions.len() as u32;
            out.positions.extend(mesh.triangle(i));
            out.triangles.push([b, b + 1, b + 2]);
        }
        out
    }

    #[test]
    fn cube_matches_analytic() {
        let mesh = box_mesh(Vec3::splat(-0.5), Vec3::splat(0.5));
        let wn = WindingNumber::new(&mesh).unwrap();
        let mut rng = SplitMix64::new(21);
        for _ in 0..3000 {
            let p = rand_point(&mut rng, 1.0);
            if (p.abs().max_element() - 0.5).abs() < 1e-3 {
                continue;
            }
            let inside = p.abs().max_element() < 0.5;
            assert_eq!(wn.is_inside(p), inside, "{p}");
            let w = wn.winding_number(p);
            assert!((w - if inside { 1.0 } else { 0.0 }).abs() < 1e-6, "{p}: {w}");
        }
    }

    #[test]
    fn sphere_matches_analytic() {
        let mesh = icosphere(Vec3::new(0.1, -0.2, 0.3), 0.8, 3);
        let wn = WindingNumber::new(&mesh).unwrap();
        let mut rng = SplitMix64::new(22);
        for _ in 0..3000 {
            let p = rand_point(&mut rng, 1.5);
            let r = (p - Vec3::new(0.1, -0.2, 0.3)).length() / 0.8;
            // The faces sit at most ~0.5% inside the sphere at 3 subdivisions.
            if (0.99..=1.001).contains(&r) {
                continue;
            }
            assert_eq!(wn.is_inside(p), r < 1.0, "{p} r={r}");
        }
    }

    #[test]
    fn overlapping_boxes_frame_with_a_hole() {
        // A square frame of four overlapping bars (a hole through the middle) with a handle box
        // half-buried in one bar: ray parity gets the overlaps wrong, the winding number not.
        let bars = [
            (Vec3::new(-1.0, -1.0, -0.1), Vec3::new(1.0, -0.6, 0.1)),
            (Vec3::new(-1.0, 0.6, -0.1), Vec3::new(1.0, 1.0, 0.1)),
            (Vec3::new(-1.0, -1.0, -0.1), Vec3::new(-0.6, 1.0, 0.1)),
            (Vec3::new(0.6, -1.0, -0.1), Vec3::new(1.0, 1.0, 0.1)),
            (Vec3::new(-0.2, 0.7, 0.0), Vec3::new(0.2, 0.8, 0.3)),
        ];
        let mut mesh = TriMesh::default();
        for (lo, hi) in bars {
            mesh.append(&box_mesh(lo, hi));
        }
        let wn = WindingNumber::new(&mesh).unwrap();
        let mut rng = SplitMix64::new(23);
        let mut n_in = 0;
        for _ in 0..4000 {
            let p = rand_point(&mut rng, 1.2);
            let margin = bars.iter().map(|(lo, hi)| {
                let d = (*lo - p).max(p - *hi);
                d.max_element().abs()
            });
            if margin.fold(f32::INFINITY, f32::min) < 1e-3 {
                continue;
            }
            let inside = bars.iter().any(|(lo, hi)| p.cmpgt(*lo).all() && p.cmplt(*hi).all());
            n_in += inside as usize;
            assert_eq!(wn.is_inside(p), inside, "{p}");
        }
        assert!(n_in > 100);
        assert!(!wn.is_inside(Vec3::ZERO), "the hole is outside");
        assert!(
            (wn.winding_number(Vec3::new(-0.8, -0.8, 0.0)) - 2.0).abs() < 1e-6,
            "corner overlap"
        );
    }

    #[test]
    fn hierarchical_equals_brute_force() {
        let mut rng = SplitMix64::new(24);
        let star = star_mesh(3, 3, 0.4, 1.0);
        let sphere_soup = soup(&icosphere(Vec3::ZERO, 1.0, 2));
        let mut open = icosphere(Vec3::ZERO, 1.0, 2);
        open.triangles.truncate(200); // an open patch: fractional winding numbers
        for mesh in [star, sphere_soup, open] {
            let wn = WindingNumber::new(&mesh).unwrap();
            for _ in 0..1500 {
                let p = rand_point(&mut rng, 1.5);
                let (h, b) = (wn.winding_number(p), winding_number_brute(&mesh, p));
                assert!((h - b).abs() < 1e-6, "{p}: {h} vs {b}");
            }
        }
    }

    #[test]
    fn inward_wound_mesh_is_still_inside() {
        let mut mesh = box_mesh(Vec3::splat(-0.5), Vec3::splat(0.5));
        for t in &mut mesh.triangles {
            t.swap(1, 2);
        }
        let wn = WindingNumber::new(&mesh).unwrap();
        assert!((wn.winding_number(Vec3::ZERO) + 1.0).abs() < 1e-9);
        assert!(wn.is_inside(Vec3::ZERO) && !wn.is_inside(Vec3::splat(0.7)));
    }
}
