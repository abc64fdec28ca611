//! `giraf eval` without a subcommand: the paper's protocol (`eval::protocol`).
use std::path::PathBuf;

use giraf::{Error, Result};

use crate::util::{in_parallel, load_body};

/// `giraf eval` without a subcommand: see `eval::protocol`.
#[derive(clap::Args)]
pub struct ProtocolArgs {
    /// The corpus (written by `giraf data synth`).
    #[arg(long)]
    data: Option<PathBuf>,
    #[arg(long, default_value = "test")]
    split: String,
    /// Comma-separated: `ours` (assets/model), `ours-dno` (the same + DNO), or
    /// `NAME=MODEL_DIR` / `NAME=MODEL_DIR+dno` (a trained run directory: baselines, ablations);
    /// `+network` after the directory scores the network's own output (no coupling, reach or
    /// follow).
    #[arg(long, value_delimiter = ',', default_value = "ours")]
    methods: Vec<String>,
    #[arg(long, default_value = "assets/body.glb")]
    body: PathBuf,
    /// Where results.json (every number, per sample) goes.
    #[arg(long, default_value = "docs/results")]
    out: PathBuf,
    /// The markdown report.
    #[arg(long, default_value = "docs/results.md")]
    results_md: PathBuf,
    /// Samples per test sequence.
    #[arg(long, default_value_t = 1)]
    samples: usize,
    /// DDIM steps (default: each model's own).
    #[arg(long)]
    steps: Option<usize>,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Only this many test sequences, spread evenly over the split (a quick look).
    #[arg(long)]
    max_sequences: Option<usize>,
    /// The text–motion evaluator (`giraf eval train-evaluator`'s output) for R-precision, FID,
    /// MM distance and diversity; "none" skips those metrics.
    #[arg(long, default_value = "assets/evaluator")]
    evaluator: PathBuf,
    /// DNO settings for the `+dno` methods (JSON; default: the built-in ones).
    #[arg(long)]
    dno_config: Option<PathBuf>,
    #[arg(long)]
    dno_iterations: Option<usize>,
    #[arg(long, default_value_t = 8)]
    max_windows: usize,
    /// Methods evaluated at once, each on its own thread (the numbers do not depend on it:
    /// every sample's noise comes from its own seed).
    #[arg(long, default_value_t = 1)]
    jobs: usize,
    /// The method the paired-differences table is taken against (default: the first); several,
    /// comma-separated, give a table each (e.g. one per training budget).
    #[arg(long)]
    reference: Option<String>,
    /// Add these methods to the existing OUT/results.json (same data and protocol, which is
    /// checked) instead of starting a new one; a method already there is replaced.
    #[arg(long)]
    append: bool,
}

use giraf::eval::physical::ObjectGeometry;
use giraf::eval::protocol::{
    cases_and_text, run_method, score_ground_truth, Method, MethodSpec, ProtocolOptions,
};
use giraf::eval::results::{markdown, summarize, ResultsReport};

/// `ours`, `ours-dno`, `NAME=DIR`, `NAME=DIR+dno`, `NAME=DIR+network` (the network's own
/// output, no decoder) or `NAME=DIR+network+dno`.
pub(super) fn method_spec(text: &str, dno: &giraf::dno::DnoConfig) -> Result<MethodSpec> {
    let (name, target) = match text.split_once('=') {
        Some((n, t)) => (n.to_string(), t.to_string()),
        None => match text {
            "ours" => ("ours".into(), "assets/model".into()),
            "ours-dno" => ("ours-dno".into(), "assets/model+dno".into()),
            other => {
                return Err(Error::invalid(format!(
                "--methods: unknown method {other:?}; use ours, ours-dno or NAME=MODEL_DIR[+network][+dno]"
            )))
            }
        },
    };
    let mut dir = target.as_str();
    let (mut with_dno, mut decoding) = (false, None);
    loop {
        if let Some(d) = dir.strip_suffix("+dno") {
            (dir, with_dno) = (d, true);
        } else if let Some(d) = dir.strip_suffix("+network") {
            (dir, decoding) = (d, Some(giraf::generate::Decoding::Network));
        } else {
            break;
        }
    }
    if name.is_empty() || dir.is_empty() {
        return Err(Error::invalid(format!("--methods: {text:?} needs NAME=MODEL_DIR")));
    }
    Ok(MethodSpec {
        name,
        model_dir: PathBuf::from(dir),
        dno: with_dno.then(|| dno.clone()),
        decoding,
    })
}

pub fn run(a: ProtocolArgs) -> Result<()> {
    let data = a.data.clone().ok_or_else(|| {
        Error::invalid(
            "giraf eval: --data CORPUS_DIR is required (or use a subcommand: success, dno)",
        )
    })?;
    if a.samples == 0 {
        return Err(Error::invalid("--samples must be at least 1"));
    }
    let dno = crate::sample::dno_config(a.dno_config.as_deref(), a.dno_iterations, None)?;
    let specs = a.methods.iter().map(|m| method_spec(m, &dno)).collect::<Result<Vec<_>>>()?;
    let json_path = a.out.join("results.json");
    let earlier: Option<ResultsReport> = match a.append {
        true => Some(
            serde_json::from_slice(&giraf::error::read_file(&json_path)?)
                .map_err(|e| Error::invalid(format!("{}: {e}", json_path.display())))?,
        ),
        false => None,
    };
    for r in a.reference.iter().flat_map(|list| giraf::eval::results::split_references(list)) {
        let earlier_has = earlier.as_ref().is_some_and(|e| e.methods.iter().any(|m| m.method == r));
        if !specs.iter().any(|m| m.name == r) && !earlier_has {
            return Err(Error::invalid(format!(
                "--reference {r:?} is not one of --methods{}",
                if a.append { " nor of the existing results" } else { "" }
            )));
        }
    }
    let device = burn::tensor::Device::flex();
    let body = load_body(&a.body)?;
    let encoder = giraf::text::TextEncoder::from_default_wheel(&device)?;
    let (manifest, sequences) = giraf::data::corpus::read_corpus(&data, Some(&a.split))?;
    let (mut cases, mut text) = cases_and_text(&sequences, &encoder)?;
    if cases.is_empty() {
        return Err(Error::invalid(format!(
            "{}: split {:?} has no sequence with an object",
            data.display(),
            a.split
        )));
    }
    if let Some(n) = a.max_sequences.filter(|&n| n < cases.len()) {
        let keep: Vec<usize> = (0..n).map(|i| i * cases.len() / n).collect();
        cases = keep.iter().map(|&i| cases[i].clone()).collect();
        text = keep.iter().map(|&i| text[i].clone()).collect();
    }
    let geometries =
        cases.iter().map(|c| ObjectGeometry::new(&c.object)).collect::<Result<Vec<_>>>()?;
    let options = ProtocolOptions {
        samples: a.samples,
        seed: a.seed,
        steps: a.steps,
        max_windows: a.max_windows,
        ..ProtocolOptions::default()
    };
    eprintln!(
        "{} test sequences with an object ({} held out), {} sample(s) each",
        cases.len(),
        cases.iter().filter(|c| c.held_out).count(),
        a.samples
    );
    let gt_scores = score_ground_truth(&body, &cases, &geometries, &options)?;
    let mut ground_truth = summarize("recorded (reference)", &gt_scores);
    let mut summaries = Vec::new();
    let mut all_samples = vec![("recorded".to_string(), gt_scores)];
    let mut clips = Vec::new();
    let evaluate =
        |spec: &MethodSpec| -> Result<(String, String, giraf::eval::protocol::MethodRun)> {
            let name = spec.name.clone();
            let method = Method::load(spec.clone(), &device)?;
            eprintln!("method {name}: {}", method.describe());
            let set = giraf::eval::protocol::CaseSet {
                cases: &cases,
                geometries: &geometries,
                text: &text,
            };
            let run = run_method(
                &method,
                &body,
                set,
                &options,
                &device,
                &mut |done, total, last| {
                    if done == total || done % 10 == 0 {
                        eprintln!("  {name} {done}/{total} {} ({}): MPJPE {:.1} cm, contact F1 {:.2}, success {}, {:.1} s", last.id, last.category, last.mpjpe_cm, last.contact.f1(), last.success.success, last.seconds);
                    }
                },
            )?;
            Ok((name, method.describe(), run))
        };
    let runs = in_parallel(&specs, a.jobs, evaluate)?;
    for (name, model, run) in runs {
        summaries
            .push(giraf::eval::results::MethodSummary { model, ..summarize(&name, &run.scores) });
        all_samples.push((name.clone(), run.scores));
        clips.push((name, run.clips));
    }
    let seen_clips = cases.iter().filter(|c| !c.held_out).count() * a.samples;
    let wanted = a.evaluator.as_os_str() != "none";
    if wanted && seen_clips < giraf::eval::metrics::R_PRECISION_BATCH {
        eprintln!("note: {seen_clips} clips of seen categories are too few for R-precision (batches of {}); skipping the text–motion metrics", giraf::eval::metrics::R_PRECISION_BATCH);
    }
    let evaluator_dir =
        (wanted && seen_clips >= giraf::eval::metrics::R_PRECISION_BATCH).then_some(&a.evaluator);
    let evaluator_json = match evaluator_dir {
        Some(dir) => {
            let ev = giraf::eval::evaluator::Evaluator::load(dir, &device)?;
            let method_clips: Vec<&[giraf::data::sequence::MotionSequence]> =
                clips.iter().map(|(_, c)| c.as_slice()).collect();
            let (recorded, per_method) = giraf::eval::protocol::text_motion_metrics(
                &ev,
                &body.skeleton,
                &cases,
                &text,
                a.samples,
                &method_clips,
                a.seed,
            )?;
            ground_truth.retrieval = Some(recorded);
            for (summary, r) in summaries.iter_mut().zip(per_method) {
                summary.retrieval = Some(r);
            }
            let report: serde_json::Value = serde_json::from_slice(&giraf::error::read_file(
                dir.join(giraf::eval::evaluator::REPORT_FILE),
            )?)
            .map_err(|e| Error::invalid(format!("{}: {e}", dir.display())))?;
            Some(
                serde_json::json!({ "dir": dir.display().to_string(), "parameters": report["parameters"], "steps": report["steps"], "test": report["test"] }),
            )
        }
        None => None,
    };
    let command = format!(
        "giraf eval --data {} --split {} --methods {} --samples {}{}{}",
        data.display(),
        a.split,
        a.methods.join(","),
        a.samples,
        a.steps.map_or(String::new(), |s| format!(" --steps {s}")),
        a.max_sequences.map_or(String::new(), |n| format!(" --max-sequences {n}"))
    ) + &a.dno_iterations.map_or(String::new(), |n| format!(" --dno-iterations {n}"))
        + &a.dno_config
            .as_ref()
            .map_or(String::new(), |p| format!(" --dno-config {}", p.display()))
        + &a.reference.as_ref().map_or(String::new(), |r| format!(" --reference {r}"))
        + if a.append { " --append" } else { "" };
    let report = ResultsReport {
        command: command.clone(),
        dataset: serde_json::json!({ "dir": data.display().to_string(), "split": a.split, "sequences_in_split": sequences.len(), "cases_with_object": cases.len(), "corpus_sequences": manifest.sequences.len(), "corpus_seed": manifest.config.seed }),
        protocol: serde_json::to_value(&options).map_err(|e| Error::invalid(e.to_string()))?,
        evaluator: evaluator_json,
        ground_truth,
        methods: summaries,
        samples: all_samples,
    };
    let report = match earlier {
        Some(e) => giraf::eval::results::merge(e, report)?,
        None => report,
    };
    std::fs::create_dir_all(&a.out).map_err(|e| Error::io(a.out.display().to_string(), e))?;
    giraf::error::write_file(
        &json_path,
        serde_json::to_string_pretty(&report)
            .map_err(|e| Error::invalid(e.to_string()))?
            .as_bytes(),
    )?;
    giraf::error::write_file(&a.results_md, markdown(&report, a.reference.as_deref()).as_bytes())?;
    println!("wrote {} and {}", json_path.display(), a.results_md.display());
    for m in &report.methods {
        println!("{}: MPJPE {:.1} cm, hand {:.1} cm, contact F1 {:.3}, contact distance {:.1} cm, penetration {:.2} cm, success {:.0}%", m.method, m.mpjpe_cm, m.hand_error_cm, m.contact_f1, m.contact_distance_cm, m.penetration_cm, m.success_rate * 100.0);
    }
    Ok(())
}
