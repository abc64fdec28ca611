//! Small closed meshes with known analytic geometry: boxes, icospheres and random star-shaped
//! blobs. Why: the distance, inside/outside, SDF and BPS code is tested against analytic answers
//! and brute force on these, independently of the procedural object catalog (crates/giraf-core/src/object/).
//! All meshes are welded (shared vertices) and wound counter-clockwise seen from outside.

use std::collections::HashMap;

use glam::Vec3;

use super::mesh::TriMesh;
use crate::rng::SplitMix64;

/// A closed axis-aligned box `[min, max]`: 8 vertices, 12 outward-facing triangles.
pub fn box_mesh(min: Vec3, max: Vec3) -> TriMesh {
    let positions: Vec<Vec3> = (0..8)
        .map(|i| {
            Vec3::new(
                if i & 1 == 0 { min.x } else { max.x },
                if i & 2 == 0 { min.y } else { max.y },
                if i & 4 == 0 { min.z } else { max.z },
            )
        })
        .collect();
    // Each face as a quad in cyclic order; orientation is fixed below against the box center.
    let quads: [[u32; 4]; 6] =
        [[0, 2, 6, 4], [1, 3, 7, 5], [0, 1, 5, 4], [2, 3, 7, 6], [0, 1, 3, 2], [4, 5, 7, 6]];
    let center = (min + max) * 0.5;
    let mut triangles = Vec::with_capacity(12);
    for q in quads {
        for t in [[q[0], q[1], q[2]], [q[0], q[2], q[3]]] {
            let [a, b, c] = t.map(|i| positions[i as usize]);
            let n = (b - a).cross(c - a);
            let outward = n.dot((a + b + c) / 3.0 - center) > 0.0;
            triangles.push(if outward { t } else { [t[0], t[2], t[1]] });
        }
    }
    TriMesh::new(positions, triangles)
}

/// An icosphere: the icosahedron subdivided `subdivisions` times, vertices on the sphere. Its
/// faces lie inside the sphere by at most `radius * (1 - cos(edge angle / 2))`.
pub fn icosphere(center: Vec3, radius: f32, subdivisions: u32) -> TriMesh {
    let (dirs, triangles) = unit_icosphere(subdivisions);
    TriMesh::new(dirs.iter().map(|&d| center + d * radius).collect(), triangles)
}

/// A random closed star-shaped mesh around the origin: an icosphere whose vertices are pushed to
/// random radii in `[r_min, r_max]` (seeded). Non-convex, with triangles of very uneven size.
pub fn star_mesh(seed: u64, subdivisions: u32, r_min: f32, r_max: f32) -> TriMesh {
    let mut rng = SplitMix64::new(seed);
    let (dirs, triangles) = unit_icosphere(subdivisions);
    TriMesh::new(dirs.iter().map(|&d| d * rng.uniform(r_min, r_max)).collect(), triangles)
}

fn unit_icosphere(subdivisions: u32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let t = (1.0 + 5f32.sqrt()) / 2.0;
    let mut v: Vec<Vec3> = [
        (-1.0, t, 0.0),
        (1.0, t, 0.0),
        (-1.0, -t, 0.0),
        (1.0, -t, 0.0),
        (0.0, -1.0, t),
        (0.0, 1.0, t),
        (0.0, -1.0, -t),
        (0.0, 1.0, -t),
        (t, 0.0, -1.0),
        (t, 0.0, 1.0),
        (-t, 0.0, -1.0),
        (-t, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| Vec3::new(x, y, z).normalize())
    .collect();
    let mut f: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..subdivisions {
        let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
        let mut midpoint = |a: u32, b: u32, v: &mut Vec<Vec3>| {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                v.push(((v[a as usize] + v[b as usize]) * 0.5).normalize());
                v.len() as u32 - 1
            })
        };
        let mut nf = Vec::with_capacity(f.len() * 4);
        for [a, b, c] in f {
            let ab = midpoint(a, b, &mut v);
            let bc = midpoint(b, c, &mut v);
            let ca = midpoint(c, a, &mut v);
            nf.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        f = nf;
    }
    (v, f)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Signed volume by the divergence theorem: positive iff the winding is outward.
    fn volume(m: &TriMesh) -> f32 {
        (0..m.triangles.len())
            .map(|i| {
                let [a, b, c] = m.triangle(i);
                a.dot(b.cross(c)) / 6.0
            })
            .sum()
    }

    #[test]
    fn shapes_are_outward_and_closed() {
        let b = box_mesh(Vec3::new(-1.0, 0.0, 0.0), Vec3::new(1.0, 0.5, 3.0));
        assert!((volume(&b) - 3.0).abs() < 1e-5);
        let s = icosphere(Vec3::ZERO, 1.0, 3);
        assert_eq!(s.triangles.len(), 20 * 64);
        let v = volume(&s);
        assert!(v > 4.0 && v < 4.0 * std::f32::consts::PI / 3.0);
        assert!(volume(&star_mesh(1, 2, 0.5, 1.0)) > 0.0);
        for m in [b, s] {
            let mut edges: HashMap<(u32, u32), i32> = HashMap::new();
            for t in &m.triangles {
                for (a, c) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
                    *edges.entry((a, c)).or_default() += 1;
                    *edges.entry((c, a)).or_default() -= 1;
                }
            }
            assert!(edges.values().all(|&n| n == 0), "every directed edge has its twin");
        }
    }
}
