//! The text–motion evaluator: a motion encoder and a text head that map a motion and
//! its description to nearby points on the unit sphere, in the role of Guo et al. 2022's T2M
//! evaluator. R-precision, FID, diversity and the multimodal distance
//! ([`super::metrics`]) are computed on its embeddings; [`super::evaluator_train`] trains it
//! contrastively on a corpus's train split and reports its own retrieval accuracy on ground truth.
//!
//! **Motion side.** Global joint positions from forward kinematics for the [`EVALUATOR_JOINTS`]
//! (the 22 body joints, wrists included; fingers carry little beyond hand identity, which the
//! wrists already give), canonicalised so the clip's first frame stands at the origin facing +z
//! ([`canonical_frame`]), resampled to [`EvaluatorConfig::fps`] and cropped to
//! [`EvaluatorConfig::max_frames`]. Per frame the [`FRAME_LAYOUT`] channels are normalised with
//! training-split statistics, then: a per-frame linear, `temporal_merges` causal ×2 merges (each
//! token sees only frames at or before it, so padding can never leak into a valid token), a
//! pre-norm transformer encoder with key padding masks, a masked mean over valid tokens, a linear
//! to [`EMBEDDING_DIM`] and L2 normalisation.
//!
//! **Text side.** The frozen MiniLM sentence embedding (384-D; the caller runs the text encoder)
//! → 2-layer MLP → L2 normalisation.
//!
//! Embeddings are unit vectors, so the Euclidean distances the metrics use are monotone in cosine
//! similarity, and the multimodal distance lies in [0, 2] (Guo et al.'s unnormalised embeddings
//! give larger numbers; only comparisons under the same evaluator are meaningful).
use std::ops::Range;

use burn::module::Module;
use burn::nn::transformer::{
    TransformerEncoder, TransformerEncoderConfig, TransformerEncoderInput,
};
use burn::nn::{LayerNorm, LayerNormConfig, Linear, LinearConfig};
use burn::tensor::activation::gelu;
use burn::tensor::{Bool, Device, Tensor, TensorData};
use glam::{Mat3, Quat, Vec3};
use serde::{Deserialize, Serialize};

use super::metrics::{multimodal_distance, r_precision, R_PRECISION_BATCH, R_PRECISION_TOP_K};
use crate::data::trajectory::angle_diff;
use crate::data::MotionSequence;
use crate::error::{Error, Result};
use crate::rng::SplitMix64;
use crate::skeleton::joints::{NUM_BODY_JOINTS, NUM_JOINTS, PELVIS};
use crate::skeleton::{forward_kinematics, Pose, Skeleton};

pub const EVALUATOR_FORMAT: &str = "giraf-evaluator-v1";
pub const CONFIG_FILE: &str = "config.json";
pub const WEIGHTS_FILE: &str = "evaluator.bpk";
pub const REPORT_FILE: &str = "report.json";

/// Width of the shared text–motion embedding space.
pub const EMBEDDING_DIM: usize = 256;
/// Width of the MiniLM sentence embeddings the text side takes.
pub const TEXT_EMBEDDING_DIM: usize = 384;
/// Number of joints the motion encoder sees.
pub const NUM_EVALUATOR_JOINTS: usize = NUM_BODY_JOINTS;
/// GIRAF indices of those joints: pelvis … right wrist (the SMPL-X body joints).
pub const EVALUATOR_JOINTS: [usize; NUM_EVALUATOR_JOINTS] = {
    let mut j = [0usize; NUM_EVALUATOR_JOINTS];
    let mut i = 0;
    while i < NUM_EVALUATOR_JOINTS {
        j[i] = i;
        i += 1;
    }
    j
};
/// GIRAF (= SMPL-X) indices of the hips, for the heading fallback.
const LEFT_HIP: usize = 1;
const RIGHT_HIP: usize = 2;
/// Sequences embedded per forward pass (bounds memory, not results: batch entries are
/// independent).
pub const EMBED_BATCH: usize = 64;
/// Shuffled orders over which [`retrieval`] averages R-precision (Guo et al. repeat 20 times).
pub const RETRIEVAL_REPEATS: usize = 20;
/// Standard deviations below this are raised to it when normalising (metres, m/s or rad/s):
/// the pelvis's own local position is identically zero and must stay zero, not blow up.
pub const MIN_FEATURE_STD: f32 = 0.01;

/// A named run of channels in a feature row.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Channels {
    pub offset: usize,
    pub len: usize,
}

impl Channels {
    pub const fn range(&self) -> Range<usize> {
        self.offset..self.offset + self.len
    }
    pub const fn end(&self) -> usize {
        self.offset + self.len
    }
}

/// The per-frame channels of the motion encoder's input, all in the clip's canonical frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FrameLayout {
    /// Canonical world positions of the [`EVALUATOR_JOINTS`], xyz each (metres): where the
    /// person goes and where the hands reach.
    pub positions: Channels,
    /// The same joints' horizontal offsets from this frame's pelvis, rotated into this frame's
    /// heading, with their heights kept (metres): the pose, independent of where the person
    /// stands or faces.
    pub local_positions: Channels,
    /// Pelvis velocity in this frame's heading frame (m/s, xyz): walking forward vs sideways vs
    /// backwards, and speed.
    pub root_velocity: Channels,
    /// Rate of change of the heading (rad/s): turning, curves.
    pub heading_rate: Channels,
}

impl FrameLayout {
    pub const fn width(&self) -> usize {
        self.heading_rate.end()
    }
}

pub const FRAME_LAYOUT: FrameLayout = {
    let positions = Channels { offset: 0, len: 3 * NUM_EVALUATOR_JOINTS };
    let local_positions = Channels { offset: positions.end(), len: 3 * NUM_EVALUATOR_JOINTS };
    let root_velocity = Channels { offset: local_positions.end(), len: 3 };
    let heading_rate = Channels { offset: root_velocity.end(), len: 1 };
    FrameLayout { positions, local_positions, root_velocity, heading_rate }
};
/// Channels per frame.
pub const FRAME_WIDTH: usize = FRAME_LAYOUT.width();

/// The evaluator's architecture, input and training settings; saved in config.json.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EvaluatorConfig {
    /// Seeds initialisation, batch order and dropout.
    pub seed: u64,
    /// Frame rate the motion is resampled to (Guo et al.'s HumanML3D evaluator also runs at a
    /// reduced rate; 15 fps keeps every gait cycle while halving the work).
    pub fps: f32,
    /// Frames (at `fps`) the encoder sees; longer clips are cropped to their start.
    pub max_frames: usize,
    pub d_model: usize,
    pub n_layers: usize,
    pub n_heads: usize,
    pub d_ff: usize,
    pub dropout: f64,
    /// Causal ×2 temporal merges before the transformer (3: one token per 8 frames ≈ 0.53 s).
    pub temporal_merges: usize,
    /// Hidden width of the text MLP.
    pub text_hidden: usize,
    /// Fixed InfoNCE temperature (CLIP's initial 0.07). Fixed rather than learned: over a few
    /// thousand steps a learned one mostly trades off against the embedding scale, and a fixed
    /// one keeps runs comparable.
    pub temperature: f32,
    pub batch_size: usize,
    pub steps: usize,
    pub warmup_steps: usize,
    pub lr_max: f64,
    pub lr_min: f64,
    /// Validation (loss and R-precision on the val split) every this many steps; the weights
    /// with the best validation R-precision are the ones saved.
    pub val_every: usize,
    pub log_every: usize,
}

impl Default for EvaluatorConfig {
    fn default() -> Self {
        Self {
            seed: 7,
            fps: 15.0,
            max_frames: 256,
            d_model: 128,
            n_layers: 2,
            n_heads: 4,
            d_ff: 256,
            dropout: 0.1,
            temporal_merges: 3,
            text_hidden: 256,
            temperature: 0.07,
            batch_size: 64,
            // Validation R-precision peaks around step 400–500 on the 2000-sequence corpus and
            // slowly declines after (1640 clips overfit); 1200 steps scored lower on test.
            steps: 600,
            warmup_steps: 60,
            lr_max: 1e-3,
            lr_min: 1e-5,
            val_every: 100,
            log_every: 25,
        }
    }
}

impl EvaluatorConfig {
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(Error::invalid(format!("evaluator config: {m}")));
        if !(self.fps.is_finite() && self.fps > 0.0) {
            return bad(format!("fps {} must be > 0", self.fps));
        }
        if self.max_frames == 0
            || self.d_model == 0
            || self.n_layers == 0
            || self.d_ff == 0
            || self.text_hidden == 0
        {
            return bad("max_frames, d_model, n_layers, d_ff and text_hidden must be > 0".into());
        }
        if self.n_heads == 0 || !self.d_model.is_multiple_of(self.n_heads) {
            return bad(format!(
                "d_model {} must be a multiple of n_heads {}",
                self.d_model, self.n_heads
            ));
        }
        if self.temporal_merges > 8 {
            return bad(format!("temporal_merges {} is more than 8", self.temporal_merges));
        }
        if !(0.0..1.0).contains(&self.dropout) {
            return bad(format!("dropout {} must be in [0, 1)", self.dropout));
        }
        if !(self.temperature.is_finite() && self.temperature > 0.0) {
            return bad(format!("temperature {} must be > 0", self.temperature));
        }
        if self.batch_size < 2 {
            return bad(format!(
                "batch_size {} must be ≥ 2 (a contrastive batch needs negatives)",
                self.batch_size
            ));
        }
        if self.steps == 0 || self.val_every == 0 || self.log_every == 0 {
            return bad("steps, val_every and log_every must be > 0".into());
        }
        if !(self.lr_max > 0.0 && self.lr_min > 0.0 && self.lr_min <= self.lr_max) {
            return bad(format!("need 0 < lr_min ({}) ≤ lr_max ({})", self.lr_min, self.lr_max));
        }
        Ok(())
    }

    /// Frames per token after the merges.
    pub fn frames_per_token(&self) -> usize {
        1 << self.temporal_merges
    }

    /// Linear warm-up to `lr_max`, then cosine to `lr_min` at `steps`.
    pub fn learning_rate(&self, step: usize) -> f64 {
        if step < self.warmup_steps {
            return self.lr_max * (step + 1) as f64 / self.warmup_steps as f64;
        }
        let span = (self.steps - self.warmup_steps.min(self.steps)).max(1) as f64;
        let p = ((step - self.warmup_steps) as f64 / span).min(1.0);
        self.lr_min + 0.5 * (self.lr_max - self.lr_min) * (1.0 + (std::f64::consts::PI * p).cos())
    }

    pub fn init(&self, device: &Device) -> EvaluatorModel {
        let d = self.d_model;
        EvaluatorModel {
            motion: MotionEncoder {
                frame_in: LinearConfig::new(FRAME_WIDTH, d).init(device),
                merges: (0..self.temporal_merges)
                    .map(|_| LinearConfig::new(2 * d, d).init(device))
                    .collect(),
                encoder: TransformerEncoderConfig::new(d, self.d_ff, self.n_heads, self.n_layers)
                    .with_dropout(self.dropout)
                    .with_norm_first(true)
                    .init(device),
                norm_out: LayerNormConfig::new(d).init(device),
                head: LinearConfig::new(d, EMBEDDING_DIM).init(device),
                d_model: d,
            },
            text: TextHead {
                hidden: LinearConfig::new(TEXT_EMBEDDING_DIM, self.text_hidden).init(device),
                out: LinearConfig::new(self.text_hidden, EMBEDDING_DIM).init(device),
            },
        }
    }
}

/// Per-channel normalisation of the frame features, from the training split.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeatureStats {
    pub mean: Vec<f32>,
    pub std: Vec<f32>,
}

impl FeatureStats {
    /// Mean and standard deviation (floored at [`MIN_FEATURE_STD`]) over every frame of `seqs`.
    pub fn from_features(seqs: &[SequenceFeatures]) -> Result<Self> {
        let frames: usize = seqs.iter().map(|s| s.frames).sum();
        if frames == 0 {
            return Err(Error::invalid("evaluator statistics: no frames"));
        }
        let mut sum = vec![0.0f64; FRAME_WIDTH];
        let mut sq = vec![0.0f64; FRAME_WIDTH];
        for row in seqs.iter().flat_map(|s| s.rows.chunks_exact(FRAME_WIDTH)) {
            for c in 0..FRAME_WIDTH {
                sum[c] += row[c] as f64;
                sq[c] += (row[c] as f64).powi(2);
            }
        }
        let n = frames as f64;
        let mean: Vec<f32> = sum.iter().map(|s| (s / n) as f32).collect();
        let std = sq
            .iter()
            .zip(&sum)
            .map(|(q, s)| ((q / n - (s / n).powi(2)).max(0.0).sqrt() as f32).max(MIN_FEATURE_STD))
            .collect();
        Ok(Self { mean, std })
    }

    pub fn validate(&self, source: &str) -> Result<()> {
        if self.mean.len() != FRAME_WIDTH || self.std.len() != FRAME_WIDTH {
            return Err(Error::asset(source, format!("feature statistics have {} / {} channels, the evaluator's frames have {FRAME_WIDTH}", self.mean.len(), self.std.len())));
        }
        if self.mean.iter().any(|m| !m.is_finite())
            || self.std.iter().any(|s| !(s.is_finite() && *s > 0.0))
        {
            return Err(Error::asset(
                source,
                "feature statistics are not finite or have a std ≤ 0",
            ));
        }
        Ok(())
    }
}

/// What config.json holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvaluatorFile {
    pub format: String,
    pub config: EvaluatorConfig,
    pub stats: FeatureStats,
    /// The text encoder whose embeddings the text side was trained on.
    pub text_encoder: crate::model::bundle::TextEncoderRef,
}

impl EvaluatorFile {
    pub fn parse(bytes: &[u8], source: &str) -> Result<Self> {
        let f: Self = serde_json::from_slice(bytes)
            .map_err(|e| Error::asset(source, format!("not a giraf evaluator config: {e}")))?;
        if f.format != EVALUATOR_FORMAT {
            return Err(Error::asset(
                source,
                format!("format {:?}, expected {EVALUATOR_FORMAT:?}", f.format),
            ));
        }
        f.config.validate().map_err(|e| Error::asset(source, e.to_string()))?;
        f.stats.validate(source)?;
        if f.text_encoder.dim != TEXT_EMBEDDING_DIM {
            return Err(Error::asset(
                source,
                format!(
                    "text encoder dim {}, the evaluator takes {TEXT_EMBEDDING_DIM}",
                    f.text_encoder.dim
                ),
            ));
        }
        Ok(f)
    }
}

// ---------------------------------------------------------------- features

/// One clip's frame features (not normalised), `frames × FRAME_WIDTH`, `1 ≤ frames ≤ max_frames`.
#[derive(Clone, Debug, PartialEq)]
pub struct SequenceFeatures {
    pub rows: Vec<f32>,
    pub frames: usize,
}

/// Heading (yaw about +y, 0 facing +z like the rest pose) of a pose: where the pelvis's forward
/// axis points, projected on the floor. The root rotation is used rather than the hip line
/// because it is what the data engine and the model's canonical frame
/// (`model::motion_features::canonical_frame`) use; pitch and roll do not change the
/// projection's direction. A pelvis pointing straight up or down (never in our data) falls back
/// to the hip line.
pub fn heading(pose: &Pose, joints: &[Vec3]) -> f32 {
    let f = pose.rotations[PELVIS] * Vec3::Z;
    if f.x * f.x + f.z * f.z > 1e-8 {
        return f.x.atan2(f.z);
    }
    // Left hip minus right hip points to the body's left (+x at rest), and at rest
    // left × up = +x × +y = +z, the facing.
    let f = (joints[LEFT_HIP] - joints[RIGHT_HIP]).cross(Vec3::Y);
    f.x.atan2(f.z)
}

/// The evaluator's own frame of a clip: the floor under the first frame's pelvis, turned to the
/// heading its hips give (not the model's canonical frame, which is the object's: the
/// evaluator must score motion with or without an object alike). Positions in it are
/// `R_y(−yaw₀) · (p − (x₀, 0, z₀))`; heights are kept.
pub fn evaluator_frame(first_pose: &Pose, first_joints: &[Vec3]) -> (Quat, Vec3) {
    let yaw = heading(first_pose, first_joints);
    (
        Quat::from_rotation_y(yaw),
        Vec3::new(first_pose.root_translation.x, 0.0, first_pose.root_translation.z),
    )
}

fn check_sequence(seq: &MotionSequence) -> Result<()> {
    let what = |m: String| Err(Error::invalid(format!("evaluator: sequence {:?}: {m}", seq.id)));
    if seq.poses.is_empty() {
        return what("has no frames".into());
    }
    if !(seq.fps.is_finite() && seq.fps > 0.0) {
        return what(format!("fps {} must be > 0", seq.fps));
    }
    for (i, p) in seq.poses.iter().enumerate() {
        if p.rotations.len() != NUM_JOINTS {
            return what(format!(
                "frame {i} has {} rotations, expected {NUM_JOINTS}",
                p.rotations.len()
            ));
        }
        if !p.root_translation.is_finite() || p.rotations.iter().any(|r| !r.is_finite()) {
            return what(format!("frame {i} is not finite"));
        }
    }
    Ok(())
}

/// The frame features of one clip: FK on the frames needed, canonicalisation, resampling from
/// the clip's fps to `config.fps` (linear in time; from 30 to 15 fps this is exactly every
/// second frame), cropping to the first `config.max_frames` resampled frames.
pub fn sequence_features(
    skeleton: &Skeleton,
    seq: &MotionSequence,
    config: &EvaluatorConfig,
) -> Result<SequenceFeatures> {
    check_sequence(seq)?;
    let n_src = seq.poses.len();
    let ratio = seq.fps as f64 / config.fps as f64;
    let n_out = (((n_src - 1) as f64 / ratio + 1e-6).floor() as usize + 1).min(config.max_frames);
    // FK once per source frame that a resampled frame touches.
    let mut cache: Vec<Option<(Vec<Vec3>, f32)>> = vec![None; n_src];
    let mut fk = |i: usize| -> (Vec<Vec3>, f32) {
        if cache[i].is_none() {
            let joints = forward_kinematics(skeleton, &seq.poses[i]).positions();
            let yaw = heading(&seq.poses[i], &joints);
            let sel = EVALUATOR_JOINTS.iter().map(|&j| joints[j]).collect();
            cache[i] = Some((sel, yaw));
        }
        cache[i].clone().expect("filled above")
    };
    let first_joints = forward_kinematics(skeleton, &seq.poses[0]).positions();
    let (rot0, origin) = evaluator_frame(&seq.poses[0], &first_joints);
    let inv0 = rot0.inverse();
    let yaw0 = heading(&seq.poses[0], &first_joints);
    // Canonical joints and heading per resampled frame.
    let mut frames: Vec<(Vec<Vec3>, f32)> = Vec::with_capacity(n_out);
    for k in 0..n_out {
        let t = k as f64 * ratio;
        let i = (t.floor() as usize).min(n_src - 1);
        let a = (t - i as f64) as f32;
        let (mut joints, mut yaw) = fk(i);
        if a > 1e-6 && i + 1 < n_src {
            let (j1, y1) = fk(i + 1);
            joints.iter_mut().zip(&j1).for_each(|(p, q)| *p = p.lerp(*q, a));
            yaw += angle_diff(yaw, y1) * a;
        }
        let joints: Vec<Vec3> = joints.iter().map(|p| inv0 * (*p - origin)).collect();
        frames.push((joints, angle_diff(yaw0, yaw)));
    }
    if frames.iter().any(|(j, y)| !y.is_finite() || j.iter().any(|p| !p.is_finite())) {
        return Err(Error::invalid(format!(
            "evaluator: sequence {:?}: forward kinematics gave non-finite joints",
            seq.id
        )));
    }
    let l = FRAME_LAYOUT;
    let fps = config.fps;
    let mut rows = vec![0.0f32; n_out * FRAME_WIDTH];
    for (k, (joints, yaw)) in frames.iter().enumerate() {
        let row = &mut rows[k * FRAME_WIDTH..(k + 1) * FRAME_WIDTH];
        let to_heading = Mat3::from_rotation_y(-*yaw);
        let pelvis = joints[PELVIS];
        for (j, p) in joints.iter().enumerate() {
            row[l.positions.offset + 3 * j..l.positions.offset + 3 * j + 3]
                .copy_from_slice(&p.to_array());
            let local = to_heading * Vec3::new(p.x - pelvis.x, p.y, p.z - pelvis.z);
            row[l.local_positions.offset + 3 * j..l.local_positions.offset + 3 * j + 3]
                .copy_from_slice(&local.to_array());
        }
        // Backward differences; the first frame takes the second's so a clip does not start
        // with a spurious stop.
        let (a, b) = match (k, n_out) {
            (_, 1) => (0, 0),
            (0, _) => (0, 1),
            _ => (k - 1, k),
        };
        let v = to_heading * ((frames[b].0[PELVIS] - frames[a].0[PELVIS]) * fps);
        row[l.root_velocity.range()].copy_from_slice(&v.to_array());
        row[l.heading_rate.offset] = angle_diff(frames[a].1, frames[b].1) * fps;
    }
    Ok(SequenceFeatures { rows, frames: n_out })
}

// ---------------------------------------------------------------- network

/// Causal ×2 temporal merge: token `i` is a linear map of input tokens `2i − 1` and `2i` (a
/// zero row before the start), so it depends on nothing after input `2i`.
fn causal_merge(merge: &Linear, x: Tensor<3>) -> Tensor<3> {
    let [b, t, c] = x.dims();
    let n = t.div_ceil(2);
    let padded = Tensor::cat(vec![Tensor::zeros([b, 1, c], &x.device()), x], 1).narrow(1, 0, 2 * n);
    gelu(merge.forward(padded.reshape([b, n, 2 * c])))
}

/// Sinusoidal token positions, `n × d` values.
fn sinusoid(n: usize, d: usize) -> Vec<f32> {
    let mut out = vec![0.0f32; n * d];
    for p in 0..n {
        for i in 0..d / 2 {
            let a = p as f64 / 10_000f64.powf(2.0 * i as f64 / d as f64);
            out[p * d + 2 * i] = a.sin() as f32;
            out[p * d + 2 * i + 1] = a.cos() as f32;
        }
    }
    out
}

/// Rows scaled to unit length.
fn l2_normalize(x: Tensor<2>) -> Tensor<2> {
    let [b, d] = x.dims();
    let norm = (x.clone() * x.clone()).sum_dim(1).sqrt().clamp_min(1e-8);
    x / norm.expand([b, d])
}

#[derive(Module, Debug)]
pub struct MotionEncoder {
    pub frame_in: Linear,
    pub merges: Vec<Linear>,
    pub encoder: TransformerEncoder,
    pub norm_out: LayerNorm,
    pub head: Linear,
    pub d_model: usize,
}

impl MotionEncoder {
    /// Unit embeddings of normalised frame features.
    ///
    /// # Shapes
    /// - `x`: `[B, T, FRAME_WIDTH]`, frames at and after `lengths[b]` are padding (any values)
    /// - returns `[B, EMBEDDING_DIM]`
    pub fn forward(&self, x: Tensor<3>, lengths: &[usize]) -> Tensor<2> {
        let device = x.device();
        let [b, _, _] = x.dims();
        let d = self.d_model;
        let mut h = gelu(self.frame_in.forward(x));
        let mut valid: Vec<usize> = lengths.to_vec();
        for m in &self.merges {
            h = causal_merge(m, h);
            valid.iter_mut().for_each(|v| *v = v.div_ceil(2));
        }
        let n = h.dims()[1];
        let pos = Tensor::<2>::from_data(TensorData::new(sinusoid(n, d), [n, d]), &device)
            .reshape([1, n, d])
            .expand([b, n, d]);
        let pad: Vec<bool> = valid.iter().flat_map(|&v| (0..n).map(move |i| i >= v)).collect();
        let keep: Vec<f32> = pad.iter().map(|&p| if p { 0.0 } else { 1.0 }).collect();
        let pad = Tensor::<2, Bool>::from_data(TensorData::new(pad, [b, n]), &device);
        let h = self.encoder.forward(TransformerEncoderInput::new(h + pos).mask_pad(pad));
        let h = self.norm_out.forward(h);
        // Masked mean: multiply, not select, so padded tokens get exactly zero weight.
        let keep = Tensor::<3>::from_data(TensorData::new(keep, [b, n, 1]), &device);
        let count = keep.clone().sum_dim(1).reshape([b, 1]).clamp_min(1.0);
        let pooled = (h * keep.expand([b, n, d])).sum_dim(1).reshape([b, d]) / count.expand([b, d]);
        l2_normalize(self.head.forward(pooled))
    }
}

#[derive(Module, Debug)]
pub struct TextHead {
    pub hidden: Linear,
    pub out: Linear,
}

impl TextHead {
    /// `[B, TEXT_EMBEDDING_DIM]` → unit `[B, EMBEDDING_DIM]`.
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        l2_normalize(self.out.forward(gelu(self.hidden.forward(x))))
    }
}

/// Both encoders; one burnpack file.
#[derive(Module, Debug)]
pub struct EvaluatorModel {
    pub motion: MotionEncoder,
    pub text: TextHead,
}

/// Symmetric InfoNCE between unit motion and text embeddings of a batch (row `i` of each is a
/// pair). Pairs whose texts are identical (`text_ids[i] == text_ids[j]`) are positives of each
/// other: they are removed from each other's negatives, since the corpus's templates repeat
/// texts and the model would otherwise be punished for putting two "walks forward" clips
/// together. Loss = ½ (CE over motions for each text + CE over texts for each motion).
///
/// # Shapes
/// - `motion`, `text`: `[B, E]`; returns `[1]`
pub fn info_nce(
    motion: Tensor<2>,
    text: Tensor<2>,
    text_ids: &[usize],
    temperature: f32,
) -> Tensor<1> {
    let device = motion.device();
    let b = text_ids.len();
    let logits = text.matmul(motion.transpose()) / temperature; // [text, motion]
    let mut mask = vec![0.0f32; b * b];
    let mut eye = vec![0.0f32; b * b];
    for i in 0..b {
        eye[i * b + i] = 1.0;
        for j in 0..b {
            if i != j && text_ids[i] == text_ids[j] {
                // exp(−1e4) is 0 in f32: the pair leaves the softmax's denominator.
                mask[i * b + j] = -1e4;
            }
        }
    }
    let logits = logits + Tensor::<2>::from_data(TensorData::new(mask, [b, b]), &device);
    let eye = Tensor::<2>::from_data(TensorData::new(eye, [b, b]), &device);
    let t2m = (burn::tensor::activation::log_softmax(logits.clone(), 1) * eye.clone()).sum();
    let m2t = (burn::tensor::activation::log_softmax(logits, 0) * eye).sum();
    (t2m + m2t) / (-2.0 * b as f32)
}

// ---------------------------------------------------------------- the evaluator

fn read_rows(t: Tensor<2>) -> Result<Vec<Vec<f32>>> {
    let [_, d] = t.dims();
    let flat = t
        .into_data()
        .try_to_vec::<f32>()
        .map_err(|e| Error::invalid(format!("evaluator: reading embeddings back: {e:?}")))?;
    Ok(flat.chunks(d).map(<[f32]>::to_vec).collect())
}

/// A trained evaluator on a device (its embeddings are read back synchronously: use it on the
/// CPU or a native GPU, not on WebGPU).
#[derive(Debug)]
pub struct Evaluator {
    pub file: EvaluatorFile,
    pub model: EvaluatorModel,
    device: Device,
}

pub use crate::model::bundle::{load_weights, weights_bytes};

impl Evaluator {
    /// An evaluator from a model already in memory (`model` on `device`, without autodiff).
    pub fn new(file: EvaluatorFile, model: EvaluatorModel, device: &Device) -> Self {
        Self { file, model, device: device.clone() }
    }

    /// From the bytes of config.json and evaluator.bpk; `names` are what errors call them.
    pub fn from_bytes(
        config_json: &[u8],
        weights: Vec<u8>,
        names: (&str, &str),
        device: &Device,
    ) -> Result<Self> {
        let file = EvaluatorFile::parse(config_json, names.0)?;
        let mut model = file.config.init(device);
        load_weights(&mut model, weights, names.1)?;
        Ok(Self::new(file, model, device))
    }

    /// Loads `dir/config.json` and `dir/evaluator.bpk`.
    #[cfg(not(target_arch = "wasm32"))]
    pub fn load(dir: &std::path::Path, device: &Device) -> Result<Self> {
        let (c, w) = (dir.join(CONFIG_FILE), dir.join(WEIGHTS_FILE));
        let (cn, wn) = (c.display().to_string(), w.display().to_string());
        Self::from_bytes(
            &crate::error::read_file(&c)?,
            crate::error::read_file(&w)?,
            (&cn, &wn),
            device,
        )
    }

    /// Writes config.json and evaluator.bpk into `dir`.
    #[cfg(not(target_arch = "wasm32"))]
    pub fn save(&self, dir: &std::path::Path) -> Result<()> {
        let w = dir.join(WEIGHTS_FILE);
        crate::error::write_file(
            dir.join(CONFIG_FILE),
            &serde_json::to_vec_pretty(&self.file).expect("evaluator config serialises"),
        )?;
        crate::error::write_file(&w, &weights_bytes(&self.model, &w.display().to_string())?)
    }

    pub fn config(&self) -> &EvaluatorConfig {
        &self.file.config
    }

    pub fn device(&self) -> &Device {
        &self.device
    }

    /// Unit motion embeddings ([`EMBEDDING_DIM`] each) of clips of any length and frame rate.
    pub fn embed_motions(
        &self,
        skeleton: &Skeleton,
        seqs: &[&MotionSequence],
    ) -> Result<Vec<Vec<f32>>> {
        let feats = seqs
            .iter()
            .map(|s| sequence_features(skeleton, s, &self.file.config))
            .collect::<Result<Vec<_>>>()?;
        self.embed_features(&feats.iter().collect::<Vec<_>>())
    }

    /// [`Evaluator::embed_motions`] on precomputed [`sequence_features`].
    pub fn embed_features(&self, feats: &[&SequenceFeatures]) -> Result<Vec<Vec<f32>>> {
        let mut out = Vec::with_capacity(feats.len());
        for chunk in feats.chunks(EMBED_BATCH) {
            let (x, lengths) = motion_batch(chunk, &self.file.stats, &self.device)?;
            out.extend(read_rows(self.model.motion.forward(x, &lengths))?);
        }
        Ok(out)
    }

    /// Unit text embeddings ([`EMBEDDING_DIM`] each) of MiniLM sentence embeddings
    /// ([`TEXT_EMBEDDING_DIM`] each, e.g. `TextEncoder::embed_to_vec`).
    pub fn embed_texts(&self, text_embeddings: &[Vec<f32>]) -> Result<Vec<Vec<f32>>> {
        let mut out = Vec::with_capacity(text_embeddings.len());
        for chunk in text_embeddings.chunks(EMBED_BATCH) {
            out.extend(read_rows(self.model.text.forward(text_batch(chunk, &self.device)?))?);
        }
        Ok(out)
    }
}

/// Normalised features padded (by repeating each clip's last frame) to the longest clip:
/// `([B, T, FRAME_WIDTH], lengths)`.
pub fn motion_batch(
    feats: &[&SequenceFeatures],
    stats: &FeatureStats,
    device: &Device,
) -> Result<(Tensor<3>, Vec<usize>)> {
    if feats.is_empty() {
        return Err(Error::invalid("evaluator: no motions to embed"));
    }
    if let Some(f) = feats.iter().find(|f| f.frames == 0 || f.rows.len() != f.frames * FRAME_WIDTH)
    {
        return Err(Error::invalid(format!(
            "evaluator: feature rows of {} values for {} frames of {FRAME_WIDTH}",
            f.rows.len(),
            f.frames
        )));
    }
    let t = feats.iter().map(|f| f.frames).max().expect("non-empty");
    let mut data = Vec::with_capacity(feats.len() * t * FRAME_WIDTH);
    for f in feats {
        for k in 0..t {
            let r = k.min(f.frames - 1);
            let row = &f.rows[r * FRAME_WIDTH..(r + 1) * FRAME_WIDTH];
            data.extend(
                row.iter().zip(stats.mean.iter().zip(&stats.std)).map(|(x, (m, s))| (x - m) / s),
            );
        }
    }
    let lengths = feats.iter().map(|f| f.frames).collect();
    Ok((Tensor::from_data(TensorData::new(data, [feats.len(), t, FRAME_WIDTH]), device), lengths))
}

/// MiniLM embeddings as a `[B, TEXT_EMBEDDING_DIM]` tensor, checked.
pub fn text_batch(rows: &[Vec<f32>], device: &Device) -> Result<Tensor<2>> {
    if rows.is_empty() {
        return Err(Error::invalid("evaluator: no texts to embed"));
    }
    if let Some((i, r)) = rows
        .iter()
        .enumerate()
        .find(|(_, r)| r.len() != TEXT_EMBEDDING_DIM || r.iter().any(|v| !v.is_finite()))
    {
        return Err(Error::invalid(format!(
            "evaluator: text embedding {i} has {} values (need {TEXT_EMBEDDING_DIM}, finite)",
            r.len()
        )));
    }
    let flat: Vec<f32> = rows.iter().flatten().copied().collect();
    Ok(Tensor::from_data(TensorData::new(flat, [rows.len(), TEXT_EMBEDDING_DIM]), device))
}

// ---------------------------------------------------------------- retrieval on ground truth

/// Retrieval accuracy of matched text/motion embeddings, as reported in report.json.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RetrievalReport {
    pub pairs: usize,
    /// R-precision batch (32) and the shuffled orders averaged over.
    pub batch: usize,
    pub repeats: usize,
    /// Top-1/2/3 R-precision, [`r_precision`] as is (only a text's own motion counts, even when
    /// another motion in the batch has the very same text), mean over `repeats` shuffles.
    pub r_precision: Vec<f32>,
    /// Standard deviation of those over the shuffles.
    pub r_precision_std: Vec<f32>,
    /// The same ranking where a motion whose text is identical to the query's also counts as a
    /// hit (the corpus's templates repeat texts; this is the ceiling the strict number can't
    /// reach when duplicates share a batch).
    pub r_precision_same_text: Vec<f32>,
    /// k / batch.
    pub chance: Vec<f32>,
    /// Mean distance text ↔ own motion ([`multimodal_distance`]).
    pub multimodal_distance: f32,
    /// Mean distance text ↔ another pair's motion (a derangement), for scale.
    pub mismatched_distance: f32,
    /// Fraction of texts that share their (shuffled) batch with another identical text.
    pub texts_with_duplicate_in_batch: f32,
}

/// [`RetrievalReport`] of pairs `(text[i], motion[i])`; `text_ids[i]` identifies identical texts.
/// Orders are shuffled with [`SplitMix64`] seeded `seed + r` for `r < repeats` (the corpus
/// stores locomotion and interactions in blocks, which would otherwise make every batch one kind).
pub fn retrieval(
    text: &[Vec<f32>],
    motion: &[Vec<f32>],
    text_ids: &[usize],
    repeats: usize,
    seed: u64,
) -> Result<RetrievalReport> {
    let (n, batch, k) = (text.len(), R_PRECISION_BATCH, R_PRECISION_TOP_K);
    if text_ids.len() != n || motion.len() != n {
        return Err(Error::invalid(format!(
            "retrieval: {} texts, {} motions, {} text ids",
            n,
            motion.len(),
            text_ids.len()
        )));
    }
    if repeats == 0 {
        return Err(Error::invalid("retrieval: repeats must be > 0"));
    }
    let mut strict: Vec<Vec<f32>> = Vec::new();
    let mut same = vec![0.0f64; k];
    let mut dup = 0.0f64;
    for r in 0..repeats {
        let mut order: Vec<usize> = (0..n).collect();
        let mut rng = SplitMix64::new(seed.wrapping_add(r as u64));
        for i in (1..n).rev() {
            order.swap(i, rng.below(i as u64 + 1) as usize);
        }
        let t: Vec<&[f32]> = order.iter().map(|&i| text[i].as_slice()).collect();
        let m: Vec<&[f32]> = order.iter().map(|&i| motion[i].as_slice()).collect();
        strict.push(r_precision(&t, &m, batch, k)?);
        let mut counted = 0usize;
        for b in 0..n / batch {
            let idx = &order[b * batch..(b + 1) * batch];
            for &i in idx {
                let mut d: Vec<(f64, usize)> = idx
                    .iter()
                    .map(|&j| (crate::eval::metrics::euclidean(&text[i], &motion[j]), j))
                    .collect();
                d.sort_by(|a, b| a.0.total_cmp(&b.0));
                for (kk, s) in same.iter_mut().enumerate() {
                    *s += d[..=kk].iter().any(|&(_, j)| text_ids[j] == text_ids[i]) as usize as f64;
                }
                dup += idx.iter().any(|&j| j != i && text_ids[j] == text_ids[i]) as usize as f64;
                counted += 1;
            }
        }
        debug_assert_eq!(counted, n / batch * batch);
    }
    let total = (repeats * (n / batch) * batch) as f64;
    let mean: Vec<f32> =
        (0..k).map(|kk| strict.iter().map(|s| s[kk]).sum::<f32>() / repeats as f32).collect();
    let std: Vec<f32> = (0..k)
        .map(|kk| {
            (strict.iter().map(|s| (s[kk] - mean[kk]).powi(2)).sum::<f32>() / repeats as f32).sqrt()
        })
        .collect();
    let shifted: Vec<&[f32]> = (0..n).map(|i| motion[(i + 1) % n].as_slice()).collect();
    let t: Vec<&[f32]> = text.iter().map(Vec::as_slice).collect();
    let m: Vec<&[f32]> = motion.iter().map(Vec::as_slice).collect();
    Ok(RetrievalReport {
        pairs: n,
        batch,
        repeats,
        r_precision: mean,
        r_precision_std: std,
        r_precision_same_text: same.iter().map(|s| (s / total) as f32).collect(),
        chance: (1..=k).map(|kk| kk as f32 / batch as f32).collect(),
        multimodal_distance: multimodal_distance(&t, &m)?,
        mismatched_distance: multimodal_distance(&t, &shifted)?,
        texts_with_duplicate_in_batch: (dup / total) as f32,
    })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::body::Body;
    use crate::data::{Action, HandUse, Provenance, Segment};

    pub fn skeleton() -> Skeleton {
        let bytes = std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/body.glb")).unwrap();
        Body::from_glb(&bytes, "assets/body.glb").unwrap().skeleton
    }

    pub fn tiny_config() -> EvaluatorConfig {
        EvaluatorConfig {
            max_frames: 48,
            d_model: 32,
            n_layers: 1,
            n_heads: 4,
            d_ff: 64,
            dropout: 0.0,
            temporal_merges: 2,
            text_hidden: 32,
            batch_size: 8,
            steps: 30,
            warmup_steps: 3,
            lr_max: 3e-3,
            lr_min: 3e-4,
            val_every: 10,
            log_every: 10,
            ..EvaluatorConfig::default()
        }
    }

    /// A 30 fps test walk: the pelvis walks from `start` toward `yaw` at `speed` m/s (turning
    /// at `turn` rad/s), and the joint `arm.0` swings up by `arm.1` radians over the clip.
    pub struct Walk {
        pub frames: usize,
        pub start: Vec3,
        pub yaw: f32,
        pub speed: f32,
        pub turn: f32,
        pub arm: (usize, f32),
    }

    /// The [`Walk`] as a sequence named `id` with the sentence `text`.
    pub fn clip(skeleton: &Skeleton, id: &str, text: &str, walk: Walk) -> MotionSequence {
        let Walk { frames, start, yaw, speed, turn, arm } = walk;
        let rest = skeleton.rest_pose();
        let mut p = Vec3::new(start.x, rest.root_translation.y, start.z);
        let poses: Vec<Pose> = (0..frames)
            .map(|f| {
                let t = f as f32 / 30.0;
                let h = yaw + turn * t;
                let mut pose = rest.clone();
                pose.rotations[PELVIS] =
                    Mat3::from_rotation_y(h) * Mat3::from_rotation_x(0.1 * (6.0 * t).sin());
                pose.rotations[arm.0] = Mat3::from_rotation_z(arm.1 * f as f32 / frames as f32);
                pose.rotations[4] = Mat3::from_rotation_x(0.4 * (6.0 * t).sin());
                pose.rotations[5] = Mat3::from_rotation_x(-0.4 * (6.0 * t).sin());
                p += Vec3::new(h.sin(), 0.0, h.cos()) * speed / 30.0;
                pose.root_translation = p;
                pose
            })
            .collect();
        MotionSequence {
            id: id.into(),
            fps: 30.0,
            poses,
            object: None,
            object_states: vec![],
            text: text.into(),
            action: Action::Locomotion,
            hands: HandUse::None,
            hand_contact: vec![[false; 2]; frames],
            foot_contact: vec![[true; 2]; frames],
            segments: vec![Segment { start: 0, end: frames, label: "x".into() }],
            provenance: Provenance {
                generator: "test".into(),
                seed: 0,
                parent: None,
                detail: String::new(),
            },
        }
    }

    /// An untrained evaluator with stats from `seqs`.
    pub fn untrained(
        sk: &Skeleton,
        seqs: &[&MotionSequence],
        config: EvaluatorConfig,
    ) -> Evaluator {
        let device = Device::flex();
        device.seed(3);
        let feats: Vec<SequenceFeatures> =
            seqs.iter().map(|s| sequence_features(sk, s, &config).unwrap()).collect();
        let stats = FeatureStats::from_features(&feats).unwrap();
        let model = config.init(&device);
        Evaluator::new(
            EvaluatorFile {
                format: EVALUATOR_FORMAT.into(),
                config,
                stats,
                text_encoder: Default::default(),
            },
            model,
            &device,
        )
    }

    fn max_diff(a: &[Vec<f32>], b: &[Vec<f32>]) -> f32 {
        a.iter().flatten().zip(b.iter().flatten()).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max)
    }

    #[test]
    fn hip_constants_name_the_hips() {
        use crate::skeleton::joints::JOINT_NAMES;
        assert_eq!((JOINT_NAMES[LEFT_HIP], JOINT_NAMES[RIGHT_HIP]), ("left_hip", "right_hip"));
        assert_eq!(JOINT_NAMES[NUM_EVALUATOR_JOINTS - 1], "right_wrist");
    }

    #[test]
    fn embedding_is_invariant_to_world_translation_and_yaw() {
        let sk = skeleton();
        let a = clip(
            &sk,
            "a",
            "t",
            Walk {
                frames: 70,
                start: Vec3::new(0.3, 0.0, -0.2),
                yaw: 0.4,
                speed: 1.2,
                turn: 0.5,
                arm: (16, 1.0),
            },
        );
        let q = Mat3::from_rotation_y(2.1);
        let shift = Vec3::new(3.5, 0.0, -7.25);
        let mut b = a.clone();
        for p in &mut b.poses {
            p.root_translation = q * p.root_translation + shift;
            p.rotations[PELVIS] = q * p.rotations[PELVIS];
        }
        let ev = untrained(&sk, &[&a], tiny_config());
        let fa = sequence_features(&sk, &a, ev.config()).unwrap();
        let fb = sequence_features(&sk, &b, ev.config()).unwrap();
        let d = fa.rows.iter().zip(&fb.rows).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max);
        assert!(d < 1e-4, "features differ by {d}");
        let e = ev.embed_motions(&sk, &[&a, &b]).unwrap();
        assert!(max_diff(&e[..1], &e[1..]) < 1e-4);
        // 30 → 15 fps, 70 frames → 35; a height change is not normalised away.
        assert_eq!(fa.frames, 35);
        let mut c = a.clone();
        c.poses.iter_mut().for_each(|p| p.root_translation.y += 0.3);
        assert!(max_diff(&e[..1], &ev.embed_motions(&sk, &[&c]).unwrap()) > 1e-3);
    }

    #[test]
    fn padding_does_not_change_a_short_clip() {
        let sk = skeleton();
        let short = clip(
            &sk,
            "s",
            "t",
            Walk { frames: 25, start: Vec3::ZERO, yaw: 0.0, speed: 1.0, turn: 0.0, arm: (17, 1.2) },
        );
        let long = clip(
            &sk,
            "l",
            "t",
            Walk {
                frames: 90,
                start: Vec3::ZERO,
                yaw: 1.0,
                speed: 0.5,
                turn: -0.3,
                arm: (16, 0.8),
            },
        );
        let ev = untrained(&sk, &[&short, &long], tiny_config());
        let alone = ev.embed_motions(&sk, &[&short]).unwrap();
        let batched = ev.embed_motions(&sk, &[&long, &short]).unwrap();
        assert!(max_diff(&alone, &batched[1..]) < 1e-5, "{}", max_diff(&alone, &batched[1..]));
        // Garbage (not the repeated last frame) in the padding changes nothing either: the
        // merges are causal, attention masks padded keys and the pool ignores padded tokens.
        let f = sequence_features(&sk, &short, ev.config()).unwrap();
        let (x, lengths) = motion_batch(&[&f], &ev.file.stats, ev.device()).unwrap();
        let garbage = Tensor::<3>::random(
            [1, 30, FRAME_WIDTH],
            burn::tensor::Distribution::Normal(0.0, 3.0),
            ev.device(),
        );
        let e =
            read_rows(ev.model.motion.forward(Tensor::cat(vec![x, garbage], 1), &lengths)).unwrap();
        assert!(max_diff(&alone, &e) < 1e-5, "{}", max_diff(&alone, &e));
        // Longer than max_frames (48 at 15 fps) is cropped.
        assert_eq!(sequence_features(&sk, &long, ev.config()).unwrap().frames, 45);
        let longer = clip(
            &sk,
            "l",
            "t",
            Walk {
                frames: 200,
                start: Vec3::ZERO,
                yaw: 1.0,
                speed: 0.5,
                turn: -0.3,
                arm: (16, 0.8),
            },
        );
        assert_eq!(sequence_features(&sk, &longer, ev.config()).unwrap().frames, 48);
    }

    #[test]
    fn infonce_prefers_matched_pairs_and_masks_duplicate_texts() {
        let device = Device::flex();
        let unit = |rows: &[[f32; 3]]| {
            l2_normalize(Tensor::<2>::from_data(
                TensorData::new(
                    rows.iter().flatten().copied().collect::<Vec<f32>>(),
                    [rows.len(), 3],
                ),
                &device,
            ))
        };
        let text = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 1.0, 0.0]];
        let motion = [[0.9, 0.1, 0.0], [0.1, 0.9, 0.1], [0.0, 0.2, 0.9], [0.7, 0.6, 0.1]];
        let shuffled = [motion[1], motion[2], motion[3], motion[0]];
        let loss = |m: &[[f32; 3]], ids: &[usize]| {
            info_nce(unit(m), unit(&text), ids, 0.1).into_scalar::<f32>()
        };
        let (matched, wrong) = (loss(&motion, &[0, 1, 2, 3]), loss(&shuffled, &[0, 1, 2, 3]));
        assert!(matched < wrong - 1.0, "matched {matched} vs shuffled {wrong}");
        // Two clips with one text: swapping their motions costs nothing once they are not
        // each other's negatives.
        let text2 = [[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
        let m2 = [[1.0, 0.0, 0.0], [0.95, 0.05, 0.0], [0.0, 1.0, 0.0]];
        let l = |ids: &[usize]| info_nce(unit(&m2), unit(&text2), ids, 0.1).into_scalar::<f32>();
        assert!(l(&[0, 0, 1]) < l(&[0, 1, 2]) - 0.3, "{} vs {}", l(&[0, 0, 1]), l(&[0, 1, 2]));
    }

    #[test]
    fn bad_files_give_errors_naming_them() {
        let sk = skeleton();
        let a = clip(
            &sk,
            "a",
            "t",
            Walk { frames: 30, start: Vec3::ZERO, yaw: 0.0, speed: 1.0, turn: 0.0, arm: (16, 1.0) },
        );
        let ev = untrained(&sk, &[&a], tiny_config());
        let dir =
            std::env::temp_dir().join(format!("giraf-evaluator-files-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        ev.save(&dir).unwrap();
        let back = Evaluator::load(&dir, &Device::flex()).unwrap();
        assert_eq!(ev.embed_motions(&sk, &[&a]).unwrap(), back.embed_motions(&sk, &[&a]).unwrap());
        let w = dir.join(WEIGHTS_FILE);
        let bytes = std::fs::read(&w).unwrap();
        std::fs::write(&w, &bytes[..bytes.len() / 2]).unwrap();
        let e = Evaluator::load(&dir, &Device::flex()).unwrap_err().to_string();
        assert!(e.contains(&w.display().to_string()), "{e}");
        std::fs::remove_file(&w).unwrap();
        let e = Evaluator::load(&dir, &Device::flex()).unwrap_err().to_string();
        assert!(e.contains("evaluator.bpk"), "{e}");
        // A config from a bigger model does not take these weights; an unknown field is refused.
        std::fs::write(&w, &bytes).unwrap();
        let mut file = ev.file.clone();
        file.config.d_model = 64;
        std::fs::write(dir.join(CONFIG_FILE), serde_json::to_vec(&file).unwrap()).unwrap();
        let e = Evaluator::load(&dir, &Device::flex()).unwrap_err().to_string();
        assert!(e.contains("evaluator.bpk") && (e.contains("fit") || e.contains("shape")), "{e}");
        let mut v = serde_json::to_value(&ev.file).unwrap();
        v["config"]["d_modle"] = 3.into();
        std::fs::write(dir.join(CONFIG_FILE), serde_json::to_vec(&v).unwrap()).unwrap();
        let e = Evaluator::load(&dir, &Device::flex()).unwrap_err().to_string();
        assert!(e.contains("config.json") && e.contains("d_modle"), "{e}");
        // Bad inputs are errors too.
        assert!(ev.embed_texts(&[vec![0.0; 10]]).is_err());
        let mut empty = a.clone();
        empty.poses.clear();
        assert!(ev.embed_motions(&sk, &[&empty]).unwrap_err().to_string().contains("\"a\""));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn retrieval_of_perfect_and_random_embeddings() {
        let mut rng = SplitMix64::new(1);
        let unit = |rng: &mut SplitMix64| {
            let v: Vec<f32> = (0..8).map(|_| rng.normal()).collect();
            let n = v.iter().map(|x| x * x).sum::<f32>().sqrt();
            v.into_iter().map(|x| x / n).collect::<Vec<f32>>()
        };
        let text: Vec<Vec<f32>> = (0..64).map(|_| unit(&mut rng)).collect();
        let ids: Vec<usize> = (0..64).collect();
        let r = retrieval(&text, &text, &ids, 3, 0).unwrap();
        assert_eq!(r.r_precision, vec![1.0; 3]);
        assert_eq!(r.multimodal_distance, 0.0);
        assert!(r.mismatched_distance > 0.5);
        // Two copies of each text: the strict score cannot tell the copies apart, the
        // same-text score can.
        let dup_text: Vec<Vec<f32>> = (0..64).map(|i| text[i / 2].clone()).collect();
        let dup_ids: Vec<usize> = (0..64).map(|i| i / 2).collect();
        let r = retrieval(&dup_text, &dup_text, &dup_ids, 5, 0).unwrap();
        assert!(r.r_precision[0] < 1.0 && r.r_precision[1] == 1.0, "{:?}", r.r_precision);
        assert_eq!(r.r_precision_same_text, vec![1.0; 3]);
        assert!(r.texts_with_duplicate_in_batch > 0.2);
    }
}
