//! Native headless render (wgpu on Vulkan; lavapipe on CI) of the shipped body in front of the
//! shipped refrigerator with its door half open and the BPS points shown — the same frame the
//! browser page builds (`giraf::demo_scene`) — compared with a committed reference image.
//!
//! Regenerate the reference after an intended visual change with
//! `GIRAF_UPDATE_REFERENCE=1 cargo test --test render_reference` and look at the PNG.
use std::path::PathBuf;

use giraf::body::Body;
use giraf::demo_scene::{demo_scene, LoadedObject};
use giraf::features::bps::BpsConfig;
use giraf::object::ArticulatedObject;
use giraf::render::{compare_images, read_png, render_scene, write_png};

const WIDTH: u32 = 320;
const HEIGHT: u32 = 240;
const DOOR_OPEN_RAD: f32 = 0.8;
/// Per-channel difference a pixel may have (rasteriser rounding at edges).
const CHANNEL_TOLERANCE: u8 = 24;
/// Fraction of pixels allowed beyond the tolerance.
const MAX_DIFFERING_FRACTION: f64 = 0.01;

fn repo(p: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(p)
}

fn load() -> (Body, LoadedObject) {
    let body = Body::from_glb(&std::fs::read(repo("assets/body.glb")).unwrap(), "assets/body.glb")
        .unwrap();
    let fridge = ArticulatedObject::from_glb(
        &std::fs::read(repo("assets/objects/refrigerator.glb")).unwrap(),
        "assets/objects/refrigerator.glb",
    )
    .unwrap();
    (body, LoadedObject::new(fridge, BpsConfig::default()).unwrap())
}

#[test]
fn body_and_refrigerator_match_reference() {
    let (body, fridge) = load();
    let scene = demo_scene(&body, &fridge, DOOR_OPEN_RAD, true);
    let image = render_scene(&scene, WIDTH, HEIGHT)
        .expect("headless render (needs a Vulkan driver: mesa-vulkan-drivers)");
    std::fs::create_dir_all(repo("artifacts")).unwrap();
    write_png(repo("artifacts/render_reference_actual.png"), &image).unwrap();

    // The body and the object are where the camera says they are.
    let background = image.pixel(2, 2).unwrap();
    let project = |p: glam::Vec3| scene.camera.project(p, WIDTH, HEIGHT).unwrap();
    let chest = body.skeleton.rest_positions[giraf::skeleton::joint_index("spine3").unwrap()];
    let world_from_body = giraf::demo_scene::world_from_body(Some(fridge.bounds(0.0)));
    let (lo, hi) = fridge.bounds(DOOR_OPEN_RAD);
    for (what, world) in [
        ("body chest", world_from_body.transform_point3(chest)),
        ("refrigerator centre", 0.5 * (lo + hi)),
    ] {
        let (x, y) = project(world);
        let px = image.pixel(x as i64, y as i64).unwrap();
        assert_ne!(px, background, "{what} at ({x:.0}, {y:.0}) is background");
    }

    let reference_path = repo("tests/reference/body_refrigerator.png");
    if std::env::var_os("GIRAF_UPDATE_REFERENCE").is_some() {
        write_png(&reference_path, &image).unwrap();
        return;
    }
    let reference = read_png(&reference_path)
        .expect("reference image (regenerate with GIRAF_UPDATE_REFERENCE=1)");
    let diff = compare_images(&image, &reference, CHANNEL_TOLERANCE);
    assert!(
        diff.within(MAX_DIFFERING_FRACTION),
        "render differs from tests/reference/body_refrigerator.png: {diff:?} (actual in artifacts/)"
    );
}

#[test]
fn opening_the_door_changes_the_picture() {
    let (body, fridge) = load();
    let closed = render_scene(&demo_scene(&body, &fridge, 0.0, false), WIDTH, HEIGHT).unwrap();
    let open = render_scene(&demo_scene(&body, &fridge, 1.5, false), WIDTH, HEIGHT).unwrap();
    let diff = compare_images(&closed, &open, CHANNEL_TOLERANCE);
    assert!(diff.differing_fraction() > 0.02, "door swing barely changed the image: {diff:?}");
}
