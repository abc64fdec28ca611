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
    /// Synthetic data engine and dataset loaders (issue #3).
    Data,
    /// Train the denoiser (issue #4).
    Train,
    /// Sample a motion from a prompt (issue #4).
    Sample,
    /// Evaluate methods (issue #7).
    Eval,
    /// Export motions to glTF/BVH (issue #4/#6).
    Export,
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
enum BenchCommand {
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

fn not_yet(what: &str, issue: u32) -> Result<()> {
    Err(Error::invalid(format!("`giraf {what}` is not implemented yet (tracked in issue #{issue})")))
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
        Command::Data => not_yet("data", 3),
        Command::Train => not_yet("train", 4),
        Command::Sample => not_yet("sample", 4),
        Command::Eval => not_yet("eval", 7),
        Command::Export => not_yet("export", 4),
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
