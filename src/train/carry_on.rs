//! Does the network carry a motion on? The compound trace (docs/training.md, stages 23–25)
//! found chained windows advancing an opening three times slower than the corpus moves it. That
//! is either the network — given a window's true start, it still moves the part too little — or
//! the chain — its own previous windows hand it a slower start than a recording would. This
//! tells them apart: validation windows are sampled with their *recorded* first frames known
//! (exactly the sampler's chained prefix length), their own sentence, object and clip history,
//! and the part's advance over the rest of the window is compared with the recording's.
//!
//! Two kinds of window: ones that start while the part moves (the chain's case: carry the
//! movement on), and ones where the part rests at the start and moves within the window (start
//! it). A ratio near 1 means the network carries the motion given a true start; well under 1
//! means the network itself is slow.
use serde::Serialize;

use super::dataset::{load_split, BatchOptions, ChainPrefix, SequenceFeatures, WindowRef};
use crate::diffusion::ddim::Ddim;
use crate::diffusion::NoiseSchedule;
use crate::error::{Error, Result};
use crate::model::bundle::ModelBundle;
use crate::rng::SplitMix64;
use burn::tensor::{Device, Tensor};

/// A window counts when its recording moves the part at least this fraction of the range
/// after the known frames.
pub const MIN_RECORDED_ADVANCE: f32 = 0.1;

/// Which windows a row averages over.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CarryKind {
    /// The part moves at the last known frame: the chain's case.
    Moving,
    /// The part rests at the last known frame and moves later in the window.
    Starting,
}

/// One sampled window against its recording.
#[derive(Clone, Debug, Serialize)]
pub struct CarryRow {
    pub kind: CarryKind,
    pub sequence: String,
    pub start_frame: usize,
    /// The part's state change from the last known frame to the window's last valid frame, as
    /// a fraction of the range: the recording's and the sample's (same sign convention).
    pub recorded_advance: f32,
    pub sampled_advance: f32,
    /// `sampled_advance / recorded_advance`.
    pub ratio: f32,
}

#[derive(Clone, Debug, Serialize)]
pub struct CarrySummary {
    pub kind: CarryKind,
    pub windows: usize,
    pub median_ratio: f32,
    pub p25_ratio: f32,
    pub p75_ratio: f32,
    /// Windows whose sample advanced less than half the recorded way.
    pub under_half: usize,
}

#[derive(Clone, Debug, Serialize)]
pub struct CarryOnReport {
    pub model: String,
    pub data: String,
    pub prefix_frames: usize,
    pub sample_steps: usize,
    pub guidance: f32,
    pub summary: Vec<CarrySummary>,
    pub rows: Vec<CarryRow>,
}

impl CarryOnReport {
    pub fn table(&self) -> String {
        let mut s = "| windows | n | median sampled / recorded advance | p25–p75 | under half |\n|---|---|---|---|---|\n"
            .to_string();
        for r in &self.summary {
            s += &format!(
                "| {:?} | {} | {:.2} | {:.2}–{:.2} | {} |\n",
                r.kind, r.windows, r.median_ratio, r.p25_ratio, r.p75_ratio, r.under_half
            );
        }
        s
    }
}

#[derive(Clone, Debug)]
pub struct CarryOnOptions {
    /// Windows of each kind (fewer when the split has fewer).
    pub windows: usize,
    pub sample_steps: usize,
    /// Known frames: the sampler's `Scene::chain_overlap` (8).
    pub prefix_frames: usize,
    pub window_hop: usize,
    pub batch_size: usize,
    pub seed: u64,
}

impl Default for CarryOnOptions {
    fn default() -> Self {
        Self {
            windows: 48,
            sample_steps: 50,
            prefix_frames: 8,
            window_hop: 4,
            batch_size: 16,
            seed: 0,
        }
    }
}

/// The part's advance over a recorded window: from its last known frame to its last frame in
/// the sequence, fractions of the range.
fn recorded_advance(s: &SequenceFeatures, start: usize, prefix: usize, t: usize) -> Option<f32> {
    let n = s.state_fractions.len();
    let from = start + prefix - 1;
    let to = (start + t - 1).min(n.checked_sub(1)?);
    (to > from).then(|| s.state_fractions[to] - s.state_fractions[from])
}

fn moving_at(s: &SequenceFeatures, f: usize) -> bool {
    let n = s.state_fractions.len();
    let (a, b) = (f.saturating_sub(1), (f + 1).min(n.saturating_sub(1)));
    b > a && (s.state_fractions[b] - s.state_fractions[a]).abs() / (b - a) as f32 > 0.005
}

/// The part's advance in `window` (the window's normalised object-state channel, one value per
/// frame) from its last known frame `prefix - 1` to the sequence's last frame in the window, as
/// a fraction of the range. Joint values become fractions through the recording's own frames
/// (a sequence's fractions are an affine map of its raw states).
fn advance_of(
    s: &SequenceFeatures,
    start: usize,
    prefix: usize,
    width: usize,
    state_channel: usize,
    (mean, std): (f32, f32),
    window: &[f32],
) -> f32 {
    let last = (s.frames - 1 - start).min(window.len() - 1);
    let raw = |f: usize| s.rows[f * width + state_channel];
    let (r0, r1) = (raw(start + prefix - 1), raw(start + last));
    let (f0, f1) = (s.state_fractions[start + prefix - 1], s.state_fractions[start + last]);
    let per_unit = if (r1 - r0).abs() > 1e-6 { (f1 - f0) / (r1 - r0) } else { 0.0 };
    let value = |f: usize| window[f] * std + mean;
    (value(last) - value(prefix - 1)) * per_unit
}

/// Samples validation windows of `data` with their recorded first frames known and compares
/// the part's advance with the recording's (see the module doc).
pub fn measure(
    bundle: &ModelBundle,
    model_name: &str,
    data: &std::path::Path,
    embed: &mut super::trainer::TextEmbedder,
    opts: &CarryOnOptions,
    device: &Device,
) -> Result<CarryOnReport> {
    let dc = &bundle.config.denoiser;
    if !(1..=dc.max_prefix_frames).contains(&opts.prefix_frames) {
        return Err(Error::invalid(format!(
            "carry-on: {} known frames, the model takes 1..={}",
            opts.prefix_frames, dc.max_prefix_frames
        )));
    }
    if opts.sample_steps == 0 || opts.batch_size == 0 {
        return Err(Error::invalid("carry-on: sample steps and batch size must be positive"));
    }
    let ds = load_split(data, "val", dc, opts.window_hop, true)?;
    let text = embed(&ds.texts)?;
    let (t, p) = (dc.window_frames, opts.prefix_frames);
    let mut pools: [Vec<(WindowRef, f32)>; 2] = [Vec::new(), Vec::new()];
    for &(si, start) in &ds.interaction_windows {
        let s = &ds.sequences[si as usize];
        let Some(adv) = recorded_advance(s, start as usize, p, t) else { continue };
        if adv.abs() < MIN_RECORDED_ADVANCE {
            continue;
        }
        let kind = if moving_at(s, start as usize + p - 1) { 0 } else { 1 };
        pools[kind].push(((si, start), adv));
    }
    let mut rng = SplitMix64::new(0x6361_7272 ^ opts.seed);
    for pool in &mut pools {
        // A seeded shuffle, then the first `windows`: the same windows for every model.
        for i in (1..pool.len()).rev() {
            pool.swap(i, rng.below(i as u64 + 1) as usize);
        }
        pool.truncate(opts.windows);
    }
    let batch_opts = BatchOptions {
        config: dc,
        stats: &bundle.stats,
        train_steps: bundle.config.diffusion.train_steps,
        text_embeddings: &text,
        text_dropout: false,
        mask_guess: Default::default(),
        chain_prefix: ChainPrefix { share: 1.0, frames: p },
    };
    let schedule = NoiseSchedule::cosine(bundle.config.diffusion.train_steps);
    let ddim = Ddim::new(&schedule, opts.sample_steps);
    let guidance = bundle.config.diffusion.guidance_scale;
    let layout = dc.layout();
    let c = layout.object_state.offset;
    let (mean, std) = (bundle.stats.mean[c], bundle.stats.std[c]);
    let mut rows = Vec::new();
    for (kind, pool) in [CarryKind::Moving, CarryKind::Starting].into_iter().zip(&pools) {
        for (bi, chunk) in pool.chunks(opts.batch_size).enumerate() {
            let windows: Vec<WindowRef> = chunk.iter().map(|(w, _)| *w).collect();
            let hb =
                ds.batch(&windows, 0, opts.seed ^ (bi as u64) << 16 ^ kind as u64, &batch_opts);
            let batch = hb.to_device(&schedule, dc.text_dim, dc.object_shape_dim(), device);
            let b = windows.len();
            let input = batch.input;
            let known_mask = input.known_mask.clone().expand([b, t, layout.width()]);
            let known = input.known.clone();
            let null_keep = input.text_keep.clone().zeros_like();
            let x0 = ddim.sample(
                Tensor::<3>::from_data(
                    burn::tensor::TensorData::new(hb.noise.clone(), [b, t, layout.width()]),
                    device,
                ),
                |x_t, step, _| {
                    let mut cond = input.clone();
                    cond.noisy = x_t;
                    cond.steps = vec![step; b];
                    let mut uncond = cond.clone();
                    uncond.text_keep = null_keep.clone();
                    let c = bundle.denoiser.forward(cond);
                    let x0 = if (guidance - 1.0).abs() > 1e-6 {
                        let u = bundle.denoiser.forward(uncond);
                        u.clone() + (c - u) * guidance
                    } else {
                        c
                    };
                    // The known frames stay the recording's, as in `generate::WindowSampler`.
                    x0.clone() - (x0 - known.clone()) * known_mask.clone()
                },
            );
            let states = x0.narrow(2, c, 1).into_data().try_to_vec::<f32>().map_err(|e| {
                Error::invalid(format!("carry-on: reading the sampled states: {e:?}"))
            })?;
            for (k, &((si, start), adv)) in chunk.iter().enumerate() {
                let s = &ds.sequences[si as usize];
                let window = &states[k * t..(k + 1) * t];
                let sampled_advance =
                    advance_of(s, start as usize, p, layout.width(), c, (mean, std), window);
                rows.push(CarryRow {
                    kind,
                    sequence: s.id.clone(),
                    start_frame: start as usize,
                    recorded_advance: adv,
                    sampled_advance,
                    ratio: sampled_advance / adv,
                });
            }
        }
    }
    let summary = [CarryKind::Moving, CarryKind::Starting]
        .into_iter()
        .filter_map(|kind| {
            let mut r: Vec<f32> = rows.iter().filter(|x| x.kind == kind).map(|x| x.ratio).collect();
            if r.is_empty() {
                return None;
            }
            r.sort_by(f32::total_cmp);
            let q = |p: f64| r[((r.len() - 1) as f64 * p).round() as usize];
            Some(CarrySummary {
                kind,
                windows: r.len(),
                median_ratio: q(0.5),
                p25_ratio: q(0.25),
                p75_ratio: q(0.75),
                under_half: r.iter().filter(|&&x| x < 0.5).count(),
            })
        })
        .collect();
    Ok(CarryOnReport {
        model: model_name.to_string(),
        data: data.display().to_string(),
        prefix_frames: p,
        sample_steps: opts.sample_steps,
        guidance,
        summary,
        rows,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::train::trainer::tests::{fake_embed, small_corpus};

    /// The recording's own state channel, read the way a sample is, advances exactly as the
    /// recording does (ratio 1): the conversion to fractions is right. An untrained network
    /// then gives finite rows for every window found, with the known frames kept.
    #[test]
    fn a_recorded_window_advances_as_recorded_and_samples_are_scored() {
        let data = small_corpus("carry-on");
        let manifest: crate::data::corpus::Manifest =
            serde_json::from_slice(&crate::error::read_file(data.join("manifest.json")).unwrap())
                .unwrap();
        let cfg = crate::train::trainer::tests::tiny_train_config(&data);
        let dc = cfg.model.resolve(&manifest.config).unwrap();
        let device = Device::flex();
        device.seed(5);
        let ds = load_split(&data, "val", &dc, 4, true).unwrap();
        let w = ds.layout.width();
        let stats = crate::model::motion_features::MotionStats::from_rows(
            w,
            ds.sequences.iter().flat_map(|q| q.rows.chunks_exact(w)),
        );
        let c = ds.layout.object_state.offset;
        let (t, p) = (dc.window_frames, 4);
        let mut checked = 0;
        for &(si, start) in &ds.interaction_windows {
            let s = &ds.sequences[si as usize];
            let Some(adv) = recorded_advance(s, start as usize, p, t) else { continue };
            if adv.abs() < MIN_RECORDED_ADVANCE {
                continue;
            }
            let window: Vec<f32> = (0..t)
                .map(|f| {
                    let src = (start as usize + f).min(s.frames - 1);
                    (s.rows[src * w + c] - stats.mean[c]) / stats.std[c]
                })
                .collect();
            let got =
                advance_of(s, start as usize, p, w, c, (stats.mean[c], stats.std[c]), &window);
            assert!((got - adv).abs() < 1e-4 * adv.abs().max(1.0), "{}: {got} vs {adv}", s.id);
            checked += 1;
        }
        assert!(checked > 0, "the small corpus has windows where the part moves");
        let bundle = ModelBundle {
            config: crate::model::bundle::ModelConfig::new(dc.clone(), cfg.diffusion.clone()),
            stats,
            denoiser: dc.init(&device),
        };
        let opts = CarryOnOptions {
            windows: 3,
            sample_steps: 3,
            prefix_frames: p,
            window_hop: 4,
            batch_size: 2,
            seed: 1,
        };
        let report =
            measure(&bundle, "tiny", &data, &mut |t| fake_embed(t), &opts, &device).unwrap();
        assert!(!report.rows.is_empty());
        assert!(report.rows.len() <= 6);
        for r in &report.rows {
            assert!(r.recorded_advance.abs() >= MIN_RECORDED_ADVANCE, "{r:?}");
            assert!(r.sampled_advance.is_finite() && r.ratio.is_finite(), "{r:?}");
        }
        assert_eq!(report.table().lines().count(), 2 + report.summary.len());
        let bad = CarryOnOptions { prefix_frames: 99, ..opts };
        let e = measure(&bundle, "tiny", &data, &mut |t| fake_embed(t), &bad, &device)
            .unwrap_err()
            .to_string();
        assert!(e.contains("99"), "{e}");
        let _ = std::fs::remove_dir_all(&data);
    }
}
