//! Reading BERT-family tensors out of a safetensors buffer into burn modules.
//!
//! burn-store is not enabled in this crate, so tensors are read with the `safetensors` crate and
//! turned into [`Param`]s directly: PyTorch `Linear` weights (`[out, in]`) are transposed on the
//! CPU into burn's `[in, out]`, F16/BF16/F64 checkpoints are widened/narrowed to f32, and the
//! compact form's i8 matrices (`text::compact`) are multiplied back by their row scales. Every
//! failure names the file and the tensor.
use burn::module::Param;
use burn::nn::{Embedding, LayerNorm, LayerNormConfig, Linear};
use burn::tensor::{Device, TensorData};
use safetensors::tensor::TensorView;
use safetensors::{Dtype, SafeTensors};

use crate::error::{Error, Result};

/// A parsed safetensors buffer and the key prefix its tensors carry (`""`, `"bert."`, …).
pub(crate) struct Checkpoint<'a> {
    tensors: SafeTensors<'a>,
    source: String,
    prefix: String,
}

impl<'a> Checkpoint<'a> {
    /// Parses the header; `source` names the file in errors.
    pub fn parse(bytes: &'a [u8], source: &str) -> Result<Self> {
        let tensors = SafeTensors::deserialize(bytes).map_err(|e| {
            Error::asset(
                source,
                format!("not a valid safetensors file ({} bytes): {e}", bytes.len()),
            )
        })?;
        Ok(Checkpoint { tensors, source: source.to_string(), prefix: String::new() })
    }

    /// True when the file holds `key` (without any prefix).
    pub fn has(&self, key: &str) -> bool {
        self.tensors.tensor(key).is_ok()
    }

    /// True when the file holds `key` under the selected prefix.
    pub fn has_prefixed(&self, key: &str) -> bool {
        self.has(&format!("{}{key}", self.prefix))
    }

    /// Uses the first of `prefixes` under which `probe` exists; an error listing what the file
    /// holds when none does.
    pub fn select_prefix(&mut self, probe: &str, prefixes: &[&str], what: &str) -> Result<()> {
        for p in prefixes {
            if self.has(&format!("{p}{probe}")) {
                self.prefix = p.to_string();
                return Ok(());
            }
        }
        let mut names = self.tensors.names();
        names.sort();
        let shown: Vec<&str> = names.iter().take(6).copied().collect();
        let tried: Vec<String> = prefixes.iter().map(|p| format!("`{p}{probe}`")).collect();
        Err(self.error(format!(
            "no tensor {} — not a {what} checkpoint? it holds {} tensors, e.g. {:?}",
            tried.join(" or "),
            names.len(),
            shown
        )))
    }

    fn error(&self, problem: String) -> Error {
        Error::asset(&self.source, problem)
    }

    /// The tensor `prefix + key` as f32 values, checked against `shape`.
    pub fn values(&self, key: &str, shape: &[usize]) -> Result<Vec<f32>> {
        let name = format!("{}{key}", self.prefix);
        let view = self
            .tensors
            .tensor(&name)
            .map_err(|_| self.error(format!("missing tensor `{name}`")))?;
        if view.shape() != shape {
            return Err(self.error(format!(
                "tensor `{name}` has shape {:?}, expected {shape:?} (does config.json match these weights?)",
                view.shape()
            )));
        }
        let values = match view.dtype() {
            Dtype::I8 => self.dequantize(&name, &view)?,
            _ => widen(&view, &name, &self.source)?,
        };
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(
                self.error(format!("tensor `{name}` holds a non-finite value at flat index {i}"))
            );
        }
        Ok(values)
    }

    /// An i8 tensor of the compact form (`text::compact`) times its group scales.
    fn dequantize(&self, name: &str, view: &TensorView) -> Result<Vec<f32>> {
        use super::compact::{Q8_GROUP, Q8_SCALE_SUFFIX};
        let scale_name = format!("{name}{Q8_SCALE_SUFFIX}");
        let (rows, cols) = match *view.shape() {
            [r, c] => (r, c),
            ref other => {
                return Err(self.error(format!(
                    "tensor `{name}` is i8 of shape {other:?}; only matrices are quantised"
                )))
            }
        };
        let groups = cols.div_ceil(Q8_GROUP);
        let scales = match self.tensors.tensor(&scale_name) {
            Ok(s) if s.shape() == [rows, groups] && s.dtype() == Dtype::F32 => {
                widen(&s, &scale_name, &self.source)?
            }
            Ok(s) => {
                return Err(self.error(format!(
                    "tensor `{scale_name}` is {:?} {:?}, expected F32 [{rows}, {groups}]",
                    s.dtype(),
                    s.shape()
                )))
            }
            Err(_) => {
                return Err(
                    self.error(format!("tensor `{name}` is i8 but the file has no `{scale_name}`"))
                )
            }
        };
        Ok(view
            .data()
            .iter()
            .enumerate()
            .map(|(i, &q)| q as i8 as f32 * scales[(i / cols) * groups + (i % cols) / Q8_GROUP])
            .collect())
    }

    fn param<const D: usize>(
        &self,
        values: Vec<f32>,
        shape: [usize; D],
        device: &Device,
    ) -> Param<burn::tensor::Tensor<D>> {
        Param::from_data(TensorData::new(values, shape), device)
    }

    /// An embedding table `key` of `[rows, width]`.
    pub fn embedding(
        &self,
        key: &str,
        rows: usize,
        width: usize,
        device: &Device,
    ) -> Result<Embedding> {
        let w = self.values(key, &[rows, width])?;
        Ok(Embedding { weight: self.param(w, [rows, width], device) })
    }

    /// A PyTorch `Linear` under `key` (`.weight` `[d_out, d_in]`, `.bias` `[d_out]`) as burn's
    /// `[d_in, d_out]` layout.
    pub fn linear(&self, key: &str, d_in: usize, d_out: usize, device: &Device) -> Result<Linear> {
        let w = self.values(&format!("{key}.weight"), &[d_out, d_in])?;
        let b = self.values(&format!("{key}.bias"), &[d_out])?;
        let mut t = vec![0.0f32; w.len()];
        for o in 0..d_out {
            for i in 0..d_in {
                t[i * d_out + o] = w[o * d_in + i];
            }
        }
        Ok(Linear {
            weight: self.param(t, [d_in, d_out], device),
            bias: Some(self.param(b, [d_out], device)),
        })
    }

    /// A LayerNorm under `key` (`.weight`/`.bias`, or the legacy `.gamma`/`.beta`).
    pub fn layer_norm(
        &self,
        key: &str,
        width: usize,
        eps: f64,
        device: &Device,
    ) -> Result<LayerNorm> {
        let full = |suffix: &str| format!("{}{key}.{suffix}", self.prefix);
        let (w, b) = if !self.has(&full("weight")) && self.has(&full("gamma")) {
            ("gamma", "beta")
        } else {
            ("weight", "bias")
        };
        let gamma = self.values(&format!("{key}.{w}"), &[width])?;
        let beta = self.values(&format!("{key}.{b}"), &[width])?;
        let mut norm = LayerNormConfig::new(width).with_epsilon(eps).init(device);
        norm.gamma = self.param(gamma, [width], device);
        norm.beta = Some(self.param(beta, [width], device));
        Ok(norm)
    }
}

/// The f32 values of a float tensor (F32, F64, F16, BF16); other dtypes are an error naming
/// `name` in `source`.
pub(crate) fn widen(view: &TensorView, name: &str, source: &str) -> Result<Vec<f32>> {
    let data = view.data();
    Ok(match view.dtype() {
        Dtype::F32 => {
            data.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect()
        }
        Dtype::F64 => data
            .chunks_exact(8)
            .map(|b| f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]) as f32)
            .collect(),
        Dtype::F16 => {
            data.chunks_exact(2).map(|b| f16_to_f32(u16::from_le_bytes([b[0], b[1]]))).collect()
        }
        Dtype::BF16 => data
            .chunks_exact(2)
            .map(|b| f32::from_bits((u16::from_le_bytes([b[0], b[1]]) as u32) << 16))
            .collect(),
        other => {
            return Err(Error::asset(
                source,
                format!(
                "tensor `{name}` has dtype {other:?}; expected a float type (or i8 with scales)"
            ),
            ))
        }
    })
}

/// IEEE half → single precision.
fn f16_to_f32(h: u16) -> f32 {
    let sign = ((h >> 15) as u32) << 31;
    let exp = ((h >> 10) & 0x1F) as u32;
    let frac = (h & 0x3FF) as u32;
    let bits = match (exp, frac) {
        (0, 0) => sign,
        (0, f) => {
            // Subnormal: renormalise.
            let shift = f.leading_zeros() - 21;
            sign | ((127 - 15 - shift + 1) << 23) | ((f << (shift + 13)) & 0x7F_FFFF)
        }
        (0x1F, f) => sign | 0x7F80_0000 | (f << 13),
        (e, f) => sign | ((e + 127 - 15) << 23) | (f << 13),
    };
    f32::from_bits(bits)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn half_precision_decodes() {
        assert_eq!(f16_to_f32(0x3C00), 1.0);
        assert_eq!(f16_to_f32(0xC000), -2.0);
        assert_eq!(f16_to_f32(0x3555), 0.333_251_95);
        assert_eq!(f16_to_f32(0x0001), 5.960_464_5e-8);
        assert_eq!(f16_to_f32(0x7BFF), 65504.0);
        assert!(f16_to_f32(0x7C00).is_infinite());
    }
}
