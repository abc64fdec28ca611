//! The motion file (`giraf-motion-v1`): the raw motion of a generated clip as JSON — what
//! `giraf sample` and the evaluations write, the page downloads, and `giraf export --motion`,
//! the fuzz target and the page's clip transfer read back. One serde struct, every field typed:
//! a missing or mistyped field is an error naming it (the reader used to fall back to defaults
//! with `as_f64().unwrap_or(…)`), and a file of another format version is refused by name.
//!
//! It sits above `request`, `dno` and the intent head, whose records it carries.
use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::data::sequence::{Action, HandUse, MotionSequence, ObjectSpec, Provenance};
use crate::dno::{DnoConfig, IterationReport};
use crate::error::{Error, Result};
use crate::generate::{Generated, Scene};
use crate::model::intent::IntentReading;
use crate::object::{ArticulatedObject, Placement};
use crate::request::Request;
use crate::skeleton::joints::{JOINT_NAMES, NUM_JOINTS};
use crate::skeleton::{Pose, NUM_HAND_EFFECTORS};

/// The format versions a motion file may declare; today one.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum MotionFormat {
    #[serde(rename = "giraf-motion-v1")]
    V1,
}

impl MotionFormat {
    pub const fn name(self) -> &'static str {
        match self {
            MotionFormat::V1 => "giraf-motion-v1",
        }
    }
}

/// The object a clip was generated for: how to rebuild it and where it stood.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MotionObject {
    pub spec: ObjectSpec,
    pub placement: Placement,
}

/// What the network predicted at one model frame (model fps) beside the pose.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelFrameRecord {
    /// Far from the object (the locomotion mask).
    pub locomotion: bool,
    /// The hand effectors (wrists and fingertips), world frame, metres.
    pub effectors: [[f32; 3]; NUM_HAND_EFFECTORS],
    /// Per motion basis point, contact predicted.
    pub contacts: Vec<bool>,
}

/// The three DNO losses of one clip.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DnoLosses {
    /// m² (object vertices to the nearest hand joint).
    pub contact: f32,
    /// m (object SDF at the body's vertices).
    pub collision: f32,
    /// m (global joint accelerations).
    pub smooth: f32,
}

impl DnoLosses {
    /// From `[contact, collision, smooth]` as `dno::Refined` holds them.
    pub fn from_array([contact, collision, smooth]: [f32; 3]) -> Self {
        Self { contact, collision, smooth }
    }
}

/// What the noise optimisation did to a clip.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DnoSummary {
    pub config: DnoConfig,
    pub iterations: Vec<IterationReport>,
    /// The plain sample's losses and the refined clip's.
    pub before: DnoLosses,
    pub after: DnoLosses,
    pub seconds_per_iteration: f64,
}

/// The motion file (see the module doc). The per-frame arrays are empty in the clip transfer's
/// header, which carries them as raw floats instead (`crate::clip_transfer`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MotionFile {
    pub format: MotionFormat,
    pub prompt: String,
    pub seed: u64,
    /// Frames per second of the per-frame arrays (30).
    pub fps: f32,
    /// The joints of `rotations_6d`, in order (the skeleton's).
    pub joint_names: Vec<String>,
    pub object: Option<MotionObject>,
    /// The network's predictions per model frame.
    pub model_frames: Vec<ModelFrameRecord>,
    /// The request that made the clip (every generation through a `Request` has one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub request: Option<Request>,
    /// How the intent head read the prompt (`giraf sample` records it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub intent: Option<IntentReading>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dno: Option<DnoSummary>,
    /// The part's state per frame as the network meant it, before the decoder's hand coupling
    /// (the evaluations record it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub network_states: Option<Vec<f32>>,
    /// Per frame: the root's world position, metres.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub root_translation: Vec<[f32; 3]>,
    /// Per frame: every joint's rotation as 6 numbers (two matrix columns), parent-relative.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub rotations_6d: Vec<Vec<f32>>,
    /// Per frame: the part's joint value (radians or metres); empty without an object.
    #[serde(default)]
    pub object_state: Vec<f32>,
}

impl MotionFile {
    /// The motion file of a generated clip (without a request; see `Generation::motion_file`).
    pub fn of(g: &Generated, scene: &Scene, seed: u64) -> Self {
        let s = &g.sequence;
        let mut file = Self {
            format: MotionFormat::V1,
            prompt: s.text.clone(),
            seed,
            fps: s.fps,
            joint_names: JOINT_NAMES.iter().map(|n| n.to_string()).collect(),
            object: scene
                .object
                .as_ref()
                .map(|(spec, o)| MotionObject { spec: spec.clone(), placement: o.placement }),
            model_frames: g
                .frames
                .iter()
                .map(|f| ModelFrameRecord {
                    locomotion: f.locomotion,
                    effectors: f.effectors.map(|e| e.to_array()),
                    contacts: f.contacts.clone(),
                })
                .collect(),
            request: None,
            intent: None,
            dno: None,
            network_states: None,
            root_translation: Vec::new(),
            rotations_6d: Vec::new(),
            object_state: Vec::new(),
        };
        file.set_frames(s);
        file
    }

    /// Fills the per-frame arrays from `s`.
    pub fn set_frames(&mut self, s: &MotionSequence) {
        self.root_translation = s.poses.iter().map(|p| p.root_translation.to_array()).collect();
        self.rotations_6d = s
            .poses
            .iter()
            .map(|p| p.rotations.iter().flat_map(|m| crate::skeleton::matrix_to_6d(*m)).collect())
            .collect();
        self.object_state = s.object_states.clone();
    }

    /// This file without its per-frame arrays (the clip transfer's header).
    pub fn without_frames(&self) -> Self {
        // Field by field: `..self.clone()` would copy the per-frame arrays (a 6D rotation per
        // joint per frame) only to drop them.
        Self {
            format: self.format,
            prompt: self.prompt.clone(),
            seed: self.seed,
            fps: self.fps,
            joint_names: self.joint_names.clone(),
            object: self.object.clone(),
            model_frames: self.model_frames.clone(),
            request: self.request.clone(),
            intent: self.intent.clone(),
            dno: self.dno.clone(),
            network_states: self.network_states.clone(),
            root_translation: Vec::new(),
            rotations_6d: Vec::new(),
            object_state: Vec::new(),
        }
    }

    /// Reads a motion file; `source` names it in errors. The version is checked first, so a
    /// file of another version is refused by name rather than by whichever field changed.
    pub fn parse(bytes: &[u8], source: &str) -> Result<Self> {
        let bad = |m: String| Error::invalid(format!("motion {source}: {m}"));
        #[derive(Deserialize)]
        struct Version {
            format: Option<serde_json::Value>,
        }
        let v: Version = serde_json::from_slice(bytes).map_err(|e| bad(e.to_string()))?;
        let expected = MotionFormat::V1.name();
        match v.format {
            Some(serde_json::Value::String(f)) if f == expected => {}
            Some(other) => return Err(bad(format!("format {other}, expected \"{expected}\""))),
            None => return Err(bad(format!("no \"format\" field (expected \"{expected}\")"))),
        }
        serde_json::from_slice(bytes).map_err(|e| bad(e.to_string()))
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("a motion file serialises")
    }

    /// The clip as a sequence, with its object built by `object` from the file's spec and
    /// placement (the page's clip transfer also knows uploaded objects). Checks the joints, the
    /// frame counts and that every number is finite.
    pub fn to_sequence(
        &self,
        source: &str,
        object: impl FnOnce(&ObjectSpec, Placement) -> Result<ArticulatedObject>,
    ) -> Result<(MotionSequence, Option<ArticulatedObject>)> {
        let bad = |m: String| Error::invalid(format!("motion {source}: {m}"));
        if self.joint_names.iter().map(String::as_str).ne(JOINT_NAMES.iter().copied()) {
            return Err(bad(format!(
                "joint_names: {} joints that are not this skeleton's {NUM_JOINTS} (in order)",
                self.joint_names.len()
            )));
        }
        if !(self.fps.is_finite() && self.fps > 0.0) {
            return Err(bad(format!("fps {} must be positive", self.fps)));
        }
        let (root, rot) = (&self.root_translation, &self.rotations_6d);
        if root.is_empty() || root.len() != rot.len() {
            return Err(bad(format!(
                "{} root translations and {} rotation frames",
                root.len(),
                rot.len()
            )));
        }
        let mut poses = Vec::with_capacity(root.len());
        for (i, (t, r)) in root.iter().zip(rot).enumerate() {
            if r.len() != NUM_JOINTS * 6 || r.iter().chain(t).any(|x| !x.is_finite()) {
                return Err(bad(format!(
                    "frame {i}: need {} finite 6D values and a finite root",
                    NUM_JOINTS * 6
                )));
            }
            poses.push(Pose {
                root_translation: Vec3::from_array(*t),
                rotations: r
                    .chunks_exact(6)
                    .map(|c| crate::skeleton::matrix_from_6d(c.try_into().expect("6 values")))
                    .collect(),
            });
        }
        let built = match &self.object {
            Some(o) => Some(object(&o.spec, o.placement)?),
            None => None,
        };
        let f = poses.len();
        let seq = MotionSequence {
            id: source.to_string(),
            fps: self.fps,
            poses,
            object_states: if built.is_some() { self.object_state.clone() } else { Vec::new() },
            object: self.object.as_ref().map(|o| (o.spec.clone(), o.placement)),
            text: self.prompt.clone(),
            action: Action::Locomotion,
            hands: HandUse::None,
            hand_contact: vec![[false; 2]; f],
            foot_contact: vec![[false; 2]; f],
            segments: Vec::new(),
            provenance: Provenance {
                generator: "giraf sample".into(),
                seed: self.seed,
                parent: None,
                detail: String::new(),
            },
        };
        seq.validate()?;
        Ok((seq, built))
    }

    /// [`MotionFile::parse`] and [`MotionFile::to_sequence`] with catalog objects: what
    /// `giraf export --motion` and the fuzz target read.
    pub fn read_sequence(
        bytes: &[u8],
        source: &str,
    ) -> Result<(MotionSequence, Option<ArticulatedObject>)> {
        Self::parse(bytes, source)?
            .to_sequence(source, |spec, placement| spec.build_catalog(placement))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fuzz_seed(name: &str) -> Vec<u8> {
        std::fs::read(
            std::path::Path::new(crate::REPO_ROOT).join("fuzz/seeds/motion_json").join(name),
        )
        .unwrap()
    }

    /// Equal, numbers compared as the f32 they are read into: the `json!` writer went through
    /// `serde_json::Value`, which widened an f32 to f64 first and printed 0.4 as
    /// 0.4000000059604645; the struct prints the f32's shortest form.
    fn same_at_f32(a: &serde_json::Value, b: &serde_json::Value) -> bool {
        use serde_json::Value::*;
        match (a, b) {
            (Number(x), Number(y)) => match (x.as_f64(), y.as_f64()) {
                (Some(x), Some(y)) => x as f32 == y as f32,
                _ => x == y,
            },
            (Array(x), Array(y)) => {
                x.len() == y.len() && x.iter().zip(y).all(|(x, y)| same_at_f32(x, y))
            }
            (Object(x), Object(y)) => {
                x.len() == y.len()
                    && x.iter().all(|(k, v)| y.get(k).is_some_and(|w| same_at_f32(v, w)))
            }
            _ => a == b,
        }
    }

    /// Files written by the `json!` writer this struct replaced (the fuzz seeds) load, and
    /// write back the same fields with the same values.
    #[test]
    fn files_from_before_the_struct_load_and_round_trip() {
        for name in ["with-object.json", "body-only.json"] {
            let bytes = fuzz_seed(name);
            let file = MotionFile::parse(&bytes, name).unwrap();
            let (seq, object) = MotionFile::read_sequence(&bytes, name).unwrap();
            assert_eq!(seq.num_frames(), file.root_translation.len());
            assert_eq!(object.is_some(), name == "with-object.json");
            let old: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
            let new: serde_json::Value = serde_json::from_str(&file.to_json()).unwrap();
            for (key, value) in old.as_object().unwrap() {
                let got = new.get(key).unwrap_or_else(|| panic!("{name}: field {key} lost"));
                assert!(same_at_f32(got, value), "{name}: field {key}: {got} vs {value}");
            }
        }
    }

    #[test]
    fn bad_files_name_the_problem() {
        let bytes = fuzz_seed("with-object.json");
        let mut v: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
        let err = |v: &serde_json::Value| {
            MotionFile::read_sequence(v.to_string().as_bytes(), "m.json").unwrap_err().to_string()
        };
        let mut other = v.clone();
        other["format"] = "giraf-motion-v2".into();
        let e = err(&other);
        assert!(
            e.contains("m.json") && e.contains("giraf-motion-v2") && e.contains("giraf-motion-v1"),
            "{e}"
        );
        let mut no_seed = v.clone();
        no_seed.as_object_mut().unwrap().remove("seed");
        assert!(err(&no_seed).contains("seed"), "{}", err(&no_seed));
        let mut mistyped = v.clone();
        mistyped["fps"] = "thirty".into();
        assert!(
            err(&mistyped).contains("fps") || err(&mistyped).contains("f32"),
            "{}",
            err(&mistyped)
        );
        let mut joints = v.clone();
        joints["joint_names"][3] = "tail".into();
        assert!(err(&joints).contains("joint_names"), "{}", err(&joints));
        v["rotations_6d"][0][0] = serde_json::Value::Null;
        assert!(err(&v).contains("m.json"), "{}", err(&v));
        assert!(MotionFile::parse(b"[1, 2]", "m.json").unwrap_err().to_string().contains("m.json"));
    }
}
