//! `giraf train` and `giraf data synth` survive SIGKILL at any moment, including in the middle
//! of writing a checkpoint: a training run killed again and again and resumed each time ends
//! bit-identical to an uninterrupted one, and no kill leaves a run directory that cannot be
//! resumed; a killed corpus generation never leaves a folder that loads as a corpus, and run
//! again it writes the same shards as a run never killed.
mod common;

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{same_network, wheel_present};
use giraf::rng::SplitMix64;

fn giraf(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_giraf"));
    c.args(args).current_dir(env!("CARGO_MANIFEST_DIR")).stdout(Stdio::null());
    c
}

fn as_refs(v: &[String]) -> Vec<&str> {
    v.iter().map(|x| x.as_str()).collect()
}

fn run_ok(args: &[&str]) -> Duration {
    let t = Instant::now();
    let out = giraf(args).stderr(Stdio::piped()).output().expect("run giraf");
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    t.elapsed()
}

enum KillPlan {
    Never,
    /// This long after the start.
    After(Duration),
    /// This long after the run's checkpoint reaches the step.
    AtStep(usize, Duration),
}

/// The step of the run's last checkpoint (0 before the first, or while it is being replaced).
fn checkpoint_step(run: &Path) -> usize {
    std::fs::read(run.join("checkpoint/history.json"))
        .ok()
        .and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok())
        .and_then(|h| h["step"].as_u64())
        .unwrap_or(0) as usize
}

/// Starts `args` and kills it with SIGKILL as `plan` says, unless it ends first. Returns
/// whether it was killed; a run that ends by itself must have succeeded.
fn run_or_kill(args: &[&str], run: &Path, plan: KillPlan) -> bool {
    let mut child = giraf(args).stderr(Stdio::piped()).spawn().expect("start giraf");
    let t = Instant::now();
    let mut kill_at = match plan {
        KillPlan::After(d) => Some(d),
        _ => None,
    };
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let mut err = String::new();
            use std::io::Read;
            child.stderr.take().unwrap().read_to_string(&mut err).unwrap();
            assert!(status.success(), "{args:?} failed after earlier kills: {err}");
            return false;
        }
        if let (None, KillPlan::AtStep(step, extra)) = (kill_at, &plan) {
            if checkpoint_step(run) >= *step {
                kill_at = Some(t.elapsed() + *extra);
            }
        }
        if kill_at.is_some_and(|k| t.elapsed() >= k) {
            child.kill().unwrap(); // SIGKILL on Unix
            child.wait().unwrap();
            return true;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

fn history(run: &Path) -> serde_json::Value {
    let h: serde_json::Value = serde_json::from_slice(
        &std::fs::read(run.join("checkpoint/history.json")).expect("history.json"),
    )
    .unwrap();
    serde_json::json!({ "step": h["step"], "train": h["train_loss"], "val": h["val_loss"] })
}

#[test]
fn killed_runs_resume_exactly() {
    if !wheel_present() {
        return;
    }
    let dir = std::env::temp_dir().join(format!("giraf-kill-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let (clean, killed) = (dir.join("corpus-clean"), dir.join("corpus-killed"));
    let synth = |out: &Path| {
        [
            "data",
            "synth",
            "--out",
            &s(out),
            "--sequences",
            "16",
            "--seed",
            "4",
            "--bps-points",
            "64",
        ]
        .map(String::from)
    };
    let synth_time = run_ok(&as_refs(&synth(&clean)));

    // Corpus generation: killed partway, the folder is never a corpus; run again, it is the
    // same corpus as the clean run's.
    let mut rng = SplitMix64::new(11);
    let mut synth_kills = 0;
    for _ in 0..4 {
        let delay = synth_time.mul_f64(0.2 + 0.7 * rng.next_f64());
        if run_or_kill(&as_refs(&synth(&killed)), &killed, KillPlan::After(delay)) {
            synth_kills += 1;
            assert!(
                !killed.join("manifest.json").exists(),
                "a killed synth left a manifest: the folder would load with missing sequences"
            );
        }
    }
    run_ok(&as_refs(&synth(&killed)));
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(clean.join("manifest.json")).unwrap()).unwrap();
    for shard in manifest["shards"].as_array().unwrap() {
        let f = shard["file"].as_str().unwrap();
        assert!(
            std::fs::read(clean.join(f)).unwrap() == std::fs::read(killed.join(f)).unwrap(),
            "shard {f} differs after the killed runs"
        );
    }
    assert!(synth_kills >= 2, "only {synth_kills} synth runs were killed");

    // Training: a checkpoint every step, so many kills land while one is being written.
    let config = serde_json::json!({
        "data": clean, "model": { "d_model": 32, "n_layers": 2, "n_heads": 4, "d_ff": 64, "dropout": 0.1, "window_frames": 16, "fps": 15.0, "max_prefix_frames": 4, "bps_motion_points": 8, "text_dropout": 0.1 },
        "diffusion": { "train_steps": 100, "sample_steps": 10, "guidance_scale": 2.0 },
        "loss": { "root_translation": 1.0, "rotations_6d": 1.0, "effectors": 1.0, "object_state": 1.0, "locomotion": 0.25, "hand_distances": 0.5, "contacts": 0.5 },
        "batch_size": 4, "steps": 60, "p_interaction_start": 0.5, "p_interaction_end": 0.8,
        "lr_max": 0.001, "lr_min": 0.0001, "warmup_steps": 2,
        "window_hop": 4, "val_every": 4, "val_batches": 1, "checkpoint_every": 1, "log_every": 1, "seed": 3,
        "ema_decay": 0.9
    });
    let cfg = dir.join("train.json");
    std::fs::write(&cfg, config.to_string()).unwrap();
    let train = |out: &Path| ["train", "--config", &s(&cfg), "--out", &s(out)].map(String::from);
    let (a, b) = (dir.join("run-a"), dir.join("run-b"));

    // Run A uninterrupted, timing its start-up (until the first checkpoint) and the whole run.
    let t = Instant::now();
    let mut child = giraf(&as_refs(&train(&a))).stderr(Stdio::null()).spawn().unwrap();
    let mut startup = None;
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if startup.is_none() && a.join("checkpoint/history.json").exists() {
            startup = Some(t.elapsed());
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    assert!(status.success());
    let full = t.elapsed();
    let startup = startup.unwrap_or(full / 2);

    let step_time = full.saturating_sub(startup) / 60;
    let (mut kills, mut attempts) = (0, 0);
    loop {
        attempts += 1;
        assert!(attempts < 200, "the killed run made no progress in {attempts} attempts");
        // One kill in five during start-up; the others once the run has written one to three
        // more checkpoints, plus a random part of a step, so that kills land in checkpoint
        // writes about as often as anywhere else. After 25 kills, let it finish.
        let from = checkpoint_step(&b);
        let plan = if kills >= 25 {
            KillPlan::Never
        } else if rng.below(5) == 0 {
            // A resumed run starts in a fraction of the first run's start-up (its prompts are
            // embedded already).
            KillPlan::After(startup.mul_f64(0.25 * rng.next_f64()))
        } else {
            KillPlan::AtStep(from + 1 + rng.below(3) as usize, step_time.mul_f64(rng.next_f64()))
        };
        if !run_or_kill(&as_refs(&train(&b)), &b, plan) {
            break;
        }
        kills += 1;
    }
    eprintln!(
        "{synth_kills} synth kills, {kills} training kills in {attempts} starts (uninterrupted: \
         synth {:.1} s, train {:.1} s of which start-up {:.1} s)",
        synth_time.as_secs_f64(),
        full.as_secs_f64(),
        startup.as_secs_f64()
    );
    assert!(kills >= 10, "only {kills} training runs were killed");
    assert_eq!(history(&a), history(&b), "the killed run's losses differ");
    same_network(&a, &b);
    let _ = std::fs::remove_dir_all(&dir);
}
