//! Exact point–triangle and point–segment closest points.
//!
//! Every distance in the crate — the BPS object distances `o_d`, the nearest-surface points behind
//! the contact labels, the SDF grid behind the collision loss — bottoms out here, so this has to be
//! exact (not sampled) and must never produce NaN: procedural and user meshes do contain
//! zero-area triangles (collapsed caps, repeated vertices), and a NaN would silently poison a
//! whole BPS vector.
//!
//! The method is Ericson's Voronoi-region walk (*Real-Time Collision Detection*, §5.1.5): it
//! classifies `p` into one of the seven regions of the triangle (3 vertices, 3 edges, the face)
//! with a handful of dot products and no square roots. It divides by `|ab|²`, `|ac|²`, `|bc|²`
//! and `|ab × ac|²`, so degenerate and near-degenerate triangles are routed to the closest point
//! on their three edges instead, which is exact for a collapsed triangle (a segment or a point).

use glam::Vec3;

/// Relative squared-area threshold below which a triangle is treated as degenerate:
/// `|ab × ac|² <= DEGENERATE_REL * |ab|² |ac|²`, i.e. its smallest angle has `sin² θ` below this.
/// At `1e-10` the face formula's f32 round-off (≈ 1e-7 / sin² θ relative) would exceed the width
/// of the triangle, while the edge fallback is off by at most that width (≈ 1e-5 relative).
const DEGENERATE_REL: f32 = 1e-10;

/// The point of segment `[a, b]` closest to `p`. A zero-length segment returns `a`.
#[inline]
pub fn closest_point_on_segment(p: Vec3, a: Vec3, b: Vec3) -> Vec3 {
    let ab = b - a;
    let len_sq = ab.length_squared();
    if len_sq <= f32::MIN_POSITIVE {
        return a;
    }
    let t = ((p - a).dot(ab) / len_sq).clamp(0.0, 1.0);
    a + ab * t
}

/// The point of triangle `[a, b, c]` (as a closed, filled set) closest to `p`.
///
/// Robust for degenerate triangles: collinear or coincident vertices give the closest point on
/// the segment or the point they collapse to; the result is always finite for finite input.
#[inline]
pub fn closest_point_on_triangle(p: Vec3, [a, b, c]: [Vec3; 3]) -> Vec3 {
    let ab = b - a;
    let ac = c - a;
    let n_sq = ab.cross(ac).length_squared();
    if n_sq <= DEGENERATE_REL * ab.length_squared() * ac.length_squared()
        || n_sq <= f32::MIN_POSITIVE
    {
        return closest_on_edges(p, a, b, c);
    }

    // Vertex region A.
    let ap = p - a;
    let d1 = ab.dot(ap);
    let d2 = ac.dot(ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    // Vertex region B.
    let bp = p - b;
    let d3 = ab.dot(bp);
    let d4 = ac.dot(bp);
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    // Edge region AB (d1 - d3 = |ab|² > 0 for a non-degenerate triangle).
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return a + ab * v;
    }
    // Vertex region C.
    let cp = p - c;
    let d5 = ab.dot(cp);
    let d6 = ac.dot(cp);
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    // Edge region AC (d2 - d6 = |ac|² > 0).
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return a + ac * w;
    }
    // Edge region BC ((d4 - d3) + (d5 - d6) = |bc|² > 0).
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return b + (c - b) * w;
    }
    // Face region: va + vb + vc = |ab × ac|², bounded away from zero above.
    let denom = 1.0 / (va + vb + vc);
    let v = vb * denom;
    let w = vc * denom;
    a + ab * v + ac * w
}

/// Squared distance from `p` to triangle `[a, b, c]`.
#[inline]
pub fn point_triangle_distance_sq(p: Vec3, tri: [Vec3; 3]) -> f32 {
    (closest_point_on_triangle(p, tri) - p).length_squared()
}

/// Closest point on the boundary (the three edges) of a triangle: the exact answer for a
/// degenerate triangle, whose filled set is its edges.
fn closest_on_edges(p: Vec3, a: Vec3, b: Vec3, c: Vec3) -> Vec3 {
    let mut best = closest_point_on_segment(p, a, b);
    let mut best_d = (best - p).length_squared();
    for q in [closest_point_on_segment(p, b, c), closest_point_on_segment(p, c, a)] {
        let d = (q - p).length_squared();
        if d < best_d {
            best = q;
            best_d = d;
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;
    use glam::DVec3;

    fn rand_vec(rng: &mut SplitMix64, s: f32) -> Vec3 {
        Vec3::new(rng.uniform(-s, s), rng.uniform(-s, s), rng.uniform(-s, s))
    }

    /// Independent reference in f64: project onto the plane; if the projection is inside the
    /// triangle (barycentric test) that is the answer, otherwise the closest of the three edges.
    fn reference_closest(p: Vec3, [a, b, c]: [Vec3; 3]) -> DVec3 {
        let (p, a, b, c) = (p.as_dvec3(), a.as_dvec3(), b.as_dvec3(), c.as_dvec3());
        let seg = |a: DVec3, b: DVec3| {
            let ab = b - a;
            let l = ab.length_squared();
            if l == 0.0 {
                a
            } else {
                a + ab * ((p - a).dot(ab) / l).clamp(0.0, 1.0)
            }
        };
        let n = (b - a).cross(c - a);
        let mut cands = vec![seg(a, b), seg(b, c), seg(c, a)];
        if n.length_squared() > 0.0 {
            let nn = n.normalize();
            let q = p - nn * (p - a).dot(nn);
            let inside =
                [(a, b), (b, c), (c, a)].iter().all(|&(u, v)| (v - u).cross(q - u).dot(n) >= 0.0);
            if inside {
                cands.push(q);
            }
        }
        cands
            .into_iter()
            .min_by(|x, y| (*x - p).length_squared().total_cmp(&(*y - p).length_squared()))
            .unwrap()
    }

    #[test]
    fn matches_reference_on_random_triangles() {
        let mut rng = SplitMix64::new(1);
        for _ in 0..20_000 {
            let tri = [rand_vec(&mut rng, 1.0), rand_vec(&mut rng, 1.0), rand_vec(&mut rng, 1.0)];
            let p = rand_vec(&mut rng, 2.0);
            let got = closest_point_on_triangle(p, tri);
            let want = reference_closest(p, tri);
            let d_got = (got.as_dvec3() - p.as_dvec3()).length();
            let d_want = (want - p.as_dvec3()).length();
            assert!((d_got - d_want).abs() < 1e-6, "distance {d_got} vs {d_want} for {p} {tri:?}");
            assert!((got.as_dvec3() - want).length() < 1e-4, "point {got} vs {want}");
        }
    }

    #[test]
    fn never_beaten_by_sampled_points_of_the_triangle() {
        let mut rng = SplitMix64::new(2);
        for _ in 0..500 {
            let tri = [rand_vec(&mut rng, 1.0), rand_vec(&mut rng, 1.0), rand_vec(&mut rng, 1.0)];
            let p = rand_vec(&mut rng, 2.0);
            let d = point_triangle_distance_sq(p, tri).sqrt();
            for _ in 0..200 {
                let (mut u, mut v) = (rng.uniform(0.0, 1.0), rng.uniform(0.0, 1.0));
                if u + v > 1.0 {
                    (u, v) = (1.0 - u, 1.0 - v);
                }
                let q = tri[0] + (tri[1] - tri[0]) * u + (tri[2] - tri[0]) * v;
                assert!(d <= (q - p).length() + 1e-6);
            }
        }
    }

    #[test]
    fn all_seven_regions_of_a_right_triangle() {
        let tri = [Vec3::ZERO, Vec3::X, Vec3::Y];
        let cases = [
            (Vec3::new(-1.0, -1.0, 0.5), Vec3::ZERO), // vertex A
            (Vec3::new(2.0, -0.5, 0.0), Vec3::X),     // vertex B
            (Vec3::new(-0.5, 2.0, 0.0), Vec3::Y),     // vertex C
            (Vec3::new(0.5, -1.0, 1.0), Vec3::new(0.5, 0.0, 0.0)), // edge AB
            (Vec3::new(-1.0, 0.5, -1.0), Vec3::new(0.0, 0.5, 0.0)), // edge AC
            (Vec3::new(1.0, 1.0, 0.0), Vec3::new(0.5, 0.5, 0.0)), // edge BC
            (Vec3::new(0.2, 0.3, -0.7), Vec3::new(0.2, 0.3, 0.0)), // face
        ];
        for (p, want) in cases {
            let got = closest_point_on_triangle(p, tri);
            assert!((got - want).length() < 1e-6, "{p}: {got} vs {want}");
        }
    }

    #[test]
    fn degenerate_triangles_are_finite_and_exact() {
        let mut rng = SplitMix64::new(3);
        for _ in 0..2000 {
            let a = rand_vec(&mut rng, 1.0);
            let b = rand_vec(&mut rng, 1.0);
            let p = rand_vec(&mut rng, 2.0);
            let t = rng.uniform(-0.5, 1.5);
            let mid = a + (b - a) * t; // collinear
            for tri in [[a, a, a], [a, a, b], [a, b, b], [a, b, a], [a, mid, b], [mid, a, b]] {
                let got = closest_point_on_triangle(p, tri);
                assert!(got.is_finite(), "{tri:?}");
                let want = reference_closest(p, tri);
                let d_got = (got.as_dvec3() - p.as_dvec3()).length();
                let d_want = (want - p.as_dvec3()).length();
                assert!((d_got - d_want).abs() < 1e-5, "{tri:?}: {d_got} vs {d_want}");
            }
        }
    }

    #[test]
    fn segment_closest_point() {
        let (a, b) = (Vec3::ZERO, Vec3::new(2.0, 0.0, 0.0));
        assert_eq!(closest_point_on_segment(Vec3::new(1.0, 1.0, 0.0), a, b), Vec3::X);
        assert_eq!(closest_point_on_segment(Vec3::new(-1.0, 1.0, 0.0), a, b), a);
        assert_eq!(closest_point_on_segment(Vec3::new(5.0, 1.0, 0.0), a, b), b);
        assert_eq!(closest_point_on_segment(Vec3::ONE, a, a), a);
    }
}
