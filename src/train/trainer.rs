//! The training loop: Adam with warm-up + cosine learning rate, homogeneous batches annealed
//! from balanced to interaction-heavy, periodic validation, checkpoints that make a resumed run
//! identical to an uninterrupted one, and a loss-curve PNG.
//!
//! Every random draw of step s (windows, diffusion steps, noise, prefix lengths, text dropout,
//! dropout masks) is seeded from (config seed, s), so resuming from a checkpoint at step s
//! replays exactly what the interrupted run would have done.
//!
//! The run directory is always a loadable model bundle (config.json, stats.json, denoiser.bpk,
//! start_pose.json) plus `checkpoint/` (weights, optimiser state, history), `run.json`, `text_embeddings.json` and
//! `loss_curve.png` (`train::checkpoint`). The run's other jobs are files of their own: the
//! prompt embeddings (`train::text_cache`), a start from a bundle (`train::init_from`), the
//! fitted heads (`train::head_fit`).
use std::path::{Path, PathBuf};
use std::time::Instant;

use burn::module::Module;
use burn::optim::AdamConfig;
#[cfg(test)]
use burn::optim::GradientsParams;
use burn::tensor::Device;
use serde::{Deserialize, Serialize};

use super::checkpoint::{self, save_checkpoint};
use super::config::TrainConfig;
use super::dataset::{
    draw_mixed_windows, draw_training_windows, draw_windows, interaction_probability, load_split,
    BatchOptions, WindowDataset, WindowRef,
};
use super::init_from::start_from_bundle;
use super::loss::x0_loss;
use super::parallel_step::{step_gradients, StepInputs};
use super::{head_fit, text_cache};
use crate::diffusion::NoiseSchedule;
use crate::error::{read_file, write_file, Error, Result};
use crate::model::bundle::{ModelConfig, START_POSE_FILE, STATS_FILE};
use crate::model::denoiser::Denoiser;
use crate::model::motion_features::MotionStats;
use crate::rng::SplitMix64;

/// Progress and results saved with every checkpoint.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TrainHistory {
    /// Steps completed.
    pub step: usize,
    pub train_loss: Vec<(usize, f64)>,
    pub val_loss: Vec<(usize, f64)>,
    /// Wall time spent training, summed over resumed sessions.
    pub wall_secs: f64,
    pub windows_seen: usize,
    pub train_windows: (usize, usize),
    pub train_sequences: usize,
    pub train_frames: usize,
}

/// Maps distinct prompts to embeddings (MiniLM in the CLI; tests use a fake).
pub type TextEmbedder<'a> = dyn FnMut(&[String]) -> Result<Vec<Vec<f32>>> + 'a;

pub struct TrainOptions<'a> {
    pub data_dir: PathBuf,
    pub out: PathBuf,
    /// Stop (after checkpointing) once this many steps are done in total, even if the
    /// schedule is longer — for tests and for sessions with a time budget.
    pub stop_at: Option<usize>,
    /// Stop (after checkpointing) after this much wall time in this session.
    pub time_limit_secs: Option<f64>,
    pub embed: &'a mut TextEmbedder<'a>,
    pub log: &'a mut dyn FnMut(&str),
    /// Where to train (without autodiff; the trainer wraps it): `Device::flex()` on the CPU, a
    /// burn GPU device with the `native-gpu` / `native-cuda` features.
    pub device: Device,
    /// Threads a step's batch is split over (`parallel_step`); not part of the run's config,
    /// since it changes the result by float rounding only.
    pub threads: usize,
}

fn step_rng(seed: u64, step: usize) -> SplitMix64 {
    SplitMix64::new(
        seed ^ 0x7472_6169_6e00_0000 ^ (step as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15),
    )
}

/// Mean validation loss over fixed batches (same windows, steps and noise every time).
fn validation_loss(
    model: &Denoiser,
    ds: &WindowDataset,
    config: &TrainConfig,
    opts: &BatchOptions,
    schedule: &NoiseSchedule,
    device: &Device,
) -> f64 {
    let mut total = 0.0;
    for v in 0..config.val_batches {
        let mut rng = SplitMix64::new(0x76616c ^ v as u64);
        let p = if v % 2 == 0 { 1.0 } else { 0.0 };
        let (_, windows) = draw_windows(ds, config.batch_size.min(32), p, &mut rng);
        let hb = ds.batch(&windows, 0, rng.next_u64(), opts);
        let batch =
            hb.to_device(schedule, opts.config.text_dim, opts.config.object_shape_dim(), device);
        let pred = model.forward(batch.input);
        let (loss, _) =
            x0_loss(&opts.config.layout(), &config.loss, pred, batch.target, &batch.masks);
        total += loss.into_scalar::<f32>() as f64;
    }
    total / config.val_batches.max(1) as f64
}

/// The weights a run ships and validates: the moving average where the config keeps one.
fn shipped<'a>(model: &'a Denoiser, ema: Option<&'a Denoiser>) -> std::borrow::Cow<'a, Denoiser> {
    match ema {
        Some(e) => std::borrow::Cow::Borrowed(e),
        None => std::borrow::Cow::Owned(model.valid()),
    }
}

/// The normalisation a run trains with: a parent bundle's (its weights expect it), the run's own
/// when it resumes, or else measured on the training split.
fn run_stats(
    init_dir: Option<&Path>,
    resumed_stats: Option<PathBuf>,
    train_ds: &WindowDataset,
    layout: &crate::model::layout::MotionLayout,
) -> Result<MotionStats> {
    if let Some(path) = init_dir.map(|d| d.join(STATS_FILE)).or(resumed_stats) {
        let s: MotionStats = serde_json::from_slice(&read_file(&path)?)
            .map_err(|e| Error::invalid(format!("{}: {e}", path.display())))?;
        s.validate(layout.width(), &path.display().to_string())?;
        return Ok(s);
    }
    let w = layout.width();
    let mut s =
        MotionStats::from_rows(w, train_ds.sequences.iter().flat_map(|q| q.rows.chunks_exact(w)));
    // Binary ±1 channels keep unit scale: their std is tiny where they are almost always −1
    // (contacts), and dividing by it would make rare contacts huge.
    for c in layout.contacts.range().chain(layout.locomotion.range()) {
        s.mean[c] = 0.0;
        s.std[c] = 1.0;
    }
    Ok(s)
}

/// The progress line every `log_every` steps: loss and windows/s since the last line, ETA.
struct ProgressLine {
    since: Instant,
    windows: usize,
    loss: (f64, usize),
}

impl ProgressLine {
    fn new() -> Self {
        Self { since: Instant::now(), windows: 0, loss: (0.0, 0) }
    }

    fn add(&mut self, windows: usize, loss: f64) {
        self.windows += windows;
        self.loss = (self.loss.0 + loss, self.loss.1 + 1);
    }

    fn take(&mut self, history: &TrainHistory, config: &TrainConfig, lr: f64) -> String {
        let rate = self.windows as f64 / self.since.elapsed().as_secs_f64().max(1e-9);
        let left = (config.steps - history.step) as f64 * config.batch_size as f64 / rate.max(1e-9);
        let width = 30;
        let filled = (history.step * width / config.steps).min(width);
        let line = format!(
            "[{}{}] step {}/{} loss {:.4} lr {:.2e} {:.1} windows/s eta {:.0} min",
            "#".repeat(filled),
            ".".repeat(width - filled),
            history.step,
            config.steps,
            self.loss.0 / self.loss.1.max(1) as f64,
            lr,
            rate,
            left / 60.0
        );
        *self = Self::new();
        line
    }
}

/// Trains (or resumes) a run. Returns the history at the end of this session.
pub fn train(config: &TrainConfig, options: TrainOptions) -> Result<TrainHistory> {
    config.validate()?;
    let TrainOptions {
        data_dir,
        out,
        stop_at,
        time_limit_secs,
        embed,
        log,
        device: base_device,
        threads,
    } = options;
    let manifest_path = data_dir.join("manifest.json");
    let manifest: crate::data::corpus::Manifest =
        serde_json::from_slice(&read_file(&manifest_path)?)
            .map_err(|e| Error::invalid(format!("{}: {e}", manifest_path.display())))?;
    let denoiser_config = config.model.resolve(&manifest.config)?;
    let mut model_config = ModelConfig::new(denoiser_config.clone(), config.diffusion.clone());
    model_config.training = serde_json::json!({ "config": config, "data": data_dir.display().to_string(), "corpus_sequences": manifest.sequences.len() });
    checkpoint::claim(&out, config)?;
    write_start_pose(&out, config.init_from.as_deref().map(std::path::Path::new))?;

    let t0 = Instant::now();
    let include_augmented = !config.ablation.no_augmentation;
    let train_ds =
        load_split(&data_dir, "train", &denoiser_config, config.window_hop, include_augmented)?;
    let val_ds =
        load_split(&data_dir, "val", &denoiser_config, config.window_hop, include_augmented)?;
    let train_frames: usize = train_ds.sequences.iter().map(|s| s.frames).sum();
    log(&format!(
        "loaded {} train sequences ({} model frames; {} locomotion / {} interaction windows), {} val sequences in {:.1} s",
        train_ds.sequences.len(),
        train_frames,
        train_ds.locomotion_windows.len(),
        train_ds.interaction_windows.len(),
        val_ds.sequences.len(),
        t0.elapsed().as_secs_f64()
    ));

    let resuming = checkpoint::recover(&out)?;
    let init_dir =
        if resuming { None } else { config.init_from.as_ref().map(std::path::PathBuf::from) };
    let stats_path = out.join(STATS_FILE);
    let stats = run_stats(
        init_dir.as_deref(),
        Some(stats_path).filter(|p| resuming && p.exists()),
        &train_ds,
        &denoiser_config.layout(),
    )?;
    let [train_text, val_text] =
        text_cache::embed_splits(&out, [&train_ds, &val_ds], embed, denoiser_config.text_dim, log)?;

    let device = base_device.clone().autodiff();
    device.seed(config.seed);
    let mut model = denoiser_config.init(&device);
    // A new intent head (a fresh network's, or one switched on by init_from) is fitted to the
    // corpus's sentences before the first step; a resumed run's is kept, a parent's unless
    // the config asks to refit it (`refit_heads`).
    let mut fit_intent = denoiser_config.intent && !resuming;
    let mut fit_path = denoiser_config.path_intent && !resuming;
    let mut optim = AdamConfig::new().init();
    let mut ema: Option<Denoiser> = None;
    let mut history = TrainHistory {
        train_windows: (train_ds.locomotion_windows.len(), train_ds.interaction_windows.len()),
        train_sequences: train_ds.sequences.len(),
        train_frames,
        ..Default::default()
    };
    if resuming {
        let r =
            checkpoint::load(&out, &mut model, &denoiser_config, config.ema_decay, &base_device)?;
        (ema, optim, history) = (r.ema, r.optim, r.history);
        log(&format!("resuming at step {} of {}", history.step, config.steps));
        if config.init_from.is_some() || denoiser_config.intent || denoiser_config.path_intent {
            checkpoint::carry_start_records(&out, &mut model_config.training)?;
        }
    } else if let Some(dir) = &init_dir {
        let started =
            start_from_bundle(dir, &denoiser_config, config.ema_decay, &device, &base_device, log)?;
        model = started.model;
        ema = started.ema;
        fit_intent = started.adds_intent || (config.refit_heads && denoiser_config.intent);
        fit_path = started.adds_path_intent || (config.refit_heads && denoiser_config.path_intent);
        model_config.training["init_from"] = started.record;
    }
    if fit_intent {
        let fit = head_fit::fit_intent_head(
            (&train_ds, &train_text),
            (&val_ds, &val_text),
            &base_device,
            &mut model,
            ema.as_mut(),
            log,
        )?;
        model_config.training["intent_fit"] = fit;
    }
    if fit_path {
        let fit = head_fit::fit_path_head(
            (&train_ds, &train_text),
            (&val_ds, &val_text),
            &base_device,
            &mut model,
            ema.as_mut(),
            log,
        )?;
        model_config.training["path_fit"] = fit;
    }
    log(&format!(
        "model: {} parameters ({} layers, d_model {}), window {} frames at {} fps, batch {}",
        model.num_params(),
        denoiser_config.n_layers,
        denoiser_config.d_model,
        denoiser_config.window_frames,
        denoiser_config.fps,
        config.batch_size
    ));

    // A run killed after swapping in a checkpoint but before rewriting the run directory's
    // bundle left the bundle one checkpoint behind; when that checkpoint was the last one, no
    // later step would ever rewrite it. Publish the loaded state again.
    if resuming {
        save_checkpoint(&out, &model, ema.as_ref(), &optim, &history, &model_config, &stats)?;
    }
    let schedule = NoiseSchedule::cosine(config.diffusion.train_steps);
    let train_opts = BatchOptions {
        config: &denoiser_config,
        stats: &stats,
        train_steps: config.diffusion.train_steps,
        text_embeddings: &train_text,
        text_dropout: true,
        mask_guess: config.mask_guess,
        chain_prefix: config.chain_prefix,
    };
    let val_opts = BatchOptions {
        config: &denoiser_config,
        stats: &stats,
        train_steps: config.diffusion.train_steps,
        text_embeddings: &val_text,
        text_dropout: false,
        mask_guess: Default::default(),
        chain_prefix: Default::default(),
    };
    let end = stop_at.unwrap_or(config.steps).min(config.steps);
    let session = Instant::now();
    let wall_before = history.wall_secs;
    let mut progress = ProgressLine::new();
    while history.step < end {
        let step = history.step;
        let mut rng = step_rng(config.seed, step);
        let (_, windows): (bool, Vec<WindowRef>) = if config.ablation.mixed_batches {
            draw_mixed_windows(&train_ds, config.batch_size, &mut rng)
        } else {
            draw_training_windows(
                &train_ds,
                config.batch_size,
                interaction_probability(
                    step,
                    config.steps,
                    config.p_interaction_start,
                    config.p_interaction_end,
                ),
                &config.window_sampling,
                &mut rng,
            )
        };
        let inputs = StepInputs {
            dataset: &train_ds,
            windows: &windows,
            batch_seed: rng.next_u64(),
            dropout_seed: config.seed ^ (step as u64).wrapping_mul(0x2545_f491_4f6c_dd1d),
            options: &train_opts,
            schedule: &schedule,
            loss: &config.loss,
        };
        let (grads, loss_value) = step_gradients(&model, &inputs, threads, &device);
        if !loss_value.is_finite() {
            return Err(Error::invalid(format!(
                "training diverged: loss {loss_value} at step {step}"
            )));
        }
        model = optim.step(config.learning_rate(step), model, grads);
        if config.ema_decay > 0.0 {
            let e = ema.take().unwrap_or_else(|| model.valid());
            ema = Some(super::ema::update(e, &model, config.ema_decay, step));
        }
        history.step += 1;
        history.windows_seen += windows.len();
        history.train_loss.push((history.step, loss_value));
        progress.add(windows.len(), loss_value);
        history.wall_secs = wall_before + session.elapsed().as_secs_f64();
        let out_of_time = time_limit_secs.is_some_and(|l| session.elapsed().as_secs_f64() >= l);
        let last = history.step == end || out_of_time;
        if history.step.is_multiple_of(config.log_every) || last {
            log(&progress.take(&history, config, config.learning_rate(step)));
        }
        if history.step.is_multiple_of(config.val_every) || history.step == config.steps {
            let v = validation_loss(
                &shipped(&model, ema.as_ref()),
                &val_ds,
                config,
                &val_opts,
                &schedule,
                &base_device,
            );
            history.val_loss.push((history.step, v));
            log(&format!("step {} validation loss {v:.4}", history.step));
        }
        if history.step.is_multiple_of(config.checkpoint_every) || last {
            save_checkpoint(&out, &model, ema.as_ref(), &optim, &history, &model_config, &stats)?;
        }
        if out_of_time {
            log(&format!(
                "time limit reached at step {}; resume with the same command",
                history.step
            ));
            break;
        }
    }
    Ok(history)
}

/// The standing pose the shipped model's generations start from (a corpus frame, see
/// docs/provenance.md), built in so that a run started from scratch anywhere has one.
const SHIPPED_START_POSE: &[u8] =
    include_bytes!(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/model/start_pose.json"));

/// Writes the run's `start_pose.json` — the parent bundle's when it has one, else the shipped
/// standing pose — so the run directory is a bundle `giraf sample` and `giraf eval` read as it
/// is. Checked before it is written: a parent's malformed pose fails here, naming the file.
fn write_start_pose(out: &std::path::Path, parent: Option<&std::path::Path>) -> Result<()> {
    let target = out.join(START_POSE_FILE);
    let parent_pose = parent.map(|d| d.join(START_POSE_FILE)).filter(|p| p.exists());
    let (bytes, source) = match &parent_pose {
        Some(p) => (read_file(p)?, p.display().to_string()),
        None => (SHIPPED_START_POSE.to_vec(), "the shipped start pose".to_string()),
    };
    crate::generate::read_start_pose(&bytes, &source)?;
    write_file(&target, &bytes)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::train::config::ModelShape;

    pub(crate) fn fake_embed(texts: &[String]) -> Result<Vec<Vec<f32>>> {
        Ok(texts
            .iter()
            .map(|t| {
                let mut rng = SplitMix64::new(
                    t.bytes().fold(7u64, |h, b| h.wrapping_mul(31).wrapping_add(b as u64)),
                );
                (0..384).map(|_| rng.normal() * 0.05).collect()
            })
            .collect())
    }

    pub(crate) fn tiny_train_config(data: &Path) -> TrainConfig {
        TrainConfig {
            data: data.display().to_string(),
            model: ModelShape {
                d_model: 32,
                n_layers: 2,
                n_heads: 4,
                d_ff: 64,
                dropout: 0.1,
                window_frames: 16,
                fps: 15.0,
                max_prefix_frames: 4,
                bps_motion_points: 8,
                text_dropout: 0.1,
                locomotion_embedding: Default::default(),
                conditioning: Default::default(),
                hand_goal: false,
                output_smoothing: Default::default(),
                clip_history: false,
                clip_history_gain: 1.0,
                clip_history_since_peak: false,
                intent: false,
                text_film: false,
                path_intent: false,
            },
            diffusion: crate::diffusion::DiffusionConfig {
                train_steps: 100,
                sample_steps: 10,
                guidance_scale: 1.0,
                ..Default::default()
            },
            batch_size: 4,
            steps: 8,
            warmup_steps: 2,
            lr_max: 1e-3,
            lr_min: 1e-4,
            val_every: 4,
            val_batches: 2,
            checkpoint_every: 3,
            log_every: 2,
            ..TrainConfig::default()
        }
    }

    pub(crate) fn small_corpus(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("giraf-train-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let rig = giraf_core::test_support::test_rig();
        let cfg = crate::data::corpus::CorpusConfig {
            sequences: 12,
            seed: 5,
            threads: 2,
            shard_sequences: 6,
            bps: crate::features::bps::BpsConfig { num_points: 64, ..Default::default() },
            ..Default::default()
        };
        crate::data::corpus::synthesize_corpus(&rig.skeleton, &dir, &cfg, &mut |_, _| {}).unwrap();
        dir
    }

    /// The training ablations: without augmentation no augmented sequence is loaded (and the
    /// corpus has some); mixed batches hold locomotion and interaction windows together, while
    /// homogeneous ones never do.
    #[test]
    fn ablation_switches_change_what_training_sees() {
        let data = small_corpus("ablation");
        let cfg = tiny_train_config(&data);
        let manifest: crate::data::corpus::Manifest =
            serde_json::from_slice(&read_file(data.join("manifest.json")).unwrap()).unwrap();
        let augmented: Vec<&str> = manifest
            .sequences
            .iter()
            .filter(|e| {
                e.split == "train"
                    && e.provenance.generator == super::super::dataset::AUGMENT_GENERATOR
            })
            .map(|e| e.id.as_str())
            .collect();
        assert!(!augmented.is_empty(), "the small corpus has augmented sequences");
        let dc = cfg.model.resolve(&manifest.config).unwrap();
        let all = load_split(&data, "train", &dc, 4, true).unwrap();
        let plain = load_split(&data, "train", &dc, 4, false).unwrap();
        assert_eq!(all.sequences.len(), plain.sequences.len() + augmented.len());
        assert!(plain.sequences.iter().all(|q| !augmented.contains(&q.id.as_str())));
        let mut rng = SplitMix64::new(3);
        let kinds = |ws: &[WindowRef]| {
            (
                ws.iter().any(|w| all.locomotion_windows.contains(w)),
                ws.iter().any(|w| all.interaction_windows.contains(w)),
            )
        };
        let mut mixed_seen = false;
        for _ in 0..20 {
            let (_, ws) = draw_windows(&all, 16, 0.5, &mut rng);
            let (l, i) = kinds(&ws);
            assert!(!(l && i), "a homogeneous batch mixed kinds");
            let (_, ws) = draw_mixed_windows(&all, 16, &mut rng);
            let (l, i) = kinds(&ws);
            mixed_seen |= l && i;
        }
        assert!(mixed_seen, "mixed batches never mixed");
        // The switches travel in the config JSON (saved beside every checkpoint); a typo is named.
        let with = TrainConfig {
            ablation: super::super::config::TrainingAblation {
                mixed_batches: true,
                no_augmentation: true,
            },
            ..cfg.clone()
        };
        let json = serde_json::to_string(&with).unwrap();
        assert_eq!(TrainConfig::parse(json.as_bytes(), "t.json").unwrap().ablation, with.ablation);
        let mut old = serde_json::to_value(&cfg).unwrap();
        old.as_object_mut().unwrap().remove("ablation").expect("the field is written");
        let old = old.to_string();
        assert_eq!(
            TrainConfig::parse(old.as_bytes(), "t.json").unwrap().ablation,
            Default::default(),
            "configs written before the switches still parse"
        );
        let typo = json.replace("mixed_batches", "mixed_batch");
        let e = TrainConfig::parse(typo.as_bytes(), "t.json").unwrap_err().to_string();
        assert!(e.contains("t.json"), "{e}");
    }

    /// The mask guess: off, the network sees the data's own locomotion mask; on, a window at a
    /// diffusion step at or above `from_step` sees the sampler's first guess (the last known
    /// frame's mask in every frame) while the loss masks keep the data's own; below it nothing
    /// changes. Task-clip starts (the mask switches inside the window) are among the windows.
    #[test]
    fn mask_guess_shows_the_samplers_first_guess_at_high_noise() {
        use super::super::dataset::MaskGuess;
        let data = small_corpus("maskguess");
        let cfg = tiny_train_config(&data);
        let manifest: crate::data::corpus::Manifest =
            serde_json::from_slice(&read_file(data.join("manifest.json")).unwrap()).unwrap();
        let dc = cfg.model.resolve(&manifest.config).unwrap();
        let ds = load_split(&data, "train", &dc, 4, true).unwrap();
        let w = ds.layout.width();
        let stats =
            MotionStats::from_rows(w, ds.sequences.iter().flat_map(|q| q.rows.chunks_exact(w)));
        let text = fake_embed(&ds.texts).unwrap();
        let opts = |mask_guess| BatchOptions {
            config: &dc,
            stats: &stats,
            train_steps: 100,
            text_embeddings: &text,
            text_dropout: true,
            mask_guess,
            chain_prefix: Default::default(),
        };
        let windows: Vec<WindowRef> = ds.interaction_windows.iter().copied().take(48).collect();
        let t = ds.window_frames;
        let off = ds.batch(&windows, 0, 11, &opts(MaskGuess::default()));
        assert_eq!(off.locomotion_mask_in, off.locomotion_mask, "off: the data's own mask");
        let on = ds.batch(&windows, 0, 11, &opts(MaskGuess { rate: 1.0, from_step: 0.5 }));
        assert_eq!(on.locomotion_mask, off.locomotion_mask, "the loss keeps the data's mask");
        let (mut guessed, mut switched) = (0, 0);
        for bi in 0..windows.len() {
            let own = &on.locomotion_mask[bi * t..(bi + 1) * t];
            let shown = &on.locomotion_mask_in[bi * t..(bi + 1) * t];
            let prefix = (0..t).filter(|&f| on.known_mask[bi * t + f] > 0.0).count();
            if on.steps[bi] >= 50 {
                assert!(shown.iter().all(|&v| v == own[prefix - 1]), "window {bi}");
                guessed += 1;
                switched += usize::from(own.iter().any(|&v| v != own[0]));
            } else {
                assert_eq!(shown, own, "window {bi} at step {} is below from_step", on.steps[bi]);
            }
        }
        assert!(guessed > 10 && switched > 0, "{guessed} guessed, {switched} with a switch");
        let bad = serde_json::to_value(TrainConfig {
            mask_guess: MaskGuess { rate: 1.5, from_step: 0.5 },
            ..cfg.clone()
        })
        .unwrap()
        .to_string();
        let e = TrainConfig::parse(bad.as_bytes(), "g.json").unwrap_err().to_string();
        assert!(e.contains("g.json") && e.contains("mask_guess"), "{e}");
        let json = serde_json::to_value(&cfg).unwrap();
        assert!(json.get("mask_guess").is_none(), "off, the config is written as before");
    }

    /// With `chain_prefix` on, about `share` of the windows know exactly the chained prefix;
    /// off, the batches are those of before (same prefixes, same noise).
    #[test]
    fn chain_prefix_gives_windows_the_samplers_prefix() {
        use super::super::dataset::{ChainPrefix, HostBatch};
        let data = small_corpus("chain_prefix");
        let cfg = tiny_train_config(&data);
        let manifest: crate::data::corpus::Manifest =
            serde_json::from_slice(&read_file(data.join("manifest.json")).unwrap()).unwrap();
        let dc = cfg.model.resolve(&manifest.config).unwrap();
        let ds = load_split(&data, "train", &dc, 4, true).unwrap();
        let w = ds.layout.width();
        let stats =
            MotionStats::from_rows(w, ds.sequences.iter().flat_map(|q| q.rows.chunks_exact(w)));
        let text = fake_embed(&ds.texts).unwrap();
        let opts = |chain_prefix| BatchOptions {
            config: &dc,
            stats: &stats,
            train_steps: 100,
            text_embeddings: &text,
            text_dropout: true,
            mask_guess: Default::default(),
            chain_prefix,
        };
        let windows: Vec<WindowRef> =
            (0..400).map(|k| ds.interaction_windows[k % ds.interaction_windows.len()]).collect();
        let t = ds.window_frames;
        let prefixes = |hb: &HostBatch| -> Vec<usize> {
            (0..hb.b)
                .map(|bi| (0..t).filter(|&f| hb.known_mask[bi * t + f] > 0.0).count())
                .collect()
        };
        let frames = dc.max_prefix_frames.min(8);
        let off = ds.batch(&windows, 0, 3, &opts(ChainPrefix::default()));
        let on = ds.batch(&windows, 0, 3, &opts(ChainPrefix { share: 0.5, frames }));
        let share =
            |p: &[usize]| p.iter().filter(|&&n| n == frames).count() as f64 / p.len() as f64;
        let (s_off, s_on) = (share(&prefixes(&off)), share(&prefixes(&on)));
        // Off: half the windows 1 frame, the other half uniform over 1..=max (1 in 20 at 10);
        // on, half of them exactly `frames`, the other half drawn as before.
        let uniform = 0.5 / dc.max_prefix_frames as f64;
        assert!((s_off - uniform).abs() < 0.05, "off: {s_off}, expected {uniform}");
        assert!((s_on - (0.5 + 0.5 * uniform)).abs() < 0.07, "on: {s_on}");
        assert_eq!(off.target, on.target, "the windows themselves do not change");
        let bad = serde_json::to_value(TrainConfig {
            chain_prefix: ChainPrefix { share: 0.3, frames: dc.max_prefix_frames + 1 },
            ..cfg.clone()
        })
        .unwrap()
        .to_string();
        let e = TrainConfig::parse(bad.as_bytes(), "g.json").unwrap_err().to_string();
        assert!(e.contains("g.json") && e.contains("chain_prefix.frames"), "{e}");
        let json = serde_json::to_value(&cfg).unwrap();
        assert!(json.get("chain_prefix").is_none(), "off, the config is written as before");
    }

    /// A tiny denoiser overfits one window: its x0 loss on fixed (step, noise) draws falls by
    /// more than 10×.
    #[test]
    fn tiny_model_overfits_one_sequence() {
        let data = small_corpus("overfit");
        let cfg = tiny_train_config(&data);
        let manifest: crate::data::corpus::Manifest =
            serde_json::from_slice(&read_file(data.join("manifest.json")).unwrap()).unwrap();
        let dc = crate::model::config::DenoiserConfig {
            dropout: 0.0,
            text_dropout: 0.0,
            ..cfg.model.resolve(&manifest.config).unwrap()
        };
        let ds = load_split(&data, "train", &dc, 4, true).unwrap();
        let w = ds.layout.width();
        let stats =
            MotionStats::from_rows(w, ds.sequences.iter().flat_map(|q| q.rows.chunks_exact(w)));
        let text = fake_embed(&ds.texts).unwrap();
        let opts = BatchOptions {
            config: &dc,
            stats: &stats,
            train_steps: 100,
            text_embeddings: &text,
            text_dropout: false,
            mask_guess: Default::default(),
            chain_prefix: Default::default(),
        };
        let window = vec![ds.interaction_windows[0]; 4];
        let schedule = NoiseSchedule::cosine(100);
        let device = Device::flex().autodiff();
        device.seed(1);
        let mut model = dc.init(&device);
        let mut optim = AdamConfig::new().init();
        let layout = dc.layout();
        let eval = |m: &Denoiser| -> f64 {
            let mut total = 0.0;
            for k in 0..4 {
                let hb = ds.batch(&window, 0, 1000 + k, &opts);
                let b =
                    hb.to_device(&schedule, dc.text_dim, dc.object_shape_dim(), &Device::flex());
                let (l, _) = x0_loss(&layout, &cfg.loss, m.forward(b.input), b.target, &b.masks);
                total += l.into_scalar::<f32>() as f64;
            }
            total / 4.0
        };
        let before = eval(&model.valid());
        for step in 0..300 {
            let hb = ds.batch(&window, 0, step, &opts);
            let b = hb.to_device(&schedule, dc.text_dim, dc.object_shape_dim(), &device);
            let (loss, _) = x0_loss(&layout, &cfg.loss, model.forward(b.input), b.target, &b.masks);
            let g = GradientsParams::from_grads(loss.backward(), &model);
            model = optim.step(2e-3, model, g);
        }
        let after = eval(&model.valid());
        assert!(after * 10.0 < before, "loss {before:.4} → {after:.4}");
        let _ = std::fs::remove_dir_all(&data);
    }
}
