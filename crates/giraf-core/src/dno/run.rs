//! The optimisation loop, one iteration per [`DnoRun::step`], shared by the CLI and the page:
//! DDIM from the current noise (autodiff), losses on the final x̂0, gradient w.r.t. the noise,
//! Adam update; each stage ends on the lowest-loss noise it saw. A step returns its losses as a device tensor; the caller reads it (natively at
//! once, on the web with an await), so the loop itself never reads back.
use burn::module::Module;
use burn::tensor::{Device, Tensor};
use serde::Serialize;

use super::config::DnoConfig;
use super::losses::{all_losses, scene_contact_labels, LossTerms};
use super::optimizer::{norms, rescale_to, NoiseAdam};
use super::scene::DnoScene;
use crate::body::Body;
use crate::error::{Error, Result};
use crate::generate::{
    clip_noise, sample_clip_from_noise, ClipSampler, Prepared, SampleOptions, Scene,
};
use crate::model::bundle::ModelBundle;

/// One iteration's numbers (losses of the noise *before* that iteration's update).
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
#[cfg_attr(test, derive(ts_rs::TS))]
pub struct IterationReport {
    pub iteration: usize,
    pub stage: usize,
    pub stage_name: String,
    pub learning_rate: f32,
    /// The stage's weighted sum.
    pub total: f32,
    pub contact: f32,
    pub collision: f32,
    pub smooth: f32,
}

pub struct DnoRun<'a> {
    /// The caller's bundle with every layer in inference mode: on an autodiff device burn's
    /// dropout would otherwise be active, and each iteration would score a different network.
    bundle: ModelBundle,
    prepared: &'a Prepared,
    pub scene: DnoScene,
    pub config: DnoConfig,
    /// Sampling options of the differentiable solver (`config.ddim_steps`).
    solver: SampleOptions,
    /// Sampling options of the final regeneration.
    pub final_options: SampleOptions,
    /// The current noise, one `[1, T, W]` per window, on the bundle's (plain) device.
    pub noise: Vec<Tensor<3>>,
    start_norms: Vec<Tensor<1>>,
    /// The contact labels predicted by the *initial* sample, `[F, 2, K]`, held for the whole
    /// run: relabelling every iteration let the optimiser satisfy L_contact by moving the
    /// predicted hands away from the part (seen: success fell from 3/4 to 1/4 on four prompts).
    labels: Option<Tensor<3>>,
    adam: NoiseAdam,
    iteration: usize,
    /// The current stage's lowest weighted loss so far and the noise that gave it, on the
    /// device (the loop never reads back). A stage ends on this noise, not on its last update:
    /// Adam's first full-rate steps move every noise element by about the learning rate
    /// whatever the gradient's size, so a sample that nearly touched the part could come out
    /// of a short run worse than it went in (stage 26, contact 0.017 → 0.27 m² after one step).
    best: Option<(Tensor<1>, Vec<Tensor<3>>)>,
}

impl<'a> DnoRun<'a> {
    /// Starts from the seed's noise (`options.seed`), the same x_T plain sampling uses.
    pub fn new(
        bundle: &ModelBundle,
        body: &Body,
        scene: &Scene,
        prepared: &'a Prepared,
        options: &SampleOptions,
        config: DnoConfig,
        device: &Device,
    ) -> Result<Self> {
        config.validate()?;
        options.validate(bundle)?;
        let solver = SampleOptions { sample_steps: config.ddim_steps, ..options.clone() };
        let final_options = SampleOptions {
            sample_steps: config.final_steps.unwrap_or(config.ddim_steps),
            ..options.clone()
        };
        solver.validate(bundle)?;
        final_options.validate(bundle)?;
        let dno_scene = DnoScene::new(bundle, body, scene, &config, device)?;
        let noise = clip_noise(bundle, options, device);
        let adam =
            NoiseAdam::new(&noise, config.adam_beta1, config.adam_beta2, config.adam_epsilon);
        let bundle = ModelBundle {
            config: bundle.config.clone(),
            stats: bundle.stats.clone(),
            denoiser: bundle.denoiser.valid(),
        };
        Ok(Self {
            bundle,
            prepared,
            scene: dno_scene,
            start_norms: norms(&noise),
            labels: None,
            noise,
            adam,
            config,
            solver,
            final_options,
            iteration: 0,
            best: None,
        })
    }

    pub fn iterations_done(&self) -> usize {
        self.iteration
    }

    pub fn is_done(&self) -> bool {
        self.iteration >= self.config.total_iterations()
    }

    /// The losses of the clip the noise `z` produces with the solver, weighted by stage `k`
    /// (differentiable when `z` is on an autodiff device). The first call fixes the contact
    /// labels from its clip.
    pub fn losses(&mut self, z: Vec<Tensor<3>>, k: usize) -> Result<(Tensor<1>, LossTerms)> {
        let x = sample_clip_from_noise(&self.bundle, self.prepared, z, &self.solver)?;
        let motion = self.scene.decode(x);
        let labels = self
            .labels
            .get_or_insert_with(|| scene_contact_labels(&self.scene, &motion).inner())
            .clone();
        let terms = all_losses(&self.scene, &motion, &labels);
        let w = self.config.stages[k].weights;
        let total = terms.contact.clone().mul_scalar(w.contact)
            + terms.collision.clone().mul_scalar(w.collision)
            + terms.smooth.clone().mul_scalar(w.smooth);
        Ok((total, terms))
    }

    /// One iteration: returns `[total, contact, collision, smooth]` (a `[4]` tensor on the
    /// plain device, before the update) or `None` when every stage is done.
    pub fn step(&mut self) -> Result<Option<Tensor<1>>> {
        let Some((k, i)) = self.config.locate(self.iteration) else { return Ok(None) };
        if i == 0 {
            self.adam.reset();
        }
        let stage_iterations = self.config.stages[k].iterations;
        let lr = self.config.learning_rate_at(i, stage_iterations);
        let z: Vec<Tensor<3>> =
            self.noise.iter().map(|n| n.clone().autodiff().require_grad()).collect();
        let (total, terms) = self.losses(z.clone(), k)?;
        let report =
            Tensor::cat(vec![total.clone(), terms.contact, terms.collision, terms.smooth], 0)
                .detach()
                .inner();
        self.keep_if_better(total.clone().detach().inner(), self.noise.clone());
        let grads = total.backward();
        let g: Vec<Tensor<3>> = z
            .iter()
            .map(|zi| {
                zi.grad(&grads)
                    .map(|g| g.inner())
                    .ok_or_else(|| Error::invalid("DNO: the loss does not depend on the noise"))
            })
            .collect::<Result<_>>()?;
        let updated = self.adam.step(self.noise.clone(), NoiseAdam::normalise(g), lr);
        self.noise = if self.config.keep_noise_norm {
            rescale_to(updated, &self.start_norms)
        } else {
            updated
        };
        self.iteration += 1;
        if i + 1 == stage_iterations {
            // The last update's noise has not been scored yet: score it (forward only), then
            // end the stage on the best noise it saw.
            let (after, _) = self.losses(self.noise.clone(), k)?;
            self.keep_if_better(after, self.noise.clone());
            self.end_stage();
        }
        Ok(Some(report))
    }

    /// Moves the run onto the stage's best noise and forgets it (the next stage starts afresh).
    pub(super) fn end_stage(&mut self) {
        if let Some((_, noise)) = self.best.take() {
            self.noise = noise;
        }
    }

    /// Keeps `noise` as the stage's best when its weighted loss `total` (`[1]`) is lower than the
    /// best so far (a NaN loss never is). Selected on the device with a mask, so nothing is read.
    pub(super) fn keep_if_better(&mut self, total: Tensor<1>, noise: Vec<Tensor<3>>) {
        self.best = Some(match self.best.take() {
            None => (total, noise),
            Some((best_total, best_noise)) => {
                let better = total.clone().lower(best_total.clone());
                let kept = best_noise
                    .into_iter()
                    .zip(noise)
                    .map(|(b, z)| {
                        let mask = better.clone().reshape([1, 1, 1]).expand(z.dims());
                        b.mask_where(mask, z)
                    })
                    .collect();
                (best_total.mask_where(better, total), kept)
            }
        });
    }

    /// The clip regenerated from the current noise with the final options: normalised rows
    /// `[1, F, W]` on the plain device.
    pub fn regenerate(&self) -> Result<Tensor<3>> {
        sample_clip_from_noise(&self.bundle, self.prepared, self.noise.clone(), &self.final_options)
    }

    /// The sampler [`Self::regenerate`] runs, to step or to keep its x̂0 along the way (the
    /// page's denoising scrubber).
    pub fn final_sampler(&self) -> Result<ClipSampler<'_>> {
        ClipSampler::new(&self.bundle, self.prepared, self.noise.clone(), &self.final_options)
    }

    /// Unweighted losses of a clip (`[1, F, W]` normalised rows), `[contact, collision, smooth]`,
    /// with the run's contact labels (those of the clip itself before the first iteration).
    pub fn evaluate(&self, rows: Tensor<3>) -> Tensor<1> {
        let motion = self.scene.decode(rows);
        let labels =
            self.labels.clone().unwrap_or_else(|| scene_contact_labels(&self.scene, &motion));
        let t = all_losses(&self.scene, &motion, &labels);
        Tensor::cat(vec![t.contact, t.collision, t.smooth], 0)
    }

    /// A report from the four values of a [`Self::step`] result.
    pub fn report(&self, iteration: usize, values: &[f32]) -> IterationReport {
        let (k, i) = self.config.locate(iteration).unwrap_or((self.config.stages.len() - 1, 0));
        let s = &self.config.stages[k];
        IterationReport {
            iteration,
            stage: k,
            stage_name: s.name.clone(),
            learning_rate: self.config.learning_rate_at(i, s.iterations),
            total: values[0],
            contact: values[1],
            collision: values[2],
            smooth: values[3],
        }
    }
}

/// The result of [`refine`].
pub struct Refined {
    /// Normalised rows of the regenerated clip, flat `F × W`.
    pub rows: Vec<f32>,
    pub iterations: Vec<IterationReport>,
    /// `[contact, collision, smooth]` of the plain sample and of the refined clip (both with the
    /// final options).
    pub before: [f32; 3],
    pub after: [f32; 3],
    pub seconds_per_iteration: f64,
}

/// Native convenience: runs every iteration of `run` (synchronous reads), then regenerates.
#[cfg(not(target_arch = "wasm32"))]
pub fn refine(mut run: DnoRun, mut on_iteration: impl FnMut(&IterationReport)) -> Result<Refined> {
    let read = |t: Tensor<1>| {
        t.into_data()
            .try_to_vec::<f32>()
            .map_err(|e| Error::invalid(format!("DNO: reading losses: {e:?}")))
    };
    let before = read(run.evaluate(run.regenerate()?))?;
    let mut iterations = Vec::new();
    let t0 = std::time::Instant::now();
    while let Some(values) = run.step()? {
        let r = run.report(run.iterations_done() - 1, &read(values)?);
        on_iteration(&r);
        iterations.push(r);
    }
    let secs = t0.elapsed().as_secs_f64() / iterations.len().max(1) as f64;
    let rows = run.regenerate()?;
    let after = read(run.evaluate(rows.clone()))?;
    let rows = rows
        .into_data()
        .try_to_vec::<f32>()
        .map_err(|e| Error::invalid(format!("DNO: reading the clip: {e:?}")))?;
    Ok(Refined {
        rows,
        iterations,
        before: [before[0], before[1], before[2]],
        after: [after[0], after[1], after[2]],
        seconds_per_iteration: secs,
    })
}
