//! Geometry and BPS on every shipped catalog object, against brute force: dynamic-BPS object
//! distances of every part, and the SDF's sign on grid nodes of the whole object.
use giraf::features::bps::{BpsConfig, DynamicBps};
use giraf::geometry::distance::point_triangle_distance_sq;
use giraf::geometry::{SdfGrid, SdfGridConfig, TriMesh, WindingNumber};
use giraf::object::{ArticulatedObject, ObjectCategory, ObjectState};

fn brute_force_distance(mesh: &TriMesh, p: glam::Vec3) -> f32 {
    (0..mesh.triangles.len())
        .map(|t| point_triangle_distance_sq(p, mesh.triangle(t)))
        .fold(f32::INFINITY, f32::min)
        .sqrt()
}

fn shipped(category: ObjectCategory) -> ArticulatedObject {
    let path = format!("{}/assets/objects/{}.glb", env!("CARGO_MANIFEST_DIR"), category.name());
    ArticulatedObject::from_glb(&std::fs::read(&path).unwrap(), &path).unwrap()
}

#[test]
fn bps_object_distances_equal_brute_force_on_every_catalog_part() {
    for category in ObjectCategory::all() {
        let object = shipped(category);
        for (i, part) in object.parts.iter().enumerate() {
            let bps = DynamicBps::new(&part.mesh, BpsConfig::default()).unwrap();
            let normalized = bps.normalized_part();
            let od = bps.object_distances();
            assert_eq!(od.len(), 1024);
            for (k, &q) in bps.basis.points.iter().enumerate() {
                let expect = brute_force_distance(normalized, q);
                assert!(
                    (od[k] - expect).abs() < 1e-5,
                    "{} part {i} point {k}: {} vs {expect}",
                    category.name(),
                    od[k]
                );
            }
        }
    }
}

#[test]
fn sdf_sign_is_right_on_grid_nodes_of_every_catalog_object() {
    for category in ObjectCategory::all() {
        let mesh = shipped(category).world_mesh(&ObjectState::CLOSED);
        let grid = SdfGrid::from_mesh(
            &mesh,
            &SdfGridConfig { resolution: 20, ..SdfGridConfig::default() },
        )
        .unwrap();
        let winding = WindingNumber::new(&mesh).unwrap();
        let [nx, ny, nz] = grid.dims;
        let mut inside_nodes = 0;
        for i in 0..nx {
            for j in 0..ny {
                for k in 0..nz {
                    let p = grid.node_position(i, j, k);
                    let v = grid.value(i, j, k);
                    let exact = brute_force_distance(&mesh, p);
                    if exact < 1e-4 {
                        continue; // on the surface the sign is a tie
                    }
                    assert_eq!(
                        v < 0.0,
                        winding.is_inside(p),
                        "{} node {p}: sdf {v}",
                        category.name()
                    );
                    assert!(
                        (v.abs() - exact).abs() < 1e-5,
                        "{} node {p}: |sdf| {} vs {exact}",
                        category.name(),
                        v.abs()
                    );
                    inside_nodes += (v < 0.0) as usize;
                }
            }
        }
        assert!(inside_nodes > 0, "{}: no grid node inside the object", category.name());
    }
}

#[test]
fn committed_object_assets_are_the_catalog() {
    for category in ObjectCategory::all() {
        let fresh = ArticulatedObject::catalog(category);
        assert!(
            shipped(category) == fresh,
            "assets/objects/{}.glb is stale: rerun `giraf assets objects`",
            category.name()
        );
    }
}
