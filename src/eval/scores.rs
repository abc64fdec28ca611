//! The records the protocol writes and reads back (results.json): one sample's scores, a
//! method's summary, the report, a paired difference. Types only — `protocol` fills them,
//! `results` aggregates and renders them, `seeds` compares seed runs — so none of those
//! modules needs another to name what it passes.
use serde::{Deserialize, Serialize};

use crate::data::sequence::HandUse;
use crate::eval::metrics::ContactCounts;
use crate::eval::success::SuccessReport;

/// Everything measured on one generated sample.
#[derive(Clone, Debug, Serialize, serde::Deserialize)]
pub struct SampleScores {
    pub id: String,
    pub category: String,
    pub held_out: bool,
    pub text: String,
    pub sample: usize,
    pub seed: u64,
    pub frames_generated: usize,
    pub frames_compared: usize,
    #[serde(deserialize_with = "crate::eval::f32_or_nan")]
    pub mpjpe_cm: f32,
    #[serde(deserialize_with = "crate::eval::f32_or_nan")]
    pub mpvpe_cm: f32,
    #[serde(deserialize_with = "crate::eval::f32_or_nan")]
    pub hand_error_cm: f32,
    #[serde(deserialize_with = "crate::eval::f32_or_nan")]
    pub object_error_cm: f32,
    /// Per (frame, hand) contact against the recorded contacts, 5 cm rule on both.
    pub contact: ContactCounts,
    /// Mean generated hand–part distance where the recording is in contact (None: never).
    pub contact_distance_cm: Option<f32>,
    #[serde(deserialize_with = "crate::eval::f32_or_nan")]
    pub penetration_cm: f32,
    #[serde(deserialize_with = "crate::eval::f32_or_nan")]
    pub penetration_frequency: f32,
    #[serde(deserialize_with = "crate::eval::f32_or_nan")]
    pub jitter_m_s2: f32,
    pub success: SuccessReport,
    /// The hand(s) the sequence's text asks for, and those the generated clip uses.
    pub hands_named: HandUse,
    pub hands_used: [bool; 2],
    #[serde(deserialize_with = "crate::eval::f64_or_nan")]
    pub seconds: f64,
    /// The peers' stricter metrics (`eval::peer_metrics`; results written before them: None).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub peer: Option<PeerScores>,
}

/// One sample under the peers' metrics (`eval::peer_metrics`, docs/metrics.md).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PeerScores {
    pub hand_part: crate::eval::peer_metrics::HandPartContact,
    pub articulation: crate::eval::peer_metrics::ArticulationSuccess,
    #[serde(deserialize_with = "crate::eval::f32_or_nan")]
    pub foot_sliding_mm: f32,
}

/// A method's samples under the peers' metrics.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct PeerSummary {
    pub samples: usize,
    /// Samples whose part never moved (no interaction frames; left out of the contact means).
    pub never_moved: usize,
    /// Per threshold of `peer_metrics::HAND_CONTACT_THRESHOLDS_M`: mean contact ratio over the
    /// samples whose part moved (NaN, written as null, when none did).
    #[serde(deserialize_with = "crate::eval::vec_f32_or_nan")]
    pub contact_ratio: Vec<f32>,
    #[serde(deserialize_with = "crate::eval::f32_or_nan")]
    pub penetrating_share: f32,
    /// Mean over samples of each one's deepest hand vertex inside the part, cm.
    #[serde(deserialize_with = "crate::eval::f32_or_nan")]
    pub deepest_cm: f32,
    #[serde(deserialize_with = "crate::eval::f32_or_nan")]
    pub articulation_success_rate: f32,
    #[serde(deserialize_with = "crate::eval::f32_or_nan")]
    pub foot_sliding_mm: f32,
}

/// Text–motion metrics of a method's clips (from the evaluator).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Retrieval {
    /// Top-1, 2, 3 in batches of 32 (mean over shuffles), and their standard deviation.
    pub r_precision: Vec<f32>,
    pub r_precision_std: Vec<f32>,
    #[serde(deserialize_with = "crate::eval::f32_or_nan")]
    pub multimodal_distance: f32,
    #[serde(deserialize_with = "crate::eval::f64_or_nan")]
    pub fid: f64,
    #[serde(deserialize_with = "crate::eval::f32_or_nan")]
    pub diversity: f32,
    pub diversity_pairs: usize,
}

/// "The text names this hand (these hands); how often does the clip use them?"
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize)]
pub struct HandControl {
    pub samples: usize,
    /// The named hand(s) are used (both, for "both hands").
    pub named_used: usize,
    /// Exactly the named hand(s), no other.
    pub only_named: usize,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct CategorySuccess {
    pub category: String,
    pub held_out: bool,
    pub samples: usize,
    pub success: usize,
    pub reach: usize,
    pub contact: usize,
    pub direction: usize,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct MethodSummary {
    pub method: String,
    /// What the method's model is (conditioning, FiLM input, size, training budget and
    /// switches), from its saved config tree; empty for the recorded reference.
    #[serde(default)]
    pub model: String,
    pub samples: usize,
    #[serde(deserialize_with = "crate::eval::f32_or_nan")]
    pub mpjpe_cm: f32,
    #[serde(deserialize_with = "crate::eval::f32_or_nan")]
    pub mpvpe_cm: f32,
    #[serde(deserialize_with = "crate::eval::f32_or_nan")]
    pub hand_error_cm: f32,
    #[serde(deserialize_with = "crate::eval::f32_or_nan")]
    pub object_error_cm: f32,
    /// Mean over samples whose recording has contact.
    #[serde(deserialize_with = "crate::eval::f32_or_nan")]
    pub contact_distance_cm: f32,
    pub contact: ContactCounts,
    #[serde(deserialize_with = "crate::eval::f32_or_nan")]
    pub contact_precision: f32,
    #[serde(deserialize_with = "crate::eval::f32_or_nan")]
    pub contact_recall: f32,
    #[serde(deserialize_with = "crate::eval::f32_or_nan")]
    pub contact_f1: f32,
    #[serde(deserialize_with = "crate::eval::f32_or_nan")]
    pub contact_accuracy: f32,
    #[serde(deserialize_with = "crate::eval::f32_or_nan")]
    pub penetration_cm: f32,
    #[serde(deserialize_with = "crate::eval::f32_or_nan")]
    pub penetration_frequency: f32,
    #[serde(deserialize_with = "crate::eval::f32_or_nan")]
    pub jitter_m_s2: f32,
    #[serde(deserialize_with = "crate::eval::f32_or_nan")]
    pub success_rate: f32,
    #[serde(deserialize_with = "crate::eval::f64_or_nan")]
    pub seconds_per_sample: f64,
    pub retrieval: Option<Retrieval>,
    /// Left, right, both.
    pub hand_control: [HandControl; 3],
    pub per_category: Vec<CategorySuccess>,
    /// The peers' metrics over the seen categories (None when no sample has them).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub peer: Option<PeerSummary>,
}

/// Everything `giraf eval` writes (results.json) and renders (docs/results.md).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ResultsReport {
    /// The command line that produced it (results.md's "regenerate with").
    #[serde(default)]
    pub command: String,
    pub dataset: serde_json::Value,
    pub protocol: serde_json::Value,
    pub evaluator: Option<serde_json::Value>,
    /// The recorded test sequences scored as if generated (reference row).
    pub ground_truth: MethodSummary,
    pub methods: Vec<MethodSummary>,
    pub samples: Vec<(String, Vec<SampleScores>)>,
}

/// A paired difference (method − reference) over the samples both have, with a 95 % bootstrap
/// interval (percentile, 2000 resamples of the pairs, fixed seed).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairedDifference {
    pub mean: f64,
    pub lo: f64,
    pub hi: f64,
    pub pairs: usize,
}

pub const BOOTSTRAP_RESAMPLES: usize = 2000;

impl PairedDifference {
    /// The mean with the 95 % percentile interval of its bootstrap resample means.
    pub fn from_resamples(mean: f64, mut means: Vec<f64>, pairs: usize) -> Self {
        means.sort_by(|a, b| a.total_cmp(b));
        let last = means.len().saturating_sub(1);
        let at = |q: f64| means[((q * last as f64).round() as usize).min(last)];
        Self { mean, lo: at(0.025), hi: at(0.975), pairs }
    }

    /// A results.md cell: "+mean [+lo, +hi]", with • when the interval excludes 0.
    pub fn cell(d: Option<Self>, scale: f64, digits: usize) -> String {
        match d {
            Some(d) => format!(
                "{:+.digits$} [{:+.digits$}, {:+.digits$}]{}",
                d.mean * scale,
                d.lo * scale,
                d.hi * scale,
                if d.lo > 0.0 || d.hi < 0.0 { " •" } else { "" }
            ),
            None => "–".into(),
        }
    }
}
