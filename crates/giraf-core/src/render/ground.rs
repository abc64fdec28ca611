//! The ground plane (`shaders/ground.wgsl`): a disc at the ground height that fades into the
//! background, a faint grid, and soft contact shadows from occluder spheres that approximate the
//! body (one per dominant joint) and the objects (a coarse clustering of their vertices).

use glam::Vec4;

use super::context::{
    opaque_pipeline, srgba_to_linear, uniform_layout, RenderContext, UniformBinding,
};

/// Most occluder spheres the ground shader reads.
pub const MAX_OCCLUDERS: usize = 64;

/// How the ground looks.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GroundStyle {
    /// World y of the plane (m).
    pub height: f32,
    /// World xz centre of the disc.
    pub center: [f32; 2],
    /// Disc radius (m).
    pub radius: f32,
    /// Grid spacing (m); 0 disables the grid.
    pub grid_spacing: f32,
    /// sRGB albedo.
    pub color: [f32; 4],
}

impl Default for GroundStyle {
    fn default() -> Self {
        Self {
            height: 0.0,
            center: [0.0, 0.0],
            radius: 6.0,
            grid_spacing: 0.5,
            color: [0.78, 0.78, 0.76, 1.0],
        }
    }
}

/// Uniforms of the ground pass. Mirrors `GroundUniforms` in `shaders/ground.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
pub struct GroundUniforms {
    pub extent: Vec4,
    pub color: Vec4,
    pub occluders: [Vec4; MAX_OCCLUDERS],
}

#[derive(Debug)]
pub struct GroundRenderer {
    pipeline: wgpu::RenderPipeline,
    uniforms: UniformBinding,
}

impl GroundRenderer {
    pub fn new(ctx: &RenderContext, frame_layout: &wgpu::BindGroupLayout) -> Self {
        let module = ctx.shader("ground.wgsl", include_str!("../../../../shaders/ground.wgsl"));
        let layout = uniform_layout(ctx, "ground uniforms");
        let pipeline = opaque_pipeline(ctx, "ground", &module, &[frame_layout, &layout], &[], true);
        let uniforms = UniformBinding::new(
            ctx,
            "ground",
            &layout,
            std::mem::size_of::<GroundUniforms>() as u64,
        );
        Self { pipeline, uniforms }
    }

    /// Uploads the style and this frame's occluders; returns how many occluders were kept.
    pub fn prepare(&self, ctx: &RenderContext, style: &GroundStyle, occluders: &[Vec4]) -> u32 {
        let mut u = GroundUniforms {
            extent: Vec4::new(
                style.center[0],
                style.center[1],
                style.radius.max(0.01),
                style.grid_spacing.max(0.0),
            ),
            color: srgba_to_linear(style.color),
            occluders: [Vec4::ZERO; MAX_OCCLUDERS],
        };
        // Keep the occluders nearest the ground: they cast the darkest contact shadows.
        let mut sorted: Vec<Vec4> =
            occluders.iter().copied().filter(|s| s.is_finite() && s.w > 0.0).collect();
        sorted.sort_by(|a, b| (a.y - a.w).total_cmp(&(b.y - b.w)));
        let n = sorted.len().min(MAX_OCCLUDERS);
        u.occluders[..n].copy_from_slice(&sorted[..n]);
        ctx.queue.write_buffer(&self.uniforms.buffer, 0, bytemuck::bytes_of(&u));
        n as u32
    }

    pub fn draw<'a>(&'a self, pass: &mut wgpu::RenderPass<'a>) {
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(1, &self.uniforms.bind_group, &[]);
        pass.draw(0..6, 0..1);
    }
}
