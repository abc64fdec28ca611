//! Generalisation sweeps beyond the test split: one catalog drawer rebuilt at a range of handle
//! heights, each prompted from the same start pose, scored with `eval::success` and
//! `eval::physical`. The corpus draws drawer handles at 0.55 m to (body height − 0.16 m), about
//! 0.55–0.8 m, plus the augmentation's offsets; heights outside that are extrapolation.
use serde::{Deserialize, Serialize};

use crate::body::Body;
use crate::data::sequence::ObjectSpec;
use crate::error::{Error, Result};
use crate::eval::physical::{measure as physical, ObjectGeometry};
use crate::eval::success::{measure as success, Direction, SuccessReport};
use crate::generate::{place_facing, SampleOptions, Scene};
use crate::generator::Generator;
use crate::model::bundle::ModelBundle;
use crate::object::{ArticulatedObject, CatalogParams, ObjectCategory, Placement};
use crate::skeleton::Pose;
use burn::tensor::Device;

/// The handle heights the corpus's training drawers span (metres, before augmentation).
pub const TRAINING_DRAWER_HANDLE_HEIGHTS_M: (f32, f32) = (0.55, 0.8);

/// The default drawer with its front's centre (where the handle is) at `handle_height_m`; the
/// body grows to keep 0.18 m above the handle when the handle is higher than the default allows.
pub fn drawer_at_height(handle_height_m: f32) -> Result<(ObjectSpec, ArticulatedObject)> {
    if !(0.2..=1.8).contains(&handle_height_m) {
        return Err(Error::invalid(format!(
            "drawer handle height {handle_height_m} m is outside the sweep's range [0.2, 1.8] m"
        )));
    }
    let mut p = CatalogParams::default_for(ObjectCategory::Drawer);
    p.height = p.height.max(handle_height_m + 0.18);
    p.handle_height = handle_height_m;
    let spec = ObjectSpec::catalog(ObjectCategory::Drawer, p);
    let object = spec.build_catalog(Placement::default())?;
    Ok((spec, object))
}

/// One sample of the sweep.
#[derive(Clone, Debug, Serialize)]
pub struct SweepSample {
    pub handle_height_m: f32,
    pub seed: u64,
    pub success: SuccessReport,
    /// Mean over frames where the part moves of the nearest hand's distance to it (NaN when
    /// the part never moves).
    pub contact_distance_cm: f32,
    pub penetration_cm: f32,
    /// The generated clip and its drawer (for contact sheets; not in the JSON).
    #[serde(skip)]
    pub clip: crate::data::sequence::MotionSequence,
    #[serde(skip)]
    pub object: ArticulatedObject,
}

/// The numbers of one sweep sample: what heights.json keeps, and all its table needs, so a
/// method swept earlier can be tabled again without its clips (`giraf eval heights --append`).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SweepScore {
    pub handle_height_m: f32,
    pub seed: u64,
    pub success: SuccessReport,
    #[serde(deserialize_with = "crate::eval::f32_or_nan")]
    pub contact_distance_cm: f32,
    #[serde(deserialize_with = "crate::eval::f32_or_nan")]
    pub penetration_cm: f32,
}

impl SweepSample {
    pub fn score(&self) -> SweepScore {
        SweepScore {
            handle_height_m: self.handle_height_m,
            seed: self.seed,
            success: self.success.clone(),
            contact_distance_cm: self.contact_distance_cm,
            penetration_cm: self.penetration_cm,
        }
    }
}

/// Samples `settings.samples` clips of `text` (the prompt's embedding; "open" direction) per
/// handle height, starting `settings.distance_m` in front of the drawer, facing it, from `start`.
pub fn drawer_height_sweep(
    generator: &Generator,
    start: &Pose,
    text: &[f32],
    settings: &SweepSettings,
) -> Result<Vec<SweepSample>> {
    let mut options = SampleOptions::from_bundle(generator.bundle, settings.seed);
    options.windows = settings.windows;
    if let Some(s) = settings.steps {
        options.sample_steps = s;
    }
    let mut out = Vec::with_capacity(settings.heights.len() * settings.samples);
    for (hi, &h) in settings.heights.iter().enumerate() {
        let (spec, object) = drawer_at_height(h)?;
        let geometry = ObjectGeometry::new(&object)?;
        let scene = Scene {
            object: Some((spec, object.clone())),
            initial_state: 0.0,
            start_pose: place_facing(start, &object, settings.distance_m, 0.0),
        };
        for s in 0..settings.samples {
            let seed = settings.seed + 1000 * hi as u64 + s as u64;
            let opts = SampleOptions { seed, ..options.clone() };
            let generation = generator.prepare(scene.clone(), text, "", opts)?;
            let g = generator.generate(&generation)?;
            let r = success(&generator.body.skeleton, &object, &g.sequence, Direction::Open)?;
            let p = physical(generator.body, &object, &geometry, &g.sequence, 2)?;
            out.push(SweepSample {
                handle_height_m: h,
                seed,
                success: r,
                contact_distance_cm: p.contact_distance_cm,
                penetration_cm: p.penetration_depth_cm,
                clip: g.sequence,
                object: object.clone(),
            });
        }
    }
    Ok(out)
}

/// Everything that decides a sweep but the methods: an appended sweep must match it.
#[derive(Clone, Debug)]
pub struct SweepSettings {
    pub heights: Vec<f32>,
    pub samples: usize,
    /// DDIM steps (the model's own when `None`).
    pub steps: Option<usize>,
    pub windows: usize,
    pub seed: u64,
    pub distance_m: f32,
    pub prompt: String,
}

impl SweepSettings {
    pub fn validate(&self) -> Result<()> {
        if self.samples == 0 || self.heights.is_empty() {
            return Err(Error::invalid(
                "giraf eval heights: --samples must be at least 1 and --heights non-empty",
            ));
        }
        Ok(())
    }

    /// The settings as `giraf eval heights` flags (the command line's tail after the methods).
    pub fn flags(&self) -> String {
        format!(
            "--heights {} --samples {}{} --windows {} --seed {} --distance {} --prompt {:?}",
            self.heights.iter().map(|h| h.to_string()).collect::<Vec<_>>().join(","),
            self.samples,
            self.steps.map_or(String::new(), |s| format!(" --steps {s}")),
            self.windows,
            self.seed,
            self.distance_m,
            self.prompt
        )
    }
}

/// One method's sweep from its bundle directory (its own start pose, else the shipped one).
pub fn sweep_method(
    dir: &std::path::Path,
    body: &Body,
    text: &[f32],
    settings: &SweepSettings,
    device: &Device,
) -> Result<Vec<SweepSample>> {
    let bundle = ModelBundle::load_dir(dir, device)?;
    let own = dir.join("start_pose.json").exists();
    let pose = crate::generate::read_start_pose_of(if own {
        dir
    } else {
        std::path::Path::new("assets/model")
    })?;
    drawer_height_sweep(&Generator::new(&bundle, body, device), &pose, text, settings)
}

/// The sweep's table: every method's scores, and the command that regenerates all of them.
#[derive(Clone, Debug)]
pub struct SweepTable {
    pub command: String,
    pub methods: Vec<(String, Vec<SweepScore>)>,
}

#[derive(Deserialize)]
struct SweepFile {
    command: String,
    methods: Vec<SweepFileMethod>,
}

#[derive(Deserialize)]
struct SweepFileMethod {
    method: String,
    samples: Vec<SweepScore>,
}

impl SweepTable {
    /// The table of this run's `results` (`method_args` as given: `NAME` or `NAME=DIR`), merged
    /// into an earlier heights.json's methods when `earlier` holds its bytes and file name; an
    /// earlier sweep with other settings is refused.
    pub fn merge(
        results: &[(String, Vec<SweepScore>)],
        method_args: &[String],
        settings: &SweepSettings,
        earlier: Option<(&[u8], &str)>,
    ) -> Result<Self> {
        let flags = settings.flags();
        let mut methods: Vec<(String, Vec<SweepScore>)> = Vec::new();
        // NAME → the NAME=DIR it was given as, for the merged "regenerate with" line.
        let mut prior_args = std::collections::HashMap::new();
        let name_of = |m: &str| m.split_once('=').map_or(m, |(k, _)| k).to_string();
        if let Some((bytes, file)) = earlier {
            let e: SweepFile = serde_json::from_slice(bytes)
                .map_err(|err| Error::invalid(format!("{file}: {err}")))?;
            let earlier_flags =
                e.command.split_once(" --heights ").map(|(_, s)| format!("--heights {s}"));
            if earlier_flags.as_deref() != Some(flags.as_str()) {
                return Err(Error::invalid(format!("--append: {file} was swept with other settings ({:?}) than this run ({flags:?}); sweep all methods again instead", e.command)));
            }
            let listed = e
                .command
                .split_once("--methods ")
                .and_then(|(_, r)| r.split(' ').next())
                .unwrap_or("");
            for m in listed.split(',').filter(|m| !m.is_empty()) {
                prior_args.insert(name_of(m), m.to_string());
            }
            methods = e.methods.into_iter().map(|m| (m.method, m.samples)).collect();
        }
        for (name, scores) in results {
            match methods.iter().position(|(n, _)| n == name) {
                Some(i) => methods[i].1 = scores.clone(),
                None => methods.push((name.clone(), scores.clone())),
            }
        }
        let args: Vec<String> = methods
            .iter()
            .map(|(n, _)| {
                method_args
                    .iter()
                    .find(|m| name_of(m) == *n)
                    .cloned()
                    .or_else(|| prior_args.get(n).cloned())
                    .unwrap_or_else(|| n.clone())
            })
            .collect();
        Ok(Self {
            command: format!("giraf eval heights --methods {} {flags}", args.join(",")),
            methods,
        })
    }

    /// heights.json.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({ "command": self.command, "methods": self.methods.iter().map(|(n, s)| serde_json::json!({ "method": n, "samples": s })).collect::<Vec<_>>() })
    }

    /// docs/results-heights.md: per height and method success, contact distance and
    /// penetration; `json_file` is where every sample is, `sheets` (method, link) the contact
    /// sheets to link.
    pub fn markdown(
        &self,
        settings: &SweepSettings,
        json_file: &str,
        sheets: &[(String, String)],
    ) -> String {
        let (lo, hi) = TRAINING_DRAWER_HANDLE_HEIGHTS_M;
        let mut md = format!("# Drawer-height sweep\n\nRegenerate with `{}`; every sample is in `{json_file}`.\n\nThe default drawer rebuilt with its handle (the front's centre) at each height, the body starting {} m in front of it, facing it, the prompt {:?}; {} samples per height and method. The corpus's training drawers have handles at {lo}–{hi} m (before augmentation), so heights outside are extrapolation (marked *). Success as in docs/results.md (reach ∧ a hand within 2 cm of the part on ≥ 6 frames ∧ the part opened ≥ 25 % of its range); contact distance: mean nearest-hand distance to the part over the frames it moves (– when it never moves); penetration: mean deepest body vertex, cm.\n\n", self.command, settings.distance_m, settings.prompt, settings.samples);
        md.push_str("| handle height (m) |");
        for (name, _) in &self.methods {
            md.push_str(&format!(
                " {name}: success | {name}: contact (cm) | {name}: penetration (cm) |"
            ));
        }
        md.push_str("\n|---|");
        md.push_str(&"---|---|---|".repeat(self.methods.len()));
        md.push('\n');
        let mean = |xs: Vec<f32>| -> String {
            let v: Vec<f32> = xs.into_iter().filter(|x| x.is_finite()).collect();
            if v.is_empty() {
                "–".into()
            } else {
                format!("{:.1}", v.iter().sum::<f32>() / v.len() as f32)
            }
        };
        let cells = |at: &[&SweepScore]| {
            let ok = at.iter().filter(|s| s.success.success).count();
            format!(
                " {ok}/{} | {} | {} |",
                at.len(),
                mean(at.iter().map(|s| s.contact_distance_cm).collect()),
                mean(at.iter().map(|s| s.penetration_cm).collect())
            )
        };
        for &h in &settings.heights {
            let outside = h < lo - 1e-4 || h > hi + 1e-4;
            md.push_str(&format!("| {h:.2}{} |", if outside { "*" } else { "" }));
            for (_, samples) in &self.methods {
                let at: Vec<&SweepScore> =
                    samples.iter().filter(|s| s.handle_height_m == h).collect();
                md.push_str(&cells(&at));
            }
            md.push('\n');
        }
        md.push_str("\n| all heights |");
        for (_, samples) in &self.methods {
            md.push_str(&cells(&samples.iter().collect::<Vec<_>>()));
        }
        md.push('\n');
        md.push_str("\nContact sheets (one row per height, lowest first; first sample of each):");
        for (name, link) in sheets {
            md.push_str(&format!(" [{name}]({link})"));
        }
        md.push('\n');
        md
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::object::ObjectState;

    fn score(h: f32, ok: bool) -> SweepScore {
        SweepScore {
            handle_height_m: h,
            seed: 0,
            success: SuccessReport {
                reach: ok,
                contact: ok,
                direction: ok,
                held: ok,
                success: ok,
                min_hand_distance_m: 0.01,
                contact_frames: 6,
                moved_fraction: 0.5,
                unheld_travel_fraction: 0.0,
                interaction_frames: 10,
            },
            contact_distance_cm: 1.0,
            penetration_cm: f32::NAN,
        }
    }

    /// An appended sweep replaces its own method's rows, keeps the others with the NAME=DIR
    /// they were given as, and refuses an earlier file swept with other settings.
    #[test]
    fn appended_sweeps_merge_and_other_settings_are_refused() {
        let settings = SweepSettings {
            heights: vec![0.5, 1.0],
            samples: 1,
            steps: Some(2),
            windows: 1,
            seed: 0,
            distance_m: 1.5,
            prompt: "open it".into(),
        };
        let first = SweepTable::merge(
            &[("a".into(), vec![score(0.5, true), score(1.0, false)])],
            &["a=/runs/a".into()],
            &settings,
            None,
        )
        .unwrap();
        assert_eq!(
            first.command,
            format!("giraf eval heights --methods a=/runs/a {}", settings.flags())
        );
        let bytes = first.to_json().to_string();
        let second = SweepTable::merge(
            &[("b".into(), vec![score(0.5, true), score(1.0, true)])],
            &["b=/runs/b".into()],
            &settings,
            Some((bytes.as_bytes(), "heights.json")),
        )
        .unwrap();
        assert!(second.command.contains("--methods a=/runs/a,b=/runs/b "), "{}", second.command);
        assert_eq!(second.methods.len(), 2);
        let md = second.markdown(&settings, "heights.json", &[]);
        assert!(md.contains("| 1.00* | 0/1 | 1.0 | – | 1/1 | 1.0 | – |"), "{md}");
        assert!(md.contains("| all heights | 1/2 | 1.0 | – | 2/2 | 1.0 | – |"), "{md}");
        let other = SweepSettings { seed: 7, ..settings.clone() };
        let e = SweepTable::merge(&[], &[], &other, Some((bytes.as_bytes(), "heights.json")))
            .unwrap_err()
            .to_string();
        assert!(e.contains("heights.json") && e.contains("other settings"), "{e}");
    }

    /// The sweep's drawers put the handle where asked, at every height of the sweep, and a
    /// height no drawer can have is a named error.
    #[test]
    fn drawers_have_their_handle_at_the_asked_height() {
        for h in [0.3f32, 0.55, 0.72, 0.95, 1.2] {
            let (_, o) = drawer_at_height(h).unwrap();
            let c = o
                .world_handle_center(&ObjectState::from_joint_value(o.primary().joint.kind, 0.0))
                .unwrap();
            assert!((c.y - h).abs() < 0.03, "asked {h}, handle at {}", c.y);
        }
        assert!(drawer_at_height(3.0).unwrap_err().to_string().contains("3"));
        assert!(drawer_at_height(f32::NAN).is_err());
    }

    /// heights.json as committed (NaN contact distances written as null) reads back into the
    /// scores `--append` tables, with every method's samples.
    #[test]
    fn committed_sweep_json_reads_back_as_scores() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/docs/results/heights.json");
        let json: serde_json::Value =
            serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap();
        let methods = json["methods"].as_array().unwrap();
        assert!(!methods.is_empty());
        for m in methods {
            let scores: Vec<SweepScore> = serde_json::from_value(m["samples"].clone()).unwrap();
            assert!(
                !scores.is_empty()
                    && scores.iter().all(|s| (0.2..=1.8).contains(&s.handle_height_m)
                        && s.penetration_cm.is_finite())
            );
        }
        let never_moved = SweepScore {
            handle_height_m: 0.5,
            seed: 1,
            success: serde_json::from_value(json["methods"][0]["samples"][0]["success"].clone())
                .unwrap(),
            contact_distance_cm: f32::NAN,
            penetration_cm: 0.3,
        };
        let back: SweepScore =
            serde_json::from_str(&serde_json::to_string(&never_moved).unwrap()).unwrap();
        assert!(back.contact_distance_cm.is_nan() && back.penetration_cm == 0.3);
    }
}
