//! Contact-based augmentation (the paper's): detect the hand–object contacts of a sequence,
//! relocate the object on a grid and rescale it, map the contacts onto the transformed object,
//! and re-solve the body — the root shifted smoothly over the approach so the locomotion leads
//! to the new stance, the feet re-planted (each plant moves rigidly, so nothing skates), the
//! arms re-solved with CCD IK under joint limits so the hands land on the mapped contacts.
//!
//! The grid is the paper's 0.1 × 0.2 × 0.7 m at 0.1 m resolution, in the object's frame
//! (x lateral, y height, z toward / away from the person), centred on the original placement.
//! Height offsets are realised through the catalog parameters (a taller counter under the
//! microwave, a higher drawer or handle) rather than by floating the object off the floor.
use glam::{Mat3, Quat, Vec2, Vec3};
use serde::{Deserialize, Serialize};

use super::ik::{
    arm_chain, set_world_rotation, solve_ccd, solve_leg, world_frames, CcdGoal, CcdSettings,
    Effector,
};
use super::limits::JointLimits;
use super::rig::Rig;
use super::sequence::{MotionSequence, ObjectSpec, Provenance};
use super::trajectory::min_jerk;
use crate::error::{Error, Result};
use crate::geometry::Bvh;
use crate::object::{ArticulatedObject, CatalogParams, JointKind, ObjectCategory, ObjectState};
use crate::rng::SplitMix64;
use crate::skeleton::forward_kinematics;
use crate::skeleton::joints::{Hand, NUM_HAND_EFFECTORS};

/// Grid extent (x, y, z) and resolution, metres.
pub const GRID_EXTENT_M: [f32; 3] = [0.1, 0.2, 0.7];
pub const GRID_RESOLUTION_M: f32 = 0.1;
/// Hand–part distance below which a frame counts as a contact.
pub const CONTACT_DISTANCE_M: f32 = 0.02;

/// The grid values along one axis: `-extent/2 … +extent/2` in steps of the resolution.
pub fn grid_values(extent: f32) -> Vec<f32> {
    let steps = (extent / GRID_RESOLUTION_M).round() as i32;
    (0..=steps).map(|k| -extent * 0.5 + k as f32 * GRID_RESOLUTION_M).collect()
}

/// One augmentation: an offset on the grid (object frame) and a scale factor.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Augmentation {
    pub offset: [f32; 3],
    pub scale: f32,
}

impl Augmentation {
    pub fn sample(rng: &mut SplitMix64, scale_range: (f32, f32)) -> Self {
        let mut pick = |extent: f32| {
            let v = grid_values(extent);
            v[(rng.next_u64() % v.len() as u64) as usize]
        };
        let offset = [pick(GRID_EXTENT_M[0]), pick(GRID_EXTENT_M[1]), pick(GRID_EXTENT_M[2])];
        Self { offset, scale: rng.uniform(scale_range.0, scale_range.1) }
    }
}

/// The transformed object and the catalog parameters it was built with (the height change is
/// dropped when the object's shape cannot take it).
fn transformed_object(
    category: ObjectCategory,
    params: &CatalogParams,
    object: &ArticulatedObject,
    aug: &Augmentation,
) -> Result<(ArticulatedObject, CatalogParams)> {
    let mut p = *params;
    p.scale *= aug.scale;
    let dy = aug.offset[1];
    // Height offsets through the parameters that set where the handle is (in unscaled units).
    let dy_unscaled = dy / p.scale;
    match category {
        ObjectCategory::Microwave => {
            p.stand_height += dy_unscaled;
            p.handle_height += dy_unscaled;
        }
        ObjectCategory::WashingMachine => p.handle_height += dy_unscaled * 0.3,
        _ => p.handle_height += dy_unscaled,
    }
    let (mut o, p) = match ArticulatedObject::from_catalog(category, &p) {
        Ok(o) => (o, p),
        Err(_) => {
            let mut q = *params;
            q.scale *= aug.scale;
            (ArticulatedObject::from_catalog(category, &q)?, q)
        }
    };
    let yaw = object.placement.yaw_rad;
    let d = Quat::from_rotation_y(yaw) * Vec3::new(aug.offset[0], 0.0, aug.offset[2]);
    o.placement = object.placement;
    o.placement.position_xz =
        [object.placement.position_xz[0] + d.x, object.placement.position_xz[1] + d.z];
    Ok((o, p))
}

/// Augments `seq` (whose object is the catalog object `object`). Returns the new sequence and
/// object, or an error if the sequence has no contacts to map or no catalog object.
pub fn augment(
    rig: &Rig,
    limits: &JointLimits,
    seq: &MotionSequence,
    object: &ArticulatedObject,
    aug: &Augmentation,
    id: String,
) -> Result<(MotionSequence, ArticulatedObject)> {
    seq.validate()?;
    let Some((ObjectSpec::Catalog { category, params }, _)) = &seq.object else {
        return Err(Error::invalid(format!(
            "sequence {:?}: augmentation needs a catalog object",
            seq.id
        )));
    };
    let category = ObjectCategory::from_name(category)?;
    let (new_obj, final_params) = transformed_object(category, params, object, aug)?;
    let kind = object.primary().joint.kind;
    let n = seq.num_frames();
    // The joint value maps with the part: drawer travel scales, door angles do not.
    let value_scale = if kind == JointKind::Prismatic {
        new_obj.primary().joint.limits.1 / object.primary().joint.limits.1.max(1e-6)
    } else {
        1.0
    };
    let new_states: Vec<f32> =
        seq.object_states.iter().map(|v| new_obj.primary().joint.clamp(v * value_scale)).collect();

    // 1. Contacts: per frame and hand, the wrist frame relative to the nearest part point.
    let part_bvh = Bvh::build(&object.primary().mesh)?;
    let mut contact = vec![[None::<(Vec3, Vec3, Mat3)>; 2]; n];
    for i in 0..n {
        let st = ObjectState::from_joint_value(kind, seq.object_states[i]);
        let part_from_world = object.world_from_part(object.primary_part, &st).inverse();
        let fk = forward_kinematics(&rig.skeleton, &seq.poses[i]);
        let eff = fk.hand_effectors(&rig.skeleton);
        for h in 0..2 {
            let mut best = (f32::INFINITY, Vec3::ZERO);
            for p in &eff[h * NUM_HAND_EFFECTORS / 2..(h + 1) * NUM_HAND_EFFECTORS / 2] {
                let hit = part_bvh.closest_point(part_from_world.transform_point3(*p))?;
                if hit.distance < best.0 {
                    best = (hit.distance, hit.point);
                }
            }
            if best.0 * object.placement.scale < CONTACT_DISTANCE_M {
                let wrist = rig.arms[h].wrist;
                let w = fk.world_from_joint[wrist];
                let wrist_part = part_from_world.transform_point3(Vec3::from(w.translation));
                let rot_part = Mat3::from(part_from_world.matrix3) * Mat3::from(w.matrix3);
                contact[i][h] = Some((best.1, wrist_part - best.1, rot_part));
            }
        }
    }
    let contact_frames: Vec<usize> =
        (0..n).filter(|&i| contact[i].iter().any(|c| c.is_some())).collect();
    let Some(&first) = contact_frames.first() else {
        return Err(Error::invalid(format!(
            "sequence {:?}: no hand–object contact to map",
            seq.id
        )));
    };
    // Mapped wrist target for a contact: the contact point scales with the part, the hand keeps
    // its offset and orientation relative to the part.
    let s_ratio = aug.scale;
    // The handle may move on the part (a height change moves it along a door): contacts move
    // with it.
    let handle_shift = match (object.primary().handle_center(), new_obj.primary().handle_center()) {
        (Some(a), Some(b)) => b - a * s_ratio,
        _ => Vec3::ZERO,
    };
    let mapped = |i: usize, h: usize| -> Option<(Vec3, Mat3)> {
        let (point, offset, rot) = contact[i][h]?;
        let st = ObjectState::from_joint_value(kind, new_states[i]);
        let t = new_obj.world_from_part(new_obj.primary_part, &st);
        let pos = t.transform_point3(point * s_ratio + handle_shift + offset);
        Some((pos, Mat3::from(t.matrix3) * rot))
    };
    // 2. Root offset: the mean shift of the contact points, ramped in over the approach.
    let (mut shift, mut count) = (Vec3::ZERO, 0);
    for &i in &contact_frames {
        for h in 0..2 {
            if let (Some(m), Some(_)) = (mapped(i, h), contact[i][h]) {
                let fk = forward_kinematics(&rig.skeleton, &seq.poses[i]);
                shift += m.0 - Vec3::from(fk.world_from_joint[rig.arms[h].wrist].translation);
                count += 1;
            }
        }
    }
    let shift = shift / count.max(1) as f32;
    let shift_xz = Vec2::new(shift.x, shift.z);
    let ramp_end = first;
    let weight =
        |i: usize| if i >= ramp_end { 1.0 } else { min_jerk(i as f32 / ramp_end.max(1) as f32) };
    // 3. Feet: each plant moves rigidly by the shift at its middle frame; swings blend.
    let mut foot_shift = vec![[Vec2::ZERO; 2]; n];
    for leg in 0..2 {
        let mut i = 0;
        let mut runs: Vec<(usize, usize)> = Vec::new();
        while i < n {
            if seq.foot_contact[i][leg] {
                let a = i;
                while i < n && seq.foot_contact[i][leg] {
                    i += 1;
                }
                runs.push((a, i));
            } else {
                i += 1;
            }
        }
        for &(a, b) in &runs {
            let w = weight((a + b) / 2);
            for f in &mut foot_shift[a..b] {
                f[leg] = shift_xz * w;
            }
        }
        // Swings between runs blend from the previous plant's shift to the next.
        for k in 0..=runs.len() {
            let a = if k == 0 { 0 } else { runs[k - 1].1 };
            let b = if k == runs.len() { n } else { runs[k].0 };
            if a >= b {
                continue;
            }
            let s0 = if k == 0 { shift_xz * weight(0) } else { foot_shift[a - 1][leg] };
            let s1 = if k == runs.len() { shift_xz * weight(n - 1) } else { foot_shift[b][leg] };
            for i in a..b {
                let u = min_jerk((i - a + 1) as f32 / (b - a + 1) as f32);
                foot_shift[i][leg] = s0.lerp(s1, u);
            }
        }
    }
    // 4. Re-solve every frame.
    let mut poses = Vec::with_capacity(n);
    let mut max_hand_error: f32 = 0.0;
    let blend_frames = 12usize;
    for i in 0..n {
        let orig = &seq.poses[i];
        let (orot, opos) = world_frames(rig, orig);
        let mut pose = orig.clone();
        let w = weight(i);
        pose.root_translation = orig.root_translation + Vec3::new(shift_xz.x, 0.0, shift_xz.y) * w;
        for leg in 0..2 {
            let l = &rig.legs[leg];
            let fs = foot_shift[i][leg];
            let target = opos[l.ankle] + Vec3::new(fs.x, 0.0, fs.y);
            let pole = orot[l.knee] * Vec3::Z;
            solve_leg(
                rig,
                limits,
                &mut pose,
                leg,
                target,
                orot[l.ankle],
                Vec3::new(pole.x, 0.0, pole.z),
            );
            set_world_rotation(limits, &mut pose, l.toe, orot[l.toe]);
        }
        // With both hands working, the spine is left to the gait so one hand's solve cannot
        // pull the other off its target.
        let both = (0..2).all(|h| {
            (i.saturating_sub(blend_frames)..(i + blend_frames + 1).min(n))
                .any(|k| contact[k][h].is_some())
        });
        for hand in Hand::BOTH {
            let h = hand as usize;
            let wrist = rig.arms[h].wrist;
            // Residual hand correction: exact on contact frames, eased in and out around them.
            let (target, rot, on_contact) = if let Some(m) = mapped(i, h) {
                (m.0, m.1, true)
            } else {
                let near = (i.saturating_sub(blend_frames)..(i + blend_frames + 1).min(n))
                    .filter(|&k| contact[k][h].is_some())
                    .min_by_key(|&k| k.abs_diff(i));
                let Some(k) = near else { continue };
                let (ok_rot, ok_pos) = world_frames(rig, &seq.poses[k]);
                let m = mapped(k, h).expect("contact frame");
                let residual =
                    m.0 - (ok_pos[wrist] + Vec3::new(shift_xz.x, 0.0, shift_xz.y) * weight(k));
                let rot_delta = m.1 * ok_rot[wrist].transpose();
                let u = 1.0 - min_jerk(k.abs_diff(i) as f32 / (blend_frames + 1) as f32);
                let r = Mat3::from_quat(Quat::IDENTITY.slerp(Quat::from_mat3(&rot_delta), u));
                (
                    opos[wrist] + Vec3::new(shift_xz.x, 0.0, shift_xz.y) * w + residual * u,
                    r * orot[wrist],
                    false,
                )
            };
            let full = arm_chain(rig, hand);
            let chain = if both { &full[..3] } else { &full[..] };
            // Solve for the knuckles rather than the wrist: if the wrist's limits bend the
            // hand's orientation, the grip point still lands on the contact.
            let knuckles = rig.arms[h].knuckles_from_wrist;
            let err = solve_ccd(
                rig,
                limits,
                &mut pose,
                chain,
                CcdGoal {
                    effector: Effector { joint: wrist, offset: knuckles },
                    target: target + rot * knuckles,
                    end_world_rotation: Some(rot),
                },
                CcdSettings { iterations: 60, tolerance_m: 5e-4 },
            );
            if on_contact {
                max_hand_error = max_hand_error.max(err);
            }
        }
        // Fingers keep their original local rotations (they are already in `pose`).
        poses.push(pose);
    }
    let placement = new_obj.placement;
    let out = MotionSequence {
        id,
        poses,
        object: Some((ObjectSpec::catalog(category, final_params), placement)),
        object_states: new_states,
        provenance: Provenance {
            generator: "augment".into(),
            seed: seq.provenance.seed,
            parent: Some(seq.id.clone()),
            detail: format!("{} handle_shift={handle_shift:?} offset={:?} scale={:.3} max_hand_error_m={max_hand_error:.4} contact_frames={}", category.name(), aug.offset, aug.scale, contact_frames.len()),
        },
        ..seq.clone()
    };
    out.validate()?;
    Ok((out, new_obj))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::labels::Labeller;
    use crate::data::rig::tests::test_rig;
    use crate::data::synth::{sample_interaction, Split};
    use crate::features::BpsConfig;

    #[test]
    fn grid_is_the_papers() {
        assert_eq!(grid_values(0.1).len(), 2);
        assert_eq!(grid_values(0.2).len(), 3);
        assert_eq!(grid_values(0.7).len(), 8);
        assert!((grid_values(0.7)[7] - 0.35).abs() < 1e-6);
    }

    /// After relocation and rescale the hands still touch the part where they touched it.
    #[test]
    fn augmentation_preserves_contact() {
        let rig = test_rig();
        let limits = JointLimits::new(&rig);
        let cfg = BpsConfig { num_points: 64, ..BpsConfig::default() };
        let mut rng = SplitMix64::new(21);
        for seed in [4u64, 7, 12] {
            let (seq, obj) =
                sample_interaction(&rig, &limits, "t".into(), seed, Split::Train).unwrap();
            let aug = Augmentation::sample(&mut rng, (0.9, 1.1));
            let (aseq, aobj) = augment(&rig, &limits, &seq, &obj, &aug, "a".into()).unwrap();
            assert_eq!(
                aobj,
                aseq.catalog_object().unwrap().unwrap(),
                "the stored spec rebuilds the object"
            );
            let before =
                Labeller::new(&rig.skeleton, Some(&obj), &cfg).unwrap().label(&seq).unwrap();
            let after =
                Labeller::new(&rig.skeleton, Some(&aobj), &cfg).unwrap().label(&aseq).unwrap();
            let mut worst: f32 = 0.0;
            let mut frames = 0;
            for i in 0..seq.num_frames() {
                for h in 0..2 {
                    if before.hand_part_distance[i][h] < CONTACT_DISTANCE_M {
                        let dd = (after.hand_part_distance[i][h] - before.hand_part_distance[i][h])
                            .abs();
                        if dd > 0.01 {
                            eprintln!("  frame {i} hand {h}: before {:.4} after {:.4} state {:.3}->{:.3} seg {:?}", before.hand_part_distance[i][h], after.hand_part_distance[i][h], seq.object_states[i], aseq.object_states[i], seq.segments.iter().find(|g| g.start <= i && i < g.end).map(|g| g.label.clone()));
                        }
                        worst = worst.max(dd);
                        frames += 1;
                    }
                }
            }
            eprintln!("seed {seed}: {aug:?}: {frames} contact frames, worst change in hand–part distance {:.2} cm ({})", worst * 100.0, aseq.provenance.detail);
            assert!(frames > 0);
            assert!(worst < 0.01, "contact moved by {worst} m");
            assert!(aseq.poses.iter().all(|p| limits.violations(p).is_empty()));
        }
    }
}
