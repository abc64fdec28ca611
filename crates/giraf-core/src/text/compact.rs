//! The compact form of a text-encoder checkpoint that the page downloads and every native path
//! loads: each large matrix (word, position embeddings and every Linear weight, 2-D with at
//! least [`MIN_QUANTIZED_ELEMENTS`] values) as signed 8-bit integers with one f32 scale per row,
//! everything else (biases, LayerNorms, small tables) as f32, integer buffers as they are. A quarter of the f32 bytes for
//! MiniLM (90.9 MB → 22.9 MB), and the embeddings stay within cosine 0.999 of the f32 ones
//! (tested in `text::tests`). Compute stays f32: [`super::weights`] widens on load.
//!
//! Layout inside the safetensors file, for a quantised tensor `K` of shape `[rows, cols]`:
//!
//! ```text
//! K            I8   [rows, cols]           round(value / scale[row, col / 64]), in −127..=127
//! K.q8_scale   F32  [rows, ⌈cols / 64⌉]    max |value| of the group / 127 (1 if all zero)
//! ```
//!
//! Rows are PyTorch's first dimension: a Linear's output channel, an embedding's token; the
//! last group of a row is shorter when 64 does not divide the columns. The
//! metadata records the format and the sha256 of the f32 source.
use std::collections::BTreeMap;

use safetensors::tensor::TensorView;
use safetensors::{Dtype, SafeTensors};

use crate::error::{Error, Result};

/// Columns that share one scale: a row's outliers then cost precision only in their group.
/// Per-row scales alone left one fixture sentence at cosine 0.99899; groups of 64 cost 1/16
/// more bytes.
pub const Q8_GROUP: usize = 64;
/// Suffix of a quantised tensor's scales.
pub const Q8_SCALE_SUFFIX: &str = ".q8_scale";
/// Matrices smaller than this stay f32 (the token-type table, 2 × 384): nothing to gain.
pub const MIN_QUANTIZED_ELEMENTS: usize = 4096;
/// The `__metadata__` value of [`FORMAT_KEY`] in a compact file.
pub const FORMAT_Q8: &str = "giraf-q8-group64-v1";
pub const FORMAT_KEY: &str = "giraf_format";

/// True when `bytes` is a safetensors file already in the compact form.
pub fn is_compact(bytes: &[u8]) -> bool {
    SafeTensors::read_metadata(bytes)
        .ok()
        .and_then(|(_, m)| m.metadata().as_ref().and_then(|m| m.get(FORMAT_KEY).cloned()))
        .is_some_and(|f| f == FORMAT_Q8)
}

/// Quantises one row-major `[rows, cols]` matrix in groups of [`Q8_GROUP`] columns (the last
/// group of a row may be shorter): the i8 values and one scale per row and group, row-major
/// `[rows, cols.div_ceil(Q8_GROUP)]`.
pub fn quantize_groups(values: &[f32], rows: usize, cols: usize) -> (Vec<i8>, Vec<f32>) {
    debug_assert_eq!(values.len(), rows * cols);
    let mut q = Vec::with_capacity(values.len());
    let mut scales = Vec::with_capacity(rows * cols.div_ceil(Q8_GROUP));
    for row in values.chunks_exact(cols.max(1)).take(rows) {
        for group in row.chunks(Q8_GROUP) {
            let max = group.iter().fold(0.0f32, |m, v| m.max(v.abs()));
            let scale = if max > 0.0 { max / 127.0 } else { 1.0 };
            scales.push(scale);
            q.extend(group.iter().map(|v| (v / scale).round().clamp(-127.0, 127.0) as i8));
        }
    }
    (q, scales)
}

/// The compact form of an f32/f16/bf16 safetensors checkpoint (`source` names it in errors).
/// A file already compact is refused, so a build step cannot quantise twice.
pub fn compact_q8(bytes: &[u8], source: &str) -> Result<Vec<u8>> {
    let bad = |problem: String| Error::asset(source, problem);
    if is_compact(bytes) {
        return Err(bad("is already in the compact q8 form".into()));
    }
    let tensors = SafeTensors::deserialize(bytes)
        .map_err(|e| bad(format!("not a valid safetensors file ({} bytes): {e}", bytes.len())))?;
    // Owned bytes per output tensor, then views over them for the writer.
    let mut out: BTreeMap<String, (Dtype, Vec<usize>, Vec<u8>)> = BTreeMap::new();
    for (name, view) in tensors.tensors() {
        if name.ends_with(Q8_SCALE_SUFFIX) {
            return Err(bad(format!("tensor `{name}` uses the reserved suffix {Q8_SCALE_SUFFIX}")));
        }
        let shape = view.shape().to_vec();
        if !matches!(view.dtype(), Dtype::F32 | Dtype::F64 | Dtype::F16 | Dtype::BF16) {
            // Integer buffers (BERT's `position_ids`) are not weights: copied as they are.
            out.insert(name, (view.dtype(), shape, view.data().to_vec()));
            continue;
        }
        let values = super::weights::widen(&view, &name, source)?;
        let quantize = shape.len() == 2 && values.len() >= MIN_QUANTIZED_ELEMENTS;
        if quantize {
            let (q, scales) = quantize_groups(&values, shape[0], shape[1]);
            out.insert(
                name.clone(),
                (Dtype::I8, shape.clone(), q.iter().map(|&v| v as u8).collect()),
            );
            out.insert(
                format!("{name}{Q8_SCALE_SUFFIX}"),
                (
                    Dtype::F32,
                    vec![shape[0], shape[1].div_ceil(Q8_GROUP)],
                    scales.iter().flat_map(|s| s.to_le_bytes()).collect(),
                ),
            );
        } else {
            out.insert(
                name,
                (Dtype::F32, shape, values.iter().flat_map(|v| v.to_le_bytes()).collect()),
            );
        }
    }
    let views = out
        .iter()
        .map(|(name, (dtype, shape, data))| {
            TensorView::new(*dtype, shape.clone(), data)
                .map(|v| (name.clone(), v))
                .map_err(|e| bad(format!("tensor `{name}`: {e}")))
        })
        .collect::<Result<Vec<_>>>()?;
    use sha2::Digest;
    let sha: String = sha2::Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect();
    let metadata = std::collections::HashMap::from([
        (FORMAT_KEY.to_string(), FORMAT_Q8.to_string()),
        ("giraf_source_sha256".to_string(), sha),
    ]);
    safetensors::serialize(views, Some(metadata)).map_err(|e| bad(format!("writing: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each group is scaled by its own largest magnitude, reconstructs to within half a step,
    /// and an all-zero row stays zero.
    #[test]
    fn groups_quantise_within_half_a_step() {
        let rows = [vec![0.5f32, -1.0, 0.25, 0.0], vec![0.0; 4], vec![100.0, -3.0, 7.5, -100.0]];
        let flat: Vec<f32> = rows.concat();
        let (q, s) = quantize_groups(&flat, 3, 4);
        assert_eq!(s[1], 1.0);
        assert_eq!(&q[4..8], &[0, 0, 0, 0]);
        assert_eq!(q[1], -127);
        assert_eq!(q[8], 127);
        for (r, row) in rows.iter().enumerate() {
            for (c, v) in row.iter().enumerate() {
                let back = q[r * 4 + c] as f32 * s[r];
                assert!((back - v).abs() <= s[r] * 0.5 + 1e-6, "{r},{c}: {v} → {back}");
            }
        }
    }

    /// Large matrices become i8 + scales, small tensors stay f32, the result reads back through
    /// the weight loader within a step, and quantising twice is refused.
    #[test]
    fn compact_files_read_back_and_are_not_quantised_twice() {
        let big: Vec<f32> = (0..64 * 80).map(|i| ((i * 37 % 101) as f32 - 50.0) * 0.013).collect();
        let bias: Vec<f32> = (0..64).map(|i| i as f32 * 0.1).collect();
        let to_bytes = |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
        let (bb, sb) = (to_bytes(&big), to_bytes(&bias));
        let f32_file = safetensors::serialize(
            [
                ("w.weight", TensorView::new(Dtype::F32, vec![64, 80], &bb).unwrap()),
                ("w.bias", TensorView::new(Dtype::F32, vec![64], &sb).unwrap()),
            ],
            None,
        )
        .unwrap();
        let compact = compact_q8(&f32_file, "m.safetensors").unwrap();
        assert!(is_compact(&compact) && !is_compact(&f32_file));
        let t = SafeTensors::deserialize(&compact).unwrap();
        assert_eq!(t.tensor("w.weight").unwrap().dtype(), Dtype::I8);
        assert_eq!(t.tensor("w.bias").unwrap().dtype(), Dtype::F32);
        assert!(compact.len() < f32_file.len() / 3, "{} vs {}", compact.len(), f32_file.len());
        let ck = super::super::weights::Checkpoint::parse(&compact, "m.safetensors").unwrap();
        let w = ck.values("w.weight", &[64, 80]).unwrap();
        let step = 0.65 / 127.0;
        assert!(w.iter().zip(&big).all(|(a, b)| (a - b).abs() <= step * 0.5 + 1e-6));
        assert_eq!(ck.values("w.bias", &[64]).unwrap(), bias);
        let e = compact_q8(&compact, "m.safetensors").unwrap_err().to_string();
        assert!(e.contains("m.safetensors") && e.contains("already"), "{e}");
    }
}
