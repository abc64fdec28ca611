//! Evaluation of generated motion. [`success`]: does a sample reach the object, touch the part
//! and move it the way the prompt asked, with the part held. [`physical`]: penetration, contact
//! distance and jitter with exact geometry. [`metrics`]: the metric maths (docs/metrics.md).
//! [`protocol`]: the paper's test protocol, scoring into [`scores`]' records; [`results`]: its
//! tables (docs/results.md); [`seeds`]: the same over training seeds; [`sweep`]: the
//! drawer-height sweep.
/// The 16-prompt acceptance check (native only).
#[cfg(not(target_arch = "wasm32"))]
pub mod acceptance;
/// DNO before and after on the acceptance prompts (native only).
#[cfg(not(target_arch = "wasm32"))]
pub mod dno_eval;
/// The text–motion evaluator (embeddings for R-precision / FID / diversity / MM distance).
pub mod evaluator;
/// Its contrastive training and ground-truth retrieval report (native only).
#[cfg(not(target_arch = "wasm32"))]
pub mod evaluator_train;
/// The harder prompt set: walking with an object present, closings, compounds, off placements
/// (native only).
#[cfg(not(target_arch = "wasm32"))]
pub mod hard_set;
/// How the intent head reads the evaluation prompts (native only).
#[cfg(not(target_arch = "wasm32"))]
pub mod intent_readout;
pub mod metrics;
/// The peers' stricter interaction metrics: CoDA's hand contact ratio and interpenetration,
/// ArtiGrasp's articulation success, CHOIS's foot sliding (docs/metrics.md).
pub mod peer_metrics;
pub mod physical;
#[cfg(not(target_arch = "wasm32"))]
pub mod protocol;
#[cfg(not(target_arch = "wasm32"))]
pub mod results;
/// The records results.json holds (native only).
#[cfg(not(target_arch = "wasm32"))]
pub mod scores;
/// Runs of one config from different training seeds, put together (native only).
#[cfg(not(target_arch = "wasm32"))]
pub mod seeds;
pub mod success;
/// Generalisation sweeps outside the test split (drawer handle heights; native only).
#[cfg(not(target_arch = "wasm32"))]
pub mod sweep;

/// JSON has no NaN: serde_json writes it as null, and these read null back as NaN.
pub fn f32_or_nan<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<f32, D::Error> {
    Ok(<Option<f32> as serde::Deserialize>::deserialize(d)?.unwrap_or(f32::NAN))
}

pub fn f64_or_nan<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<f64, D::Error> {
    Ok(<Option<f64> as serde::Deserialize>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// [`f32_or_nan`] for every entry of a list.
pub fn vec_f32_or_nan<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> std::result::Result<Vec<f32>, D::Error> {
    Ok(<Vec<Option<f32>> as serde::Deserialize>::deserialize(d)?
        .into_iter()
        .map(|v| v.unwrap_or(f32::NAN))
        .collect())
}
