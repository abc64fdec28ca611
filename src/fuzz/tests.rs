//! The fuzzers' seed corpora. Seeds that can be made in memory are written here (and by the
//! text, SMPL-X and ParaHome test modules, which have the writers) into `fuzz/seeds/<target>/`
//! with `GIRAF_WRITE_FUZZ_SEEDS=1 cargo test --lib seed`; files the repo already holds are
//! listed in [`super::repo_seeds`] and read where they are. Without the variable these tests
//! check that the committed seeds exist, so a target never starts from nothing.
use std::path::PathBuf;

use super::*;

use giraf_core::fuzz_inputs::seeds_dir;

/// Writes one seed (with `GIRAF_WRITE_FUZZ_SEEDS=1`) or checks that it is committed, then runs it
/// through its target: a seed is a valid input.
pub(crate) fn seed(target_name: &str, name: &str, bytes: &[u8]) {
    assert!(target(target_name).is_some(), "no fuzz target {target_name}");
    giraf_core::fuzz_inputs::seed(target_name, name, bytes);
    run(target_name, bytes);
}

#[test]
fn seed_weights() {
    let model = weights_config().init(&device());
    seed(
        "burnpack_weights",
        "f32.bpk",
        &crate::model::bundle::weights_bytes(&model, "f32").unwrap(),
    );
    seed(
        "burnpack_weights",
        "f16.bpk",
        &crate::model::bundle::weights_bytes_f16(&model, "f16").unwrap(),
    );
}

/// A corpus of two short sequences (an interaction and a walk, 20 frames each) with 16 basis
/// points, written by the corpus writer and packed as [`Files`].
#[test]
fn seed_corpus() {
    use crate::data::corpus::{CorpusConfig, CorpusWriter};
    let rig = giraf_core::test_support::test_rig();
    let dir = std::env::temp_dir().join(format!("giraf-fuzz-seed-corpus-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let bps = crate::features::bps::BpsConfig { num_points: 16, ..Default::default() };
    let config = CorpusConfig {
        sequences: 2,
        shard_sequences: 1,
        bps: bps.clone(),
        ..CorpusConfig::default()
    };
    let mut writer = CorpusWriter::new(&dir, config).unwrap();
    for (sequence, object) in short_sequences(20) {
        let record = crate::data::corpus::record(
            &rig.skeleton,
            sequence,
            object.as_ref(),
            "train",
            &bps,
            crate::data::labels::DEFAULT_NEAR_OBJECT_M,
        )
        .unwrap();
        writer.push(record).unwrap();
    }
    let manifest = writer.finish(serde_json::Value::Null).unwrap();
    let mut files = Files::new();
    files.add("manifest.json", std::fs::read(dir.join("manifest.json")).unwrap());
    for s in &manifest.shards {
        files.add(&s.file, std::fs::read(dir.join(&s.file)).unwrap());
    }
    let _ = std::fs::remove_dir_all(&dir);
    let (_, sequences) = crate::data::corpus::read_corpus_from(
        "manifest.json",
        files.get("manifest.json").unwrap(),
        None,
        |n| Ok((n.to_string(), files.get(n).unwrap().to_vec())),
    )
    .unwrap();
    assert_eq!(sequences.len(), 2);
    seed("corpus", "two-sequences.files", &files.pack());
}

/// The first synthetic interaction and locomotion sequences, cut to `frames`.
fn short_sequences(
    frames: usize,
) -> Vec<(crate::data::sequence::MotionSequence, Option<crate::object::ArticulatedObject>)> {
    use crate::data::corpus::{plan, run_job, CorpusConfig, JobKind};
    let rig = giraf_core::test_support::test_rig();
    let limits = crate::data::limits::JointLimits::new(&rig);
    let jobs = plan(&CorpusConfig { sequences: 40, seed: 2, ..CorpusConfig::default() });
    [JobKind::Interaction, JobKind::Locomotion]
        .into_iter()
        .map(|kind| {
            let job = jobs.iter().find(|j| j.kind == kind).expect("the plan has both kinds");
            let (mut s, object) = run_job(&rig, &limits, job).unwrap();
            s.poses.truncate(frames);
            if !s.object_states.is_empty() {
                s.object_states.truncate(frames);
            }
            s.hand_contact.truncate(frames);
            s.foot_contact.truncate(frames);
            s.segments.retain(|g| g.start < frames);
            for g in &mut s.segments {
                g.end = g.end.min(frames);
            }
            (s, object)
        })
        .collect()
}

/// A short synthetic clip in the motion JSON form `giraf sample` writes, with and without its
/// object.
#[test]
fn seed_motion_json() {
    let (sequence, _) = short_sequences(12).swap_remove(0);
    let request = Request { prompt: "open the fridge".into(), ..Request::default() };
    let scene = request.scene(&shipped_body().skeleton.rest_pose(), &[]).unwrap();
    let generated =
        crate::generate::Generated { sequence, frames: vec![], decoding: Default::default() };
    let with_object = crate::motion_file::MotionFile::of(&generated, &scene, 3);
    seed("motion_json", "with-object.json", with_object.to_json().as_bytes());
    let without =
        crate::motion_file::MotionFile { object: None, object_state: Vec::new(), ..with_object };
    seed("motion_json", "body-only.json", without.to_json().as_bytes());
}

#[test]
fn seed_requests_and_share_links() {
    let full = Request {
        prompt: "swing the fridge door open with your left hand".into(),
        object: "microwave".into(),
        seed: 42,
        ..Request::default()
    };
    seed("share_link", "default.txt", Request::default().share_fragment().as_bytes());
    seed("share_link", "microwave.txt", full.share_fragment().as_bytes());
    seed(
        "share_link",
        "legacy.txt",
        b"#prompt=open%20the%20drawer&object=drawer&x=0.5&z=-1&seed=7",
    );
    seed("config_json", "request.json", serde_json::to_string(&full).unwrap().as_bytes());
    seed("config_json", "bert-config.json", TEXT_CONFIG_JSON.as_bytes());
}

#[test]
fn every_target_has_seeds_and_the_repo_seeds_exist() {
    let root = PathBuf::from(crate::REPO_ROOT);
    for (target_name, path) in repo_seeds() {
        assert!(target(target_name).is_some(), "fuzz/repo-seeds.txt names no target {target_name}");
        assert!(root.join(path).is_file(), "fuzz/repo-seeds.txt: {path} is missing");
    }
    for t in TARGETS {
        let generated = std::fs::read_dir(seeds_dir(t.name)).map(|d| d.count()).unwrap_or(0);
        let repo = repo_seeds().iter().filter(|(n, _)| *n == t.name).count();
        assert!(generated + repo > 0, "fuzz target {} has no seeds", t.name);
    }
    // The seed writers of giraf-core's tests name their target by folder: each must be one.
    for e in std::fs::read_dir(root.join("fuzz/seeds")).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().into_owned();
        assert!(target(&name).is_some(), "fuzz/seeds/{name} belongs to no fuzz target");
    }
}

#[test]
fn files_pack_and_unpack() {
    let mut f = Files::new();
    f.add("a.json", b"{}".to_vec()).add("seq/s1/x.pkl", vec![0, 1, 2]).add("", vec![]);
    assert_eq!(Files::unpack(&f.pack()), f);
    // Truncated framing ends the list instead of failing.
    let packed = f.pack();
    for n in 0..packed.len() {
        let _ = Files::unpack(&packed[..n]);
    }
}
