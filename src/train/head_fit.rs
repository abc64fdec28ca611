//! The fitted heads put into a training network before its first step: the intent head and the
//! path head, each fitted to the training split's sentences (`train::intent_fit`), with their
//! accuracy on the training and validation sentences recorded in the bundle's config.
use std::time::Instant;

use burn::module::Module;
use burn::tensor::Device;

use super::dataset::WindowDataset;
use crate::error::Result;
use crate::model::denoiser::Denoiser;

/// Fits a new intent head to the training split's sentences (`train::intent_fit`), puts it into
/// the network and its weight average, and returns the fit's record (accuracy on the training
/// and validation sentences) for the bundle's config.
pub(crate) fn fit_intent_head(
    (train_ds, train_text): (&WindowDataset, &[Vec<f32>]),
    (val_ds, val_text): (&WindowDataset, &[Vec<f32>]),
    base_device: &Device,
    model: &mut Denoiser,
    ema: Option<&mut Denoiser>,
    log: &mut dyn FnMut(&str),
) -> Result<serde_json::Value> {
    let t = Instant::now();
    let label = |ds: &WindowDataset, emb: &[Vec<f32>]| {
        super::intent_fit::label_sentences(
            ds.sequences.iter().map(|q| (q.text, q.action, q.hands)),
            emb,
        )
    };
    let (train_sentences, val_sentences) = (label(train_ds, train_text), label(val_ds, val_text));
    let head = super::intent_fit::fit(&train_sentences, base_device)?;
    let (a_train, a_val) = (
        super::intent_fit::accuracy(&head, &train_sentences)?,
        super::intent_fit::accuracy(&head, &val_sentences)?,
    );
    log(&format!(
        "fitted the intent head on {} sentences in {:.1} s: action / hand accuracy {:.3} / {:.3} (train), {:.3} / {:.3} on {} val sentences",
        a_train.sentences,
        t.elapsed().as_secs_f64(),
        a_train.action,
        a_train.hands,
        a_val.action,
        a_val.hands,
        a_val.sentences
    ));
    if let Some(e) = ema {
        e.intent = Some(head.valid());
    }
    model.intent = Some(head);
    Ok(serde_json::json!({ "train": a_train, "val": a_val }))
}

/// Fits a new path head (`train::intent_fit::fit_path`) as [`fit_intent_head`] fits the intent
/// head, and returns the fit's record.
pub(crate) fn fit_path_head(
    (train_ds, train_text): (&WindowDataset, &[Vec<f32>]),
    (val_ds, val_text): (&WindowDataset, &[Vec<f32>]),
    base_device: &Device,
    model: &mut Denoiser,
    ema: Option<&mut Denoiser>,
    log: &mut dyn FnMut(&str),
) -> Result<serde_json::Value> {
    use super::intent_fit::{fit_path, label_paths, path_accuracy};
    let t = Instant::now();
    let label = |ds: &WindowDataset, emb: &[Vec<f32>]| {
        label_paths(ds.sequences.iter().map(|q| (q.text, q.path)), emb)
    };
    let (train_sentences, val_sentences) = (label(train_ds, train_text), label(val_ds, val_text));
    let head = fit_path(&train_sentences, base_device)?;
    let (a_train, a_val) =
        (path_accuracy(&head, &train_sentences)?, path_accuracy(&head, &val_sentences)?);
    log(&format!(
        "fitted the path head on {} sentences in {:.1} s: accuracy {a_train:.3} (train), {a_val:.3} on {} val sentences",
        train_sentences.len(),
        t.elapsed().as_secs_f64(),
        val_sentences.len()
    ));
    if let Some(e) = ema {
        e.path = Some(head.valid());
    }
    model.path = Some(head);
    Ok(serde_json::json!({
        "train_sentences": train_sentences.len(),
        "train_accuracy": a_train,
        "val_sentences": val_sentences.len(),
        "val_accuracy": a_val,
    }))
}
