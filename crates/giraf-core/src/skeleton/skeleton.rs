//! The rest skeleton of a body: where each joint sits in the rest pose and where the fingertips are.
//!
//! Convention (as SMPL-X): every joint's rest frame has world axes (rest rotations are identity),
//! so a pose is a set of local rotations relative to the rest pose, and a joint's rest offset
//! from its parent is simply the difference of their rest positions. World is y-up, metres, the
//! body faces +z and its left side is +x; feet rest on y = 0.
use glam::{Mat3, Vec3};
use serde::{Deserialize, Serialize};

use super::joints::{FINGERTIP_NAMES, JOINT_NAMES, NUM_JOINTS, PARENTS};
use crate::error::{Error, Result};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Skeleton {
    /// Rest-pose world position of each joint, in GIRAF joint order (metres).
    pub rest_positions: Vec<Vec3>,
    /// Rest-pose world position of each fingertip site (`FINGERTIP_NAMES` order, metres).
    pub fingertip_rest_positions: Vec<Vec3>,
}

impl Skeleton {
    pub fn new(rest_positions: Vec<Vec3>, fingertip_rest_positions: Vec<Vec3>) -> Result<Self> {
        if rest_positions.len() != NUM_JOINTS {
            return Err(Error::invalid(format!(
                "skeleton needs {NUM_JOINTS} joints, got {}",
                rest_positions.len()
            )));
        }
        if fingertip_rest_positions.len() != FINGERTIP_NAMES.len() {
            return Err(Error::invalid(format!(
                "skeleton needs {} fingertips, got {}",
                FINGERTIP_NAMES.len(),
                fingertip_rest_positions.len()
            )));
        }
        if let Some(i) = rest_positions.iter().position(|p| !p.is_finite()) {
            return Err(Error::invalid(format!(
                "rest position of {} is not finite",
                JOINT_NAMES[i]
            )));
        }
        Ok(Self { rest_positions, fingertip_rest_positions })
    }

    /// Offset of each joint from its parent in the rest pose; for the root, its rest position.
    pub fn rest_offsets(&self) -> Vec<Vec3> {
        (0..NUM_JOINTS)
            .map(|j| match PARENTS[j] {
                p if p < 0 => self.rest_positions[j],
                p => self.rest_positions[j] - self.rest_positions[p as usize],
            })
            .collect()
    }

    /// Offset of each fingertip from its distal phalanx joint, in that joint's frame.
    pub fn fingertip_offsets(&self) -> Vec<Vec3> {
        super::joints::hand_effector_sites()
            .iter()
            .filter_map(|s| match *s {
                super::joints::EffectorSite::Fingertip { tip, phalanx } => {
                    Some((tip, self.fingertip_rest_positions[tip] - self.rest_positions[phalanx]))
                }
                _ => None,
            })
            .fold(vec![Vec3::ZERO; FINGERTIP_NAMES.len()], |mut acc, (tip, off)| {
                acc[tip] = off;
                acc
            })
    }

    /// The rest pose: identity rotations, pelvis at its rest position.
    pub fn rest_pose(&self) -> Pose {
        Pose {
            root_translation: self.rest_positions[0],
            rotations: vec![Mat3::IDENTITY; NUM_JOINTS],
        }
    }
}

/// A body pose: the pelvis position in world and each joint's rotation relative to its rest frame
/// (the root's is its global orientation).
#[derive(Clone, Debug, PartialEq)]
pub struct Pose {
    /// World position of the pelvis joint (metres).
    pub root_translation: Vec3,
    /// Local rotation of each joint (`NUM_JOINTS` entries).
    pub rotations: Vec<Mat3>,
}

impl Pose {
    pub fn validate(&self) -> Result<()> {
        if self.rotations.len() != NUM_JOINTS {
            return Err(Error::invalid(format!(
                "pose needs {NUM_JOINTS} rotations, got {}",
                self.rotations.len()
            )));
        }
        if !self.root_translation.is_finite() {
            return Err(Error::invalid("pose root translation is not finite"));
        }
        if let Some(j) = self.rotations.iter().position(|r| !r.is_finite()) {
            return Err(Error::invalid(format!(
                "pose rotation of {} is not finite",
                JOINT_NAMES[j]
            )));
        }
        Ok(())
    }
}
