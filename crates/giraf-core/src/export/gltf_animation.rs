//! A [`MotionSequence`] as one animated GLB, so a sequence can be watched (and checked) in any
//! glTF viewer — Blender, three.js, the Khronos sample viewer — with the real skinned body and the
//! object's part moving, without running GIRAF.
//!
//! ```text
//! scene
//! ├── body_mesh              skinned mesh, exactly as in assets/body.glb
//! ├── pelvis → … joints      rest offsets as translations; animated: every joint's rotation,
//! │                          the pelvis translation (= the pose's root translation, world)
//! └── <object>               placement; extras.giraf_object
//!     ├── base
//!     ├── <part> (revolute)  translation = pivot, animated rotation about the joint axis
//!     │   └── <part>_mesh    translation = −pivot, the part mesh
//!     └── <part> (prismatic) animated translation axis · value, the part mesh
//! ```
//!
//! The un-animated node transforms are the rest pose and the closed object, not frame 0: that
//! keeps the file a valid body asset and a valid object asset at the same time
//! ([`Body::from_glb`], [`ArticulatedObject::from_glb`] read it back unchanged), and a revolute
//! part gets a pivot node because glTF rotates a node about its own origin, not about the hinge.
//! Every channel is LINEAR with keys at `frame / fps`; quaternions are sign-aligned frame to
//! frame so that viewers which slerp without a shortest-path check still take the short way.
use glam::{Mat4, Quat, Vec3};
use serde_json::json;

use crate::body::Body;
use crate::data::MotionSequence;
use crate::error::Result;
use crate::geometry::TriMesh;
use crate::gltf::{Channel, ChannelValues, GlbBuilder, Material, Node, Primitive};
use crate::object::articulated::split_handle;
use crate::object::gltf_io::{object_materials, OBJECT_FORMAT_VERSION};
use crate::object::{ArticulatedObject, JointKind, Placement};
use crate::skeleton::{
    hand_effector_sites, EffectorSite, FINGERTIP_NAMES, JOINT_NAMES, NUM_JOINTS, PARENTS,
};

/// Name of the one animation in the file.
pub const ANIMATION_NAME: &str = "motion";

/// Same colour as `Body::to_glb`, so an export looks like the body asset.
const SKIN_COLOR: [f32; 4] = [0.80, 0.62, 0.52, 1.0];

/// The skinned body, the object (if given) and the animation "motion" as GLB bytes.
///
/// `object` is the sequence's object already built at its placement (e.g.
/// [`MotionSequence::catalog_object`]); its own placement is the one written. When `object` is
/// `None` only the body is exported, even if the sequence has object states. Errors (never
/// panics) on an invalid sequence ([`MotionSequence::validate`]), an invalid object, or an object
/// without one state per frame.
pub fn sequence_to_glb(
    body: &Body,
    object: Option<&ArticulatedObject>,
    seq: &MotionSequence,
) -> Result<Vec<u8>> {
    seq.validate_with_object(object)?;
    let frames = seq.num_frames();
    let times: Vec<f32> = (0..frames).map(|i| i as f32 / seq.fps).collect();

    let mut b = GlbBuilder::new();
    b.set_asset_extras(json!({ "giraf_sequence": {
        "id": seq.id,
        "text": seq.text,
        "action": seq.action.name(),
        "hands": seq.hands.name(),
        "fps": seq.fps,
        "frames": frames,
        "segments": seq.segments.iter().map(|s| json!({"label": s.label, "start": s.start, "end": s.end})).collect::<Vec<_>>(),
        "object": seq.object.as_ref().map(|(spec, _)| spec.category()),
    }}));
    let rig = add_body(&mut b, body);
    let mut roots = vec![rig.mesh_node, rig.joints[0]];

    let joint_rotations: Vec<Vec<Quat>> = (0..NUM_JOINTS)
        .map(|j| sign_aligned(seq.poses.iter().map(|p| Quat::from_mat3(&p.rotations[j]))))
        .collect();
    let pelvis = seq.root_path();
    let track = match object {
        Some(o) => {
            let (root, track) = add_object(&mut b, o, &seq.object_states);
            roots.push(root);
            Some(track)
        }
        None => None,
    };

    let mut channels: Vec<Channel> = (0..NUM_JOINTS)
        .map(|j| Channel {
            node: rig.joints[j],
            times_secs: &times,
            values: ChannelValues::Rotation(&joint_rotations[j]),
        })
        .collect();
    channels.push(Channel {
        node: rig.joints[0],
        times_secs: &times,
        values: ChannelValues::Translation(&pelvis),
    });
    match &track {
        Some(PartTrack::Rotation { node, values }) => channels.push(Channel {
            node: *node,
            times_secs: &times,
            values: ChannelValues::Rotation(values),
        }),
        Some(PartTrack::Translation { node, values }) => channels.push(Channel {
            node: *node,
            times_secs: &times,
            values: ChannelValues::Translation(values),
        }),
        None => {}
    }
    b.add_animation(ANIMATION_NAME, &channels);
    b.add_scene(&seq.id, &roots);
    b.finish()
}

/// [`sequence_to_glb`] written to `path` (parent folders are created).
#[cfg(not(target_arch = "wasm32"))]
pub fn write_sequence_glb(
    path: impl AsRef<std::path::Path>,
    body: &Body,
    object: Option<&ArticulatedObject>,
    seq: &MotionSequence,
) -> Result<()> {
    crate::error::write_file(path, &sequence_to_glb(body, object, seq)?)
}

/// Flips quaternions into the hemisphere of their predecessor (q and −q are the same rotation).
fn sign_aligned(quats: impl Iterator<Item = Quat>) -> Vec<Quat> {
    let mut out: Vec<Quat> = Vec::new();
    for q in quats {
        let q = match out.last() {
            Some(prev) if prev.dot(q) < 0.0 => -q,
            _ => q,
        };
        out.push(q);
    }
    out
}

struct Rig {
    mesh_node: usize,
    /// Node of each joint, GIRAF order.
    joints: Vec<usize>,
}

/// The body's mesh, joints, fingertip sites and skin, laid out as `Body::to_glb` does (kept in
/// step with it by the round-trip test below).
fn add_body(b: &mut GlbBuilder, body: &Body) -> Rig {
    let material = b.add_material(&Material::new("skin", SKIN_COLOR));
    let indices: Vec<u32> = body.mesh.triangles.iter().flatten().copied().collect();
    let mesh = b.add_mesh(
        "body",
        &[Primitive::new(&body.mesh.positions, &indices)
            .normals(&body.normals)
            .skinning(&body.skin.joints, &body.skin.weights)
            .material(material)],
    );
    let offsets = body.skeleton.rest_offsets();
    let joints: Vec<usize> = (0..NUM_JOINTS)
        .map(|j| b.add_node(Node::named(JOINT_NAMES[j]).translation(offsets[j])))
        .collect();
    for j in 1..NUM_JOINTS {
        b.add_child(joints[PARENTS[j] as usize], joints[j]);
    }
    let tips = body.skeleton.fingertip_offsets();
    for site in hand_effector_sites() {
        if let EffectorSite::Fingertip { tip, phalanx } = site {
            let n = b.add_node(Node::named(FINGERTIP_NAMES[tip]).translation(tips[tip]));
            b.add_child(joints[phalanx], n);
        }
    }
    let inverse_bind: Vec<Mat4> =
        body.skeleton.rest_positions.iter().map(|&p| Mat4::from_translation(-p)).collect();
    let skin = b.add_skin("body_skin", &joints, &inverse_bind, Some(joints[0]));
    let mesh_node = b.add_node(
        Node::named("body_mesh")
            .mesh(mesh)
            .skin(skin)
            .extras(json!({"giraf_body": {"version": 1, "source": "giraf sequence export"}})),
    );
    Rig { mesh_node, joints }
}

/// The keyframes of the primary part's joint.
enum PartTrack {
    Rotation { node: usize, values: Vec<Quat> },
    Translation { node: usize, values: Vec<Vec3> },
}

/// The triangles `tris` of `mesh` with their vertices compacted (as `ArticulatedObject::to_glb`).
fn compact(mesh: &TriMesh) -> (Vec<Vec3>, Vec<u32>) {
    let mut remap = vec![u32::MAX; mesh.positions.len()];
    for &i in mesh.triangles.iter().flatten() {
        remap[i as usize] = 0;
    }
    let mut positions = Vec::new();
    for (i, r) in remap.iter_mut().enumerate() {
        if *r == 0 {
            *r = positions.len() as u32;
            positions.push(mesh.positions[i]);
        }
    }
    let indices = mesh.triangles.iter().flatten().map(|&i| remap[i as usize]).collect();
    (positions, indices)
}

/// The object under a placement node; returns the root node and the primary part's track.
fn add_object(b: &mut GlbBuilder, o: &ArticulatedObject, states: &[f32]) -> (usize, PartTrack) {
    let [base_m, part_m, handle_m] = object_materials().map(|m| b.add_material(&m));
    let add_mesh =
        |b: &mut GlbBuilder, name: &str, mesh: &TriMesh, handles: usize, body_mat: usize| {
            let (body, handle) = split_handle(mesh, handles);
            let (body, handle) = (compact(&body), compact(&handle));
            let mut prims = Vec::new();
            if !body.1.is_empty() {
                prims.push(Primitive::new(&body.0, &body.1).material(body_mat));
            }
            if !handle.1.is_empty() {
                prims.push(Primitive::new(&handle.0, &handle.1).material(handle_m));
            }
            b.add_mesh(name, &prims)
        };
    let base_mesh = add_mesh(b, "base", &o.base, o.base_handle_triangles, base_m);
    let mut children = vec![b.add_node(Node::named("base").mesh(base_mesh))];
    let mut track = None;
    for (i, part) in o.parts.iter().enumerate() {
        let mesh = add_mesh(b, &part.name, &part.mesh, part.handle_triangles, part_m);
        let j = &part.joint;
        let extras = json!({ "giraf_joint": {
            "type": j.kind.as_str(),
            "axis": j.axis.to_array(),
            "pivot": j.pivot.to_array(),
            "limits": [j.limits.0, j.limits.1],
        }});
        let node = match j.kind {
            JointKind::Revolute => {
                let inner = b.add_node(
                    Node::named(format!("{}_mesh", part.name)).translation(-j.pivot).mesh(mesh),
                );
                b.add_node(
                    Node::named(&part.name)
                        .translation(j.pivot)
                        .children(vec![inner])
                        .extras(extras),
                )
            }
            JointKind::Prismatic => b.add_node(Node::named(&part.name).mesh(mesh).extras(extras)),
        };
        if i == o.primary_part {
            track = Some(match j.kind {
                JointKind::Revolute => PartTrack::Rotation {
                    node,
                    values: sign_aligned(states.iter().map(|&v| Quat::from_axis_angle(j.axis, v))),
                },
                JointKind::Prismatic => PartTrack::Translation {
                    node,
                    values: states.iter().map(|&v| j.axis * v).collect(),
                },
            });
        }
        children.push(node);
    }
    let mut root = Node::named(&o.name).children(children).extras(json!({ "giraf_object": {
        "category": o.category,
        "primary_part": o.parts[o.primary_part].name,
        "version": OBJECT_FORMAT_VERSION,
    }}));
    let pl = &o.placement;
    if *pl != Placement::default() {
        root = root
            .translation(Vec3::new(pl.position_xz[0], 0.0, pl.position_xz[1]))
            .rotation(Quat::from_rotation_y(pl.yaw_rad))
            .scale(Vec3::splat(pl.scale));
    }
    let root = b.add_node(root);
    (root, track.expect("validate() guarantees a primary part"))
}

#[cfg(all(test, not(target_arch = "wasm32")))]
pub(crate) mod tests {
    use glam::{Mat3, Quat, Vec3};

    use super::*;
    use crate::data::{Action, HandUse, ObjectSpec, Provenance, Segment, FPS};
    use crate::gltf::GlbDocument;
    use crate::object::{CatalogParams, ObjectCategory, ObjectState};
    use crate::rng::SplitMix64;
    use crate::skeleton::{forward_kinematics, joint_index, Pose};

    pub(crate) fn repo(path: &str) -> std::path::PathBuf {
        std::path::Path::new(crate::REPO_ROOT).join(path)
    }

    pub(crate) fn shipped_body() -> Body {
        let bytes =
            crate::error::read_file(repo("assets/body.glb")).expect("assets/body.glb is committed");
        Body::from_glb(&bytes, "assets/body.glb").unwrap()
    }

    /// The catalog object of `category` at a non-trivial placement.
    pub(crate) fn placed_object(
        category: ObjectCategory,
    ) -> (ObjectSpec, Placement, ArticulatedObject) {
        let spec = ObjectSpec::catalog(category, CatalogParams::default_for(category));
        let placement = Placement { position_xz: [0.4, -1.2], yaw_rad: 0.5, scale: 1.1 };
        let object = spec.build_catalog(placement).unwrap();
        (spec, placement, object)
    }

    /// `frames` frames: rest pose, then the right arm swinging up, the elbow bending, the pelvis
    /// walking forward and turning, and (with an object) its primary part opening to 80 % of
    /// its range.
    pub(crate) fn synthetic_sequence(
        body: &Body,
        frames: usize,
        object: Option<(ObjectSpec, Placement, &ArticulatedObject)>,
    ) -> MotionSequence {
        let rest = body.skeleton.rest_pose();
        let (shoulder, elbow) =
            (joint_index("right_shoulder").unwrap(), joint_index("right_elbow").unwrap());
        let poses: Vec<Pose> = (0..frames)
            .map(|i| {
                let t = i as f32 / (frames.max(2) - 1) as f32;
                let mut p = rest.clone();
                p.root_translation =
                    rest.root_translation + Vec3::new(0.1 * t, 0.02 * (6.0 * t).sin(), 0.6 * t);
                p.rotations[0] = Mat3::from_rotation_y(0.8 * t);
                p.rotations[shoulder] =
                    Mat3::from_rotation_z(1.2 * t) * Mat3::from_rotation_x(-0.4 * t);
                p.rotations[elbow] = Mat3::from_rotation_y(-1.5 * t);
                p
            })
            .collect();
        let (spec, states) = match object {
            Some((spec, placement, o)) => {
                let hi = o.primary().joint.limits.1;
                let states =
                    (0..frames).map(|i| 0.8 * hi * i as f32 / (frames.max(2) - 1) as f32).collect();
                (Some((spec, placement)), states)
            }
            None => (None, Vec::new()),
        };
        let half = frames.div_ceil(2);
        let mut segments = vec![Segment { start: 0, end: half, label: "approach".into() }];
        if frames > half {
            segments.push(Segment { start: half, end: frames, label: "open".into() });
        }
        MotionSequence {
            id: "test-000001".into(),
            fps: FPS,
            poses,
            object: spec,
            object_states: states,
            text: "a person opens the refrigerator with the right hand".into(),
            action: Action::Open,
            hands: HandUse::Right,
            hand_contact: (0..frames).map(|i| [false, i >= half]).collect(),
            foot_contact: (0..frames).map(|i| [i % 8 < 5, i % 8 >= 3]).collect(),
            segments,
            provenance: Provenance {
                generator: "synth".into(),
                seed: 1,
                parent: None,
                detail: "export test".into(),
            },
        }
    }

    pub(crate) fn random_rotation(rng: &mut SplitMix64) -> Mat3 {
        let axis = Vec3::new(rng.normal(), rng.normal(), rng.normal()).normalize_or(Vec3::Y);
        Mat3::from_quat(Quat::from_axis_angle(axis, rng.uniform(-3.1, 3.1)))
    }

    /// A sequence whose every joint rotates randomly from frame to frame.
    fn random_sequence(
        body: &Body,
        frames: usize,
        seed: u64,
        object: Option<(ObjectSpec, Placement, &ArticulatedObject)>,
    ) -> MotionSequence {
        let mut seq = synthetic_sequence(body, frames, object);
        let mut rng = SplitMix64::new(seed);
        for p in &mut seq.poses {
            p.rotations.iter_mut().for_each(|r| *r = random_rotation(&mut rng));
            p.root_translation += Vec3::new(rng.normal(), rng.normal(), rng.normal()) * 0.3;
        }
        seq
    }

    /// Node transforms of `doc` with the animation applied at key `k`, composed to world.
    struct Evaluated {
        world: Vec<Mat4>,
    }

    fn evaluate(doc: &GlbDocument, k: usize) -> Evaluated {
        let d = doc.document();
        let mut trs: Vec<(Vec3, Quat, Vec3)> = d
            .nodes()
            .map(|n| {
                let (t, r, s) = n.transform().decomposed();
                (Vec3::from(t), Quat::from_array(r), Vec3::from(s))
            })
            .collect();
        let anim = d.animations().find(|a| a.name() == Some(ANIMATION_NAME)).expect("animation");
        for c in anim.channels() {
            let node = c.target().node().index();
            let out = c.sampler().output();
            match c.target().property() {
                ::gltf::animation::Property::Translation => {
                    trs[node].0 = doc.read_vec3(&out).unwrap()[k]
                }
                ::gltf::animation::Property::Rotation => {
                    trs[node].1 = doc.read_quats(&out).unwrap()[k]
                }
                ::gltf::animation::Property::Scale => trs[node].2 = doc.read_vec3(&out).unwrap()[k],
                p => panic!("unexpected channel {p:?}"),
            }
        }
        let parents = doc.parents().unwrap();
        let local: Vec<Mat4> =
            trs.iter().map(|&(t, r, s)| Mat4::from_scale_rotation_translation(s, r, t)).collect();
        let mut world = vec![None; local.len()];
        fn resolve(
            i: usize,
            parents: &[Option<usize>],
            local: &[Mat4],
            world: &mut [Option<Mat4>],
        ) -> Mat4 {
            if let Some(m) = world[i] {
                return m;
            }
            let m = match parents[i] {
                Some(p) => resolve(p, parents, local, world) * local[i],
                None => local[i],
            };
            world[i] = Some(m);
            m
        }
        for i in 0..local.len() {
            resolve(i, &parents, &local, &mut world);
        }
        Evaluated { world: world.into_iter().map(Option::unwrap).collect() }
    }

    fn node_index(doc: &GlbDocument, name: &str) -> usize {
        doc.node_by_name(name).unwrap_or_else(|| panic!("no node {name}")).index()
    }

    /// The node that carries the primary part's mesh.
    fn primary_mesh_node(doc: &GlbDocument, o: &ArticulatedObject) -> usize {
        let p = o.primary();
        match p.joint.kind {
            JointKind::Revolute => node_index(doc, &format!("{}_mesh", p.name)),
            JointKind::Prismatic => node_index(doc, &p.name),
        }
    }

    /// Evaluating the animation at every frame reproduces FK and the object part transform.
    fn check_playback(body: &Body, object: Option<&ArticulatedObject>, seq: &MotionSequence) {
        let glb = sequence_to_glb(body, object, seq).unwrap();
        let doc = GlbDocument::from_slice(&glb, "playback.glb").unwrap();
        let joint_nodes: Vec<usize> = JOINT_NAMES.iter().map(|n| node_index(&doc, n)).collect();
        for (k, pose) in seq.poses.iter().enumerate() {
            let ev = evaluate(&doc, k);
            let fk = forward_kinematics(&body.skeleton, pose);
            for j in 0..NUM_JOINTS {
                let got = ev.world[joint_nodes[j]];
                let want = Mat4::from(fk.world_from_joint[j]);
                let d = (got.w_axis.truncate() - want.w_axis.truncate()).length();
                assert!(d < 1e-4, "frame {k} joint {}: {d} m", JOINT_NAMES[j]);
                assert!(
                    got.abs_diff_eq(want, 1e-4),
                    "frame {k} joint {}: rotation",
                    JOINT_NAMES[j]
                );
            }
            if let Some(o) = object {
                let state =
                    ObjectState::from_joint_value(o.primary().joint.kind, seq.object_states[k]);
                let want = Mat4::from(o.world_from_part(o.primary_part, &state));
                let got = ev.world[primary_mesh_node(&doc, o)];
                assert!(got.abs_diff_eq(want, 1e-4), "frame {k}: part\n{got}\nvs\n{want}");
                let base = ev.world[node_index(&doc, "base")];
                assert!(base.abs_diff_eq(Mat4::from(o.world_from_base()), 1e-5));
            }
        }
    }

    #[test]
    fn writes_sample_with_times_and_pelvis_track() {
        let body = shipped_body();
        let (spec, placement, fridge) = placed_object(ObjectCategory::Refrigerator);
        let seq = synthetic_sequence(&body, 12, Some((spec, placement, &fridge)));
        let glb = sequence_to_glb(&body, Some(&fridge), &seq).unwrap();
        // The sample the node test (web/tests/animation.test.mjs) runs through the validator.
        write_sequence_glb(
            repo("target/test-artifacts/animation_sample.glb"),
            &body,
            Some(&fridge),
            &seq,
        )
        .unwrap();
        let single = synthetic_sequence(&body, 1, None);
        write_sequence_glb(
            repo("target/test-artifacts/animation_single_frame.glb"),
            &body,
            None,
            &single,
        )
        .unwrap();

        let doc = GlbDocument::from_slice(&glb, "animation_sample.glb").unwrap();
        let anims: Vec<_> = doc.document().animations().collect();
        assert_eq!(anims.len(), 1);
        assert_eq!(anims[0].name(), Some(ANIMATION_NAME));
        // 52 joint rotations + pelvis translation + the door.
        assert_eq!(anims[0].channels().count(), NUM_JOINTS + 2);
        let pelvis = node_index(&doc, "pelvis");
        for c in anims[0].channels() {
            let s = c.sampler();
            assert_eq!(s.interpolation(), ::gltf::animation::Interpolation::Linear);
            let times = doc.read_scalars(&s.input()).unwrap();
            assert_eq!(times.len(), seq.num_frames());
            assert_eq!(times[0], 0.0);
            let max = times.last().unwrap();
            assert!((max - 11.0 / seq.fps).abs() < 1e-6, "max time {max}");
            if c.target().node().index() == pelvis
                && c.target().property() == ::gltf::animation::Property::Translation
            {
                assert_eq!(doc.read_vec3(&s.output()).unwrap(), seq.root_path());
            }
        }
        check_playback(&body, Some(&fridge), &seq);
    }

    #[test]
    fn random_poses_play_back_as_forward_kinematics() {
        let body = shipped_body();
        let (spec, placement, drawer) = placed_object(ObjectCategory::Drawer);
        check_playback(
            &body,
            Some(&drawer),
            &random_sequence(&body, 5, 7, Some((spec, placement, &drawer))),
        );
        let (spec, placement, closet) = placed_object(ObjectCategory::Closet);
        check_playback(
            &body,
            Some(&closet),
            &random_sequence(&body, 4, 8, Some((spec, placement, &closet))),
        );
        check_playback(&body, None, &random_sequence(&body, 3, 9, None));
    }

    #[test]
    fn export_reads_back_as_the_body_and_the_object_at_rest() {
        let body = shipped_body();
        let (spec, placement, fridge) = placed_object(ObjectCategory::Refrigerator);
        let seq = synthetic_sequence(&body, 4, Some((spec, placement, &fridge)));
        let glb = sequence_to_glb(&body, Some(&fridge), &seq).unwrap();
        let back = Body::from_glb(&glb, "export.glb").unwrap();
        assert_eq!(back.mesh, body.mesh);
        assert_eq!(back.skin, body.skin);
        for (a, b) in back.skeleton.rest_positions.iter().zip(&body.skeleton.rest_positions) {
            assert!(a.abs_diff_eq(*b, 1e-5));
        }
        let object = ArticulatedObject::from_glb(&glb, "export.glb").unwrap();
        let reference =
            ArticulatedObject::from_glb(&fridge.to_glb().unwrap(), "fridge.glb").unwrap();
        assert_eq!(object, reference);
    }

    #[test]
    fn bad_sequences_are_errors() {
        let body = shipped_body();
        let (spec, placement, fridge) = placed_object(ObjectCategory::Refrigerator);
        let good = synthetic_sequence(&body, 6, Some((spec, placement, &fridge)));
        assert!(sequence_to_glb(&body, Some(&fridge), &good).is_ok());
        assert!(
            sequence_to_glb(&body, None, &good).is_ok(),
            "an object-less export of an object sequence"
        );

        let mut s = good.clone();
        s.object_states.pop();
        assert!(sequence_to_glb(&body, Some(&fridge), &s)
            .unwrap_err()
            .to_string()
            .contains("object_states"));
        // The positions writer asks the same question (`MotionSequence::validate_with_object`).
        let positions = crate::export::positions::sequence_positions;
        assert!(positions(&body.skeleton, Some(&fridge), &s)
            .unwrap_err()
            .to_string()
            .contains("object_states"));
        // A sequence made without an object has no states: fine alone, refused with one.
        s.object = None;
        s.object_states.clear();
        assert!(positions(&body.skeleton, None, &s).is_ok());
        assert!(sequence_to_glb(&body, None, &s).is_ok());
        assert!(sequence_to_glb(&body, Some(&fridge), &s)
            .unwrap_err()
            .to_string()
            .contains("an object was given"));
        let mut s = good.clone();
        s.poses[3].rotations[5] = Mat3::from_cols(Vec3::NAN, Vec3::Y, Vec3::Z);
        assert!(sequence_to_glb(&body, Some(&fridge), &s)
            .unwrap_err()
            .to_string()
            .contains("right_knee"));
        let mut s = good.clone();
        s.poses[2].root_translation.x = f32::INFINITY;
        assert!(sequence_to_glb(&body, None, &s).is_err());
        let mut s = good.clone();
        s.object_states[1] = f32::NAN;
        assert!(sequence_to_glb(&body, Some(&fridge), &s).is_err());
        let mut s = good.clone();
        s.poses[1].rotations.pop();
        assert!(sequence_to_glb(&body, None, &s).is_err());
        let mut s = good.clone();
        s.fps = 0.0;
        assert!(sequence_to_glb(&body, None, &s).is_err());
        let mut s = good.clone();
        s.poses.clear();
        assert!(sequence_to_glb(&body, None, &s).is_err());
        // An object handed in for a sequence without states.
        let walk = synthetic_sequence(&body, 6, None);
        assert!(sequence_to_glb(&body, Some(&fridge), &walk).is_err());
        let mut broken = fridge.clone();
        broken.primary_part = 9;
        assert!(sequence_to_glb(&body, Some(&broken), &good).is_err());
    }
}
