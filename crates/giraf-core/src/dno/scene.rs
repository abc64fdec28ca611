//! The constants DNO's losses need, on the optimisation device, built once per request, and the
//! differentiable decoding of a generated clip into the quantities the losses are about.
//!
//! Frame: everything lives in the scene's *canonical frame* (the object's base frame without its
//! scale, see [`crate::model::motion_features::canonical_frame`]), which is where the model's
//! root and effector channels are expressed. Object meshes are baked into SDF grids in their own
//! unscaled frames (base frame; part rest frame) and queried at `point / scale`, so a grid
//! serves every placement scale: `sdf_scaled(p) = scale · sdf(p / scale)`.
use burn::tensor::{Device, Tensor, TensorData};
use glam::Vec3;

use super::config::DnoConfig;
use crate::body::Body;
use crate::error::{Error, Result};
use crate::features::bps::DynamicBps;
use crate::generate::Scene;
use crate::geometry::{SdfGrid, SdfGridConfig, SdfGridTensor};
use crate::model::bundle::ModelBundle;
use crate::model::layout::MotionLayout;
use crate::object::JointKind;
use crate::skeleton::{
    matrix_from_6d_tensor, skin_vertices_tensor, SkeletonTensors, SkinTensors, NUM_HAND_EFFECTORS,
    NUM_JOINTS,
};

/// The movable part's joint and the object's geometry as tensors.
#[derive(Clone, Debug)]
pub struct ObjectTensors {
    pub kind: JointKind,
    /// Placement scale: canonical = scale · base frame.
    pub scale: f32,
    /// Joint limits (radians / base-frame metres); the state channel is clamped into them, as
    /// [`crate::generate::finish`] does.
    pub limits: (f32, f32),
    /// Pivot in the base frame (revolute).
    pub pivot: Vec3,
    pub axis: Vec3,
    /// `v · cross = a × v` for row vectors `v` (`[3, 3]`).
    cross: Tensor<2>,
    /// `v · outer = a (a · v)` (`[3, 3]`).
    outer: Tensor<2>,
    /// SDF of the base, base frame (metres of the unscaled object).
    pub base_sdf: SdfGridTensor,
    /// SDF of the primary part, part rest frame.
    pub part_sdf: SdfGridTensor,
    /// Candidate contact vertices: the nearest part-surface point of each of the K basis
    /// points, part rest frame, `[K, 3]`.
    pub contact_vertices: Tensor<2>,
}

impl ObjectTensors {
    /// Part rest frame (unscaled) → canonical frame at per-frame joint values.
    ///
    /// # Shapes
    /// - `points`: `[F, N, 3]` or `[1, N, 3]` broadcast over frames; `state`: `[F]`
    /// - output: `[F, N, 3]`
    pub fn part_to_canonical(&self, points: Tensor<3>, state: Tensor<1>) -> Tensor<3> {
        let [f] = state.dims();
        let [_, n, _] = points.dims();
        let points = points.expand([f, n, 3]);
        let moved = match self.kind {
            JointKind::Revolute => self.rotate_about_pivot(points, state),
            JointKind::Prismatic => {
                points
                    + self.axis_tensor(&state.device()).reshape([1, 1, 3]).expand([f, n, 3])
                        * state.reshape([f, 1, 1]).expand([f, n, 3])
            }
        };
        moved.mul_scalar(self.scale)
    }

    /// Canonical frame → part rest frame (unscaled): the inverse of [`Self::part_to_canonical`].
    pub fn canonical_to_part(&self, points: Tensor<3>, state: Tensor<1>) -> Tensor<3> {
        let [f, n, _] = points.dims();
        let unscaled = points.div_scalar(self.scale);
        match self.kind {
            JointKind::Revolute => self.rotate_about_pivot(unscaled, state.neg()),
            JointKind::Prismatic => {
                unscaled
                    - self.axis_tensor(&state.device()).reshape([1, 1, 3]).expand([f, n, 3])
                        * state.reshape([f, 1, 1]).expand([f, n, 3])
            }
        }
    }

    /// Canonical frame → base frame (unscaled).
    pub fn canonical_to_base(&self, points: Tensor<3>) -> Tensor<3> {
        points.div_scalar(self.scale)
    }

    /// Signed distance (canonical metres, negative inside) of canonical points to the base and
    /// to the part at per-frame states.
    ///
    /// # Shapes
    /// - `points`: `[F, N, 3]`, `state`: `[F]` → two `[F, N]`
    pub fn signed_distances(&self, points: Tensor<3>, state: Tensor<1>) -> (Tensor<2>, Tensor<2>) {
        let [f, n, _] = points.dims();
        let base = self
            .base_sdf
            .sample(self.canonical_to_base(points.clone()).reshape([f * n, 3]))
            .reshape([f, n])
            .mul_scalar(self.scale);
        let part = self
            .part_sdf
            .sample(self.canonical_to_part(points, state).reshape([f * n, 3]))
            .reshape([f, n])
            .mul_scalar(self.scale);
        (base, part)
    }

    fn axis_tensor(&self, device: &Device) -> Tensor<1> {
        Tensor::from_data(TensorData::new(self.axis.to_array().to_vec(), [3]), device)
    }

    /// Rodrigues on row vectors: `p + R(θ)(v − p)`, `R(θ)u = u cosθ + (a×u) sinθ + a(a·u)(1 − cosθ)`.
    fn rotate_about_pivot(&self, points: Tensor<3>, angle: Tensor<1>) -> Tensor<3> {
        let [f, n, _] = points.dims();
        let device = points.device();
        let pivot =
            Tensor::<1>::from_data(TensorData::new(self.pivot.to_array().to_vec(), [3]), &device)
                .reshape([1, 1, 3])
                .expand([f, n, 3]);
        let u = points - pivot.clone();
        let flat = u.clone().reshape([f * n, 3]);
        let cross = flat.clone().matmul(self.cross.clone()).reshape([f, n, 3]);
        let along = flat.matmul(self.outer.clone()).reshape([f, n, 3]);
        let cos = angle.clone().cos().reshape([f, 1, 1]).expand([f, n, 3]);
        let sin = angle.sin().reshape([f, 1, 1]).expand([f, n, 3]);
        pivot + u * cos.clone() + cross * sin + along * (cos.neg() + 1.0)
    }
}

/// Everything constant across DNO iterations.
#[derive(Clone, Debug)]
pub struct DnoScene {
    pub layout: MotionLayout,
    mean: Tensor<3>,
    std: Tensor<3>,
    pub skeleton: SkeletonTensors,
    /// The collision subset of the body mesh.
    pub skin: SkinTensors,
    pub object: Option<ObjectTensors>,
    /// Contact radius in metres (canonical).
    pub contact_radius_m: f32,
}

/// Decoded clip, canonical frame, differentiable w.r.t. the normalised motion.
#[derive(Clone, Debug)]
pub struct MotionTensors {
    /// Global joint positions `[F, NUM_JOINTS, 3]`.
    pub joints: Tensor<3>,
    /// Hand effectors by forward kinematics of the rotations (what the rendered body does),
    /// `[F, 12, 3]`.
    pub effectors: Tensor<3>,
    /// The model's own effector channels (its intent; detached), `[F, 12, 3]`.
    pub predicted_effectors: Tensor<3>,
    /// Joint value of the part per frame, clamped into its limits, `[F]`.
    pub state: Tensor<1>,
    /// Skinned collision vertices `[F, N, 3]`.
    pub vertices: Tensor<3>,
}

impl DnoScene {
    pub fn new(
        bundle: &ModelBundle,
        body: &Body,
        scene: &Scene,
        config: &DnoConfig,
        device: &Device,
    ) -> Result<Self> {
        config.validate()?;
        let conditioning = bundle.config.denoiser.conditioning;
        if !conditioning.has_dynamic_bps() {
            // L_contact reads the predicted per-frame contacts, which only GIRAF's layout has.
            return Err(crate::error::Error::invalid(format!("dno: the model's conditioning is {:?}, which predicts no per-frame contacts; DNO needs a GIRAF model", conditioning.name())));
        }
        let layout = bundle.config.denoiser.layout();
        let w = layout.width();
        let row =
            |v: &[f32]| Tensor::<3>::from_data(TensorData::new(v.to_vec(), [1, 1, w]), device);
        let skeleton = SkeletonTensors::new(&body.skeleton, device);
        let subset = crate::model::config::farthest_point_subset(
            &body.mesh.positions,
            config.collision_vertices,
        );
        let rest: Vec<Vec3> = subset.iter().map(|&i| body.mesh.positions[i]).collect();
        let weights = crate::skeleton::SkinWeights {
            joints: subset.iter().map(|&i| body.skin.joints[i]).collect(),
            weights: subset.iter().map(|&i| body.skin.weights[i]).collect(),
        };
        let skin = SkinTensors::new(&body.skeleton, &rest, &weights, device);
        let object = match &scene.object {
            None => None,
            Some((_, o)) => {
                let part = o.primary();
                let grid =
                    SdfGridConfig { resolution: config.sdf_resolution, ..SdfGridConfig::default() };
                let base_sdf = SdfGrid::from_mesh(&o.base, &grid)
                    .map_err(|e| Error::invalid(format!("DNO: SDF of {:?}'s base: {e}", o.name)))?;
                let part_sdf = SdfGrid::from_mesh(&part.mesh, &grid)
                    .map_err(|e| Error::invalid(format!("DNO: SDF of {:?}'s part: {e}", o.name)))?;
                let d = &bundle.config.denoiser;
                let bps = DynamicBps::new(&part.mesh, d.bps_config())?;
                let norm = bps.normalization;
                let verts: Vec<Vec3> =
                    bps.nearest_surface_points().iter().map(|q| norm.denormalize(*q)).collect();
                let a = part.joint.axis.normalize();
                let m3 = |m: [f32; 9]| {
                    Tensor::<2>::from_data(TensorData::new(m.to_vec(), [3, 3]), device)
                };
                Some(ObjectTensors {
                    kind: part.joint.kind,
                    scale: o.placement.scale,
                    limits: part.joint.limits,
                    pivot: part.joint.pivot,
                    axis: a,
                    cross: m3([0.0, a.z, -a.y, -a.z, 0.0, a.x, a.y, -a.x, 0.0]),
                    outer: m3([
                        a.x * a.x,
                        a.x * a.y,
                        a.x * a.z,
                        a.y * a.x,
                        a.y * a.y,
                        a.y * a.z,
                        a.z * a.x,
                        a.z * a.y,
                        a.z * a.z,
                    ]),
                    base_sdf: base_sdf.to_tensor(device),
                    part_sdf: part_sdf.to_tensor(device),
                    contact_vertices: crate::features::bps_tensor::points_tensor(&verts, device),
                })
            }
        };
        Ok(Self {
            layout,
            mean: row(&bundle.stats.mean),
            std: row(&bundle.stats.std),
            skeleton,
            skin,
            object,
            contact_radius_m: config.contact_radius_m,
        })
    }

    /// Normalised clip `[1, F, W]` → canonical-frame motion quantities.
    pub fn decode(&self, x: Tensor<3>) -> MotionTensors {
        let [_, f, w] = x.dims();
        let x = (x * self.std.clone().expand([1, f, w]) + self.mean.clone().expand([1, f, w]))
            .reshape([f, w]);
        let l = &self.layout;
        let root = x.clone().narrow(1, l.root_translation.offset, 3);
        let rot = matrix_from_6d_tensor(
            x.clone()
                .narrow(1, l.rotations_6d.offset, l.rotations_6d.len)
                .reshape([f * NUM_JOINTS, 6]),
        )
        .reshape([f, NUM_JOINTS, 3, 3]);
        let frames = self.skeleton.forward_kinematics(rot, root);
        let effectors = self.skeleton.hand_effectors(&frames);
        let predicted_effectors = x
            .clone()
            .narrow(1, l.effectors.offset, l.effectors.len)
            .reshape([f, NUM_HAND_EFFECTORS, 3])
            .detach();
        let raw_state = x.narrow(1, l.object_state.offset, 1).reshape([f]);
        let state = match &self.object {
            Some(o) => raw_state.clamp(o.limits.0, o.limits.1),
            None => raw_state,
        };
        let vertices = skin_vertices_tensor(&self.skin, &frames);
        MotionTensors { joints: frames.positions, effectors, predicted_effectors, state, vertices }
    }
}
