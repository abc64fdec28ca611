//! Headless render tests on whatever Vulkan adapter exists (lavapipe in CI). They fail when no
//! adapter is found unless `GIRAF_SKIP_GPU_TESTS=1` is set.

use glam::{Mat4, Quat, Vec3};

use super::*;

const W: u32 = 320;
const H: u32 = 240;
const BAR_COLOR: [f32; 4] = [0.15, 0.35, 0.95, 1.0];
const BOX_COLOR: [f32; 4] = [0.95, 0.5, 0.1, 1.0];
const POINT_COLOR: [f32; 4] = [1.0, 0.0, 0.0, 1.0];
/// The bar's middle joint (where bone 1 starts).
const ELBOW: Vec3 = Vec3::new(0.0, 1.0, 0.0);

fn skip_gpu() -> bool {
    std::env::var("GIRAF_SKIP_GPU_TESTS").is_ok_and(|v| v == "1")
}

/// A 1.6 m bar along x at height 1 m, 0.16 m thick, 16 segments; bone 0 for x < 0, bone 1 for
/// x > 0, blended over the two middle rings.
fn two_bone_bar() -> SkinnedMeshData {
    let segments = 16;
    let half = 0.08;
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    let mut joints = Vec::new();
    let mut weights = Vec::new();
    let mut indices = Vec::new();
    let ring = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)];
    for s in 0..=segments {
        let x = -0.8 + 1.6 * s as f32 / segments as f32;
        let w1 = ((x + 0.1) / 0.2).clamp(0.0, 1.0);
        for (y, z) in ring {
            positions.push([x, ELBOW.y + y * half, z * half]);
            normals.push(Vec3::new(0.0, y, z).normalize().to_array());
            joints.push([0, 1, 0, 0]);
            weights.push([1.0 - w1, w1, 0.0, 0.0]);
        }
    }
    for s in 0..segments as u32 {
        for k in 0..4u32 {
            let a = s * 4 + k;
            let b = s * 4 + (k + 1) % 4;
            let (c, d) = (a + 4, b + 4);
            indices.extend_from_slice(&[a, b, d, a, d, c]);
        }
    }
    // End caps.
    let last = segments as u32 * 4;
    indices.extend_from_slice(&[
        0,
        2,
        1,
        0,
        3,
        2,
        last,
        last + 1,
        last + 2,
        last,
        last + 2,
        last + 3,
    ]);
    SkinnedMeshData { positions, normals, joints, weights, indices }
}

/// Skinning matrices bending bone 1 by `angle` about +z at the elbow.
fn bend(angle: f32) -> Vec<Mat4> {
    let m = Mat4::from_translation(ELBOW)
        * Mat4::from_quat(Quat::from_rotation_z(angle))
        * Mat4::from_translation(-ELBOW);
    vec![Mat4::IDENTITY, m]
}

fn camera() -> OrbitCamera {
    OrbitCamera {
        target: Vec3::new(0.0, 0.8, 0.0),
        yaw: 0.0,
        pitch: 0.2,
        distance: 4.5,
        fov: 45f32.to_radians(),
    }
}

const BOX_CENTER: Vec3 = Vec3::new(-1.5, 0.25, 0.0);
const POINTS_AT: [Vec3; 3] =
    [Vec3::new(1.3, 1.3, 0.0), Vec3::new(1.5, 1.5, 0.0), Vec3::new(1.7, 1.3, 0.0)];

fn scene(angle: f32) -> Scene {
    Scene {
        camera: camera(),
        skinned_meshes: vec![SkinnedMeshInstance {
            mesh: two_bone_bar(),
            world_from_bind: bend(angle),
            color: BAR_COLOR,
        }],
        static_meshes: vec![StaticMeshInstance {
            mesh: StaticMeshData::cuboid(Vec3::splat(-0.25), Vec3::splat(0.25), BOX_COLOR),
            world_from_mesh: Mat4::from_translation(BOX_CENTER),
            heat: None,
        }],
        points: POINTS_AT
            .iter()
            .map(|p| PointInstance { position: p.to_array(), color: POINT_COLOR, size: 0.12 })
            .collect(),
        ..Scene::default()
    }
}

fn pixel_at(img: &RgbaImage, world: Vec3) -> [u8; 4] {
    let (x, y) = camera().project(world, img.width, img.height).expect("in front of the camera");
    img.pixel(x.floor() as i64, y.floor() as i64).expect("inside the image")
}

fn is_bar(p: [u8; 4]) -> bool {
    p[2] as i32 > p[0] as i32 + 40
}
fn is_box(p: [u8; 4]) -> bool {
    p[0] as i32 > p[2] as i32 + 60
}
fn is_point(p: [u8; 4]) -> bool {
    p[0] as i32 > p[1] as i32 + 80 && p[0] as i32 > p[2] as i32 + 80
}

fn render(angle: f32) -> Option<RgbaImage> {
    if skip_gpu() {
        eprintln!("GIRAF_SKIP_GPU_TESTS=1: skipping a GPU render test");
        return None;
    }
    let img = render_scene(&scene(angle), W, H)
        .expect("headless render (is a Vulkan driver such as lavapipe installed?)");
    if let Ok(dir) = std::env::var("GIRAF_RENDER_TEST_OUT") {
        let _ = write_png(std::path::Path::new(&dir).join(format!("bar_{angle:.2}.png")), &img);
    }
    Some(img)
}

#[test]
fn headless_scene_draws_bar_box_and_points_where_projected() {
    let Some(img) = render(0.0) else { return };
    assert_eq!(img.pixels.len(), (W * H * 4) as usize);
    let bar = pixel_at(&img, Vec3::new(-0.4, ELBOW.y, 0.0));
    let tip = pixel_at(&img, Vec3::new(0.6, ELBOW.y, 0.0));
    let cube = pixel_at(&img, BOX_CENTER);
    let point = pixel_at(&img, POINTS_AT[1]);
    let sky = img.pixel(2, 2).unwrap();
    assert!(is_bar(bar) && is_bar(tip), "bar pixels {bar:?} {tip:?}");
    assert!(is_box(cube), "box pixel {cube:?}");
    assert!(is_point(point), "point pixel {point:?}");
    // The top-left corner is background (sRGB ≈ 0.93, 0.94, 0.96).
    assert!(sky.iter().take(3).all(|&c| c > 220), "background {sky:?}");
    assert_eq!(sky[3], 255);
}

#[test]
fn bending_the_bone_moves_the_tip_pixels() {
    let (Some(straight), Some(bent)) = (render(0.0), render(std::f32::consts::FRAC_PI_2)) else {
        return;
    };
    let old_tip = Vec3::new(0.6, ELBOW.y, 0.0);
    let new_tip = ELBOW + Vec3::new(0.0, 0.6, 0.0);
    assert!(is_bar(pixel_at(&straight, old_tip)));
    assert!(!is_bar(pixel_at(&straight, new_tip)), "{:?}", pixel_at(&straight, new_tip));
    assert!(
        !is_bar(pixel_at(&bent, old_tip)),
        "old tip still drawn: {:?}",
        pixel_at(&bent, old_tip)
    );
    assert!(is_bar(pixel_at(&bent, new_tip)), "bent tip not drawn: {:?}", pixel_at(&bent, new_tip));
    // Bone 0 did not move.
    assert!(is_bar(pixel_at(&bent, Vec3::new(-0.5, ELBOW.y, 0.0))));
    let diff = compare_images(&straight, &bent, 8);
    assert!(diff.differing_pixels > 200 && diff.differing_fraction() < 0.5, "{diff:?}");
}

#[test]
fn ground_is_darker_next_to_the_box_than_far_away() {
    let Some(img) = render(0.0) else { return };
    let lum = |p: [u8; 4]| p[0] as f32 + p[1] as f32 + p[2] as f32;
    // A ground point just in front of the box (towards the camera), and one far to the side.
    let near = pixel_at(&img, BOX_CENTER + Vec3::new(0.0, -0.25, 0.3));
    let far = pixel_at(&img, Vec3::new(0.0, 0.0, 1.2));
    assert!(lum(near) + 15.0 < lum(far), "contact shadow: near {near:?} far {far:?}");
}

#[test]
fn rendering_is_deterministic() {
    let (Some(a), Some(b)) = (render(0.3), render(0.3)) else { return };
    assert!(compare_images(&a, &b, 0).within(0.0));
}

#[test]
fn an_instance_without_backends_reports_a_render_error() {
    let instance = wgpu::Instance::new(wgpu::InstanceDescriptor {
        backends: wgpu::Backends::empty(),
        ..wgpu::InstanceDescriptor::new_without_display_handle()
    });
    let err = pollster::block_on(context::RenderContext::new(&instance, None, None)).unwrap_err();
    assert!(matches!(err, crate::Error::Render(_)), "{err}");
    assert!(err.to_string().contains("no GPU adapter"), "{err}");
}

#[test]
fn invalid_meshes_are_rejected_before_upload() {
    let mut bar = two_bone_bar();
    bar.weights.pop();
    assert!(bar.validate().is_err());
    let mut bar = two_bone_bar();
    bar.joints[0] = [64, 0, 0, 0];
    assert!(bar.validate().is_err());
    let mut cube = StaticMeshData::cuboid(Vec3::ZERO, Vec3::ONE, BOX_COLOR);
    cube.indices.push(1000);
    assert!(cube.validate().is_err());
}

#[test]
fn cpu_skinning_matches_the_bend() {
    let bar = two_bone_bar();
    let posed = bar.skinned_positions(&bend(std::f32::consts::FRAC_PI_2));
    let tip = posed.iter().map(|p| p.y).fold(f32::MIN, f32::max);
    // The 0.8 m bone stands upright; its thickness now lies along x.
    assert!((tip - (ELBOW.y + 0.8)).abs() < 1e-3, "{tip}");
}

#[test]
fn catalog_object_with_bps_points_renders_and_the_part_moves() {
    use crate::demo_scene::{framing, LoadedObject};
    use crate::features::bps::BpsConfig;
    use crate::object::{ArticulatedObject, ObjectCategory};
    if skip_gpu() {
        return;
    }
    let object = ArticulatedObject::catalog(ObjectCategory::Refrigerator);
    let loaded =
        LoadedObject::new(object, BpsConfig { num_points: 256, ..BpsConfig::default() }).unwrap();
    let (lo, hi) = loaded.state_range();
    assert!(hi > lo);
    let (camera, ground) = framing(loaded.bounds(0.0));
    let scene_at = |value: f32| Scene {
        camera,
        static_meshes: loaded.static_meshes(value),
        points: loaded.bps_points(value),
        ground: Some(ground),
        ..Scene::default()
    };
    let (closed, open) = (scene_at(0.0), scene_at(hi.min(1.2)));
    assert_eq!(closed.points.len(), 256);
    let a = render_scene(&closed, W, H).unwrap();
    let b = render_scene(&open, W, H).unwrap();
    if let Ok(dir) = std::env::var("GIRAF_RENDER_TEST_OUT") {
        let _ = write_png(std::path::Path::new(&dir).join("refrigerator_closed.png"), &a);
        let _ = write_png(std::path::Path::new(&dir).join("refrigerator_open.png"), &b);
    }
    // The object's centre is covered by something that is not background.
    let (olo, ohi) = loaded.bounds(0.0);
    let c = pixel_at_cam(&camera, &a, 0.5 * (olo + ohi));
    assert!(c[..3].iter().any(|&v| v < 215), "object centre {c:?}");
    // The door and the BPS points riding with it swing: the images differ substantially.
    let diff = compare_images(&a, &b, 10);
    assert!(diff.differing_fraction() > 0.02, "{diff:?}");
}

/// The heatmap: with a heat point on the box's front face, the pixel under it turns hot
/// (yellow-white: red and green high, blue low), a face pixel beyond the radius turns the cold
/// colour (dark, blue dominant), and without heat the face keeps its orange albedo.
#[test]
fn surface_heat_glows_under_its_point_and_is_cold_beyond_the_radius() {
    let Some(plain) = render(0.0) else { return };
    let front = BOX_CENTER + Vec3::new(0.0, 0.0, 0.25);
    let mut heated = scene(0.0);
    heated.static_meshes[0].heat = Some(SurfaceHeat {
        points: vec![front + Vec3::new(0.0, 0.0, 0.01)],
        weights: vec![],
        radius_m: 0.15,
    });
    let img = render_scene(&heated, W, H).unwrap();
    if let Ok(dir) = std::env::var("GIRAF_RENDER_TEST_OUT") {
        let _ = write_png(std::path::Path::new(&dir).join("surface_heat.png"), &img);
    }
    let hot = pixel_at(&img, front);
    let far = pixel_at(&img, front + Vec3::new(0.18, 0.18, 0.0));
    let orange = pixel_at(&plain, front);
    assert!(hot[0] > 150 && hot[1] > 120 && (hot[2] as i32) < hot[1] as i32 - 30, "hot {hot:?}");
    // Yellower than the plain orange albedo under the same light.
    assert!(
        hot[1] as f32 / hot[0] as f32 > orange[1] as f32 / orange[0] as f32 + 0.15,
        "hot {hot:?} vs plain {orange:?}"
    );
    assert!((far[2] as i32) > far[0] as i32 && far[0] < 90, "cold {far:?}");
    assert!(is_box(pixel_at(&plain, front + Vec3::new(0.18, 0.18, 0.0))));
    // The bar and the ground are untouched.
    let bar = Vec3::new(-0.4, ELBOW.y, 0.0);
    assert_eq!(pixel_at(&img, bar), pixel_at(&plain, bar));
    // Bad heat is refused, naming the problem.
    let mut renderer_scene = scene(0.0);
    renderer_scene.static_meshes[0].heat =
        Some(SurfaceHeat { points: vec![Vec3::NAN], weights: vec![], radius_m: 0.1 });
    let err = render_scene(&renderer_scene, W, H).unwrap_err().to_string();
    assert!(err.contains("surface heat"), "{err}");
}

/// A heat point's weight caps its glow: the same spot at weight 0.5 renders red, not the
/// yellow-white of weight 1 (the whole-clip heatmap's brief touches), and a weight out of
/// (0, 1] is refused.
#[test]
fn surface_heat_weights_cap_the_glow() {
    let front = BOX_CENTER + Vec3::new(0.0, 0.0, 0.25);
    let point = front + Vec3::new(0.0, 0.0, 0.01);
    let with_weight = |w: f32| {
        let mut s = scene(0.0);
        s.static_meshes[0].heat =
            Some(SurfaceHeat { points: vec![point], weights: vec![w], radius_m: 0.15 });
        render_scene(&s, W, H)
    };
    let Some(full) = render(0.0).map(|_| with_weight(1.0).unwrap()) else { return };
    let faint = with_weight(0.5).unwrap();
    let (hot, warm) = (pixel_at(&full, front), pixel_at(&faint, front));
    assert!(hot[1] as i32 > warm[1] as i32 + 60, "weight 1 {hot:?} vs 0.5 {warm:?}");
    assert!(warm[0] > warm[2], "a faint spot is still warmer than the cold colour: {warm:?}");
    let err = with_weight(1.5).unwrap_err().to_string();
    assert!(err.contains("weight"), "{err}");
}

fn pixel_at_cam(cam: &OrbitCamera, img: &RgbaImage, world: Vec3) -> [u8; 4] {
    let (x, y) = cam.project(world, img.width, img.height).unwrap();
    img.pixel(x as i64, y as i64).unwrap()
}
