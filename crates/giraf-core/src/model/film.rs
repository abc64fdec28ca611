//! Feature-wise linear modulation of the frame tokens by per-frame object-centric features —
//! or, on locomotion frames, by a trainable locomotion embedding that stands in for them (the
//! paper's mixed-domain training: the network is told "no object here" by a learned vector,
//! not by zeros that look like "hand exactly at distance 0").
use burn::module::{Module, Param};
use burn::nn::{Initializer, Linear, LinearConfig};
use burn::tensor::{Device, Distribution, Tensor};

/// Builds the per-frame FiLM input: object features or the locomotion embedding.
#[derive(Module, Debug)]
pub struct ObjectFrameEmbedding {
    /// Object-centric channels (noisy + known prefix) → d_model.
    pub project: Linear,
    /// The locomotion embedding, init N(0, 0.02).
    pub locomotion: Param<Tensor<1>>,
    /// The ablation: zeros on locomotion frames instead of the embedding (which then stays
    /// untrained and unused).
    pub zeros_on_locomotion: bool,
}

impl ObjectFrameEmbedding {
    pub fn new(d_in: usize, d_model: usize, zeros_on_locomotion: bool, device: &Device) -> Self {
        Self {
            project: LinearConfig::new(d_in, d_model).init(device),
            locomotion: Param::from_tensor(Tensor::random(
                [d_model],
                Distribution::Normal(0.0, 0.02),
                device,
            )),
            zeros_on_locomotion,
        }
    }

    /// # Shapes
    /// - `object_channels`: `[B, T, d_in]`
    /// - `locomotion_mask`: `[B, T, 1]`, 1.0 on locomotion frames, 0.0 elsewhere
    /// - returns `[B, T, d_model]`
    pub fn forward(&self, object_channels: Tensor<3>, locomotion_mask: Tensor<3>) -> Tensor<3> {
        let e = self.project.forward(object_channels);
        let [b, t, d] = e.dims();
        let m = locomotion_mask.expand([b, t, d]);
        let object_frames = e * (m.clone().neg() + 1.0);
        if self.zeros_on_locomotion {
            return object_frames;
        }
        let loco = self.locomotion.val().reshape([1, 1, d]).expand([b, t, d]);
        object_frames + loco * m
    }
}

/// `h ← h ⊙ (1 + γ(e)) + β(e)`, with γ and β zero at initialisation so an untrained FiLM is
/// the identity.
#[derive(Module, Debug)]
pub struct Film {
    pub scale_shift: Linear,
}

impl Film {
    pub fn new(d_model: usize, device: &Device) -> Self {
        Self {
            scale_shift: LinearConfig::new(d_model, 2 * d_model)
                .with_initializer(Initializer::Zeros)
                .init(device),
        }
    }

    /// # Shapes
    /// - `h`, `e`: `[B, T, d_model]` → `[B, T, d_model]`
    pub fn forward(&self, h: Tensor<3>, e: Tensor<3>) -> Tensor<3> {
        let d = h.dims()[2];
        let gb = self.scale_shift.forward(e);
        let gamma = gb.clone().narrow(2, 0, d);
        let beta = gb.narrow(2, d, d);
        h.clone() + h * gamma + beta
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::TensorData;

    #[test]
    fn locomotion_frames_take_the_learned_embedding_not_zeros() {
        let device = Device::flex();
        let emb = ObjectFrameEmbedding::new(4, 8, false, &device);
        let x = Tensor::<3>::random([1, 3, 4], Distribution::Normal(0.0, 1.0), &device);
        let mask =
            Tensor::<3>::from_data(TensorData::new(vec![0.0f32, 1.0, 0.0], [1, 3, 1]), &device);
        let out = emb.forward(x.clone(), mask).into_data().try_to_vec::<f32>().unwrap();
        let proj = emb.project.forward(x).into_data().try_to_vec::<f32>().unwrap();
        let loco = emb.locomotion.val().into_data().try_to_vec::<f32>().unwrap();
        assert!(
            loco.iter().any(|v| v.abs() > 1e-4) && loco.iter().all(|v| v.abs() < 0.15),
            "N(0, 0.02) init: {loco:?}"
        );
        for c in 0..8 {
            assert!((out[c] - proj[c]).abs() < 1e-6);
            assert!((out[8 + c] - loco[c]).abs() < 1e-6, "frame 1 is locomotion");
            assert!((out[16 + c] - proj[16 + c]).abs() < 1e-6);
        }
        // The ablation: the same frames, zeros on the locomotion one.
        let zeros = ObjectFrameEmbedding { zeros_on_locomotion: true, ..emb.clone() };
        let mask =
            Tensor::<3>::from_data(TensorData::new(vec![0.0f32, 1.0, 0.0], [1, 3, 1]), &device);
        let z = zeros
            .forward(
                Tensor::<3>::from_data(TensorData::new(proj_input(), [1, 3, 4]), &device),
                mask,
            )
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        assert!(z[8..16].iter().all(|v| *v == 0.0), "{:?}", &z[8..16]);
        assert!(z[..8].iter().any(|v| *v != 0.0));
    }

    fn proj_input() -> Vec<f32> {
        (0..12).map(|i| i as f32 * 0.1 - 0.5).collect()
    }

    #[test]
    fn film_starts_as_identity() {
        let device = Device::flex();
        let film = Film::new(8, &device);
        let h = Tensor::<3>::random([2, 3, 8], Distribution::Normal(0.0, 1.0), &device);
        let e = Tensor::<3>::random([2, 3, 8], Distribution::Normal(0.0, 1.0), &device);
        let d = (film.forward(h.clone(), e) - h).abs().max().into_scalar::<f32>();
        assert!(d < 1e-7);
    }
}
