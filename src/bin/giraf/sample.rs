//! `giraf sample`: one generation from the command line. The flags build a
//! `request::Request` — the same description the page and a share link give — and the rest is
//! the library's.
use std::path::{Path, PathBuf};

use burn::tensor::Device;
use giraf::generate::StartPose;
use giraf::generator::Generator;
use giraf::model::ModelBundle;
use giraf::request::{PlacementRequest, Request};
use giraf::{Error, Result};

/// What decides the motion, as flags: every command that samples flattens these.
#[derive(clap::Args, Clone, Debug)]
pub struct SamplingArgs {
    #[arg(long, required_unless_present = "request")]
    pub prompt: Option<String>,
    #[arg(long, required_unless_present = "request", help = super::util::object_help())]
    pub object: Option<String>,
    /// Object placement "x,z,yaw_deg" on the floor (metres, degrees about +y).
    #[arg(long, default_value = "0,0,0")]
    pub placement: String,
    /// Uniform object scale.
    #[arg(long, default_value_t = 1.0)]
    pub scale: f32,
    /// Initial joint value of the movable part (radians for doors, metres for drawers).
    #[arg(long, default_value_t = 0.0)]
    pub state: f32,
    /// Start pose JSON ({"root_translation": [3], "rotations_6d": [312]}); default: the
    /// shipped standing pose, placed --distance metres in front of the object, facing it.
    #[arg(long)]
    pub start_pose: Option<PathBuf>,
    #[arg(long, default_value_t = 2.0)]
    pub distance: f32,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Chained windows (each adds window − overlap frames).
    #[arg(long, default_value_t = 2)]
    pub windows: usize,
    /// DDIM steps (default: the model's, 100; with DNO: the final regeneration's).
    #[arg(long)]
    pub steps: Option<usize>,
    /// Classifier-free guidance scale (default: the model's).
    #[arg(long)]
    pub guidance: Option<f32>,
    /// A request JSON (`request::Request`, e.g. a page's motion JSON `request`) instead of
    /// the flags above; what it leaves out takes the request's defaults.
    #[arg(long, conflicts_with_all = ["prompt", "object", "placement", "scale", "state", "start_pose", "distance", "seed", "windows", "steps", "guidance"])]
    pub request: Option<PathBuf>,
}

/// DNO refinement flags.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct DnoArgs {
    /// Refine with diffusion noise optimisation (contact, then collision + smoothness).
    #[arg(long)]
    pub dno: bool,
    /// DNO settings (JSON, see docs/dno.md); default: the built-in ones.
    #[arg(long)]
    pub dno_config: Option<PathBuf>,
    /// Iterations of every DNO stage (overrides the config's).
    #[arg(long)]
    pub dno_iterations: Option<usize>,
}

impl SamplingArgs {
    /// The request these flags describe (validated).
    pub fn request(&self, dno: &DnoArgs) -> Result<Request> {
        if let Some(path) = &self.request {
            if dno.dno || dno.dno_config.is_some() || dno.dno_iterations.is_some() {
                return Err(Error::invalid(format!("{}: a request carries its own DNO settings (its \"dno\" field); drop the --dno flags", path.display())));
            }
            return Request::parse(&giraf::error::read_file(path)?, &path.display().to_string());
        }
        let (prompt, object) =
            (self.prompt.clone().unwrap_or_default(), self.object.clone().unwrap_or_default());
        if prompt.trim().is_empty() {
            return Err(Error::invalid("--prompt is empty"));
        }
        let [x, z, yaw_deg] = parse_placement(&self.placement)?;
        let start_pose = match &self.start_pose {
            Some(p) => Some(
                serde_json::from_slice::<StartPose>(&giraf::error::read_file(p)?)
                    .map_err(|e| Error::invalid(format!("start pose {}: {e}", p.display())))?,
            ),
            None => None,
        };
        let dno = if dno.dno || dno.dno_config.is_some() || dno.dno_iterations.is_some() {
            Some(dno_config(dno.dno_config.as_deref(), dno.dno_iterations, self.steps)?)
        } else {
            None
        };
        let r = Request {
            prompt,
            object,
            placement: PlacementRequest { x, z, yaw_deg },
            scale: self.scale,
            state: self.state,
            distance: self.distance,
            start_pose,
            seed: self.seed,
            steps: self.steps,
            windows: self.windows,
            guidance: self.guidance,
            dno,
        };
        r.validate()?;
        Ok(r)
    }
}

/// The DNO config of a `giraf sample` run: the file's (or the defaults), with the stage
/// iterations and the final DDIM steps overridden from the command line.
pub fn dno_config(
    path: Option<&Path>,
    iterations: Option<usize>,
    steps: Option<usize>,
) -> Result<giraf::dno::DnoConfig> {
    let mut c = match path {
        Some(p) => {
            giraf::dno::DnoConfig::parse(&giraf::error::read_file(p)?, &p.display().to_string())?
        }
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

fn parse_placement(s: &str) -> Result<[f32; 3]> {
    let v: Vec<f32> = s
        .split(',')
        .map(|x| x.trim().parse::<f32>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|_| {
            Error::invalid(format!("--placement {s:?}: expected three numbers x,z,yaw_deg"))
        })?;
    match v[..] {
        [x, z, yaw] if v.iter().all(|c| c.is_finite()) => Ok([x, z, yaw]),
        [_, _, _] => Err(Error::invalid(format!("--placement {s:?}: x,z,yaw_deg must be finite"))),
        _ => Err(Error::invalid(format!(
            "--placement {s:?}: expected three numbers x,z,yaw_deg, got {}",
            v.len()
        ))),
    }
}

/// Samples `request` with the bundle in `model`; writes the .glb, the motion JSON beside it
/// (with the request) and, with `rows_out`, the normalised rows as a browser-test reference.
pub fn run(
    request: &Request,
    model: &Path,
    body: &Path,
    out: &Path,
    rows_out: Option<&Path>,
) -> Result<()> {
    let device = Device::flex();
    let bundle = ModelBundle::load_dir(model, &device)?;
    let body =
        giraf::body::Body::from_glb(&giraf::error::read_file(body)?, &body.display().to_string())?;
    let standing = giraf::generate::read_start_pose_of(model)?;
    let generator = Generator::new(&bundle, &body, &device);
    let t0 = std::time::Instant::now();
    let encoder = giraf::text::TextEncoder::from_default_wheel(&device)?;
    let text = encoder.embed_to_vec(&[request.prompt()])?.remove(0);
    let t_text = t0.elapsed().as_secs_f64();
    // How the network reads the prompt (models with an intent head): printed, and kept in the
    // motion JSON, so a surprising clip can be traced to a misread prompt.
    let reading = match bundle.denoiser.intent_probabilities(burn::tensor::Tensor::from_data(
        burn::tensor::TensorData::new(text.clone(), [1, text.len()]),
        &device,
    )) {
        Some(p) => {
            let p = p
                .into_data()
                .try_to_vec::<f32>()
                .map_err(|e| giraf::Error::invalid(format!("intent probabilities: {e:?}")))?;
            let r = giraf::model::intent::IntentReading::from_probabilities(&p);
            println!("the model reads the prompt as: {}", r.summary());
            Some(r)
        }
        None => None,
    };
    let generation = generator.prepare_request(request, request.scene(&standing, &[])?, &text)?;
    let t1 = std::time::Instant::now();
    let total = request.dno.as_ref().map_or(0, |c| c.total_iterations());
    let sampled = generator.sample(&generation, |it| {
        eprintln!("dno {:>3}/{total} {:<10} lr {:.4}  total {:.6}  contact {:.6} m²  collision {:.6} m  smooth {:.5} m", it.iteration + 1, it.stage_name, it.learning_rate, it.total, it.contact, it.collision, it.smooth);
    })?;
    let mut opts = generation.options.clone();
    let mut dno_report = None;
    if let (Some(r), Some(config)) = (&sampled.dno, &request.dno) {
        println!(
            "DNO: {total} iterations, {:.2} s each; contact {:.5} → {:.5} m², collision {:.6} → {:.6} m, smooth {:.5} → {:.5} m (plain sample vs refined, {} DDIM steps)",
            r.seconds_per_iteration, r.before[0], r.after[0], r.before[1], r.after[1], r.before[2], r.after[2], config.final_steps.unwrap_or(config.ddim_steps)
        );
        dno_report = Some(giraf::motion_file::DnoSummary {
            config: config.clone(),
            iterations: r.iterations.clone(),
            before: giraf::motion_file::DnoLosses::from_array(r.before),
            after: giraf::motion_file::DnoLosses::from_array(r.after),
            seconds_per_iteration: r.seconds_per_iteration,
        });
        opts.sample_steps = config.final_steps.unwrap_or(config.ddim_steps);
    }
    let rows = sampled.rows;
    let t_sample = t1.elapsed().as_secs_f64();
    if let Some(path) = rows_out {
        // The request with the model's defaults written out, so the reference does not change
        // meaning when the defaults do.
        let explicit = Request {
            steps: Some(opts.sample_steps),
            guidance: Some(opts.guidance_scale),
            ..request.clone()
        };
        let reference = serde_json::json!({
            "request": explicit,
            "width": bundle.config.denoiser.layout().width(),
            "made_with": format!("giraf sample (native flex CPU), model {}", model.display()),
            "tolerance": 2e-3,
            // 1e-5 is far below the comparison tolerance and halves the file.
            "rows": rows.iter().map(|x| (x * 1e5).round() / 1e5).collect::<Vec<f32>>(),
        });
        giraf::error::write_file(path, reference.to_string().as_bytes())?;
    }
    let generated = generator.finish(&generation, rows)?;
    let object = generation.scene.object.as_ref().map(|(_, o)| o);
    giraf::export::gltf_animation::write_sequence_glb(out, &body, object, &generated.sequence)?;
    let json_path = out.with_extension("json");
    let motion = giraf::motion_file::MotionFile {
        dno: dno_report,
        intent: reading,
        ..generation.motion_file(&generated)
    };
    giraf::error::write_file(&json_path, motion.to_json().as_bytes())?;
    println!(
        "wrote {} and {}: {} frames ({:.1} s at 30 fps), text {:.1} s, sampling {:.1} s ({} windows × {} DDIM steps, guidance {})",
        out.display(),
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
