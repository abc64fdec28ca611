//! A motion as world positions: every joint's position per frame and the moving part's world
//! transform, in plain JSON. What metrics, plots and other people's code want first (no
//! skeleton, no rotation convention to get right), and what the export tests compare a tool's
//! reading of our .glb and .bvh against (`tests/export_tools.rs`, `web/tests/engines.test.mjs`):
//! the positions come from our own forward kinematics, the tools evaluate their own import.
//!
//! ```text
//! format           "giraf-positions-v1"
//! fps              frames per second
//! joint_names      the 52 joints, in the order of every positions row
//! positions        [frame][joint] = [x, y, z], metres, world (Y up, glTF axes)
//! object           null, or: name, part, kind ("revolute" | "prismatic"),
//!                  mesh_node   the .glb node that carries the part's mesh
//!                  state       per frame, radians or metres
//!                  world_from_part  per frame, the part mesh's world matrix, 16 numbers,
//!                              column-major (as glTF writes matrices)
//! ```
use serde::{Deserialize, Serialize};

use crate::data::MotionSequence;
use crate::error::{Error, Result};
use crate::object::{ArticulatedObject, JointKind, ObjectState};
use crate::skeleton::{forward_kinematics, Skeleton, JOINT_NAMES, NUM_JOINTS};

/// The format tag of the file.
pub const POSITIONS_FORMAT: &str = "giraf-positions-v1";
/// What an output path ends with to be written as positions by `giraf export`.
pub const POSITIONS_SUFFIX: &str = ".positions.json";

/// The moving part of the object, per frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PartTrack {
    pub name: String,
    pub part: String,
    pub kind: String,
    pub mesh_node: String,
    pub state: Vec<f32>,
    pub world_from_part: Vec<[f32; 16]>,
}

/// The whole file (see the module doc).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PositionsFile {
    pub format: String,
    pub fps: f32,
    pub joint_names: Vec<String>,
    pub positions: Vec<Vec<[f32; 3]>>,
    pub object: Option<PartTrack>,
}

/// World positions of `seq` under `skeleton`, and its object's primary part if `object` is given.
pub fn sequence_positions(
    skeleton: &Skeleton,
    object: Option<&ArticulatedObject>,
    seq: &MotionSequence,
) -> Result<PositionsFile> {
    seq.validate_with_object(object)?;
    if skeleton.rest_positions.len() != NUM_JOINTS {
        return Err(Error::invalid(format!(
            "skeleton has {} joints, expected {NUM_JOINTS}",
            skeleton.rest_positions.len()
        )));
    }
    let positions = seq
        .poses
        .iter()
        .map(|pose| {
            forward_kinematics(skeleton, pose).positions().iter().map(|p| p.to_array()).collect()
        })
        .collect();
    let object = match object {
        None => None,
        Some(o) => {
            let part = o.primary();
            let (kind, mesh_node) = match part.joint.kind {
                JointKind::Revolute => ("revolute", format!("{}_mesh", part.name)),
                JointKind::Prismatic => ("prismatic", part.name.clone()),
            };
            let world_from_part = seq
                .object_states
                .iter()
                .map(|&v| {
                    let state = ObjectState::from_joint_value(part.joint.kind, v);
                    glam::Mat4::from(o.world_from_part(o.primary_part, &state)).to_cols_array()
                })
                .collect();
            Some(PartTrack {
                name: o.name.clone(),
                part: part.name.clone(),
                kind: kind.into(),
                mesh_node,
                state: seq.object_states.clone(),
                world_from_part,
            })
        }
    };
    Ok(PositionsFile {
        format: POSITIONS_FORMAT.into(),
        fps: seq.fps,
        joint_names: JOINT_NAMES.iter().map(|s| s.to_string()).collect(),
        positions,
        object,
    })
}

/// [`sequence_positions`] written to `path` as JSON (parent folders are created).
#[cfg(not(target_arch = "wasm32"))]
pub fn write_sequence_positions(
    path: impl AsRef<std::path::Path>,
    skeleton: &Skeleton,
    object: Option<&ArticulatedObject>,
    seq: &MotionSequence,
) -> Result<()> {
    let path = path.as_ref();
    let file = sequence_positions(skeleton, object, seq)?;
    let json = serde_json::to_vec(&file)
        .map_err(|e| Error::invalid(format!("{}: {e}", path.display())))?;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir.display().to_string(), e))?;
    }
    std::fs::write(path, json).map_err(|e| Error::io(path.display().to_string(), e))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::export::gltf_animation::tests::{placed_object, shipped_body, synthetic_sequence};
    use crate::object::ObjectCategory;

    /// The positions are the forward kinematics of each frame, the part's matrix its world
    /// transform; a mismatched object track is refused.
    #[test]
    fn positions_are_the_forward_kinematics_and_the_part_transform() {
        let body = shipped_body();
        let (spec, placement, object) = placed_object(ObjectCategory::Refrigerator);
        let seq = synthetic_sequence(&body, 20, Some((spec, placement, &object)));
        let file = sequence_positions(&body.skeleton, Some(&object), &seq).unwrap();
        assert_eq!(file.positions.len(), seq.num_frames());
        assert_eq!(file.joint_names.len(), NUM_JOINTS);
        let last = seq.num_frames() - 1;
        let fk = forward_kinematics(&body.skeleton, &seq.poses[last]).positions();
        let wrist = crate::skeleton::joint_index("left_wrist").unwrap();
        assert_eq!(file.positions[last][wrist], fk[wrist].to_array());
        let track = file.object.as_ref().unwrap();
        let m = glam::Mat4::from_cols_array(&track.world_from_part[last]);
        let state =
            ObjectState::from_joint_value(object.primary().joint.kind, seq.object_states[last]);
        let want = glam::Mat4::from(object.world_from_part(object.primary_part, &state));
        assert!(m.abs_diff_eq(want, 1e-6));
        let round: PositionsFile =
            serde_json::from_slice(&serde_json::to_vec(&file).unwrap()).unwrap();
        assert_eq!(round, file);
        let mut short = seq.clone();
        short.object_states.pop();
        let e = sequence_positions(&body.skeleton, Some(&object), &short).unwrap_err().to_string();
        assert!(e.contains("object_states"), "{e}");
    }
}
