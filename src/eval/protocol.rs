//! The evaluation protocol of the paper's tables. Every test sequence with an object is
//! generated again by each method from *its own* start: the recorded first frame's pose, the
//! part's state in that frame, the object with its placement, and the sequence's text. The
//! generation is compared frame by frame with the recorded continuation (reconstruction), and
//! scored on its own (contact against the recorded contacts, penetration, task success, hand
//! control). Text–motion metrics (R-precision, FID, diversity) are computed from the generated
//! clips by the evaluator, outside this file (`giraf eval protocol`).
//!
//! Frames compared: the first `min(generated, recorded)` 30 fps frames. A method generates as
//! many chained windows as cover the recorded length, at most [`ProtocolOptions::max_windows`].
use glam::Vec3;
use serde::Serialize;

use crate::body::Body;
use crate::data::labels::Labeller;
use crate::data::sequence::{Action, MotionSequence, ObjectSpec};
use crate::dno::DnoConfig;
use crate::error::{Error, Result};
use crate::eval::metrics::{self, ContactUnit, CONTACT_THRESHOLD_M};
use crate::eval::peer_metrics;
use crate::eval::physical::{self, ObjectGeometry};
pub use crate::eval::scores::{PeerScores, SampleScores};
use crate::eval::success::{self, Direction};
use crate::features::bps::BpsConfig;
use crate::generate::{SampleOptions, Scene};
use crate::generator::Generator;
use crate::model::ModelBundle;
use crate::object::{ArticulatedObject, ObjectCategory};
use crate::skeleton::forward_kinematics;
use crate::text::TextEncoder;
use burn::tensor::Device;

/// A hand "is used" by a clip when its nearest effector is within
/// [`CONTACT_THRESHOLD_M`] of the part on at least this many frames (the success check's count).
pub const HAND_USE_FRAMES: usize = success::CONTACT_FRAMES;

/// How the methods are run.
#[derive(Clone, Debug, Serialize)]
pub struct ProtocolOptions {
    /// Samples per test sequence (each with its own seed).
    pub samples: usize,
    /// Seed of sample `s` of test sequence `i`: `seed + 1000·i + s`.
    pub seed: u64,
    /// DDIM steps (`None`: the model's own, 100 for the shipped one).
    pub steps: Option<usize>,
    /// Most chained windows per sample (4 s each at the shipped model's 60 frames / 15 fps).
    pub max_windows: usize,
    /// MPVPE on every n-th compared frame (skinning 13k vertices per frame is the slow part).
    pub vertex_stride: usize,
    /// Penetration (exact winding-number tests of every vertex) on every n-th frame.
    pub penetration_stride: usize,
}

impl Default for ProtocolOptions {
    fn default() -> Self {
        Self {
            samples: 1,
            seed: 0,
            steps: None,
            max_windows: 8,
            vertex_stride: 4,
            penetration_stride: 4,
        }
    }
}

/// One way of generating: a trained model directory, optionally refined by DNO.
#[derive(Clone, Debug)]
pub struct MethodSpec {
    pub name: String,
    pub model_dir: std::path::PathBuf,
    pub dno: Option<DnoConfig>,
    /// How the samples are decoded; `None`: the product's decoding (`Decoding::default()`).
    /// `Decoding::Network` scores the network's own output, which the equal-budget tables
    /// need beside the shipped decoding (the decoder can hide differences between networks).
    pub decoding: Option<crate::generate::Decoding>,
}

/// A recorded test sequence turned into a generation request.
#[derive(Clone, Debug)]
pub struct TestCase {
    pub gt: MotionSequence,
    pub object: ArticulatedObject,
    pub category: String,
    /// The way the part must move first for the task to succeed.
    pub direction: Direction,
    pub held_out: bool,
}

impl TestCase {
    /// `None` for sequences without an object (locomotion).
    pub fn from_sequence(gt: &MotionSequence) -> Result<Option<Self>> {
        let Some((spec, placement)) = &gt.object else { return Ok(None) };
        let object = match spec {
            ObjectSpec::Catalog { category, params } => {
                let mut o =
                    ArticulatedObject::from_catalog(ObjectCategory::from_name(category)?, params)?;
                o.placement = *placement;
                o
            }
            ObjectSpec::Glb { path, .. } => {
                return Err(Error::invalid(format!(
                    "sequence {:?}: GLB object {path:?} is not supported by the protocol yet",
                    gt.id
                )))
            }
        };
        if gt.object_states.len() != gt.num_frames() || gt.num_frames() < 3 {
            return Err(Error::invalid(format!(
                "sequence {:?}: needs ≥ 3 frames with object states",
                gt.id
            )));
        }
        // Every action but "close" opens the part first (put in / take out / open-close open it,
        // then close it again).
        let direction = if gt.action == Action::Close { Direction::Close } else { Direction::Open };
        let category = spec.category().to_string();
        Ok(Some(Self {
            held_out: ObjectCategory::from_name(&category).is_ok_and(|c| c.info().held_out),
            gt: gt.clone(),
            object,
            category,
            direction,
        }))
    }

    /// The generation request: the recorded start, object and state.
    pub fn scene(&self) -> Scene {
        let spec = self.gt.object.as_ref().expect("a test case has an object").0.clone();
        Scene {
            object: Some((spec, self.object.clone())),
            initial_state: self.gt.object_states[0],
            start_pose: self.gt.poses[0].clone(),
        }
    }
}

/// Chained windows that cover `frames_30` frames at 30 fps: a clip of `w` windows has
/// `window + (w − 1)(window − overlap)` model frames, `(model frames − 1)·stride + 1` at 30 fps.
pub fn windows_for(
    frames_30: usize,
    window: usize,
    overlap: usize,
    stride: usize,
    max_windows: usize,
) -> usize {
    let step = window.saturating_sub(overlap).max(1);
    let model_frames = (frames_30.saturating_sub(1)).div_ceil(stride.max(1)) + 1;
    let w = if model_frames <= window { 1 } else { 1 + (model_frames - window).div_ceil(step) };
    w.clamp(1, max_windows.max(1))
}

/// Per-frame hand–part distances of a clip (metres, [left, right]).
fn hand_distances(
    body: &Body,
    object: &ArticulatedObject,
    seq: &MotionSequence,
) -> Result<Vec<[f32; 2]>> {
    Ok(Labeller::new(
        &body.skeleton,
        Some(object),
        &BpsConfig { num_points: 16, ..BpsConfig::default() },
    )?
    .label(seq)?
    .hand_part_distance)
}

/// The generated clip cut to the first `n` frames (for the frame-wise comparison).
fn first_frames(seq: &MotionSequence, n: usize) -> MotionSequence {
    let mut s = seq.clone();
    s.poses.truncate(n);
    s.object_states.truncate(n);
    s.hand_contact.truncate(n);
    s.foot_contact.truncate(n);
    s.segments.retain(|g| g.start < n);
    for g in &mut s.segments {
        g.end = g.end.min(n);
    }
    s
}

/// Scores one generated clip against its test case.
pub fn score(
    body: &Body,
    case: &TestCase,
    geometry: &ObjectGeometry,
    generated: &MotionSequence,
    options: &ProtocolOptions,
) -> Result<SampleScores> {
    let n = generated.num_frames().min(case.gt.num_frames());
    if n < 3 || generated.object_states.len() != generated.num_frames() {
        return Err(Error::invalid(format!(
            "sequence {:?}: the generated clip has {} frames with {} object states",
            case.gt.id,
            generated.num_frames(),
            generated.object_states.len()
        )));
    }
    let pred = first_frames(generated, n);
    let gt = first_frames(&case.gt, n);
    let joints = |s: &MotionSequence| -> Vec<Vec<Vec3>> {
        s.poses.iter().map(|p| forward_kinematics(&body.skeleton, p).positions()).collect()
    };
    let (pj, gj) = (joints(&pred), joints(&gt));
    let stride = options.vertex_stride.max(1);
    let verts = |s: &MotionSequence| -> Vec<Vec<Vec3>> {
        s.poses.iter().step_by(stride).map(|p| body.posed_vertices(p)).collect()
    };
    let (pd, gd) =
        (hand_distances(body, &case.object, &pred)?, hand_distances(body, &case.object, &gt)?);
    let (pc, gc) = (
        metrics::contact_labels(&pd, CONTACT_THRESHOLD_M)?,
        metrics::contact_labels(&gd, CONTACT_THRESHOLD_M)?,
    );
    let physical =
        physical::measure(body, &case.object, geometry, &pred, options.penetration_stride)?;
    // Success and hand use look at the whole generated clip, not only the compared part.
    let full = hand_distances(body, &case.object, generated)?;
    let used =
        |h: usize| full.iter().filter(|d| d[h] < CONTACT_THRESHOLD_M).count() >= HAND_USE_FRAMES;
    let success = success::measure(&body.skeleton, &case.object, generated, case.direction)?;
    // The peers' metrics look at the whole generated clip too.
    let peer = PeerScores {
        hand_part: peer_metrics::hand_part_contact(
            body,
            &peer_metrics::hand_vertices(body),
            &case.object,
            geometry,
            generated,
            options.penetration_stride,
        )?,
        articulation: peer_metrics::articulation_success(
            &generated.object_states,
            case.object.primary().joint.kind,
            case.direction == Direction::Open,
            success.unheld_travel_fraction,
        )?,
        foot_sliding_mm: peer_metrics::foot_sliding_chois_mm(&joints(generated), 0.0)?,
    };
    Ok(SampleScores {
        id: case.gt.id.clone(),
        category: case.category.clone(),
        held_out: case.held_out,
        text: case.gt.text.clone(),
        sample: 0,
        seed: 0,
        frames_generated: generated.num_frames(),
        frames_compared: n,
        mpjpe_cm: metrics::mpjpe_cm(&pj, &gj)?,
        mpvpe_cm: metrics::mpvpe_cm(&verts(&pred), &verts(&gt))?,
        hand_error_cm: metrics::hand_error_cm(&pj, &gj)?,
        object_error_cm: metrics::object_error_cm(
            &case.object,
            &pred.object_states,
            &gt.object_states,
        )?,
        contact: metrics::contact_counts(&pc, &gc, ContactUnit::HandFrame)?,
        contact_distance_cm: metrics::contact_distance_cm(&pd, &gc, ContactUnit::HandFrame)?,
        penetration_cm: physical.penetration_depth_cm,
        penetration_frequency: physical.penetration_frequency,
        jitter_m_s2: physical.jitter_m_s2,
        success,
        hands_named: case.gt.hands,
        hands_used: [used(0), used(1)],
        seconds: 0.0,
        peer: Some(peer),
    })
}

/// A method loaded once for all test cases.
pub struct Method {
    pub spec: MethodSpec,
    pub bundle: ModelBundle,
}

impl Method {
    pub fn load(spec: MethodSpec, device: &Device) -> Result<Self> {
        let bundle = ModelBundle::load_dir(&spec.model_dir, device)?;
        Ok(Self { spec, bundle })
    }

    /// One line for the results' methods table: conditioning, FiLM input, network size,
    /// training budget and switches (from the config tree saved beside the weights), and DNO.
    pub fn describe(&self) -> String {
        let d = &self.bundle.config.denoiser;
        let t = &self.bundle.config.training;
        let film = if !d.conditioning.has_dynamic_bps() {
            "no dynamic BPS, no FiLM".to_string()
        } else {
            format!(
                "dynamic BPS M = {}, FiLM locomotion input {}",
                d.bps_motion_indices.len(),
                format!("{:?}", d.locomotion_embedding).to_lowercase()
            )
        };
        let steps = t["history"]["step"].as_u64().or_else(|| t["config"]["steps"].as_u64());
        let batch = t["config"]["batch_size"].as_u64();
        let budget = match (steps, batch) {
            (Some(s), Some(b)) => format!("{s} steps × {b}"),
            _ => "budget unknown".into(),
        };
        let ablation = &t["config"]["ablation"];
        let mut switches = Vec::new();
        if ablation["mixed_batches"].as_bool() == Some(true) {
            switches.push("mixed batches");
        }
        if ablation["no_augmentation"].as_bool() == Some(true) {
            switches.push("no augmentation");
        }
        let switches =
            if switches.is_empty() { String::new() } else { format!(", {}", switches.join(", ")) };
        let dno = self.spec.dno.as_ref().map_or(String::new(), |c| {
            format!(
                ", DNO {} iterations",
                c.stages
                    .iter()
                    .map(|s| format!("{} {}", s.iterations, s.name))
                    .collect::<Vec<_>>()
                    .join(" + ")
            )
        });
        let goal = if d.hand_goal { " + hand goal" } else { "" };
        let decoding = match self.spec.decoding {
            Some(crate::generate::Decoding::Network) => ", the network's own output (no decoder)",
            Some(crate::generate::Decoding::HandCoupling) => {
                ", decoded with the hand coupling only"
            }
            Some(crate::generate::Decoding::HandReach) => ", decoded without the body follow",
            Some(crate::generate::Decoding::BodyFollow) | None => "",
        };
        format!(
            "`{}`: {} conditioning{goal}, {film}, {} layers × {}, {budget}{switches}{dno}{decoding}",
            self.spec.model_dir.display(),
            d.conditioning.name(),
            d.n_layers,
            d.d_model
        )
    }

    /// Generates sample `sample` of `case` (30 fps, world frame) on `body` and `device`.
    pub fn generate(
        &self,
        body: &Body,
        device: &Device,
        case: &TestCase,
        text_embedding: &[f32],
        (sample, seed): (usize, u64),
        options: &ProtocolOptions,
    ) -> Result<MotionSequence> {
        let generator = Generator::new(&self.bundle, body, device);
        let d = &self.bundle.config.denoiser;
        let mut opts = SampleOptions::from_bundle(&self.bundle, seed);
        if let Some(s) = options.steps {
            opts.sample_steps = s;
        }
        opts.windows = windows_for(
            case.gt.num_frames(),
            d.window_frames,
            opts.chain_overlap,
            d.frame_stride(),
            options.max_windows,
        );
        let mut generation =
            generator.prepare(case.scene(), text_embedding, &case.gt.text, opts)?;
        generation.dno = self.spec.dno.clone();
        if let Some(decoding) = self.spec.decoding {
            generation = generation.with_decoding(decoding);
        }
        let mut g =
            generator.generate(&generation).map_err(|e| e.context(&self.spec.name))?.sequence;
        g.id = format!("{}-{}-{sample}", case.gt.id, self.spec.name);
        Ok(g)
    }
}

/// One method over all cases: the scores and the generated clips (for the evaluator).
pub struct MethodRun {
    pub scores: Vec<SampleScores>,
    pub clips: Vec<MotionSequence>,
}

/// The test set a method runs on: the cases, each one's exact object geometry and its
/// sentence's MiniLM embedding, index by index.
#[derive(Clone, Copy)]
pub struct CaseSet<'a> {
    pub cases: &'a [TestCase],
    pub geometries: &'a [ObjectGeometry],
    pub text: &'a [Vec<f32>],
}

/// Runs `method` on every case of `set`, `options.samples` times each. `progress(done, total,
/// last)` after every sample.
pub fn run_method(
    method: &Method,
    body: &Body,
    set: CaseSet,
    options: &ProtocolOptions,
    device: &Device,
    progress: &mut dyn FnMut(usize, usize, &SampleScores),
) -> Result<MethodRun> {
    let CaseSet { cases, geometries, text } = set;
    if cases.len() != text.len() || cases.len() != geometries.len() {
        return Err(Error::invalid(format!(
            "protocol: {} cases, {} text embeddings, {} geometries",
            cases.len(),
            text.len(),
            geometries.len()
        )));
    }
    let total = cases.len() * options.samples;
    let mut run = MethodRun { scores: Vec::with_capacity(total), clips: Vec::with_capacity(total) };
    for (i, case) in cases.iter().enumerate() {
        for s in 0..options.samples {
            let seed = options.seed + 1000 * i as u64 + s as u64;
            let t0 = std::time::Instant::now();
            let g = method.generate(body, device, case, &text[i], (s, seed), options)?;
            let mut sc = score(body, case, &geometries[i], &g, options)?;
            sc.sample = s;
            sc.seed = seed;
            sc.seconds = t0.elapsed().as_secs_f64();
            progress(run.scores.len() + 1, total, &sc);
            run.scores.push(sc);
            run.clips.push(g);
        }
    }
    Ok(run)
}

/// The test cases of a split's sequences (those with an object) and their MiniLM embeddings.
pub fn cases_and_text(
    sequences: &[MotionSequence],
    encoder: &TextEncoder,
) -> Result<(Vec<TestCase>, Vec<Vec<f32>>)> {
    let mut cases = Vec::new();
    for s in sequences {
        if let Some(c) = TestCase::from_sequence(s)? {
            cases.push(c);
        }
    }
    let prompts: Vec<String> = cases.iter().map(|c| c.gt.text.clone()).collect();
    let text = encoder.embed_all(&prompts, crate::text::EMBED_ALL_BATCH)?;
    Ok((cases, text))
}

/// Text–motion agreement of `motion` (one embedding per clip) with `text` (the clip's text's
/// embedding; `text_ids` says which clips share a text), and its distribution against the
/// recorded clips' embeddings `reference`: R-precision (top-1/2/3 in batches of 32, mean over
/// the evaluator's 20 seeded shuffles, as its own ground-truth report), MM distance, FID, and
/// diversity over min(300, clips) pairs. Needs at least 32 clips.
pub fn retrieval(
    text: &[Vec<f32>],
    motion: &[Vec<f32>],
    text_ids: &[usize],
    reference: &[Vec<f32>],
    seed: u64,
) -> Result<crate::eval::scores::Retrieval> {
    if motion.len() < metrics::R_PRECISION_BATCH {
        return Err(Error::invalid(format!(
            "text–motion metrics need at least {} clips (got {}): evaluate more sequences",
            metrics::R_PRECISION_BATCH,
            motion.len()
        )));
    }
    let r = crate::eval::evaluator::retrieval(
        text,
        motion,
        text_ids,
        crate::eval::evaluator::RETRIEVAL_REPEATS,
        seed,
    )?;
    let pairs = metrics::DIVERSITY_PAIRS.min(motion.len());
    Ok(crate::eval::scores::Retrieval {
        r_precision: r.r_precision,
        r_precision_std: r.r_precision_std,
        multimodal_distance: r.multimodal_distance,
        fid: metrics::fid(motion, reference)?,
        diversity: metrics::diversity(motion, pairs, seed)?,
        diversity_pairs: pairs,
    })
}

/// R-precision, MM distance, FID and diversity of the recorded clips and of each method's clips
/// (`clips[m]`: `samples` clips per case, in case order), over the seen categories only, as the
/// main tables; each clip is paired with its case's text, and clips with the same text share an
/// id (the corpus's templates repeat). Returns the recorded clips' scores and one per method.
pub fn text_motion_metrics(
    evaluator: &crate::eval::evaluator::Evaluator,
    skeleton: &crate::skeleton::Skeleton,
    cases: &[TestCase],
    text: &[Vec<f32>],
    samples: usize,
    clips: &[&[MotionSequence]],
    seed: u64,
) -> Result<(crate::eval::scores::Retrieval, Vec<crate::eval::scores::Retrieval>)> {
    let seen: Vec<usize> = (0..cases.len()).filter(|&i| !cases[i].held_out).collect();
    let text_seen: Vec<Vec<f32>> = seen.iter().map(|&i| text[i].clone()).collect();
    let text_emb = evaluator.embed_texts(&text_seen)?;
    let mut ids: Vec<&str> = Vec::new();
    let text_ids: Vec<usize> = seen
        .iter()
        .map(|&i| {
            let t = cases[i].gt.text.as_str();
            ids.iter().position(|x| *x == t).unwrap_or_else(|| {
                ids.push(t);
                ids.len() - 1
            })
        })
        .collect();
    let gt_motion = evaluator
        .embed_motions(skeleton, &seen.iter().map(|&i| &cases[i].gt).collect::<Vec<_>>())?;
    let recorded = retrieval(&text_emb, &gt_motion, &text_ids, &gt_motion, seed)?;
    let texts: Vec<Vec<f32>> =
        text_emb.iter().flat_map(|t| std::iter::repeat_n(t.clone(), samples)).collect();
    let clip_ids: Vec<usize> =
        text_ids.iter().flat_map(|&t| std::iter::repeat_n(t, samples)).collect();
    let mut per_method = Vec::with_capacity(clips.len());
    for method_clips in clips {
        let picked: Vec<&MotionSequence> = seen
            .iter()
            .flat_map(|&i| (0..samples).map(move |s| i * samples + s))
            .map(|k| &method_clips[k])
            .collect();
        let motion = evaluator.embed_motions(skeleton, &picked)?;
        per_method.push(retrieval(&texts, &motion, &clip_ids, &gt_motion, seed)?);
    }
    Ok((recorded, per_method))
}

/// The recorded sequences scored as if they were generated (every reconstruction error 0):
/// what the contact, penetration, success and hand-use numbers of the data itself are.
pub fn score_ground_truth(
    body: &Body,
    cases: &[TestCase],
    geometries: &[ObjectGeometry],
    options: &ProtocolOptions,
) -> Result<Vec<SampleScores>> {
    cases.iter().zip(geometries).map(|(c, g)| score(body, c, g, &c.gt, options)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::sequence::HandUse;

    /// The text–motion metrics: a method whose clips are the recordings scores exactly as the
    /// recordings do (FID 0), and held-out cases do not count, whatever their clips are.
    #[test]
    fn text_motion_metrics_score_seen_cases_against_the_recordings() {
        use crate::eval::evaluator::tests::{clip, skeleton, tiny_config, untrained, Walk};
        let sk = skeleton();
        let object = ArticulatedObject::catalog(ObjectCategory::Drawer);
        let n = 40;
        let cases: Vec<TestCase> = (0..n)
            .map(|i| TestCase {
                gt: clip(
                    &sk,
                    &format!("c{i}"),
                    &format!("text {}", i % 12),
                    Walk {
                        frames: 48,
                        start: Vec3::new(i as f32 * 0.1, 0.0, 0.0),
                        yaw: i as f32 * 0.3,
                        speed: 0.5 + (i % 5) as f32 * 0.3,
                        turn: (i % 3) as f32 * 0.2 - 0.2,
                        arm: (16 + i % 2 * 4, 0.3 + (i % 7) as f32 * 0.1),
                    },
                ),
                object: object.clone(),
                category: "drawer".into(),
                direction: Direction::Open,
                held_out: i % 10 == 9,
            })
            .collect();
        let gts: Vec<&MotionSequence> = cases.iter().map(|c| &c.gt).collect();
        let ev = untrained(&sk, &gts, tiny_config());
        let text: Vec<Vec<f32>> = (0..n)
            .map(|i| {
                (0..crate::eval::evaluator::TEXT_EMBEDDING_DIM)
                    .map(|k| (((i % 12) * 131 + k * 17) % 97) as f32 / 97.0 - 0.5)
                    .collect()
            })
            .collect();
        let recorded_clips: Vec<MotionSequence> = cases.iter().map(|c| c.gt.clone()).collect();
        // The held-out cases' clips replaced by another motion (a fast turning run with the arm
        // raised high; the embedding ignores where in the world a clip is, so not a shift).
        let mut other = recorded_clips.clone();
        for (i, c) in other.iter_mut().enumerate() {
            if cases[i].held_out {
                *c = clip(
                    &sk,
                    "x",
                    "x",
                    Walk {
                        frames: 48,
                        start: Vec3::ZERO,
                        yaw: 0.0,
                        speed: 2.5,
                        turn: 1.0,
                        arm: (16, 1.2),
                    },
                );
            }
        }
        // The check can fail: the same replacement on a seen case changes the scores.
        let mut seen_changed = recorded_clips.clone();
        seen_changed[0] = clip(
            &sk,
            "x",
            "x",
            Walk { frames: 48, start: Vec3::ZERO, yaw: 0.0, speed: 2.5, turn: 1.0, arm: (16, 1.2) },
        );
        let all = [&recorded_clips[..], &other[..], &seen_changed[..]];
        let (rec, per) = text_motion_metrics(&ev, &sk, &cases, &text, 1, &all, 7).unwrap();
        assert_eq!(per.len(), 3);
        assert!(per[2].fid > 1e-6, "a changed seen clip moves FID: {}", per[2].fid);
        for m in &per[..2] {
            assert_eq!(m.r_precision, rec.r_precision);
            assert_eq!(m.multimodal_distance, rec.multimodal_distance);
            assert!(m.fid.abs() < 1e-6, "FID of the recordings against themselves: {}", m.fid);
        }
        assert_eq!(rec.r_precision.len(), 3);
    }

    /// Window counts cover the recording: 60-frame windows at stride 2 with overlap 8 give 119
    /// frames for one window and 52 more model frames (104 at 30 fps) per extra window.
    #[test]
    fn windows_cover_the_recorded_length() {
        assert_eq!(windows_for(1, 60, 8, 2, 8), 1);
        assert_eq!(windows_for(119, 60, 8, 2, 8), 1);
        assert_eq!(windows_for(120, 60, 8, 2, 8), 2);
        assert_eq!(windows_for(223, 60, 8, 2, 8), 2);
        assert_eq!(windows_for(224, 60, 8, 2, 8), 3);
        assert_eq!(windows_for(10_000, 60, 8, 2, 8), 8, "capped");
        for frames in [2, 50, 119, 200, 400, 700] {
            let w = windows_for(frames, 60, 8, 2, 64);
            let covered = |w: usize| (60 + (w - 1) * 52 - 1) * 2 + 1;
            assert!(
                covered(w) >= frames && (w == 1 || covered(w - 1) < frames),
                "{frames} frames → {w} windows"
            );
        }
    }

    /// The recorded clip scored against itself: zero reconstruction error, perfect contact
    /// agreement, and the task succeeds with the hands its text names.
    #[test]
    fn ground_truth_against_itself_is_perfect() {
        use crate::data::synth::{sample_interaction, Split};
        use giraf_core::test_support::test_rig;
        let rig = test_rig();
        let limits = crate::data::limits::JointLimits::new(&rig);
        let body = crate::body::Body::from_glb(
            &std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/body.glb")).unwrap(),
            "body.glb",
        )
        .unwrap();
        let mut checked = 0;
        for seed in 0..8 {
            let (mut seq, obj) =
                sample_interaction(&rig, &limits, "t".into(), seed, Split::Test).unwrap();
            if !matches!(seq.action, Action::Open | Action::Close) {
                continue;
            }
            seq.object.as_mut().unwrap().1 = obj.placement;
            let case = TestCase::from_sequence(&seq).unwrap().unwrap();
            let geometry = ObjectGeometry::new(&case.object).unwrap();
            let options =
                ProtocolOptions { vertex_stride: 20, penetration_stride: 20, ..Default::default() };
            let s = score(&body, &case, &geometry, &seq, &options).unwrap();
            assert_eq!(
                (s.mpjpe_cm, s.mpvpe_cm, s.hand_error_cm, s.object_error_cm),
                (0.0, 0.0, 0.0, 0.0)
            );
            assert_eq!(s.contact.false_positive + s.contact.false_negative, 0);
            assert!(s.contact.true_positive > 0, "the recording has contacts");
            assert!(s.success.success, "{:?}", s.success);
            let named = match seq.hands {
                HandUse::Left => [true, false],
                HandUse::Right => [false, true],
                HandUse::Both => [true, true],
                HandUse::None => [false, false],
            };
            assert_eq!(s.hands_used, named, "{}", seq.text);
            // A clip moved 10 cm sideways: MPJPE is exactly that.
            let mut moved = seq.clone();
            moved.poses.iter_mut().for_each(|p| p.root_translation.x += 0.1);
            let m = score(&body, &case, &geometry, &moved, &options).unwrap();
            assert!(
                (m.mpjpe_cm - 10.0).abs() < 1e-3 && (m.mpvpe_cm - 10.0).abs() < 1e-3,
                "{} {}",
                m.mpjpe_cm,
                m.mpvpe_cm
            );
            checked += 1;
            if checked == 2 {
                break;
            }
        }
        assert!(checked > 0);
    }
}
