//! Does the network read the text? The validation loss of a model with each window's own
//! sentence, with another window's sentence, and with the learned null text, at fixed diffusion
//! steps. A network that reads its text loses clearly more with a wrong sentence than with its
//! own, most at high noise where little of the motion is left in x_t; one that ignores the text
//! loses the same with all three. Clip-start windows (the person standing away from the object,
//! only the first pose known) are reported apart: that is where every generation begins and
//! where the sentence alone must choose between walking up, walking past and staying.
use serde::Serialize;

use super::dataset::{load_split, BatchOptions, HostBatch, WindowDataset, WindowRef};
use super::loss::{x0_loss, LossWeights};
use crate::data::sequence::Action;
use crate::diffusion::NoiseSchedule;
use crate::error::{Error, Result};
use crate::model::bundle::ModelBundle;
use crate::model::layout::Group;
use crate::rng::SplitMix64;
use burn::tensor::Device;

/// Which sentence each window is given.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TextCondition {
    /// The window's own sentence.
    Own,
    /// Another window's sentence (a different prompt, drawn from the same batch).
    Shuffled,
    /// The learned null text (classifier-free guidance's unconditional branch).
    Null,
}

impl TextCondition {
    pub const ALL: [TextCondition; 3] =
        [TextCondition::Own, TextCondition::Shuffled, TextCondition::Null];
}

/// The windows one row averages over.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum WindowKind {
    /// Interaction windows drawn uniformly (mostly mid-clip).
    Interaction,
    /// Task clips (open, close, ...) at their first frame, with only that frame known.
    ClipStart,
    /// Scene walks (an object in view, no task: walk past, stop in front, turn away) at their
    /// first frame, with only that frame known: the sentence alone says which.
    SceneStart,
    /// Locomotion windows.
    Locomotion,
}

/// Losses of one (window kind, diffusion step, text condition).
#[derive(Clone, Debug, Serialize)]
pub struct GapRow {
    pub windows: WindowKind,
    pub step: usize,
    pub text: TextCondition,
    /// The training objective (weighted sum of the groups).
    pub loss: f64,
    /// Each group's own masked MSE (normalised units), by `Group::name`.
    pub groups: Vec<(&'static str, f64)>,
    /// Mean squared change of the prediction against the own-text prediction, over the root
    /// translation channels: how far the sentence moves the path.
    pub root_change: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct TextGapReport {
    pub model: String,
    pub data: String,
    pub batches: usize,
    pub batch_size: usize,
    /// Windows whose shuffled sentence differed from their own (of all shuffled windows).
    pub shuffled_differing: f64,
    pub rows: Vec<GapRow>,
}

impl TextGapReport {
    /// One line per (windows, step): the three losses and the root-path change.
    pub fn table(&self) -> String {
        let mut s = format!(
            "{:<12} {:>5} {:>9} {:>9} {:>9} {:>8} {:>10} {:>10}\n",
            "windows", "step", "own", "shuffled", "null", "gap %", "root own", "root moved"
        );
        for own in self.rows.iter().filter(|r| r.text == TextCondition::Own) {
            let find = |c: TextCondition| {
                self.rows
                    .iter()
                    .find(|r| r.windows == own.windows && r.step == own.step && r.text == c)
                    .expect("every condition measured")
            };
            let (sh, nu) = (find(TextCondition::Shuffled), find(TextCondition::Null));
            let root = |r: &GapRow| {
                r.groups.iter().find(|g| g.0 == Group::RootTranslation.name()).map_or(0.0, |g| g.1)
            };
            s += &format!(
                "{:<12} {:>5} {:>9.4} {:>9.4} {:>9.4} {:>7.1}% {:>10.4} {:>10.4}\n",
                format!("{:?}", own.windows).to_lowercase(),
                own.step,
                own.loss,
                sh.loss,
                nu.loss,
                100.0 * (sh.loss - own.loss) / own.loss.max(1e-12),
                root(own),
                sh.root_change
            );
        }
        s
    }
}

pub struct TextGapOptions {
    pub batches: usize,
    pub batch_size: usize,
    pub steps: Vec<usize>,
    pub window_hop: usize,
}

impl Default for TextGapOptions {
    fn default() -> Self {
        Self { batches: 4, batch_size: 32, steps: vec![100, 400, 700, 950], window_hop: 4 }
    }
}

/// Measures the text gap of `bundle` on the validation split of the corpus at `data`.
/// `embed` turns the split's prompts into sentence embeddings (the model's text encoder).
pub fn measure(
    bundle: &ModelBundle,
    model_name: &str,
    data: &std::path::Path,
    embed: &mut super::trainer::TextEmbedder,
    opts: &TextGapOptions,
    device: &Device,
) -> Result<TextGapReport> {
    let dc = &bundle.config.denoiser;
    let train_steps = bundle.config.diffusion.train_steps;
    if let Some(&bad) = opts.steps.iter().find(|&&s| s >= train_steps) {
        return Err(Error::invalid(format!(
            "diffusion step {bad} is past the model's {train_steps} training steps"
        )));
    }
    let ds = load_split(data, "val", dc, opts.window_hop, true)?;
    let text = embed(&ds.texts)?;
    if text.len() != ds.texts.len() || text.iter().any(|v| v.len() != dc.text_dim) {
        return Err(Error::invalid(format!(
            "the text encoder's embeddings do not match the model's text width {}",
            dc.text_dim
        )));
    }
    let batch_opts = BatchOptions {
        config: dc,
        stats: &bundle.stats,
        train_steps,
        text_embeddings: &text,
        text_dropout: false,
        mask_guess: Default::default(),
        chain_prefix: Default::default(),
    };
    let schedule = NoiseSchedule::cosine(train_steps);
    let weights = run_loss_weights(bundle);
    let layout = dc.layout();
    let root = layout.group(Group::RootTranslation);
    let kinds = [
        (WindowKind::Interaction, ds.interaction_windows.clone()),
        (WindowKind::ClipStart, clip_starts(&ds, |a| a != Action::Locomotion)),
        (WindowKind::SceneStart, clip_starts(&ds, |a| a == Action::Locomotion)),
        (WindowKind::Locomotion, ds.locomotion_windows.clone()),
    ];
    let (mut differing, mut shuffled_total) = (0usize, 0usize);
    let mut rows = Vec::new();
    for (kind, pool) in kinds {
        if pool.is_empty() {
            continue;
        }
        for &step in &opts.steps {
            let mut sums = vec![(0.0f64, vec![0.0f64; Group::ALL.len()], 0.0f64); 3];
            for b in 0..opts.batches {
                let mut rng = SplitMix64::new(0x7465_7874 ^ (b as u64) << 8 ^ kind as u64);
                let windows: Vec<WindowRef> = (0..opts.batch_size)
                    .map(|_| pool[rng.below(pool.len() as u64) as usize])
                    .collect();
                let mut hb = ds.batch(&windows, 0, rng.next_u64(), &batch_opts);
                hb.steps.iter_mut().for_each(|s| *s = step);
                if matches!(kind, WindowKind::ClipStart | WindowKind::SceneStart) {
                    keep_first_frame_only(&mut hb);
                }
                let own_text = hb.text.clone();
                let (shuffled, n_diff) = shuffle_texts(&ds, &windows, &own_text, dc.text_dim);
                differing += n_diff;
                shuffled_total += windows.len();
                let mut own_pred = None;
                for (ci, cond) in TextCondition::ALL.into_iter().enumerate() {
                    match cond {
                        TextCondition::Own => hb.text.clone_from(&own_text),
                        TextCondition::Shuffled => hb.text.clone_from(&shuffled),
                        TextCondition::Null => {
                            hb.text.clone_from(&own_text);
                            hb.text_keep.iter_mut().for_each(|k| *k = 0.0);
                        }
                    }
                    let batch = hb.to_device(&schedule, dc.text_dim, dc.object_shape_dim(), device);
                    let pred = bundle.denoiser.forward(batch.input);
                    let (loss, parts) =
                        x0_loss(&layout, &weights, pred.clone(), batch.target, &batch.masks);
                    let s = &mut sums[ci];
                    s.0 += loss.into_scalar::<f32>() as f64;
                    for (g, v) in parts {
                        let gi = Group::ALL.iter().position(|&x| x == g).expect("a group");
                        s.1[gi] += v.into_scalar::<f32>() as f64;
                    }
                    let root_pred = pred.narrow(2, root.offset, root.len);
                    match &own_pred {
                        None => own_pred = Some(root_pred),
                        Some(o) => {
                            let d = (root_pred - o.clone()).powi_scalar(2).mean();
                            s.2 += d.into_scalar::<f32>() as f64;
                        }
                    }
                }
                hb.text_keep.iter_mut().for_each(|k| *k = 1.0);
            }
            let n = opts.batches.max(1) as f64;
            for (ci, cond) in TextCondition::ALL.into_iter().enumerate() {
                let (loss, groups, change) = &sums[ci];
                rows.push(GapRow {
                    windows: kind,
                    step,
                    text: cond,
                    loss: loss / n,
                    groups: Group::ALL
                        .iter()
                        .zip(groups)
                        .filter(|(g, _)| layout.group(**g).len > 0)
                        .map(|(g, v)| (g.name(), v / n))
                        .collect(),
                    root_change: change / n,
                });
            }
        }
    }
    Ok(TextGapReport {
        model: model_name.to_string(),
        data: data.display().to_string(),
        batches: opts.batches,
        batch_size: opts.batch_size,
        shuffled_differing: differing as f64 / shuffled_total.max(1) as f64,
        rows,
    })
}

/// The loss weights the bundle was trained with (its training record's config), so the table
/// scores what the run optimised; bundles without a record score with the defaults.
fn run_loss_weights(bundle: &ModelBundle) -> LossWeights {
    bundle
        .config
        .training
        .get("config")
        .and_then(|c| c.get("loss"))
        .and_then(|l| serde_json::from_value(l.clone()).ok())
        .unwrap_or_default()
}

/// The first window of every clip with an object whose action passes `keep`.
fn clip_starts(ds: &WindowDataset, keep: impl Fn(Action) -> bool) -> Vec<WindowRef> {
    (0..ds.sequences.len())
        .filter(|&i| ds.sequences[i].has_object && keep(ds.sequences[i].action))
        .map(|i| (i as u32, 0))
        .collect()
}

/// Generation starts from one known pose; the batch draws 1–10 known frames.
fn keep_first_frame_only(hb: &mut HostBatch) {
    let (t, w) = (hb.t, hb.target.len() / (hb.b * hb.t));
    for bi in 0..hb.b {
        for f in 1..t {
            hb.known_mask[bi * t + f] = 0.0;
            hb.known[(bi * t + f) * w..(bi * t + f + 1) * w].fill(0.0);
        }
    }
}

/// Gives window i the sentence of the nearest later window in the batch with a different
/// prompt (wrapping around); returns the texts and how many windows got a different prompt.
fn shuffle_texts(
    ds: &WindowDataset,
    windows: &[WindowRef],
    own: &[f32],
    dim: usize,
) -> (Vec<f32>, usize) {
    let prompt = |i: usize| ds.sequences[windows[i].0 as usize].text;
    let n = windows.len();
    let mut out = own.to_vec();
    let mut differing = 0;
    for i in 0..n {
        if let Some(j) = (1..n).map(|k| (i + k) % n).find(|&j| prompt(j) != prompt(i)) {
            out[i * dim..(i + 1) * dim].copy_from_slice(&own[j * dim..(j + 1) * dim]);
            differing += 1;
        }
    }
    (out, differing)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::train::trainer::tests::{fake_embed, small_corpus};

    /// A network whose text path is silent (a fresh one with `text_film` at identity still
    /// reads the text through its token, so use the null condition as the reference): the own
    /// and shuffled rows exist for every kind and step, the losses are finite, and the root
    /// change of the own-text row is zero by construction.
    #[test]
    fn the_gap_is_measured_for_every_kind_step_and_condition() {
        let data = small_corpus("text-gap");
        let manifest: crate::data::corpus::Manifest =
            serde_json::from_slice(&crate::error::read_file(data.join("manifest.json")).unwrap())
                .unwrap();
        let cfg = crate::train::trainer::tests::tiny_train_config(&data);
        let dc = cfg.model.resolve(&manifest.config).unwrap();
        let device = Device::flex();
        device.seed(3);
        let ds = load_split(&data, "val", &dc, 4, true).unwrap();
        let w = ds.layout.width();
        let stats = crate::model::motion_features::MotionStats::from_rows(
            w,
            ds.sequences.iter().flat_map(|q| q.rows.chunks_exact(w)),
        );
        let bundle = ModelBundle {
            config: crate::model::bundle::ModelConfig::new(dc.clone(), cfg.diffusion.clone()),
            stats,
            denoiser: dc.init(&device),
        };
        let opts = TextGapOptions { batches: 1, batch_size: 4, steps: vec![10, 90], window_hop: 4 };
        let report =
            measure(&bundle, "tiny", &data, &mut |t| fake_embed(t), &opts, &device).unwrap();
        let kinds =
            report.rows.iter().map(|r| r.windows).collect::<std::collections::BTreeSet<_>>();
        assert!(kinds.len() >= 2, "{kinds:?}");
        assert_eq!(report.rows.len(), kinds.len() * 2 * 3);
        for r in &report.rows {
            assert!(r.loss.is_finite() && r.loss > 0.0, "{r:?}");
            if r.text == TextCondition::Own {
                assert_eq!(r.root_change, 0.0);
            }
        }
        assert!(report.table().lines().count() == 1 + kinds.len() * 2);
        let too_far = TextGapOptions { steps: vec![5000], ..opts };
        let e = measure(&bundle, "tiny", &data, &mut |t| fake_embed(t), &too_far, &device)
            .unwrap_err()
            .to_string();
        assert!(e.contains("5000"), "{e}");
        let _ = std::fs::remove_dir_all(&data);
    }
}
