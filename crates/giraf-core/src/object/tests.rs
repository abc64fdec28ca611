//! Catalog geometry, joints, states and the GLB convention, including malformed files.
use std::f32::consts::PI;

use glam::Vec3;
use serde_json::json;

use super::*;
use crate::gltf::tests::with_json;

fn all_objects() -> Vec<ArticulatedObject> {
    ObjectCategory::all().into_iter().map(ArticulatedObject::catalog).collect()
}

#[test]
fn category_names_parse_and_unknown_names_list_the_valid_ones() {
    for c in ObjectCategory::all() {
        assert_eq!(ObjectCategory::from_name(c.name()).unwrap(), c);
        assert_eq!(c.to_string().parse::<ObjectCategory>().unwrap(), c);
    }
    let e = ObjectCategory::from_name("toaster").unwrap_err().to_string();
    for c in ["drawer", "microwave", "refrigerator", "washing_machine", "closet"] {
        assert!(e.contains(c), "{e}");
    }
}

/// The table is indexed by the enum: each row describes the variant it names, once.
#[test]
fn category_table_rows_follow_the_enum() {
    for (i, info) in CATEGORIES.iter().enumerate() {
        assert_eq!(info.category as usize, i, "{}", info.name);
        assert_eq!(info.category.info().name, info.name);
        assert!(!info.phrases.is_empty() && !info.labels.is_empty(), "{}", info.name);
        let p = CatalogParams::default_for(info.category);
        assert!(ArticulatedObject::from_catalog(info.category, &p).is_ok(), "{}", info.name);
    }
    let held_out: Vec<_> = CATEGORIES.iter().filter(|c| c.held_out).map(|c| c.category).collect();
    assert_eq!(held_out, [ObjectCategory::Closet]);
}

/// Dataset labels: alternative names, a prefix that is not a substring match, and compounds
/// read by their last noun.
#[test]
fn dataset_labels_name_categories() {
    use ObjectCategory::*;
    for (label, want) in [
        ("washingmachine", Some(WashingMachine)),
        ("Washing_Machine", Some(WashingMachine)),
        ("washer", Some(WashingMachine)),
        ("dishwasher", None),
        ("Freezer", Some(Refrigerator)),
        ("refrigerator_door", Some(Refrigerator)),
        ("fridge drawer", Some(Drawer)),
        ("drawer_fridge", Some(Refrigerator)),
        ("Wardrobe", Some(Closet)),
        ("cabinet", None),
        ("", None),
    ] {
        assert_eq!(ObjectCategory::from_dataset_label(label), want, "{label:?}");
    }
    let s = ObjectCategory::dataset_label_summary();
    assert_eq!(
        s,
        "drawer, microwave, refrigerator (fridge, freezer), washing machine (washer), closet (wardrobe)"
    );
}

#[test]
fn every_catalog_mesh_is_closed_and_outward() {
    for o in all_objects() {
        check_closed(&o.base, &format!("{} base", o.name)).unwrap();
        assert!(o.base_handle_triangles == 0 || o.name == "drawer");
        for p in &o.parts {
            check_closed(&p.mesh, &format!("{} {}", o.name, p.name)).unwrap();
            assert!(p.handle_triangles >= 36, "{} {}: handle = 3 cuboids", o.name, p.name);
            check_closed(&p.handle_mesh(), &format!("{} {} handle", o.name, p.name)).unwrap();
        }
    }
}

#[test]
fn closedness_check_catches_holes_and_inward_winding() {
    let mut m = catalog::cuboid(Vec3::ZERO, Vec3::ONE);
    assert!(check_closed(&m, "cube").is_ok());
    let flipped = TriMeshExt::flipped(&m);
    assert!(check_closed(&flipped, "flipped").unwrap_err().to_string().contains("volume"));
    m.triangles.pop();
    assert!(check_closed(&m, "holed").is_err());
}

trait TriMeshExt {
    fn flipped(&self) -> crate::geometry::TriMesh;
}
impl TriMeshExt for crate::geometry::TriMesh {
    fn flipped(&self) -> crate::geometry::TriMesh {
        let mut m = self.clone();
        m.triangles.iter_mut().for_each(|t| t.swap(1, 2));
        m
    }
}

#[test]
fn catalog_sizes_are_real_and_stand_on_the_floor() {
    for o in all_objects() {
        let (lo, hi) = o.world_mesh(&ObjectState::CLOSED).bounds();
        assert!(lo.y.abs() < 1e-6, "{}: min y {}", o.name, lo.y);
        let size = hi - lo;
        let (w, h) = match o.name.as_str() {
            "drawer" => (0.8, 0.9),
            "microwave" => (0.7, 1.2),
            "refrigerator" => (0.7, 1.8),
            "washing_machine" => (0.6, 0.85),
            "closet" => (1.0, 2.0),
            n => panic!("{n}"),
        };
        assert!((size.x - w).abs() < 0.01 && (size.y - h).abs() < 0.01, "{}: size {size}", o.name);
        assert!(size.z > 0.3 && size.z < 1.0, "{}: depth {}", o.name, size.z);
        // The front faces +z: the handle sits in front of the base.
        let handle = o.world_handle_center(&ObjectState::CLOSED).unwrap();
        assert!(handle.z > o.base.bounds().1.z - 0.05, "{}: handle {handle}", o.name);
    }
    let mw = ArticulatedObject::catalog(ObjectCategory::Microwave);
    let door = mw.primary().mesh.bounds();
    let centre = (door.0 + door.1) * 0.5;
    assert!((1.0..=1.2).contains(&centre.y), "microwave door centre at {centre}");
    let closet = ArticulatedObject::catalog(ObjectCategory::Closet);
    assert_eq!(closet.parts.len(), 2);
    assert_eq!(closet.primary().name, "part_1");
    assert_eq!(closet.parts[1].name, "part_2");
}

#[test]
fn doors_swing_outward_and_the_drawer_slides_out_along_z() {
    for o in all_objects() {
        for (i, p) in o.parts.iter().enumerate() {
            let (lo, hi) = p.joint.limits;
            assert_eq!(lo, 0.0);
            assert!(o.part_transform_at(i, 0.0).abs_diff_eq(glam::Affine3A::IDENTITY, 1e-6));
            let h0 = p.handle_center().unwrap();
            let h1 = o.part_transform_at(i, hi).transform_point3(h0);
            let front = p.joint.pivot.z;
            match p.joint.kind {
                JointKind::Revolute => {
                    assert!(hi > 1.5 && hi < 2.0, "{} opens to {hi}", o.name);
                    assert!((h1.y - h0.y).abs() < 1e-5, "vertical hinge keeps the handle height");
                    assert!(
                        h1.z > h0.z + 0.1,
                        "{} {}: handle {h0} -> {h1} must swing out +z",
                        o.name,
                        p.name
                    );
                    // Halfway open, the whole door is in front of the body's front face.
                    let half = o.part_transform_at(i, hi * 0.5);
                    let zmin = p
                        .mesh
                        .positions
                        .iter()
                        .map(|&v| half.transform_point3(v).z)
                        .fold(f32::INFINITY, f32::min);
                    assert!(
                        zmin >= front - 1e-4,
                        "{} {}: door dips to z {zmin} behind front {front}",
                        o.name,
                        p.name
                    );
                }
                JointKind::Prismatic => {
                    assert!((hi - 0.45).abs() < 1e-6);
                    assert!((h1 - h0 - Vec3::new(0.0, 0.0, hi)).length() < 1e-5, "{h0} -> {h1}");
                }
            }
        }
    }
    // Left hinge of the closet opens part_1 leftward-out, right door rightward-out.
    let c = ArticulatedObject::catalog(ObjectCategory::Closet);
    let l = c.part_transform_at(0, 1.5).transform_point3(c.parts[0].handle_center().unwrap());
    let r = c.part_transform_at(1, 1.5).transform_point3(c.parts[1].handle_center().unwrap());
    assert!(l.x < -0.3 && r.x > 0.3, "{l} {r}");
}

#[test]
fn object_state_validation_and_clamping() {
    let door = ArticulatedObject::catalog(ObjectCategory::Refrigerator);
    let drawer = ArticulatedObject::catalog(ObjectCategory::Drawer);
    assert!(door.validate_state(&ObjectState { hinge_angle: 1.0, translation: 0.0 }).is_ok());
    let nan = ObjectState { hinge_angle: f32::NAN, translation: 0.0 };
    assert!(door.validate_state(&nan).unwrap_err().to_string().contains("not finite"));
    let too_far = ObjectState { hinge_angle: 3.0, translation: 0.0 };
    assert!(door.validate_state(&too_far).unwrap_err().to_string().contains("outside its limits"));
    let negative = ObjectState::from_joint_value(JointKind::Prismatic, -0.1);
    assert!(drawer.validate_state(&negative).unwrap_err().to_string().contains("outside"));
    let wrong = ObjectState { hinge_angle: 0.5, translation: 0.0 };
    assert!(drawer.validate_state(&wrong).unwrap_err().to_string().contains("must be 0"));
    let c = door.clamp_state(&too_far);
    assert_eq!(c.hinge_angle, door.primary().joint.limits.1);
    assert_eq!(door.clamp_state(&nan), ObjectState::CLOSED);
    let c = drawer.clamp_state(&ObjectState { hinge_angle: 0.3, translation: 2.0 });
    assert_eq!(c, ObjectState { hinge_angle: 0.0, translation: 0.45 });
    // The state drives the primary part only.
    let closet = ArticulatedObject::catalog(ObjectCategory::Closet);
    let s = ObjectState::from_joint_value(JointKind::Revolute, 1.0);
    assert_eq!(closet.joint_value(0, &s), 1.0);
    assert_eq!(closet.joint_value(1, &s), 0.0);
}

#[test]
fn placement_maps_base_to_world() {
    let mut o = ArticulatedObject::catalog(ObjectCategory::Drawer);
    o.placement = Placement { position_xz: [2.0, -1.0], yaw_rad: PI / 2.0, scale: 2.0 };
    let m = o.world_from_base();
    // Front (+z) turns to +x under a quarter turn about +y.
    assert!(m.transform_point3(Vec3::Z).abs_diff_eq(Vec3::new(4.0, 0.0, -1.0), 1e-5));
    let s = ObjectState::from_joint_value(JointKind::Prismatic, 0.2);
    let wm = o.world_part_mesh(0, &s);
    let expect = o.world_from_base().transform_point3(o.parts[0].mesh.positions[0] + Vec3::Z * 0.2);
    assert!(wm.positions[0].abs_diff_eq(expect, 1e-5));
    o.placement.scale = 0.0;
    assert!(o.validate().is_err());
}

#[test]
fn catalog_params_are_validated_and_scale_is_baked() {
    let c = ObjectCategory::Refrigerator;
    let mut p = CatalogParams::default_for(c);
    p.handle_height = 5.0;
    assert!(ArticulatedObject::from_catalog(c, &p)
        .unwrap_err()
        .to_string()
        .contains("handle_height"));
    let mut p = CatalogParams::default_for(c);
    p.width = f32::NAN;
    assert!(ArticulatedObject::from_catalog(c, &p).is_err());
    let mut p = CatalogParams::default_for(ObjectCategory::Drawer);
    p.max_opening = 2.0;
    assert!(ArticulatedObject::from_catalog(ObjectCategory::Drawer, &p).is_err());
    p.max_opening = 0.3;
    p.scale = 2.0;
    let big = ArticulatedObject::from_catalog(ObjectCategory::Drawer, &p).unwrap();
    assert!((big.primary().joint.limits.1 - 0.6).abs() < 1e-6);
    assert!((big.base.bounds().1.y - 1.8).abs() < 1e-5);
    for c in ObjectCategory::all() {
        let mut p = CatalogParams::default_for(c);
        p.width *= 1.3;
        p.height *= 1.1;
        p.depth *= 0.9;
        if c == ObjectCategory::Drawer {
            p.max_opening = p.depth - 0.05;
        }
        let o = ArticulatedObject::from_catalog(c, &p).unwrap();
        check_closed(&o.base, c.name()).unwrap();
        for part in &o.parts {
            check_closed(&part.mesh, c.name()).unwrap();
        }
    }
}

#[test]
fn glb_round_trip_of_every_catalog_object() {
    for o in all_objects() {
        let bytes = o.to_glb().unwrap();
        let back = ArticulatedObject::from_glb(&bytes, &format!("{}.glb", o.name)).unwrap();
        assert_eq!(back, o, "{}", o.name);
    }
    let mut o = ArticulatedObject::catalog(ObjectCategory::Closet);
    o.placement = Placement { position_xz: [1.5, 0.5], yaw_rad: -0.7, scale: 1.2 };
    let back = ArticulatedObject::from_glb(&o.to_glb().unwrap(), "placed.glb").unwrap();
    assert_eq!(back.parts, o.parts);
    assert_eq!(back.base, o.base);
    let (a, b) = (back.placement, o.placement);
    assert!((a.yaw_rad - b.yaw_rad).abs() < 1e-5 && (a.scale - b.scale).abs() < 1e-5);
    assert!(
        (a.position_xz[0] - b.position_xz[0]).abs() < 1e-5
            && (a.position_xz[1] - b.position_xz[1]).abs() < 1e-5
    );
}

#[test]
fn glb_has_named_nodes_materials_and_extras() {
    let o = ArticulatedObject::catalog(ObjectCategory::Closet);
    let doc = crate::gltf::GlbDocument::from_slice(&o.to_glb().unwrap(), "closet.glb").unwrap();
    let root = doc.node_by_name("closet").unwrap();
    let names: Vec<_> = root.children().map(|n| n.name().unwrap().to_string()).collect();
    assert_eq!(names, ["base", "part_1", "part_2"]);
    let extras = doc.node_extras(&root).unwrap().unwrap();
    assert_eq!(
        extras,
        json!({"giraf_object": {"category": "closet", "primary_part": "part_1", "version": 1}})
    );
    let p1 = doc.node_extras(&doc.node_by_name("part_1").unwrap()).unwrap().unwrap();
    assert_eq!(p1["giraf_joint"]["type"], "revolute");
    assert_eq!(p1["giraf_joint"]["axis"], json!([-0.0, -1.0, -0.0]));
    let mats: Vec<_> = doc.document().materials().map(|m| m.name().unwrap().to_string()).collect();
    assert_eq!(mats, ["base", "part", "handle"]);
}

/// Edits the closet's GLB JSON and expects `from_glb` to fail naming `needle`.
fn expect_object_err(edit: impl FnOnce(&mut serde_json::Value), needle: &str) {
    let good = ArticulatedObject::catalog(ObjectCategory::Microwave).to_glb().unwrap();
    let bad = with_json(&good, edit);
    let e = ArticulatedObject::from_glb(&bad, "user.glb").unwrap_err().to_string();
    assert!(e.contains("user.glb"), "{e}");
    assert!(e.contains(needle), "expected {needle:?} in: {e}");
}

fn node_index(j: &serde_json::Value, name: &str) -> usize {
    j["nodes"].as_array().unwrap().iter().position(|n| n["name"] == name).unwrap()
}

#[test]
fn malformed_object_glbs_give_clear_errors() {
    expect_object_err(
        |j| {
            let i = node_index(j, "base");
            j["nodes"][i]["name"] = json!("body")
        },
        "no node named \"base\"",
    );
    expect_object_err(
        |j| {
            let i = node_index(j, "part");
            j["nodes"][i]["name"] = json!("door")
        },
        "no movable part",
    );
    let joint = |j: &mut serde_json::Value| {
        let i = node_index(j, "part");
        j["nodes"][i]["extras"]["giraf_joint"].take()
    };
    let set_joint = |j: &mut serde_json::Value, key: &str, v: serde_json::Value| {
        let i = node_index(j, "part");
        j["nodes"][i]["extras"]["giraf_joint"][key] = v;
    };
    expect_object_err(
        |j| set_joint(j, "type", json!("spherical")),
        "unknown joint type \"spherical\"",
    );
    expect_object_err(|j| set_joint(j, "axis", json!([0, 0, 0])), "zero or not finite");
    expect_object_err(|j| set_joint(j, "axis", json!([null, 1, 0])), "must hold numbers");
    expect_object_err(|j| set_joint(j, "axis", json!([1e39, 0, 0])), "zero or not finite");
    expect_object_err(|j| set_joint(j, "limits", json!([1.0, 0.0])), "lo <= hi");
    expect_object_err(|j| set_joint(j, "limits", json!([0.0])), "array of 2 numbers");
    expect_object_err(
        |j| {
            joint(j);
        },
        "no extras.giraf_joint",
    );
    expect_object_err(
        |j| {
            let i = node_index(j, "part");
            j["nodes"][i].as_object_mut().unwrap().remove("mesh");
        },
        "no triangles",
    );
    expect_object_err(
        |j| {
            let n = j["accessors"].as_array().unwrap().len();
            for a in 0..n {
                if j["accessors"][a]["type"] == "SCALAR" {
                    j["accessors"][a]["count"] = json!(0);
                }
            }
        },
        "user.glb",
    );
    expect_object_err(|j| j["meshes"][0]["primitives"][0]["mode"] = json!(0), "TRIANGLES");
    expect_object_err(
        |j| {
            let i = node_index(j, "microwave");
            j["nodes"][i]["extras"]["giraf_object"]["primary_part"] = json!("lid")
        },
        "primary_part",
    );
    expect_object_err(
        |j| {
            let i = node_index(j, "microwave");
            j["nodes"][i]["translation"] = json!([0, 1, 0])
        },
        "floor translation",
    );
    let good = ArticulatedObject::catalog(ObjectCategory::Microwave).to_glb().unwrap();
    for cut in [0, 10, 30, good.len() / 3, good.len() - 1] {
        assert!(ArticulatedObject::from_glb(&good[..cut], "user.glb").is_err());
    }
    assert!(
        ArticulatedObject::from_glb(b"{\"asset\": {\"version\": \"2.0\"}}", "user.glb").is_err()
    );
}

#[test]
fn user_objects_without_object_extras_still_load() {
    let good = ArticulatedObject::catalog(ObjectCategory::Drawer).to_glb().unwrap();
    let bare = with_json(&good, |j| {
        let i = node_index(j, "drawer");
        j["nodes"][i].as_object_mut().unwrap().remove("extras");
    });
    let o = ArticulatedObject::from_glb(&bare, "mine/cabinet.glb").unwrap();
    assert_eq!(o.category, "custom");
    assert_eq!(o.name, "drawer");
    assert_eq!(o.primary().joint.kind, JointKind::Prismatic);
}

#[test]
fn write_catalog_writes_five_glb_files() {
    let dir = std::env::temp_dir().join(format!("giraf_objects_{}", std::process::id()));
    let paths = write_catalog(&dir).unwrap();
    assert_eq!(paths.len(), 5);
    for p in &paths {
        let bytes = crate::error::read_file(p).unwrap();
        ArticulatedObject::from_glb(&bytes, &p.display().to_string()).unwrap();
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Writes the committed assets: `cargo test --lib write_assets_objects -- --ignored`.
#[test]
#[ignore]
fn write_assets_objects() {
    let dir = std::path::Path::new(crate::REPO_ROOT).join("assets/objects");
    for p in write_catalog(&dir).unwrap() {
        println!("wrote {}", p.display());
    }
}

#[test]
fn oversized_object_files_and_meshes_are_refused_by_name() {
    let huge = vec![0u8; MAX_OBJECT_GLB_BYTES + 1];
    let e = ArticulatedObject::from_glb(&huge, "huge.glb").unwrap_err().to_string();
    assert!(e.contains("huge.glb") && e.contains("at most 64 MiB"), "{e}");

    // The drawer's base repeated past the triangle limit (same vertices, so the file stays small).
    let mut o = ArticulatedObject::catalog(ObjectCategory::Drawer);
    let (body, handles) =
        o.base.triangles.split_at(o.base.triangles.len() - o.base_handle_triangles);
    let (body, handles) = (body.to_vec(), handles.to_vec());
    let copies = MAX_OBJECT_TRIANGLES / body.len() + 1;
    o.base.triangles = body.iter().cycle().take(body.len() * copies).copied().collect();
    o.base.triangles.extend(handles);
    let bytes = o.to_glb().unwrap();
    let e = ArticulatedObject::from_glb(&bytes, "dense.glb").unwrap_err().to_string();
    assert!(e.contains("dense.glb") && e.contains("at most 1000000"), "{e}");
}
