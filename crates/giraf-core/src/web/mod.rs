//! The wasm-bindgen face of the crate, nothing else: a `GirafViewer` that owns a WebGPU canvas
//! renderer and turns the body/object GLBs the page fetched into renderer data.
//!
//! The page owns fetching (bytes in, never URLs). Nothing here blocks or reads the GPU back:
//! adapter/device creation is awaited, rendering only encodes and submits.
//!
//! One face per file: [`viewer`] (the canvas renderer), [`model`] (MiniLM + the denoiser),
//! [`clip`] (a generated clip and its exports), [`clip_reader`] (the page's side of the model
//! worker: a clip from the bytes the worker posts). What they compute is the library's, tested
//! natively; these files only translate between JavaScript and it.

use wasm_bindgen::prelude::*;

mod clip;
mod clip_reader;
mod model;
mod viewer;

pub use clip::GeneratedClip;
pub use clip_reader::ClipReader;
pub use model::{GirafModel, ModelFiles};
pub use viewer::GirafViewer;

/// What every exported function returns: the error is a JavaScript `Error` whose `kind`
/// (`ErrorKind::name`: "stopped", "device_lost", "invalid_input", …) is what the page matches on.
pub(crate) type JsResult<T> = Result<T, JsValue>;

/// A JavaScript `Error` with the message and `kind` of `e`.
pub(crate) fn js_error(e: &crate::Error) -> JsValue {
    let error = js_sys::Error::new(&e.to_string());
    // Setting a property on a fresh Error object cannot fail.
    let _ = js_sys::Reflect::set(&error, &"kind".into(), &e.kind().name().into());
    error.into()
}

/// A failure of the glue itself (a browser call, a callback): `ErrorKind::Internal`.
pub(crate) fn js_err(e: impl std::fmt::Display) -> JsValue {
    js_error(&crate::Error::internal(e.to_string()))
}

impl From<crate::Error> for JsValue {
    fn from(e: crate::Error) -> Self {
        js_error(&e)
    }
}

/// Lets the browser run its event loop (input, rendering, a Stop press) before the next step.
/// On the CPU device every await inside a step is already ready, so without this a whole
/// generation would be one task that blocks the page. A message on a fresh channel is a task
/// of its own without setTimeout's 4 ms clamp on nested timers, in a window and in a worker.
pub(crate) async fn yield_to_browser() -> JsResult<()> {
    let channel = web_sys::MessageChannel::new().map_err(|e| js_err(format!("{e:?}")))?;
    let port = channel.port1();
    let promise = js_sys::Promise::new(&mut |resolve, _reject| {
        port.set_onmessage(Some(&resolve));
    });
    channel.port2().post_message(&JsValue::NULL).map_err(|e| js_err(format!("{e:?}")))?;
    wasm_bindgen_futures::JsFuture::from(promise).await.map_err(|e| js_err(format!("{e:?}")))?;
    port.set_onmessage(None);
    Ok(())
}

/// Panics inside a future, after a turn of the browser's event loop: the kind of trap that
/// used to leave the model worker hung (the generation's promise never settles, and every later
/// message waits behind it). The page's tests call it to prove the worker is replaced after a
/// trap (web/tests/trap.test.mjs); it harms nothing but the instance that calls it.
#[wasm_bindgen]
pub async fn trap_for_test() -> JsResult<()> {
    yield_to_browser().await?;
    panic!("trap_for_test: a deliberate panic in the model's wasm");
}

/// The share-link fragment (`r=…`, without `#`) of a request JSON; refuses an invalid request.
#[wasm_bindgen]
pub fn share_fragment(request_json: &str) -> JsResult<String> {
    Ok(crate::request::Request::parse(request_json.as_bytes(), "request")
        .map_err(JsValue::from)?
        .share_fragment())
}

/// The request JSON of a share-link fragment (this form or the older `prompt=…&x=…` one);
/// a malformed or out-of-range link is refused with the field named.
#[wasm_bindgen]
pub fn request_from_share_fragment(fragment: &str) -> JsResult<String> {
    let r = crate::request::Request::from_share_fragment(fragment).map_err(JsValue::from)?;
    serde_json::to_string(&r).map_err(|e| js_err(format!("request JSON: {e}")))
}

/// The default DNO settings with `iterations` in all (`DnoConfig::with_total_iterations`), as
/// the JSON a request's `dno` takes: the page's "DNO iterations" box.
#[wasm_bindgen]
pub fn dno_settings_with_iterations(iterations: u32) -> JsResult<String> {
    let c = crate::dno::DnoConfig::default()
        .with_total_iterations(iterations as usize)
        .map_err(JsValue::from)?;
    serde_json::to_string(&c).map_err(|e| js_err(format!("DNO settings JSON: {e}")))
}

/// The compact form of a text-encoder safetensors file (`text::compact`): what the page build
/// ships in place of the wheel's f32 weights (scripts/compact_text_weights.mjs runs it in Node).
#[wasm_bindgen]
pub fn compact_text_weights(safetensors: &[u8], source: &str) -> JsResult<Vec<u8>> {
    crate::text::compact::compact_q8(safetensors, source).map_err(JsValue::from)
}

/// The catalog for the page's object list: `[{name, label, held_out}]` in table order.
#[wasm_bindgen]
pub fn object_categories() -> String {
    let rows: Vec<serde_json::Value> = crate::object::CATEGORIES
        .iter()
        .map(|c| serde_json::json!({ "name": c.name, "label": c.label, "held_out": c.held_out }))
        .collect();
    serde_json::Value::Array(rows).to_string()
}

extern "C" {
    /// The module's static constructors (the `inventory` registrations of its dependencies),
    /// synthesised by wasm-ld.
    fn __wasm_call_ctors();
}

#[wasm_bindgen(start)]
pub fn start() {
    // Called here, once per instance. Without an explicit call wasm-ld links the crate as a
    // "command" and runs every constructor again at the top of *every* export: 0.6–1.5 ms per
    // call into the wasm (each getter, each poll of a generation's future), measured in the
    // page's CPU profile (inventory's `submit` under `__wasm_call_ctors`).
    // SAFETY: wasm-ld defines it; this is the first code the instance runs (wasm-bindgen's
    // start), so the constructors run exactly once, before anything reads what they register.
    unsafe { __wasm_call_ctors() };
    console_error_panic_hook::set_once();
}
