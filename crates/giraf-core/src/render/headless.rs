//! Headless native rendering: an offscreen sRGB texture read back to RGBA8 (Vulkan; lavapipe
//! works as a software rasteriser where there is no GPU).

use super::camera::OrbitCamera;
use super::context::RenderContext;
use super::image::RgbaImage;
use super::renderer::Renderer;
use super::scene::Scene;
use crate::{Error, Result};

/// Offscreen colour format: sRGB so the hardware encodes.
pub const HEADLESS_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;

/// A [`Renderer`] with an offscreen target and a readback buffer.
#[derive(Debug)]
pub struct HeadlessRenderer {
    pub renderer: Renderer,
    width: u32,
    height: u32,
    texture: wgpu::Texture,
    view: wgpu::TextureView,
    readback: wgpu::Buffer,
    padded_row_bytes: u32,
}

impl HeadlessRenderer {
    /// Opens a device on the first adapter found (backends from `WGPU_BACKEND`, default Vulkan)
    /// and allocates a `width × height` target. Blocks the calling thread (native only).
    pub fn new(width: u32, height: u32) -> Result<Self> {
        pollster::block_on(Self::new_async(width, height))
    }

    pub async fn new_async(width: u32, height: u32) -> Result<Self> {
        check_size(width, height)?;
        let instance =
            wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let (ctx, _adapter) = RenderContext::new(&instance, None, Some(HEADLESS_FORMAT)).await?;
        log::info!("headless renderer on {}", ctx.adapter_info);
        let renderer = Renderer::new(ctx);
        let (texture, view, readback, padded_row_bytes) =
            allocate(renderer.context(), width, height);
        Ok(Self { renderer, width, height, texture, view, readback, padded_row_bytes })
    }

    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    pub fn resize(&mut self, width: u32, height: u32) -> Result<()> {
        check_size(width, height)?;
        if (width, height) != (self.width, self.height) {
            let (texture, view, readback, padded) =
                allocate(self.renderer.context(), width, height);
            (self.texture, self.view, self.readback, self.padded_row_bytes) =
                (texture, view, readback, padded);
            (self.width, self.height) = (width, height);
        }
        Ok(())
    }

    /// Renders one frame and reads it back (blocks until the GPU is done).
    pub fn render(&mut self, camera: &OrbitCamera) -> Result<RgbaImage> {
        self.renderer.render(camera, &self.view, self.width, self.height)?;
        let ctx = self.renderer.context().clone();
        let mut encoder = ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("readback") });
        encoder.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture: &self.texture,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer: &self.readback,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(self.padded_row_bytes),
                    rows_per_image: Some(self.height),
                },
            },
            wgpu::Extent3d { width: self.width, height: self.height, depth_or_array_layers: 1 },
        );
        ctx.queue.submit([encoder.finish()]);

        let (tx, rx) = std::sync::mpsc::channel();
        self.readback.slice(..).map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        ctx.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| Error::Render(format!("waiting for the GPU: {e}")))?;
        rx.recv()
            .map_err(|_| Error::Render("readback callback never ran".into()))?
            .map_err(|e| Error::Render(format!("mapping the readback buffer: {e}")))?;
        let row = (self.width * 4) as usize;
        let mut pixels = Vec::with_capacity(row * self.height as usize);
        {
            let mapped = self
                .readback
                .slice(..)
                .get_mapped_range()
                .map_err(|e| Error::Render(format!("reading the mapped buffer: {e:?}")))?;
            for y in 0..self.height as usize {
                let start = y * self.padded_row_bytes as usize;
                pixels.extend_from_slice(&mapped[start..start + row]);
            }
        }
        self.readback.unmap();
        RgbaImage::new(self.width, self.height, pixels)
    }
}

/// Renders `scene` into a fresh `width × height` RGBA8 image (rows top to bottom).
/// Errors with [`Error::Render`] when no GPU adapter (not even lavapipe) is available.
pub fn render_to_rgba(scene: &Scene, width: u32, height: u32) -> Result<Vec<u8>> {
    Ok(render_scene(scene, width, height)?.pixels)
}

/// [`render_to_rgba`] returning the sized image.
pub fn render_scene(scene: &Scene, width: u32, height: u32) -> Result<RgbaImage> {
    let mut headless = HeadlessRenderer::new(width, height)?;
    scene.upload(&mut headless.renderer)?;
    headless.render(&scene.camera)
}

fn check_size(width: u32, height: u32) -> Result<()> {
    if width == 0 || height == 0 || width > 8192 || height > 8192 {
        return Err(Error::invalid(format!(
            "image size {width}×{height} (each side must be 1..=8192)"
        )));
    }
    Ok(())
}

fn allocate(
    ctx: &RenderContext,
    width: u32,
    height: u32,
) -> (wgpu::Texture, wgpu::TextureView, wgpu::Buffer, u32) {
    let texture = ctx.device.create_texture(&wgpu::TextureDescriptor {
        label: Some("headless target"),
        size: wgpu::Extent3d { width, height, depth_or_array_layers: 1 },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: HEADLESS_FORMAT,
        usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
        view_formats: &[],
    });
    let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
    let padded = (width * 4).next_multiple_of(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT);
    let readback = ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("headless readback"),
        size: padded as u64 * height as u64,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    (texture, view, readback, padded)
}
