//! The retained-mode renderer: owns the passes and the uploaded meshes, draws one frame into any
//! colour view (offscreen texture natively, canvas texture on the web).

use glam::{Mat4, Vec4};

use super::camera::OrbitCamera;
use super::context::{
    srgba_to_linear, uniform_layout, FrameUniforms, Lighting, RenderContext, RenderTargets,
    UniformBinding,
};
use super::ground::{GroundRenderer, GroundStyle};
use super::points::{PointInstance, PointRenderer};
use super::skinned_mesh::{GpuSkinnedMesh, SkinnedMeshData, SkinnedMeshRenderer};
use super::static_mesh::{GpuStaticMesh, StaticMeshData, StaticMeshRenderer, SurfaceHeat};
use crate::{Error, Result};

/// Handle to a skinned mesh added with [`Renderer::add_skinned_mesh`]; stale after
/// [`Renderer::clear_skinned_meshes`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct SkinnedMeshId {
    index: usize,
    generation: u32,
}

/// Handle to a static mesh added with [`Renderer::add_static_mesh`]; stale after
/// [`Renderer::clear_static_meshes`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct StaticMeshId {
    index: usize,
    generation: u32,
}

/// Draws the ground, the static meshes, the skinned meshes and the points in one MSAA pass.
#[derive(Debug)]
pub struct Renderer {
    ctx: RenderContext,
    frame: UniformBinding,
    skinned_renderer: SkinnedMeshRenderer,
    static_renderer: StaticMeshRenderer,
    points: PointRenderer,
    ground: GroundRenderer,
    skinned: Vec<GpuSkinnedMesh>,
    skinned_generation: u32,
    statics: Vec<GpuStaticMesh>,
    static_generation: u32,
    targets: Option<RenderTargets>,
    /// Sun, hemisphere light and background.
    pub lighting: Lighting,
    /// The ground plane; `None` draws none.
    pub ground_style: Option<GroundStyle>,
}

impl Renderer {
    pub fn new(ctx: RenderContext) -> Self {
        let frame_layout = uniform_layout(&ctx, "frame uniforms");
        let frame = UniformBinding::new(
            &ctx,
            "frame",
            &frame_layout,
            std::mem::size_of::<FrameUniforms>() as u64,
        );
        Self {
            skinned_renderer: SkinnedMeshRenderer::new(&ctx, &frame_layout),
            static_renderer: StaticMeshRenderer::new(&ctx, &frame_layout),
            points: PointRenderer::new(&ctx, &frame_layout),
            ground: GroundRenderer::new(&ctx, &frame_layout),
            frame,
            skinned: Vec::new(),
            skinned_generation: 0,
            statics: Vec::new(),
            static_generation: 0,
            targets: None,
            lighting: Lighting::default(),
            ground_style: Some(GroundStyle::default()),
            ctx,
        }
    }

    pub fn context(&self) -> &RenderContext {
        &self.ctx
    }

    /// Uploads a skinned mesh (sRGB `color`); it draws in its bind pose until
    /// [`Self::set_skinning_matrices`] is called.
    pub fn add_skinned_mesh(
        &mut self,
        data: &SkinnedMeshData,
        color: [f32; 4],
    ) -> Result<SkinnedMeshId> {
        let mesh = GpuSkinnedMesh::new(&self.ctx, &self.skinned_renderer, data, color)?;
        self.skinned.push(mesh);
        Ok(SkinnedMeshId { index: self.skinned.len() - 1, generation: self.skinned_generation })
    }

    /// Sets a skinned mesh's per-joint world_from_joint × joint_from_bind matrices (≤ 64).
    pub fn set_skinning_matrices(
        &mut self,
        id: SkinnedMeshId,
        world_from_bind: &[Mat4],
    ) -> Result<()> {
        let ctx = self.ctx.clone();
        self.skinned_mut(id)?.set_world_from_bind(&ctx, world_from_bind)
    }

    pub fn set_skinned_visible(&mut self, id: SkinnedMeshId, visible: bool) -> Result<()> {
        self.skinned_mut(id)?.visible = visible;
        Ok(())
    }

    pub fn set_skinned_color(&mut self, id: SkinnedMeshId, color: [f32; 4]) -> Result<()> {
        let ctx = self.ctx.clone();
        self.skinned_mut(id)?.set_color(&ctx, color);
        Ok(())
    }

    pub fn clear_skinned_meshes(&mut self) {
        self.skinned.clear();
        self.skinned_generation += 1;
    }

    /// Uploads a rigid mesh; it draws with an identity model matrix until
    /// [`Self::set_world_from_mesh`] is called.
    pub fn add_static_mesh(&mut self, data: &StaticMeshData) -> Result<StaticMeshId> {
        let mesh = GpuStaticMesh::new(&self.ctx, &self.static_renderer, data)?;
        self.statics.push(mesh);
        Ok(StaticMeshId { index: self.statics.len() - 1, generation: self.static_generation })
    }

    pub fn set_world_from_mesh(&mut self, id: StaticMeshId, world_from_mesh: Mat4) -> Result<()> {
        let ctx = self.ctx.clone();
        self.static_mut(id)?.set_world_from_mesh(&ctx, world_from_mesh);
        Ok(())
    }

    pub fn set_static_visible(&mut self, id: StaticMeshId, visible: bool) -> Result<()> {
        self.static_mut(id)?.visible = visible;
        Ok(())
    }

    pub fn set_static_color(&mut self, id: StaticMeshId, color: [f32; 4]) -> Result<()> {
        let ctx = self.ctx.clone();
        self.static_mut(id)?.set_color(&ctx, color);
        Ok(())
    }

    /// Paints (or, with `None`, removes) the contact heatmap on a static mesh.
    pub fn set_static_heat(&mut self, id: StaticMeshId, heat: Option<&SurfaceHeat>) -> Result<()> {
        let ctx = self.ctx.clone();
        self.static_mut(id)?.set_heat(&ctx, heat)
    }

    pub fn clear_static_meshes(&mut self) {
        self.statics.clear();
        self.static_generation += 1;
    }

    /// Replaces the point sprites (an empty slice draws none).
    pub fn set_points(&mut self, points: &[PointInstance]) {
        self.points.set_points(&self.ctx, points);
    }

    pub fn point_count(&self) -> u32 {
        self.points.count()
    }

    /// Encodes and submits one frame into `target` (a `width × height` view of
    /// `context().color_format`). Never waits for the GPU.
    pub fn render(
        &mut self,
        camera: &OrbitCamera,
        target: &wgpu::TextureView,
        width: u32,
        height: u32,
    ) -> Result<()> {
        if width == 0 || height == 0 {
            return Err(Error::invalid(format!("render target size {width}×{height}")));
        }
        if self.targets.as_ref().is_none_or(|t| t.width != width || t.height != height) {
            self.targets = Some(RenderTargets::new(&self.ctx, width, height));
        }
        let encode = self.ctx.shader_encodes_srgb();

        let mut occluders: Vec<Vec4> = Vec::new();
        for m in self.skinned.iter().filter(|m| m.visible) {
            occluders.extend(m.occluders());
        }
        for m in self.statics.iter().filter(|m| m.visible) {
            occluders.extend(m.occluders());
        }
        let occluder_count = match &self.ground_style {
            Some(style) => self.ground.prepare(&self.ctx, style, &occluders),
            None => 0,
        };

        let l = &self.lighting;
        let (right, up) = camera.right_up();
        let background_linear = srgba_to_linear(l.background);
        let frame = FrameUniforms {
            view_proj: camera.view_proj(width as f32 / height as f32),
            camera_position: camera.eye().extend(1.0),
            camera_right: right.extend(0.0),
            camera_up: up.extend(0.0),
            sun_direction: l.sun_direction.normalize_or(glam::Vec3::Y).extend(l.sun_intensity),
            sky_color: srgba_to_linear([l.sky_color[0], l.sky_color[1], l.sky_color[2], 1.0])
                .truncate()
                .extend(l.sky_intensity),
            bounce_color: srgba_to_linear([
                l.bounce_color[0],
                l.bounce_color[1],
                l.bounce_color[2],
                1.0,
            ])
            .truncate()
            .extend(l.bounce_intensity),
            background_color: background_linear,
            params: Vec4::new(
                if encode { 1.0 } else { 0.0 },
                self.ground_style.map_or(0.0, |g| g.height),
                occluder_count as f32,
                0.0,
            ),
        };
        self.ctx.queue.write_buffer(&self.frame.buffer, 0, bytemuck::bytes_of(&frame));

        // Clear values are linear for sRGB targets and already-encoded for plain UNORM ones.
        let clear = if encode { l.background } else { background_linear.to_array() };
        let clear = wgpu::Color {
            r: clear[0] as f64,
            g: clear[1] as f64,
            b: clear[2] as f64,
            a: clear[3] as f64,
        };

        let targets = self.targets.as_ref().expect("targets created above");
        let mut encoder = self
            .ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("giraf frame") });
        {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("main pass"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &targets.msaa_color,
                    depth_slice: None,
                    resolve_target: Some(target),
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(clear),
                        store: wgpu::StoreOp::Discard,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &targets.depth,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Discard,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_bind_group(0, &self.frame.bind_group, &[]);
            if self.ground_style.is_some() {
                self.ground.draw(&mut pass);
            }
            for m in &self.statics {
                m.draw(&mut pass, &self.static_renderer);
            }
            for m in &self.skinned {
                m.draw(&mut pass, &self.skinned_renderer);
            }
            self.points.draw(&mut pass);
        }
        self.ctx.queue.submit([encoder.finish()]);
        Ok(())
    }

    fn skinned_mut(&mut self, id: SkinnedMeshId) -> Result<&mut GpuSkinnedMesh> {
        if id.generation != self.skinned_generation {
            return Err(Error::invalid("stale skinned mesh id (meshes were cleared)"));
        }
        self.skinned.get_mut(id.index).ok_or_else(|| Error::invalid("unknown skinned mesh id"))
    }

    fn static_mut(&mut self, id: StaticMeshId) -> Result<&mut GpuStaticMesh> {
        if id.generation != self.static_generation {
            return Err(Error::invalid("stale static mesh id (meshes were cleared)"));
        }
        self.statics.get_mut(id.index).ok_or_else(|| Error::invalid("unknown static mesh id"))
    }
}
