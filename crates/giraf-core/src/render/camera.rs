//! Orbit camera: a point of interest, two angles and a distance (y up, right-handed).

use glam::{Mat4, Vec3, Vec4Swizzles};

/// Camera orbiting `target`. `yaw = 0, pitch = 0` looks from +z towards −z; positive pitch looks
/// down from above. Angles in radians, distances in metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrbitCamera {
    /// World point the camera looks at and orbits around.
    pub target: Vec3,
    /// Rotation about the world y axis (radians).
    pub yaw: f32,
    /// Elevation above the horizontal plane (radians), clamped to ±89°.
    pub pitch: f32,
    /// Distance from `target` to the eye (m).
    pub distance: f32,
    /// Vertical field of view (radians).
    pub fov: f32,
}

impl Default for OrbitCamera {
    fn default() -> Self {
        Self {
            target: Vec3::new(0.0, 0.9, 0.0),
            yaw: 0.6,
            pitch: 0.3,
            distance: 4.0,
            fov: 45f32.to_radians(),
        }
    }
}

const MAX_PITCH: f32 = 89.0 * std::f32::consts::PI / 180.0;

impl OrbitCamera {
    /// Camera that frames the axis-aligned box `[min, max]` from the given angles.
    pub fn framing(min: Vec3, max: Vec3, yaw: f32, pitch: f32) -> Self {
        let fov = 45f32.to_radians();
        let center = 0.5 * (min + max);
        let radius = (0.5 * (max - min).length()).max(0.05);
        let distance = radius / (0.5 * fov).sin() * 1.2;
        Self { target: center, yaw, pitch, distance, fov }
    }

    /// Unit vector from the target towards the eye.
    pub fn back(&self) -> Vec3 {
        let pitch = self.pitch.clamp(-MAX_PITCH, MAX_PITCH);
        Vec3::new(pitch.cos() * self.yaw.sin(), pitch.sin(), pitch.cos() * self.yaw.cos())
    }

    /// World-space eye position.
    pub fn eye(&self) -> Vec3 {
        self.target + self.back() * self.distance.max(1e-3)
    }

    /// World-space camera right and up axes (for billboards).
    pub fn right_up(&self) -> (Vec3, Vec3) {
        let forward = -self.back();
        let right = forward.cross(Vec3::Y).normalize_or(Vec3::X);
        let up = right.cross(forward).normalize();
        (right, up)
    }

    pub fn view_from_world(&self) -> Mat4 {
        Mat4::look_at_rh(self.eye(), self.target, Vec3::Y)
    }

    /// Near and far planes, scaled with the orbit distance.
    pub fn near_far(&self) -> (f32, f32) {
        let d = self.distance.max(1e-3);
        ((d * 0.02).max(0.005), d * 50.0 + 10.0)
    }

    pub fn clip_from_view(&self, aspect: f32) -> Mat4 {
        let (near, far) = self.near_far();
        Mat4::perspective_rh(self.fov.clamp(0.05, 3.0), aspect.max(1e-3), near, far)
    }

    /// clip_from_world for a `width / height` aspect ratio (WebGPU depth range 0..1).
    pub fn view_proj(&self, aspect: f32) -> Mat4 {
        self.clip_from_view(aspect) * self.view_from_world()
    }

    /// Projects a world point to pixel coordinates (x right, y down, origin top-left) of a
    /// `width × height` image; `None` behind the camera.
    pub fn project(&self, world: Vec3, width: u32, height: u32) -> Option<(f32, f32)> {
        let clip = self.view_proj(width as f32 / height as f32) * world.extend(1.0);
        if clip.w <= 1e-6 {
            return None;
        }
        let ndc = clip.xyz() / clip.w;
        Some(((ndc.x * 0.5 + 0.5) * width as f32, (0.5 - ndc.y * 0.5) * height as f32))
    }

    /// The world ray through pixel `(x, y)` of a `width × height` image (the inverse of
    /// [`Self::project`]): origin on the near plane, unit direction.
    pub fn ray(&self, x: f32, y: f32, width: u32, height: u32) -> (Vec3, Vec3) {
        let world_from_clip = self.view_proj(width as f32 / height.max(1) as f32).inverse();
        let ndc_x = 2.0 * x / width.max(1) as f32 - 1.0;
        let ndc_y = 1.0 - 2.0 * y / height.max(1) as f32;
        let near = world_from_clip.project_point3(Vec3::new(ndc_x, ndc_y, 0.0));
        let far = world_from_clip.project_point3(Vec3::new(ndc_x, ndc_y, 1.0));
        (near, (far - near).normalize_or(-self.back()))
    }

    /// Where the ray through pixel `(x, y)` meets the horizontal plane at height `floor_y`;
    /// `None` when it points away from it (above the horizon).
    pub fn floor_point(
        &self,
        x: f32,
        y: f32,
        width: u32,
        height: u32,
        floor_y: f32,
    ) -> Option<Vec3> {
        let (origin, dir) = self.ray(x, y, width, height);
        if dir.y.abs() < 1e-6 {
            return None;
        }
        let t = (floor_y - origin.y) / dir.y;
        (t > 0.0).then(|| origin + dir * t)
    }

    /// Mouse-drag orbit: `dx, dy` in pixels, `sensitivity` in radians per pixel.
    pub fn orbit(&mut self, dx: f32, dy: f32, sensitivity: f32) {
        self.yaw -= dx * sensitivity;
        self.pitch = (self.pitch + dy * sensitivity).clamp(-MAX_PITCH, MAX_PITCH);
    }

    /// Wheel zoom: multiplies the distance by `factor` (> 1 zooms out), clamped to a sane range.
    pub fn zoom(&mut self, factor: f32) {
        if factor.is_finite() && factor > 0.0 {
            self.distance = (self.distance * factor).clamp(0.1, 100.0);
        }
    }

    /// Pans the target in the camera plane by `dx, dy` pixels of a viewport `height` pixels tall.
    pub fn pan(&mut self, dx: f32, dy: f32, height: u32) {
        let (right, up) = self.right_up();
        let metres_per_pixel = 2.0 * self.distance * (0.5 * self.fov).tan() / height.max(1) as f32;
        self.target += (-right * dx + up * dy) * metres_per_pixel;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn target_projects_to_image_centre() {
        let cam = OrbitCamera {
            target: Vec3::new(0.3, 1.0, -0.2),
            yaw: 1.1,
            pitch: 0.4,
            distance: 3.0,
            fov: 0.8,
        };
        let (x, y) = cam.project(cam.target, 640, 480).unwrap();
        assert!((x - 320.0).abs() < 1e-3 && (y - 240.0).abs() < 1e-3, "{x} {y}");
    }

    #[test]
    fn up_is_up_on_screen() {
        let cam = OrbitCamera::default();
        let (_, y0) = cam.project(cam.target, 100, 100).unwrap();
        let (_, y1) = cam.project(cam.target + Vec3::Y * 0.1, 100, 100).unwrap();
        assert!(y1 < y0);
    }

    /// A floor point projects to the pixel it was picked at, and the ray hits what projects there.
    #[test]
    fn floor_point_inverts_project() {
        let cam = OrbitCamera {
            target: Vec3::new(0.3, 0.8, -0.2),
            yaw: 0.7,
            pitch: 0.35,
            distance: 4.0,
            fov: 0.8,
        };
        for p in [Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.2, 0.0, -0.7), Vec3::new(-0.5, 0.0, 1.1)] {
            let (x, y) = cam.project(p, 640, 480).unwrap();
            let q = cam.floor_point(x, y, 640, 480, 0.0).unwrap();
            assert!(q.distance(p) < 1e-3, "{p} → ({x}, {y}) → {q}");
        }
        let high = Vec3::new(0.2, 1.5, 0.1);
        let (x, y) = cam.project(high, 640, 480).unwrap();
        let (o, d) = cam.ray(x, y, 640, 480);
        assert!((high - o).cross(d).length() < 1e-3, "the ray passes through the projected point");
        // Above the horizon there is no floor.
        assert!(cam.floor_point(320.0, -5000.0, 640, 480, 0.0).is_none());
    }

    #[test]
    fn pitch_is_clamped() {
        let mut cam = OrbitCamera::default();
        cam.orbit(0.0, 1e6, 1.0);
        assert!(cam.pitch <= MAX_PITCH);
        assert!(cam.view_proj(1.0).is_finite());
    }
}
