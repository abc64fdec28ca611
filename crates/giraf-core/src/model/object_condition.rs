//! The static object-shape condition of each conditioning scheme ([`ObjectConditioning`]).
//! Training (`train::dataset`) and generation (`generate::prepare`) both call
//! [`object_shape_condition`], so a baseline sees the same features in both.
//!
//! GIRAF and CHOIS-style take the part's BPS o_d (K distances in the normalised part frame),
//! followed by the hand goal ([`hand_goal`], 3 values) when the config's `hand_goal` is on.
//! LINGO-style takes, in the canonical (object-base) frame:
//!
//! ```text
//! 0..1728      occupancy: 12 × 12 × 12 cells of 0.2 m over x, z ∈ [−1.2, 1.2], y ∈ [0, 2.4]
//!              (x fastest, then y, then z); 1 where the object's surface (base and parts at the
//!              initial state) passes within a half cell diagonal of the cell centre
//! 1728..1731   hand goal: the primary part's handle centre (its box centre if it has no handle)
//! ```
//!
//! LINGO builds its occupancy around the moving body every frame; this one is static and
//! object-centred, which is what a single condition token can carry. The cell size (0.2 m) is
//! LINGO's order of magnitude; the hand goal gives the reach target the coarse grid cannot.
use glam::Vec3;

use crate::error::Result;
use crate::features::bps::DynamicBps;
use crate::geometry::Bvh;
use crate::model::config::{DenoiserConfig, ObjectConditioning};
use crate::model::motion_features::canonical_frame;
use crate::object::{ArticulatedObject, ObjectState};
use crate::skeleton::joints::NUM_JOINTS;
use crate::skeleton::Pose;

// The condition widths are the network's input sizes, so they live with its config.
pub use crate::model::config::{HAND_GOAL_DIM, LINGO_CONDITION_DIM, OCCUPANCY_CELLS_PER_SIDE};
/// Edge of one occupancy cell, metres.
pub const OCCUPANCY_CELL_M: f32 = 0.2;

/// Centre of occupancy cell (ix, iy, iz) in the canonical frame.
pub fn occupancy_cell_center(ix: usize, iy: usize, iz: usize) -> Vec3 {
    let half = OCCUPANCY_CELLS_PER_SIDE as f32 * OCCUPANCY_CELL_M * 0.5;
    let c = |i: usize| (i as f32 + 0.5) * OCCUPANCY_CELL_M;
    Vec3::new(c(ix) - half, c(iy), c(iz) - half)
}

/// Flat index of cell (ix, iy, iz): x fastest, then y, then z.
pub fn occupancy_index(ix: usize, iy: usize, iz: usize) -> usize {
    let n = OCCUPANCY_CELLS_PER_SIDE;
    (iz * n + iy) * n + ix
}

/// The LINGO-style condition: occupancy grid ⊕ hand goal (see the module docs).
pub fn lingo_condition(object: &ArticulatedObject, initial_state: f32) -> Result<Vec<f32>> {
    let state = ObjectState::from_joint_value(object.primary().joint.kind, initial_state);
    let canon_from_world = canonical_frame(
        Some(object),
        &Pose { root_translation: Vec3::ZERO, rotations: vec![glam::Mat3::IDENTITY; NUM_JOINTS] },
    )
    .inverse();
    let mesh = object.world_mesh(&state).transformed(|p| canon_from_world.transform_point3(p));
    let bvh = Bvh::build(&mesh)?;
    let n = OCCUPANCY_CELLS_PER_SIDE;
    let reach = OCCUPANCY_CELL_M * 3f32.sqrt() * 0.5;
    let mut out = vec![0.0f32; LINGO_CONDITION_DIM];
    for iz in 0..n {
        for iy in 0..n {
            for ix in 0..n {
                if bvh.closest_point_within(occupancy_cell_center(ix, iy, iz), reach).is_some() {
                    out[occupancy_index(ix, iy, iz)] = 1.0;
                }
            }
        }
    }
    out[n * n * n..].copy_from_slice(&hand_goal(object, initial_state));
    Ok(out)
}

/// Where the hands should go, in the canonical frame (metres): the primary part's handle centre
/// at `initial_state`, or its bounding-box centre if it has no handle. The object's base frame
/// has no scale, so this moves with the placement's scale and the drawer's height.
pub fn hand_goal(object: &ArticulatedObject, initial_state: f32) -> [f32; HAND_GOAL_DIM] {
    let state = ObjectState::from_joint_value(object.primary().joint.kind, initial_state);
    let canon_from_world = canonical_frame(
        Some(object),
        &Pose { root_translation: Vec3::ZERO, rotations: vec![glam::Mat3::IDENTITY; NUM_JOINTS] },
    )
    .inverse();
    let goal_world = object.world_handle_center(&state).unwrap_or_else(|| {
        let part = object.world_part_mesh(object.primary_part, &state);
        let (lo, hi) = part
            .positions
            .iter()
            .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), &p| (lo.min(p), hi.max(p)));
        (lo + hi) * 0.5
    });
    canon_from_world.transform_point3(goal_world).to_array()
}

/// The shape condition of `config`'s scheme for an object at its initial state
/// ([`DenoiserConfig::object_shape_dim`] values); zeros without an object (the network then
/// uses its learned no-object token instead). `stored_od` skips recomputing o_d when the
/// corpus labels already hold it.
pub fn object_shape_condition(
    config: &DenoiserConfig,
    object: Option<&ArticulatedObject>,
    initial_state: f32,
    stored_od: Option<&[f32]>,
) -> Result<Vec<f32>> {
    let Some(object) = object else {
        return Ok(vec![0.0; config.object_shape_dim()]);
    };
    match config.conditioning {
        ObjectConditioning::Giraf | ObjectConditioning::Chois => {
            let mut out = match stored_od {
                Some(od) => od.to_vec(),
                None => {
                    DynamicBps::new(&object.primary().mesh, config.bps_config())?.object_distances()
                }
            };
            if config.hand_goal {
                out.extend_from_slice(&hand_goal(object, initial_state));
            }
            Ok(out)
        }
        ObjectConditioning::Lingo => lingo_condition(object, initial_state),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::object::{ObjectCategory, Placement};

    fn drawer_at(x: f32, z: f32, yaw: f32) -> ArticulatedObject {
        let mut o = ArticulatedObject::catalog(ObjectCategory::Drawer);
        o.placement = Placement { position_xz: [x, z], yaw_rad: yaw, scale: 1.0 };
        o
    }

    /// Occupancy against brute force: a cell is set exactly when some triangle of the object
    /// passes within the half diagonal of its centre.
    #[test]
    fn occupancy_matches_brute_force_and_ignores_placement() {
        let o = drawer_at(0.0, 0.0, 0.0);
        let c = lingo_condition(&o, 0.1).unwrap();
        assert_eq!(c.len(), LINGO_CONDITION_DIM);
        let mesh = o.world_mesh(&ObjectState::from_joint_value(o.primary().joint.kind, 0.1));
        let reach = OCCUPANCY_CELL_M * 3f32.sqrt() * 0.5;
        let n = OCCUPANCY_CELLS_PER_SIDE;
        let mut occupied = 0;
        for iz in 0..n {
            for iy in 0..n {
                for ix in 0..n {
                    let p = occupancy_cell_center(ix, iy, iz);
                    let near = (0..mesh.triangles.len()).any(|t| {
                        crate::geometry::distance::point_triangle_distance_sq(p, mesh.triangle(t))
                            < reach * reach
                    });
                    assert_eq!(c[occupancy_index(ix, iy, iz)] == 1.0, near, "cell {ix} {iy} {iz}");
                    occupied += near as usize;
                }
            }
        }
        assert!(occupied > 3 && occupied < n * n * n / 2, "{occupied}");
        // Canonical frame: moving and turning the object changes nothing.
        let moved = lingo_condition(&drawer_at(2.0, -1.5, 1.1), 0.1).unwrap();
        let diff = c.iter().zip(&moved).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
        assert!(diff < 1e-4, "{diff}");
    }

    /// The hand goal is the handle centre, and it follows the drawer as it opens.
    #[test]
    fn hand_goal_is_the_handle_centre() {
        let o = drawer_at(0.0, 0.0, 0.0);
        let n3 = LINGO_CONDITION_DIM - 3;
        let closed = lingo_condition(&o, 0.0).unwrap();
        let open = lingo_condition(&o, 0.2).unwrap();
        let expect = o
            .world_handle_center(&ObjectState::from_joint_value(o.primary().joint.kind, 0.0))
            .unwrap();
        assert!(Vec3::from_slice(&closed[n3..]).distance(expect) < 1e-5);
        let moved = Vec3::from_slice(&open[n3..]).distance(Vec3::from_slice(&closed[n3..]));
        assert!((moved - 0.2).abs() < 1e-4, "the drawer travels 0.2 m, the goal {moved}");
    }

    /// With `hand_goal`, GIRAF's condition is o_d followed by the handle centre in the canonical
    /// frame: unchanged by where the object stands and how it turns, scaled with the object.
    #[test]
    fn giraf_hand_goal_appends_the_canonical_handle_centre() {
        let c = crate::model::denoiser::tests::tiny_config();
        let goal_c = DenoiserConfig { hand_goal: true, ..c.clone() };
        assert_eq!(goal_c.object_shape_dim(), c.object_shape_dim() + HAND_GOAL_DIM);
        let here = drawer_at(0.0, 0.0, 0.0);
        let od = object_shape_condition(&c, Some(&here), 0.1, None).unwrap();
        let with = object_shape_condition(&goal_c, Some(&here), 0.1, None).unwrap();
        assert_eq!(with.len(), goal_c.object_shape_dim());
        assert_eq!(&with[..od.len()], &od[..]);
        let expect = here
            .world_handle_center(&ObjectState::from_joint_value(here.primary().joint.kind, 0.1))
            .unwrap();
        assert!(Vec3::from_slice(&with[od.len()..]).distance(expect) < 1e-5);
        let there =
            object_shape_condition(&goal_c, Some(&drawer_at(1.5, -2.0, 2.0)), 0.1, None).unwrap();
        for (a, b) in with.iter().zip(&there) {
            assert!((a - b).abs() < 1e-4, "placement changed the canonical condition: {a} vs {b}");
        }
        let mut big = drawer_at(0.0, 0.0, 0.0);
        big.placement.scale = 1.5;
        let scaled = object_shape_condition(&goal_c, Some(&big), 0.1, None).unwrap();
        let expect_big = big
            .world_handle_center(&ObjectState::from_joint_value(big.primary().joint.kind, 0.1))
            .unwrap();
        assert!(Vec3::from_slice(&scaled[od.len()..]).distance(expect_big) < 1e-4);
        assert!(
            Vec3::from_slice(&scaled[od.len()..]).y > Vec3::from_slice(&with[od.len()..]).y,
            "a bigger drawer has a higher handle"
        );
        let lingo = DenoiserConfig {
            conditioning: ObjectConditioning::Lingo,
            bps_motion_indices: vec![],
            hand_goal: true,
            ..c
        };
        assert!(lingo
            .validate()
            .unwrap_err()
            .to_string()
            .contains("already ends with the hand goal"));
    }
}
