//! From a prompt embedding, an object and a start pose to a motion clip — the one generation path
//! the CLI and the browser share (`generator::Generator` runs these steps in order). The DDIM
//! loop runs on device tensors only (no readback); the caller reads the result (asynchronously
//! on the web) and hands the rows to [`finish`].
//!
//! Conditioning: the start pose is the known first frame of the first window (prefix
//! inpainting); a long clip chains windows, each knowing the last `chain_overlap` frames of the
//! one before. The locomotion mask of every step comes from the previous step's x̂0 locomotion
//! channel — the model predicts where it is far from the object.
//!
//! One job per file, in the order a generation meets them:
//!
//! ```text
//! scene.rs          Scene (object, state, start pose) and SampleOptions
//! start_pose.rs     the start-pose JSON layout, reading and writing it
//! conditioning.rs   prepare(): the scene as model inputs; window noise; the locomotion mask
//! sampler.rs        WindowSampler / ClipSampler: DDIM over one window, over a chain of windows
//! finish.rs         finish(): rows → 30 fps clip, with the decoder's steps and their report
//! ```
//!
//! The motion file (`crate::motion_file`) and the clip transfer (`crate::clip_transfer`) sit
//! above `request`, whose request they carry.
//!
//! Every item is re-exported here, so paths such as `generate::prepare` do not name the file.
mod conditioning;
mod finish;
mod sampler;
mod scene;
mod start_pose;
pub use crate::decoding::Decoding;
pub use conditioning::*;
pub use finish::*;
pub use sampler::*;
pub use scene::*;
pub use start_pose::*;

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use burn::tensor::{Device, Tensor, TensorData};
    use glam::Vec3;

    use crate::data::sequence::ObjectSpec;
    use crate::diffusion::DiffusionConfig;
    use crate::diffusion::{Ddim, NoiseSchedule};
    use crate::model::bundle::ModelBundle;
    use crate::model::bundle::ModelConfig;
    use crate::model::config::OBJECT_GEOMETRY_DIM;
    use crate::model::denoiser::tests::tiny_config;
    use crate::model::denoiser::DenoiserInput;
    use crate::model::motion_features::MotionStats;
    use crate::object::{CatalogParams, ObjectCategory, Placement};
    use crate::skeleton::Skeleton;

    pub(crate) fn tiny_bundle(guidance: f32) -> ModelBundle {
        let device = Device::flex();
        let c = tiny_config();
        let w = c.layout().width();
        let config = ModelConfig::new(
            c.clone(),
            DiffusionConfig {
                train_steps: 100,
                sample_steps: 8,
                guidance_scale: guidance,
                ..Default::default()
            },
        );
        ModelBundle {
            config,
            stats: MotionStats { mean: vec![0.0; w], std: vec![1.0; w], frames: 1 },
            denoiser: c.init(&device),
        }
    }

    pub(crate) fn scene(skeleton: &Skeleton) -> Scene {
        let cat = ObjectCategory::Microwave;
        let spec = ObjectSpec::catalog(cat, CatalogParams::default_for(cat));
        let object = spec
            .build_catalog(Placement { position_xz: [0.5, -1.0], yaw_rad: 0.3, scale: 1.0 })
            .unwrap();
        let start = place_facing(&skeleton.rest_pose(), &object, 1.5, 0.2);
        Scene { object: Some((spec, object)), initial_state: 0.0, start_pose: start }
    }

    fn rows(b: &ModelBundle, p: &Prepared, o: &SampleOptions) -> Vec<f32> {
        sample_clip(b, p, o, &Device::flex()).unwrap().into_data().try_to_vec::<f32>().unwrap()
    }

    /// The arrival guess against walking it out: step a point from the start root towards the
    /// box's nearest floor point at the arrival pace, one model frame at a time, until it is
    /// within the near distance. Without an object it changes nothing.
    #[test]
    fn the_arrival_mask_starts_where_a_walk_would_arrive() {
        let rig = crate::data::rig::tests::test_rig();
        let b = tiny_bundle(2.0);
        let s = scene(&rig.skeleton);
        let p = prepare(&b, &rig.skeleton, &s, &[0.1; 8]).unwrap();
        let (lo, hi) = p.object_box.unwrap();
        let r = b.config.denoiser.layout().root_translation;
        let root = |k: usize| {
            p.start_row[r.offset + k] * b.stats.std[r.offset + k] + b.stats.mean[r.offset + k]
        };
        let mut at = glam::Vec2::new(root(0), root(2));
        let nearest = glam::Vec2::new(at.x.clamp(lo.x, hi.x), at.y.clamp(lo.z, hi.z));
        let dir = (nearest - at).normalize();
        let step = crate::diffusion::ARRIVAL_SPEED_M_S / b.config.denoiser.fps;
        let mut frames = 0;
        while at.distance(nearest) > b.config.denoiser.near_object_m + 1e-4 {
            at += dir * step;
            frames += 1;
        }
        let onset = arrival_onset(&b, &p.start_row, (lo, hi));
        assert_eq!(onset, frames + INTERACTION_ONSET_FRAMES as usize);
        assert!(onset > INTERACTION_ONSET_FRAMES as usize, "the start is 1.5 m out");
        let start = SampleOptions { windows: 1, ..SampleOptions::from_bundle(&b, 4) };
        let arrival =
            SampleOptions { mask_init: crate::diffusion::MaskInit::Arrival, ..start.clone() };
        // (The tiny untrained network does not read the mask, so the two guesses are compared
        // on trained weights only: docs/training.md.)
        let free = Scene { object: None, ..s };
        let pf = prepare(&b, &rig.skeleton, &free, &[0.1; 8]).unwrap();
        assert_eq!(rows(&b, &pf, &start), rows(&b, &pf, &arrival));
        // Saved only when it is not the default.
        let json = serde_json::to_value(&b.config.diffusion).unwrap();
        assert!(json.get("mask_init").is_none());
        let parsed: DiffusionConfig = serde_json::from_value(serde_json::json!({
            "train_steps": 100, "sample_steps": 8, "guidance_scale": 2.0, "mask_init": "arrival"
        }))
        .unwrap();
        assert_eq!(parsed.mask_init, crate::diffusion::MaskInit::Arrival);
    }

    #[test]
    fn sampling_is_deterministic_keeps_the_start_and_chains() {
        let rig = crate::data::rig::tests::test_rig();
        let b = tiny_bundle(2.0);
        let s = scene(&rig.skeleton);
        let p = prepare(&b, &rig.skeleton, &s, &[0.1; 8]).unwrap();
        let mut o = SampleOptions::from_bundle(&b, 3);
        o.windows = 2;
        o.chain_overlap = 3;
        let a = rows(&b, &p, &o);
        assert_eq!(a, rows(&b, &p, &o), "same seed, same motion");
        let w = b.config.denoiser.layout().width();
        assert_eq!(a.len(), o.total_frames(12) * w);
        assert_eq!(o.total_frames(12), 21);
        // The known first frame is inpainted exactly.
        assert!(a[..w].iter().zip(&p.start_row).all(|(x, y)| (x - y).abs() < 1e-6));
        o.seed = 4;
        assert_ne!(a, rows(&b, &p, &o), "another seed, another motion");
        // Decoding gives a 30 fps sequence that starts at the start pose.
        let g = finish(&b, &s, &p, a, "open the microwave", 3).unwrap();
        assert_eq!(g.sequence.num_frames(), (21 - 1) * 2 + 1);
        assert_eq!(g.sequence.poses[0], s.start_pose);
        assert!(g.sequence.object_states.iter().all(|v| (0.0..=s
            .object
            .as_ref()
            .unwrap()
            .1
            .primary()
            .joint
            .limits
            .1)
            .contains(v)));
    }

    /// Guidance scale 1 is the conditional model alone: the same as running DDIM with the
    /// denoiser's conditional prediction by hand.
    #[test]
    fn guidance_one_equals_the_conditional_path() {
        let rig = crate::data::rig::tests::test_rig();
        let b = tiny_bundle(1.0);
        let s = scene(&rig.skeleton);
        let p = prepare(&b, &rig.skeleton, &s, &[0.2; 8]).unwrap();
        let o = SampleOptions { windows: 1, ..SampleOptions::from_bundle(&b, 9) };
        let got = rows(&b, &p, &o);
        // By hand: text kept, no unconditional branch, prefix inpainted.
        let device = Device::flex();
        let (t, w) = (12, b.config.denoiser.layout().width());
        let noise =
            Tensor::<3>::from_data(TensorData::new(window_noise(9, 0, t * w), [1, t, w]), &device);
        let schedule = NoiseSchedule::cosine(100);
        let ddim = Ddim::new(&schedule, 8);
        let mut known = vec![0.0f32; t * w];
        known[..w].copy_from_slice(&p.start_row);
        let known = Tensor::<3>::from_data(TensorData::new(known, [1, t, w]), &device);
        let mut km = vec![0.0f32; t];
        km[0] = 1.0;
        let km = Tensor::<3>::from_data(TensorData::new(km, [1, t, 1]), &device);
        let near = NearObject::new(&b, &p, &device).unwrap();
        let layout = b.config.denoiser.layout();
        let mut loco =
            (near.flags(known.clone().narrow(1, 0, 1), &layout).neg() + 1.0).expand([1, t, 1]);
        let by_hand = ddim.sample(noise, |x, step, _| {
            let out = b.denoiser.forward(DenoiserInput {
                noisy: x,
                steps: vec![step],
                known: known.clone(),
                known_mask: km.clone(),
                locomotion_mask: loco.clone(),
                text: Tensor::from_data(TensorData::new(vec![0.2f32; 8], [1, 8]), &device),
                text_keep: Tensor::ones([1, 1], &device),
                object_distances: Tensor::from_data(
                    TensorData::new(p.object_distances.clone(), [1, 16]),
                    &device,
                ),
                object_geometry: Tensor::from_data(
                    TensorData::new(p.geometry.to_vec(), [1, OBJECT_GEOMETRY_DIM]),
                    &device,
                ),
                has_object: Tensor::ones([1, 1], &device),
                history: Tensor::zeros([1, crate::model::clip_history::CLIP_HISTORY_DIM], &device),
                dropout: None,
            });
            let x0 = out * (km.clone().neg() + 1.0).expand([1, t, w])
                + known.clone() * km.clone().expand([1, t, w]);
            loco = locomotion_mask_from(near.flags(x0.clone(), &layout));
            x0
        });
        let want = by_hand.into_data().try_to_vec::<f32>().unwrap();
        let d = got.iter().zip(&want).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
        assert!(d < 1e-5, "{d}");
        // And guidance ≠ 1 changes the result.
        let g2 = SampleOptions { guidance_scale: 3.0, ..o };
        assert_ne!(got, rows(&b, &p, &g2));
    }

    /// Stepping a clip one DDIM step at a time counts every step of every window and ends in
    /// exactly the motion `sample_clip` gives.
    #[test]
    fn stepping_reports_progress_and_equals_sampling() {
        let rig = crate::data::rig::tests::test_rig();
        let b = tiny_bundle(2.0);
        let s = scene(&rig.skeleton);
        let p = prepare(&b, &rig.skeleton, &s, &[0.1; 8]).unwrap();
        let o = SampleOptions { windows: 3, chain_overlap: 3, ..SampleOptions::from_bundle(&b, 7) };
        let mut sampler =
            ClipSampler::new(&b, &p, clip_noise(&b, &o, &Device::flex()), &o).unwrap();
        assert_eq!(sampler.total_steps(), 3 * 8);
        let mut seen = Vec::new();
        while sampler.step() {
            seen.push(sampler.steps_done());
        }
        assert_eq!(seen, (1..=24).collect::<Vec<_>>());
        assert!(!sampler.step(), "stays done");
        let stepped = sampler.finish().into_data().try_to_vec::<f32>().unwrap();
        assert_eq!(stepped, rows(&b, &p, &o));
    }

    /// The denoising snapshots against stepping by hand: window 0's part of snapshot k is the
    /// x̂0 a sampler shows after k steps; window 1's is the x̂0 after the first window and k more
    /// steps (chained onto the finished window 0). The last snapshot is the clip, and the
    /// snapshots differ from one another.
    #[test]
    fn denoising_snapshots_are_each_windows_x0_after_that_step() {
        assert_eq!(denoising_snapshot_steps(20, 6), vec![1, 2, 3, 6, 11, 20]);
        assert_eq!(denoising_snapshot_steps(3, 6), vec![1, 2, 3]);
        assert_eq!(denoising_snapshot_steps(1, 6), vec![1]);
        assert!(denoising_snapshot_steps(0, 6).is_empty());
        let rig = crate::data::rig::tests::test_rig();
        let b = tiny_bundle(2.0);
        let s = scene(&rig.skeleton);
        let p = prepare(&b, &rig.skeleton, &s, &[0.1; 8]).unwrap();
        let o = SampleOptions { windows: 2, chain_overlap: 3, ..SampleOptions::from_bundle(&b, 7) };
        let noise = || clip_noise(&b, &o, &Device::flex());
        let sampler =
            ClipSampler::new(&b, &p, noise(), &o).unwrap().keep_x0_after(&[9, 5, 2, 0, 8]);
        assert_eq!(sampler.steps_per_window(), 8);
        let (clip, snaps) = sampler.finish_with_snapshots();
        let vec = |t: Tensor<3>| t.into_data().try_to_vec::<f32>().unwrap();
        assert_eq!(snaps.iter().map(|s| s.step).collect::<Vec<_>>(), vec![2, 5, 8]);
        assert_eq!(vec(snaps[2].rows.clone()), vec(clip.clone()), "the last one is the clip");
        let t = b.config.denoiser.window_frames;
        let [_, frames, w] = clip.dims();
        for snap in &snaps {
            assert_eq!(snap.rows.dims(), [1, frames, w]);
            let mut by_hand = ClipSampler::new(&b, &p, noise(), &o).unwrap();
            for _ in 0..snap.step {
                by_hand.step();
            }
            let first = vec(by_hand.latest().unwrap());
            while by_hand.steps_done() < 8 + snap.step {
                by_hand.step();
            }
            let second = vec(by_hand.latest().unwrap().narrow(1, 3, t - 3));
            let got = vec(snap.rows.clone());
            assert_eq!(got[..t * w], first[..], "window 0 after step {}", snap.step);
            assert_eq!(got[t * w..], second[..], "window 1 after step {}", snap.step);
        }
        assert_ne!(vec(snaps[0].rows.clone()), vec(snaps[1].rows.clone()));
        // Keeping nothing is the plain clip.
        let plain = ClipSampler::new(&b, &p, noise(), &o).unwrap().finish_with_snapshots();
        assert!(plain.1.is_empty());
        assert_eq!(vec(plain.0), vec(clip));
    }

    #[test]
    fn locomotion_mask_is_monotone() {
        let device = Device::flex();
        // far, near, far, near, near, near, far, near
        let near = Tensor::<3>::from_data(
            TensorData::new(vec![0.0f32, 1.0, 0.0, 1.0, 1.0, 1.0, 0.0, 1.0], [1, 8, 1]),
            &device,
        );
        let m = locomotion_mask_from(near).into_data().try_to_vec::<f32>().unwrap();
        assert_eq!(m, vec![1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0]);
    }

    /// The geometric near-object flags agree with a brute-force box distance on the decoded
    /// root and effectors, at the distance the bundle's config names (the paper's for bundles
    /// made before the setting, the new corpora's since).
    #[test]
    fn near_object_matches_brute_force() {
        near_object_matches_brute_force_at(crate::data::labels::PAPER_NEAR_OBJECT_M);
        near_object_matches_brute_force_at(crate::data::labels::DEFAULT_NEAR_OBJECT_M);
    }

    fn near_object_matches_brute_force_at(near_object_m: f32) {
        let rig = crate::data::rig::tests::test_rig();
        let mut b = tiny_bundle(1.0);
        b.config.denoiser.near_object_m = near_object_m;
        let w = b.config.denoiser.layout().width();
        b.stats = MotionStats {
            mean: (0..w).map(|i| (i % 7) as f32 * 0.1).collect(),
            std: (0..w).map(|i| 0.5 + (i % 3) as f32 * 0.25).collect(),
            frames: 1,
        };
        let s = scene(&rig.skeleton);
        let p = prepare(&b, &rig.skeleton, &s, &[0.1; 8]).unwrap();
        let (lo, hi) = p.object_box.unwrap();
        let device = Device::flex();
        let t = 6;
        let mut xs =
            Tensor::<3>::random([1, t, w], burn::tensor::Distribution::Normal(0.0, 2.0), &device)
                .into_data()
                .try_to_vec::<f32>()
                .unwrap();
        // Frame 0: root at the box centre; frame 1: a fingertip 0.4 m in front of the box.
        let l0 = b.config.denoiser.layout();
        let centre = (lo + hi) * 0.5;
        let front = Vec3::new(centre.x, centre.y, hi.z + 0.4);
        for k in 0..3 {
            let c = l0.root_translation.offset + k;
            xs[c] = (centre[k] - b.stats.mean[c]) / b.stats.std[c];
            let c = w + l0.effectors.offset + 3 * 5 + k;
            xs[c] = (front[k] - b.stats.mean[c - w]) / b.stats.std[c - w];
        }
        let x = Tensor::<3>::from_data(TensorData::new(xs, [1, t, w]), &device);
        let got = NearObject::new(&b, &p, &device)
            .unwrap()
            .flags(x.clone(), &b.config.denoiser.layout())
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        assert_eq!((got[0], got[1]), (1.0, 1.0), "{got:?}");
        let mut raw = x.into_data().try_to_vec::<f32>().unwrap();
        b.stats.denormalize(&mut raw);
        let l = b.config.denoiser.layout();
        for f in 0..t {
            let row = &raw[f * w..(f + 1) * w];
            let mut pts = vec![Vec3::from_slice(&row[l.root_translation.range()])];
            pts.extend(row[l.effectors.range()].chunks(3).map(Vec3::from_slice));
            let d = pts
                .iter()
                .map(|q| {
                    (lo - *q)
                        .max(Vec3::ZERO)
                        .length()
                        .max((*q - hi).max(Vec3::ZERO).length())
                        .max(((lo - *q).max(Vec3::ZERO) + (*q - hi).max(Vec3::ZERO)).length())
                })
                .fold(f32::MAX, f32::min);
            assert_eq!(
                got[f],
                if d < near_object_m { 1.0 } else { 0.0 },
                "frame {f}: distance {d}"
            );
        }
    }

    #[test]
    fn bad_requests_are_errors() {
        let rig = crate::data::rig::tests::test_rig();
        let b = tiny_bundle(1.0);
        let mut s = scene(&rig.skeleton);
        assert!(prepare(&b, &rig.skeleton, &s, &[0.1; 7])
            .unwrap_err()
            .to_string()
            .contains("text embedding"));
        assert!(prepare(&b, &rig.skeleton, &s, &[f32::NAN; 8]).is_err());
        s.initial_state = 5.0;
        assert!(prepare(&b, &rig.skeleton, &s, &[0.1; 8])
            .unwrap_err()
            .to_string()
            .contains("outside"));
        s.initial_state = 0.0;
        s.start_pose.root_translation.x = f32::NAN;
        assert!(prepare(&b, &rig.skeleton, &s, &[0.1; 8])
            .unwrap_err()
            .to_string()
            .contains("start pose"));
        let s = scene(&rig.skeleton);
        let p = prepare(&b, &rig.skeleton, &s, &[0.1; 8]).unwrap();
        let o = SampleOptions { windows: 0, ..SampleOptions::from_bundle(&b, 0) };
        assert!(sample_clip(&b, &p, &o, &Device::flex()).is_err());
        let o = SampleOptions { sample_steps: 0, ..SampleOptions::from_bundle(&b, 0) };
        assert!(sample_clip(&b, &p, &o, &Device::flex()).is_err());
        assert!(finish(&b, &s, &p, vec![f32::NAN; b.config.denoiser.layout().width()], "x", 0)
            .unwrap_err()
            .to_string()
            .contains("non-finite"));
        assert!(read_start_pose(br#"{"root_translation":[0,0,0],"rotations_6d":[1,0]}"#, "p.json")
            .unwrap_err()
            .to_string()
            .contains("p.json"));
        let back =
            read_start_pose(start_pose_json(&s.start_pose).to_string().as_bytes(), "p").unwrap();
        assert!(back.root_translation.distance(s.start_pose.root_translation) < 1e-6);
    }
}
