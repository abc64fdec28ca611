//! The wasm-bindgen face of the crate, nothing else: a `GirafViewer` that owns a WebGPU canvas
//! renderer and turns the body/object GLBs the page fetched into renderer data.
//!
//! The page owns fetching (bytes in, never URLs). Nothing here blocks or reads the GPU back:
//! adapter/device creation is awaited, rendering only encodes and submits.

use glam::{Mat4, Vec3};
use wasm_bindgen::prelude::*;
use web_sys::HtmlCanvasElement;

use crate::body::Body;
use crate::demo_scene::{self, LoadedObject, BODY_COLOR, DISTANCE_COLORMAP};
use crate::features::bps::BpsConfig;
use crate::generate::request::UPLOAD_PREFIX;
use crate::object::{ArticulatedObject, JointKind};
use crate::render::{OrbitCamera, RenderContext, Renderer, SkinnedMeshId, StaticMeshId};

/// BPS basis points drawn (the paper's K).
const BPS_POINTS: usize = 1024;
const ORBIT_RADIANS_PER_PIXEL: f32 = 0.008;

fn js_err(e: impl std::fmt::Display) -> JsError {
    JsError::new(&e.to_string())
}

/// The share-link fragment (`r=…`, without `#`) of a request JSON; refuses an invalid request.
#[wasm_bindgen]
pub fn share_fragment(request_json: &str) -> Result<String, JsError> {
    Ok(crate::generate::Request::parse(request_json.as_bytes(), "request").map_err(js_err)?.share_fragment())
}

/// The request JSON of a share-link fragment (this form or the older `prompt=…&x=…` one);
/// a malformed or out-of-range link is refused with the field named.
#[wasm_bindgen]
pub fn request_from_share_fragment(fragment: &str) -> Result<String, JsError> {
    let r = crate::generate::Request::from_share_fragment(fragment).map_err(js_err)?;
    serde_json::to_string(&r).map_err(js_err)
}

#[wasm_bindgen(start)]
pub fn start() {
    console_error_panic_hook::set_once();
}

/// The loaded body: its rest mesh on the GPU and its rest skinning matrices.
struct BodyState {
    body: Body,
    id: SkinnedMeshId,
    rest_world_from_bind: Vec<Mat4>,
}

/// The loaded object (with the dynamic BPS of its primary part) and its meshes on the GPU, in
/// the order of [`LoadedObject::static_meshes`].
struct ObjectState {
    loaded: LoadedObject,
    meshes: Vec<StaticMeshId>,
    /// Joint value of the primary part (radians or metres).
    state: f32,
}

#[wasm_bindgen]
pub struct GirafViewer {
    surface: wgpu::Surface<'static>,
    config: wgpu::SurfaceConfiguration,
    renderer: Renderer,
    camera: OrbitCamera,
    body: Option<BodyState>,
    object: Option<ObjectState>,
    show_points: bool,
    show_body: bool,
    frames: u32,
    /// What the basis points show, and the hand effectors of the clip frame shown (world).
    contact_view: demo_scene::ContactView,
    hands: Option<[Vec3; crate::skeleton::NUM_HAND_EFFECTORS]>,
    /// Set by wgpu's device-lost callback: why the GPU device went away. After that every
    /// render fails with it, and the page builds a new viewer.
    lost: std::sync::Arc<std::sync::Mutex<Option<String>>>,
    /// Where the shown clip's body goes (see [`GirafViewer::frame_clip`]); replaces the rest
    /// body in the framing until another object is loaded.
    clip_bounds: Option<(Vec3, Vec3)>,
}

/// Half the size of the box around the pelvis that holds a standing body (metres).
const CLIP_BODY_PAD: Vec3 = Vec3::new(0.5, 1.0, 0.5);

#[wasm_bindgen]
impl GirafViewer {
    /// Creates the viewer on a canvas. `backend`: "webgpu", or "webgl" (WebGL2) where the
    /// browser has no WebGPU. Rejects with a readable message when neither works.
    pub async fn new(canvas: HtmlCanvasElement, backend: String) -> Result<GirafViewer, JsError> {
        console_error_panic_hook::set_once();
        let width = canvas.width().max(1);
        let height = canvas.height().max(1);
        let backends = match backend.as_str() {
            "webgpu" => wgpu::Backends::BROWSER_WEBGPU,
            "webgl" => wgpu::Backends::GL,
            other => return Err(js_err(format!("unknown renderer backend {other:?}: use webgpu or webgl"))),
        };
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor { backends, ..wgpu::InstanceDescriptor::new_without_display_handle() });
        let surface = instance
            .create_surface(wgpu::SurfaceTarget::Canvas(canvas))
            .map_err(|e| js_err(format!("could not create a {backend} canvas surface: {e}")))?;
        let (mut ctx, adapter) = RenderContext::new(&instance, Some(&surface), None).await.map_err(js_err)?;
        let caps = surface.get_capabilities(&adapter);
        let format = caps
            .formats
            .iter()
            .copied()
            .find(|f| matches!(f, wgpu::TextureFormat::Bgra8Unorm | wgpu::TextureFormat::Rgba8Unorm))
            .or_else(|| caps.formats.first().copied())
            .ok_or_else(|| js_err("the canvas supports no texture format"))?;
        let mut config = surface
            .get_default_config(&adapter, width, height)
            .ok_or_else(|| js_err("the canvas surface is not supported by this adapter"))?;
        config.format = format;
        config.usage = wgpu::TextureUsages::RENDER_ATTACHMENT;
        config.alpha_mode = wgpu::CompositeAlphaMode::Opaque;
        surface.configure(&ctx.device, &config);
        ctx.color_format = format;
        let lost = std::sync::Arc::new(std::sync::Mutex::new(None));
        let on_lost = lost.clone();
        ctx.device.set_device_lost_callback(move |reason, message| {
            if let Ok(mut slot) = on_lost.lock() {
                *slot = Some(format!("{reason:?}: {message}"));
            }
        });
        Ok(GirafViewer {
            lost,
            clip_bounds: None,
            surface,
            config,
            renderer: Renderer::new(ctx),
            camera: OrbitCamera::default(),
            body: None,
            object: None,
            show_points: true,
            show_body: true,
            frames: 0,
            contact_view: demo_scene::ContactView::Distance,
            hands: None,
        })
    }

    /// GPU adapter name and backend.
    pub fn adapter_info(&self) -> String {
        self.renderer.context().adapter_info.clone()
    }

    /// Loads the skinned body GLB (`assets/body.glb`) and shows it in its rest pose, standing in
    /// front of the object.
    pub fn set_body_glb(&mut self, bytes: &[u8]) -> Result<(), JsError> {
        let body = Body::from_glb(bytes, "body.glb").map_err(js_err)?;
        let data = demo_scene::skinned_mesh(&body);
        self.body = None;
        self.renderer.clear_skinned_meshes();
        let id = self.renderer.add_skinned_mesh(&data, BODY_COLOR).map_err(js_err)?;
        self.renderer.set_skinned_visible(id, self.show_body).map_err(js_err)?;
        let rest_world_from_bind = body.rest_skinning_matrices();
        self.body = Some(BodyState { body, id, rest_world_from_bind });
        self.place_body()?;
        self.frame_scene();
        Ok(())
    }

    /// Loads an articulated object GLB (base + movable parts; `source_name` names it in errors),
    /// closes its primary part and computes that part's dynamic BPS.
    pub fn set_object_glb(&mut self, bytes: &[u8], source_name: Option<String>) -> Result<(), JsError> {
        let name = source_name.unwrap_or_else(|| "object.glb".to_string());
        let object = ArticulatedObject::from_glb(bytes, &name).map_err(js_err)?;
        let loaded = LoadedObject::new(object, BpsConfig { num_points: BPS_POINTS, ..BpsConfig::default() }).map_err(js_err)?;
        let (lo, hi) = loaded.state_range();
        let state = 0.0f32.clamp(lo, hi);
        self.renderer.clear_static_meshes();
        self.object = None;
        let mut meshes = Vec::new();
        for m in loaded.static_meshes(state) {
            let id = self.renderer.add_static_mesh(&m.mesh).map_err(js_err)?;
            self.renderer.set_world_from_mesh(id, m.world_from_mesh).map_err(js_err)?;
            meshes.push(id);
        }
        self.object = Some(ObjectState { loaded, meshes, state });
        self.hands = None;
        self.clip_bounds = None;
        self.update_points()?;
        self.place_body()?;
        self.frame_scene();
        Ok(())
    }

    pub fn has_object(&self) -> bool {
        self.object.is_some()
    }

    /// Sets the primary part's joint value (radians for hinges, metres for sliders), clamped to
    /// the joint's range; returns the value applied.
    pub fn set_part_state(&mut self, value: f32) -> Result<f32, JsError> {
        let Some(o) = self.object.as_mut() else { return Ok(0.0) };
        if !value.is_finite() {
            return Err(js_err(format!("part state {value} is not a number")));
        }
        o.state = o.loaded.object.primary().joint.clamp(value);
        let applied = o.state;
        // Same meshes, same order: only their model matrices change.
        for (id, m) in o.meshes.iter().zip(o.loaded.mesh_transforms(applied)) {
            self.renderer.set_world_from_mesh(*id, m).map_err(js_err)?;
        }
        self.update_points()?;
        Ok(applied)
    }

    pub fn part_state(&self) -> f32 {
        self.object.as_ref().map_or(0.0, |o| o.state)
    }

    pub fn part_state_min(&self) -> f32 {
        self.object.as_ref().map_or(0.0, |o| o.loaded.state_range().0)
    }

    pub fn part_state_max(&self) -> f32 {
        self.object.as_ref().map_or(1.0, |o| o.loaded.state_range().1)
    }

    /// Whether the primary part turns on a hinge (value in radians) rather than sliding (metres).
    pub fn part_is_revolute(&self) -> bool {
        self.object.as_ref().is_some_and(|o| o.loaded.object.primary().joint.kind == JointKind::Revolute)
    }

    /// Name of the loaded object (empty without one).
    pub fn object_name(&self) -> String {
        self.object.as_ref().map_or_else(String::new, |o| o.loaded.object.name.clone())
    }

    /// Largest BPS distance shown (the dark end of the legend), metres.
    pub fn bps_max_distance(&self) -> f32 {
        self.object.as_ref().map_or(0.0, |o| o.loaded.max_distance_m)
    }

    /// CSS gradient of the distance colormap, near (left) to far (right).
    pub fn legend_gradient_css() -> String {
        // distance_color maps 0 m to the bright end of the map: the legend runs bright → dark.
        DISTANCE_COLORMAP.css_gradient_reversed(9)
    }

    pub fn set_show_points(&mut self, show: bool) -> Result<(), JsError> {
        self.show_points = show;
        self.update_points()?;
        Ok(())
    }

    pub fn set_show_body(&mut self, show: bool) -> Result<(), JsError> {
        self.show_body = show;
        if let Some(b) = &self.body {
            self.renderer.set_skinned_visible(b.id, show).map_err(js_err)?;
        }
        Ok(())
    }

    pub fn point_count(&self) -> u32 {
        self.renderer.point_count()
    }

    /// Sets the orbit camera (radians, metres).
    pub fn set_camera(&mut self, yaw: f32, pitch: f32, distance: f32) {
        if yaw.is_finite() {
            self.camera.yaw = yaw;
        }
        if pitch.is_finite() {
            self.camera.pitch = pitch.clamp(-1.55, 1.55);
        }
        if distance.is_finite() && distance > 0.0 {
            self.camera.distance = distance.clamp(0.1, 100.0);
        }
    }

    /// The point the camera orbits, `[x, y, z]` (world metres).
    pub fn camera_target(&self) -> Vec<f32> {
        self.camera.target.to_array().to_vec()
    }

    pub fn set_camera_target(&mut self, x: f32, y: f32, z: f32) {
        let t = Vec3::new(x, y, z);
        if t.is_finite() {
            self.camera.target = t;
        }
    }

    /// Frames the object and everywhere the clip's body goes (its root path, padded by a body's
    /// size), so a walk-up that starts metres away is in view; double-click reframes the same.
    pub fn frame_clip(&mut self, clip: &GeneratedClip) {
        let mut lo = Vec3::INFINITY;
        let mut hi = Vec3::NEG_INFINITY;
        for p in &clip.generated.sequence.poses {
            lo = lo.min(p.root_translation - CLIP_BODY_PAD);
            hi = hi.max(p.root_translation + CLIP_BODY_PAD);
        }
        lo.y = lo.y.min(0.0);
        self.clip_bounds = (lo.is_finite() && hi.is_finite()).then_some((lo, hi));
        self.frame_scene();
    }

    pub fn camera_yaw(&self) -> f32 {
        self.camera.yaw
    }
    pub fn camera_pitch(&self) -> f32 {
        self.camera.pitch
    }
    pub fn camera_distance(&self) -> f32 {
        self.camera.distance
    }

    /// Mouse-drag orbit by `dx, dy` CSS pixels.
    pub fn orbit(&mut self, dx: f32, dy: f32) {
        self.camera.orbit(dx, dy, ORBIT_RADIANS_PER_PIXEL);
    }

    /// Pan by `dx, dy` canvas pixels.
    pub fn pan(&mut self, dx: f32, dy: f32) {
        self.camera.pan(dx, dy, self.config.height);
    }

    /// Wheel zoom (factor > 1 zooms out).
    pub fn zoom(&mut self, factor: f32) {
        self.camera.zoom(factor);
    }

    /// Points the camera at everything loaded.
    pub fn frame_scene(&mut self) {
        let Some((lo, hi)) = self.scene_bounds() else { return };
        let (camera, ground) = demo_scene::framing((lo, hi));
        self.camera = camera;
        if self.renderer.ground_style.is_some() {
            self.renderer.ground_style = Some(ground);
        }
    }

    /// Resizes the canvas surface (device pixels).
    pub fn resize(&mut self, width: u32, height: u32) {
        let (width, height) = (width.clamp(1, 8192), height.clamp(1, 8192));
        if (width, height) != (self.config.width, self.config.height) {
            self.config.width = width;
            self.config.height = height;
            self.surface.configure(&self.renderer.context().device, &self.config);
        }
    }

    /// Draws one frame into the canvas (encode + submit; never waits for the GPU).
    /// Why the GPU device was lost (`None` while it is fine).
    pub fn device_lost(&self) -> Option<String> {
        self.lost.lock().ok().and_then(|l| l.clone())
    }

    /// Destroys the GPU device, as a driver reset or a GPU process crash would: the browser
    /// test's way to check that the page recovers.
    pub fn lose_device_for_test(&self) {
        self.renderer.context().device.destroy();
    }

    pub fn render(&mut self) -> Result<(), JsError> {
        if let Some(why) = self.device_lost() {
            return Err(js_err(format!("device-lost: the GPU device was lost ({why})")));
        }
        let frame = match self.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(t) | wgpu::CurrentSurfaceTexture::Suboptimal(t) => t,
            wgpu::CurrentSurfaceTexture::Outdated | wgpu::CurrentSurfaceTexture::Lost => {
                self.surface.configure(&self.renderer.context().device, &self.config);
                return Ok(());
            }
            other => return Err(js_err(format!("canvas texture unavailable: {other:?}"))),
        };
        let view = frame.texture.create_view(&wgpu::TextureViewDescriptor::default());
        self.renderer.render(&self.camera, &view, self.config.width, self.config.height).map_err(js_err)?;
        self.renderer.context().queue.present(frame);
        self.frames += 1;
        Ok(())
    }

    /// The floor point (x, z, metres) under canvas pixel `(x, y)` (device pixels), for
    /// dragging the object; empty above the horizon.
    pub fn floor_point(&self, x: f32, y: f32) -> Vec<f32> {
        self.camera.floor_point(x, y, self.config.width, self.config.height, 0.0).map_or_else(Vec::new, |p| vec![p.x, p.z])
    }

    /// Whether canvas pixel `(x, y)` looks at the object (its world bounds at the current
    /// state): a drag that starts there moves the object instead of orbiting.
    pub fn hits_object(&self, x: f32, y: f32) -> bool {
        let Some(o) = &self.object else { return false };
        let (lo, hi) = o.loaded.bounds(o.state);
        let (origin, dir) = self.camera.ray(x, y, self.config.width, self.config.height);
        crate::geometry::Aabb::new(lo, hi).hit_by_ray(origin, dir)
    }

    /// The object's centre (world bounds at the current state) in canvas pixels, `[x, y]`;
    /// empty without an object or behind the camera. What the browser test drags.
    pub fn object_screen_position(&self) -> Vec<f32> {
        let Some(o) = &self.object else { return Vec::new() };
        let (lo, hi) = o.loaded.bounds(o.state);
        self.camera.project(0.5 * (lo + hi), self.config.width, self.config.height).map_or_else(Vec::new, |(x, y)| vec![x, y])
    }

    /// Frames rendered so far.
    pub fn frames(&self) -> u32 {
        self.frames
    }

    /// Puts the loaded object on the floor at (x, z), turned `yaw_deg` about +y, scaled (the
    /// placement generation uses). Recomputes its BPS (distances scale with it).
    pub fn set_object_placement(&mut self, x: f32, z: f32, yaw_deg: f32, scale: f32) -> Result<(), JsError> {
        let Some(o) = self.object.as_mut() else { return Ok(()) };
        let placement = crate::object::Placement { position_xz: [x, z], yaw_rad: yaw_deg.to_radians(), scale };
        placement.validate("placement").map_err(js_err)?;
        let mut object = o.loaded.object.clone();
        object.placement = placement;
        o.loaded = LoadedObject::new(object, BpsConfig { num_points: BPS_POINTS, ..BpsConfig::default() }).map_err(js_err)?;
        let state = o.state;
        self.set_part_state(state)?;
        self.place_body()
    }

    /// Shows frame `frame` of a generated clip: the body in that frame's pose (world space) and
    /// the part at that frame's state. Out-of-range frames clamp to the clip.
    pub fn show_clip_frame(&mut self, clip: &GeneratedClip, frame: u32) -> Result<(), JsError> {
        let seq = &clip.generated.sequence;
        let i = (frame as usize).min(seq.num_frames() - 1);
        if let Some(b) = &self.body {
            self.hands = Some(crate::skeleton::forward_kinematics(&b.body.skeleton, &seq.poses[i]).hand_effectors(&b.body.skeleton));
            let m = b.body.skinning_matrices(&seq.poses[i]);
            self.renderer.set_skinning_matrices(b.id, &m).map_err(js_err)?;
        }
        match seq.object_states.get(i) {
            Some(&s) => {
                self.set_part_state(s)?;
            }
            None => self.update_points()?,
        }
        Ok(())
    }

    /// What the contact view shows: "distance" (o_d, distance to the part), "contacts" (the
    /// clip frame's contact labels lit), "hands" (distance to the nearest hand effector, with a
    /// line from each effector to its nearest point) or "surface" (the contact heatmap on the
    /// part: it glows where a hand is near). The last three need a clip frame shown.
    pub fn set_contact_view(&mut self, view: &str) -> Result<(), JsError> {
        self.contact_view = demo_scene::ContactView::parse(view).ok_or_else(|| js_err(format!("unknown contact view {view:?}: use distance, contacts, hands or surface")))?;
        self.update_points()?;
        Ok(())
    }
}

/// A generated clip in the page: 30 fps poses and object states, the model-rate predictions,
/// and its exports. Made by [`GirafModel::generate`].
#[wasm_bindgen]
pub struct GeneratedClip {
    generated: crate::generate::Generated,
    object: Option<ArticulatedObject>,
    body: Body,
    stride: usize,
    motion: serde_json::Value,
}

#[wasm_bindgen]
impl GeneratedClip {
    /// Frames at 30 fps.
    pub fn frames(&self) -> u32 {
        self.generated.sequence.num_frames() as u32
    }

    pub fn fps(&self) -> f32 {
        self.generated.sequence.fps
    }

    /// "locomotion" or "interaction": the model's predicted phase at 30 fps frame `frame`.
    pub fn phase(&self, frame: u32) -> String {
        let f = &self.generated.frames;
        let i = (frame as usize / self.stride).min(f.len() - 1);
        if f[i].locomotion { "locomotion".into() } else { "interaction".into() }
    }

    /// Joint value of the part at 30 fps frame `frame` (radians or metres).
    pub fn object_state(&self, frame: u32) -> f32 {
        let s = &self.generated.sequence.object_states;
        s.get((frame as usize).min(s.len().saturating_sub(1))).copied().unwrap_or(0.0)
    }

    /// Root (pelvis) positions, 3 per 30 fps frame, world metres: what the share-link test
    /// compares.
    pub fn root_translations(&self) -> Vec<f32> {
        self.generated.sequence.poses.iter().flat_map(|p| p.root_translation.to_array()).collect()
    }

    /// Animated glTF (body + object), ready to download.
    pub fn to_glb(&self) -> Result<Vec<u8>, JsError> {
        crate::export::gltf_animation::sequence_to_glb(&self.body, self.object.as_ref(), &self.generated.sequence).map_err(js_err)
    }

    /// The body animation as BVH text.
    pub fn to_bvh(&self) -> Result<String, JsError> {
        crate::export::bvh::sequence_to_bvh(&self.body.skeleton, &self.generated.sequence).map_err(js_err)
    }

    /// The raw motion JSON (`giraf-motion-v1`, what `giraf export --motion` reads).
    pub fn motion_json(&self) -> String {
        self.motion.to_string()
    }
}

impl GirafViewer {
    /// BPS basis points in world space (they ride with the primary part), coloured by o_d.
    fn update_points(&mut self) -> Result<(), JsError> {
        let points = match (&self.object, self.show_points, &self.hands) {
            (Some(o), true, Some(h)) => o.loaded.contact_points(o.state, h, self.contact_view),
            (Some(o), true, None) => o.loaded.bps_points(o.state),
            _ => Vec::new(),
        };
        self.renderer.set_points(&points);
        if let Some(o) = &self.object {
            let heat = match (&self.hands, self.contact_view) {
                (Some(h), demo_scene::ContactView::Surface) => Some(LoadedObject::surface_heat(h)),
                _ => None,
            };
            for (id, on_part) in o.meshes.iter().zip(o.loaded.primary_part_meshes()) {
                self.renderer.set_static_heat(*id, heat.as_ref().filter(|_| on_part)).map_err(js_err)?;
            }
        }
        Ok(())
    }

    /// Where the body stands: in front of the *closed* object, so it does not move with the slider.
    fn world_from_body(&self) -> Mat4 {
        demo_scene::world_from_body(self.object.as_ref().map(|o| o.loaded.bounds(0.0)))
    }

    fn place_body(&mut self) -> Result<(), JsError> {
        let place = self.world_from_body();
        let Some(b) = &self.body else { return Ok(()) };
        let m: Vec<Mat4> = b.rest_world_from_bind.iter().map(|m| place * *m).collect();
        self.renderer.set_skinning_matrices(b.id, &m).map_err(js_err)
    }

    fn scene_bounds(&self) -> Option<(Vec3, Vec3)> {
        let mut bounds: Option<(Vec3, Vec3)> = None;
        let mut grow = |b: (Vec3, Vec3)| {
            if b.0.is_finite() && b.1.is_finite() {
                bounds = Some(bounds.map_or(b, |(lo, hi)| (lo.min(b.0), hi.max(b.1))));
            }
        };
        if let Some(o) = &self.object {
            grow(o.loaded.bounds(o.state));
        }
        match (self.clip_bounds, &self.body) {
            (Some(c), _) => grow(c),
            (None, Some(b)) => grow(demo_scene::body_bounds(&b.body, self.world_from_body())),
            (None, None) => {}
        }
        bounds
    }
}

/// The generative model in the page: MiniLM + the denoiser on burn's WebGPU device. The page
/// fetches the files and hands over bytes; every tensor read is awaited (`into_data_async`).
#[wasm_bindgen]
pub struct GirafModel {
    device: burn::tensor::Device,
    text: crate::text::TextEncoder,
    bundle: crate::model::ModelBundle,
    body: Body,
    start_pose: crate::skeleton::Pose,
    /// Objects the person uploaded, by the name [`GirafModel::add_object_glb`] returned.
    uploaded: std::cell::RefCell<Vec<(String, ArticulatedObject)>>,
    /// The last prompts' embeddings, newest last: MiniLM is the slowest part of a warm
    /// Generate on emulated WebGPU, and people re-roll the seed far more often than they edit.
    embeddings: std::cell::RefCell<Vec<(String, Vec<f32>)>>,
}

/// Prompt embeddings kept by [`GirafModel`].
const EMBEDDING_CACHE: usize = 16;


async fn read_back(t: burn::tensor::Tensor<2>) -> Result<Vec<f32>, JsError> {
    t.into_data_async().await.map_err(|e| js_err(format!("{e:?}")))?.try_to_vec::<f32>().map_err(|e| js_err(format!("{e:?}")))
}

#[wasm_bindgen]
impl GirafModel {
    /// `model_*`: the bundle files (config.json, stats.json, denoiser.bpk, start_pose.json);
    /// `text_*`: MiniLM's config.json, tokenizer.json, model.safetensors; `body_glb`: the body.
    /// `backend`: "webgpu", or "cpu" (burn's pure-Rust flex device in the wasm, for browsers
    /// without WebGPU: the same numbers, much slower).
    #[allow(clippy::too_many_arguments)]
    pub async fn new(
        model_config: &[u8],
        model_stats: &[u8],
        model_weights: Vec<u8>,
        start_pose: &[u8],
        text_config: &[u8],
        text_tokenizer: &[u8],
        text_weights: &[u8],
        body_glb: &[u8],
        backend: String,
    ) -> Result<GirafModel, JsError> {
        let device = match backend.as_str() {
            "webgpu" => burn::tensor::Device::wgpu_options().init_async().await.map_err(|e| js_err(format!("WebGPU device for the model: {e:?}")))?,
            "cpu" => burn::tensor::Device::flex(),
            other => return Err(js_err(format!("unknown model backend {other:?}: use webgpu or cpu"))),
        };
        let text = crate::text::TextEncoder::from_named_bytes(("minilm/config.json", text_config), ("minilm/tokenizer.json", text_tokenizer), ("minilm/model.safetensors", text_weights), &device).map_err(js_err)?;
        let bundle = crate::model::ModelBundle::from_bytes(model_config, model_stats, model_weights, &device).map_err(js_err)?;
        let body = Body::from_glb(body_glb, "body.glb").map_err(js_err)?;
        let start_pose = crate::generate::read_start_pose(start_pose, "start_pose.json").map_err(js_err)?;
        Ok(Self { device, text, bundle, body, start_pose, uploaded: Default::default(), embeddings: Default::default() })
    }

    /// The prompt's sentence embedding, from the cache when it was embedded recently. No
    /// RefCell borrow is held across the await.
    async fn embed_prompt(&self, prompt: &str) -> Result<Vec<f32>, JsError> {
        let cached = self.embeddings.borrow().iter().find(|(p, _)| p == prompt).map(|(_, e)| e.clone());
        if let Some(e) = cached {
            return Ok(e);
        }
        let e = read_back(self.text.embed(&[prompt]).map_err(js_err)?).await?;
        let mut cache = self.embeddings.borrow_mut();
        cache.retain(|(p, _)| p != prompt);
        if cache.len() >= EMBEDDING_CACHE {
            cache.remove(0);
        }
        cache.push((prompt.to_string(), e.clone()));
        Ok(e)
    }

    /// Registers an uploaded object GLB (the GIRAF convention, docs/objects.md) for generation
    /// and returns the name to pass as `object`: `upload:<file_name>`. A file that is not a GLB,
    /// breaks the convention or has no usable movable part is refused with its name and the
    /// problem. Uploading the same file name again replaces it.
    pub fn add_object_glb(&self, bytes: &[u8], file_name: String) -> Result<String, JsError> {
        let object = ArticulatedObject::from_glb(bytes, &file_name).map_err(js_err)?;
        let d = &self.bundle.config.denoiser;
        // The same BPS the model will compute, so an object it cannot featurise fails here.
        crate::features::bps::DynamicBps::new(&object.primary().mesh, BpsConfig { num_points: d.bps_points, seed: d.bps_seed, contact_threshold_m: d.bps_contact_threshold_m })
            .map_err(|e| js_err(format!("{file_name}: {e}")))?;
        let name = format!("{UPLOAD_PREFIX}{file_name}");
        let mut uploaded = self.uploaded.borrow_mut();
        uploaded.retain(|(n, _)| *n != name);
        uploaded.push((name.clone(), object));
        Ok(name)
    }

    /// Sentence embeddings, `prompts.len() × 384` values.
    pub async fn embed(&self, prompts: Vec<String>) -> Result<Vec<f32>, JsError> {
        let refs: Vec<&str> = prompts.iter().map(String::as_str).collect();
        read_back(self.text.embed(&refs).map_err(js_err)?).await
    }

    /// The request of a JSON string from the page (`generate::Request`), and its scene.
    fn request(&self, request_json: &str) -> Result<(crate::generate::Request, crate::generate::Scene), JsError> {
        let request = crate::generate::Request::parse(request_json.as_bytes(), "request").map_err(js_err)?;
        let scene = request.scene(&self.start_pose, &self.uploaded.borrow()).map_err(js_err)?;
        Ok((request, scene))
    }

    /// Generates a clip for a request JSON (`generate::Request`, without DNO) and returns its
    /// *normalised* model rows (frames × channels), the same numbers `giraf sample` computes
    /// natively for the same request.
    pub async fn sample_rows(&self, request_json: String) -> Result<Vec<f32>, JsError> {
        let (request, scene) = self.request(&request_json)?;
        let text = self.embed_prompt(request.prompt()).await?;
        let prepared = crate::generate::prepare(&self.bundle, &self.body.skeleton, &scene, &text).map_err(js_err)?;
        let opts = request.options(&self.bundle).map_err(js_err)?;
        let rows = crate::generate::sample_clip(&self.bundle, &prepared, &opts, &self.device).map_err(js_err)?;
        let [_, f, w] = rows.dims();
        read_back(rows.reshape([f, w])).await
    }

    /// Samples and refines a clip with DNO on WebGPU (the same loop as `giraf sample --dno`)
    /// for a request JSON whose `dno` holds the settings (absent: the defaults), returning the
    /// normalised rows of the regenerated clip. `progress` is called after every iteration with
    /// `{iteration, of, stage, stage_name, learning_rate, total, contact, collision, smooth}`;
    /// each iteration awaits its four loss values, nothing else is read back.
    pub async fn refine_rows(&self, request_json: String, progress: js_sys::Function) -> Result<Vec<f32>, JsError> {
        let (request, scene) = self.request(&request_json)?;
        let text = self.embed_prompt(request.prompt()).await?;
        let prepared = crate::generate::prepare(&self.bundle, &self.body.skeleton, &scene, &text).map_err(js_err)?;
        let opts = request.options(&self.bundle).map_err(js_err)?;
        let config = request.dno.clone().unwrap_or_default();
        let rows = self
            .dno_rows(&scene, &prepared, &opts, config, |json| {
                let obj = js_sys::JSON::parse(&json.to_string()).map_err(|_| js_err("DNO progress report"))?;
                progress.call1(&JsValue::NULL, &obj).map(|_| ()).map_err(|e| js_err(format!("DNO progress callback threw: {e:?}")))
            })
            .await?;
        let [_, f, w] = rows.dims();
        read_back(rows.reshape([f, w])).await
    }

    /// The DNO loop of the page: every iteration awaits its four losses and reports
    /// `{phase: "dno", iteration, of, stage, stage_name, learning_rate, total, contact, collision,
    /// smooth}`; returns the regenerated clip's rows `[1, F, W]`.
    async fn dno_rows(&self, scene: &crate::generate::Scene, prepared: &crate::generate::Prepared, opts: &crate::generate::SampleOptions, config: crate::dno::DnoConfig, mut report: impl FnMut(serde_json::Value) -> Result<(), JsError>) -> Result<burn::tensor::Tensor<3>, JsError> {
        let total = config.total_iterations();
        let mut run = crate::dno::DnoRun::new(&self.bundle, &self.body, scene, prepared, opts, config, &self.device).map_err(js_err)?;
        while let Some(values) = run.step().map_err(js_err)? {
            let values = read_back(values.reshape([1, 4])).await?;
            let mut json = serde_json::to_value(run.report(run.iterations_done() - 1, &values)).map_err(|e| js_err(e.to_string()))?;
            json["phase"] = "dno".into();
            json["of"] = total.into();
            report(json)?;
        }
        run.regenerate().map_err(js_err)
    }

    /// The page's generation of a request JSON (`generate::Request`): embeds the prompt,
    /// samples (reporting `{phase: "sampling", step, of}` after each DDIM step, once the GPU has
    /// finished it) or, when the request has `dno`, samples and refines (`{phase: "dno",
    /// iteration, of, ...losses}`), then decodes the clip.
    pub async fn generate(&self, request_json: String, progress: js_sys::Function) -> Result<GeneratedClip, JsError> {
        let report = |json: serde_json::Value| -> Result<(), JsError> {
            let obj = js_sys::JSON::parse(&json.to_string()).map_err(|_| js_err("progress report"))?;
            progress.call1(&JsValue::NULL, &obj).map(|_| ()).map_err(|e| js_err(format!("progress callback threw: {e:?}")))
        };
        let (request, scene) = self.request(&request_json)?;
        let prompt = request.prompt().to_string();
        let seed = request.seed;
        report(serde_json::json!({ "phase": "text" }))?;
        let text = self.embed_prompt(&prompt).await?;
        let prepared = crate::generate::prepare(&self.bundle, &self.body.skeleton, &scene, &text).map_err(js_err)?;
        let opts = request.options(&self.bundle).map_err(js_err)?;
        let rows = if let Some(config) = request.dno.clone() {
            self.dno_rows(&scene, &prepared, &opts, config, report).await?
        } else {
            let noise = crate::generate::clip_noise(&self.bundle, &opts, &self.device);
            let mut sampler = crate::generate::ClipSampler::new(&self.bundle, &prepared, noise, &opts).map_err(js_err)?;
            let total = sampler.total_steps();
            while sampler.step() {
                if let Some(x0) = sampler.latest() {
                    read_back(x0.narrow(1, 0, 1).narrow(2, 0, 1).reshape([1, 1])).await?;
                }
                report(serde_json::json!({ "phase": "sampling", "step": sampler.steps_done(), "of": total }))?;
            }
            sampler.finish()
        };
        let [_, f, w] = rows.dims();
        let rows = read_back(rows.reshape([f, w])).await?;
        let generated = crate::generate::finish(&self.bundle, &scene, &prepared, rows, &prompt, seed).map_err(js_err)?;
        let mut motion = crate::generate::motion_json(&generated, &scene, seed);
        motion["request"] = serde_json::to_value(&request).map_err(|e| js_err(e.to_string()))?;
        let stride = self.bundle.config.denoiser.frame_stride();
        Ok(GeneratedClip { object: scene.object.as_ref().map(|(_, o)| o.clone()), body: self.body.clone(), generated, stride, motion })
    }

    /// Channels per model frame.
    pub fn width(&self) -> usize {
        self.bundle.config.denoiser.layout().width()
    }
}
