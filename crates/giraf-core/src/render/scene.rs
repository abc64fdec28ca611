//! An immediate description of one frame as plain data, for one-shot renders
//! ([`super::render_to_rgba`]) and reference-image tests.

use glam::Mat4;

use super::camera::OrbitCamera;
use super::context::Lighting;
use super::ground::GroundStyle;
use super::points::PointInstance;
use super::renderer::Renderer;
use super::skinned_mesh::SkinnedMeshData;
use super::static_mesh::{StaticMeshData, SurfaceHeat};
use crate::Result;

/// A skinned mesh posed by per-joint world_from_bind matrices.
#[derive(Clone, Debug, PartialEq)]
pub struct SkinnedMeshInstance {
    pub mesh: SkinnedMeshData,
    /// world_from_joint × joint_from_bind per joint (≤ 64); empty = bind pose.
    pub world_from_bind: Vec<Mat4>,
    /// sRGB RGBA albedo.
    pub color: [f32; 4],
}

/// A rigid mesh placed by a model matrix.
#[derive(Clone, Debug, PartialEq)]
pub struct StaticMeshInstance {
    pub mesh: StaticMeshData,
    pub world_from_mesh: Mat4,
    /// The contact heatmap painted on it, if any.
    pub heat: Option<SurfaceHeat>,
}

/// Everything one frame shows.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    pub camera: OrbitCamera,
    pub skinned_meshes: Vec<SkinnedMeshInstance>,
    pub static_meshes: Vec<StaticMeshInstance>,
    pub points: Vec<PointInstance>,
    pub ground: Option<GroundStyle>,
    pub lighting: Lighting,
}

impl Default for Scene {
    fn default() -> Self {
        Self {
            camera: OrbitCamera::default(),
            skinned_meshes: Vec::new(),
            static_meshes: Vec::new(),
            points: Vec::new(),
            ground: Some(GroundStyle::default()),
            lighting: Lighting::default(),
        }
    }
}

impl Scene {
    /// Replaces the renderer's meshes, points, ground and lighting with this scene's.
    pub fn upload(&self, renderer: &mut Renderer) -> Result<()> {
        renderer.clear_skinned_meshes();
        renderer.clear_static_meshes();
        for s in &self.skinned_meshes {
            let id = renderer.add_skinned_mesh(&s.mesh, s.color)?;
            if !s.world_from_bind.is_empty() {
                renderer.set_skinning_matrices(id, &s.world_from_bind)?;
            }
        }
        for s in &self.static_meshes {
            let id = renderer.add_static_mesh(&s.mesh)?;
            renderer.set_world_from_mesh(id, s.world_from_mesh)?;
            renderer.set_static_heat(id, s.heat.as_ref())?;
        }
        renderer.set_points(&self.points);
        renderer.ground_style = self.ground;
        renderer.lighting = self.lighting;
        Ok(())
    }
}
