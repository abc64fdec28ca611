//! Deterministic DDIM sampling (η = 0) from any x0-predictor. The predictor is a closure so the
//! same loop serves plain sampling, classifier-free guidance, prefix inpainting and — on an
//! autodiff device — diffusion noise optimisation, which differentiates through every step.
use burn::tensor::Tensor;

use super::schedule::NoiseSchedule;

/// The `sample_steps` training steps DDIM visits, from the noisiest (train_steps − 1) down to 0.
pub fn ddim_timesteps(train_steps: usize, sample_steps: usize) -> Vec<usize> {
    let s = sample_steps.clamp(1, train_steps);
    if s == 1 {
        return vec![train_steps - 1];
    }
    let mut v: Vec<usize> = (0..s)
        .map(|i| {
            (((s - 1 - i) as f64) * (train_steps - 1) as f64 / (s - 1) as f64).round() as usize
        })
        .collect();
    v.dedup();
    v
}

/// The DDIM update (η = 0): x_{t_next} from x_t and x̂0, with ᾱ at both steps. The one copy of
/// the formula: [`Ddim::step`] and the generator's stepwise `WindowSampler` both call it.
pub fn ddim_update(
    x_t: Tensor<3>,
    x0: Tensor<3>,
    alpha_bar: f64,
    alpha_bar_next: f64,
) -> Tensor<3> {
    let eps = (x_t - x0.clone() * alpha_bar.sqrt() as f32) / (1.0 - alpha_bar).sqrt() as f32;
    x0 * alpha_bar_next.sqrt() as f32 + eps * (1.0 - alpha_bar_next).sqrt() as f32
}

pub struct Ddim<'a> {
    pub schedule: &'a NoiseSchedule,
    pub timesteps: Vec<usize>,
}

impl<'a> Ddim<'a> {
    pub fn new(schedule: &'a NoiseSchedule, sample_steps: usize) -> Self {
        Self { schedule, timesteps: ddim_timesteps(schedule.len(), sample_steps) }
    }

    /// One DDIM update from step `t` to the next (cleaner) step `t_next`, given x̂0.
    pub fn step(&self, x_t: Tensor<3>, x0: Tensor<3>, t: usize, t_next: usize) -> Tensor<3> {
        ddim_update(x_t, x0, self.schedule.alpha_bar[t], self.schedule.alpha_bar[t_next])
    }

    /// Runs the whole chain from `noise` (x_T) and returns the final x̂0. `predict(x_t, t, i)`
    /// gets the current sample, its training step and the index of the DDIM step.
    pub fn sample(
        &self,
        noise: Tensor<3>,
        mut predict: impl FnMut(Tensor<3>, usize, usize) -> Tensor<3>,
    ) -> Tensor<3> {
        let mut x = noise;
        let n = self.timesteps.len();
        for i in 0..n {
            let t = self.timesteps[i];
            let x0 = predict(x.clone(), t, i);
            if i + 1 == n {
                return x0;
            }
            x = self.step(x, x0, t, self.timesteps[i + 1]);
        }
        unreachable!("ddim_timesteps is never empty")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::{Device, Distribution};

    #[test]
    fn timesteps_run_from_the_noisiest_to_zero() {
        let t = ddim_timesteps(1000, 100);
        assert_eq!(t.len(), 100);
        assert_eq!((t[0], *t.last().unwrap()), (999, 0));
        assert!(t.windows(2).all(|w| w[1] < w[0]));
        assert_eq!(ddim_timesteps(1000, 1), vec![999]);
        assert_eq!(ddim_timesteps(10, 50).len(), 10);
    }

    /// With an oracle predictor that always returns the true x0, DDIM (η = 0) returns it
    /// exactly, and every intermediate x_t equals the forward process at that step with the
    /// ε implied by x_T (DDIM's defining property).
    #[test]
    fn oracle_predictor_recovers_x0_and_keeps_the_noise() {
        let device = Device::flex();
        let schedule = NoiseSchedule::cosine(1000);
        let ddim = Ddim::new(&schedule, 20);
        let x0 = Tensor::<3>::random([2, 5, 3], Distribution::Normal(0.0, 1.0), &device);
        let eps = Tensor::<3>::random([2, 5, 3], Distribution::Normal(0.0, 1.0), &device);
        let t0 = ddim.timesteps[0];
        let x_t = schedule.add_noise(x0.clone(), eps.clone(), &[t0, t0]);
        let mut worst = 0.0f32;
        let out = ddim.sample(x_t, |x, t, _| {
            let expect = schedule.add_noise(x0.clone(), eps.clone(), &[t, t]);
            worst = worst.max((x - expect).abs().max().into_scalar::<f32>());
            x0.clone()
        });
        assert!(worst < 1e-4, "{worst}");
        assert!((out - x0).abs().max().into_scalar::<f32>() < 1e-6);
    }

    #[test]
    fn sampling_is_deterministic() {
        let device = Device::flex();
        let schedule = NoiseSchedule::cosine(100);
        let ddim = Ddim::new(&schedule, 10);
        let noise = Tensor::<3>::random([1, 4, 2], Distribution::Normal(0.0, 1.0), &device);
        let f = |x: Tensor<3>, t: usize, _| x * (0.5 + t as f32 / 200.0);
        let a = ddim.sample(noise.clone(), f).into_data().try_to_vec::<f32>().unwrap();
        let b = ddim.sample(noise, f).into_data().try_to_vec::<f32>().unwrap();
        assert_eq!(a, b);
    }
}
