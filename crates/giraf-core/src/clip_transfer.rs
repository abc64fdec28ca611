//! A generated clip as bytes, and back: what the page's model worker posts to the page. The
//! worker and the page each run their own instance of the wasm, with separate memories, so a
//! clip cannot cross as a wasm object. It crosses as one buffer: a small JSON header (the
//! motion JSON every export uses, `giraf-motion-v1` with the request, minus its per-frame
//! arrays; the model-frame stride; the clip's overview — charts, heatmap spots, camera track —
//! which the worker computes so the page only parses), then the per-frame arrays as raw
//! little-endian f32: parsing ~100,000 decimal floats took the page's main thread ~40 ms.
//!
//! Layout: [`MAGIC`], the header's length (u32 LE), the header (padded with spaces to 4 bytes),
//! then per frame the root (3) and every joint's 6D rotation (6 × joints), then the part's
//! states (`object_states` of them, 0 without an object).
//!
//! What comes back is what the page shows and exports: the 30 fps poses and states (the 6D
//! round trip re-orthonormalises the rotations, ~1e-6), the model frames' phase, effectors and
//! contacts. A model frame's pose and state are the 30 fps frame it falls on (after the hand
//! coupling), not the raw decoded one.
use serde::{Deserialize, Serialize};

use crate::clip_view::ClipView;
use crate::data::sequence::MotionSequence;
use crate::error::{Error, Result};
use crate::generate::{Generated, UPLOAD_PREFIX};
use crate::model::motion_features::DecodedFrame;
use crate::motion_file::MotionFile;
use crate::object::ArticulatedObject;
use crate::skeleton::{matrix_to_6d, NUM_JOINTS};

/// The first bytes of a transfer; a page and a worker from different builds refuse each other.
pub const MAGIC: &[u8; 8] = b"GIRAFCT2";

/// Floats per frame in the raw part: the root and the joints' 6D rotations.
const FRAME_FLOATS: usize = 3 + NUM_JOINTS * 6;

#[derive(Serialize, Deserialize)]
struct Header {
    /// The motion file without its per-frame arrays.
    motion: MotionFile,
    /// 30 fps frames per model frame.
    stride: usize,
    view: Option<ClipView>,
    frames: usize,
    object_states: usize,
}

/// A clip read back from its transfer bytes.
pub struct ReceivedClip {
    pub generated: Generated,
    /// The placed object it was generated for.
    pub object: Option<ArticulatedObject>,
    /// Its motion file without the per-frame arrays (`MotionFile::set_frames` puts them back
    /// from `generated.sequence` for an export).
    pub motion: MotionFile,
    pub stride: usize,
    pub view: Option<ClipView>,
}

/// The transfer bytes of a clip: its motion file (its per-frame arrays are not read,
/// `sequence` supplies them), its model-frame stride and its overview.
pub fn encode(
    motion: &MotionFile,
    sequence: &MotionSequence,
    stride: usize,
    view: Option<&ClipView>,
) -> Vec<u8> {
    let header = Header {
        motion: motion.without_frames(),
        stride,
        view: view.cloned(),
        frames: sequence.num_frames(),
        object_states: sequence.object_states.len(),
    };
    let mut json = serde_json::to_vec(&header).expect("a clip header serialises");
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    let floats = sequence.num_frames() * FRAME_FLOATS + sequence.object_states.len();
    let mut out = Vec::with_capacity(MAGIC.len() + 4 + json.len() + 4 * floats);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(&json);
    for p in &sequence.poses {
        for v in p.root_translation.to_array() {
            out.extend_from_slice(&v.to_le_bytes());
        }
        for m in &p.rotations {
            for v in matrix_to_6d(*m) {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
    }
    for v in &sequence.object_states {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}

/// Reads transfer bytes. The object is rebuilt from the motion's spec and placement: catalog
/// objects from their parameters, uploaded ones (`upload:<file>`) from `uploads` (the same
/// list the worker's model holds). `source` names the bytes in errors.
pub fn decode(
    bytes: &[u8],
    source: &str,
    uploads: &[(String, ArticulatedObject)],
) -> Result<ReceivedClip> {
    let bad = |m: String| Error::invalid(format!("clip {source}: {m}"));
    if bytes.len() < MAGIC.len() + 4 || &bytes[..MAGIC.len()] != MAGIC {
        return Err(bad(format!(
            "not a clip transfer of this build (expected it to start with {:?}: the page and its worker come from different builds?)",
            std::str::from_utf8(MAGIC).unwrap_or("?")
        )));
    }
    let at = MAGIC.len();
    let len = u32::from_le_bytes(bytes[at..at + 4].try_into().expect("4 bytes")) as usize;
    let body = &bytes[at + 4..];
    if len > body.len() || !len.is_multiple_of(4) {
        return Err(bad(format!("a header of {len} bytes in {} bytes", body.len())));
    }
    let header: Header =
        serde_json::from_slice(&body[..len]).map_err(|e| bad(format!("header: {e}")))?;
    if header.stride == 0 || header.frames == 0 {
        return Err(bad(format!("{} frames at a stride of {}", header.frames, header.stride)));
    }
    let raw = &body[len..];
    let floats = header.frames * FRAME_FLOATS + header.object_states;
    if raw.len() != 4 * floats {
        return Err(bad(format!(
            "{} bytes of frames, {} frames and {} states need {}",
            raw.len(),
            header.frames,
            header.object_states,
            4 * floats
        )));
    }
    let values: Vec<f32> =
        raw.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes"))).collect();
    let (poses, states) = values.split_at(header.frames * FRAME_FLOATS);
    let full = MotionFile {
        root_translation: poses.chunks_exact(FRAME_FLOATS).map(|f| [f[0], f[1], f[2]]).collect(),
        rotations_6d: poses.chunks_exact(FRAME_FLOATS).map(|f| f[3..].to_vec()).collect(),
        object_state: states.to_vec(),
        ..header.motion.clone()
    };
    let (sequence, object) = full.to_sequence(source, |spec, placement| match spec {
        crate::data::sequence::ObjectSpec::Glb { path, .. } => {
            let name = format!("{UPLOAD_PREFIX}{path}");
            let (_, o) = uploads.iter().find(|(n, _)| *n == name).ok_or_else(|| {
                bad(format!("it names the uploaded object {path:?}, which is not loaded here"))
            })?;
            let mut o = o.clone();
            o.placement = placement;
            Ok(o)
        }
        catalog => catalog.build_catalog(placement),
    })?;
    let n = sequence.num_frames();
    let model = &header.motion.model_frames;
    if model.is_empty() || (model.len() - 1) * header.stride + 1 != n {
        return Err(bad(format!(
            "{} model frames at a stride of {} do not make {n} frames",
            model.len(),
            header.stride
        )));
    }
    let frames = model
        .iter()
        .enumerate()
        .map(|(i, m)| {
            let at = i * header.stride;
            DecodedFrame {
                pose: sequence.poses[at].clone(),
                object_state: sequence.object_states.get(at).copied().unwrap_or(0.0),
                locomotion: m.locomotion,
                effectors: m.effectors.map(glam::Vec3::from_array),
                contacts: m.contacts.clone(),
            }
        })
        .collect();
    match (&header.view, &object) {
        (Some(v), Some(o)) => v.check(n, o).map_err(|e| bad(e.to_string()))?,
        (None, None) => {}
        _ => return Err(bad("an overview needs an object, and an object an overview".into())),
    }
    Ok(ReceivedClip {
        generated: Generated { sequence, frames, decoding: Default::default() },
        object,
        motion: header.motion,
        stride: header.stride,
        view: header.view,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generate::tests::{scene, tiny_bundle};
    use crate::generate::{finish, prepare, sample_clip, SampleOptions};

    /// A tiny model's clip through the transfer: the same frames, states, phases and overview,
    /// and the same exports; a damaged transfer is refused with the problem named.
    #[test]
    fn a_clip_survives_the_transfer() {
        let rig = crate::data::rig::tests::test_rig();
        let b = tiny_bundle(2.0);
        let s = scene(&rig.skeleton);
        let p = prepare(&b, &rig.skeleton, &s, &[0.1; 8]).unwrap();
        let o = SampleOptions { windows: 2, ..SampleOptions::from_bundle(&b, 5) };
        let rows = sample_clip(&b, &p, &o, &burn::tensor::Device::flex())
            .unwrap()
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        let g = finish(&b, &s, &p, rows, "open the microwave", 5).unwrap();
        let object = &s.object.as_ref().unwrap().1;
        let seq = &g.sequence;
        let view =
            ClipView::new(&rig.skeleton, object, &seq.poses, &seq.object_states, seq.fps).unwrap();
        let stride = b.config.denoiser.frame_stride();
        let bytes = encode(&MotionFile::of(&g, &s, 5), &g.sequence, stride, Some(&view));
        let got = decode(&bytes, "test", &[]).unwrap();

        let (a, r) = (&g.sequence, &got.generated.sequence);
        assert_eq!(a.num_frames(), r.num_frames());
        assert_eq!(a.object_states, r.object_states);
        assert_eq!(a.fps, r.fps);
        for (pa, pr) in a.poses.iter().zip(&r.poses) {
            assert_eq!(pa.root_translation, pr.root_translation);
            // The transfer stores 6D and re-orthonormalises; the decoded poses' matrices are
            // orthonormal only to ~1e-5 (seen: 1.1e-5 on one run in two), so the exact
            // reference is the source through the same 6D round trip.
            for (ma, mr) in pa.rotations.iter().zip(&pr.rotations) {
                let expected = crate::skeleton::rotation6d::matrix_from_6d(
                    crate::skeleton::rotation6d::matrix_to_6d(*ma),
                );
                assert!(expected.abs_diff_eq(*mr, 1e-6), "{expected:?} vs {mr:?}");
                assert!(ma.abs_diff_eq(*mr, 1e-4), "{ma:?} vs {mr:?}");
            }
        }
        assert_eq!(g.frames.len(), got.generated.frames.len());
        for (fa, fr) in g.frames.iter().zip(&got.generated.frames) {
            assert_eq!(fa.locomotion, fr.locomotion);
            assert_eq!(fa.effectors, fr.effectors);
            assert_eq!(fa.contacts, fr.contacts);
        }
        assert_eq!(got.object.as_ref(), Some(object));
        let v = got.view.as_ref().unwrap();
        assert_eq!(v.hand_distances, view.hand_distances);
        assert_eq!(v.state_fractions, view.state_fractions);
        assert_eq!(v.focus_targets, view.focus_targets);
        assert_eq!(v.heat_spot_count(), view.heat_spot_count());
        assert_eq!(got.stride, stride);
        // The motion JSON without its per-frame arrays, which come back from the sequence.
        let want = MotionFile::of(&g, &s, 5);
        assert_eq!(got.motion, want.without_frames());
        let mut full = got.motion.clone();
        full.set_frames(&got.generated.sequence);
        assert_eq!(full.root_translation, want.root_translation);
        assert_eq!(full.object_state, want.object_state);

        // Damage: another build's bytes, a cut buffer, a missing model frame, an unknown
        // upload, a short overview, not a transfer at all. The header is re-encoded with the
        // same frames behind it.
        let header_of = |b: &[u8]| {
            let len = u32::from_le_bytes(b[8..12].try_into().unwrap()) as usize;
            (
                serde_json::from_slice::<serde_json::Value>(&b[12..12 + len]).unwrap(),
                b[12 + len..].to_vec(),
            )
        };
        let with_header = |h: &serde_json::Value, raw: &[u8]| {
            let mut json = serde_json::to_vec(h).unwrap();
            while !json.len().is_multiple_of(4) {
                json.push(b' ');
            }
            let mut out = MAGIC.to_vec();
            out.extend_from_slice(&(json.len() as u32).to_le_bytes());
            out.extend_from_slice(&json);
            out.extend_from_slice(raw);
            out
        };
        let refused = |b: &[u8]| decode(b, "w", &[]).err().unwrap().to_string();
        let mut other = bytes.clone();
        other[7] = b'1';
        assert!(refused(&other).contains("different builds"));
        assert!(refused(&bytes[..bytes.len() - 4]).contains("bytes of frames"));
        let (h, raw) = header_of(&bytes);
        let mut h1 = h.clone();
        h1["motion"]["model_frames"].as_array_mut().unwrap().pop();
        assert!(refused(&with_header(&h1, &raw)).contains("model frames at a stride"));
        let mut h2 = h.clone();
        h2["motion"]["object"]["spec"] =
            serde_json::json!({ "kind": "glb", "name": "box", "path": "box.glb" });
        assert!(refused(&with_header(&h2, &raw)).contains("\"box.glb\", which is not loaded here"));
        let mut h3 = h.clone();
        h3["view"]["state_fractions"].as_array_mut().unwrap().pop();
        assert!(refused(&with_header(&h3, &raw)).contains("state_fractions"));
        assert!(refused(b"{not a transfer}").contains("clip w:"));
        // A NaN in the frames (the first root) is refused by the motion check.
        let mut nan = bytes.clone();
        let start = 12 + u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize;
        nan[start..start + 4].copy_from_slice(&f32::NAN.to_le_bytes());
        assert!(refused(&nan).contains("finite"), "{}", refused(&nan));
    }
}
