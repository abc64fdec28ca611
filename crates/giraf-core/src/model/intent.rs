//! The intent head: what the sentence asks for, read by the network from the sentence embedding
//! and handed to the denoiser as a clean, low-dimensional condition.
//!
//! Why it exists: "walk up to the fridge and stop" and "walk up to the fridge and open it" lie
//! close together in MiniLM's space (same scene words, one verb apart), and a denoiser that
//! reads the 384 values through one linear layer learned to ignore the difference as training
//! went on — stages 12 and 13 lost the text → task link while their validation loss improved
//! (docs/training.md). The head is a linear classifier over the embedding, fitted to the
//! corpus's own labels (`train::intent_fit`), whose class probabilities reach the text token
//! through a projection that starts at zero. No keyword rule decides anything: the classifier
//! is part of the network, learned from the sentences, and its readout is shown for what it is
//! (`IntentReading`), so a user can see how the model understood a prompt.
//!
//! ```text
//! probabilities = [softmax(action logits) (6: INTENT_ACTIONS), softmax(hand logits) (4: INTENT_HANDS)]
//! ```
use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::tensor::activation::softmax;
use burn::tensor::{Device, Tensor};

use crate::data::sequence::{Action, HandUse};

/// The action classes, in the order of the head's first outputs.
pub const INTENT_ACTIONS: [Action; 6] = [
    Action::Locomotion,
    Action::Open,
    Action::Close,
    Action::OpenClose,
    Action::TakeOut,
    Action::PutIn,
];
/// The hand classes, in the order of the head's last outputs.
pub const INTENT_HANDS: [HandUse; 4] =
    [HandUse::Left, HandUse::Right, HandUse::Both, HandUse::None];
/// Width of the probabilities the denoiser gets.
pub const INTENT_DIM: usize = INTENT_ACTIONS.len() + INTENT_HANDS.len();
/// The projection's output is scaled by this. It starts at zero (a grown network is its
/// parent until trained), and Adam moves each weight by about the learning rate per step, so at
/// the fine-tuning rates (6e-5) an unscaled projection needed thousands of steps to reach the
/// size of the text token it is added to: stages 14a and 14b still ignored the reading at step
/// 2,250 (docs/training.md). The gain makes its weights move ten times as fast, nothing else.
pub const INTENT_GAIN: f32 = 10.0;

/// Index of `action` in [`INTENT_ACTIONS`].
pub fn action_index(action: Action) -> usize {
    INTENT_ACTIONS.iter().position(|&a| a == action).expect("every action is a class")
}

/// Index of `hands` in [`INTENT_HANDS`].
pub fn hand_index(hands: HandUse) -> usize {
    INTENT_HANDS.iter().position(|&h| h == hands).expect("every hand use is a class")
}

#[derive(Module, Debug)]
pub struct IntentHead {
    pub action: Linear,
    pub hands: Linear,
}

impl IntentHead {
    pub fn new(text_dim: usize, device: &Device) -> Self {
        let zeros = |n| {
            LinearConfig::new(text_dim, n)
                .with_initializer(burn::nn::Initializer::Zeros)
                .init(device)
        };
        // Zero weights: uniform probabilities until fitted.
        Self { action: zeros(INTENT_ACTIONS.len()), hands: zeros(INTENT_HANDS.len()) }
    }

    /// The action and hand logits of sentence embeddings `[B, text_dim]`: `([B, 6], [B, 4])`.
    pub fn logits(&self, text: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
        (self.action.forward(text.clone()), self.hands.forward(text))
    }

    /// The class probabilities of the module doc: `[B, INTENT_DIM]`. Detached: the denoiser's
    /// loss does not move the classifier (it is fitted to the labels alone, so what it reads
    /// out stays a classification a person can check).
    pub fn probabilities(&self, text: Tensor<2>) -> Tensor<2> {
        let (a, h) = self.logits(text.detach());
        Tensor::cat(vec![softmax(a, 1), softmax(h, 1)], 1).detach()
    }
}

/// The index and value of the largest of `v` (the first on a tie; `(0, -inf)` when empty).
pub fn argmax(v: &[f32]) -> (usize, f32) {
    v.iter()
        .copied()
        .enumerate()
        .fold((0, f32::NEG_INFINITY), |b, (i, x)| if x > b.1 { (i, x) } else { b })
}

/// How the network read one sentence: the most probable action and hand, with their
/// probabilities (all of them in `action_probabilities` / `hand_probabilities`, in the order of
/// [`INTENT_ACTIONS`] / [`INTENT_HANDS`]).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct IntentReading {
    pub action: Action,
    pub action_probability: f32,
    pub hands: HandUse,
    pub hand_probability: f32,
    pub action_probabilities: Vec<f32>,
    pub hand_probabilities: Vec<f32>,
}

impl IntentReading {
    /// Reads one row of [`IntentHead::probabilities`] (`INTENT_DIM` values).
    pub fn from_probabilities(p: &[f32]) -> Self {
        assert_eq!(p.len(), INTENT_DIM, "intent probabilities have {INTENT_DIM} values");
        let (a, h) = p.split_at(INTENT_ACTIONS.len());
        let ((ai, ap), (hi, hp)) = (argmax(a), argmax(h));
        Self {
            action: INTENT_ACTIONS[ai],
            action_probability: ap,
            hands: INTENT_HANDS[hi],
            hand_probability: hp,
            action_probabilities: a.to_vec(),
            hand_probabilities: h.to_vec(),
        }
    }

    /// "open_close 0.93 · left 0.71".
    pub fn summary(&self) -> String {
        format!(
            "{} {:.2} · {} {:.2}",
            self.action.name(),
            self.action_probability,
            self.hands.name(),
            self.hand_probability
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::TensorData;

    #[test]
    fn an_unfitted_head_is_uniform_and_a_reading_picks_the_largest() {
        let device = Device::flex();
        let head = IntentHead::new(5, &device);
        let p = head
            .probabilities(Tensor::from_data(TensorData::new(vec![0.3f32; 10], [2, 5]), &device))
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        assert_eq!(p.len(), 2 * INTENT_DIM);
        for (i, v) in p.iter().enumerate() {
            let want = if i % INTENT_DIM < 6 { 1.0 / 6.0 } else { 0.25 };
            assert!((v - want).abs() < 1e-6, "{i}: {v}");
        }
        let r = IntentReading::from_probabilities(&[
            0.05, 0.1, 0.6, 0.1, 0.1, 0.05, 0.2, 0.7, 0.05, 0.05,
        ]);
        assert_eq!((r.action, r.hands), (Action::Close, HandUse::Right));
        assert_eq!(r.summary(), "close 0.60 · right 0.70");
    }

    #[test]
    fn every_class_has_an_index() {
        for (i, &a) in INTENT_ACTIONS.iter().enumerate() {
            assert_eq!(action_index(a), i);
        }
        for a in Action::all() {
            assert_eq!(INTENT_ACTIONS[action_index(a)], a);
        }
        for (i, &h) in INTENT_HANDS.iter().enumerate() {
            assert_eq!(hand_index(h), i);
        }
    }
}
