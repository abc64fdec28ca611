//! Articulated objects as GLB files (convention documented in docs/objects.md).
//!
//! ```text
//! scene
//! └── <object name>          extras.giraf_object = {category, primary_part, version: 1}
//!     │                      transform = placement (floor translation, yaw, uniform scale)
//!     ├── base               mesh in the base frame
//!     └── part | part_1, …   mesh in the part's rest frame (= base frame, closed);
//!                            extras.giraf_joint = {type, axis, pivot, limits}
//! ```
//! Primitives whose material name starts with `handle` are handle geometry.
use glam::{Mat4, Quat, Vec3};
use serde_json::{json, Value};

use super::articulated::{split_handle, ArticulatedObject, Part, Placement};
use super::joint::{ArticulationJoint, JointKind};
use crate::error::{Error, Result};
use crate::geometry::TriMesh;
use crate::gltf::{GlbBuilder, GlbDocument, Material, Node, Primitive};

/// Format version written to `giraf_object.version`.
pub const OBJECT_FORMAT_VERSION: u64 = 1;

/// The largest object GLB read (an upload in the page, a file on the CLI): decoding allocates a
/// small multiple of the file, and a tab has a few GiB at most.
pub const MAX_OBJECT_GLB_BYTES: usize = 64 * 1024 * 1024;

/// The most triangles an object may have, base and parts together: the BVH, the BPS
/// precomputation and the renderer's buffers grow with it (the catalog objects have 40–600).
pub const MAX_OBJECT_TRIANGLES: usize = 1_000_000;

/// The triangles `tris` of `mesh` with their vertices compacted (kept in ascending order).
fn compact(mesh: &TriMesh, tris: &[[u32; 3]]) -> (Vec<Vec3>, Vec<u32>) {
    let mut remap = vec![u32::MAX; mesh.positions.len()];
    for &i in tris.iter().flatten() {
        remap[i as usize] = 0;
    }
    let mut positions = Vec::new();
    for (i, r) in remap.iter_mut().enumerate() {
        if *r == 0 {
            *r = positions.len() as u32;
            positions.push(mesh.positions[i]);
        }
    }
    let indices = tris.iter().flatten().map(|&i| remap[i as usize]).collect();
    (positions, indices)
}

/// Materials used by [`ArticulatedObject::to_glb`]: base, part, handle.
pub fn object_materials() -> [Material; 3] {
    [
        Material::new("base", [0.80, 0.74, 0.64, 1.0]),
        Material::new("part", [0.33, 0.56, 0.72, 1.0]),
        Material {
            name: "handle".into(),
            base_color: [0.22, 0.22, 0.25, 1.0],
            metallic: 0.8,
            roughness: 0.35,
            double_sided: false,
        },
    ]
}

impl ArticulatedObject {
    /// Writes the object as GLB following the giraf object convention.
    pub fn to_glb(&self) -> Result<Vec<u8>> {
        self.validate()?;
        let mut b = GlbBuilder::new();
        let [base_m, part_m, handle_m] = object_materials().map(|m| b.add_material(&m));
        let add_mesh =
            |b: &mut GlbBuilder, name: &str, mesh: &TriMesh, handles: usize, body_mat: usize| {
                let (body, handle) = split_handle(mesh, handles);
                let body = compact(&body, &body.triangles);
                let handle = compact(&handle, &handle.triangles);
                let mut prims = Vec::new();
                if !body.1.is_empty() {
                    prims.push(Primitive::new(&body.0, &body.1).material(body_mat));
                }
                if !handle.1.is_empty() {
                    prims.push(Primitive::new(&handle.0, &handle.1).material(handle_m));
                }
                b.add_mesh(name, &prims)
            };
        let base_mesh = add_mesh(&mut b, "base", &self.base, self.base_handle_triangles, base_m);
        let mut children = vec![b.add_node(Node::named("base").mesh(base_mesh))];
        for part in &self.parts {
            let mesh = add_mesh(&mut b, &part.name, &part.mesh, part.handle_triangles, part_m);
            let j = &part.joint;
            let extras = json!({ "giraf_joint": {
                "type": j.kind.as_str(),
                "axis": j.axis.to_array(),
                "pivot": j.pivot.to_array(),
                "limits": [j.limits.0, j.limits.1],
            }});
            children.push(b.add_node(Node::named(&part.name).mesh(mesh).extras(extras)));
        }
        let mut root = Node::named(&self.name).children(children).extras(json!({ "giraf_object": {
            "category": self.category,
            "primary_part": self.parts[self.primary_part].name,
            "version": OBJECT_FORMAT_VERSION,
        }}));
        let pl = &self.placement;
        if *pl != Placement::default() {
            root = root
                .translation(Vec3::new(pl.position_xz[0], 0.0, pl.position_xz[1]))
                .rotation(Quat::from_rotation_y(pl.yaw_rad))
                .scale(Vec3::splat(pl.scale));
        }
        let root = b.add_node(root);
        b.add_scene(&self.name, &[root]);
        b.finish()
    }

    /// Reads an object from GLB bytes following the giraf convention (docs/objects.md).
    /// `source_name` names the file in errors.
    pub fn from_glb(bytes: &[u8], source_name: &str) -> Result<Self> {
        if bytes.len() > MAX_OBJECT_GLB_BYTES {
            return Err(Error::gltf(
                source_name,
                format!(
                    "{} bytes; an object GLB may have at most {} MiB",
                    bytes.len(),
                    MAX_OBJECT_GLB_BYTES >> 20
                ),
            ));
        }
        let doc = GlbDocument::from_slice(bytes, source_name)?;
        let object = Loader { doc: &doc }.load(source_name)?;
        let triangles = object.base.triangles.len()
            + object.parts.iter().map(|p| p.mesh.triangles.len()).sum::<usize>();
        if triangles > MAX_OBJECT_TRIANGLES {
            return Err(Error::gltf(
                source_name,
                format!("{triangles} triangles; an object may have at most {MAX_OBJECT_TRIANGLES}"),
            ));
        }
        Ok(object)
    }
}

/// Writes every catalog object (default parameters) as `<dir>/<name>.glb`; returns the paths.
#[cfg(not(target_arch = "wasm32"))]
pub fn write_catalog(dir: impl AsRef<std::path::Path>) -> Result<Vec<std::path::PathBuf>> {
    let mut paths = Vec::new();
    for category in super::ObjectCategory::all() {
        let object = ArticulatedObject::from_catalog(
            category,
            &super::CatalogParams::default_for(category),
        )?;
        let path = dir.as_ref().join(format!("{}.glb", category.name()));
        crate::error::write_file(&path, &object.to_glb()?)?;
        paths.push(path);
    }
    Ok(paths)
}

struct Loader<'a> {
    doc: &'a GlbDocument,
}

impl Loader<'_> {
    fn err(&self, problem: impl Into<String>) -> Error {
        self.doc.error(problem)
    }

    fn load(&self, source_name: &str) -> Result<ArticulatedObject> {
        let d = self.doc.document();
        let parents = self.doc.parents()?;
        let world = self.doc.world_transforms()?;
        // The root: the node tagged giraf_object, else the parent of the node named "base".
        let mut tagged = Vec::new();
        for n in d.nodes() {
            if let Some(x) = self.doc.node_extras(&n)?.and_then(|e| e.get("giraf_object").cloned())
            {
                tagged.push((n.index(), x));
            }
        }
        if tagged.len() > 1 {
            return Err(self.err("more than one node carries extras.giraf_object"));
        }
        let (root, info) = match tagged.pop() {
            Some((i, info)) => (Some(i), info),
            None => {
                let base = self.doc.node_by_name("base").ok_or_else(|| self.missing_base())?;
                (parents[base.index()], Value::Null)
            }
        };
        let children: Vec<::gltf::Node> = match root {
            Some(r) => d.nodes().nth(r).map(|n| n.children().collect()).unwrap_or_default(),
            None => d.nodes().filter(|n| parents[n.index()].is_none()).collect(),
        };
        let root_world = root.map(|r| world[r]).unwrap_or(Mat4::IDENTITY);
        // Each node's transform relative to the root, composed from local transforms (exact
        // identity when the local transforms are identities).
        let locals: Vec<Mat4> =
            d.nodes().map(|n| Mat4::from_cols_array_2d(&n.transform().matrix())).collect();
        let base_from_node: Vec<Mat4> = (0..locals.len())
            .map(|i| {
                let mut m = Mat4::IDENTITY;
                let mut cur = Some(i);
                let mut steps = 0;
                while let Some(c) = cur {
                    if Some(c) == root || steps > locals.len() {
                        break;
                    }
                    m = locals[c] * m;
                    cur = parents[c];
                    steps += 1;
                }
                m
            })
            .collect();
        let base_node = children
            .iter()
            .find(|n| n.name() == Some("base"))
            .ok_or_else(|| self.missing_base())?;
        let (base, base_handle_triangles) = self.gather(base_node, &base_from_node, "base")?;

        let mut part_nodes: Vec<(u32, &::gltf::Node)> = Vec::new();
        for n in &children {
            let Some(name) = n.name() else { continue };
            let order = if name == "part" {
                0
            } else if let Some(k) = name.strip_prefix("part_") {
                match k.parse::<u32>() {
                    Ok(k) => k,
                    Err(_) => continue,
                }
            } else {
                continue;
            };
            part_nodes.push((order, n));
        }
        if part_nodes.is_empty() {
            return Err(self.err(
                "no movable part: the object root needs a child node named \"part\" (or \"part_1\", \"part_2\", …)",
            ));
        }
        part_nodes.sort_by_key(|(k, _)| *k);
        let mut parts = Vec::new();
        for (_, n) in part_nodes {
            let name = n.name().unwrap_or_default().to_string();
            let (mesh, handle_triangles) = self.gather(n, &base_from_node, &name)?;
            let joint = self.joint(n, &name)?;
            parts.push(Part { name, mesh, handle_triangles, joint });
        }

        let primary_part = match info.get("primary_part") {
            None | Some(Value::Null) => 0,
            Some(Value::String(s)) => parts.iter().position(|p| &p.name == s).ok_or_else(|| {
                self.err(format!("giraf_object.primary_part {s:?} is not one of the part nodes"))
            })?,
            Some(Value::Number(k)) => match k.as_u64() {
                Some(k) if (k as usize) < parts.len() => k as usize,
                _ => return Err(self.err(format!("giraf_object.primary_part {k} is out of range"))),
            },
            Some(v) => {
                return Err(self.err(format!("giraf_object.primary_part {v} must be a part name")))
            }
        };
        if let Some(v) = info.get("version").and_then(Value::as_u64) {
            if v > OBJECT_FORMAT_VERSION {
                return Err(self.err(format!(
                    "giraf_object.version {v} is newer than this reader ({OBJECT_FORMAT_VERSION})"
                )));
            }
        }
        let category = match info.get("category") {
            Some(Value::String(s)) => s.clone(),
            None | Some(Value::Null) => "custom".into(),
            Some(v) => return Err(self.err(format!("giraf_object.category {v} must be a string"))),
        };
        let name = root
            .and_then(|r| d.nodes().nth(r))
            .and_then(|n| n.name().map(str::to_string))
            .unwrap_or_else(|| {
                source_name
                    .rsplit(['/', '\\'])
                    .next()
                    .unwrap_or(source_name)
                    .trim_end_matches(".glb")
                    .to_string()
            });
        let placement = self.placement(root_world)?;
        let object = ArticulatedObject {
            name,
            category,
            base,
            base_handle_triangles,
            parts,
            primary_part,
            placement,
        };
        object.validate().map_err(|e| self.err(e.to_string()))?;
        Ok(object)
    }

    fn missing_base(&self) -> Error {
        self.err("no node named \"base\" (the object root needs children \"base\" and \"part\")")
    }

    /// The meshes of `node` and its descendants in the base frame; handle primitives last.
    fn gather(
        &self,
        node: &::gltf::Node,
        base_from_node: &[Mat4],
        what: &str,
    ) -> Result<(TriMesh, usize)> {
        let mut body = TriMesh::default();
        let mut handle = TriMesh::default();
        let mut stack = vec![node.clone()];
        while let Some(n) = stack.pop() {
            if let Some(mesh) = n.mesh() {
                let m = base_from_node[n.index()];
                let flip = m.determinant() < 0.0;
                for prim in mesh.primitives() {
                    let mut tm = self.doc.primitive_mesh(&prim, what)?;
                    if m != Mat4::IDENTITY {
                        tm = tm.transformed(|p| m.transform_point3(p));
                    }
                    if flip {
                        tm.triangles.iter_mut().for_each(|t| t.swap(1, 2));
                    }
                    let is_handle = prim.material().name().is_some_and(|s| s.starts_with("handle"));
                    if is_handle { &mut handle } else { &mut body }.append(&tm);
                }
            }
            let mut kids: Vec<_> = n.children().collect();
            kids.reverse();
            stack.extend(kids);
        }
        let handle_triangles = handle.triangles.len();
        body.append(&handle);
        if body.triangles.is_empty() {
            return Err(
                self.err(format!("node {what:?} has no triangles (no mesh, or empty primitives)"))
            );
        }
        body.validate(what).map_err(|e| self.err(e.to_string()))?;
        Ok((body, handle_triangles))
    }

    fn joint(&self, node: &::gltf::Node, what: &str) -> Result<ArticulationJoint> {
        let extras = self.doc.node_extras(node)?;
        let j = extras
            .as_ref()
            .and_then(|e| e.get("giraf_joint"))
            .filter(|j| !j.is_null())
            .ok_or_else(|| self.err(format!("part {what:?} has no extras.giraf_joint")))?;
        let kind = match j.get("type").and_then(Value::as_str) {
            Some(s) => JointKind::parse(s).ok_or_else(|| {
                self.err(format!(
                    "part {what:?}: unknown joint type {s:?} (valid: revolute, prismatic)"
                ))
            })?,
            None => return Err(self.err(format!("part {what:?}: giraf_joint.type is missing"))),
        };
        let floats = |key: &str, n: usize| -> Result<Vec<f32>> {
            let v = j.get(key).and_then(Value::as_array).filter(|a| a.len() == n);
            let v = v.ok_or_else(|| {
                self.err(format!(
                    "part {what:?}: giraf_joint.{key} must be an array of {n} numbers"
                ))
            })?;
            v.iter().map(|x| x.as_f64().map(|x| x as f32)).collect::<Option<Vec<_>>>().ok_or_else(
                || self.err(format!("part {what:?}: giraf_joint.{key} must hold numbers")),
            )
        };
        let axis = Vec3::from_slice(&floats("axis", 3)?);
        let len = axis.length();
        if !axis.is_finite() || !len.is_finite() || len < 1e-6 {
            return Err(self.err(format!("part {what:?}: joint axis {axis} is zero or not finite")));
        }
        let pivot = match j.get("pivot") {
            None if kind == JointKind::Prismatic => Vec3::ZERO,
            _ => Vec3::from_slice(&floats("pivot", 3)?),
        };
        if !pivot.is_finite() {
            return Err(self.err(format!("part {what:?}: joint pivot {pivot} is not finite")));
        }
        let l = floats("limits", 2)?;
        if !l.iter().all(|x| x.is_finite()) || l[0] > l[1] {
            return Err(self.err(format!(
                "part {what:?}: joint limits [{}, {}] need finite lo <= hi",
                l[0], l[1]
            )));
        }
        Ok(ArticulationJoint { kind, axis: axis / len, pivot, limits: (l[0], l[1]) })
    }

    /// The root node's transform as a placement: floor translation, yaw, uniform scale.
    fn placement(&self, root_world: Mat4) -> Result<Placement> {
        if root_world == Mat4::IDENTITY {
            return Ok(Placement::default());
        }
        let (s, r, t) = root_world.to_scale_rotation_translation();
        let yaw_only = (r * Vec3::Y).abs_diff_eq(Vec3::Y, 1e-4);
        let uniform =
            (s.x - s.y).abs() <= 1e-4 * s.x.abs() && (s.x - s.z).abs() <= 1e-4 * s.x.abs();
        if !yaw_only || !uniform || s.x <= 0.0 || t.y.abs() > 1e-4 {
            return Err(self.err(
                "the object root's transform must be a floor translation (y = 0), a rotation about +y and a positive uniform scale",
            ));
        }
        let f = r * Vec3::Z;
        let placement = Placement { position_xz: [t.x, t.z], yaw_rad: f.x.atan2(f.z), scale: s.x };
        placement.validate("object root").map_err(|e| self.err(e.to_string()))?;
        Ok(placement)
    }
}
