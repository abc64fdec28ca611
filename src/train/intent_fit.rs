//! Fits the intent head (`model::intent`) to the corpus's sentences before the denoiser trains.
//!
//! Each distinct training sentence gets as targets the share of its sequences with each action
//! and each hand use: a sentence that names no hand ("a person opens the washer") is used with
//! either hand in the corpus and so learns the corpus's mix, not a guess. The fit is a soft
//! cross-entropy, each action class weighted alike, with an L2 penalty (the sentences are few and templated; the penalty keeps the
//! classifier from leaning on one template word, which is what lets it read wordings it never
//! saw). Full batch, Adam, a few hundred steps: seconds on a CPU.
use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::activation::log_softmax;
use burn::tensor::{Device, Tensor, TensorData};

use crate::data::sequence::{Action, HandUse};
use crate::error::{Error, Result};
use crate::model::intent::{
    action_index, argmax, hand_index, IntentHead, INTENT_ACTIONS, INTENT_HANDS,
};
#[cfg(test)]
use crate::model::path_intent::PATH_CLASSES;
use crate::model::path_intent::{PathClass, PathHead, PATH_DIM};

/// Adam steps of the fit.
pub const FIT_STEPS: usize = 400;
/// Adam's learning rate for the fit.
pub const FIT_LEARNING_RATE: f64 = 0.05;
/// Weight of the squared-weight penalty (per weight, summed).
pub const FIT_L2: f32 = 1e-4;

/// One distinct sentence's embedding and target distributions.
pub struct LabelledSentence {
    pub embedding: Vec<f32>,
    /// Share of the sentence's sequences per action (order of `INTENT_ACTIONS`).
    pub actions: [f32; INTENT_ACTIONS.len()],
    /// Share per hand use (order of `INTENT_HANDS`).
    pub hands: [f32; INTENT_HANDS.len()],
}

/// Groups `(text index, action, hands)` of sequences into one labelled sentence per text index
/// (`embeddings[i]` is text `i`'s); texts no sequence uses are left out.
pub fn label_sentences(
    sequences: impl IntoIterator<Item = (usize, Action, HandUse)>,
    embeddings: &[Vec<f32>],
) -> Vec<LabelledSentence> {
    let mut counts =
        vec![([0f32; INTENT_ACTIONS.len()], [0f32; INTENT_HANDS.len()]); embeddings.len()];
    for (text, action, hands) in sequences {
        counts[text].0[action_index(action)] += 1.0;
        counts[text].1[hand_index(hands)] += 1.0;
    }
    counts
        .into_iter()
        .zip(embeddings)
        .filter(|((a, _), _)| a.iter().sum::<f32>() > 0.0)
        .map(|((mut a, mut h), e)| {
            let (sa, sh) = (a.iter().sum::<f32>(), h.iter().sum::<f32>());
            a.iter_mut().for_each(|v| *v /= sa);
            h.iter_mut().for_each(|v| *v /= sh);
            LabelledSentence { embedding: e.clone(), actions: a, hands: h }
        })
        .collect()
}

/// How well a head reads labelled sentences: the share whose most probable action (hand use)
/// is their most frequent one. Hand accuracy counts only sentences with one clear hand use
/// (a share above one half), since an unnamed hand has no right answer.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct IntentAccuracy {
    pub sentences: usize,
    pub action: f32,
    pub hands: f32,
}

pub fn accuracy(head: &IntentHead, sentences: &[LabelledSentence]) -> Result<IntentAccuracy> {
    if sentences.is_empty() {
        return Ok(IntentAccuracy { sentences: 0, action: f32::NAN, hands: f32::NAN });
    }
    let device = head.action.weight.val().device();
    let x = embedding_rows(sentences.iter().map(|s| s.embedding.as_slice()), "intent", &device)?;
    let p = head.probabilities(x);
    let p = p
        .into_data()
        .try_to_vec::<f32>()
        .map_err(|e| Error::invalid(format!("intent probabilities: {e:?}")))?;
    let (mut action_ok, mut hand_ok, mut hand_n) = (0usize, 0usize, 0usize);
    for (s, row) in sentences.iter().zip(p.chunks_exact(crate::model::intent::INTENT_DIM)) {
        let (pa, ph) = row.split_at(INTENT_ACTIONS.len());
        action_ok += usize::from(argmax(pa).0 == argmax(&s.actions).0);
        let (want, share) = argmax(&s.hands);
        if share > 0.5 {
            hand_n += 1;
            hand_ok += usize::from(argmax(ph).0 == want);
        }
    }
    Ok(IntentAccuracy {
        sentences: sentences.len(),
        action: action_ok as f32 / sentences.len() as f32,
        hands: if hand_n == 0 { f32::NAN } else { hand_ok as f32 / hand_n as f32 },
    })
}

/// The fit's design matrix, one sentence embedding per row.
fn embedding_rows<'a>(
    rows: impl ExactSizeIterator<Item = &'a [f32]>,
    what: &str,
    device: &Device,
) -> Result<Tensor<2>> {
    let n = rows.len();
    let mut flat = Vec::new();
    let mut dim = None;
    for row in rows {
        if *dim.get_or_insert(row.len()) != row.len() {
            return Err(Error::invalid(format!("{what} fit: sentence embeddings differ in width")));
        }
        flat.extend_from_slice(row);
    }
    Ok(Tensor::from_data(TensorData::new(flat, [n, dim.unwrap_or(0)]), device))
}

/// `[n, k]` soft targets, one row per sentence.
fn target_rows(
    rows: impl Iterator<Item = Vec<f32>>,
    n: usize,
    k: usize,
    device: &Device,
) -> Tensor<2> {
    let flat: Vec<f32> = rows.flatten().collect();
    Tensor::from_data(TensorData::new(flat, [n, k]), device)
}

/// `[n, 1]` loss weights under which every class present weighs the same, however many
/// distinct sentences it has: scene locomotion writes far more of them (gait × kind × object)
/// than a take-out does, and task sentences outnumber any one walking kind; unweighted, the
/// heads learned "an imperative sentence is locomotion".
fn class_balance(classes: &[usize], k: usize, device: &Device) -> Tensor<2> {
    let mut per_class = vec![0usize; k];
    classes.iter().for_each(|&c| per_class[c] += 1);
    let present = per_class.iter().filter(|&&c| c > 0).count() as f32;
    let weights: Vec<f32> =
        classes.iter().map(|&c| 1.0 / (present * per_class[c] as f32)).collect();
    Tensor::from_data(TensorData::new(weights, [classes.len(), 1]), device)
}

/// Weighted soft cross-entropy of `logits` against the target shares.
fn soft_cross_entropy(logits: Tensor<2>, targets: Tensor<2>, weights: Tensor<2>) -> Tensor<1> {
    (log_softmax(logits, 1) * targets).sum_dim(1).mul(weights).sum().neg()
}

/// [`FIT_STEPS`] full-batch Adam steps at [`FIT_LEARNING_RATE`] on `loss(head)`.
fn descend<M: Module>(mut head: M, loss: impl Fn(&M) -> Tensor<1>) -> M {
    let mut optim = AdamConfig::new().init();
    for _ in 0..FIT_STEPS {
        let grads = GradientsParams::from_grads(loss(&head).backward(), &head);
        head = optim.step(FIT_LEARNING_RATE, head, grads);
    }
    head
}

/// Fits a head to `sentences` on `device` (without autodiff; the fit wraps it). The result
/// lives on the autodiff device (a training network's); `Module::valid` gives the plain one.
pub fn fit(sentences: &[LabelledSentence], device: &Device) -> Result<IntentHead> {
    if sentences.is_empty() {
        return Err(Error::invalid("intent fit: no labelled sentences"));
    }
    let ad = device.clone().autodiff();
    let n = sentences.len();
    let x = embedding_rows(sentences.iter().map(|s| s.embedding.as_slice()), "intent", &ad)?;
    let classes: Vec<usize> = sentences.iter().map(|s| argmax(&s.actions).0).collect();
    let w = class_balance(&classes, INTENT_ACTIONS.len(), &ad);
    let ta =
        target_rows(sentences.iter().map(|s| s.actions.to_vec()), n, INTENT_ACTIONS.len(), &ad);
    let th = target_rows(sentences.iter().map(|s| s.hands.to_vec()), n, INTENT_HANDS.len(), &ad);
    let head = IntentHead::new(x.dims()[1], &ad);
    Ok(descend(head, |head| {
        let (la, lh) = head.logits(x.clone());
        let l2 = head.action.weight.val().powi_scalar(2).sum()
            + head.hands.weight.val().powi_scalar(2).sum();
        soft_cross_entropy(la, ta.clone(), w.clone())
            + soft_cross_entropy(lh, th.clone(), w.clone())
            + l2 * FIT_L2
    }))
}

/// One distinct sentence's embedding and its share of sequences per path class (order of
/// `PATH_CLASSES`).
pub struct PathSentence {
    pub embedding: Vec<f32>,
    pub paths: [f32; PATH_DIM],
}

/// Groups `(text index, path)` of sequences into one labelled sentence per text index; clips
/// with no known path and texts no clip uses are left out.
pub fn label_paths(
    sequences: impl IntoIterator<Item = (usize, Option<PathClass>)>,
    embeddings: &[Vec<f32>],
) -> Vec<PathSentence> {
    let mut counts = vec![[0f32; PATH_DIM]; embeddings.len()];
    for (text, path) in sequences {
        if let Some(p) = path {
            counts[text][p.index()] += 1.0;
        }
    }
    counts
        .into_iter()
        .zip(embeddings)
        .filter(|(c, _)| c.iter().sum::<f32>() > 0.0)
        .map(|(mut c, e)| {
            let n = c.iter().sum::<f32>();
            c.iter_mut().for_each(|v| *v /= n);
            PathSentence { embedding: e.clone(), paths: c }
        })
        .collect()
}

/// Fits a path head as [`fit`] fits the intent head: soft cross-entropy, every class weighted
/// alike, L2 [`FIT_L2`].
pub fn fit_path(sentences: &[PathSentence], device: &Device) -> Result<PathHead> {
    if sentences.is_empty() {
        return Err(Error::invalid("path fit: no labelled sentences"));
    }
    let ad = device.clone().autodiff();
    let n = sentences.len();
    let x = embedding_rows(sentences.iter().map(|s| s.embedding.as_slice()), "path", &ad)?;
    let classes: Vec<usize> = sentences.iter().map(|s| argmax(&s.paths).0).collect();
    let w = class_balance(&classes, PATH_DIM, &ad);
    let t = target_rows(sentences.iter().map(|s| s.paths.to_vec()), n, PATH_DIM, &ad);
    let head = PathHead::new(x.dims()[1], &ad);
    Ok(descend(head, |head| {
        soft_cross_entropy(head.logits(x.clone()), t.clone(), w.clone())
            + head.classes.weight.val().powi_scalar(2).sum() * FIT_L2
    }))
}

/// The share of `sentences` whose most probable path is their most frequent one.
pub fn path_accuracy(head: &PathHead, sentences: &[PathSentence]) -> Result<f32> {
    if sentences.is_empty() {
        return Ok(f32::NAN);
    }
    let device = head.classes.weight.val().device();
    let x = embedding_rows(sentences.iter().map(|s| s.embedding.as_slice()), "path", &device)?;
    let p = head
        .probabilities(x)
        .into_data()
        .try_to_vec::<f32>()
        .map_err(|e| Error::invalid(format!("path probabilities: {e:?}")))?;
    let right = sentences
        .iter()
        .zip(p.chunks_exact(PATH_DIM))
        .filter(|(s, row)| argmax(row).0 == argmax(&s.paths).0)
        .count();
    Ok(right as f32 / sentences.len() as f32)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Path classes as directions in a 12-wide space: the fit reads held-out points, and the
    /// unfitted head does not.
    #[test]
    fn the_path_fit_reads_held_out_points() {
        let toy = |n_per: usize, seed: u64| {
            let mut rng = crate::rng::SplitMix64::new(seed);
            let mut out = Vec::new();
            for c in PATH_CLASSES {
                for _ in 0..n_per {
                    let mut e = vec![0f32; 12];
                    e[c.index()] = 1.0;
                    e.iter_mut().for_each(|v| *v += 0.1 * rng.normal());
                    let mut paths = [0.0; PATH_DIM];
                    paths[c.index()] = 1.0;
                    out.push(PathSentence { embedding: e, paths });
                }
            }
            out
        };
        let device = Device::flex();
        let head = fit_path(&toy(10, 3), &device).unwrap();
        let acc = path_accuracy(&head, &toy(5, 4)).unwrap();
        assert!(acc > 0.97, "{acc}");
        assert!(path_accuracy(&PathHead::new(12, &device), &toy(5, 4)).unwrap() < 0.5);
        let labelled = label_paths(
            [(0, Some(PathClass::Past)), (0, Some(PathClass::Stop)), (1, None), (0, None)],
            &[vec![1.0], vec![2.0]],
        );
        assert_eq!(labelled.len(), 1, "text 1 has no known path");
        assert_eq!(labelled[0].paths[PathClass::Past.index()], 0.5);
    }

    /// Sentences as points: each class owns a direction, with a little spread.
    fn toy(n_per: usize, seed: u64) -> Vec<LabelledSentence> {
        let mut rng = crate::rng::SplitMix64::new(seed);
        let mut out = Vec::new();
        for (ai, &a) in INTENT_ACTIONS.iter().enumerate() {
            for k in 0..n_per {
                let h = INTENT_HANDS[(ai + k) % INTENT_HANDS.len()];
                let mut e = vec![0f32; 16];
                e[ai] = 1.0;
                e[8 + hand_index(h)] = 1.0;
                for v in &mut e {
                    *v += 0.1 * rng.normal();
                }
                let mut actions = [0.0; 6];
                actions[action_index(a)] = 1.0;
                let mut hands = [0.0; 4];
                hands[hand_index(h)] = 1.0;
                out.push(LabelledSentence { embedding: e, actions, hands });
            }
        }
        out
    }

    #[test]
    fn the_fit_reads_held_out_points_of_separable_classes() {
        let device = Device::flex();
        let head = fit(&toy(12, 1), &device).unwrap();
        let acc = accuracy(&head, &toy(6, 2)).unwrap();
        assert_eq!(acc.sentences, 36);
        assert!(acc.action > 0.97 && acc.hands > 0.97, "{acc:?}");
        let untrained = accuracy(&IntentHead::new(16, &device), &toy(6, 2)).unwrap();
        assert!(untrained.action < 0.5, "{untrained:?}");
    }

    #[test]
    fn targets_are_the_shares_of_each_sentences_sequences() {
        let e = vec![vec![1.0, 0.0], vec![0.0, 1.0], vec![0.5, 0.5]];
        let s = label_sentences(
            [
                (0, Action::Open, HandUse::Left),
                (0, Action::Open, HandUse::Right),
                (0, Action::Close, HandUse::Right),
                (1, Action::Locomotion, HandUse::None),
            ],
            &e,
        );
        assert_eq!(s.len(), 2, "text 2 has no sequence");
        assert_eq!(s[0].actions[action_index(Action::Open)], 2.0 / 3.0);
        assert_eq!(s[0].hands[hand_index(HandUse::Right)], 2.0 / 3.0);
        assert_eq!(s[1].actions[action_index(Action::Locomotion)], 1.0);
    }
}
