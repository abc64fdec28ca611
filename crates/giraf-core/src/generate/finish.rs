//! Read-back rows to a 30 fps clip: denormalise, decode, resample, then the decoder's steps
//! after the network (hand coupling, reach, body follow), with what they changed reported.
use glam::{Quat, Vec3};

use super::conditioning::Prepared;
use super::scene::Scene;
use crate::data::sequence::{Action, HandUse, MotionSequence, Provenance, FPS};
use crate::error::{Error, Result};
use crate::model::bundle::ModelBundle;
use crate::model::motion_features::{decode, DecodedFrame};
use crate::object::ArticulatedObject;
use crate::skeleton::Pose;

/// A generated clip.
#[derive(Debug)]
pub struct Generated {
    /// At 30 fps, world frame, ready for export and rendering.
    pub sequence: MotionSequence,
    /// The decoded model frames (model fps), with the predicted contacts and effectors.
    pub frames: Vec<DecodedFrame>,
    /// What decoding did beyond the network (30 fps): the part's state as the network meant
    /// it before the coupling, and what the reach and the body follow changed (`None` where
    /// they did not run). For measuring how much the decoder does.
    pub decoding: DecodingReport,
}

/// See [`Generated::decoding`].
#[derive(Clone, Debug, Default)]
pub struct DecodingReport {
    /// The network's part state per 30 fps frame, before the hand coupling.
    pub network_states: Vec<f32>,
    pub reach: Option<crate::decoding::hand_reach::ReachReport>,
}

/// Decodes normalised rows read back from [`sample_clip`] into a 30 fps sequence.
pub fn finish(
    bundle: &ModelBundle,
    scene: &Scene,
    prepared: &Prepared,
    mut rows: Vec<f32>,
    prompt: &str,
    seed: u64,
) -> Result<Generated> {
    let d = &bundle.config.denoiser;
    let layout = d.layout();
    if rows.is_empty() || !rows.len().is_multiple_of(layout.width()) {
        return Err(Error::invalid(format!(
            "generated rows: {} values is not a multiple of {}",
            rows.len(),
            layout.width()
        )));
    }
    if let Some(i) = rows.iter().position(|v| !v.is_finite()) {
        return Err(Error::invalid(format!(
            "generated motion has a non-finite value at frame {} channel {}",
            i / layout.width(),
            i % layout.width()
        )));
    }
    bundle.stats.denormalize(&mut rows);
    let mut frames = decode(&layout, &rows, prepared.world_from_canonical);
    if let Some((_, o)) = &scene.object {
        let (lo, hi) = o.primary().joint.limits;
        for f in &mut frames {
            f.object_state = f.object_state.clamp(lo, hi);
        }
    }
    // The first frame is the start pose itself (not its decoded 6D round trip).
    frames[0].pose = scene.start_pose.clone();
    let stride = d.frame_stride();
    let n = (frames.len() - 1) * stride + 1;
    let mut poses = Vec::with_capacity(n);
    let mut states = Vec::with_capacity(n);
    for i in 0..n {
        let (a, b) = (i / stride, (i / stride + 1).min(frames.len() - 1));
        let s = (i % stride) as f32 / stride as f32;
        let (fa, fb) = (&frames[a], &frames[b]);
        if i % stride == 0 {
            poses.push(fa.pose.clone());
            states.push(fa.object_state);
            continue;
        }
        poses.push(Pose {
            root_translation: fa.pose.root_translation.lerp(fb.pose.root_translation, s),
            rotations: fa
                .pose
                .rotations
                .iter()
                .zip(&fb.pose.rotations)
                .map(|(ra, rb)| {
                    glam::Mat3::from_quat(Quat::from_mat3(ra).slerp(Quat::from_mat3(rb), s))
                })
                .collect(),
        });
        states.push(fa.object_state + (fb.object_state - fa.object_state) * s);
    }
    let mut decoding = DecodingReport { network_states: states.clone(), reach: None };
    if let (Some((_, o)), true) = (&scene.object, prepared.decoding.hand_coupling()) {
        states = if prepared.decoding.hand_reach() {
            let (coupled, report) = crate::decoding::hand_reach::reach_and_couple(
                &prepared.skeleton,
                o,
                &mut poses,
                &states,
                prepared.decoding.body_follow(),
            )?;
            decoding.reach = Some(report);
            coupled
        } else {
            let measure =
                crate::decoding::hand_coupling::HandPartDistance::new(&prepared.skeleton, o)?;
            crate::decoding::hand_coupling::couple_states(&measure, &poses, &states)?
        };
    }
    let has_object = scene.object.is_some();
    let sequence = MotionSequence {
        id: format!("sample-{seed}"),
        fps: FPS,
        hand_contact: vec![[false; 2]; n],
        foot_contact: vec![[false; 2]; n],
        poses,
        object: scene.object.as_ref().map(|(s, o)| (s.clone(), o.placement)),
        object_states: if has_object { states } else { Vec::new() },
        text: prompt.to_string(),
        action: Action::Locomotion,
        hands: HandUse::None,
        segments: Vec::new(),
        provenance: Provenance {
            generator: "giraf sample".into(),
            seed,
            parent: None,
            detail: format!(
                "{} windows of {} frames at {} fps",
                rows.len() / layout.width(),
                d.window_frames,
                d.fps
            ),
        },
    };
    sequence.validate()?;
    Ok(Generated { sequence, frames, decoding })
}

/// Puts `pose` on the floor `distance_m` in front of the object's front face centre, facing it
/// (offset `lateral_m` to the object's right), keeping its height and body posture.
pub fn place_facing(
    pose: &Pose,
    object: &ArticulatedObject,
    distance_m: f32,
    lateral_m: f32,
) -> Pose {
    let base = object.world_from_base();
    let front = base.transform_vector3(Vec3::Z).normalize();
    let right = base.transform_vector3(Vec3::X).normalize();
    let (lo, hi) = object.world_base_mesh().bounds();
    let center = (lo + hi) * 0.5;
    let half_depth = (hi - lo).dot(front.abs()) * 0.5;
    let at = center + front * (half_depth + distance_m) + right * lateral_m;
    let heading = pose.rotations[0] * Vec3::Z;
    let yaw_now = heading.x.atan2(heading.z);
    let facing = -front;
    let yaw_want = facing.x.atan2(facing.z);
    let turn = Quat::from_rotation_y(yaw_want - yaw_now);
    let mut out = pose.clone();
    out.rotations[0] = glam::Mat3::from_quat(turn) * pose.rotations[0];
    out.root_translation = Vec3::new(at.x, pose.root_translation.y, at.z);
    out
}
