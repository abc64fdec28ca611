//! Corpus quality: how human and how physically clean the sequences are, measured the same way
//! for synthetic and imported data, with the numbers docs/data.md reports against its targets
//! (foot skating on stance frames < 1 cm/frame, hand-to-handle distance while grasping < 1 cm,
//! body–object penetration depth < 1 cm, zero joint-limit violations).
//!
//! [`measure`] walks every frame of every sequence once (forward kinematics, joint limits, foot
//! skating, hand–handle distance, locomotion mask) and skins the body on every
//! [`QualityOptions::penetration_frame_stride`]-th frame of object sequences for the penetration
//! check. Reports are additive: [`QualityReport::merge`] combines reports measured on chunks (or
//! threads) into the report of their union, and distributions keep every sample so that merged
//! percentiles are exact, not averaged.
//!
//! Every metric's definition is in the doc comment of its [`QualityReport`] field; lengths are in
//! centimetres unless a name says otherwise.
use std::collections::{BTreeMap, HashMap};

use glam::{Affine3A, Vec2, Vec3};
use serde::ser::SerializeStruct;
use serde::{Serialize, Serializer};

use super::limits::JointLimits;
use super::rig::Rig;
use super::sequence::MotionSequence;
use crate::body::Body;
use crate::error::{Error, Result};
use crate::geometry::{Aabb, Bvh, TriMesh, WindingNumber};
use crate::object::{ArticulatedObject, ObjectState};
use crate::skeleton::forward_kinematics;
use crate::skeleton::joints::{JOINT_NAMES, LEFT_WRIST, NUM_HAND_EFFECTORS};

#[cfg(not(target_arch = "wasm32"))]
use std::time::Instant;
#[cfg(target_arch = "wasm32")]
use web_time::Instant;

/// Settings of [`measure`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct QualityOptions {
    /// Penetration is measured on frames 0, s, 2s, … of each object sequence (s ≥ 1).
    pub penetration_frame_stride: usize,
    /// A measured frame counts as penetrating when its deepest body vertex is deeper than this
    /// (metres).
    pub penetration_threshold_m: f32,
    /// Height of the `*_foot` joint below which the data-only skating metric treats a foot as
    /// on the ground (metres).
    pub skating_height_m: f32,
    /// Worker threads for [`measure`] (0: all cores; always 1 on wasm32).
    pub threads: usize,
    /// The locomotion share's near-object distance (m): the corpus's `near_object_m`, so that
    /// the report counts the frames its labels call locomotion.
    pub near_object_m: f32,
}

impl Default for QualityOptions {
    fn default() -> Self {
        Self {
            penetration_frame_stride: 5,
            penetration_threshold_m: 0.005,
            skating_height_m: 0.05,
            threads: 0,
            near_object_m: super::labels::DEFAULT_NEAR_OBJECT_M,
        }
    }
}

/// A distribution kept as all of its samples, so that merging reports keeps percentiles exact.
/// Serializes as `{n, mean, p50, p95, max}` (0 for an empty distribution).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Dist {
    values: Vec<f32>,
}

impl Dist {
    pub fn push(&mut self, v: f32) {
        self.values.push(v);
    }

    pub fn n(&self) -> usize {
        self.values.len()
    }

    pub fn values(&self) -> &[f32] {
        &self.values
    }

    fn sorted(&self) -> Vec<f32> {
        let mut v = self.values.clone();
        v.sort_by(f32::total_cmp);
        v
    }

    /// Mean (summed in sorted order in f64, so independent of how reports were merged).
    pub fn mean(&self) -> f32 {
        if self.values.is_empty() {
            return 0.0;
        }
        (self.sorted().iter().map(|&v| v as f64).sum::<f64>() / self.values.len() as f64) as f32
    }

    /// Nearest-rank percentile: the smallest sample with at least `q` of the samples at or
    /// below it (`q` in 0..=1).
    pub fn percentile(&self, q: f32) -> f32 {
        let v = self.sorted();
        if v.is_empty() {
            return 0.0;
        }
        let rank = (q.clamp(0.0, 1.0) * v.len() as f32).ceil() as usize;
        v[rank.clamp(1, v.len()) - 1]
    }

    pub fn max(&self) -> f32 {
        self.values.iter().copied().fold(0.0, f32::max)
    }

    pub fn merge(&mut self, other: &Dist) {
        self.values.extend_from_slice(&other.values);
    }
}

impl Serialize for Dist {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let mut st = s.serialize_struct("Dist", 5)?;
        st.serialize_field("n", &self.n())?;
        st.serialize_field("mean", &self.mean())?;
        st.serialize_field("p50", &self.percentile(0.5))?;
        st.serialize_field("p95", &self.percentile(0.95))?;
        st.serialize_field("max", &self.max())?;
        st.end()
    }
}

/// Where a metric is worst: the value, sequence id, frame and what (a leg, hand or joint).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Worst {
    pub value: f32,
    pub sequence: String,
    pub frame: usize,
    pub what: String,
}

fn keep_worst(slot: &mut Option<Worst>, cand: &Option<Worst>) {
    let Some(c) = cand else { return };
    let better = match slot {
        None => true,
        // Ties go to the smaller (sequence, frame) so merged reports do not depend on order.
        Some(w) => {
            c.value > w.value
                || (c.value == w.value && (&c.sequence, c.frame) < (&w.sequence, w.frame))
        }
    };
    if better {
        *slot = Some(c.clone());
    }
}

fn offer(
    slot: &mut Option<Worst>,
    value: f32,
    seq: &str,
    frame: usize,
    what: impl FnOnce() -> String,
) {
    if value > 0.0 && slot.as_ref().is_none_or(|w| value > w.value) {
        *slot = Some(Worst { value, sequence: seq.to_string(), frame, what: what() });
    }
}

/// Sequences, frames and hours of one slice of the corpus.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Counts {
    pub sequences: usize,
    pub frames: usize,
    pub hours: f64,
    /// `frames` over all frames of the report.
    pub frame_share: f64,
}

impl Counts {
    fn add(&mut self, o: &Counts) {
        self.sequences += o.sequences;
        self.frames += o.frames;
        self.hours += o.hours;
    }
}

/// Quality numbers of a set of sequences. Distances in cm; per-frame displacements in cm/frame
/// (at the sequence's own frame rate, 30 fps for GIRAF).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct QualityReport {
    /// The options the report was measured with.
    pub options: QualityOptions,
    pub sequences: usize,
    pub frames: usize,
    pub hours: f64,
    /// Per [`super::Action`] name.
    pub by_action: BTreeMap<String, Counts>,
    /// Per [`super::HandUse`] name.
    pub by_hands: BTreeMap<String, Counts>,
    /// Per object category ([`super::ObjectSpec::category`]; `"none"` without an object).
    pub by_category: BTreeMap<String, Counts>,
    /// Frames on which every joint is farther than [`QualityOptions::near_object_m`] from the object's
    /// base and primary-part surfaces (the `super::labels` locomotion mask), plus every frame of
    /// sequences without an object.
    pub locomotion_frames: usize,
    /// The other frames (some joint within that distance of the object).
    pub interaction_frames: usize,
    pub locomotion_share: f64,

    /// Foot skating on the generator's stance frames (cm/frame). One sample per leg and frame i
    /// with `foot_contact[i-1][leg]` and `foot_contact[i][leg]`: the horizontal (xz) displacement
    /// from frame i-1 to i of the foot's contact point, which is the ball (the `*_foot` joint) or
    /// the heel (ankle + ankle world rotation · `rig.legs[leg].heel_from_ankle`), whichever is
    /// lower on frame i *relative to its height with the foot flat on the floor* (ball: ankle
    /// height + `ball_from_ankle.y`, heel: 0). The generator rolls a planted foot about the heel
    /// at strike and about the ball at toe-off, so the lower of the two is the one that must not
    /// move. (Comparing raw heights instead would pick the heel during the first ~2 cm of heel
    /// rise, because the ball joint sits above the sole, and read its ~2 mm/frame arc as skating.)
    pub skating_stance_cm: Dist,
    pub skating_stance_worst: Option<Worst>,
    /// Data-only foot skating (cm/frame), as in the motion-generation literature and usable on
    /// data without contact flags: one sample per leg and frame i on which the `*_foot` joint is
    /// below `skating_height_m` (world y, floor at 0) on frames i-1 and i; the horizontal
    /// displacement of that joint from i-1 to i.
    pub skating_low_foot_cm: Dist,

    /// Hand-to-handle distance while grasping (cm). One sample per frame i and hand h with
    /// `hand_contact[i][h]`: the distance from the nearest of hand h's six effectors (wrist and
    /// five fingertips, `JointTransforms::hand_effectors`) to the handle triangles of the primary
    /// part (`Part::handle_mesh`) at frame i's object state. Exact (BVH) distance, computed in
    /// the part's rest frame and multiplied by the placement scale.
    pub hand_handle_cm: Dist,
    pub hand_handle_worst: Option<Worst>,
    /// The same to the whole primary-part surface (handle included).
    pub hand_part_cm: Dist,
    /// Grasp frames that could not be measured against a handle (the part has no handle
    /// triangles, or the sequence has no object); they are absent from `hand_handle_cm`.
    pub grasp_frames_without_handle: usize,

    /// Body–object penetration depth (cm). One sample per measured frame (every
    /// `penetration_frame_stride`-th frame of each object sequence, from frame 0): the largest
    /// depth over the skinned body's vertices (`Body::posed_vertices`), where a vertex's depth is
    /// its exact distance to the surface of a mesh it is inside — the base, or any part at that
    /// frame's state (non-primary parts closed) — and 0 if it is inside none. Each mesh is
    /// queried in its own frame (base frame, part rest frame) and distances are multiplied by
    /// the placement scale. Inside is decided exactly by the generalized winding number
    /// (`|w| ≥ 0.5`), per welded connected piece of the mesh (catalog meshes are unions of
    /// closed pieces; a mesh with an unclosed piece is tested whole), so a point is inside a
    /// mesh iff it is inside one of its pieces. Every vertex inside a mesh's bounding box is
    /// classified, so deep penetration (more than 5 cm) is found too. Frames on which a
    /// conservative bound of the skinned body's box (joint box grown by the largest
    /// vertex-to-influencing-joint rest distance) misses the object's box are exactly 0 and are
    /// not skinned. Where pieces touch (a handle standoff on a door), the shared face counts as
    /// surface, so depth there is measured to it.
    pub penetration_depth_cm: Dist,
    /// Where the deepest vertex was: its dominant skin joint, vertex index and mesh.
    pub penetration_worst: Option<Worst>,
    /// The same per-frame max depth over body vertices only: vertices whose largest skin weight
    /// is not on a wrist or finger joint (so hands closing on a handle do not count).
    pub penetration_body_depth_cm: Dist,
    /// Penetrating frames by cause: "<object> <motion phase> <dominant joint of the deepest
    /// vertex> in the <base|part>" → count (to find what to fix).
    #[serde(default)]
    pub penetration_causes: std::collections::BTreeMap<String, usize>,
    /// The same for the deepest non-hand vertex, on frames where it exceeds the threshold.
    #[serde(default)]
    pub penetration_body_causes: std::collections::BTreeMap<String, usize>,
    /// Measured frames whose max depth exceeds `options.penetration_threshold_m`.
    pub penetrating_frames: usize,
    /// `penetrating_frames` / measured frames.
    pub penetration_frequency: f64,
    /// Vertices deeper than the threshold, summed over penetrating frames.
    pub penetrating_vertices: usize,
    /// `penetrating_vertices` / `penetrating_frames`.
    pub penetrating_vertices_per_frame: f64,
    /// Measured frames that needed skinning (the rest were culled by the box bound).
    pub penetration_frames_skinned: usize,

    /// Joint-limit violations: the number of (frame, joint) pairs for which
    /// `JointLimits::violations` reports the joint (more than `VIOLATION_TOLERANCE_RAD` outside
    /// its swing–twist ranges), over every frame.
    pub limit_violations: usize,
    /// Frames with at least one violation.
    pub limit_violation_frames: usize,
    /// The largest excess in degrees, with the joint's name.
    pub limit_worst: Option<Worst>,

    /// The generator's own IK errors, parsed from `provenance.detail` (`max_leg_error_m=…`,
    /// `max_hand_error_m=…`), one sample per sequence that records them, in cm.
    pub ik_leg_error_cm: Dist,
    pub ik_hand_error_cm: Dist,

    /// Wall time of [`measure`] in seconds (merged reports add their times).
    pub measure_secs: f64,
}

/// Per-body constants of the penetration bound.
struct BodyBound {
    /// Largest rest distance from a vertex to a joint that influences it, plus slack for skin
    /// weights that sum to 1 only within 1e-3 (see [`bound_margin`]).
    max_reach: f32,
    max_weight_error: f32,
}

fn body_bound(body: &Body) -> BodyBound {
    let rest = &body.skeleton.rest_positions;
    let mut max_reach: f32 = 0.0;
    let mut max_weight_error: f32 = 0.0;
    for (v, (js, ws)) in
        body.mesh.positions.iter().zip(body.skin.joints.iter().zip(&body.skin.weights))
    {
        for k in 0..4 {
            if ws[k] != 0.0 {
                max_reach = max_reach.max(v.distance(rest[js[k] as usize]));
            }
        }
        max_weight_error = max_weight_error.max((ws.iter().sum::<f32>() - 1.0).abs());
    }
    BodyBound { max_reach, max_weight_error }
}

/// Every skinned vertex `Σ w_k (p_k + R_k (v − r_k))` lies within `max_reach` of the box of
/// joint positions when the weights sum to 1; with `|Σ w − 1| ≤ δ` it moves by at most
/// `δ (|c| + max_reach)` more.
fn bound_margin(b: &BodyBound, joints: &[Vec3]) -> f32 {
    let far = joints.iter().map(|p| p.length()).fold(0.0, f32::max);
    b.max_reach + b.max_weight_error * (far + b.max_reach) + 1e-3
}

fn boxes_overlap(a: &Aabb, b: &Aabb) -> bool {
    a.min.cmple(b.max).all() && b.min.cmple(a.max).all()
}

fn transformed_box(b: &Aabb, m: &Affine3A) -> Aabb {
    Aabb::from_points((0..8).map(|i| {
        m.transform_point3(Vec3::new(
            if i & 1 == 0 { b.min.x } else { b.max.x },
            if i & 2 == 0 { b.min.y } else { b.max.y },
            if i & 4 == 0 { b.min.z } else { b.max.z },
        ))
    }))
}

/// One closed mesh for inside tests, in its own frame (base or part rest frame): the BVH of the
/// whole mesh for distances, and its welded connected pieces, each with its box and winding
/// number, so that a point is classified only against the pieces whose box holds it.
struct Solid {
    bvh: Bvh,
    pieces: Vec<(Aabb, WindingNumber)>,
}

impl Solid {
    fn new(mesh: &TriMesh) -> Result<Self> {
        let bvh = Bvh::build(mesh)?;
        let pieces = closed_pieces(mesh)
            .into_iter()
            .map(|m| {
                Ok((
                    Aabb::from_points(
                        m.triangles.iter().flatten().map(|&i| m.positions[i as usize]),
                    ),
                    WindingNumber::new(&m)?,
                ))
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Self { bvh, pieces })
    }

    /// Depth of `p` (mesh frame, mesh units): its distance to the surface if it is inside, else 0.
    fn depth(&self, p: Vec3) -> f32 {
        if !self.bvh.bounds().contains(p) {
            return 0.0;
        }
        if self.pieces.iter().any(|(b, w)| b.contains(p) && w.is_inside(p)) {
            self.bvh.distance(p)
        } else {
            0.0
        }
    }
}

/// The connected pieces of `mesh` (vertices welded by exact position) if every piece is closed
/// (each undirected edge used equally often in both directions), else the whole mesh as one
/// piece: a union of closed pieces is inside exactly where one of its pieces is, an unclosed
/// mesh is left to the whole-mesh winding number.
fn closed_pieces(mesh: &TriMesh) -> Vec<TriMesh> {
    let mut ids: HashMap<[u32; 3], u32> = HashMap::new();
    let weld: Vec<u32> = mesh
        .positions
        .iter()
        .map(|p| {
            let n = ids.len() as u32;
            *ids.entry((*p + Vec3::ZERO).to_array().map(f32::to_bits)).or_insert(n)
        })
        .collect();
    let mut parent: Vec<u32> = (0..ids.len() as u32).collect();
    fn root(parent: &mut [u32], mut a: u32) -> u32 {
        while parent[a as usize] != a {
            parent[a as usize] = parent[parent[a as usize] as usize];
            a = parent[a as usize];
        }
        a
    }
    for t in &mesh.triangles {
        let r0 = root(&mut parent, weld[t[0] as usize]);
        for k in 1..3 {
            let r = root(&mut parent, weld[t[k] as usize]);
            parent[r as usize] = r0;
        }
    }
    let mut groups: BTreeMap<u32, Vec<[u32; 3]>> = BTreeMap::new();
    for t in &mesh.triangles {
        groups.entry(root(&mut parent, weld[t[0] as usize])).or_default().push(*t);
    }
    let closed = groups.values().all(|tris| {
        let mut count: HashMap<(u32, u32), i32> = HashMap::new();
        for t in tris {
            for k in 0..3 {
                let (a, b) = (weld[t[k] as usize], weld[t[(k + 1) % 3] as usize]);
                *count.entry((a.min(b), a.max(b))).or_default() += if a < b { 1 } else { -1 };
            }
        }
        count.values().all(|&c| c == 0)
    });
    if !closed || groups.len() == 1 {
        return vec![mesh.clone()];
    }
    groups.into_values().map(|tris| TriMesh::new(mesh.positions.clone(), tris)).collect()
}

/// The object's geometry for one sequence (built once per sequence).
struct ObjectGeometry<'a> {
    object: &'a ArticulatedObject,
    /// Base in the base frame.
    base: Solid,
    /// One per part, in the part's rest frame.
    parts: Vec<Solid>,
    handle: Option<Bvh>,
}

impl<'a> ObjectGeometry<'a> {
    fn new(object: &'a ArticulatedObject) -> Result<Self> {
        let base = Solid::new(&object.base)?;
        let parts = object.parts.iter().map(|p| Solid::new(&p.mesh)).collect::<Result<Vec<_>>>()?;
        let primary = object.primary();
        let handle = if primary.handle_triangles > 0 {
            Some(Bvh::build(&primary.handle_mesh())?)
        } else {
            None
        };
        Ok(Self { object, base, parts, handle })
    }
}

/// Whether a body vertex belongs to a hand: its largest skin weight is on a wrist or finger.
fn hand_vertices(body: &Body) -> Vec<bool> {
    body.skin
        .joints
        .iter()
        .zip(&body.skin.weights)
        .map(|(js, ws)| {
            let k = (0..4).max_by(|&a, &b| ws[a].total_cmp(&ws[b])).unwrap_or(0);
            js[k] as usize >= LEFT_WRIST
        })
        .collect()
}

fn dominant_joint(body: &Body, v: usize) -> &'static str {
    let (js, ws) = (&body.skin.joints[v], &body.skin.weights[v]);
    let k = (0..4).max_by(|&a, &b| ws[a].total_cmp(&ws[b])).unwrap_or(0);
    JOINT_NAMES[js[k] as usize]
}

fn parse_detail(detail: &str, key: &str) -> Option<f32> {
    detail
        .split_whitespace()
        .find_map(|t| t.strip_prefix(key)?.strip_prefix('=')?.parse::<f32>().ok())
        .filter(|v| v.is_finite())
}

fn horizontal(a: Vec3, b: Vec3) -> f32 {
    Vec2::new(b.x - a.x, b.z - a.z).length()
}

/// What every sequence of a [`measure`] run is measured against: the body, its rig, bound and
/// hand vertices (computed once per run), the joint limits and the options.
#[derive(Clone, Copy)]
struct Measurer<'a> {
    body: &'a Body,
    rig: &'a Rig,
    bound: &'a BodyBound,
    hand_vertex: &'a [bool],
    limits: &'a JointLimits,
    opts: &'a QualityOptions,
}

/// Measures one sequence.
fn measure_one(
    m: Measurer,
    seq: &MotionSequence,
    object: Option<&ArticulatedObject>,
) -> Result<QualityReport> {
    let Measurer { body, rig, bound, hand_vertex, limits, opts } = m;
    seq.validate()?;
    let built;
    let object = match (&seq.object, object) {
        (None, None) => None,
        (None, Some(_)) => {
            return Err(Error::invalid(format!(
                "sequence {:?} has no object but one was given",
                seq.id
            )))
        }
        (Some((_, placement)), Some(o)) => {
            if o.placement != *placement {
                return Err(Error::invalid(format!("sequence {:?}: object placement {:?} differs from the sequence's {placement:?}", seq.id, o.placement)));
            }
            Some(o)
        }
        (Some(_), None) => {
            built = seq.catalog_object()?.expect("the sequence has an object");
            Some(&built)
        }
    };
    let stride = opts.penetration_frame_stride.max(1);
    let skel = &rig.skeleton;
    let n = seq.num_frames();
    let mut r = QualityReport {
        options: *opts,
        sequences: 1,
        frames: n,
        hours: seq.duration_secs() as f64 / 3600.0,
        ..Default::default()
    };
    let counts = Counts { sequences: 1, frames: n, hours: r.hours, frame_share: 0.0 };
    r.by_action.insert(seq.action.name().into(), counts.clone());
    r.by_hands.insert(seq.hands.name().into(), counts.clone());
    let category =
        seq.object.as_ref().map(|(s, _)| s.category().to_string()).unwrap_or_else(|| "none".into());
    r.by_category.insert(category, counts);
    if let Some(v) = parse_detail(&seq.provenance.detail, "max_leg_error_m") {
        r.ik_leg_error_cm.push(v * 100.0);
    }
    if let Some(v) = parse_detail(&seq.provenance.detail, "max_hand_error_m") {
        r.ik_hand_error_cm.push(v * 100.0);
    }

    let geo = object.map(ObjectGeometry::new).transpose()?;
    let threshold = opts.penetration_threshold_m;
    let flat_height = [0, 1].map(|l| {
        let leg = &rig.legs[l];
        (leg.ankle_height + leg.ball_from_ankle.y, leg.ankle_height + leg.heel_from_ankle.y)
    });
    // Per leg, previous frame's (ball, heel) world positions.
    let mut prev_feet: Option<[(Vec3, Vec3); 2]> = None;
    for (i, pose) in seq.poses.iter().enumerate() {
        let fk = forward_kinematics(skel, pose);
        let pos = fk.positions();

        // Joint limits.
        let v = limits.violations(pose);
        if !v.is_empty() {
            r.limit_violations += v.len();
            r.limit_violation_frames += 1;
            for (jt, rad) in v {
                offer(&mut r.limit_worst, rad.to_degrees(), &seq.id, i, || {
                    JOINT_NAMES[jt].to_string()
                });
            }
        }

        // Foot skating.
        let feet = [0, 1].map(|l| {
            let leg = &rig.legs[l];
            let ball = pos[leg.toe];
            let heel = fk.world_from_joint[leg.ankle].transform_point3(leg.heel_from_ankle);
            (ball, heel)
        });
        if let Some(prev) = prev_feet {
            for l in 0..2 {
                let (ball, heel) = feet[l];
                let (pball, pheel) = prev[l];
                if seq.foot_contact[i - 1][l] && seq.foot_contact[i][l] {
                    let (ball_flat, heel_flat) = flat_height[l];
                    let use_ball = ball.y - ball_flat <= heel.y - heel_flat;
                    let d =
                        if use_ball { horizontal(pball, ball) } else { horizontal(pheel, heel) }
                            * 100.0;
                    r.skating_stance_cm.push(d);
                    offer(&mut r.skating_stance_worst, d, &seq.id, i, || {
                        format!(
                            "{} {}",
                            ["left", "right"][l],
                            if use_ball { "ball" } else { "heel" }
                        )
                    });
                }
                if ball.y < opts.skating_height_m && pball.y < opts.skating_height_m {
                    r.skating_low_foot_cm.push(horizontal(pball, ball) * 100.0);
                }
            }
        }
        prev_feet = Some(feet);

        let Some(g) = &geo else {
            r.locomotion_frames += 1;
            r.grasp_frames_without_handle += seq.hand_contact[i].iter().filter(|c| **c).count();
            continue;
        };
        let obj = g.object;
        let scale = obj.placement.scale;
        let state = ObjectState::from_joint_value(obj.primary().joint.kind, seq.object_states[i]);
        let world_from_part: Vec<Affine3A> =
            (0..obj.parts.len()).map(|k| obj.world_from_part(k, &state)).collect();
        let part_from_world: Vec<Affine3A> = world_from_part.iter().map(|m| m.inverse()).collect();
        let pp = obj.primary_part;
        let primary_bvh = &g.parts[pp].bvh;

        // Locomotion mask (labels.rs semantics: base and primary part).
        let base_from_world = obj.world_from_base().inverse();
        let near = pos.iter().any(|&p| {
            g.base
                .bvh
                .closest_point_within(
                    base_from_world.transform_point3(p),
                    opts.near_object_m / scale,
                )
                .is_some()
                || primary_bvh
                    .closest_point_within(
                        part_from_world[pp].transform_point3(p),
                        opts.near_object_m / scale,
                    )
                    .is_some()
        });
        if near {
            r.interaction_frames += 1;
        } else {
            r.locomotion_frames += 1;
        }

        // Hand to handle while grasping.
        if seq.hand_contact[i].iter().any(|c| *c) {
            let eff = fk.hand_effectors(skel);
            let per_hand = NUM_HAND_EFFECTORS / 2;
            for h in 0..2 {
                if !seq.hand_contact[i][h] {
                    continue;
                }
                let local: Vec<Vec3> = eff[h * per_hand..(h + 1) * per_hand]
                    .iter()
                    .map(|&p| part_from_world[pp].transform_point3(p))
                    .collect();
                let nearest = |bvh: &Bvh| {
                    local.iter().map(|&p| bvh.distance(p)).fold(f32::INFINITY, f32::min)
                        * scale
                        * 100.0
                };
                r.hand_part_cm.push(nearest(primary_bvh));
                match &g.handle {
                    Some(hb) => {
                        let d = nearest(hb);
                        r.hand_handle_cm.push(d);
                        offer(&mut r.hand_handle_worst, d, &seq.id, i, || {
                            ["left", "right"][h].to_string()
                        });
                    }
                    None => r.grasp_frames_without_handle += 1,
                }
            }
        }

        // Penetration.
        if i % stride != 0 {
            continue;
        }
        let world_from_base = obj.world_from_base();
        let object_box = g
            .parts
            .iter()
            .zip(&world_from_part)
            .fold(transformed_box(&g.base.bvh.bounds(), &world_from_base), |b, (s, m)| {
                b.union(transformed_box(&s.bvh.bounds(), m))
            });
        let margin = bound_margin(bound, &pos);
        let joints_box = Aabb::from_points(pos.iter().copied());
        let body_box =
            Aabb::new(joints_box.min - Vec3::splat(margin), joints_box.max + Vec3::splat(margin));
        let (mut frame_max, mut frame_body_max): (f32, f32) = (0.0, 0.0);
        let mut deepest: Option<(usize, &str)> = None;
        let mut deepest_body: Option<(usize, &str)> = None;
        let mut deep_vertices = 0usize;
        if boxes_overlap(&body_box, &object_box) {
            r.penetration_frames_skinned += 1;
            for (vi, v) in body.posed_vertices(pose).into_iter().enumerate() {
                let mut depth = g.base.depth(base_from_world.transform_point3(v)) * scale;
                let mut mesh = "base";
                for (k, solid) in g.parts.iter().enumerate() {
                    let d = solid.depth(part_from_world[k].transform_point3(v)) * scale;
                    if d > depth {
                        (depth, mesh) = (d, "part");
                    }
                }
                if depth > frame_max {
                    frame_max = depth;
                    deepest = Some((vi, mesh));
                }
                if !hand_vertex[vi] && depth > frame_body_max {
                    frame_body_max = depth;
                    deepest_body = Some((vi, mesh));
                }
                deep_vertices += (depth > threshold) as usize;
            }
        }
        r.penetration_depth_cm.push(frame_max * 100.0);
        r.penetration_body_depth_cm.push(frame_body_max * 100.0);
        if let Some((vi, mesh)) = deepest {
            offer(&mut r.penetration_worst, frame_max * 100.0, &seq.id, i, || {
                format!("{} vertex {vi} in the {mesh}", dominant_joint(body, vi))
            });
        }
        if frame_body_max > threshold {
            if let Some((vi, mesh)) = deepest_body {
                let phase = seq
                    .segments
                    .iter()
                    .find(|g| g.start <= i && i < g.end)
                    .map(|g| g.label.as_str())
                    .unwrap_or("-");
                let cat =
                    seq.object.as_ref().map(|o| o.0.category().to_string()).unwrap_or_default();
                *r.penetration_body_causes
                    .entry(format!("{cat} {phase} {} in the {mesh}", dominant_joint(body, vi)))
                    .or_default() += 1;
            }
        }
        if frame_max > threshold {
            if let Some((vi, mesh)) = deepest {
                let phase = seq
                    .segments
                    .iter()
                    .find(|g| g.start <= i && i < g.end)
                    .map(|g| g.label.as_str())
                    .unwrap_or("-");
                let cat =
                    seq.object.as_ref().map(|o| o.0.category().to_string()).unwrap_or_default();
                *r.penetration_causes
                    .entry(format!("{cat} {phase} {} in the {mesh}", dominant_joint(body, vi)))
                    .or_default() += 1;
            }
            r.penetrating_frames += 1;
            r.penetrating_vertices += deep_vertices;
        }
    }
    r.refresh();
    Ok(r)
}

/// Measures every sequence of `items` (each with its object, or `None`: no object, or a catalog
/// object rebuilt from the sequence). Runs `opts.threads` workers over interleaved sequences and
/// merges their reports. Errors on an invalid sequence, or an object given for a sequence
/// without one.
pub fn measure(
    body: &Body,
    limits: &JointLimits,
    items: &[(MotionSequence, Option<ArticulatedObject>)],
    opts: &QualityOptions,
) -> Result<QualityReport> {
    let t0 = Instant::now();
    let rig = Rig::new(&body.skeleton);
    let bound = body_bound(body);
    let hand_vertex = hand_vertices(body);
    let measurer =
        Measurer { body, rig: &rig, bound: &bound, hand_vertex: &hand_vertex, limits, opts };
    let run = |worker: usize, workers: usize| -> Result<QualityReport> {
        let mut r = QualityReport { options: *opts, ..Default::default() };
        for (seq, obj) in items.iter().skip(worker).step_by(workers) {
            r.merge(&measure_one(measurer, seq, obj.as_ref())?);
        }
        Ok(r)
    };
    let workers = if cfg!(target_arch = "wasm32") {
        1
    } else if opts.threads == 0 {
        std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)
    } else {
        opts.threads
    }
    .clamp(1, items.len().max(1));
    let mut report = if workers == 1 {
        run(0, 1)?
    } else {
        let parts: Vec<Result<QualityReport>> = std::thread::scope(|s| {
            let handles: Vec<_> = (0..workers).map(|w| s.spawn(move || run(w, workers))).collect();
            handles.into_iter().map(|h| h.join().expect("quality worker panicked")).collect()
        });
        let mut report = QualityReport { options: *opts, ..Default::default() };
        for p in parts {
            report.merge(&p?);
        }
        report
    };
    report.measure_secs = t0.elapsed().as_secs_f64();
    Ok(report)
}

impl QualityReport {
    /// Adds `other` (measured with the same options) into `self`: the report of both sets of
    /// sequences. Distributions concatenate, so percentiles stay exact.
    pub fn merge(&mut self, other: &QualityReport) {
        if self.sequences == 0 {
            self.options = other.options;
        }
        debug_assert!(
            other.sequences == 0 || self.options == other.options,
            "merging reports measured with different options"
        );
        self.sequences += other.sequences;
        self.frames += other.frames;
        self.hours += other.hours;
        for (mine, theirs) in [
            (&mut self.by_action, &other.by_action),
            (&mut self.by_hands, &other.by_hands),
            (&mut self.by_category, &other.by_category),
        ] {
            for (k, c) in theirs {
                mine.entry(k.clone()).or_default().add(c);
            }
        }
        self.locomotion_frames += other.locomotion_frames;
        self.interaction_frames += other.interaction_frames;
        self.skating_stance_cm.merge(&other.skating_stance_cm);
        keep_worst(&mut self.skating_stance_worst, &other.skating_stance_worst);
        self.skating_low_foot_cm.merge(&other.skating_low_foot_cm);
        self.hand_handle_cm.merge(&other.hand_handle_cm);
        keep_worst(&mut self.hand_handle_worst, &other.hand_handle_worst);
        self.hand_part_cm.merge(&other.hand_part_cm);
        self.grasp_frames_without_handle += other.grasp_frames_without_handle;
        self.penetration_depth_cm.merge(&other.penetration_depth_cm);
        for (k, v) in &other.penetration_causes {
            *self.penetration_causes.entry(k.clone()).or_default() += v;
        }
        for (k, v) in &other.penetration_body_causes {
            *self.penetration_body_causes.entry(k.clone()).or_default() += v;
        }
        self.penetration_body_depth_cm.merge(&other.penetration_body_depth_cm);
        keep_worst(&mut self.penetration_worst, &other.penetration_worst);
        self.penetrating_frames += other.penetrating_frames;
        self.penetrating_vertices += other.penetrating_vertices;
        self.penetration_frames_skinned += other.penetration_frames_skinned;
        self.limit_violations += other.limit_violations;
        self.limit_violation_frames += other.limit_violation_frames;
        keep_worst(&mut self.limit_worst, &other.limit_worst);
        self.ik_leg_error_cm.merge(&other.ik_leg_error_cm);
        self.ik_hand_error_cm.merge(&other.ik_hand_error_cm);
        self.measure_secs += other.measure_secs;
        self.refresh();
    }

    /// Recomputes the derived shares and frequencies.
    fn refresh(&mut self) {
        let frames = self.frames.max(1) as f64;
        for map in [&mut self.by_action, &mut self.by_hands, &mut self.by_category] {
            for c in map.values_mut() {
                c.frame_share = c.frames as f64 / frames;
            }
        }
        self.locomotion_share = self.locomotion_frames as f64 / frames;
        self.penetration_frequency =
            self.penetrating_frames as f64 / self.penetration_depth_cm.n().max(1) as f64;
        self.penetrating_vertices_per_frame =
            self.penetrating_vertices as f64 / self.penetrating_frames.max(1) as f64;
    }

    /// A Markdown summary for docs/data.md: the metrics against their targets, then the shares.
    pub fn to_markdown(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let o = &self.options;
        let _ = writeln!(s, "{} sequences, {} frames, {:.2} h; {} locomotion frames ({:.1}%: every joint > {} m from the object, or no object), {} interaction frames.\n",
            self.sequences, self.frames, self.hours, self.locomotion_frames, 100.0 * self.locomotion_share, o.near_object_m, self.interaction_frames);
        let _ = writeln!(s, "| metric | n | mean | p95 | max | target | p95 meets target |");
        let _ = writeln!(s, "|---|---:|---:|---:|---:|---|---|");
        let row = |s: &mut String, name: &str, d: &Dist, unit: &str, target: Option<f32>| {
            let ok = match target {
                Some(t) if d.n() > 0 => {
                    if d.percentile(0.95) < t {
                        "yes"
                    } else {
                        "**no**"
                    }
                }
                Some(_) => "n/a",
                None => "",
            };
            let t = target.map(|t| format!("< {t} {unit}")).unwrap_or_default();
            let _ = writeln!(
                s,
                "| {name} | {} | {:.3} | {:.3} | {:.3} | {t} | {ok} |",
                d.n(),
                d.mean(),
                d.percentile(0.95),
                d.max()
            );
        };
        row(
            &mut s,
            "foot skating, stance frames (ball or heel contact point), cm/frame",
            &self.skating_stance_cm,
            "cm/frame",
            Some(1.0),
        );
        row(
            &mut s,
            &format!(
                "foot skating, foot joint below {:.0} cm (data-only), cm/frame",
                o.skating_height_m * 100.0
            ),
            &self.skating_low_foot_cm,
            "cm/frame",
            None,
        );
        row(
            &mut s,
            "hand-to-handle distance while grasping, cm",
            &self.hand_handle_cm,
            "cm",
            Some(1.0),
        );
        row(&mut s, "hand-to-part distance while grasping, cm", &self.hand_part_cm, "cm", None);
        row(
            &mut s,
            &format!(
                "penetration depth, max per frame (frame stride {}), cm",
                o.penetration_frame_stride
            ),
            &self.penetration_depth_cm,
            "cm",
            Some(1.0),
        );
        row(
            &mut s,
            "penetration depth, body without hands, max per frame, cm",
            &self.penetration_body_depth_cm,
            "cm",
            None,
        );
        row(&mut s, "generator leg IK error per sequence, cm", &self.ik_leg_error_cm, "cm", None);
        row(&mut s, "generator hand IK error per sequence, cm", &self.ik_hand_error_cm, "cm", None);
        let _ = writeln!(s);
        let _ = writeln!(s, "- Penetrating frames (max depth > {:.1} cm): {} of {} measured ({:.1}%), {:.1} vertices deeper than the threshold per penetrating frame; {} frames skinned, the rest culled by the body-box bound.",
            o.penetration_threshold_m * 100.0, self.penetrating_frames, self.penetration_depth_cm.n(), 100.0 * self.penetration_frequency, self.penetrating_vertices_per_frame, self.penetration_frames_skinned);
        let worst = |w: &Option<Worst>, unit: &str| {
            w.as_ref()
                .map(|w| {
                    format!("{:.2} {unit} ({}, frame {}, {})", w.value, w.sequence, w.frame, w.what)
                })
                .unwrap_or_else(|| "none".into())
        };
        let _ = writeln!(
            s,
            "- Joint-limit violations: {} (frame, joint) pairs on {} frames (target 0); worst {}.",
            self.limit_violations,
            self.limit_violation_frames,
            worst(&self.limit_worst, "°")
        );
        let _ = writeln!(
            s,
            "- Worst stance skating {}; worst hand–handle {}; worst penetration {}.",
            worst(&self.skating_stance_worst, "cm"),
            worst(&self.hand_handle_worst, "cm"),
            worst(&self.penetration_worst, "cm")
        );
        if !self.penetration_causes.is_empty() {
            let mut causes: Vec<_> = self.penetration_causes.iter().collect();
            causes.sort_by(|a, b| b.1.cmp(a.1).then(a.0.cmp(b.0)));
            let top: Vec<String> =
                causes.iter().take(10).map(|(k, v)| format!("{k} ({v})")).collect();
            let _ = writeln!(s, "- Most frequent penetration causes (object, phase, deepest vertex's joint, mesh): {}.", top.join("; "));
        }
        if !self.penetration_body_causes.is_empty() {
            let mut causes: Vec<_> = self.penetration_body_causes.iter().collect();
            causes.sort_by(|a, b| b.1.cmp(a.1).then(a.0.cmp(b.0)));
            let top: Vec<String> =
                causes.iter().take(10).map(|(k, v)| format!("{k} ({v})")).collect();
            let _ = writeln!(
                s,
                "- Most frequent body (non-hand) penetration causes: {}.",
                top.join("; ")
            );
        }
        if self.grasp_frames_without_handle > 0 {
            let _ = writeln!(
                s,
                "- {} grasp hand-frames had no handle to measure against.",
                self.grasp_frames_without_handle
            );
        }
        let _ = writeln!(s, "- Measured in {:.1} s.\n", self.measure_secs);
        for (title, map) in
            [("action", &self.by_action), ("hands", &self.by_hands), ("object", &self.by_category)]
        {
            let _ = writeln!(s, "| {title} | sequences | frames | hours | share of frames |");
            let _ = writeln!(s, "|---|---:|---:|---:|---:|");
            for (k, c) in map {
                let _ = writeln!(
                    s,
                    "| {k} | {} | {} | {:.3} | {:.1}% |",
                    c.sequences,
                    c.frames,
                    c.hours,
                    100.0 * c.frame_share
                );
            }
            let _ = writeln!(s);
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::limits::JointAngles;
    use crate::data::rig::j;
    use crate::data::sequence::{Action, HandUse, ObjectSpec, Provenance, Segment, FPS};
    use crate::data::synth::{sample_interaction, sample_locomotion, Split};
    use crate::object::{CatalogParams, ObjectCategory, Placement};
    use crate::skeleton::Pose;

    fn body() -> Body {
        Body::from_glb(
            &std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/body.glb")).unwrap(),
            "body",
        )
        .unwrap()
    }

    fn opts() -> QualityOptions {
        QualityOptions { penetration_frame_stride: 1, threads: 1, ..Default::default() }
    }

    /// A sequence of `poses` with every foot flagged planted and the given grasp flags.
    fn seq(
        poses: Vec<Pose>,
        object: Option<(ObjectCategory, Placement)>,
        states: Vec<f32>,
        hands: Vec<[bool; 2]>,
    ) -> MotionSequence {
        let n = poses.len();
        MotionSequence {
            id: "t".into(),
            fps: FPS,
            poses,
            object: object.map(|(c, p)| (ObjectSpec::catalog(c, CatalogParams::default_for(c)), p)),
            object_states: states,
            text: String::new(),
            action: if object.is_some() { Action::Open } else { Action::Locomotion },
            hands: if object.is_some() { HandUse::Left } else { HandUse::None },
            hand_contact: hands,
            foot_contact: vec![[true; 2]; n],
            segments: vec![Segment { start: 0, end: n, label: "x".into() }],
            provenance: Provenance {
                generator: "test".into(),
                seed: 0,
                parent: None,
                detail: String::new(),
            },
        }
    }

    fn object(cat: ObjectCategory, placement: Placement) -> ArticulatedObject {
        let mut o = ArticulatedObject::catalog(cat);
        o.placement = placement;
        o
    }

    #[test]
    fn dist_percentiles_and_merge() {
        let mut a = Dist::default();
        for v in 1..=100 {
            a.push(v as f32);
        }
        assert_eq!(
            (a.percentile(0.95), a.percentile(0.5), a.max(), a.mean()),
            (95.0, 50.0, 100.0, 50.5)
        );
        let mut b = Dist::default();
        b.push(1000.0);
        a.merge(&b);
        assert_eq!((a.n(), a.max()), (101, 1000.0));
        let j = serde_json::to_value(&a).unwrap();
        assert_eq!(j["n"], 101);
    }

    #[test]
    fn sliding_foot_reads_its_slide_and_static_pose_reads_zero() {
        let body = body();
        let rig = Rig::new(&body.skeleton);
        let limits = JointLimits::new(&rig);
        let rest = body.skeleton.rest_pose();
        let slide: Vec<Pose> = (0..10)
            .map(|i| Pose {
                root_translation: rest.root_translation + Vec3::X * 0.02 * i as f32,
                ..rest.clone()
            })
            .collect();
        let r = measure(
            &body,
            &limits,
            &[(seq(slide, None, vec![], vec![[false; 2]; 10]), None)],
            &opts(),
        )
        .unwrap();
        assert_eq!(r.skating_stance_cm.n(), 18);
        assert!(
            (r.skating_stance_cm.mean() - 2.0).abs() < 1e-3
                && (r.skating_stance_cm.max() - 2.0).abs() < 1e-3,
            "{:?}",
            r.skating_stance_cm
        );
        let ball_height = rig.rest(rig.legs[0].toe).y;
        eprintln!(
            "rest ball height {ball_height:.4} m, ankle height {:.4} m",
            rig.legs[0].ankle_height
        );
        if ball_height < 0.05 {
            assert!(
                (r.skating_low_foot_cm.mean() - 2.0).abs() < 1e-3
                    && r.skating_low_foot_cm.n() == 18
            );
        }
        assert_eq!(r.locomotion_frames, 10);

        let still = vec![rest.clone(); 10];
        let r = measure(
            &body,
            &limits,
            &[(seq(still, None, vec![], vec![[false; 2]; 10]), None)],
            &opts(),
        )
        .unwrap();
        assert_eq!(r.skating_stance_cm.max(), 0.0);
        assert_eq!(r.skating_low_foot_cm.max(), 0.0);
        assert_eq!(
            (r.limit_violations, r.penetration_depth_cm.n(), r.hand_handle_cm.n()),
            (0, 0, 0)
        );
        assert!(r.skating_stance_worst.is_none());
    }

    /// The hand effector that reaches farthest toward the handle is put exactly 7 mm in front of
    /// the centre of the bar's front face; every other effector is then at least 7 mm away
    /// (the front face is the supporting plane of the part on its outward side).
    #[test]
    fn hand_seven_millimetres_off_the_handle_reads_seven_millimetres() {
        let body = body();
        let rig = Rig::new(&body.skeleton);
        let limits = JointLimits::new(&rig);
        let placement = Placement { position_xz: [0.4, 1.3], yaw_rad: 2.5, scale: 1.1 };
        let obj = object(ObjectCategory::Refrigerator, placement);
        let state_value = 0.3;
        let st = ObjectState::from_joint_value(obj.primary().joint.kind, state_value);
        let h = super::super::interaction::HandleGeometry::of(&obj).unwrap();
        let w = obj.world_from_part(obj.primary_part, &st);
        let face = w.transform_point3(h.center + h.outward * h.half_thickness);
        let n = w.transform_vector3(h.outward).normalize();
        let target = face + n * 0.007;
        let mut pose = body.skeleton.rest_pose();
        let eff = forward_kinematics(&body.skeleton, &pose).hand_effectors(&body.skeleton);
        // Left hand: effectors 0..6; the one farthest along −n.
        let e =
            eff[..6].iter().copied().max_by(|a, b| (-n).dot(*a).total_cmp(&(-n).dot(*b))).unwrap();
        pose.root_translation += target - e;
        let s = seq(
            vec![pose],
            Some((ObjectCategory::Refrigerator, placement)),
            vec![state_value],
            vec![[true, false]],
        );
        let r = measure(&body, &limits, &[(s, Some(obj))], &opts()).unwrap();
        assert_eq!(r.hand_handle_cm.n(), 1);
        assert!((r.hand_handle_cm.mean() - 0.7).abs() < 2e-3, "{}", r.hand_handle_cm.mean());
        assert!((r.hand_part_cm.mean() - 0.7).abs() < 2e-3, "{}", r.hand_part_cm.mean());
        assert_eq!(r.interaction_frames, 1);
    }

    /// Analytic depth of `p` in the box `[lo, hi]` (0 outside).
    fn box_depth(p: Vec3, lo: Vec3, hi: Vec3) -> f32 {
        if p.cmpgt(lo).all() && p.cmplt(hi).all() {
            (p - lo).min(hi - p).min_element()
        } else {
            0.0
        }
    }

    #[test]
    fn penetration_depth_matches_the_analytic_box_depth() {
        let body = body();
        let rig = Rig::new(&body.skeleton);
        let limits = JointLimits::new(&rig);
        // Washing machine at z = 1 facing +z (away from the body): its plain back face
        // (z = 1 − depth/2) faces the body, which stands at the origin facing +z.
        let placement = Placement { position_xz: [0.0, 1.0], yaw_rad: 0.0, scale: 1.0 };
        let obj = object(ObjectCategory::WashingMachine, placement);
        let p = CatalogParams::default_for(ObjectCategory::WashingMachine);
        let (lo, hi) = (
            Vec3::new(-p.width / 2.0, 0.0, 1.0 - p.depth / 2.0),
            Vec3::new(p.width / 2.0, p.height, 1.0 + p.depth / 2.0),
        );
        let rest = body.skeleton.rest_pose();
        let verts = body.posed_vertices(&rest);
        // The frontmost vertex at mid height, well inside the face: pushed 3 cm through it.
        let v = verts
            .iter()
            .copied()
            .filter(|v| (0.2..p.height - 0.2).contains(&v.y) && v.x.abs() < p.width / 2.0 - 0.2)
            .max_by(|a, b| a.z.total_cmp(&b.z))
            .unwrap();
        let shift = Vec3::Z * (lo.z + 0.03 - v.z);
        let overlap = Pose { root_translation: rest.root_translation + shift, ..rest.clone() };
        let expected = verts.iter().map(|&q| box_depth(q + shift, lo, hi)).fold(0.0, f32::max);
        let expected_count =
            verts.iter().filter(|&&q| box_depth(q + shift, lo, hi) > 0.005).count();
        assert!(expected >= 0.03 - 1e-5, "{expected}");
        // Standing inside the machine, and far from it.
        let inside =
            Pose { root_translation: Vec3::new(0.0, rest.root_translation.y, 1.0), ..rest.clone() };
        let far = Pose {
            root_translation: Vec3::new(0.0, rest.root_translation.y, -2.0),
            ..rest.clone()
        };
        let mk = |pose: Pose| {
            (
                seq(
                    vec![pose],
                    Some((ObjectCategory::WashingMachine, placement)),
                    vec![0.0],
                    vec![[false; 2]],
                ),
                Some(obj.clone()),
            )
        };
        let r = measure(&body, &limits, &[mk(overlap)], &opts()).unwrap();
        assert!(
            (r.penetration_depth_cm.max() - expected * 100.0).abs() < 1e-3,
            "{} vs {}",
            r.penetration_depth_cm.max(),
            expected * 100.0
        );
        assert_eq!((r.penetrating_frames, r.penetrating_vertices), (1, expected_count));
        eprintln!(
            "overlap: depth {:.3} cm, {} vertices deeper than 5 mm",
            r.penetration_depth_cm.max(),
            r.penetrating_vertices
        );
        let r = measure(&body, &limits, &[mk(inside)], &opts()).unwrap();
        assert!(
            r.penetration_depth_cm.max() > 5.0 && r.penetration_frequency == 1.0,
            "{:?}",
            r.penetration_depth_cm
        );
        let r = measure(&body, &limits, &[mk(far)], &opts()).unwrap();
        assert_eq!(
            (
                r.penetration_depth_cm.n(),
                r.penetration_depth_cm.max(),
                r.penetration_frequency,
                r.penetration_frames_skinned
            ),
            (1, 0.0, 0.0, 0)
        );
        assert_eq!(r.locomotion_frames, 1);
    }

    /// Inside by pieces equals inside by the whole mesh's winding number, for every catalog
    /// mesh, and the catalog meshes do split into pieces.
    #[test]
    fn piecewise_inside_equals_whole_mesh_winding() {
        let mut rng = crate::rng::SplitMix64::new(5);
        let mut split = 0;
        for cat in ObjectCategory::all() {
            let o = ArticulatedObject::catalog(cat);
            for mesh in std::iter::once(&o.base).chain(o.parts.iter().map(|p| &p.mesh)) {
                let solid = Solid::new(mesh).unwrap();
                split += (solid.pieces.len() > 1) as usize;
                let whole = WindingNumber::new(mesh).unwrap();
                let b = solid.bvh.bounds();
                for _ in 0..3000 {
                    let p = Vec3::new(
                        rng.uniform(b.min.x, b.max.x),
                        rng.uniform(b.min.y, b.max.y),
                        rng.uniform(b.min.z, b.max.z),
                    );
                    if solid.bvh.distance(p) < 1e-4 {
                        continue;
                    }
                    assert_eq!(solid.depth(p) > 0.0, whole.is_inside(p), "{} at {p}", cat.name());
                }
            }
        }
        assert!(split >= 8, "only {split} catalog meshes split into pieces");
    }

    #[test]
    fn one_joint_past_its_limit_is_one_violation() {
        let body = body();
        let rig = Rig::new(&body.skeleton);
        let limits = JointLimits::new(&rig);
        let mut pose = body.skeleton.rest_pose();
        let knee = j("left_knee");
        let l = limits.limits[knee].unwrap();
        pose.rotations[knee] =
            l.compose(JointAngles { flex: l.flex.1 + 20f32.to_radians(), side: 0.0, twist: 0.0 });
        let r = measure(
            &body,
            &limits,
            &[(
                seq(vec![body.skeleton.rest_pose(), pose], None, vec![], vec![[false; 2]; 2]),
                None,
            )],
            &opts(),
        )
        .unwrap();
        assert_eq!((r.limit_violations, r.limit_violation_frames), (1, 1));
        let w = r.limit_worst.unwrap();
        assert!((w.value - 20.0).abs() < 0.05 && w.what == "left_knee" && w.frame == 1, "{w:?}");
    }

    #[test]
    fn chunked_and_threaded_reports_merge_to_the_whole() {
        let body = body();
        let rig = Rig::new(&body.skeleton);
        let limits = JointLimits::new(&rig);
        let items: Vec<_> = (0..3u64)
            .map(|k| (sample_locomotion(&rig, &limits, format!("l{k}"), 50 + k).unwrap(), None))
            .collect();
        let o = QualityOptions { threads: 1, ..Default::default() };
        let whole = measure(&body, &limits, &items, &o).unwrap();
        let mut merged = measure(&body, &limits, &items[..1], &o).unwrap();
        merged.merge(&measure(&body, &limits, &items[1..], &o).unwrap());
        let threaded =
            measure(&body, &limits, &items, &QualityOptions { threads: 2, ..o }).unwrap();
        for r in [&mut merged, &mut threaded.clone()] {
            r.measure_secs = whole.measure_secs;
            r.options = whole.options;
            // Hours are f64 sums whose rounding depends on the merge order.
            fn strip(v: &mut serde_json::Value) {
                if let serde_json::Value::Object(m) = v {
                    for (k, x) in m.iter_mut() {
                        if k == "hours" {
                            *x = (x.as_f64().unwrap() * 1e9).round().into();
                        } else {
                            strip(x);
                        }
                    }
                }
            }
            let mut a = serde_json::to_value(&*r).unwrap();
            let mut b = serde_json::to_value(&whole).unwrap();
            strip(&mut a);
            strip(&mut b);
            assert_eq!(a, b);
        }
        assert_eq!(whole.sequences, 3);
        assert!(whole.ik_leg_error_cm.n() == 3);
    }

    #[test]
    fn smoke_three_synthetic_interactions() {
        let body = body();
        let rig = Rig::new(&body.skeleton);
        let limits = JointLimits::new(&rig);
        let t = Instant::now();
        let mut items: Vec<(MotionSequence, Option<ArticulatedObject>)> = (0..3u64)
            .map(|k| {
                let (s, o) =
                    sample_interaction(&rig, &limits, format!("synth-{k}"), 1000 + k, Split::Train)
                        .unwrap();
                (s, Some(o))
            })
            .collect();
        items.push((sample_locomotion(&rig, &limits, "loco-0".into(), 77).unwrap(), None));
        let synth_secs = t.elapsed().as_secs_f64();
        for stride in [5, 1] {
            let opts = QualityOptions { penetration_frame_stride: stride, ..Default::default() };
            let r = measure(&body, &limits, &items, &opts).unwrap();
            eprintln!("--- stride {stride}: synthesis {synth_secs:.1} s, measure {:.2} s for {} frames ---\n{}", r.measure_secs, r.frames, r.to_markdown());
            if stride == 5 {
                eprintln!("{}", serde_json::to_string_pretty(&r).unwrap());
            }
            assert_eq!(r.sequences, 4);
            assert!(
                r.hand_handle_cm.n() > 0
                    && r.skating_stance_cm.n() > 0
                    && r.penetration_depth_cm.n() > 0
            );
            assert_eq!(r.locomotion_frames + r.interaction_frames, r.frames);
            assert!(r.interaction_frames > 0);
        }
    }
}
