//! The articulation joint of a movable part and the object state S_o of the paper.
use glam::{Affine3A, Quat, Vec3};

use crate::error::{Error, Result};

/// How a movable part moves relative to the base.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum JointKind {
    /// Rotation about `axis` through `pivot`; joint value in radians (doors).
    Revolute,
    /// Translation along `axis`; joint value in metres (drawers).
    Prismatic,
}

impl JointKind {
    /// The glTF extras spelling: `"revolute"` or `"prismatic"`.
    pub fn as_str(self) -> &'static str {
        match self {
            JointKind::Revolute => "revolute",
            JointKind::Prismatic => "prismatic",
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "revolute" => Some(JointKind::Revolute),
            "prismatic" => Some(JointKind::Prismatic),
            _ => None,
        }
    }
}

/// One joint, expressed in the object's base frame (y up, front +z, metres).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArticulationJoint {
    pub kind: JointKind,
    /// Unit axis in the base frame. Revolute: positive angles rotate right-handed about it.
    /// Prismatic: positive values slide along it.
    pub axis: Vec3,
    /// A point on the rotation axis (base frame, metres); unused by prismatic joints.
    pub pivot: Vec3,
    /// (lo, hi) joint range: radians (revolute) or metres (prismatic). 0 is the closed rest pose.
    pub limits: (f32, f32),
}

impl ArticulationJoint {
    /// Checks the axis is unit length and finite, the pivot finite and `lo <= hi`.
    pub fn validate(&self, what: &str) -> Result<()> {
        if !self.axis.is_finite() || (self.axis.length() - 1.0).abs() > 1e-4 {
            return Err(Error::invalid(format!(
                "{what}: joint axis {} is not a finite unit vector",
                self.axis
            )));
        }
        if !self.pivot.is_finite() {
            return Err(Error::invalid(format!(
                "{what}: joint pivot {} is not finite",
                self.pivot
            )));
        }
        let (lo, hi) = self.limits;
        if !lo.is_finite() || !hi.is_finite() || lo > hi {
            return Err(Error::invalid(format!(
                "{what}: joint limits ({lo}, {hi}) need finite lo <= hi"
            )));
        }
        Ok(())
    }

    /// Base-frame transform of the part at joint value `value` (radians or metres). The value is
    /// used as given; clamp it first with [`ArticulationJoint::clamp`] if it may be out of range.
    pub fn transform(&self, value: f32) -> Affine3A {
        match self.kind {
            JointKind::Revolute => {
                let r = Affine3A::from_quat(Quat::from_axis_angle(self.axis, value));
                Affine3A::from_translation(self.pivot) * r * Affine3A::from_translation(-self.pivot)
            }
            JointKind::Prismatic => Affine3A::from_translation(self.axis * value),
        }
    }

    /// `value` clamped into the limits; NaN maps to the lower limit.
    pub fn clamp(&self, value: f32) -> f32 {
        if value.is_nan() {
            self.limits.0
        } else {
            value.clamp(self.limits.0, self.limits.1)
        }
    }
}

/// The paper's object state S_o = {hinge angle, translation of the movable part}.
///
/// Only the component matching the primary part's joint kind is meaningful: `hinge_angle`
/// (radians) for a revolute door, `translation` (metres) for a prismatic drawer; the other one
/// must be 0. Both 0 is the closed rest pose.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ObjectState {
    /// Door opening angle in radians.
    pub hinge_angle: f32,
    /// Drawer slide-out in metres.
    pub translation: f32,
}

impl ObjectState {
    /// The closed rest pose.
    pub const CLOSED: ObjectState = ObjectState { hinge_angle: 0.0, translation: 0.0 };

    /// The state whose `kind` component is `value` (and the other 0).
    pub fn from_joint_value(kind: JointKind, value: f32) -> Self {
        match kind {
            JointKind::Revolute => Self { hinge_angle: value, translation: 0.0 },
            JointKind::Prismatic => Self { hinge_angle: 0.0, translation: value },
        }
    }

    /// The component that drives a joint of this kind.
    pub fn joint_value(&self, kind: JointKind) -> f32 {
        match kind {
            JointKind::Revolute => self.hinge_angle,
            JointKind::Prismatic => self.translation,
        }
    }

    /// Checks the state against a joint: finite, the driving component within the limits
    /// (1e-5 slack), the other component 0.
    pub fn validate(&self, joint: &ArticulationJoint, what: &str) -> Result<()> {
        if !self.hinge_angle.is_finite() || !self.translation.is_finite() {
            return Err(Error::invalid(format!("{what}: object state {self:?} is not finite")));
        }
        let (value, other, unit, other_name) = match joint.kind {
            JointKind::Revolute => (self.hinge_angle, self.translation, "rad", "translation"),
            JointKind::Prismatic => (self.translation, self.hinge_angle, "m", "hinge_angle"),
        };
        let (lo, hi) = joint.limits;
        if value < lo - 1e-5 || value > hi + 1e-5 {
            return Err(Error::invalid(format!(
                "{what}: {} joint value {value} {unit} is outside its limits [{lo}, {hi}]",
                joint.kind.as_str()
            )));
        }
        if other.abs() > 1e-5 {
            return Err(Error::invalid(format!(
                "{what}: {other_name} is {other} but the movable part is {}; it must be 0",
                joint.kind.as_str()
            )));
        }
        Ok(())
    }

    /// The nearest valid state for `joint`: driving component clamped (NaN → lower limit), the
    /// other component 0.
    pub fn clamped(&self, joint: &ArticulationJoint) -> Self {
        Self::from_joint_value(joint.kind, joint.clamp(self.joint_value(joint.kind)))
    }
}
