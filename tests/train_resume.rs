//! Training resumes exactly: stopping at a checkpoint and continuing gives the same losses and
//! the same network as one uninterrupted run; splitting the batch over another number of
//! threads changes them by float rounding only. Its own test binary because the initial weights
//! come from the tensor backend's process-wide RNG, which the trainer seeds; tests running
//! beside it in the library's harness would draw from it too.
mod common;

use std::path::{Path, PathBuf};

use burn::tensor::Device;
use giraf::rng::SplitMix64;
use giraf::train::{train, ModelShape, TrainConfig, TrainHistory, TrainOptions};

fn fake_embed(texts: &[String]) -> giraf::Result<Vec<Vec<f32>>> {
    Ok(texts
        .iter()
        .map(|t| {
            let mut rng = SplitMix64::new(
                t.bytes().fold(7u64, |h, b| h.wrapping_mul(31).wrapping_add(b as u64)),
            );
            (0..384).map(|_| rng.normal() * 0.05).collect()
        })
        .collect())
}

fn corpus(dir: &Path) {
    let bytes = std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/body.glb")).unwrap();
    let body = giraf::body::Body::from_glb(&bytes, "assets/body.glb").unwrap();
    let cfg = giraf::data::corpus::CorpusConfig {
        sequences: 12,
        seed: 5,
        threads: 2,
        shard_sequences: 6,
        bps: giraf::features::bps::BpsConfig { num_points: 64, ..Default::default() },
        ..Default::default()
    };
    giraf::data::corpus::synthesize_corpus(&body.skeleton, dir, &cfg, &mut |_, _| {}).unwrap();
}

fn run_threads(
    cfg: &TrainConfig,
    data: &Path,
    out: &Path,
    stop_at: Option<usize>,
    threads: usize,
) -> giraf::Result<TrainHistory> {
    let mut embed = fake_embed;
    let mut log = |_: &str| {};
    train(
        cfg,
        TrainOptions {
            data_dir: data.to_path_buf(),
            out: out.to_path_buf(),
            stop_at,
            time_limit_secs: None,
            embed: &mut embed,
            log: &mut log,
            device: Device::flex(),
            threads,
        },
    )
}

fn run(
    cfg: &TrainConfig,
    data: &Path,
    out: &Path,
    stop_at: Option<usize>,
) -> giraf::Result<TrainHistory> {
    run_threads(cfg, data, out, stop_at, 2)
}

#[test]
fn resume_is_exact() {
    let data: PathBuf = std::env::temp_dir().join(format!("giraf-resume-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&data);
    corpus(&data);
    let cfg = TrainConfig {
        data: data.display().to_string(),
        model: ModelShape {
            d_model: 32,
            n_layers: 2,
            n_heads: 4,
            d_ff: 64,
            dropout: 0.1,
            window_frames: 16,
            fps: 15.0,
            max_prefix_frames: 4,
            bps_motion_points: 8,
            text_dropout: 0.1,
            locomotion_embedding: Default::default(),
            conditioning: Default::default(),
            hand_goal: false,
            output_smoothing: Default::default(),
            clip_history: false,
            clip_history_gain: 1.0,
            clip_history_since_peak: false,
            intent: false,
            text_film: false,
            path_intent: false,
        },
        diffusion: giraf::diffusion::DiffusionConfig {
            train_steps: 100,
            sample_steps: 10,
            guidance_scale: 1.0,
            ..Default::default()
        },
        batch_size: 4,
        steps: 8,
        warmup_steps: 2,
        lr_max: 1e-3,
        lr_min: 1e-4,
        val_every: 4,
        val_batches: 2,
        checkpoint_every: 3,
        log_every: 2,
        ..TrainConfig::default()
    };
    let (a, b) = (data.join("run-a"), data.join("run-b"));
    let ha = run(&cfg, &data, &a, None).unwrap();
    assert_eq!(run(&cfg, &data, &b, Some(3)).unwrap().step, 3);
    let hb = run(&cfg, &data, &b, None).unwrap();
    assert_eq!(ha.step, 8);
    assert_eq!(ha.train_loss, hb.train_loss);
    assert_eq!(ha.val_loss, hb.val_loss);
    // One thread instead of two: the same batches, masks and objective, summed in another order.
    let hc = run_threads(&cfg, &data, &data.join("run-c"), None, 1).unwrap();
    for ((s, x), (_, y)) in ha.train_loss.iter().zip(&hc.train_loss) {
        assert!((x - y).abs() <= 1e-4 * x.abs(), "step {s}: loss {x} with 2 threads, {y} with 1");
    }
    // Same weights: the burnpack bytes also hold parameter ids, which differ per run, so compare
    // the networks' outputs bit for bit.
    let device = Device::flex();
    let ma = giraf::model::ModelBundle::load_dir(&a, &device).unwrap();
    let mb = giraf::model::ModelBundle::load_dir(&b, &device).unwrap();
    let input = common::random_input(&ma.config.denoiser, &device);
    let d = (ma.denoiser.forward(input.clone()) - mb.denoiser.forward(input.clone()))
        .abs()
        .max()
        .into_scalar::<f32>();
    assert_eq!(d, 0.0, "weights differ after resume");
    assert!(a.join("loss_curve.png").exists() && a.join("checkpoint/optimizer.bpk").exists());
    // A different config in the same directory is refused.
    let e = run(&TrainConfig { batch_size: 5, ..cfg.clone() }, &data, &a, None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("different config"), "{e}");

    // A run started from run A's bundle: with a learning rate of ~0 it keeps A's network and
    // A's normalisation, and its bundle names the parent's weights.
    let tiny_lr = TrainConfig {
        init_from: Some(a.display().to_string()),
        steps: 2,
        warmup_steps: 1,
        lr_max: 1e-20,
        lr_min: 1e-20,
        ema_decay: 0.5,
        ..cfg.clone()
    };
    let d_dir = data.join("run-d");
    // Stopped and resumed: the bundle still names its parent.
    assert_eq!(run(&tiny_lr, &data, &d_dir, Some(1)).unwrap().step, 1);
    let hd = run(&tiny_lr, &data, &d_dir, None).unwrap();
    assert_eq!(hd.step, 2);
    let md = giraf::model::ModelBundle::load_dir(&d_dir, &device).unwrap();
    assert_eq!(md.stats.mean, ma.stats.mean);
    assert_eq!(md.stats.std, ma.stats.std);
    let d = (ma.denoiser.forward(input.clone()) - md.denoiser.forward(input.clone()))
        .abs()
        .max()
        .into_scalar::<f32>();
    assert!(d < 1e-5, "a run from A's weights at lr 1e-20 drifted by {d}");
    let sha = md.config.training["init_from"]["weights_sha256"].as_str().unwrap().to_string();
    assert_eq!(sha.len(), 64);
    // The first step of a run from A's weights has A's validation loss, not a fresh network's.
    let fresh = run(
        &TrainConfig {
            steps: 2,
            warmup_steps: 1,
            lr_max: 1e-20,
            lr_min: 1e-20,
            ema_decay: 0.5,
            ..cfg.clone()
        },
        &data,
        &data.join("run-e"),
        None,
    )
    .unwrap();
    assert!(
        hd.train_loss[0].1 < fresh.train_loss[0].1,
        "init {} vs fresh {}",
        hd.train_loss[0].1,
        fresh.train_loss[0].1
    );
    // A kill between swapping in the last checkpoint and rewriting the run directory's bundle
    // leaves the bundle behind (here: another network's weights); starting the finished run
    // again publishes its checkpoint, so A's bundle is B's network once more.
    std::fs::copy(data.join("run-e").join("denoiser.bpk"), a.join("denoiser.bpk")).unwrap();
    let stale = giraf::model::ModelBundle::load_dir(&a, &device).unwrap();
    let d = (stale.denoiser.forward(input.clone()) - mb.denoiser.forward(input.clone()))
        .abs()
        .max()
        .into_scalar::<f32>();
    assert!(d > 0.0, "the stale bundle must differ to test anything");
    assert_eq!(run(&cfg, &data, &a, None).unwrap().step, cfg.steps);
    common::same_network(&a, &b);
    // Switching the hand goal on is the one change of network a run from a bundle may make: the
    // new inputs start at zero weight, so its first loss is the parent's.
    let goal = TrainConfig {
        model: ModelShape { hand_goal: true, ..cfg.model.clone() },
        ..tiny_lr.clone()
    };
    let hg = run(&goal, &data, &data.join("run-h"), None).unwrap();
    assert!(
        (hg.train_loss[0].1 - hd.train_loss[0].1).abs() <= 1e-5 * hd.train_loss[0].1.abs(),
        "with the hand goal {} vs without {}",
        hg.train_loss[0].1,
        hd.train_loss[0].1
    );
    let mg = giraf::model::ModelBundle::load_dir(&data.join("run-h"), &device).unwrap();
    assert!(mg.config.denoiser.hand_goal);
    // So is switching the clip history on: its projection starts at zero, the first loss is
    // the parent's, and the bundle it writes reads the history.
    let history = TrainConfig {
        model: ModelShape { clip_history: true, ..cfg.model.clone() },
        ..tiny_lr.clone()
    };
    let ch = run(&history, &data, &data.join("run-clip"), None).unwrap();
    assert!(
        (ch.train_loss[0].1 - hd.train_loss[0].1).abs() <= 1e-5 * hd.train_loss[0].1.abs(),
        "with the clip history {} vs without {}",
        ch.train_loss[0].1,
        hd.train_loss[0].1
    );
    let mc = giraf::model::ModelBundle::load_dir(&data.join("run-clip"), &device).unwrap();
    assert!(mc.config.denoiser.clip_history && mc.denoiser.history_in.is_some());
    // A parent's clip history may go on at another gain: its projection is rescaled by the old
    // gain over the new, so the first loss is still the parent's, and the bundle keeps the gain.
    let louder = TrainConfig {
        model: ModelShape { clip_history: true, clip_history_gain: 10.0, ..cfg.model.clone() },
        init_from: Some(data.join("run-clip").display().to_string()),
        ..tiny_lr.clone()
    };
    let lg = run(&louder, &data, &data.join("run-gain"), None).unwrap();
    assert!(
        (lg.train_loss[0].1 - ch.train_loss[0].1).abs() <= 1e-5 * ch.train_loss[0].1.abs(),
        "at gain 10 {} vs at gain 1 {}",
        lg.train_loss[0].1,
        ch.train_loss[0].1
    );
    let ml = giraf::model::ModelBundle::load_dir(&data.join("run-gain"), &device).unwrap();
    assert_eq!((ml.config.denoiser.clip_history_gain, ml.denoiser.history_gain), (10.0, 10.0));
    // And the intent head, together with the clip history: both start silent (the first loss is
    // the parent's); the head is fitted to the corpus's sentences before the first step, the
    // fit is recorded in the bundle's config, and the bundle it writes reads the sentences.
    let intent = TrainConfig {
        model: ModelShape { clip_history: true, intent: true, ..cfg.model.clone() },
        ..tiny_lr.clone()
    };
    let ih = run(&intent, &data, &data.join("run-intent"), None).unwrap();
    assert!(
        (ih.train_loss[0].1 - hd.train_loss[0].1).abs() <= 1e-5 * hd.train_loss[0].1.abs(),
        "with the intent head {} vs without {}",
        ih.train_loss[0].1,
        hd.train_loss[0].1
    );
    let mi = giraf::model::ModelBundle::load_dir(&data.join("run-intent"), &device).unwrap();
    assert!(
        mi.config.denoiser.intent
            && mi.config.training["intent_fit"]["train"]["sentences"].as_u64() > Some(0)
    );
    let p = mi
        .denoiser
        .intent_probabilities(burn::tensor::Tensor::from_data(
            burn::tensor::TensorData::new(fake_embed(&["x".into()]).unwrap().concat(), [1, 384]),
            &device,
        ))
        .unwrap()
        .into_data()
        .try_to_vec::<f32>()
        .unwrap();
    assert!(p[..6].iter().any(|&v| (v - 1.0 / 6.0).abs() > 1e-3), "the head was not fitted: {p:?}");
    // A run from a bundle that has the head keeps it as it is (the head's output is detached
    // from the loss, so training never moves it) unless the config asks for a refit, which fits
    // it to this run's corpus and records the fit.
    let probabilities = |m: &giraf::model::ModelBundle| {
        m.denoiser
            .intent_probabilities(burn::tensor::Tensor::from_data(
                burn::tensor::TensorData::new(
                    fake_embed(&["a person opens the drawer".into()]).unwrap().concat(),
                    [1, 384],
                ),
                &device,
            ))
            .unwrap()
            .into_data()
            .try_to_vec::<f32>()
            .unwrap()
    };
    let kept = TrainConfig {
        init_from: Some(data.join("run-intent").display().to_string()),
        ..intent.clone()
    };
    run(&kept, &data, &data.join("run-intent-kept"), None).unwrap();
    let mk = giraf::model::ModelBundle::load_dir(&data.join("run-intent-kept"), &device).unwrap();
    assert!(mk.config.training.get("intent_fit").is_none(), "a kept head was refitted");
    // Equal up to float rounding (the weight average re-adds the same weights in f32).
    let (kept_p, parent_p) = (probabilities(&mk), probabilities(&mi));
    assert!(
        kept_p.iter().zip(&parent_p).all(|(a, b)| (a - b).abs() < 1e-6),
        "a kept head changed: {kept_p:?} vs {parent_p:?}"
    );
    let refit = TrainConfig { refit_heads: true, ..kept };
    run(&refit, &data, &data.join("run-intent-refit"), None).unwrap();
    let mr = giraf::model::ModelBundle::load_dir(&data.join("run-intent-refit"), &device).unwrap();
    assert!(
        mr.config.training["intent_fit"]["train"]["sentences"].as_u64() > Some(0),
        "refit_heads did not fit the head: {}",
        mr.config.training
    );
    // And FiLM from the text: every new FiLM starts as the identity, the first loss is the
    // parent's, and the bundle it writes has one per layer.
    let text_film = TrainConfig {
        model: ModelShape { text_film: true, ..cfg.model.clone() },
        ..tiny_lr.clone()
    };
    let tf = run(&text_film, &data, &data.join("run-text-film"), None).unwrap();
    assert!(
        (tf.train_loss[0].1 - hd.train_loss[0].1).abs() <= 1e-5 * hd.train_loss[0].1.abs(),
        "with the text FiLM {} vs without {}",
        tf.train_loss[0].1,
        hd.train_loss[0].1
    );
    let mt = giraf::model::ModelBundle::load_dir(&data.join("run-text-film"), &device).unwrap();
    assert!(mt.config.denoiser.text_film);
    assert_eq!(mt.denoiser.text_films.len(), mt.config.denoiser.n_layers);
    // A bundle of another shape is refused with the file named.
    let other =
        TrainConfig { model: ModelShape { d_model: 16, ..cfg.model.clone() }, ..tiny_lr.clone() };
    let e = run(&other, &data, &data.join("run-f"), None).unwrap_err().to_string();
    assert!(e.contains("config.json") && e.contains("differs"), "{e}");
    let e = run(
        &TrainConfig { init_from: Some(data.join("nowhere").display().to_string()), ..tiny_lr },
        &data,
        &data.join("run-g"),
        None,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("nowhere"), "{e}");
    let _ = std::fs::remove_dir_all(&data);
}
