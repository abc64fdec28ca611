//! Contact sheets: one image per batch of sequences, one row per sequence, so generated and
//! augmented data can be eyeballed at a glance — does the hand reach the handle, does the door
//! open with it, do the feet slide — without opening a viewer per sequence.
//!
//! Choices that make a sheet readable:
//! - Each row has one fixed camera framing the whole sequence (body over every frame, object at
//!   the sampled states, the pelvis path), so displacement between tiles is real motion, not a
//!   re-framed camera.
//! - The pelvis path is drawn on the floor (dark up to the tile's frame, light after it) and each
//!   foot plant (a run of `foot_contact` frames) is one coloured mark (left blue, right red): foot
//!   skating shows up as marks smeared along the path.
//! - There is no text rendering, so the frame index is a progress bar along the bottom of each
//!   tile: the whole sequence's timeline coloured by segment (one colour per label across the
//!   sheet), faded after the tile's frame, with a dark tick at it.
//!
//! Native only: it renders headless ([`HeadlessRenderer`], lavapipe where there is no GPU).
#![cfg(not(target_arch = "wasm32"))]

use glam::{Mat4, Vec3};

use super::MotionSequence;
use crate::body::Body;
use crate::demo_scene::{
    framing, skinned_mesh, static_mesh, BASE_COLOR, BODY_COLOR, HANDLE_COLOR, PART_COLOR,
};
use crate::error::{Error, Result};
use crate::object::articulated::split_handle;
use crate::object::{ArticulatedObject, ObjectState};
use crate::render::{HeadlessRenderer, OrbitCamera, PointInstance, RgbaImage, StaticMeshData};
use crate::skeleton::{forward_kinematics, joint_index};

/// Largest sheet side in pixels (a sheet is one CPU image; beyond this it is a mistake).
pub const MAX_SHEET_SIDE: u32 = 16384;
/// Smallest tile side: room for a body and a progress bar.
pub const MIN_TILE_SIDE: u32 = 16;

/// How far the body's skin reaches beyond its joints (head top, hands, belly), metres; pads the
/// joint bounds of frames that are not rendered.
const SKIN_MARGIN_M: f32 = 0.15;
const PATH_PAST: [f32; 4] = [0.20, 0.20, 0.24, 1.0];
const PATH_FUTURE: [f32; 4] = [0.62, 0.62, 0.66, 1.0];
const FOOT_COLORS: [[f32; 4]; 2] = [[0.15, 0.45, 0.95, 1.0], [0.95, 0.30, 0.20, 1.0]];
/// Segment colours (8-bit sRGB, Tableau 10 less its grey), given to labels in order of first appearance.
const SEGMENT_PALETTE: [[u8; 3]; 9] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [214, 39, 40],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [188, 189, 34],
    [23, 190, 207],
];
/// Timeline colour of frames no segment covers.
const NO_SEGMENT: [u8; 3] = [200, 200, 200];
const SEPARATOR: [u8; 3] = [70, 70, 76];

/// `count` frame indices spread evenly over `num_frames` frames, first and last included
/// (one tile shows the middle frame).
pub fn sample_frames(num_frames: usize, count: usize) -> Vec<usize> {
    match (num_frames, count) {
        (0, _) | (_, 0) => Vec::new(),
        (n, 1) => vec![(n - 1) / 2],
        (n, c) => {
            (0..c).map(|i| ((i * (n - 1)) as f64 / (c - 1) as f64).round() as usize).collect()
        }
    }
}

/// Renders `items` as a grid: row r shows sequence r at `frames_per_row` frames spread evenly over
/// it (see the module docs for what each tile shows). The image is
/// `frames_per_row · tile_px.0` × `items.len() · tile_px.1` pixels.
///
/// An object is drawn when one is given (built at its placement, e.g. with
/// [`MotionSequence::catalog_object`]); it then needs one state per frame. Errors on an invalid
/// sequence or size, and with [`Error::Render`] when no GPU adapter (not even lavapipe) exists.
pub fn contact_sheet(
    body: &Body,
    items: &[(MotionSequence, Option<ArticulatedObject>)],
    frames_per_row: usize,
    tile_px: (u32, u32),
) -> Result<RgbaImage> {
    let (tw, th) = tile_px;
    if items.is_empty() {
        return Err(Error::invalid("contact sheet: no sequences"));
    }
    if frames_per_row == 0 {
        return Err(Error::invalid("contact sheet: frames_per_row must be at least 1"));
    }
    if tw < MIN_TILE_SIDE || th < MIN_TILE_SIDE {
        return Err(Error::invalid(format!(
            "contact sheet: tile {tw}×{th} is smaller than {MIN_TILE_SIDE}×{MIN_TILE_SIDE}"
        )));
    }
    let sheet_w = u64::from(tw) * frames_per_row as u64;
    let sheet_h = u64::from(th) * items.len() as u64;
    if sheet_w > u64::from(MAX_SHEET_SIDE) || sheet_h > u64::from(MAX_SHEET_SIDE) {
        return Err(Error::invalid(format!(
            "contact sheet of {sheet_w}×{sheet_h} pixels exceeds {MAX_SHEET_SIDE} a side"
        )));
    }
    for (seq, object) in items {
        seq.validate_with_object(object.as_ref())?;
    }
    let (sheet_w, sheet_h) = (sheet_w as u32, sheet_h as u32);
    let mut sheet =
        RgbaImage::new(sheet_w, sheet_h, vec![255; sheet_w as usize * sheet_h as usize * 4])?;

    let labels = segment_labels(items);
    let mut headless = HeadlessRenderer::new(tw, th)?;
    let body_mesh = headless.renderer.add_skinned_mesh(&skinned_mesh(body), BODY_COLOR)?;
    for (row, (seq, object)) in items.iter().enumerate() {
        let frames = sample_frames(seq.num_frames(), frames_per_row);
        let row_view = RowView::new(body, seq, object.as_ref(), &frames, (tw, th));
        let r = &mut headless.renderer;
        r.clear_static_meshes();
        let mut pieces = Vec::new();
        if let Some(o) = object {
            for (mesh, frame) in object_pieces(o) {
                pieces.push((r.add_static_mesh(&mesh)?, frame));
            }
        }
        r.ground_style = Some(row_view.ground);
        for (col, &f) in frames.iter().enumerate() {
            let r = &mut headless.renderer;
            r.set_skinning_matrices(body_mesh, &body.skinning_matrices(&seq.poses[f]))?;
            if let Some(o) = object {
                let state =
                    ObjectState::from_joint_value(o.primary().joint.kind, seq.object_states[f]);
                for &(id, frame) in &pieces {
                    let m = match frame {
                        Some(i) => o.world_from_part(i, &state),
                        None => o.world_from_base(),
                    };
                    r.set_world_from_mesh(id, Mat4::from(m))?;
                }
            }
            r.set_points(&row_view.points(f));
            let tile = headless.render(&row_view.camera)?;
            let (x0, y0) = (col as u32 * tw, row as u32 * th);
            blit(&mut sheet, &tile, x0, y0);
            draw_progress_bar(&mut sheet, &labels, seq, f, (x0, y0), (tw, th));
            if col > 0 {
                fill(&mut sheet, (x0, y0), (1, th), SEPARATOR);
            }
            if row > 0 {
                fill(&mut sheet, (x0, y0), (tw, 1), SEPARATOR);
            }
        }
    }
    Ok(sheet)
}

/// [`contact_sheet`] written as a PNG (parent folders are created).
pub fn write_contact_sheet(
    path: impl AsRef<std::path::Path>,
    body: &Body,
    items: &[(MotionSequence, Option<ArticulatedObject>)],
    frames_per_row: usize,
    tile_px: (u32, u32),
) -> Result<()> {
    crate::render::write_png(path, &contact_sheet(body, items, frames_per_row, tile_px)?)
}

/// What stays fixed along one row: camera, ground, floor marks.
struct RowView {
    camera: OrbitCamera,
    ground: crate::render::GroundStyle,
    pelvis_floor: Vec<Vec3>,
    plants: Vec<PointInstance>,
    path_size: f32,
}

impl RowView {
    fn new(
        body: &Body,
        seq: &MotionSequence,
        object: Option<&ArticulatedObject>,
        frames: &[usize],
        tile: (u32, u32),
    ) -> Self {
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        let mut grow = |p: Vec3| {
            lo = lo.min(p);
            hi = hi.max(p);
        };
        let feet =
            [joint_index("left_foot").expect("joint"), joint_index("right_foot").expect("joint")];
        let mut foot_at = vec![[Vec3::ZERO; 2]; seq.num_frames()];
        for (f, pose) in seq.poses.iter().enumerate() {
            let joints = forward_kinematics(&body.skeleton, pose).positions();
            for p in &joints {
                grow(*p - Vec3::splat(SKIN_MARGIN_M));
                grow(*p + Vec3::splat(SKIN_MARGIN_M));
            }
            foot_at[f] = [joints[feet[0]], joints[feet[1]]];
        }
        for &f in frames {
            body.posed_vertices(&seq.poses[f]).into_iter().for_each(&mut grow);
            if let Some(o) = object {
                let state =
                    ObjectState::from_joint_value(o.primary().joint.kind, seq.object_states[f]);
                let (a, b) = o.world_mesh(&state).bounds();
                grow(a);
                grow(b);
            }
        }
        lo.y = lo.y.min(0.0); // the floor stays in view
        let (mut camera, ground) = framing((lo, hi));
        camera.distance = fitting_distance(&camera, (lo, hi), tile.0 as f32 / tile.1 as f32);
        // Marks scale with the framed extent so they stay a few pixels wide at any zoom.
        let extent = (hi - lo).max_element().max(0.5);
        let path_size = (0.012 * extent).clamp(0.01, 0.05);
        let mut plants = Vec::new();
        for side in 0..2 {
            let mut f = 0;
            while f < seq.num_frames() {
                if !seq.foot_contact[f][side] {
                    f += 1;
                    continue;
                }
                let start = f;
                while f < seq.num_frames() && seq.foot_contact[f][side] {
                    f += 1;
                }
                let p = foot_at[(start + f - 1) / 2][side];
                let size = 2.5 * path_size;
                plants.push(PointInstance {
                    position: [p.x, 0.5 * size, p.z],
                    color: FOOT_COLORS[side],
                    size,
                });
            }
        }
        let pelvis_floor =
            seq.root_path().iter().map(|p| Vec3::new(p.x, 0.5 * path_size, p.z)).collect();
        Self { camera, ground, pelvis_floor, plants, path_size }
    }

    /// Floor marks for the tile showing `frame`.
    fn points(&self, frame: usize) -> Vec<PointInstance> {
        let step = self.pelvis_floor.len().div_ceil(120).max(1);
        let mut pts: Vec<PointInstance> = self
            .pelvis_floor
            .iter()
            .enumerate()
            .filter(|(f, _)| f % step == 0)
            .map(|(f, p)| PointInstance {
                position: p.to_array(),
                color: if f <= frame { PATH_PAST } else { PATH_FUTURE },
                size: self.path_size,
            })
            .collect();
        pts.extend_from_slice(&self.plants);
        pts
    }
}

/// The smallest orbit distance at which all eight corners of `bounds` lie inside the view (with
/// a small margin) for an `aspect` (width / height) image. Tighter than
/// [`OrbitCamera::framing`]'s bounding sphere, which leaves a long walk's body tiny, and it
/// accounts for the horizontal field of view of narrow tiles.
fn fitting_distance(camera: &OrbitCamera, (lo, hi): (Vec3, Vec3), aspect: f32) -> f32 {
    const MARGIN: f32 = 0.92;
    let tan_v = (0.5 * camera.fov).tan() * MARGIN;
    let tan_h = tan_v * aspect;
    let back = camera.back();
    let (right, up) = camera.right_up();
    let mut d: f32 = 0.1;
    for i in 0..8 {
        let c = Vec3::new(
            if i & 1 == 0 { lo.x } else { hi.x },
            if i & 2 == 0 { lo.y } else { hi.y },
            if i & 4 == 0 { lo.z } else { hi.z },
        ) - camera.target;
        // Depth of the corner in front of an eye at target + back · d is d − c·back.
        let along = c.dot(back);
        d = d.max(along + c.dot(right).abs() / tan_h).max(along + c.dot(up).abs() / tan_v);
    }
    d
}

/// The object's renderer meshes (base, parts, handles in their own colour) and the part each
/// rides with (`None`: the base), as the demo scene draws them.
fn object_pieces(o: &ArticulatedObject) -> Vec<(StaticMeshData, Option<usize>)> {
    let mut pieces = Vec::new();
    let (base, base_handle) = split_handle(&o.base, o.base_handle_triangles);
    pieces.push((static_mesh(&base, BASE_COLOR), None));
    if o.base_handle_triangles > 0 {
        pieces.push((static_mesh(&base_handle, HANDLE_COLOR), None));
    }
    for (i, part) in o.parts.iter().enumerate() {
        let (body, handle) = split_handle(&part.mesh, part.handle_triangles);
        pieces.push((static_mesh(&body, PART_COLOR), Some(i)));
        if part.handle_triangles > 0 {
            pieces.push((static_mesh(&handle, HANDLE_COLOR), Some(i)));
        }
    }
    pieces
}

fn put(img: &mut RgbaImage, x: u32, y: u32, rgb: [u8; 3]) {
    if x < img.width && y < img.height {
        let i = (y as usize * img.width as usize + x as usize) * 4;
        img.pixels[i..i + 4].copy_from_slice(&[rgb[0], rgb[1], rgb[2], 255]);
    }
}

fn fill(img: &mut RgbaImage, (x0, y0): (u32, u32), (w, h): (u32, u32), rgb: [u8; 3]) {
    for y in y0..y0 + h {
        for x in x0..x0 + w {
            put(img, x, y, rgb);
        }
    }
}

fn blit(sheet: &mut RgbaImage, tile: &RgbaImage, x0: u32, y0: u32) {
    let row = tile.width as usize * 4;
    for y in 0..tile.height as usize {
        let dst = ((y0 as usize + y) * sheet.width as usize + x0 as usize) * 4;
        sheet.pixels[dst..dst + row].copy_from_slice(&tile.pixels[y * row..(y + 1) * row]);
    }
}

/// Every segment label of the sheet, in order of first appearance: label i gets palette colour
/// i (mod the palette), so one label has one colour across all rows and the first nine never
/// collide (a hash of the label would).
fn segment_labels(items: &[(MotionSequence, Option<ArticulatedObject>)]) -> Vec<&str> {
    let mut labels: Vec<&str> = Vec::new();
    for s in items.iter().flat_map(|(seq, _)| &seq.segments) {
        if !labels.contains(&s.label.as_str()) {
            labels.push(&s.label);
        }
    }
    labels
}

fn segment_color(labels: &[&str], label: &str) -> [u8; 3] {
    labels
        .iter()
        .position(|&l| l == label)
        .map_or(NO_SEGMENT, |i| SEGMENT_PALETTE[i % SEGMENT_PALETTE.len()])
}

/// The sequence's timeline across the bottom of a tile, at `frame`.
fn draw_progress_bar(
    img: &mut RgbaImage,
    labels: &[&str],
    seq: &MotionSequence,
    frame: usize,
    (x0, y0): (u32, u32),
    (w, h): (u32, u32),
) {
    let n = seq.num_frames().max(1);
    let bar_h = (h / 24).max(3);
    let top = y0 + h - bar_h;
    let frame_at = |x: u32| ((x as usize * n) / w as usize).min(n - 1);
    let tick = ((frame as f64 + 0.5) / n as f64 * w as f64) as u32;
    for x in 0..w {
        let f = frame_at(x);
        let base = seq
            .segments
            .iter()
            .find(|s| (s.start..s.end).contains(&f))
            .map_or(NO_SEGMENT, |s| segment_color(labels, &s.label));
        let c = if f > frame { base.map(|c| (c as u16 + 2 * 255).div_ceil(3) as u8) } else { base };
        let c = if x.abs_diff(tick.min(w - 1)) <= 1 { [20, 20, 20] } else { c };
        fill(img, (x0 + x, top), (1, bar_h), c);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::export::gltf_animation::tests::{
        placed_object, repo, shipped_body, synthetic_sequence,
    };
    use crate::object::ObjectCategory;
    use crate::render::compare_images;

    fn skip_gpu() -> bool {
        std::env::var("GIRAF_SKIP_GPU_TESTS").is_ok_and(|v| v == "1")
    }

    fn tile(sheet: &RgbaImage, row: u32, col: u32, (w, h): (u32, u32)) -> RgbaImage {
        let mut px = Vec::with_capacity((w * h * 4) as usize);
        for y in 0..h {
            let start = (((row * h + y) * sheet.width + col * w) * 4) as usize;
            px.extend_from_slice(&sheet.pixels[start..start + (w * 4) as usize]);
        }
        RgbaImage::new(w, h, px).unwrap()
    }

    #[test]
    fn frames_are_sampled_evenly_with_both_ends() {
        assert_eq!(sample_frames(10, 4), vec![0, 3, 6, 9]);
        assert_eq!(sample_frames(10, 1), vec![4]);
        assert_eq!(sample_frames(3, 5), vec![0, 1, 1, 2, 2]);
        assert_eq!(sample_frames(1, 3), vec![0, 0, 0]);
        assert!(sample_frames(0, 3).is_empty());
    }

    #[test]
    fn labels_get_distinct_colours_shared_across_rows() {
        let body = shipped_body();
        let mut a = synthetic_sequence(&body, 6, None);
        a.segments = vec![
            crate::data::Segment { start: 0, end: 2, label: "approach".into() },
            crate::data::Segment { start: 2, end: 6, label: "open".into() },
        ];
        let mut b = a.clone();
        b.segments = vec![crate::data::Segment { start: 0, end: 6, label: "open".into() }];
        let items = [(a, None), (b, None)];
        let labels = segment_labels(&items);
        assert_eq!(labels, ["approach", "open"]);
        assert_ne!(segment_color(&labels, "approach"), segment_color(&labels, "open"));
        assert_eq!(segment_color(&labels, "unknown"), NO_SEGMENT);
    }

    #[test]
    fn bad_requests_are_errors_before_any_rendering() {
        let body = shipped_body();
        let seq = synthetic_sequence(&body, 5, None);
        assert!(contact_sheet(&body, &[], 4, (64, 64)).is_err());
        assert!(contact_sheet(&body, &[(seq.clone(), None)], 0, (64, 64)).is_err());
        assert!(contact_sheet(&body, &[(seq.clone(), None)], 4, (8, 64)).is_err());
        assert!(contact_sheet(&body, &[(seq.clone(), None)], 4000, (64, 64)).is_err());
        let mut bad = seq.clone();
        bad.poses[2].root_translation.y = f32::NAN;
        assert!(contact_sheet(&body, &[(bad, None)], 4, (64, 64)).is_err());
        let (_, _, fridge) = placed_object(ObjectCategory::Refrigerator);
        let err = contact_sheet(&body, &[(seq, Some(fridge))], 4, (64, 64)).unwrap_err();
        assert!(err.to_string().contains("object_states"), "{err}");
    }

    #[test]
    fn two_sequence_sheet_shows_the_motion() {
        if skip_gpu() {
            eprintln!("GIRAF_SKIP_GPU_TESTS=1: skipping the contact sheet render");
            return;
        }
        let body = shipped_body();
        let (spec, placement, fridge) = placed_object(ObjectCategory::Refrigerator);
        let open = synthetic_sequence(&body, 24, Some((spec, placement, &fridge)));
        let mut walk = synthetic_sequence(&body, 30, None);
        walk.id = "test-walk".into();
        for (i, p) in walk.poses.iter_mut().enumerate() {
            p.root_translation.z += 0.05 * i as f32;
        }
        let items = vec![(open, Some(fridge)), (walk, None)];
        let tile_px = (96, 128);
        let sheet = contact_sheet(&body, &items, 4, tile_px)
            .expect("headless render (is a Vulkan driver such as lavapipe installed?)");
        crate::render::write_png(repo("target/test-artifacts/contact_sheet.png"), &sheet).unwrap();
        assert_eq!((sheet.width, sheet.height), (4 * 96, 2 * 128));
        let tiles: Vec<Vec<RgbaImage>> =
            (0..2).map(|r| (0..4).map(|c| tile(&sheet, r, c, tile_px)).collect()).collect();
        for (r, row) in tiles.iter().enumerate() {
            for c in 1..4 {
                let d = compare_images(&row[c - 1], &row[c], 12);
                assert!(
                    d.differing_fraction() > 0.01,
                    "row {r}: tiles {} and {c} look the same: {d:?}",
                    c - 1
                );
            }
            // Something is drawn: most of a tile is not the white sheet background.
            let white =
                row[0].pixels.chunks_exact(4).filter(|p| p[..3].iter().all(|&v| v == 255)).count();
            assert!(white < (tile_px.0 * tile_px.1 / 2) as usize, "row {r}: {white} white pixels");
        }
        assert!(compare_images(&tiles[0][0], &tiles[1][0], 12).differing_fraction() > 0.01);
        // The progress tick moves right across a row.
        let tick_x = |t: &RgbaImage| {
            (0..t.width)
                .find(|&x| t.pixel(x as i64, t.height as i64 - 1).unwrap()[..3] == [20, 20, 20])
                .unwrap()
        };
        let ticks: Vec<u32> = tiles[0].iter().map(tick_x).collect();
        assert!(ticks.windows(2).all(|w| w[0] < w[1]), "{ticks:?}");
    }
}
