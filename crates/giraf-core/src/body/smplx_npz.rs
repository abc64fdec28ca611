//! Loads a user-supplied SMPL-X model file (`SMPLX_NEUTRAL.npz` etc.) into a [`Body`], so users
//! with an SMPL-X licence can run everything on the real body model.
//!
//! Read: `v_template` (V,3), `f` (F,3), `weights` (V,55), `J_regressor` (55,V), `kintree_table`
//! (2,55; checked against SMPL-X's tree). Ignored for now, and said so by [`SmplxLoad::ignored`]:
//! `shapedirs` (shape blend shapes — the template shape is used) and `posedirs` (pose-corrective
//! blend shapes — plain LBS is used). Jaw and eye weights are folded into the head.
//! Fingertips: SMPL-X has no fingertip joints; for the standard 10,475-vertex topology we use
//! the fingertip vertices of the `smplx` package's `vertex_ids`, otherwise we extend each distal
//! phalanx by its own length.
use std::io::Read;

use glam::Vec3;

use super::Body;
use crate::error::{Error, Result};
use crate::geometry::TriMesh;
use crate::skeleton::{
    hand_effector_sites, EffectorSite, Skeleton, SkinWeights, NUM_JOINTS, PARENTS, SMPLX_INDEX,
};

const SMPLX_JOINTS: usize = 55;
const SMPLX_VERTICES: usize = 10475;
const SMPLX_HEAD: usize = 15;
/// SMPL-X fingertip vertex ids (`smplx.vertex_ids["smplx"]`), in `FINGERTIP_NAMES` order.
const SMPLX_FINGERTIP_VERTICES: [usize; 10] =
    [4933, 5058, 5286, 5169, 5361, 7669, 7794, 8022, 7905, 8079];

/// Vertices a body model may have: SMPL-X has 10,475; ten times that is still a body, while
/// a file claiming millions would make the loader inflate and regress gigabytes.
const MAX_SMPLX_VERTICES: usize = 100_000;
/// Room for an .npy header (version 1 headers are at most 65,535 bytes).
const NPY_HEADER_BYTES: usize = 65_536;

/// A loaded SMPL-X body and what of the file was not used.
pub struct SmplxLoad {
    pub body: Body,
    pub ignored: Vec<String>,
}

/// One array from an .npy member, as f64 with its shape.
struct NpyArray {
    shape: Vec<usize>,
    data: Vec<f64>,
}

fn parse_npy(bytes: &[u8], what: &str) -> Result<NpyArray> {
    let bad = |p: &str| Error::asset(what, p.to_string());
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err(bad("not an .npy array (bad magic)"));
    }
    let (header_len, start) = match bytes[6] {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 if bytes.len() >= 12 => {
            (u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize, 12)
        }
        v => return Err(bad(&format!("unsupported .npy version {v}"))),
    };
    let header = std::str::from_utf8(
        bytes.get(start..start + header_len).ok_or_else(|| bad("truncated header"))?,
    )
    .map_err(|_| bad("header is not text"))?;
    let field = |key: &str| -> Option<&str> {
        let i = header.find(&format!("'{key}'"))? + key.len() + 2;
        Some(header[i..].trim_start_matches([':', ' ']))
    };
    let descr = field("descr").and_then(|s| s.split('\'').nth(1)).ok_or_else(|| bad("no descr"))?;
    if field("fortran_order").is_some_and(|s| s.starts_with("True")) {
        return Err(bad("Fortran-ordered arrays are not supported"));
    }
    let shape_src = field("shape").ok_or_else(|| bad("no shape"))?;
    let shape_src = &shape_src[1..shape_src.find(')').ok_or_else(|| bad("bad shape"))?];
    let shape: Vec<usize> = shape_src
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.parse().map_err(|_| bad("bad shape")))
        .collect::<Result<_>>()?;
    let count = shape
        .iter()
        .try_fold(1usize, |n, &d| n.checked_mul(d))
        .ok_or_else(|| bad(&format!("shape {shape:?} has more elements than memory")))?;
    let body = &bytes[start + header_len..];
    let (size, conv): (usize, fn(&[u8]) -> f64) = match descr {
        "<f4" => (4, |b| f32::from_le_bytes(b.try_into().unwrap()) as f64),
        "<f8" => (8, |b| f64::from_le_bytes(b.try_into().unwrap())),
        "<i4" => (4, |b| i32::from_le_bytes(b.try_into().unwrap()) as f64),
        "<i8" => (8, |b| i64::from_le_bytes(b.try_into().unwrap()) as f64),
        "<u4" => (4, |b| u32::from_le_bytes(b.try_into().unwrap()) as f64),
        "<u8" => (8, |b| u64::from_le_bytes(b.try_into().unwrap()) as f64),
        "|u1" => (1, |b| b[0] as f64),
        d => return Err(bad(&format!("unsupported dtype {d}"))),
    };
    let need = count.saturating_mul(size);
    if body.len() < need {
        return Err(bad(&format!(
            "truncated: {count} elements need {need} bytes, have {}",
            body.len()
        )));
    }
    Ok(NpyArray { shape, data: body[..count * size].chunks_exact(size).map(conv).collect() })
}

/// Loads an SMPL-X .npz from its bytes; `path` names it in errors.
pub fn load_smplx_npz(bytes: &[u8], path: &str) -> Result<SmplxLoad> {
    let mut zip = zip::ZipArchive::new(std::io::Cursor::new(bytes))
        .map_err(|e| Error::asset(path, format!("not an .npz (zip) file: {e}")))?;
    // Each member is read up to the size its array can have in a model of at most
    // MAX_SMPLX_VERTICES vertices (f8 elements), so a small file that inflates to gigabytes is
    // refused after reading that much, not after exhausting memory.
    let mut get = |key: &str, max_elements: usize| -> Result<NpyArray> {
        let mut f = zip
            .by_name(&format!("{key}.npy"))
            .map_err(|_| Error::asset(path, format!("missing array `{key}`")))?;
        let limit = (max_elements * 8 + NPY_HEADER_BYTES) as u64;
        let mut buf = Vec::new();
        (&mut f)
            .take(limit + 1)
            .read_to_end(&mut buf)
            .map_err(|e| Error::asset(path, format!("{key}: {e}")))?;
        if buf.len() as u64 > limit {
            return Err(Error::asset(
                path,
                format!(
                    "{key} is larger than any body model's ({MAX_SMPLX_VERTICES} vertices at most)"
                ),
            ));
        }
        parse_npy(&buf, &format!("{path}:{key}"))
    };
    let v = get("v_template", MAX_SMPLX_VERTICES * 3)?;
    let n = v.shape.first().copied().unwrap_or(0);
    if n > MAX_SMPLX_VERTICES {
        return Err(Error::asset(
            path,
            format!("v_template has {n} vertices; at most {MAX_SMPLX_VERTICES} are read"),
        ));
    }
    let f = get("f", 4 * n * 3)?;
    let w = get("weights", n * SMPLX_JOINTS)?;
    let jr = get("J_regressor", SMPLX_JOINTS * n)?;
    let kt = get("kintree_table", 2 * SMPLX_JOINTS)?;
    let check =
        |ok: bool, what: &str| if ok { Ok(()) } else { Err(Error::asset(path, what.to_string())) };
    check(v.shape == [n, 3] && n > 0, "v_template must be (V, 3)")?;
    check(f.shape.len() == 2 && f.shape[1] == 3, "f must be (F, 3)")?;
    check(w.shape == [n, SMPLX_JOINTS], "weights must be (V, 55)")?;
    check(jr.shape == [SMPLX_JOINTS, n], "J_regressor must be (55, V)")?;
    check(kt.shape == [2, SMPLX_JOINTS], "kintree_table must be (2, 55)")?;
    for j in 0..NUM_JOINTS {
        let parent = kt.data[SMPLX_INDEX[j]];
        let expect =
            if PARENTS[j] < 0 { None } else { Some(SMPLX_INDEX[PARENTS[j] as usize] as f64) };
        if let Some(e) = expect {
            check(parent == e, "kintree_table is not SMPL-X's kinematic tree")?;
        }
    }

    let vert = |i: usize| {
        Vec3::new(v.data[i * 3] as f32, v.data[i * 3 + 1] as f32, v.data[i * 3 + 2] as f32)
    };
    let floor = (0..n).map(|i| vert(i).y).fold(f32::INFINITY, f32::min);
    let lift = Vec3::new(0.0, -floor, 0.0);
    let positions: Vec<Vec3> = (0..n).map(|i| vert(i) + lift).collect();
    let triangles: Vec<[u32; 3]> =
        f.data.chunks_exact(3).map(|t| [t[0] as u32, t[1] as u32, t[2] as u32]).collect();
    let joints55: Vec<Vec3> = (0..SMPLX_JOINTS)
        .map(|j| (0..n).map(|i| positions[i] * jr.data[j * n + i] as f32).sum())
        .collect();
    let rest: Vec<Vec3> = (0..NUM_JOINTS).map(|j| joints55[SMPLX_INDEX[j]]).collect();
    let tips: Vec<Vec3> = hand_effector_sites()
        .iter()
        .filter_map(|s| match *s {
            EffectorSite::Fingertip { tip, phalanx } => Some(if n == SMPLX_VERTICES {
                positions[SMPLX_FINGERTIP_VERTICES[tip]]
            } else {
                let p = PARENTS[phalanx] as usize;
                rest[phalanx] * 2.0 - rest[p]
            }),
            _ => None,
        })
        .collect();

    let giraf_of_smplx =
        |s: usize| -> usize { SMPLX_INDEX.iter().position(|&x| x == s).unwrap_or(SMPLX_HEAD) };
    let mut skin = SkinWeights { joints: Vec::with_capacity(n), weights: Vec::with_capacity(n) };
    for i in 0..n {
        let mut dense = [0f32; NUM_JOINTS];
        for s in 0..SMPLX_JOINTS {
            dense[giraf_of_smplx(s)] += w.data[i * SMPLX_JOINTS + s] as f32;
        }
        let mut order: Vec<usize> = (0..NUM_JOINTS).collect();
        order.sort_by(|&a, &b| dense[b].total_cmp(&dense[a]));
        let total: f32 = order[..4].iter().map(|&j| dense[j]).sum();
        if total <= 0.0 {
            return Err(Error::asset(path, format!("vertex {i} has no skin weight")));
        }
        skin.joints.push(std::array::from_fn(|k| order[k] as u16));
        skin.weights.push(std::array::from_fn(|k| dense[order[k]] / total));
    }
    let body = Body::new(Skeleton::new(rest, tips)?, TriMesh::new(positions, triangles), skin)
        .map_err(|e| Error::asset(path, e.to_string()))?;
    let ignored = ["shapedirs", "posedirs"]
        .iter()
        .filter(|k| zip.by_name(&format!("{k}.npy")).is_ok())
        .map(|k| format!("{k} (not applied: template shape, plain LBS)"))
        .collect();
    Ok(SmplxLoad { body, ignored })
}

/// One array as an `.npy` file (format 1.0, little-endian, C order): the header numpy writes
/// for `descr` (e.g. `<f8`) and `shape` (empty: a 0-d array), padded to 64 bytes, then `data`.
/// The writer beside [`parse_npy`], for the AMASS export and the tests' model files.
pub(crate) fn npy(descr: &str, shape: &[usize], data: &[u8]) -> Vec<u8> {
    let shape_s = match shape.len() {
        0 => "()".to_string(),
        1 => format!("({},)", shape[0]),
        _ => format!("({})", shape.iter().map(|s| s.to_string()).collect::<Vec<_>>().join(", ")),
    };
    let mut header =
        format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape_s}, }}");
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(data);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    fn f64s(v: &[f64]) -> Vec<u8> {
        v.iter().flat_map(|x| x.to_le_bytes()).collect()
    }

    /// A tiny SMPL-X-shaped model: one triangle per joint, each vertex bound to its joint.
    fn tiny_model() -> Vec<u8> {
        let parents55: [i64; 55] = [
            -1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 15, 15, 15,
            20, 25, 26, 20, 28, 29, 20, 31, 32, 20, 34, 35, 20, 37, 38, 21, 40, 41, 21, 43, 44, 21,
            46, 47, 21, 49, 50, 21, 52, 53,
        ];
        let n = 55 * 3;
        let mut v = vec![0f64; n * 3];
        let mut w = vec![0f64; n * 55];
        let mut jr = vec![0f64; 55 * n];
        for j in 0..55 {
            let c = [j as f64 * 0.01, 0.5 + j as f64 * 0.02, 0.0];
            for k in 0..3 {
                let i = j * 3 + k;
                v[i * 3] = c[0] + if k == 1 { 0.01 } else { 0.0 };
                v[i * 3 + 1] = c[1] + if k == 2 { 0.01 } else { 0.0 };
                v[i * 3 + 2] = c[2];
                w[i * 55 + j] = 1.0;
                jr[j * n + i] = 1.0 / 3.0;
            }
        }
        let f: Vec<u8> = (0..n as i32).flat_map(|x| x.to_le_bytes()).collect();
        let mut kt = vec![0i64; 110];
        for j in 0..55 {
            kt[j] = parents55[j];
            kt[55 + j] = j as i64;
        }
        let kt: Vec<u8> = kt.iter().flat_map(|x| x.to_le_bytes()).collect();
        let mut buf = Vec::new();
        {
            let mut z = zip::ZipWriter::new(std::io::Cursor::new(&mut buf));
            let opts = zip::write::SimpleFileOptions::default()
                .compression_method(zip::CompressionMethod::Stored);
            for (name, bytes) in [
                ("v_template.npy", npy("<f8", &[n, 3], &f64s(&v))),
                ("f.npy", npy("<i4", &[n / 3, 3], &f)),
                ("weights.npy", npy("<f8", &[n, 55], &f64s(&w))),
                ("J_regressor.npy", npy("<f8", &[55, n], &f64s(&jr))),
                ("kintree_table.npy", npy("<i8", &[2, 55], &kt)),
                ("shapedirs.npy", npy("<f8", &[1], &f64s(&[0.0]))),
            ] {
                z.start_file(name, opts).unwrap();
                z.write_all(&bytes).unwrap();
            }
            z.finish().unwrap();
        }
        buf
    }

    #[test]
    fn loads_tiny_smplx_model() {
        let load = load_smplx_npz(&tiny_model(), "tiny.npz").unwrap();
        let body = load.body;
        assert_eq!(body.mesh.positions.len(), 165);
        assert_eq!(load.ignored.len(), 1, "shapedirs is reported as ignored");
        // Joint j regresses to the mean of its triangle; soles lifted to y = 0.
        let j = crate::skeleton::joint_index("left_wrist").unwrap();
        let expect = Vec3::new(0.2 + 0.01 / 3.0, 0.5 + 0.4 + 0.01 / 3.0 - 0.5, 0.0);
        assert!(
            body.skeleton.rest_positions[j].abs_diff_eq(expect, 1e-5),
            "{}",
            body.skeleton.rest_positions[j]
        );
        // Jaw (SMPL-X 22) weights fold into the head.
        let head = crate::skeleton::joint_index("head").unwrap() as u16;
        assert_eq!(body.skin.joints[22 * 3][0], head);
    }

    /// Seeds of the SMPL-X and body fuzz targets (`giraf::fuzz`): the tiny model stored and
    /// deflated, and the body it makes as a small body GLB.
    #[test]
    fn seed_fuzz_smplx_and_body() {
        let stored = tiny_model();
        crate::fuzz_inputs::seed("smplx_npz", "tiny-stored.npz", &stored);
        let mut zip = zip::ZipArchive::new(std::io::Cursor::new(&stored)).unwrap();
        let mut deflated = Vec::new();
        {
            let mut z = zip::ZipWriter::new(std::io::Cursor::new(&mut deflated));
            let opts = zip::write::SimpleFileOptions::default()
                .compression_method(zip::CompressionMethod::Deflated);
            for i in 0..zip.len() {
                let mut f = zip.by_index(i).unwrap();
                let mut bytes = Vec::new();
                f.read_to_end(&mut bytes).unwrap();
                z.start_file(f.name().to_string(), opts).unwrap();
                z.write_all(&bytes).unwrap();
            }
            z.finish().unwrap();
        }
        crate::fuzz_inputs::seed("smplx_npz", "tiny-deflated.npz", &deflated);
        let body = load_smplx_npz(&stored, "tiny.npz").unwrap().body;
        crate::fuzz_inputs::seed("body_glb", "tiny-body.glb", &body.to_glb("tiny").unwrap());
    }

    #[test]
    fn rejects_bad_npz() {
        let err = load_smplx_npz(b"not a zip", "x.npz").err().unwrap().to_string();
        assert!(err.contains("x.npz") && err.contains("npz"), "{err}");
        assert!(parse_npy(b"\x93NUMPY\x01\x00\x10\x00{'descr': '<f8'", "t").is_err());
        // A shape whose element count overflows is refused, not multiplied (a debug-build panic).
        let huge = npy("<f8", &[1 << 40, 1 << 40], &[]);
        let e = parse_npy(&huge, "t").err().unwrap().to_string();
        assert!(e.contains("more elements"), "{e}");
        let big = npy("<f8", &[1 << 61], &[]);
        assert!(parse_npy(&big, "t").err().unwrap().to_string().contains("truncated"));
    }
}
