//! The demo's scene as renderer data: the body standing in front of an articulated object, the
//! object's part at a joint value, and the dynamic-BPS basis points of the part coloured by their
//! distance to it (the first contact-field view). The browser viewer (crates/giraf-core/src/web.rs) and the native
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
    SkinnedMeshInstance, StaticMeshData, StaticMeshInstance, SurfaceHeat,
};
use crate::skeleton::NUM_HAND_EFFECTORS;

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

/// BPS basis points the viewer draws and colours (the paper's K).
pub const VIEWER_BPS_POINTS: usize = 1024;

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
        (0..self.object.parts.len())
            .map(|i| Mat4::from(self.object.world_from_part(i, &state)))
            .collect()
    }

    /// World bounds of base and parts at `value`.
    pub fn bounds(&self, value: f32) -> (Vec3, Vec3) {
        self.object.world_mesh(&self.state(value)).bounds()
    }

    /// The basis points in world space (they ride with the primary part), coloured by o_d.
    pub fn bps_points(&self, value: f32) -> Vec<PointInstance> {
        let state = self.state(value);
        let world_from_part = self.object.world_from_part(self.object.primary_part, &state);
        let size =
            (0.045 * self.bps.normalization.scale * self.object.placement.scale).clamp(0.006, 0.03);
        self.bps
            .basis
            .points
            .iter()
            .zip(&self.distances_m)
            .map(|(&q, &d)| PointInstance {
                position: world_from_part
                    .transform_point3(self.bps.normalization.denormalize(q))
                    .to_array(),
                color: distance_color(DISTANCE_COLORMAP, d, self.max_distance_m),
                size,
            })
            .collect()
    }

    /// The teaching views of the basis for one frame of a clip (`effectors`: the 12 hand
    /// effectors, world):
    /// - [`ContactView::Contacts`]: the frame's contact labels — basis points whose nearest
    ///   part-surface point is within the data's contact threshold of an effector are lit;
    /// - [`ContactView::HandDistance`]: each point coloured by its distance to the nearest hand
    ///   effector (the per-frame dynamic-BPS feature), plus a dotted line from each effector to
    ///   its nearest basis point;
    /// - [`ContactView::Distance`]: o_d, as [`Self::bps_points`];
    /// - [`ContactView::Surface`]: no points (the heatmap is painted on the part instead).
    pub fn contact_points(
        &self,
        value: f32,
        effectors: &[Vec3; NUM_HAND_EFFECTORS],
        view: ContactView,
    ) -> Vec<PointInstance> {
        if view == ContactView::Distance {
            return self.bps_points(value);
        }
        let state = self.state(value);
        let world_from_part = self.object.world_from_part(self.object.primary_part, &state);
        let part_from_world = world_from_part.inverse();
        let size =
            (0.045 * self.bps.normalization.scale * self.object.placement.scale).clamp(0.006, 0.03);
        let world: Vec<Vec3> = self
            .bps
            .basis
            .points
            .iter()
            .map(|&q| world_from_part.transform_point3(self.bps.normalization.denormalize(q)))
            .collect();
        match view {
            ContactView::Contacts => {
                let canon = effectors
                    .map(|p| self.bps.normalization.normalize(part_from_world.transform_point3(p)));
                let labels = self.bps.contact_labels(
                    &canon,
                    self.bps.config.contact_threshold_m / self.object.placement.scale,
                );
                world
                    .iter()
                    .zip(labels)
                    .map(|(&p, lit)| PointInstance {
                        position: p.to_array(),
                        color: if lit { CONTACT_LIT } else { CONTACT_UNLIT },
                        size: if lit { size * 1.6 } else { size * 0.6 },
                    })
                    .collect()
            }
            ContactView::HandDistance => {
                let mut out: Vec<PointInstance> = world
                    .iter()
                    .map(|&p| {
                        let d =
                            effectors.iter().map(|e| e.distance(p)).fold(f32::INFINITY, f32::min);
                        PointInstance {
                            position: p.to_array(),
                            color: distance_color(DISTANCE_COLORMAP, d, HAND_VIEW_MAX_M),
                            size,
                        }
                    })
                    .collect();
                for e in effectors {
                    let nearest = world
                        .iter()
                        .copied()
                        .min_by(|a, b| a.distance_squared(*e).total_cmp(&b.distance_squared(*e)))
                        .expect("the basis is not empty");
                    for k in 1..LINE_DOTS {
                        let t = k as f32 / LINE_DOTS as f32;
                        out.push(PointInstance {
                            position: e.lerp(nearest, t).to_array(),
                            color: LINE_COLOR,
                            size: size * 0.45,
                        });
                    }
                }
                out
            }
            ContactView::Surface | ContactView::ClipHeat => Vec::new(),
            ContactView::Distance => unreachable!("handled above"),
        }
    }

    /// Renderer meshes: the base, then each part, handles as their own meshes in their own
    /// colour; each rides in the frame [`Self::mesh_frames`] names.
    pub fn static_meshes(&self, value: f32) -> Vec<StaticMeshInstance> {
        let o = &self.object;
        let split =
            |mesh: &TriMesh, handle: usize| crate::object::articulated::split_handle(mesh, handle);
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
            .map(|(mesh, world_from_mesh)| StaticMeshInstance { mesh, world_from_mesh, heat: None })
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

    /// Which of [`Self::static_meshes`] belong to the primary part (and so carry the contact
    /// heatmap).
    pub fn primary_part_meshes(&self) -> Vec<bool> {
        self.mesh_frames().iter().map(|f| *f == Some(self.object.primary_part)).collect()
    }

    /// The contact heatmap of [`ContactView::Surface`]: the part's surface glows within
    /// [`SURFACE_HEAT_RADIUS_M`] of a hand effector (world).
    pub fn surface_heat(effectors: &[Vec3; NUM_HAND_EFFECTORS]) -> SurfaceHeat {
        SurfaceHeat {
            points: effectors.to_vec(),
            weights: Vec::new(),
            radius_m: SURFACE_HEAT_RADIUS_M,
        }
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
/// What the basis points show (the page's "contact view").
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ContactView {
    /// o_d: each point's distance to the part (constant over a clip).
    Distance,
    /// The frame's contact labels lit.
    Contacts,
    /// Distance to the nearest hand effector, and effector → nearest-point lines.
    HandDistance,
    /// The contact heatmap on the part's surface (no basis points drawn).
    Surface,
    /// The heatmap the whole clip leaves on the part (`clip_view::ClipView::surface_heat`).
    ClipHeat,
}

impl ContactView {
    pub fn parse(name: &str) -> Option<Self> {
        match name {
            "distance" => Some(Self::Distance),
            "contacts" => Some(Self::Contacts),
            "hands" => Some(Self::HandDistance),
            "surface" => Some(Self::Surface),
            "clip" => Some(Self::ClipHeat),
            _ => None,
        }
    }
}

/// Lit and unlit basis points of the contact view, and the effector lines (sRGB RGBA).
pub const CONTACT_LIT: [f32; 4] = [1.0, 0.36, 0.08, 1.0];
pub const CONTACT_UNLIT: [f32; 4] = [0.72, 0.75, 0.80, 1.0];
pub const LINE_COLOR: [f32; 4] = [0.95, 0.95, 0.98, 1.0];
/// The dark end of the hand-distance view's colour scale (a reach, not a part size), metres.
pub const HAND_VIEW_MAX_M: f32 = 0.5;
/// Where the surface heatmap fades out: a hand within this distance of the surface (metres)
/// warms it; ~0 (yellow-white) is a touch.
pub const SURFACE_HEAT_RADIUS_M: f32 = 0.15;
/// Dots per effector line.
const LINE_DOTS: usize = 10;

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
    let ground = GroundStyle {
        center: [center.x, center.z],
        radius: (2.5 * extent).max(3.0),
        ..GroundStyle::default()
    };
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
            world_from_bind: body
                .rest_skinning_matrices()
                .iter()
                .map(|m| world_from_body * *m)
                .collect(),
            color: BODY_COLOR,
        }],
        static_meshes: object.static_meshes(value),
        points: if show_points { object.bps_points(value) } else { Vec::new() },
        ground: Some(ground),
        ..Scene::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::object::{CatalogParams, ObjectCategory, Placement};

    /// Contact view: a point is lit exactly when its nearest surface point is within 2 cm of an
    /// effector (brute force, world units, scaled object); hand view: colours are the brute-force
    /// nearest-effector distances, plus 9 dots per effector line.
    #[test]
    fn contact_views_match_brute_force() {
        let mut obj = ArticulatedObject::from_catalog(
            ObjectCategory::Microwave,
            &CatalogParams::default_for(ObjectCategory::Microwave),
        )
        .unwrap();
        obj.placement = Placement { position_xz: [0.4, -0.7], yaw_rad: 0.6, scale: 1.3 };
        let loaded =
            LoadedObject::new(obj, BpsConfig { num_points: 256, ..BpsConfig::default() }).unwrap();
        let value = 0.5;
        let w = loaded.object.world_from_part(loaded.object.primary_part, &loaded.state(value));
        let surface: Vec<Vec3> = loaded
            .bps
            .nearest_surface_points()
            .iter()
            .map(|q| w.transform_point3(loaded.bps.normalization.denormalize(*q)))
            .collect();
        let mut eff = [Vec3::splat(10.0); NUM_HAND_EFFECTORS];
        eff[3] = surface[17] + Vec3::new(0.005, 0.0, 0.0);
        let pts = loaded.contact_points(value, &eff, ContactView::Contacts);
        assert_eq!(pts.len(), 256);
        let lit: Vec<bool> = pts.iter().map(|p| p.color == CONTACT_LIT).collect();
        assert!(lit[17]);
        for (k, s) in surface.iter().enumerate() {
            let near = eff.iter().any(|e| e.distance(*s) <= 0.02 + 1e-5);
            assert_eq!(lit[k], near, "point {k}: {} m", eff[3].distance(*s));
        }
        let hands = loaded.contact_points(value, &eff, ContactView::HandDistance);
        assert_eq!(hands.len(), 256 + NUM_HAND_EFFECTORS * (LINE_DOTS - 1));
        let basis: Vec<Vec3> = loaded
            .bps
            .basis
            .points
            .iter()
            .map(|q| w.transform_point3(loaded.bps.normalization.denormalize(*q)))
            .collect();
        for (k, b) in basis.iter().enumerate() {
            let d = eff.iter().map(|e| e.distance(*b)).fold(f32::INFINITY, f32::min);
            assert_eq!(hands[k].color, distance_color(DISTANCE_COLORMAP, d, HAND_VIEW_MAX_M));
            assert!(Vec3::from_array(hands[k].position).distance(*b) < 1e-5);
        }
        assert_eq!(
            loaded.contact_points(value, &eff, ContactView::Distance).len(),
            loaded.bps_points(value).len()
        );
        assert_eq!(ContactView::parse("hands"), Some(ContactView::HandDistance));
        assert_eq!(ContactView::parse("x"), None);
        assert!(loaded.contact_points(value, &eff, ContactView::Surface).is_empty());
        let heated: Vec<Option<usize>> = loaded
            .mesh_frames()
            .into_iter()
            .zip(loaded.primary_part_meshes())
            .filter(|(_, h)| *h)
            .map(|(f, _)| f)
            .collect();
        assert!(
            !heated.is_empty() && heated.iter().all(|f| *f == Some(loaded.object.primary_part))
        );
    }
}
