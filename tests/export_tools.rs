//! The exports in a real tool: Debian's Blender imports `giraf export`'s .glb and .bvh of a
//! sampled refrigerator opening (a hinge) and drawer opening (a slide), and what Blender's own
//! armature and objects say at several frames is compared with giraf's forward kinematics
//! (`giraf export --out m.positions.json`): the 52 joints by name, the clip's frame count and
//! rate, every joint within 1 cm, the part's world transform within 1 cm, the .bvh root path
//! within 1 mm. Blender runs `scripts/blender_check.py`; the test asserts on its report.
//!
//! Without Blender the test says so and passes, unless `GIRAF_REQUIRE_BLENDER` is set (the test
//! command installs Blender and sets it, as for the MiniLM wheel).
//!
//! And Python: `scripts/giraf_read.py`, in a venv holding only numpy and safetensors
//! (`GIRAF_READ_PYTHON`, made by scripts/setup.sh), reads the motion file, a corpus shard and the
//! AMASS export, and its own forward kinematics of the AMASS layout puts every joint within
//! 1 cm of ours.
mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::wheel_present;

fn giraf(args: &[&str]) {
    let out = Command::new(env!("CARGO_BIN_EXE_giraf"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run giraf");
    assert!(
        out.status.success(),
        "giraf {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
}

fn blender() -> Option<PathBuf> {
    let found = std::env::var_os("PATH").and_then(|paths| {
        std::env::split_paths(&paths).map(|d| d.join("blender")).find(|p| p.is_file())
    });
    if found.is_none() {
        assert!(
            std::env::var_os("GIRAF_REQUIRE_BLENDER").is_none(),
            "GIRAF_REQUIRE_BLENDER is set but no `blender` is on PATH (scripts/setup.sh installs it)"
        );
        eprintln!("skipping: no blender on PATH (apt-get install blender)");
    }
    found
}

/// Samples `prompt` with the shipped weights and exports it three ways; returns the stem.
fn sample_and_export(dir: &Path, name: &str, prompt: &str, object: &str, seed: u64) -> PathBuf {
    let stem = dir.join(name);
    let seed = seed.to_string();
    let s = |ext: &str| format!("{}{ext}", stem.display());
    giraf(&[
        "sample",
        "--prompt",
        prompt,
        "--object",
        object,
        "--placement",
        "0.3,-1.2,25",
        "--seed",
        &seed,
        "--steps",
        "10",
        "--windows",
        "3",
        "--out",
        &s(".sample.glb"),
    ]);
    for ext in [".glb", ".bvh", ".positions.json", ".amass.npz"] {
        giraf(&["export", "--motion", &s(".sample.json"), "--out", &s(ext)]);
    }
    stem
}

fn number(v: &serde_json::Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or_else(|| panic!("no number {key} in {v:#}"))
}

#[test]
fn blender_imports_the_exports_where_giraf_puts_them() {
    if !wheel_present() {
        return;
    }
    let Some(blender) = blender() else { return };
    let dir = std::env::temp_dir().join(format!("giraf-export-tools-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/blender_check.py");
    for (name, prompt, object) in [
        ("fridge", "open the refrigerator with the left hand", "refrigerator"),
        ("drawer", "pull the drawer open with the right hand", "drawer"),
    ] {
        // The check needs a clip whose part moves (a still part would pass however it were
        // placed): the first seed whose 10-step sample moves it, so the test asks the exports,
        // not one seed of whatever weights are shipped, to be right.
        let (stem, positions, frames, travel) = (1..=6u64)
            .map(|seed| {
                let stem = sample_and_export(&dir, name, prompt, object, seed);
                let file = format!("{}.positions.json", stem.display());
                let positions: serde_json::Value =
                    serde_json::from_slice(&std::fs::read(file).unwrap()).unwrap();
                let frames = positions["positions"].as_array().unwrap().len();
                let states: Vec<f64> = positions["object"]["state"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_f64().unwrap())
                    .collect();
                let travel = states.iter().cloned().fold(f64::MIN, f64::max)
                    - states.iter().cloned().fold(f64::MAX, f64::min);
                (stem, positions, frames, travel)
            })
            .find(|(.., travel)| *travel > 0.05)
            .unwrap_or_else(|| {
                panic!("{name}: no seed of 1..=6 moves the part: the check would mean nothing")
            });
        eprintln!("{name}: the part travels {travel:.3}");
        let s = |ext: &str| format!("{}{ext}", stem.display());
        let out = Command::new(&blender)
            .args(["-b", "--factory-startup", "--python-exit-code", "1", "--python"])
            .arg(&script)
            .args(["--", "--glb", &s(".glb"), "--bvh", &s(".bvh")])
            .args(["--positions", &s(".positions.json"), "--out", &s(".blender.json")])
            .output()
            .expect("run blender");
        assert!(
            out.status.success(),
            "{name}: blender failed:\n{}\n{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        let report: serde_json::Value =
            serde_json::from_slice(&std::fs::read(s(".blender.json")).unwrap()).unwrap();
        eprintln!("{name}: {report:#}");
        let glb = &report["glb"];
        assert_eq!(glb["armatures"], 1, "{name}: one armature");
        assert_eq!(glb["missing_joints"], serde_json::json!([]), "{name}: all 52 joints by name");
        assert!(number(glb, "bones") >= 52.0);
        for mesh in ["body_mesh", "base"] {
            assert!(
                glb["meshes"].as_array().unwrap().iter().any(|m| m.as_str() == Some(mesh)),
                "{name}: mesh {mesh} in {:?}",
                glb["meshes"]
            );
        }
        let range = glb["frame_range"].as_array().unwrap();
        let span = range[1].as_f64().unwrap() - range[0].as_f64().unwrap();
        assert!((span - (frames - 1) as f64).abs() < 0.01, "{name}: {frames} frames, span {span}");
        assert_eq!(number(glb, "keys") as usize, frames, "{name}: one key per frame");
        assert_eq!(number(glb, "scene_fps"), number(&positions, "fps"));
        assert!(number(glb, "joint_max_m") < 0.01, "{name}: glb joints {}", glb["joint_max_m"]);
        assert!(
            number(glb, "joint_max_m_5_frames_late") > 0.02,
            "{name}: the probes must tell frames apart ({})",
            glb["joint_max_m_5_frames_late"]
        );
        assert!(glb["part_action"].is_string(), "{name}: the part is animated");
        assert!(number(glb, "part_max_m") < 0.01, "{name}: glb part {}", glb["part_max_m"]);

        let bvh = &report["bvh"];
        assert_eq!(bvh["armatures"], 1);
        assert_eq!(bvh["missing_joints"], serde_json::json!([]), "{name}: bvh joints by name");
        let range = bvh["frame_range"].as_array().unwrap();
        let span = range[1].as_f64().unwrap() - range[0].as_f64().unwrap();
        assert!((span - (frames - 1) as f64).abs() < 0.01, "{name}: bvh span {span}");
        assert!(
            (number(bvh, "scene_fps") - number(&positions, "fps")).abs() < 0.01,
            "{name}: bvh rate {}",
            bvh["scene_fps"]
        );
        assert!(number(bvh, "root_max_m") < 0.001, "{name}: bvh root {}", bvh["root_max_m"]);
        assert!(number(bvh, "joint_max_m") < 0.01, "{name}: bvh joints {}", bvh["joint_max_m"]);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

fn read_python() -> Option<String> {
    match std::env::var("GIRAF_READ_PYTHON") {
        Ok(p) if Path::new(&p).exists() => Some(p),
        _ => {
            assert!(
                std::env::var_os("GIRAF_REQUIRE_BLENDER").is_none(),
                "GIRAF_READ_PYTHON is not a python (scripts/setup.sh makes the venv)"
            );
            eprintln!("skipping: no GIRAF_READ_PYTHON venv (scripts/setup.sh makes it)");
            None
        }
    }
}

fn python_json(python: &str, args: &[&str]) -> serde_json::Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/giraf_read.py");
    let out = Command::new(python).arg(&script).args(args).output().expect("run python");
    assert!(
        out.status.success(),
        "giraf_read.py {}: {}\n{}",
        args.join(" "),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("json from giraf_read.py")
}

#[test]
fn python_reads_the_motion_the_shards_and_the_amass_export() {
    if !wheel_present() {
        return;
    }
    let Some(python) = read_python() else { return };
    let dir = std::env::temp_dir().join(format!("giraf-export-python-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let stem = sample_and_export(
        &dir,
        "fridge",
        "open the refrigerator with the left hand",
        "refrigerator",
        1,
    );
    let s = |ext: &str| format!("{}{ext}", stem.display());
    // The AMASS export, played by numpy code written from the AMASS layout.
    let check = python_json(
        &python,
        &["check", &s(".amass.npz"), &s(".smplx_body.npz"), &s(".positions.json")],
    );
    let e = check["max_joint_error_m"].as_f64().unwrap();
    assert!(e < 0.01, "AMASS joints {e} m from ours");
    eprintln!("AMASS export against our forward kinematics: {e:e} m");
    // The motion file.
    let m = python_json(&python, &["motion", &s(".sample.json")]);
    let positions: serde_json::Value =
        serde_json::from_slice(&std::fs::read(s(".positions.json")).unwrap()).unwrap();
    assert_eq!(
        m["frames"].as_u64().unwrap() as usize,
        positions["positions"].as_array().unwrap().len()
    );
    assert_eq!(m["joints"], 52);
    // A corpus shard.
    let corpus = dir.join("corpus");
    giraf(&[
        "data",
        "synth",
        "--out",
        corpus.to_str().unwrap(),
        "--sequences",
        "3",
        "--seed",
        "5",
        "--bps-points",
        "64",
    ]);
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(corpus.join("manifest.json")).unwrap()).unwrap();
    let shard = &manifest["shards"][0];
    let read = python_json(
        &python,
        &["shard", corpus.join(shard["file"].as_str().unwrap()).to_str().unwrap()],
    );
    assert_eq!(read["sequences"], shard["sequences"], "{read} vs {shard}");
    assert_eq!(read["frames"], shard["frames"], "{read} vs {shard}");
    assert_eq!(read["rotations_6d"], serde_json::json!([52, 6]));
    let _ = std::fs::remove_dir_all(&dir);
}
