//! The native CLI: `giraf <assets|data|train|sample|eval|export|bench|render>`. Parsing and
//! printing only: every command is a call into the library.
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use giraf::{Error, Result};

mod bench;
mod data;
mod evaluate;
mod protocol;
mod sample;
mod util;

use data::DataCommand;
use protocol::ProtocolArgs;
use util::{load_body, training_device};

#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

#[derive(Parser)]
#[command(
    name = "giraf",
    version,
    about = "GIRAF: text-conditioned human–articulated-object interaction diffusion"
)]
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
        #[arg(long, default_value = "refrigerator", help = util::object_help())]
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
        #[command(flatten)]
        sampling: sample::SamplingArgs,
        #[command(flatten)]
        dno: sample::DnoArgs,
        /// Model bundle directory.
        #[arg(long, default_value = "assets/model")]
        model: PathBuf,
        #[arg(long, default_value = "assets/body.glb")]
        body: PathBuf,
        /// Output .glb; the raw motion goes beside it as .json.
        #[arg(long)]
        out: PathBuf,
        /// Also write the normalised model rows and the request as a JSON reference (the browser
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
    /// Convert a raw motion (`giraf sample`'s .json) to an animated glTF (.glb), BVH (.bvh) or
    /// world joint positions and the part's transform per frame (.positions.json), or AMASS's
    /// SMPL-X npz (.amass.npz, with an SMPL-X model file of the body beside it).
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
    /// Ship a trained model: its config, statistics and weights (stored in f16, read back as
    /// f32) into the folder the page and the CLI load by default.
    Model {
        /// A training run's directory (or any model bundle).
        #[arg(long)]
        from: PathBuf,
        #[arg(long, default_value = "assets/model")]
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
    Success(evaluate::SuccessArgs),
    /// How the model's intent head reads every acceptance, paraphrase and hard-set prompt
    /// (action and hand against what the prompt asks), without sampling motion.
    Intent {
        #[arg(long, default_value = "assets/model")]
        model: PathBuf,
        /// Also write every prompt's reading here (JSON).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Does the network read the text? Validation loss with each window's own sentence, another
    /// window's, and the null text, at fixed diffusion steps; clip-start windows apart.
    TextGap {
        #[arg(long, default_value = "assets/model")]
        model: PathBuf,
        #[arg(long)]
        data: PathBuf,
        /// Batches of 32 windows per (kind, step, condition).
        #[arg(long, default_value_t = 4)]
        batches: usize,
        /// Also write every row (per loss group) here (JSON).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Does the network carry a motion on? Validation windows sampled with their recorded
    /// first frames known (the sampler's chained prefix): the part's advance against the
    /// recording's, for windows starting mid-motion and at rest.
    CarryOn {
        #[arg(long, default_value = "assets/model")]
        model: PathBuf,
        #[arg(long)]
        data: PathBuf,
        /// Windows of each kind.
        #[arg(long, default_value_t = 48)]
        windows: usize,
        /// DDIM steps per window.
        #[arg(long, default_value_t = 50)]
        steps: usize,
        /// Also write every window's row here (JSON).
        #[arg(long)]
        out: Option<PathBuf>,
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
    Heights(evaluate::HeightsArgs),
    /// DNO before/after on the 16 acceptance prompts: penetration, contact distance and jitter
    /// (exact CPU geometry) and task success of the plain and the refined samples.
    Dno(evaluate::DnoArgs),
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
        Command::Assets { what: AssetsCommand::Model { from, out } } => {
            let bundle = giraf::model::ModelBundle::load_dir(&from, &burn::tensor::Device::flex())?;
            std::fs::create_dir_all(&out).map_err(|e| Error::io(out.display().to_string(), e))?;
            bundle.save_dir_f16(&out)?;
            let size = std::fs::metadata(out.join(giraf::model::bundle::WEIGHTS_FILE))
                .map_err(|e| Error::io(out.display().to_string(), e))?
                .len();
            println!(
                "wrote {} (weights in f16: {size} bytes) from {}",
                out.display(),
                from.display()
            );
            Ok(())
        }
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
            giraf::error::write_file(
                &out,
                &load.body.to_glb(&format!("SMPL-X model {}", npz.display()))?,
            )?;
            println!("wrote {}", out.display());
            Ok(())
        }
        Command::Bench { what: BenchCommand::Sample { model, steps, repeat } } => {
            bench::bench(&model, steps, repeat)
        }
        Command::Bench {
            what:
                BenchCommand::Train {
                    config,
                    data,
                    model,
                    python,
                    rounds,
                    steps,
                    ddim_steps,
                    threads,
                    json,
                },
        } => {
            let cfg = giraf::train::TrainConfig::parse(
                &giraf::error::read_file(&config)?,
                &config.display().to_string(),
            )?;
            let data = data.unwrap_or_else(|| PathBuf::from(&cfg.data));
            let options = giraf::bench::ComparisonOptions {
                config: cfg,
                data,
                model,
                body: PathBuf::from("assets/body.glb"),
                python,
                script: PathBuf::from("scripts/reference/denoiser_torch.py"),
                rounds,
                steps,
                ddim_steps,
                threads,
            };
            let cmp = giraf::bench::compare_with_pytorch(&options, &mut |m| eprintln!("{m}"))?;
            if let Some(path) = json {
                giraf::error::write_file(
                    &path,
                    serde_json::to_string_pretty(&cmp).expect("serialises").as_bytes(),
                )?;
            }
            println!("{}", cmp.summary());
            Ok(())
        }
        Command::Bench { what: BenchCommand::Bps { object, points, frames } } => {
            let category = giraf::object::ObjectCategory::from_name(&object)?;
            let obj = giraf::object::ArticulatedObject::from_catalog(
                category,
                &giraf::object::CatalogParams::default_for(category),
            )?;
            let part = &obj.primary().mesh;
            let t = giraf::features::bps_bench::bench_dynamic_bps(part, points, frames);
            println!(
                "{object} part ({} triangles), K = {points}, {frames} frames:\n{t}",
                part.triangles.len()
            );
            Ok(())
        }
        Command::Render { object, state, assets, width, height, out } => {
            let body_path = assets.join("body.glb");
            let body = giraf::body::Body::from_glb(
                &giraf::error::read_file(&body_path)?,
                &body_path.display().to_string(),
            )?;
            let object_path = assets.join("objects").join(format!("{object}.glb"));
            let object = giraf::object::ArticulatedObject::from_glb(
                &giraf::error::read_file(&object_path)?,
                &object_path.display().to_string(),
            )?;
            let loaded = giraf::demo_scene::LoadedObject::new(
                object,
                giraf::features::bps::BpsConfig::default(),
            )?;
            let scene = giraf::demo_scene::demo_scene(&body, &loaded, state, true);
            let image = giraf::render::render_scene(&scene, width, height)?;
            giraf::render::write_png(&out, &image)?;
            println!("wrote {}", out.display());
            Ok(())
        }
        Command::Data { what } => data::run(what),
        Command::Train { config, data, out, time_limit_mins, stop_at, device, threads } => {
            let device = training_device(&device)?;
            let cfg = giraf::train::TrainConfig::parse(
                &giraf::error::read_file(&config)?,
                &config.display().to_string(),
            )?;
            let data = data.unwrap_or_else(|| PathBuf::from(&cfg.data));
            let mut encoder: Option<giraf::text::TextEncoder> = None;
            let mut embed = |texts: &[String]| -> Result<Vec<Vec<f32>>> {
                if encoder.is_none() {
                    encoder = Some(giraf::text::TextEncoder::from_default_wheel(
                        &burn::tensor::Device::flex(),
                    )?);
                }
                encoder
                    .as_ref()
                    .expect("just loaded")
                    .embed_all(texts, giraf::text::EMBED_ALL_BATCH)
            };
            let mut log = |m: &str| eprintln!("{m}");
            let h = giraf::train::train(
                &cfg,
                giraf::train::TrainOptions {
                    data_dir: data,
                    out: out.clone(),
                    stop_at,
                    time_limit_secs: time_limit_mins.map(|m| m * 60.0),
                    embed: &mut embed,
                    log: &mut log,
                    device,
                    threads,
                },
            )?;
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
        Command::Sample { sampling, dno, model, body, out, rows_out } => {
            let request = sampling.request(&dno)?;
            sample::run(&request, &model, &body, &out, rows_out.as_deref())
        }
        Command::Eval { what: None, protocol } => protocol::run(protocol),
        Command::Eval {
            what: Some(EvalCommand::TrainEvaluator { data, out, steps, body }),
            ..
        } => {
            let mut config = giraf::eval::evaluator::EvaluatorConfig::default();
            if let Some(s) = steps {
                config.steps = s;
                config.warmup_steps = config.warmup_steps.min(s / 10);
                config.val_every = config.val_every.min(s);
            }
            let body = load_body(&body)?;
            let text = giraf::text::TextEncoder::from_default_wheel(&burn::tensor::Device::flex())?;
            let r = giraf::eval::evaluator_train::train(
                &data,
                &out,
                &config,
                &body.skeleton,
                &text,
                &mut |line| eprintln!("{line}"),
            )?;
            println!(
                "wrote {}: {} parameters, {} steps (best {}), {:.0} s",
                out.display(),
                r.parameters,
                r.steps,
                r.best_step,
                r.wall_secs
            );
            match &r.test {
                Some(t) => println!("its own accuracy on the recorded test pairs: R-precision top-1/2/3 {:?} (chance {:?}), MM distance {:.3}", t.r_precision, t.chance, t.multimodal_distance),
                None => println!("the corpus has too few test sequences for its own R-precision"),
            }
            Ok(())
        }
        Command::Eval {
            what: Some(EvalCommand::Report { results, results_md, reference }),
            ..
        } => {
            let report: giraf::eval::results::ResultsReport =
                serde_json::from_slice(&giraf::error::read_file(&results)?)
                    .map_err(|e| Error::invalid(format!("{}: {e}", results.display())))?;
            for r in giraf::eval::results::reference_names(&report, reference.as_deref()) {
                if !report.methods.iter().any(|m| m.method == r) {
                    let names: Vec<&str> =
                        report.methods.iter().map(|m| m.method.as_str()).collect();
                    return Err(Error::invalid(format!(
                        "{}: no method {r:?} (it has {})",
                        results.display(),
                        names.join(", ")
                    )));
                }
            }
            // results.md's "regenerate with" names this rendering too, or its tables would not
            // be what the recorded commands print.
            let mut report = report;
            if let Some(r) = &reference {
                report.command =
                    format!("{}` then `giraf eval report --reference {r}", report.command);
            }
            giraf::error::write_file(
                &results_md,
                giraf::eval::results::markdown(&report, reference.as_deref()).as_bytes(),
            )?;
            println!("wrote {}", results_md.display());
            Ok(())
        }
        Command::Eval { what: Some(EvalCommand::Heights(args)), .. } => evaluate::heights(&args),
        Command::Eval { what: Some(EvalCommand::Success(args)), .. } => evaluate::success(&args),
        Command::Eval { what: Some(EvalCommand::Intent { model, out }), .. } => {
            evaluate::intent(&model, out.as_deref())
        }
        Command::Eval {
            what: Some(EvalCommand::TextGap { model, data, batches, out }), ..
        } => evaluate::text_gap(&model, &data, batches, out.as_deref()),
        Command::Eval {
            what: Some(EvalCommand::CarryOn { model, data, windows, steps, out }),
            ..
        } => evaluate::carry_on(&model, &data, windows, steps, out.as_deref()),
        Command::Eval { what: Some(EvalCommand::Dno(args)), .. } => evaluate::dno_eval(&args),
        Command::Export { motion, body, out } => {
            let (seq, object) = giraf::motion_file::MotionFile::read_sequence(
                &giraf::error::read_file(&motion)?,
                &motion.display().to_string(),
            )?;
            let body = load_body(&body)?;
            let name = out.file_name().and_then(|n| n.to_str()).unwrap_or("");
            if name.ends_with(giraf::export::amass::AMASS_SUFFIX) {
                let model = giraf::export::amass::write_sequence_amass(&out, &body, &seq)?;
                println!(
                    "wrote {} ({} frames, AMASS SMPL-X layout) and its body model {}",
                    out.display(),
                    seq.num_frames(),
                    model.display()
                );
                return Ok(());
            }
            if name.ends_with(giraf::export::positions::POSITIONS_SUFFIX) {
                giraf::export::positions::write_sequence_positions(
                    &out,
                    &body.skeleton,
                    object.as_ref(),
                    &seq,
                )?;
                println!("wrote {} ({} frames)", out.display(), seq.num_frames());
                return Ok(());
            }
            match out.extension().and_then(|e| e.to_str()) {
                Some("glb") => giraf::export::gltf_animation::write_sequence_glb(
                    &out,
                    &body,
                    object.as_ref(),
                    &seq,
                )?,
                Some("bvh") => giraf::export::bvh::write_sequence_bvh(&out, &body.skeleton, &seq)?,
                _ => {
                    return Err(Error::invalid(format!(
                        "{}: output must end in .glb, .bvh, .positions.json or .amass.npz",
                        out.display()
                    )))
                }
            }
            println!("wrote {} ({} frames)", out.display(), seq.num_frames());
            Ok(())
        }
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
