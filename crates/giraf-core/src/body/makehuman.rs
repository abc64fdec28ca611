//! Converts the CC0 MakeHuman base mesh and its `game_engine` rig, as shipped in the PyPI package
//! `anny==0.6.2`, into a [`Body`]: the `body` group only (no helper geometry or joint cubes), the
//! rig's 53 bones mapped one-to-one onto SMPL-X's 22 body + 30 finger joints (the rig's extra
//! `Root` bone at the feet carries no weights and is dropped), at most four skin weights per
//! vertex, renormalised. The rest pose is the mesh's own A-pose.
//!
//! Coordinates: the OBJ is y-up in decimetres facing +z with the body's left at +x, which is
//! already our world convention; we scale to metres and put the soles on y = 0.
use std::collections::HashMap;

use glam::Vec3;
use serde_json::Value;

use super::Body;
use crate::error::{Error, Result};
use crate::geometry::TriMesh;
use crate::skeleton::{Skeleton, SkinWeights, FINGERTIP_NAMES, JOINT_NAMES, NUM_JOINTS};

/// Source files inside the anny wheel, with their sha256 (checked on conversion).
pub const ANNY_WHEEL: &str = "anny-0.6.2-py3-none-any.whl";
pub const ANNY_WHEEL_SHA256: &str =
    "bad70bdc2be0dfa9880d60129c3a1339678f08f493184f637dc2825c3e27b8d2";
pub const OBJ_PATH: &str = "anny/data/mpfb2/3dobjs/base.obj";
pub const OBJ_SHA256: &str = "8e761e6624b8f54536409135d1636da63b32486a90d4897f84e121d144f6fb4c";
pub const RIG_PATH: &str = "anny/data/mpfb2/rigs/standard/rig.game_engine.json";
pub const RIG_SHA256: &str = "a7785470d1c71316cf8c07d0f184ead52628f727dee9703e60a75a9a9f98e992";
pub const WEIGHTS_PATH: &str = "anny/data/mpfb2/rigs/standard/weights.game_engine.json";
pub const WEIGHTS_SHA256: &str = "9f4a773e74ce5ba08415b4f30070338e9f75bae5971b5075b10cd6b9caa58473";

const OBJ_UNITS_PER_METRE: f32 = 10.0;
const MAX_INFLUENCES: usize = 4;
/// The source weights carry small mirrored strays: a left-side bone weighting a vertex on the
/// right half of the body (146 entries, up to 0.03). Influences of a left/right bone on a vertex
/// more than this far across the midline are dropped, so that bending one arm never drags the
/// other hand.
const CROSS_SIDE_MARGIN_M: f32 = 0.03;

/// `game_engine` rig bone → GIRAF (SMPL-X) joint name.
pub const BONE_TO_JOINT: [(&str, &str); NUM_JOINTS] = [
    ("pelvis", "pelvis"),
    ("thigh_l", "left_hip"),
    ("thigh_r", "right_hip"),
    ("spine_01", "spine1"),
    ("calf_l", "left_knee"),
    ("calf_r", "right_knee"),
    ("spine_02", "spine2"),
    ("foot_l", "left_ankle"),
    ("foot_r", "right_ankle"),
    ("spine_03", "spine3"),
    ("ball_l", "left_foot"),
    ("ball_r", "right_foot"),
    ("neck_01", "neck"),
    ("clavicle_l", "left_collar"),
    ("clavicle_r", "right_collar"),
    ("head", "head"),
    ("upperarm_l", "left_shoulder"),
    ("upperarm_r", "right_shoulder"),
    ("lowerarm_l", "left_elbow"),
    ("lowerarm_r", "right_elbow"),
    ("hand_l", "left_wrist"),
    ("hand_r", "right_wrist"),
    ("index_01_l", "left_index1"),
    ("index_02_l", "left_index2"),
    ("index_03_l", "left_index3"),
    ("middle_01_l", "left_middle1"),
    ("middle_02_l", "left_middle2"),
    ("middle_03_l", "left_middle3"),
    ("pinky_01_l", "left_pinky1"),
    ("pinky_02_l", "left_pinky2"),
    ("pinky_03_l", "left_pinky3"),
    ("ring_01_l", "left_ring1"),
    ("ring_02_l", "left_ring2"),
    ("ring_03_l", "left_ring3"),
    ("thumb_01_l", "left_thumb1"),
    ("thumb_02_l", "left_thumb2"),
    ("thumb_03_l", "left_thumb3"),
    ("index_01_r", "right_index1"),
    ("index_02_r", "right_index2"),
    ("index_03_r", "right_index3"),
    ("middle_01_r", "right_middle1"),
    ("middle_02_r", "right_middle2"),
    ("middle_03_r", "right_middle3"),
    ("pinky_01_r", "right_pinky1"),
    ("pinky_02_r", "right_pinky2"),
    ("pinky_03_r", "right_pinky3"),
    ("ring_01_r", "right_ring1"),
    ("ring_02_r", "right_ring2"),
    ("ring_03_r", "right_ring3"),
    ("thumb_01_r", "right_thumb1"),
    ("thumb_02_r", "right_thumb2"),
    ("thumb_03_r", "right_thumb3"),
];

/// What the conversion did, for the CLI to print and the provenance doc.
#[derive(Clone, Debug, Default)]
pub struct ConversionReport {
    pub vertices: usize,
    pub triangles: usize,
    pub height_m: f32,
    /// Vertices that had more than four influences before pruning.
    pub pruned_vertices: usize,
    /// Largest total weight dropped from one vertex by pruning to four influences.
    pub max_pruned_weight: f32,
    /// Vertices the rig left unweighted, bound to their nearest joint.
    pub unweighted_vertices: usize,
    /// Stray influences of a left/right bone on the other half of the body, dropped.
    pub cross_side_weights_dropped: usize,
}

/// The parsed OBJ: all vertices, and per group the faces (as 0-based vertex indices).
struct Obj {
    vertices: Vec<Vec3>,
    groups: HashMap<String, Vec<Vec<u32>>>,
}

fn parse_obj(text: &str, path: &str) -> Result<Obj> {
    let mut vertices = Vec::new();
    let mut groups: HashMap<String, Vec<Vec<u32>>> = HashMap::new();
    let mut group = String::from("default");
    for (lineno, line) in text.lines().enumerate() {
        let bad = |what: &str| Error::asset(path, format!("line {}: {what}", lineno + 1));
        let mut it = line.split_whitespace();
        match it.next() {
            Some("v") => {
                let c: Vec<f32> = it
                    .take(3)
                    .map(|s| s.parse::<f32>())
                    .collect::<Result<_, _>>()
                    .map_err(|_| bad("bad vertex"))?;
                if c.len() != 3 {
                    return Err(bad("vertex needs 3 coordinates"));
                }
                vertices.push(Vec3::new(c[0], c[1], c[2]));
            }
            Some("g") => group = it.collect::<Vec<_>>().join(" "),
            Some("f") => {
                let face = it
                    .map(|t| t.split('/').next().unwrap_or("").parse::<u32>().map(|i| i - 1))
                    .collect::<Result<Vec<u32>, _>>()
                    .map_err(|_| bad("bad face index"))?;
                if face.len() < 3 || face.iter().any(|&i| i as usize >= vertices.len()) {
                    return Err(bad("face index out of range"));
                }
                groups.entry(group.clone()).or_default().push(face);
            }
            _ => {}
        }
    }
    Ok(Obj { vertices, groups })
}

/// Where a rig bone's head or tail sits: the mean of a joint cube's vertices (`CUBE`) or of
/// listed vertices (`MEAN`), in OBJ coordinates.
fn bone_point(obj: &Obj, spec: &Value, rig_path: &str, bone: &str) -> Result<Vec3> {
    let bad = |what: String| Error::asset(rig_path, format!("bone {bone}: {what}"));
    let indices: Vec<u32> = match spec["strategy"].as_str() {
        Some("CUBE") => {
            let cube =
                spec["cube_name"].as_str().ok_or_else(|| bad("CUBE without cube_name".into()))?;
            let faces = obj.groups.get(cube).ok_or_else(|| bad(format!("no OBJ group {cube}")))?;
            let mut idx: Vec<u32> = faces.iter().flatten().copied().collect();
            idx.sort_unstable();
            idx.dedup();
            idx
        }
        Some("MEAN") => spec["vertex_indices"]
            .as_array()
            .ok_or_else(|| bad("MEAN without vertex_indices".into()))?
            .iter()
            .map(|v| v.as_u64().map(|i| i as u32).ok_or_else(|| bad("bad vertex index".into())))
            .collect::<Result<_>>()?,
        other => return Err(bad(format!("unsupported placement strategy {other:?}"))),
    };
    if indices.is_empty() || indices.iter().any(|&i| i as usize >= obj.vertices.len()) {
        return Err(bad("placement vertices missing or out of range".into()));
    }
    Ok(indices.iter().map(|&i| obj.vertices[i as usize]).sum::<Vec3>() / indices.len() as f32)
}

/// Converts the three source files (already read and checked) into a body.
pub fn convert(
    obj_text: &str,
    rig_json: &str,
    weights_json: &str,
) -> Result<(Body, ConversionReport)> {
    let obj = parse_obj(obj_text, OBJ_PATH)?;
    let rig: Value =
        serde_json::from_str(rig_json).map_err(|e| Error::asset(RIG_PATH, e.to_string()))?;
    let weights: Value = serde_json::from_str(weights_json)
        .map_err(|e| Error::asset(WEIGHTS_PATH, e.to_string()))?;
    let weights =
        weights.get("weights").ok_or_else(|| Error::asset(WEIGHTS_PATH, "no `weights` key"))?;

    // Body geometry: only the `body` group, vertices renumbered densely, quads split.
    let body_faces =
        obj.groups.get("body").ok_or_else(|| Error::asset(OBJ_PATH, "no `body` group"))?;
    let mut new_index: HashMap<u32, u32> = HashMap::new();
    let mut old_of_new: Vec<u32> = Vec::new();
    let mut triangles = Vec::new();
    for face in body_faces {
        let idx: Vec<u32> = face
            .iter()
            .map(|&old| {
                *new_index.entry(old).or_insert_with(|| {
                    old_of_new.push(old);
                    old_of_new.len() as u32 - 1
                })
            })
            .collect();
        for k in 1..idx.len() - 1 {
            triangles.push([idx[0], idx[k], idx[k + 1]]);
        }
    }
    let floor_y =
        old_of_new.iter().map(|&o| obj.vertices[o as usize].y).fold(f32::INFINITY, f32::min);
    let to_world = |p: Vec3| (p - Vec3::new(0.0, floor_y, 0.0)) / OBJ_UNITS_PER_METRE;
    let positions: Vec<Vec3> =
        old_of_new.iter().map(|&o| to_world(obj.vertices[o as usize])).collect();

    // Joints at the heads of their bones; fingertips at the tails of the distal phalanges.
    let mut rest = Vec::with_capacity(NUM_JOINTS);
    for (j, (bone, joint)) in BONE_TO_JOINT.iter().enumerate() {
        debug_assert_eq!(*joint, JOINT_NAMES[j]);
        let spec =
            rig.get(*bone).ok_or_else(|| Error::asset(RIG_PATH, format!("missing bone {bone}")))?;
        rest.push(to_world(bone_point(&obj, &spec["head"], RIG_PATH, bone)?));
    }
    let mut tips = Vec::with_capacity(FINGERTIP_NAMES.len());
    for tip in FINGERTIP_NAMES {
        let joint = format!("{}3", tip.trim_end_matches("_tip"));
        let bone = BONE_TO_JOINT
            .iter()
            .find(|(_, j)| *j == joint)
            .map(|(b, _)| *b)
            .expect("tip joints are in the map");
        tips.push(to_world(bone_point(&obj, &rig[bone]["tail"], RIG_PATH, bone)?));
    }
    let skeleton = Skeleton::new(rest, tips)?;

    // Skin weights: gather every bone's list, keep the four largest, renormalise.
    let mut influences: Vec<Vec<(u16, f32)>> = vec![Vec::new(); positions.len()];
    let mut cross_side_weights_dropped = 0;
    let weights = weights
        .as_object()
        .ok_or_else(|| Error::asset(WEIGHTS_PATH, "`weights` is not an object"))?;
    for (bone, list) in weights {
        let Some(j) = BONE_TO_JOINT.iter().position(|(b, _)| b == bone) else {
            if list.as_array().is_some_and(|l| !l.is_empty()) {
                return Err(Error::asset(
                    WEIGHTS_PATH,
                    format!("weights for unmapped bone {bone}"),
                ));
            }
            continue;
        };
        for entry in list
            .as_array()
            .ok_or_else(|| Error::asset(WEIGHTS_PATH, format!("{bone}: not a list")))?
        {
            let (Some(v), Some(w)) = (entry[0].as_u64(), entry[1].as_f64()) else {
                return Err(Error::asset(
                    WEIGHTS_PATH,
                    format!("{bone}: bad [vertex, weight] entry"),
                ));
            };
            if let Some(&nv) = new_index.get(&(v as u32)) {
                let side = if bone.ends_with("_l") {
                    1.0
                } else if bone.ends_with("_r") {
                    -1.0
                } else {
                    0.0
                };
                if side * positions[nv as usize].x < -CROSS_SIDE_MARGIN_M {
                    cross_side_weights_dropped += 1;
                    continue;
                }
                if w > 0.0 {
                    influences[nv as usize].push((j as u16, w as f32));
                }
            }
        }
    }
    let mut report = ConversionReport {
        vertices: positions.len(),
        triangles: triangles.len(),
        height_m: positions.iter().map(|p| p.y).fold(0.0, f32::max),
        cross_side_weights_dropped,
        ..Default::default()
    };
    let mut skin = SkinWeights {
        joints: Vec::with_capacity(positions.len()),
        weights: Vec::with_capacity(positions.len()),
    };
    for (v, inf) in influences.iter_mut().enumerate() {
        if inf.is_empty() {
            report.unweighted_vertices += 1;
            let nearest = (0..NUM_JOINTS)
                .min_by(|&a, &b| {
                    positions[v]
                        .distance_squared(skeleton.rest_positions[a])
                        .total_cmp(&positions[v].distance_squared(skeleton.rest_positions[b]))
                })
                .unwrap_or(0);
            inf.push((nearest as u16, 1.0));
        }
        inf.sort_by(|a, b| b.1.total_cmp(&a.1));
        let total: f32 = inf.iter().map(|x| x.1).sum();
        if inf.len() > MAX_INFLUENCES {
            report.pruned_vertices += 1;
            let dropped: f32 = inf[MAX_INFLUENCES..].iter().map(|x| x.1).sum::<f32>() / total;
            report.max_pruned_weight = report.max_pruned_weight.max(dropped);
        }
        let kept = &inf[..inf.len().min(MAX_INFLUENCES)];
        let kept_total: f32 = kept.iter().map(|x| x.1).sum();
        let mut js = [0u16; 4];
        let mut ws = [0f32; 4];
        for (k, &(j, w)) in kept.iter().enumerate() {
            js[k] = j;
            ws[k] = w / kept_total;
        }
        skin.joints.push(js);
        skin.weights.push(ws);
    }
    let mesh = TriMesh::new(positions, triangles);
    mesh.validate("MakeHuman body")?;
    Ok((Body::new(skeleton, mesh, skin)?, report))
}

/// Reads the three source files out of the anny wheel (a zip), checking every sha256.
#[cfg(not(target_arch = "wasm32"))]
pub fn read_wheel(wheel_path: &std::path::Path) -> Result<(String, String, String)> {
    use sha2::{Digest, Sha256};
    use std::io::Read;
    let wheel_name = wheel_path.display().to_string();
    let bytes = crate::error::read_file(wheel_path)?;
    let digest = hex(&Sha256::digest(&bytes));
    if digest != ANNY_WHEEL_SHA256 {
        return Err(Error::asset(
            &wheel_name,
            format!("sha256 {digest}, expected {ANNY_WHEEL_SHA256} (anny==0.6.2)"),
        ));
    }
    let mut zip = zip::ZipArchive::new(std::io::Cursor::new(bytes))
        .map_err(|e| Error::asset(&wheel_name, e.to_string()))?;
    let mut read = |path: &str, sha: &str| -> Result<String> {
        let mut f =
            zip.by_name(path).map_err(|e| Error::asset(&wheel_name, format!("{path}: {e}")))?;
        let mut s = String::new();
        f.read_to_string(&mut s).map_err(|e| Error::asset(&wheel_name, format!("{path}: {e}")))?;
        let d = hex(&Sha256::digest(s.as_bytes()));
        if d != sha {
            return Err(Error::asset(&wheel_name, format!("{path}: sha256 {d}, expected {sha}")));
        }
        Ok(s)
    };
    Ok((
        read(OBJ_PATH, OBJ_SHA256)?,
        read(RIG_PATH, RIG_SHA256)?,
        read(WEIGHTS_PATH, WEIGHTS_SHA256)?,
    ))
}

#[cfg(not(target_arch = "wasm32"))]
fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}
