//! `GirafViewer`: the WebGPU (or WebGL2) canvas renderer of the page.
use glam::Vec3;
use wasm_bindgen::prelude::*;
use web_sys::HtmlCanvasElement;

use crate::body::Body;
use crate::demo_scene::{self, LoadedObject, BODY_COLOR, DISTANCE_COLORMAP};
use crate::features::bps::BpsConfig;
use crate::object::{ArticulatedObject, JointKind};
use crate::render::{OrbitCamera, RenderContext, Renderer, SkinnedMeshId, StaticMeshId};

use super::{GeneratedClip, JsResult};

use crate::demo_scene::VIEWER_BPS_POINTS as BPS_POINTS;
const ORBIT_RADIANS_PER_PIXEL: f32 = 0.008;

/// The loaded body and its mesh on the GPU.
struct BodyState {
    body: Body,
    id: SkinnedMeshId,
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
    /// The shown clip's overview (its heatmap and the following camera's track).
    clip_view: Option<crate::clip_view::ClipView>,
    /// Whether the camera follows the person and the part while a clip plays; a pan stops it,
    /// a reframe starts it again. `follow_zoom` keeps the person's own wheel zoom while following.
    follow: bool,
    follow_zoom: f32,
    /// The pelvis of the clip frame shown (world), for [`GirafViewer::body_screen_height`].
    shown_root: Option<Vec3>,
    /// Which camera a clip is shown with, and how far the shown frame is into the close-up.
    shot: CameraShot,
    closeup_weight: f32,
    /// The pose generation starts from (the model's standing pose, `start_pose.json`; the
    /// rest pose until the page hands it over) and the start distance: before a clip the body
    /// stands where the next one will start (`Request::scene`).
    standing: Option<crate::skeleton::Pose>,
    start_distance_m: f32,
    /// The start pose the body shows before a clip (world), once placed.
    preview: Option<crate::skeleton::Pose>,
}

use crate::clip_view::{CameraShot, FOCUS_BODY_PAD as CLIP_BODY_PAD};

#[wasm_bindgen]
impl GirafViewer {
    /// Creates the viewer on a canvas. `backend`: "webgpu", or "webgl" (WebGL2) where the
    /// browser has no WebGPU. Rejects with a readable message when neither works.
    pub async fn new(canvas: HtmlCanvasElement, backend: String) -> JsResult<GirafViewer> {
        console_error_panic_hook::set_once();
        let width = canvas.width().max(1);
        let height = canvas.height().max(1);
        let backends = match backend.as_str() {
            "webgpu" => wgpu::Backends::BROWSER_WEBGPU,
            "webgl" => wgpu::Backends::GL,
            other => {
                return Err(crate::Error::invalid(format!(
                    "unknown renderer backend {other:?}: use webgpu or webgl"
                ))
                .into())
            }
        };
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor {
            backends,
            ..wgpu::InstanceDescriptor::new_without_display_handle()
        });
        let surface =
            instance.create_surface(wgpu::SurfaceTarget::Canvas(canvas)).map_err(|e| {
                crate::Error::Render(format!("could not create a {backend} canvas surface: {e}"))
            })?;
        let (mut ctx, adapter) =
            RenderContext::new(&instance, Some(&surface), None).await.map_err(JsValue::from)?;
        let caps = surface.get_capabilities(&adapter);
        let format = caps
            .formats
            .iter()
            .copied()
            .find(|f| {
                matches!(f, wgpu::TextureFormat::Bgra8Unorm | wgpu::TextureFormat::Rgba8Unorm)
            })
            .or_else(|| caps.formats.first().copied())
            .ok_or_else(|| crate::Error::Render("the canvas supports no texture format".into()))?;
        let mut config = surface.get_default_config(&adapter, width, height).ok_or_else(|| {
            crate::Error::Render("the canvas surface is not supported by this adapter".into())
        })?;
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
            clip_view: None,
            follow: true,
            follow_zoom: 1.0,
            shown_root: None,
            shot: CameraShot::Auto,
            closeup_weight: 0.0,
            standing: None,
            start_distance_m: crate::request::Request::default().distance,
            preview: None,
            surface,
            config,
            renderer: Renderer::new(ctx),
            camera: OrbitCamera::default(),
            body: None,
            object: None,
            // The basis points are a teaching view, not the default: they veil the door.
            show_points: false,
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

    /// Loads the skinned body GLB (`assets/body.glb`) and shows it where the next generation
    /// starts (see [`GirafViewer::set_standing_pose_json`]).
    pub fn set_body_glb(&mut self, bytes: &[u8]) -> JsResult<()> {
        let body = Body::from_glb(bytes, "body.glb").map_err(JsValue::from)?;
        let data = demo_scene::skinned_mesh(&body);
        self.body = None;
        self.renderer.clear_skinned_meshes();
        let id = self.renderer.add_skinned_mesh(&data, BODY_COLOR).map_err(JsValue::from)?;
        self.renderer.set_skinned_visible(id, self.show_body).map_err(JsValue::from)?;
        self.body = Some(BodyState { body, id });
        self.place_body()?;
        self.frame_scene();
        Ok(())
    }

    /// Loads an articulated object GLB (base + movable parts; `source_name` names it in errors),
    /// closes its primary part and computes that part's dynamic BPS.
    pub fn set_object_glb(&mut self, bytes: &[u8], source_name: Option<String>) -> JsResult<()> {
        let name = source_name.unwrap_or_else(|| "object.glb".to_string());
        let object = ArticulatedObject::from_glb(bytes, &name).map_err(JsValue::from)?;
        let loaded =
            LoadedObject::new(object, BpsConfig { num_points: BPS_POINTS, ..BpsConfig::default() })
                .map_err(JsValue::from)?;
        let (lo, hi) = loaded.state_range();
        let state = 0.0f32.clamp(lo, hi);
        self.renderer.clear_static_meshes();
        self.object = None;
        let mut meshes = Vec::new();
        for m in loaded.static_meshes(state) {
            let id = self.renderer.add_static_mesh(&m.mesh).map_err(JsValue::from)?;
            self.renderer.set_world_from_mesh(id, m.world_from_mesh).map_err(JsValue::from)?;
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
    pub fn set_part_state(&mut self, value: f32) -> JsResult<f32> {
        let Some(o) = self.object.as_mut() else { return Ok(0.0) };
        if !value.is_finite() {
            return Err(crate::Error::invalid(format!("part state {value} is not a number")).into());
        }
        o.state = o.loaded.object.primary().joint.clamp(value);
        let applied = o.state;
        // Same meshes, same order: only their model matrices change.
        for (id, m) in o.meshes.iter().zip(o.loaded.mesh_transforms(applied)) {
            self.renderer.set_world_from_mesh(*id, m).map_err(JsValue::from)?;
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
        self.object
            .as_ref()
            .is_some_and(|o| o.loaded.object.primary().joint.kind == JointKind::Revolute)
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

    pub fn set_show_points(&mut self, show: bool) -> JsResult<()> {
        self.show_points = show;
        self.update_points()?;
        Ok(())
    }

    pub fn set_show_body(&mut self, show: bool) -> JsResult<()> {
        self.show_body = show;
        if let Some(b) = &self.body {
            self.renderer.set_skinned_visible(b.id, show).map_err(JsValue::from)?;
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
        self.clip_view = clip.view.clone();
        self.follow = true;
        self.follow_zoom = 1.0;
        self.frame_scene();
    }

    /// Whether the camera follows the person and the moving part while a clip is shown (on
    /// after a clip is framed or the view reframed; a pan turns it off).
    pub fn set_follow(&mut self, follow: bool) {
        self.follow = follow;
        self.follow_zoom = 1.0;
    }

    /// The camera a clip is shown with: "auto" (the overview, easing into the close-up just
    /// before the first contact), "overview" (the person and the part) or "closeup" (the part
    /// and the hands near it).
    pub fn set_camera_shot(&mut self, shot: &str) -> JsResult<()> {
        self.shot = CameraShot::parse(shot).ok_or_else(|| {
            crate::Error::invalid(format!("unknown camera {shot:?}: use auto, overview or closeup"))
        })?;
        self.follow_zoom = 1.0;
        Ok(())
    }

    /// How far the shown clip frame's camera is into the close-up (0 overview … 1 close-up).
    pub fn closeup_weight(&self) -> f32 {
        self.closeup_weight
    }

    /// The shown clip's first contact frame (a hand within the hold distance), -1 for none.
    pub fn first_contact_frame(&self) -> i32 {
        self.clip_view.as_ref().and_then(|v| v.first_contact).map_or(-1, |f| f as i32)
    }

    /// The moving part's height on the canvas as a fraction of the canvas height (its mesh's
    /// vertices projected, clipped to the canvas); 0 without an object. The browser test's
    /// check that the close-up shows the contact large.
    pub fn part_screen_height(&self) -> f32 {
        let Some(o) = &self.object else { return 0.0 };
        let object = &o.loaded.object;
        let state =
            crate::object::ObjectState::from_joint_value(object.primary().joint.kind, o.state);
        let (w, h) = (self.config.width, self.config.height);
        let ys: Vec<f32> = object
            .world_part_mesh(object.primary_part, &state)
            .positions
            .iter()
            .filter_map(|p| self.camera.project(*p, w, h))
            .map(|(_, y)| y.clamp(0.0, h as f32))
            .collect();
        let (lo, hi) = ys.iter().fold((f32::MAX, f32::MIN), |(l, u), y| (l.min(*y), u.max(*y)));
        if ys.is_empty() {
            0.0
        } else {
            (hi - lo) / h.max(1) as f32
        }
    }

    /// The standing pose generation starts from (`assets/model/start_pose.json`, the start-pose
    /// JSON layout); the body stands in it where the next clip starts.
    pub fn set_standing_pose_json(&mut self, bytes: &[u8]) -> JsResult<()> {
        // Read as generation reads it: 52 joints in the skeleton's order, finite, valid.
        let pose =
            crate::generate::read_start_pose(bytes, "start_pose.json").map_err(JsValue::from)?;
        self.standing = Some(pose);
        self.place_body()
    }

    /// Metres between the object's front and the person at the start (the request's
    /// `distance`): the body moves there before a clip.
    pub fn set_start_distance(&mut self, metres: f32) -> JsResult<()> {
        let max = crate::request::MAX_START_DISTANCE_M;
        if !(metres.is_finite() && (0.0..=max).contains(&metres)) {
            return Err(crate::Error::invalid(format!(
                "start distance {metres} m must be in [0, {max}] m"
            ))
            .into());
        }
        self.start_distance_m = metres;
        self.place_body()
    }

    /// Where the body stands before a clip: `[x, y, z, heading°]` (pelvis, world; heading about
    /// +y, 0 = facing +z); empty without a body.
    pub fn preview_root(&self) -> Vec<f32> {
        let Some(p) = &self.preview else { return Vec::new() };
        let f = p.rotations[0] * Vec3::Z;
        let r = p.root_translation;
        vec![r.x, r.y, r.z, f.x.atan2(f.z).to_degrees()]
    }

    /// The object's base centre on the floor, `[x, z]` (world); empty without an object.
    pub fn object_center(&self) -> Vec<f32> {
        let Some(o) = &self.object else { return Vec::new() };
        let (lo, hi) = o.loaded.object.world_base_mesh().bounds();
        let c = 0.5 * (lo + hi);
        vec![c.x, c.z]
    }

    pub fn following(&self) -> bool {
        self.follow && self.clip_view.is_some()
    }

    /// The shown clip frame's body height on the canvas, as a fraction of the canvas height
    /// (pelvis − 0.9 m to pelvis + 0.8 m, projected); 0 with no clip frame shown or the body
    /// behind the camera. The browser test's check that the person is framed large.
    pub fn body_screen_height(&self) -> f32 {
        let Some(root) = self.shown_root else { return 0.0 };
        let (w, h) = (self.config.width, self.config.height);
        let feet = self.camera.project(root - Vec3::new(0.0, 0.9, 0.0), w, h);
        let head = self.camera.project(root + Vec3::new(0.0, 0.8, 0.0), w, h);
        match (feet, head) {
            (Some(a), Some(b)) => (a.1 - b.1).abs() / h.max(1) as f32,
            _ => 0.0,
        }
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
        self.follow = false;
        self.camera.pan(dx, dy, self.config.height);
    }

    /// Wheel zoom (factor > 1 zooms out); a following camera keeps the zoom.
    pub fn zoom(&mut self, factor: f32) {
        let before = self.camera.distance;
        self.camera.zoom(factor);
        if before > 0.0 {
            self.follow_zoom = (self.follow_zoom * self.camera.distance / before).clamp(0.05, 20.0);
        }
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

    pub fn render(&mut self) -> JsResult<()> {
        if let Some(why) = self.device_lost() {
            return Err(crate::Error::DeviceLost(format!("the canvas's GPU device ({why})")).into());
        }
        let frame = match self.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(t)
            | wgpu::CurrentSurfaceTexture::Suboptimal(t) => t,
            wgpu::CurrentSurfaceTexture::Outdated | wgpu::CurrentSurfaceTexture::Lost => {
                self.surface.configure(&self.renderer.context().device, &self.config);
                return Ok(());
            }
            other => {
                return Err(
                    crate::Error::Render(format!("canvas texture unavailable: {other:?}")).into()
                )
            }
        };
        let view = frame.texture.create_view(&wgpu::TextureViewDescriptor::default());
        self.renderer
            .render(&self.camera, &view, self.config.width, self.config.height)
            .map_err(JsValue::from)?;
        self.renderer.context().queue.present(frame);
        self.frames += 1;
        Ok(())
    }

    /// The floor point (x, z, metres) under canvas pixel `(x, y)` (device pixels), for
    /// dragging the object; empty above the horizon.
    pub fn floor_point(&self, x: f32, y: f32) -> Vec<f32> {
        self.camera
            .floor_point(x, y, self.config.width, self.config.height, 0.0)
            .map_or_else(Vec::new, |p| vec![p.x, p.z])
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
        self.camera
            .project(0.5 * (lo + hi), self.config.width, self.config.height)
            .map_or_else(Vec::new, |(x, y)| vec![x, y])
    }

    /// Frames rendered so far.
    pub fn frames(&self) -> u32 {
        self.frames
    }

    /// Puts the loaded object on the floor at (x, z), turned `yaw_deg` about +y, scaled (the
    /// placement generation uses). Recomputes its BPS (distances scale with it).
    pub fn set_object_placement(
        &mut self,
        x: f32,
        z: f32,
        yaw_deg: f32,
        scale: f32,
    ) -> JsResult<()> {
        let Some(o) = self.object.as_mut() else { return Ok(()) };
        let placement =
            crate::object::Placement { position_xz: [x, z], yaw_rad: yaw_deg.to_radians(), scale };
        placement.validate("placement").map_err(JsValue::from)?;
        // Rebuilding the object's BPS costs ~0.1 s in the wasm: not for the same placement
        // (the page sets it again around every generation).
        if o.loaded.object.placement == placement {
            return Ok(());
        }
        let mut object = o.loaded.object.clone();
        object.placement = placement;
        o.loaded =
            LoadedObject::new(object, BpsConfig { num_points: BPS_POINTS, ..BpsConfig::default() })
                .map_err(JsValue::from)?;
        let state = o.state;
        self.set_part_state(state)?;
        self.place_body()
    }

    /// Shows frame `frame` of a generated clip: the body in that frame's pose (world space) and
    /// the part at that frame's state. Out-of-range frames clamp to the clip.
    pub fn show_clip_frame(&mut self, clip: &GeneratedClip, frame: u32) -> JsResult<()> {
        let seq = &clip.generated.sequence;
        let i = (frame as usize).min(seq.num_frames() - 1);
        self.shown_root = Some(seq.poses[i].root_translation);
        if let Some(v) = &self.clip_view {
            self.closeup_weight = v.closeup_weight(self.shot, i);
            if let Some((t, d)) = v.camera_at(self.shot, i).filter(|_| self.follow) {
                self.camera.target = t;
                self.camera.distance = (d * self.follow_zoom).clamp(0.1, 100.0);
            }
        }
        if let Some(b) = &self.body {
            self.hands = Some(
                crate::skeleton::forward_kinematics(&b.body.skeleton, &seq.poses[i])
                    .hand_effectors(&b.body.skeleton),
            );
            let m = b.body.skinning_matrices(&seq.poses[i]);
            self.renderer.set_skinning_matrices(b.id, &m).map_err(JsValue::from)?;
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
    /// line from each effector to its nearest point), "surface" (the contact heatmap on the
    /// part: it glows where a hand is near) or "clip" (the heatmap of the whole clip: where the
    /// hands touched the part, brighter where they stayed). All but the first need a clip.
    pub fn set_contact_view(&mut self, view: &str) -> JsResult<()> {
        self.contact_view = demo_scene::ContactView::parse(view).ok_or_else(|| {
            crate::Error::invalid(format!(
                "unknown contact view {view:?}: use distance, contacts, hands, surface or clip"
            ))
        })?;
        self.update_points()?;
        Ok(())
    }
}

impl GirafViewer {
    /// BPS basis points in world space (they ride with the primary part), coloured by o_d.
    fn update_points(&mut self) -> JsResult<()> {
        let points = match (&self.object, self.show_points, &self.hands) {
            (Some(o), true, Some(h)) => o.loaded.contact_points(o.state, h, self.contact_view),
            (Some(o), true, None) => o.loaded.bps_points(o.state),
            _ => Vec::new(),
        };
        self.renderer.set_points(&points);
        if let Some(o) = &self.object {
            let heat = match (&self.hands, self.contact_view) {
                (Some(h), demo_scene::ContactView::Surface) => Some(LoadedObject::surface_heat(h)),
                (_, demo_scene::ContactView::ClipHeat) => {
                    self.clip_view.as_ref().map(|v| v.surface_heat(&o.loaded.object, o.state))
                }
                _ => None,
            };
            for (id, on_part) in o.meshes.iter().zip(o.loaded.primary_part_meshes()) {
                self.renderer
                    .set_static_heat(*id, heat.as_ref().filter(|_| on_part))
                    .map_err(JsValue::from)?;
            }
        }
        Ok(())
    }

    /// The start pose of the next generation, as `Request::scene` makes it: the standing pose
    /// placed `start_distance_m` in front of the object, facing it (it does not move with the
    /// part's slider: the object's base decides the place). Without an object, the pose as it is.
    fn start_pose(&self) -> Option<crate::skeleton::Pose> {
        let b = self.body.as_ref()?;
        let standing = self.standing.clone().unwrap_or_else(|| b.body.skeleton.rest_pose());
        Some(match &self.object {
            Some(o) => crate::generate::place_facing(
                &standing,
                &o.loaded.object,
                self.start_distance_m,
                0.0,
            ),
            None => standing,
        })
    }

    fn place_body(&mut self) -> JsResult<()> {
        let Some(pose) = self.start_pose() else { return Ok(()) };
        let Some(b) = &self.body else { return Ok(()) };
        let m = b.body.skinning_matrices(&pose);
        self.renderer.set_skinning_matrices(b.id, &m).map_err(JsValue::from)?;
        self.preview = Some(pose);
        Ok(())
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
            (None, Some(_)) => {
                if let Some(p) = &self.preview {
                    grow((p.root_translation - CLIP_BODY_PAD, p.root_translation + CLIP_BODY_PAD));
                }
            }
            (None, None) => {}
        }
        bounds
    }
}
