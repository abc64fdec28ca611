//! The general part of the reader: Python pickles holding numbers, NumPy arrays and torch
//! tensors, turned into dense C-order arrays with their shapes checked.
use super::*;

/// A dense array in C order.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Array {
    pub(super) shape: Vec<usize>,
    pub(super) data: Vec<f64>,
}

pub(super) fn shape_str(shape: &[usize]) -> String {
    match shape {
        [d] => format!("({d},)"),
        _ => format!("({})", shape.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(", ")),
    }
}

pub(super) fn load_pickle(path: &Path) -> Result<Value> {
    let bytes = read_file(path)?;
    if bytes.starts_with(b"PK\x03\x04") {
        return Err(err(
            path,
            "is a zip archive (a torch.save file?), not a plain pickle; re-save it with pickle.dump of numpy arrays or lists",
        ));
    }
    serde_pickle::value_from_slice(
        &bytes,
        DeOptions::new().replace_unresolved_globals().keep_restore_state(),
    )
    .map_err(|e| err(path, format!("cannot be decoded as a pickle: {e}")))
}

/// Checks `a` is (F, *inner) — any shape whose first axis is frames and whose other axes
/// multiply to the same count, so (F, 63) and (F, 21, 3) both pass — finite, with F matching
/// `expect` (count, where it comes from). Returns F.
pub(super) fn frames_of(
    a: &Array,
    path: &Path,
    what: &str,
    expect: Option<&(usize, String)>,
    inner: &[usize],
) -> Result<usize> {
    let want: usize = inner.iter().product();
    let expected =
        format!("(F, {})", inner.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(", "));
    if a.shape.is_empty() || a.shape[1..].iter().product::<usize>() != want {
        return Err(err(
            path,
            format!("{what} has shape {} but {expected} was expected", shape_str(&a.shape)),
        ));
    }
    let f = a.shape[0];
    if let Some((n, from)) = expect {
        if f != *n {
            return Err(err(path, format!("{what} has {f} frames but {from} has {n}")));
        }
    }
    check_finite(a, path, what, want)?;
    Ok(f)
}

pub(super) fn check_finite(a: &Array, path: &Path, what: &str, per_frame: usize) -> Result<()> {
    if let Some(i) = a.data.iter().position(|x| !x.is_finite()) {
        let kind = if a.data[i].is_nan() { "NaN" } else { "Inf" };
        let per = per_frame.max(1);
        return Err(err(
            path,
            format!("{what} has a {kind} at frame {} (value {} of that frame)", i / per, i % per),
        ));
    }
    Ok(())
}

pub(super) fn kind_of(v: &Value) -> &'static str {
    match v {
        Value::None => "None (an unsupported Python object decodes to None)",
        Value::Bool(_) => "a bool",
        Value::I64(_) | Value::Int(_) => "an int",
        Value::F64(_) => "a float",
        Value::Bytes(_) => "bytes",
        Value::String(_) => "a string",
        Value::List(_) => "a list",
        Value::Tuple(_) => "a tuple (of an unsupported object)",
        Value::Set(_) | Value::FrozenSet(_) => "a set",
        Value::Dict(_) => "a dict",
    }
}

pub(super) fn key_str(k: &HashableValue) -> Option<String> {
    match k {
        HashableValue::String(s) => Some(s.clone()),
        HashableValue::Bytes(b) => Some(String::from_utf8_lossy(b).into_owned()),
        HashableValue::I64(i) => Some(i.to_string()),
        _ => None,
    }
}

pub(super) fn frame_key(k: &HashableValue) -> Option<usize> {
    match k {
        HashableValue::I64(i) => usize::try_from(*i).ok(),
        HashableValue::String(s) => s.trim().parse().ok(),
        _ => None,
    }
}

pub(super) fn is_frame_keyed(d: &BTreeMap<HashableValue, Value>) -> bool {
    !d.is_empty() && d.keys().all(|k| frame_key(k).is_some())
}

pub(super) fn get<'a>(d: &'a BTreeMap<HashableValue, Value>, key: &str) -> Option<&'a Value> {
    d.get(&HashableValue::String(key.to_string()))
        .or_else(|| d.get(&HashableValue::Bytes(key.as_bytes().to_vec())))
}

pub(super) fn dict_keys(d: &BTreeMap<HashableValue, Value>) -> String {
    let keys: Vec<String> = d.keys().filter_map(key_str).collect();
    list_keys(keys.iter())
}

pub(super) fn number(v: &Value) -> Option<f64> {
    match v {
        Value::F64(x) => Some(*x),
        Value::I64(i) => Some(*i as f64),
        Value::Bool(b) => Some(f64::from(u8::from(*b))),
        Value::Int(i) => i.to_string().parse().ok(),
        _ => None,
    }
}

/// Any array-like pickle value → dense array. Errors describe what was found.
pub(super) fn to_array(v: &Value) -> std::result::Result<Array, String> {
    if let Some(x) = number(v) {
        return Ok(Array { shape: vec![], data: vec![x] });
    }
    match v {
        Value::Tuple(items) => match special_array(items)? {
            Some(a) => Ok(a),
            None => nested(items),
        },
        Value::List(items) => nested(items),
        other => Err(format!("{} where an array was expected", kind_of(other))),
    }
}

pub(super) fn nested(items: &[Value]) -> std::result::Result<Array, String> {
    let flat: Option<Vec<f64>> = items.iter().map(number).collect();
    if let Some(data) = flat {
        return Ok(Array { shape: vec![items.len()], data });
    }
    let mut inner: Option<Vec<usize>> = None;
    let mut data = Vec::new();
    for (i, it) in items.iter().enumerate() {
        let a = to_array(it).map_err(|e| format!("item {i}: {e}"))?;
        match &inner {
            None => inner = Some(a.shape),
            Some(s) if *s != a.shape => {
                return Err(format!(
                    "ragged nesting: item {i} has shape {} but item 0 has {}",
                    shape_str(&a.shape),
                    shape_str(s)
                ))
            }
            _ => {}
        }
        data.extend(a.data);
    }
    let mut shape = vec![items.len()];
    shape.extend(inner.unwrap_or_default());
    Ok(Array { shape, data })
}

pub(super) fn shape_of(v: &Value) -> Option<Vec<usize>> {
    match v {
        Value::Tuple(items) | Value::List(items) => items
            .iter()
            .map(|x| match x {
                Value::I64(i) => usize::try_from(*i).ok(),
                _ => None,
            })
            .collect(),
        _ => None,
    }
}

pub(super) fn strides_of(v: &Value) -> Option<Vec<i64>> {
    match v {
        Value::Tuple(items) | Value::List(items) => items
            .iter()
            .map(|x| match x {
                Value::I64(i) => Some(*i),
                _ => None,
            })
            .collect(),
        _ => None,
    }
}

/// The numpy and torch structures serde-pickle leaves behind (with `keep_restore_state`):
/// - ndarray `__setstate__` state `(version, shape, dtype, is_fortran, raw)` (protocols 2–4);
/// - `_frombuffer(buffer, dtype, shape, order)` arguments (protocol 5);
/// - `_rebuild_tensor_v2(storage, offset, size, stride, …)` arguments, storage `(legacy bytes,)`;
/// - numpy scalar `(dtype, raw)`.
pub(super) fn special_array(items: &[Value]) -> std::result::Result<Option<Array>, String> {
    match items {
        [Value::I64(_), shape @ Value::Tuple(_), dtype, Value::Bool(fortran), raw @ (Value::Bytes(_) | Value::List(_))]
        | [shape @ Value::Tuple(_), dtype, Value::Bool(fortran), raw @ (Value::Bytes(_) | Value::List(_))] =>
        {
            let shape =
                shape_of(shape).ok_or("a numpy array whose shape is not a tuple of ints")?;
            numpy_array(shape, &parse_dtype(dtype), *fortran, raw).map(Some)
        }
        [raw @ Value::Bytes(_), dtype, shape @ Value::Tuple(_), Value::String(order)] => {
            let shape =
                shape_of(shape).ok_or("a numpy buffer whose shape is not a tuple of ints")?;
            numpy_array(shape, &parse_dtype(dtype), order == "F", raw).map(Some)
        }
        [Value::Tuple(storage), Value::I64(offset), size @ Value::Tuple(_), stride @ Value::Tuple(_), Value::Bool(_), ..] =>
        {
            let [Value::Bytes(bytes)] = storage.as_slice() else {
                return Err("a torch tensor whose storage is not embedded bytes (persistent storage is not supported)".into());
            };
            let shape = shape_of(size).ok_or("a torch tensor whose size is not a tuple of ints")?;
            let strides =
                strides_of(stride).ok_or("a torch tensor whose stride is not a tuple of ints")?;
            let offset = usize::try_from(*offset)
                .map_err(|_| "a torch tensor with a negative storage offset")?;
            let storage = torch_storage(bytes)?;
            gather(&storage, offset, &shape, &strides).map(|data| Some(Array { shape, data }))
        }
        [dtype @ (Value::Tuple(_) | Value::None), Value::Bytes(raw)] => {
            let data = decode_raw(raw, 1, &parse_dtype(dtype))?;
            Ok(Some(Array { shape: vec![], data }))
        }
        _ => Ok(None),
    }
}

#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Dtype {
    pub(super) kind: Option<char>,
    pub(super) size: Option<usize>,
    pub(super) big_endian: bool,
}

/// A dtype as serde-pickle leaves it: the `dtype('f8', False, True)` arguments (seen when the
/// dtype is memoised), its `BUILD` state `(3, '<', …)` (first sighting: byte order only), or
/// nothing.
pub(super) fn parse_dtype(v: &Value) -> Dtype {
    pub(super) fn from_str(s: &str) -> Dtype {
        let s = s.trim();
        let (big_endian, rest) = match s.chars().next() {
            Some('>') => (true, &s[1..]),
            Some('<' | '|' | '=') => (false, &s[1..]),
            _ => (false, s),
        };
        Dtype {
            kind: rest.chars().next(),
            size: rest.get(1..).and_then(|d| d.parse().ok()),
            big_endian,
        }
    }
    match v {
        Value::String(s) => from_str(s),
        Value::Tuple(items) | Value::List(items) => match items.as_slice() {
            [Value::String(s), ..] => from_str(s),
            [Value::Bytes(b), ..] => from_str(&String::from_utf8_lossy(b)),
            [Value::I64(_), Value::String(order), ..] => {
                Dtype { big_endian: order == ">", ..Dtype::default() }
            }
            _ => Dtype::default(),
        },
        _ => Dtype::default(),
    }
}

pub(super) fn numpy_array(
    shape: Vec<usize>,
    dtype: &Dtype,
    fortran: bool,
    raw: &Value,
) -> std::result::Result<Array, String> {
    let count: usize = shape.iter().product();
    let data = match raw {
        Value::Bytes(b) => decode_raw(b, count, dtype)?,
        Value::List(items) => {
            let d: Option<Vec<f64>> = items.iter().map(number).collect();
            let d = d.ok_or("a numpy object array holding non-numbers")?;
            if d.len() != count {
                return Err(format!(
                    "a numpy object array of {} items for shape {}",
                    d.len(),
                    shape_str(&shape)
                ));
            }
            d
        }
        other => return Err(format!("a numpy array whose data is {}", kind_of(other))),
    };
    let data = if fortran && shape.len() > 1 {
        let mut strides = Vec::with_capacity(shape.len());
        let mut s = 1i64;
        for &d in &shape {
            strides.push(s);
            s *= d as i64;
        }
        gather(&data, 0, &shape, &strides)?
    } else {
        data
    };
    Ok(Array { shape, data })
}

/// Elements of a strided view, in C order.
pub(super) fn gather(
    data: &[f64],
    offset: usize,
    shape: &[usize],
    strides: &[i64],
) -> std::result::Result<Vec<f64>, String> {
    if shape.len() != strides.len() {
        return Err(format!("{} sizes but {} strides", shape.len(), strides.len()));
    }
    let count: usize = shape.iter().product();
    let mut out = Vec::with_capacity(count);
    let mut idx = vec![0usize; shape.len()];
    for _ in 0..count {
        let at = offset as i64 + idx.iter().zip(strides).map(|(&i, &s)| i as i64 * s).sum::<i64>();
        let v = usize::try_from(at).ok().and_then(|a| data.get(a)).ok_or_else(|| {
            format!("a strided view reaching element {at} of a storage of {} elements", data.len())
        })?;
        out.push(*v);
        for k in (0..shape.len()).rev() {
            idx[k] += 1;
            if idx[k] < shape[k] {
                break;
            }
            idx[k] = 0;
        }
    }
    Ok(out)
}

/// Raw array bytes → values. An unknown element size is bytes / count; an unknown kind is
/// float, unless every value reads as a small integer (module docs).
pub(super) fn decode_raw(
    raw: &[u8],
    count: usize,
    dt: &Dtype,
) -> std::result::Result<Vec<f64>, String> {
    if count == 0 {
        return Ok(Vec::new());
    }
    let size = match dt.size {
        Some(s) => s,
        None if raw.len().is_multiple_of(count) => raw.len() / count,
        None => return Err(format!("{} bytes of array data for {count} elements", raw.len())),
    };
    if !matches!(size, 1 | 2 | 4 | 8) || raw.len() != size * count {
        return Err(format!(
            "{} bytes of array data for {count} elements of {size} bytes",
            raw.len()
        ));
    }
    let words: Vec<u64> = raw
        .chunks_exact(size)
        .map(|w| {
            let mut a = [0u8; 8];
            for (i, slot) in a.iter_mut().take(size).enumerate() {
                *slot = if dt.big_endian { w[size - 1 - i] } else { w[i] };
            }
            u64::from_le_bytes(a)
        })
        .collect();
    let bits = 8 * size as u32;
    let signed = |u: u64| ((u << (64 - bits)) as i64) >> (64 - bits);
    let kind = dt.kind.unwrap_or_else(|| {
        let small = |u: u64| signed(u).unsigned_abs() < 1u64 << (bits / 2);
        if size == 1 {
            'u'
        } else if words.iter().any(|&u| u != 0) && words.iter().all(|&u| small(u)) {
            'i'
        } else {
            'f'
        }
    });
    let value = |u: u64| -> Option<f64> {
        Some(match (kind, size) {
            ('f', 8) => f64::from_bits(u),
            ('f', 4) => f64::from(f32::from_bits(u as u32)),
            ('f', 2) => half_to_f64(u as u16),
            ('B', 2) => f64::from(f32::from_bits((u as u32) << 16)),
            ('i', _) => signed(u) as f64,
            ('u' | 'b', _) => u as f64,
            _ => return None,
        })
    };
    words
        .iter()
        .map(|&u| value(u))
        .collect::<Option<Vec<f64>>>()
        .ok_or_else(|| format!("an array of dtype kind {kind:?} with {size}-byte elements (only numbers are supported)"))
}

pub(super) fn half_to_f64(h: u16) -> f64 {
    let sign = if h & 0x8000 != 0 { -1.0 } else { 1.0 };
    let exp = i32::from((h >> 10) & 0x1f);
    let frac = f64::from(h & 0x3ff);
    sign * match exp {
        0 => frac * 2f64.powi(-24),
        31 if frac == 0.0 => f64::INFINITY,
        31 => f64::NAN,
        e => (1.0 + frac / 1024.0) * 2f64.powi(e - 15),
    }
}

/// torch storage classes and their element kinds and sizes.
pub(super) const TORCH_STORAGES: [(&str, char, usize); 10] = [
    ("DoubleStorage", 'f', 8),
    ("FloatStorage", 'f', 4),
    ("HalfStorage", 'f', 2),
    ("BFloat16Storage", 'B', 2),
    ("LongStorage", 'i', 8),
    ("IntStorage", 'i', 4),
    ("ShortStorage", 'i', 2),
    ("CharStorage", 'i', 1),
    ("ByteStorage", 'u', 1),
    ("BoolStorage", 'b', 1),
];

/// Values of a storage serialised by legacy `torch.save` (what `pickle.dump` of a tensor embeds):
/// a few small pickles naming the storage class, then the element count (i64) and the raw
/// little-endian elements.
pub(super) fn torch_storage(b: &[u8]) -> std::result::Result<Vec<f64>, String> {
    let contains = |needle: &[u8]| b.windows(needle.len()).any(|w| w == needle);
    let &(_, kind, size) = TORCH_STORAGES
        .iter()
        .find(|(name, _, _)| contains(name.as_bytes()))
        .ok_or("a torch tensor whose storage type is not one of the numeric torch storages")?;
    let start = (1..b.len().saturating_sub(7))
        .find(|&p| {
            let mut n = [0u8; 8];
            n.copy_from_slice(&b[p..p + 8]);
            let n = u64::from_le_bytes(n);
            b[p - 1] == b'.' && n.checked_mul(size as u64) == Some((b.len() - p - 8) as u64)
        })
        .ok_or("a torch tensor whose storage bytes do not end in a data block (not the legacy torch.save layout)")?;
    let raw = &b[start + 8..];
    decode_raw(
        raw,
        raw.len() / size,
        &Dtype { kind: Some(kind), size: Some(size), big_endian: false },
    )
}
