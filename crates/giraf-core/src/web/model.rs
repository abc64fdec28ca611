//! `GirafModel`: MiniLM and the denoiser in the page.
use wasm_bindgen::prelude::*;

use crate::body::Body;
use crate::generate::{denoising_snapshot_steps, DenoisingSnapshot};
use crate::generator::{Generation, Generator};
use crate::model::file_set::{self, ModelFileSet};
use crate::object::ArticulatedObject;
use crate::progress::Progress;

use super::{js_err, GeneratedClip, JsResult};

/// The generative model in the page: MiniLM + the denoiser on burn's WebGPU device. The page
/// fetches the files and hands over bytes; every tensor read is awaited (`into_data_async`).
#[wasm_bindgen]
pub struct GirafModel {
    device: burn::tensor::Device,
    text: crate::text::TextEncoder,
    bundle: crate::model::ModelBundle,
    body: Body,
    start_pose: crate::skeleton::Pose,
    /// Objects the person uploaded, by the name [`GirafModel::add_object_glb`] returned.
    uploaded: std::cell::RefCell<Vec<(String, ArticulatedObject)>>,
    /// The last prompts' embeddings, newest last: MiniLM is the slowest part of a warm
    /// Generate on emulated WebGPU, and people re-roll the seed far more often than they edit.
    embeddings: std::cell::RefCell<Vec<(String, Vec<f32>)>>,
    /// The last generation's teaching views, until the next one starts.
    last: std::cell::RefCell<Option<TeachingViews>>,
}

/// What the page's teaching views need of a finished generation: its x̂0 along the denoising
/// (the scrubber) and, with DNO, the clip before the optimisation. Kept as read-back rows, so
/// each is decoded only when the page asks for it.
struct TeachingViews {
    generation: Generation,
    steps_per_window: usize,
    /// (DDIM steps of each window done, normalised rows F × W), ascending; the last is the clip.
    snapshots: Vec<(usize, Vec<f32>)>,
    dno: Option<DnoComparison>,
}

/// The clip regenerated from the seed's own noise (DNO's starting point) and the
/// `[contact, collision, smooth]` losses of it and of the refined clip.
struct DnoComparison {
    before_rows: Vec<f32>,
    before: Vec<f32>,
    after: Vec<f32>,
}

/// What a generation's sampling ends with, DDIM or DNO: the clip's rows `[1, F, W]`, its
/// denoising snapshots (when the teaching views were asked for) and, with DNO, the start's rows
/// and both clips' losses. Device tensors, not yet read.
struct SampledClip {
    rows: burn::tensor::Tensor<3>,
    steps_per_window: usize,
    snapshots: Vec<DenoisingSnapshot>,
    before: Option<(burn::tensor::Tensor<3>, burn::tensor::Tensor<1>, burn::tensor::Tensor<1>)>,
}

/// x̂0 snapshots a generation keeps for the scrubber (`generate::denoising_snapshot_steps`).
const DENOISING_SNAPSHOTS: usize = 6;

/// The model's files as the page hands them over: each by the path it was fetched from
/// (`model::file_set`), so a missing or misnamed file is an error naming it.
#[wasm_bindgen]
#[derive(Default)]
pub struct ModelFiles {
    set: ModelFileSet,
}

#[wasm_bindgen]
impl ModelFiles {
    #[wasm_bindgen(constructor)]
    pub fn new() -> ModelFiles {
        ModelFiles::default()
    }

    /// Adds the bytes fetched from `path` (one of `model::file_set::PATHS`).
    pub fn add(&mut self, path: &str, bytes: Vec<u8>) -> JsResult<()> {
        self.set.add(path, bytes).map_err(JsValue::from)
    }
}

/// Prompt embeddings kept by [`GirafModel`].
const EMBEDDING_CACHE: usize = 16;

thread_local! {
    /// This instance's WebGPU device for burn. burn's wgpu runtime can be set up once per
    /// instance, so every model made here shares it: the warm-up's, the real one, and one
    /// loaded again after a switch to the CPU and back. Sharing it is also what makes the
    /// warm-up work: compiled pipelines and autotune results live with the device.
    static WEBGPU_DEVICE: std::cell::RefCell<Option<burn::tensor::Device>> =
        const { std::cell::RefCell::new(None) };
}

async fn webgpu_device() -> JsResult<burn::tensor::Device> {
    if let Some(d) = WEBGPU_DEVICE.with(|d| d.borrow().clone()) {
        return Ok(d);
    }
    let d = burn::tensor::Device::wgpu_options()
        .init_async()
        .await
        .map_err(|e| crate::Error::Render(format!("WebGPU device for the model: {e:?}")))?;
    WEBGPU_DEVICE.with(|slot| *slot.borrow_mut() = Some(d.clone()));
    Ok(d)
}

/// A progress callback ends the generation by returning `false`: the page's Stop takes effect
/// after the step in flight, with nothing read back or decoded after it.
fn stop_if_asked(answer: &JsValue) -> JsResult<()> {
    if answer.as_bool() == Some(false) {
        Err(crate::Error::Stopped.into())
    } else {
        Ok(())
    }
}

/// Hands one progress report to the page's callback; `what` names the caller in errors.
fn report_progress(progress: &js_sys::Function, report: &Progress, what: &str) -> JsResult<()> {
    let json = serde_json::to_string(report).map_err(|e| js_err(format!("{what}: {e}")))?;
    let obj = js_sys::JSON::parse(&json).map_err(|_| js_err(what))?;
    // What the callback throws goes to the caller as it is (with its own kind, if any).
    let answer = progress.call1(&JsValue::NULL, &obj)?;
    stop_if_asked(&answer)
}

async fn read_back(t: burn::tensor::Tensor<2>) -> JsResult<Vec<f32>> {
    t.into_data_async()
        .await
        .map_err(|e| crate::Error::from_execution(e, "reading a tensor back"))?
        .try_to_vec::<f32>()
        .map_err(|e| js_err(format!("{e:?}")))
}

#[wasm_bindgen]
impl GirafModel {
    /// `files`: the model's files by the path the page fetched each from
    /// (`model::file_set::PATHS`). `backend`: "webgpu", or "cpu" (burn's pure-Rust flex device
    /// in the wasm, for browsers without WebGPU: the same numbers, much slower).
    pub async fn new(mut files: ModelFiles, backend: String) -> JsResult<GirafModel> {
        let device = match backend.as_str() {
            "webgpu" => webgpu_device().await?,
            "cpu" => burn::tensor::Device::flex(),
            other => {
                return Err(crate::Error::invalid(format!(
                    "unknown model backend {other:?}: use webgpu or cpu"
                ))
                .into())
            }
        };
        let set = &mut files.set;
        let text = crate::text::TextEncoder::from_named_bytes(
            (file_set::TEXT_CONFIG, &set.take(file_set::TEXT_CONFIG)?),
            (file_set::TEXT_TOKENIZER, &set.take(file_set::TEXT_TOKENIZER)?),
            (file_set::TEXT_WEIGHTS, &set.take(file_set::TEXT_WEIGHTS)?),
            &device,
        )
        .map_err(JsValue::from)?;
        Self::with_text(set, device, text)
    }

    /// The model for the page's warm-up: [`GirafModel::new`] on WebGPU with an untrained MiniLM
    /// of the shipped architecture (`TextEncoder::untrained`), so that one short generation with
    /// it compiles and tunes every kernel a real Generate runs while the page idles, and only
    /// the small files are fetched (MiniLM's weights are 24.2 of the first Generate's 28.6 MB:
    /// `files` may leave them out). What it generates means nothing; the page throws it away.
    pub async fn for_warm_up(mut files: ModelFiles) -> JsResult<GirafModel> {
        let device = webgpu_device().await?;
        let set = &mut files.set;
        let text = crate::text::TextEncoder::untrained(
            (file_set::TEXT_CONFIG, &set.take(file_set::TEXT_CONFIG)?),
            (file_set::TEXT_TOKENIZER, &set.take(file_set::TEXT_TOKENIZER)?),
            &device,
        )
        .map_err(JsValue::from)?;
        Self::with_text(set, device, text)
    }

    fn with_text(
        set: &mut ModelFileSet,
        device: burn::tensor::Device,
        text: crate::text::TextEncoder,
    ) -> JsResult<GirafModel> {
        let bundle = crate::model::ModelBundle::from_bytes(
            &set.take(file_set::MODEL_CONFIG)?,
            &set.take(file_set::MODEL_STATS)?,
            set.take(file_set::MODEL_WEIGHTS)?,
            &device,
        )
        .map_err(JsValue::from)?;
        let body =
            Body::from_glb(&set.take(file_set::BODY)?, file_set::BODY).map_err(JsValue::from)?;
        let start_pose = crate::generate::read_start_pose(
            &set.take(file_set::START_POSE)?,
            file_set::START_POSE,
        )
        .map_err(JsValue::from)?;
        Ok(Self {
            device,
            text,
            bundle,
            body,
            start_pose,
            uploaded: Default::default(),
            embeddings: Default::default(),
            last: Default::default(),
        })
    }

    /// The prompt's sentence embedding, from the cache when it was embedded recently. No
    /// RefCell borrow is held across the await.
    async fn embed_prompt(&self, prompt: &str) -> JsResult<Vec<f32>> {
        let cached =
            self.embeddings.borrow().iter().find(|(p, _)| p == prompt).map(|(_, e)| e.clone());
        if let Some(e) = cached {
            return Ok(e);
        }
        let e = read_back(self.text.embed(&[prompt]).map_err(JsValue::from)?).await?;
        let mut cache = self.embeddings.borrow_mut();
        cache.retain(|(p, _)| p != prompt);
        if cache.len() >= EMBEDDING_CACHE {
            cache.remove(0);
        }
        cache.push((prompt.to_string(), e.clone()));
        Ok(e)
    }

    /// Registers an uploaded object GLB (the GIRAF convention, docs/objects.md) for generation
    /// and returns the name to pass as `object`: `upload:<file_name>`. A file that is not a GLB,
    /// breaks the convention or has no usable movable part is refused with its name and the
    /// problem. Uploading the same file name again replaces it.
    pub fn add_object_glb(&self, bytes: &[u8], file_name: String) -> JsResult<String> {
        let (name, object) =
            crate::request::upload_object(bytes, &file_name, &self.bundle.config.denoiser)
                .map_err(JsValue::from)?;
        let mut uploaded = self.uploaded.borrow_mut();
        uploaded.retain(|(n, _)| *n != name);
        uploaded.push((name.clone(), object));
        Ok(name)
    }

    /// Sentence embeddings, `prompts.len() × 384` values.
    pub async fn embed(&self, prompts: Vec<String>) -> JsResult<Vec<f32>> {
        let refs: Vec<&str> = prompts.iter().map(String::as_str).collect();
        read_back(self.text.embed(&refs).map_err(JsValue::from)?).await
    }

    fn generator(&self) -> Generator<'_> {
        Generator::new(&self.bundle, &self.body, &self.device)
    }

    /// A request JSON from the page (`request::Request`) and its scene: a bad request or link
    /// fails here, before anything is embedded or sampled.
    fn parse(
        &self,
        request_json: &str,
    ) -> JsResult<(crate::request::Request, crate::generate::Scene)> {
        let request = crate::request::Request::parse(request_json.as_bytes(), "request")
            .map_err(JsValue::from)?;
        let scene =
            request.scene(&self.start_pose, &self.uploaded.borrow()).map_err(JsValue::from)?;
        Ok((request, scene))
    }

    /// A parsed request made ready to sample: its prompt embedded (awaited) and its model inputs.
    async fn prepare(
        &self,
        (request, scene): (crate::request::Request, crate::generate::Scene),
    ) -> JsResult<Generation> {
        let text = self.embed_prompt(request.prompt()).await?;
        self.generator().prepare_request(&request, scene, &text).map_err(JsValue::from)
    }

    /// Generates a clip for a request JSON (`request::Request`, without DNO) and returns its
    /// *normalised* model rows (frames × channels), the same numbers `giraf sample` computes
    /// natively for the same request.
    pub async fn sample_rows(&self, request_json: String) -> JsResult<Vec<f32>> {
        let generation = self.prepare(self.parse(&request_json)?).await?;
        let rows = self.generator().sampler(&generation).map_err(JsValue::from)?.finish();
        let [_, f, w] = rows.dims();
        read_back(rows.reshape([f, w])).await
    }

    /// Samples and refines a clip with DNO on WebGPU (the same loop as `giraf sample --dno`)
    /// for a request JSON whose `dno` holds the settings (absent: the defaults), returning the
    /// normalised rows of the regenerated clip. `progress` is called after every iteration with
    /// its `Progress::Dno` (`{phase: "dno", iteration, of, stage, stage_name, learning_rate,
    /// total, contact, collision, smooth}`);
    /// each iteration awaits its four loss values, nothing else is read back.
    pub async fn refine_rows(
        &self,
        request_json: String,
        progress: js_sys::Function,
    ) -> JsResult<Vec<f32>> {
        let generation = self.prepare(self.parse(&request_json)?).await?;
        let config = generation.dno.clone().unwrap_or_default();
        let rows = self
            .dno_rows(&generation, config, false, |p| {
                report_progress(&progress, &p, "DNO progress")
            })
            .await?
            .rows;
        let [_, f, w] = rows.dims();
        read_back(rows.reshape([f, w])).await
    }

    /// The DNO loop of the page: every iteration awaits its four losses and reports
    /// `{phase: "dno", iteration, of, stage, stage_name, learning_rate, total, contact, collision,
    /// smooth}`; returns the regenerated clip's rows `[1, F, W]` and, with `teach`, what the
    /// teaching views need (the clip from the starting noise, both clips' losses, the final
    /// regeneration's x̂0 snapshots).
    async fn dno_rows(
        &self,
        generation: &Generation,
        config: crate::dno::DnoConfig,
        teach: bool,
        mut report: impl FnMut(Progress) -> JsResult<()>,
    ) -> JsResult<SampledClip> {
        let total = config.total_iterations();
        let generator = self.generator();
        let mut run = generator.dno(generation, config).map_err(JsValue::from)?;
        // Before the first iteration, as `dno::refine` scores it natively: the same labels.
        let before = if teach {
            let rows = run.regenerate().map_err(JsValue::from)?;
            let losses = run.evaluate(rows.clone());
            Some((rows, losses))
        } else {
            None
        };
        while let Some(values) = run.step().map_err(JsValue::from)? {
            let values = read_back(values.reshape([1, 4])).await?;
            // The browser's turn comes before the report, so that a Stop that arrived during
            // the iteration (a worker message) is answered before the next one starts.
            super::yield_to_browser().await?;
            report(Progress::Dno {
                of: total,
                report: run.report(run.iterations_done() - 1, &values),
            })?;
        }
        let sampler = run.final_sampler().map_err(JsValue::from)?;
        let steps_per_window = sampler.steps_per_window();
        let keep = if teach {
            denoising_snapshot_steps(steps_per_window, DENOISING_SNAPSHOTS)
        } else {
            Vec::new()
        };
        let (rows, snapshots) = sampler.keep_x0_after(&keep).finish_with_snapshots();
        let before = before.map(|(b, losses)| (b, losses, run.evaluate(rows.clone())));
        Ok(SampledClip { rows, steps_per_window, snapshots, before })
    }

    /// The page's generation of a request JSON (`request::Request`): embeds the prompt,
    /// samples (reporting `{phase: "sampling", step, of}` after each DDIM step, once the GPU has
    /// finished it) or, when the request has `dno`, samples and refines (`{phase: "dno",
    /// iteration, of, ...losses}`), then decodes the clip. A `progress` call that returns
    /// `false` stops the generation there with the error `crate::Error::Stopped` (kind "stopped").
    pub async fn generate(
        &self,
        request_json: String,
        progress: js_sys::Function,
    ) -> JsResult<GeneratedClip> {
        let report = |p: Progress| report_progress(&progress, &p, "progress");
        // The previous clip's teaching views go now: they belong to the clip the page replaces.
        self.last.borrow_mut().take();
        let parsed = self.parse(&request_json)?;
        report(Progress::Text)?;
        let generation = self.prepare(parsed).await?;
        super::yield_to_browser().await?;
        let generator = self.generator();
        let outcome = if let Some(config) = generation.dno.clone() {
            self.dno_rows(&generation, config, true, report).await?
        } else {
            let sampler = generator.sampler(&generation).map_err(JsValue::from)?;
            let steps_per_window = sampler.steps_per_window();
            let mut sampler = sampler
                .keep_x0_after(&denoising_snapshot_steps(steps_per_window, DENOISING_SNAPSHOTS));
            let total = sampler.total_steps();
            while sampler.step() {
                if let Some(x0) = sampler.latest() {
                    read_back(x0.narrow(1, 0, 1).narrow(2, 0, 1).reshape([1, 1])).await?;
                }
                // As in the DNO loop: the browser's turn first, then the report a Stop answers.
                super::yield_to_browser().await?;
                report(Progress::Sampling { step: sampler.steps_done(), of: total })?;
            }
            let (rows, snapshots) = sampler.finish_with_snapshots();
            SampledClip { rows, steps_per_window, snapshots, before: None }
        };
        let [_, f, w] = outcome.rows.dims();
        let rows = read_back(outcome.rows.reshape([f, w])).await?;
        let clip = self.clip_of(&generation, rows)?;
        // The teaching views' rows, read now (the clip is what the page waits for; these are
        // a few small reads more) and decoded only when the page shows one.
        let mut snapshots = Vec::with_capacity(outcome.snapshots.len());
        for s in outcome.snapshots {
            snapshots.push((s.step, read_back(s.rows.reshape([f, w])).await?));
        }
        let dno = match outcome.before {
            Some((rows, before, after)) => Some(DnoComparison {
                before_rows: read_back(rows.reshape([f, w])).await?,
                before: read_back(before.reshape([1, 3])).await?,
                after: read_back(after.reshape([1, 3])).await?,
            }),
            None => None,
        };
        *self.last.borrow_mut() = Some(TeachingViews {
            generation,
            steps_per_window: outcome.steps_per_window,
            snapshots,
            dno,
        });
        Ok(clip)
    }

    /// A generation's clip from its normalised rows (frames × channels), decoded as the
    /// generation says, with its charts and heatmap.
    fn clip_of(&self, generation: &Generation, rows: Vec<f32>) -> JsResult<GeneratedClip> {
        let generator = self.generator();
        let generated = generator.finish(generation, rows).map_err(JsValue::from)?;
        let motion = generation.motion_file(&generated);
        let stride = self.bundle.config.denoiser.frame_stride();
        let object = generation.scene.object.as_ref().map(|(_, o)| o.clone());
        let seq = &generated.sequence;
        let view = object
            .as_ref()
            .map(|o| {
                crate::clip_view::ClipView::new(
                    &self.body.skeleton,
                    o,
                    &seq.poses,
                    &seq.object_states,
                    seq.fps,
                )
            })
            .transpose()
            .map_err(JsValue::from)?;
        Ok(GeneratedClip { view, object, body: self.body.clone(), generated, stride, motion })
    }

    /// The DDIM steps (of each window) after which the last generation kept the clip's x̂0,
    /// ascending; the last one is the finished clip. Empty before a generation finished.
    pub fn denoising_steps(&self) -> Vec<u32> {
        self.last
            .borrow()
            .as_ref()
            .map_or_else(Vec::new, |v| v.snapshots.iter().map(|(s, _)| *s as u32).collect())
    }

    /// DDIM steps per window of the last generation (of its final regeneration, with DNO).
    pub fn denoising_steps_per_window(&self) -> u32 {
        self.last.borrow().as_ref().map_or(0, |v| v.steps_per_window as u32)
    }

    /// The last generation's clip as x̂0 after its `index`-th kept step
    /// ([`Self::denoising_steps`]), decoded as the clip itself was: what the network predicted
    /// the clean motion to be at that point of the denoising.
    pub fn denoising_clip(&self, index: usize) -> JsResult<GeneratedClip> {
        let last = self.last.borrow();
        let views = last.as_ref().ok_or_else(|| js_err("no generation has finished yet"))?;
        let (_, rows) = views.snapshots.get(index).ok_or_else(|| {
            js_err(format!(
                "denoising step {index}: the last generation kept {}",
                views.snapshots.len()
            ))
        })?;
        self.clip_of(&views.generation, rows.clone())
    }

    /// Whether the last generation ran DNO (then [`Self::dno_before_clip`] has its start).
    pub fn has_dno_comparison(&self) -> bool {
        self.last.borrow().as_ref().is_some_and(|v| v.dno.is_some())
    }

    /// With DNO: the clip the seed's own noise gives (before any iteration), decoded as the
    /// refined clip is.
    pub fn dno_before_clip(&self) -> JsResult<GeneratedClip> {
        let last = self.last.borrow();
        let comparison = last
            .as_ref()
            .and_then(|v| v.dno.as_ref().map(|d| (&v.generation, d)))
            .ok_or_else(|| js_err("the last generation did not run DNO"))?;
        self.clip_of(comparison.0, comparison.1.before_rows.clone())
    }

    /// With DNO: `[contact, collision, smooth]` of the clip before the optimisation, then of
    /// the refined clip (6 values, unweighted, the run's contact labels); empty without DNO.
    pub fn dno_losses(&self) -> Vec<f32> {
        self.last
            .borrow()
            .as_ref()
            .and_then(|v| v.dno.as_ref())
            .map_or_else(Vec::new, |d| d.before.iter().chain(d.after.iter()).copied().collect())
    }

    /// Channels per model frame.
    pub fn width(&self) -> usize {
        self.bundle.config.denoiser.layout().width()
    }
}
