//! `assets/body.glb`: the body as a skinned glTF with SMPL-X joint names and order.
//!
//! Layout: scene roots `body_mesh` (the skinned mesh; its own transform is ignored by skinning)
//! and `pelvis` (the joint hierarchy, rest offsets as node translations, identity rotations).
//! The skin lists the 52 joints in GIRAF order, inverse bind matrices = translation by minus the
//! rest position. Fingertip sites are extra child nodes `<finger>_tip` of the distal phalanges,
//! not skin joints. `body_mesh` extras: `{"giraf_body": {"version": 1, "source": ...}}`.
use glam::{Mat4, Vec3};
use serde_json::json;

use super::Body;
use crate::error::Result;
use crate::geometry::TriMesh;
use crate::gltf::{read_glb, GlbBuilder, Material, Node, Primitive};
use crate::skeleton::{
    hand_effector_sites, EffectorSite, Skeleton, SkinWeights, FINGERTIP_NAMES, JOINT_NAMES,
    NUM_JOINTS, PARENTS,
};

const SKIN_COLOR: [f32; 4] = [0.80, 0.62, 0.52, 1.0];

impl Body {
    /// Writes the body as GLB bytes. `source` is recorded in the mesh node's extras.
    pub fn to_glb(&self, source: &str) -> Result<Vec<u8>> {
        let mut b = GlbBuilder::new();
        let material = b.add_material(&Material::new("skin", SKIN_COLOR));
        let indices: Vec<u32> = self.mesh.triangles.iter().flatten().copied().collect();
        let mesh = b.add_mesh(
            "body",
            &[Primitive::new(&self.mesh.positions, &indices)
                .normals(&self.normals)
                .skinning(&self.skin.joints, &self.skin.weights)
                .material(material)],
        );
        // Joint nodes first (parents precede children in GIRAF order, so indices are stable).
        let offsets = self.skeleton.rest_offsets();
        let joint_nodes: Vec<usize> = (0..NUM_JOINTS)
            .map(|j| b.add_node(Node::named(JOINT_NAMES[j]).translation(offsets[j])))
            .collect();
        for j in 1..NUM_JOINTS {
            b.add_child(joint_nodes[PARENTS[j] as usize], joint_nodes[j]);
        }
        let tips = self.skeleton.fingertip_offsets();
        for site in hand_effector_sites() {
            if let EffectorSite::Fingertip { tip, phalanx } = site {
                let n = b.add_node(Node::named(FINGERTIP_NAMES[tip]).translation(tips[tip]));
                b.add_child(joint_nodes[phalanx], n);
            }
        }
        let inverse_bind: Vec<Mat4> =
            self.skeleton.rest_positions.iter().map(|&p| Mat4::from_translation(-p)).collect();
        let skin = b.add_skin("body_skin", &joint_nodes, &inverse_bind, Some(joint_nodes[0]));
        let mesh_node = b.add_node(
            Node::named("body_mesh")
                .mesh(mesh)
                .skin(skin)
                .extras(json!({"giraf_body": {"version": 1, "source": source}})),
        );
        b.add_scene("body", &[mesh_node, joint_nodes[0]]);
        b.finish()
    }

    /// Reads a body GLB written by [`Body::to_glb`] (or any glTF that follows its convention:
    /// one skinned triangle mesh whose skin joints carry the 52 SMPL-X joint names).
    pub fn from_glb(bytes: &[u8], source_name: &str) -> Result<Body> {
        let doc = read_glb(bytes, source_name)?;
        let gltf = doc.document();
        let node = gltf
            .nodes()
            .find(|n| n.mesh().is_some() && n.skin().is_some())
            .ok_or_else(|| doc.error("no skinned mesh node"))?;
        let (mesh, skin) = (node.mesh().expect("checked"), node.skin().expect("checked"));
        let world = doc.world_transforms()?;

        // Map skin joint slots to GIRAF joints by name.
        let skin_joints: Vec<_> = skin.joints().collect();
        let mut slot_to_joint = Vec::with_capacity(skin_joints.len());
        let mut rest = vec![None; NUM_JOINTS];
        for n in &skin_joints {
            let name = n.name().unwrap_or("");
            let j = crate::skeleton::joint_index(name).ok_or_else(|| {
                doc.error(format!("skin joint {name:?} is not one of the 52 SMPL-X joint names"))
            })?;
            rest[j] = Some(world[n.index()].transform_point3(Vec3::ZERO));
            slot_to_joint.push(j as u16);
        }
        let rest: Vec<Vec3> = rest
            .iter()
            .enumerate()
            .map(|(j, p)| {
                p.ok_or_else(|| doc.error(format!("skin has no joint {}", JOINT_NAMES[j])))
            })
            .collect::<Result<_>>()?;
        let tips: Vec<Vec3> = FINGERTIP_NAMES
            .iter()
            .map(|name| {
                doc.node_by_name(name)
                    .map(|n| world[n.index()].transform_point3(Vec3::ZERO))
                    .ok_or_else(|| doc.error(format!("no fingertip node {name}")))
            })
            .collect::<Result<_>>()?;
        let skeleton = Skeleton::new(rest, tips)?;

        let mut tri = TriMesh::default();
        let mut sk = SkinWeights { joints: Vec::new(), weights: Vec::new() };
        for (p, prim) in mesh.primitives().enumerate() {
            let what = format!("body mesh primitive {p}");
            let part = doc.primitive_mesh(&prim, &what)?;
            let n = part.positions.len();
            let joints = prim
                .get(&::gltf::Semantic::Joints(0))
                .ok_or_else(|| doc.error(format!("{what}: no JOINTS_0")))?;
            let weights = prim
                .get(&::gltf::Semantic::Weights(0))
                .ok_or_else(|| doc.error(format!("{what}: no WEIGHTS_0")))?;
            let js = doc.read_u32_rows(&joints, 4)?;
            let ws = doc.read_f32_rows(&weights, 4)?;
            if js.len() != n * 4 || ws.len() != n * 4 {
                return Err(doc.error(format!("{what}: skin attributes do not match {n} vertices")));
            }
            for v in 0..n {
                let mut jv = [0u16; 4];
                for k in 0..4 {
                    let slot = js[v * 4 + k] as usize;
                    jv[k] = *slot_to_joint.get(slot).ok_or_else(|| {
                        doc.error(format!(
                            "{what}: vertex {v} uses skin slot {slot} past the joints"
                        ))
                    })?;
                }
                sk.joints.push(jv);
                sk.weights.push([ws[v * 4], ws[v * 4 + 1], ws[v * 4 + 2], ws[v * 4 + 3]]);
            }
            tri.append(&part);
        }
        Body::new(skeleton, tri, sk).map_err(|e| doc.error(e.to_string()))
    }
}
