//! The DDIM loop over one window ([`WindowSampler`]) and over a chain of windows
//! ([`ClipSampler`]): device tensors only, no read-back, so the page's WebGPU path stays
//! asynchronous. The update itself is `diffusion::ddim_update`, shared with `diffusion::Ddim`.
use burn::tensor::{Device, Tensor, TensorData};

use super::conditioning::{
    arrival_onset, locomotion_mask_from, window_noise, NearObject, Prepared,
};
use super::scene::SampleOptions;
use crate::diffusion::{Ddim, NoiseSchedule};
use crate::error::{Error, Result};
use crate::model::bundle::ModelBundle;
use crate::model::config::OBJECT_GEOMETRY_DIM;
use crate::model::denoiser::DenoiserInput;

/// One window's denoising, a DDIM step per [`WindowSampler::step`]: the conditions that stay
/// the same at every step are built once (with the unconditional copy when guided); the
/// locomotion mask follows each step's x̂0. Works on any device, autodiff included (DNO
/// differentiates through it).
pub struct WindowSampler<'a> {
    bundle: &'a ModelBundle,
    layout: crate::model::layout::MotionLayout,
    timesteps: Vec<usize>,
    alpha_bar: Vec<f64>,
    guidance: f32,
    guided: bool,
    near: Option<NearObject>,
    loco: Tensor<3>,
    text: Tensor<2>,
    od: Tensor<2>,
    geom: Tensor<2>,
    has: Tensor<2>,
    history: Tensor<2>,
    keep: Tensor<2>,
    known_in: Tensor<3>,
    known_mask_in: Tensor<3>,
    inv_known: Tensor<3>,
    known_part: Tensor<3>,
    /// x_t before the next step.
    x: Tensor<3>,
    /// DDIM steps done.
    done: usize,
    /// The last x̂0 (the result once every step is done).
    x0: Option<Tensor<3>>,
}

impl<'a> WindowSampler<'a> {
    /// `prefix`: the known first frames `[1, P, W]` (normalised); `noise`: x_T `[1, T, W]`;
    /// `history`: the clip so far `[1, CLIP_HISTORY_DIM]` (`model::clip_history`).
    pub fn new(
        bundle: &'a ModelBundle,
        prepared: &Prepared,
        prefix: Tensor<3>,
        noise: Tensor<3>,
        history: Tensor<2>,
        options: &SampleOptions,
    ) -> Self {
        let cfg = &bundle.config;
        let d = &cfg.denoiser;
        let device = noise.device();
        let [_, t, w] = noise.dims();
        let p = prefix.dims()[1];
        let known = Tensor::cat(vec![prefix.clone(), Tensor::zeros([1, t - p, w], &device)], 1);
        let mut km = vec![0.0f32; t];
        km[..p].iter_mut().for_each(|v| *v = 1.0);
        let known_mask = Tensor::<3>::from_data(TensorData::new(km, [1, t, 1]), &device);
        let layout = d.layout();
        let near = NearObject::new(bundle, prepared, &device);
        // Before the first prediction every frame takes the start's mask (the last known frame's),
        // or, for the window that knows only the scene's start, the arrival guess.
        let arrival = match (options.mask_init, &prepared.object_box) {
            (crate::diffusion::MaskInit::Arrival, Some(object_box)) if p == 1 => {
                Some(arrival_onset(bundle, &prepared.start_row, *object_box))
            }
            _ => None,
        };
        let loco = match (&near, arrival) {
            (Some(_), Some(onset)) => {
                let v: Vec<f32> = (0..t).map(|f| if f < onset { 1.0 } else { 0.0 }).collect();
                Tensor::<3>::from_data(TensorData::new(v, [1, t, 1]), &device)
            }
            (Some(n), None) => {
                (n.flags(prefix.clone().narrow(1, p - 1, 1), &layout).neg() + 1.0).expand([1, t, 1])
            }
            (None, _) => Tensor::ones([1, t, 1], &device),
        };
        let guided = (options.guidance_scale - 1.0).abs() > 1e-6;
        let rep = |v: Tensor<3>| if guided { Tensor::cat(vec![v.clone(), v], 0) } else { v };
        let rep2 = |v: Tensor<2>| if guided { Tensor::cat(vec![v.clone(), v], 0) } else { v };
        let schedule = NoiseSchedule::cosine(cfg.diffusion.train_steps);
        let timesteps = Ddim::new(&schedule, options.sample_steps).timesteps;
        Self {
            bundle,
            layout,
            timesteps,
            alpha_bar: schedule.alpha_bar.clone(),
            guidance: options.guidance_scale,
            guided,
            near,
            loco,
            text: rep2(Tensor::<2>::from_data(
                TensorData::new(prepared.text.clone(), [1, d.text_dim]),
                &device,
            )),
            od: rep2(Tensor::<2>::from_data(
                TensorData::new(prepared.object_distances.clone(), [1, d.object_shape_dim()]),
                &device,
            )),
            geom: rep2(Tensor::<2>::from_data(
                TensorData::new(prepared.geometry.to_vec(), [1, OBJECT_GEOMETRY_DIM]),
                &device,
            )),
            has: rep2(Tensor::<2>::from_data(
                TensorData::new(vec![if prepared.has_object { 1.0f32 } else { 0.0 }], [1, 1]),
                &device,
            )),
            history: rep2(history),
            keep: if guided {
                Tensor::<2>::from_data(TensorData::new(vec![1.0f32, 0.0], [2, 1]), &device)
            } else {
                Tensor::ones([1, 1], &device)
            },
            known_in: rep(known.clone()),
            known_mask_in: rep(known_mask.clone()),
            inv_known: (known_mask.clone().neg() + 1.0).expand([1, t, w]),
            known_part: known * known_mask.expand([1, t, w]),
            x: noise,
            done: 0,
            x0: None,
        }
    }

    pub fn total_steps(&self) -> usize {
        self.timesteps.len()
    }

    pub fn is_done(&self) -> bool {
        self.done >= self.timesteps.len()
    }

    /// One DDIM step (η = 0, as [`Ddim::sample`]); false once every step is done.
    pub fn step(&mut self) -> bool {
        if self.is_done() {
            return false;
        }
        let i = self.done;
        let t = self.timesteps[i];
        let rep = |v: Tensor<3>, guided: bool| {
            if guided {
                Tensor::cat(vec![v.clone(), v], 0)
            } else {
                v
            }
        };
        let input = DenoiserInput {
            noisy: rep(self.x.clone(), self.guided),
            steps: vec![t; if self.guided { 2 } else { 1 }],
            known: self.known_in.clone(),
            known_mask: self.known_mask_in.clone(),
            locomotion_mask: rep(self.loco.clone(), self.guided),
            text: self.text.clone(),
            text_keep: self.keep.clone(),
            object_distances: self.od.clone(),
            object_geometry: self.geom.clone(),
            has_object: self.has.clone(),
            history: self.history.clone(),
            dropout: None,
        };
        let out =
            self.bundle.denoiser.forward_split(input, crate::model::denoiser::inference_threads());
        let x0 = if self.guided {
            let c = out.clone().narrow(0, 0, 1);
            let u = out.narrow(0, 1, 1);
            u.clone() + (c - u) * self.guidance
        } else {
            out
        };
        let x0 = x0 * self.inv_known.clone() + self.known_part.clone();
        let [_, frames, _] = x0.dims();
        self.loco = match &self.near {
            Some(n) => locomotion_mask_from(n.flags(x0.clone(), &self.layout)),
            None => Tensor::ones([1, frames, 1], &x0.device()),
        };
        if i + 1 < self.timesteps.len() {
            // x_{t_next} from x_t and x̂0 (DDIM, η = 0).
            let (ab, ab_next) = (self.alpha_bar[t], self.alpha_bar[self.timesteps[i + 1]]);
            self.x = crate::diffusion::ddim::ddim_update(self.x.clone(), x0.clone(), ab, ab_next);
        }
        self.x0 = Some(x0);
        self.done += 1;
        true
    }

    /// x̂0 after the last step (runs the remaining steps first).
    pub fn finish(mut self) -> Tensor<3> {
        while self.step() {}
        self.x0.expect("at least one DDIM step")
    }
}

/// x_T of every window of a clip, `[1, T, W]` each, from the seed (host-side, see
/// [`window_noise`]).
pub fn clip_noise(
    bundle: &ModelBundle,
    options: &SampleOptions,
    device: &Device,
) -> Vec<Tensor<3>> {
    let d = &bundle.config.denoiser;
    let (t, w) = (d.window_frames, d.layout().width());
    (0..options.windows)
        .map(|win| {
            Tensor::<3>::from_data(
                TensorData::new(window_noise(options.seed, win, t * w), [1, t, w]),
                device,
            )
        })
        .collect()
}

/// The whole clip: chained windows. Returns normalised rows `[1, F, W]` on `device`.
pub fn sample_clip(
    bundle: &ModelBundle,
    prepared: &Prepared,
    options: &SampleOptions,
    device: &Device,
) -> Result<Tensor<3>> {
    options.validate(bundle)?;
    sample_clip_from_noise(bundle, prepared, clip_noise(bundle, options, device), options)
}

/// The whole clip from given x_T per window (`options.windows` tensors `[1, T, W]`, on the
/// device the bundle lives on). Differentiable w.r.t. the noise on an autodiff device: DNO
/// optimises the noise through this function, then regenerates the clip with it.
pub fn sample_clip_from_noise(
    bundle: &ModelBundle,
    prepared: &Prepared,
    noise: Vec<Tensor<3>>,
    options: &SampleOptions,
) -> Result<Tensor<3>> {
    Ok(ClipSampler::new(bundle, prepared, noise, options)?.finish())
}

/// The whole clip's x̂0 after one DDIM step of every window (`[1, F, W]` normalised rows): what
/// the page's denoising scrubber shows. Window `w` of it is window `w`'s x̂0 after `step` of its
/// steps, each window chained onto the *final* previous one (as it was sampled), so the last
/// snapshot is the clip itself.
#[derive(Clone, Debug)]
pub struct DenoisingSnapshot {
    /// DDIM steps of each window done (1-based).
    pub step: usize,
    pub rows: Tensor<3>,
}

/// Which of a window's `steps` DDIM steps a denoising scrubber keeps, about `count` of them,
/// spaced geometrically (1, 2, 3, 6, 11, 20 for 20 steps): x̂0 changes most in the first steps.
/// Always ends at `steps`, so the last one is the finished clip.
pub fn denoising_snapshot_steps(steps: usize, count: usize) -> Vec<usize> {
    if steps == 0 || count == 0 {
        return Vec::new();
    }
    let n = count.min(steps);
    let mut out: Vec<usize> = (0..n)
        .map(|i| {
            let f = if n == 1 { 1.0 } else { i as f64 / (n - 1) as f64 };
            ((steps as f64).powf(f).round() as usize).clamp(1, steps)
        })
        .collect();
    out.dedup();
    if out.last() != Some(&steps) {
        out.push(steps);
    }
    out
}

/// A clip's chained windows, one DDIM step per [`ClipSampler::step`], so that the page can
/// report "step k of N" and yield between steps. Running it to the end is
/// [`sample_clip_from_noise`].
pub struct ClipSampler<'a> {
    bundle: &'a ModelBundle,
    prepared: &'a Prepared,
    options: SampleOptions,
    noise: std::vec::IntoIter<Tensor<3>>,
    current: Option<WindowSampler<'a>>,
    prefix: Tensor<3>,
    pieces: Vec<Tensor<3>>,
    windows_done: usize,
    steps_per_window: usize,
    /// The DDIM steps (of each window) after which x̂0 is kept ([`Self::keep_x0_after`]).
    keep_steps: Vec<usize>,
    /// The current window's kept x̂0, one per step of `keep_steps` reached.
    window_snaps: Vec<Tensor<3>>,
    /// Per kept step, the clip's pieces so far (cut like `pieces`).
    snap_pieces: Vec<Vec<Tensor<3>>>,
}

impl<'a> ClipSampler<'a> {
    pub fn new(
        bundle: &'a ModelBundle,
        prepared: &'a Prepared,
        noise: Vec<Tensor<3>>,
        options: &SampleOptions,
    ) -> Result<Self> {
        options.validate(bundle)?;
        let d = &bundle.config.denoiser;
        let (t, w) = (d.window_frames, d.layout().width());
        if noise.len() != options.windows || noise.iter().any(|n| n.dims() != [1, t, w]) {
            return Err(Error::invalid(format!(
                "clip noise: need {} windows of [1, {t}, {w}], got {:?}",
                options.windows,
                noise.iter().map(|n| n.dims()).collect::<Vec<_>>()
            )));
        }
        let device = noise[0].device();
        let prefix =
            Tensor::<3>::from_data(TensorData::new(prepared.start_row.clone(), [1, 1, w]), &device);
        let steps_per_window = crate::diffusion::ddim_timesteps(
            bundle.config.diffusion.train_steps,
            options.sample_steps,
        )
        .len();
        Ok(Self {
            bundle,
            prepared,
            options: options.clone(),
            noise: noise.into_iter(),
            current: None,
            prefix,
            pieces: Vec::new(),
            windows_done: 0,
            steps_per_window,
            keep_steps: Vec::new(),
            window_snaps: Vec::new(),
            snap_pieces: Vec::new(),
        })
    }

    /// Also keeps the whole clip's x̂0 after each of `steps` (DDIM steps of every window,
    /// 1-based; those past the window's steps are dropped), for
    /// [`Self::finish_with_snapshots`]. The tensors stay on the device: nothing is read back.
    pub fn keep_x0_after(mut self, steps: &[usize]) -> Self {
        let mut keep: Vec<usize> =
            steps.iter().copied().filter(|&s| s >= 1 && s <= self.steps_per_window).collect();
        keep.sort_unstable();
        keep.dedup();
        self.snap_pieces = vec![Vec::new(); keep.len()];
        self.keep_steps = keep;
        self
    }

    /// The DDIM steps per window.
    pub fn steps_per_window(&self) -> usize {
        self.steps_per_window
    }

    /// DDIM steps of the whole clip (windows × steps per window).
    pub fn total_steps(&self) -> usize {
        self.options.windows * self.steps_per_window
    }

    pub fn steps_done(&self) -> usize {
        self.windows_done * self.steps_per_window + self.current.as_ref().map_or(0, |c| c.done)
    }

    /// One DDIM step of the current window (starting the next window when one ends); false
    /// once the whole clip is sampled.
    pub fn step(&mut self) -> bool {
        loop {
            if let Some(win) = &mut self.current {
                if win.step() {
                    if self.keep_steps.contains(&win.done) {
                        if let Some(x0) = &win.x0 {
                            self.window_snaps.push(x0.clone());
                        }
                    }
                    return true;
                }
                let x0 = self.current.take().expect("just checked").finish();
                let t = self.bundle.config.denoiser.window_frames;
                let p = self.prefix.dims()[1];
                let first = self.windows_done == 0;
                let cut = |x: Tensor<3>| if first { x } else { x.narrow(1, p, t - p) };
                for (pieces, snap) in self.snap_pieces.iter_mut().zip(self.window_snaps.drain(..)) {
                    pieces.push(cut(snap));
                }
                self.pieces.push(cut(x0.clone()));
                self.prefix =
                    x0.narrow(1, t - self.options.chain_overlap, self.options.chain_overlap);
                self.windows_done += 1;
            }
            match self.noise.next() {
                Some(z) => {
                    let history = self.history();
                    self.current = Some(WindowSampler::new(
                        self.bundle,
                        self.prepared,
                        self.prefix.clone(),
                        z,
                        history,
                        &self.options,
                    ))
                }
                None => return false,
            }
        }
    }

    /// The next window's clip history (`model::clip_history`): the part's start and its peak
    /// over the clip's frames up to the window's first, and the time to it. On the device: the
    /// windows so far are never read back.
    fn history(&self) -> Tensor<2> {
        use crate::model::clip_history::{history_tensor, peak_fraction_tensor, since_peak_tensor};
        let device = self.prefix.device();
        let start = self.prepared.start_fraction;
        let frames: usize = self.pieces.iter().map(|p| p.dims()[1]).sum();
        // The next window's first frame is the first of the prefix it is given.
        let first = frames.saturating_sub(self.prefix.dims()[1]);
        let fps = self.bundle.config.denoiser.fps;
        let host = |v: f32| Tensor::<2>::from_data(TensorData::new(vec![v], [1, 1]), &device);
        let (peak, since) = match (self.prepared.part_limits, self.pieces.is_empty()) {
            (Some(limits), false) => {
                let layout = self.bundle.config.denoiser.layout();
                let c = layout.object_state.offset;
                let stats = (self.bundle.stats.mean[c], self.bundle.stats.std[c]);
                let rows = Tensor::cat(self.pieces.clone(), 1).narrow(1, 0, first + 1);
                let peak = peak_fraction_tensor(rows.clone(), c, stats, limits, start);
                let since = since_peak_tensor(rows, c, stats, limits, peak.clone(), first, fps);
                (peak, since)
            }
            _ => (host(start), host(0.0)),
        };
        history_tensor(start, peak, first as f32 / fps, since)
    }

    /// The current window's latest x̂0 (`[1, T, W]`), if a step has run: the page reads one
    /// value of it after each step, so "step k of N" means the GPU has finished step k.
    pub fn latest(&self) -> Option<Tensor<3>> {
        self.current.as_ref().and_then(|c| c.x0.clone()).or_else(|| self.pieces.last().cloned())
    }

    /// The clip, normalised rows `[1, F, W]` (runs the remaining steps first).
    pub fn finish(mut self) -> Tensor<3> {
        while self.step() {}
        Tensor::cat(self.pieces, 1)
    }

    /// The clip ([`Self::finish`]) and its x̂0 after each step [`Self::keep_x0_after`] named, in
    /// step order; the snapshot of the last step is the clip.
    pub fn finish_with_snapshots(mut self) -> (Tensor<3>, Vec<DenoisingSnapshot>) {
        while self.step() {}
        let snapshots = self
            .keep_steps
            .iter()
            .zip(self.snap_pieces)
            .map(|(&step, pieces)| DenoisingSnapshot { step, rows: Tensor::cat(pieces, 1) })
            .collect();
        (Tensor::cat(self.pieces, 1), snapshots)
    }
}
