//! From a prompt embedding, an object and a start pose to a motion clip — the one generation path
//! the CLI and the browser share. The DDIM loop runs on device tensors only (no readback); the
//! caller reads the result (asynchronously on the web) and hands the rows to [`finish`].
//!
//! Conditioning: the start pose is the known first frame of the first window (prefix
//! inpainting); a long clip chains windows, each knowing the last `chain_overlap` frames of the
//! one before. The locomotion mask of every step comes from the previous step's x̂0 locomotion
//! channel — the model predicts where it is far from the object.
use burn::tensor::{Device, Tensor, TensorData};
use glam::{Quat, Vec3};

use crate::data::labels::Labeller;
use crate::data::sequence::{Action, HandUse, MotionSequence, ObjectSpec, Provenance, FPS};
use crate::diffusion::{Ddim, NoiseSchedule};
use crate::error::{Error, Result};
use crate::model::bundle::ModelBundle;
use crate::model::config::OBJECT_GEOMETRY_DIM;
use crate::model::denoiser::DenoiserInput;
use crate::model::motion_features::{
    canonical_frame, decode, object_geometry, DecodedFrame, MotionFeaturizer,
};
use crate::object::ArticulatedObject;
use crate::rng::SplitMix64;
use crate::skeleton::{Pose, Skeleton};

pub mod clip_transfer;
mod start_pose;
pub use crate::decoding::Decoding;

/// Objects uploaded in the page are named `upload:<file name>`, never a catalog name.
pub const UPLOAD_PREFIX: &str = "upload:";
pub use start_pose::StartPose;

/// Most chained windows a generation may ask for.
pub const MAX_WINDOWS: usize = 64;

/// What the person starts from.
#[derive(Clone, Debug)]
pub struct Scene {
    /// The object (its spec is kept for the output sequence) and its placement inside.
    pub object: Option<(ObjectSpec, ArticulatedObject)>,
    /// Joint value of the movable part at the start (radians or metres).
    pub initial_state: f32,
    pub start_pose: Pose,
}

/// Sampling settings.
#[derive(Clone, Debug)]
pub struct SampleOptions {
    pub seed: u64,
    pub sample_steps: usize,
    pub guidance_scale: f32,
    /// Number of chained windows (1 = one window).
    pub windows: usize,
    /// Frames each window inherits from the previous one.
    pub chain_overlap: usize,
    /// The first window's locomotion mask before the first prediction (the model's own,
    /// `DiffusionConfig::mask_init`).
    pub mask_init: crate::diffusion::MaskInit,
}

impl SampleOptions {
    pub fn from_bundle(bundle: &ModelBundle, seed: u64) -> Self {
        let c = &bundle.config;
        Self {
            seed,
            sample_steps: c.diffusion.sample_steps,
            guidance_scale: c.diffusion.guidance_scale,
            windows: 1,
            chain_overlap: c.denoiser.max_prefix_frames.min(8),
            mask_init: c.diffusion.mask_init,
        }
    }

    pub fn validate(&self, bundle: &ModelBundle) -> Result<()> {
        let d = &bundle.config.denoiser;
        if self.sample_steps == 0 || self.sample_steps > bundle.config.diffusion.train_steps {
            return Err(Error::invalid(format!(
                "sample steps {} must be in 1..={}",
                self.sample_steps, bundle.config.diffusion.train_steps
            )));
        }
        if !self.guidance_scale.is_finite() || !(0.0..=20.0).contains(&self.guidance_scale) {
            return Err(Error::invalid(format!(
                "guidance scale {} must be in [0, 20]",
                self.guidance_scale
            )));
        }
        if self.windows == 0 || self.windows > MAX_WINDOWS {
            return Err(Error::invalid(format!(
                "windows {} must be in 1..={MAX_WINDOWS}",
                self.windows
            )));
        }
        if self.chain_overlap == 0 || self.chain_overlap > d.max_prefix_frames {
            return Err(Error::invalid(format!(
                "chain overlap {} must be in 1..={}",
                self.chain_overlap, d.max_prefix_frames
            )));
        }
        Ok(())
    }

    /// Model frames of the whole clip.
    pub fn total_frames(&self, window_frames: usize) -> usize {
        window_frames + (self.windows - 1) * (window_frames - self.chain_overlap)
    }
}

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
    let labels = Labeller::new(skeleton, object, &bps)?.label(&seq)?;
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

/// A frame is near the object when the root or a hand effector is within this distance of the
/// object's bounding box (the corpus labels: any joint within 0.5 m of the object's surface).
pub const NEAR_OBJECT_M: f32 = 0.5;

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
/// within [`NEAR_OBJECT_M`] of the object's box. Geometry rather than the model's own locomotion
/// channel: the residual-to-prefix head keeps that channel at the start frame's value for a long
/// time in training, and a mask that never switches shuts the object features off for good.
/// Built once per window: its statistics and box live on the device, so a DDIM step only runs
/// the comparison.
pub struct NearObject {
    root: (Tensor<3>, Tensor<3>),
    effectors: (Tensor<3>, Tensor<3>),
    lo: Tensor<4>,
    hi: Tensor<4>,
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
        dist.min_dim(2).reshape([b, t, 1]).lower_elem(NEAR_OBJECT_M).float()
    }
}

/// The first interaction frame of [`MaskInit::Arrival`](crate::diffusion::MaskInit): the
/// model frames a person walking straight from the start row's root at
/// [`ARRIVAL_SPEED_M_S`](crate::diffusion::ARRIVAL_SPEED_M_S) needs to come within
/// [`NEAR_OBJECT_M`] of the object's box (across the floor), plus the mask's own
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
    let travel = (dx.hypot(dz) - NEAR_OBJECT_M).max(0.0);
    let secs = travel / crate::diffusion::ARRIVAL_SPEED_M_S;
    (secs * bundle.config.denoiser.fps).ceil() as usize + INTERACTION_ONSET_FRAMES as usize
}

/// One window's denoising, a DDIM step per [`WindowSampler::step`]: the conditions that stay
/// the same at every step are built once (with the unconditional copy when guided); the
/// locomotion mask follows each step's x̂0. Works on any device, autodiff included (DNO
/// differentiates through it).
pub struct WindowSampler<'a> {
    bundle: &'a ModelBundle,
    layout: crate::model::layout::MotionLayout,
    timesteps: Vec<usize>,
    alpha_bar: Vec<f64>,
    guidance: f32,
    guided: bool,
    near: Option<NearObject>,
    loco: Tensor<3>,
    text: Tensor<2>,
    od: Tensor<2>,
    geom: Tensor<2>,
    has: Tensor<2>,
    history: Tensor<2>,
    keep: Tensor<2>,
    known_in: Tensor<3>,
    known_mask_in: Tensor<3>,
    inv_known: Tensor<3>,
    known_part: Tensor<3>,
    /// x_t before the next step.
    x: Tensor<3>,
    /// DDIM steps done.
    done: usize,
    /// The last x̂0 (the result once every step is done).
    x0: Option<Tensor<3>>,
}

impl<'a> WindowSampler<'a> {
    /// `prefix`: the known first frames `[1, P, W]` (normalised); `noise`: x_T `[1, T, W]`;
    /// `history`: the clip so far `[1, CLIP_HISTORY_DIM]` (`model::clip_history`).
    pub fn new(
        bundle: &'a ModelBundle,
        prepared: &Prepared,
        prefix: Tensor<3>,
        noise: Tensor<3>,
        history: Tensor<2>,
        options: &SampleOptions,
    ) -> Self {
        let cfg = &bundle.config;
        let d = &cfg.denoiser;
        let device = noise.device();
        let [_, t, w] = noise.dims();
        let p = prefix.dims()[1];
        let known = Tensor::cat(vec![prefix.clone(), Tensor::zeros([1, t - p, w], &device)], 1);
        let mut km = vec![0.0f32; t];
        km[..p].iter_mut().for_each(|v| *v = 1.0);
        let known_mask = Tensor::<3>::from_data(TensorData::new(km, [1, t, 1]), &device);
        let layout = d.layout();
        let near = NearObject::new(bundle, prepared, &device);
        // Before the first prediction every frame takes the start's mask (the last known frame's),
        // or, for the window that knows only the scene's start, the arrival guess.
        let arrival = match (options.mask_init, &prepared.object_box) {
            (crate::diffusion::MaskInit::Arrival, Some(object_box)) if p == 1 => {
                Some(arrival_onset(bundle, &prepared.start_row, *object_box))
            }
            _ => None,
        };
        let loco = match (&near, arrival) {
            (Some(_), Some(onset)) => {
                let v: Vec<f32> = (0..t).map(|f| if f < onset { 1.0 } else { 0.0 }).collect();
                Tensor::<3>::from_data(TensorData::new(v, [1, t, 1]), &device)
            }
            (Some(n), None) => {
                (n.flags(prefix.clone().narrow(1, p - 1, 1), &layout).neg() + 1.0).expand([1, t, 1])
            }
            (None, _) => Tensor::ones([1, t, 1], &device),
        };
        let guided = (options.guidance_scale - 1.0).abs() > 1e-6;
        let rep = |v: Tensor<3>| if guided { Tensor::cat(vec![v.clone(), v], 0) } else { v };
        let rep2 = |v: Tensor<2>| if guided { Tensor::cat(vec![v.clone(), v], 0) } else { v };
        let schedule = NoiseSchedule::cosine(cfg.diffusion.train_steps);
        let timesteps = Ddim::new(&schedule, options.sample_steps).timesteps;
        Self {
            bundle,
            layout,
            timesteps,
            alpha_bar: schedule.alpha_bar.clone(),
            guidance: options.guidance_scale,
            guided,
            near,
            loco,
            text: rep2(Tensor::<2>::from_data(
                TensorData::new(prepared.text.clone(), [1, d.text_dim]),
                &device,
            )),
            od: rep2(Tensor::<2>::from_data(
                TensorData::new(prepared.object_distances.clone(), [1, d.object_shape_dim()]),
                &device,
            )),
            geom: rep2(Tensor::<2>::from_data(
                TensorData::new(prepared.geometry.to_vec(), [1, OBJECT_GEOMETRY_DIM]),
                &device,
            )),
            has: rep2(Tensor::<2>::from_data(
                TensorData::new(vec![if prepared.has_object { 1.0f32 } else { 0.0 }], [1, 1]),
                &device,
            )),
            history: rep2(history),
            keep: if guided {
                Tensor::<2>::from_data(TensorData::new(vec![1.0f32, 0.0], [2, 1]), &device)
            } else {
                Tensor::ones([1, 1], &device)
            },
            known_in: rep(known.clone()),
            known_mask_in: rep(known_mask.clone()),
            inv_known: (known_mask.clone().neg() + 1.0).expand([1, t, w]),
            known_part: known * known_mask.expand([1, t, w]),
            x: noise,
            done: 0,
            x0: None,
        }
    }

    pub fn total_steps(&self) -> usize {
        self.timesteps.len()
    }

    pub fn is_done(&self) -> bool {
        self.done >= self.timesteps.len()
    }

    /// One DDIM step (η = 0, as [`Ddim::sample`]); false once every step is done.
    pub fn step(&mut self) -> bool {
        if self.is_done() {
            return false;
        }
        let i = self.done;
        let t = self.timesteps[i];
        let rep = |v: Tensor<3>, guided: bool| {
            if guided {
                Tensor::cat(vec![v.clone(), v], 0)
            } else {
                v
            }
        };
        let input = DenoiserInput {
            noisy: rep(self.x.clone(), self.guided),
            steps: vec![t; if self.guided { 2 } else { 1 }],
            known: self.known_in.clone(),
            known_mask: self.known_mask_in.clone(),
            locomotion_mask: rep(self.loco.clone(), self.guided),
            text: self.text.clone(),
            text_keep: self.keep.clone(),
            object_distances: self.od.clone(),
            object_geometry: self.geom.clone(),
            has_object: self.has.clone(),
            history: self.history.clone(),
            dropout: None,
        };
        let out =
            self.bundle.denoiser.forward_split(input, crate::model::denoiser::inference_threads());
        let x0 = if self.guided {
            let c = out.clone().narrow(0, 0, 1);
            let u = out.narrow(0, 1, 1);
            u.clone() + (c - u) * self.guidance
        } else {
            out
        };
        let x0 = x0 * self.inv_known.clone() + self.known_part.clone();
        let [_, frames, _] = x0.dims();
        self.loco = match &self.near {
            Some(n) => locomotion_mask_from(n.flags(x0.clone(), &self.layout)),
            None => Tensor::ones([1, frames, 1], &x0.device()),
        };
        if i + 1 < self.timesteps.len() {
            // x_{t_next} from x_t and x̂0 (DDIM, η = 0).
            let (ab, ab_next) = (self.alpha_bar[t], self.alpha_bar[self.timesteps[i + 1]]);
            let eps = (self.x.clone() - x0.clone() * ab.sqrt() as f32) / (1.0 - ab).sqrt() as f32;
            self.x = x0.clone() * ab_next.sqrt() as f32 + eps * (1.0 - ab_next).sqrt() as f32;
        }
        self.x0 = Some(x0);
        self.done += 1;
        true
    }

    /// x̂0 after the last step (runs the remaining steps first).
    pub fn finish(mut self) -> Tensor<3> {
        while self.step() {}
        self.x0.expect("at least one DDIM step")
    }
}

/// x_T of every window of a clip, `[1, T, W]` each, from the seed (host-side, see
/// [`window_noise`]).
pub fn clip_noise(
    bundle: &ModelBundle,
    options: &SampleOptions,
    device: &Device,
) -> Vec<Tensor<3>> {
    let d = &bundle.config.denoiser;
    let (t, w) = (d.window_frames, d.layout().width());
    (0..options.windows)
        .map(|win| {
            Tensor::<3>::from_data(
                TensorData::new(window_noise(options.seed, win, t * w), [1, t, w]),
                device,
            )
        })
        .collect()
}

/// The whole clip: chained windows. Returns normalised rows `[1, F, W]` on `device`.
pub fn sample_clip(
    bundle: &ModelBundle,
    prepared: &Prepared,
    options: &SampleOptions,
    device: &Device,
) -> Result<Tensor<3>> {
    options.validate(bundle)?;
    sample_clip_from_noise(bundle, prepared, clip_noise(bundle, options, device), options)
}

/// The whole clip from given x_T per window (`options.windows` tensors `[1, T, W]`, on the
/// device the bundle lives on). Differentiable w.r.t. the noise on an autodiff device: DNO
/// optimises the noise through this function, then regenerates the clip with it.
pub fn sample_clip_from_noise(
    bundle: &ModelBundle,
    prepared: &Prepared,
    noise: Vec<Tensor<3>>,
    options: &SampleOptions,
) -> Result<Tensor<3>> {
    Ok(ClipSampler::new(bundle, prepared, noise, options)?.finish())
}

/// A clip's chained windows, one DDIM step per [`ClipSampler::step`], so that the page can
/// report "step k of N" and yield between steps. Running it to the end is
/// [`sample_clip_from_noise`].
pub struct ClipSampler<'a> {
    bundle: &'a ModelBundle,
    prepared: &'a Prepared,
    options: SampleOptions,
    noise: std::vec::IntoIter<Tensor<3>>,
    current: Option<WindowSampler<'a>>,
    prefix: Tensor<3>,
    pieces: Vec<Tensor<3>>,
    windows_done: usize,
    steps_per_window: usize,
}

impl<'a> ClipSampler<'a> {
    pub fn new(
        bundle: &'a ModelBundle,
        prepared: &'a Prepared,
        noise: Vec<Tensor<3>>,
        options: &SampleOptions,
    ) -> Result<Self> {
        options.validate(bundle)?;
        let d = &bundle.config.denoiser;
        let (t, w) = (d.window_frames, d.layout().width());
        if noise.len() != options.windows || noise.iter().any(|n| n.dims() != [1, t, w]) {
            return Err(Error::invalid(format!(
                "clip noise: need {} windows of [1, {t}, {w}], got {:?}",
                options.windows,
                noise.iter().map(|n| n.dims()).collect::<Vec<_>>()
            )));
        }
        let device = noise[0].device();
        let prefix =
            Tensor::<3>::from_data(TensorData::new(prepared.start_row.clone(), [1, 1, w]), &device);
        let steps_per_window = crate::diffusion::ddim_timesteps(
            bundle.config.diffusion.train_steps,
            options.sample_steps,
        )
        .len();
        Ok(Self {
            bundle,
            prepared,
            options: options.clone(),
            noise: noise.into_iter(),
            current: None,
            prefix,
            pieces: Vec::new(),
            windows_done: 0,
            steps_per_window,
        })
    }

    /// DDIM steps of the whole clip (windows × steps per window).
    pub fn total_steps(&self) -> usize {
        self.options.windows * self.steps_per_window
    }

    pub fn steps_done(&self) -> usize {
        self.windows_done * self.steps_per_window + self.current.as_ref().map_or(0, |c| c.done)
    }

    /// One DDIM step of the current window (starting the next window when one ends); false
    /// once the whole clip is sampled.
    pub fn step(&mut self) -> bool {
        loop {
            if let Some(win) = &mut self.current {
                if win.step() {
                    return true;
                }
                let x0 = self.current.take().expect("just checked").finish();
                let t = self.bundle.config.denoiser.window_frames;
                let p = self.prefix.dims()[1];
                self.pieces.push(if self.windows_done == 0 {
                    x0.clone()
                } else {
                    x0.clone().narrow(1, p, t - p)
                });
                self.prefix =
                    x0.narrow(1, t - self.options.chain_overlap, self.options.chain_overlap);
                self.windows_done += 1;
            }
            match self.noise.next() {
                Some(z) => {
                    let history = self.history();
                    self.current = Some(WindowSampler::new(
                        self.bundle,
                        self.prepared,
                        self.prefix.clone(),
                        z,
                        history,
                        &self.options,
                    ))
                }
                None => return false,
            }
        }
    }

    /// The next window's clip history (`model::clip_history`): the part's start and its peak
    /// over the clip's frames up to the window's first, and the time to it. On the device: the
    /// windows so far are never read back.
    fn history(&self) -> Tensor<2> {
        use crate::model::clip_history::{history_tensor, peak_fraction_tensor};
        let device = self.prefix.device();
        let start = self.prepared.start_fraction;
        let frames: usize = self.pieces.iter().map(|p| p.dims()[1]).sum();
        // The next window's first frame is the first of the prefix it is given.
        let first = frames.saturating_sub(self.prefix.dims()[1]);
        let peak = match (self.prepared.part_limits, self.pieces.is_empty()) {
            (Some(limits), false) => {
                let layout = self.bundle.config.denoiser.layout();
                let c = layout.object_state.offset;
                let stats = (self.bundle.stats.mean[c], self.bundle.stats.std[c]);
                let rows = Tensor::cat(self.pieces.clone(), 1).narrow(1, 0, first + 1);
                peak_fraction_tensor(rows, c, stats, limits, start)
            }
            _ => Tensor::<2>::from_data(TensorData::new(vec![start], [1, 1]), &device),
        };
        history_tensor(start, peak, first as f32 / self.bundle.config.denoiser.fps)
    }

    /// The current window's latest x̂0 (`[1, T, W]`), if a step has run: the page reads one
    /// value of it after each step, so "step k of N" means the GPU has finished step k.
    pub fn latest(&self) -> Option<Tensor<3>> {
        self.current.as_ref().and_then(|c| c.x0.clone()).or_else(|| self.pieces.last().cloned())
    }

    /// The clip, normalised rows `[1, F, W]` (runs the remaining steps first).
    pub fn finish(mut self) -> Tensor<3> {
        while self.step() {}
        Tensor::cat(self.pieces, 1)
    }
}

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

/// Reads a start pose: `{"root_translation": [x, y, z], "rotations_6d": [52 × 6]}` (world frame,
/// root rotation included, the skeleton's joint order).
pub fn read_start_pose(bytes: &[u8], source: &str) -> Result<Pose> {
    let p: StartPose = serde_json::from_slice(bytes)
        .map_err(|e| Error::invalid(format!("start pose {source}: {e}")))?;
    p.to_pose(source)
}

/// The standing pose a model bundle's generations start from: `<model_dir>/start_pose.json`.
#[cfg(not(target_arch = "wasm32"))]
pub fn read_start_pose_of(model_dir: &std::path::Path) -> Result<Pose> {
    let p = model_dir.join("start_pose.json");
    read_start_pose(&crate::error::read_file(&p)?, &p.display().to_string())
}

/// The start-pose JSON of a pose (inverse of [`read_start_pose`]).
pub fn start_pose_json(pose: &Pose) -> serde_json::Value {
    serde_json::to_value(StartPose::from_pose(pose)).expect("a pose serialises")
}

/// The raw motion of a generated clip: 30 fps poses and states, plus the model-rate predictions.
pub fn motion_json(g: &Generated, scene: &Scene, seed: u64) -> serde_json::Value {
    let s = &g.sequence;
    let mut v = serde_json::json!({
        "format": "giraf-motion-v1",
        "prompt": s.text,
        "seed": seed,
        "fps": s.fps,
        "joint_names": crate::skeleton::joints::JOINT_NAMES.to_vec(),
        "object": scene.object.as_ref().map(|(spec, o)| serde_json::json!({ "spec": spec, "placement": o.placement })),
        "model_frames": g.frames.iter().map(|f| serde_json::json!({ "locomotion": f.locomotion, "effectors": f.effectors.iter().map(|e| e.to_array()).collect::<Vec<_>>(), "contacts": f.contacts })).collect::<Vec<_>>(),
    });
    add_motion_frames(&mut v, s);
    v
}

/// The per-frame arrays of a motion JSON, from its sequence: `root_translation`,
/// `rotations_6d`, `object_state` (the clip transfer carries them as raw floats and puts them
/// back only for an export).
pub fn add_motion_frames(v: &mut serde_json::Value, s: &MotionSequence) {
    v["root_translation"] = serde_json::json!(s
        .poses
        .iter()
        .map(|p| p.root_translation.to_array())
        .collect::<Vec<_>>());
    v["rotations_6d"] = serde_json::json!(s
        .poses
        .iter()
        .map(|p| p
            .rotations
            .iter()
            .flat_map(|m| crate::skeleton::matrix_to_6d(*m))
            .collect::<Vec<f32>>())
        .collect::<Vec<_>>());
    v["object_state"] = serde_json::json!(s.object_states);
}

/// A motion's frames as [`motion_from_parts`] takes them: per frame the root and the 6D
/// rotations of every joint, and the part's states.
pub struct MotionFrames {
    pub root: Vec<[f32; 3]>,
    pub rotations_6d: Vec<Vec<f32>>,
    pub object_states: Vec<f32>,
}

/// Reads a motion written by [`motion_json`] back into a sequence (and its catalog object).
pub fn motion_from_json(
    bytes: &[u8],
    source: &str,
) -> Result<(MotionSequence, Option<ArticulatedObject>)> {
    let v: serde_json::Value = serde_json::from_slice(bytes)
        .map_err(|e| Error::invalid(format!("motion {source}: {e}")))?;
    motion_from_value(&v, source, |spec, placement| spec.build_catalog(placement))
}

fn check_motion_format(v: &serde_json::Value, source: &str) -> Result<()> {
    if v["format"] != "giraf-motion-v1" {
        return Err(Error::invalid(format!(
            "motion {source}: format {}, expected \"giraf-motion-v1\"",
            v["format"]
        )));
    }
    Ok(())
}

/// [`motion_from_json`] of parsed JSON, with the object built by `object` from the motion's
/// spec and placement (the page's clip transfer also knows uploaded objects).
pub fn motion_from_value(
    v: &serde_json::Value,
    source: &str,
    object: impl FnOnce(&ObjectSpec, crate::object::Placement) -> Result<ArticulatedObject>,
) -> Result<(MotionSequence, Option<ArticulatedObject>)> {
    check_motion_format(v, source)?;
    let bad = |m: String| Error::invalid(format!("motion {source}: {m}"));
    let root: Vec<[f32; 3]> = serde_json::from_value(v["root_translation"].clone())
        .map_err(|e| bad(format!("root_translation: {e}")))?;
    let rotations_6d: Vec<Vec<f32>> = serde_json::from_value(v["rotations_6d"].clone())
        .map_err(|e| bad(format!("rotations_6d: {e}")))?;
    let object_states: Vec<f32> = serde_json::from_value(v["object_state"].clone())
        .map_err(|e| bad(format!("object_state: {e}")))?;
    motion_from_parts(v, MotionFrames { root, rotations_6d, object_states }, source, object)
}

/// [`motion_from_value`] with the per-frame arrays given apart from the rest of the JSON (which
/// may lack them).
pub fn motion_from_parts(
    v: &serde_json::Value,
    frames: MotionFrames,
    source: &str,
    object: impl FnOnce(&ObjectSpec, crate::object::Placement) -> Result<ArticulatedObject>,
) -> Result<(MotionSequence, Option<ArticulatedObject>)> {
    check_motion_format(v, source)?;
    let bad = |m: String| Error::invalid(format!("motion {source}: {m}"));
    let MotionFrames { root, rotations_6d: rot, object_states: states } = frames;
    if root.is_empty() || root.len() != rot.len() {
        return Err(bad(format!(
            "{} root translations and {} rotation frames",
            root.len(),
            rot.len()
        )));
    }
    let n = crate::skeleton::joints::NUM_JOINTS;
    let mut poses = Vec::with_capacity(root.len());
    for (i, (t, r)) in root.iter().zip(&rot).enumerate() {
        if r.len() != n * 6 || r.iter().chain(t).any(|x| !x.is_finite()) {
            return Err(bad(format!(
                "frame {i}: need {} finite 6D values and a finite root",
                n * 6
            )));
        }
        poses.push(Pose {
            root_translation: Vec3::from_array(*t),
            rotations: (0..n)
                .map(|j| crate::skeleton::matrix_from_6d(r[j * 6..j * 6 + 6].try_into().unwrap()))
                .collect(),
        });
    }
    let (object, spec_placement) = match v.get("object").filter(|o| !o.is_null()) {
        Some(o) => {
            let spec: ObjectSpec = serde_json::from_value(o["spec"].clone())
                .map_err(|e| bad(format!("object.spec: {e}")))?;
            let placement: crate::object::Placement =
                serde_json::from_value(o["placement"].clone())
                    .map_err(|e| bad(format!("object.placement: {e}")))?;
            (Some(object(&spec, placement)?), Some((spec, placement)))
        }
        None => (None, None),
    };
    let f = poses.len();
    let seq = MotionSequence {
        id: source.to_string(),
        fps: v["fps"].as_f64().unwrap_or(FPS as f64) as f32,
        poses,
        object_states: if object.is_some() { states } else { Vec::new() },
        object: spec_placement,
        text: v["prompt"].as_str().unwrap_or("").to_string(),
        action: Action::Locomotion,
        hands: HandUse::None,
        hand_contact: vec![[false; 2]; f],
        foot_contact: vec![[false; 2]; f],
        segments: Vec::new(),
        provenance: Provenance {
            generator: "giraf sample".into(),
            seed: v["seed"].as_u64().unwrap_or(0),
            parent: None,
            detail: String::new(),
        },
    };
    seq.validate()?;
    Ok((seq, object))
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::diffusion::DiffusionConfig;
    use crate::model::bundle::ModelConfig;
    use crate::model::denoiser::tests::tiny_config;
    use crate::model::motion_features::MotionStats;
    use crate::object::{CatalogParams, ObjectCategory, Placement};

    pub(crate) fn tiny_bundle(guidance: f32) -> ModelBundle {
        let device = Device::flex();
        let c = tiny_config();
        let w = c.layout().width();
        let config = ModelConfig::new(
            c.clone(),
            DiffusionConfig {
                train_steps: 100,
                sample_steps: 8,
                guidance_scale: guidance,
                ..Default::default()
            },
        );
        ModelBundle {
            config,
            stats: MotionStats { mean: vec![0.0; w], std: vec![1.0; w], frames: 1 },
            denoiser: c.init(&device),
        }
    }

    pub(crate) fn scene(skeleton: &Skeleton) -> Scene {
        let cat = ObjectCategory::Microwave;
        let spec = ObjectSpec::catalog(cat, CatalogParams::default_for(cat));
        let object = spec
            .build_catalog(Placement { position_xz: [0.5, -1.0], yaw_rad: 0.3, scale: 1.0 })
            .unwrap();
        let start = place_facing(&skeleton.rest_pose(), &object, 1.5, 0.2);
        Scene { object: Some((spec, object)), initial_state: 0.0, start_pose: start }
    }

    fn rows(b: &ModelBundle, p: &Prepared, o: &SampleOptions) -> Vec<f32> {
        sample_clip(b, p, o, &Device::flex()).unwrap().into_data().try_to_vec::<f32>().unwrap()
    }

    /// The arrival guess against walking it out: step a point from the start root towards the
    /// box's nearest floor point at the arrival pace, one model frame at a time, until it is
    /// within the near distance. Without an object it changes nothing.
    #[test]
    fn the_arrival_mask_starts_where_a_walk_would_arrive() {
        let rig = crate::data::rig::tests::test_rig();
        let b = tiny_bundle(2.0);
        let s = scene(&rig.skeleton);
        let p = prepare(&b, &rig.skeleton, &s, &[0.1; 8]).unwrap();
        let (lo, hi) = p.object_box.unwrap();
        let r = b.config.denoiser.layout().root_translation;
        let root = |k: usize| {
            p.start_row[r.offset + k] * b.stats.std[r.offset + k] + b.stats.mean[r.offset + k]
        };
        let mut at = glam::Vec2::new(root(0), root(2));
        let nearest = glam::Vec2::new(at.x.clamp(lo.x, hi.x), at.y.clamp(lo.z, hi.z));
        let dir = (nearest - at).normalize();
        let step = crate::diffusion::ARRIVAL_SPEED_M_S / b.config.denoiser.fps;
        let mut frames = 0;
        while at.distance(nearest) > NEAR_OBJECT_M + 1e-4 {
            at += dir * step;
            frames += 1;
        }
        let onset = arrival_onset(&b, &p.start_row, (lo, hi));
        assert_eq!(onset, frames + INTERACTION_ONSET_FRAMES as usize);
        assert!(onset > INTERACTION_ONSET_FRAMES as usize, "the start is 1.5 m out");
        let start = SampleOptions { windows: 1, ..SampleOptions::from_bundle(&b, 4) };
        let arrival =
            SampleOptions { mask_init: crate::diffusion::MaskInit::Arrival, ..start.clone() };
        // (The tiny untrained network does not read the mask, so the two guesses are compared
        // on trained weights only: docs/training.md.)
        let free = Scene { object: None, ..s };
        let pf = prepare(&b, &rig.skeleton, &free, &[0.1; 8]).unwrap();
        assert_eq!(rows(&b, &pf, &start), rows(&b, &pf, &arrival));
        // Saved only when it is not the default.
        let json = serde_json::to_value(&b.config.diffusion).unwrap();
        assert!(json.get("mask_init").is_none());
        let parsed: DiffusionConfig = serde_json::from_value(serde_json::json!({
            "train_steps": 100, "sample_steps": 8, "guidance_scale": 2.0, "mask_init": "arrival"
        }))
        .unwrap();
        assert_eq!(parsed.mask_init, crate::diffusion::MaskInit::Arrival);
    }

    #[test]
    fn sampling_is_deterministic_keeps_the_start_and_chains() {
        let rig = crate::data::rig::tests::test_rig();
        let b = tiny_bundle(2.0);
        let s = scene(&rig.skeleton);
        let p = prepare(&b, &rig.skeleton, &s, &[0.1; 8]).unwrap();
        let mut o = SampleOptions::from_bundle(&b, 3);
        o.windows = 2;
        o.chain_overlap = 3;
        let a = rows(&b, &p, &o);
        assert_eq!(a, rows(&b, &p, &o), "same seed, same motion");
        let w = b.config.denoiser.layout().width();
        assert_eq!(a.len(), o.total_frames(12) * w);
        assert_eq!(o.total_frames(12), 21);
        // The known first frame is inpainted exactly.
        assert!(a[..w].iter().zip(&p.start_row).all(|(x, y)| (x - y).abs() < 1e-6));
        o.seed = 4;
        assert_ne!(a, rows(&b, &p, &o), "another seed, another motion");
        // Decoding gives a 30 fps sequence that starts at the start pose.
        let g = finish(&b, &s, &p, a, "open the microwave", 3).unwrap();
        assert_eq!(g.sequence.num_frames(), (21 - 1) * 2 + 1);
        assert_eq!(g.sequence.poses[0], s.start_pose);
        assert!(g.sequence.object_states.iter().all(|v| (0.0..=s
            .object
            .as_ref()
            .unwrap()
            .1
            .primary()
            .joint
            .limits
            .1)
            .contains(v)));
    }

    /// Guidance scale 1 is the conditional model alone: the same as running DDIM with the
    /// denoiser's conditional prediction by hand.
    #[test]
    fn guidance_one_equals_the_conditional_path() {
        let rig = crate::data::rig::tests::test_rig();
        let b = tiny_bundle(1.0);
        let s = scene(&rig.skeleton);
        let p = prepare(&b, &rig.skeleton, &s, &[0.2; 8]).unwrap();
        let o = SampleOptions { windows: 1, ..SampleOptions::from_bundle(&b, 9) };
        let got = rows(&b, &p, &o);
        // By hand: text kept, no unconditional branch, prefix inpainted.
        let device = Device::flex();
        let (t, w) = (12, b.config.denoiser.layout().width());
        let noise =
            Tensor::<3>::from_data(TensorData::new(window_noise(9, 0, t * w), [1, t, w]), &device);
        let schedule = NoiseSchedule::cosine(100);
        let ddim = Ddim::new(&schedule, 8);
        let mut known = vec![0.0f32; t * w];
        known[..w].copy_from_slice(&p.start_row);
        let known = Tensor::<3>::from_data(TensorData::new(known, [1, t, w]), &device);
        let mut km = vec![0.0f32; t];
        km[0] = 1.0;
        let km = Tensor::<3>::from_data(TensorData::new(km, [1, t, 1]), &device);
        let near = NearObject::new(&b, &p, &device).unwrap();
        let layout = b.config.denoiser.layout();
        let mut loco =
            (near.flags(known.clone().narrow(1, 0, 1), &layout).neg() + 1.0).expand([1, t, 1]);
        let by_hand = ddim.sample(noise, |x, step, _| {
            let out = b.denoiser.forward(DenoiserInput {
                noisy: x,
                steps: vec![step],
                known: known.clone(),
                known_mask: km.clone(),
                locomotion_mask: loco.clone(),
                text: Tensor::from_data(TensorData::new(vec![0.2f32; 8], [1, 8]), &device),
                text_keep: Tensor::ones([1, 1], &device),
                object_distances: Tensor::from_data(
                    TensorData::new(p.object_distances.clone(), [1, 16]),
                    &device,
                ),
                object_geometry: Tensor::from_data(
                    TensorData::new(p.geometry.to_vec(), [1, OBJECT_GEOMETRY_DIM]),
                    &device,
                ),
                has_object: Tensor::ones([1, 1], &device),
                history: Tensor::zeros([1, crate::model::clip_history::CLIP_HISTORY_DIM], &device),
                dropout: None,
            });
            let x0 = out * (km.clone().neg() + 1.0).expand([1, t, w])
                + known.clone() * km.clone().expand([1, t, w]);
            loco = locomotion_mask_from(near.flags(x0.clone(), &layout));
            x0
        });
        let want = by_hand.into_data().try_to_vec::<f32>().unwrap();
        let d = got.iter().zip(&want).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
        assert!(d < 1e-5, "{d}");
        // And guidance ≠ 1 changes the result.
        let g2 = SampleOptions { guidance_scale: 3.0, ..o };
        assert_ne!(got, rows(&b, &p, &g2));
    }

    /// Stepping a clip one DDIM step at a time counts every step of every window and ends in
    /// exactly the motion `sample_clip` gives.
    #[test]
    fn stepping_reports_progress_and_equals_sampling() {
        let rig = crate::data::rig::tests::test_rig();
        let b = tiny_bundle(2.0);
        let s = scene(&rig.skeleton);
        let p = prepare(&b, &rig.skeleton, &s, &[0.1; 8]).unwrap();
        let o = SampleOptions { windows: 3, chain_overlap: 3, ..SampleOptions::from_bundle(&b, 7) };
        let mut sampler =
            ClipSampler::new(&b, &p, clip_noise(&b, &o, &Device::flex()), &o).unwrap();
        assert_eq!(sampler.total_steps(), 3 * 8);
        let mut seen = Vec::new();
        while sampler.step() {
            seen.push(sampler.steps_done());
        }
        assert_eq!(seen, (1..=24).collect::<Vec<_>>());
        assert!(!sampler.step(), "stays done");
        let stepped = sampler.finish().into_data().try_to_vec::<f32>().unwrap();
        assert_eq!(stepped, rows(&b, &p, &o));
    }

    #[test]
    fn locomotion_mask_is_monotone() {
        let device = Device::flex();
        // far, near, far, near, near, near, far, near
        let near = Tensor::<3>::from_data(
            TensorData::new(vec![0.0f32, 1.0, 0.0, 1.0, 1.0, 1.0, 0.0, 1.0], [1, 8, 1]),
            &device,
        );
        let m = locomotion_mask_from(near).into_data().try_to_vec::<f32>().unwrap();
        assert_eq!(m, vec![1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0]);
    }

    /// The geometric near-object flags agree with a brute-force box distance on the decoded
    /// root and effectors.
    #[test]
    fn near_object_matches_brute_force() {
        let rig = crate::data::rig::tests::test_rig();
        let mut b = tiny_bundle(1.0);
        let w = b.config.denoiser.layout().width();
        b.stats = MotionStats {
            mean: (0..w).map(|i| (i % 7) as f32 * 0.1).collect(),
            std: (0..w).map(|i| 0.5 + (i % 3) as f32 * 0.25).collect(),
            frames: 1,
        };
        let s = scene(&rig.skeleton);
        let p = prepare(&b, &rig.skeleton, &s, &[0.1; 8]).unwrap();
        let (lo, hi) = p.object_box.unwrap();
        let device = Device::flex();
        let t = 6;
        let mut xs =
            Tensor::<3>::random([1, t, w], burn::tensor::Distribution::Normal(0.0, 2.0), &device)
                .into_data()
                .try_to_vec::<f32>()
                .unwrap();
        // Frame 0: root at the box centre; frame 1: a fingertip 0.4 m in front of the box.
        let l0 = b.config.denoiser.layout();
        let centre = (lo + hi) * 0.5;
        let front = Vec3::new(centre.x, centre.y, hi.z + 0.4);
        for k in 0..3 {
            let c = l0.root_translation.offset + k;
            xs[c] = (centre[k] - b.stats.mean[c]) / b.stats.std[c];
            let c = w + l0.effectors.offset + 3 * 5 + k;
            xs[c] = (front[k] - b.stats.mean[c - w]) / b.stats.std[c - w];
        }
        let x = Tensor::<3>::from_data(TensorData::new(xs, [1, t, w]), &device);
        let got = NearObject::new(&b, &p, &device)
            .unwrap()
            .flags(x.clone(), &b.config.denoiser.layout())
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        assert_eq!((got[0], got[1]), (1.0, 1.0), "{got:?}");
        let mut raw = x.into_data().try_to_vec::<f32>().unwrap();
        b.stats.denormalize(&mut raw);
        let l = b.config.denoiser.layout();
        for f in 0..t {
            let row = &raw[f * w..(f + 1) * w];
            let mut pts = vec![Vec3::from_slice(&row[l.root_translation.range()])];
            pts.extend(row[l.effectors.range()].chunks(3).map(Vec3::from_slice));
            let d = pts
                .iter()
                .map(|q| {
                    (lo - *q)
                        .max(Vec3::ZERO)
                        .length()
                        .max((*q - hi).max(Vec3::ZERO).length())
                        .max(((lo - *q).max(Vec3::ZERO) + (*q - hi).max(Vec3::ZERO)).length())
                })
                .fold(f32::MAX, f32::min);
            assert_eq!(
                got[f],
                if d < NEAR_OBJECT_M { 1.0 } else { 0.0 },
                "frame {f}: distance {d}"
            );
        }
    }

    #[test]
    fn bad_requests_are_errors() {
        let rig = crate::data::rig::tests::test_rig();
        let b = tiny_bundle(1.0);
        let mut s = scene(&rig.skeleton);
        assert!(prepare(&b, &rig.skeleton, &s, &[0.1; 7])
            .unwrap_err()
            .to_string()
            .contains("text embedding"));
        assert!(prepare(&b, &rig.skeleton, &s, &[f32::NAN; 8]).is_err());
        s.initial_state = 5.0;
        assert!(prepare(&b, &rig.skeleton, &s, &[0.1; 8])
            .unwrap_err()
            .to_string()
            .contains("outside"));
        s.initial_state = 0.0;
        s.start_pose.root_translation.x = f32::NAN;
        assert!(prepare(&b, &rig.skeleton, &s, &[0.1; 8])
            .unwrap_err()
            .to_string()
            .contains("start pose"));
        let s = scene(&rig.skeleton);
        let p = prepare(&b, &rig.skeleton, &s, &[0.1; 8]).unwrap();
        let o = SampleOptions { windows: 0, ..SampleOptions::from_bundle(&b, 0) };
        assert!(sample_clip(&b, &p, &o, &Device::flex()).is_err());
        let o = SampleOptions { sample_steps: 0, ..SampleOptions::from_bundle(&b, 0) };
        assert!(sample_clip(&b, &p, &o, &Device::flex()).is_err());
        assert!(finish(&b, &s, &p, vec![f32::NAN; b.config.denoiser.layout().width()], "x", 0)
            .unwrap_err()
            .to_string()
            .contains("non-finite"));
        assert!(read_start_pose(br#"{"root_translation":[0,0,0],"rotations_6d":[1,0]}"#, "p.json")
            .unwrap_err()
            .to_string()
            .contains("p.json"));
        let back =
            read_start_pose(start_pose_json(&s.start_pose).to_string().as_bytes(), "p").unwrap();
        assert!(back.root_translation.distance(s.start_pose.root_translation) < 1e-6);
    }
}
