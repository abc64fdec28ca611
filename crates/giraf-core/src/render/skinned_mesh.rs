//! Skinned meshes (the body): linear blend skinning in the vertex shader (`shaders/skinned_mesh.wgsl`)
//! from up to [`MAX_JOINTS`] world_from_bind matrices per frame.

use glam::{Mat4, Vec3, Vec4};

use super::context::{
    check_mesh, opaque_pipeline, srgba_to_linear, uniform_layout, RenderContext, UniformBinding,
};
use crate::{Error, Result};

/// Most joints one skinned mesh may use (the uniform array size in the shader).
pub const MAX_JOINTS: usize = 64;

/// A skinned triangle mesh in its bind (rest) pose, as plain data.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SkinnedMeshData {
    pub positions: Vec<[f32; 3]>,
    pub normals: Vec<[f32; 3]>,
    /// Up to four joint indices per vertex (< [`MAX_JOINTS`]).
    pub joints: Vec<[u16; 4]>,
    /// Matching weights; normalised in the shader.
    pub weights: Vec<[f32; 4]>,
    /// Triangle list.
    pub indices: Vec<u32>,
}

impl SkinnedMeshData {
    pub fn validate(&self) -> Result<()> {
        check_mesh(
            "skinned mesh",
            self.positions.len(),
            &[
                ("normals", self.normals.len()),
                ("joints", self.joints.len()),
                ("weights", self.weights.len()),
            ],
            &self.indices,
        )?;
        if let Some(j) = self.joints.iter().flatten().find(|&&j| j as usize >= MAX_JOINTS) {
            return Err(Error::invalid(format!(
                "skinned mesh: joint index {j} ≥ the renderer's limit {MAX_JOINTS}"
            )));
        }
        Ok(())
    }

    /// CPU linear blend skinning of the positions (for tests, bounds and occluders).
    pub fn skinned_positions(&self, world_from_bind: &[Mat4]) -> Vec<Vec3> {
        self.positions
            .iter()
            .zip(self.joints.iter().zip(&self.weights))
            .map(|(p, (j, w))| {
                let p = Vec3::from(*p).extend(1.0);
                let total: f32 = w.iter().map(|x| x.max(0.0)).sum();
                if total <= 1e-6 {
                    return world_from_bind.first().map_or(p.truncate(), |m| (*m * p).truncate());
                }
                let mut acc = Vec4::ZERO;
                for k in 0..4 {
                    let m = world_from_bind.get(j[k] as usize).copied().unwrap_or(Mat4::IDENTITY);
                    acc += (m * p) * (w[k].max(0.0) / total);
                }
                acc.truncate()
            })
            .collect()
    }
}

/// One vertex of a skinned mesh. Mirrors `VertexInput` in `shaders/skinned_mesh.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
pub struct SkinnedVertex {
    pub position: [f32; 3],
    pub normal: [f32; 3],
    pub joints: [u16; 4],
    pub weights: [f32; 4],
}

/// Per-mesh uniforms. Mirrors `SkinnedMeshUniforms` in `shaders/skinned_mesh.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
pub struct SkinnedMeshUniforms {
    /// Linear RGBA albedo.
    pub color: Vec4,
    /// x: number of valid matrices.
    pub counts: [u32; 4],
    pub world_from_bind: [Mat4; MAX_JOINTS],
}

/// The pipeline for skinned meshes.
#[derive(Debug)]
pub struct SkinnedMeshRenderer {
    pub pipeline: wgpu::RenderPipeline,
    pub mesh_layout: wgpu::BindGroupLayout,
}

impl SkinnedMeshRenderer {
    pub fn new(ctx: &RenderContext, frame_layout: &wgpu::BindGroupLayout) -> Self {
        let module =
            ctx.shader("skinned_mesh.wgsl", include_str!("../../../../shaders/skinned_mesh.wgsl"));
        let mesh_layout = uniform_layout(ctx, "skinned mesh uniforms");
        let attributes =
            wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Uint16x4, 3 => Float32x4];
        let pipeline = opaque_pipeline(
            ctx,
            "skinned mesh",
            &module,
            &[frame_layout, &mesh_layout],
            &[Some(wgpu::VertexBufferLayout {
                array_stride: std::mem::size_of::<SkinnedVertex>() as u64,
                step_mode: wgpu::VertexStepMode::Vertex,
                attributes: &attributes,
            })],
            true,
        );
        Self { pipeline, mesh_layout }
    }
}

/// A bind-space sphere around the vertices a joint dominates, used as a ground-shadow occluder.
#[derive(Clone, Copy, Debug)]
pub(crate) struct JointCluster {
    joint: u16,
    center_bind: Vec3,
    radius: f32,
}

/// A skinned mesh uploaded to the GPU.
#[derive(Debug)]
pub struct GpuSkinnedMesh {
    vertex_buffer: wgpu::Buffer,
    index_buffer: wgpu::Buffer,
    index_count: u32,
    uniforms: UniformBinding,
    state: SkinnedMeshUniforms,
    clusters: Vec<JointCluster>,
    pub visible: bool,
}

impl GpuSkinnedMesh {
    pub fn new(
        ctx: &RenderContext,
        renderer: &SkinnedMeshRenderer,
        data: &SkinnedMeshData,
        color: [f32; 4],
    ) -> Result<Self> {
        data.validate()?;
        let vertices: Vec<SkinnedVertex> = (0..data.positions.len())
            .map(|i| SkinnedVertex {
                position: data.positions[i],
                normal: data.normals[i],
                joints: data.joints[i],
                weights: data.weights[i],
            })
            .collect();
        let vertex_buffer = create_buffer(
            ctx,
            "skinned vertices",
            bytemuck::cast_slice(&vertices),
            wgpu::BufferUsages::VERTEX,
        );
        let index_buffer = create_buffer(
            ctx,
            "skinned indices",
            bytemuck::cast_slice(&data.indices),
            wgpu::BufferUsages::INDEX,
        );
        let uniforms = UniformBinding::new(
            ctx,
            "skinned mesh",
            &renderer.mesh_layout,
            std::mem::size_of::<SkinnedMeshUniforms>() as u64,
        );
        let state = SkinnedMeshUniforms {
            color: srgba_to_linear(color),
            counts: [MAX_JOINTS as u32, 0, 0, 0],
            world_from_bind: [Mat4::IDENTITY; MAX_JOINTS],
        };
        ctx.queue.write_buffer(&uniforms.buffer, 0, bytemuck::bytes_of(&state));
        Ok(Self {
            vertex_buffer,
            index_buffer,
            index_count: data.indices.len() as u32,
            uniforms,
            state,
            clusters: joint_clusters(data),
            visible: true,
        })
    }

    /// Sets this frame's skinning matrices (world_from_joint × joint_from_bind, one per joint).
    pub fn set_world_from_bind(
        &mut self,
        ctx: &RenderContext,
        world_from_bind: &[Mat4],
    ) -> Result<()> {
        if world_from_bind.len() > MAX_JOINTS {
            return Err(Error::invalid(format!(
                "{} skinning matrices exceed the renderer's limit of {MAX_JOINTS}",
                world_from_bind.len()
            )));
        }
        if !world_from_bind.iter().all(|m| m.is_finite()) {
            return Err(Error::invalid("skinning matrices contain NaN or infinity"));
        }
        self.state.world_from_bind = [Mat4::IDENTITY; MAX_JOINTS];
        self.state.world_from_bind[..world_from_bind.len()].copy_from_slice(world_from_bind);
        self.state.counts[0] = world_from_bind.len() as u32;
        ctx.queue.write_buffer(&self.uniforms.buffer, 0, bytemuck::bytes_of(&self.state));
        Ok(())
    }

    pub fn set_color(&mut self, ctx: &RenderContext, color: [f32; 4]) {
        self.state.color = srgba_to_linear(color);
        ctx.queue.write_buffer(&self.uniforms.buffer, 0, bytemuck::bytes_of(&self.state));
    }

    /// World-space occluder spheres for the ground's contact shadow, posed by the current matrices.
    pub fn occluders(&self) -> Vec<Vec4> {
        let count = self.state.counts[0] as usize;
        self.clusters
            .iter()
            .map(|c| {
                let m = if (c.joint as usize) < count {
                    self.state.world_from_bind[c.joint as usize]
                } else {
                    Mat4::IDENTITY
                };
                let scale = m.x_axis.truncate().length();
                m.transform_point3(c.center_bind).extend(c.radius * scale)
            })
            .collect()
    }

    pub fn draw<'a>(&'a self, pass: &mut wgpu::RenderPass<'a>, renderer: &'a SkinnedMeshRenderer) {
        if !self.visible || self.index_count == 0 {
            return;
        }
        pass.set_pipeline(&renderer.pipeline);
        pass.set_bind_group(1, &self.uniforms.bind_group, &[]);
        pass.set_vertex_buffer(0, self.vertex_buffer.slice(..));
        pass.set_index_buffer(self.index_buffer.slice(..), wgpu::IndexFormat::Uint32);
        pass.draw_indexed(0..self.index_count, 0, 0..1);
    }
}

pub(crate) fn create_buffer(
    ctx: &RenderContext,
    label: &str,
    contents: &[u8],
    usage: wgpu::BufferUsages,
) -> wgpu::Buffer {
    // Index/vertex buffers must be non-empty and 4-byte aligned in size.
    let size = (contents.len() as u64).max(4).next_multiple_of(4);
    let buffer = ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size,
        usage: usage | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let mut padded = contents.to_vec();
    padded.resize(size as usize, 0);
    ctx.queue.write_buffer(&buffer, 0, &padded);
    buffer
}

/// Groups vertices by their dominant joint; joints dominating fewer than 1.5% of the vertices
/// (fingers, face) are dropped. Each group becomes a bind-space sphere.
fn joint_clusters(data: &SkinnedMeshData) -> Vec<JointCluster> {
    let mut sums = vec![(Vec3::ZERO, 0usize); MAX_JOINTS];
    let dominant: Vec<u16> = data
        .joints
        .iter()
        .zip(&data.weights)
        .map(|(j, w)| {
            let k = (0..4).max_by(|&a, &b| w[a].total_cmp(&w[b])).unwrap_or(0);
            j[k]
        })
        .collect();
    for (p, &j) in data.positions.iter().zip(&dominant) {
        let s = &mut sums[j as usize];
        s.0 += Vec3::from(*p);
        s.1 += 1;
    }
    let min_count = (data.positions.len() as f32 * 0.015).ceil() as usize;
    let mut spread = vec![0f32; MAX_JOINTS];
    for (p, &j) in data.positions.iter().zip(&dominant) {
        let (sum, n) = sums[j as usize];
        let c = sum / n as f32;
        spread[j as usize] += (Vec3::from(*p) - c).length_squared();
    }
    (0..MAX_JOINTS)
        .filter(|&j| sums[j].1 >= min_count.max(1))
        .map(|j| {
            let (sum, n) = sums[j];
            JointCluster {
                joint: j as u16,
                center_bind: sum / n as f32,
                radius: (spread[j] / n as f32).sqrt().max(0.01),
            }
        })
        .collect()
}
