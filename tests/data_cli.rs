//! The data CLI end to end on a tiny corpus: synth → quality → preview (glb, bvh), and the
//! errors a user gets for bad input.
use std::process::Command;

fn giraf(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_giraf"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run giraf")
}

#[test]
fn synth_quality_preview() {
    let dir = std::env::temp_dir().join(format!("giraf-data-cli-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let d = dir.to_str().unwrap();
    let out = giraf(&[
        "data",
        "synth",
        "--out",
        d,
        "--sequences",
        "8",
        "--seed",
        "5",
        "--bps-points",
        "64",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("wrote 8 sequences"), "{stdout}");
    // Off a terminal the progress bar is not drawn; one summary line says how it went.
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("synth: 8/8 in") && !stderr.contains('\r'), "{stderr:?}");
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["sequences"].as_array().unwrap().len(), 8);
    let first_interaction =
        manifest["sequences"].as_array().unwrap().iter().find(|s| !s["object"].is_null()).unwrap()
            ["id"]
            .as_str()
            .unwrap()
            .to_string();

    let out =
        giraf(&["data", "quality", "--data", d, "--json", dir.join("q.json").to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("q.json")).unwrap()).unwrap();
    assert_eq!(report["limit_violations"], 0);
    assert!(String::from_utf8_lossy(&out.stdout).contains("foot skating"));

    for ext in ["glb", "bvh"] {
        let file = dir.join(format!("preview.{ext}"));
        let out = giraf(&[
            "data",
            "preview",
            "--data",
            d,
            "--ids",
            &first_interaction,
            "--out",
            file.to_str().unwrap(),
        ]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        assert!(std::fs::metadata(&file).unwrap().len() > 1000);
    }

    // Bad input: unknown id, unknown output type, missing corpus.
    let out = giraf(&[
        "data",
        "preview",
        "--data",
        d,
        "--ids",
        "nope",
        "--out",
        dir.join("x.glb").to_str().unwrap(),
    ]);
    assert!(
        !out.status.success()
            && String::from_utf8_lossy(&out.stderr).contains("no sequence \"nope\"")
    );
    let out =
        giraf(&["data", "preview", "--data", d, "--out", dir.join("x.txt").to_str().unwrap()]);
    assert!(
        !out.status.success()
            && String::from_utf8_lossy(&out.stderr).contains(".png, .glb or .bvh")
    );
    let out = giraf(&["data", "quality", "--data", dir.join("missing").to_str().unwrap()]);
    assert!(
        !out.status.success() && String::from_utf8_lossy(&out.stderr).contains("manifest.json")
    );
    let _ = std::fs::remove_dir_all(&dir);
}
