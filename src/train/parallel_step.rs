//! One training step's loss and gradients, with the batch split over threads.
//!
//! burn's CPU device runs every op on the calling thread, so a step on one thread leaves the
//! second core idle. Here each thread assembles its contiguous part of the batch (its windows'
//! noise, steps and prefixes come from per-window generators, `WindowDataset::batch`), runs
//! forward and backward on its own autodiff graph, and the gradients are summed in a fixed
//! order. Two things make the parts add up to the whole batch exactly (up to float rounding):
//! every part divides by the whole batch's frame counts (`train::loss::FrameCounts`), and the
//! dropout masks are a function of the window's index in the whole batch (`model::dropout`).
//! The thread count is therefore not part of the run's config: resuming with another count
//! changes the result by float noise only, and the same count reproduces it bit for bit.
use burn::module::{Module, ModuleMapper, ModuleVisitor, Param};
use burn::optim::GradientsParams;
use burn::tensor::{Device, Tensor};

use super::dataset::{BatchOptions, WindowDataset, WindowRef};
use super::loss::{x0_loss, LossWeights};
use crate::diffusion::NoiseSchedule;
use crate::model::denoiser::Denoiser;
use crate::model::dropout::DropoutSeed;

/// What one step needs besides the model.
pub struct StepInputs<'a> {
    pub dataset: &'a WindowDataset,
    pub windows: &'a [WindowRef],
    /// Seeds the windows' noise, diffusion steps, prefixes and text dropout.
    pub batch_seed: u64,
    /// Seeds the dropout masks.
    pub dropout_seed: u64,
    pub options: &'a BatchOptions<'a>,
    pub schedule: &'a NoiseSchedule,
    pub loss: &'a LossWeights,
}

/// Gives every parameter a fresh autodiff leaf (same `ParamId`, same values). burn merges
/// graphs that share a node into one mutex-guarded graph, so two threads differentiating
/// through the same parameter tensors would run one after the other.
struct FreshLeaves;

impl ModuleMapper for FreshLeaves {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let (id, tensor, mapper) = param.consume();
        Param::from_mapped_value(id, tensor.detach().require_grad(), mapper)
    }
}

/// Adds `from`'s gradient of each parameter into `into`.
struct AddGradients<'a> {
    into: &'a mut GradientsParams,
    from: &'a mut GradientsParams,
}

impl ModuleVisitor for AddGradients<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if let Some(g) = self.from.remove::<D>(param.id) {
            let sum = match self.into.remove::<D>(param.id) {
                Some(acc) => acc + g,
                None => g,
            };
            self.into.register(param.id, sum);
        }
    }
}

/// Contiguous parts of `n` windows for `threads` threads (at most one part per window).
pub fn split_batch(n: usize, threads: usize) -> Vec<std::ops::Range<usize>> {
    let parts = threads.clamp(1, n.max(1));
    (0..parts).map(|p| (p * n / parts)..((p + 1) * n / parts)).filter(|r| !r.is_empty()).collect()
}

fn part_gradients(
    model: &Denoiser,
    inputs: &StepInputs,
    range: std::ops::Range<usize>,
    device: &Device,
) -> (GradientsParams, f64) {
    let ds = inputs.dataset;
    let config = inputs.options.config;
    let local = model.clone().map(&mut FreshLeaves);
    let mut hb =
        ds.batch(&inputs.windows[range.clone()], range.start, inputs.batch_seed, inputs.options);
    hb.counts = ds.frame_counts(inputs.windows);
    let mut batch =
        hb.to_device(inputs.schedule, config.text_dim, config.object_shape_dim(), device);
    batch.input.dropout =
        Some(DropoutSeed { seed: inputs.dropout_seed, first_window: range.start });
    let pred = local.forward(batch.input);
    let (loss, _) = x0_loss(&config.layout(), inputs.loss, pred, batch.target, &batch.masks);
    let value = loss.clone().into_scalar::<f32>() as f64;
    (GradientsParams::from_grads(loss.backward(), &local), value)
}

/// The whole batch's loss and the gradients of every parameter of `model` (on an autodiff
/// `device`), computed on `threads` threads.
pub fn step_gradients(
    model: &Denoiser,
    inputs: &StepInputs,
    threads: usize,
    device: &Device,
) -> (GradientsParams, f64) {
    let parts = split_batch(inputs.windows.len(), threads);
    let results: Vec<(GradientsParams, f64)> = if parts.len() == 1 {
        vec![part_gradients(model, inputs, parts[0].clone(), device)]
    } else {
        std::thread::scope(|scope| {
            let handles: Vec<_> = parts
                .iter()
                .map(|r| {
                    let (local, range) = (model.clone(), r.clone());
                    scope.spawn(move || part_gradients(&local, inputs, range, device))
                })
                .collect();
            handles.into_iter().map(|h| h.join().expect("a training thread panicked")).collect()
        })
    };
    let mut iter = results.into_iter();
    let (mut total, mut loss) = iter.next().expect("at least one part");
    for (mut g, l) in iter {
        model.visit(&mut AddGradients { into: &mut total, from: &mut g });
        loss += l;
    }
    (total, loss)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_covers_the_batch_in_order() {
        assert_eq!(split_batch(32, 2), vec![0..16, 16..32]);
        assert_eq!(split_batch(5, 3), vec![0..1, 1..3, 3..5]);
        assert_eq!(split_batch(2, 8), vec![0..1, 1..2]);
        assert_eq!(split_batch(7, 1), vec![0..7]);
    }
}
