//! A bounding-volume hierarchy over a mesh's triangles, for exact closest-point queries.
//!
//! Why: dynamic BPS needs the nearest part-surface point of every basis point (K = 1024), the SDF
//! grid needs the exact distance at every node (64³ ≈ 262k queries), and both must be exact, not
//! sampled. Brute force is O(triangles) per query; the BVH prunes every subtree whose box is
//! farther than the best triangle found so far.
//!
//! Layout: a flat node array in depth-first order (the left child of node `i` is `i + 1`, the
//! right child index is stored), built by median split of triangle centroids along the longest
//! axis of their bounds. For nearest-point queries median split is as good as SAH in practice and
//! its depth is bounded by `log2(n)`, which bounds the traversal stack. Triangles are copied into
//! leaf order so a leaf's triangles are contiguous in memory.

use glam::Vec3;

use super::aabb::Aabb;
use super::distance::closest_point_on_triangle;
use super::mesh::TriMesh;
use crate::error::{Error, Result};

/// Largest number of triangles in a leaf.
pub const MAX_LEAF_TRIANGLES: usize = 4;

/// One node of the flat hierarchy.
#[derive(Clone, Copy, Debug)]
pub struct BvhNode {
    /// Bounds of every triangle below this node.
    pub bounds: Aabb,
    /// Leaf: first position in leaf order. Internal: index of the right child.
    first: u32,
    /// Leaf: number of triangles (> 0). Internal: 0.
    count: u32,
}

impl BvhNode {
    pub fn is_leaf(&self) -> bool {
        self.count > 0
    }
    /// Range of leaf-order positions (see [`Bvh::triangle_index`]) of a leaf's triangles.
    pub fn leaf_range(&self) -> Option<std::ops::Range<usize>> {
        self.is_leaf().then(|| self.first as usize..(self.first + self.count) as usize)
    }
}

/// The result of a closest-point query.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceHit {
    /// Euclidean distance from the query point to the surface, in the mesh's units.
    pub distance: f32,
    /// The closest surface point.
    pub point: Vec3,
    /// Index of the triangle it lies on, into the original `TriMesh::triangles`.
    pub triangle: usize,
}

/// The hierarchy; it owns a copy of the triangles, so the mesh can be dropped.
#[derive(Clone, Debug)]
pub struct Bvh {
    nodes: Vec<BvhNode>,
    /// Leaf-order position → original triangle index.
    order: Vec<u32>,
    /// Triangle vertices in leaf order.
    tris: Vec<[Vec3; 3]>,
}

impl Bvh {
    /// Builds the hierarchy. Fails on an invalid mesh (no triangles, bad index, non-finite vertex).
    pub fn build(mesh: &TriMesh) -> Result<Self> {
        mesh.validate("BVH mesh")?;
        let n = mesh.triangles.len();
        let mut order: Vec<u32> = (0..n as u32).collect();
        let centroids: Vec<Vec3> =
            (0..n).map(|i| mesh.triangle(i).iter().copied().sum::<Vec3>() / 3.0).collect();
        let tri_bounds: Vec<Aabb> = (0..n).map(|i| Aabb::from_points(mesh.triangle(i))).collect();
        let mut nodes = Vec::with_capacity(2 * n.div_ceil(MAX_LEAF_TRIANGLES));
        build_node(&mut nodes, &mut order, 0, &centroids, &tri_bounds);
        let tris = order.iter().map(|&i| mesh.triangle(i as usize)).collect();
        Ok(Self { nodes, order, tris })
    }

    pub fn num_triangles(&self) -> usize {
        self.tris.len()
    }

    /// The flat node array; node 0 is the root.
    pub fn nodes(&self) -> &[BvhNode] {
        &self.nodes
    }

    /// The children `(left, right)` of an internal node, `None` for a leaf.
    pub fn children(&self, node: usize) -> Option<(usize, usize)> {
        let n = &self.nodes[node];
        (!n.is_leaf()).then(|| (node + 1, n.first as usize))
    }

    /// Original triangle index of a leaf-order position.
    pub fn triangle_index(&self, leaf_pos: usize) -> usize {
        self.order[leaf_pos] as usize
    }

    /// Vertices of the triangle at a leaf-order position.
    pub fn leaf_triangle(&self, leaf_pos: usize) -> [Vec3; 3] {
        self.tris[leaf_pos]
    }

    /// Bounds of the whole mesh.
    pub fn bounds(&self) -> Aabb {
        self.nodes[0].bounds
    }

    /// The exact closest surface point to `p`. Fails, naming the point, where no distance can
    /// be had in f32: a non-finite `p`, or one so far from the mesh (beyond ~1e19 units) that
    /// every squared distance overflows.
    pub fn closest_point(&self, p: Vec3) -> Result<SurfaceHit> {
        self.closest_point_within(p, f32::INFINITY).ok_or_else(|| {
            let why = if p.is_finite() {
                "it is too far from the mesh for f32 distances"
            } else {
                "it is not finite"
            };
            Error::invalid(format!("closest surface point to {p}: {why}"))
        })
    }

    /// The exact distance from `p` to the surface; +∞ where [`Bvh::closest_point`] fails (a
    /// non-finite `p`, or one beyond f32's reach), which reads right wherever the distance is
    /// compared with a threshold: no contact, no penetration.
    pub fn distance(&self, p: Vec3) -> f32 {
        self.closest_point_within(p, f32::INFINITY).map_or(f32::INFINITY, |h| h.distance)
    }

    /// The exact closest surface point to `p` if it is strictly closer than `max_distance`.
    pub fn closest_point_within(&self, p: Vec3, max_distance: f32) -> Option<SurfaceHit> {
        let mut best_d =
            if max_distance.is_finite() { max_distance * max_distance } else { f32::INFINITY };
        let mut best: Option<(usize, Vec3)> = None;
        // Depth ≤ log2(n) + 1 < 40 for any mesh that fits in memory; one slot per level plus
        // the deferred siblings.
        let mut stack: [(u32, f32); 64] = [(0, 0.0); 64];
        let mut sp = 1;
        stack[0] = (0, self.nodes[0].bounds.distance_sq(p));
        while sp > 0 {
            sp -= 1;
            let (ni, nd) = stack[sp];
            if nd >= best_d {
                continue;
            }
            let node = &self.nodes[ni as usize];
            if node.is_leaf() {
                for pos in node.first as usize..(node.first + node.count) as usize {
                    let q = closest_point_on_triangle(p, self.tris[pos]);
                    let d = (q - p).length_squared();
                    if d < best_d {
                        best_d = d;
                        best = Some((pos, q));
                    }
                }
            } else {
                let (l, r) = (ni + 1, node.first);
                let dl = self.nodes[l as usize].bounds.distance_sq(p);
                let dr = self.nodes[r as usize].bounds.distance_sq(p);
                // Push the farther child first so the nearer one is searched first.
                let (near, far) = if dl <= dr { ((l, dl), (r, dr)) } else { ((r, dr), (l, dl)) };
                if far.1 < best_d {
                    stack[sp] = far;
                    sp += 1;
                }
                if near.1 < best_d {
                    stack[sp] = near;
                    sp += 1;
                }
            }
        }
        best.map(|(pos, point)| SurfaceHit {
            distance: best_d.sqrt(),
            point,
            triangle: self.order[pos] as usize,
        })
    }
}

/// Builds the subtree over `order[start..]` (the slice handed in), appending nodes depth-first.
fn build_node(
    nodes: &mut Vec<BvhNode>,
    order: &mut [u32],
    start: usize,
    centroids: &[Vec3],
    tri_bounds: &[Aabb],
) -> usize {
    let bounds = order.iter().fold(Aabb::EMPTY, |b, &i| b.union(tri_bounds[i as usize]));
    let index = nodes.len();
    nodes.push(BvhNode { bounds, first: start as u32, count: order.len() as u32 });
    if order.len() <= MAX_LEAF_TRIANGLES {
        return index;
    }
    let cb = Aabb::from_points(order.iter().map(|&i| centroids[i as usize]));
    let e = cb.extent();
    let axis = if e.x >= e.y && e.x >= e.z {
        0
    } else if e.y >= e.z {
        1
    } else {
        2
    };
    // Split at the median by count: always terminates, even when all centroids coincide.
    let mid = order.len() / 2;
    order.select_nth_unstable_by(mid, |&a, &b| {
        centroids[a as usize][axis].total_cmp(&centroids[b as usize][axis])
    });
    let (left, right) = order.split_at_mut(mid);
    build_node(nodes, left, start, centroids, tri_bounds);
    let r = build_node(nodes, right, start + mid, centroids, tri_bounds);
    nodes[index].first = r as u32;
    nodes[index].count = 0;
    index
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::distance::point_triangle_distance_sq;
    use crate::geometry::shapes;
    use crate::rng::SplitMix64;

    fn brute(mesh: &TriMesh, p: Vec3) -> (f32, usize) {
        (0..mesh.triangles.len())
            .map(|i| (point_triangle_distance_sq(p, mesh.triangle(i)), i))
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map(|(d, i)| (d.sqrt(), i))
            .unwrap()
    }

    fn random_soup(rng: &mut SplitMix64, n: usize) -> TriMesh {
        let mut m = TriMesh::default();
        for _ in 0..n {
            let c =
                Vec3::new(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0));
            let base = m.positions.len() as u32;
            for _ in 0..3 {
                m.positions.push(
                    c + Vec3::new(
                        rng.uniform(-0.1, 0.1),
                        rng.uniform(-0.1, 0.1),
                        rng.uniform(-0.1, 0.1),
                    ),
                );
            }
            m.triangles.push([base, base + 1, base + 2]);
        }
        m
    }

    fn check(mesh: &TriMesh, rng: &mut SplitMix64, queries: usize, spread: f32) {
        let bvh = Bvh::build(mesh).unwrap();
        for _ in 0..queries {
            let p = Vec3::new(
                rng.uniform(-spread, spread),
                rng.uniform(-spread, spread),
                rng.uniform(-spread, spread),
            );
            let hit = bvh.closest_point(p).unwrap();
            let (d, _) = brute(mesh, p);
            assert!((hit.distance - d).abs() <= 1e-6, "{p}: bvh {} brute {d}", hit.distance);
            // The reported triangle really carries the reported point at that distance.
            let dt = point_triangle_distance_sq(p, mesh.triangle(hit.triangle)).sqrt();
            assert!((dt - hit.distance).abs() <= 1e-6);
            assert!(((hit.point - p).length() - hit.distance).abs() <= 1e-6);
        }
    }

    #[test]
    fn matches_brute_force_on_random_soups() {
        let mut rng = SplitMix64::new(11);
        for n in [1, 3, 4, 5, 17, 300, 2000] {
            let mesh = random_soup(&mut rng, n);
            check(&mesh, &mut rng, 1000, 1.5);
        }
    }

    #[test]
    fn matches_brute_force_on_closed_meshes() {
        let mut rng = SplitMix64::new(12);
        check(&shapes::icosphere(Vec3::ZERO, 1.0, 3), &mut rng, 3000, 1.5);
        check(&shapes::star_mesh(5, 2, 0.5, 1.0), &mut rng, 3000, 1.5);
        check(&shapes::box_mesh(Vec3::splat(-0.5), Vec3::new(0.5, 0.2, 0.1)), &mut rng, 2000, 1.0);
    }

    #[test]
    fn max_distance_prunes_and_coincident_centroids_build() {
        let mesh = shapes::icosphere(Vec3::ZERO, 1.0, 2);
        let bvh = Bvh::build(&mesh).unwrap();
        assert!(bvh.closest_point_within(Vec3::new(3.0, 0.0, 0.0), 1.5).is_none());
        let hit = bvh.closest_point_within(Vec3::new(3.0, 0.0, 0.0), 2.5).unwrap();
        assert!((hit.distance - 2.0).abs() < 1e-3);
        // Many copies of one triangle: median split by count still terminates.
        let tri = [Vec3::ZERO, Vec3::X, Vec3::Y];
        let mut soup = TriMesh::default();
        for _ in 0..50 {
            soup.append(&TriMesh::new(tri.to_vec(), vec![[0, 1, 2]]));
        }
        let b = Bvh::build(&soup).unwrap();
        assert!((b.closest_point(Vec3::new(0.2, 0.2, 1.0)).unwrap().distance - 1.0).abs() < 1e-6);
        assert!(Bvh::build(&TriMesh::default()).is_err());
    }
}
