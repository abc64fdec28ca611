//! [`GlbBuilder`]: writes one self-contained GLB 2.0 file (JSON chunk + one BIN buffer).
//!
//! Every accessor gets its own 4-byte-aligned buffer view, so no `byteStride` is ever needed.
//! Vertex attributes use target `ARRAY_BUFFER`, indices `ELEMENT_ARRAY_BUFFER`; inverse bind
//! matrices and animation data get no target (as the spec requires). POSITION accessors and
//! animation input (time) accessors carry exact `min`/`max`.
//!
//! The builder never panics on bad data: the first problem (non-finite numbers, an index past the
//! vertex count, mismatched attribute lengths, a node index that does not exist) is remembered and
//! returned by [`GlbBuilder::finish`], so a caller can never write an invalid file by accident.
//!
//! ```
//! use giraf_core::gltf::writer::{GlbBuilder, Material, Node, Primitive};
//! use glam::Vec3;
//! let mut b = GlbBuilder::new();
//! let red = b.add_material(&Material::new("red", [0.8, 0.1, 0.1, 1.0]));
//! let positions = [Vec3::ZERO, Vec3::X, Vec3::Y];
//! let mesh = b.add_mesh("tri", &[Primitive::new(&positions, &[0, 1, 2]).material(red)]);
//! let node = b.add_node(Node::named("tri").mesh(mesh));
//! b.add_scene("scene", &[node]);
//! let glb: Vec<u8> = b.finish().unwrap();
//! assert_eq!(&glb[0..4], b"glTF");
//! ```
use glam::{Mat4, Quat, Vec3};
use serde_json::{json, Map, Value};

use crate::error::{Error, Result};

/// `bufferView.target` for vertex attributes.
pub const ARRAY_BUFFER: u32 = 34962;
/// `bufferView.target` for vertex indices.
pub const ELEMENT_ARRAY_BUFFER: u32 = 34963;

const UNSIGNED_SHORT: u32 = 5123;
const UNSIGNED_INT: u32 = 5125;
const FLOAT: u32 = 5126;

/// A `pbrMetallicRoughness` material.
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    pub name: String,
    /// Linear RGBA base colour factor, each in [0, 1].
    pub base_color: [f32; 4],
    pub metallic: f32,
    pub roughness: f32,
    pub double_sided: bool,
}

impl Material {
    /// A dielectric (metallic 0, roughness 0.6), single-sided material.
    pub fn new(name: impl Into<String>, base_color: [f32; 4]) -> Self {
        Self { name: name.into(), base_color, metallic: 0.0, roughness: 0.6, double_sided: false }
    }
}

/// One mesh primitive (triangles). All attribute slices must have `positions.len()` entries.
#[derive(Clone, Copy, Debug)]
pub struct Primitive<'a> {
    pub positions: &'a [Vec3],
    /// Unit vertex normals. When absent, viewers must compute flat normals (glTF 2.0 §3.7.2.1).
    pub normals: Option<&'a [Vec3]>,
    /// JOINTS_0: four skin joint indices per vertex (indices into the skin's `joints`).
    pub joints: Option<&'a [[u16; 4]]>,
    /// WEIGHTS_0: four weights per vertex summing to 1.
    pub weights: Option<&'a [[f32; 4]]>,
    /// Triangle list, three indices per triangle.
    pub indices: &'a [u32],
    pub material: Option<usize>,
}

impl<'a> Primitive<'a> {
    pub fn new(positions: &'a [Vec3], indices: &'a [u32]) -> Self {
        Self { positions, normals: None, joints: None, weights: None, indices, material: None }
    }
    pub fn normals(mut self, normals: &'a [Vec3]) -> Self {
        self.normals = Some(normals);
        self
    }
    pub fn skinning(mut self, joints: &'a [[u16; 4]], weights: &'a [[f32; 4]]) -> Self {
        self.joints = Some(joints);
        self.weights = Some(weights);
        self
    }
    pub fn material(mut self, material: usize) -> Self {
        self.material = Some(material);
        self
    }
}

/// A scene node. Transform fields left `None` are omitted (identity).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Node {
    pub name: Option<String>,
    pub translation: Option<Vec3>,
    pub rotation: Option<Quat>,
    pub scale: Option<Vec3>,
    pub children: Vec<usize>,
    pub mesh: Option<usize>,
    pub skin: Option<usize>,
    /// Free-form application data, written as the node's `extras`.
    pub extras: Option<Value>,
}

impl Node {
    pub fn named(name: impl Into<String>) -> Self {
        Self { name: Some(name.into()), ..Default::default() }
    }
    pub fn translation(mut self, t: Vec3) -> Self {
        self.translation = Some(t);
        self
    }
    pub fn rotation(mut self, r: Quat) -> Self {
        self.rotation = Some(r);
        self
    }
    pub fn scale(mut self, s: Vec3) -> Self {
        self.scale = Some(s);
        self
    }
    pub fn children(mut self, children: Vec<usize>) -> Self {
        self.children = children;
        self
    }
    pub fn mesh(mut self, mesh: usize) -> Self {
        self.mesh = Some(mesh);
        self
    }
    pub fn skin(mut self, skin: usize) -> Self {
        self.skin = Some(skin);
        self
    }
    pub fn extras(mut self, extras: Value) -> Self {
        self.extras = Some(extras);
        self
    }
}

/// Keyframe values of one animation channel; the variant picks the target path.
#[derive(Clone, Copy, Debug)]
pub enum ChannelValues<'a> {
    Translation(&'a [Vec3]),
    /// Unit quaternions (normalised on write).
    Rotation(&'a [Quat]),
    Scale(&'a [Vec3]),
}

impl ChannelValues<'_> {
    fn len(&self) -> usize {
        match self {
            ChannelValues::Translation(v) | ChannelValues::Scale(v) => v.len(),
            ChannelValues::Rotation(v) => v.len(),
        }
    }
    fn path(&self) -> &'static str {
        match self {
            ChannelValues::Translation(_) => "translation",
            ChannelValues::Rotation(_) => "rotation",
            ChannelValues::Scale(_) => "scale",
        }
    }
}

/// One LINEAR-interpolated animation channel: `values[i]` holds at `times_secs[i]`.
#[derive(Clone, Copy, Debug)]
pub struct Channel<'a> {
    pub node: usize,
    /// Strictly increasing key times in seconds, starting at or after 0.
    pub times_secs: &'a [f32],
    pub values: ChannelValues<'a>,
}

/// Accumulates a glTF document and its binary buffer; see the module docs.
#[derive(Debug, Default)]
pub struct GlbBuilder {
    bin: Vec<u8>,
    buffer_views: Vec<Value>,
    accessors: Vec<Value>,
    materials: Vec<Value>,
    meshes: Vec<Value>,
    nodes: Vec<Value>,
    skins: Vec<Value>,
    animations: Vec<Value>,
    scenes: Vec<Value>,
    asset_extras: Option<Value>,
    error: Option<String>,
}

fn finite3(v: &[Vec3]) -> bool {
    v.iter().all(|p| p.is_finite())
}

impl GlbBuilder {
    pub fn new() -> Self {
        Self::default()
    }

    fn fail(&mut self, problem: impl Into<String>) {
        if self.error.is_none() {
            self.error = Some(problem.into());
        }
    }

    /// Extras on the `asset` object (e.g. provenance of a converted asset).
    pub fn set_asset_extras(&mut self, extras: Value) {
        self.asset_extras = Some(extras);
    }

    fn push_view(&mut self, bytes: &[u8], target: Option<u32>) -> usize {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let mut view =
            json!({ "buffer": 0, "byteOffset": self.bin.len(), "byteLength": bytes.len() });
        if let Some(t) = target {
            view["target"] = json!(t);
        }
        self.bin.extend_from_slice(bytes);
        self.buffer_views.push(view);
        self.buffer_views.len() - 1
    }

    fn push_accessor(
        &mut self,
        bytes: &[u8],
        target: Option<u32>,
        component_type: u32,
        ty: &str,
        count: usize,
        bounds: Option<(Vec<f64>, Vec<f64>)>,
    ) -> usize {
        if count == 0 {
            self.fail(format!("accessor of type {ty} would be empty (glTF needs count >= 1)"));
        }
        let view = self.push_view(bytes, target);
        let mut acc = json!({
            "bufferView": view,
            "componentType": component_type,
            "count": count,
            "type": ty,
        });
        if let Some((min, max)) = bounds {
            acc["min"] = json!(min);
            acc["max"] = json!(max);
        }
        self.accessors.push(acc);
        self.accessors.len() - 1
    }

    /// A VEC3 float vertex attribute with `min`/`max` (for POSITION).
    pub fn positions_accessor(&mut self, positions: &[Vec3]) -> usize {
        if !finite3(positions) {
            self.fail("POSITION has a non-finite coordinate");
        }
        let (lo, hi) = positions
            .iter()
            .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), &p| (lo.min(p), hi.max(p)));
        let bounds = if positions.is_empty() || !lo.is_finite() || !hi.is_finite() {
            None
        } else {
            Some((lo.to_array().map(f64::from).to_vec(), hi.to_array().map(f64::from).to_vec()))
        };
        self.push_accessor(
            bytemuck::cast_slice(positions),
            Some(ARRAY_BUFFER),
            FLOAT,
            "VEC3",
            positions.len(),
            bounds,
        )
    }

    /// A VEC3 float vertex attribute without bounds (NORMAL).
    pub fn vec3_attribute_accessor(&mut self, values: &[Vec3]) -> usize {
        if !finite3(values) {
            self.fail("a VEC3 vertex attribute has a non-finite value");
        }
        self.push_accessor(
            bytemuck::cast_slice(values),
            Some(ARRAY_BUFFER),
            FLOAT,
            "VEC3",
            values.len(),
            None,
        )
    }

    /// JOINTS_0 as unsigned-short VEC4.
    pub fn joints_accessor(&mut self, joints: &[[u16; 4]]) -> usize {
        self.push_accessor(
            bytemuck::cast_slice(joints),
            Some(ARRAY_BUFFER),
            UNSIGNED_SHORT,
            "VEC4",
            joints.len(),
            None,
        )
    }

    /// WEIGHTS_0 as float VEC4.
    pub fn weights_accessor(&mut self, weights: &[[f32; 4]]) -> usize {
        if weights.iter().flatten().any(|w| !w.is_finite()) {
            self.fail("WEIGHTS_0 has a non-finite value");
        }
        self.push_accessor(
            bytemuck::cast_slice(weights),
            Some(ARRAY_BUFFER),
            FLOAT,
            "VEC4",
            weights.len(),
            None,
        )
    }

    /// Unsigned-int SCALAR indices.
    pub fn indices_accessor(&mut self, indices: &[u32]) -> usize {
        self.push_accessor(
            bytemuck::cast_slice(indices),
            Some(ELEMENT_ARRAY_BUFFER),
            UNSIGNED_INT,
            "SCALAR",
            indices.len(),
            None,
        )
    }

    /// MAT4 float accessor (column-major), no target: for `skin.inverseBindMatrices`.
    pub fn mat4_accessor(&mut self, matrices: &[Mat4]) -> usize {
        if matrices.iter().any(|m| !m.is_finite()) {
            self.fail("a MAT4 (inverse bind matrix) has a non-finite value");
        }
        let flat: Vec<f32> = matrices.iter().flat_map(|m| m.to_cols_array()).collect();
        self.push_accessor(bytemuck::cast_slice(&flat), None, FLOAT, "MAT4", matrices.len(), None)
    }

    /// SCALAR float times in seconds with `min`/`max`, no target: animation sampler input.
    pub fn times_accessor(&mut self, times_secs: &[f32]) -> usize {
        if times_secs.iter().any(|t| !t.is_finite() || *t < 0.0) {
            self.fail("animation times must be finite and >= 0");
        } else if times_secs.windows(2).any(|w| w[1] <= w[0]) {
            self.fail("animation times must be strictly increasing");
        }
        let bounds = match (times_secs.first(), times_secs.last()) {
            (Some(&a), Some(&b)) => Some((vec![f64::from(a)], vec![f64::from(b)])),
            _ => None,
        };
        self.push_accessor(
            bytemuck::cast_slice(times_secs),
            None,
            FLOAT,
            "SCALAR",
            times_secs.len(),
            bounds,
        )
    }

    fn anim_output_accessor(&mut self, values: &ChannelValues) -> usize {
        match values {
            ChannelValues::Translation(v) | ChannelValues::Scale(v) => {
                if !finite3(v) {
                    self.fail("animation output has a non-finite value");
                }
                self.push_accessor(bytemuck::cast_slice(v), None, FLOAT, "VEC3", v.len(), None)
            }
            ChannelValues::Rotation(q) => {
                if q.iter().any(|q| !q.is_finite() || q.length_squared() < 1e-12) {
                    self.fail("animation rotation is non-finite or zero");
                }
                let unit: Vec<Quat> = q.iter().map(|q| q.normalize()).collect();
                self.push_accessor(
                    bytemuck::cast_slice(&unit),
                    None,
                    FLOAT,
                    "VEC4",
                    unit.len(),
                    None,
                )
            }
        }
    }

    pub fn add_material(&mut self, m: &Material) -> usize {
        if m.base_color.iter().chain([&m.metallic, &m.roughness]).any(|c| !(0.0..=1.0).contains(c))
        {
            self.fail(format!(
                "material {:?}: colour/metallic/roughness must lie in [0, 1]",
                m.name
            ));
        }
        let mut v = json!({
            "name": m.name,
            "pbrMetallicRoughness": {
                "baseColorFactor": m.base_color,
                "metallicFactor": m.metallic,
                "roughnessFactor": m.roughness,
            },
        });
        if m.double_sided {
            v["doubleSided"] = json!(true);
        }
        self.materials.push(v);
        self.materials.len() - 1
    }

    /// Adds a mesh of triangle primitives; returns its index.
    pub fn add_mesh(&mut self, name: &str, primitives: &[Primitive]) -> usize {
        if primitives.is_empty() {
            self.fail(format!("mesh {name:?} has no primitives"));
        }
        let mut prims = Vec::with_capacity(primitives.len());
        for p in primitives {
            let n = p.positions.len();
            if p.indices.is_empty() || !p.indices.len().is_multiple_of(3) {
                self.fail(format!(
                    "mesh {name:?}: index count {} is not a positive multiple of 3",
                    p.indices.len()
                ));
            }
            if let Some(&i) = p.indices.iter().find(|&&i| i as usize >= n) {
                self.fail(format!("mesh {name:?}: index {i} past the {n} vertices"));
            }
            let lens =
                [p.normals.map(|v| v.len()), p.joints.map(|v| v.len()), p.weights.map(|v| v.len())];
            if lens.iter().flatten().any(|&l| l != n) {
                self.fail(format!(
                    "mesh {name:?}: attribute lengths {lens:?} differ from {n} positions"
                ));
            }
            if p.joints.is_some() != p.weights.is_some() {
                self.fail(format!("mesh {name:?}: JOINTS_0 and WEIGHTS_0 must come together"));
            }
            if let Some(m) = p.material {
                if m >= self.materials.len() {
                    self.fail(format!("mesh {name:?}: material {m} does not exist"));
                }
            }
            let mut attributes = Map::new();
            attributes.insert("POSITION".into(), json!(self.positions_accessor(p.positions)));
            if let Some(normals) = p.normals {
                attributes.insert("NORMAL".into(), json!(self.vec3_attribute_accessor(normals)));
            }
            if let (Some(j), Some(w)) = (p.joints, p.weights) {
                attributes.insert("JOINTS_0".into(), json!(self.joints_accessor(j)));
                attributes.insert("WEIGHTS_0".into(), json!(self.weights_accessor(w)));
            }
            let mut prim = json!({
                "attributes": attributes,
                "indices": self.indices_accessor(p.indices),
                "mode": 4,
            });
            if let Some(m) = p.material {
                prim["material"] = json!(m);
            }
            prims.push(prim);
        }
        self.meshes.push(json!({ "name": name, "primitives": prims }));
        self.meshes.len() - 1
    }

    /// Adds a node; children may be added later with [`GlbBuilder::add_child`].
    pub fn add_node(&mut self, node: Node) -> usize {
        let mut v = Map::new();
        if let Some(name) = &node.name {
            v.insert("name".into(), json!(name));
        }
        if let Some(t) = node.translation {
            if !t.is_finite() {
                self.fail(format!("node {:?}: translation is not finite", node.name));
            }
            v.insert("translation".into(), json!(t.to_array()));
        }
        if let Some(r) = node.rotation {
            if !r.is_finite() || r.length_squared() < 1e-12 {
                self.fail(format!("node {:?}: rotation is not finite or zero", node.name));
            }
            v.insert("rotation".into(), json!(r.normalize().to_array()));
        }
        if let Some(s) = node.scale {
            if !s.is_finite() {
                self.fail(format!("node {:?}: scale is not finite", node.name));
            }
            v.insert("scale".into(), json!(s.to_array()));
        }
        if !node.children.is_empty() {
            v.insert("children".into(), json!(node.children));
        }
        if let Some(m) = node.mesh {
            if m >= self.meshes.len() {
                self.fail(format!("node {:?}: mesh {m} does not exist", node.name));
            }
            v.insert("mesh".into(), json!(m));
        }
        if let Some(s) = node.skin {
            v.insert("skin".into(), json!(s));
        }
        if let Some(e) = node.extras {
            v.insert("extras".into(), e);
        }
        self.nodes.push(Value::Object(v));
        self.nodes.len() - 1
    }

    /// Appends `child` to `parent`'s children.
    pub fn add_child(&mut self, parent: usize, child: usize) {
        match self.nodes.get_mut(parent) {
            Some(Value::Object(p)) => match p.entry("children").or_insert_with(|| json!([])) {
                Value::Array(c) => c.push(json!(child)),
                _ => unreachable!("children is always an array"),
            },
            _ => self.fail(format!("add_child: parent node {parent} does not exist")),
        }
    }

    /// Number of nodes added so far (the index the next node will get).
    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// Adds a skin. `inverse_bind[i]` belongs to `joints[i]`; `skeleton` is the common root.
    pub fn add_skin(
        &mut self,
        name: &str,
        joints: &[usize],
        inverse_bind: &[Mat4],
        skeleton: Option<usize>,
    ) -> usize {
        if joints.is_empty() || joints.len() != inverse_bind.len() {
            self.fail(format!(
                "skin {name:?}: {} joints but {} inverse bind matrices",
                joints.len(),
                inverse_bind.len()
            ));
        }
        let ibm = self.mat4_accessor(inverse_bind);
        let mut v = json!({ "name": name, "joints": joints, "inverseBindMatrices": ibm });
        if let Some(s) = skeleton {
            v["skeleton"] = json!(s);
        }
        self.skins.push(v);
        self.skins.len() - 1
    }

    /// Adds an animation of LINEAR channels. Channels with bit-identical key times share one
    /// input accessor.
    pub fn add_animation(&mut self, name: &str, channels: &[Channel]) -> usize {
        if channels.is_empty() {
            self.fail(format!("animation {name:?} has no channels"));
        }
        let mut inputs: Vec<(&[f32], usize)> = Vec::new();
        let mut samplers = Vec::with_capacity(channels.len());
        let mut chans = Vec::with_capacity(channels.len());
        for c in channels {
            if c.times_secs.len() != c.values.len() {
                self.fail(format!(
                    "animation {name:?}: node {} has {} times but {} values",
                    c.node,
                    c.times_secs.len(),
                    c.values.len()
                ));
            }
            let input = match inputs.iter().find(|(t, _)| {
                bytemuck::cast_slice::<f32, u8>(t) == bytemuck::cast_slice::<f32, u8>(c.times_secs)
            }) {
                Some(&(_, a)) => a,
                None => {
                    let a = self.times_accessor(c.times_secs);
                    inputs.push((c.times_secs, a));
                    a
                }
            };
            let output = self.anim_output_accessor(&c.values);
            samplers.push(json!({ "input": input, "output": output, "interpolation": "LINEAR" }));
            chans.push(json!({ "sampler": samplers.len() - 1, "target": { "node": c.node, "path": c.values.path() } }));
        }
        self.animations.push(json!({ "name": name, "samplers": samplers, "channels": chans }));
        self.animations.len() - 1
    }

    /// Adds a scene with the given root nodes; the first scene added is the default one.
    pub fn add_scene(&mut self, name: &str, roots: &[usize]) -> usize {
        self.scenes.push(json!({ "name": name, "nodes": roots }));
        self.scenes.len() - 1
    }

    fn check_references(&mut self) {
        let n_nodes = self.nodes.len();
        let bad_node = |v: &Value| v.as_u64().is_none_or(|i| i as usize >= n_nodes);
        let mut problems = Vec::new();
        for (i, node) in self.nodes.iter().enumerate() {
            if let Some(Value::Array(c)) = node.get("children") {
                if c.iter().any(bad_node) {
                    problems.push(format!("node {i} has a child that does not exist"));
                }
            }
            if let Some(s) = node.get("skin").and_then(Value::as_u64) {
                if s as usize >= self.skins.len() {
                    problems.push(format!("node {i}: skin {s} does not exist"));
                }
            }
        }
        for s in &self.skins {
            if s["joints"].as_array().is_some_and(|j| j.iter().any(bad_node))
                || s.get("skeleton").is_some_and(bad_node)
            {
                problems.push(format!("skin {} references a node that does not exist", s["name"]));
            }
        }
        for a in &self.animations {
            if a["channels"]
                .as_array()
                .is_some_and(|c| c.iter().any(|c| bad_node(&c["target"]["node"])))
            {
                problems
                    .push(format!("animation {} targets a node that does not exist", a["name"]));
            }
        }
        for s in &self.scenes {
            if s["nodes"].as_array().is_some_and(|c| c.iter().any(bad_node)) {
                problems.push(format!("scene {} has a root node that does not exist", s["name"]));
            }
        }
        if let Some(p) = problems.into_iter().next() {
            self.fail(p);
        }
    }

    /// The document as JSON (with `buffers[0].byteLength` set), for inspection and tests.
    pub fn json(&self) -> Value {
        let mut asset = json!({ "version": "2.0", "generator": "giraf" });
        if let Some(e) = &self.asset_extras {
            asset["extras"] = e.clone();
        }
        let mut root = Map::new();
        root.insert("asset".into(), asset);
        if !self.scenes.is_empty() {
            root.insert("scene".into(), json!(0));
        }
        let arrays = [
            ("scenes", &self.scenes),
            ("nodes", &self.nodes),
            ("meshes", &self.meshes),
            ("materials", &self.materials),
            ("skins", &self.skins),
            ("animations", &self.animations),
            ("accessors", &self.accessors),
            ("bufferViews", &self.buffer_views),
        ];
        for (key, items) in arrays {
            if !items.is_empty() {
                root.insert(key.into(), Value::Array(items.clone()));
            }
        }
        if !self.bin.is_empty() {
            root.insert("buffers".into(), json!([{ "byteLength": self.bin.len() }]));
        }
        Value::Object(root)
    }

    /// Serialises the GLB, or names the first problem met while building.
    pub fn finish(mut self) -> Result<Vec<u8>> {
        self.check_references();
        if let Some(problem) = self.error.take() {
            return Err(Error::gltf("GlbBuilder", problem));
        }
        let mut json_bytes = serde_json::to_vec(&self.json())
            .map_err(|e| Error::gltf("GlbBuilder", format!("JSON serialisation failed: {e}")))?;
        while !json_bytes.len().is_multiple_of(4) {
            json_bytes.push(b' ');
        }
        let mut bin = std::mem::take(&mut self.bin);
        while !bin.len().is_multiple_of(4) {
            bin.push(0);
        }
        let total = 12 + 8 + json_bytes.len() + if bin.is_empty() { 0 } else { 8 + bin.len() };
        let total_u32 = u32::try_from(total).map_err(|_| {
            Error::gltf("GlbBuilder", format!("GLB of {total} bytes exceeds the 4 GiB limit"))
        })?;
        let mut out = Vec::with_capacity(total);
        out.extend_from_slice(b"glTF");
        out.extend_from_slice(&2u32.to_le_bytes());
        out.extend_from_slice(&total_u32.to_le_bytes());
        out.extend_from_slice(&(json_bytes.len() as u32).to_le_bytes());
        out.extend_from_slice(b"JSON");
        out.extend_from_slice(&json_bytes);
        if !bin.is_empty() {
            out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
            out.extend_from_slice(b"BIN\0");
            out.extend_from_slice(&bin);
        }
        Ok(out)
    }
}
