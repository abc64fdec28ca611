//! Device, queue and render targets shared by every pass, plus the per-frame uniforms.
//!
//! The same [`RenderContext`] drives the headless native renderer (an offscreen texture read back
//! to RGBA) and the browser canvas (a `wgpu::Surface`); only how it is created differs.

use glam::{Mat4, Vec3, Vec4};

use crate::{Error, Result};

/// MSAA sample count of the main pass. 4× is required to be supported by every WebGPU adapter
/// for the formats we use, and lavapipe supports it too.
pub const SAMPLE_COUNT: u32 = 4;

/// Depth buffer format of the main pass.
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

/// The GPU objects every pass needs.
#[derive(Clone, Debug)]
pub struct RenderContext {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    /// Format of the texture the frame finally lands in (offscreen texture or canvas view).
    pub color_format: wgpu::TextureFormat,
    /// Adapter name and backend, for logs and error messages.
    pub adapter_info: String,
}

impl RenderContext {
    /// Requests an adapter and a device. Never blocks: on the web the returned future must be
    /// awaited from the browser's event loop; natively `pollster::block_on` it.
    ///
    /// `compatible_surface` is the canvas surface on the web, `None` for headless rendering.
    pub async fn new(
        instance: &wgpu::Instance,
        compatible_surface: Option<&wgpu::Surface<'_>>,
        color_format: Option<wgpu::TextureFormat>,
    ) -> Result<(Self, wgpu::Adapter)> {
        let adapter = instance
            .request_adapter(&wgpu::RequestAdapterOptions {
                power_preference: wgpu::PowerPreference::HighPerformance,
                force_fallback_adapter: false,
                compatible_surface,
                apply_limit_buckets: false,
            })
            .await
            .map_err(|e| {
                let hint = if cfg!(target_arch = "wasm32") {
                    "the browser exposes WebGPU but offers no adapter (GPU blocklisted or WebGPU \
                     disabled: see chrome://gpu, or start Chromium with --enable-unsafe-webgpu)"
                } else {
                    "install a Vulkan driver (e.g. Debian mesa-vulkan-drivers for the lavapipe \
                     software rasteriser)"
                };
                Error::Render(format!("no GPU adapter available ({e}); {hint}"))
            })?;
        let info = adapter.get_info();
        let name = if info.name.is_empty() { "unnamed adapter" } else { info.name.as_str() };
        let adapter_info = format!("{name} ({:?})", info.backend);
        // WebGL2 (the browser fallback) cannot meet the WebGPU downlevel limits; every pass fits
        // in WebGL2's (≤ 4 KiB uniform blocks, no storage buffers).
        let base_limits = if info.backend == wgpu::Backend::Gl {
            wgpu::Limits::downlevel_webgl2_defaults()
        } else {
            wgpu::Limits::downlevel_defaults()
        };
        let required_limits = base_limits.using_resolution(adapter.limits());
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("giraf renderer"),
                required_features: wgpu::Features::empty(),
                required_limits,
                experimental_features: wgpu::ExperimentalFeatures::disabled(),
                memory_hints: wgpu::MemoryHints::Performance,
                trace: wgpu::Trace::Off,
            })
            .await
            .map_err(|e| {
                Error::Render(format!("could not open a device on {adapter_info}: {e}"))
            })?;
        let color_format = color_format.unwrap_or(wgpu::TextureFormat::Rgba8UnormSrgb);
        Ok((Self { device, queue, color_format, adapter_info }, adapter))
    }

    /// Compiles a pass shader: `frame.wgsl` (shared uniforms and lighting) + the pass's own source.
    pub fn shader(&self, label: &str, pass_source: &str) -> wgpu::ShaderModule {
        let source = format!("{}\n{}", FRAME_WGSL, pass_source);
        self.device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(label),
            source: wgpu::ShaderSource::Wgsl(source.into()),
        })
    }

    /// Whether the fragment shaders must encode linear → sRGB themselves.
    pub fn shader_encodes_srgb(&self) -> bool {
        !self.color_format.is_srgb()
    }
}

/// Shared WGSL prepended to every pass.
pub const FRAME_WGSL: &str = include_str!("../../../../shaders/frame.wgsl");

/// Per-frame uniforms. Mirrors `FrameUniforms` in `shaders/frame.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
pub struct FrameUniforms {
    pub view_proj: Mat4,
    pub camera_position: Vec4,
    pub camera_right: Vec4,
    pub camera_up: Vec4,
    pub sun_direction: Vec4,
    pub sky_color: Vec4,
    pub bounce_color: Vec4,
    pub background_color: Vec4,
    /// x: shader encodes sRGB, y: ground height, z: occluder count, w: unused.
    pub params: Vec4,
}

/// Lighting and backdrop of a frame. Colours are sRGB (like CSS), converted to linear on upload.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lighting {
    /// Unit direction from the surface towards the sun (world space, y up).
    pub sun_direction: Vec3,
    /// Sun intensity multiplier.
    pub sun_intensity: f32,
    /// Sky colour of the hemisphere light (sRGB) and its intensity.
    pub sky_color: [f32; 3],
    pub sky_intensity: f32,
    /// Ground bounce colour of the hemisphere light (sRGB) and its intensity.
    pub bounce_color: [f32; 3],
    pub bounce_intensity: f32,
    /// Clear colour (sRGB RGBA).
    pub background: [f32; 4],
}

impl Default for Lighting {
    fn default() -> Self {
        Self {
            sun_direction: Vec3::new(0.35, 1.0, 0.55).normalize(),
            sun_intensity: 0.75,
            sky_color: [0.85, 0.9, 1.0],
            sky_intensity: 0.55,
            bounce_color: [0.55, 0.5, 0.45],
            bounce_intensity: 0.3,
            background: [0.93, 0.94, 0.96, 1.0],
        }
    }
}

/// sRGB-encoded component → linear.
pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// sRGB RGBA (alpha linear) → linear RGBA.
pub fn srgba_to_linear(c: [f32; 4]) -> Vec4 {
    Vec4::new(srgb_to_linear(c[0]), srgb_to_linear(c[1]), srgb_to_linear(c[2]), c[3])
}

/// The multisampled colour and depth attachments, recreated when the output size changes.
#[derive(Debug)]
pub struct RenderTargets {
    pub width: u32,
    pub height: u32,
    pub msaa_color: wgpu::TextureView,
    pub depth: wgpu::TextureView,
}

impl RenderTargets {
    pub fn new(ctx: &RenderContext, width: u32, height: u32) -> Self {
        let size = wgpu::Extent3d { width, height, depth_or_array_layers: 1 };
        let msaa = ctx.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("msaa color"),
            size,
            mip_level_count: 1,
            sample_count: SAMPLE_COUNT,
            dimension: wgpu::TextureDimension::D2,
            format: ctx.color_format,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            view_formats: &[],
        });
        let depth = ctx.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("depth"),
            size,
            mip_level_count: 1,
            sample_count: SAMPLE_COUNT,
            dimension: wgpu::TextureDimension::D2,
            format: DEPTH_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            view_formats: &[],
        });
        Self {
            width,
            height,
            msaa_color: msaa.create_view(&wgpu::TextureViewDescriptor::default()),
            depth: depth.create_view(&wgpu::TextureViewDescriptor::default()),
        }
    }
}

/// A uniform buffer with its bind group (one binding, visible to vertex and fragment stages).
#[derive(Debug)]
pub struct UniformBinding {
    pub buffer: wgpu::Buffer,
    pub bind_group: wgpu::BindGroup,
}

impl UniformBinding {
    pub fn new(
        ctx: &RenderContext,
        label: &str,
        layout: &wgpu::BindGroupLayout,
        size: u64,
    ) -> Self {
        let buffer = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bind_group = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(label),
            layout,
            entries: &[wgpu::BindGroupEntry { binding: 0, resource: buffer.as_entire_binding() }],
        });
        Self { buffer, bind_group }
    }
}

/// Layout of a bind group with one uniform buffer at binding 0.
pub fn uniform_layout(ctx: &RenderContext, label: &str) -> wgpu::BindGroupLayout {
    ctx.device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some(label),
        entries: &[wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        }],
    })
}

/// Pipeline state shared by the opaque passes: MSAA, depth test, back-face culling off
/// (part meshes are thin and seen from both sides).
pub fn opaque_pipeline(
    ctx: &RenderContext,
    label: &str,
    module: &wgpu::ShaderModule,
    layouts: &[&wgpu::BindGroupLayout],
    vertex_buffers: &[Option<wgpu::VertexBufferLayout<'_>>],
    depth_write: bool,
) -> wgpu::RenderPipeline {
    let layouts: Vec<Option<&wgpu::BindGroupLayout>> = layouts.iter().map(|l| Some(*l)).collect();
    let layout = ctx.device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some(label),
        bind_group_layouts: &layouts,
        immediate_size: 0,
    });
    ctx.device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some(label),
        layout: Some(&layout),
        vertex: wgpu::VertexState {
            module,
            entry_point: Some("vs_main"),
            compilation_options: Default::default(),
            buffers: vertex_buffers,
        },
        primitive: wgpu::PrimitiveState {
            topology: wgpu::PrimitiveTopology::TriangleList,
            cull_mode: None,
            ..Default::default()
        },
        depth_stencil: Some(wgpu::DepthStencilState {
            format: DEPTH_FORMAT,
            depth_write_enabled: Some(depth_write),
            depth_compare: Some(wgpu::CompareFunction::LessEqual),
            stencil: Default::default(),
            bias: Default::default(),
        }),
        multisample: wgpu::MultisampleState {
            count: SAMPLE_COUNT,
            mask: !0,
            alpha_to_coverage_enabled: false,
        },
        fragment: Some(wgpu::FragmentState {
            module,
            entry_point: Some("fs_main"),
            compilation_options: Default::default(),
            targets: &[Some(wgpu::ColorTargetState {
                format: ctx.color_format,
                blend: Some(wgpu::BlendState::ALPHA_BLENDING),
                write_mask: wgpu::ColorWrites::ALL,
            })],
        }),
        multiview_mask: None,
        cache: None,
    })
}

/// Error for a mesh whose buffers disagree in length or whose indices run past the vertices.
pub(crate) fn check_mesh(
    what: &str,
    vertex_count: usize,
    lengths: &[(&str, usize)],
    indices: &[u32],
) -> Result<()> {
    if vertex_count == 0 {
        return Err(Error::invalid(format!("{what}: mesh has no vertices")));
    }
    for (name, len) in lengths {
        if *len != vertex_count {
            return Err(Error::invalid(format!(
                "{what}: {name} has {len} entries but there are {vertex_count} positions"
            )));
        }
    }
    if !indices.len().is_multiple_of(3) {
        return Err(Error::invalid(format!(
            "{what}: index count {} is not a multiple of 3",
            indices.len()
        )));
    }
    if let Some(bad) = indices.iter().find(|&&i| i as usize >= vertex_count) {
        return Err(Error::invalid(format!(
            "{what}: index {bad} out of range for {vertex_count} vertices"
        )));
    }
    Ok(())
}
