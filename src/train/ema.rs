//! An exponential moving average of the network's weights, the weights a run ships.
//!
//! Diffusion models sample visibly smoother motion from averaged weights than from the last
//! step's (the averaging removes the step-to-step noise of Adam's updates; DDPM, MDM and CHOIS
//! all ship EMA weights). The average lives on the plain (non-autodiff) device and is updated
//! after every optimiser step with decay `min(decay, (1 + step) / (10 + step))`, so early in a
//! run it follows the weights closely instead of averaging in the random initialisation.
use burn::module::{Module, ModuleMapper, ModuleVisitor, Param};
use burn::tensor::Tensor;

use crate::model::denoiser::Denoiser;

/// Flattened parameter values in visit order.
struct Collect(Vec<Tensor<1>>);

impl ModuleVisitor for Collect {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let t = param.val().inner();
        let n = t.shape().num_elements();
        self.0.push(t.reshape([n]));
    }
}

/// `ema ← decay · ema + (1 − decay) · value`, parameter by parameter in visit order.
struct Blend {
    values: std::vec::IntoIter<Tensor<1>>,
    decay: f32,
}

impl ModuleMapper for Blend {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let value = self.values.next().expect("the average and the model have the same parameters");
        let decay = self.decay;
        param.map(|ema| {
            let dims = ema.dims();
            ema * decay + value.reshape(dims) * (1.0 - decay)
        })
    }
}

/// The decay used after `step` optimiser steps (0-based).
pub fn effective_decay(decay: f64, step: usize) -> f64 {
    decay.min((1.0 + step as f64) / (10.0 + step as f64))
}

/// Updates `ema` (plain device) toward `model` (autodiff device) after optimiser step `step`.
pub fn update(ema: Denoiser, model: &Denoiser, decay: f64, step: usize) -> Denoiser {
    let mut values = Collect(Vec::new());
    model.visit(&mut values);
    ema.map(&mut Blend { values: values.0.into_iter(), decay: effective_decay(decay, step) as f32 })
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::Device;
    use giraf_core::test_support::tiny_config;

    fn first_weight(m: &Denoiser) -> Vec<f32> {
        m.head.weight.val().into_data().try_to_vec::<f32>().unwrap()
    }

    /// One update is the blend of the two networks' values with the effective decay.
    #[test]
    fn update_blends_every_parameter() {
        let device = Device::flex();
        let c = tiny_config();
        let ema = c.init(&device);
        let model = c.init(&device.clone().autodiff());
        let (a, b) = (first_weight(&ema), first_weight(&model.valid()));
        let step = 1000;
        let d = effective_decay(0.99, step) as f32;
        assert!((d - 0.99).abs() < 1e-9);
        let after = update(ema, &model, 0.99, step);
        for ((x, y), z) in a.iter().zip(&b).zip(first_weight(&after)) {
            assert!((d * x + (1.0 - d) * y - z).abs() < 1e-6);
        }
        assert_eq!(after.num_params(), c.init(&device).num_params());
    }

    #[test]
    fn early_steps_follow_the_weights() {
        assert!((effective_decay(0.999, 0) - 0.1).abs() < 1e-12);
        assert!(effective_decay(0.999, 100) < 0.92);
        assert_eq!(effective_decay(0.999, 1_000_000), 0.999);
    }
}
