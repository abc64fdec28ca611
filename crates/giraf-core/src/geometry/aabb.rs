//! Axis-aligned bounding boxes: the bounding volume of the BVH and the pruning bound of its
//! closest-point and winding-number queries.

use glam::Vec3;

/// A closed axis-aligned box `[min, max]`. The empty box has `min = +inf, max = -inf`, so that
/// growing it by any point gives that point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    pub min: Vec3,
    pub max: Vec3,
}

impl Default for Aabb {
    fn default() -> Self {
        Self::EMPTY
    }
}

impl Aabb {
    pub const EMPTY: Aabb = Aabb { min: Vec3::INFINITY, max: Vec3::NEG_INFINITY };

    pub fn new(min: Vec3, max: Vec3) -> Self {
        Self { min, max }
    }

    /// The smallest box containing all `points`.
    pub fn from_points(points: impl IntoIterator<Item = Vec3>) -> Self {
        points.into_iter().fold(Self::EMPTY, |b, p| b.grown(p))
    }

    pub fn grown(self, p: Vec3) -> Self {
        Self { min: self.min.min(p), max: self.max.max(p) }
    }

    pub fn union(self, o: Aabb) -> Self {
        Self { min: self.min.min(o.min), max: self.max.max(o.max) }
    }

    pub fn is_empty(&self) -> bool {
        self.min.cmpgt(self.max).any()
    }

    pub fn center(&self) -> Vec3 {
        (self.min + self.max) * 0.5
    }

    pub fn extent(&self) -> Vec3 {
        self.max - self.min
    }

    /// Whether `p` is inside or on the box.
    pub fn contains(&self, p: Vec3) -> bool {
        p.cmpge(self.min).all() && p.cmple(self.max).all()
    }

    /// Squared distance from `p` to the box (0 inside): a lower bound on the distance to anything
    /// the box contains, which is what lets the BVH skip subtrees.
    #[inline]
    pub fn distance_sq(&self, p: Vec3) -> f32 {
        let d = (self.min - p).max(p - self.max).max(Vec3::ZERO);
        d.length_squared()
    }

    /// Whether the ray `origin + t·dir, t ≥ 0` meets the box (slab test; a ray starting inside
    /// hits). Used to pick the object under the pointer.
    pub fn hit_by_ray(&self, origin: Vec3, dir: Vec3) -> bool {
        let inv = dir.recip();
        let t0 = (self.min - origin) * inv;
        let t1 = (self.max - origin) * inv;
        // NaN (a zero direction component on a slab boundary) must not count as a hit.
        let near = t0.min(t1).max_element();
        let far = t0.max(t1).min_element();
        !self.is_empty() && far >= near.max(0.0) && far.is_finite()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distance_and_contains() {
        let b = Aabb::from_points([Vec3::ZERO, Vec3::ONE]);
        assert!(!b.is_empty() && Aabb::EMPTY.is_empty());
        assert!(b.contains(Vec3::splat(0.5)) && !b.contains(Vec3::splat(1.5)));
        assert_eq!(b.distance_sq(Vec3::splat(0.5)), 0.0);
        assert!((b.distance_sq(Vec3::new(2.0, 0.5, -1.0)) - 2.0).abs() < 1e-6);
        assert_eq!(b.center(), Vec3::splat(0.5));
    }

    #[test]
    fn ray_hits() {
        let b = Aabb::from_points([Vec3::ZERO, Vec3::ONE]);
        assert!(b.hit_by_ray(Vec3::new(0.5, 0.5, 5.0), -Vec3::Z));
        assert!(!b.hit_by_ray(Vec3::new(0.5, 0.5, 5.0), Vec3::Z), "behind the origin");
        assert!(!b.hit_by_ray(Vec3::new(1.5, 0.5, 5.0), -Vec3::Z));
        assert!(b.hit_by_ray(Vec3::splat(0.5), Vec3::X), "from inside");
        assert!(b.hit_by_ray(Vec3::new(-1.0, -1.0, -1.0), Vec3::ONE.normalize()));
        assert!(!b.hit_by_ray(Vec3::new(-1.0, 2.0, 0.5), Vec3::X));
    }
}
