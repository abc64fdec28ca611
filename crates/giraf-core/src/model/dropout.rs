//! Dropout whose masks are a pure function of (seed, site, window, element).
//!
//! burn's `Dropout` draws its masks from the backend's one process-global generator (a mutex
//! around ChaCha), so two threads training halves of a batch would interleave their draws and
//! the result would depend on scheduling; the per-element ChaCha + Bernoulli sampling was also a
//! fifth of a training step. Here a mask element is a SplitMix64 hash of its coordinates, so any
//! split of a batch over threads draws exactly the masks the whole batch would, and a resumed
//! run replays them. Dropout is on only where the input carries a [`DropoutSeed`] (training);
//! inference, validation and DNO pass none.
use burn::tensor::{Tensor, TensorData};

/// Identifies the dropout masks of one training step for the windows of a (sub-)batch.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DropoutSeed {
    /// Per-step seed (the trainer derives it from the run seed and the step).
    pub seed: u64,
    /// Index in the whole batch of this sub-batch's first window.
    pub first_window: usize,
}

/// Where in the network a mask is applied: layer index and which of the layer's dropouts.
#[derive(Clone, Copy, Debug)]
pub struct DropoutSite {
    pub layer: usize,
    pub kind: DropoutKind,
}

#[derive(Clone, Copy, Debug)]
pub enum DropoutKind {
    AttentionWeights = 0,
    AttentionOutput = 1,
    FeedForwardInner = 2,
    FeedForwardOutput = 3,
}

fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The mask of `windows` consecutive windows of `per_window` elements each: 0 where dropped,
/// `1 / (1 − prob)` where kept (inverted dropout, so inference needs no rescaling).
pub fn dropout_mask(
    prob: f64,
    seed: DropoutSeed,
    site: DropoutSite,
    windows: usize,
    per_window: usize,
) -> Vec<f32> {
    let keep = 1.0 - prob;
    // Compare the top 32 bits of each hash half against the keep threshold: two masks per hash.
    let threshold = (keep * 4_294_967_296.0) as u64;
    let scale = (1.0 / keep) as f32;
    let site_key = mix(seed.seed ^ mix(((site.layer as u64) << 8) | site.kind as u64));
    let mut out = vec![0.0f32; windows * per_window];
    if per_window == 0 {
        return out;
    }
    for (w, row) in out.chunks_exact_mut(per_window).enumerate() {
        let window_key =
            mix(site_key ^ ((seed.first_window + w) as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
        fill_window(row, window_key, threshold, scale);
    }
    out
}

/// One window's mask: element `i` compares half `i % 2` of hash `i / 2`. Where the CPU has
/// AVX-512 the loop is compiled for it (64-bit multiplies in vector registers): the masks were
/// 4 % of a training step with the scalar loop. Both versions compute the same bits.
fn fill_window(row: &mut [f32], key: u64, threshold: u64, scale: f32) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512dq") {
        // SAFETY: the CPU has the features the function is compiled for (checked above).
        unsafe { fill_window_avx512(row, key, threshold, scale) };
        return;
    }
    fill_window_portable(row, key, threshold, scale);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl")]
unsafe fn fill_window_avx512(row: &mut [f32], key: u64, threshold: u64, scale: f32) {
    fill_window_portable(row, key, threshold, scale);
}

#[inline(always)]
fn fill_window_portable(row: &mut [f32], key: u64, threshold: u64, scale: f32) {
    let hash = |j: usize| mix(key.wrapping_add((j as u64).wrapping_mul(0xD1B5_4A32_D192_ED03)));
    let half = row.len() / 2;
    let mut pairs = row.chunks_exact_mut(2);
    for (j, pair) in pairs.by_ref().enumerate() {
        let h = hash(j);
        pair[0] = if (h >> 32) < threshold { scale } else { 0.0 };
        pair[1] = if (h & 0xFFFF_FFFF) < threshold { scale } else { 0.0 };
    }
    if let [last] = pairs.into_remainder() {
        let h = hash(half);
        *last = if (h >> 32) < threshold { scale } else { 0.0 };
    }
}

/// Applies dropout at `site` to `x` (`[B, …]`, windows along dim 0), or returns it unchanged
/// without a seed or with `prob` = 0.
pub fn dropout<const D: usize>(
    x: Tensor<D>,
    prob: f64,
    seed: Option<DropoutSeed>,
    site: DropoutSite,
) -> Tensor<D> {
    let Some(seed) = seed else { return x };
    if prob <= 0.0 {
        return x;
    }
    let dims = x.dims();
    let windows = dims[0];
    let per_window: usize = dims[1..].iter().product();
    let mask = dropout_mask(prob, seed, site, windows, per_window);
    // The mask is built as a constant on the tensor's (autodiff) device: it is not a parameter
    // and needs no gradient.
    x.clone() * Tensor::<D>::from_data(TensorData::new(mask, dims), &x.device())
}

#[cfg(test)]
mod tests {
    use super::*;

    const SITE: DropoutSite = DropoutSite { layer: 1, kind: DropoutKind::FeedForwardInner };

    /// The loop as first written (one element at a time): the vectorised fill draws the same.
    fn reference_mask(
        prob: f64,
        seed: DropoutSeed,
        site: DropoutSite,
        windows: usize,
        n: usize,
    ) -> Vec<f32> {
        let keep = 1.0 - prob;
        let threshold = (keep * 4_294_967_296.0) as u64;
        let scale = (1.0 / keep) as f32;
        let site_key = mix(seed.seed ^ mix(((site.layer as u64) << 8) | site.kind as u64));
        let mut out = Vec::new();
        for w in 0..windows {
            let window_key = mix(
                site_key ^ ((seed.first_window + w) as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
            );
            let mut i = 0;
            while i < n {
                let h = mix(
                    window_key.wrapping_add((i as u64 / 2).wrapping_mul(0xD1B5_4A32_D192_ED03))
                );
                out.push(if (h >> 32) < threshold { scale } else { 0.0 });
                if i + 1 < n {
                    out.push(if (h & 0xFFFF_FFFF) < threshold { scale } else { 0.0 });
                }
                i += 2;
            }
        }
        out
    }

    #[test]
    fn vectorised_fill_equals_the_element_loop() {
        for (windows, n) in [(3, 1), (2, 7), (4, 64), (1, 1001), (5, 0)] {
            let seed = DropoutSeed { seed: 11, first_window: 2 };
            assert_eq!(
                dropout_mask(0.1, seed, SITE, windows, n),
                reference_mask(0.1, seed, SITE, windows, n),
                "{windows} x {n}"
            );
            let mut portable = vec![0.0; n];
            fill_window_portable(&mut portable, 77, 1 << 31, 2.0);
            let mut dispatched = vec![0.0; n];
            fill_window(&mut dispatched, 77, 1 << 31, 2.0);
            assert_eq!(portable, dispatched);
        }
    }

    #[test]
    fn keeps_the_expected_share_and_scales_kept_elements() {
        let m = dropout_mask(0.1, DropoutSeed { seed: 3, first_window: 0 }, SITE, 4, 100_001);
        let kept = m.iter().filter(|&&v| v != 0.0).count() as f64 / m.len() as f64;
        assert!((kept - 0.9).abs() < 0.003, "{kept}");
        assert!(m.iter().all(|&v| v == 0.0 || (v - 1.0 / 0.9).abs() < 1e-6));
    }

    /// Masks of a split batch are the whole batch's masks: any thread split draws the same.
    #[test]
    fn a_sub_batch_draws_the_whole_batchs_masks() {
        let whole = dropout_mask(0.3, DropoutSeed { seed: 9, first_window: 0 }, SITE, 5, 37);
        let tail = dropout_mask(0.3, DropoutSeed { seed: 9, first_window: 2 }, SITE, 3, 37);
        assert_eq!(&whole[2 * 37..], &tail[..]);
    }

    #[test]
    fn sites_windows_and_seeds_differ() {
        let a = dropout_mask(0.5, DropoutSeed { seed: 1, first_window: 0 }, SITE, 1, 256);
        let b = dropout_mask(0.5, DropoutSeed { seed: 2, first_window: 0 }, SITE, 1, 256);
        let c = dropout_mask(
            0.5,
            DropoutSeed { seed: 1, first_window: 0 },
            DropoutSite { layer: 1, kind: DropoutKind::AttentionWeights },
            1,
            256,
        );
        let d = dropout_mask(0.5, DropoutSeed { seed: 1, first_window: 0 }, SITE, 2, 256);
        assert_ne!(a, b);
        assert_ne!(a, c);
        assert_ne!(a[..], d[256..]);
        // Adjacent elements come from two halves of one hash: they must not be correlated.
        let same = a.chunks(2).filter(|p| p[0] == p[1]).count();
        assert!((40..=88).contains(&same), "{same} of 128 pairs equal");
    }
}
