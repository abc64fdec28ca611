//! Adam on the initial noise, as plain tensor ops on the (non-autodiff) device, so the update
//! never reads a value back: the browser awaits only the per-iteration loss report.
use burn::tensor::Tensor;

/// The optimiser state of one clip's noise (one tensor per window).
#[derive(Clone, Debug)]
pub struct NoiseAdam {
    pub beta1: f32,
    pub beta2: f32,
    pub epsilon: f32,
    m: Vec<Tensor<3>>,
    v: Vec<Tensor<3>>,
    /// Updates since the last [`Self::reset`] (bias correction).
    t: i32,
}

/// Keeps the division finite for a zero gradient.
const NORM_EPS: f32 = 1e-12;

impl NoiseAdam {
    pub fn new(like: &[Tensor<3>], beta1: f32, beta2: f32, epsilon: f32) -> Self {
        let zeros = || like.iter().map(|z| z.zeros_like()).collect::<Vec<_>>();
        Self { beta1, beta2, epsilon, m: zeros(), v: zeros(), t: 0 }
    }

    /// Forgets the moments (a new stage optimises a new objective).
    pub fn reset(&mut self) {
        self.m = self.m.iter().map(|m| m.zeros_like()).collect();
        self.v = self.v.iter().map(|v| v.zeros_like()).collect();
        self.t = 0;
    }

    /// Per-sample gradient normalisation: the clip's gradient (all windows together) scaled to
    /// unit norm, so the step size is set by the learning rate alone and a loss with a tiny
    /// magnitude (millimetres of penetration) moves the noise as much as a large one.
    pub fn normalise(grads: Vec<Tensor<3>>) -> Vec<Tensor<3>> {
        let sq = grads
            .iter()
            .map(|g| g.clone().powi_scalar(2).sum())
            .reduce(|a, b| a + b)
            .expect("at least one window");
        let norm = sq.sqrt().add_scalar(NORM_EPS);
        grads
            .into_iter()
            .map(|g| {
                let dims = g.dims();
                g.div(norm.clone().reshape([1, 1, 1]).expand(dims))
            })
            .collect()
    }

    /// One Adam step on `params` with (already normalised) `grads`.
    pub fn step(
        &mut self,
        params: Vec<Tensor<3>>,
        grads: Vec<Tensor<3>>,
        learning_rate: f32,
    ) -> Vec<Tensor<3>> {
        self.t += 1;
        let (b1, b2) = (self.beta1, self.beta2);
        let c1 = 1.0 - b1.powi(self.t);
        let c2 = 1.0 - b2.powi(self.t);
        let mut out = Vec::with_capacity(params.len());
        for (i, (p, g)) in params.into_iter().zip(grads).enumerate() {
            let m = self.m[i].clone().mul_scalar(b1) + g.clone().mul_scalar(1.0 - b1);
            let v = self.v[i].clone().mul_scalar(b2) + g.powi_scalar(2).mul_scalar(1.0 - b2);
            let update =
                m.clone().div_scalar(c1) / v.clone().div_scalar(c2).sqrt().add_scalar(self.epsilon);
            out.push(p - update.mul_scalar(learning_rate));
            self.m[i] = m;
            self.v[i] = v;
        }
        out
    }
}

/// Rescales each tensor to the given norm (`[1]` tensors).
pub fn rescale_to(params: Vec<Tensor<3>>, norms: &[Tensor<1>]) -> Vec<Tensor<3>> {
    params
        .into_iter()
        .zip(norms)
        .map(|(p, n)| {
            let now = p.clone().powi_scalar(2).sum().sqrt().add_scalar(NORM_EPS);
            let dims = p.dims();
            p * (n.clone() / now).reshape([1, 1, 1]).expand(dims)
        })
        .collect()
}

/// The norm of each tensor, `[1]` each.
pub fn norms(params: &[Tensor<3>]) -> Vec<Tensor<1>> {
    params.iter().map(|p| p.clone().powi_scalar(2).sum().sqrt()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::{Device, TensorData};

    fn t(v: Vec<f32>) -> Tensor<3> {
        let n = v.len();
        Tensor::from_data(TensorData::new(v, [1, 1, n]), &Device::flex())
    }

    fn read(x: &Tensor<3>) -> Vec<f32> {
        x.clone().into_data().try_to_vec::<f32>().unwrap()
    }

    /// Adam against a scalar reference implementation, over a few steps with changing gradients.
    #[test]
    fn adam_matches_a_scalar_reference() {
        let mut opt = NoiseAdam::new(&[t(vec![0.0; 2])], 0.9, 0.999, 1e-8);
        let mut p = vec![t(vec![1.0, -2.0])];
        let (mut m, mut v, mut want) = ([0.0f64; 2], [0.0f64; 2], [1.0f64, -2.0]);
        for step in 1..=4 {
            let g = [0.5 * step as f64, -0.25];
            p = opt.step(p, vec![t(g.iter().map(|&x| x as f32).collect())], 0.1);
            for i in 0..2 {
                m[i] = 0.9 * m[i] + 0.1 * g[i];
                v[i] = 0.999 * v[i] + 0.001 * g[i] * g[i];
                let mh = m[i] / (1.0 - 0.9f64.powi(step));
                let vh = v[i] / (1.0 - 0.999f64.powi(step));
                want[i] -= 0.1 * mh / (vh.sqrt() + 1e-8);
            }
        }
        let got = read(&p[0]);
        assert!(
            (got[0] as f64 - want[0]).abs() < 1e-5 && (got[1] as f64 - want[1]).abs() < 1e-5,
            "{got:?} vs {want:?}"
        );
    }

    #[test]
    fn normalisation_and_rescaling() {
        let g = NoiseAdam::normalise(vec![t(vec![3.0, 0.0]), t(vec![0.0, 4.0])]);
        assert_eq!((read(&g[0]), read(&g[1])), (vec![0.6, 0.0], vec![0.0, 0.8]));
        let n = norms(&[t(vec![0.0, 2.0])]);
        let r = rescale_to(vec![t(vec![3.0, 4.0])], &n);
        let r = read(&r[0]);
        assert!((r[0] - 1.2).abs() < 1e-6 && (r[1] - 1.6).abs() < 1e-6);
    }
}
