//! Reading GLB bytes without trusting them: every failure becomes
//! [`Error::Gltf`](crate::Error::Gltf) naming the source, never a panic.
//!
//! [`GlbDocument::from_slice`] checks the GLB container, parses and validates the JSON with the
//! `gltf` crate, and keeps the BIN chunk. Accessors are decoded here (not by `gltf`'s reader) with
//! explicit bounds checks: float, normalised or plain u8/u16/u32 components, any stride; sparse
//! accessors and external/data-URI buffers are refused with a clear message.
use glam::{Mat4, Quat, Vec3};
use serde_json::Value;

use crate::error::{Error, Result};
use crate::geometry::TriMesh;

/// A parsed GLB: the validated document plus its binary chunk.
pub struct GlbDocument {
    pub gltf: ::gltf::Gltf,
    /// Names the file or buffer in every error.
    pub source_name: String,
}

impl std::fmt::Debug for GlbDocument {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GlbDocument")
            .field("source_name", &self.source_name)
            .finish_non_exhaustive()
    }
}

impl GlbDocument {
    /// Parses GLB bytes (binary glTF 2.0 with at most one BIN chunk).
    pub fn from_slice(bytes: &[u8], source_name: &str) -> Result<Self> {
        let err = |p: String| Error::gltf(source_name, p);
        if bytes.len() < 20 {
            return Err(err(format!("only {} bytes, too short for a GLB header", bytes.len())));
        }
        if &bytes[0..4] != b"glTF" {
            return Err(err("not a GLB file (magic bytes are not \"glTF\")".into()));
        }
        let word =
            |i: usize| u32::from_le_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
        let version = word(4);
        if version != 2 {
            return Err(err(format!("GLB version {version}, only 2 is supported")));
        }
        let length = word(8) as usize;
        if length < 20 || length > bytes.len() {
            return Err(err(format!(
                "header says {length} bytes but {} are present (truncated file?)",
                bytes.len()
            )));
        }
        let unchecked = ::gltf::Gltf::from_slice_without_validation(&bytes[..length])
            .map_err(|e| err(format!("{e}")))?;
        let json = unchecked.document.into_json();
        // gltf-json 1.4's validation indexes `accessors` with a primitive's POSITION index
        // before checking it, and panics on one out of range (found by the fuzzer; a panic
        // aborts the page). Check those indices first, then run the full validation.
        for (m, mesh) in json.meshes.iter().enumerate() {
            for (p, prim) in mesh.primitives.iter().enumerate() {
                for (semantic, index) in &prim.attributes {
                    if index.value() >= json.accessors.len() {
                        return Err(err(format!(
                            "mesh {m} primitive {p}: attribute {semantic:?} names accessor {} but the file has {}",
                            index.value(),
                            json.accessors.len()
                        )));
                    }
                }
            }
        }
        let document = ::gltf::Document::from_json(json).map_err(|e| err(format!("{e}")))?;
        let gltf = ::gltf::Gltf { document, blob: unchecked.blob };
        Ok(Self { gltf, source_name: source_name.to_string() })
    }

    /// An [`Error::Gltf`] naming this document's source.
    pub fn error(&self, problem: impl Into<String>) -> Error {
        Error::gltf(&self.source_name, problem)
    }

    pub fn document(&self) -> &::gltf::Document {
        &self.gltf.document
    }

    fn buffer_data(&self, buffer: &::gltf::Buffer) -> Result<&[u8]> {
        match buffer.source() {
            ::gltf::buffer::Source::Bin => {
                let blob = self.gltf.blob.as_deref().ok_or_else(|| self.error("buffer refers to a missing BIN chunk"))?;
                if blob.len() < buffer.length() {
                    return Err(self.error(format!(
                        "buffer {} declares {} bytes but the BIN chunk has {}",
                        buffer.index(),
                        buffer.length(),
                        blob.len()
                    )));
                }
                Ok(&blob[..buffer.length()])
            }
            ::gltf::buffer::Source::Uri(uri) => Err(self.error(format!(
                "buffer {} uses URI {uri:?}; only self-contained GLB (BIN chunk) buffers are supported",
                buffer.index()
            ))),
        }
    }

    /// Decodes an accessor into `count` rows of `n` components as f32 (normalised integers are
    /// mapped to [0, 1]).
    pub fn read_f32_rows(&self, accessor: &::gltf::Accessor, n: usize) -> Result<Vec<f32>> {
        use ::gltf::accessor::DataType;
        let what = format!("accessor {}", accessor.index());
        if accessor.dimensions().multiplicity() != n {
            return Err(self.error(format!(
                "{what}: expected {n} components per element, found {:?}",
                accessor.dimensions()
            )));
        }
        let (elem_size, normalized) = (accessor.data_type().size(), accessor.normalized());
        let raw = self.accessor_bytes(accessor, n * elem_size)?;
        let mut out = Vec::with_capacity(accessor.count() * n);
        for row in raw {
            for c in 0..n {
                let b = &row[c * elem_size..(c + 1) * elem_size];
                let v = match accessor.data_type() {
                    DataType::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]),
                    DataType::U8 if normalized => f32::from(b[0]) / 255.0,
                    DataType::U8 => f32::from(b[0]),
                    DataType::I8 if normalized => (f32::from(b[0] as i8) / 127.0).max(-1.0),
                    DataType::I8 => f32::from(b[0] as i8),
                    DataType::U16 if normalized => {
                        f32::from(u16::from_le_bytes([b[0], b[1]])) / 65535.0
                    }
                    DataType::U16 => f32::from(u16::from_le_bytes([b[0], b[1]])),
                    DataType::I16 if normalized => {
                        (f32::from(i16::from_le_bytes([b[0], b[1]])) / 32767.0).max(-1.0)
                    }
                    DataType::I16 => f32::from(i16::from_le_bytes([b[0], b[1]])),
                    DataType::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f32,
                };
                out.push(v);
            }
        }
        Ok(out)
    }

    /// Decodes an unsigned-integer SCALAR/VECn accessor into u32 values.
    pub fn read_u32_rows(&self, accessor: &::gltf::Accessor, n: usize) -> Result<Vec<u32>> {
        use ::gltf::accessor::DataType;
        let what = format!("accessor {}", accessor.index());
        if accessor.dimensions().multiplicity() != n {
            return Err(self.error(format!(
                "{what}: expected {n} components, found {:?}",
                accessor.dimensions()
            )));
        }
        let elem_size = accessor.data_type().size();
        if !matches!(accessor.data_type(), DataType::U8 | DataType::U16 | DataType::U32)
            || accessor.normalized()
        {
            return Err(self.error(format!(
                "{what}: expected unsigned integers, found {:?}{}",
                accessor.data_type(),
                if accessor.normalized() { " (normalized)" } else { "" }
            )));
        }
        let raw = self.accessor_bytes(accessor, n * elem_size)?;
        let mut out = Vec::with_capacity(accessor.count() * n);
        for row in raw {
            for c in 0..n {
                let b = &row[c * elem_size..(c + 1) * elem_size];
                out.push(match elem_size {
                    1 => u32::from(b[0]),
                    2 => u32::from(u16::from_le_bytes([b[0], b[1]])),
                    _ => u32::from_le_bytes([b[0], b[1], b[2], b[3]]),
                });
            }
        }
        Ok(out)
    }

    /// The byte rows of an accessor, bounds-checked against its view and buffer.
    fn accessor_bytes<'s>(
        &'s self,
        accessor: &::gltf::Accessor,
        elem_bytes: usize,
    ) -> Result<Vec<&'s [u8]>> {
        let what = format!("accessor {}", accessor.index());
        if accessor.sparse().is_some() {
            return Err(self.error(format!("{what}: sparse accessors are not supported")));
        }
        let view = accessor.view().ok_or_else(|| {
            self.error(format!("{what}: has no bufferView (all-zero accessors are not supported)"))
        })?;
        let data = self.buffer_data(&view.buffer())?;
        let (v_off, v_len) = (view.offset(), view.length());
        let view_bytes = v_off
            .checked_add(v_len)
            .and_then(|end| data.get(v_off..end))
            .ok_or_else(|| {
                self.error(format!(
                    "bufferView {} (offset {v_off}, length {v_len}) runs past its buffer of {} bytes",
                    view.index(),
                    data.len()
                ))
            })?;
        let stride = view.stride().unwrap_or(elem_bytes);
        if stride < elem_bytes {
            return Err(self.error(format!(
                "{what}: byteStride {stride} is smaller than an element ({elem_bytes})"
            )));
        }
        let count = accessor.count();
        let start = accessor.offset();
        let needed = if count == 0 {
            Some(start)
        } else {
            (count - 1)
                .checked_mul(stride)
                .and_then(|x| x.checked_add(start))
                .and_then(|x| x.checked_add(elem_bytes))
        };
        match needed {
            Some(end) if end <= view_bytes.len() => {}
            _ => {
                return Err(self.error(format!(
                    "{what}: {count} elements at offset {start} (stride {stride}) run past bufferView {} of {} bytes",
                    view.index(),
                    view_bytes.len()
                )))
            }
        }
        Ok((0..count)
            .map(|i| &view_bytes[start + i * stride..start + i * stride + elem_bytes])
            .collect())
    }

    /// A VEC3 accessor as points; rejects non-finite values.
    pub fn read_vec3(&self, accessor: &::gltf::Accessor) -> Result<Vec<Vec3>> {
        let flat = self.read_f32_rows(accessor, 3)?;
        if flat.iter().any(|x| !x.is_finite()) {
            return Err(self.error(format!("accessor {}: non-finite value", accessor.index())));
        }
        Ok(flat.chunks_exact(3).map(Vec3::from_slice).collect())
    }

    /// A SCALAR float accessor (e.g. animation times).
    pub fn read_scalars(&self, accessor: &::gltf::Accessor) -> Result<Vec<f32>> {
        self.read_f32_rows(accessor, 1)
    }

    /// A VEC4 accessor as quaternions (x, y, z, w).
    pub fn read_quats(&self, accessor: &::gltf::Accessor) -> Result<Vec<Quat>> {
        let flat = self.read_f32_rows(accessor, 4)?;
        Ok(flat.chunks_exact(4).map(Quat::from_slice).collect())
    }

    /// A MAT4 accessor (column-major).
    pub fn read_mat4(&self, accessor: &::gltf::Accessor) -> Result<Vec<Mat4>> {
        let flat = self.read_f32_rows(accessor, 16)?;
        Ok(flat.chunks_exact(16).map(Mat4::from_cols_slice).collect())
    }

    /// The triangles of one primitive, in the mesh's own frame. Requires mode TRIANGLES and
    /// POSITION; a non-indexed primitive uses consecutive vertex triples.
    pub fn primitive_mesh(&self, prim: &::gltf::Primitive, what: &str) -> Result<TriMesh> {
        if prim.mode() != ::gltf::mesh::Mode::Triangles {
            return Err(self.error(format!(
                "{what}: primitive mode {:?}, only TRIANGLES is supported",
                prim.mode()
            )));
        }
        let pos = prim
            .get(&::gltf::Semantic::Positions)
            .ok_or_else(|| self.error(format!("{what}: primitive has no POSITION attribute")))?;
        let positions = self.read_vec3(&pos)?;
        let indices = match prim.indices() {
            Some(acc) => self.read_u32_rows(&acc, 1)?,
            None => (0..positions.len() as u32).collect(),
        };
        if !indices.len().is_multiple_of(3) {
            return Err(
                self.error(format!("{what}: {} indices is not a multiple of 3", indices.len()))
            );
        }
        let n = positions.len();
        if let Some(i) = indices.iter().find(|&&i| i as usize >= n) {
            return Err(self.error(format!("{what}: index {i} is past the {n} vertices")));
        }
        let triangles = indices.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect();
        Ok(TriMesh::new(positions, triangles))
    }

    /// All primitives of a mesh concatenated, plus how many triangles each contributed.
    pub fn mesh_trimesh(&self, mesh: &::gltf::Mesh, what: &str) -> Result<(TriMesh, Vec<usize>)> {
        let mut out = TriMesh::default();
        let mut counts = Vec::new();
        for prim in mesh.primitives() {
            let m = self.primitive_mesh(&prim, what)?;
            counts.push(m.triangles.len());
            out.append(&m);
        }
        if out.triangles.is_empty() {
            return Err(self.error(format!("{what}: mesh has no triangles")));
        }
        Ok((out, counts))
    }

    /// The first node with this exact name.
    pub fn node_by_name(&self, name: &str) -> Option<::gltf::Node<'_>> {
        self.document().nodes().find(|n| n.name() == Some(name))
    }

    /// Parent index of every node (`None` for roots); errors if a node has two parents.
    pub fn parents(&self) -> Result<Vec<Option<usize>>> {
        let mut parents = vec![None; self.document().nodes().len()];
        for node in self.document().nodes() {
            for child in node.children() {
                if parents[child.index()].replace(node.index()).is_some() {
                    return Err(
                        self.error(format!("node {} has more than one parent", child.index()))
                    );
                }
            }
        }
        Ok(parents)
    }

    /// World (scene-root) transform of every node, composing parent transforms. Errors on cycles.
    pub fn world_transforms(&self) -> Result<Vec<Mat4>> {
        let parents = self.parents()?;
        let locals: Vec<Mat4> = self
            .document()
            .nodes()
            .map(|n| Mat4::from_cols_array_2d(&n.transform().matrix()))
            .collect();
        let mut world: Vec<Option<Mat4>> = vec![None; locals.len()];
        for start in 0..locals.len() {
            // Walk up to a resolved ancestor, then resolve back down.
            let mut chain = vec![start];
            let mut cur = start;
            while world[cur].is_none() {
                match parents[cur] {
                    Some(p) => {
                        if chain.len() > locals.len() {
                            return Err(self.error(format!(
                                "node hierarchy has a cycle through node {start}"
                            )));
                        }
                        chain.push(p);
                        cur = p;
                    }
                    None => break,
                }
            }
            for &i in chain.iter().rev() {
                if world[i].is_none() {
                    let parent = parents[i].and_then(|p| world[p]).unwrap_or(Mat4::IDENTITY);
                    world[i] = Some(parent * locals[i]);
                }
            }
        }
        let world: Vec<Mat4> = world.into_iter().map(|m| m.unwrap_or(Mat4::IDENTITY)).collect();
        if let Some(i) = world.iter().position(|m| !m.is_finite()) {
            return Err(self.error(format!("node {i} has a non-finite transform")));
        }
        Ok(world)
    }

    /// A node's `extras` parsed as JSON (`None` when absent).
    pub fn node_extras(&self, node: &::gltf::Node) -> Result<Option<Value>> {
        match node.extras() {
            Some(raw) => serde_json::from_str(raw.get()).map(Some).map_err(|e| {
                self.error(format!("node {:?}: extras are not valid JSON: {e}", node.name()))
            }),
            None => Ok(None),
        }
    }
}

/// Parses GLB bytes; shorthand for [`GlbDocument::from_slice`].
pub fn read_glb(bytes: &[u8], source_name: &str) -> Result<GlbDocument> {
    GlbDocument::from_slice(bytes, source_name)
}
