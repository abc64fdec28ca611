//! The path head: where the sentence sends the person when it names no task — walk up and stop,
//! walk past, turn away, back up, step aside, stand, walk with no object — read by the network
//! from the sentence embedding and handed to the denoiser beside the intent head's reading.
//!
//! Why it exists: the intent head's six actions put every walking sentence in one class
//! (locomotion), and the denoiser did not learn the difference from the 384 embedding values on
//! its own: with the scene walks in training (`locomotion_pool: task_free`), a scene walk's own
//! sentence still lost no less than another scene sentence at the start of the clip
//! (`giraf eval text-gap`, docs/training.md stage 17), though MiniLM's embeddings of the kinds
//! are 88 % separable by their nearest class centre. The head is a linear classifier fitted to
//! the corpus's own labels (each scene walk's segment label; `train::intent_fit::fit_path`),
//! its probabilities reach the text token through a projection that starts at zero, and the
//! reading is shown for what it is (`PathReading`).
use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::tensor::activation::softmax;
use burn::tensor::{Device, Tensor};
use serde::Serialize;

use crate::data::sequence::Action;

/// The classes, in the order of the head's outputs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PathClass {
    /// The sentence names a task (open, close, take out, ...): the path serves the task.
    Task,
    /// A walk with no object in the scene.
    FreeWalk,
    /// Walk up to the object and stop in front of it.
    Stop,
    /// Walk past the object.
    Past,
    /// Turn away from the object (and maybe walk off).
    TurnAway,
    /// Step back from the object.
    BackUp,
    /// Step sideways along the object's front.
    SideStep,
    /// Stand by the object.
    Stand,
}

pub const PATH_CLASSES: [PathClass; 8] = [
    PathClass::Task,
    PathClass::FreeWalk,
    PathClass::Stop,
    PathClass::Past,
    PathClass::TurnAway,
    PathClass::BackUp,
    PathClass::SideStep,
    PathClass::Stand,
];
/// Width of the probabilities the denoiser gets.
pub const PATH_DIM: usize = PATH_CLASSES.len();

impl PathClass {
    pub fn name(self) -> &'static str {
        match self {
            PathClass::Task => "task",
            PathClass::FreeWalk => "free_walk",
            PathClass::Stop => "stop",
            PathClass::Past => "past",
            PathClass::TurnAway => "turn_away",
            PathClass::BackUp => "back_up",
            PathClass::SideStep => "side_step",
            PathClass::Stand => "stand",
        }
    }

    pub fn index(self) -> usize {
        PATH_CLASSES.iter().position(|&c| c == self).expect("every path is a class")
    }

    /// The class of a corpus clip: its action, whether it has an object, and the label of its
    /// first segment (`data::synth` writes `scene_<kind>` for scene walks). `None` for a scene
    /// walk whose label names no kind this head knows (a corpus from a newer generator).
    pub fn of_clip(action: Action, has_object: bool, first_segment: Option<&str>) -> Option<Self> {
        if action != Action::Locomotion {
            return Some(PathClass::Task);
        }
        if !has_object {
            return Some(PathClass::FreeWalk);
        }
        let kind = first_segment?.strip_prefix("scene_")?;
        PATH_CLASSES.into_iter().find(|c| c.name() == kind && *c != PathClass::Task)
    }
}

#[derive(Module, Debug)]
pub struct PathHead {
    pub classes: Linear,
}

impl PathHead {
    /// Zero weights: uniform probabilities until fitted.
    pub fn new(text_dim: usize, device: &Device) -> Self {
        Self {
            classes: LinearConfig::new(text_dim, PATH_DIM)
                .with_initializer(burn::nn::Initializer::Zeros)
                .init(device),
        }
    }

    pub fn logits(&self, text: Tensor<2>) -> Tensor<2> {
        self.classes.forward(text)
    }

    /// `[B, PATH_DIM]`, detached as the intent head's are: the classifier is fitted to the
    /// labels alone.
    pub fn probabilities(&self, text: Tensor<2>) -> Tensor<2> {
        softmax(self.logits(text.detach()), 1).detach()
    }
}

/// How the network read one sentence's path.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PathReading {
    pub path: PathClass,
    pub probability: f32,
    /// All of them, in the order of [`PATH_CLASSES`].
    pub probabilities: Vec<f32>,
}

impl PathReading {
    pub fn from_probabilities(p: &[f32]) -> Self {
        assert_eq!(p.len(), PATH_DIM, "path probabilities have {PATH_DIM} values");
        let (i, v) = super::intent::argmax(p);
        Self { path: PATH_CLASSES[i], probability: v, probabilities: p.to_vec() }
    }

    /// "past 0.81".
    pub fn summary(&self) -> String {
        format!("{} {:.2}", self.path.name(), self.probability)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_clip_has_the_class_its_labels_say() {
        let of = PathClass::of_clip;
        assert_eq!(of(Action::Open, true, Some("approach")), Some(PathClass::Task));
        assert_eq!(of(Action::Locomotion, false, Some("walk")), Some(PathClass::FreeWalk));
        assert_eq!(of(Action::Locomotion, true, Some("scene_past")), Some(PathClass::Past));
        assert_eq!(
            of(Action::Locomotion, true, Some("scene_turn_away")),
            Some(PathClass::TurnAway)
        );
        assert_eq!(of(Action::Locomotion, true, Some("scene_task")), None);
        assert_eq!(of(Action::Locomotion, true, Some("scene_dance")), None);
        assert_eq!(of(Action::Locomotion, true, None), None);
        for (i, c) in PATH_CLASSES.into_iter().enumerate() {
            assert_eq!(c.index(), i);
        }
        // Every scene kind the generator writes is a class.
        for (kind, _) in crate::data::synth::SCENE_LOCOMOTION_KINDS {
            let label = format!("scene_{kind}");
            assert!(of(Action::Locomotion, true, Some(&label)).is_some(), "{label}");
        }
    }

    #[test]
    fn an_unfitted_head_is_uniform() {
        let device = Device::flex();
        let head = PathHead::new(3, &device);
        let p = head
            .probabilities(Tensor::from_data(
                burn::tensor::TensorData::new(vec![0.5f32; 6], [2, 3]),
                &device,
            ))
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        assert!(p.iter().all(|v| (v - 1.0 / PATH_DIM as f32).abs() < 1e-6), "{p:?}");
        let r = PathReading::from_probabilities(&[0.0, 0.1, 0.1, 0.7, 0.05, 0.05, 0.0, 0.0]);
        assert_eq!(r.path, PathClass::Past);
        assert_eq!(r.summary(), "past 0.70");
    }
}
