//! `giraf eval success | heights | dno`: the acceptance prompts, the drawer-height sweep and DNO
//! before/after.
use std::path::{Path, PathBuf};

use burn::tensor::Device;
use giraf::generate::Decoding;
use giraf::generator::Generator;
use giraf::model::ModelBundle;
use giraf::{Error, Result};

/// `giraf eval success`'s flags.
#[derive(clap::Args, Clone, Debug)]
pub struct SuccessArgs {
    #[arg(long, default_value = "assets/model")]
    pub model: PathBuf,
    #[arg(long, default_value = "assets/body.glb")]
    pub body: PathBuf,
    /// Where the samples (.glb + .json) and success.json go.
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long)]
    pub steps: Option<usize>,
    #[arg(long, default_value_t = 2)]
    pub windows: usize,
    /// Classifier-free guidance scale (default: the model's).
    #[arg(long)]
    pub guidance: Option<f32>,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Start distance in front of the object, metres.
    #[arg(long, default_value_t = 1.5)]
    pub distance: f32,
    /// acceptance (the training templates' wording), paraphrase (16 prompts worded
    /// unlike them) or hard (44 prompts with their own scenes: walking with the object
    /// present, closings, compounds, off placements; three seeds each, `eval::hard_set`;
    /// `hard:<category>` for one category).
    #[arg(long, default_value = "acceptance")]
    pub prompts: String,
    /// How far the decoder goes after the network: network (the part as generated),
    /// hand-coupling (the part moves only in a hand), hand-reach (… and the hand takes the
    /// handle first), body-follow (… and the body steps after the part: the product's).
    #[arg(long, default_value = "body-follow", value_parser = parse_decoding)]
    pub decoding: Decoding,
}

fn parse_decoding(s: &str) -> std::result::Result<Decoding, String> {
    Decoding::from_name(s).map_err(|e| e.to_string())
}

/// The model, the body, the text encoder and the standing pose every `eval success` run loads.
struct Loaded {
    device: Device,
    bundle: ModelBundle,
    body: giraf::body::Body,
    encoder: giraf::text::TextEncoder,
    standing: giraf::skeleton::Pose,
}

impl Loaded {
    fn load(model: &Path, body: &Path) -> Result<Self> {
        let device = Device::flex();
        let bundle = ModelBundle::load_dir(model, &device)?;
        let body = giraf::body::Body::from_glb(
            &giraf::error::read_file(body)?,
            &body.display().to_string(),
        )?;
        let encoder = giraf::text::TextEncoder::from_default_wheel(&device)?;
        let standing = giraf::generate::read_start_pose_of(model)?;
        Ok(Self { device, bundle, body, encoder, standing })
    }

    fn generator(&self) -> Generator<'_> {
        Generator::new(&self.bundle, &self.body, &self.device)
    }
}

/// Writes one sample's .glb and its motion JSON (with the request) beside it.
fn write_sample(
    file: &Path,
    body: &giraf::body::Body,
    generation: &giraf::generator::Generation,
    generated: &giraf::generate::Generated,
    extra: impl FnOnce(&mut giraf::motion_file::MotionFile),
) -> Result<()> {
    let obj = generation.scene.object.as_ref().map(|(_, o)| o);
    giraf::export::gltf_animation::write_sequence_glb(file, body, obj, &generated.sequence)?;
    let mut motion = generation.motion_file(generated);
    extra(&mut motion);
    giraf::error::write_file(file.with_extension("json"), motion.to_json().as_bytes())
}

/// `giraf eval success`: `eval::acceptance`, printed as a table and written as one .glb + motion
/// JSON per prompt, a contact sheet and success.json.
pub fn success(args: &SuccessArgs) -> Result<()> {
    use giraf::eval::acceptance::{AcceptanceOptions, AcceptanceReport, PromptSet};
    use giraf::eval::success::Direction;
    if let Some(rest) = args.prompts.strip_prefix("hard") {
        let category = match rest.strip_prefix(':') {
            Some(c) => Some(
                giraf::eval::hard_set::Category::from_name(c)
                    .map_err(|e| Error::invalid(format!("--prompts: {e}")))?,
            ),
            None if rest.is_empty() => None,
            None => {
                return Err(Error::invalid(format!(
                    "--prompts {:?}: expected hard or hard:<category>",
                    args.prompts
                )))
            }
        };
        return hard(args, category);
    }
    let options = AcceptanceOptions {
        prompts: PromptSet::from_name(&args.prompts)
            .map_err(|e| Error::invalid(format!("--prompts: {e}")))?,
        steps: args.steps,
        windows: args.windows,
        guidance: args.guidance,
        seed: args.seed,
        distance: args.distance,
        decoding: args.decoding,
    };
    let loaded = Loaded::load(&args.model, &args.body)?;
    let out = &args.out;
    println!("{}", AcceptanceReport::TABLE_HEADER);
    let report = giraf::eval::acceptance::run(
        &loaded.generator(),
        &loaded.encoder,
        &loaded.standing,
        &options,
        |s| {
            let file = out.join(format!(
                "{:02}-{}-{}.glb",
                s.index,
                s.object,
                if s.direction == Direction::Open { "open" } else { "close" }
            ));
            write_sample(&file, &loaded.body, &s.generation, &s.generated, |_| {})?;
            println!("{}", AcceptanceReport::table_row(s));
            Ok(())
        },
    )?;
    println!("\n{}", report.summary());
    let sheet: Vec<_> = report
        .samples
        .iter()
        .map(|s| {
            (
                s.generated.sequence.clone(),
                s.generation.scene.object.as_ref().map(|(_, o)| o.clone()),
            )
        })
        .collect();
    giraf::data::preview::write_contact_sheet(
        out.join("contact_sheet.png"),
        &loaded.body,
        &sheet,
        8,
        (120, 120),
    )?;
    giraf::error::write_file(
        out.join("success.json"),
        report.to_json(&args.model.display().to_string()).to_string().as_bytes(),
    )?;
    Ok(())
}

/// Seeds per prompt of the hard set: `seed`, `seed + 100`, `seed + 200`.
const HARD_SEEDS: usize = 3;

/// `giraf eval success --prompts hard`: `eval::hard_set` with three seeds, printed as a table
/// and written as one .glb + motion JSON per sample and hard.json.
fn hard(args: &SuccessArgs, category: Option<giraf::eval::hard_set::Category>) -> Result<()> {
    use giraf::eval::hard_set::{HardOptions, HardReport};
    let loaded = Loaded::load(&args.model, &args.body)?;
    let out = &args.out;
    std::fs::create_dir_all(out).map_err(|e| Error::io(out.display().to_string(), e))?;
    let options = HardOptions {
        seeds: (0..HARD_SEEDS as u64).map(|k| args.seed + 100 * k).collect(),
        category,
        steps: args.steps,
        guidance: args.guidance,
        decoding: args.decoding,
    };
    println!("{}", HardReport::TABLE_HEADER);
    let report = giraf::eval::hard_set::run(
        &loaded.generator(),
        &loaded.encoder,
        &loaded.standing,
        &options,
        |s| {
            let file =
                out.join(format!("{:02}-{}-s{}.glb", s.index, s.prompt.object, s.request.seed));
            write_sample(&file, &loaded.body, &s.generation, &s.generated, |motion| {
                motion.network_states = Some(s.generated.decoding.network_states.clone());
            })?;
            println!("{}", HardReport::table_row(s));
            Ok(())
        },
    )?;
    println!("\n{}", report.summary());
    giraf::error::write_file(
        out.join("hard.json"),
        report.to_json(&args.model.display().to_string()).to_string().as_bytes(),
    )?;
    Ok(())
}

/// `giraf eval heights`'s flags.
#[derive(clap::Args, Clone, Debug)]
pub struct HeightsArgs {
    /// `NAME=MODEL_DIR` (or `ours` for assets/model), comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "ours")]
    pub methods: Vec<String>,
    /// Handle heights, metres.
    #[arg(long, value_delimiter = ',', default_value = "0.35,0.45,0.55,0.65,0.75,0.9,1.05,1.2")]
    pub heights: Vec<f32>,
    #[arg(long, default_value_t = 4)]
    pub samples: usize,
    #[arg(long)]
    pub steps: Option<usize>,
    #[arg(long, default_value_t = 2)]
    pub windows: usize,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    #[arg(long, default_value_t = 1.5)]
    pub distance: f32,
    #[arg(long, default_value = "a person opens the drawer with the right hand")]
    pub prompt: String,
    #[arg(long, default_value = "assets/body.glb")]
    pub body: PathBuf,
    #[arg(long, default_value = "docs/results/heights.json")]
    pub out: PathBuf,
    #[arg(long, default_value = "docs/results-heights.md")]
    pub results_md: PathBuf,
    /// Methods run at once, each on its own thread.
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Add these methods to the existing OUT (swept with the same settings, which is
    /// checked) instead of starting a new one; a method already there is replaced.
    #[arg(long)]
    pub append: bool,
}

/// `giraf eval dno`'s flags.
#[derive(clap::Args, Clone, Debug)]
pub struct DnoArgs {
    #[arg(long, default_value = "assets/model")]
    pub model: PathBuf,
    #[arg(long, default_value = "assets/body.glb")]
    pub body: PathBuf,
    /// Where the refined samples (.glb + .json) and dno.json go.
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long, default_value_t = 2)]
    pub windows: usize,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    #[arg(long, default_value_t = 1.5)]
    pub distance: f32,
    /// DNO settings (JSON); default: the built-in ones.
    #[arg(long)]
    pub dno_config: Option<PathBuf>,
    /// Iterations of every stage (overrides the config's).
    #[arg(long)]
    pub iterations: Option<usize>,
    /// Only these prompt indices, e.g. "0,5,10,15" (a quick look).
    #[arg(long, value_delimiter = ',')]
    pub pick: Vec<usize>,
    /// Penetration is measured on every N-th 30 fps frame.
    #[arg(long, default_value_t = 2)]
    pub stride: usize,
}

/// `giraf eval heights`: the drawer-height sweep (`eval::sweep`) for each method, its contact
/// sheets, heights.json and the markdown table.
pub fn heights(args: &HeightsArgs) -> Result<()> {
    let HeightsArgs {
        methods,
        heights,
        samples,
        steps,
        windows,
        seed,
        distance,
        prompt,
        body,
        out,
        results_md,
        jobs,
        append,
    } = args;
    let (samples, steps, windows, seed, distance, jobs, append) =
        (*samples, *steps, *windows, *seed, *distance, *jobs, *append);
    use giraf::eval::sweep::{sweep_method, SweepSettings, SweepTable};
    let settings = SweepSettings {
        heights: heights.to_vec(),
        samples,
        steps,
        windows,
        seed,
        distance_m: distance,
        prompt: prompt.to_string(),
    };
    settings.validate()?;
    let specs: Vec<(String, PathBuf)> = methods
        .iter()
        .map(|m| match crate::protocol::method_spec(m, &giraf::dno::DnoConfig::default())? {
            s if s.dno.is_some() => {
                Err(Error::invalid(format!("--methods: {m:?}: the sweep samples without DNO")))
            }
            s => Ok((s.name, s.model_dir)),
        })
        .collect::<Result<_>>()?;
    let device = Device::flex();
    let body =
        giraf::body::Body::from_glb(&giraf::error::read_file(body)?, &body.display().to_string())?;
    let encoder = giraf::text::TextEncoder::from_default_wheel(&device)?;
    let text = encoder.embed_to_vec(&[prompt])?.remove(0);
    let results = crate::util::in_parallel(&specs, jobs, |(name, dir)| {
        eprintln!("heights: {name} ({})", dir.display());
        Ok((name.clone(), sweep_method(dir, &body, &text, &settings, &device)?))
    })?;
    if let Some(d) = out.parent() {
        std::fs::create_dir_all(d).map_err(|e| Error::io(d.display().to_string(), e))?;
    }
    // One row per method and height (its first sample), to look at, not only count.
    let sheet_path = |name: &str| out.with_file_name(format!("heights-{name}.png"));
    for (name, samples) in &results {
        let sheet: Vec<_> = heights
            .iter()
            .filter_map(|&h| samples.iter().find(|s| s.handle_height_m == h))
            .map(|s| (s.clip.clone(), Some(s.object.clone())))
            .collect();
        giraf::data::preview::write_contact_sheet(sheet_path(name), &body, &sheet, 8, (120, 120))?;
    }
    let scores: Vec<_> =
        results.iter().map(|(n, s)| (n.clone(), s.iter().map(|x| x.score()).collect())).collect();
    let earlier = if append { Some(giraf::error::read_file(out)?) } else { None };
    let out_name = out.display().to_string();
    let table = SweepTable::merge(
        &scores,
        methods,
        &settings,
        earlier.as_deref().map(|b| (b, out_name.as_str())),
    )?;
    let base = results_md.parent().unwrap_or(Path::new(""));
    let sheets: Vec<(String, String)> = table
        .methods
        .iter()
        .map(|(name, _)| (name.clone(), sheet_path(name)))
        .filter(|(_, png)| png.exists())
        .map(|(name, png)| (name, png.strip_prefix(base).unwrap_or(&png).display().to_string()))
        .collect();
    let md = table.markdown(&settings, &out_name, &sheets);
    giraf::error::write_file(
        out,
        serde_json::to_string_pretty(&table.to_json())
            .map_err(|e| Error::invalid(e.to_string()))?
            .as_bytes(),
    )?;
    giraf::error::write_file(results_md, md.as_bytes())?;
    println!("{md}");
    Ok(())
}

/// `giraf eval dno` (`eval::dno_eval`): the table as it runs, the summary, one refined .glb +
/// motion JSON per prompt, before/after contact sheets and dno.json.
pub fn dno_eval(args: &DnoArgs) -> Result<()> {
    let DnoArgs { model, body, out, windows, seed, distance, dno_config, iterations, pick, stride } =
        args;
    let config = crate::sample::dno_config(dno_config.as_deref(), *iterations, None)?;
    let (windows, seed, distance, stride) = (*windows, *seed, *distance, *stride);
    use giraf::eval::dno_eval::{run, DnoEvalOptions, DnoEvalSample};
    use giraf::eval::success::Direction;
    let loaded = Loaded::load(model, body)?;
    let body = &loaded.body;
    let options = DnoEvalOptions { windows, seed, distance, config, pick: pick.to_vec(), stride };
    let (mut sheet_before, mut sheet_after) = (Vec::new(), Vec::new());
    println!("{}", DnoEvalSample::TABLE_HEADER);
    let report = run(&loaded.generator(), &loaded.encoder, &loaded.standing, &options, |s| {
        let file = out.join(format!(
            "{:02}-{}-{}-dno.glb",
            s.index,
            s.object_name,
            if s.direction == Direction::Open { "open" } else { "close" }
        ));
        giraf::export::gltf_animation::write_sequence_glb(
            &file,
            body,
            Some(&s.object),
            &s.after.sequence,
        )?;
        giraf::error::write_file(
            file.with_extension("json"),
            giraf::motion_file::MotionFile::of(&s.after, &s.scene, s.seed).to_json().as_bytes(),
        )?;
        sheet_before.push((s.before.sequence.clone(), Some(s.object.clone())));
        sheet_after.push((s.after.sequence.clone(), Some(s.object.clone())));
        println!("{}", s.table_row());
        Ok(())
    })?;
    println!("\n{}", report.summary());
    for (name, sheet) in [("before", &sheet_before), ("after", &sheet_after)] {
        giraf::data::preview::write_contact_sheet(
            out.join(format!("contact_sheet_{name}.png")),
            body,
            sheet,
            8,
            (120, 120),
        )?;
    }
    giraf::error::write_file(
        out.join("dno.json"),
        report.to_json(&model.display().to_string(), &options).to_string().as_bytes(),
    )?;
    Ok(())
}

/// `giraf eval intent`: every prompt's reading, a table per set, optionally a JSON.
pub fn intent(model: &Path, out: Option<&Path>) -> Result<()> {
    let device = Device::flex();
    let bundle = ModelBundle::load_dir(model, &device)?;
    if !bundle.config.denoiser.intent {
        return Err(Error::invalid(format!(
            "{}: this model has no intent head (`intent` is off in its denoiser config)",
            model.join(giraf::model::bundle::CONFIG_FILE).display()
        )));
    }
    let encoder = giraf::text::TextEncoder::from_default_wheel(&device)?;
    let read = giraf::eval::intent_readout::read_all(&bundle, &encoder)?;
    for r in &read {
        let mark = |ok: bool| if ok { "ok " } else { "BAD" };
        println!(
            "{} {:<10} {:<44} {:<16} {}{}",
            mark(
                r.action_right() && r.hand_right() != Some(false) && r.path_right() != Some(false)
            ),
            r.set,
            r.reading.summary(),
            r.path.as_ref().map(|p| p.summary()).unwrap_or_default(),
            r.prompt,
            r.expected_hand.map(|h| format!("  [hand: {}]", h.name())).unwrap_or_default()
        );
    }
    println!("\n{}", giraf::eval::intent_readout::summary(&read));
    if let Some(out) = out {
        giraf::error::write_file(
            out,
            &serde_json::to_vec_pretty(&read).expect("readings serialise"),
        )?;
        println!("wrote {}", out.display());
    }
    Ok(())
}

/// `giraf eval text-gap`: the loss table with own, shuffled and null text.
pub fn text_gap(model: &Path, data: &Path, batches: usize, out: Option<&Path>) -> Result<()> {
    let device = Device::flex();
    let bundle = ModelBundle::load_dir(model, &device)?;
    let encoder = giraf::text::TextEncoder::from_default_wheel(&device)?;
    let mut embed = |texts: &[String]| encoder.embed_all(texts, giraf::text::EMBED_ALL_BATCH);
    let opts = giraf::train::text_gap::TextGapOptions { batches, ..Default::default() };
    let report = giraf::train::text_gap::measure(
        &bundle,
        &model.display().to_string(),
        data,
        &mut embed,
        &opts,
        &device,
    )?;
    print!("{}", report.table());
    println!(
        "{:.0} % of shuffled windows got another prompt; gap % = (shuffled - own) / own",
        100.0 * report.shuffled_differing
    );
    if let Some(out) = out {
        giraf::error::write_file(
            out,
            &serde_json::to_vec_pretty(&report).expect("report serialises"),
        )?;
        println!("wrote {}", out.display());
    }
    Ok(())
}

/// `giraf eval carry-on`: the part's advance from a recorded start, sampled against recorded.
pub fn carry_on(
    model: &Path,
    data: &Path,
    windows: usize,
    steps: usize,
    out: Option<&Path>,
) -> Result<()> {
    let device = Device::flex();
    let bundle = ModelBundle::load_dir(model, &device)?;
    let encoder = giraf::text::TextEncoder::from_default_wheel(&device)?;
    let mut embed = |texts: &[String]| encoder.embed_all(texts, giraf::text::EMBED_ALL_BATCH);
    let opts = giraf::train::carry_on::CarryOnOptions {
        windows,
        sample_steps: steps,
        ..Default::default()
    };
    let report = giraf::train::carry_on::measure(
        &bundle,
        &model.display().to_string(),
        data,
        &mut embed,
        &opts,
        &device,
    )?;
    print!("{}", report.table());
    if let Some(out) = out {
        giraf::error::write_file(
            out,
            &serde_json::to_vec_pretty(&report).expect("report serialises"),
        )?;
        println!("wrote {}", out.display());
    }
    Ok(())
}
