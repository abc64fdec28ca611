//! The denoiser: a pre-norm transformer encoder over `[step, text, object]` condition tokens and
//! one token per frame, with FiLM from the per-frame object-centric channels (or the locomotion
//! embedding) before every layer. It predicts the clean motion x0 (see `train::loss` for why).
use burn::module::{Module, Param};
use burn::nn::{LayerNorm, LayerNormConfig, Linear, LinearConfig};
use burn::tensor::activation::silu;
use burn::tensor::{Device, Distribution, Tensor, TensorData};

use super::config::{DenoiserConfig, OBJECT_GEOMETRY_DIM};
use super::dropout::DropoutSeed;
use super::encoder_layer::{EncoderLayer, EncoderLayerConfig};
use super::film::{Film, ObjectFrameEmbedding};
use super::intent::{IntentHead, INTENT_DIM};
use super::path_intent::{PathHead, PATH_DIM};

/// Everything the denoiser sees for a batch of B windows of T frames with W channels.
#[derive(Clone, Debug)]
pub struct DenoiserInput {
    /// Noisy normalised motion x_t: `[B, T, W]`.
    pub noisy: Tensor<3>,
    /// Diffusion step of each window (0 = cleanest), used through a sinusoidal embedding.
    pub steps: Vec<usize>,
    /// Known frames (normalised), zero where unknown: `[B, T, W]`.
    pub known: Tensor<3>,
    /// 1.0 on known frames: `[B, T, 1]`.
    pub known_mask: Tensor<3>,
    /// 1.0 on locomotion frames: `[B, T, 1]`.
    pub locomotion_mask: Tensor<3>,
    /// Sentence embedding: `[B, text_dim]`.
    pub text: Tensor<2>,
    /// 1.0 keeps the text, 0.0 swaps in the learned null text (CFG): `[B, 1]`.
    pub text_keep: Tensor<2>,
    /// The static object-shape condition (`model::object_condition`): the part's BPS o_d
    /// (GIRAF, CHOIS-style) or occupancy + hand goal (LINGO-style): `[B, object_shape_dim]`.
    pub object_distances: Tensor<2>,
    /// Part pose, normalisation and joint in the canonical frame: `[B, OBJECT_GEOMETRY_DIM]`.
    pub object_geometry: Tensor<2>,
    /// 1.0 when the window has an object: `[B, 1]`.
    pub has_object: Tensor<2>,
    /// The clip so far (`model::clip_history`): `[B, CLIP_HISTORY_DIM]`; read only by a
    /// network with `clip_history` on (zeros serve the others).
    pub history: Tensor<2>,
    /// Dropout masks for this step (training only); `None` runs the network deterministically.
    pub dropout: Option<DropoutSeed>,
}

#[derive(Module, Debug)]
pub struct Denoiser {
    pub body_in: Linear,
    pub object_frames: ObjectFrameEmbedding,
    pub frame_position: Param<Tensor<2>>,
    pub step_mlp_in: Linear,
    pub step_mlp_out: Linear,
    pub text_in: Linear,
    pub null_text: Param<Tensor<1>>,
    pub object_distances_in: Linear,
    pub object_geometry_in: Linear,
    pub no_object: Param<Tensor<1>>,
    pub condition_type: Param<Tensor<2>>,
    /// The clip-history projection, added to the object token (`clip_history` on).
    pub history_in: Option<Linear>,
    /// `DenoiserConfig::clip_history_gain`: a constant of the network, not a weight.
    #[module(skip)]
    pub history_gain: f32,
    /// The sentence's action and hand as the network reads them (`intent` on).
    pub intent: Option<IntentHead>,
    /// The intent probabilities' projection, added to the text token (`intent` on).
    pub intent_in: Option<Linear>,
    /// Where a sentence without a task sends the person (`path_intent` on).
    pub path: Option<PathHead>,
    /// The path probabilities' projection, added to the text token (`path_intent` on).
    pub path_in: Option<Linear>,
    pub films: Vec<Film>,
    /// Per layer, FiLM from the text token (`text_film` on; empty otherwise).
    pub text_films: Vec<Film>,
    pub layers: Vec<EncoderLayer>,
    pub norm_out: LayerNorm,
    pub head: Linear,
    /// Channel split: body channels `[0, body_width)`, object-centric `[body_width, width)`.
    pub body_width: usize,
    pub width: usize,
    pub d_model: usize,
    /// Applied to the head's outputs (`model::output_smoothing`); part of the network, not of
    /// its weights.
    #[module(skip)]
    pub output_smoothing: super::output_smoothing::OutputSmoothing,
    /// The pose channels `[0, pose_width)` (`MotionLayout::pose_channels`).
    pub pose_width: usize,
}

impl DenoiserConfig {
    pub fn init(&self, device: &Device) -> Denoiser {
        let layout = self.layout();
        let (w, bw, ow, d) =
            (layout.width(), layout.body_width(), layout.object_width(), self.d_model);
        let small2 =
            |shape: [usize; 2]| Tensor::<2>::random(shape, Distribution::Normal(0.0, 0.02), device);
        let small1 =
            |len: usize| Tensor::<1>::random([len], Distribution::Normal(0.0, 0.02), device);
        let enc = EncoderLayerConfig {
            d_model: d,
            d_ff: self.d_ff,
            n_heads: self.n_heads,
            dropout: self.dropout,
        };
        Denoiser {
            // noisy body ⊕ known body ⊕ known mask
            body_in: LinearConfig::new(2 * bw + 1, d).init(device),
            // noisy object-centric ⊕ known object-centric (a 1-wide placeholder, never run, when
            // the layout has no object-centric channels: the baselines)
            object_frames: ObjectFrameEmbedding::new(
                (2 * ow).max(1),
                d,
                self.locomotion_embedding == super::config::LocomotionEmbedding::Zeros,
                device,
            ),
            frame_position: Param::from_tensor(small2([self.window_frames, d])),
            step_mlp_in: LinearConfig::new(d, d).init(device),
            step_mlp_out: LinearConfig::new(d, d).init(device),
            text_in: LinearConfig::new(self.text_dim, d).init(device),
            null_text: Param::from_tensor(small1(d)),
            object_distances_in: LinearConfig::new(self.object_shape_dim(), d).init(device),
            object_geometry_in: LinearConfig::new(OBJECT_GEOMETRY_DIM, d).init(device),
            no_object: Param::from_tensor(small1(d)),
            condition_type: Param::from_tensor(small2([DenoiserConfig::CONDITION_TOKENS, d])),
            history_in: self
                .clip_history
                .then(|| history_projection(self.clip_history_inputs(), d, device)),
            history_gain: self.clip_history_gain,
            intent: self.intent.then(|| IntentHead::new(self.text_dim, device)),
            intent_in: self.intent.then(|| intent_projection(d, device)),
            path: self.path_intent.then(|| PathHead::new(self.text_dim, device)),
            path_in: self.path_intent.then(|| zero_projection(PATH_DIM, d, device)),
            // No FiLM without per-frame object channels (the baselines).
            films: if ow > 0 {
                (0..self.n_layers).map(|_| Film::new(d, device)).collect()
            } else {
                Vec::new()
            },
            text_films: if self.text_film {
                (0..self.n_layers).map(|_| Film::new(d, device)).collect()
            } else {
                Vec::new()
            },
            layers: (0..self.n_layers).map(|i| enc.init(i, device)).collect(),
            norm_out: LayerNormConfig::new(d).init(device),
            head: LinearConfig::new(d, w).init(device),
            body_width: bw,
            width: w,
            d_model: d,
            output_smoothing: self.output_smoothing,
            pose_width: layout.pose_channels(),
        }
    }
}

/// The clip-history projection, zero so that switching it on changes nothing until trained.
fn history_projection(inputs: usize, d: usize, device: &Device) -> Linear {
    LinearConfig::new(inputs, d).with_initializer(burn::nn::Initializer::Zeros).init(device)
}

/// The intent projection, zero so that switching the intent on changes nothing until trained.
fn intent_projection(d: usize, device: &Device) -> Linear {
    zero_projection(INTENT_DIM, d, device)
}

fn zero_projection(from: usize, d: usize, device: &Device) -> Linear {
    LinearConfig::new(from, d).with_initializer(burn::nn::Initializer::Zeros).init(device)
}

/// Sinusoidal embedding of integer diffusion steps (computed on the host: steps are known
/// there, so no device read is needed). Returns `steps.len() × dim` values.
pub fn step_embedding(steps: &[usize], dim: usize) -> Vec<f32> {
    let half = dim / 2;
    let mut out = vec![0.0f32; steps.len() * dim];
    for (b, &s) in steps.iter().enumerate() {
        for i in 0..half {
            let freq = (-(10_000f64.ln()) * i as f64 / half as f64).exp();
            let a = s as f64 * freq;
            out[b * dim + i] = a.cos() as f32;
            out[b * dim + half + i] = a.sin() as f32;
        }
    }
    out
}

impl DenoiserInput {
    /// Windows `start..start + len` of the batch.
    pub fn windows(&self, start: usize, len: usize) -> DenoiserInput {
        DenoiserInput {
            noisy: self.noisy.clone().narrow(0, start, len),
            steps: self.steps[start..start + len].to_vec(),
            known: self.known.clone().narrow(0, start, len),
            known_mask: self.known_mask.clone().narrow(0, start, len),
            locomotion_mask: self.locomotion_mask.clone().narrow(0, start, len),
            text: self.text.clone().narrow(0, start, len),
            text_keep: self.text_keep.clone().narrow(0, start, len),
            object_distances: self.object_distances.clone().narrow(0, start, len),
            object_geometry: self.object_geometry.clone().narrow(0, start, len),
            has_object: self.has_object.clone().narrow(0, start, len),
            history: self.history.clone().narrow(0, start, len),
            dropout: self.dropout.map(|d| crate::model::dropout::DropoutSeed {
                first_window: d.first_window + start,
                ..d
            }),
        }
    }
}

/// Threads [`Denoiser::forward_split`] uses: every core natively, one in the browser (wasm has
/// no threads here).
pub fn inference_threads() -> usize {
    #[cfg(not(target_arch = "wasm32"))]
    {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    }
    #[cfg(target_arch = "wasm32")]
    {
        1
    }
}

impl Denoiser {
    /// This network with `extra` more inputs appended to its object-shape projection (the hand
    /// goal, when a trained `hand_goal: false` model is trained further with it on). The new
    /// input weights start at zero, so the outputs are exactly the parent's until training moves
    /// them, and fine-tuning starts from what the parent learned instead of from scratch.
    pub fn with_object_shape_inputs_appended(mut self, extra: usize) -> Self {
        let w = self.object_distances_in.weight.val();
        let [_, d] = w.dims();
        let zeros = Tensor::<2>::zeros([extra, d], &w.device());
        self.object_distances_in.weight =
            Param::from_tensor(Tensor::cat(vec![w, zeros], 0).detach());
        self
    }

    /// This network with the clip history switched on (`clip_history`): a trained model
    /// without it goes on training with it, its outputs exactly the parent's until training
    /// moves the new projection's weights from zero.
    pub fn with_clip_history(mut self, gain: f32) -> Self {
        let device = self.head.weight.val().device();
        self.history_in = Some(history_projection(
            crate::model::clip_history::BASE_HISTORY_INPUTS,
            self.d_model,
            &device,
        ));
        self.history_gain = gain;
        self
    }

    /// This network reading the clip history's time since the peak too
    /// (`clip_history_since_peak`): its projection gains an input of zero weight, so the
    /// outputs are exactly the parent's until training moves it. Needs the clip history on.
    pub fn with_history_since_peak(mut self) -> Self {
        if let Some(h) = self.history_in.as_mut() {
            let w = h.weight.val();
            let [inputs, d] = w.dims();
            if inputs < crate::model::clip_history::CLIP_HISTORY_DIM {
                let zeros = Tensor::<2>::zeros(
                    [crate::model::clip_history::CLIP_HISTORY_DIM - inputs, d],
                    &w.device(),
                );
                h.weight = Param::from_tensor(Tensor::cat(vec![w, zeros], 0).detach());
            }
        }
        self
    }

    /// This network with its clip-history projection scaled by `gain` instead of its own, the
    /// weights divided so that its outputs stay what they were.
    pub fn with_clip_history_gain(mut self, gain: f32) -> Self {
        if let Some(h) = self.history_in.as_mut() {
            let k = self.history_gain / gain;
            h.weight = Param::from_tensor(h.weight.val().mul_scalar(k).detach());
            if let Some(b) = h.bias.take() {
                h.bias = Some(Param::from_tensor(b.val().mul_scalar(k).detach()));
            }
        }
        self.history_gain = gain;
        self
    }

    /// This network with FiLM from the text token switched on (`text_film`): every new FiLM
    /// starts as the identity, so its outputs are exactly the parent's until trained.
    pub fn with_text_film(mut self) -> Self {
        let device = self.head.weight.val().device();
        self.text_films =
            (0..self.layers.len()).map(|_| Film::new(self.d_model, &device)).collect();
        self
    }

    /// This network with the intent head switched on (`intent`): an unfitted head and a zero
    /// projection, so its outputs are exactly the parent's until the head is fitted
    /// (`train::intent_fit`) and training moves the projection.
    pub fn with_intent(mut self, text_dim: usize) -> Self {
        let device = self.head.weight.val().device();
        self.intent = Some(IntentHead::new(text_dim, &device));
        self.intent_in = Some(intent_projection(self.d_model, &device));
        self
    }

    /// This network with the path head switched on (`path_intent`): unfitted, with a zero
    /// projection, so its outputs are the parent's until fitted and trained.
    pub fn with_path_intent(mut self, text_dim: usize) -> Self {
        let device = self.head.weight.val().device();
        self.path = Some(PathHead::new(text_dim, &device));
        self.path_in = Some(zero_projection(PATH_DIM, self.d_model, &device));
        self
    }

    /// The path head's class probabilities `[B, PATH_DIM]` (`PathReading` reads a row).
    pub fn path_probabilities(&self, text: Tensor<2>) -> Option<Tensor<2>> {
        self.path.as_ref().map(|h| h.probabilities(text))
    }

    /// The intent head's class probabilities for sentence embeddings `[B, text_dim]`:
    /// `[B, INTENT_DIM]` (`model::intent::IntentReading` reads a row), or `None` without it.
    pub fn intent_probabilities(&self, text: Tensor<2>) -> Option<Tensor<2>> {
        self.intent.as_ref().map(|h| h.probabilities(text))
    }

    /// [`Denoiser::forward`] with the batch's windows split over up to `threads` threads.
    /// burn's CPU device runs an op on the calling thread only, so a guided step (the
    /// conditional and unconditional window) would otherwise leave a core idle. On an autodiff
    /// device (DNO) the parts would share graph nodes, which burn serialises, so it runs whole.
    ///
    /// # Shapes
    /// - as [`Denoiser::forward`]
    pub fn forward_split(&self, input: DenoiserInput, threads: usize) -> Tensor<3> {
        let b = input.steps.len();
        if threads <= 1
            || b <= 1
            || input.noisy.device().is_autodiff()
            || cfg!(target_arch = "wasm32")
        {
            return self.forward(input);
        }
        let parts = threads.min(b);
        let ranges: Vec<(usize, usize)> =
            (0..parts).map(|p| (p * b / parts, (p + 1) * b / parts - p * b / parts)).collect();
        let outputs: Vec<Tensor<3>> = std::thread::scope(|scope| {
            let handles: Vec<_> = ranges
                .iter()
                .map(|&(start, len)| {
                    let part = input.windows(start, len);
                    scope.spawn(move || self.forward(part))
                })
                .collect();
            handles.into_iter().map(|h| h.join().expect("a denoiser thread panicked")).collect()
        });
        Tensor::cat(outputs, 0)
    }

    /// Predicts the clean normalised motion.
    ///
    /// # Shapes
    /// - returns `[B, T, W]` with T ≤ `window_frames`
    pub fn forward(&self, input: DenoiserInput) -> Tensor<3> {
        let device = input.noisy.device();
        let seed = input.dropout;
        let [b, t, w] = input.noisy.dims();
        assert_eq!(
            w, self.width,
            "denoiser: input has {w} channels, the layout has {}",
            self.width
        );
        let d = self.d_model;
        let (bw, ow) = (self.body_width, self.width - self.body_width);

        let body = Tensor::cat(
            vec![
                input.noisy.clone().narrow(2, 0, bw),
                input.known.clone().narrow(2, 0, bw),
                input.known_mask.clone(),
            ],
            2,
        );
        let pos = self.frame_position.val().narrow(0, 0, t).reshape([1, t, d]).expand([b, t, d]);
        let frames = self.body_in.forward(body) + pos;
        let film_in = (ow > 0).then(|| {
            let object_channels = Tensor::cat(
                vec![input.noisy.narrow(2, bw, ow), input.known.clone().narrow(2, bw, ow)],
                2,
            );
            self.object_frames.forward(object_channels, input.locomotion_mask)
        });

        // Condition tokens.
        let step = Tensor::<2>::from_data(
            TensorData::new(step_embedding(&input.steps, d), [b, d]),
            &device,
        );
        let step = self.step_mlp_out.forward(silu(self.step_mlp_in.forward(step)));
        let keep = input.text_keep.expand([b, d]);
        let null_text = self.null_text.val().reshape([1, d]).expand([b, d]);
        let read = match (&self.intent, &self.intent_in) {
            (Some(head), Some(proj)) => Some(
                proj.forward(head.probabilities(input.text.clone()))
                    .mul_scalar(super::intent::INTENT_GAIN),
            ),
            _ => None,
        };
        let read_path = match (&self.path, &self.path_in) {
            (Some(head), Some(proj)) => Some(
                proj.forward(head.probabilities(input.text.clone()))
                    .mul_scalar(super::intent::INTENT_GAIN),
            ),
            _ => None,
        };
        let mut text = self.text_in.forward(input.text);
        for r in [read, read_path].into_iter().flatten() {
            text = text + r;
        }
        let text = text * keep.clone() + null_text * (keep.neg() + 1.0);
        let has = input.has_object.expand([b, d]);
        let no_object = self.no_object.val().reshape([1, d]).expand([b, d]);
        let object = (self.object_distances_in.forward(input.object_distances)
            + self.object_geometry_in.forward(input.object_geometry))
            * has.clone()
            + no_object * (has.neg() + 1.0);
        let object = match &self.history_in {
            // A network reads as many of the history's values as its projection has inputs
            // (three before `clip_history_since_peak`).
            Some(h) => {
                let inputs = h.weight.dims()[0];
                object + h.forward(input.history.narrow(1, 0, inputs)).mul_scalar(self.history_gain)
            }
            None => object,
        };
        let kinds = self
            .condition_type
            .val()
            .reshape([1, DenoiserConfig::CONDITION_TOKENS, d])
            .expand([b, DenoiserConfig::CONDITION_TOKENS, d]);
        // The text token after guidance's drop, for every frame (`text_film`).
        let text_frames = (!self.text_films.is_empty())
            .then(|| text.clone().reshape([b, 1, d]).expand([b, t, d]));
        let conditions = Tensor::stack::<3>(vec![step, text, object], 1) + kinds;

        let c = DenoiserConfig::CONDITION_TOKENS;
        let mut h = Tensor::cat(vec![conditions, frames], 1);
        for (i, layer) in self.layers.iter().enumerate() {
            let object_film = film_in.as_ref().zip(self.films.get(i));
            let text_film = text_frames.as_ref().zip(self.text_films.get(i));
            h = if object_film.is_none() && text_film.is_none() {
                layer.forward(h, seed)
            } else {
                let cond = h.clone().narrow(1, 0, c);
                let mut fr = h.narrow(1, c, t);
                if let Some((e, film)) = object_film {
                    fr = film.forward(fr, e.clone());
                }
                if let Some((e, film)) = text_film {
                    fr = film.forward(fr, e.clone());
                }
                layer.forward(Tensor::cat(vec![cond, fr], 1), seed)
            };
        }
        // Residual to the known frames: the head predicts the motion relative to the mean of
        // the known prefix (the start pose, or the previous window's tail), so an untrained or
        // uncertain network stays where the person is instead of jumping to the data mean.
        let known_frames = input.known_mask.clone().sum_dim(1).clamp_min(1.0); // [B, 1, 1]
        let anchor = (input.known * input.known_mask.expand([b, t, w])).sum_dim(1)
            / known_frames.expand([b, 1, w]);
        let per_frame = self.head.forward(self.norm_out.forward(h.narrow(1, c, t)));
        self.output_smoothing.apply(per_frame, self.pose_width) + anchor.expand([b, t, w])
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    pub use crate::test_support::tiny_config;

    pub fn random_input(c: &DenoiserConfig, b: usize, t: usize, device: &Device) -> DenoiserInput {
        let w = c.layout().width();
        let n =
            |shape: [usize; 3]| Tensor::<3>::random(shape, Distribution::Normal(0.0, 1.0), device);
        let n2 =
            |shape: [usize; 2]| Tensor::<2>::random(shape, Distribution::Normal(0.0, 1.0), device);
        let mut known_mask = vec![0.0f32; b * t];
        for bi in 0..b {
            known_mask[bi * t] = 1.0;
        }
        let mut loco = vec![0.0f32; b * t];
        for (i, l) in loco.iter_mut().enumerate() {
            *l = if i % 3 == 0 { 1.0 } else { 0.0 };
        }
        DenoiserInput {
            noisy: n([b, t, w]),
            steps: (0..b).map(|i| 10 * i + 1).collect(),
            known: n([b, t, w]),
            known_mask: Tensor::from_data(TensorData::new(known_mask, [b, t, 1]), device),
            locomotion_mask: Tensor::from_data(TensorData::new(loco, [b, t, 1]), device),
            text: n2([b, c.text_dim]),
            text_keep: Tensor::ones([b, 1], device),
            object_distances: n2([b, c.object_shape_dim()]),
            object_geometry: n2([b, OBJECT_GEOMETRY_DIM]),
            has_object: Tensor::ones([b, 1], device),
            history: n2([b, crate::model::clip_history::CLIP_HISTORY_DIM]),
            dropout: None,
        }
    }

    #[test]
    fn shapes_and_parameter_count() {
        let device = Device::flex();
        let c = tiny_config();
        let m = c.init(&device);
        let out = m.forward(random_input(&c, 3, 10, &device));
        assert_eq!(out.dims(), [3, 10, c.layout().width()]);
        assert!(out.into_data().try_to_vec::<f32>().unwrap().iter().all(|v| v.is_finite()));
        // The paper-sized network: ~8 layers × 0.79 M + projections.
        let p = DenoiserConfig::paper(1024, 0, (0..32).collect()).init(&device);
        let n = p.num_params();
        assert!((6_000_000..10_000_000).contains(&n), "{n}");
    }

    /// Appending hand-goal inputs with zero weights changes no output, whatever the goal is.
    #[test]
    fn appended_object_shape_inputs_start_neutral() {
        let device = Device::flex();
        let c = tiny_config();
        let m = c.init(&device);
        let input = random_input(&c, 2, 6, &device);
        let before = m.forward(input.clone());
        let grown = m.with_object_shape_inputs_appended(crate::model::config::HAND_GOAL_DIM);
        let mut with_goal = input;
        let goal = Tensor::<2>::random([2, 3], Distribution::Normal(0.0, 1.0), &device);
        with_goal.object_distances = Tensor::cat(vec![with_goal.object_distances, goal], 1);
        let after = grown.forward(with_goal);
        assert!((before - after).abs().max().into_scalar::<f32>() < 1e-6);
    }

    /// Frames are independent of batch neighbours, and a window's output does not depend on
    /// how many other windows are in the batch.
    #[test]
    fn batch_entries_are_independent() {
        let device = Device::flex();
        let c = tiny_config();
        let m = c.init(&device);
        let input = random_input(&c, 2, 6, &device);
        let both = m.forward(input.clone()).narrow(0, 0, 1);
        let first = input.windows(0, 1);
        let alone = m.forward(first);
        assert!((both - alone).abs().max().into_scalar::<f32>() < 1e-5);
    }

    /// Splitting the batch over threads computes what the whole batch does.
    #[test]
    fn forward_split_equals_forward() {
        let device = Device::flex();
        let c = tiny_config();
        let m = c.init(&device);
        let input = random_input(&c, 3, 6, &device);
        let whole = m.forward(input.clone());
        let split = m.forward_split(input, 2);
        assert!((whole - split).abs().max().into_scalar::<f32>() < 1e-5);
    }

    /// On locomotion frames the object-centric inputs do not reach the output through FiLM: the
    /// learned embedding replaces them. Once FiLM is non-trivial, changing the object channels
    /// of a locomotion frame changes nothing there, while it does on an interaction frame.
    #[test]
    fn locomotion_frames_ignore_object_channels() {
        let device = Device::flex();
        let c = DenoiserConfig { n_layers: 1, ..tiny_config() };
        let mut m = c.init(&device);
        // Make FiLM non-zero (it is initialised to the identity).
        m.films[0].scale_shift.weight = Param::from_tensor(Tensor::random(
            m.films[0].scale_shift.weight.dims(),
            Distribution::Normal(0.0, 0.3),
            &device,
        ));
        let t = 4;
        let mut input = random_input(&c, 1, t, &device);
        input.locomotion_mask =
            Tensor::from_data(TensorData::new(vec![1.0f32, 1.0, 1.0, 1.0], [1, t, 1]), &device);
        // With attention over frames every output mixes all frames, so compare with *all* frames
        // locomotion: the object-centric channels must then have no effect at all.
        let bw = c.layout().body_width();
        let ow = c.layout().object_width();
        let a = m.forward(input.clone());
        let mut changed = input.clone();
        let body = changed.noisy.clone().narrow(2, 0, bw);
        let obj = Tensor::<3>::random([1, t, ow], Distribution::Normal(0.0, 1.0), &device);
        changed.noisy = Tensor::cat(vec![body, obj.clone()], 2);
        changed.known = Tensor::cat(vec![changed.known.clone().narrow(2, 0, bw), obj], 2);
        let b = m.forward(changed.clone());
        // The body channels: object-centric outputs carry the known-prefix residual of their own
        // channels, which the loss ignores on locomotion frames.
        let body_out = |x: Tensor<3>| x.narrow(2, 0, bw);
        assert!(
            (body_out(a) - body_out(b.clone())).abs().max().into_scalar::<f32>() < 1e-5,
            "locomotion frames must not see object channels"
        );
        // Interaction frames do see them.
        let mut inter = changed.clone();
        inter.locomotion_mask = Tensor::zeros([1, t, 1], &device);
        let mut inter2 = input;
        inter2.locomotion_mask = Tensor::zeros([1, t, 1], &device);
        assert!(
            (body_out(m.forward(inter)) - body_out(m.forward(inter2)))
                .abs()
                .max()
                .into_scalar::<f32>()
                > 1e-3
        );
    }

    /// The baselines: no per-frame object channels and no FiLM; the object reaches the output
    /// only through the static token, whose width follows the scheme.
    #[test]
    fn baseline_conditionings_have_no_film_and_use_their_shape_token() {
        use crate::model::config::ObjectConditioning;
        let device = Device::flex();
        for conditioning in [ObjectConditioning::Chois, ObjectConditioning::Lingo] {
            let c = DenoiserConfig { conditioning, bps_motion_indices: vec![], ..tiny_config() };
            c.validate().unwrap();
            let m = c.init(&device);
            assert!(m.films.is_empty());
            assert_eq!(c.layout().width(), c.layout().body_width());
            assert_eq!(m.object_distances_in.weight.dims()[0], c.object_shape_dim());
            let a = random_input(&c, 2, 5, &device);
            let out = m.forward(a.clone());
            assert_eq!(out.dims(), [2, 5, c.layout().body_width()]);
            let mut b = a.clone();
            b.object_distances =
                Tensor::random([2, c.object_shape_dim()], Distribution::Normal(0.0, 1.0), &device);
            assert!(
                (m.forward(b) - out).abs().max().into_scalar::<f32>() > 1e-4,
                "{conditioning:?}: the shape token must matter"
            );
        }
        assert_eq!(
            DenoiserConfig { conditioning: ObjectConditioning::Lingo, ..tiny_config() }
                .object_shape_dim(),
            crate::model::object_condition::LINGO_CONDITION_DIM
        );
    }

    #[test]
    fn null_text_replaces_text_when_dropped() {
        let device = Device::flex();
        let c = tiny_config();
        let m = c.init(&device);
        let mut a = random_input(&c, 1, 5, &device);
        a.text_keep = Tensor::zeros([1, 1], &device);
        let mut b = a.clone();
        b.text = Tensor::random([1, c.text_dim], Distribution::Normal(0.0, 5.0), &device);
        assert!(
            (m.forward(a.clone()) - m.forward(b.clone())).abs().max().into_scalar::<f32>() < 1e-6
        );
        a.text_keep = Tensor::ones([1, 1], &device);
        b.text_keep = Tensor::ones([1, 1], &device);
        assert!((m.forward(a) - m.forward(b)).abs().max().into_scalar::<f32>() > 1e-4);
    }

    #[test]
    fn step_embedding_is_bounded_and_distinct() {
        let e = step_embedding(&[0, 1, 999], 16);
        assert_eq!(e.len(), 48);
        assert!(e.iter().all(|v| v.abs() <= 1.0));
        assert_ne!(&e[0..16], &e[16..32]);
    }

    /// Switching the clip history on changes nothing until training moves its weights, and a
    /// history projection that is trained does read the history.
    #[test]
    fn the_clip_history_starts_silent_and_then_matters() {
        let device = Device::flex();
        let c = tiny_config();
        let parent = c.init(&device);
        let input = random_input(&c, 2, 12, &device);
        let before = parent.forward(input.clone()).into_data().try_to_vec::<f32>().unwrap();
        let mut child = parent.with_clip_history(1.0);
        let after = child.forward(input.clone()).into_data().try_to_vec::<f32>().unwrap();
        assert_eq!(before, after);
        let h = child.history_in.as_mut().unwrap();
        // Random, not constant, weights: a constant shift of the token is what a layer norm
        // takes out again.
        h.weight = burn::module::Param::from_tensor(Tensor::random(
            h.weight.val().dims(),
            Distribution::Normal(0.0, 1.0),
            &device,
        ));
        let moved = child.forward(input.clone()).into_data().try_to_vec::<f32>().unwrap();
        let diff = before.iter().zip(&moved).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
        assert!(diff > 1e-3, "a trained history projection must matter (diff {diff})");
        // A new gain with the weights divided by it computes the same network (to rounding),
        // while the gain alone, on the same weights, does not.
        let g = |d: &Denoiser| d.forward(input.clone()).into_data().try_to_vec::<f32>().unwrap();
        let rescaled = child.clone().with_clip_history_gain(10.0);
        assert_eq!(rescaled.history_gain, 10.0);
        let diff = moved.iter().zip(g(&rescaled)).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
        assert!(diff < 1e-4, "rescaled history differs by {diff}");
        let mut louder = child;
        louder.history_gain = 10.0;
        let diff = moved.iter().zip(g(&louder)).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
        assert!(diff > 1e-3, "the gain must scale the history's effect (diff {diff})");
    }

    /// The time since the peak (the history's fourth value) is read only by a network with
    /// `clip_history_since_peak`: a three-input network ignores it, one grown from it computes
    /// what it did until its new weights move, and a fresh one is built with four inputs.
    #[test]
    fn the_time_since_the_peak_is_read_only_when_switched_on() {
        use crate::model::clip_history::{BASE_HISTORY_INPUTS, CLIP_HISTORY_DIM};
        let device = Device::flex();
        let c = DenoiserConfig { clip_history: true, clip_history_gain: 3.0, ..tiny_config() };
        let mut parent = c.init(&device);
        let h = parent.history_in.as_mut().unwrap();
        assert_eq!(h.weight.dims()[0], BASE_HISTORY_INPUTS);
        h.weight = burn::module::Param::from_tensor(Tensor::random(
            h.weight.val().dims(),
            Distribution::Normal(0.0, 1.0),
            &device,
        ));
        let input = random_input(&c, 2, 12, &device);
        let g =
            |d: &Denoiser, x: DenoiserInput| d.forward(x).into_data().try_to_vec::<f32>().unwrap();
        let base = g(&parent, input.clone());
        // The fourth value changed: the three-input network does not see it.
        let mut later = input.clone();
        let cols: Vec<Tensor<2>> = vec![
            input.history.clone().narrow(1, 0, BASE_HISTORY_INPUTS),
            Tensor::ones([2, 1], &device) * 5.0,
        ];
        later.history = Tensor::cat(cols, 1);
        assert_eq!(base, g(&parent, later.clone()));
        let mut child = parent.with_history_since_peak();
        assert_eq!(child.history_in.as_ref().unwrap().weight.dims()[0], CLIP_HISTORY_DIM);
        assert_eq!(base, g(&child, later.clone()));
        let h = child.history_in.as_mut().unwrap();
        h.weight = burn::module::Param::from_tensor(Tensor::random(
            h.weight.val().dims(),
            Distribution::Normal(0.0, 1.0),
            &device,
        ));
        let a = g(&child, input);
        let diff = a.iter().zip(g(&child, later)).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max);
        assert!(diff > 1e-3, "a trained fourth input must matter (diff {diff})");
        let fresh = DenoiserConfig { clip_history_since_peak: true, ..c }.init(&device);
        assert_eq!(fresh.history_in.unwrap().weight.dims()[0], CLIP_HISTORY_DIM);
    }

    /// FiLM from the text starts as the identity; trained, it makes the output follow the
    /// sentence on every frame, and guidance's dropped text (the null token) reaches it too.
    #[test]
    fn the_text_film_starts_silent_and_then_follows_the_text() {
        let device = Device::flex();
        let c = tiny_config();
        let parent = c.init(&device);
        let input = random_input(&c, 2, 12, &device);
        let out =
            |m: &Denoiser, i: DenoiserInput| m.forward(i).into_data().try_to_vec::<f32>().unwrap();
        let before = out(&parent, input.clone());
        let mut child = parent.with_text_film();
        assert_eq!(child.text_films.len(), c.n_layers);
        assert_eq!(before, out(&child, input.clone()));
        for film in child.text_films.iter_mut() {
            film.scale_shift.weight = Param::from_tensor(Tensor::random(
                film.scale_shift.weight.dims(),
                Distribution::Normal(0.0, 0.5),
                &device,
            ));
        }
        let trained = out(&child, input.clone());
        let other_text = DenoiserInput {
            text: Tensor::random(input.text.dims(), Distribution::Normal(0.0, 1.0), &device),
            ..input.clone()
        };
        let moved = out(&child, other_text.clone());
        let diff = trained.iter().zip(&moved).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
        assert!(diff > 1e-3, "another sentence must change the frames (diff {diff})");
        // With the text dropped (guidance's unconditional pass) the sentence no longer matters.
        let dropped = |i: DenoiserInput| DenoiserInput { text_keep: i.text_keep.zeros_like(), ..i };
        assert_eq!(out(&child, dropped(input)), out(&child, dropped(other_text)));
        // A config with it on builds the films; one saved without it reads as off.
        assert_eq!(
            DenoiserConfig { text_film: true, ..c.clone() }.init(&device).text_films.len(),
            2
        );
        let json = serde_json::to_value(&c).unwrap();
        assert!(json.get("text_film").is_none());
    }

    /// Switching the intent head on changes nothing until its projection is trained; then the
    /// reading matters only where the text is kept (classifier-free guidance drops it with the
    /// text).
    #[test]
    fn the_intent_starts_silent_and_then_follows_the_text() {
        let device = Device::flex();
        let c = tiny_config();
        let parent = c.init(&device);
        let mut input = random_input(&c, 2, 12, &device);
        let before = parent.forward(input.clone()).into_data().try_to_vec::<f32>().unwrap();
        let mut child = parent.with_intent(c.text_dim);
        let after = child.forward(input.clone()).into_data().try_to_vec::<f32>().unwrap();
        assert_eq!(before, after);
        let ones = |w: &Param<Tensor<2>>| Param::from_tensor(Tensor::ones(w.val().dims(), &device));
        let head = child.intent.as_mut().unwrap();
        head.action.weight = Param::from_tensor(Tensor::random(
            head.action.weight.val().dims(),
            Distribution::Normal(0.0, 1.0),
            &device,
        ));
        let proj = child.intent_in.as_mut().unwrap();
        proj.weight = ones(&proj.weight);
        let moved = child.forward(input.clone()).into_data().try_to_vec::<f32>().unwrap();
        assert_ne!(before, moved);
        // With the text dropped, the reading is dropped too: the same output as without it.
        input.text_keep = Tensor::zeros([2, 1], &device);
        let dropped = child.forward(input.clone()).into_data().try_to_vec::<f32>().unwrap();
        child.intent_in = Some(intent_projection(c.d_model, &device));
        let silent = child.forward(input).into_data().try_to_vec::<f32>().unwrap();
        assert_eq!(dropped, silent);
    }

    /// The path head likewise: silent when switched on, read once its classifier and projection
    /// are non-zero, dropped with the text; and its config needs the intent head.
    #[test]
    fn the_path_head_starts_silent_and_then_follows_the_text() {
        let device = Device::flex();
        let c = DenoiserConfig { intent: true, ..tiny_config() };
        let parent = c.init(&device);
        let mut input = random_input(&c, 2, 12, &device);
        let out = |m: &Denoiser, i: &DenoiserInput| {
            m.forward(i.clone()).into_data().try_to_vec::<f32>().unwrap()
        };
        let before = out(&parent, &input);
        let mut child = parent.with_path_intent(c.text_dim);
        assert_eq!(before, out(&child, &input));
        let head = child.path.as_mut().unwrap();
        head.classes.weight = Param::from_tensor(Tensor::random(
            head.classes.weight.val().dims(),
            Distribution::Normal(0.0, 1.0),
            &device,
        ));
        let proj = child.path_in.as_mut().unwrap();
        proj.weight = Param::from_tensor(Tensor::ones(proj.weight.val().dims(), &device));
        assert_ne!(before, out(&child, &input));
        input.text_keep = Tensor::zeros([2, 1], &device);
        let dropped = out(&child, &input);
        child.path_in = Some(zero_projection(PATH_DIM, c.d_model, &device));
        assert_eq!(dropped, out(&child, &input));
        let p = child.path_probabilities(input.text.clone()).unwrap();
        assert_eq!(p.dims(), [2, PATH_DIM]);
        // A config with a path head but no intent head is refused; a grown one initialises alike.
        let lone = DenoiserConfig { intent: false, path_intent: true, ..tiny_config() };
        assert!(lone.validate().unwrap_err().to_string().contains("path_intent"));
        let grown = DenoiserConfig { path_intent: true, ..c };
        assert!(grown.init(&device).path.is_some());
        let json = serde_json::to_value(&grown).unwrap();
        assert_eq!(json["path_intent"], true);
        assert!(serde_json::to_value(tiny_config()).unwrap().get("path_intent").is_none());
    }
}
