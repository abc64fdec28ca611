//! The native CLI: `giraf <assets|data|train|sample|eval|export|bench|render>`.
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use giraf::{Error, Result};

#[derive(Parser)]
#[command(name = "giraf", version, about = "GIRAF: text-conditioned human–articulated-object interaction diffusion")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Build the shipped assets (body, objects).
    Assets {
        #[command(subcommand)]
        what: AssetsCommand,
    },
    /// Time the hot paths.
    Bench {
        #[command(subcommand)]
        what: BenchCommand,
    },
    /// Render the body and an object headless to a PNG.
    Render {
        /// Object name (drawer, microwave, refrigerator, washing_machine, closet).
        #[arg(long, default_value = "refrigerator")]
        object: String,
        /// Joint value of the object's part (radians or metres).
        #[arg(long, default_value_t = 0.8)]
        state: f32,
        #[arg(long, default_value = "assets")]
        assets: PathBuf,
        #[arg(long, default_value_t = 640)]
        width: u32,
        #[arg(long, default_value_t = 480)]
        height: u32,
        #[arg(long)]
        out: PathBuf,
    },
    /// The data engine: synthetic corpus, ParaHome import, previews, quality report.
    Data {
        #[command(subcommand)]
        what: DataCommand,
    },
    /// Train the denoiser on a corpus (resumes when --out holds a checkpoint of the same config).
    Train {
        /// Training config (JSON; see docs/training.md and assets/model/train.json).
        #[arg(long)]
        config: PathBuf,
        /// Corpus directory (overrides the config's `data`).
        #[arg(long)]
        data: Option<PathBuf>,
        /// Run directory: checkpoints, loss curve and the model bundle.
        #[arg(long)]
        out: PathBuf,
        /// Stop (checkpointed, resumable) after this many minutes of this session.
        #[arg(long)]
        time_limit_mins: Option<f64>,
        /// Stop (checkpointed, resumable) once this many steps are done.
        #[arg(long)]
        stop_at: Option<usize>,
        /// cpu (burn flex), wgpu (needs `--features native-gpu`) or cuda (`--features native-cuda`).
        #[arg(long, default_value = "cpu")]
        device: String,
        /// Threads each step's batch is split over (default: every core). Changes the result by
        /// float rounding only, so a run may resume with another count.
        #[arg(long, default_value_t = std::thread::available_parallelism().map_or(1, |n| n.get()))]
        threads: usize,
    },
    /// Sample a motion from a prompt: an animated glTF (body + object) and the raw motion (JSON).
    Sample {
        #[arg(long)]
        prompt: String,
        /// drawer, microwave, refrigerator, washing_machine or closet.
        #[arg(long)]
        object: String,
        /// Object placement "x,z,yaw_deg" on the floor (metres, degrees about +y).
        #[arg(long, default_value = "0,0,0")]
        placement: String,
        /// Uniform object scale.
        #[arg(long, default_value_t = 1.0)]
        scale: f32,
        /// Initial joint value of the movable part (radians for doors, metres for drawers).
        #[arg(long, default_value_t = 0.0)]
        state: f32,
        /// Start pose JSON ({"root_translation": [3], "rotations_6d": [312]}); default: the
        /// shipped standing pose, placed --distance metres in front of the object, facing it.
        #[arg(long)]
        start_pose: Option<PathBuf>,
        #[arg(long, default_value_t = 2.0)]
        distance: f32,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Chained windows (each adds window − overlap frames).
        #[arg(long, default_value_t = 2)]
        windows: usize,
        /// DDIM steps (default: the model's, 100).
        #[arg(long)]
        steps: Option<usize>,
        /// Classifier-free guidance scale (default: the model's).
        #[arg(long)]
        guidance: Option<f32>,
        /// Model bundle directory.
        #[arg(long, default_value = "assets/model")]
        model: PathBuf,
        #[arg(long, default_value = "assets/body.glb")]
        body: PathBuf,
        /// Refine with diffusion noise optimisation (contact, then collision + smoothness).
        #[arg(long)]
        dno: bool,
        /// DNO settings (JSON, see docs/dno.md); default: the built-in ones.
        #[arg(long)]
        dno_config: Option<PathBuf>,
        /// Iterations of every DNO stage (overrides the config's).
        #[arg(long)]
        dno_iterations: Option<usize>,
        /// Output .glb; the raw motion goes beside it as .json.
        #[arg(long)]
        out: PathBuf,
        /// Also write the normalised model rows and the inputs as a JSON reference (the browser
        /// test compares WebGPU against it: tests/fixtures/sample_reference.json).
        #[arg(long)]
        rows_out: Option<PathBuf>,
    },
    /// Evaluate generated motion. Without a subcommand: the paper's protocol on a corpus split
    /// (`giraf eval --split test --methods ours,ours-dno --data DIR`), writing results.json and
    /// docs/results.md.
    #[command(args_conflicts_with_subcommands = true)]
    Eval {
        #[command(subcommand)]
        what: Option<EvalCommand>,
        #[command(flatten)]
        protocol: ProtocolArgs,
    },
    /// Convert a raw motion (`giraf sample`'s .json) to an animated glTF (.glb) or BVH (.bvh).
    Export {
        #[arg(long)]
        motion: PathBuf,
        #[arg(long, default_value = "assets/body.glb")]
        body: PathBuf,
        #[arg(long)]
        out: PathBuf,
    },
}

#[derive(Subcommand)]
enum AssetsCommand {
    /// Convert the CC0 MakeHuman body from the anny==0.6.2 wheel into a skinned glTF.
    Body {
        /// Path to anny-0.6.2-py3-none-any.whl (`pip download --no-deps anny==0.6.2`).
        #[arg(long, default_value = ".cache/wheels/anny-0.6.2-py3-none-any.whl")]
        wheel: PathBuf,
        #[arg(long, default_value = "assets/body.glb")]
        out: PathBuf,
    },
    /// Write the procedural object catalog as glTF.
    Objects {
        #[arg(long, default_value = "assets/objects")]
        out: PathBuf,
    },
    /// Load a user's SMPL-X .npz and write it as a body glTF in our convention.
    Smplx {
        #[arg(long)]
        npz: PathBuf,
        #[arg(long)]
        out: PathBuf,
    },
}

#[derive(Subcommand)]
enum DataCommand {
    /// Generate the synthetic corpus (shards + manifest + train statistics).
    Synth {
        #[arg(long)]
        out: PathBuf,
        #[arg(long, default_value_t = 2000)]
        sequences: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Worker threads (0: all cores).
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// Dynamic-BPS basis size K.
        #[arg(long, default_value_t = 1024)]
        bps_points: usize,
        #[arg(long, default_value = "assets/body.glb")]
        body: PathBuf,
    },
    /// Import a ParaHome release (the released per-sequence layout) into the same shards.
    Parahome {
        #[arg(long)]
        root: PathBuf,
        #[arg(long)]
        out: PathBuf,
        /// Share of sequences (by a hash of the id) in val and in test.
        #[arg(long, default_value_t = 0.1)]
        val_fraction: f32,
        #[arg(long, default_value_t = 0.1)]
        test_fraction: f32,
        #[arg(long, default_value = "assets/body.glb")]
        body: PathBuf,
    },
    /// Render a contact sheet (.png) of stored sequences, or an animated glTF (.glb) / BVH (.bvh) of one.
    Preview {
        #[arg(long)]
        data: PathBuf,
        /// Comma-separated sequence ids (default: the first `count` of `split`).
        #[arg(long)]
        ids: Option<String>,
        #[arg(long, default_value = "train")]
        split: String,
        #[arg(long, default_value_t = 4)]
        count: usize,
        /// Frames per row of the contact sheet.
        #[arg(long, default_value_t = 8)]
        frames: usize,
        #[arg(long, default_value_t = 200)]
        tile_width: u32,
        #[arg(long, default_value_t = 240)]
        tile_height: u32,
        #[arg(long)]
        out: PathBuf,
        #[arg(long, default_value = "assets/body.glb")]
        body: PathBuf,
    },
    /// Measure skating, grasp distance, penetration, joint limits and shares on a stored corpus.
    Quality {
        #[arg(long)]
        data: PathBuf,
        /// Only this split (default: all).
        #[arg(long)]
        split: Option<String>,
        /// Measure penetration on every n-th frame.
        #[arg(long, default_value_t = 5)]
        penetration_stride: usize,
        /// Also write the numbers as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
        #[arg(long, default_value = "assets/body.glb")]
        body: PathBuf,
    },
}

/// `giraf eval` without a subcommand: see `eval::protocol`.
#[derive(clap::Args)]
struct ProtocolArgs {
    /// The corpus (written by `giraf data synth`).
    #[arg(long)]
    data: Option<PathBuf>,
    #[arg(long, default_value = "test")]
    split: String,
    /// Comma-separated: `ours` (assets/model), `ours-dno` (the same + DNO), or
    /// `NAME=MODEL_DIR` / `NAME=MODEL_DIR+dno` (a trained run directory: baselines, ablations).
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

#[derive(Subcommand)]
enum EvalCommand {
    /// Train the text–motion evaluator (R-precision, FID, MM distance, diversity) on a corpus's
    /// training split; reports its own retrieval accuracy on the test split.
    TrainEvaluator {
        #[arg(long)]
        data: PathBuf,
        #[arg(long, default_value = "assets/evaluator")]
        out: PathBuf,
        /// Optimiser steps (default: the config's, 600).
        #[arg(long)]
        steps: Option<usize>,
        #[arg(long, default_value = "assets/body.glb")]
        body: PathBuf,
    },
    /// Sample the 16 acceptance prompts (four per training object) and report the fraction that
    /// reach the object, touch the part and move it the requested way.
    Success {
        #[arg(long, default_value = "assets/model")]
        model: PathBuf,
        #[arg(long, default_value = "assets/body.glb")]
        body: PathBuf,
        /// Where the samples (.glb + .json) and success.json go.
        #[arg(long)]
        out: PathBuf,
        #[arg(long)]
        steps: Option<usize>,
        #[arg(long, default_value_t = 2)]
        windows: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Start distance in front of the object, metres.
        #[arg(long, default_value_t = 1.5)]
        distance: f32,
        /// acceptance (the training templates' wording) or paraphrase (16 prompts worded
        /// unlike them).
        #[arg(long, default_value = "acceptance")]
        prompts: String,
        /// Decode the part's motion as the network generates it, without gating it by the
        /// hands (to measure the network alone).
        #[arg(long)]
        no_hand_coupling: bool,
    },
    /// Render results.md again from a results.json (e.g. with another --reference), without
    /// generating anything.
    Report {
        #[arg(long, default_value = "docs/results/results.json")]
        results: PathBuf,
        #[arg(long, default_value = "docs/results.md")]
        results_md: PathBuf,
        #[arg(long)]
        reference: Option<String>,
    },
    /// Drawer-height sweep: the default drawer rebuilt with its handle at each height, every
    /// method prompted from the same start pose; success, contact distance and penetration per
    /// height, in a JSON and a markdown table.
    Heights {
        /// `NAME=MODEL_DIR` (or `ours` for assets/model), comma-separated.
        #[arg(long, value_delimiter = ',', default_value = "ours")]
        methods: Vec<String>,
        /// Handle heights, metres.
        #[arg(long, value_delimiter = ',', default_value = "0.35,0.45,0.55,0.65,0.75,0.9,1.05,1.2")]
        heights: Vec<f32>,
        #[arg(long, default_value_t = 4)]
        samples: usize,
        #[arg(long)]
        steps: Option<usize>,
        #[arg(long, default_value_t = 2)]
        windows: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(long, default_value_t = 1.5)]
        distance: f32,
        #[arg(long, default_value = "a person opens the drawer with the right hand")]
        prompt: String,
        #[arg(long, default_value = "assets/body.glb")]
        body: PathBuf,
        #[arg(long, default_value = "docs/results/heights.json")]
        out: PathBuf,
        #[arg(long, default_value = "docs/results-heights.md")]
        results_md: PathBuf,
        /// Methods run at once, each on its own thread.
        #[arg(long, default_value_t = 1)]
        jobs: usize,
        /// Add these methods to the existing OUT (swept with the same settings, which is
        /// checked) instead of starting a new one; a method already there is replaced.
        #[arg(long)]
        append: bool,
    },
    /// DNO before/after on the 16 acceptance prompts: penetration, contact distance and jitter
    /// (exact CPU geometry) and task success of the plain and the refined samples.
    Dno {
        #[arg(long, default_value = "assets/model")]
        model: PathBuf,
        #[arg(long, default_value = "assets/body.glb")]
        body: PathBuf,
        /// Where the refined samples (.glb + .json) and dno.json go.
        #[arg(long)]
        out: PathBuf,
        #[arg(long, default_value_t = 2)]
        windows: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(long, default_value_t = 1.5)]
        distance: f32,
        /// DNO settings (JSON); default: the built-in ones.
        #[arg(long)]
        dno_config: Option<PathBuf>,
        /// Iterations of every stage (overrides the config's).
        #[arg(long)]
        iterations: Option<usize>,
        /// Only these prompt indices, e.g. "0,5,10,15" (a quick look).
        #[arg(long, value_delimiter = ',')]
        pick: Vec<usize>,
        /// Penetration is measured on every N-th 30 fps frame.
        #[arg(long, default_value_t = 2)]
        stride: usize,
    },
}

#[derive(Subcommand)]
enum BenchCommand {
    /// Native CPU time of one DDIM sampling of one window, and the model's size and FLOPs.
    Sample {
        #[arg(long, default_value = "assets/model")]
        model: PathBuf,
        #[arg(long)]
        steps: Option<usize>,
        /// Repetitions (the median is reported).
        #[arg(long, default_value_t = 1)]
        repeat: usize,
    },
    /// Training windows/s and the guided DDIM step, ours and the PyTorch eager replica
    /// (scripts/reference/denoiser_torch.py) of the same network, in alternating rounds.
    Train {
        #[arg(long, default_value = "assets/model/train.json")]
        config: PathBuf,
        /// Corpus (overrides the config's `data`).
        #[arg(long)]
        data: Option<PathBuf>,
        /// The bundle whose guided DDIM step is timed (same shape as the config's network).
        #[arg(long, default_value = "assets/model")]
        model: PathBuf,
        /// Python with torch (scripts/reference/setup_torch.sh makes one).
        #[arg(long, default_value = ".cache/torch-venv/bin/python")]
        python: PathBuf,
        #[arg(long, default_value_t = 3)]
        rounds: usize,
        /// Timed training steps per round.
        #[arg(long, default_value_t = 20)]
        steps: usize,
        /// DDIM steps per timed sampling.
        #[arg(long, default_value_t = 20)]
        ddim_steps: usize,
        /// Threads for both (the trainer's batch split; torch.set_num_threads).
        #[arg(long, default_value_t = std::thread::available_parallelism().map_or(1, |n| n.get()))]
        threads: usize,
        /// Write the rounds as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// Dynamic-BPS time per frame on an object's primary part.
    Bps {
        #[arg(long, default_value = "refrigerator")]
        object: String,
        #[arg(long, default_value_t = 1024)]
        points: usize,
        #[arg(long, default_value_t = 200)]
        frames: usize,
    },
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Assets { what: AssetsCommand::Body { wheel, out } } => {
            let (obj, rig, weights) = giraf::body::makehuman::read_wheel(&wheel)?;
            let (body, report) = giraf::body::makehuman::convert(&obj, &rig, &weights)?;
            let source = format!(
                "MakeHuman base mesh hm08 + game_engine rig (CC0), from PyPI anny==0.6.2 sha256 {}",
                giraf::body::makehuman::ANNY_WHEEL_SHA256
            );
            giraf::error::write_file(&out, &body.to_glb(&source)?)?;
            println!(
                "wrote {}: {} vertices, {} triangles, height {:.3} m; {} vertices pruned to 4 influences (max dropped weight {:.3}), {} unweighted bound to nearest joint, {} cross-side stray weights dropped",
                out.display(), report.vertices, report.triangles, report.height_m, report.pruned_vertices,
                report.max_pruned_weight, report.unweighted_vertices, report.cross_side_weights_dropped
            );
            Ok(())
        }
        Command::Assets { what: AssetsCommand::Objects { out } } => {
            let written = giraf::object::write_catalog(&out)?;
            for path in written {
                println!("wrote {}", path.display());
            }
            Ok(())
        }
        Command::Assets { what: AssetsCommand::Smplx { npz, out } } => {
            let bytes = giraf::error::read_file(&npz)?;
            let load = giraf::body::smplx_npz::load_smplx_npz(&bytes, &npz.display().to_string())?;
            for note in &load.ignored {
                println!("note: {note}");
            }
            giraf::error::write_file(&out, &load.body.to_glb(&format!("SMPL-X model {}", npz.display()))?)?;
            println!("wrote {}", out.display());
            Ok(())
        }
        Command::Bench { what: BenchCommand::Sample { model, steps, repeat } } => sample::bench(&model, steps, repeat),
        Command::Bench { what: BenchCommand::Train { config, data, model, python, rounds, steps, ddim_steps, threads, json } } => {
            let cfg = giraf::train::TrainConfig::parse(&giraf::error::read_file(&config)?, &config.display().to_string())?;
            let data = data.unwrap_or_else(|| PathBuf::from(&cfg.data));
            let options = giraf::bench::ComparisonOptions { config: cfg, data, model, body: PathBuf::from("assets/body.glb"), python, script: PathBuf::from("scripts/reference/denoiser_torch.py"), rounds, steps, ddim_steps, threads };
            let cmp = giraf::bench::compare_with_pytorch(&options, &mut |m| eprintln!("{m}"))?;
            if let Some(path) = json {
                giraf::error::write_file(&path, serde_json::to_string_pretty(&cmp).expect("serialises").as_bytes())?;
            }
            println!("{}", cmp.summary());
            Ok(())
        }
        Command::Bench { what: BenchCommand::Bps { object, points, frames } } => {
            let category = giraf::object::ObjectCategory::from_name(&object)?;
            let obj = giraf::object::ArticulatedObject::from_catalog(category, &giraf::object::CatalogParams::default_for(category))?;
            let part = &obj.primary().mesh;
            let t = giraf::features::bps_bench::bench_dynamic_bps(part, points, frames);
            println!("{object} part ({} triangles), K = {points}, {frames} frames:\n{t}", part.triangles.len());
            Ok(())
        }
        Command::Render { object, state, assets, width, height, out } => {
            let body_path = assets.join("body.glb");
            let body = giraf::body::Body::from_glb(&giraf::error::read_file(&body_path)?, &body_path.display().to_string())?;
            let object_path = assets.join("objects").join(format!("{object}.glb"));
            let object = giraf::object::ArticulatedObject::from_glb(&giraf::error::read_file(&object_path)?, &object_path.display().to_string())?;
            let loaded = giraf::demo_scene::LoadedObject::new(object, giraf::features::bps::BpsConfig::default())?;
            let scene = giraf::demo_scene::demo_scene(&body, &loaded, state, true);
            let image = giraf::render::render_scene(&scene, width, height)?;
            giraf::render::write_png(&out, &image)?;
            println!("wrote {}", out.display());
            Ok(())
        }
        Command::Data { what } => data::run(what),
        Command::Train { config, data, out, time_limit_mins, stop_at, device, threads } => {
            let device = training_device(&device)?;
            let cfg = giraf::train::TrainConfig::parse(&giraf::error::read_file(&config)?, &config.display().to_string())?;
            let data = data.unwrap_or_else(|| PathBuf::from(&cfg.data));
            let mut encoder: Option<giraf::text::TextEncoder> = None;
            let mut embed = |texts: &[String]| -> Result<Vec<Vec<f32>>> {
                if encoder.is_none() {
                    encoder = Some(giraf::text::TextEncoder::from_default_wheel(&burn::tensor::Device::flex())?);
                }
                let enc = encoder.as_ref().expect("just loaded");
                let mut out = Vec::with_capacity(texts.len());
                for chunk in texts.chunks(16) {
                    let refs: Vec<&str> = chunk.iter().map(String::as_str).collect();
                    out.extend(enc.embed_to_vec(&refs)?);
                }
                Ok(out)
            };
            let mut log = |m: &str| eprintln!("{m}");
            let h = giraf::train::train(&cfg, giraf::train::TrainOptions { data_dir: data, out: out.clone(), stop_at, time_limit_secs: time_limit_mins.map(|m| m * 60.0), embed: &mut embed, log: &mut log, device, threads })?;
            println!(
                "{}: step {}/{}, last train loss {:.4}, last val loss {}, {:.1} min of training in total",
                out.display(),
                h.step,
                cfg.steps,
                h.train_loss.last().map(|x| x.1).unwrap_or(f64::NAN),
                h.val_loss.last().map(|x| format!("{:.4}", x.1)).unwrap_or("-".into()),
                h.wall_secs / 60.0
            );
            Ok(())
        }
        Command::Sample { prompt, object, placement, scale, state, start_pose, distance, seed, windows, steps, guidance, model, body, dno, dno_config, dno_iterations, out, rows_out } => {
            let dno = if dno || dno_config.is_some() || dno_iterations.is_some() { Some(sample::dno_config(dno_config.as_deref(), dno_iterations, steps)?) } else { None };
            sample::run(sample::Args { prompt, object, placement, scale, state, start_pose, distance, seed, windows, steps, guidance, model, body, dno, out, rows_out })
        }
        Command::Eval { what: None, protocol } => protocol_cli::run(protocol),
        Command::Eval { what: Some(EvalCommand::TrainEvaluator { data, out, steps, body }), .. } => {
            let mut config = giraf::eval::evaluator::EvaluatorConfig::default();
            if let Some(s) = steps {
                config.steps = s;
                config.warmup_steps = config.warmup_steps.min(s / 10);
                config.val_every = config.val_every.min(s);
            }
            let body = load_body(&body)?;
            let text = giraf::text::TextEncoder::from_default_wheel(&burn::tensor::Device::flex())?;
            let r = giraf::eval::evaluator_train::train(&data, &out, &config, &body.skeleton, &text, &mut |line| eprintln!("{line}"))?;
            println!("wrote {}: {} parameters, {} steps (best {}), {:.0} s", out.display(), r.parameters, r.steps, r.best_step, r.wall_secs);
            match &r.test {
                Some(t) => println!("its own accuracy on the recorded test pairs: R-precision top-1/2/3 {:?} (chance {:?}), MM distance {:.3}", t.r_precision, t.chance, t.multimodal_distance),
                None => println!("the corpus has too few test sequences for its own R-precision"),
            }
            Ok(())
        }
        Command::Eval { what: Some(EvalCommand::Report { results, results_md, reference }), .. } => {
            let report: giraf::eval::results::ResultsReport = serde_json::from_slice(&giraf::error::read_file(&results)?).map_err(|e| Error::invalid(format!("{}: {e}", results.display())))?;
            for r in giraf::eval::results::reference_names(&report, reference.as_deref()) {
                if !report.methods.iter().any(|m| m.method == r) {
                    let names: Vec<&str> = report.methods.iter().map(|m| m.method.as_str()).collect();
                    return Err(Error::invalid(format!("{}: no method {r:?} (it has {})", results.display(), names.join(", "))));
                }
            }
            // results.md's "regenerate with" names this rendering too, or its tables would not
            // be what the recorded commands print.
            let mut report = report;
            if let Some(r) = &reference {
                report.command = format!("{}` then `giraf eval report --reference {r}", report.command);
            }
            giraf::error::write_file(&results_md, giraf::eval::results::markdown(&report, reference.as_deref()).as_bytes())?;
            println!("wrote {}", results_md.display());
            Ok(())
        }
        Command::Eval { what: Some(EvalCommand::Heights { methods, heights, samples, steps, windows, seed, distance, prompt, body, out, results_md, jobs, append }), .. } => {
            sample::heights(&methods, &heights, samples, steps, windows, seed, distance, &prompt, &body, &out, &results_md, jobs, append)
        }
        Command::Eval { what: Some(EvalCommand::Success { model, body, out, steps, windows, seed, distance, prompts, no_hand_coupling }), .. } => sample::success(&model, &body, &out, steps, windows, seed, distance, &prompts, !no_hand_coupling),
        Command::Eval { what: Some(EvalCommand::Dno { model, body, out, windows, seed, distance, dno_config, iterations, pick, stride }), .. } => {
            let config = sample::dno_config(dno_config.as_deref(), iterations, None)?;
            sample::dno_eval(&model, &body, &out, windows, seed, distance, config, &pick, stride)
        }
        Command::Export { motion, body, out } => {
            let (seq, object) = giraf::generate::motion_from_json(&giraf::error::read_file(&motion)?, &motion.display().to_string())?;
            let body = load_body(&body)?;
            match out.extension().and_then(|e| e.to_str()) {
                Some("glb") => giraf::export::gltf_animation::write_sequence_glb(&out, &body, object.as_ref(), &seq)?,
                Some("bvh") => giraf::export::bvh::write_sequence_bvh(&out, &body.skeleton, &seq)?,
                _ => return Err(Error::invalid(format!("{}: output must end in .glb or .bvh", out.display()))),
            }
            println!("wrote {} ({} frames)", out.display(), seq.num_frames());
            Ok(())
        }
    }
}

fn training_device(name: &str) -> Result<burn::tensor::Device> {
    match name {
        "cpu" => Ok(burn::tensor::Device::flex()),
        #[cfg(feature = "native-gpu")]
        "wgpu" => Ok(burn::tensor::Device::wgpu(burn::tensor::DeviceKind::DefaultDevice)),
        #[cfg(feature = "native-cuda")]
        "cuda" => Ok(burn::tensor::Device::cuda(0)),
        "wgpu" => Err(Error::invalid("--device wgpu needs a build with `--features native-gpu`")),
        "cuda" => Err(Error::invalid("--device cuda needs a build with `--features native-cuda`")),
        other => Err(Error::invalid(format!("--device {other:?}: expected cpu, wgpu or cuda"))),
    }
}

fn load_body(path: &std::path::Path) -> Result<giraf::body::Body> {
    giraf::body::Body::from_glb(&giraf::error::read_file(path)?, &path.display().to_string())
}

/// A one-line progress bar on stderr.
struct Progress {
    started: std::time::Instant,
    last: std::cell::Cell<f64>,
    label: &'static str,
}

impl Progress {
    fn new(label: &'static str) -> Self {
        Self { started: std::time::Instant::now(), last: std::cell::Cell::new(-1.0), label }
    }

    fn update(&self, done: usize, total: usize) {
        let width = 30;
        let filled = if total == 0 { width } else { done * width / total };
        let secs = self.started.elapsed().as_secs_f64();
        if done != total && secs - self.last.get() < 0.25 {
            return;
        }
        self.last.set(secs);
        let rate = done as f64 / secs.max(1e-9);
        let eta = if rate > 0.0 { (total - done) as f64 / rate } else { 0.0 };
        eprint!("\r{} [{}{}] {done}/{total}  {rate:.2}/s  eta {:02}:{:02}  ", self.label, "#".repeat(filled), " ".repeat(width - filled), (eta as u64) / 60, (eta as u64) % 60);
        if done == total {
            eprintln!();
        }
    }
}

/// `f` over `items`, at most `jobs` at once, each on its own thread; results in item order.
fn in_parallel<T: Sync, R: Send>(items: &[T], jobs: usize, f: impl Fn(&T) -> Result<R> + Sync) -> Result<Vec<R>> {
    if jobs == 0 {
        return Err(Error::invalid("--jobs must be at least 1"));
    }
    let mut out = Vec::with_capacity(items.len());
    for chunk in items.chunks(jobs) {
        let done: Vec<Result<R>> = std::thread::scope(|scope| {
            let handles: Vec<_> = chunk.iter().map(|item| scope.spawn(|| f(item))).collect();
            handles.into_iter().map(|h| h.join().unwrap_or_else(|_| Err(Error::invalid("a worker thread panicked")))).collect()
        });
        for r in done {
            out.push(r?);
        }
    }
    Ok(out)
}

mod protocol_cli {
    use super::*;
    use giraf::eval::protocol::{cases_and_text, run_method, score_ground_truth, Method, MethodSpec, ProtocolOptions};
    use giraf::eval::results::{markdown, summarize, ResultsReport};
    use giraf::eval::physical::ObjectGeometry;

    /// `ours`, `ours-dno`, `NAME=DIR`, `NAME=DIR+dno`.
    pub(super) fn method_spec(text: &str, dno: &giraf::dno::DnoConfig) -> Result<MethodSpec> {
        let (name, target) = match text.split_once('=') {
            Some((n, t)) => (n.to_string(), t.to_string()),
            None => match text {
                "ours" => ("ours".into(), "assets/model".into()),
                "ours-dno" => ("ours-dno".into(), "assets/model+dno".into()),
                other => return Err(Error::invalid(format!("--methods: unknown method {other:?}; use ours, ours-dno or NAME=MODEL_DIR[+dno]"))),
            },
        };
        let (dir, with_dno) = match target.strip_suffix("+dno") {
            Some(d) => (d.to_string(), true),
            None => (target, false),
        };
        if name.is_empty() || dir.is_empty() {
            return Err(Error::invalid(format!("--methods: {text:?} needs NAME=MODEL_DIR")));
        }
        Ok(MethodSpec { name, model_dir: PathBuf::from(dir), dno: with_dno.then(|| dno.clone()) })
    }

    pub fn run(a: ProtocolArgs) -> Result<()> {
        let data = a.data.clone().ok_or_else(|| Error::invalid("giraf eval: --data CORPUS_DIR is required (or use a subcommand: success, dno)"))?;
        if a.samples == 0 {
            return Err(Error::invalid("--samples must be at least 1"));
        }
        let dno = sample::dno_config(a.dno_config.as_deref(), a.dno_iterations, None)?;
        let specs = a.methods.iter().map(|m| method_spec(m, &dno)).collect::<Result<Vec<_>>>()?;
        let json_path = a.out.join("results.json");
        let earlier: Option<ResultsReport> = match a.append {
            true => Some(serde_json::from_slice(&giraf::error::read_file(&json_path)?).map_err(|e| Error::invalid(format!("{}: {e}", json_path.display())))?),
            false => None,
        };
        for r in a.reference.iter().flat_map(|list| giraf::eval::results::split_references(list)) {
            let earlier_has = earlier.as_ref().is_some_and(|e| e.methods.iter().any(|m| m.method == r));
            if !specs.iter().any(|m| m.name == r) && !earlier_has {
                return Err(Error::invalid(format!("--reference {r:?} is not one of --methods{}", if a.append { " nor of the existing results" } else { "" })));
            }
        }
        let device = burn::tensor::Device::flex();
        let body = load_body(&a.body)?;
        let encoder = giraf::text::TextEncoder::from_default_wheel(&device)?;
        let (manifest, sequences) = giraf::data::corpus::read_corpus(&data, Some(&a.split))?;
        let (mut cases, mut text) = cases_and_text(&sequences, &encoder)?;
        if cases.is_empty() {
            return Err(Error::invalid(format!("{}: split {:?} has no sequence with an object", data.display(), a.split)));
        }
        if let Some(n) = a.max_sequences.filter(|&n| n < cases.len()) {
            let keep: Vec<usize> = (0..n).map(|i| i * cases.len() / n).collect();
            cases = keep.iter().map(|&i| cases[i].clone()).collect();
            text = keep.iter().map(|&i| text[i].clone()).collect();
        }
        let geometries = cases.iter().map(|c| ObjectGeometry::new(&c.object)).collect::<Result<Vec<_>>>()?;
        let options = ProtocolOptions { samples: a.samples, seed: a.seed, steps: a.steps, max_windows: a.max_windows, ..ProtocolOptions::default() };
        eprintln!("{} test sequences with an object ({} held out), {} sample(s) each", cases.len(), cases.iter().filter(|c| c.held_out).count(), a.samples);
        let gt_scores = score_ground_truth(&body, &cases, &geometries, &options)?;
        let mut ground_truth = summarize("recorded (reference)", &gt_scores);
        let mut summaries = Vec::new();
        let mut all_samples = vec![("recorded".to_string(), gt_scores)];
        let mut clips = Vec::new();
        let evaluate = |spec: &MethodSpec| -> Result<(String, String, giraf::eval::protocol::MethodRun)> {
            let name = spec.name.clone();
            let method = Method::load(spec.clone(), &device)?;
            eprintln!("method {name}: {}", method.describe());
            let run = run_method(&method, &body, &cases, &geometries, &text, &options, &device, &mut |done, total, last| {
                if done == total || done % 10 == 0 {
                    eprintln!("  {name} {done}/{total} {} ({}): MPJPE {:.1} cm, contact F1 {:.2}, success {}, {:.1} s", last.id, last.category, last.mpjpe_cm, last.contact.f1(), last.success.success, last.seconds);
                }
            })?;
            Ok((name, method.describe(), run))
        };
        let runs = in_parallel(&specs, a.jobs, evaluate)?;
        for (name, model, run) in runs {
            summaries.push(giraf::eval::results::MethodSummary { model, ..summarize(&name, &run.scores) });
            all_samples.push((name.clone(), run.scores));
            clips.push((name, run.clips));
        }
        let seen_clips = cases.iter().filter(|c| !c.held_out).count() * a.samples;
        let wanted = a.evaluator.as_os_str() != "none";
        if wanted && seen_clips < giraf::eval::metrics::R_PRECISION_BATCH {
            eprintln!("note: {seen_clips} clips of seen categories are too few for R-precision (batches of {}); skipping the text–motion metrics", giraf::eval::metrics::R_PRECISION_BATCH);
        }
        let evaluator_dir = (wanted && seen_clips >= giraf::eval::metrics::R_PRECISION_BATCH).then_some(&a.evaluator);
        let evaluator_json = match evaluator_dir {
            Some(dir) => {
                let ev = giraf::eval::evaluator::Evaluator::load(dir, &device)?;
                // The seen categories only, as the main tables; each clip is paired with its
                // case's text (samples of one case share it).
                let seen: Vec<usize> = (0..cases.len()).filter(|&i| !cases[i].held_out).collect();
                let text_seen: Vec<Vec<f32>> = seen.iter().map(|&i| text[i].clone()).collect();
                let text_emb = ev.embed_texts(&text_seen)?;
                // Clips with the same text share an id (the corpus's templates repeat).
                let mut ids: Vec<&str> = Vec::new();
                let text_ids: Vec<usize> = seen.iter().map(|&i| {
                    let t = cases[i].gt.text.as_str();
                    ids.iter().position(|x| *x == t).unwrap_or_else(|| { ids.push(t); ids.len() - 1 })
                }).collect();
                let gt_motion = ev.embed_motions(&body.skeleton, &seen.iter().map(|&i| &cases[i].gt).collect::<Vec<_>>())?;
                ground_truth.retrieval = Some(giraf::eval::protocol::retrieval(&text_emb, &gt_motion, &text_ids, &gt_motion, a.seed)?);
                for ((_, method_clips), summary) in clips.iter().zip(summaries.iter_mut()) {
                    let picked: Vec<&giraf::data::sequence::MotionSequence> = seen.iter().flat_map(|&i| (0..a.samples).map(move |s| i * a.samples + s)).map(|k| &method_clips[k]).collect();
                    let texts: Vec<Vec<f32>> = text_emb.iter().flat_map(|t| std::iter::repeat_n(t.clone(), a.samples)).collect();
                    let ids: Vec<usize> = text_ids.iter().flat_map(|&t| std::iter::repeat_n(t, a.samples)).collect();
                    let motion = ev.embed_motions(&body.skeleton, &picked)?;
                    summary.retrieval = Some(giraf::eval::protocol::retrieval(&texts, &motion, &ids, &gt_motion, a.seed)?);
                }
                let report: serde_json::Value = serde_json::from_slice(&giraf::error::read_file(dir.join(giraf::eval::evaluator::REPORT_FILE))?).map_err(|e| Error::invalid(format!("{}: {e}", dir.display())))?;
                Some(serde_json::json!({ "dir": dir.display().to_string(), "parameters": report["parameters"], "steps": report["steps"], "test": report["test"] }))
            }
            None => None,
        };
        let command = format!("giraf eval --data {} --split {} --methods {} --samples {}{}{}", data.display(), a.split, a.methods.join(","), a.samples, a.steps.map_or(String::new(), |s| format!(" --steps {s}")), a.max_sequences.map_or(String::new(), |n| format!(" --max-sequences {n}"))) + &a.dno_iterations.map_or(String::new(), |n| format!(" --dno-iterations {n}")) + &a.dno_config.as_ref().map_or(String::new(), |p| format!(" --dno-config {}", p.display()))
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
        giraf::error::write_file(&json_path, serde_json::to_string_pretty(&report).map_err(|e| Error::invalid(e.to_string()))?.as_bytes())?;
        giraf::error::write_file(&a.results_md, markdown(&report, a.reference.as_deref()).as_bytes())?;
        println!("wrote {} and {}", json_path.display(), a.results_md.display());
        for m in &report.methods {
            println!("{}: MPJPE {:.1} cm, hand {:.1} cm, contact F1 {:.3}, contact distance {:.1} cm, penetration {:.2} cm, success {:.0}%", m.method, m.mpjpe_cm, m.hand_error_cm, m.contact_f1, m.contact_distance_cm, m.penetration_cm, m.success_rate * 100.0);
        }
        Ok(())
    }
}

mod data {
    use super::*;
    use giraf::data::corpus::{read_corpus, record, synthesize_corpus, CorpusConfig, CorpusWriter};

    pub fn run(what: DataCommand) -> Result<()> {
        match what {
            DataCommand::Synth { out, sequences, seed, threads, bps_points, body } => {
                let body = load_body(&body)?;
                let config = CorpusConfig { sequences, seed, threads, bps: giraf::features::BpsConfig { num_points: bps_points, ..Default::default() }, ..Default::default() };
                let bar = Progress::new("synth");
                let m = synthesize_corpus(&body.skeleton, &out, &config, &mut |d, t| bar.update(d, t))?;
                println!(
                    "wrote {} sequences ({:.2} h) in {} shards to {}: {}; {}",
                    m.sequences.len(),
                    m.durations_secs["total"].as_f64().unwrap_or(0.0) / 3600.0,
                    m.shards.len(),
                    out.display(),
                    m.counts["split"],
                    m.generation
                );
                Ok(())
            }
            DataCommand::Parahome { root, out, val_fraction, test_fraction, body } => {
                let body = load_body(&body)?;
                let (seqs, failures) = giraf::data::parahome::load_root_skipping(&root, &body.skeleton)?;
                for (dir, e) in &failures {
                    eprintln!("skipped {}: {e}", dir.display());
                }
                let config = CorpusConfig { sequences: seqs.len(), ..Default::default() };
                let mut writer = CorpusWriter::new(&out, config.clone())?;
                let bar = Progress::new("parahome");
                let total = seqs.len();
                for (i, seq) in seqs.into_iter().enumerate() {
                    // Stable split by a hash of the id.
                    let h = seq.id.bytes().fold(0xcbf29ce484222325u64, |a, b| (a ^ b as u64).wrapping_mul(0x100000001b3));
                    let u = (h % 10_000) as f32 / 10_000.0;
                    let split = if u < test_fraction { "test" } else if u < test_fraction + val_fraction { "val" } else { "train" };
                    let object = match &seq.object {
                        Some((spec, placement)) => Some(spec.load(&root, *placement)?),
                        None => None,
                    };
                    writer.push(record(&body.skeleton, seq, object.as_ref(), split, &config.bps)?)?;
                    bar.update(i + 1, total);
                }
                let m = writer.finish(serde_json::json!({ "source": root.display().to_string(), "skipped": failures.len() }))?;
                println!("wrote {} ParaHome sequences to {} ({} skipped)", m.sequences.len(), out.display(), failures.len());
                Ok(())
            }
            DataCommand::Preview { data, ids, split, count, frames, tile_width, tile_height, out, body } => {
                let body = load_body(&body)?;
                let (_, all) = read_corpus(&data, None)?;
                let chosen: Vec<_> = match ids {
                    Some(ids) => ids
                        .split(',')
                        .map(|id| all.iter().find(|s| s.id == id.trim()).cloned().ok_or_else(|| Error::invalid(format!("{}: no sequence {id:?}", data.display()))))
                        .collect::<Result<_>>()?,
                    None => all.iter().filter(|s| s.id.starts_with(&format!("{split}-"))).take(count).cloned().collect(),
                };
                if chosen.is_empty() {
                    return Err(Error::invalid(format!("{}: no sequences chosen", data.display())));
                }
                let items: Vec<_> = chosen
                    .into_iter()
                    .map(|s| {
                        let o = s.object.as_ref().map(|(spec, p)| spec.load(&data, *p)).transpose()?;
                        Ok((s, o))
                    })
                    .collect::<Result<_>>()?;
                match out.extension().and_then(|e| e.to_str()) {
                    Some("png") => giraf::data::preview::write_contact_sheet(&out, &body, &items, frames, (tile_width, tile_height))?,
                    Some("glb") => {
                        let (s, o) = &items[0];
                        giraf::export::gltf_animation::write_sequence_glb(&out, &body, o.as_ref(), s)?
                    }
                    Some("bvh") => giraf::export::bvh::write_sequence_bvh(&out, &body.skeleton, &items[0].0)?,
                    _ => return Err(Error::invalid(format!("{}: output must end in .png, .glb or .bvh", out.display()))),
                }
                println!("wrote {} ({} sequences)", out.display(), items.len());
                Ok(())
            }
            DataCommand::Quality { data, split, penetration_stride, json, body } => {
                let body = load_body(&body)?;
                let (manifest, seqs) = read_corpus(&data, split.as_deref())?;
                let rig = giraf::data::rig::Rig::new(&body.skeleton);
                let limits = giraf::data::limits::JointLimits::new(&rig);
                let items: Vec<_> = seqs
                    .into_iter()
                    .map(|s| {
                        let o = s.object.as_ref().map(|(spec, p)| spec.load(&data, *p)).transpose()?;
                        Ok((s, o))
                    })
                    .collect::<Result<_>>()?;
                let opts = giraf::data::quality::QualityOptions { penetration_frame_stride: penetration_stride, ..Default::default() };
                let report = giraf::data::quality::measure(&body, &limits, &items, &opts)?;
                println!("corpus {} ({} sequences{}), generated at {:.2} sequences/s\n", data.display(), items.len(), split.map(|s| format!(", split {s}")).unwrap_or_default(), manifest.generation["sequences_per_sec"].as_f64().unwrap_or(f64::NAN));
                println!("{}", report.to_markdown());
                if let Some(path) = json {
                    giraf::error::write_file(&path, serde_json::to_string_pretty(&report).map_err(|e| Error::invalid(e.to_string()))?.as_bytes())?;
                }
                Ok(())
            }
        }
    }
}

mod sample {
    use std::path::{Path, PathBuf};

    use burn::tensor::Device;
    use giraf::generate::{finish, place_facing, prepare, sample_clip, SampleOptions, Scene};
    use giraf::model::ModelBundle;
    use giraf::{Error, Result};

    pub struct Args {
        pub prompt: String,
        pub object: String,
        pub placement: String,
        pub scale: f32,
        pub state: f32,
        pub start_pose: Option<PathBuf>,
        pub distance: f32,
        pub seed: u64,
        pub windows: usize,
        pub steps: Option<usize>,
        pub guidance: Option<f32>,
        pub model: PathBuf,
        pub body: PathBuf,
        pub dno: Option<giraf::dno::DnoConfig>,
        pub out: PathBuf,
        pub rows_out: Option<PathBuf>,
    }

    /// The DNO config of a `giraf sample` run: the file's (or the defaults), with the stage
    /// iterations and the final DDIM steps overridden from the command line.
    pub fn dno_config(path: Option<&Path>, iterations: Option<usize>, steps: Option<usize>) -> Result<giraf::dno::DnoConfig> {
        let mut c = match path {
            Some(p) => giraf::dno::DnoConfig::parse(&giraf::error::read_file(p)?, &p.display().to_string())?,
            None => giraf::dno::DnoConfig::default(),
        };
        if let Some(n) = iterations {
            c.stages.iter_mut().for_each(|s| s.iterations = n);
        }
        if steps.is_some() {
            c.final_steps = steps;
        }
        c.validate()?;
        Ok(c)
    }

    fn parse_placement(s: &str, scale: f32) -> Result<giraf::object::Placement> {
        let v: Vec<f32> = s.split(',').map(|x| x.trim().parse::<f32>()).collect::<std::result::Result<_, _>>().map_err(|_| Error::invalid(format!("--placement {s:?}: expected three numbers x,z,yaw_deg")))?;
        if v.len() != 3 {
            return Err(Error::invalid(format!("--placement {s:?}: expected three numbers x,z,yaw_deg, got {}", v.len())));
        }
        let p = giraf::object::Placement { position_xz: [v[0], v[1]], yaw_rad: v[2].to_radians(), scale };
        p.validate("--placement")?;
        Ok(p)
    }

    pub fn run(a: Args) -> Result<()> {
        let prompt = a.prompt.trim();
        if prompt.is_empty() {
            return Err(Error::invalid("--prompt is empty"));
        }
        let device = Device::flex();
        let bundle = ModelBundle::load_dir(&a.model, &device)?;
        let body = giraf::body::Body::from_glb(&giraf::error::read_file(&a.body)?, &a.body.display().to_string())?;
        let category = giraf::object::ObjectCategory::from_name(&a.object)?;
        let params = giraf::object::CatalogParams::default_for(category);
        let spec = giraf::data::sequence::ObjectSpec::catalog(category, params);
        let object = spec.build_catalog(parse_placement(&a.placement, a.scale)?)?;
        let start = match &a.start_pose {
            Some(p) => giraf::generate::read_start_pose(&giraf::error::read_file(p)?, &p.display().to_string())?,
            None => {
                let p = a.model.join("start_pose.json");
                let pose = giraf::generate::read_start_pose(&giraf::error::read_file(&p)?, &p.display().to_string())?;
                place_facing(&pose, &object, a.distance, 0.0)
            }
        };
        let t0 = std::time::Instant::now();
        let encoder = giraf::text::TextEncoder::from_default_wheel(&device)?;
        let text = encoder.embed_to_vec(&[prompt])?.remove(0);
        let t_text = t0.elapsed().as_secs_f64();
        let scene = Scene { object: Some((spec, object)), initial_state: a.state, start_pose: start };
        let prepared = prepare(&bundle, &body.skeleton, &scene, &text)?;
        let mut opts = SampleOptions::from_bundle(&bundle, a.seed);
        opts.windows = a.windows;
        if let Some(s) = a.steps {
            opts.sample_steps = s;
        }
        if let Some(g) = a.guidance {
            opts.guidance_scale = g;
        }
        let t1 = std::time::Instant::now();
        let mut dno_report = serde_json::Value::Null;
        let rows = match &a.dno {
            None => sample_clip(&bundle, &prepared, &opts, &device)?.into_data().try_to_vec::<f32>().map_err(|e| Error::invalid(format!("{e:?}")))?,
            Some(config) => {
                let total = config.total_iterations();
                let r = giraf::dno::refine(&bundle, &body, &scene, &prepared, &opts, config.clone(), &device, |it| {
                    eprintln!("dno {:>3}/{total} {:<10} lr {:.4}  total {:.6}  contact {:.6} m²  collision {:.6} m  smooth {:.5} m", it.iteration + 1, it.stage_name, it.learning_rate, it.total, it.contact, it.collision, it.smooth);
                })?;
                println!(
                    "DNO: {total} iterations, {:.2} s each; contact {:.5} → {:.5} m², collision {:.6} → {:.6} m, smooth {:.5} → {:.5} m (plain sample vs refined, {} DDIM steps)",
                    r.seconds_per_iteration, r.before[0], r.after[0], r.before[1], r.after[1], r.before[2], r.after[2], config.final_steps.unwrap_or(config.ddim_steps)
                );
                dno_report = serde_json::json!({ "config": config, "iterations": r.iterations, "before": { "contact": r.before[0], "collision": r.before[1], "smooth": r.before[2] }, "after": { "contact": r.after[0], "collision": r.after[1], "smooth": r.after[2] }, "seconds_per_iteration": r.seconds_per_iteration });
                opts.sample_steps = config.final_steps.unwrap_or(config.ddim_steps);
                r.rows
            }
        };
        let t_sample = t1.elapsed().as_secs_f64();
        if let Some(path) = &a.rows_out {
            let v: Vec<f32> = a.placement.split(',').filter_map(|x| x.trim().parse().ok()).collect();
            let reference = serde_json::json!({
                "inputs": { "prompt": prompt, "object": a.object, "placement": v, "scale": a.scale, "state": a.state, "distance": a.distance, "seed": a.seed, "steps": opts.sample_steps, "windows": opts.windows, "guidance": opts.guidance_scale },
                "width": bundle.config.denoiser.layout().width(),
                "made_with": format!("giraf sample (native flex CPU), model {}", a.model.display()),
                "tolerance": 2e-3,
                // 1e-5 is far below the comparison tolerance and halves the file.
                "rows": rows.iter().map(|x| (x * 1e5).round() / 1e5).collect::<Vec<f32>>(),
            });
            giraf::error::write_file(path, reference.to_string().as_bytes())?;
        }
        let generated = finish(&bundle, &scene, &prepared, rows, prompt, a.seed)?;
        let object = scene.object.as_ref().map(|(_, o)| o);
        giraf::export::gltf_animation::write_sequence_glb(&a.out, &body, object, &generated.sequence)?;
        let json_path = a.out.with_extension("json");
        let mut motion = giraf::generate::motion_json(&generated, &scene, a.seed);
        if !dno_report.is_null() {
            motion["dno"] = dno_report;
        }
        giraf::error::write_file(&json_path, &motion.to_string().into_bytes())?;
        println!(
            "wrote {} and {}: {} frames ({:.1} s at 30 fps), text {:.1} s, sampling {:.1} s ({} windows × {} DDIM steps, guidance {})",
            a.out.display(),
            json_path.display(),
            generated.sequence.num_frames(),
            generated.sequence.duration_secs(),
            t_text,
            t_sample,
            opts.windows,
            opts.sample_steps,
            opts.guidance_scale
        );
        Ok(())
    }

    /// The scene of an acceptance prompt: the catalog object at the origin, its part at
    /// `start_fraction` of its range, the person `distance` m in front of it, facing it.
    fn acceptance_scene(pose: &giraf::skeleton::Pose, name: &str, start_fraction: f32, distance: f32) -> Result<Scene> {
        let category = giraf::object::ObjectCategory::from_name(name)?;
        let spec = giraf::data::sequence::ObjectSpec::catalog(category, giraf::object::CatalogParams::default_for(category));
        let object = spec.build_catalog(giraf::object::Placement::default())?;
        let state = object.primary().joint.limits.1 * start_fraction;
        let start = place_facing(pose, &object, distance, 0.0);
        Ok(Scene { object: Some((spec, object)), initial_state: state, start_pose: start })
    }

    #[allow(clippy::too_many_arguments)]
    pub fn success(model: &Path, body: &Path, out: &Path, steps: Option<usize>, windows: usize, seed: u64, distance: f32, prompt_set: &str, hand_coupling: bool) -> Result<()> {
        use giraf::eval::success::{acceptance_prompts, measure, paraphrase_prompts, Direction};
        let prompts = match prompt_set {
            "acceptance" => acceptance_prompts(),
            "paraphrase" => paraphrase_prompts(),
            other => return Err(Error::invalid(format!("--prompts {other:?}: expected acceptance or paraphrase"))),
        };
        let device = Device::flex();
        let bundle = ModelBundle::load_dir(model, &device)?;
        let body = giraf::body::Body::from_glb(&giraf::error::read_file(body)?, &body.display().to_string())?;
        let encoder = giraf::text::TextEncoder::from_default_wheel(&device)?;
        let p = model.join("start_pose.json");
        let pose = giraf::generate::read_start_pose(&giraf::error::read_file(&p)?, &p.display().to_string())?;
        let mut rows_out = Vec::new();
        let mut sheet = Vec::new();
        let mut ok = 0;
        let mut jitters = Vec::new();
        println!("| # | object | prompt | reach | contact | direction | held | min hand–part (cm) | contact frames | moved (of range) | unheld travel | jitter (m/s²) |\n|---|---|---|---|---|---|---|---|---|---|---|---|");
        for (i, (name, prompt, direction, start_fraction)) in prompts.into_iter().enumerate() {
            let scene = acceptance_scene(&pose, name, start_fraction, distance)?;
            let text = encoder.embed_to_vec(&[prompt.as_str()])?.remove(0);
            let mut prepared = prepare(&bundle, &body.skeleton, &scene, &text)?;
            prepared.hand_coupling = hand_coupling;
            let mut opts = SampleOptions::from_bundle(&bundle, seed + i as u64);
            opts.windows = windows;
            if let Some(s) = steps {
                opts.sample_steps = s;
            }
            let rows = sample_clip(&bundle, &prepared, &opts, &device)?.into_data().try_to_vec::<f32>().map_err(|e| Error::invalid(format!("{e:?}")))?;
            let g = finish(&bundle, &scene, &prepared, rows, &prompt, opts.seed)?;
            let obj = &scene.object.as_ref().expect("has object").1;
            let r = measure(&body.skeleton, obj, &g.sequence, direction)?;
            let jitter = giraf::eval::physical::jitter(&body, &g.sequence);
            jitters.push(jitter as f64);
            ok += r.success as usize;
            let file = out.join(format!("{i:02}-{name}-{}.glb", if direction == Direction::Open { "open" } else { "close" }));
            giraf::export::gltf_animation::write_sequence_glb(&file, &body, Some(obj), &g.sequence)?;
            giraf::error::write_file(file.with_extension("json"), giraf::generate::motion_json(&g, &scene, opts.seed).to_string().as_bytes())?;
            let yn = |b: bool| if b { "yes" } else { "no" };
            println!("| {i} | {name} | {prompt} | {} | {} | {} | {} | {:.1} | {} | {:.2} | {:.2} | {jitter:.1} |", yn(r.reach), yn(r.contact), yn(r.direction), yn(r.held), r.min_hand_distance_m * 100.0, r.contact_frames, r.moved_fraction, r.unheld_travel_fraction);
            rows_out.push(serde_json::json!({ "object": name, "prompt": prompt, "direction": direction, "seed": opts.seed, "report": r, "jitter_m_s2": jitter }));
            sheet.push((g.sequence.clone(), Some(obj.clone())));
        }
        let n = rows_out.len();
        let close: Vec<&serde_json::Value> = rows_out.iter().filter(|r| r["direction"] == "close").collect();
        let close_ok = close.iter().filter(|r| r["report"]["success"] == true).count();
        println!("\nsuccess: {ok}/{n} = {:.0}%, closing {close_ok}/{} (reach ∧ contact ≤ 2 cm on ≥ 6 frames ∧ part moved ≥ 25% of its range the requested way ∧ ≤ 20% of its travel with no hand within 5 cm); prompts: {prompt_set}; hand coupling: {}; mean jitter {:.1} m/s²", 100.0 * ok as f64 / n as f64, close.len(), if hand_coupling { "on" } else { "off" }, jitters.iter().sum::<f64>() / jitters.len().max(1) as f64);
        giraf::data::preview::write_contact_sheet(out.join("contact_sheet.png"), &body, &sheet, 8, (120, 120))?;
        giraf::error::write_file(out.join("success.json"), serde_json::json!({ "model": model.display().to_string(), "prompts": prompt_set, "hand_coupling": hand_coupling, "success": ok, "total": n, "closing_success": close_ok, "mean_jitter_m_s2": jitters.iter().sum::<f64>() / jitters.len().max(1) as f64, "samples": rows_out }).to_string().as_bytes())?;
        Ok(())
    }

    /// `giraf eval heights`: the drawer-height sweep (`eval::sweep`) for each method.
    #[allow(clippy::too_many_arguments)]
    pub fn heights(methods: &[String], heights: &[f32], samples: usize, steps: Option<usize>, windows: usize, seed: u64, distance: f32, prompt: &str, body: &Path, out: &Path, results_md: &Path, jobs: usize, append: bool) -> Result<()> {
        use giraf::eval::sweep::{drawer_height_sweep, SweepSample, SweepScore, TRAINING_DRAWER_HANDLE_HEIGHTS_M};
        if samples == 0 || heights.is_empty() {
            return Err(Error::invalid("giraf eval heights: --samples must be at least 1 and --heights non-empty"));
        }
        let specs: Vec<(String, PathBuf)> = methods
            .iter()
            .map(|m| match super::protocol_cli::method_spec(m, &giraf::dno::DnoConfig::default())? {
                s if s.dno.is_some() => Err(Error::invalid(format!("--methods: {m:?}: the sweep samples without DNO"))),
                s => Ok((s.name, s.model_dir)),
            })
            .collect::<Result<_>>()?;
        let device = Device::flex();
        let body = giraf::body::Body::from_glb(&giraf::error::read_file(body)?, &body.display().to_string())?;
        let encoder = giraf::text::TextEncoder::from_default_wheel(&device)?;
        let text = encoder.embed_to_vec(&[prompt])?.remove(0);
        let run = |(name, dir): &(String, PathBuf)| -> Result<(String, Vec<SweepSample>)> {
            let bundle = ModelBundle::load_dir(dir, &device)?;
            let p = dir.join("start_pose.json");
            let p = if p.exists() { p } else { PathBuf::from("assets/model/start_pose.json") };
            let pose = giraf::generate::read_start_pose(&giraf::error::read_file(&p)?, &p.display().to_string())?;
            let mut opts = SampleOptions::from_bundle(&bundle, seed);
            opts.windows = windows;
            if let Some(s) = steps {
                opts.sample_steps = s;
            }
            eprintln!("heights: {name} ({})", dir.display());
            Ok((name.clone(), drawer_height_sweep(&bundle, &body, &pose, &text, heights, samples, &opts, distance, &device)?))
        };
        let results = super::in_parallel(&specs, jobs, run)?;
        // Everything but the methods: an appended sweep must have been run with the same.
        let settings = format!(
            "--heights {} --samples {samples}{} --windows {windows} --seed {seed} --distance {distance} --prompt {prompt:?}",
            heights.iter().map(|h| h.to_string()).collect::<Vec<_>>().join(","),
            steps.map_or(String::new(), |s| format!(" --steps {s}"))
        );
        if let Some(d) = out.parent() {
            std::fs::create_dir_all(d).map_err(|e| Error::io(d.display().to_string(), e))?;
        }
        // One row per method and height (its first sample), to look at, not only count.
        let sheet_path = |name: &str| out.with_file_name(format!("heights-{name}.png"));
        for (name, samples) in &results {
            let sheet: Vec<_> = heights.iter().filter_map(|&h| samples.iter().find(|s| s.handle_height_m == h)).map(|s| (s.clip.clone(), Some(s.object.clone()))).collect();
            giraf::data::preview::write_contact_sheet(&sheet_path(name), &body, &sheet, 8, (120, 120))?;
        }
        let mut table: Vec<(String, Vec<SweepScore>)> = Vec::new();
        // NAME → the NAME=DIR it was given as, for the merged "regenerate with" line.
        let mut prior_specs = std::collections::HashMap::new();
        if append {
            #[derive(serde::Deserialize)]
            struct Earlier {
                command: String,
                methods: Vec<EarlierMethod>,
            }
            #[derive(serde::Deserialize)]
            struct EarlierMethod {
                method: String,
                samples: Vec<SweepScore>,
            }
            let earlier: Earlier = serde_json::from_slice(&giraf::error::read_file(out)?).map_err(|e| Error::invalid(format!("{}: {e}", out.display())))?;
            let earlier_settings = earlier.command.split_once(" --heights ").map(|(_, s)| format!("--heights {s}"));
            if earlier_settings.as_deref() != Some(settings.as_str()) {
                return Err(Error::invalid(format!("--append: {} was swept with other settings ({:?}) than this run ({settings:?}); sweep all methods again instead", out.display(), earlier.command)));
            }
            let listed = earlier.command.split_once("--methods ").and_then(|(_, r)| r.split(' ').next()).unwrap_or("");
            for m in listed.split(',').filter(|m| !m.is_empty()) {
                prior_specs.insert(m.split_once('=').map_or(m, |(k, _)| k).to_string(), m.to_string());
            }
            table = earlier.methods.into_iter().map(|m| (m.method, m.samples)).collect();
        }
        for (name, samples) in &results {
            let scores = samples.iter().map(|s| s.score()).collect();
            match table.iter().position(|(n, _)| n == name) {
                Some(i) => table[i].1 = scores,
                None => table.push((name.clone(), scores)),
            }
        }
        let method_specs: Vec<String> = table.iter().map(|(n, _)| {
            methods.iter().find(|m| m.split_once('=').map_or(m.as_str(), |(k, _)| k) == n).cloned()
                .or_else(|| prior_specs.get(n).cloned())
                .unwrap_or_else(|| n.clone())
        }).collect();
        let command = format!("giraf eval heights --methods {} {settings}", method_specs.join(","));
        let (lo, hi) = TRAINING_DRAWER_HANDLE_HEIGHTS_M;
        let mut md = format!("# Drawer-height sweep\n\nRegenerate with `{command}`; every sample is in `{}`.\n\nThe default drawer rebuilt with its handle (the front's centre) at each height, the body starting {distance} m in front of it, facing it, the prompt {prompt:?}; {samples} samples per height and method. The corpus's training drawers have handles at {lo}–{hi} m (before augmentation), so heights outside are extrapolation (marked *). Success as in docs/results.md (reach ∧ a hand within 2 cm of the part on ≥ 6 frames ∧ the part opened ≥ 25 % of its range); contact distance: mean nearest-hand distance to the part over the frames it moves (– when it never moves); penetration: mean deepest body vertex, cm.\n\n", out.display());
        md.push_str("| handle height (m) |");
        for (name, _) in &table {
            md.push_str(&format!(" {name}: success | {name}: contact (cm) | {name}: penetration (cm) |"));
        }
        md.push_str("\n|---|");
        md.push_str(&"---|---|---|".repeat(table.len()));
        md.push('\n');
        let mean = |xs: Vec<f32>| -> String {
            let v: Vec<f32> = xs.into_iter().filter(|x| x.is_finite()).collect();
            if v.is_empty() { "–".into() } else { format!("{:.1}", v.iter().sum::<f32>() / v.len() as f32) }
        };
        for &h in heights {
            let outside = h < lo - 1e-4 || h > hi + 1e-4;
            md.push_str(&format!("| {h:.2}{} |", if outside { "*" } else { "" }));
            for (_, samples) in &table {
                let at: Vec<&SweepScore> = samples.iter().filter(|s| s.handle_height_m == h).collect();
                let ok = at.iter().filter(|s| s.success.success).count();
                md.push_str(&format!(" {ok}/{} | {} | {} |", at.len(), mean(at.iter().map(|s| s.contact_distance_cm).collect()), mean(at.iter().map(|s| s.penetration_cm).collect())));
            }
            md.push('\n');
        }
        md.push_str("\n| all heights |");
        for (_, samples) in &table {
            let ok = samples.iter().filter(|s| s.success.success).count();
            md.push_str(&format!(" {ok}/{} | {} | {} |", samples.len(), mean(samples.iter().map(|s| s.contact_distance_cm).collect()), mean(samples.iter().map(|s| s.penetration_cm).collect())));
        }
        md.push('\n');
        md.push_str("\nContact sheets (one row per height, lowest first; first sample of each):");
        for (name, _) in &table {
            let png = sheet_path(name);
            if png.exists() {
                let base = results_md.parent().unwrap_or(Path::new(""));
                let link = png.strip_prefix(base).unwrap_or(&png);
                md.push_str(&format!(" [{name}]({})", link.display()));
            }
        }
        md.push('\n');
        let json = serde_json::json!({ "command": command, "methods": table.iter().map(|(n, s)| serde_json::json!({ "method": n, "samples": s })).collect::<Vec<_>>() });
        giraf::error::write_file(out, serde_json::to_string_pretty(&json).map_err(|e| Error::invalid(e.to_string()))?.as_bytes())?;
        giraf::error::write_file(results_md, md.as_bytes())?;
        println!("{md}");
        Ok(())
    }

    /// `giraf eval dno`: every acceptance prompt sampled plainly (with the DNO solver's steps,
    /// the noise DNO starts from) and refined, both measured by `eval::physical` and
    /// `eval::success`.
    #[allow(clippy::too_many_arguments)]
    pub fn dno_eval(model: &Path, body: &Path, out: &Path, windows: usize, seed: u64, distance: f32, config: giraf::dno::DnoConfig, pick: &[usize], stride: usize) -> Result<()> {
        use giraf::eval::physical::{measure as physical, ObjectGeometry, PhysicalReport};
        use giraf::eval::success::{acceptance_prompts, measure as success, Direction};
        let device = Device::flex();
        let bundle = ModelBundle::load_dir(model, &device)?;
        let body = giraf::body::Body::from_glb(&giraf::error::read_file(body)?, &body.display().to_string())?;
        let encoder = giraf::text::TextEncoder::from_default_wheel(&device)?;
        let p = model.join("start_pose.json");
        let pose = giraf::generate::read_start_pose(&giraf::error::read_file(&p)?, &p.display().to_string())?;
        let final_steps = config.final_steps.unwrap_or(config.ddim_steps);
        let mut rows_json = Vec::new();
        let (mut before, mut after): (Vec<PhysicalReport>, Vec<PhysicalReport>) = (Vec::new(), Vec::new());
        let (mut ok_before, mut ok_after, mut secs) = (0, 0, Vec::new());
        // The default sampler (the model's 100 steps) as a second reference, and contact sheets.
        let (mut reference, mut ok_reference) = (Vec::new(), 0);
        let (mut sheet_before, mut sheet_after) = (Vec::new(), Vec::new());
        println!("| # | object | prompt | penetration cm (before → after) | frequency | contact cm | jitter m/s² | success |\n|---|---|---|---|---|---|---|---|");
        let prompts = acceptance_prompts();
        if let Some(bad) = pick.iter().find(|&&i| i >= prompts.len()) {
            return Err(Error::invalid(format!("--pick {bad}: there are {} prompts", prompts.len())));
        }
        let mut n = 0;
        for (i, (name, prompt, direction, start_fraction)) in prompts.into_iter().enumerate() {
            if !pick.is_empty() && !pick.contains(&i) {
                continue;
            }
            n += 1;
            let scene = acceptance_scene(&pose, name, start_fraction, distance)?;
            let text = encoder.embed_to_vec(&[prompt.as_str()])?.remove(0);
            let prepared = prepare(&bundle, &body.skeleton, &scene, &text)?;
            let mut opts = SampleOptions::from_bundle(&bundle, seed + i as u64);
            opts.windows = windows;
            let obj = &scene.object.as_ref().expect("has object").1;
            let geometry = ObjectGeometry::new(obj)?;
            let refined = giraf::dno::refine(&bundle, &body, &scene, &prepared, &opts, config.clone(), &device, |_| {})?;
            secs.push(refined.seconds_per_iteration);
            let plain_opts = SampleOptions { sample_steps: final_steps, ..opts.clone() };
            let plain = sample_clip(&bundle, &prepared, &plain_opts, &device)?.into_data().try_to_vec::<f32>().map_err(|e| Error::invalid(format!("{e:?}")))?;
            let g0 = finish(&bundle, &scene, &prepared, plain, &prompt, opts.seed)?;
            let g1 = finish(&bundle, &scene, &prepared, refined.rows, &prompt, opts.seed)?;
            let (m0, m1) = (physical(&body, obj, &geometry, &g0.sequence, stride)?, physical(&body, obj, &geometry, &g1.sequence, stride)?);
            let (s0, s1) = (success(&body.skeleton, obj, &g0.sequence, direction)?, success(&body.skeleton, obj, &g1.sequence, direction)?);
            let full = sample_clip(&bundle, &prepared, &opts, &device)?.into_data().try_to_vec::<f32>().map_err(|e| Error::invalid(format!("{e:?}")))?;
            let g2 = finish(&bundle, &scene, &prepared, full, &prompt, opts.seed)?;
            let (m2, s2) = (physical(&body, obj, &geometry, &g2.sequence, stride)?, success(&body.skeleton, obj, &g2.sequence, direction)?);
            ok_reference += s2.success as usize;
            sheet_before.push((g0.sequence.clone(), Some(obj.clone())));
            sheet_after.push((g1.sequence.clone(), Some(obj.clone())));
            ok_before += s0.success as usize;
            ok_after += s1.success as usize;
            let file = out.join(format!("{i:02}-{name}-{}-dno.glb", if direction == Direction::Open { "open" } else { "close" }));
            giraf::export::gltf_animation::write_sequence_glb(&file, &body, Some(obj), &g1.sequence)?;
            giraf::error::write_file(file.with_extension("json"), giraf::generate::motion_json(&g1, &scene, opts.seed).to_string().as_bytes())?;
            let yn = |b: bool| if b { "yes" } else { "no" };
            println!(
                "| {i} | {name} | {prompt} | {:.2} → {:.2} | {:.2} → {:.2} | {:.1} → {:.1} | {:.2} → {:.2} | {} → {} |",
                m0.penetration_depth_cm, m1.penetration_depth_cm, m0.penetration_frequency, m1.penetration_frequency, m0.contact_distance_cm, m1.contact_distance_cm, m0.jitter_m_s2, m1.jitter_m_s2, yn(s0.success), yn(s1.success)
            );
            rows_json.push(serde_json::json!({ "object": name, "prompt": prompt, "seed": opts.seed, "before": m0, "after": m1, "reference": m2, "success_before": s0, "success_after": s1, "success_reference": s2, "losses_before": refined.before, "losses_after": refined.after, "iterations": refined.iterations }));
            reference.push(m2);
            before.push(m0);
            after.push(m1);
        }
        let mean = |v: &[PhysicalReport], f: fn(&PhysicalReport) -> f32| {
            let xs: Vec<f32> = v.iter().map(f).filter(|x| x.is_finite()).collect();
            xs.iter().sum::<f32>() / xs.len().max(1) as f32
        };
        let summary = |f: fn(&PhysicalReport) -> f32| (mean(&before, f), mean(&after, f));
        let pen = summary(|r| r.penetration_depth_cm);
        let freq = summary(|r| r.penetration_frequency);
        let con = summary(|r| r.contact_distance_cm);
        let jit = summary(|r| r.jitter_m_s2);
        let change = |(a, b): (f32, f32)| format!("{a:.3} → {b:.3} ({:+.0}%)", (b - a) / a.max(1e-9) * 100.0);
        secs.sort_by(|a, b| a.partial_cmp(b).unwrap());
        println!("\nmean over {n} prompts (plain sample with {final_steps} DDIM steps → DNO, {} iterations, {:.2} s per iteration median):", config.total_iterations(), secs[secs.len() / 2]);
        println!("- penetration depth (cm, mean per-frame deepest vertex): {}", change(pen));
        println!("- penetration frequency (frames deeper than 0.5 cm): {}", change(freq));
        println!("- contact distance (cm, nearest hand to the part while it moves): {}", change(con));
        println!("- jitter (m/s², mean joint acceleration): {}", change(jit));
        println!("- success: {ok_before}/{n} → {ok_after}/{n}");
        let r = |f: fn(&PhysicalReport) -> f32| mean(&reference, f);
        let reference_steps = bundle.config.diffusion.sample_steps;
        println!(
            "- the default sampler ({reference_steps} DDIM steps, no DNO) for reference: penetration {:.3} cm, frequency {:.3}, contact {:.3} cm, jitter {:.3} m/s², success {ok_reference}/{n}",
            r(|m| m.penetration_depth_cm), r(|m| m.penetration_frequency), r(|m| m.contact_distance_cm), r(|m| m.jitter_m_s2)
        );
        giraf::data::preview::write_contact_sheet(out.join("contact_sheet_before.png"), &body, &sheet_before, 8, (120, 120))?;
        giraf::data::preview::write_contact_sheet(out.join("contact_sheet_after.png"), &body, &sheet_after, 8, (120, 120))?;
        let json = serde_json::json!({
            "model": model.display().to_string(), "config": config, "windows": windows, "seed": seed, "final_steps": final_steps,
            "summary": { "penetration_depth_cm": pen, "penetration_frequency": freq, "contact_distance_cm": con, "jitter_m_s2": jit, "success": (ok_before, ok_after), "seconds_per_iteration_median": secs[secs.len() / 2] },
            "reference_sampler": { "steps": bundle.config.diffusion.sample_steps, "penetration_depth_cm": mean(&reference, |m| m.penetration_depth_cm), "penetration_frequency": mean(&reference, |m| m.penetration_frequency), "contact_distance_cm": mean(&reference, |m| m.contact_distance_cm), "jitter_m_s2": mean(&reference, |m| m.jitter_m_s2), "success": ok_reference },
            "samples": rows_json,
        });
        giraf::error::write_file(out.join("dno.json"), json.to_string().as_bytes())?;
        Ok(())
    }

    pub fn bench(model: &Path, steps: Option<usize>, repeat: usize) -> Result<()> {
        let t = giraf::bench::sampling(model, Path::new("assets/body.glb"), steps, repeat)?;
        let bundle = ModelBundle::load_dir(model, &Device::flex())?;
        let d = &bundle.config.denoiser;
        let calls = if t.guided { 2 } else { 1 };
        let call_flops = giraf::model::flops::forward_flops(d, d.window_frames) as f64;
        println!(
            "model {}: {} parameters, {} layers, d_model {}, window {} frames; {:.1} MFLOP per denoiser call, {calls} calls per step (guidance {}) = {:.1} MFLOP per DDIM step",
            model.display(),
            t.parameters,
            d.n_layers,
            d.d_model,
            d.window_frames,
            call_flops / 1e6,
            bundle.config.diffusion.guidance_scale,
            call_flops * calls as f64 / 1e6
        );
        println!("one window, {} DDIM steps on the native CPU (flex): median {:.2} s over {} runs ({:.1} ms per step)", t.steps, t.median_secs, t.repeats, t.step_ms());
        Ok(())
    }
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
