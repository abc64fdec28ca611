//! `giraf eval dno`: every acceptance prompt sampled plainly (with the DNO solver's steps, the
//! noise DNO starts from), refined by DNO, and sampled with the model's own steps as a second
//! reference; all three measured by `eval::physical` and `eval::success`.
use crate::dno::DnoConfig;
use crate::error::{Error, Result};
use crate::eval::physical::{measure as physical, ObjectGeometry, PhysicalReport};
use crate::eval::success::{acceptance_prompts, measure as success, Direction, SuccessReport};
use crate::generate::{Generated, SampleOptions, Scene};
use crate::generator::Generator;
use crate::object::ArticulatedObject;
use crate::skeleton::Pose;
use crate::text::TextEncoder;

/// What `giraf eval dno` varies.
#[derive(Clone, Debug)]
pub struct DnoEvalOptions {
    pub windows: usize,
    /// Prompt i samples with seed `seed + i`.
    pub seed: u64,
    /// Start distance in front of the object, metres.
    pub distance: f32,
    pub config: DnoConfig,
    /// Prompt indices to run; empty runs all.
    pub pick: Vec<usize>,
    /// Frame stride of the physical measures.
    pub stride: usize,
}

/// One prompt: the plain sample, the refined one and the default sampler's, measured.
pub struct DnoEvalSample {
    pub index: usize,
    pub object_name: &'static str,
    pub prompt: String,
    pub direction: Direction,
    pub scene: Scene,
    pub object: ArticulatedObject,
    pub seed: u64,
    pub before: Generated,
    pub after: Generated,
    pub physical: [PhysicalReport; 3],
    pub success: [SuccessReport; 3],
    /// The run's record: measures, losses before/after, iterations.
    pub json: serde_json::Value,
}

impl DnoEvalSample {
    pub const TABLE_HEADER: &'static str = "| # | object | prompt | penetration cm (before → after) | frequency | contact cm | jitter m/s² | success |\n|---|---|---|---|---|---|---|---|";

    pub fn table_row(&self) -> String {
        let yn = |b: bool| if b { "yes" } else { "no" };
        let [m0, m1, _] = &self.physical;
        let [s0, s1, _] = &self.success;
        format!(
            "| {} | {} | {} | {:.2} → {:.2} | {:.2} → {:.2} | {:.1} → {:.1} | {:.2} → {:.2} | {} → {} |",
            self.index, self.object_name, self.prompt,
            m0.penetration_depth_cm, m1.penetration_depth_cm, m0.penetration_frequency, m1.penetration_frequency,
            m0.contact_distance_cm, m1.contact_distance_cm, m0.jitter_m_s2, m1.jitter_m_s2,
            yn(s0.success), yn(s1.success)
        )
    }
}

/// Everything a run measured, summarised over the prompts.
pub struct DnoEvalReport {
    pub final_steps: usize,
    pub reference_steps: usize,
    pub total_iterations: usize,
    /// Per prompt: plain, refined, default sampler.
    pub physical: Vec<[PhysicalReport; 3]>,
    pub successes: [usize; 3],
    pub seconds_per_iteration: Vec<f64>,
    pub samples_json: Vec<serde_json::Value>,
}

impl DnoEvalReport {
    fn mean(&self, which: usize, f: fn(&PhysicalReport) -> f32) -> f32 {
        let xs: Vec<f32> =
            self.physical.iter().map(|r| f(&r[which])).filter(|x| x.is_finite()).collect();
        xs.iter().sum::<f32>() / xs.len().max(1) as f32
    }

    fn before_after(&self, f: fn(&PhysicalReport) -> f32) -> (f32, f32) {
        (self.mean(0, f), self.mean(1, f))
    }

    fn median_seconds_per_iteration(&self) -> f64 {
        let mut s = self.seconds_per_iteration.clone();
        s.sort_by(|a, b| a.total_cmp(b));
        s.get(s.len() / 2).copied().unwrap_or(f64::NAN)
    }

    /// The means, before → after, and the default sampler beside them.
    pub fn summary(&self) -> String {
        let n = self.physical.len();
        let change = |(a, b): (f32, f32)| {
            format!("{a:.3} → {b:.3} ({:+.0}%)", (b - a) / a.max(1e-9) * 100.0)
        };
        let [ok_before, ok_after, ok_reference] = self.successes;
        let r = |f: fn(&PhysicalReport) -> f32| self.mean(2, f);
        [
            format!(
                "mean over {n} prompts (plain sample with {} DDIM steps → DNO, {} iterations, {:.2} s per iteration median):",
                self.final_steps,
                self.total_iterations,
                self.median_seconds_per_iteration()
            ),
            format!("- penetration depth (cm, mean per-frame deepest vertex): {}", change(self.before_after(|r| r.penetration_depth_cm))),
            format!("- penetration frequency (frames deeper than 0.5 cm): {}", change(self.before_after(|r| r.penetration_frequency))),
            format!("- contact distance (cm, nearest hand to the part while it moves): {}", change(self.before_after(|r| r.contact_distance_cm))),
            format!("- jitter (m/s², mean joint acceleration): {}", change(self.before_after(|r| r.jitter_m_s2))),
            format!("- success: {ok_before}/{n} → {ok_after}/{n}"),
            format!(
                "- the default sampler ({} DDIM steps, no DNO) for reference: penetration {:.3} cm, frequency {:.3}, contact {:.3} cm, jitter {:.3} m/s², success {ok_reference}/{n}",
                self.reference_steps,
                r(|m| m.penetration_depth_cm), r(|m| m.penetration_frequency), r(|m| m.contact_distance_cm), r(|m| m.jitter_m_s2)
            ),
        ]
        .join("\n")
    }

    /// dno.json.
    pub fn to_json(&self, model: &str, options: &DnoEvalOptions) -> serde_json::Value {
        let [ok_before, ok_after, ok_reference] = self.successes;
        serde_json::json!({
            "model": model, "config": options.config, "windows": options.windows, "seed": options.seed, "final_steps": self.final_steps,
            "summary": {
                "penetration_depth_cm": self.before_after(|r| r.penetration_depth_cm),
                "penetration_frequency": self.before_after(|r| r.penetration_frequency),
                "contact_distance_cm": self.before_after(|r| r.contact_distance_cm),
                "jitter_m_s2": self.before_after(|r| r.jitter_m_s2),
                "success": (ok_before, ok_after),
                "seconds_per_iteration_median": self.median_seconds_per_iteration(),
            },
            "reference_sampler": {
                "steps": self.reference_steps,
                "penetration_depth_cm": self.mean(2, |m| m.penetration_depth_cm),
                "penetration_frequency": self.mean(2, |m| m.penetration_frequency),
                "contact_distance_cm": self.mean(2, |m| m.contact_distance_cm),
                "jitter_m_s2": self.mean(2, |m| m.jitter_m_s2),
                "success": ok_reference,
            },
            "samples": self.samples_json,
        })
    }
}

/// Runs the comparison, calling `on_sample` after each prompt (to print or write it).
pub fn run(
    generator: &Generator,
    encoder: &TextEncoder,
    start_pose: &Pose,
    options: &DnoEvalOptions,
    mut on_sample: impl FnMut(&DnoEvalSample) -> Result<()>,
) -> Result<DnoEvalReport> {
    let (bundle, body) = (generator.bundle, generator.body);
    let config = &options.config;
    let prompts = acceptance_prompts();
    if let Some(bad) = options.pick.iter().find(|&&i| i >= prompts.len()) {
        return Err(Error::invalid(format!("--pick {bad}: there are {} prompts", prompts.len())));
    }
    let mut report = DnoEvalReport {
        final_steps: config.final_steps.unwrap_or(config.ddim_steps),
        reference_steps: bundle.config.diffusion.sample_steps,
        total_iterations: config.total_iterations(),
        physical: Vec::new(),
        successes: [0; 3],
        seconds_per_iteration: Vec::new(),
        samples_json: Vec::new(),
    };
    for (i, (name, prompt, direction, start_fraction)) in prompts.into_iter().enumerate() {
        if !options.pick.is_empty() && !options.pick.contains(&i) {
            continue;
        }
        let seed = options.seed + i as u64;
        let request = crate::eval::acceptance::prompt_request(
            name,
            &prompt,
            start_fraction,
            options.distance,
            seed,
        )?;
        let text = encoder.embed_to_vec(&[prompt.as_str()])?.remove(0);
        let mut opts = SampleOptions::from_bundle(bundle, seed);
        opts.windows = options.windows;
        // The same scene three ways: plain with the final steps (the noise DNO starts from),
        // refined, and plain with the model's own steps.
        let scene = request.scene(start_pose, &[])?;
        let plain_opts = SampleOptions { sample_steps: report.final_steps, ..opts.clone() };
        let plain = generator.prepare(scene.clone(), &text, &prompt, plain_opts)?;
        let mut dno = generator.prepare(scene.clone(), &text, &prompt, opts.clone())?;
        dno.dno = Some(config.clone());
        let reference = generator.prepare(scene.clone(), &text, &prompt, opts)?;
        let obj = scene.object.as_ref().expect("an acceptance prompt has an object").1.clone();
        let geometry = ObjectGeometry::new(&obj)?;
        let g0 = generator.generate(&plain)?;
        let sampled = generator.sample(&dno, |_| {})?;
        let refined = sampled.dno.expect("a generation with DNO settings is refined");
        report.seconds_per_iteration.push(refined.seconds_per_iteration);
        let g1 = generator.finish(&dno, sampled.rows)?;
        let g2 = generator.generate(&reference)?;
        let mut measured = Vec::new();
        let mut succeeded = Vec::new();
        for g in [&g0, &g1, &g2] {
            measured.push(physical(body, &obj, &geometry, &g.sequence, options.stride)?);
            succeeded.push(success(&body.skeleton, &obj, &g.sequence, direction)?);
        }
        let physical: [PhysicalReport; 3] = measured.try_into().expect("three measures");
        let success: [SuccessReport; 3] = succeeded.try_into().expect("three measures");
        for (k, s) in success.iter().enumerate() {
            report.successes[k] += s.success as usize;
        }
        let json = serde_json::json!({
            "object": name, "prompt": prompt, "seed": seed,
            "before": physical[0], "after": physical[1], "reference": physical[2],
            "success_before": success[0], "success_after": success[1], "success_reference": success[2],
            "losses_before": refined.before, "losses_after": refined.after, "iterations": refined.iterations,
        });
        let sample = DnoEvalSample {
            index: i,
            object_name: name,
            prompt,
            direction,
            scene,
            object: obj,
            seed,
            before: g0,
            after: g1,
            physical: physical.clone(),
            success,
            json: json.clone(),
        };
        on_sample(&sample)?;
        report.physical.push(physical);
        report.samples_json.push(json);
    }
    Ok(report)
}
