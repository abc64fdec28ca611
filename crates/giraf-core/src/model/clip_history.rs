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
//! since_peak       seconds from the first frame at the peak to the window's first frame,
//!                  / ELAPSED_SCALE_S (read only with `clip_history_since_peak`)
//! ```
//!
//! The fourth input came from the compound trace (docs/training.md, "Does the network carry a
//! motion on?"): a window that starts with the door open and still cannot tell a pause of half
//! a second from one of five — the corpus's open-then-close clips pause 2.4 s at the median,
//! its take-outs 11 s — and every chained window of "open it, wait, then shut it" began the
//! pause again. Networks trained before it read the first three only
//! ([`BASE_HISTORY_INPUTS`]): the vector is always four long, so every bundle loads as it did.
//!
//! Training takes them from the recorded states ([`ClipHistory::of_window`]); sampling from the
//! windows already generated, on the device ([`peak_fraction_tensor`]: no read-back, so the
//! page's WebGPU path stays asynchronous).
use burn::tensor::{Tensor, TensorData};

/// Values of the history vector (see the module doc for their order).
pub const CLIP_HISTORY_DIM: usize = 4;
/// The values a network without `clip_history_since_peak` reads: the first three.
pub const BASE_HISTORY_INPUTS: usize = 3;
/// Seconds that map to 1.0 of the elapsed and since-peak inputs (the corpus' clips last 3–28 s).
pub const ELAPSED_SCALE_S: f32 = 10.0;
/// A frame is at the peak when its state is within this fraction of the range of it: a part
/// creeping on by a hair after its opening has still reached its peak.
pub const PEAK_TOLERANCE_FRACTION: f32 = 0.02;

/// One window's history, in the order of the module doc.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ClipHistory {
    pub start_fraction: f32,
    pub peak_fraction: f32,
    pub elapsed_s: f32,
    pub since_peak_s: f32,
}

impl ClipHistory {
    /// The network's input values.
    pub fn to_array(self) -> [f32; CLIP_HISTORY_DIM] {
        [
            self.start_fraction,
            self.peak_fraction,
            self.elapsed_s / ELAPSED_SCALE_S,
            self.since_peak_s / ELAPSED_SCALE_S,
        ]
    }

    /// The history of a window starting at model frame `start` of a clip whose part state is
    /// `fractions` per model frame (empty without an object) at `fps`.
    pub fn of_window(fractions: &[f32], start: usize, fps: f32) -> Self {
        let upto = &fractions[..(start + 1).min(fractions.len())];
        let first = fractions.first().copied().unwrap_or(0.0);
        let peak = upto.iter().copied().fold(first, f32::max);
        let at_peak = upto.iter().position(|&f| f >= peak - PEAK_TOLERANCE_FRACTION);
        Self {
            start_fraction: first,
            peak_fraction: peak,
            elapsed_s: start as f32 / fps,
            since_peak_s: at_peak.map_or(0.0, |h| start.saturating_sub(h) as f32 / fps),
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

/// Seconds from the first of generated rows `[1, F, W]` at the clip's peak `peak` (`[1, 1]`,
/// from [`peak_fraction_tensor`]) to frame `window_first` of them (the next window's first
/// frame): `[1, 1]`, on the device, never negative. The arguments are those of
/// [`peak_fraction_tensor`].
pub fn since_peak_tensor(
    rows: Tensor<3>,
    state_channel: usize,
    (mean, std): (f32, f32),
    (lo, hi): (f32, f32),
    peak: Tensor<2>,
    window_first: usize,
    fps: f32,
) -> Tensor<2> {
    let [_, frames, _] = rows.dims();
    let range = (hi - lo).max(1e-6);
    let fractions = (rows.narrow(2, state_channel, 1) * std + (mean - lo)) / range; // [1, F, 1]
    let at_peak = fractions
        .greater_equal(peak.reshape([1, 1, 1]).expand([1, frames, 1]) - PEAK_TOLERANCE_FRACTION)
        .float();
    // Frames from the first one at the peak to the last row, that one included: F − h.
    let from_first = at_peak.cumsum(1).clamp_max(1.0).sum_dim(1).reshape([1, 1]);
    // window_first − h = (F − h) − (F − window_first).
    (from_first - (frames - window_first) as f32).clamp_min(0.0) / fps
}

/// The history input `[1, CLIP_HISTORY_DIM]` of a window: host numbers and the device's peak
/// and time since it.
pub fn history_tensor(
    start_fraction: f32,
    peak: Tensor<2>,
    elapsed_s: f32,
    since_peak_s: Tensor<2>,
) -> Tensor<2> {
    let device = peak.device();
    let host = |v: f32| Tensor::<2>::from_data(TensorData::new(vec![v], [1, 1]), &device);
    Tensor::cat(
        vec![
            host(start_fraction),
            peak,
            host(elapsed_s / ELAPSED_SCALE_S),
            since_peak_s / ELAPSED_SCALE_S,
        ],
        1,
    )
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
            ClipHistory {
                start_fraction: 0.0,
                peak_fraction: 0.0,
                elapsed_s: 0.0,
                since_peak_s: 0.0
            }
        );
        let late = ClipHistory::of_window(&f, 5, 15.0);
        assert_eq!((late.peak_fraction, late.elapsed_s), (0.9, 5.0 / 15.0));
        // The peak was frame 2: three frames before the window's first.
        assert_eq!(late.since_peak_s, 3.0 / 15.0);
        // A part that creeps on by less than the tolerance reached its peak when it first came
        // within it; a closing from open has been at its peak since the clip began.
        let creep = [0.0, 0.5, 0.8, 0.81, 0.815, 0.815];
        assert_eq!(ClipHistory::of_window(&creep, 5, 15.0).since_peak_s, 3.0 / 15.0);
        let closing = [0.9, 0.9, 0.7, 0.3];
        assert_eq!(ClipHistory::of_window(&closing, 3, 15.0).since_peak_s, 3.0 / 15.0);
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
            Tensor::from_data(TensorData::new(vec![2.0f32], [1, 1]), &device),
        );
        assert_eq!(h.into_data().try_to_vec::<f32>().unwrap(), vec![0.25, 0.5, 0.5, 0.2]);
    }

    /// The device's time since the peak equals the host's, for every window start of a clip
    /// that opens, creeps, pauses and closes twice, over the rows the sampler gives it (the
    /// frames up to the window's first).
    #[test]
    fn the_tensor_time_since_the_peak_matches_the_host() {
        let device = Device::flex();
        let (w, ch, mean, std, lo, hi, fps) = (2, 0, 0.3f32, 0.5f32, 0.0f32, 1.5f32, 15.0f32);
        let states: Vec<f32> = [0.0f32, 0.0, 0.3, 0.8, 1.2, 1.21, 1.215, 1.2, 1.2, 0.9, 0.4, 0.0]
            .into_iter()
            .cycle()
            .take(24)
            .collect();
        let fractions: Vec<f32> = states.iter().map(|s| (s - lo) / (hi - lo)).collect();
        let mut nonzero = 0;
        for first in 1..states.len() {
            let rows: Vec<f32> =
                states[..=first].iter().flat_map(|s| [(s - mean) / std, 7.0]).collect();
            let t = Tensor::<3>::from_data(TensorData::new(rows, [1, first + 1, w]), &device);
            let peak = peak_fraction_tensor(t.clone(), ch, (mean, std), (lo, hi), fractions[0]);
            let got = since_peak_tensor(t, ch, (mean, std), (lo, hi), peak, first, fps)
                .into_data()
                .try_to_vec::<f32>()
                .unwrap()[0];
            let host = ClipHistory::of_window(&fractions, first, fps).since_peak_s;
            assert!((got - host).abs() < 1e-5, "window at {first}: {got} against {host}");
            nonzero += (host > 0.0) as usize;
        }
        assert!(nonzero > 10, "{nonzero}");
    }
}
