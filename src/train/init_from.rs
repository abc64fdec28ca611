//! `init_from`: a fresh run that starts from a bundle's weights, with the network grown where
//! the config switches on a feature that only adds inputs or a zero-weight projection.
use std::path::Path;

use burn::tensor::Device;

use crate::error::{read_file, Error, Result};
use crate::model::bundle::{ModelBundle, CONFIG_FILE, WEIGHTS_FILE};
use crate::model::config::DenoiserConfig;
use crate::model::denoiser::Denoiser;

/// A fresh run's network and weight average from a bundle's weights (`init_from`).
pub(crate) struct StartedFrom {
    pub model: Denoiser,
    pub ema: Option<Denoiser>,
    /// The intent head was switched on: it is unfitted and must be fitted before the first step.
    pub adds_intent: bool,
    /// The path head was switched on: unfitted, as the intent head.
    pub adds_path_intent: bool,
    /// The parent's record for the bundle's config (its folder, weights hash and training).
    pub record: serde_json::Value,
}

/// Loads the bundle in `dir` as the start of a run of `denoiser_config`. The changes of network
/// init_from allows are switching on features that only add inputs or a projection starting at
/// zero weight, so the grown network's outputs are the parent's until training moves them: the
/// hand goal (appended shape inputs, `with_object_shape_inputs_appended`), the clip history
/// (`with_clip_history`) and its time since the peak (`with_history_since_peak`), the intent head (`with_intent`, fitted by the caller), FiLM from the
/// text (`with_text_film`).
pub(crate) fn start_from_bundle(
    dir: &Path,
    denoiser_config: &DenoiserConfig,
    ema_decay: f64,
    device: &Device,
    base_device: &Device,
    log: &mut dyn FnMut(&str),
) -> Result<StartedFrom> {
    let bundle = ModelBundle::load_dir(dir, base_device)?;
    // The output smoothing is no weight: a bundle trained without it can go on with it.
    let same = |a: &DenoiserConfig| {
        let a = DenoiserConfig { output_smoothing: denoiser_config.output_smoothing, ..a.clone() };
        serde_json::to_value(a).ok() == serde_json::to_value(denoiser_config).ok()
    };
    let parent = &bundle.config.denoiser;
    let adds_hand_goal = !parent.hand_goal
        && denoiser_config.hand_goal
        && denoiser_config.conditioning != crate::model::config::ObjectConditioning::Lingo;
    let adds_clip_history = !parent.clip_history && denoiser_config.clip_history;
    let adds_since_peak =
        !parent.clip_history_since_peak && denoiser_config.clip_history_since_peak;
    let adds_intent = !parent.intent && denoiser_config.intent;
    let adds_text_film = !parent.text_film && denoiser_config.text_film;
    let adds_path_intent = !parent.path_intent && denoiser_config.path_intent;
    // The history's gain is no weight either: a parent's projection is rescaled to the run's.
    let regains_history = parent.clip_history
        && denoiser_config.clip_history
        && parent.clip_history_gain != denoiser_config.clip_history_gain;
    let grown = DenoiserConfig {
        hand_goal: parent.hand_goal || adds_hand_goal,
        clip_history: parent.clip_history || adds_clip_history,
        clip_history_since_peak: parent.clip_history_since_peak || adds_since_peak,
        clip_history_gain: if parent.clip_history || adds_clip_history {
            denoiser_config.clip_history_gain
        } else {
            parent.clip_history_gain
        },
        intent: parent.intent || adds_intent,
        text_film: parent.text_film || adds_text_film,
        path_intent: parent.path_intent || adds_path_intent,
        ..parent.clone()
    };
    if !same(&grown) {
        return Err(Error::invalid(format!("{}: the bundle's network differs from this config's model (init_from needs the same shape and features, or the same with the hand goal, the clip history (or its time since the peak), the intent head, the text FiLM or the path head switched on)", dir.join(CONFIG_FILE).display())));
    }
    let weights = read_file(dir.join(WEIGHTS_FILE))?;
    use sha2::Digest;
    let hex: String = sha2::Sha256::digest(&weights).iter().map(|b| format!("{b:02x}")).collect();
    let weights_name = dir.join(WEIGHTS_FILE).display().to_string();
    let text_dim = denoiser_config.text_dim;
    let grow = |mut d: Denoiser| {
        if adds_hand_goal {
            d = d.with_object_shape_inputs_appended(crate::model::config::HAND_GOAL_DIM);
        }
        if adds_clip_history {
            d = d.with_clip_history(denoiser_config.clip_history_gain);
        }
        if adds_since_peak {
            d = d.with_history_since_peak();
        }
        if regains_history {
            d = d.with_clip_history_gain(denoiser_config.clip_history_gain);
        }
        if adds_intent {
            d = d.with_intent(text_dim);
        }
        if adds_text_film {
            d = d.with_text_film();
        }
        if adds_path_intent {
            d = d.with_path_intent(text_dim);
        }
        d
    };
    let mut model = parent.init(device);
    crate::model::bundle::load_weights(&mut model, weights, &weights_name)?;
    let mut model = grow(model);
    model.output_smoothing = denoiser_config.output_smoothing;
    for (added, what) in [
        (adds_hand_goal, "the hand goal (its inputs start at zero weight)"),
        (adds_clip_history, "the clip history (its projection starts at zero weight)"),
        (
            adds_since_peak,
            "the clip history's time since the peak (its input starts at zero weight)",
        ),
        (adds_intent, "the intent head (its projection starts at zero weight)"),
        (adds_text_film, "FiLM from the text (each starts as the identity)"),
        (adds_path_intent, "the path head (its projection starts at zero weight)"),
    ] {
        if added {
            log(&format!("switching on {what}"));
        }
    }
    let ema = (ema_decay > 0.0).then(|| {
        let mut e = grow(bundle.denoiser);
        e.output_smoothing = denoiser_config.output_smoothing;
        e
    });
    log(&format!("starting from the weights in {} (sha256 {})", dir.display(), &hex[..16]));
    let record = serde_json::json!({ "dir": dir.display().to_string(), "weights_sha256": hex, "parent_training": bundle.config.training });
    Ok(StartedFrom { model, ema, adds_intent, adds_path_intent, record })
}
