//! One generation pipeline for every caller: the CLI's `giraf sample`, the page's worker, the
//! acceptance, hard-set, sweep, DNO and protocol evaluations and the bench all go
//! scene → [`Generator::prepare`] → sample (DDIM or DNO) → [`Generator::finish`] here, so the
//! sequence is written once.
//!
//! The sampling step is split into a device part and a host part because the page may not read
//! a tensor synchronously: natively [`Generator::generate`] does it all; the page steps
//! [`Generator::sampler`] (or [`Generator::dno`]) itself, awaits the rows and calls
//! [`Generator::finish`].
use burn::tensor::Device;

use crate::body::Body;
use crate::dno::{DnoConfig, DnoRun};
use crate::error::Result;
use crate::generate::{
    clip_noise, finish, prepare, ClipSampler, Decoding, Generated, Prepared, SampleOptions, Scene,
};
use crate::model::bundle::ModelBundle;
use crate::request::Request;

/// What every generation needs and no request changes: the trained model, the body it is
/// decoded onto and the device the model lives on. Borrowed, so that a caller holding these
/// makes one for free.
#[derive(Clone, Copy)]
pub struct Generator<'a> {
    pub bundle: &'a ModelBundle,
    pub body: &'a Body,
    pub device: &'a Device,
}

/// One generation's inputs, ready to sample: the scene, the model inputs made from it and the
/// prompt's embedding, how to sample and decode, and the request it came from (written into the
/// motion file; `None` for scenes built in code, such as the sweeps').
#[derive(Debug)]
pub struct Generation {
    pub scene: Scene,
    pub prepared: Prepared,
    pub options: SampleOptions,
    pub prompt: String,
    pub dno: Option<DnoConfig>,
    pub request: Option<Request>,
}

/// What a native generation sampled before decoding: the normalised rows (frames × channels)
/// and, with DNO, its report.
#[cfg(not(target_arch = "wasm32"))]
pub struct Sampled {
    pub rows: Vec<f32>,
    pub dno: Option<crate::dno::Refined>,
}

impl<'a> Generator<'a> {
    pub fn new(bundle: &'a ModelBundle, body: &'a Body, device: &'a Device) -> Self {
        Self { bundle, body, device }
    }

    /// A request's generation: `scene` is the request's (`Request::scene`: the standing pose
    /// placed as it asks, its object from the catalog or the uploads), with the request's
    /// sampling options and DNO settings. `text` is the prompt's embedding (the caller embeds:
    /// natively at once, on the page with an await).
    pub fn prepare_request(
        &self,
        request: &Request,
        scene: Scene,
        text: &[f32],
    ) -> Result<Generation> {
        let options = request.options(self.bundle)?;
        let mut g = self.prepare(scene, text, request.prompt(), options)?;
        g.dno = request.dno.clone();
        g.request = Some(request.clone());
        Ok(g)
    }

    /// A generation of a scene built in code (no request, no DNO unless the caller sets it).
    pub fn prepare(
        &self,
        scene: Scene,
        text: &[f32],
        prompt: &str,
        options: SampleOptions,
    ) -> Result<Generation> {
        options.validate(self.bundle)?;
        let prepared = prepare(self.bundle, &self.body.skeleton, &scene, text)?;
        Ok(Generation {
            scene,
            prepared,
            options,
            prompt: prompt.to_string(),
            dno: None,
            request: None,
        })
    }

    /// The DDIM sampler of a generation without DNO, from its seed's noise; step it, then read
    /// its rows back and [`Self::finish`] them.
    pub fn sampler<'g>(&'g self, g: &'g Generation) -> Result<ClipSampler<'g>> {
        let noise = clip_noise(self.bundle, &g.options, self.device);
        ClipSampler::new(self.bundle, &g.prepared, noise, &g.options)
    }

    /// The DNO loop of a generation with `config`; step it, then regenerate and finish.
    pub fn dno<'g>(&'g self, g: &'g Generation, config: DnoConfig) -> Result<DnoRun<'g>> {
        DnoRun::new(self.bundle, self.body, &g.scene, &g.prepared, &g.options, config, self.device)
    }

    /// Decodes the normalised rows the sampler (or the DNO regeneration) produced into a 30 fps
    /// clip, as the generation's decoding says.
    pub fn finish(&self, g: &Generation, rows: Vec<f32>) -> Result<Generated> {
        finish(self.bundle, &g.scene, &g.prepared, rows, &g.prompt, g.options.seed)
    }

    /// Natively: samples (DDIM, or DNO when the generation has its settings; `on_dno` sees each
    /// iteration) and reads the rows back.
    #[cfg(not(target_arch = "wasm32"))]
    pub fn sample(
        &self,
        g: &Generation,
        on_dno: impl FnMut(&crate::dno::IterationReport),
    ) -> Result<Sampled> {
        match &g.dno {
            None => {
                let rows =
                    self.sampler(g)?.finish().into_data().try_to_vec::<f32>().map_err(|e| {
                        crate::error::Error::invalid(format!("reading the sampled clip: {e:?}"))
                    })?;
                Ok(Sampled { rows, dno: None })
            }
            Some(config) => {
                let run = crate::dno::DnoRun::new(
                    self.bundle,
                    self.body,
                    &g.scene,
                    &g.prepared,
                    &g.options,
                    config.clone(),
                    self.device,
                )?;
                let refined = crate::dno::refine(run, on_dno)?;
                Ok(Sampled { rows: refined.rows.clone(), dno: Some(refined) })
            }
        }
    }

    /// Natively: samples and decodes a generation.
    #[cfg(not(target_arch = "wasm32"))]
    pub fn generate(&self, g: &Generation) -> Result<Generated> {
        let sampled = self.sample(g, |_| {})?;
        self.finish(g, sampled.rows)
    }
}

impl Generation {
    /// The motion file of a finished clip of this generation, with the request that made it.
    pub fn motion_file(&self, generated: &Generated) -> crate::motion_file::MotionFile {
        crate::motion_file::MotionFile {
            request: self.request.clone(),
            ..crate::motion_file::MotionFile::of(generated, &self.scene, self.options.seed)
        }
    }

    /// The same generation decoded differently (to measure what the decoder adds).
    pub fn with_decoding(mut self, decoding: Decoding) -> Self {
        self.prepared.decoding = decoding;
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generate::tests::tiny_bundle;

    /// The page's path (step the sampler, read the rows, finish) and the native one
    /// (`generate`) are the same generation, and its motion file carries the request.
    #[test]
    fn the_stepped_and_the_native_path_agree_and_the_motion_names_its_request() {
        let bundle = tiny_bundle(2.0);
        let body = crate::body::tests::shipped_body();
        let device = Device::flex();
        let generator = Generator::new(&bundle, &body, &device);
        let request = Request {
            prompt: "open the microwave".into(),
            object: "microwave".into(),
            windows: 2,
            steps: Some(3),
            seed: 7,
            ..Request::default()
        };
        let scene = request.scene(&body.skeleton.rest_pose(), &[]).unwrap();
        let generation = generator.prepare_request(&request, scene, &[0.1; 8]).unwrap();
        let native = generator.generate(&generation).unwrap();

        let mut sampler = generator.sampler(&generation).unwrap();
        let total = sampler.total_steps();
        let mut steps = 0;
        while sampler.step() {
            steps += 1;
        }
        assert_eq!(steps, total);
        let rows = sampler.finish().into_data().try_to_vec::<f32>().unwrap();
        let stepped = generator.finish(&generation, rows).unwrap();
        assert_eq!(native.sequence.poses, stepped.sequence.poses);
        assert_eq!(native.sequence.object_states, stepped.sequence.object_states);

        let motion = generation.motion_file(&native);
        assert_eq!(motion.request.as_ref(), Some(&request));
        assert_eq!(motion.seed, 7);
        // A scene built in code has no request to write.
        let bare = generator
            .prepare(generation.scene.clone(), &[0.1; 8], "", generation.options.clone())
            .unwrap();
        assert!(bare.motion_file(&native).request.is_none());
    }

    /// A decoding that stops at the network leaves the part as generated: the report keeps
    /// the network's states and no reach ran.
    #[test]
    fn with_decoding_reaches_the_decoder() {
        let bundle = tiny_bundle(2.0);
        let body = crate::body::tests::shipped_body();
        let device = Device::flex();
        let generator = Generator::new(&bundle, &body, &device);
        let request = Request {
            prompt: "open the drawer".into(),
            object: "drawer".into(),
            windows: 1,
            steps: Some(2),
            ..Request::default()
        };
        let scene = request.scene(&body.skeleton.rest_pose(), &[]).unwrap();
        let g = generator.prepare_request(&request, scene, &[0.1; 8]).unwrap();
        let full = generator.generate(&g).unwrap();
        assert!(full.decoding.reach.is_some());
        let raw = generator.generate(&g.with_decoding(Decoding::Network)).unwrap();
        assert!(raw.decoding.reach.is_none());
        assert_eq!(raw.sequence.object_states, raw.decoding.network_states);
    }
}
