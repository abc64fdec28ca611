//! Trains the text–motion evaluator (issue #7) on a corpus and prints its report.
//!
//! ```text
//! cargo run --release --example train_evaluator -- [CORPUS] [OUT] [STEPS]
//! ```
//! Defaults: CORPUS = /work/data/corpus2000, OUT = /work/runs/evaluator, STEPS = the config's.
//! MiniLM comes from the wheel scripts/setup.sh downloads (or `$GIRAF_MINILM_WHEEL`); the body
//! from assets/body.glb.
use std::path::PathBuf;

use burn::tensor::Device;
use giraf::eval::evaluator::EvaluatorConfig;
use giraf::eval::evaluator_train::train;
use giraf::text::TextEncoder;

fn main() -> giraf::error::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let corpus = PathBuf::from(args.first().map_or("/work/data/corpus2000", String::as_str));
    let out = PathBuf::from(args.get(1).map_or("/work/runs/evaluator", String::as_str));
    let mut config = EvaluatorConfig::default();
    if let Some(s) = args.get(2) {
        config.steps =
            s.parse().map_err(|e| giraf::error::Error::invalid(format!("STEPS {s:?}: {e}")))?;
        config.warmup_steps = config.warmup_steps.min(config.steps / 10);
        config.val_every = config.val_every.min(config.steps);
    }
    let body_path = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/body.glb");
    let body = giraf::body::Body::from_glb(&giraf::error::read_file(body_path)?, body_path)?;
    let text = TextEncoder::from_default_wheel(&Device::flex())?;
    let report =
        train(&corpus, &out, &config, &body.skeleton, &text, &mut |line| eprintln!("{line}"))?;
    println!(
        "{}",
        serde_json::to_string_pretty(&serde_json::json!({
            "parameters": report.parameters,
            "sequences": report.sequences,
            "distinct_texts": report.distinct_texts,
            "steps": report.steps,
            "best_step": report.best_step,
            "wall_secs": report.wall_secs,
            "secs_per_step": report.secs_per_step,
            "val": report.val,
            "test": report.test,
        }))
        .expect("json")
    );
    Ok(())
}
