//! Fuzz targets: every decoder of bytes from outside, as one table that the coverage-guided
//! fuzzer (`fuzz/`, cargo-fuzz on nightly; `scripts/fuzz.sh`) and the test command's short
//! seeded run (`tests/fuzz_replay.rs`, stable) both call. A target must never panic, abort,
//! hang or allocate without bound on any input: a malformed file is an `Err` naming it. Where a
//! decoder has a round trip (a share link, an object GLB that loads), the target also checks
//! that the round trip holds, so the fuzzer finds wrong answers as well as crashes.
//!
//! Native only: the page's decoders are the same functions, compiled to wasm.
#![cfg(not(target_arch = "wasm32"))]

mod limited_alloc;
mod mutate;

use std::sync::OnceLock;

use burn::tensor::Device;

pub use giraf_core::fuzz_inputs::{text_config, Files, PARAHOME_FILES, TEXT_CONFIG_JSON};
pub use limited_alloc::{LimitedAllocator, MAX_ALLOCATION_BYTES};
pub use mutate::Mutator;

use crate::body::Body;
use crate::model::bundle::ModelConfig;
use crate::model::DenoiserConfig;
use crate::request::Request;

/// One fuzz target: a decoder of outside bytes, as the product calls it.
pub struct Target {
    /// Also the name of its cargo-fuzz binary (`fuzz/fuzz_targets/<name>.rs`).
    pub name: &'static str,
    /// What the bytes are and who passes them in.
    pub input: &'static str,
    pub run: fn(&[u8]),
}

/// Every target, in the order docs/reliability.md lists them.
pub const TARGETS: &[Target] = &[
    Target {
        name: "object_glb",
        input: "an object GLB uploaded in the page (add_object_glb, then the viewer) or given to the CLI",
        run: object_glb,
    },
    Target { name: "body_glb", input: "the skinned body GLB (assets/body.glb, --body)", run: body_glb },
    Target { name: "smplx_npz", input: "an SMPL-X motion .npz (giraf data import)", run: smplx_npz },
    Target {
        name: "parahome_sequence",
        input: "a ParaHome sequence folder: pickles (plain, numpy, torch) and JSON, packed as Files",
        run: parahome_sequence,
    },
    Target {
        name: "burnpack_weights",
        input: "denoiser / evaluator weights (denoiser.bpk, f32 or f16)",
        run: burnpack_weights,
    },
    Target {
        name: "safetensors_text",
        input: "text-encoder weights (model.safetensors, f32 / f16 / the compact q8 form)",
        run: safetensors_text,
    },
    Target { name: "tokenizer_json", input: "a WordPiece tokenizer.json", run: tokenizer_json },
    Target {
        name: "config_json",
        input: "every JSON config: model, training, DNO, evaluator, BERT, statistics, start pose, request",
        run: config_json,
    },
    Target {
        name: "corpus",
        input: "a corpus folder: manifest.json and its safetensors shards, packed as Files",
        run: corpus,
    },
    Target { name: "motion_json", input: "a motion JSON for giraf export", run: motion_json },
    Target { name: "share_link", input: "the fragment of a share link (#r=…)", run: share_link },
];

/// Seeds the repo already holds, as `(target, path from the repo root)`, from
/// `fuzz/repo-seeds.txt` (which scripts/fuzz.sh reads too); generated seeds are in
/// `fuzz/seeds/<target>/` (see the tests).
pub fn repo_seeds() -> Vec<(&'static str, &'static str)> {
    include_str!("../../fuzz/repo-seeds.txt")
        .lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'))
        .map(|l| l.split_once(' ').expect("fuzz/repo-seeds.txt: <target> <path> per line"))
        .collect()
}

/// The target named `name`.
pub fn target(name: &str) -> Option<&'static Target> {
    TARGETS.iter().find(|t| t.name == name)
}

/// Runs the target `name` on `data`; the cargo-fuzz binaries are this one call.
pub fn run(name: &str, data: &[u8]) {
    (target(name).unwrap_or_else(|| panic!("no fuzz target {name:?}")).run)(data)
}

fn device() -> Device {
    Device::flex()
}

/// The shipped model's config: uploads are featurised with its BPS settings.
fn shipped_denoiser() -> &'static DenoiserConfig {
    static C: OnceLock<DenoiserConfig> = OnceLock::new();
    C.get_or_init(|| {
        ModelConfig::parse(
            include_bytes!("../../assets/model/config.json"),
            "assets/model/config.json",
        )
        .expect("the shipped model config parses")
        .denoiser
    })
}

fn shipped_body() -> &'static Body {
    static B: OnceLock<Body> = OnceLock::new();
    B.get_or_init(|| {
        Body::from_glb(include_bytes!("../../assets/body.glb"), "assets/body.glb")
            .expect("the shipped body loads")
    })
}

/// A small denoiser for the weights target: loading is the code under test, not the size.
pub fn weights_config() -> DenoiserConfig {
    DenoiserConfig {
        d_model: 16,
        n_layers: 1,
        n_heads: 2,
        d_ff: 16,
        dropout: 0.0,
        window_frames: 8,
        fps: 15.0,
        max_prefix_frames: 2,
        text_dim: 4,
        bps_points: 8,
        bps_seed: 0,
        bps_motion_indices: vec![0, 3],
        bps_contact_threshold_m: 0.02,
        near_object_m: crate::data::labels::PAPER_NEAR_OBJECT_M,
        text_dropout: 0.0,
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
    }
}

fn object_glb(data: &[u8]) {
    let Ok((_, object)) = crate::request::upload_object(data, "upload.glb", shipped_denoiser())
    else {
        return;
    };
    // What the viewer does with the same bytes (`Viewer::set_object_glb`).
    let loaded = crate::demo_scene::LoadedObject::new(
        object.clone(),
        crate::features::bps::BpsConfig {
            num_points: crate::demo_scene::VIEWER_BPS_POINTS,
            ..Default::default()
        },
    );
    if let Ok(loaded) = loaded {
        let (lo, hi) = loaded.state_range();
        for m in loaded.static_meshes(0.0f32.clamp(lo, hi)) {
            assert!(m.world_from_mesh.is_finite(), "an object that loads has finite transforms");
        }
    }
    // An object that loads writes back a GLB that loads.
    let glb = object.to_glb().expect("an object that loads writes a GLB");
    crate::object::ArticulatedObject::from_glb(&glb, "written.glb")
        .expect("the GLB written from a loaded object loads again");
}

fn body_glb(data: &[u8]) {
    if let Ok(body) = Body::from_glb(data, "body.glb") {
        // What the viewer does with it (`Viewer::set_body_glb`).
        let _ = crate::demo_scene::skinned_mesh(&body);
        let _ = body.rest_skinning_matrices();
    }
}

fn smplx_npz(data: &[u8]) {
    let _ = crate::body::smplx_npz::load_smplx_npz(data, "motion.npz");
}

fn parahome_sequence(data: &[u8]) {
    let files = Files::unpack(data);
    // One folder per thread, rewritten for every input: the reader reads folders.
    let root = std::env::temp_dir().join(format!(
        "giraf-fuzz-parahome-{}-{:?}",
        std::process::id(),
        std::thread::current().id()
    ));
    let _ = std::fs::remove_dir_all(&root);
    for (name, bytes) in files.iter() {
        if !PARAHOME_FILES.contains(&name) {
            continue;
        }
        let path = root.join(name);
        std::fs::create_dir_all(path.parent().expect("the names have folders"))
            .expect("the temporary folder can be written");
        std::fs::write(&path, bytes).expect("the temporary folder can be written");
    }
    if root.join("seq/s1").is_dir() {
        let _ =
            crate::data::parahome::load_sequence(&root.join("seq/s1"), &shipped_body().skeleton);
    }
    let _ = std::fs::remove_dir_all(&root);
}

fn burnpack_weights(data: &[u8]) {
    let mut denoiser = weights_config().init(&device());
    let _ = crate::model::bundle::load_weights(&mut denoiser, data.to_vec(), "denoiser.bpk");
}

fn safetensors_text(data: &[u8]) {
    let config = text_config();
    let _ = crate::text::BertModel::from_safetensors(&config, data, "model.safetensors", &device());
    if let Ok(compact) = crate::text::compact::compact_q8(data, "model.safetensors") {
        assert!(crate::text::compact::is_compact(&compact), "compact_q8 writes the compact form");
        let _ = crate::text::BertModel::from_safetensors(
            &config,
            &compact,
            "model.q8.safetensors",
            &device(),
        );
    }
}

fn tokenizer_json(data: &[u8]) {
    let Ok(t) = crate::text::Tokenizer::from_json(data, "tokenizer.json") else { return };
    let Ok(t) = t.with_max_len(32) else { return };
    for text in ["open the fridge", "Öffne den Kühlschrank, bitte!", "\u{0}\u{200b}漢字 x", ""]
    {
        let _ = t.encode(text);
    }
    let _ = t.encode_batch(&["close the drawer", "a b c d e f g h i j k l m n o p q r s t u v w"]);
}

fn config_json(data: &[u8]) {
    let _ = ModelConfig::parse(data, "config.json");
    let _ = crate::train::TrainConfig::parse(data, "train.json");
    let _ = crate::dno::DnoConfig::parse(data, "dno.json");
    let _ = crate::eval::evaluator::EvaluatorFile::parse(data, "evaluator.json");
    let _ = crate::text::BertConfig::from_json(data, "config.json");
    if let Ok(stats) = serde_json::from_slice::<crate::model::motion_features::MotionStats>(data) {
        let _ = stats.validate(shipped_denoiser().layout().width(), "stats.json");
    }
    if let Ok(p) = serde_json::from_slice::<crate::generate::StartPose>(data) {
        let _ = p.to_pose("start_pose.json");
    }
    if let Ok(r) = Request::parse(data, "request") {
        let _ = r.scene(&shipped_body().skeleton.rest_pose(), &[]);
        share_round_trip(&r);
    }
}

fn corpus(data: &[u8]) {
    let files = Files::unpack(data);
    let Some(manifest) = files.get("manifest.json") else { return };
    let _ = crate::data::corpus::read_corpus_from("manifest.json", manifest, None, |name| {
        files
            .get(name)
            .map(|b| (name.to_string(), b.to_vec()))
            .ok_or_else(|| crate::Error::invalid(format!("{name}: No such file")))
    });
}

fn motion_json(data: &[u8]) {
    let Ok((seq, object)) = crate::motion_file::MotionFile::read_sequence(data, "motion.json")
    else {
        return;
    };
    // What `giraf export` does next; a motion that loads must export.
    let body = shipped_body();
    crate::export::gltf_animation::sequence_to_glb(body, object.as_ref(), &seq)
        .expect("a motion that loads exports as glTF");
    crate::export::bvh::sequence_to_bvh(&body.skeleton, &seq)
        .expect("a motion that loads exports as BVH");
}

fn share_link(data: &[u8]) {
    let Ok(fragment) = std::str::from_utf8(data) else { return };
    if let Ok(r) = Request::from_share_fragment(fragment) {
        share_round_trip(&r);
    }
}

/// A request that was accepted survives its own share link unchanged.
fn share_round_trip(r: &Request) {
    let again = Request::from_share_fragment(&r.share_fragment())
        .expect("the share link of an accepted request is accepted");
    assert!(again == *r, "a share link changes the request:\n{r:?}\n{again:?}");
}

#[cfg(test)]
pub(crate) mod tests;
