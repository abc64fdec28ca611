//! `ClipReader`: the page's side of the model worker. The worker generates a clip in its own
//! wasm instance and posts its transfer bytes (`crate::clip_transfer`); the reader turns them
//! into a [`GeneratedClip`] the viewer can show and export, on the main thread, without the
//! networks (parsing and rebuilding the object only: no FK, no distance queries).
use wasm_bindgen::prelude::*;

use crate::body::Body;
use crate::object::ArticulatedObject;

use super::{GeneratedClip, JsResult};

#[wasm_bindgen]
pub struct ClipReader {
    body: Body,
    /// Uploaded objects by the name the worker's model gave them (`upload:<file name>`).
    uploaded: Vec<(String, ArticulatedObject)>,
}

#[wasm_bindgen]
impl ClipReader {
    /// `body_glb`: the same body file the worker's model loaded.
    #[wasm_bindgen(constructor)]
    pub fn new(body_glb: &[u8]) -> JsResult<ClipReader> {
        Ok(Self {
            body: Body::from_glb(body_glb, "body.glb").map_err(JsValue::from)?,
            uploaded: vec![],
        })
    }

    /// Registers an uploaded object GLB under the name clips will carry (`upload:<file_name>`,
    /// as `GirafModel::add_object_glb` returns it); the same file name again replaces it.
    pub fn add_object_glb(&mut self, bytes: &[u8], file_name: String) -> JsResult<String> {
        let object = ArticulatedObject::from_glb(bytes, &file_name).map_err(JsValue::from)?;
        let name = format!("{}{file_name}", crate::request::UPLOAD_PREFIX);
        self.uploaded.retain(|(n, _)| *n != name);
        self.uploaded.push((name.clone(), object));
        Ok(name)
    }

    /// The clip of transfer bytes (`GeneratedClip::to_transfer` in the worker); damaged or
    /// foreign bytes are refused with the problem named.
    pub fn read(&self, bytes: &[u8]) -> JsResult<GeneratedClip> {
        let c = crate::clip_transfer::decode(bytes, "from the model worker", &self.uploaded)
            .map_err(JsValue::from)?;
        Ok(GeneratedClip {
            generated: c.generated,
            object: c.object,
            body: self.body.clone(),
            stride: c.stride,
            motion: c.motion,
            view: c.view,
        })
    }
}
