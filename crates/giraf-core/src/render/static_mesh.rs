//! Rigid meshes (object base and movable parts) with a per-draw model matrix
//! (`shaders/static_mesh.wgsl`).

use glam::{Mat4, Vec3, Vec4};

use super::context::{
    check_mesh, opaque_pipeline, srgba_to_linear, uniform_layout, RenderContext, UniformBinding,
};
use super::skinned_mesh::create_buffer;
use crate::Result;

/// A rigid triangle mesh as plain data.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StaticMeshData {
    pub positions: Vec<[f32; 3]>,
    pub normals: Vec<[f32; 3]>,
    /// Triangle list.
    pub indices: Vec<u32>,
    /// sRGB RGBA albedo.
    pub color: [f32; 4],
}

impl StaticMeshData {
    pub fn validate(&self) -> Result<()> {
        check_mesh(
            "static mesh",
            self.positions.len(),
            &[("normals", self.normals.len())],
            &self.indices,
        )
    }

    /// Builds the mesh from positions and triangles, computing area-weighted vertex normals.
    pub fn from_triangles(
        positions: Vec<[f32; 3]>,
        triangles: &[[u32; 3]],
        color: [f32; 4],
    ) -> Self {
        let normals = vertex_normals(&positions, triangles);
        Self { positions, normals, indices: triangles.iter().flatten().copied().collect(), color }
    }

    /// Builds a flat-shaded mesh: every triangle gets its own three vertices carrying its face
    /// normal (right for the boxy procedural objects, whose shared corner vertices would
    /// otherwise average the normals of perpendicular faces).
    pub fn flat_shaded(positions: &[[f32; 3]], triangles: &[[u32; 3]], color: [f32; 4]) -> Self {
        let mut out = Self { color, ..Default::default() };
        for t in triangles {
            let [a, b, c] = t.map(|i| Vec3::from(positions[i as usize]));
            let n = (b - a).cross(c - a).try_normalize().unwrap_or(Vec3::Y).to_array();
            for p in [a, b, c] {
                out.indices.push(out.positions.len() as u32);
                out.positions.push(p.to_array());
                out.normals.push(n);
            }
        }
        out
    }

    /// An axis-aligned box with flat-shaded faces (24 vertices).
    pub fn cuboid(min: Vec3, max: Vec3, color: [f32; 4]) -> Self {
        let mut positions = Vec::with_capacity(24);
        let mut normals = Vec::with_capacity(24);
        let mut indices = Vec::with_capacity(36);
        let c = |x: bool, y: bool, z: bool| {
            [
                if x { max.x } else { min.x },
                if y { max.y } else { min.y },
                if z { max.z } else { min.z },
            ]
        };
        // (normal, four corners counter-clockwise seen from outside)
        let faces: [([f32; 3], [[bool; 3]; 4]); 6] = [
            (
                [1., 0., 0.],
                [
                    [true, false, false],
                    [true, true, false],
                    [true, true, true],
                    [true, false, true],
                ],
            ),
            (
                [-1., 0., 0.],
                [
                    [false, false, true],
                    [false, true, true],
                    [false, true, false],
                    [false, false, false],
                ],
            ),
            (
                [0., 1., 0.],
                [
                    [false, true, false],
                    [false, true, true],
                    [true, true, true],
                    [true, true, false],
                ],
            ),
            (
                [0., -1., 0.],
                [
                    [false, false, true],
                    [false, false, false],
                    [true, false, false],
                    [true, false, true],
                ],
            ),
            (
                [0., 0., 1.],
                [
                    [false, false, true],
                    [true, false, true],
                    [true, true, true],
                    [false, true, true],
                ],
            ),
            (
                [0., 0., -1.],
                [
                    [true, false, false],
                    [false, false, false],
                    [false, true, false],
                    [true, true, false],
                ],
            ),
        ];
        for (n, corners) in faces {
            let base = positions.len() as u32;
            for k in corners {
                positions.push(c(k[0], k[1], k[2]));
                normals.push(n);
            }
            indices.extend_from_slice(&[base, base + 1, base + 2, base, base + 2, base + 3]);
        }
        Self { positions, normals, indices, color }
    }

    /// Axis-aligned bounds of the positions.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        self.positions.iter().fold((Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)), |(lo, hi), p| {
            (lo.min(Vec3::from(*p)), hi.max(Vec3::from(*p)))
        })
    }
}

/// Area-weighted vertex normals (zero-area fans fall back to +y).
pub fn vertex_normals(positions: &[[f32; 3]], triangles: &[[u32; 3]]) -> Vec<[f32; 3]> {
    let mut acc = vec![Vec3::ZERO; positions.len()];
    for t in triangles {
        let [a, b, c] = t.map(|i| Vec3::from(positions[i as usize]));
        let n = (b - a).cross(c - a);
        for &i in t {
            acc[i as usize] += n;
        }
    }
    acc.into_iter().map(|n| n.try_normalize().unwrap_or(Vec3::Y).to_array()).collect()
}

/// At most this many heat points per mesh: the 12 hand effectors of one frame, or the contact
/// spots a whole clip left on the part (`demo_scene::ClipContactHeat`).
pub const MAX_HEAT_POINTS: usize = 64;

/// The contact heatmap painted on a mesh: the surface glows where it lies within `radius_m` of
/// one of `points` (world space; at most [`MAX_HEAT_POINTS`]), computed per fragment. Each point
/// glows up to its weight (`weights[i]` in (0, 1]; empty: all 1), so a spot the hand rested on
/// for the whole clip reads hotter than one it brushed once.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SurfaceHeat {
    pub points: Vec<Vec3>,
    pub weights: Vec<f32>,
    pub radius_m: f32,
}

/// One vertex of a static mesh. Mirrors `VertexInput` in `shaders/static_mesh.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
pub struct StaticVertex {
    pub position: [f32; 3],
    pub normal: [f32; 3],
}

/// Per-draw uniforms. Mirrors `StaticMeshUniforms` in `shaders/static_mesh.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
pub struct StaticMeshUniforms {
    pub world_from_mesh: Mat4,
    pub normal_from_mesh: Mat4,
    /// Linear RGBA albedo.
    pub color: Vec4,
    /// x: heat points in use, y: their radius (m), z: 1 = paint the heatmap (0: plain albedo).
    /// `heat_points[i]`: xyz world position, w its weight.
    pub heat: Vec4,
    pub heat_points: [Vec4; MAX_HEAT_POINTS],
}

/// The pipeline for static meshes.
#[derive(Debug)]
pub struct StaticMeshRenderer {
    pub pipeline: wgpu::RenderPipeline,
    pub mesh_layout: wgpu::BindGroupLayout,
}

impl StaticMeshRenderer {
    pub fn new(ctx: &RenderContext, frame_layout: &wgpu::BindGroupLayout) -> Self {
        let module =
            ctx.shader("static_mesh.wgsl", include_str!("../../../../shaders/static_mesh.wgsl"));
        let mesh_layout = uniform_layout(ctx, "static mesh uniforms");
        let attributes = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3];
        let pipeline = opaque_pipeline(
            ctx,
            "static mesh",
            &module,
            &[frame_layout, &mesh_layout],
            &[Some(wgpu::VertexBufferLayout {
                array_stride: std::mem::size_of::<StaticVertex>() as u64,
                step_mode: wgpu::VertexStepMode::Vertex,
                attributes: &attributes,
            })],
            true,
        );
        Self { pipeline, mesh_layout }
    }
}

/// A static mesh uploaded to the GPU, with its current model matrix.
#[derive(Debug)]
pub struct GpuStaticMesh {
    vertex_buffer: wgpu::Buffer,
    index_buffer: wgpu::Buffer,
    index_count: u32,
    uniforms: UniformBinding,
    state: StaticMeshUniforms,
    /// Mesh-space occluder spheres (a coarse 2×2×2 clustering of the vertices).
    occluders_mesh: Vec<Vec4>,
    pub visible: bool,
}

impl GpuStaticMesh {
    pub fn new(
        ctx: &RenderContext,
        renderer: &StaticMeshRenderer,
        data: &StaticMeshData,
    ) -> Result<Self> {
        data.validate()?;
        let vertices: Vec<StaticVertex> = data
            .positions
            .iter()
            .zip(&data.normals)
            .map(|(p, n)| StaticVertex { position: *p, normal: *n })
            .collect();
        let vertex_buffer = create_buffer(
            ctx,
            "static vertices",
            bytemuck::cast_slice(&vertices),
            wgpu::BufferUsages::VERTEX,
        );
        let index_buffer = create_buffer(
            ctx,
            "static indices",
            bytemuck::cast_slice(&data.indices),
            wgpu::BufferUsages::INDEX,
        );
        let uniforms = UniformBinding::new(
            ctx,
            "static mesh",
            &renderer.mesh_layout,
            std::mem::size_of::<StaticMeshUniforms>() as u64,
        );
        let mut mesh = Self {
            vertex_buffer,
            index_buffer,
            index_count: data.indices.len() as u32,
            uniforms,
            state: StaticMeshUniforms {
                world_from_mesh: Mat4::IDENTITY,
                normal_from_mesh: Mat4::IDENTITY,
                color: srgba_to_linear(data.color),
                heat: Vec4::ZERO,
                heat_points: [Vec4::ZERO; MAX_HEAT_POINTS],
            },
            occluders_mesh: box_clusters(data),
            visible: true,
        };
        mesh.set_world_from_mesh(ctx, Mat4::IDENTITY);
        Ok(mesh)
    }

    pub fn set_world_from_mesh(&mut self, ctx: &RenderContext, world_from_mesh: Mat4) {
        let world_from_mesh =
            if world_from_mesh.is_finite() { world_from_mesh } else { Mat4::IDENTITY };
        self.state.world_from_mesh = world_from_mesh;
        let normal = world_from_mesh.inverse().transpose();
        self.state.normal_from_mesh = if normal.is_finite() { normal } else { Mat4::IDENTITY };
        ctx.queue.write_buffer(&self.uniforms.buffer, 0, bytemuck::bytes_of(&self.state));
    }

    pub fn world_from_mesh(&self) -> Mat4 {
        self.state.world_from_mesh
    }

    pub fn set_color(&mut self, ctx: &RenderContext, color: [f32; 4]) {
        self.state.color = srgba_to_linear(color);
        ctx.queue.write_buffer(&self.uniforms.buffer, 0, bytemuck::bytes_of(&self.state));
    }

    /// Paints the contact heatmap (`None`: the plain albedo; no points: the cold colour all
    /// over, "no hand near"). Non-finite points and those beyond [`MAX_HEAT_POINTS`] are an
    /// error, not silently dropped.
    pub fn set_heat(&mut self, ctx: &RenderContext, heat: Option<&SurfaceHeat>) -> Result<()> {
        self.state.heat = Vec4::ZERO;
        self.state.heat_points = [Vec4::ZERO; MAX_HEAT_POINTS];
        if let Some(h) = heat {
            if h.points.len() > MAX_HEAT_POINTS
                || !h.points.iter().all(|p| p.is_finite())
                || !(h.radius_m.is_finite() && h.radius_m > 0.0)
                || !(h.weights.is_empty() || h.weights.len() == h.points.len())
                || !h.weights.iter().all(|w| w.is_finite() && *w > 0.0 && *w <= 1.0)
            {
                return Err(crate::Error::invalid(format!(
                    "surface heat needs at most {MAX_HEAT_POINTS} finite points, one weight in (0, 1] per point or none, and a positive radius (got {} points, {} weights, radius {})",
                    h.points.len(),
                    h.weights.len(),
                    h.radius_m
                )));
            }
            for (i, (slot, p)) in self.state.heat_points.iter_mut().zip(&h.points).enumerate() {
                *slot = p.extend(h.weights.get(i).copied().unwrap_or(1.0));
            }
            self.state.heat = Vec4::new(h.points.len() as f32, h.radius_m, 1.0, 0.0);
        }
        ctx.queue.write_buffer(&self.uniforms.buffer, 0, bytemuck::bytes_of(&self.state));
        Ok(())
    }

    /// World-space occluder spheres for the ground's contact shadow.
    pub fn occluders(&self) -> Vec<Vec4> {
        let m = self.state.world_from_mesh;
        let scale = m
            .x_axis
            .truncate()
            .length()
            .max(m.y_axis.truncate().length())
            .max(m.z_axis.truncate().length());
        self.occluders_mesh
            .iter()
            .map(|s| m.transform_point3(s.truncate()).extend(s.w * scale))
            .collect()
    }

    pub fn draw<'a>(&'a self, pass: &mut wgpu::RenderPass<'a>, renderer: &'a StaticMeshRenderer) {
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

/// Splits the bounds into 2×2×2 cells; each non-empty cell becomes a sphere at the centroid of
/// its vertices, sized to the cell.
fn box_clusters(data: &StaticMeshData) -> Vec<Vec4> {
    let (lo, hi) = data.bounds();
    let size = (hi - lo).max(Vec3::splat(1e-4));
    let mut cells = [(Vec3::ZERO, 0usize); 8];
    for p in &data.positions {
        let t = ((Vec3::from(*p) - lo) / size).clamp(Vec3::ZERO, Vec3::splat(0.999));
        let k = (t.x * 2.0) as usize + 2 * (t.y * 2.0) as usize + 4 * (t.z * 2.0) as usize;
        cells[k].0 += Vec3::from(*p);
        cells[k].1 += 1;
    }
    let radius = 0.35 * size.min_element().max(0.25 * size.max_element());
    cells.iter().filter(|c| c.1 > 0).map(|(s, n)| (*s / *n as f32).extend(radius)).collect()
}
