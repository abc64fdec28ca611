//! Benchmarks the CLI prints (`giraf bench sample|train`): the guided DDIM step and the training
//! step, ours and a PyTorch eager replica of the same network (scripts/reference/
//! denoiser_torch.py) timed in one run, alternating rounds so that load on a shared machine hits
//! both alike.
use std::path::{Path, PathBuf};
use std::time::Instant;

use burn::module::Module;
use burn::optim::AdamConfig;
use burn::tensor::Device;
use serde::{Deserialize, Serialize};

use crate::diffusion::NoiseSchedule;
use crate::error::{read_file, Error, Result};
use crate::generate::{place_facing, read_start_pose_of, SampleOptions, Scene};
use crate::model::config::{DenoiserConfig, OBJECT_GEOMETRY_DIM};
use crate::model::layout::Group;
use crate::model::motion_features::MotionStats;
use crate::model::ModelBundle;
use crate::rng::SplitMix64;
use crate::train::dataset::{draw_windows, load_split, BatchOptions, WindowDataset};
use crate::train::parallel_step::{step_gradients, StepInputs};
use crate::train::TrainConfig;

/// One timing of DDIM sampling of one window of the refrigerator scene.
#[derive(Clone, Debug, Serialize)]
pub struct SamplingTiming {
    pub parameters: usize,
    pub steps: usize,
    pub guided: bool,
    /// Median over the repeats, whole window.
    pub median_secs: f64,
    pub repeats: usize,
}

impl SamplingTiming {
    pub fn step_ms(&self) -> f64 {
        self.median_secs * 1e3 / self.steps as f64
    }
}

/// Times `repeat` samplings of one window with the bundle's guidance on the native CPU.
pub fn sampling(
    model: &Path,
    body_glb: &Path,
    steps: Option<usize>,
    repeat: usize,
) -> Result<SamplingTiming> {
    let device = Device::flex();
    let bundle = ModelBundle::load_dir(model, &device)?;
    let body = crate::body::Body::from_glb(&read_file(body_glb)?, &body_glb.display().to_string())?;
    let category = crate::object::ObjectCategory::Refrigerator;
    let spec = crate::data::sequence::ObjectSpec::catalog(
        category,
        crate::object::CatalogParams::default_for(category),
    );
    let object = spec.build_catalog(crate::object::Placement {
        position_xz: [0.0, 0.0],
        yaw_rad: 0.0,
        scale: 1.0,
    })?;
    let start = place_facing(&read_start_pose_of(model)?, &object, 2.0, 0.0);
    let scene = Scene { object: Some((spec, object)), initial_state: 0.0, start_pose: start };
    let text = vec![0.05f32; bundle.config.denoiser.text_dim];
    let mut opts = SampleOptions::from_bundle(&bundle, 0);
    opts.windows = 1;
    if let Some(s) = steps {
        opts.sample_steps = s;
    }
    let generator = crate::generator::Generator::new(&bundle, &body, &device);
    let generation = generator.prepare(scene, &text, "", opts.clone())?;
    let mut times = Vec::new();
    for _ in 0..repeat.max(1) {
        let t = Instant::now();
        let rows = generator.sample(&generation, |_| {})?.rows;
        times.push(t.elapsed().as_secs_f64());
        if rows.iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid("sampling produced non-finite values"));
        }
    }
    times.sort_by(f64::total_cmp);
    Ok(SamplingTiming {
        parameters: bundle.denoiser.num_params(),
        steps: crate::diffusion::ddim_timesteps(
            bundle.config.diffusion.train_steps,
            opts.sample_steps,
        )
        .len(),
        guided: (opts.guidance_scale - 1.0).abs() > 1e-6,
        median_secs: times[times.len() / 2],
        repeats: times.len(),
    })
}

/// A training run's inputs loaded once, so rounds of the benchmark time only steps.
pub struct TrainingBench {
    config: TrainConfig,
    denoiser: DenoiserConfig,
    dataset: WindowDataset,
    stats: MotionStats,
    text: Vec<Vec<f32>>,
}

impl TrainingBench {
    /// Loads the train split of `data` for `config` (text embeddings are random: their values
    /// do not change the cost).
    pub fn load(config: &TrainConfig, data: &Path) -> Result<Self> {
        let mpath = data.join("manifest.json");
        let manifest: crate::data::corpus::Manifest =
            serde_json::from_slice(&read_file(&mpath)?)
                .map_err(|e| Error::invalid(format!("{}: {e}", mpath.display())))?;
        let denoiser = config.model.resolve(&manifest.config)?;
        let dataset = load_split(data, "train", &denoiser, config.window_hop, true)?;
        let w = dataset.layout.width();
        let stats = MotionStats::from_rows(
            w,
            dataset.sequences.iter().flat_map(|q| q.rows.chunks_exact(w)),
        );
        let mut rng = SplitMix64::new(1);
        let text = dataset
            .texts
            .iter()
            .map(|_| (0..denoiser.text_dim).map(|_| rng.normal() * 0.05).collect())
            .collect();
        Ok(Self { config: config.clone(), denoiser, dataset, stats, text })
    }

    pub fn denoiser(&self) -> &DenoiserConfig {
        &self.denoiser
    }

    /// Windows per second of `steps` training steps (after `warmup` untimed ones) of a fresh
    /// network: batch assembly, forward, backward and Adam, the batch split over `threads`.
    pub fn windows_per_sec(&self, warmup: usize, steps: usize, threads: usize) -> f64 {
        let device = Device::flex().autodiff();
        device.seed(self.config.seed);
        let mut model = self.denoiser.init(&device);
        let mut optim = AdamConfig::new().init();
        let schedule = NoiseSchedule::cosine(self.config.diffusion.train_steps);
        let options = BatchOptions {
            config: &self.denoiser,
            stats: &self.stats,
            train_steps: self.config.diffusion.train_steps,
            text_embeddings: &self.text,
            text_dropout: true,
            mask_guess: self.config.mask_guess,
            chain_prefix: self.config.chain_prefix,
        };
        let mut start = Instant::now();
        for step in 0..warmup + steps {
            if step == warmup {
                start = Instant::now();
            }
            let mut rng = SplitMix64::new(step as u64);
            let (_, windows) = draw_windows(&self.dataset, self.config.batch_size, 0.7, &mut rng);
            let inputs = StepInputs {
                dataset: &self.dataset,
                windows: &windows,
                batch_seed: rng.next_u64(),
                dropout_seed: step as u64,
                options: &options,
                schedule: &schedule,
                loss: &self.config.loss,
            };
            let (grads, _) = step_gradients(&model, &inputs, threads, &device);
            model = optim.step(self.config.lr_max, model, grads);
        }
        (steps * self.config.batch_size) as f64 / start.elapsed().as_secs_f64()
    }

    /// The shapes the PyTorch replica builds (its `SHAPE_JSON`).
    pub fn reference_shape(
        &self,
        train_steps: usize,
        warmup: usize,
        ddim_steps: usize,
        threads: usize,
    ) -> serde_json::Value {
        let d = &self.denoiser;
        let layout = d.layout();
        let groups: Vec<serde_json::Value> = Group::ALL
            .iter()
            .filter(|&&g| layout.group(g).len > 0)
            .map(|&g| {
                let ch = layout.group(g);
                let mask = match g {
                    Group::HandDistances | Group::Contacts => "interaction",
                    Group::ObjectState => "object",
                    _ => "valid",
                };
                serde_json::json!([ch.offset, ch.len, self.config.loss.weight(g), mask])
            })
            .collect();
        serde_json::json!({
            "d_model": d.d_model, "n_layers": d.n_layers, "n_heads": d.n_heads, "d_ff": d.d_ff, "dropout": d.dropout,
            "window_frames": d.window_frames, "body_width": layout.body_width(), "object_width": layout.object_width(),
            "text_dim": d.text_dim, "object_shape_dim": d.object_shape_dim(), "geometry_dim": OBJECT_GEOMETRY_DIM,
            "condition_tokens": DenoiserConfig::CONDITION_TOKENS, "groups": groups, "batch": self.config.batch_size,
            "train_steps": train_steps, "warmup": warmup, "ddim_steps": ddim_steps, "threads": threads, "lr": self.config.lr_max,
        })
    }
}

/// What the PyTorch replica prints.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TorchTiming {
    pub torch: String,
    pub threads: usize,
    pub parameters: usize,
    pub train_windows_per_sec: f64,
    pub train_step_ms: f64,
    pub guided_ddim_step_ms: f64,
}

/// Runs the replica with `python` (a venv with torch; see scripts/reference/README.md).
pub fn run_torch_reference(
    python: &Path,
    script: &Path,
    shape: &serde_json::Value,
) -> Result<TorchTiming> {
    if !python.exists() {
        return Err(Error::asset(
            python.display().to_string(),
            "missing: scripts/reference/setup_torch.sh makes this venv with PyPI torch (about 4 GB), or pass --python",
        ));
    }
    let out = std::process::Command::new(python)
        .arg(script)
        .arg(shape.to_string())
        .output()
        .map_err(|e| Error::io(python.display().to_string(), e))?;
    if !out.status.success() {
        return Err(Error::invalid(format!(
            "{} {} failed: {}",
            python.display(),
            script.display(),
            String::from_utf8_lossy(&out.stderr).lines().last().unwrap_or("")
        )));
    }
    let stdout = String::from_utf8_lossy(&out.stdout);
    let line = stdout.lines().last().unwrap_or("");
    serde_json::from_str(line).map_err(|e| {
        Error::invalid(format!("{}: unexpected output {line:?}: {e}", script.display()))
    })
}

/// Both sides of the comparison, one entry per round.
#[derive(Clone, Debug, Serialize)]
pub struct TrainerComparison {
    pub parameters: usize,
    pub threads: usize,
    pub ours_windows_per_sec: Vec<f64>,
    pub ours_guided_ddim_step_ms: Vec<f64>,
    pub torch: Vec<TorchTiming>,
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    if s.is_empty() {
        f64::NAN
    } else {
        s[s.len() / 2]
    }
}

impl TrainerComparison {
    pub fn summary(&self) -> String {
        let ours_w = median(&self.ours_windows_per_sec);
        let torch_w =
            median(&self.torch.iter().map(|t| t.train_windows_per_sec).collect::<Vec<_>>());
        let ours_d = median(&self.ours_guided_ddim_step_ms);
        let torch_d = median(&self.torch.iter().map(|t| t.guided_ddim_step_ms).collect::<Vec<_>>());
        let version = self.torch.first().map_or("?", |t| t.torch.as_str());
        format!(
            "network: {} parameters; {} threads; medians of {} alternating rounds\n\
             training (windows/s, higher is better): giraf {:.1} | PyTorch {} eager {:.1} | ratio {:.2}x\n\
             guided DDIM step (ms, lower is better): giraf {:.2} | PyTorch {:.2} | ratio {:.2}x\n\
             rounds: giraf {:?} windows/s, {:?} ms; PyTorch {:?} windows/s, {:?} ms",
            self.parameters,
            self.threads,
            self.ours_windows_per_sec.len(),
            ours_w,
            version,
            torch_w,
            ours_w / torch_w,
            ours_d,
            torch_d,
            torch_d / ours_d,
            self.ours_windows_per_sec.iter().map(|v| (v * 10.0).round() / 10.0).collect::<Vec<_>>(),
            self.ours_guided_ddim_step_ms.iter().map(|v| (v * 100.0).round() / 100.0).collect::<Vec<_>>(),
            self.torch.iter().map(|t| (t.train_windows_per_sec * 10.0).round() / 10.0).collect::<Vec<_>>(),
            self.torch.iter().map(|t| (t.guided_ddim_step_ms * 100.0).round() / 100.0).collect::<Vec<_>>(),
        )
    }
}

/// Settings of `giraf bench train`.
pub struct ComparisonOptions {
    pub config: TrainConfig,
    pub data: PathBuf,
    /// The shipped bundle (its guided DDIM step is timed) and the body asset.
    pub model: PathBuf,
    pub body: PathBuf,
    pub python: PathBuf,
    pub script: PathBuf,
    pub rounds: usize,
    pub steps: usize,
    pub ddim_steps: usize,
    pub threads: usize,
}

/// Ours and the replica, alternating, `rounds` times each.
pub fn compare_with_pytorch(
    o: &ComparisonOptions,
    log: &mut dyn FnMut(&str),
) -> Result<TrainerComparison> {
    let bench = TrainingBench::load(&o.config, &o.data)?;
    let parameters = bench.denoiser().init(&Device::flex()).num_params();
    let shape = bench.reference_shape(o.steps, 3, o.ddim_steps * 4, o.threads);
    let mut cmp = TrainerComparison {
        parameters,
        threads: o.threads,
        ours_windows_per_sec: Vec::new(),
        ours_guided_ddim_step_ms: Vec::new(),
        torch: Vec::new(),
    };
    for round in 0..o.rounds.max(1) {
        let w = bench.windows_per_sec(3, o.steps, o.threads);
        let s = sampling(&o.model, &o.body, Some(o.ddim_steps), 3)?;
        let t = run_torch_reference(&o.python, &o.script, &shape)?;
        if t.parameters.abs_diff(parameters) * 1000 > parameters {
            return Err(Error::invalid(format!(
                "the PyTorch replica has {} parameters, ours {parameters}: not the same network",
                t.parameters
            )));
        }
        log(&format!("round {}: giraf {w:.1} windows/s, {:.2} ms per guided step; PyTorch {:.1} windows/s, {:.2} ms", round + 1, s.step_ms(), t.train_windows_per_sec, t.guided_ddim_step_ms));
        cmp.ours_windows_per_sec.push(w);
        cmp.ours_guided_ddim_step_ms.push(s.step_ms());
        cmp.torch.push(t);
    }
    Ok(cmp)
}
