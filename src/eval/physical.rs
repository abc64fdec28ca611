//! Physical plausibility of a generated clip, measured on the CPU with exact geometry
//! (independent of DNO's tensor losses, which use a subset of vertices and baked SDF grids):
//!
//! - **penetration**: every body-mesh vertex of every measured frame (full mesh, skinned on the
//!   CPU) tested inside/outside the base and the part at that frame's state (generalized
//!   winding number), its depth being the exact distance to that mesh's surface. Per frame the
//!   deepest vertex counts.
//! - **contact distance**: on frames where the part *moves* (someone must be moving it), the
//!   exact distance from the nearest hand effector to the part's surface.
//! - **jitter**: mean magnitude of global joint acceleration (second differences at the clip's
//!   frame rate), m/s².
use glam::Vec3;
use serde::Serialize;

use crate::body::Body;
use crate::data::labels::Labeller;
use crate::data::sequence::MotionSequence;
use crate::error::{Error, Result};
use crate::features::bps::BpsConfig;
use crate::geometry::{Bvh, WindingNumber};
use crate::object::{ArticulatedObject, JointKind, ObjectState};
use crate::skeleton::forward_kinematics;

/// A measured frame counts as penetrating when its deepest vertex is deeper than this (metres;
/// the data engine's quality threshold).
pub const PENETRATION_THRESHOLD_M: f32 = 0.005;

/// The part counts as moving between two 30 fps frames when its joint value changes by more
/// than this (radians: 6°/s; metres: 3 cm/s).
pub fn moving_threshold(kind: JointKind) -> f32 {
    match kind {
        JointKind::Revolute => 0.2f32.to_radians(),
        JointKind::Prismatic => 0.001,
    }
}

#[derive(Clone, Debug, Default, Serialize)]
pub struct PhysicalReport {
    pub frames_measured: usize,
    /// Mean over measured frames of the deepest vertex's depth (0 when none is inside), cm.
    pub penetration_depth_cm: f32,
    /// Deepest over the clip, cm.
    pub penetration_max_cm: f32,
    /// Fraction of measured frames deeper than [`PENETRATION_THRESHOLD_M`].
    pub penetration_frequency: f32,
    /// Frames on which the part moves.
    pub moving_frames: usize,
    /// Mean over moving frames of the nearest hand effector's distance to the part, cm (NaN
    /// when the part never moves).
    pub contact_distance_cm: f32,
    /// Mean global joint acceleration, m/s².
    pub jitter_m_s2: f32,
}

/// Constant geometry of an object for [`measure`].
pub struct ObjectGeometry {
    base_inside: WindingNumber,
    base_bvh: Bvh,
    base_box: (Vec3, Vec3),
    part_inside: WindingNumber,
    part_bvh: Bvh,
    part_box: (Vec3, Vec3),
}

impl ObjectGeometry {
    pub fn new(object: &ArticulatedObject) -> Result<Self> {
        let part = &object.primary().mesh;
        Ok(Self {
            base_inside: WindingNumber::new(&object.base)?,
            base_bvh: Bvh::build(&object.base)?,
            base_box: object.base.bounds(),
            part_inside: WindingNumber::new(part)?,
            part_bvh: Bvh::build(part)?,
            part_box: part.bounds(),
        })
    }
}

impl ObjectGeometry {
    /// A point in the primary part's rest frame: its distance to the part's surface (in the
    /// part's own units; × placement scale for metres) and whether it is inside the part.
    pub fn part_surface(&self, p: Vec3) -> (f32, bool) {
        let inside = in_box(p, self.part_box) && self.part_inside.is_inside(p);
        (self.part_bvh.distance(p), inside)
    }
}

fn in_box(p: Vec3, (lo, hi): (Vec3, Vec3)) -> bool {
    p.cmpge(lo).all() && p.cmple(hi).all()
}

/// Measures a 30 fps clip; penetration on every `stride`-th frame (from frame 0).
pub fn measure(
    body: &Body,
    object: &ArticulatedObject,
    geometry: &ObjectGeometry,
    seq: &MotionSequence,
    stride: usize,
) -> Result<PhysicalReport> {
    if seq.object_states.len() != seq.num_frames() || seq.num_frames() < 3 {
        return Err(Error::invalid(format!(
            "sequence {:?}: need ≥ 3 frames with object states",
            seq.id
        )));
    }
    let scale = object.placement.scale;
    let base_from_world = object.world_from_base().inverse();
    let kind = object.primary().joint.kind;
    let mut r = PhysicalReport::default();
    let (mut depth_sum, mut penetrating) = (0.0f64, 0usize);
    for i in (0..seq.num_frames()).step_by(stride.max(1)) {
        let state = ObjectState::from_joint_value(kind, seq.object_states[i]);
        let part_from_world = object.world_from_part(object.primary_part, &state).inverse();
        let mut deepest = 0.0f32;
        for v in body.posed_vertices(&seq.poses[i]) {
            let b = base_from_world.transform_point3(v);
            if in_box(b, geometry.base_box) && geometry.base_inside.is_inside(b) {
                deepest = deepest.max(geometry.base_bvh.distance(b) * scale);
            }
            let p = part_from_world.transform_point3(v);
            if in_box(p, geometry.part_box) && geometry.part_inside.is_inside(p) {
                deepest = deepest.max(geometry.part_bvh.distance(p) * scale);
            }
        }
        r.frames_measured += 1;
        depth_sum += deepest as f64;
        r.penetration_max_cm = r.penetration_max_cm.max(deepest * 100.0);
        penetrating += (deepest > PENETRATION_THRESHOLD_M) as usize;
    }
    r.penetration_depth_cm = (depth_sum / r.frames_measured as f64 * 100.0) as f32;
    r.penetration_frequency = penetrating as f32 / r.frames_measured as f32;
    let labels = Labeller::new(
        &body.skeleton,
        Some(object),
        &BpsConfig { num_points: 16, ..BpsConfig::default() },
    )?
    .label(seq)?;
    let threshold = moving_threshold(kind);
    let mut contact = 0.0f64;
    for i in 1..seq.num_frames() {
        if (seq.object_states[i] - seq.object_states[i - 1]).abs() > threshold {
            r.moving_frames += 1;
            let h = labels.hand_part_distance[i];
            contact += h[0].min(h[1]) as f64;
        }
    }
    r.contact_distance_cm = if r.moving_frames > 0 {
        (contact / r.moving_frames as f64 * 100.0) as f32
    } else {
        f32::NAN
    };
    r.jitter_m_s2 = jitter(body, seq);
    Ok(r)
}

/// Mean |second difference| of global joint positions × fps², m/s².
pub fn jitter(body: &Body, seq: &MotionSequence) -> f32 {
    let joints: Vec<Vec<Vec3>> =
        seq.poses.iter().map(|p| forward_kinematics(&body.skeleton, p).positions()).collect();
    let fps2 = seq.fps * seq.fps;
    let (mut sum, mut n) = (0.0f64, 0usize);
    for t in 1..joints.len() - 1 {
        for j in 0..joints[t].len() {
            sum +=
                ((joints[t + 1][j] - 2.0 * joints[t][j] + joints[t - 1][j]).length() * fps2) as f64;
            n += 1;
        }
    }
    (sum / n.max(1) as f64) as f32
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::rig::Rig;
    use crate::data::synth::{sample_interaction, Split};

    /// On a synthetic interaction: moving the whole body into the object makes frames
    /// penetrate, a clean clip's contact distance is the grasp's (about a centimetre), and a
    /// clip played at a constant speed has no jitter.
    #[test]
    fn metrics_see_penetration_contact_and_jitter() {
        let body = giraf_core::test_support::shipped_body();
        let rig = Rig::new(&body.skeleton);
        let limits = crate::data::limits::JointLimits::new(&rig);
        let (seq, obj) = sample_interaction(&rig, &limits, "t".into(), 5, Split::Train).unwrap();
        let g = ObjectGeometry::new(&obj).unwrap();
        let clean = measure(&body, &obj, &g, &seq, 10).unwrap();
        assert!(clean.moving_frames > 10, "{clean:?}");
        assert!(clean.contact_distance_cm < 3.0, "{clean:?}");
        // The data engine's own clips keep fingers a few millimetres into small handles.
        assert!(clean.penetration_depth_cm < 1.0, "{clean:?}");
        let mut pushed = seq.clone();
        let front = obj.world_from_base().transform_vector3(Vec3::Z).normalize();
        let centre = obj.world_base_mesh().bounds();
        let c = (centre.0 + centre.1) * 0.5;
        for p in &mut pushed.poses {
            p.root_translation = Vec3::new(c.x, p.root_translation.y, c.z) + front * 0.05;
        }
        let bad = measure(&body, &obj, &g, &pushed, 10).unwrap();
        assert!(bad.penetration_frequency > 0.9 && bad.penetration_depth_cm > 2.0, "{bad:?}");
        // Constant velocity: zero acceleration.
        let mut line = seq.clone();
        let p0 = seq.poses[0].clone();
        for (i, p) in line.poses.iter_mut().enumerate() {
            *p = p0.clone();
            p.root_translation += Vec3::X * 0.01 * i as f32;
        }
        assert!(jitter(&body, &line) < 1e-3);
        assert!(jitter(&body, &seq) > 0.1);
    }
}
