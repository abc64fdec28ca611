//! The model CLI end to end with the shipped weights: `giraf sample` writes a glTF that reads back
//! with the body, the object and an animation, and raw motion that `giraf export` turns into glTF
//! and BVH; bad input (unknown object, empty prompt, bad placement, truncated or mismatched
//! weights, unknown config fields) gives clear errors. Also a tiny `giraf train` run.
mod common;

use std::path::Path;
use std::process::Command;

use common::wheel_present;

fn giraf(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_giraf"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run giraf")
}

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn sample_export_and_errors() {
    if !wheel_present() {
        return;
    }
    let dir = std::env::temp_dir().join(format!("giraf-model-cli-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let glb = dir.join("m.glb");
    let out = giraf(&[
        "sample",
        "--prompt",
        "a person opens the drawer with the left hand",
        "--object",
        "drawer",
        "--placement",
        "0.5,-1,30",
        "--seed",
        "3",
        "--steps",
        "3",
        "--windows",
        "2",
        "--out",
        glb.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let bytes = std::fs::read(&glb).unwrap();
    let g = gltf::Gltf::from_slice(&bytes).unwrap();
    assert_eq!(g.animations().count(), 1);
    assert!(g.skins().count() == 1 && g.meshes().count() >= 3, "body + object base + part");
    let motion: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("m.json")).unwrap()).unwrap();
    let frames = motion["root_translation"].as_array().unwrap().len();
    assert_eq!(
        frames,
        (60 + (60 - 8) - 1) * 2 + 1,
        "two chained 60-frame windows (8 shared) at 15 fps, resampled to 30 fps"
    );
    assert_eq!(motion["object_state"].as_array().unwrap().len(), frames);
    // Same seed, same motion.
    let glb2 = dir.join("m2.glb");
    let out = giraf(&[
        "sample",
        "--prompt",
        "a person opens the drawer with the left hand",
        "--object",
        "drawer",
        "--placement",
        "0.5,-1,30",
        "--seed",
        "3",
        "--steps",
        "3",
        "--windows",
        "2",
        "--out",
        glb2.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(
        std::fs::read(dir.join("m2.json")).unwrap() == std::fs::read(dir.join("m.json")).unwrap(),
        "sampling is deterministic for a seed"
    );
    for ext in ["glb", "bvh"] {
        let f = dir.join(format!("e.{ext}"));
        let out = giraf(&[
            "export",
            "--motion",
            dir.join("m.json").to_str().unwrap(),
            "--out",
            f.to_str().unwrap(),
        ]);
        assert!(out.status.success(), "{}", stderr(&out));
        assert!(std::fs::metadata(&f).unwrap().len() > 1000);
    }

    let run = |extra: &[&str]| {
        let mut a = vec![
            "sample",
            "--seed",
            "0",
            "--steps",
            "2",
            "--windows",
            "1",
            "--out",
            "/tmp/never.glb",
        ];
        a.extend_from_slice(extra);
        giraf(&a)
    };
    let e = run(&["--prompt", "open it", "--object", "toaster"]);
    assert!(!e.status.success() && stderr(&e).contains("toaster"), "{}", stderr(&e));
    let e = run(&["--prompt", "   ", "--object", "drawer"]);
    assert!(!e.status.success() && stderr(&e).contains("empty"), "{}", stderr(&e));
    let e = run(&["--prompt", "open it", "--object", "drawer", "--placement", "1,2"]);
    assert!(!e.status.success() && stderr(&e).contains("x,z,yaw_deg"), "{}", stderr(&e));
    let e = run(&["--prompt", "open it", "--object", "drawer", "--state", "9"]);
    assert!(!e.status.success() && stderr(&e).contains("outside"), "{}", stderr(&e));

    // Broken model bundles.
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/model");
    let broken = dir.join("model");
    std::fs::create_dir_all(&broken).unwrap();
    for f in ["config.json", "stats.json", "denoiser.bpk", "start_pose.json"] {
        std::fs::copy(model.join(f), broken.join(f)).unwrap();
    }
    let w = std::fs::read(model.join("denoiser.bpk")).unwrap();
    std::fs::write(broken.join("denoiser.bpk"), &w[..w.len() / 3]).unwrap();
    let e =
        run(&["--prompt", "open it", "--object", "drawer", "--model", broken.to_str().unwrap()]);
    assert!(!e.status.success() && stderr(&e).contains("denoiser.bpk"), "{}", stderr(&e));
    std::fs::copy(model.join("denoiser.bpk"), broken.join("denoiser.bpk")).unwrap();
    let mut c: serde_json::Value =
        serde_json::from_slice(&std::fs::read(model.join("config.json")).unwrap()).unwrap();
    c["denoiser"]["d_model"] = 64.into();
    c["layout"] = serde_json::Value::Null;
    std::fs::write(broken.join("config.json"), c.to_string()).unwrap();
    let e =
        run(&["--prompt", "open it", "--object", "drawer", "--model", broken.to_str().unwrap()]);
    assert!(!e.status.success() && stderr(&e).contains("config.json"), "{}", stderr(&e));
    let mut c: serde_json::Value =
        serde_json::from_slice(&std::fs::read(model.join("config.json")).unwrap()).unwrap();
    c["denoiser"]["d_model"] = 64.into();
    let layout = c["layout"].clone();
    c["layout"] = layout;
    std::fs::write(broken.join("config.json"), c.to_string()).unwrap();
    let e =
        run(&["--prompt", "open it", "--object", "drawer", "--model", broken.to_str().unwrap()]);
    assert!(
        !e.status.success() && stderr(&e).contains("denoiser.bpk") && stderr(&e).contains("shapes"),
        "{}",
        stderr(&e)
    );
    let mut c: serde_json::Value =
        serde_json::from_slice(&std::fs::read(model.join("config.json")).unwrap()).unwrap();
    c["diffusion"]["eta"] = 0.into();
    std::fs::write(broken.join("config.json"), c.to_string()).unwrap();
    let e =
        run(&["--prompt", "open it", "--object", "drawer", "--model", broken.to_str().unwrap()]);
    assert!(!e.status.success() && stderr(&e).contains("eta"), "{}", stderr(&e));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn train_a_tiny_model_from_the_cli() {
    if !wheel_present() {
        return;
    }
    let dir = std::env::temp_dir().join(format!("giraf-train-cli-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let data = dir.join("corpus");
    let out = giraf(&[
        "data",
        "synth",
        "--out",
        data.to_str().unwrap(),
        "--sequences",
        "10",
        "--seed",
        "2",
        "--bps-points",
        "64",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let config = serde_json::json!({
        "data": data, "model": { "d_model": 32, "n_layers": 2, "n_heads": 4, "d_ff": 64, "dropout": 0.1, "window_frames": 16, "fps": 15.0, "max_prefix_frames": 4, "bps_motion_points": 8, "text_dropout": 0.1 },
        "diffusion": { "train_steps": 100, "sample_steps": 10, "guidance_scale": 2.0 },
        "loss": { "root_translation": 1.0, "rotations_6d": 1.0, "effectors": 1.0, "object_state": 1.0, "locomotion": 0.25, "hand_distances": 0.5, "contacts": 0.5 },
        "batch_size": 4, "steps": 6, "lr_max": 0.001, "lr_min": 0.0001, "warmup_steps": 2, "p_interaction_start": 0.5, "p_interaction_end": 0.8,
        "window_hop": 4, "val_every": 3, "val_batches": 1, "checkpoint_every": 3, "log_every": 1, "seed": 0
    });
    let cfg = dir.join("train.json");
    std::fs::write(&cfg, config.to_string()).unwrap();
    let run = dir.join("run");
    let out = giraf(&["train", "--config", cfg.to_str().unwrap(), "--out", run.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    let log = stderr(&out);
    assert!(
        log.contains("step 6/6") && log.contains("validation loss") && log.contains("windows/s"),
        "{log}"
    );
    for f in [
        "config.json",
        "stats.json",
        "denoiser.bpk",
        "loss_curve.png",
        "run.json",
        "checkpoint/optimizer.bpk",
        "checkpoint/history.json",
        "start_pose.json",
    ] {
        assert!(run.join(f).exists(), "{f} missing");
    }
    // A run from scratch starts its generations from the shipped standing pose, so the run
    // directory samples as it is.
    let shipped_pose =
        std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/model/start_pose.json"))
            .unwrap();
    assert_eq!(std::fs::read(run.join("start_pose.json")).unwrap(), shipped_pose);
    let clip = dir.join("tiny.glb");
    let out = giraf(&[
        "sample",
        "--model",
        run.to_str().unwrap(),
        "--prompt",
        "open the drawer",
        "--object",
        "drawer",
        "--steps",
        "2",
        "--windows",
        "1",
        "--out",
        clip.to_str().unwrap(),
    ]);
    assert!(out.status.success() && clip.exists(), "{}", stderr(&out));
    // The baselines train through the same command: only `model.conditioning` differs, and
    // they have no per-frame basis points (asking for some is a named error).
    let mut baseline_runs = Vec::new();
    for conditioning in ["chois", "lingo"] {
        let mut c = config.clone();
        c["model"]["conditioning"] = conditioning.into();
        c["model"]["bps_motion_points"] = 8.into();
        std::fs::write(&cfg, c.to_string()).unwrap();
        let brun = dir.join(format!("run-{conditioning}"));
        let out =
            giraf(&["train", "--config", cfg.to_str().unwrap(), "--out", brun.to_str().unwrap()]);
        assert!(
            !out.status.success() && stderr(&out).contains("bps_motion_points"),
            "{}",
            stderr(&out)
        );
        c["model"]["bps_motion_points"] = 0.into();
        std::fs::write(&cfg, c.to_string()).unwrap();
        let out =
            giraf(&["train", "--config", cfg.to_str().unwrap(), "--out", brun.to_str().unwrap()]);
        assert!(out.status.success(), "{conditioning}: {}", stderr(&out));
        let saved: serde_json::Value =
            serde_json::from_slice(&std::fs::read(brun.join("config.json")).unwrap()).unwrap();
        assert_eq!(saved["denoiser"]["conditioning"], conditioning, "{saved}");
        baseline_runs.push(format!("{conditioning}={}", brun.display()));
    }
    // DNO needs GIRAF's per-frame contacts: a baseline with +dno is refused by name.
    let out = giraf(&[
        "eval",
        "--data",
        data.to_str().unwrap(),
        "--split",
        "train",
        "--methods",
        &format!("{}+dno", baseline_runs[0]),
        "--steps",
        "2",
        "--max-sequences",
        "1",
        "--out",
        dir.join("e2").to_str().unwrap(),
        "--results-md",
        dir.join("e2.md").to_str().unwrap(),
    ]);
    assert!(!out.status.success() && stderr(&out).contains("chois"), "{}", stderr(&out));
    // The evaluation protocol with the tiny model and both baselines as methods (on the train
    // split: a 10-sequence corpus may have no test interaction), and its errors.
    let results = dir.join("eval");
    let md = dir.join("results.md");
    // The same network scored on its own output (`+network`: no coupling, reach or follow).
    let method = format!(
        "tiny={},{},{},tiny-net={}+network",
        run.display(),
        baseline_runs[0],
        baseline_runs[1],
        run.display()
    );
    let out = giraf(&[
        "eval",
        "--data",
        data.to_str().unwrap(),
        "--split",
        "train",
        "--methods",
        &method,
        "--jobs",
        "2",
        "--steps",
        "2",
        "--max-sequences",
        "2",
        "--out",
        results.to_str().unwrap(),
        "--results-md",
        md.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(results.join("results.json")).unwrap()).unwrap();
    assert_eq!(json["methods"][0]["method"], "tiny");
    assert_eq!(json["methods"][1]["method"], "chois");
    assert_eq!(json["methods"][2]["method"], "lingo");
    assert_eq!(json["methods"][3]["method"], "tiny-net");
    assert!(
        json["methods"][3]["model"].as_str().unwrap().contains("the network's own output"),
        "{}",
        json["methods"][3]["model"]
    );
    assert!(!json["methods"][0]["model"].as_str().unwrap().contains("network's own"));
    for m in 1..3 {
        assert!(json["methods"][m]["mpjpe_cm"].as_f64().unwrap() > 0.0, "{}", json["methods"][m]);
    }
    assert_eq!(json["ground_truth"]["mpjpe_cm"], 0.0, "the recording against itself");
    assert!(json["methods"][0]["mpjpe_cm"].as_f64().unwrap() > 0.0);
    assert_eq!(
        json["samples"][1][1].as_array().unwrap().len(),
        2,
        "two sequences, one sample each"
    );
    let text = std::fs::read_to_string(&md).unwrap();
    assert!(
        text.contains("## Table 1")
            && text.contains("| tiny |")
            && text.contains("## Hand control")
            && text.contains("## Table 2b — the peers' metrics"),
        "{text}"
    );
    assert!(
        text.contains("## Methods")
            && text.contains("chois conditioning, no dynamic BPS, no FiLM")
            && text.contains("giraf conditioning, dynamic BPS M = 8"),
        "{text}"
    );
    // results.md rendered again from the JSON, against another reference; a wrong name is named.
    let md2 = dir.join("results2.md");
    let out = giraf(&[
        "eval",
        "report",
        "--results",
        results.join("results.json").to_str().unwrap(),
        "--results-md",
        md2.to_str().unwrap(),
        "--reference",
        "chois",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text2 = std::fs::read_to_string(&md2).unwrap();
    assert!(
        text2.contains("## Paired differences against chois") && text2.contains("| tiny | 2 |"),
        "{text2}"
    );
    assert!(text.contains("## Paired differences against tiny"), "{text}");
    let out = giraf(&[
        "eval",
        "report",
        "--results",
        results.join("results.json").to_str().unwrap(),
        "--results-md",
        md2.to_str().unwrap(),
        "--reference",
        "nobody",
    ]);
    assert!(!out.status.success() && stderr(&out).contains("nobody"), "{}", stderr(&out));
    // The drawer-height sweep with the tiny model and a baseline, and a height no drawer has.
    let sweep_json = dir.join("heights.json");
    let sweep_md = dir.join("heights.md");
    let methods = format!("tiny={},{}", run.display(), baseline_runs[1]);
    let out = giraf(&[
        "eval",
        "heights",
        "--methods",
        &methods,
        "--heights",
        "0.5,1.3",
        "--samples",
        "1",
        "--steps",
        "2",
        "--windows",
        "1",
        "--jobs",
        "2",
        "--out",
        sweep_json.to_str().unwrap(),
        "--results-md",
        sweep_md.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let sweep: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&sweep_json).unwrap()).unwrap();
    assert_eq!(sweep["methods"][1]["method"], "lingo");
    assert_eq!(
        sweep["methods"][0]["samples"].as_array().unwrap().len(),
        2,
        "two heights, one sample each"
    );
    let text = std::fs::read_to_string(&sweep_md).unwrap();
    assert!(
        text.contains("| 0.50* |") && text.contains("| 1.30* |") && text.contains("lingo: success"),
        "{text}"
    );
    assert!(
        dir.join("heights-lingo.png").exists() && text.contains("[lingo](heights-lingo.png)"),
        "{text}"
    );
    let out = giraf(&[
        "eval",
        "heights",
        "--methods",
        &methods,
        "--heights",
        "2.5",
        "--samples",
        "1",
        "--steps",
        "2",
        "--out",
        sweep_json.to_str().unwrap(),
        "--results-md",
        sweep_md.to_str().unwrap(),
    ]);
    assert!(!out.status.success() && stderr(&out).contains("2.5"), "{}", stderr(&out));
    for (args, want) in [
        (vec!["eval", "--split", "train"], "--data"),
        (vec!["eval", "--data", data.to_str().unwrap(), "--methods", "nonsense"], "nonsense"),
        (vec!["eval", "--data", data.to_str().unwrap(), "--split", "nope"], "nope"),
        (
            vec![
                "eval",
                "--data",
                data.to_str().unwrap(),
                "--split",
                "train",
                "--methods",
                "x=/no/such/model",
                "--max-sequences",
                "1",
            ],
            "/no/such/model",
        ),
    ] {
        let out = giraf(&args);
        assert!(!out.status.success() && stderr(&out).contains(want), "{args:?}: {}", stderr(&out));
    }
    // A typo in the config is named.
    let mut bad = config.clone();
    bad["bach_size"] = 3.into();
    std::fs::write(&cfg, bad.to_string()).unwrap();
    let out = giraf(&[
        "train",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        dir.join("run2").to_str().unwrap(),
    ]);
    assert!(!out.status.success() && stderr(&out).contains("bach_size"), "{}", stderr(&out));
    let _ = std::fs::remove_dir_all(&dir);
}

/// `giraf sample --dno` end to end with a short config: the motion JSON records the config and
/// every iteration, the first iteration scores the plain sample, and bad DNO settings are errors
/// that name the file.
#[test]
fn sample_with_dno_and_bad_dno_configs() {
    if !wheel_present() {
        return;
    }
    let dir = std::env::temp_dir().join(format!("giraf-dno-cli-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/dno_web_config.json");
    let reference: serde_json::Value = serde_json::from_slice(
        &std::fs::read(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/dno_web_reference.json"),
        )
        .unwrap(),
    )
    .unwrap();
    // The flags below are the fixture's request.
    assert_eq!(reference["request"]["seed"], 3);
    assert_eq!(reference["request"]["object"], "microwave");
    assert_eq!(reference["request"]["distance"], 0.5);
    let glb = dir.join("d.glb");
    let out = giraf(&[
        "sample",
        "--prompt",
        "a person opens the microwave with the right hand",
        "--object",
        "microwave",
        "--distance",
        "0.5",
        "--seed",
        "3",
        "--windows",
        "1",
        "--guidance",
        "1",
        "--dno-config",
        config.to_str().unwrap(),
        "--out",
        glb.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let motion: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("d.json")).unwrap()).unwrap();
    let its = motion["dno"]["iterations"].as_array().unwrap();
    assert_eq!(its.len(), 4);
    assert_eq!(motion["dno"]["config"]["ddim_steps"], 2);
    let first = |v: &serde_json::Value, k: &str| v[k].as_f64().unwrap();
    for k in ["contact", "collision", "smooth"] {
        // The fixture the browser test compares against was made by this very command.
        let (got, want) = (first(&its[0], k), first(&reference["iterations"][0], k));
        assert!((got - want).abs() <= 1e-4 * want.abs() + 1e-9, "{k}: {got} vs fixture {want}");
        let before = first(&motion["dno"]["before"], k);
        assert!(
            (before - got).abs() <= 1e-5 * got.abs() + 1e-9,
            "iteration 1 scores the plain sample: {k} {got} vs {before}"
        );
    }
    assert!(
        motion["root_translation"].as_array().unwrap().len() == 119,
        "one 60-frame window at 30 fps"
    );

    let bad = dir.join("bad.json");
    let run = |extra: &[&str]| {
        let mut a = vec![
            "sample",
            "--prompt",
            "open it",
            "--object",
            "drawer",
            "--seed",
            "0",
            "--windows",
            "1",
            "--out",
            "/tmp/never.glb",
        ];
        a.extend_from_slice(extra);
        giraf(&a)
    };
    for (text, needle) in [
        (r#"{"ddim_steps": 0}"#, "ddim_steps"),
        (r#"{"stages": []}"#, "stage"),
        (r#"{"learning_rate": 0.05, "lr": 1}"#, "lr"),
        ("{not json", "bad.json"),
    ] {
        std::fs::write(&bad, text).unwrap();
        let e = run(&["--dno-config", bad.to_str().unwrap()]);
        let msg = stderr(&e);
        assert!(
            !e.status.success() && msg.contains("bad.json") && msg.contains(needle),
            "{text}: {msg}"
        );
    }
    let e = run(&["--dno-config", dir.join("missing.json").to_str().unwrap()]);
    assert!(!e.status.success() && stderr(&e).contains("missing.json"), "{}", stderr(&e));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Every README entry point that needs a downloaded wheel says so, naming the file and the
/// command that fetches it, when it is missing — as on a fresh clone before scripts/setup.sh —
/// instead of a panic or a Python traceback. And `giraf sample` refuses the reported hostile
/// placement before loading anything.
#[test]
fn entry_points_without_the_wheels_say_what_is_missing() {
    let missing = std::env::temp_dir().join(format!("giraf-no-wheel-{}.whl", std::process::id()));
    let run = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_giraf"))
            .args(args)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .env("GIRAF_MINILM_WHEEL", &missing)
            .output()
            .expect("run giraf")
    };
    let out_dir = std::env::temp_dir().join(format!("giraf-no-wheel-out-{}", std::process::id()));
    let out = out_dir.join("m.glb");
    let cases: Vec<Vec<&str>> = vec![
        vec![
            "sample",
            "--prompt",
            "open the fridge",
            "--object",
            "refrigerator",
            "--out",
            out.to_str().unwrap(),
        ],
        vec!["eval", "success", "--out", out_dir.to_str().unwrap()],
        vec!["eval", "success", "--prompts", "hard", "--out", out_dir.to_str().unwrap()],
    ];
    for args in cases {
        let o = run(&args);
        let e = stderr(&o);
        assert!(!o.status.success(), "{args:?} succeeded without the wheel");
        assert!(
            e.contains(&missing.display().to_string()) && e.contains("scripts/setup.sh"),
            "{args:?}: {e}"
        );
        assert!(!e.contains("panicked") && !e.contains("Traceback"), "{args:?}: {e}");
    }
    // The MakeHuman conversion names its wheel too.
    let o = run(&[
        "assets",
        "body",
        "--wheel",
        missing.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let e = stderr(&o);
    assert!(!o.status.success() && e.contains(&missing.display().to_string()), "{e}");
    assert!(!e.contains("panicked"), "{e}");
    // A fridge 1e30 m away is refused naming the field, before the text encoder is needed.
    let o = run(&[
        "sample",
        "--prompt",
        "open it",
        "--object",
        "refrigerator",
        "--placement=1e30,0,0",
        "--out",
        out.to_str().unwrap(),
    ]);
    let e = stderr(&o);
    assert!(!o.status.success() && e.contains("placement.x"), "{e}");
    assert!(!e.contains("panicked"), "{e}");
    let _ = std::fs::remove_dir_all(&out_dir);
}
