//! Round trips through [`GlbBuilder`] and [`GlbDocument`], and malformed inputs.
use glam::{Mat4, Quat, Vec3};
use serde_json::json;

use super::*;

fn cube() -> (Vec<Vec3>, Vec<u32>) {
    let p: Vec<Vec3> = (0..8)
        .map(|i| Vec3::new((i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32))
        .collect();
    let idx = vec![
        0, 2, 1, 1, 2, 3, 4, 5, 6, 5, 7, 6, 0, 1, 4, 1, 5, 4, 2, 6, 3, 3, 6, 7, 0, 4, 2, 2, 4, 6,
        1, 3, 5, 3, 7, 5,
    ];
    (p, idx)
}

fn sample_glb() -> Vec<u8> {
    let (pos, idx) = cube();
    let normals: Vec<Vec3> = pos.iter().map(|p| (*p - Vec3::splat(0.5)).normalize()).collect();
    let joints = vec![[0u16, 1, 0, 0]; pos.len()];
    let weights = vec![[0.5f32, 0.5, 0.0, 0.0]; pos.len()];
    let mut b = GlbBuilder::new();
    let mat = b.add_material(&Material::new("grey", [0.5, 0.5, 0.5, 1.0]));
    let mesh = b.add_mesh(
        "cube",
        &[Primitive::new(&pos, &idx).normals(&normals).skinning(&joints, &weights).material(mat)],
    );
    let j1 = b.add_node(Node::named("child").translation(Vec3::new(0.0, 1.0, 0.0)));
    let j0 = b.add_node(
        Node::named("root")
            .translation(Vec3::new(1.0, 0.0, 0.0))
            .rotation(Quat::from_rotation_y(std::f32::consts::FRAC_PI_2))
            .children(vec![j1]),
    );
    let skin = b.add_skin(
        "skin",
        &[j0, j1],
        &[Mat4::IDENTITY, Mat4::from_translation(-Vec3::Y)],
        Some(j0),
    );
    let m = b.add_node(Node::named("mesh").mesh(mesh).skin(skin).extras(json!({"k": [1, 2]})));
    let times = [0.0, 0.5, 1.0];
    let tr = [Vec3::ZERO, Vec3::X, Vec3::Y];
    let rot = [Quat::IDENTITY, Quat::from_rotation_x(0.3), Quat::from_rotation_x(0.6)];
    b.add_animation(
        "motion",
        &[
            Channel { node: j0, times_secs: &times, values: ChannelValues::Translation(&tr) },
            Channel { node: j1, times_secs: &times, values: ChannelValues::Rotation(&rot) },
        ],
    );
    b.add_scene("scene", &[j0, m]);
    b.finish().unwrap()
}

#[test]
fn glb_round_trip_mesh_nodes_skin_animation() {
    let bytes = sample_glb();
    assert_eq!(&bytes[0..4], b"glTF");
    assert_eq!(bytes.len() % 4, 0);
    assert_eq!(u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize, bytes.len());
    let doc = GlbDocument::from_slice(&bytes, "sample").unwrap();
    let d = doc.document();
    // Accessors: POSITION min/max, targets.
    let mesh = d.meshes().next().unwrap();
    let prim = mesh.primitives().next().unwrap();
    let pos = prim.get(&::gltf::Semantic::Positions).unwrap();
    assert_eq!(pos.min().unwrap(), json!([0.0, 0.0, 0.0]));
    assert_eq!(pos.max().unwrap(), json!([1.0, 1.0, 1.0]));
    assert_eq!(pos.view().unwrap().target(), Some(::gltf::buffer::Target::ArrayBuffer));
    assert_eq!(
        prim.indices().unwrap().view().unwrap().target(),
        Some(::gltf::buffer::Target::ElementArrayBuffer)
    );
    assert!(prim.get(&::gltf::Semantic::Joints(0)).is_some());
    assert!(prim.get(&::gltf::Semantic::Weights(0)).is_some());
    let skin = d.skins().next().unwrap();
    assert!(skin.inverse_bind_matrices().unwrap().view().unwrap().target().is_none());
    assert_eq!(skin.skeleton().unwrap().name(), Some("root"));
    let ibm = doc.read_mat4(&skin.inverse_bind_matrices().unwrap()).unwrap();
    assert_eq!(ibm[1], Mat4::from_translation(-Vec3::Y));
    for v in d.views() {
        assert_eq!(v.offset() % 4, 0);
    }
    let (tm, counts) = doc.mesh_trimesh(&mesh, "cube").unwrap();
    let (p, idx) = cube();
    assert_eq!(tm.positions, p);
    assert_eq!(tm.triangles.iter().flatten().copied().collect::<Vec<_>>(), idx);
    assert_eq!(counts, vec![12]);
    assert_eq!(prim.material().name(), Some("grey"));
    // Nodes and extras.
    let m = doc.node_by_name("mesh").unwrap();
    assert_eq!(doc.node_extras(&m).unwrap(), Some(json!({"k": [1, 2]})));
    let world = doc.world_transforms().unwrap();
    let child = doc.node_by_name("child").unwrap().index();
    let p = world[child].transform_point3(Vec3::ZERO);
    assert!((p - Vec3::new(1.0, 1.0, 0.0)).length() < 1e-6, "{p}");
    // Animation.
    let anim = d.animations().next().unwrap();
    let channels: Vec<_> = anim.channels().collect();
    assert_eq!(channels.len(), 2);
    assert_eq!(
        channels[0].sampler().input().index(),
        channels[1].sampler().input().index(),
        "shared times"
    );
    assert!(channels[0].sampler().input().view().unwrap().target().is_none());
    assert_eq!(doc.read_scalars(&channels[0].sampler().input()).unwrap(), vec![0.0, 0.5, 1.0]);
    assert_eq!(channels[1].target().property(), ::gltf::animation::Property::Rotation);
    let q = doc.read_quats(&channels[1].sampler().output()).unwrap();
    assert!(q[2].abs_diff_eq(Quat::from_rotation_x(0.6), 1e-6));
    let json = d.as_json();
    assert_eq!(json.asset.generator.as_deref(), Some("giraf"));
}

#[test]
fn builder_reports_bad_data_instead_of_writing() {
    let (pos, _) = cube();
    let mut b = GlbBuilder::new();
    b.add_mesh("bad", &[Primitive::new(&pos, &[0, 1, 8])]);
    assert!(b.finish().unwrap_err().to_string().contains("past the 8 vertices"));
    let mut b = GlbBuilder::new();
    b.add_mesh("nan", &[Primitive::new(&[Vec3::NAN, Vec3::X, Vec3::Y], &[0, 1, 2])]);
    assert!(b.finish().is_err());
    let mut b = GlbBuilder::new();
    let n = b.add_node(Node::named("a").children(vec![5]));
    b.add_scene("s", &[n]);
    assert!(b.finish().unwrap_err().to_string().contains("child"));
    let mut b = GlbBuilder::new();
    let n = b.add_node(Node::named("a"));
    b.add_animation(
        "a",
        &[Channel {
            node: n,
            times_secs: &[0.0, 0.0],
            values: ChannelValues::Translation(&[Vec3::ZERO, Vec3::X]),
        }],
    );
    assert!(b.finish().unwrap_err().to_string().contains("increasing"));
}

fn expect_err(bytes: &[u8], needle: &str) {
    let e = GlbDocument::from_slice(bytes, "bad.glb")
        .and_then(|d| {
            let mesh = d.document().meshes().next().ok_or_else(|| d.error("no mesh"))?;
            d.mesh_trimesh(&mesh, "mesh").map(|_| ())
        })
        .unwrap_err()
        .to_string();
    assert!(e.contains("bad.glb"), "{e}");
    assert!(e.to_lowercase().contains(&needle.to_lowercase()), "expected {needle:?} in {e}");
}

/// Rebuilds a GLB with edited JSON and the same BIN chunk.
pub(crate) fn with_json(bytes: &[u8], edit: impl FnOnce(&mut serde_json::Value)) -> Vec<u8> {
    let json_len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    let mut json: serde_json::Value = serde_json::from_slice(&bytes[20..20 + json_len]).unwrap();
    edit(&mut json);
    let mut j = serde_json::to_vec(&json).unwrap();
    while !j.len().is_multiple_of(4) {
        j.push(b' ');
    }
    let bin = &bytes[20 + json_len..];
    let mut out = b"glTF".to_vec();
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&((20 + j.len() + bin.len()) as u32).to_le_bytes());
    out.extend_from_slice(&(j.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&j);
    out.extend_from_slice(bin);
    out
}

#[test]
fn malformed_glb_gives_errors_not_panics() {
    let good = sample_glb();
    expect_err(&[], "too short");
    expect_err(b"not a glb file at all, really", "magic");
    expect_err(&good[..good.len() / 2], "truncated");
    let mut tiny_len = good.clone();
    tiny_len[8..12].copy_from_slice(&4u32.to_le_bytes());
    expect_err(&tiny_len, "header says");
    let mut bad_json = good.clone();
    bad_json[20] = b'#';
    expect_err(&bad_json, "bad.glb");
    expect_err(&with_json(&good, |j| j["accessors"][0]["count"] = json!(100000)), "run past");
    expect_err(
        &with_json(&good, |j| j["bufferViews"][0]["byteOffset"] = json!(1u64 << 40)),
        "past",
    );
    expect_err(
        &with_json(&good, |j| j["meshes"][0]["primitives"][0]["indices"] = json!(999)),
        "bad.glb",
    );
    expect_err(
        &with_json(&good, |j| {
            j["meshes"][0]["primitives"][0]["attributes"]
                .as_object_mut()
                .unwrap()
                .remove("POSITION");
        }),
        "POSITION",
    );
    expect_err(
        &with_json(&good, |j| j["meshes"][0]["primitives"][0]["mode"] = json!(1)),
        "TRIANGLES",
    );
    expect_err(&with_json(&good, |j| j["buffers"][0]["uri"] = json!("external.bin")), "URI");
    // A primitive whose index accessor is empty: no triangles.
    expect_err(
        &with_json(&good, |j| {
            let idx = j["meshes"][0]["primitives"][0]["indices"].as_u64().unwrap() as usize;
            j["accessors"][idx]["count"] = json!(0);
        }),
        "bad.glb",
    );
    // A node cycle.
    let cyc = with_json(&good, |j| j["nodes"][0]["children"] = json!([1]));
    let r = GlbDocument::from_slice(&cyc, "bad.glb").and_then(|d| d.world_transforms().map(|_| ()));
    assert!(r.is_err());
}

/// Found by the fuzzer: a primitive whose POSITION names an accessor the file does not have
/// made gltf-json's validation index out of bounds (a panic, which aborts the page).
#[test]
fn attribute_naming_a_missing_accessor_is_a_clear_error() {
    let bytes = include_bytes!(
        "../../../../fuzz/regressions/object_glb/position-accessor-out-of-range.glb"
    );
    let e = super::reader::read_glb(bytes, "upload.glb").expect_err("refused").to_string();
    assert!(e.contains("upload.glb") && e.contains("accessor"), "{e}");
}
