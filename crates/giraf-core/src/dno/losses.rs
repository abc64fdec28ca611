//! The three DNO losses on a decoded clip ([`MotionTensors`]), as differentiable tensor ops with
//! no reads (they run inside the browser's WebGPU graph too). Each returns a `[1]` tensor.
use burn::tensor::Tensor;

use super::scene::{DnoScene, MotionTensors, ObjectTensors};
use crate::features::bps_tensor::MIN_DIST_SQ;
use crate::skeleton::EFFECTORS_PER_HAND;

/// The three loss values of one evaluation, `[1]` each.
#[derive(Clone, Debug)]
pub struct LossTerms {
    pub contact: Tensor<1>,
    pub collision: Tensor<1>,
    pub smooth: Tensor<1>,
}

/// Squared distances between every point of `a` and every point of `b`, per frame.
///
/// # Shapes
/// - `a`: `[F, A, 3]`, `b`: `[F, B, 3]` → `[F, A, B]`
fn pairwise_sq(a: Tensor<3>, b: Tensor<3>) -> Tensor<3> {
    let [f, na, _] = a.dims();
    let [_, nb, _] = b.dims();
    (a.unsqueeze_dim::<4>(2).expand([f, na, nb, 3])
        - b.unsqueeze_dim::<4>(1).expand([f, na, nb, 3]))
    .powi_scalar(2)
    .sum_dim(3)
    .reshape([f, na, nb])
}

/// Per hand, the smallest value over its effectors: `[F, 12, K]` → `[F, 2, K]`.
fn per_hand_min(x: Tensor<3>) -> Tensor<3> {
    let [f, _, k] = x.dims();
    x.reshape([f, 2, EFFECTORS_PER_HAND, k]).min_dim(2).reshape([f, 2, k])
}

/// The contact labels the model predicts: `[F, 2, K]` (1.0 where contact vertex k belongs to
/// hand h at frame f). A vertex is a contact vertex of a hand when one of the hand's predicted
/// effectors is within the contact radius of it, both taken at the predicted object state.
/// Detached: labels say *where* contact should be; the loss must not win by moving them away.
pub fn predicted_contact_labels(
    object: &ObjectTensors,
    motion: &MotionTensors,
    radius_m: f32,
) -> Tensor<3> {
    let [f, k] = [motion.state.dims()[0], object.contact_vertices.dims()[0]];
    let state = motion.state.clone().detach();
    let hands = object.canonical_to_part(motion.predicted_effectors.clone(), state);
    let verts = object.contact_vertices.clone().unsqueeze_dim::<3>(0).expand([f, k, 3]);
    let d2 = per_hand_min(pairwise_sq(hands, verts)).mul_scalar(object.scale * object.scale);
    d2.lower_equal_elem(radius_m * radius_m).float().detach()
}

/// L_contact: mean over the contact vertices `labels` marks (at the object's state of their
/// frame) of the squared distance to the nearest effector of their hand (forward kinematics),
/// m². Gradients reach both the body (the hands move to the part) and the object state (the
/// part follows the hands). Zero when no contact is predicted.
pub fn contact_loss(scene: &DnoScene, motion: &MotionTensors, labels: &Tensor<3>) -> Tensor<1> {
    let device = motion.state.device();
    let Some(object) = &scene.object else { return Tensor::zeros([1], &device) };
    let labels = labels.clone();
    let verts = object.part_to_canonical(
        object.contact_vertices.clone().unsqueeze_dim::<3>(0),
        motion.state.clone(),
    ); // [F, K, 3]
    let d2 = per_hand_min(pairwise_sq(motion.effectors.clone(), verts)); // [F, 2, K]
    (d2 * labels.clone()).sum().div(labels.sum().clamp_min(1.0))
}

/// L_collision: mean over frames and collision vertices of how deep each vertex is inside the
/// base or the part (metres; 0 outside), SDFs at the frame's object state.
pub fn collision_loss(scene: &DnoScene, motion: &MotionTensors) -> Tensor<1> {
    let device = motion.state.device();
    let Some(object) = &scene.object else { return Tensor::zeros([1], &device) };
    let (base, part) = object.signed_distances(motion.vertices.clone(), motion.state.clone());
    (base.neg().clamp_min(0.0) + part.neg().clamp_min(0.0)).mean()
}

/// L_smooth = mean over frames and joints of ‖J_p[f+1] − J_p[f]‖ on global joint positions (m).
pub fn smooth_loss(motion: &MotionTensors) -> Tensor<1> {
    let [f, j, _] = motion.joints.dims();
    if f < 2 {
        return Tensor::zeros([1], &motion.joints.device());
    }
    let v = motion.joints.clone().narrow(0, 1, f - 1) - motion.joints.clone().narrow(0, 0, f - 1);
    v.powi_scalar(2).sum_dim(2).reshape([f - 1, j]).add_scalar(MIN_DIST_SQ).sqrt().mean()
}

/// The three losses; `labels` are the contact labels to hold ([`predicted_contact_labels`]).
pub fn all_losses(scene: &DnoScene, motion: &MotionTensors, labels: &Tensor<3>) -> LossTerms {
    LossTerms {
        contact: contact_loss(scene, motion, labels),
        collision: collision_loss(scene, motion),
        smooth: smooth_loss(motion),
    }
}

/// The labels of a scene: [`predicted_contact_labels`], or an empty `[F, 2, 1]` set without an
/// object.
pub fn scene_contact_labels(scene: &DnoScene, motion: &MotionTensors) -> Tensor<3> {
    match &scene.object {
        Some(o) => predicted_contact_labels(o, motion, scene.contact_radius_m),
        None => Tensor::zeros([motion.state.dims()[0], 2, 1], &motion.state.device()),
    }
}
