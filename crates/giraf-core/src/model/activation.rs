//! GELU (`x · Φ(x) = ½ x (1 + erf(x / √2))`) and softmax, fused and vectorisable on the flex
//! CPU device.
//!
//! burn-flex computes GELU and its derivative one element at a time through `libm::erff`, and
//! softmax under autodiff as five separate tensor ops (max, subtract, a scalar `exp`, sum,
//! divide) with as many again in the backward pass: together about a fifth of a training step
//! on the two-core machines (docs/perf.md). Here, where a tensor lives on the flex device (plain
//! or under autodiff) and is f32, each runs as one pass over the raw buffer forward and one
//! backward, with a rational erf (the one XLA and Eigen use, ≤ 5e-7 from libm over all f32) and a
//! polynomial exp; where the CPU has AVX-512 the loops are compiled for it. Every other device
//! and dtype (WebGPU in the page, f16) takes burn's own functions.

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::NoCheckpointing;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{unary, Backward, Ops, OpsKind};
use burn::backend::flex::FlexTensor;
use burn::backend::{Autodiff, Flex};
use burn::tensor::{activation, DType, Tensor, TensorData};

/// GELU (erf form) of `x`, differentiable; burn's `activation::gelu` to float rounding.
pub fn gelu<const D: usize>(x: Tensor<D>) -> Tensor<D> {
    on_flex(x, Gelu).unwrap_or_else(activation::gelu)
}

/// Softmax of `x` along its last dimension, differentiable; burn's `activation::softmax` to
/// float rounding.
pub fn softmax<const D: usize>(x: Tensor<D>, dim: usize) -> Tensor<D> {
    if dim + 1 != D {
        return activation::softmax(x, dim);
    }
    on_flex(x, SoftmaxLastDim).unwrap_or_else(|x| activation::softmax(x, dim))
}

/// An elementwise-or-row op with a fused forward and backward on flex buffers.
trait FlexOp: Backward<Flex, 1, State = FlexTensor> + Copy {
    /// The backward pass needs the op's output (softmax) rather than its input (GELU).
    const SAVES_OUTPUT: bool;
    /// The op over contiguous values, in place; `row` is the last dimension's length.
    fn forward_in_place(values: &mut [f32], row: usize);
    /// `grads` ← the input's gradient, from the saved tensor's values and the output's gradient.
    fn backward_in_place(saved: &[f32], grads: &mut [f32], row: usize);
}

/// Runs `op` where `x` is an f32 flex tensor (tracked or not); hands `x` back otherwise.
// The large `Err` is the caller's own tensor handed back once per call, not an error path.
#[allow(clippy::result_large_err)]
fn on_flex<const D: usize, O: FlexOp>(x: Tensor<D>, op: O) -> Result<Tensor<D>, Tensor<D>> {
    if x.dtype() != DType::F32 {
        return Err(x);
    }
    // The probe clones only a handle; `x` is dropped before the buffer is touched, so an
    // unshared input can be overwritten in place.
    if let Ok(tracked) = x.clone().try_into_primitive::<Autodiff<Flex>>() {
        drop(x);
        let (input, guard) = tracked.into_parts();
        let output = match op.prepare::<NoCheckpointing>([guard]).compute_bound().stateful() {
            OpsKind::Tracked(prep) if O::SAVES_OUTPUT => {
                let output = forward::<O>(input);
                prep.finish(output.clone(), output)
            }
            OpsKind::Tracked(prep) => {
                let output = forward::<O>(input.clone());
                prep.finish(input, output)
            }
            OpsKind::UnTracked(prep) => prep.finish(forward::<O>(input)),
        };
        return Ok(Tensor::from_primitive::<Autodiff<Flex>>(output));
    }
    if let Ok(plain) = x.clone().try_into_primitive::<Flex>() {
        drop(x);
        return Ok(Tensor::from_primitive::<Flex>(forward::<O>(plain)));
    }
    Err(x)
}

fn row_length(x: &FlexTensor) -> usize {
    x.layout().shape().iter().last().copied().unwrap_or(1).max(1)
}

/// The op over `x`, in place when its buffer is unshared and contiguous from the start.
fn forward<O: FlexOp>(mut x: FlexTensor) -> FlexTensor {
    let row = row_length(&x);
    if x.is_unique() && x.is_contiguous() && x.layout().start_offset() == 0 {
        let n = x.layout().num_elements();
        if let Some(values) = x.try_storage_mut::<f32>() {
            dispatch_forward::<O>(&mut values[..n], row);
            return x;
        }
    }
    let x = contiguous(x);
    let mut out = as_f32(&x).to_vec();
    dispatch_forward::<O>(&mut out, row);
    FlexTensor::from_data(TensorData::new(out, x.layout().shape().clone()))
}

/// The input's gradient, written into `grad`'s buffer when it is unshared.
fn backward<O: FlexOp>(saved: FlexTensor, mut grad: FlexTensor) -> FlexTensor {
    let saved = contiguous(saved);
    let row = row_length(&saved);
    let values = as_f32(&saved);
    if grad.is_unique()
        && grad.is_contiguous()
        && grad.layout().start_offset() == 0
        && grad.layout().shape() == saved.layout().shape()
    {
        let n = values.len();
        if let Some(grads) = grad.try_storage_mut::<f32>() {
            dispatch_backward::<O>(values, &mut grads[..n], row);
            return grad;
        }
    }
    let mut out = as_f32(&contiguous(grad)).to_vec();
    dispatch_backward::<O>(values, &mut out, row);
    FlexTensor::from_data(TensorData::new(out, saved.layout().shape().clone()))
}

fn contiguous(x: FlexTensor) -> FlexTensor {
    if x.as_slice::<f32>().is_some() {
        x
    } else {
        x.to_contiguous()
    }
}

fn as_f32(x: &FlexTensor) -> &[f32] {
    x.as_slice::<f32>().expect("a contiguous f32 flex tensor")
}

fn dispatch_forward<O: FlexOp>(values: &mut [f32], row: usize) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f") {
        // SAFETY: the CPU has the features the function is compiled for (checked above).
        unsafe { forward_avx512::<O>(values, row) };
        return;
    }
    O::forward_in_place(values, row);
}

fn dispatch_backward<O: FlexOp>(saved: &[f32], grads: &mut [f32], row: usize) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f") {
        // SAFETY: as above.
        unsafe { backward_avx512::<O>(saved, grads, row) };
        return;
    }
    O::backward_in_place(saved, grads, row);
}

// The ops' bodies are `#[inline(always)]`, so they are compiled again inside these.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl")]
unsafe fn forward_avx512<O: FlexOp>(values: &mut [f32], row: usize) {
    O::forward_in_place(values, row);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl")]
unsafe fn backward_avx512<O: FlexOp>(saved: &[f32], grads: &mut [f32], row: usize) {
    O::backward_in_place(saved, grads, row);
}

/// GELU; the backward pass keeps the input (the derivative needs x).
#[derive(Debug, Clone, Copy)]
struct Gelu;

impl Backward<Flex, 1> for Gelu {
    type State = FlexTensor;

    fn backward(self, ops: Ops<FlexTensor, 1>, grads: &mut Gradients, _: &mut Checkpointer) {
        let input = ops.state;
        unary::<Flex, _>(ops.parents, ops.node, grads, |grad| backward::<Gelu>(input, grad));
    }
}

impl FlexOp for Gelu {
    const SAVES_OUTPUT: bool = false;

    #[inline(always)]
    fn forward_in_place(values: &mut [f32], _: usize) {
        for v in values.iter_mut() {
            *v = gelu_scalar(*v);
        }
    }

    #[inline(always)]
    fn backward_in_place(inputs: &[f32], grads: &mut [f32], _: usize) {
        for (g, &x) in grads.iter_mut().zip(inputs) {
            *g *= gelu_derivative(x);
        }
    }
}

/// Softmax over the last dimension; the backward pass keeps the output y:
/// dx = y ⊙ (g − Σ g ⊙ y) per row.
#[derive(Debug, Clone, Copy)]
struct SoftmaxLastDim;

impl Backward<Flex, 1> for SoftmaxLastDim {
    type State = FlexTensor;

    fn backward(self, ops: Ops<FlexTensor, 1>, grads: &mut Gradients, _: &mut Checkpointer) {
        let output = ops.state;
        unary::<Flex, _>(ops.parents, ops.node, grads, |grad| {
            backward::<SoftmaxLastDim>(output, grad)
        });
    }
}

impl FlexOp for SoftmaxLastDim {
    const SAVES_OUTPUT: bool = true;

    #[inline(always)]
    fn forward_in_place(values: &mut [f32], row: usize) {
        for r in values.chunks_exact_mut(row) {
            let max = r.iter().fold(f32::NEG_INFINITY, |m, &v| if v > m { v } else { m });
            // A row of -inf (or one holding NaN) has no finite maximum: burn gives NaN there too.
            let max = if max.is_finite() { max } else { f32::NAN };
            for v in r.iter_mut() {
                *v = exp_non_positive(*v - max);
            }
            let sum = lane_sum(r);
            let inv = 1.0 / sum;
            for v in r.iter_mut() {
                *v *= inv;
            }
        }
    }

    #[inline(always)]
    fn backward_in_place(outputs: &[f32], grads: &mut [f32], row: usize) {
        for (g, y) in grads.chunks_exact_mut(row).zip(outputs.chunks_exact(row)) {
            let dot = lane_dot(g, y);
            for (g, &y) in g.iter_mut().zip(y) {
                *g = y * (*g - dot);
            }
        }
    }
}

/// a·b + c, rounded twice: `f32::mul_add` is a slow libm call where the CPU has no FMA (the
/// portable path, wasm), and Rust never fuses a separate multiply and add.
#[inline(always)]
fn madd(a: f32, b: f32, c: f32) -> f32 {
    a * b + c
}

/// Σ xs, in 16 interleaved partial sums: one running f32 sum is a serial dependency the
/// compiler may not reorder, which would keep the loop scalar.
#[inline(always)]
fn lane_sum(xs: &[f32]) -> f32 {
    let mut lanes = [0.0f32; 16];
    let chunks = xs.chunks_exact(16);
    let tail: f32 = chunks.remainder().iter().sum();
    for c in chunks {
        for (lane, &x) in lanes.iter_mut().zip(c) {
            *lane += x;
        }
    }
    lanes.iter().sum::<f32>() + tail
}

/// Σ a ⊙ b, the same way.
#[inline(always)]
fn lane_dot(a: &[f32], b: &[f32]) -> f32 {
    let mut lanes = [0.0f32; 16];
    let (ca, cb) = (a.chunks_exact(16), b.chunks_exact(16));
    let tail: f32 = ca.remainder().iter().zip(cb.remainder()).map(|(x, y)| x * y).sum();
    for (x, y) in ca.zip(cb) {
        for ((lane, &x), &y) in lanes.iter_mut().zip(x).zip(y) {
            *lane = madd(x, y, *lane);
        }
    }
    lanes.iter().sum::<f32>() + tail
}

const FRAC_1_SQRT_2: f32 = std::f32::consts::FRAC_1_SQRT_2;
/// 1 / √(2π).
const FRAC_1_SQRT_2PI: f32 = 0.398_942_3;

#[inline(always)]
pub(crate) fn gelu_scalar(x: f32) -> f32 {
    0.5 * x * (1.0 + erf(x * FRAC_1_SQRT_2))
}

/// Φ(x) + x φ(x).
#[inline(always)]
pub(crate) fn gelu_derivative(x: f32) -> f32 {
    let cdf = 0.5 * (1.0 + erf(x * FRAC_1_SQRT_2));
    cdf + x * FRAC_1_SQRT_2PI * exp_non_positive(-0.5 * x * x)
}

/// erf as a rational function of x on [-4, 4] (odd degree-13 numerator, even degree-8
/// denominator; XLA's and Eigen's single-precision erf). |erf(4)| rounds to 1 in f32.
#[inline(always)]
#[allow(clippy::excessive_precision)]
pub(crate) fn erf(x: f32) -> f32 {
    // `clamp` keeps NaN (`min`/`max` would turn it into ±4).
    let x = x.clamp(-4.0, 4.0);
    let x2 = x * x;
    let mut p = madd(x2, -2.726_142_258_013_06e-10, 2.770_681_424_959_02e-08);
    p = madd(x2, p, -2.101_024_020_825_08e-06);
    p = madd(x2, p, -5.692_506_394_623_46e-05);
    p = madd(x2, p, -7.349_906_303_268_55e-04);
    p = madd(x2, p, -2.954_599_808_540_25e-03);
    p = madd(x2, p, -1.609_603_332_624_15e-02);
    p *= x;
    let mut q = madd(x2, -1.456_607_184_649_96e-05, -2.133_740_552_789_05e-04);
    q = madd(x2, q, -1.682_826_974_382_03e-03);
    q = madd(x2, q, -7.373_329_167_204_68e-03);
    q = madd(x2, q, -1.426_473_905_141_89e-02);
    p / q
}

/// e^a for a ≤ 0 (Cephes' expf polynomial after a base-2 range reduction); below a = -87 it
/// returns e^-87 (≈ 1.6e-38, where f32 leaves the normal range). NaN stays NaN.
#[inline(always)]
#[allow(clippy::excessive_precision)]
pub(crate) fn exp_non_positive(a: f32) -> f32 {
    const LOG2_E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_359_375;
    const LN2_LO: f32 = -2.121_944_4e-4;
    // 1.5·2²³: adding and subtracting it rounds to the nearest integer without a libm call.
    const ROUND: f32 = 12_582_912.0;
    let a = if a < -87.0 { -87.0 } else { a };
    let shifted = madd(a, LOG2_E, ROUND);
    let n = shifted - ROUND;
    let r = madd(n, -LN2_LO, madd(n, -LN2_HI, a));
    let mut p = madd(r, 1.987_569_150_0e-4, 1.398_199_950_7e-3);
    p = madd(r, p, 8.333_451_907_3e-3);
    p = madd(r, p, 4.166_579_589_4e-2);
    p = madd(r, p, 1.666_666_545_9e-1);
    p = madd(r, p, 5.000_000_120_1e-1);
    let e = madd(r * r, p, r) + 1.0;
    // n ∈ [-126, 0] sits in the low mantissa bits of `shifted`: 2ⁿ is built from its exponent
    // bits with integer arithmetic (an `as i32` conversion would keep the loop scalar). For NaN
    // the scale is garbage, but `e` is NaN.
    let n_bits = (shifted.to_bits() as i32).wrapping_sub(ROUND.to_bits() as i32);
    let scale = f32::from_bits((n_bits.wrapping_add(127) as u32) << 23);
    e * scale
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::{Device, Distribution};

    /// Every 97th f32 in [-10, 10] and the edges: the rational erf against libm's.
    #[test]
    fn erf_matches_libm_to_float_rounding() {
        let mut worst = 0.0f64;
        let mut bits = (-10.0f32).to_bits();
        let mut xs = vec![0.0f32, -0.0, 4.0, -4.0, 1e-30, -1e-30, 50.0, -50.0];
        // Negative floats have descending bit patterns from -0 to -10.
        while bits > 0x8000_0000 {
            xs.push(f32::from_bits(bits));
            bits -= 97;
        }
        let mut x = 0.0f32;
        while x < 10.0 {
            xs.push(x);
            x = f32::from_bits(x.to_bits() + 97).max(1e-38);
        }
        for &x in &xs {
            let err = (erf(x) as f64 - libm::erf(x as f64)).abs();
            worst = worst.max(err);
        }
        assert!(worst < 5e-7, "worst |erf - libm| = {worst:e}");
        assert!(erf(f32::NAN).is_nan());
        assert!(gelu_scalar(f32::NAN).is_nan() && gelu_derivative(f32::NAN).is_nan());
        assert_eq!(gelu_scalar(f32::INFINITY), f32::INFINITY);
    }

    #[test]
    fn exp_matches_libm_on_the_non_positive_half() {
        let mut worst_rel = 0.0f64;
        let mut a = -87.0f32;
        while a <= 0.0 {
            let exact = (a as f64).exp();
            worst_rel = worst_rel.max(((exp_non_positive(a) as f64) - exact).abs() / exact);
            a += 0.001_7;
        }
        assert!(worst_rel < 5e-7, "worst relative error {worst_rel:e}");
        assert_eq!(exp_non_positive(0.0), 1.0);
        assert!(exp_non_positive(-1e4) >= 0.0 && exp_non_positive(-1e4) < 1e-37);
        assert!(exp_non_positive(f32::NAN).is_nan());
    }

    /// The derivative against a central difference of the f64 GELU.
    #[test]
    fn derivative_matches_a_finite_difference() {
        let gelu64 = |x: f64| 0.5 * x * (1.0 + libm::erf(x / std::f64::consts::SQRT_2));
        for i in -800..=800 {
            let x = i as f64 / 100.0;
            let h = 1e-5;
            let numeric = (gelu64(x + h) - gelu64(x - h)) / (2.0 * h);
            let ours = gelu_derivative(x as f32) as f64;
            assert!((ours - numeric).abs() < 2e-6, "x {x}: {ours} vs {numeric}");
        }
    }

    /// Forward and backward through the tensor API on the flex device, plain and under
    /// autodiff, strided and shared inputs included, against burn's own GELU.
    #[test]
    fn tensor_gelu_matches_burn_forward_and_backward() {
        let device = Device::flex();
        let base = Tensor::<3>::random([3, 17, 29], Distribution::Normal(0.0, 2.0), &device);
        let close = |a: Tensor<3>, b: Tensor<3>, what: &str| {
            let a = a.into_data().try_to_vec::<f32>().unwrap();
            let b = b.into_data().try_to_vec::<f32>().unwrap();
            assert_eq!(a.len(), b.len());
            let worst = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max);
            assert!(worst < 2e-6, "{what}: worst difference {worst:e}");
        };

        // Plain: an unshared buffer (in place), a shared one and a transposed view.
        close(gelu(base.clone() * 1.0), activation::gelu(base.clone()), "plain, in place");
        let shared = base.clone();
        close(gelu(shared.clone()), activation::gelu(shared), "plain, shared");
        let view = base.clone().swap_dims(1, 2);
        close(gelu(view.clone()), activation::gelu(view), "plain, transposed");

        // Autodiff: the same upstream gradient through ours and burn's.
        let ad = device.clone().autodiff();
        let weights = Tensor::<3>::random([3, 29, 17], Distribution::Normal(0.0, 1.0), &ad);
        let grad_of = |f: fn(Tensor<3>) -> Tensor<3>| {
            let x = Tensor::<3>::from_data(base.to_data(), &ad).require_grad();
            let y = f(x.clone().swap_dims(1, 2));
            let loss = (y.clone() * weights.clone()).sum();
            let grads = loss.backward();
            (y.inner(), x.grad(&grads).expect("gradient of the input"))
        };
        let (ours_y, ours_dx) = grad_of(gelu);
        let (burn_y, burn_dx) = grad_of(activation::gelu);
        close(ours_y, burn_y, "autodiff forward");
        close(ours_dx.clone(), burn_dx, "autodiff backward");
        // And against the derivative written out, element by element.
        let x = base.into_data().try_to_vec::<f32>().unwrap();
        let w = weights.inner().swap_dims(1, 2).into_data().try_to_vec::<f32>().unwrap();
        let expected: Vec<f32> = x.iter().zip(&w).map(|(&x, &w)| w * gelu_derivative(x)).collect();
        let ours_dx = ours_dx.into_data().try_to_vec::<f32>().unwrap();
        let worst = ours_dx.iter().zip(&expected).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
        assert!(worst < 1e-6, "autodiff backward: worst difference {worst:e}");
    }

    /// Softmax over the last dimension, plain and under autodiff (a transposed input included),
    /// against burn's own, forward and backward; rows of -inf and NaN give NaN as burn's do.
    #[test]
    fn tensor_softmax_matches_burn_forward_and_backward() {
        let device = Device::flex();
        let base = Tensor::<4>::random([2, 3, 19, 23], Distribution::Normal(0.0, 3.0), &device);
        let close = |a: Tensor<4>, b: Tensor<4>, what: &str| {
            let a = a.into_data().try_to_vec::<f32>().unwrap();
            let b = b.into_data().try_to_vec::<f32>().unwrap();
            let worst = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max);
            assert!(worst < 1e-6, "{what}: worst difference {worst:e}");
        };
        close(softmax(base.clone() * 1.0, 3), activation::softmax(base.clone(), 3), "in place");
        let view = base.clone().swap_dims(2, 3);
        close(softmax(view.clone(), 3), activation::softmax(view, 3), "transposed");
        close(softmax(base.clone(), 1), activation::softmax(base.clone(), 1), "other dim");

        let ad = device.clone().autodiff();
        let weights = Tensor::<4>::random([2, 3, 23, 19], Distribution::Normal(0.0, 1.0), &ad);
        let grad_of = |f: &dyn Fn(Tensor<4>) -> Tensor<4>| {
            let x = Tensor::<4>::from_data(base.to_data(), &ad).require_grad();
            let y = f(x.clone().swap_dims(2, 3));
            let grads = (y.clone() * weights.clone()).sum().backward();
            (y.inner(), x.grad(&grads).expect("gradient of the input"))
        };
        let (ours_y, ours_dx) = grad_of(&|x| softmax(x, 3));
        let (burn_y, burn_dx) = grad_of(&|x| activation::softmax(x, 3));
        close(ours_y, burn_y, "autodiff forward");
        close(ours_dx, burn_dx, "autodiff backward");

        let odd = Tensor::<2>::from_floats(
            [[f32::NEG_INFINITY, f32::NEG_INFINITY], [f32::NAN, 1.0], [1.0, 1.0]],
            &device,
        );
        let out = softmax(odd, 1).into_data().try_to_vec::<f32>().unwrap();
        assert!(out[..4].iter().all(|v| v.is_nan()), "{out:?}");
        assert_eq!(&out[4..], &[0.5, 0.5]);
    }
}
