//! The demo's scene as renderer data: the body standing in front of an articulated object, the
//! object's part at a joint value, and the dynamic-BPS basis points of the part coloured by their
//! distance to it (the first contact-field view). The browser viewer (src/web.rs) and the native
//! headless render (`giraf render`, the reference-image test) both build their frame from this,
//! so what the tests check is what the page shows.
use glam::{Mat4, Quat, Vec3};

use crate::body::Body;
use crate::error::Result;
use crate::features::bps::{BpsConfig, DynamicBps};
use crate::geometry::TriMesh;
use crate::object::{ArticulatedObject, ObjectState};
use crate::render::{
    distance_color, Colormap, GroundStyle, OrbitCamera, PointInstance, Scene, SkinnedMeshData,
    SkinnedMeshInstance, StaticMeshData, StaticMeshInstance,
};

pub const BODY_COLOR: [f32; 4] = [0.80, 0.66, 0.56, 1.0];
pub const BASE_COLOR: [f32; 4] = [0.74, 0.75, 0.78, 1.0];
pub const PART_COLOR: [f32; 4] = [0.42, 0.60, 0.86, 1.0];
pub const HANDLE_COLOR: [f32; 4] = [0.30, 0.30, 0.33, 1.0];
/// Colormap of the BPS distance view (near = bright).
pub const DISTANCE_COLORMAP: Colormap = Colormap::Viridis;
/// Gap between the object's front (+z bound) and the body standing in front of it, metres.
pub const BODY_STANDOFF_M: f32 = 0.45;
/// Default camera direction (radians).
pub const VIEW_YAW: f32 = 0.65;
pub const VIEW_PITCH: f32 = 0.32;

/// The object with its BPS, precomputed once when it is loaded.
#[derive(Clone, Debug)]
pub struct LoadedObject {
    pub object: ArticulatedObject,
    pub bps: DynamicBps,
    /// o_d of each basis point, metres.
    pub distances_m: Vec<f32>,
    pub max_distance_m: f32,
}

impl LoadedObject {
    pub fn new(object: ArticulatedObject, bps: BpsConfig) -> Result<Self> {
        let bps = DynamicBps::new(&object.primary().mesh, bps)?;
        let scale = bps.normalization.scale * object.placement.scale;
        let distances_m: Vec<f32> = bps.object_distances().iter().map(|d| d * scale).collect();
        let max_distance_m = distances_m.iter().copied().fold(1e-3, f32::max);
        Ok(Self { object, bps, distances_m, max_distance_m })
    }

    /// Joint range of the primary part (radians or metres).
    pub fn state_range(&self) -> (f32, f32) {
        self.object.primary().joint.limits
    }

    pub fn state(&self, value: f32) -> ObjectState {
        ObjectState::from_joint_value(self.object.primary().joint.kind, value)
    }

    /// world ← part transform of every part at `value` of the primary joint.
    pub fn world_from_parts(&self, value: f32) -> Vec<Mat4> {
        let state = self.state(value);
        (0..self.object.parts.len()).map(|i| Mat4::from(self.object.world_from_part(i, &state))).collect()
    }

    /// World bounds of base and parts at `value`.
    pub fn bounds(&self, value: f32) -> (Vec3, Vec3) {
        self.object.world_mesh(&self.state(value)).bounds()
    }

    /// The basis points in world space (they ride with the primary part), coloured by o_d.
    pub fn bps_points(&self, value: f32) -> Vec<PointInstance> {
        let state = self.state(value);
        let world_from_part = self.object.world_from_part(self.object.primary_part, &state);
        let size = (0.045 * self.bps.normalization.scale * self.object.placement.scale).clamp(0.006, 0.03);
        self.bps
            .basis
            .points
            .iter()
            .zip(&self.distances_m)
            .map(|(&q, &d)| PointInstance {
                position: world_from_part.transform_point3(self.bps.normalization.denormalize(q)).to_array(),
                color: distance_color(DISTANCE_COLORMAP, d, self.max_distance_m),
                size,
            })
            .collect()
    }

    /// Renderer meshes: the base, then each part, handles as their own meshes in their own
    /// colour; each rides in the frame [`Self::mesh_frames`] names.
    pub fn static_meshes(&self, value: f32) -> Vec<StaticMeshInstance> {
        let o = &self.object;
        let split = |mesh: &TriMesh, handle: usize| crate::object::articulated::split_handle(mesh, handle);
        let mut pieces = Vec::new();
        let (base, base_handle) = split(&o.base, o.base_handle_triangles);
        pieces.push(static_mesh(&base, BASE_COLOR));
        if o.base_handle_triangles > 0 {
            pieces.push(static_mesh(&base_handle, HANDLE_COLOR));
        }
        for part in &o.parts {
            let (body, handle) = split(&part.mesh, part.handle_triangles);
            pieces.push(static_mesh(&body, PART_COLOR));
            if part.handle_triangles > 0 {
                pieces.push(static_mesh(&handle, HANDLE_COLOR));
            }
        }
        pieces
            .into_iter()
            .zip(self.mesh_transforms(value))
            .map(|(mesh, world_from_mesh)| StaticMeshInstance { mesh, world_from_mesh })
            .collect()
    }

    /// The frame each of [`Self::static_meshes`] rides in: `None` for the base, `Some(i)` for part i.
    pub fn mesh_frames(&self) -> Vec<Option<usize>> {
        let o = &self.object;
        let mut frames = vec![None];
        if o.base_handle_triangles > 0 {
            frames.push(None);
        }
        for (i, part) in o.parts.iter().enumerate() {
            frames.push(Some(i));
            if part.handle_triangles > 0 {
                frames.push(Some(i));
            }
        }
        frames
    }

    /// Model matrices of [`Self::static_meshes`] at `value`, without rebuilding any mesh (the
    /// page calls this on every slider move).
    pub fn mesh_transforms(&self, value: f32) -> Vec<Mat4> {
        let world_from_base = Mat4::from(self.object.world_from_base());
        let parts = self.world_from_parts(value);
        self.mesh_frames().iter().map(|f| f.map_or(world_from_base, |i| parts[i])).collect()
    }
}

/// The body as renderer data (rest mesh + skin), posed by skinning matrices.
pub fn skinned_mesh(body: &Body) -> SkinnedMeshData {
    SkinnedMeshData {
        positions: body.mesh.positions.iter().map(|p| p.to_array()).collect(),
        normals: body.normals.iter().map(|n| n.to_array()).collect(),
        joints: body.skin.joints.clone(),
        weights: body.skin.weights.clone(),
        indices: body.mesh.triangles.iter().flatten().copied().collect(),
    }
}

/// A triangle mesh as renderer data, flat-shaded: the objects are boxes, and normals averaged
/// across their corners would smear every edge.
pub fn static_mesh(mesh: &TriMesh, color: [f32; 4]) -> StaticMeshData {
    let positions: Vec<[f32; 3]> = mesh.positions.iter().map(|p| p.to_array()).collect();
    StaticMeshData::flat_shaded(&positions, &mesh.triangles, color)
}

/// Where the body stands: in front of the object's front face (+z), turned to face it.
pub fn world_from_body(object_bounds: Option<(Vec3, Vec3)>) -> Mat4 {
    match object_bounds {
        Some((lo, hi)) => {
            let x = 0.5 * (lo.x + hi.x);
            Mat4::from_translation(Vec3::new(x, 0.0, hi.z + BODY_STANDOFF_M))
                * Mat4::from_quat(Quat::from_rotation_y(std::f32::consts::PI))
        }
        None => Mat4::IDENTITY,
    }
}

/// Bounds of the rest body placed by `world_from_body`.
pub fn body_bounds(body: &Body, world_from_body: Mat4) -> (Vec3, Vec3) {
    body.mesh
        .positions
        .iter()
        .map(|&p| world_from_body.transform_point3(p))
        .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), p| (lo.min(p), hi.max(p)))
}

/// A camera framing `bounds` from the default direction, and a ground disc under them.
pub fn framing(bounds: (Vec3, Vec3)) -> (OrbitCamera, GroundStyle) {
    let (lo, hi) = bounds;
    let camera = OrbitCamera::framing(lo, hi, VIEW_YAW, VIEW_PITCH);
    let center = 0.5 * (lo + hi);
    let extent = (hi - lo).max_element();
    let ground = GroundStyle { center: [center.x, center.z], radius: (2.5 * extent).max(3.0), ..GroundStyle::default() };
    (camera, ground)
}

/// The whole demo frame: body in rest pose in front of the object, part at `value`, BPS points.
pub fn demo_scene(body: &Body, object: &LoadedObject, value: f32, show_points: bool) -> Scene {
    // The body stands by the closed object so that it stays put while the part moves.
    let world_from_body = world_from_body(Some(object.bounds(0.0)));
    let object_bounds = object.bounds(value);
    let bb = body_bounds(body, world_from_body);
    let (camera, ground) = framing((object_bounds.0.min(bb.0), object_bounds.1.max(bb.1)));
    Scene {
        camera,
        skinned_meshes: vec![SkinnedMeshInstance {
            mesh: skinned_mesh(body),
            world_from_bind: body.rest_skinning_matrices().iter().map(|m| world_from_body * *m).collect(),
            color: BODY_COLOR,
        }],
        static_meshes: object.static_meshes(value),
        points: if show_points { object.bps_points(value) } else { Vec::new() },
        ground: Some(ground),
        ..Scene::default()
    }
}
