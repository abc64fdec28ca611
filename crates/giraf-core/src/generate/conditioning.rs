//! The scene as model inputs: the start row, the text, the dynamic-BPS distances and the
//! object geometry in the canonical frame ([`prepare`]), the seeded noise of each window, and the
//! locomotion mask that follows each step's x̂0 ([`NearObject`]).
use burn::tensor::{Device, Tensor, TensorData};
use glam::Vec3;

use super::scene::Scene;
use crate::data::labels::Labeller;
use crate::data::sequence::{Action, HandUse, MotionSequence, Provenance, FPS};
use crate::decoding::Decoding;
use crate::error::{Error, Result};
use crate::model::bundle::ModelBundle;
use crate::model::config::OBJECT_GEOMETRY_DIM;
use crate::model::motion_features::{canonical_frame, object_geometry, MotionFeaturizer};
use crate::rng::SplitMix64;
use crate::skeleton::Skeleton;

/// The scene turned into model inputs (host side; cheap to keep).
#[derive(Debug)]
pub struct Prepared {
    /// Normalised motion vector of the start frame.
    pub start_row: Vec<f32>,
    pub text: Vec<f32>,
    pub object_distances: Vec<f32>,
    pub geometry: [f32; OBJECT_GEOMETRY_DIM],
    pub has_object: bool,
    pub world_from_canonical: glam::Affine3A,
    /// Bounds of the object (base + part at the initial state) in the canonical frame.
    pub object_box: Option<(Vec3, Vec3)>,
    /// The body the clip is decoded for (the hands that hold the part).
    pub skeleton: Skeleton,
    /// Which of the decoder's steps run after the network (all of them in the product).
    pub decoding: Decoding,
    /// The primary part's joint limits (without an object: none) and its start state as a
    /// fraction of the range (0 without an object), for the clip history.
    pub part_limits: Option<(f32, f32)>,
    pub start_fraction: f32,
}

pub fn prepare(
    bundle: &ModelBundle,
    skeleton: &Skeleton,
    scene: &Scene,
    text_embedding: &[f32],
) -> Result<Prepared> {
    let d = &bundle.config.denoiser;
    if text_embedding.len() != d.text_dim || text_embedding.iter().any(|v| !v.is_finite()) {
        return Err(Error::invalid(format!(
            "text embedding must be {} finite values (got {})",
            d.text_dim,
            text_embedding.len()
        )));
    }
    crate::data::sequence::MotionSequence::validate_pose(&scene.start_pose, "start pose")?;
    if !scene.initial_state.is_finite() {
        return Err(Error::invalid("initial object state is not finite"));
    }
    let bps = d.bps_config();
    let object = scene.object.as_ref().map(|(_, o)| o);
    if let Some(o) = object {
        let (lo, hi) = o.primary().joint.limits;
        if scene.initial_state < lo - 1e-4 || scene.initial_state > hi + 1e-4 {
            return Err(Error::invalid(format!(
                "initial state {} is outside the part's range [{lo}, {hi}]",
                scene.initial_state
            )));
        }
    }
    let seq = MotionSequence {
        id: "start".into(),
        fps: FPS,
        poses: vec![scene.start_pose.clone()],
        object: scene.object.as_ref().map(|(s, o)| (s.clone(), o.placement)),
        object_states: if object.is_some() { vec![scene.initial_state] } else { Vec::new() },
        text: String::new(),
        action: Action::Locomotion,
        hands: HandUse::None,
        hand_contact: vec![[false; 2]],
        foot_contact: vec![[true; 2]],
        segments: Vec::new(),
        provenance: Provenance {
            generator: "giraf sample".into(),
            seed: 0,
            parent: None,
            detail: String::new(),
        },
    };
    let labels = Labeller::new(skeleton, object, &bps)?
        .with_near_object_m(bundle.config.denoiser.near_object_m)
        .label(&seq)?;
    let featurizer = MotionFeaturizer::new(d.bps_points, d.bps_seed, &d.bps_motion_indices);
    let mut start_row = featurizer.features(&seq, &labels, &[0]);
    bundle.stats.normalize(&mut start_row);
    let object_distances = crate::model::object_condition::object_shape_condition(
        d,
        object,
        scene.initial_state,
        None,
    )?;
    let geometry = match object {
        Some(o) => object_geometry(o, scene.initial_state)?,
        None => [0.0; OBJECT_GEOMETRY_DIM],
    };
    let world_from_canonical = canonical_frame(object, &scene.start_pose);
    let object_box = object.map(|o| {
        let c_from_w = world_from_canonical.inverse();
        let mesh = o.world_mesh(&crate::object::ObjectState::from_joint_value(
            o.primary().joint.kind,
            scene.initial_state,
        ));
        mesh.positions.iter().fold((Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)), |(lo, hi), p| {
            let q = c_from_w.transform_point3(*p);
            (lo.min(q), hi.max(q))
        })
    });
    Ok(Prepared {
        start_row,
        text: text_embedding.to_vec(),
        object_distances,
        geometry,
        has_object: object.is_some(),
        world_from_canonical,
        object_box,
        skeleton: skeleton.clone(),
        decoding: Decoding::default(),
        part_limits: object.map(|o| o.primary().joint.limits),
        start_fraction: object.map_or(0.0, |o| {
            let (lo, hi) = o.primary().joint.limits;
            (scene.initial_state - lo) / (hi - lo).max(1e-6)
        }),
    })
}

/// Standard normal noise for window `w` of a seed, drawn on the host so that every device
/// (flex, WebGPU) starts from the same x_T.
pub fn window_noise(seed: u64, window: usize, len: usize) -> Vec<f32> {
    let mut rng = SplitMix64::new(seed ^ (window as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15));
    (0..len).map(|_| rng.normal()).collect()
}

/// Frames near the object after which the mask switches from locomotion to interaction.
pub const INTERACTION_ONSET_FRAMES: f32 = 3.0;

/// The locomotion mask from per-frame "near the object" flags (`[B, T, 1]`, 1.0 = near):
/// locomotion until the person has been near the object for [`INTERACTION_ONSET_FRAMES`] frames,
/// interaction from then on. Monotone on purpose: feeding a per-frame mask back into the next
/// DDIM step made clips flicker between "at the start" and "at the object" from frame to frame
/// (seen with a checkpoint at step 400); it also matches the approach → interaction order of
/// the training data (the final stepping back stays on the interaction side).
pub fn locomotion_mask_from(near: Tensor<3>) -> Tensor<3> {
    near.cumsum(1).lower_elem(INTERACTION_ONSET_FRAMES).float()
}

/// Flags frames of normalised motion `x` (`[1, T, W]`) where the root or a hand effector is
/// within the model's near-object distance (`DenoiserConfig::near_object_m`, the distance its
/// corpus labels used for "any joint near the object's surface") of the object's box. Geometry rather than the model's own locomotion
/// channel: the residual-to-prefix head keeps that channel at the start frame's value for a long
/// time in training, and a mask that never switches shuts the object features off for good.
/// Built once per window: its statistics and box live on the device, so a DDIM step only runs
/// the comparison.
pub struct NearObject {
    root: (Tensor<3>, Tensor<3>),
    effectors: (Tensor<3>, Tensor<3>),
    lo: Tensor<4>,
    hi: Tensor<4>,
    near_object_m: f32,
}

impl NearObject {
    /// `None` when the scene has no object.
    pub fn new(bundle: &ModelBundle, prepared: &Prepared, device: &Device) -> Option<Self> {
        let (lo, hi) = prepared.object_box?;
        let layout = bundle.config.denoiser.layout();
        let stat = |c: crate::model::layout::Channels| {
            let m = Tensor::<3>::from_data(
                TensorData::new(bundle.stats.mean[c.range()].to_vec(), [1, 1, c.len]),
                device,
            );
            let s = Tensor::<3>::from_data(
                TensorData::new(bundle.stats.std[c.range()].to_vec(), [1, 1, c.len]),
                device,
            );
            (m, s)
        };
        let corner = |v: Vec3| {
            Tensor::<4>::from_data(TensorData::new(v.to_array().to_vec(), [1, 1, 1, 3]), device)
        };
        Some(Self {
            root: stat(layout.root_translation),
            effectors: stat(layout.effectors),
            lo: corner(lo),
            hi: corner(hi),
            near_object_m: bundle.config.denoiser.near_object_m,
        })
    }

    /// 1.0 on near frames: `[B, T, W]` → `[B, T, 1]`.
    pub fn flags(&self, x: Tensor<3>, layout: &crate::model::layout::MotionLayout) -> Tensor<3> {
        let [b, t, _] = x.dims();
        let denorm = |c: crate::model::layout::Channels, (m, s): &(Tensor<3>, Tensor<3>)| {
            x.clone().narrow(2, c.offset, c.len) * s.clone().expand([b, t, c.len])
                + m.clone().expand([b, t, c.len])
        };
        let (r, e) = (layout.root_translation, layout.effectors);
        let n = 1 + e.len / 3;
        let points = Tensor::cat(
            vec![
                denorm(r, &self.root).reshape([b, t, 1, 3]),
                denorm(e, &self.effectors).reshape([b, t, e.len / 3, 3]),
            ],
            2,
        );
        let outside = (self.lo.clone().expand([b, t, n, 3]) - points.clone()).clamp_min(0.0)
            + (points - self.hi.clone().expand([b, t, n, 3])).clamp_min(0.0);
        let dist = outside.powi_scalar(2).sum_dim(3).sqrt(); // [B, T, n, 1]
        dist.min_dim(2).reshape([b, t, 1]).lower_elem(self.near_object_m).float()
    }
}

/// The first interaction frame of [`MaskInit::Arrival`](crate::diffusion::MaskInit): the
/// model frames a person walking straight from the start row's root at
/// [`ARRIVAL_SPEED_M_S`](crate::diffusion::ARRIVAL_SPEED_M_S) needs to come within
/// the model's near-object distance of the object's box (across the floor), plus the mask's own
/// [`INTERACTION_ONSET_FRAMES`]. Host values only: the start row and the box are known before
/// any tensor exists.
pub fn arrival_onset(bundle: &ModelBundle, start_row: &[f32], (lo, hi): (Vec3, Vec3)) -> usize {
    let r = bundle.config.denoiser.layout().root_translation;
    let at = |k: usize| {
        start_row[r.offset + k] * bundle.stats.std[r.offset + k] + bundle.stats.mean[r.offset + k]
    };
    let (x, z) = (at(0), at(2));
    let dx = (lo.x - x).max(0.0) + (x - hi.x).max(0.0);
    let dz = (lo.z - z).max(0.0) + (z - hi.z).max(0.0);
    let travel = (dx.hypot(dz) - bundle.config.denoiser.near_object_m).max(0.0);
    let secs = travel / crate::diffusion::ARRIVAL_SPEED_M_S;
    (secs * bundle.config.denoiser.fps).ceil() as usize + INTERACTION_ONSET_FRAMES as usize
}
