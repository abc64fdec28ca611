//! Corpus generation: plans the jobs for a seed (splits, locomotion vs interactions,
//! augmented copies), runs them on worker threads, labels every sequence, writes shards per
//! split in job order (so the output is identical for a seed whatever the thread count),
//! computes normalisation statistics on the train split only, and writes the manifest.
//!
//! Splits: `train` and `val` draw objects, sizes and placements from the same distribution
//! (drawer, microwave, refrigerator, washing machine); `test` draws unseen placements (farther
//! from the origin) and scales (outside the train range), and holds every closet — the closet
//! never appears in train or val, as in the paper's generalisation case.
#![cfg(not(target_arch = "wasm32"))]
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;

use serde::{Deserialize, Serialize};

use super::augment::{augment, Augmentation};
use super::labels::Labeller;
use super::limits::JointLimits;
use super::rig::Rig;
use super::sequence::{MotionSequence, FPS};
use super::shard::{write_shard, Record, SequenceEntry, SHARD_FORMAT};
use super::stats::{FeatureStats, StatsAccumulator};
use super::synth::{
    sample_interaction, sample_locomotion, sample_scene_locomotion, Split, TRAIN_SCALE_RANGE,
};
use super::text::{APPROACH_PHRASES, HAND_PHRASES, LOCOMOTION_TEMPLATES, TEMPLATES};
use crate::error::{Error, Result};
use crate::features::BpsConfig;
use crate::object::ArticulatedObject;
use crate::rng::SplitMix64;
use crate::skeleton::joints::{HAND_EFFECTOR_NAMES, JOINT_NAMES};
use crate::skeleton::Skeleton;

/// Settings of `giraf data synth`; saved in the manifest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct CorpusConfig {
    /// Total number of sequences (all splits, augmented copies included).
    pub sequences: usize,
    pub seed: u64,
    /// Share of the corpus in val and test.
    pub val_fraction: f32,
    pub test_fraction: f32,
    /// Share of locomotion-only clips in each split (the BABEL side of mixed-domain training).
    pub locomotion_fraction: f32,
    /// Share of those locomotion clips that have an object in the scene which the person walks
    /// up to, past or away from without touching (`synth::sample_scene_locomotion`). Corpora
    /// written before it existed read 0.
    #[serde(default)]
    pub scene_locomotion_fraction: f32,
    /// Share of the scene stops that start standing in front of the object, facing it, where
    /// every generation starts (`synth::STOP_FROM_FRONT_M`); the rest walk in from an oblique
    /// start. Corpora written before it existed read 0, and 0 writes them again byte for byte.
    #[serde(default)]
    pub stops_from_front_fraction: f32,
    /// Share of train interactions that are augmented copies of other train interactions.
    pub augmented_fraction: f32,
    /// The labels' near-object distance (m): frames with every joint farther than this from the
    /// object are locomotion (`labels::DEFAULT_NEAR_OBJECT_M`, why there). A model trained on
    /// the corpus takes it into its config, and its sampler switches the object on at the same
    /// distance. Corpora written before it existed read the paper's 0.5 m.
    #[serde(default = "super::labels::paper_near_object_m")]
    pub near_object_m: f32,
    /// Sequences per shard file.
    pub shard_sequences: usize,
    pub bps: BpsConfig,
    /// Worker threads (0: all cores).
    pub threads: usize,
}

impl Default for CorpusConfig {
    fn default() -> Self {
        Self {
            sequences: 2000,
            seed: 0,
            val_fraction: 0.08,
            test_fraction: 0.1,
            // A third of the corpus: interactions are also walks (every one starts with an
            // approach), so locomotion clips need not dominate; more than half of those have
            // an object in view, the case the network used to open whatever the text said.
            locomotion_fraction: 0.32,
            scene_locomotion_fraction: 0.55,
            stops_from_front_fraction: 0.0,
            augmented_fraction: 0.35,
            near_object_m: super::labels::DEFAULT_NEAR_OBJECT_M,
            shard_sequences: 200,
            bps: BpsConfig::default(),
            threads: 0,
        }
    }
}

/// What one job makes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum JobKind {
    Locomotion,
    /// Locomotion beside an object that stays untouched.
    SceneLocomotion,
    Interaction,
    /// An augmented copy of the interaction with seed `parent_seed`.
    Augmented {
        parent_seed: u64,
        parent_id: String,
        augmentation: Augmentation,
    },
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Job {
    pub id: String,
    pub split: Split,
    pub seed: u64,
    pub kind: JobKind,
    /// The corpus's [`CorpusConfig::stops_from_front_fraction`] (scene locomotion only).
    #[serde(default)]
    pub stops_from_front: f32,
}

fn mix(seed: u64, a: u64) -> u64 {
    SplitMix64::new(seed ^ a.wrapping_mul(0x9E37_79B9_7F4A_7C15)).next_u64()
}

/// The jobs of a corpus, in output order (train, val, test).
pub fn plan(config: &CorpusConfig) -> Vec<Job> {
    let n = config.sequences;
    let n_test = ((n as f32) * config.test_fraction).round() as usize;
    let n_val = ((n as f32) * config.val_fraction).round() as usize;
    let n_train = n - n_test - n_val;
    let mut jobs = Vec::with_capacity(n);
    let mut rng = SplitMix64::new(mix(config.seed, 0xA06));
    let mut counter = 0u64;
    for (split, count) in [(Split::Train, n_train), (Split::Val, n_val), (Split::Test, n_test)] {
        let loco = ((count as f32) * config.locomotion_fraction).round() as usize;
        let scene = ((loco as f32) * config.scene_locomotion_fraction).round() as usize;
        let inter = count - loco;
        let aug = if split == Split::Train {
            ((inter as f32) * config.augmented_fraction).round() as usize
        } else {
            0
        };
        let base = inter - aug;
        let mut bases: Vec<(u64, String)> = Vec::new();
        for k in 0..count {
            counter += 1;
            let seed = mix(config.seed, counter);
            let (prefix, kind) = if k < scene {
                ("scene", JobKind::SceneLocomotion)
            } else if k < loco {
                ("loco", JobKind::Locomotion)
            } else if k < loco + base || bases.is_empty() {
                ("synth", JobKind::Interaction)
            } else {
                let (parent_seed, parent_id): (u64, String) =
                    bases[(k - loco - base) % bases.len()].clone();
                (
                    "aug",
                    JobKind::Augmented {
                        parent_seed,
                        parent_id,
                        augmentation: Augmentation::sample(&mut rng, TRAIN_SCALE_RANGE),
                    },
                )
            };
            let id = format!("{}-{prefix}-{k:05}", split.name());
            if kind == JobKind::Interaction {
                bases.push((seed, id.clone()));
            }
            let stops_from_front = config.stops_from_front_fraction;
            jobs.push(Job { id, split, seed, kind, stops_from_front });
        }
    }
    jobs
}

/// Runs one job.
pub fn run_job(
    rig: &Rig,
    limits: &JointLimits,
    job: &Job,
) -> Result<(MotionSequence, Option<ArticulatedObject>)> {
    match &job.kind {
        JobKind::Locomotion => {
            Ok((sample_locomotion(rig, limits, job.id.clone(), job.seed)?, None))
        }
        JobKind::SceneLocomotion => {
            let (s, o) = sample_scene_locomotion(
                rig,
                limits,
                job.id.clone(),
                job.seed,
                job.split,
                job.stops_from_front as f64,
            )?;
            Ok((s, Some(o)))
        }
        JobKind::Interaction => {
            let (s, o) = sample_interaction(rig, limits, job.id.clone(), job.seed, job.split)?;
            Ok((s, Some(o)))
        }
        JobKind::Augmented { parent_seed, parent_id, augmentation } => {
            let (parent, obj) =
                sample_interaction(rig, limits, parent_id.clone(), *parent_seed, job.split)?;
            let (s, o) = augment(rig, limits, &parent, &obj, augmentation, job.id.clone())?;
            Ok((s, Some(o)))
        }
    }
}

/// The manifest written beside the shards.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Manifest {
    pub format: String,
    pub fps: f32,
    pub config: CorpusConfig,
    pub joint_names: Vec<String>,
    pub effector_names: Vec<String>,
    /// Sequence counts per split, action, hand use and object category.
    pub counts: serde_json::Value,
    /// Total and per-split durations in seconds.
    pub durations_secs: serde_json::Value,
    pub shards: Vec<ShardEntry>,
    pub sequences: Vec<SequenceEntry>,
    /// The text templates the labels were drawn from.
    pub templates: serde_json::Value,
    /// File with the train-split normalisation statistics.
    pub stats_file: String,
    /// Generation wall time and rate.
    pub generation: serde_json::Value,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ShardEntry {
    pub file: String,
    pub split: String,
    pub sequences: usize,
    pub frames: usize,
}

pub fn templates_json() -> serde_json::Value {
    serde_json::json!({
        "interaction": TEMPLATES.iter().map(|(a, t)| (a.to_string(), t.to_vec())).collect::<std::collections::BTreeMap<_, _>>(),
        "objects": crate::object::CATEGORIES.iter().map(|c| (c.name.to_string(), c.phrases.to_vec())).collect::<std::collections::BTreeMap<_, _>>(),
        "hands": HAND_PHRASES.iter().map(|(a, t)| (a.to_string(), t.to_vec())).collect::<std::collections::BTreeMap<_, _>>(),
        "approach": APPROACH_PHRASES,
        "locomotion": LOCOMOTION_TEMPLATES,
        "items": super::text::ITEM_TEMPLATES.iter().map(|(a, t)| (a.to_string(), t.to_vec())).collect::<std::collections::BTreeMap<_, _>>(),
        "item_names": super::text::ITEMS.iter().map(|(a, t)| (a.to_string(), t.to_vec())).collect::<std::collections::BTreeMap<_, _>>(),
        "scene_locomotion": super::text::SCENE_LOCOMOTION_TEMPLATES.iter().map(|(a, t)| (a.to_string(), t.to_vec())).collect::<std::collections::BTreeMap<_, _>>(),
    })
}

/// Writes labelled sequences (already split) to `out`: shards per split, stats on train,
/// manifest. `items` must be in output order. Used by the synthetic corpus and the ParaHome
/// import alike.
pub struct CorpusWriter {
    out: std::path::PathBuf,
    config: CorpusConfig,
    buffers: std::collections::BTreeMap<String, Vec<Record>>,
    shard_counts: std::collections::BTreeMap<String, usize>,
    shards: Vec<ShardEntry>,
    entries: Vec<SequenceEntry>,
    stats: StatsAccumulator,
}

impl CorpusWriter {
    pub fn new(out: &Path, config: CorpusConfig) -> Result<Self> {
        super::labels::check_near_object_m(config.near_object_m)
            .map_err(|e| Error::invalid(format!("{}: {e}", out.display())))?;
        std::fs::create_dir_all(out).map_err(|e| Error::io(out.display().to_string(), e))?;
        // The manifest is what makes a folder a corpus, and it is written last. An older one
        // must not survive while its shards are being overwritten: a run killed halfway would
        // leave a corpus that loads with the wrong or missing sequences.
        let manifest = out.join("manifest.json");
        if manifest.exists() {
            std::fs::remove_file(&manifest)
                .map_err(|e| Error::io(manifest.display().to_string(), e))?;
        }
        Ok(Self {
            out: out.to_path_buf(),
            config,
            buffers: Default::default(),
            shard_counts: Default::default(),
            shards: Vec::new(),
            entries: Vec::new(),
            stats: StatsAccumulator::new(),
        })
    }

    pub fn push(&mut self, record: Record) -> Result<()> {
        if record.split == "train" {
            self.stats.add(&record.sequence, &record.labels);
        }
        let split = record.split.clone();
        self.buffers.entry(split.clone()).or_default().push(record);
        if self.buffers[&split].len() >= self.config.shard_sequences {
            self.flush(&split)?;
        }
        Ok(())
    }

    fn flush(&mut self, split: &str) -> Result<()> {
        let records = std::mem::take(self.buffers.entry(split.to_string()).or_default());
        if records.is_empty() {
            return Ok(());
        }
        let k = self.shard_counts.entry(split.to_string()).or_default();
        let file = format!("{split}-{:03}.safetensors", *k);
        *k += 1;
        let refs: Vec<&Record> = records.iter().collect();
        let bytes = write_shard(&refs, self.config.bps.num_points)?;
        crate::error::write_file(self.out.join(&file), &bytes)?;
        let frames = records.iter().map(|r| r.sequence.num_frames()).sum();
        for (index, r) in records.iter().enumerate() {
            let s = &r.sequence;
            self.entries.push(SequenceEntry {
                id: s.id.clone(),
                split: split.to_string(),
                shard: file.clone(),
                index,
                frames: s.num_frames(),
                fps: s.fps,
                text: s.text.clone(),
                action: s.action,
                hands: s.hands,
                object: s.object.as_ref().map(|o| o.0.clone()),
                placement: s.object.as_ref().map(|o| o.1),
                segments: s.segments.clone(),
                provenance: s.provenance.clone(),
            });
        }
        self.shards.push(ShardEntry {
            file,
            split: split.to_string(),
            sequences: records.len(),
            frames,
        });
        Ok(())
    }

    /// Flushes the remaining shards and writes `stats.json` and `manifest.json`.
    pub fn finish(mut self, generation: serde_json::Value) -> Result<Manifest> {
        let splits: Vec<String> = self.buffers.keys().cloned().collect();
        for s in splits {
            self.flush(&s)?;
        }
        let stats: FeatureStats = self.stats.finish();
        crate::error::write_file(
            self.out.join("stats.json"),
            serde_json::to_string_pretty(&stats).unwrap().as_bytes(),
        )?;
        let mut counts = serde_json::Map::new();
        let mut durations = serde_json::Map::new();
        let mut count_by = |key: &str, f: &dyn Fn(&SequenceEntry) -> String| {
            let mut m = std::collections::BTreeMap::<String, usize>::new();
            for e in &self.entries {
                *m.entry(f(e)).or_default() += 1;
            }
            counts.insert(key.into(), serde_json::to_value(m).unwrap());
        };
        count_by("split", &|e| e.split.clone());
        count_by("action", &|e| e.action.name().into());
        count_by("hands", &|e| e.hands.name().into());
        count_by("object", &|e| {
            e.object.as_ref().map(|o| o.category().to_string()).unwrap_or_else(|| "none".into())
        });
        count_by("generator", &|e| e.provenance.generator.clone());
        count_by("split_object", &|e| {
            format!(
                "{}/{}",
                e.split,
                e.object
                    .as_ref()
                    .map(|o| o.category().to_string())
                    .unwrap_or_else(|| "none".into())
            )
        });
        let total: f32 = self.entries.iter().map(|e| e.frames as f32 / e.fps).sum();
        durations.insert("total".into(), total.into());
        for split in ["train", "val", "test"] {
            let d: f32 = self
                .entries
                .iter()
                .filter(|e| e.split == split)
                .map(|e| e.frames as f32 / e.fps)
                .sum();
            durations.insert(split.into(), d.into());
        }
        let manifest = Manifest {
            format: SHARD_FORMAT.into(),
            fps: FPS,
            config: self.config.clone(),
            joint_names: JOINT_NAMES.iter().map(|s| s.to_string()).collect(),
            effector_names: HAND_EFFECTOR_NAMES.iter().map(|s| s.to_string()).collect(),
            counts: counts.into(),
            durations_secs: durations.into(),
            shards: self.shards,
            sequences: self.entries,
            templates: templates_json(),
            stats_file: "stats.json".into(),
            generation,
        };
        crate::error::write_file(
            self.out.join("manifest.json"),
            serde_json::to_string_pretty(&manifest).unwrap().as_bytes(),
        )?;
        Ok(manifest)
    }
}

/// Labels a sequence for storage.
pub fn record(
    skeleton: &Skeleton,
    seq: MotionSequence,
    object: Option<&ArticulatedObject>,
    split: &str,
    bps: &BpsConfig,
    near_object_m: f32,
) -> Result<Record> {
    let labels =
        Labeller::new(skeleton, object, bps)?.with_near_object_m(near_object_m).label(&seq)?;
    Ok(Record { sequence: seq, labels, split: split.to_string() })
}

/// Generates the synthetic corpus into `out`. `progress(done, total)` is called as jobs finish.
pub fn synthesize_corpus(
    skeleton: &Skeleton,
    out: &Path,
    config: &CorpusConfig,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Manifest> {
    let started = std::time::Instant::now();
    let rig = Rig::new(skeleton);
    let limits = JointLimits::new(&rig);
    let jobs = plan(config);
    let total = jobs.len();
    let threads = if config.threads == 0 {
        std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)
    } else {
        config.threads
    };
    let next = AtomicUsize::new(0);
    let mut writer = CorpusWriter::new(out, config.clone())?;
    let (tx, rx) = mpsc::sync_channel::<(usize, Result<Record>)>(threads * 4);
    let result = std::thread::scope(|scope| -> Result<()> {
        for _ in 0..threads {
            let tx = tx.clone();
            let (rig, limits, jobs, next) = (&rig, &limits, &jobs, &next);
            scope.spawn(move || loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                if i >= jobs.len() {
                    break;
                }
                let job = &jobs[i];
                let r = run_job(rig, limits, job)
                    .and_then(|(s, o)| {
                        record(
                            &rig.skeleton,
                            s,
                            o.as_ref(),
                            job.split.name(),
                            &config.bps,
                            config.near_object_m,
                        )
                    })
                    .map_err(|e| {
                        Error::invalid(format!("job {} (seed {}): {e}", job.id, job.seed))
                    });
                if tx.send((i, r)).is_err() {
                    break;
                }
            });
        }
        drop(tx);
        // Reorder: write strictly in job order so the corpus is the same for any thread count.
        let mut pending: std::collections::BTreeMap<usize, Record> = Default::default();
        let mut written = 0;
        for (i, r) in rx {
            match r {
                Ok(rec) => {
                    pending.insert(i, rec);
                }
                Err(e) => {
                    next.store(usize::MAX / 2, Ordering::Relaxed);
                    return Err(e);
                }
            }
            while let Some(rec) = pending.remove(&written) {
                writer.push(rec)?;
                written += 1;
                progress(written, total);
            }
        }
        Ok(())
    });
    result?;
    let secs = started.elapsed().as_secs_f64();
    writer.finish(serde_json::json!({ "wall_secs": secs, "sequences_per_sec": total as f64 / secs, "threads": threads }))
}

/// Reads a corpus back: the manifest and every sequence of `split` (all splits if `None`).
pub fn read_corpus(dir: &Path, split: Option<&str>) -> Result<(Manifest, Vec<MotionSequence>)> {
    let mpath = dir.join("manifest.json");
    let bytes = crate::error::read_file(&mpath)?;
    read_corpus_from(&mpath.display().to_string(), &bytes, split, |file| {
        let path = dir.join(file);
        Ok((path.display().to_string(), crate::error::read_file(&path)?))
    })
}

/// [`read_corpus`] over bytes: `manifest` (named `manifest_name` in errors) and `read_shard`,
/// which gives a shard file's name for errors and its bytes. The fuzzer reads corpora this way.
pub fn read_corpus_from(
    manifest_name: &str,
    manifest: &[u8],
    split: Option<&str>,
    mut read_shard: impl FnMut(&str) -> Result<(String, Vec<u8>)>,
) -> Result<(Manifest, Vec<MotionSequence>)> {
    let manifest: Manifest = serde_json::from_slice(manifest)
        .map_err(|e| Error::invalid(format!("{manifest_name}: {e}")))?;
    if manifest.format != SHARD_FORMAT {
        return Err(Error::invalid(format!(
            "{manifest_name}: format {:?}, expected {SHARD_FORMAT:?}",
            manifest.format
        )));
    }
    let mut out = Vec::new();
    for shard in &manifest.shards {
        if split.is_some_and(|s| s != shard.split) {
            continue;
        }
        // Shards sit beside the manifest; a manifest must not make the reader open other files.
        if shard.file.is_empty() || shard.file.contains(['/', '\\']) || shard.file.starts_with('.')
        {
            return Err(Error::invalid(format!(
                "{manifest_name}: shard file {:?} is not a plain file name beside the manifest",
                shard.file
            )));
        }
        let (name, bytes) = read_shard(&shard.file)?;
        let parsed = super::shard::Shard::parse(&bytes, &name)?;
        for entry in manifest.sequences.iter().filter(|e| e.shard == shard.file) {
            out.push(super::shard::sequence_from(entry, parsed.frames(entry.index)?)?);
        }
    }
    Ok((manifest, out))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::rig::tests::test_rig;

    fn temp_dir(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("giraf-corpus-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    fn small_config(threads: usize) -> CorpusConfig {
        CorpusConfig {
            sequences: 16,
            seed: 3,
            threads,
            shard_sequences: 5,
            bps: BpsConfig { num_points: 64, ..BpsConfig::default() },
            ..CorpusConfig::default()
        }
    }

    /// A near distance that is not a distance is refused before anything is written, naming the
    /// folder; a config written before the field existed reads the paper's 0.5 m.
    #[test]
    fn the_near_distance_is_checked_and_defaults_to_the_papers() {
        let dir = std::env::temp_dir().join(format!("giraf-near-{}", std::process::id()));
        for bad in [0.0, -1.0, f32::NAN, super::super::labels::MAX_NEAR_OBJECT_M + 0.1] {
            let config = CorpusConfig { near_object_m: bad, ..small_config(1) };
            let e = CorpusWriter::new(&dir, config).err().expect("refused").to_string();
            assert!(e.contains("near_object_m") && e.contains(&dir.display().to_string()), "{e}");
            assert!(!dir.exists(), "nothing written for {bad}");
        }
        let mut old = serde_json::to_value(small_config(1)).unwrap();
        old.as_object_mut().unwrap().remove("near_object_m");
        let read: CorpusConfig = serde_json::from_value(old).unwrap();
        assert_eq!(read.near_object_m, super::super::labels::PAPER_NEAR_OBJECT_M);
        assert_eq!(
            CorpusConfig::default().near_object_m,
            super::super::labels::DEFAULT_NEAR_OBJECT_M
        );
    }

    #[test]
    fn plan_holds_the_closet_out_of_training() {
        let jobs = plan(&CorpusConfig { sequences: 300, ..CorpusConfig::default() });
        assert_eq!(jobs.len(), 300);
        let count = |s: Split| jobs.iter().filter(|j| j.split == s).count();
        assert_eq!((count(Split::Train), count(Split::Val), count(Split::Test)), (246, 24, 30));
        assert!(jobs.iter().any(|j| matches!(j.kind, JobKind::Augmented { .. })));
        assert!(jobs
            .iter()
            .all(|j| !matches!(j.kind, JobKind::Augmented { .. }) || j.split == Split::Train));
        // Objects of train/val interactions are never closets (sampling is per split).
        let rig = test_rig();
        let limits = JointLimits::new(&rig);
        for j in jobs
            .iter()
            .filter(|j| j.split != Split::Test && j.kind == JobKind::Interaction)
            .take(12)
        {
            let (s, _) = run_job(&rig, &limits, j).unwrap();
            assert_ne!(s.object.unwrap().0.category(), "closet");
        }
    }

    /// Same seed → byte-identical shards whatever the thread count; reading back gives the
    /// generated sequences and labels.
    #[test]
    fn corpus_is_deterministic_and_round_trips() {
        let rig = test_rig();
        let (a, b) = (temp_dir("a"), temp_dir("b"));
        let ma = synthesize_corpus(&rig.skeleton, &a, &small_config(1), &mut |_, _| {}).unwrap();
        let mb = synthesize_corpus(&rig.skeleton, &b, &small_config(2), &mut |_, _| {}).unwrap();
        assert_eq!(ma.shards.len(), mb.shards.len());
        for s in &ma.shards {
            assert!(
                std::fs::read(a.join(&s.file)).unwrap() == std::fs::read(b.join(&s.file)).unwrap(),
                "{} differs between 1 and 2 threads",
                s.file
            );
        }
        assert_eq!(
            serde_json::to_value(&ma.sequences).unwrap(),
            serde_json::to_value(&mb.sequences).unwrap()
        );
        assert!(
            std::fs::read(a.join("stats.json")).unwrap()
                == std::fs::read(b.join("stats.json")).unwrap(),
            "stats differ"
        );
        let (manifest, seqs) = read_corpus(&a, None).unwrap();
        assert_eq!(seqs.len(), 16);
        assert!(manifest.counts["split"]["test"].as_u64().unwrap() > 0);
        let limits = JointLimits::new(&rig);
        let jobs = plan(&small_config(1));
        for stored in &seqs {
            let job = jobs.iter().find(|j| j.id == stored.id).unwrap();
            let (fresh, obj) = run_job(&rig, &limits, job).unwrap();
            assert_eq!(fresh.text, stored.text);
            assert_eq!(fresh.object_states, stored.object_states);
            assert_eq!(fresh.hand_contact, stored.hand_contact);
            for (p, q) in fresh.poses.iter().zip(&stored.poses) {
                assert!(p.root_translation.distance(q.root_translation) < 1e-6);
                for (r, s) in p.rotations.iter().zip(&q.rotations) {
                    assert!(r.abs_diff_eq(*s, 1e-5));
                }
            }
            // Stored labels equal freshly computed ones.
            let path =
                a.join(&manifest.sequences.iter().find(|e| e.id == stored.id).unwrap().shard);
            let bytes = std::fs::read(&path).unwrap();
            let shard = super::super::shard::Shard::parse(&bytes, "t").unwrap();
            let entry = manifest.sequences.iter().find(|e| e.id == stored.id).unwrap();
            let frames = shard.frames(entry.index).unwrap();
            let labels = Labeller::new(&rig.skeleton, obj.as_ref(), &small_config(1).bps)
                .unwrap()
                .with_near_object_m(manifest.config.near_object_m)
                .label(&fresh)
                .unwrap();
            assert_eq!(frames.labels.contact, labels.contact);
            assert_eq!(frames.labels.locomotion, labels.locomotion);
        }
        let stats: super::super::stats::FeatureStats =
            serde_json::from_slice(&std::fs::read(a.join("stats.json")).unwrap()).unwrap();
        assert_eq!(
            stats.sequences,
            manifest.sequences.iter().filter(|e| e.split == "train").count()
        );
        let _ = std::fs::remove_dir_all(&a);
        let _ = std::fs::remove_dir_all(&b);
    }

    #[test]
    fn bad_corpus_files_give_clear_errors() {
        let rig = test_rig();
        let d = temp_dir("bad");
        let err = read_corpus(&d, None).unwrap_err().to_string();
        assert!(err.contains("manifest.json"), "{err}");
        let m = synthesize_corpus(
            &rig.skeleton,
            &d,
            &CorpusConfig { sequences: 3, ..small_config(1) },
            &mut |_, _| {},
        )
        .unwrap();
        let shard = d.join(&m.shards[0].file);
        let bytes = std::fs::read(&shard).unwrap();
        // Truncated.
        std::fs::write(&shard, &bytes[..bytes.len() / 2]).unwrap();
        let err = read_corpus(&d, None).unwrap_err().to_string();
        assert!(err.contains(&m.shards[0].file), "{err}");
        // A NaN in the root translations.
        let mut nan = bytes.clone();
        let n = u64::from_le_bytes(nan[..8].try_into().unwrap()) as usize;
        let header: serde_json::Value = serde_json::from_slice(&nan[8..8 + n]).unwrap();
        let start =
            header["root_translation"]["data_offsets"][0].as_u64().unwrap() as usize + 8 + n;
        nan[start..start + 4].copy_from_slice(&f32::NAN.to_le_bytes());
        std::fs::write(&shard, &nan).unwrap();
        let err = read_corpus(&d, None).unwrap_err().to_string();
        assert!(err.contains("root_translation") && err.contains("non-finite"), "{err}");
        // Not a shard at all.
        std::fs::write(&shard, b"hello").unwrap();
        assert!(read_corpus(&d, None).unwrap_err().to_string().contains(&m.shards[0].file));
        let _ = std::fs::remove_dir_all(&d);
    }
}
