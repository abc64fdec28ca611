//! Training windows from a corpus: every sequence featurised once at the model's frame rate,
//! normalised, and cut into fixed-length windows that are either *locomotion* (every frame far
//! from the object) or *interaction* (at least one frame near it) — the two pools the
//! homogeneous batches are drawn from.
use std::collections::BTreeMap;
use std::path::Path;

use burn::tensor::{Device, Tensor, TensorData};
use serde::{Deserialize, Serialize};

use super::loss::{FrameCounts, LossMasks};
use crate::data::corpus::Manifest;
use crate::data::sequence::{Action, HandUse};
use crate::data::shard::{sequence_from, Shard, SHARD_FORMAT};
use crate::diffusion::NoiseSchedule;
use crate::error::{Error, Result};
use crate::model::clip_history::{ClipHistory, CLIP_HISTORY_DIM};
use crate::model::config::{DenoiserConfig, OBJECT_GEOMETRY_DIM};
use crate::model::denoiser::DenoiserInput;
use crate::model::layout::MotionLayout;
use crate::model::motion_features::{object_geometry, MotionFeaturizer, MotionStats};
use crate::model::object_condition::object_shape_condition;
use crate::model::path_intent::PathClass;
use crate::rng::SplitMix64;

/// One featurised sequence at the model's frame rate.
pub struct SequenceFeatures {
    pub id: String,
    /// Raw (not normalised) motion rows, `frames × W`.
    pub rows: Vec<f32>,
    pub frames: usize,
    pub text: usize,
    /// What the sequence shows (training can weigh its windows by it).
    pub action: Action,
    /// Which hands the sequence uses (the intent head's labels, `train::intent_fit`).
    pub hands: HandUse,
    /// Where the sequence's path goes (the path head's label; `None` for a scene kind the head
    /// does not know).
    pub path: Option<PathClass>,
    pub object_distances: Vec<f32>,
    pub geometry: [f32; OBJECT_GEOMETRY_DIM],
    pub has_object: bool,
    /// The part's state per model frame as a fraction of its range (empty without an object):
    /// what the windows' clip history is taken from (`model::clip_history`).
    pub state_fractions: Vec<f32>,
}

impl SequenceFeatures {
    fn locomotion(&self, layout: &MotionLayout, f: usize) -> bool {
        self.rows[f * layout.width() + layout.locomotion.offset] > 0.0
    }
}

/// (sequence, first frame) of a window.
pub type WindowRef = (u32, u32);

pub struct WindowDataset {
    pub layout: MotionLayout,
    pub window_frames: usize,
    pub sequences: Vec<SequenceFeatures>,
    /// Distinct prompts; `SequenceFeatures::text` indexes here.
    pub texts: Vec<String>,
    pub locomotion_windows: Vec<WindowRef>,
    pub interaction_windows: Vec<WindowRef>,
    /// Per sequence with interaction windows, its range in `interaction_windows` (they are
    /// stored sequence by sequence).
    pub interaction_runs: Vec<std::ops::Range<usize>>,
}

/// Reads and featurises every sequence of `split`. `window_hop` is the distance in model frames
/// between the starts of consecutive windows of a sequence; `include_augmented: false` skips
/// the contact-based augmented sequences (the augmentation ablation).
pub fn load_split(
    dir: &Path,
    split: &str,
    config: &DenoiserConfig,
    window_hop: usize,
    include_augmented: bool,
) -> Result<WindowDataset> {
    let mpath = dir.join("manifest.json");
    let manifest: Manifest = serde_json::from_slice(&crate::error::read_file(&mpath)?)
        .map_err(|e| Error::invalid(format!("{}: {e}", mpath.display())))?;
    if manifest.format != SHARD_FORMAT {
        return Err(Error::invalid(format!(
            "{}: format {:?}, expected {SHARD_FORMAT:?}",
            mpath.display(),
            manifest.format
        )));
    }
    if manifest.config.bps.num_points != config.bps_points
        || manifest.config.bps.seed != config.bps_seed
    {
        return Err(Error::invalid(format!(
            "{}: corpus basis is K = {} (seed {}), the model expects K = {} (seed {})",
            mpath.display(),
            manifest.config.bps.num_points,
            manifest.config.bps.seed,
            config.bps_points,
            config.bps_seed
        )));
    }
    let featurizer =
        MotionFeaturizer::new(config.bps_points, config.bps_seed, &config.bps_motion_indices);
    let layout = featurizer.layout.clone();
    let stride = config.frame_stride();
    let mut ds = WindowDataset {
        layout: layout.clone(),
        window_frames: config.window_frames,
        sequences: Vec::new(),
        texts: Vec::new(),
        locomotion_windows: Vec::new(),
        interaction_windows: Vec::new(),
        interaction_runs: Vec::new(),
    };
    let mut text_index = std::collections::HashMap::new();
    for shard in manifest.shards.iter().filter(|s| s.split == split) {
        let path = dir.join(&shard.file);
        let bytes = crate::error::read_file(&path)?;
        let parsed = Shard::parse(&bytes, &path.display().to_string())?;
        for entry in manifest.sequences.iter().filter(|e| {
            e.shard == shard.file
                && (include_augmented || e.provenance.generator != AUGMENT_GENERATOR)
        }) {
            let frames = parsed.frames(entry.index)?;
            let labels = frames.labels.clone();
            let seq = sequence_from(entry, frames)?;
            let picked: Vec<usize> = (0..seq.num_frames()).step_by(stride).collect();
            let rows = featurizer.features(&seq, &labels, &picked);
            let object = seq.catalog_object()?;
            let geometry = match &object {
                Some(o) => object_geometry(o, seq.object_states[0])?,
                None => [0.0; OBJECT_GEOMETRY_DIM],
            };
            let initial_state = seq.object_states.first().copied().unwrap_or(0.0);
            let state_fractions = match &object {
                Some(o) => {
                    let (lo, hi) = o.primary().joint.limits;
                    picked
                        .iter()
                        .map(|&i| (seq.object_states[i] - lo) / (hi - lo).max(1e-6))
                        .collect()
                }
                None => Vec::new(),
            };
            let object_distances = object_shape_condition(
                config,
                object.as_ref(),
                initial_state,
                Some(&labels.object_distances),
            )?;
            let next = text_index.len();
            let text = *text_index.entry(seq.text.clone()).or_insert(next);
            if text == ds.texts.len() {
                ds.texts.push(seq.text.clone());
            }
            ds.sequences.push(SequenceFeatures {
                id: seq.id.clone(),
                rows,
                frames: picked.len(),
                text,
                action: entry.action,
                hands: entry.hands,
                path: PathClass::of_clip(
                    entry.action,
                    object.is_some(),
                    seq.segments.first().map(|g| g.label.as_str()),
                ),
                object_distances,
                geometry,
                has_object: object.is_some(),
                state_fractions,
            });
        }
    }
    if ds.sequences.is_empty() {
        return Err(Error::invalid(format!("{}: no sequences in split {split:?}", dir.display())));
    }
    for (si, s) in ds.sequences.iter().enumerate() {
        let run_start = ds.interaction_windows.len();
        let last_start = s.frames.saturating_sub(config.window_frames);
        let mut start = 0;
        loop {
            let end = (start + config.window_frames).min(s.frames);
            let interaction = (start..end).any(|f| !s.locomotion(&layout, f));
            let w = (si as u32, start as u32);
            if interaction {
                ds.interaction_windows.push(w);
            } else {
                ds.locomotion_windows.push(w);
            }
            if start >= last_start {
                break;
            }
            start = (start + window_hop.max(1)).min(last_start);
        }
        if ds.interaction_windows.len() > run_start {
            ds.interaction_runs.push(run_start..ds.interaction_windows.len());
        }
    }
    Ok(ds)
}

/// Host-side contents of a batch; [`HostBatch::to_device`] uploads it.
pub struct HostBatch {
    pub b: usize,
    pub t: usize,
    pub target: Vec<f32>,
    pub noise: Vec<f32>,
    pub steps: Vec<usize>,
    pub known: Vec<f32>,
    pub known_mask: Vec<f32>,
    /// 1.0 on locomotion frames: the data's own; the loss masks come from it.
    pub locomotion_mask: Vec<f32>,
    /// The locomotion mask the network is shown: the data's own, or for a window drawn by
    /// [`MaskGuess`] the sampler's first guess.
    pub locomotion_mask_in: Vec<f32>,
    pub valid: Vec<f32>,
    pub text: Vec<f32>,
    pub text_keep: Vec<f32>,
    pub object_distances: Vec<f32>,
    pub object_geometry: Vec<f32>,
    pub has_object: Vec<f32>,
    /// `model::clip_history` per window (`CLIP_HISTORY_DIM` values each).
    pub history: Vec<f32>,
    /// Frames each loss group averages over. [`WindowDataset::batch`] counts this batch's own;
    /// a sub-batch of a split step carries the whole batch's, so that the sub-batch losses (and
    /// gradients) add up to the whole batch's.
    pub counts: FrameCounts,
}

/// A batch on a device: the denoiser input (already noised), the clean target and loss masks.
pub struct Batch {
    pub input: DenoiserInput,
    pub target: Tensor<3>,
    pub masks: LossMasks,
}

impl HostBatch {
    pub fn to_device(
        &self,
        schedule: &NoiseSchedule,
        text_dim: usize,
        k: usize,
        device: &Device,
    ) -> Batch {
        let (b, t) = (self.b, self.t);
        let w = self.target.len() / (b * t);
        let t3 = |v: &Vec<f32>, c: usize| {
            Tensor::<3>::from_data(TensorData::new(v.clone(), [b, t, c]), device)
        };
        let t2 = |v: &Vec<f32>, c: usize| {
            Tensor::<2>::from_data(TensorData::new(v.clone(), [b, c]), device)
        };
        let target = t3(&self.target, w);
        let noisy = schedule.add_noise(target.clone(), t3(&self.noise, w), &self.steps);
        let locomotion_mask = t3(&self.locomotion_mask, 1);
        let has_object = t2(&self.has_object, 1);
        let masks = LossMasks {
            valid: t3(&self.valid, 1),
            interaction: (locomotion_mask.clone().neg() + 1.0)
                * has_object.clone().reshape([b, 1, 1]).expand([b, t, 1]),
            has_object: has_object.clone().reshape([b, 1, 1]),
            counts: Some(self.counts),
        };
        let input = DenoiserInput {
            noisy,
            steps: self.steps.clone(),
            known: t3(&self.known, w),
            known_mask: t3(&self.known_mask, 1),
            locomotion_mask: t3(&self.locomotion_mask_in, 1),
            text: t2(&self.text, text_dim),
            text_keep: t2(&self.text_keep, 1),
            object_distances: t2(&self.object_distances, k),
            object_geometry: t2(&self.object_geometry, OBJECT_GEOMETRY_DIM),
            has_object,
            history: t2(&self.history, CLIP_HISTORY_DIM),
            dropout: None,
        };
        Batch { input, target, masks }
    }
}

/// Options of batch assembly that are not part of the network.
pub struct BatchOptions<'a> {
    pub config: &'a DenoiserConfig,
    pub stats: &'a MotionStats,
    pub train_steps: usize,
    /// One embedding (`text_dim` values) per entry of `WindowDataset::texts`.
    pub text_embeddings: &'a [Vec<f32>],
    /// Apply classifier-free-guidance text dropout (training) or not (validation).
    pub text_dropout: bool,
    /// Show some high-noise windows the sampler's first guess of the locomotion mask (training
    /// only; validation keeps the data's own so its loss compares across runs).
    pub mask_guess: MaskGuess,
    /// Give some windows exactly the prefix the sampler chains with (training only).
    pub chain_prefix: ChainPrefix,
}

/// A chained window in `generate` is given the previous window's last `chain_overlap` frames
/// (8), but training drew the prefix length uniformly (half the windows 1 frame, the rest
/// 1..=`max_prefix_frames`): 8 known frames came up in one window in twenty. Stage 23's
/// open-then-close clips advanced the part across chained windows three times slower than
/// the corpus moves it (docs/training.md, the compound trace): the continuation of a motion
/// from a chained prefix is what the network saw least. With probability `share` a window
/// is given exactly `frames` known frames.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChainPrefix {
    pub share: f64,
    pub frames: usize,
}

impl ChainPrefix {
    pub fn is_off(&self) -> bool {
        self.share == 0.0
    }

    pub fn validate(&self, max_prefix_frames: usize) -> Result<()> {
        if !(0.0..=1.0).contains(&self.share) {
            return Err(Error::invalid(format!(
                "chain_prefix.share {} must be in [0, 1]",
                self.share
            )));
        }
        if !self.is_off() && !(1..=max_prefix_frames).contains(&self.frames) {
            return Err(Error::invalid(format!(
                "chain_prefix.frames {} must be in 1..={max_prefix_frames} (model.max_prefix_frames)",
                self.frames
            )));
        }
        Ok(())
    }

    /// The prefix length of one window; draws from `rng` beyond the uniform draw only when on,
    /// so runs without it assemble the same batches as before.
    fn draw(&self, max_prefix_frames: usize, rng: &mut SplitMix64) -> usize {
        if !self.is_off() && rng.next_f64() < self.share {
            return self.frames;
        }
        // Half the windows know only their first frame (the initial pose), the others up to
        // `max_prefix_frames` (chaining).
        if rng.next_f64() < 0.5 {
            1
        } else {
            1 + rng.below(max_prefix_frames as u64) as usize
        }
    }
}

/// The locomotion mask is an input of every DDIM step, and at the first step the sampler has no
/// x̂0 to take it from: it guesses (`diffusion::MaskInit::Start`: every frame takes the last
/// known frame's mask). Trained only on the data's own masks, the network learned to trust the
/// mask most at high noise, where it says most: a task clip's start shows exactly where the
/// person arrives, and "far in every frame" means a walk that never gets there — so told the
/// guess, stages 15–20 walked past every object they were asked to open (docs/training.md, "The
/// locomotion mask's first guess"). Drawn with probability `rate` for windows at diffusion steps
/// ≥ `from_step` × train_steps, the network sees that guess in training and has to read the
/// text and the object for where the interaction starts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaskGuess {
    pub rate: f64,
    /// The lowest diffusion step, as a fraction of train_steps, at which a window may be shown
    /// the guess.
    pub from_step: f64,
}

impl MaskGuess {
    pub fn is_off(&self) -> bool {
        self.rate == 0.0
    }

    pub fn validate(&self) -> Result<()> {
        if !(0.0..=1.0).contains(&self.rate) || !(0.0..=1.0).contains(&self.from_step) {
            return Err(Error::invalid(format!(
                "mask_guess: rate {} and from_step {} must be in [0, 1]",
                self.rate, self.from_step
            )));
        }
        Ok(())
    }

    /// Whether a window at diffusion `step` of `train_steps` is shown the guess; draws from `rng`
    /// only when the guess is on, so runs without it assemble the same batches as before.
    fn shows_guess(&self, step: usize, train_steps: usize, rng: &mut SplitMix64) -> bool {
        !self.is_off()
            && step as f64 >= self.from_step * train_steps as f64
            && rng.next_f64() < self.rate
    }
}

/// The generator of one window's random draws in a batch: a function of the batch seed and the
/// window's index in the whole batch only, so a batch assembled in parts (one per training
/// thread) is bit-identical to one assembled whole.
fn window_rng(batch_seed: u64, window: usize) -> SplitMix64 {
    let mut r = SplitMix64::new(batch_seed ^ (window as u64).wrapping_mul(0xD6E8_FEB8_6659_FD93));
    r.next_u64();
    r
}

impl WindowDataset {
    /// Frames each loss group averages over in a batch of these windows.
    pub fn frame_counts(&self, windows: &[WindowRef]) -> FrameCounts {
        let mut c = FrameCounts::default();
        for &(si, start) in windows {
            let s = &self.sequences[si as usize];
            let end = (start as usize + self.window_frames).min(s.frames);
            c.pairs += end.saturating_sub(start as usize + 1) as f32;
            for f in start as usize..end {
                c.valid += 1.0;
                if s.has_object {
                    c.object += 1.0;
                    if !s.locomotion(&self.layout, f) {
                        c.interaction += 1.0;
                    }
                }
            }
        }
        c
    }

    /// Assembles the given windows, which sit at `first_window..` in their whole batch.
    /// Everything random (diffusion step, noise, prefix length, text dropout) comes from the
    /// window's own generator ([`window_rng`]), so a batch is a pure function of its seed and
    /// assembling it in parts gives the same rows.
    pub fn batch(
        &self,
        windows: &[WindowRef],
        first_window: usize,
        batch_seed: u64,
        opts: &BatchOptions,
    ) -> HostBatch {
        let (b, t, w) = (windows.len(), self.window_frames, self.layout.width());
        let k = opts.config.object_shape_dim();
        let mut hb = HostBatch {
            b,
            t,
            target: Vec::with_capacity(b * t * w),
            noise: Vec::with_capacity(b * t * w),
            steps: Vec::with_capacity(b),
            known: vec![0.0; b * t * w],
            known_mask: vec![0.0; b * t],
            locomotion_mask: Vec::with_capacity(b * t),
            locomotion_mask_in: Vec::with_capacity(b * t),
            valid: Vec::with_capacity(b * t),
            text: Vec::with_capacity(b * opts.config.text_dim),
            text_keep: Vec::with_capacity(b),
            object_distances: Vec::with_capacity(b * k),
            object_geometry: Vec::with_capacity(b * OBJECT_GEOMETRY_DIM),
            has_object: Vec::with_capacity(b),
            history: Vec::with_capacity(b * CLIP_HISTORY_DIM),
            counts: self.frame_counts(windows),
        };
        for (bi, &(si, start)) in windows.iter().enumerate() {
            let mut rng = window_rng(batch_seed, first_window + bi);
            let s = &self.sequences[si as usize];
            let start = start as usize;
            for f in 0..t {
                // Windows past the end of a short sequence hold its last frame (standing still)
                // and are masked out of the loss.
                let src = (start + f).min(s.frames - 1);
                let mut row = s.rows[src * w..(src + 1) * w].to_vec();
                hb.locomotion_mask.push(if s.locomotion(&self.layout, src) { 1.0 } else { 0.0 });
                hb.valid.push(if start + f < s.frames { 1.0 } else { 0.0 });
                opts.stats.normalize(&mut row);
                hb.target.extend_from_slice(&row);
            }
            hb.steps.push(rng.below(opts.train_steps as u64) as usize);
            let prefix = opts.chain_prefix.draw(opts.config.max_prefix_frames, &mut rng);
            for f in 0..prefix.min(t) {
                let o = (bi * t + f) * w;
                let (dst, src) = (&mut hb.known[o..o + w], &hb.target[o..o + w]);
                dst.copy_from_slice(src);
                hb.known_mask[bi * t + f] = 1.0;
            }
            let keep = !(opts.text_dropout && rng.next_f64() < opts.config.text_dropout);
            let own = &hb.locomotion_mask[bi * t..(bi + 1) * t];
            if opts.mask_guess.shows_guess(hb.steps[bi], opts.train_steps, &mut rng) {
                // What `generate::WindowSampler` starts from: the last known frame's mask.
                let guess = own[prefix.min(t) - 1];
                hb.locomotion_mask_in.extend(std::iter::repeat_n(guess, t));
            } else {
                hb.locomotion_mask_in.extend_from_slice(own);
            }
            hb.text.extend_from_slice(&opts.text_embeddings[s.text]);
            hb.text_keep.push(if keep { 1.0 } else { 0.0 });
            hb.object_distances.extend_from_slice(&s.object_distances);
            hb.object_geometry.extend_from_slice(&s.geometry);
            hb.has_object.push(if s.has_object { 1.0 } else { 0.0 });
            let history = ClipHistory::of_window(&s.state_fractions, start, opts.config.fps);
            hb.history.extend_from_slice(&history.to_array());
            rng.fill_normal(&mut hb.noise, t * w);
        }
        hb
    }
}

/// Probability that a batch is an interaction batch at `step` of `total`: linear from
/// `start` (balanced = 0.5) to `end` (interaction-heavy).
pub fn interaction_probability(step: usize, total: usize, start: f64, end: f64) -> f64 {
    let a = if total <= 1 { 1.0 } else { (step as f64 / (total - 1) as f64).clamp(0.0, 1.0) };
    start + (end - start) * a
}

/// The provenance generator of contact-based augmented sequences (`data::augment`).
pub const AUGMENT_GENERATOR: &str = "augment";

/// Draws a batch from all windows alike, locomotion and interaction mixed (the mixed-domain
/// batching ablation); returns whether it holds any interaction window.
pub fn draw_mixed_windows(
    ds: &WindowDataset,
    batch_size: usize,
    rng: &mut SplitMix64,
) -> (bool, Vec<WindowRef>) {
    let (nl, ni) = (ds.locomotion_windows.len(), ds.interaction_windows.len());
    let windows: Vec<WindowRef> = (0..batch_size)
        .map(|_| {
            let k = rng.below((nl + ni) as u64) as usize;
            if k < nl {
                ds.locomotion_windows[k]
            } else {
                ds.interaction_windows[k - nl]
            }
        })
        .collect();
    let any_interaction = windows.iter().any(|w| ds.interaction_windows.contains(w));
    (any_interaction, windows)
}

/// Draws a homogeneous batch's windows: all locomotion or all interaction.
pub fn draw_windows(
    ds: &WindowDataset,
    batch_size: usize,
    p_interaction: f64,
    rng: &mut SplitMix64,
) -> (bool, Vec<WindowRef>) {
    let interaction = if ds.locomotion_windows.is_empty() {
        true
    } else if ds.interaction_windows.is_empty() {
        false
    } else {
        rng.next_f64() < p_interaction
    };
    let pool = if interaction { &ds.interaction_windows } else { &ds.locomotion_windows };
    (interaction, (0..batch_size).map(|_| pool[rng.below(pool.len() as u64) as usize]).collect())
}

/// How training draws its interaction windows (the defaults: uniformly over all windows).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WindowSampling {
    /// Draw a sequence uniformly, then one of its interaction windows: every sequence weighs the
    /// same however long it is. Uniform over windows, the long take-out / put-in clips hold
    /// half the interaction windows and the short close clips a tenth.
    pub per_sequence: bool,
    /// Share of interaction-batch windows that start at the first frame of an object sequence.
    /// Generation always starts there — a person standing away from the object, the part at its
    /// start state — which uniform sampling draws for one window in about twenty-five.
    pub start_fraction: f64,
    /// Relative weight of a sequence's draw by its action (missing actions weigh 1). Implies
    /// per-sequence draws. Closing from an open start is what the model learns last: the text's
    /// "close" is weak next to "open", which most clips show.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub action_weights: BTreeMap<Action, f64>,
    /// Which clips the locomotion batches draw from (`all`: every window far from the object).
    #[serde(skip_serializing_if = "LocomotionPool::is_all")]
    pub locomotion_pool: LocomotionPool,
    /// Share of interaction-batch windows that start while the part is moving (its state
    /// changes by more than [`MOVING_FRACTION_PER_FRAME`] of its range per model frame at the
    /// window's first frame): the windows a chained sampler has to carry a motion on through.
    /// Falls back to any window of the drawn sequence when none of a few tries moves.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub moving_fraction: f64,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// A part counts as moving at a frame when its state changes by more than this fraction of
/// its range per model frame (an opening over the whole range in 2.5 s at 15 fps is 0.027).
pub const MOVING_FRACTION_PER_FRAME: f32 = 0.005;

/// Whether the part of `s` moves at model frame `f`.
fn part_moving_at(s: &SequenceFeatures, f: usize) -> bool {
    let n = s.state_fractions.len();
    if n < 2 {
        return false;
    }
    let (a, b) = (f.saturating_sub(1).min(n - 1), (f + 1).min(n - 1));
    b > a
        && (s.state_fractions[b] - s.state_fractions[a]).abs() / (b - a) as f32
            > MOVING_FRACTION_PER_FRAME
}

/// The clips a locomotion batch draws its windows from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LocomotionPool {
    /// Every window with no frame near the object, of any clip (the default).
    #[default]
    All,
    /// Only clips without an object. The far windows of clips with one (the standing after a
    /// task, scene locomotion away from the object) then reach training only inside their
    /// clip's interaction windows: in corpus12+ they made "standing 1.2-2.5 m from a closed
    /// part" mean "stay" in 46-54 % of the draws, and every opening stopped walking up
    /// (docs/training.md, stage 14; `scripts/window_mass.py` counts it).
    ObjectFree,
    /// Only clips with no task: object-free walks and the scene walks past, up to, around and
    /// away from an object. `object_free` also dropped the scene walks that never come near the
    /// object (most of "walk past", half of the rest), so no walking sentence with an object in
    /// view reached training; the task clips' idle tails stay out as with `object_free`.
    TaskFree,
}

impl LocomotionPool {
    pub fn is_all(&self) -> bool {
        *self == Self::All
    }
}

impl WindowSampling {
    pub fn validate(&self) -> Result<()> {
        if !(0.0..=1.0).contains(&self.start_fraction) {
            return Err(Error::invalid(format!(
                "window_sampling.start_fraction {} must be in [0, 1]",
                self.start_fraction
            )));
        }
        if !(0.0..=1.0).contains(&self.moving_fraction)
            || self.start_fraction + self.moving_fraction > 1.0
        {
            return Err(Error::invalid(format!(
                "window_sampling.moving_fraction {} must be in [0, 1] and, with start_fraction {}, at most 1",
                self.moving_fraction, self.start_fraction
            )));
        }
        for (action, &w) in &self.action_weights {
            if !(w.is_finite() && w >= 0.0) {
                return Err(Error::invalid(format!(
                    "window_sampling.action_weights.{}: {w} must be a finite weight >= 0",
                    action.name()
                )));
            }
        }
        if !self.action_weights.is_empty() && self.action_weights.values().all(|&w| w == 0.0) {
            return Err(Error::invalid("window_sampling.action_weights: every weight is 0"));
        }
        Ok(())
    }

    pub fn is_uniform(&self) -> bool {
        !self.per_sequence
            && self.start_fraction == 0.0
            && self.moving_fraction == 0.0
            && self.action_weights.is_empty()
            && self.locomotion_pool.is_all()
    }

    /// Cumulative draw weights of `ds.interaction_runs`; `None` when every run weighs alike.
    fn run_weights(&self, ds: &WindowDataset) -> Option<Vec<f64>> {
        if self.action_weights.is_empty() {
            return None;
        }
        let mut total = 0.0;
        let cumulative = ds
            .interaction_runs
            .iter()
            .map(|run| {
                let seq = &ds.sequences[ds.interaction_windows[run.start].0 as usize];
                total += self.action_weights.get(&seq.action).copied().unwrap_or(1.0);
                total
            })
            .collect();
        (total > 0.0).then_some(cumulative)
    }
}

/// [`draw_windows`] with `sampling` applied to interaction batches. The uniform default draws
/// exactly what [`draw_windows`] does, so runs made before the option resume unchanged.
pub fn draw_training_windows(
    ds: &WindowDataset,
    batch_size: usize,
    p_interaction: f64,
    sampling: &WindowSampling,
    rng: &mut SplitMix64,
) -> (bool, Vec<WindowRef>) {
    if sampling.is_uniform() || ds.interaction_runs.is_empty() {
        return draw_windows(ds, batch_size, p_interaction, rng);
    }
    let free = |w: &WindowRef| {
        let s = &ds.sequences[w.0 as usize];
        match sampling.locomotion_pool {
            LocomotionPool::All => true,
            LocomotionPool::ObjectFree => !s.has_object,
            LocomotionPool::TaskFree => s.action == Action::Locomotion,
        }
    };
    let has_pool = match sampling.locomotion_pool {
        LocomotionPool::All => !ds.locomotion_windows.is_empty(),
        LocomotionPool::ObjectFree | LocomotionPool::TaskFree => {
            ds.locomotion_windows.iter().any(free)
        }
    };
    let interaction = !has_pool || rng.next_f64() < p_interaction;
    if !interaction {
        let draw = |rng: &mut SplitMix64| {
            ds.locomotion_windows[rng.below(ds.locomotion_windows.len() as u64) as usize]
        };
        return (
            false,
            (0..batch_size)
                .map(|_| match sampling.locomotion_pool {
                    LocomotionPool::All => draw(rng),
                    // Rejection: object-free clips hold a large share of the pool (about half
                    // in corpus14), and `has_pool` says there is one.
                    LocomotionPool::ObjectFree | LocomotionPool::TaskFree => loop {
                        let w = draw(rng);
                        if free(&w) {
                            break w;
                        }
                    },
                })
                .collect(),
        );
    }
    let weights = sampling.run_weights(ds);
    let windows = (0..batch_size)
        .map(|_| {
            let r = match &weights {
                Some(cumulative) => {
                    let u = rng.next_f64() * cumulative[cumulative.len() - 1];
                    cumulative.partition_point(|&c| c <= u).min(cumulative.len() - 1)
                }
                None => rng.below(ds.interaction_runs.len() as u64) as usize,
            };
            let run = &ds.interaction_runs[r];
            let first = ds.interaction_windows[run.start];
            let u = rng.next_f64();
            if u < sampling.start_fraction {
                // The sequence's own first frame, even when its first window is all walking.
                (first.0, 0)
            } else if u < sampling.start_fraction + sampling.moving_fraction {
                let pick = |rng: &mut SplitMix64| {
                    ds.interaction_windows[run.start + rng.below(run.len() as u64) as usize]
                };
                let s = &ds.sequences[first.0 as usize];
                let mut w = pick(rng);
                for _ in 0..16 {
                    if part_moving_at(s, w.1 as usize) {
                        break;
                    }
                    w = pick(rng);
                }
                w
            } else if sampling.per_sequence || weights.is_some() {
                ds.interaction_windows[run.start + rng.below(run.len() as u64) as usize]
            } else {
                ds.interaction_windows[rng.below(ds.interaction_windows.len() as u64) as usize]
            }
        })
        .collect();
    (true, windows)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Per-sequence draws weigh sequences alike; start draws begin at frame 0; the uniform
    /// default is exactly `draw_windows`.
    #[test]
    fn window_sampling_weighs_sequences_and_starts() {
        let mut ds = WindowDataset {
            layout: MotionLayout::new(2),
            window_frames: 4,
            sequences: Vec::new(),
            texts: Vec::new(),
            locomotion_windows: vec![(9, 0)],
            interaction_windows: Vec::new(),
            interaction_runs: Vec::new(),
        };
        // Sequence 0 has 1 interaction window, sequence 1 has 99.
        ds.interaction_windows.push((0, 8));
        ds.interaction_runs.push(0..1);
        for k in 0..99 {
            ds.interaction_windows.push((1, 4 * k));
        }
        ds.interaction_runs.push(1..100);
        let count = |sampling: &WindowSampling| {
            let mut rng = SplitMix64::new(5);
            let (mut seq0, mut starts, mut n) = (0, 0, 0);
            for _ in 0..200 {
                let (inter, ws) = draw_training_windows(&ds, 16, 1.0, sampling, &mut rng);
                assert!(inter);
                for w in ws {
                    seq0 += (w.0 == 0) as usize;
                    starts += (w.1 == 0) as usize;
                    n += 1;
                }
            }
            (seq0 as f64 / n as f64, starts as f64 / n as f64)
        };
        let (seq0, _) = count(&WindowSampling::default());
        assert!(seq0 < 0.03, "uniform over windows: {seq0}");
        let (seq0, _) = count(&WindowSampling { per_sequence: true, ..Default::default() });
        assert!((seq0 - 0.5).abs() < 0.05, "per sequence: {seq0}");
        let (_, starts) = count(&WindowSampling {
            per_sequence: true,
            start_fraction: 0.3,
            ..Default::default()
        });
        // 0.3 drawn as starts, plus sequence 1's own first window now and then.
        assert!((0.27..0.36).contains(&starts), "start share {starts}");
        let (mut a, mut b) = (SplitMix64::new(1), SplitMix64::new(1));
        assert_eq!(
            draw_training_windows(&ds, 8, 0.5, &WindowSampling::default(), &mut a),
            draw_windows(&ds, 8, 0.5, &mut b)
        );
        assert!(WindowSampling { start_fraction: 1.5, ..Default::default() }.validate().is_err());
    }

    /// `moving_fraction` of the draws start while the part moves; the part of this clip moves
    /// on frames 40–60 of 400 only, which uniform draws start in one window in twenty.
    #[test]
    fn moving_fraction_draws_windows_where_the_part_moves() {
        let states: Vec<f32> =
            (0..400).map(|f| ((f as f32 - 40.0) / 20.0).clamp(0.0, 1.0)).collect();
        let ds = WindowDataset {
            layout: MotionLayout::new(2),
            window_frames: 4,
            sequences: vec![SequenceFeatures {
                id: String::new(),
                rows: Vec::new(),
                frames: 400,
                text: 0,
                action: Action::Open,
                hands: HandUse::Right,
                path: None,
                object_distances: Vec::new(),
                geometry: [0.0; OBJECT_GEOMETRY_DIM],
                has_object: true,
                state_fractions: states,
            }],
            texts: Vec::new(),
            locomotion_windows: Vec::new(),
            interaction_windows: (0..99).map(|k| (0, 4 * k)).collect(),
            interaction_runs: std::iter::once(0..99).collect(),
        };
        let share = |moving_fraction| {
            let sampling =
                WindowSampling { per_sequence: true, moving_fraction, ..Default::default() };
            sampling.validate().unwrap();
            let mut rng = SplitMix64::new(9);
            let (mut moving, mut n) = (0, 0);
            for _ in 0..200 {
                for w in draw_training_windows(&ds, 16, 1.0, &sampling, &mut rng).1 {
                    moving += part_moving_at(&ds.sequences[0], w.1 as usize) as usize;
                    n += 1;
                }
            }
            moving as f64 / n as f64
        };
        let (off, on) = (share(0.0), share(0.5));
        assert!(off < 0.08, "uniform: {off}");
        // Half drawn moving (17 tries find one of the 6 moving starts in 99 at 1 − 0.94^17 ≈ 0.65), plus the uniform rest.
        assert!((0.28..0.42).contains(&on), "moving share {on}");
        let bad =
            WindowSampling { start_fraction: 0.6, moving_fraction: 0.5, ..Default::default() };
        assert!(bad.validate().unwrap_err().to_string().contains("moving_fraction"));
    }

    /// Action weights scale a sequence's share of the draws; bad weights are refused.
    #[test]
    fn action_weights_scale_draws() {
        let seq = |action| SequenceFeatures {
            id: String::new(),
            rows: Vec::new(),
            frames: 40,
            text: 0,
            action,
            hands: HandUse::Right,
            path: None,
            object_distances: Vec::new(),
            geometry: [0.0; OBJECT_GEOMETRY_DIM],
            has_object: true,
            state_fractions: Vec::new(),
        };
        let ds = WindowDataset {
            layout: MotionLayout::new(2),
            window_frames: 4,
            sequences: vec![seq(Action::Open), seq(Action::Close), seq(Action::Open)],
            texts: Vec::new(),
            locomotion_windows: Vec::new(),
            interaction_windows: vec![(0, 4), (1, 4), (1, 8), (2, 4)],
            interaction_runs: vec![0..1, 1..3, 3..4],
        };
        let sampling = WindowSampling {
            action_weights: [(Action::Close, 4.0)].into_iter().collect(),
            ..Default::default()
        };
        sampling.validate().unwrap();
        let mut rng = SplitMix64::new(3);
        let (mut close, mut n) = (0, 0);
        for _ in 0..400 {
            let (_, ws) = draw_training_windows(&ds, 16, 1.0, &sampling, &mut rng);
            for w in ws {
                assert!(ds.interaction_windows.contains(&w));
                close += (w.0 == 1) as usize;
                n += 1;
            }
        }
        // Weights 1 : 4 : 1.
        let share = close as f64 / n as f64;
        assert!((share - 4.0 / 6.0).abs() < 0.03, "close share {share}");
        let bad = |w: f64| WindowSampling {
            action_weights: [(Action::Close, w)].into_iter().collect(),
            ..Default::default()
        };
        assert!(bad(-1.0).validate().is_err());
        assert!(bad(f64::NAN).validate().is_err());
        assert!(bad(0.0).validate().is_err());
        let json = r#"{"action_weights": {"close": 2.5}}"#;
        let parsed: WindowSampling = serde_json::from_str(json).unwrap();
        assert_eq!(parsed.action_weights[&Action::Close], 2.5);
        assert!(
            serde_json::from_str::<WindowSampling>(r#"{"action_weights": {"shut": 1}}"#).is_err()
        );
    }

    /// An object-free locomotion pool draws only the windows of clips without an object; a
    /// task-free one also the scene walks (an object in view, no task), never a task clip's far
    /// windows; a corpus with none of those draws interaction batches only.
    #[test]
    fn object_free_locomotion_pool_skips_object_clips() {
        let seq = |has_object, action| SequenceFeatures {
            id: String::new(),
            rows: Vec::new(),
            frames: 40,
            text: 0,
            action,
            hands: HandUse::Right,
            path: None,
            object_distances: Vec::new(),
            geometry: [0.0; OBJECT_GEOMETRY_DIM],
            has_object,
            state_fractions: Vec::new(),
        };
        let mut ds = WindowDataset {
            layout: MotionLayout::new(2),
            window_frames: 4,
            sequences: vec![
                seq(true, Action::Open),
                seq(false, Action::Locomotion),
                seq(true, Action::Locomotion),
            ],
            texts: Vec::new(),
            // The task clip's far windows (its approach, its idle tail), the free walk's and the
            // scene walk's (it never comes near the object).
            locomotion_windows: vec![(0, 0), (0, 20), (0, 24), (1, 0), (1, 4), (2, 0), (2, 4)],
            interaction_windows: vec![(0, 8), (0, 12)],
            interaction_runs: std::iter::once(0..2).collect(),
        };
        let sampling = |pool| WindowSampling {
            per_sequence: true,
            locomotion_pool: pool,
            ..Default::default()
        };
        let pools = [LocomotionPool::All, LocomotionPool::ObjectFree, LocomotionPool::TaskFree];
        let (mut rng, mut drawn) = (SplitMix64::new(9), [[0usize; 3]; 3]);
        for (k, pool) in pools.into_iter().enumerate() {
            for _ in 0..200 {
                let (inter, ws) = draw_training_windows(&ds, 8, 0.0, &sampling(pool), &mut rng);
                assert!(!inter);
                for w in ws {
                    drawn[k][w.0 as usize] += 1;
                }
            }
        }
        // All: 3 of 7 windows are the task clip's.
        assert!(drawn[0][0] > 500 && drawn[0][2] > 300, "the whole pool: {:?}", drawn[0]);
        assert_eq!((drawn[1][0], drawn[1][2]), (0, 0), "object-free: {:?}", drawn[1]);
        assert_eq!(drawn[2][0], 0, "task-free: {:?}", drawn[2]);
        assert!(drawn[2][1] > 600 && drawn[2][2] > 600, "task-free: {:?}", drawn[2]);
        ds.locomotion_windows.retain(|w| w.0 == 0);
        for pool in [LocomotionPool::ObjectFree, LocomotionPool::TaskFree] {
            let (inter, ws) = draw_training_windows(&ds, 8, 0.0, &sampling(pool), &mut rng);
            assert!(inter && ws.iter().all(|w| w.0 == 0));
        }
        for (json, pool) in [("object_free", LocomotionPool::ObjectFree), ("task_free", pools[2])] {
            let parsed: WindowSampling =
                serde_json::from_str(&format!(r#"{{"locomotion_pool": "{json}"}}"#)).unwrap();
            assert_eq!(parsed.locomotion_pool, pool);
        }
        assert!(!serde_json::to_string(&WindowSampling::default()).unwrap().contains("pool"));
    }

    #[test]
    fn annealing_runs_from_balanced_to_interaction_heavy() {
        assert_eq!(interaction_probability(0, 100, 0.5, 0.8), 0.5);
        assert!((interaction_probability(99, 100, 0.5, 0.8) - 0.8).abs() < 1e-12);
        assert!((interaction_probability(49, 99, 0.5, 0.8) - 0.65).abs() < 1e-9);
    }
}
