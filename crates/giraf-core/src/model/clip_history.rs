//! The clip so far, as a window's condition: how a window deep into "open it and close it
//! again" knows the opening already happened. Every window of a clip gets the same text and
//! sees only its prefix (the previous window's last frames); the prefix shows where the part is
//! now, not where it has been, so a closed part at second 12 looked like a closed part at
//! second 0 and the network opened it again. Three numbers fix that:
//!
//! ```text
//! start_fraction   the part's state at the clip's first frame, as a fraction of its range
//! peak_fraction    the largest state the clip has reached up to the window's first frame
//! elapsed          seconds from the clip's start to the window's first frame, / ELAPSED_SCALE_S
//! ```
//!
//! Training takes them from the recorded states ([`ClipHistory::of_window`]); sampling from the
//! windows already generated, on the device ([`peak_fraction_tensor`]: no read-back, so the
//! page's WebGPU path stays asynchronous).
use burn::tensor::{Tensor, TensorData};

/// Inputs of the history (see the module doc for their order).
pub const CLIP_HISTORY_DIM: usize = 3;
/// Seconds that map to 1.0 of the elapsed input (the corpus' clips last 3–28 s).
pub const ELAPSED_SCALE_S: f32 = 10.0;

/// One window's history, in the order of the module doc.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ClipHistory {
    pub start_fraction: f32,
    pub peak_fraction: f32,
    pub elapsed_s: f32,
}

impl ClipHistory {
    /// The network's input values.
    pub fn to_array(self) -> [f32; CLIP_HISTORY_DIM] {
        [self.start_fraction, self.peak_fraction, self.elapsed_s / ELAPSED_SCALE_S]
    }

    /// The history of a window starting at model frame `start` of a clip whose part state is
    /// `fractions` per model frame (empty without an object) at `fps`.
    pub fn of_window(fractions: &[f32], start: usize, fps: f32) -> Self {
        let upto = &fractions[..(start + 1).min(fractions.len())];
        Self {
            start_fraction: fractions.first().copied().unwrap_or(0.0),
            peak_fraction: upto
                .iter()
                .copied()
                .fold(fractions.first().copied().unwrap_or(0.0), f32::max),
            elapsed_s: start as f32 / fps,
        }
    }
}

/// The peak part state of generated normalised rows `[1, F, W]` over their frames, as a
/// fraction of the range, at least `start_fraction`: `[1, 1]`. `state_channel` is the layout's
/// object-state channel, `(mean, std)` its statistics, `(lo, hi)` the part's joint limits.
pub fn peak_fraction_tensor(
    rows: Tensor<3>,
    state_channel: usize,
    (mean, std): (f32, f32),
    (lo, hi): (f32, f32),
    start_fraction: f32,
) -> Tensor<2> {
    let range = (hi - lo).max(1e-6);
    let fractions = (rows.narrow(2, state_channel, 1) * std + (mean - lo)) / range; // [1, F, 1]
    fractions.max_dim(1).reshape([1, 1]).clamp_min(start_fraction)
}

/// The history input `[1, CLIP_HISTORY_DIM]` of a window: host numbers and the device's peak.
pub fn history_tensor(start_fraction: f32, peak: Tensor<2>, elapsed_s: f32) -> Tensor<2> {
    let device = peak.device();
    let host = |v: f32| Tensor::<2>::from_data(TensorData::new(vec![v], [1, 1]), &device);
    Tensor::cat(vec![host(start_fraction), peak, host(elapsed_s / ELAPSED_SCALE_S)], 1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::Device;

    #[test]
    fn a_window_knows_the_peak_so_far_and_the_time() {
        let f = [0.0, 0.2, 0.9, 0.4, 0.0, 0.0];
        assert_eq!(
            ClipHistory::of_window(&f, 0, 15.0),
            ClipHistory { start_fraction: 0.0, peak_fraction: 0.0, elapsed_s: 0.0 }
        );
        let late = ClipHistory::of_window(&f, 5, 15.0);
        assert_eq!((late.peak_fraction, late.elapsed_s), (0.9, 5.0 / 15.0));
        // "Open, then close" at its end and at its start differ; a closing from open does not
        // look like a fresh start either.
        assert_ne!(
            ClipHistory::of_window(&f, 5, 15.0).to_array(),
            ClipHistory::of_window(&f, 0, 15.0).to_array()
        );
        assert_eq!(ClipHistory::of_window(&[], 3, 15.0).peak_fraction, 0.0);
    }

    /// The device's peak equals the host's over the same frames.
    #[test]
    fn the_tensor_peak_matches_the_host() {
        let device = Device::flex();
        let (w, ch, mean, std, lo, hi) = (3, 1, 0.5f32, 2.0f32, 0.0f32, 1.6f32);
        let states = [0.1f32, 1.2, 0.7, 0.3];
        let rows: Vec<f32> = states.iter().flat_map(|s| [9.0, (s - mean) / std, -9.0]).collect();
        let t = Tensor::<3>::from_data(TensorData::new(rows, [1, states.len(), w]), &device);
        let got = peak_fraction_tensor(t.clone(), ch, (mean, std), (lo, hi), 0.0)
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        assert!((got[0] - 1.2 / 1.6).abs() < 1e-6, "{got:?}");
        // At least the start's fraction.
        let got = peak_fraction_tensor(t, ch, (mean, std), (lo, hi), 0.9)
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        assert!((got[0] - 0.9).abs() < 1e-6);
        let h = history_tensor(
            0.25,
            Tensor::from_data(TensorData::new(vec![0.5f32], [1, 1]), &device),
            5.0,
        );
        assert_eq!(h.into_data().try_to_vec::<f32>().unwrap(), vec![0.25, 0.5, 0.5]);
    }
}
