//! Point sprites: camera-facing discs, one instanced quad per point (`shaders/points.wgsl`).
//! Used for the BPS basis points coloured by distance (the contact-field view).

use super::context::{opaque_pipeline, srgb_to_linear, RenderContext};

/// One point as the caller describes it. Colours are sRGB RGBA (e.g. from [`super::colormap`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointInstance {
    /// World position (m).
    pub position: [f32; 3],
    /// sRGB RGBA.
    pub color: [f32; 4],
    /// Disc diameter (m).
    pub size: f32,
}

/// One instance as the GPU reads it. Mirrors `InstanceInput` in `shaders/points.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
pub struct GpuPointInstance {
    pub position: [f32; 3],
    pub size: f32,
    /// Linear RGBA.
    pub color: [f32; 4],
}

impl From<&PointInstance> for GpuPointInstance {
    fn from(p: &PointInstance) -> Self {
        let c = p.color;
        Self {
            position: p.position,
            size: p.size.max(0.0),
            color: [srgb_to_linear(c[0]), srgb_to_linear(c[1]), srgb_to_linear(c[2]), c[3]],
        }
    }
}

/// The pipeline and the (growable) instance buffer.
#[derive(Debug)]
pub struct PointRenderer {
    pipeline: wgpu::RenderPipeline,
    instances: Option<wgpu::Buffer>,
    capacity: usize,
    count: u32,
}

impl PointRenderer {
    pub fn new(ctx: &RenderContext, frame_layout: &wgpu::BindGroupLayout) -> Self {
        let module = ctx.shader("points.wgsl", include_str!("../../../../shaders/points.wgsl"));
        let attributes = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32, 2 => Float32x4];
        let pipeline = opaque_pipeline(
            ctx,
            "points",
            &module,
            &[frame_layout],
            &[Some(wgpu::VertexBufferLayout {
                array_stride: std::mem::size_of::<GpuPointInstance>() as u64,
                step_mode: wgpu::VertexStepMode::Instance,
                attributes: &attributes,
            })],
            true,
        );
        Self { pipeline, instances: None, capacity: 0, count: 0 }
    }

    /// Replaces the point set (an empty slice hides the points).
    pub fn set_points(&mut self, ctx: &RenderContext, points: &[PointInstance]) {
        let gpu: Vec<GpuPointInstance> = points
            .iter()
            .filter(|p| p.position.iter().all(|x| x.is_finite()))
            .map(Into::into)
            .collect();
        self.count = gpu.len() as u32;
        if gpu.is_empty() {
            return;
        }
        if gpu.len() > self.capacity || self.instances.is_none() {
            self.capacity = gpu.len().next_power_of_two();
            self.instances = Some(ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("point instances"),
                size: (self.capacity * std::mem::size_of::<GpuPointInstance>()) as u64,
                usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }));
        }
        if let Some(buffer) = &self.instances {
            ctx.queue.write_buffer(buffer, 0, bytemuck::cast_slice(&gpu));
        }
    }

    pub fn count(&self) -> u32 {
        self.count
    }

    pub fn draw<'a>(&'a self, pass: &mut wgpu::RenderPass<'a>) {
        let Some(buffer) = &self.instances else { return };
        if self.count == 0 {
            return;
        }
        pass.set_pipeline(&self.pipeline);
        pass.set_vertex_buffer(0, buffer.slice(..));
        pass.draw(0..6, 0..self.count);
    }
}
