//! [`ArticulatedObject`]: a static base, one or more movable parts on joints, and a placement.
use glam::{Affine3A, Quat, Vec3};

use super::joint::{ArticulationJoint, ObjectState};
use crate::error::{Error, Result};
use crate::geometry::TriMesh;

/// A movable part (door, drawer).
#[derive(Clone, Debug, PartialEq)]
pub struct Part {
    /// Node name in glTF: `"part"` for a single part, `"part_1"`, `"part_2"`, … otherwise.
    pub name: String,
    /// The part's geometry in its rest frame, which is the base frame at joint value 0 (closed).
    /// Its last `handle_triangles` triangles are the handle.
    pub mesh: TriMesh,
    /// How many triangles at the end of `mesh` are handle geometry (0 if none).
    pub handle_triangles: usize,
    pub joint: ArticulationJoint,
}

impl Part {
    /// The handle triangles of `mesh`, as their own mesh (vertices not compacted).
    pub fn handle_mesh(&self) -> TriMesh {
        split_handle(&self.mesh, self.handle_triangles).1
    }

    /// Centre of the handle's bounding box in the rest frame (where a hand grasps), if any.
    pub fn handle_center(&self) -> Option<Vec3> {
        handle_center(&self.mesh, self.handle_triangles)
    }
}

/// Splits `mesh` into (body triangles, last `handle` triangles); both keep all vertices.
pub(crate) fn split_handle(mesh: &TriMesh, handle: usize) -> (TriMesh, TriMesh) {
    let cut = mesh.triangles.len().saturating_sub(handle);
    (
        TriMesh::new(mesh.positions.clone(), mesh.triangles[..cut].to_vec()),
        TriMesh::new(mesh.positions.clone(), mesh.triangles[cut..].to_vec()),
    )
}

fn handle_center(mesh: &TriMesh, handle: usize) -> Option<Vec3> {
    let cut = mesh.triangles.len().saturating_sub(handle);
    let tris = &mesh.triangles[cut..];
    if tris.is_empty() {
        return None;
    }
    let (lo, hi) = tris
        .iter()
        .flatten()
        .filter_map(|&i| mesh.positions.get(i as usize))
        .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), &p| (lo.min(p), hi.max(p)));
    Some((lo + hi) * 0.5)
}

/// Where the object stands in the world: on the floor (y = 0) at (x, z), turned by `yaw_rad`
/// about +y, uniformly scaled.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Placement {
    /// Floor position (x, z) in metres.
    pub position_xz: [f32; 2],
    /// Rotation about +y in radians (0: the object's front faces +z).
    pub yaw_rad: f32,
    /// Uniform scale (1: catalog size).
    pub scale: f32,
}

impl Default for Placement {
    fn default() -> Self {
        Self { position_xz: [0.0, 0.0], yaw_rad: 0.0, scale: 1.0 }
    }
}

impl Placement {
    pub fn validate(&self, what: &str) -> Result<()> {
        let ok = self.position_xz.iter().all(|v| v.is_finite())
            && self.yaw_rad.is_finite()
            && self.scale.is_finite()
            && self.scale > 0.0;
        if !ok {
            return Err(Error::invalid(format!(
                "{what}: placement {self:?} needs finite values and scale > 0"
            )));
        }
        Ok(())
    }

    /// world ← base: translate(x, 0, z) · rotate_y(yaw) · scale.
    pub fn world_from_base(&self) -> Affine3A {
        Affine3A::from_scale_rotation_translation(
            Vec3::splat(self.scale),
            Quat::from_rotation_y(self.yaw_rad),
            Vec3::new(self.position_xz[0], 0.0, self.position_xz[1]),
        )
    }
}

/// An articulated object: static base plus movable parts, all meshes in the base frame
/// (y up, front +z, base standing on y = 0 around the origin, metres).
///
/// GIRAF models one movable part: [`ArticulatedObject::primary_part`] is the part that dynamic
/// BPS is canonicalised to and that the object state drives. Objects with several parts (the
/// closet's two doors `part_1`, `part_2`) keep the others closed unless posed explicitly with
/// [`ArticulatedObject::part_transform_at`].
#[derive(Clone, Debug, PartialEq)]
pub struct ArticulatedObject {
    /// Object name (catalog objects: the category name, e.g. `"microwave"`).
    pub name: String,
    /// Category name: one of [`super::ObjectCategory`]'s names, or free text for user objects.
    pub category: String,
    /// Static geometry in the base frame; its last `base_handle_triangles` triangles are handles.
    pub base: TriMesh,
    pub base_handle_triangles: usize,
    pub parts: Vec<Part>,
    /// Index into `parts` of the part GIRAF interacts with (BPS, object state).
    pub primary_part: usize,
    pub placement: Placement,
}

impl ArticulatedObject {
    /// Checks meshes, joints, the primary index and the placement.
    pub fn validate(&self) -> Result<()> {
        let what = |s: &str| format!("object {:?} {s}", self.name);
        self.base.validate(&what("base"))?;
        if self.base_handle_triangles > self.base.triangles.len() {
            return Err(Error::invalid(what("base: more handle triangles than triangles")));
        }
        if self.parts.is_empty() {
            return Err(Error::invalid(what("has no movable part")));
        }
        for p in &self.parts {
            let w = what(&format!("part {:?}", p.name));
            p.mesh.validate(&w)?;
            p.joint.validate(&w)?;
            if p.handle_triangles > p.mesh.triangles.len() {
                return Err(Error::invalid(format!("{w}: more handle triangles than triangles")));
            }
        }
        if self.primary_part >= self.parts.len() {
            return Err(Error::invalid(what(&format!(
                "primary part {} but only {} parts",
                self.primary_part,
                self.parts.len()
            ))));
        }
        self.placement.validate(&what("placement"))
    }

    /// The part GIRAF interacts with.
    pub fn primary(&self) -> &Part {
        &self.parts[self.primary_part]
    }

    /// Checks `state` against the primary part's joint (finite, within limits, unused component 0).
    pub fn validate_state(&self, state: &ObjectState) -> Result<()> {
        state.validate(&self.primary().joint, &format!("object {:?}", self.name))
    }

    /// The nearest valid state (clamped to the primary joint's limits).
    pub fn clamp_state(&self, state: &ObjectState) -> ObjectState {
        state.clamped(&self.primary().joint)
    }

    /// The joint value of part `part_idx` under `state`: the primary part follows the state,
    /// other parts stay closed (0). Panics if `part_idx` is out of range.
    pub fn joint_value(&self, part_idx: usize, state: &ObjectState) -> f32 {
        let part = &self.parts[part_idx];
        if part_idx == self.primary_part {
            state.joint_value(part.joint.kind)
        } else {
            0.0
        }
    }

    /// base ← part-rest transform of part `part_idx` under `state` (see
    /// [`ArticulatedObject::joint_value`]). Panics if `part_idx` is out of range.
    pub fn part_transform(&self, part_idx: usize, state: &ObjectState) -> Affine3A {
        self.part_transform_at(part_idx, self.joint_value(part_idx, state))
    }

    /// base ← part-rest transform of part `part_idx` at an explicit joint value (radians/metres).
    pub fn part_transform_at(&self, part_idx: usize, value: f32) -> Affine3A {
        self.parts[part_idx].joint.transform(value)
    }

    /// world ← base.
    pub fn world_from_base(&self) -> Affine3A {
        self.placement.world_from_base()
    }

    /// world ← part-rest transform of part `part_idx` under `state`.
    pub fn world_from_part(&self, part_idx: usize, state: &ObjectState) -> Affine3A {
        self.world_from_base() * self.part_transform(part_idx, state)
    }

    /// The base mesh in world coordinates.
    pub fn world_base_mesh(&self) -> TriMesh {
        let m = self.world_from_base();
        self.base.transformed(|p| m.transform_point3(p))
    }

    /// Part `part_idx`'s mesh in world coordinates under `state`.
    pub fn world_part_mesh(&self, part_idx: usize, state: &ObjectState) -> TriMesh {
        let m = self.world_from_part(part_idx, state);
        self.parts[part_idx].mesh.transformed(|p| m.transform_point3(p))
    }

    /// Base and every part in world coordinates, as one mesh (for SDF / collision).
    pub fn world_mesh(&self, state: &ObjectState) -> TriMesh {
        let mut out = self.world_base_mesh();
        for i in 0..self.parts.len() {
            out.append(&self.world_part_mesh(i, state));
        }
        out
    }

    /// The primary part's handle centre in world coordinates under `state`, if it has a handle.
    pub fn world_handle_center(&self, state: &ObjectState) -> Option<Vec3> {
        let c = self.primary().handle_center()?;
        Some(self.world_from_part(self.primary_part, state).transform_point3(c))
    }
}
