//! How a model's intent head (`model::intent`) reads the evaluation prompts: for every prompt of
//! the acceptance, paraphrase and hard sets, the action and hand it reads against the ones the
//! prompt asks for. The hard set's wordings are unlike the training templates, so this is the
//! check that the head generalises past the corpus's sentences before any motion is sampled.
use serde::Serialize;

use crate::data::sequence::{Action, HandUse};
use crate::error::{Error, Result};
use crate::eval::acceptance::PromptSet;
use crate::eval::hard_set::{hard_prompts, Task};
use crate::eval::success::Direction;
use crate::model::intent::{IntentReading, INTENT_DIM};
use crate::model::path_intent::{PathClass, PathReading, PATH_DIM};
use crate::model::ModelBundle;
use crate::skeleton::Hand;
use crate::text::TextEncoder;

/// One prompt and what the head made of it.
#[derive(Clone, Debug, Serialize)]
pub struct ReadPrompt {
    pub set: &'static str,
    pub prompt: String,
    /// The actions that count as right ("take the bowl out" may read as take_out or
    /// open_close: both open and close the part).
    pub expected_actions: Vec<Action>,
    /// The hand the prompt names, if one.
    pub expected_hand: Option<HandUse>,
    pub reading: IntentReading,
    /// The paths that count as right, and the path head's reading (models with one).
    pub expected_paths: Vec<PathClass>,
    pub path: Option<PathReading>,
}

impl ReadPrompt {
    pub fn action_right(&self) -> bool {
        self.expected_actions.contains(&self.reading.action)
    }

    /// `None` without a path head.
    pub fn path_right(&self) -> Option<bool> {
        self.path.as_ref().map(|p| self.expected_paths.contains(&p.path))
    }

    /// `None` when the prompt names no hand.
    pub fn hand_right(&self) -> Option<bool> {
        self.expected_hand.map(|h| h == self.reading.hands)
    }
}

/// Actions a hard-set task accepts.
pub fn actions_of(task: Task) -> Vec<Action> {
    match task {
        Task::Open => vec![Action::Open],
        Task::Close => vec![Action::Close],
        Task::OpenThenClose => vec![Action::OpenClose, Action::TakeOut, Action::PutIn],
        Task::StopInFront | Task::WalkPast | Task::TurnAway | Task::BackUp | Task::WalkAndStand => {
            vec![Action::Locomotion]
        }
    }
}

/// Paths a hard-set task accepts ("walk to the microwave and stand there" is a stop in front
/// or standing by it).
pub fn paths_of(task: Task) -> Vec<PathClass> {
    match task {
        Task::Open | Task::Close | Task::OpenThenClose => vec![PathClass::Task],
        Task::StopInFront => vec![PathClass::Stop],
        Task::WalkPast => vec![PathClass::Past],
        Task::TurnAway => vec![PathClass::TurnAway],
        Task::BackUp => vec![PathClass::BackUp],
        Task::WalkAndStand => vec![PathClass::Stop, PathClass::Stand],
    }
}

fn hand_use(h: Hand) -> HandUse {
    match h {
        Hand::Left => HandUse::Left,
        Hand::Right => HandUse::Right,
    }
}

/// Reads every prompt of the three sets with `bundle`'s head.
pub fn read_all(bundle: &ModelBundle, encoder: &TextEncoder) -> Result<Vec<ReadPrompt>> {
    type Asked = (&'static str, String, Vec<Action>, Option<HandUse>, Vec<PathClass>);
    let mut asked: Vec<Asked> = Vec::new();
    for set in [PromptSet::Acceptance, PromptSet::Paraphrase] {
        for (_, prompt, direction, _) in set.prompts() {
            let action = match direction {
                Direction::Open => Action::Open,
                Direction::Close => Action::Close,
            };
            asked.push((set.name(), prompt, vec![action], None, vec![PathClass::Task]));
        }
    }
    for p in hard_prompts() {
        asked.push((
            "hard",
            p.prompt.to_string(),
            actions_of(p.task),
            p.hand.map(hand_use),
            paths_of(p.task),
        ));
    }
    let texts: Vec<&str> = asked.iter().map(|a| a.1.as_str()).collect();
    let embeddings = encoder.embed(&texts)?;
    let paths = match bundle.denoiser.path_probabilities(embeddings.clone()) {
        Some(p) => Some(
            p.into_data()
                .try_to_vec::<f32>()
                .map_err(|e| Error::invalid(format!("path probabilities: {e:?}")))?,
        ),
        None => None,
    };
    let probabilities = bundle
        .denoiser
        .intent_probabilities(embeddings)
        .ok_or_else(|| {
            Error::invalid("this model has no intent head (`intent` is off in its config)")
        })?
        .into_data()
        .try_to_vec::<f32>()
        .map_err(|e| Error::invalid(format!("intent probabilities: {e:?}")))?;
    Ok(asked
        .into_iter()
        .zip(probabilities.chunks_exact(INTENT_DIM))
        .enumerate()
        .map(|(i, ((set, prompt, expected_actions, expected_hand, expected_paths), p))| {
            ReadPrompt {
                set,
                prompt,
                expected_actions,
                expected_hand,
                reading: IntentReading::from_probabilities(p),
                expected_paths,
                path: paths
                    .as_ref()
                    .map(|v| PathReading::from_probabilities(&v[i * PATH_DIM..(i + 1) * PATH_DIM])),
            }
        })
        .collect())
}

/// Per set: prompts, actions read right, prompts naming a hand, hands read right.
pub fn summary(read: &[ReadPrompt]) -> String {
    let mut out = String::from(
        "| set | prompts | action right | hand named | hand right | path right |\n|---|---|---|---|---|---|\n",
    );
    for set in ["acceptance", "paraphrase", "hard"] {
        let rows: Vec<&ReadPrompt> = read.iter().filter(|r| r.set == set).collect();
        let actions = rows.iter().filter(|r| r.action_right()).count();
        let named = rows.iter().filter(|r| r.expected_hand.is_some()).count();
        let hands = rows.iter().filter(|r| r.hand_right() == Some(true)).count();
        let paths = rows.iter().filter(|r| r.path_right() == Some(true)).count();
        let path =
            if rows.iter().any(|r| r.path.is_some()) { paths.to_string() } else { "—".into() };
        out += &format!("| {set} | {} | {actions} | {named} | {hands} | {path} |\n", rows.len());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(
        set: &'static str,
        expected: Vec<Action>,
        hand: Option<HandUse>,
        p: &[f32],
    ) -> ReadPrompt {
        ReadPrompt {
            set,
            prompt: String::new(),
            expected_actions: expected,
            expected_hand: hand,
            reading: IntentReading::from_probabilities(p),
            expected_paths: vec![PathClass::Task],
            path: None,
        }
    }

    #[test]
    fn every_hard_task_accepts_an_action_and_the_table_counts_right() {
        for p in hard_prompts() {
            assert!(!actions_of(p.task).is_empty(), "{:?}", p.task);
        }
        assert!(actions_of(Task::OpenThenClose).contains(&Action::TakeOut));
        // Reads as close (index 2) with the right hand (index 1).
        let close_right = [0.0, 0.1, 0.8, 0.1, 0.0, 0.0, 0.1, 0.8, 0.1, 0.0];
        let rows = vec![
            read("hard", vec![Action::Close], Some(HandUse::Right), &close_right),
            read("hard", vec![Action::Close], Some(HandUse::Left), &close_right),
            read("hard", vec![Action::Open], None, &close_right),
            read("acceptance", vec![Action::Close], None, &close_right),
        ];
        assert!(rows[0].action_right() && rows[0].hand_right() == Some(true));
        assert_eq!(rows[1].hand_right(), Some(false));
        assert_eq!(rows[2].hand_right(), None);
        let mut rows = rows;
        let table = summary(&rows);
        assert!(table.contains("| hard | 3 | 2 | 2 | 1 | — |"), "{table}");
        assert!(table.contains("| acceptance | 1 | 1 | 0 | 0 | — |"), "{table}");
        // A path head's reading counts where the model has one.
        for p in hard_prompts() {
            assert!(!paths_of(p.task).is_empty(), "{:?}", p.task);
        }
        let past = [0.0, 0.0, 0.1, 0.9, 0.0, 0.0, 0.0, 0.0];
        rows[0].path = Some(PathReading::from_probabilities(&past));
        rows[1].expected_paths = vec![PathClass::Past];
        rows[1].path = Some(PathReading::from_probabilities(&past));
        assert_eq!((rows[0].path_right(), rows[1].path_right()), (Some(false), Some(true)));
        assert!(summary(&rows).contains("| hard | 3 | 2 | 2 | 1 | 1 |"), "{}", summary(&rows));
    }
}
