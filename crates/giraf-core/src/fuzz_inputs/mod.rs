//! What the fuzz targets (`giraf::fuzz`, in the crate above) and the seed writers in this crate's
//! tests share: the packed-folder format of multi-file inputs, the files of a ParaHome sequence,
//! the tiny BERT config, and the seed-file check. The targets themselves call training and
//! evaluation code too, so they live above this crate.
#![cfg(not(target_arch = "wasm32"))]

mod files;

pub use files::Files;

/// The files a ParaHome release holds for one sequence, relative to the release root; nothing
/// else is written.
pub const PARAHOME_FILES: &[&str] = &[
    "seq/s1/object_transformations.pkl",
    "seq/s1/joint_states.pkl",
    "seq/s1/text_annotation.json",
    "seq/s1/text_annotations.json",
    "seq/s1/joint_positions.pkl",
    "seq/s1/object_in_scene.json",
    "smplx_seq/s1/smplx_pose.pkl",
    "smplx_seq/s1/smplx_params.pkl",
    "joint_info.pkl",
];

/// A small BERT for the safetensors target (the names and shapes MiniLM has, smaller).
pub fn text_config() -> crate::text::BertConfig {
    crate::text::BertConfig::from_json(TEXT_CONFIG_JSON.as_bytes(), "config.json")
        .expect("the fuzz BERT config parses")
}

pub const TEXT_CONFIG_JSON: &str = r#"{"model_type": "bert", "vocab_size": 12, "hidden_size": 8,
 "num_attention_heads": 2, "num_hidden_layers": 1, "intermediate_size": 16,
 "max_position_embeddings": 16, "type_vocab_size": 2, "layer_norm_eps": 1e-12}"#;

/// The seed folder of a fuzz target.
pub fn seeds_dir(target: &str) -> std::path::PathBuf {
    std::path::Path::new(crate::REPO_ROOT).join("fuzz/seeds").join(target)
}

/// Writes one seed into `fuzz/seeds/<target>/` (with `GIRAF_WRITE_FUZZ_SEEDS=1`) or checks that
/// it is committed. Every committed seed then runs through its target in the test command
/// (`tests/fuzz_replay.rs`), and `giraf::fuzz`'s tests refuse a seed folder no target owns.
#[cfg(any(test, feature = "test-support"))]
pub fn seed(target: &str, name: &str, bytes: &[u8]) {
    let path = seeds_dir(target).join(name);
    if std::env::var_os("GIRAF_WRITE_FUZZ_SEEDS").is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, bytes).unwrap();
    } else {
        assert!(
            path.is_file(),
            "{} is missing: write the seeds with GIRAF_WRITE_FUZZ_SEEDS=1 cargo test --lib seed",
            path.display()
        );
    }
}
