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
use crate::generate::{finish, place_facing, prepare, sample_clip, SampleOptions, Scene};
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

/// Samples `samples` clips of `prompt` ("open" direction) per handle height, starting
/// `distance_m` in front of the drawer, facing it.
#[allow(clippy::too_many_arguments)]
pub fn drawer_height_sweep(
    bundle: &ModelBundle,
    body: &Body,
    start: &Pose,
    text: &[f32],
    heights: &[f32],
    samples: usize,
    options: &SampleOptions,
    distance_m: f32,
    device: &Device,
) -> Result<Vec<SweepSample>> {
    let mut out = Vec::with_capacity(heights.len() * samples);
    for (hi, &h) in heights.iter().enumerate() {
        let (spec, object) = drawer_at_height(h)?;
        let geometry = ObjectGeometry::new(&object)?;
        let scene = Scene {
            object: Some((spec, object.clone())),
            initial_state: 0.0,
            start_pose: place_facing(start, &object, distance_m, 0.0),
        };
        let prepared = prepare(bundle, &body.skeleton, &scene, text)?;
        for s in 0..samples {
            let seed = options.seed + 1000 * hi as u64 + s as u64;
            let opts = SampleOptions { seed, ..options.clone() };
            let rows = sample_clip(bundle, &prepared, &opts, device)?
                .into_data()
                .try_to_vec::<f32>()
                .map_err(|e| Error::invalid(format!("{e:?}")))?;
            let g = finish(bundle, &scene, &prepared, rows, "", seed)?;
            let r = success(&body.skeleton, &object, &g.sequence, Direction::Open)?;
            let p = physical(body, &object, &geometry, &g.sequence, 2)?;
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::object::ObjectState;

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
