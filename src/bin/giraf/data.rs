//! `giraf data`: the synthetic corpus, ParaHome import, previews, quality report.
use std::path::PathBuf;

use clap::Subcommand;
use giraf::{Error, Result};

use crate::util::{load_body, Progress};

#[derive(Subcommand)]
pub enum DataCommand {
    /// Generate the synthetic corpus (shards + manifest + train statistics).
    Synth {
        #[arg(long)]
        out: PathBuf,
        #[arg(long, default_value_t = 2000)]
        sequences: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Worker threads (0: all cores).
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// Share of the scene stops that start standing in front of the object, facing it
        /// (0: the oblique starts only, as corpus20 has them).
        #[arg(long, default_value_t = 0.0)]
        stops_from_front: f32,
        /// The labels' near-object distance in metres: frames with every joint farther than
        /// this from the object are locomotion (0.5: the paper's, as corpus20 has it).
        #[arg(long, default_value_t = giraf::data::labels::DEFAULT_NEAR_OBJECT_M)]
        near_object_m: f32,
        /// Dynamic-BPS basis size K.
        #[arg(long, default_value_t = 1024)]
        bps_points: usize,
        #[arg(long, default_value = "assets/body.glb")]
        body: PathBuf,
    },
    /// Import a ParaHome release (the released per-sequence layout) into the same shards.
    Parahome {
        #[arg(long)]
        root: PathBuf,
        #[arg(long)]
        out: PathBuf,
        /// Share of sequences (by a hash of the id) in val and in test.
        #[arg(long, default_value_t = 0.1)]
        val_fraction: f32,
        #[arg(long, default_value_t = 0.1)]
        test_fraction: f32,
        #[arg(long, default_value = "assets/body.glb")]
        body: PathBuf,
    },
    /// Render a contact sheet (.png) of stored sequences, or an animated glTF (.glb) / BVH (.bvh) of one.
    Preview {
        #[arg(long)]
        data: PathBuf,
        /// Comma-separated sequence ids (default: the first `count` of `split`).
        #[arg(long)]
        ids: Option<String>,
        #[arg(long, default_value = "train")]
        split: String,
        #[arg(long, default_value_t = 4)]
        count: usize,
        /// Frames per row of the contact sheet.
        #[arg(long, default_value_t = 8)]
        frames: usize,
        #[arg(long, default_value_t = 200)]
        tile_width: u32,
        #[arg(long, default_value_t = 240)]
        tile_height: u32,
        #[arg(long)]
        out: PathBuf,
        #[arg(long, default_value = "assets/body.glb")]
        body: PathBuf,
    },
    /// Measure skating, grasp distance, penetration, joint limits and shares on a stored corpus.
    Quality {
        #[arg(long)]
        data: PathBuf,
        /// Only this split (default: all).
        #[arg(long)]
        split: Option<String>,
        /// Measure penetration on every n-th frame.
        #[arg(long, default_value_t = 5)]
        penetration_stride: usize,
        /// Also write the numbers as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
        #[arg(long, default_value = "assets/body.glb")]
        body: PathBuf,
    },
}

use giraf::data::corpus::{read_corpus, record, synthesize_corpus, CorpusConfig, CorpusWriter};

pub fn run(what: DataCommand) -> Result<()> {
    match what {
        DataCommand::Synth {
            out,
            sequences,
            seed,
            threads,
            stops_from_front,
            near_object_m,
            bps_points,
            body,
        } => {
            let body = load_body(&body)?;
            if !(0.0..=1.0).contains(&stops_from_front) {
                return Err(Error::invalid(format!(
                    "--stops-from-front must be a share in [0, 1] (got {stops_from_front})"
                )));
            }
            let config = CorpusConfig {
                sequences,
                seed,
                threads,
                stops_from_front_fraction: stops_from_front,
                near_object_m,
                bps: giraf::features::BpsConfig { num_points: bps_points, ..Default::default() },
                ..Default::default()
            };
            let bar = Progress::new("synth");
            let m = synthesize_corpus(&body.skeleton, &out, &config, &mut |d, t| bar.update(d, t))?;
            println!(
                "wrote {} sequences ({:.2} h) in {} shards to {}: {}; {}",
                m.sequences.len(),
                m.durations_secs["total"].as_f64().unwrap_or(0.0) / 3600.0,
                m.shards.len(),
                out.display(),
                m.counts["split"],
                m.generation
            );
            Ok(())
        }
        DataCommand::Parahome { root, out, val_fraction, test_fraction, body } => {
            let body = load_body(&body)?;
            let (seqs, failures) =
                giraf::data::parahome::load_root_skipping(&root, &body.skeleton)?;
            for (dir, e) in &failures {
                eprintln!("skipped {}: {e}", dir.display());
            }
            let config = CorpusConfig { sequences: seqs.len(), ..Default::default() };
            let mut writer = CorpusWriter::new(&out, config.clone())?;
            let bar = Progress::new("parahome");
            let total = seqs.len();
            for (i, seq) in seqs.into_iter().enumerate() {
                // Stable split by a hash of the id.
                let h = seq
                    .id
                    .bytes()
                    .fold(0xcbf29ce484222325u64, |a, b| (a ^ b as u64).wrapping_mul(0x100000001b3));
                let u = (h % 10_000) as f32 / 10_000.0;
                let split = if u < test_fraction {
                    "test"
                } else if u < test_fraction + val_fraction {
                    "val"
                } else {
                    "train"
                };
                let object = match &seq.object {
                    Some((spec, placement)) => Some(spec.load(&root, *placement)?),
                    None => None,
                };
                writer.push(record(
                    &body.skeleton,
                    seq,
                    object.as_ref(),
                    split,
                    &config.bps,
                    config.near_object_m,
                )?)?;
                bar.update(i + 1, total);
            }
            let m = writer.finish(serde_json::json!({ "source": root.display().to_string(), "skipped": failures.len() }))?;
            println!(
                "wrote {} ParaHome sequences to {} ({} skipped)",
                m.sequences.len(),
                out.display(),
                failures.len()
            );
            Ok(())
        }
        DataCommand::Preview {
            data,
            ids,
            split,
            count,
            frames,
            tile_width,
            tile_height,
            out,
            body,
        } => {
            let body = load_body(&body)?;
            let (_, all) = read_corpus(&data, None)?;
            let chosen: Vec<_> = match ids {
                Some(ids) => ids
                    .split(',')
                    .map(|id| {
                        all.iter().find(|s| s.id == id.trim()).cloned().ok_or_else(|| {
                            Error::invalid(format!("{}: no sequence {id:?}", data.display()))
                        })
                    })
                    .collect::<Result<_>>()?,
                None => all
                    .iter()
                    .filter(|s| s.id.starts_with(&format!("{split}-")))
                    .take(count)
                    .cloned()
                    .collect(),
            };
            if chosen.is_empty() {
                return Err(Error::invalid(format!("{}: no sequences chosen", data.display())));
            }
            let items: Vec<_> = chosen
                .into_iter()
                .map(|s| {
                    let o = s.object.as_ref().map(|(spec, p)| spec.load(&data, *p)).transpose()?;
                    Ok((s, o))
                })
                .collect::<Result<_>>()?;
            match out.extension().and_then(|e| e.to_str()) {
                Some("png") => giraf::data::preview::write_contact_sheet(
                    &out,
                    &body,
                    &items,
                    frames,
                    (tile_width, tile_height),
                )?,
                Some("glb") => {
                    let (s, o) = &items[0];
                    giraf::export::gltf_animation::write_sequence_glb(&out, &body, o.as_ref(), s)?
                }
                Some("bvh") => {
                    giraf::export::bvh::write_sequence_bvh(&out, &body.skeleton, &items[0].0)?
                }
                _ => {
                    return Err(Error::invalid(format!(
                        "{}: output must end in .png, .glb or .bvh",
                        out.display()
                    )))
                }
            }
            println!("wrote {} ({} sequences)", out.display(), items.len());
            Ok(())
        }
        DataCommand::Quality { data, split, penetration_stride, json, body } => {
            let body = load_body(&body)?;
            let (manifest, seqs) = read_corpus(&data, split.as_deref())?;
            let rig = giraf::data::rig::Rig::new(&body.skeleton);
            let limits = giraf::data::limits::JointLimits::new(&rig);
            let items: Vec<_> = seqs
                .into_iter()
                .map(|s| {
                    let o = s.object.as_ref().map(|(spec, p)| spec.load(&data, *p)).transpose()?;
                    Ok((s, o))
                })
                .collect::<Result<_>>()?;
            let opts = giraf::data::quality::QualityOptions {
                penetration_frame_stride: penetration_stride,
                near_object_m: manifest.config.near_object_m,
                ..Default::default()
            };
            let report = giraf::data::quality::measure(&body, &limits, &items, &opts)?;
            println!(
                "corpus {} ({} sequences{}), generated at {:.2} sequences/s\n",
                data.display(),
                items.len(),
                split.map(|s| format!(", split {s}")).unwrap_or_default(),
                manifest.generation["sequences_per_sec"].as_f64().unwrap_or(f64::NAN)
            );
            println!("{}", report.to_markdown());
            if let Some(path) = json {
                giraf::error::write_file(
                    &path,
                    serde_json::to_string_pretty(&report)
                        .map_err(|e| Error::invalid(e.to_string()))?
                        .as_bytes(),
                )?;
            }
            Ok(())
        }
    }
}
