//! Contrastive training of the [`Evaluator`](super::evaluator::Evaluator) on a corpus's train
//! split (native only), and its report: the training curve, validation R-precision, and its own
//! retrieval accuracy on ground-truth test pairs — the evidence that its R-precision / FID
//! numbers on generated motion mean something.
//!
//! Output directory: `config.json` + `evaluator.bpk` (a loadable evaluator, the weights of the
//! validation step with the best R-precision), `report.json` ([`EvaluatorReport`]) and
//! `text_embeddings.json` (MiniLM embeddings of every corpus text, reused by a re-run).
//!
//! Every random draw of step s (the batch, dropout masks) is seeded from (config seed, s), so a
//! run is reproducible on the same device.
#![cfg(not(target_arch = "wasm32"))]
use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::{Device, Tensor, TensorData};
use serde::{Deserialize, Serialize};

use super::evaluator::{
    info_nce, load_weights, motion_batch, retrieval, sequence_features, text_batch, weights_bytes,
    Evaluator, EvaluatorConfig, EvaluatorFile, FeatureStats, RetrievalReport, SequenceFeatures,
    EVALUATOR_FORMAT, REPORT_FILE, RETRIEVAL_REPEATS, TEXT_EMBEDDING_DIM, WEIGHTS_FILE,
};
use super::metrics::R_PRECISION_BATCH;
use crate::data::corpus::read_corpus;
use crate::data::MotionSequence;
use crate::error::{read_file, write_file, Error, Result};
use crate::model::bundle::TextEncoderRef;
use crate::rng::SplitMix64;
use crate::skeleton::Skeleton;
use crate::text::TextEncoder;

pub const TEXT_CACHE_FILE: &str = "text_embeddings.json";
/// Shuffled orders averaged over for the validation R-precision during training (the final
/// report uses [`RETRIEVAL_REPEATS`]).
pub const VALIDATION_REPEATS: usize = 5;
/// Prompts per MiniLM forward pass when embedding the corpus texts.
const TEXT_ENCODER_BATCH: usize = 64;

/// Maps distinct prompts to MiniLM embeddings (the text encoder in [`train`]; tests use a fake).
pub type TextEmbedder<'a> = dyn FnMut(&[String]) -> Result<Vec<Vec<f32>>> + 'a;

/// One split ready for training: features, the MiniLM embedding of each clip's text, and an id
/// per distinct text (equal ids = identical texts).
pub struct PreparedSplit {
    pub features: Vec<SequenceFeatures>,
    pub text: Vec<Vec<f32>>,
    pub text_ids: Vec<usize>,
}

impl PreparedSplit {
    pub fn len(&self) -> usize {
        self.features.len()
    }
    pub fn is_empty(&self) -> bool {
        self.features.is_empty()
    }
    pub fn distinct_texts(&self) -> usize {
        self.text_ids.iter().collect::<std::collections::BTreeSet<_>>().len()
    }
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ValidationPoint {
    pub step: usize,
    /// `None` when val has no batch of two pairs.
    pub loss: Option<f64>,
    /// Strict top-1/2/3 (empty when val has fewer than 32 pairs).
    pub r_precision: Vec<f32>,
}

/// What [`fit`] records.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FitHistory {
    /// Loss of every step.
    pub train_loss: Vec<f64>,
    pub validation: Vec<ValidationPoint>,
    /// The step whose weights were kept.
    pub best_step: usize,
    pub wall_secs: f64,
    pub parameters: usize,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SplitCounts {
    pub train: usize,
    pub val: usize,
    pub test: usize,
}

/// report.json.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvaluatorReport {
    pub format: String,
    pub corpus: String,
    pub config: EvaluatorConfig,
    pub text_encoder: TextEncoderRef,
    pub parameters: usize,
    pub sequences: SplitCounts,
    pub distinct_texts: SplitCounts,
    pub steps: usize,
    pub best_step: usize,
    pub wall_secs: f64,
    pub secs_per_step: f64,
    /// Seconds spent on FK + features and on MiniLM, before training.
    pub prepare_secs: f64,
    /// `(step, mean loss over the preceding log_every steps)`.
    pub train_loss: Vec<(usize, f64)>,
    pub validation: Vec<ValidationPoint>,
    /// Retrieval of the kept weights on ground-truth val and test pairs (`None` below one
    /// R-precision batch of 32 pairs).
    pub val: Option<RetrievalReport>,
    pub test: Option<RetrievalReport>,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
struct TextCache {
    texts: Vec<String>,
    embeddings: Vec<Vec<f32>>,
}

fn step_rng(seed: u64, step: usize) -> SplitMix64 {
    SplitMix64::new(
        SplitMix64::new(seed ^ (step as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)).next_u64(),
    )
}

/// `count` distinct indices below `n` (partial Fisher–Yates).
fn sample_indices(rng: &mut SplitMix64, n: usize, count: usize) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..n).collect();
    for i in 0..count.min(n) {
        let j = i + rng.below((n - i) as u64) as usize;
        idx.swap(i, j);
    }
    idx.truncate(count.min(n));
    idx
}

/// Mean InfoNCE of embedded pairs in consecutive batches of `batch` (a last batch of one pair,
/// which has no negatives, is skipped).
fn embedded_loss(
    motion: &[Vec<f32>],
    text: &[Vec<f32>],
    ids: &[usize],
    batch: usize,
    temperature: f32,
    device: &Device,
) -> Option<f64> {
    let rows = |r: &[Vec<f32>]| {
        let d = r[0].len();
        Tensor::<2>::from_data(
            TensorData::new(r.iter().flatten().copied().collect::<Vec<f32>>(), [r.len(), d]),
            device,
        )
    };
    let (mut sum, mut n) = (0.0f64, 0usize);
    for start in (0..motion.len()).step_by(batch) {
        let end = (start + batch).min(motion.len());
        if end - start < 2 {
            continue;
        }
        let l = info_nce(
            rows(&motion[start..end]),
            rows(&text[start..end]),
            &ids[start..end],
            temperature,
        )
        .into_scalar::<f32>() as f64;
        sum += l * (end - start) as f64;
        n += end - start;
    }
    (n > 0).then(|| sum / n as f64)
}

/// Trains on `train`, validating on `val` every `val_every` steps; returns the evaluator with the
/// weights of the best validation (mean strict R-precision over top-1/2/3; validation loss when
/// val is smaller than one R-precision batch) and the history. `device` is a plain device (the
/// training runs on its autodiff twin).
pub fn fit(
    train: &PreparedSplit,
    val: &PreparedSplit,
    config: &EvaluatorConfig,
    device: &Device,
    progress: &mut dyn FnMut(&str),
) -> Result<(Evaluator, FitHistory)> {
    config.validate()?;
    if train.len() < 2 {
        return Err(Error::invalid(format!(
            "evaluator training: {} training sequences, need at least 2",
            train.len()
        )));
    }
    let stats = FeatureStats::from_features(&train.features)?;
    let file = EvaluatorFile {
        format: EVALUATOR_FORMAT.into(),
        config: config.clone(),
        stats: stats.clone(),
        text_encoder: TextEncoderRef::default(),
    };
    let ad = device.clone().autodiff();
    ad.seed(config.seed);
    let mut model = config.init(&ad);
    let mut optim = AdamConfig::new().init();
    let mut history = FitHistory { parameters: model.num_params(), ..Default::default() };
    progress(&format!(
        "evaluator: {} parameters, {} train / {} val pairs, batch {}, {} steps",
        history.parameters,
        train.len(),
        val.len(),
        config.batch_size,
        config.steps
    ));
    let started = Instant::now();
    let mut best: Option<(f64, Vec<u8>)> = None;
    let mut window = Instant::now();
    for step in 0..config.steps {
        let mut rng = step_rng(config.seed, step);
        let idx = sample_indices(&mut rng, train.len(), config.batch_size);
        let feats: Vec<&SequenceFeatures> = idx.iter().map(|&i| &train.features[i]).collect();
        let (x, lengths) = motion_batch(&feats, &stats, &ad)?;
        let texts: Vec<Vec<f32>> = idx.iter().map(|&i| train.text[i].clone()).collect();
        let ids: Vec<usize> = idx.iter().map(|&i| train.text_ids[i]).collect();
        ad.seed(config.seed ^ (step as u64 + 1).wrapping_mul(0x2545_f491_4f6c_dd1d));
        let m = model.motion.forward(x, &lengths);
        let t = model.text.forward(text_batch(&texts, &ad)?);
        let loss = info_nce(m, t, &ids, config.temperature);
        let value = loss.clone().into_scalar::<f32>() as f64;
        if !value.is_finite() {
            return Err(Error::invalid(format!(
                "evaluator training diverged: loss {value} at step {step}"
            )));
        }
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        model = optim.step(config.learning_rate(step), model, grads);
        history.train_loss.push(value);
        let done = step + 1;
        if done % config.log_every == 0 || done == config.steps {
            let recent =
                &history.train_loss[history.train_loss.len().saturating_sub(config.log_every)..];
            let per_step = window.elapsed().as_secs_f64() / recent.len() as f64;
            progress(&format!(
                "evaluator step {done}/{} loss {:.4} lr {:.2e} {:.2} s/step eta {:.1} min",
                config.steps,
                recent.iter().sum::<f64>() / recent.len() as f64,
                config.learning_rate(step),
                per_step,
                per_step * (config.steps - done) as f64 / 60.0
            ));
            window = Instant::now();
        }
        if done % config.val_every == 0 || done == config.steps {
            let ev = Evaluator::new(file.clone(), model.valid(), device);
            let point = validate(&ev, val, done)?;
            // Higher is better: R-precision when there is a batch of it, else minus the loss.
            // (−∞ without either: the last validation wins.)
            let score = if point.r_precision.is_empty() {
                point.loss.map_or(f64::NEG_INFINITY, |l| -l)
            } else {
                point.r_precision.iter().map(|&r| r as f64).sum::<f64>()
            };
            progress(&format!(
                "evaluator step {done} validation loss {:?} R-precision {:?}",
                point.loss, point.r_precision
            ));
            if best.as_ref().is_none_or(|(s, _)| score >= *s) {
                best = Some((score, weights_bytes(&model.valid(), "evaluator weights")?));
                history.best_step = done;
            }
            history.validation.push(point);
        }
    }
    history.wall_secs = started.elapsed().as_secs_f64();
    let mut kept = config.init(device);
    let (_, bytes) = best.expect("the last step always validates");
    load_weights(&mut kept, bytes, "evaluator weights (in memory)")?;
    Ok((Evaluator::new(file, kept, device), history))
}

fn validate(ev: &Evaluator, val: &PreparedSplit, step: usize) -> Result<ValidationPoint> {
    if val.is_empty() {
        return Ok(ValidationPoint { step, loss: None, r_precision: vec![] });
    }
    let motion = ev.embed_features(&val.features.iter().collect::<Vec<_>>())?;
    let text = ev.embed_texts(&val.text)?;
    let loss = embedded_loss(
        &motion,
        &text,
        &val.text_ids,
        ev.config().batch_size,
        ev.config().temperature,
        ev.device(),
    );
    let r_precision = if val.len() >= R_PRECISION_BATCH {
        retrieval(&text, &motion, &val.text_ids, VALIDATION_REPEATS, 0)?.r_precision
    } else {
        vec![]
    };
    Ok(ValidationPoint { step, loss, r_precision })
}

/// The ground-truth retrieval of `split` under `ev` (`None` below one batch of 32).
pub fn split_retrieval(ev: &Evaluator, split: &PreparedSplit) -> Result<Option<RetrievalReport>> {
    if split.len() < R_PRECISION_BATCH {
        return Ok(None);
    }
    let motion = ev.embed_features(&split.features.iter().collect::<Vec<_>>())?;
    let text = ev.embed_texts(&split.text)?;
    retrieval(&text, &motion, &split.text_ids, RETRIEVAL_REPEATS, 0).map(Some)
}

/// MiniLM embeddings of every distinct text, from `out/text_embeddings.json` where it has them.
fn embed_corpus_texts(
    texts: &[String],
    out: &Path,
    embed: &mut TextEmbedder,
    progress: &mut dyn FnMut(&str),
) -> Result<BTreeMap<String, Vec<f32>>> {
    let path = out.join(TEXT_CACHE_FILE);
    let cache: TextCache = if path.exists() {
        serde_json::from_slice(&read_file(&path)?)
            .map_err(|e| Error::invalid(format!("{}: {e}", path.display())))?
    } else {
        TextCache::default()
    };
    if cache.texts.len() != cache.embeddings.len()
        || cache.embeddings.iter().any(|e| e.len() != TEXT_EMBEDDING_DIM)
    {
        return Err(Error::invalid(format!(
            "{}: texts and {TEXT_EMBEDDING_DIM}-D embeddings do not pair up; delete it to re-embed",
            path.display()
        )));
    }
    let mut map: BTreeMap<String, Vec<f32>> =
        cache.texts.into_iter().zip(cache.embeddings).collect();
    let missing: Vec<String> = texts
        .iter()
        .filter(|t| !map.contains_key(*t))
        .cloned()
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    if !missing.is_empty() {
        let t = Instant::now();
        let e = embed(&missing)?;
        if e.len() != missing.len() || e.iter().any(|v| v.len() != TEXT_EMBEDDING_DIM) {
            return Err(Error::invalid(format!("text embedder returned {} embeddings for {} texts (need {TEXT_EMBEDDING_DIM}-D each)", e.len(), missing.len())));
        }
        map.extend(missing.iter().cloned().zip(e));
        let (texts, embeddings) = map.iter().map(|(k, v)| (k.clone(), v.clone())).unzip();
        write_file(
            &path,
            &serde_json::to_vec(&TextCache { texts, embeddings }).expect("cache serialises"),
        )?;
        progress(&format!(
            "evaluator: embedded {} distinct texts in {:.1} s",
            missing.len(),
            t.elapsed().as_secs_f64()
        ));
    }
    Ok(map)
}

/// Features and text embeddings of sequences; `ids` numbers distinct texts across splits.
pub fn prepare(
    skeleton: &Skeleton,
    seqs: &[MotionSequence],
    texts: &BTreeMap<String, Vec<f32>>,
    config: &EvaluatorConfig,
) -> Result<PreparedSplit> {
    let ids: BTreeMap<&String, usize> = texts.keys().enumerate().map(|(i, t)| (t, i)).collect();
    // FK dominates; two threads split the sequences.
    let half = seqs.len().div_ceil(2).max(1);
    let features = std::thread::scope(|s| {
        let parts: Vec<_> = seqs
            .chunks(half)
            .map(|c| {
                s.spawn(move || {
                    c.iter()
                        .map(|q| sequence_features(skeleton, q, config))
                        .collect::<Result<Vec<_>>>()
                })
            })
            .collect();
        parts
            .into_iter()
            .map(|h| h.join().expect("feature thread"))
            .collect::<Result<Vec<Vec<_>>>>()
    })?
    .into_iter()
    .flatten()
    .collect();
    let lookup = |q: &MotionSequence| {
        texts.get(&q.text).ok_or_else(|| {
            Error::invalid(format!("sequence {:?}: text {:?} was not embedded", q.id, q.text))
        })
    };
    Ok(PreparedSplit {
        features,
        text: seqs.iter().map(|q| lookup(q).cloned()).collect::<Result<_>>()?,
        text_ids: seqs
            .iter()
            .map(|q| {
                ids.get(&q.text).copied().ok_or_else(|| {
                    Error::invalid(format!("sequence {:?}: text not embedded", q.id))
                })
            })
            .collect::<Result<_>>()?,
    })
}

/// Trains an evaluator on `corpus` (a `giraf data synth` directory: train split to train, val to
/// pick the weights, test for the report) into `out`, with MiniLM from `text`.
pub fn train(
    corpus: &Path,
    out: &Path,
    config: &EvaluatorConfig,
    skeleton: &Skeleton,
    text: &TextEncoder,
    progress: &mut dyn FnMut(&str),
) -> Result<EvaluatorReport> {
    if text.embedding_dim() != TEXT_EMBEDDING_DIM {
        return Err(Error::invalid(format!("evaluator: the text encoder gives {}-D embeddings, the evaluator takes {TEXT_EMBEDDING_DIM}", text.embedding_dim())));
    }
    let mut embed = |texts: &[String]| text.embed_all(texts, TEXT_ENCODER_BATCH);
    train_with_embedder(corpus, out, config, skeleton, &mut embed, progress)
}

/// [`train`] with any text embedder (384-D rows; the report records MiniLM as the encoder).
pub fn train_with_embedder(
    corpus: &Path,
    out: &Path,
    config: &EvaluatorConfig,
    skeleton: &Skeleton,
    embed: &mut TextEmbedder,
    progress: &mut dyn FnMut(&str),
) -> Result<EvaluatorReport> {
    config.validate()?;
    let t0 = Instant::now();
    let (_, train_seqs) = read_corpus(corpus, Some("train"))?;
    let (_, val_seqs) = read_corpus(corpus, Some("val"))?;
    let (_, test_seqs) = read_corpus(corpus, Some("test"))?;
    if train_seqs.len() < 2 {
        return Err(Error::invalid(format!(
            "{}: the train split has {} sequences, the evaluator needs at least 2",
            corpus.display(),
            train_seqs.len()
        )));
    }
    let all_texts: Vec<String> =
        train_seqs.iter().chain(&val_seqs).chain(&test_seqs).map(|s| s.text.clone()).collect();
    let texts = embed_corpus_texts(&all_texts, out, embed, progress)?;
    let (train, val, test) = (
        prepare(skeleton, &train_seqs, &texts, config)?,
        prepare(skeleton, &val_seqs, &texts, config)?,
        prepare(skeleton, &test_seqs, &texts, config)?,
    );
    let prepare_secs = t0.elapsed().as_secs_f64();
    progress(&format!(
        "evaluator: read and featurised {} sequences in {prepare_secs:.1} s",
        train.len() + val.len() + test.len()
    ));
    let device = Device::flex();
    let (evaluator, history) = fit(&train, &val, config, &device, progress)?;
    evaluator.save(out)?;
    let report = EvaluatorReport {
        format: EVALUATOR_FORMAT.into(),
        corpus: corpus.display().to_string(),
        config: config.clone(),
        text_encoder: TextEncoderRef::default(),
        parameters: history.parameters,
        sequences: SplitCounts { train: train.len(), val: val.len(), test: test.len() },
        distinct_texts: SplitCounts {
            train: train.distinct_texts(),
            val: val.distinct_texts(),
            test: test.distinct_texts(),
        },
        steps: config.steps,
        best_step: history.best_step,
        wall_secs: history.wall_secs,
        secs_per_step: history.wall_secs / config.steps as f64,
        prepare_secs,
        train_loss: history
            .train_loss
            .chunks(config.log_every)
            .enumerate()
            .map(|(i, c)| {
                ((i * config.log_every + c.len()), c.iter().sum::<f64>() / c.len() as f64)
            })
            .collect(),
        validation: history.validation,
        val: split_retrieval(&evaluator, &val)?,
        test: split_retrieval(&evaluator, &test)?,
    };
    write_file(
        out.join(REPORT_FILE),
        &serde_json::to_vec_pretty(&report).expect("report serialises"),
    )?;
    progress(&format!(
        "evaluator: saved to {} ({} and {WEIGHTS_FILE})",
        out.display(),
        REPORT_FILE
    ));
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::evaluator::tests::{clip, skeleton, tiny_config, Walk};
    use glam::Vec3;

    fn fake_embedding(text: &str) -> Vec<f32> {
        let mut rng = SplitMix64::new(
            text.bytes().fold(7u64, |h, b| h.wrapping_mul(31).wrapping_add(b as u64)),
        );
        let v: Vec<f32> = (0..TEXT_EMBEDDING_DIM).map(|_| rng.normal()).collect();
        let n = v.iter().map(|x| x * x).sum::<f32>().sqrt();
        v.into_iter().map(|x| x / n).collect()
    }

    /// 16 clips in 4 kinds: walk, run, raise the left arm, raise the right arm (two texts each,
    /// so identical texts share batches).
    fn synthetic(sk: &Skeleton) -> Vec<MotionSequence> {
        let kinds = [
            ("walk", 1.0, (16, 0.0)),
            ("run", 3.0, (16, 0.0)),
            ("left arm", 0.2, (16, 1.4)),
            ("right arm", 0.2, (17, -1.4)),
        ];
        let mut rng = SplitMix64::new(11);
        (0..16)
            .map(|i| {
                let (name, speed, arm) = kinds[i % 4];
                let text = format!("a person: {name} {}", i % 8 / 4);
                // Fields in the order the draws were made before `Walk` (struct fields evaluate
                // in the order written).
                let walk = Walk {
                    frames: 40 + 5 * (i % 5),
                    start: Vec3::new(rng.uniform(-2.0, 2.0), 0.0, rng.uniform(-2.0, 2.0)),
                    yaw: rng.uniform(-3.0, 3.0),
                    speed,
                    turn: rng.uniform(-0.5, 0.5),
                    arm,
                };
                clip(sk, &format!("c{i}"), &text, walk)
            })
            .collect()
    }

    #[test]
    fn tiny_training_run_lowers_the_loss() {
        let sk = skeleton();
        let seqs = synthetic(&sk);
        let texts: BTreeMap<String, Vec<f32>> =
            seqs.iter().map(|s| (s.text.clone(), fake_embedding(&s.text))).collect();
        let config = tiny_config();
        let train = prepare(&sk, &seqs, &texts, &config).unwrap();
        let val = prepare(&sk, &seqs[..4], &texts, &config).unwrap();
        assert_eq!(train.distinct_texts(), 8);
        let (ev, h) = fit(&train, &val, &config, &Device::flex(), &mut |_| {}).unwrap();
        assert_eq!(h.train_loss.len(), 30);
        let mean = |s: &[f64]| s.iter().sum::<f64>() / s.len() as f64;
        let (first, last) = (mean(&h.train_loss[..5]), mean(&h.train_loss[25..]));
        assert!(last < first - 0.2, "loss {first} → {last}");
        assert_eq!(h.validation.len(), 3);
        // The kept weights are those of the best validation step and embed like any evaluator.
        assert!([10, 20, 30].contains(&h.best_step));
        let e = ev.embed_motions(&sk, &[&seqs[0]]).unwrap();
        assert_eq!(e[0].len(), super::super::evaluator::EMBEDDING_DIM);
    }

    #[test]
    fn train_writes_a_loadable_evaluator_and_report() {
        let dir =
            std::env::temp_dir().join(format!("giraf-evaluator-train-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let sk = skeleton();
        let data = dir.join("corpus");
        let cfg = crate::data::corpus::CorpusConfig {
            sequences: 12,
            seed: 5,
            threads: 2,
            shard_sequences: 6,
            bps: crate::features::bps::BpsConfig { num_points: 64, ..Default::default() },
            ..Default::default()
        };
        crate::data::corpus::synthesize_corpus(&sk, &data, &cfg, &mut |_, _| {}).unwrap();
        let out = dir.join("evaluator");
        let config = EvaluatorConfig { steps: 4, val_every: 2, log_every: 2, ..tiny_config() };
        let mut calls = 0usize;
        let mut embed = |t: &[String]| {
            calls += 1;
            Ok(t.iter().map(|s| fake_embedding(s)).collect())
        };
        let report =
            train_with_embedder(&data, &out, &config, &sk, &mut embed, &mut |_| {}).unwrap();
        assert_eq!(
            (report.sequences.train, report.sequences.val, report.sequences.test),
            (10, 1, 1)
        );
        assert!(report.test.is_none(), "one test pair fills no R-precision batch");
        assert_eq!(report.train_loss.len(), 2);
        let back: EvaluatorReport =
            serde_json::from_slice(&std::fs::read(out.join(REPORT_FILE)).unwrap()).unwrap();
        assert_eq!(back, report);
        let ev = Evaluator::load(&out, &Device::flex()).unwrap();
        assert_eq!(ev.config(), &config);
        // A second run reuses the cached text embeddings.
        let mut embed2 =
            |_: &[String]| -> Result<Vec<Vec<f32>>> { panic!("texts should come from the cache") };
        train_with_embedder(&data, &out, &config, &sk, &mut embed2, &mut |_| {}).unwrap();
        assert_eq!(calls, 1);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
