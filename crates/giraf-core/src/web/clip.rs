//! `GeneratedClip`: a generated motion in the page and its exports.
use wasm_bindgen::prelude::*;

use crate::body::Body;
use crate::object::ArticulatedObject;

use super::JsResult;

/// A generated clip in the page: 30 fps poses and object states, the model-rate predictions,
/// and its exports. Made by [`GirafModel::generate`].
#[wasm_bindgen]
pub struct GeneratedClip {
    pub(super) generated: crate::generate::Generated,
    pub(super) object: Option<ArticulatedObject>,
    pub(super) body: Body,
    pub(super) stride: usize,
    pub(super) motion: crate::motion_file::MotionFile,
    /// Charts, heatmap and camera track (`None` without an object).
    pub(super) view: Option<crate::clip_view::ClipView>,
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
        if f[i].locomotion {
            "locomotion".into()
        } else {
            "interaction".into()
        }
    }

    /// Per 30 fps frame, 1 where the model predicted locomotion, 0 interaction (one call for
    /// the phase strip: a call into the wasm costs far more than the loop would).
    pub fn locomotion_mask(&self) -> Vec<u8> {
        let f = &self.generated.frames;
        (0..self.frames() as usize)
            .map(|i| f[(i / self.stride).min(f.len() - 1)].locomotion as u8)
            .collect()
    }

    /// The part's joint value per 30 fps frame (radians or metres; empty without an object).
    pub fn object_states(&self) -> Vec<f32> {
        self.generated.sequence.object_states.clone()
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

    /// Each hand's distance to the part per 30 fps frame, metres: `[left, right]` pairs (empty
    /// without an object). What the chart under the timeline plots.
    pub fn hand_distances(&self) -> Vec<f32> {
        self.view
            .as_ref()
            .map_or_else(Vec::new, |v| v.hand_distances.iter().flatten().copied().collect())
    }

    /// The part's state per 30 fps frame as a fraction of its range (0 = closed).
    pub fn state_fractions(&self) -> Vec<f32> {
        self.view.as_ref().map_or_else(Vec::new, |v| v.state_fractions.clone())
    }

    /// Spots on the clip's contact heatmap (0: no hand came within 3 cm of the part).
    pub fn heat_spots(&self) -> u32 {
        self.view.as_ref().map_or(0, |v| v.heat_spot_count() as u32)
    }

    /// Animated glTF (body + object), ready to download.
    pub fn to_glb(&self) -> JsResult<Vec<u8>> {
        crate::export::gltf_animation::sequence_to_glb(
            &self.body,
            self.object.as_ref(),
            &self.generated.sequence,
        )
        .map_err(JsValue::from)
    }

    /// The body animation as BVH text.
    pub fn to_bvh(&self) -> JsResult<String> {
        crate::export::bvh::sequence_to_bvh(&self.body.skeleton, &self.generated.sequence)
            .map_err(JsValue::from)
    }

    /// The clip as bytes for another wasm instance (the model worker posts them to the page,
    /// whose [`ClipReader`](super::ClipReader) reads them back): `crate::clip_transfer`.
    pub fn to_transfer(&self) -> Vec<u8> {
        crate::clip_transfer::encode(
            &self.motion,
            &self.generated.sequence,
            self.stride,
            self.view.as_ref(),
        )
    }

    /// The raw motion JSON (`giraf-motion-v1`, what `giraf export --motion` reads).
    pub fn motion_json(&self) -> String {
        // A clip from the worker carries its frames apart from this JSON: put them back.
        let mut file = self.motion.clone();
        file.set_frames(&self.generated.sequence);
        file.to_json()
    }
}
