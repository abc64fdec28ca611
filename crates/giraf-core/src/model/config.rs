//! The denoiser's configuration: every number that shapes the network or its inputs. Saved as
//! part of the config tree beside every checkpoint; unknown fields are an error so a typo in a
//! hand-edited config cannot silently fall back to a default.
use serde::{Deserialize, Serialize};

use super::layout::MotionLayout;
pub use super::output_smoothing::OutputSmoothing;
use crate::error::{Error, Result};

/// Width of the object-geometry condition vector (see `generate::object_geometry`).
pub const OBJECT_GEOMETRY_DIM: usize = 24;
/// Coordinates of the hand goal (`model::object_condition::hand_goal`).
pub const HAND_GOAL_DIM: usize = 3;
/// Cells per side of the LINGO-style occupancy grid (`model::object_condition`).
pub const OCCUPANCY_CELLS_PER_SIDE: usize = 12;
/// Occupancy values then the 3 hand-goal coordinates.
pub const LINGO_CONDITION_DIM: usize =
    OCCUPANCY_CELLS_PER_SIDE * OCCUPANCY_CELLS_PER_SIDE * OCCUPANCY_CELLS_PER_SIDE + HAND_GOAL_DIM;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DenoiserConfig {
    /// Transformer width (the paper: 256).
    pub d_model: usize,
    /// Transformer encoder layers (the paper: 8).
    pub n_layers: usize,
    /// Attention heads; must divide `d_model`.
    pub n_heads: usize,
    /// Feed-forward width of each layer.
    pub d_ff: usize,
    /// Dropout inside the transformer during training.
    pub dropout: f64,
    /// Frames per generated window.
    pub window_frames: usize,
    /// Frame rate of the model's windows (the corpus is 30 fps; windows take every
    /// `30 / fps`-th frame).
    pub fps: f32,
    /// The most frames of a window that can be given as a known prefix (initial pose = 1;
    /// long-horizon chaining gives the previous window's last frames).
    pub max_prefix_frames: usize,
    /// Width of the text embedding (MiniLM: 384).
    pub text_dim: usize,
    /// Number of basis points K of the o_d condition (the corpus's dynamic BPS).
    pub bps_points: usize,
    /// Seed of the corpus's basis (`BpsBasis::sample(bps_points, bps_seed)`).
    pub bps_seed: u64,
    /// Indices (into the K basis points) of the M points whose hand distances and contacts are
    /// per-frame channels; a farthest-point subset.
    pub bps_motion_indices: Vec<usize>,
    /// Contact distance of the corpus's labels (`BpsConfig::contact_threshold_m`), metres.
    pub bps_contact_threshold_m: f32,
    /// The corpus labels' near-object distance (m, `CorpusConfig::near_object_m`): the sampler
    /// switches the locomotion mask to interaction at the same distance the model learned it.
    /// Left out of the saved config at the paper's 0.5 m, which every bundle made before it
    /// was trained with, so they load, hash and sample as before.
    #[serde(
        default = "crate::data::labels::paper_near_object_m",
        skip_serializing_if = "crate::data::labels::is_paper_near_object_m"
    )]
    pub near_object_m: f32,
    /// Probability of dropping the text condition in training (classifier-free guidance).
    pub text_dropout: f64,
    /// What FiLM gets on locomotion frames (the paper: a learned embedding; its ablation: zeros).
    #[serde(default)]
    pub locomotion_embedding: LocomotionEmbedding,
    /// How the object reaches the network: GIRAF's static + dynamic BPS with FiLM, or one of
    /// the re-trained baselines' static conditions (which then have no per-frame object channels).
    #[serde(default)]
    pub conditioning: ObjectConditioning,
    /// Append the hand goal (the primary part's handle centre in the canonical frame, 3 values)
    /// to GIRAF's or CHOIS-style's static shape condition, as LINGO-style has it. Off in the
    /// shipped model; `docs/results.md` measures it.
    #[serde(default)]
    pub hand_goal: bool,
    /// How the head's per-frame outputs become x̂0 (`model::output_smoothing`). Left out of the
    /// saved config when `none`, so the bundles made before it load and hash as they did.
    #[serde(default, skip_serializing_if = "OutputSmoothing::is_none")]
    pub output_smoothing: OutputSmoothing,
    /// Condition every window on the clip so far (`model::clip_history`: the part's start and
    /// peak state, the time elapsed), so that chained windows can do a prompt's actions in
    /// order. Left out of the saved config when off, so older bundles load and hash as before.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub clip_history: bool,
    /// The clip-history projection's output is scaled by this, so that a zero-initialised
    /// projection grows as fast as the network needs it to (the why: `model::clip_history`).
    /// Left out of the saved config at 1, the value every bundle made before it was trained
    /// with, so they load, hash and compute as before.
    #[serde(default = "unit_gain", skip_serializing_if = "is_unit_gain")]
    pub clip_history_gain: f32,
    /// The clip history's fourth input too: the seconds since the part reached its peak
    /// (`model::clip_history`, why there). Needs `clip_history`; left out of the saved config
    /// when off, so older bundles load and hash as before.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub clip_history_since_peak: bool,
    /// Read the sentence's action and hand with a classifier over its embedding and give the
    /// class probabilities to the text token (`model::intent`). Left out of the saved config
    /// when off, so older bundles load and hash as before.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub intent: bool,
    /// FiLM every frame of every layer from the text token as well as from the object's
    /// per-frame channels: the sentence then modulates each frame directly, instead of only
    /// through attention to its one condition token (which, trained on corpora where the
    /// approach never depended on the words, left the path deaf to them: docs/training.md,
    /// stage 15). Starts as the identity. Left out of the saved config when off.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub text_film: bool,
    /// A path head beside the intent head: which way a sentence without a task sends the person
    /// (walk past, stop in front, turn away, …; `model::path_intent`), added to the text token
    /// through a projection that starts at zero. Left out of the saved config when off.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub path_intent: bool,
}

/// The serde default of a gain field (also for the training config above this crate).
pub fn unit_gain() -> f32 {
    1.0
}

pub fn is_unit_gain(g: &f32) -> bool {
    *g == 1.0
}

/// The object condition of a model: ours, or a baseline re-implemented on the same network so
/// that only the conditioning differs (`docs/results.md`, "Baselines").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObjectConditioning {
    /// GIRAF: the part's BPS o_d + geometry token, plus per-frame hand distances and contacts
    /// to M basis points (dynamic BPS) fed through FiLM.
    #[default]
    Giraf,
    /// CHOIS-style: the part's BPS o_d + geometry as a static token; no per-frame object
    /// channels, no FiLM. (Also GIRAF's "without dynamic BPS" ablation: the two coincide here.)
    Chois,
    /// LINGO-style: an occupancy grid of the object and a hand goal (the handle centre), both in
    /// the canonical frame, + geometry as a static token; no BPS, no per-frame object channels,
    /// no FiLM.
    Lingo,
}

impl ObjectConditioning {
    pub fn name(self) -> &'static str {
        match self {
            Self::Giraf => "giraf",
            Self::Chois => "chois",
            Self::Lingo => "lingo",
        }
    }

    /// Whether the motion carries per-frame hand distances and contacts (and FiLM uses them).
    pub fn has_dynamic_bps(self) -> bool {
        self == Self::Giraf
    }
}

/// The FiLM input on locomotion frames, where the object-centric channels mean nothing.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LocomotionEmbedding {
    /// A trainable embedding, init N(0, 0.02) (GIRAF).
    #[default]
    Learned,
    /// Zeros ("without FiLM" in the paper's ablation).
    Zeros,
}

impl DenoiserConfig {
    /// The paper's network (8 layers, latent 256) over our layout with `m` per-frame basis points.
    pub fn paper(bps_points: usize, bps_seed: u64, bps_motion_indices: Vec<usize>) -> Self {
        Self {
            d_model: 256,
            n_layers: 8,
            n_heads: 4,
            d_ff: 1024,
            dropout: 0.1,
            window_frames: 60,
            fps: 15.0,
            max_prefix_frames: 10,
            text_dim: 384,
            bps_points,
            bps_seed,
            bps_motion_indices,
            bps_contact_threshold_m: 0.02,
            near_object_m: crate::data::labels::PAPER_NEAR_OBJECT_M,
            text_dropout: 0.1,
            locomotion_embedding: LocomotionEmbedding::Learned,
            conditioning: ObjectConditioning::Giraf,
            hand_goal: false,
            output_smoothing: OutputSmoothing::None,
            clip_history: false,
            clip_history_gain: 1.0,
            clip_history_since_peak: false,
            intent: false,
            text_film: false,
            path_intent: false,
        }
    }

    /// The basis-point settings the model was trained with: every place that featurises an
    /// object for it (sampling, DNO, uploads) uses these.
    pub fn bps_config(&self) -> crate::features::bps::BpsConfig {
        crate::features::bps::BpsConfig {
            num_points: self.bps_points,
            seed: self.bps_seed,
            contact_threshold_m: self.bps_contact_threshold_m,
        }
    }

    /// Width of the static object-shape condition: o_d (K values, then the hand goal's 3 when
    /// `hand_goal`) for GIRAF and CHOIS, the occupancy grid and hand goal for LINGO
    /// (`model::object_condition`).
    /// The clip-history values the network reads (`model::clip_history`).
    pub fn clip_history_inputs(&self) -> usize {
        if self.clip_history_since_peak {
            crate::model::clip_history::CLIP_HISTORY_DIM
        } else {
            crate::model::clip_history::BASE_HISTORY_INPUTS
        }
    }

    pub fn object_shape_dim(&self) -> usize {
        match self.conditioning {
            ObjectConditioning::Giraf | ObjectConditioning::Chois => {
                self.bps_points + if self.hand_goal { HAND_GOAL_DIM } else { 0 }
            }
            ObjectConditioning::Lingo => LINGO_CONDITION_DIM,
        }
    }

    pub fn layout(&self) -> MotionLayout {
        MotionLayout::new(self.bps_motion_indices.len())
    }

    /// Number of prepended condition tokens (diffusion step, text, object).
    pub const CONDITION_TOKENS: usize = 3;

    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(Error::invalid(format!("denoiser config: {m}")));
        if self.d_model == 0 || self.n_layers == 0 || self.n_heads == 0 || self.d_ff == 0 {
            return bad("d_model, n_layers, n_heads and d_ff must be positive".into());
        }
        if self.path_intent && !self.intent {
            return bad("path_intent reads beside the intent head: switch intent on too".into());
        }
        if let Err(e) = crate::data::labels::check_near_object_m(self.near_object_m) {
            return bad(e);
        }
        if !self.d_model.is_multiple_of(self.n_heads) {
            return bad(format!(
                "n_heads {} does not divide d_model {}",
                self.n_heads, self.d_model
            ));
        }
        if !(0.0..1.0).contains(&self.dropout) || !(0.0..1.0).contains(&self.text_dropout) {
            return bad("dropout and text_dropout must be in [0, 1)".into());
        }
        if self.window_frames < 2
            || self.max_prefix_frames == 0
            || self.max_prefix_frames >= self.window_frames
        {
            return bad(format!(
                "need window_frames ≥ 2 and 1 ≤ max_prefix_frames < window_frames (got {} / {})",
                self.window_frames, self.max_prefix_frames
            ));
        }
        if self.clip_history_since_peak && !self.clip_history {
            return bad("clip_history_since_peak needs clip_history".to_string());
        }
        if !(self.clip_history_gain.is_finite() && self.clip_history_gain > 0.0) {
            return bad(format!(
                "clip_history_gain {} must be a positive number",
                self.clip_history_gain
            ));
        }
        if !(self.fps > 0.0 && self.fps <= 30.0) || (30.0 / self.fps).fract().abs() > 1e-4 {
            return bad(format!("fps {} must divide the corpus's 30 fps", self.fps));
        }
        if self.bps_motion_indices.iter().any(|&i| i >= self.bps_points) {
            return bad(format!(
                "bps_motion_indices must be indices below bps_points {}",
                self.bps_points
            ));
        }
        if self.conditioning.has_dynamic_bps() == self.bps_motion_indices.is_empty() {
            return bad(format!(
                "conditioning {:?} {} per-frame basis points (got {})",
                self.conditioning.name(),
                if self.conditioning.has_dynamic_bps() { "needs" } else { "has no" },
                self.bps_motion_indices.len()
            ));
        }
        if self.hand_goal && self.conditioning == ObjectConditioning::Lingo {
            return bad("hand_goal: the lingo condition already ends with the hand goal".into());
        }
        if self.text_dim == 0 {
            return bad("text_dim must be positive".into());
        }
        Ok(())
    }

    /// Corpus frames per model frame.
    pub fn frame_stride(&self) -> usize {
        (30.0 / self.fps).round() as usize
    }
}

/// Farthest-point subset of `m` of the given basis points, starting at index 0: spreads the
/// per-frame points evenly over the sphere whatever K is.
pub fn farthest_point_subset(points: &[glam::Vec3], m: usize) -> Vec<usize> {
    let m = m.min(points.len());
    if m == 0 {
        return Vec::new();
    }
    let mut chosen = vec![0usize];
    let mut d2: Vec<f32> = points.iter().map(|p| p.distance_squared(points[0])).collect();
    while chosen.len() < m {
        let (best, _) =
            d2.iter()
                .enumerate()
                .fold((0, -1.0f32), |acc, (i, &d)| if d > acc.1 { (i, d) } else { acc });
        chosen.push(best);
        for (i, p) in points.iter().enumerate() {
            d2[i] = d2[i].min(p.distance_squared(points[best]));
        }
    }
    chosen
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Bundles saved before the output smoothing existed have no such field: they must read as
    /// `none`, and a `none` config must save exactly as they did (their hashes stay valid).
    #[test]
    fn output_smoothing_is_absent_when_none_and_round_trips_otherwise() {
        let c = DenoiserConfig::paper(64, 0, vec![0, 5, 9]);
        let j = serde_json::to_value(&c).unwrap();
        assert!(j.get("output_smoothing").is_none(), "{j}");
        assert_eq!(serde_json::from_value::<DenoiserConfig>(j).unwrap(), c);
        let smooth = DenoiserConfig { output_smoothing: OutputSmoothing::Binomial3, ..c };
        let j = serde_json::to_value(&smooth).unwrap();
        assert_eq!(j["output_smoothing"], "binomial3");
        assert_eq!(serde_json::from_value::<DenoiserConfig>(j).unwrap(), smooth);
    }

    /// Bundles saved before the near distance was a setting read the paper's 0.5 m and save as
    /// they did; another distance is written out and read back.
    #[test]
    fn near_object_distance_is_absent_at_the_papers_and_round_trips_otherwise() {
        let c = DenoiserConfig::paper(64, 0, vec![0, 5, 9]);
        let j = serde_json::to_value(&c).unwrap();
        assert!(j.get("near_object_m").is_none(), "{j}");
        assert_eq!(serde_json::from_value::<DenoiserConfig>(j).unwrap().near_object_m, 0.5);
        let wide = DenoiserConfig { near_object_m: 1.2, ..c.clone() };
        let j = serde_json::to_value(&wide).unwrap();
        assert_eq!(j["near_object_m"], serde_json::json!(1.2f32));
        assert_eq!(serde_json::from_value::<DenoiserConfig>(j).unwrap(), wide);
        for bad in [0.0, -0.5, f32::NAN, 3.5] {
            let e = DenoiserConfig { near_object_m: bad, ..c.clone() }.validate().unwrap_err();
            assert!(e.to_string().contains("near_object_m"), "{e}");
        }
    }

    #[test]
    fn unknown_fields_and_bad_values_are_errors() {
        let c = DenoiserConfig::paper(64, 0, vec![0, 5, 9]);
        c.validate().unwrap();
        let mut j = serde_json::to_value(&c).unwrap();
        j["d_modle"] = 3.into();
        let e = serde_json::from_value::<DenoiserConfig>(j).unwrap_err().to_string();
        assert!(e.contains("d_modle"), "{e}");
        let bad = DenoiserConfig { n_heads: 5, ..c.clone() };
        assert!(bad.validate().unwrap_err().to_string().contains("n_heads"));
        let bad = DenoiserConfig { bps_motion_indices: vec![64], ..c.clone() };
        assert!(bad.validate().is_err());
        let bad = DenoiserConfig { fps: 7.0, ..c.clone() };
        assert!(bad.validate().is_err());
        // Baselines have no per-frame points, ours needs them; old configs read as ours.
        let bad = DenoiserConfig { conditioning: ObjectConditioning::Chois, ..c.clone() };
        assert!(bad.validate().unwrap_err().to_string().contains("has no per-frame"));
        DenoiserConfig {
            conditioning: ObjectConditioning::Lingo,
            bps_motion_indices: vec![],
            ..c.clone()
        }
        .validate()
        .unwrap();
        let bad = DenoiserConfig { bps_motion_indices: vec![], ..c.clone() };
        assert!(bad.validate().unwrap_err().to_string().contains("needs per-frame"));
        let mut old = serde_json::to_value(&c).unwrap();
        old.as_object_mut().unwrap().remove("conditioning");
        assert_eq!(
            serde_json::from_value::<DenoiserConfig>(old).unwrap().conditioning,
            ObjectConditioning::Giraf
        );
    }

    #[test]
    fn farthest_points_are_distinct_and_spread() {
        let basis = crate::features::bps::BpsBasis::sample(256, 1);
        let idx = farthest_point_subset(&basis.points, 32);
        let mut s = idx.clone();
        s.sort();
        s.dedup();
        assert_eq!(s.len(), 32);
        // Spread: the minimum pairwise gap of the subset beats that of the first 32 points.
        let gap = |ix: &[usize]| {
            let mut g = f32::MAX;
            for a in 0..ix.len() {
                for b in 0..a {
                    g = g.min(basis.points[ix[a]].distance(basis.points[ix[b]]));
                }
            }
            g
        };
        assert!(gap(&idx) > gap(&(0..32).collect::<Vec<_>>()));
    }
}
