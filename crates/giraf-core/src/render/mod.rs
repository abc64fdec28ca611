//! The wgpu renderer: one code path for the headless native build and the browser canvas.
//!
//! It knows nothing about bodies or objects: callers hand it plain data —
//! [`SkinnedMeshData`] + per-frame skinning matrices (linear blend skinning runs in the vertex
//! shader), [`StaticMeshData`] + a model matrix per draw, [`PointInstance`] sprites — and an
//! [`OrbitCamera`]. One renderer per file (WGSL in `shaders/`, each `#[repr(C)]` uniform struct
//! names the shader struct it mirrors):
//!
//! - [`context`]: device/queue, MSAA + depth targets, per-frame uniforms and lighting
//! - [`skinned_mesh`], [`static_mesh`], [`points`], [`ground`]: the passes
//! - [`camera`]: the orbit camera; [`colormap`]: viridis/turbo for scalar fields
//! - [`renderer`]: the retained-mode [`Renderer`]; [`scene`]: one frame as data
//! - [`headless`]: offscreen render + readback (native); [`image`]: compare / PNG I/O
//!
//! Colours handed in are sRGB RGBA (like CSS); lighting is computed in linear space and the output
//! is sRGB-encoded (by the target format natively, by the shader on a browser canvas).
pub mod camera;
pub mod colormap;
pub mod context;
pub mod ground;
#[cfg(not(target_arch = "wasm32"))]
pub mod headless;
pub mod image;
pub mod points;
pub mod renderer;
pub mod scene;
pub mod skinned_mesh;
pub mod static_mesh;
#[cfg(test)]
mod tests;

pub use camera::OrbitCamera;
pub use colormap::{distance_color, turbo, viridis, Colormap};
pub use context::{Lighting, RenderContext};
pub use ground::GroundStyle;
#[cfg(not(target_arch = "wasm32"))]
pub use headless::{render_scene, render_to_rgba, HeadlessRenderer};
pub use image::{compare_images, ImageDiff, RgbaImage};
#[cfg(not(target_arch = "wasm32"))]
pub use image::{read_png, write_png};
pub use points::PointInstance;
pub use renderer::{Renderer, SkinnedMeshId, StaticMeshId};
pub use scene::{Scene, SkinnedMeshInstance, StaticMeshInstance};
pub use skinned_mesh::{SkinnedMeshData, MAX_JOINTS};
pub use static_mesh::{StaticMeshData, SurfaceHeat, MAX_HEAT_POINTS};
