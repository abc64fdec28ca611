//! Turns the crate's domain types (body, articulated object, dynamic BPS) into the renderer's
//! plain data. The passes never see these types; this file is the one bridge, shared by the web
//! viewer (`src/web.rs`) and the headless CLI render.

use glam::{Mat4, Quat, Vec3};

use super::camera::OrbitCamera;
use super::colormap::{distance_color, Colormap};
use super::ground::GroundStyle;
use super::points::PointInstance;
use super::scene::{Scene, SkinnedMeshInstance, StaticMeshInstance};
use super::skinned_mesh::SkinnedMeshData;
use super::static_mesh::StaticMeshData;
use crate::body::Body;
use crate::features::bps::{BpsConfig, DynamicBps};
use crate::geometry::TriMesh;
use crate::object::{ArticulatedObject, JointKind};
use crate::Result;

/// sRGB albedo of the body.
pub const BODY_COLOR: [f32; 4] = [0.80, 0.66, 0.56, 1.0];
/// sRGB albedo of the object base.
pub const BASE_COLOR: [f32; 4] = [0.74, 0.75, 0.78, 1.0];
/// sRGB albedo of the movable parts.
pub const PART_COLOR: [f32; 4] = [0.42, 0.60, 0.86, 1.0];
/// Gap between the object's front (+z face) and the body standing in front of it, metres.
pub const BODY_STANDOFF_M: f32 = 0.45;
/// Default viewing angles (front-right, slightly above).
pub const VIEW_YAW: f32 = 0.65;
pub const VIEW_PITCH: f32 = 0.32;

/// The body's rest mesh as renderer data.
pub fn body_mesh_data(body: &Body) -> SkinnedMeshData {
    SkinnedMeshData {
        positions: body.mesh.positions.iter().map(|p| p.to_array()).collect(),
        normals: body.normals.iter().map(|n| n.to_array()).collect(),
        joints: body.skin.joints.clone(),
        weights: body.skin.weights.clone(),
        indices: body.mesh.triangles.iter().flatten().copied().collect(),
    }
}

/// A triangle mesh as renderer data (vertex normals computed).
pub fn static_mesh_data(mesh: &TriMesh, color: [f32; 4]) -> StaticMeshData {
    StaticMeshData {
        positions: mesh.positions.iter().map(|p| p.to_array()).collect(),
        normals: mesh.vertex_normals().iter().map(|n| n.to_array()).collect(),
        indices: mesh.triangles.iter().flatten().copied().collect(),
        color,
    }
}

/// world ← part-rest of part `i` when the primary part's joint is at `value` (others closed).
pub fn world_from_part(object: &ArticulatedObject, i: usize, value: f32) -> Mat4 {
    let v = if i == object.primary_part { object.primary().joint.clamp(value) } else { 0.0 };
    Mat4::from(object.world_from_base() * object.part_transform_at(i, v))
}

pub fn world_from_base(object: &ArticulatedObject) -> Mat4 {
    Mat4::from(object.world_from_base())
}

/// The primary joint's range (radians or metres) and whether it is a hinge.
pub fn primary_range(object: &ArticulatedObject) -> (f32, f32, bool) {
    let j = &object.primary().joint;
    (j.limits.0, j.limits.1, j.kind == JointKind::Revolute)
}

/// World bounds of the object with its primary part at `value`.
pub fn object_bounds(object: &ArticulatedObject, value: f32) -> (Vec3, Vec3) {
    let mut b = (Vec3::INFINITY, Vec3::NEG_INFINITY);
    let base = world_from_base(object);
    for p in &object.base.positions {
        let w = base.transform_point3(*p);
        b = (b.0.min(w), b.1.max(w));
    }
    for i in 0..object.parts.len() {
        let m = world_from_part(object, i, value);
        for p in &object.parts[i].mesh.positions {
            let w = m.transform_point3(*p);
            b = (b.0.min(w), b.1.max(w));
        }
    }
    b
}

/// Stands the body in front of the object's closed front (+z in the base frame), facing it (the
/// rest pose faces +z, so it turns by π). Without an object: the identity.
pub fn world_from_body(object: Option<&ArticulatedObject>) -> Mat4 {
    let Some(o) = object else { return Mat4::IDENTITY };
    // Part meshes are in their rest frame, which is the base frame at joint value 0.
    let front_z = o
        .base
        .positions
        .iter()
        .chain(o.parts.iter().flat_map(|p| p.mesh.positions.iter()))
        .map(|p| p.z)
        .fold(0.0f32, f32::max);
    // Place with the object's rotation and translation but not its scale (the body keeps its size).
    let (scale, rotation, translation) = world_from_base(o).to_scale_rotation_translation();
    Mat4::from_rotation_translation(rotation, translation)
        * Mat4::from_translation(Vec3::new(0.0, 0.0, front_z * scale.z + BODY_STANDOFF_M))
        * Mat4::from_quat(Quat::from_rotation_y(std::f32::consts::PI))
}

/// World bounds of the body's rest mesh placed by `world_from_body`.
pub fn body_bounds(body: &Body, world_from_body: Mat4) -> (Vec3, Vec3) {
    body.mesh.positions.iter().fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), p| {
        let w = world_from_body.transform_point3(*p);
        (lo.min(w), hi.max(w))
    })
}

/// The dynamic BPS of the object's primary part, with o_d in metres, ready to draw.
#[derive(Clone, Debug)]
pub struct BpsField {
    pub bps: DynamicBps,
    /// o_d per basis point, metres.
    pub distances_m: Vec<f32>,
    /// The far end of the colour legend, metres.
    pub max_distance_m: f32,
}

impl BpsField {
    /// Samples `k` basis points (the default seed) around the primary part.
    pub fn new(object: &ArticulatedObject, k: usize) -> Result<Self> {
        let config = BpsConfig { num_points: k, ..BpsConfig::default() };
        let bps = DynamicBps::new(&object.primary().mesh, config)?;
        let scale = bps.normalization.scale;
        let distances_m: Vec<f32> = bps.object_distances().iter().map(|d| d * scale).collect();
        let max_distance_m = distances_m.iter().copied().fold(0.0f32, f32::max).max(1e-3);
        Ok(Self { bps, distances_m, max_distance_m })
    }

    /// The basis points in world space with the primary part at `value` (they ride with the
    /// part), coloured by o_d: touching = bright, far = dark.
    pub fn points(&self, object: &ArticulatedObject, value: f32, colormap: Colormap) -> Vec<PointInstance> {
        let m = world_from_part(object, object.primary_part, value);
        let (_, rotation, translation) = m.to_scale_rotation_translation();
        let size = (0.045 * self.bps.normalization.scale).clamp(0.006, 0.03);
        self.bps
            .basis
            .points
            .iter()
            .zip(&self.distances_m)
            .map(|(&q, &d)| PointInstance {
                position: self.bps.normalization.canonical_to_world(q, rotation, translation).to_array(),
                color: distance_color(colormap, d, self.max_distance_m),
                size,
            })
            .collect()
    }
}

/// Camera and ground framing the given world bounds.
pub fn framing(lo: Vec3, hi: Vec3) -> (OrbitCamera, GroundStyle) {
    let camera = OrbitCamera::framing(lo, hi, VIEW_YAW, VIEW_PITCH);
    let center = 0.5 * (lo + hi);
    let extent = (hi - lo).max_element();
    let ground = GroundStyle { center: [center.x, center.z], radius: (2.5 * extent).max(3.0), ..GroundStyle::default() };
    (camera, ground)
}

/// One frame of the body (rest pose, in front of the object) and the object with its primary part
/// at `value`, optionally with `bps_points` BPS points.
pub fn interaction_scene(body: Option<&Body>, object: Option<&ArticulatedObject>, value: f32, bps_points: usize) -> Result<Scene> {
    let mut scene = Scene::default();
    let mut bounds = (Vec3::INFINITY, Vec3::NEG_INFINITY);
    let mut grow = |b: (Vec3, Vec3)| bounds = (bounds.0.min(b.0), bounds.1.max(b.1));
    if let Some(o) = object {
        scene.static_meshes.push(StaticMeshInstance {
            mesh: static_mesh_data(&o.base, BASE_COLOR),
            world_from_mesh: world_from_base(o),
        });
        for (i, p) in o.parts.iter().enumerate() {
            scene.static_meshes.push(StaticMeshInstance {
                mesh: static_mesh_data(&p.mesh, PART_COLOR),
                world_from_mesh: world_from_part(o, i, value),
            });
        }
        if bps_points > 0 {
            scene.points = BpsField::new(o, bps_points)?.points(o, value, Colormap::Viridis);
        }
        grow(object_bounds(o, value));
    }
    if let Some(b) = body {
        let place = world_from_body(object);
        let world_from_bind = b.rest_skinning_matrices().iter().map(|m| place * *m).collect();
        scene.skinned_meshes.push(SkinnedMeshInstance { mesh: body_mesh_data(b), world_from_bind, color: BODY_COLOR });
        grow(body_bounds(b, place));
    }
    if bounds.0.is_finite() && bounds.1.is_finite() {
        let (camera, ground) = framing(bounds.0, bounds.1);
        scene.camera = camera;
        scene.ground = Some(ground);
    }
    Ok(scene)
}
