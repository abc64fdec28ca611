//! The acceptance check: 16 prompts (four per training object: open with the right hand, with
//! the left, walk over and open with both, close with the right from 70 % open), each sampled
//! from the model's standing pose in front of the catalog object and measured by
//! [`success::measure`] and [`physical::jitter`]. `giraf eval success` prints and writes what
//! [`run`] returns.
use serde::Serialize;

use crate::error::{Error, Result};
use crate::eval::physical;
use crate::eval::success::{self, Direction, SuccessReport};
use crate::generate::{Decoding, Generated};
use crate::generator::{Generation, Generator};
use crate::request::Request;
use crate::skeleton::Pose;
use crate::text::TextEncoder;

/// Which wording of the 16 prompts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PromptSet {
    /// The training templates' wording (`success::acceptance_prompts`).
    Acceptance,
    /// Worded unlike them (`success::paraphrase_prompts`).
    Paraphrase,
}

impl PromptSet {
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "acceptance" => Ok(Self::Acceptance),
            "paraphrase" => Ok(Self::Paraphrase),
            other => Err(Error::invalid(format!(
                "prompt set {other:?}: expected acceptance or paraphrase"
            ))),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Acceptance => "acceptance",
            Self::Paraphrase => "paraphrase",
        }
    }

    /// `(object, prompt, direction, start fraction of the part's range)`.
    pub fn prompts(self) -> Vec<(&'static str, String, Direction, f32)> {
        match self {
            Self::Acceptance => success::acceptance_prompts(),
            Self::Paraphrase => success::paraphrase_prompts(),
        }
    }
}

#[derive(Clone, Debug)]
pub struct AcceptanceOptions {
    pub prompts: PromptSet,
    /// DDIM steps (None: the model's).
    pub steps: Option<usize>,
    pub windows: usize,
    /// Classifier-free guidance scale (None: the model's).
    pub guidance: Option<f32>,
    /// Prompt `i` samples with seed `seed + i`.
    pub seed: u64,
    /// Metres between the object's front and the person.
    pub distance: f32,
    /// The decoder's steps after the network (the product's: all of them).
    pub decoding: Decoding,
}

/// One prompt's sample and its measures.
pub struct AcceptanceSample {
    pub index: usize,
    pub object: &'static str,
    pub direction: Direction,
    pub request: Request,
    /// The generation's inputs: its scene, and what its motion file is written from.
    pub generation: Generation,
    pub generated: Generated,
    pub report: SuccessReport,
    pub jitter_m_s2: f32,
}

pub struct AcceptanceReport {
    pub options: AcceptanceOptions,
    pub samples: Vec<AcceptanceSample>,
}

impl AcceptanceReport {
    pub fn successes(&self) -> usize {
        self.samples.iter().filter(|s| s.report.success).count()
    }

    /// (successes, samples) among the close prompts.
    pub fn closing(&self) -> (usize, usize) {
        let close: Vec<_> =
            self.samples.iter().filter(|s| s.direction == Direction::Close).collect();
        (close.iter().filter(|s| s.report.success).count(), close.len())
    }

    /// What the reach and the follow changed over every sample.
    pub fn corrections(&self) -> DecoderCorrections {
        DecoderCorrections::of(self.samples.iter().map(|s| &s.generated))
    }

    pub fn mean_jitter_m_s2(&self) -> f64 {
        self.samples.iter().map(|s| s.jitter_m_s2 as f64).sum::<f64>()
            / self.samples.len().max(1) as f64
    }

    /// The markdown table's header.
    pub const TABLE_HEADER: &'static str = "| # | object | prompt | reach | contact | direction | held | min hand–part (cm) | contact frames | moved (of range) | unheld travel | jitter (m/s²) |\n|---|---|---|---|---|---|---|---|---|---|---|---|";

    /// One sample's row of the table.
    pub fn table_row(s: &AcceptanceSample) -> String {
        let yn = |b: bool| if b { "yes" } else { "no" };
        let r = &s.report;
        format!(
            "| {} | {} | {} | {} | {} | {} | {} | {:.1} | {} | {:.2} | {:.2} | {:.1} |",
            s.index,
            s.object,
            s.request.prompt(),
            yn(r.reach),
            yn(r.contact),
            yn(r.direction),
            yn(r.held),
            r.min_hand_distance_m * 100.0,
            r.contact_frames,
            r.moved_fraction,
            r.unheld_travel_fraction,
            s.jitter_m_s2
        )
    }

    pub fn summary(&self) -> String {
        let n = self.samples.len();
        let ok = self.successes();
        let (close_ok, close_n) = self.closing();
        format!(
            "success: {ok}/{n} = {:.0}%, closing {close_ok}/{close_n} (reach ∧ contact ≤ 2 cm on ≥ 6 frames ∧ part moved ≥ 25% of its range the requested way ∧ ≤ 20% of its travel with no hand within 5 cm); prompts: {}; hand coupling: {}; hand reach: {}; body follow: {}; mean jitter {:.1} m/s²",
            100.0 * ok as f64 / n.max(1) as f64,
            self.options.prompts.name(),
            on_off(self.options.decoding.hand_coupling()),
            on_off(self.options.decoding.hand_reach()),
            on_off(self.options.decoding.body_follow()),
            self.mean_jitter_m_s2()
        ) + "; "
            + &self.corrections().summary()
    }

    /// success.json.
    pub fn to_json(&self, model: &str) -> serde_json::Value {
        let (close_ok, _) = self.closing();
        let samples: Vec<_> = self.samples.iter().map(|s| serde_json::json!({ "object": s.object, "prompt": s.request.prompt(), "direction": s.direction, "seed": s.request.seed, "request": s.request, "report": s.report, "jitter_m_s2": s.jitter_m_s2 })).collect();
        serde_json::json!({
            "model": model,
            "prompts": self.options.prompts,
            "decoding": self.options.decoding,
            "hand_coupling": self.options.decoding.hand_coupling(),
            "hand_reach": self.options.decoding.hand_reach(),
            "body_follow": self.options.decoding.body_follow(),
            "success": self.successes(),
            "total": self.samples.len(),
            "closing_success": close_ok,
            "mean_jitter_m_s2": self.mean_jitter_m_s2(),
            "decoder_corrections": self.corrections(),
            "samples": samples,
        })
    }
}

/// The request of one acceptance prompt: the catalog object at the origin, its part at
/// `start_fraction` of its range, the person `distance` m in front of it, facing it.
pub fn prompt_request(
    object: &str,
    prompt: &str,
    start_fraction: f32,
    distance: f32,
    seed: u64,
) -> Result<Request> {
    let category = crate::object::ObjectCategory::from_name(object)?;
    let state = crate::object::ArticulatedObject::from_catalog(
        category,
        &crate::object::CatalogParams::default_for(category),
    )?
    .primary()
    .joint
    .limits
    .1 * start_fraction;
    Ok(Request {
        prompt: prompt.into(),
        object: object.into(),
        state,
        distance,
        seed,
        ..Request::default()
    })
}

fn on_off(b: bool) -> &'static str {
    if b {
        "on"
    } else {
        "off"
    }
}

/// One request generated without DNO, decoded as `decoding` says: its generation (the scene
/// and what the motion file is written from) and its clip (what every check here samples).
pub fn generate(
    generator: &Generator,
    encoder: &TextEncoder,
    standing: &Pose,
    request: &Request,
    decoding: Decoding,
) -> Result<(Generation, Generated)> {
    if request.dno.is_some() {
        return Err(Error::invalid("the acceptance checks sample without DNO"));
    }
    let text = encoder.embed_to_vec(&[request.prompt()])?.remove(0);
    let generation = generator
        .prepare_request(request, request.scene(standing, &[])?, &text)?
        .with_decoding(decoding);
    let generated = generator.generate(&generation)?;
    Ok((generation, generated))
}

/// How far the decoder moved the network's motion over a set of clips: the reach's correction
/// of the reaching hand and the body follow's shift, over the frames where each acts (metres).
#[derive(Clone, Debug, Default, Serialize)]
pub struct DecoderCorrections {
    pub reach_frames: usize,
    pub reach_median_m: f32,
    pub reach_p95_m: f32,
    pub follow_frames: usize,
    pub follow_median_m: f32,
    pub follow_p95_m: f32,
}

impl DecoderCorrections {
    pub fn of<'a>(clips: impl IntoIterator<Item = &'a Generated>) -> Self {
        use crate::data::quality::Dist;
        let (mut reach, mut follow) = (Dist::default(), Dist::default());
        for r in clips.into_iter().filter_map(|g| g.decoding.reach.as_ref()) {
            r.hand_corrections_m.iter().for_each(|v| reach.push(*v));
            r.body_shifts_m.iter().for_each(|v| follow.push(*v));
        }
        Self {
            reach_frames: reach.n(),
            reach_median_m: reach.percentile(0.5),
            reach_p95_m: reach.percentile(0.95),
            follow_frames: follow.n(),
            follow_median_m: follow.percentile(0.5),
            follow_p95_m: follow.percentile(0.95),
        }
    }

    pub fn summary(&self) -> String {
        format!(
            "reach correction {:.1} cm median, {:.1} cm p95 over {} frames; body follow {:.1} cm median, {:.1} cm p95 over {} frames",
            self.reach_median_m * 100.0,
            self.reach_p95_m * 100.0,
            self.reach_frames,
            self.follow_median_m * 100.0,
            self.follow_p95_m * 100.0,
            self.follow_frames
        )
    }
}

/// Samples and measures every prompt of `options.prompts` on the CPU; `on_sample` sees each
/// sample as soon as it is measured.
pub fn run(
    generator: &Generator,
    encoder: &TextEncoder,
    standing: &Pose,
    options: &AcceptanceOptions,
    mut on_sample: impl FnMut(&AcceptanceSample) -> Result<()>,
) -> Result<AcceptanceReport> {
    let body = generator.body;
    let mut samples = Vec::new();
    for (index, (object, prompt, direction, start_fraction)) in
        options.prompts.prompts().into_iter().enumerate()
    {
        let request = Request {
            steps: options.steps,
            windows: options.windows,
            guidance: options.guidance,
            ..prompt_request(
                object,
                &prompt,
                start_fraction,
                options.distance,
                options.seed + index as u64,
            )?
        };
        let (generation, generated) =
            generate(generator, encoder, standing, &request, options.decoding)?;
        let obj = &generation.scene.object.as_ref().expect("a request scene has an object").1;
        let report = success::measure(&body.skeleton, obj, &generated.sequence, direction)?;
        let jitter_m_s2 = physical::jitter(body, &generated.sequence);
        let sample = AcceptanceSample {
            index,
            object,
            direction,
            request,
            generation,
            generated,
            report,
            jitter_m_s2,
        };
        on_sample(&sample)?;
        samples.push(sample);
    }
    Ok(AcceptanceReport { options: options.clone(), samples })
}
