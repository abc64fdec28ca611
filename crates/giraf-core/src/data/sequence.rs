//! [`MotionSequence`]: one training sequence — the body's pose and the object's state on every
//! frame, its text, and where it came from. Everything the data engine makes (synthetic
//! sequences, augmented copies, ParaHome imports) is one of these; the per-frame labels the model
//! trains on (`super::labels`) are derived from it, never stored instead of it.
use glam::{Mat3, Vec3};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::object::{ArticulatedObject, CatalogParams, ObjectCategory, Placement};
use crate::skeleton::joints::{JOINT_NAMES, NUM_JOINTS};
use crate::skeleton::Pose;

/// Frame rate of every GIRAF sequence (ParaHome's capture rate).
pub const FPS: f32 = 30.0;

/// Which hand(s) a sequence uses on the object.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HandUse {
    Left,
    Right,
    Both,
    /// Locomotion only: no object contact.
    None,
}

impl HandUse {
    pub fn name(self) -> &'static str {
        match self {
            HandUse::Left => "left",
            HandUse::Right => "right",
            HandUse::Both => "both",
            HandUse::None => "none",
        }
    }

    /// Whether the left / right hand takes part.
    pub fn uses(self) -> [bool; 2] {
        match self {
            HandUse::Left => [true, false],
            HandUse::Right => [false, true],
            HandUse::Both => [true, true],
            HandUse::None => [false, false],
        }
    }
}

/// What happens in a sequence (drives the text and the object-state script).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Action {
    /// Pure locomotion (no object interaction), BABEL-like.
    Locomotion,
    Open,
    Close,
    OpenClose,
    /// Open, reach inside and take something out, close.
    TakeOut,
    /// Open, reach inside and put something in, close.
    PutIn,
}

impl Action {
    pub fn all() -> [Action; 6] {
        use Action::*;
        [Locomotion, Open, Close, OpenClose, TakeOut, PutIn]
    }

    pub fn name(self) -> &'static str {
        match self {
            Action::Locomotion => "locomotion",
            Action::Open => "open",
            Action::Close => "close",
            Action::OpenClose => "open_close",
            Action::TakeOut => "take_out",
            Action::PutIn => "put_in",
        }
    }
}

/// A labelled frame range `[start, end)` (a motion phase such as "approach" or "open").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Segment {
    pub start: usize,
    pub end: usize,
    pub label: String,
}

/// How to rebuild the sequence's object.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ObjectSpec {
    /// A procedural catalog object.
    Catalog { category: String, params: CatalogParams },
    /// A GIRAF-convention object GLB (see docs/objects.md), path relative to the dataset root.
    Glb { name: String, path: String },
}

impl ObjectSpec {
    pub fn catalog(category: ObjectCategory, params: CatalogParams) -> Self {
        ObjectSpec::Catalog { category: category.name().into(), params }
    }

    /// The object's category name (catalog name, or the GLB's name).
    pub fn category(&self) -> &str {
        match self {
            ObjectSpec::Catalog { category, .. } => category,
            ObjectSpec::Glb { name, .. } => name,
        }
    }

    /// Builds a catalog object (GLB objects are loaded by the caller, who knows the root).
    pub fn build_catalog(&self, placement: Placement) -> Result<ArticulatedObject> {
        match self {
            ObjectSpec::Catalog { category, params } => {
                let mut o =
                    ArticulatedObject::from_catalog(ObjectCategory::from_name(category)?, params)?;
                o.placement = placement;
                Ok(o)
            }
            ObjectSpec::Glb { path, .. } => Err(Error::invalid(format!(
                "object {path:?} is a GLB; load it with ObjectSpec::load"
            ))),
        }
    }

    /// Builds the object: catalog objects from their parameters, GLB objects from
    /// `root/path`.
    #[cfg(not(target_arch = "wasm32"))]
    pub fn load(&self, root: &std::path::Path, placement: Placement) -> Result<ArticulatedObject> {
        match self {
            ObjectSpec::Catalog { .. } => self.build_catalog(placement),
            ObjectSpec::Glb { path, .. } => {
                let file = root.join(path);
                let bytes = crate::error::read_file(&file)?;
                let mut o = ArticulatedObject::from_glb(&bytes, &file.display().to_string())?;
                o.placement = placement;
                Ok(o)
            }
        }
    }
}

/// Where a sequence came from, so every corpus entry can be regenerated.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// `"synth"`, `"augment"` or `"parahome"`.
    pub generator: String,
    /// Seed of the generator (synthetic and augmented sequences).
    pub seed: u64,
    /// For augmented sequences: the id of the source sequence.
    pub parent: Option<String>,
    /// Free-form details (augmentation offsets, ParaHome sequence path, …).
    pub detail: String,
}

/// One sequence at [`FPS`] frames per second.
#[derive(Clone, Debug, PartialEq)]
pub struct MotionSequence {
    /// Unique id within a corpus (e.g. `"synth-000042"`).
    pub id: String,
    pub fps: f32,
    /// Body pose per frame.
    pub poses: Vec<Pose>,
    /// The object (absent for locomotion-only sequences far from any object) and its placement.
    pub object: Option<(ObjectSpec, Placement)>,
    /// Joint value of the object's primary part per frame (radians or metres; 0 = closed).
    /// Empty when there is no object.
    pub object_states: Vec<f32>,
    /// The text description ("a person opens the microwave with the left hand").
    pub text: String,
    pub action: Action,
    pub hands: HandUse,
    /// Ground-truth grasp flags per frame: [left, right] hand holds the part.
    pub hand_contact: Vec<[bool; 2]>,
    /// Ground-truth foot plants per frame: [left, right] foot is planted on the floor.
    pub foot_contact: Vec<[bool; 2]>,
    /// Motion phases ("approach", "reach", "open", …), covering the sequence in order.
    pub segments: Vec<Segment>,
    pub provenance: Provenance,
}

impl MotionSequence {
    pub fn num_frames(&self) -> usize {
        self.poses.len()
    }

    pub fn duration_secs(&self) -> f32 {
        self.poses.len() as f32 / self.fps
    }

    /// Checks lengths, finiteness and rotation validity; errors name the sequence, frame and
    /// joint.
    pub fn validate(&self) -> Result<()> {
        let what = |s: String| Error::invalid(format!("sequence {:?}: {s}", self.id));
        let f = self.poses.len();
        if f == 0 {
            return Err(what("has no frames".into()));
        }
        if !(self.fps.is_finite() && self.fps > 0.0) {
            return Err(what(format!("fps {} must be positive", self.fps)));
        }
        for (i, p) in self.poses.iter().enumerate() {
            if p.rotations.len() != NUM_JOINTS {
                return Err(what(format!(
                    "frame {i}: {} rotations, expected {NUM_JOINTS}",
                    p.rotations.len()
                )));
            }
            if !p.root_translation.is_finite() {
                return Err(what(format!("frame {i}: root translation is not finite")));
            }
            for (j, r) in p.rotations.iter().enumerate() {
                if !is_rotation(r) {
                    return Err(what(format!(
                        "frame {i}: rotation of {} is not a rotation matrix",
                        JOINT_NAMES[j]
                    )));
                }
            }
        }
        let per_frame =
            [("hand_contact", self.hand_contact.len()), ("foot_contact", self.foot_contact.len())];
        for (name, n) in per_frame {
            if n != f {
                return Err(what(format!("{name} has {n} frames, poses have {f}")));
            }
        }
        match &self.object {
            Some(_) if self.object_states.len() != f => {
                return Err(what(format!(
                    "object_states has {} frames, poses have {f}",
                    self.object_states.len()
                )))
            }
            None if !self.object_states.is_empty() => {
                return Err(what("has object states but no object".into()))
            }
            _ => {}
        }
        if let Some(i) = self.object_states.iter().position(|v| !v.is_finite()) {
            return Err(what(format!("frame {i}: object state is not finite")));
        }
        if let Some((_, placement)) = &self.object {
            placement.validate(&format!("sequence {:?}", self.id))?;
        }
        for s in &self.segments {
            if s.start >= s.end || s.end > f {
                return Err(what(format!(
                    "segment {:?} [{}, {}) is outside [0, {f})",
                    s.label, s.start, s.end
                )));
            }
        }
        Ok(())
    }

    /// Checks that the sequence can be drawn or exported with `object`: the object itself is
    /// valid and the sequence has a part state for every frame (a sequence made without an
    /// object has none). What every writer that takes an optional object asks first.
    pub fn validate_with_object(
        &self,
        object: Option<&crate::object::ArticulatedObject>,
    ) -> Result<()> {
        self.validate()?;
        if let Some(o) = object {
            o.validate()?;
            if self.object_states.len() != self.num_frames() {
                return Err(Error::invalid(format!(
                    "sequence {:?}: an object was given but object_states has {} frames, poses have {}",
                    self.id,
                    self.object_states.len(),
                    self.num_frames()
                )));
            }
        }
        Ok(())
    }

    /// Checks one pose: 52 finite rotation matrices and a finite root.
    pub fn validate_pose(p: &Pose, what: &str) -> Result<()> {
        if p.rotations.len() != NUM_JOINTS {
            return Err(Error::invalid(format!(
                "{what}: {} rotations, expected {NUM_JOINTS}",
                p.rotations.len()
            )));
        }
        if !p.root_translation.is_finite() {
            return Err(Error::invalid(format!("{what}: root translation is not finite")));
        }
        if let Some(j) = p.rotations.iter().position(|r| !is_rotation(r)) {
            return Err(Error::invalid(format!(
                "{what}: rotation of {} is not a rotation matrix",
                JOINT_NAMES[j]
            )));
        }
        Ok(())
    }

    /// The object built at its placement (catalog objects only; see [`ObjectSpec::load`]).
    pub fn catalog_object(&self) -> Result<Option<ArticulatedObject>> {
        self.object.as_ref().map(|(spec, placement)| spec.build_catalog(*placement)).transpose()
    }

    /// Pelvis positions per frame.
    pub fn root_path(&self) -> Vec<Vec3> {
        self.poses.iter().map(|p| p.root_translation).collect()
    }
}

/// Orthonormal with determinant +1 (to 1e-3).
pub fn is_rotation(r: &Mat3) -> bool {
    if !r.is_finite() {
        return false;
    }
    let rtr = r.transpose() * *r;
    let id = Mat3::IDENTITY;
    let err = (0..3).map(|c| (rtr.col(c) - id.col(c)).abs().max_element()).fold(0.0, f32::max);
    err < 1e-3 && (r.determinant() - 1.0).abs() < 1e-3
}
