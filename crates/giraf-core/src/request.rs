//! The one description of a generation. The CLI's flags, the page's inputs, a share link and the
//! `request` field of the motion JSON are all a [`Request`]; it is validated in one place and
//! turned into the [`Scene`] and the [`SampleOptions`] in one place, so the CLI and the page
//! cannot place the person, cap the prompt or read a number differently.
use serde::{Deserialize, Serialize};

use crate::data::sequence::ObjectSpec;
use crate::dno::DnoConfig;
use crate::error::{Error, Result};
use crate::generate::{place_facing, SampleOptions, Scene, StartPose, MAX_WINDOWS};
use crate::model::bundle::ModelBundle;
use crate::object::{ArticulatedObject, CatalogParams, ObjectCategory, Placement};
use crate::skeleton::Pose;

/// Longest prompt, in characters: MiniLM reads at most 256 tokens; a paragraph is a mistake.
pub const MAX_PROMPT_CHARS: usize = 1000;
/// Farthest start from the object's front, in metres (the training walks start 1.2–4 m away).
pub const MAX_START_DISTANCE_M: f32 = 20.0;
/// Object scales a person can mean (a toy fridge to a warehouse door).
pub const SCALE_RANGE: (f32, f32) = (0.1, 10.0);
/// How far from the origin an object may stand, in metres along x and z. f32 keeps steps
/// under 10 µm out to here, and a person a few metres away is still in one scene; beyond it
/// the geometry's squared distances lose metres (at 1e7 m) and then overflow (1e19 m).
pub const MAX_PLACEMENT_M: f32 = 100.0;
/// Object yaw, in degrees either way (a turn and a half is still a typing slip, not a request).
pub const MAX_YAW_DEG: f32 = 720.0;
/// The most DDIM steps a request may ask for (the shipped schedules train 1,000).
pub const MAX_REQUEST_STEPS: usize = 1000;
/// Guidance scales a request may set (classifier-free guidance beyond ~5 only distorts).
pub const GUIDANCE_RANGE: (f32, f32) = (0.0, 20.0);
/// Largest |joint value| of a start state before the object is known (radians or metres);
/// [`Request::scene`] then holds it to the part's own limits.
pub const MAX_STATE_ABS: f32 = 10.0;
/// Tolerance (joint units) on the part's limits for a requested start state: the page's slider
/// and printed links round.
pub const STATE_LIMIT_TOLERANCE: f32 = 1e-3;
/// Largest share-link fragment read: a request is a few hundred bytes; 1 MB links are refused.
pub const MAX_SHARE_FRAGMENT_BYTES: usize = 16 * 1024;
pub use crate::generate::UPLOAD_PREFIX;

/// An uploaded object GLB as the page takes it (`GirafModel::add_object_glb`): the GIRAF
/// convention (docs/objects.md) read from `bytes`, and the dynamic BPS of its movable part
/// computed with the model's settings, so that a file the model cannot featurise is refused at
/// upload, with `file_name` and the problem, not at Generate. Returns the object and the name
/// requests use for it (`upload:<file_name>`).
pub fn upload_object(
    bytes: &[u8],
    file_name: &str,
    denoiser: &crate::model::DenoiserConfig,
) -> Result<(String, ArticulatedObject)> {
    let object = ArticulatedObject::from_glb(bytes, file_name)?;
    crate::features::bps::DynamicBps::new(&object.primary().mesh, denoiser.bps_config())
        .map_err(|e| Error::invalid(format!("{file_name}: {e}")))?;
    Ok((format!("{UPLOAD_PREFIX}{file_name}"), object))
}

/// Where the object stands: metres on the floor and degrees about +y.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(test, derive(ts_rs::TS))]
#[serde(deny_unknown_fields, default)]
pub struct PlacementRequest {
    pub x: f32,
    pub z: f32,
    pub yaw_deg: f32,
}

/// Everything that decides a generated motion. Absent fields take the defaults below, so a
/// share link or a script names only what it changes; unknown fields are refused.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(test, derive(ts_rs::TS), ts(optional_fields))]
#[serde(deny_unknown_fields, default)]
pub struct Request {
    pub prompt: String,
    /// A catalog name (`object::CATEGORIES`) or `upload:<file name>` for an object uploaded
    /// in the page.
    pub object: String,
    pub placement: PlacementRequest,
    /// Uniform object scale.
    pub scale: f32,
    /// Joint value of the movable part at the start (radians for doors, metres for drawers).
    pub state: f32,
    /// Metres between the object's front and the person, who faces it. Ignored with a
    /// `start_pose`.
    pub distance: f32,
    /// An explicit start pose instead of the model's standing pose placed `distance` in front.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub start_pose: Option<StartPose>,
    // A JSON number (the page's seeds are far below 2^53).
    #[cfg_attr(test, ts(type = "number"))]
    pub seed: u64,
    /// DDIM steps (default: the model's).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub steps: Option<usize>,
    /// Chained windows.
    pub windows: usize,
    /// Classifier-free guidance scale (default: the model's).
    #[serde(skip_serializing_if = "Option::is_none", serialize_with = "non_finite_as_text")]
    pub guidance: Option<f32>,
    /// Refine with diffusion noise optimisation using these settings.
    // Every DNO setting has a default: `{}` asks for DNO as the model ships it.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[cfg_attr(test, ts(type = "Partial<DnoConfig>", optional))]
    pub dno: Option<DnoConfig>,
}

impl Default for Request {
    fn default() -> Self {
        Self {
            prompt: String::new(),
            object: "microwave".into(),
            placement: PlacementRequest::default(),
            scale: 1.0,
            state: 0.0,
            distance: 2.0,
            start_pose: None,
            seed: 0,
            steps: None,
            windows: 2,
            guidance: None,
            dno: None,
        }
    }
}

/// `value` is finite and within `[lo, hi]`; the error names `field`, the value and the range.
fn in_range(field: &str, value: f32, (lo, hi): (f32, f32), unit: &str) -> Result<()> {
    check(value.is_finite() && (lo..=hi).contains(&value), || {
        format!("{field} {value}{unit} must be in [{lo}, {hi}]{unit}")
    })
}

fn check(ok: bool, problem: impl FnOnce() -> String) -> Result<()> {
    if ok {
        Ok(())
    } else {
        Err(Error::invalid(problem()))
    }
}

/// JSON has no infinity or NaN and serde_json writes them as `null`, which an optional field
/// reads back as "not set": a link to a request with an infinite guidance would silently mean
/// the model's default. Written as text, such a link is refused when read.
fn non_finite_as_text<S: serde::Serializer>(
    v: &Option<f32>,
    s: S,
) -> std::result::Result<S::Ok, S::Error> {
    match v {
        Some(x) if !x.is_finite() => s.serialize_str(&x.to_string()),
        _ => serde::Serialize::serialize(v, s),
    }
}

impl Request {
    /// Parses and validates a request JSON; errors name `source`.
    pub fn parse(bytes: &[u8], source: &str) -> Result<Self> {
        let r: Self =
            serde_json::from_slice(bytes).map_err(|e| Error::invalid(format!("{source}: {e}")))?;
        r.validate().map_err(|e| e.context(source))?;
        Ok(r)
    }

    /// The prompt as the model reads it.
    pub fn prompt(&self) -> &str {
        self.prompt.trim()
    }

    /// Everything that can be checked without the model: prompt length, object name, every
    /// number finite and in its stated range (each error names the field), window count, the
    /// start pose, DNO settings.
    pub fn validate(&self) -> Result<()> {
        let chars = self.prompt().chars().count();
        check(chars > 0, || "the prompt is empty".into())?;
        check(chars <= MAX_PROMPT_CHARS, || {
            format!("the prompt has {chars} characters; at most {MAX_PROMPT_CHARS}")
        })?;
        match self.object.strip_prefix(UPLOAD_PREFIX) {
            Some(file) => check(!file.is_empty(), || {
                format!("object {:?}: an upload needs a file name", self.object)
            })?,
            None => {
                ObjectCategory::from_name(&self.object)?;
            }
        }
        let m = MAX_PLACEMENT_M;
        in_range("placement.x", self.placement.x, (-m, m), " m")?;
        in_range("placement.z", self.placement.z, (-m, m), " m")?;
        in_range("placement.yaw_deg", self.placement.yaw_deg, (-MAX_YAW_DEG, MAX_YAW_DEG), "°")?;
        in_range("scale", self.scale, SCALE_RANGE, "")?;
        in_range("state", self.state, (-MAX_STATE_ABS, MAX_STATE_ABS), "")?;
        in_range("distance", self.distance, (0.0, MAX_START_DISTANCE_M), " m")?;
        check((1..=MAX_WINDOWS).contains(&self.windows), || {
            format!("windows {} must be in 1..={}", self.windows, MAX_WINDOWS)
        })?;
        if let Some(steps) = self.steps {
            check((1..=MAX_REQUEST_STEPS).contains(&steps), || {
                format!("steps {steps} must be in 1..={MAX_REQUEST_STEPS}")
            })?;
        }
        if let Some(g) = self.guidance {
            in_range("guidance", g, GUIDANCE_RANGE, "")?;
        }
        if let Some(p) = &self.start_pose {
            p.to_pose("of the request")?;
            let [x, y, z] = p.root_translation;
            // The person may start anywhere the object may stand, plus the longest start walk.
            let far = MAX_PLACEMENT_M + MAX_START_DISTANCE_M;
            in_range("start_pose.root_translation[0]", x, (-far, far), " m")?;
            in_range("start_pose.root_translation[1]", y, (-2.0, 3.0), " m")?;
            in_range("start_pose.root_translation[2]", z, (-far, far), " m")?;
        }
        if let Some(d) = &self.dno {
            d.validate().map_err(|e| e.context("dno"))?;
        }
        Ok(())
    }

    pub fn placement(&self) -> Placement {
        Placement {
            position_xz: [self.placement.x, self.placement.z],
            yaw_rad: self.placement.yaw_deg.to_radians(),
            scale: self.scale,
        }
    }

    /// The object of the request: a catalog object at its default size, or one of `uploads`
    /// (`(name, object)` pairs, named `upload:<file name>`), placed as requested.
    pub fn object(
        &self,
        uploads: &[(String, ArticulatedObject)],
    ) -> Result<(ObjectSpec, ArticulatedObject)> {
        let placement = self.placement();
        placement.validate("placement")?;
        if let Some(file) = self.object.strip_prefix(UPLOAD_PREFIX) {
            let (_, o) = uploads.iter().find(|(n, _)| *n == self.object).ok_or_else(|| {
                Error::invalid(format!("no uploaded object named {file:?}: upload it first"))
            })?;
            let mut o = o.clone();
            o.placement = placement;
            let stem = file.strip_suffix(".glb").unwrap_or(file);
            return Ok((ObjectSpec::Glb { name: stem.to_string(), path: file.to_string() }, o));
        }
        let category = ObjectCategory::from_name(&self.object)?;
        let spec = ObjectSpec::catalog(category, CatalogParams::default_for(category));
        let object = spec.build_catalog(placement)?;
        Ok((spec, object))
    }

    /// The scene: the object, its part at `state`, and the person — the explicit start pose, or
    /// `standing` placed `distance` in front of the object, facing it.
    pub fn scene(&self, standing: &Pose, uploads: &[(String, ArticulatedObject)]) -> Result<Scene> {
        self.validate()?;
        let (spec, object) = self.object(uploads)?;
        let (lo, hi) = object.primary().joint.limits;
        let t = STATE_LIMIT_TOLERANCE;
        check((lo - t..=hi + t).contains(&self.state), || {
            format!(
                "state {} is outside the {:?} part's range [{lo}, {hi}] (joint units: radians or metres)",
                self.state, object.name
            )
        })?;
        let start_pose = match &self.start_pose {
            Some(p) => p.to_pose("of the request")?,
            None => place_facing(standing, &object, self.distance, 0.0),
        };
        // Within the tolerance a rounded limit is the limit itself.
        let initial_state = self.state.clamp(lo, hi);
        Ok(Scene { object: Some((spec, object)), initial_state, start_pose })
    }

    /// The sampling settings: the model's, with the request's steps, guidance and windows.
    /// With DNO the final regeneration uses the DNO config's steps (see `dno::DnoRun`).
    pub fn options(&self, bundle: &ModelBundle) -> Result<SampleOptions> {
        let mut o = SampleOptions::from_bundle(bundle, self.seed);
        o.windows = self.windows;
        if let Some(s) = self.steps {
            o.sample_steps = s;
        }
        if let Some(g) = self.guidance {
            o.guidance_scale = g;
        }
        o.validate(bundle)?;
        Ok(o)
    }

    /// The URL fragment (without `#`) of a share link: `r=` and the percent-encoded JSON.
    pub fn share_fragment(&self) -> String {
        let json = serde_json::to_string(self).expect("a request serialises");
        format!("r={}", percent_encode(&json))
    }

    /// Reads a share-link fragment (with or without `#`): the `r=<JSON>` form, or the older
    /// `prompt=…&object=…&x=…` form links were shared in before requests existed.
    pub fn from_share_fragment(fragment: &str) -> Result<Self> {
        let f = fragment.strip_prefix('#').unwrap_or(fragment);
        check(f.len() <= MAX_SHARE_FRAGMENT_BYTES, || {
            format!("the share link is {} bytes; at most {MAX_SHARE_FRAGMENT_BYTES}", f.len())
        })?;
        let mut r = Request::default();
        let mut json = None;
        let mut legacy = false;
        for pair in f.split('&').filter(|p| !p.is_empty()) {
            let (k, v) = pair.split_once('=').unwrap_or((pair, ""));
            let v = percent_decode(v)
                .map_err(|e| Error::invalid(format!("share link field {k:?}: {e}")))?;
            let num = |v: &str| -> Result<f32> {
                v.trim().parse::<f32>().ok().filter(|x| x.is_finite()).ok_or_else(|| {
                    Error::invalid(format!("share link field {k:?}: {v:?} is not a finite number"))
                })
            };
            let count = |v: &str| -> Result<usize> {
                v.trim().parse::<usize>().map_err(|_| {
                    Error::invalid(format!("share link field {k:?}: {v:?} is not a whole number"))
                })
            };
            match k {
                "r" => json = Some(v),
                "prompt" => r.prompt = v,
                "object" => r.object = v,
                "x" => r.placement.x = num(&v)?,
                "z" => r.placement.z = num(&v)?,
                "yaw" => r.placement.yaw_deg = num(&v)?,
                "scale" => r.scale = num(&v)?,
                "state" => r.state = num(&v)?,
                "distance" => r.distance = num(&v)?,
                "seed" => {
                    r.seed = v.trim().parse::<u64>().map_err(|_| {
                        Error::invalid(format!(
                            "share link field \"seed\": {v:?} is not a whole number"
                        ))
                    })?
                }
                "steps" => r.steps = Some(count(&v)?),
                "windows" => r.windows = count(&v)?,
                "guidance" => r.guidance = Some(num(&v)?),
                "dno" => r.dno = (v == "1").then(DnoConfig::default),
                other => {
                    return Err(Error::invalid(format!("share link: unknown field {other:?}")))
                }
            }
            legacy |= k != "r";
        }
        let r = match (json, legacy) {
            (Some(j), false) => {
                serde_json::from_str(&j).map_err(|e| Error::invalid(format!("share link: {e}")))?
            }
            (None, true) => r,
            (Some(_), true) => {
                return Err(Error::invalid("share link: both a request and separate fields"))
            }
            (None, false) => return Err(Error::invalid("share link: empty")),
        };
        r.validate().map_err(|e| e.context("share link"))?;
        Ok(r)
    }
}

/// Percent-encodes everything but RFC 3986's unreserved characters.
fn percent_encode(s: &str) -> String {
    let mut out = String::with_capacity(s.len() * 3 / 2);
    for b in s.bytes() {
        if b.is_ascii_alphanumeric() || b"-_.~".contains(&b) {
            out.push(b as char);
        } else {
            out.push_str(&format!("%{b:02X}"));
        }
    }
    out
}

/// Decodes `%XX` escapes and `+` (a space, as URLSearchParams writes it) into UTF-8.
fn percent_decode(s: &str) -> std::result::Result<String, String> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            b'%' => {
                let hex = b
                    .get(i + 1..i + 3)
                    .and_then(|h| std::str::from_utf8(h).ok())
                    .and_then(|h| u8::from_str_radix(h, 16).ok());
                out.push(hex.ok_or_else(|| format!("bad escape at byte {i}"))?);
                i += 3;
            }
            b'+' => {
                out.push(b' ');
                i += 1;
            }
            c => {
                out.push(c);
                i += 1;
            }
        }
    }
    String::from_utf8(out).map_err(|_| "not UTF-8".to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The page builds its requests with the TypeScript type derived from these (ts-rs, in
    /// web/src/generated/Request.ts): one file with every type a request holds.
    #[test]
    fn the_page_request_type_is_the_rust_one() {
        use ts_rs::TS;
        let cfg = ts_rs::Config::new();
        let decls = [
            Request::decl(&cfg),
            PlacementRequest::decl(&cfg),
            StartPose::decl(&cfg),
            DnoConfig::decl(&cfg),
            crate::dno::DnoStage::decl(&cfg),
            crate::dno::LossWeights::decl(&cfg),
        ];
        let file = decls.iter().map(|d| format!("export {d}")).collect::<Vec<_>>().join("\n\n");
        crate::progress::tests::check_generated("Request", file);
    }

    fn request() -> Request {
        Request {
            prompt: "  open the fridge with the left hand ".into(),
            object: "refrigerator".into(),
            placement: PlacementRequest { x: 0.5, z: -1.0, yaw_deg: 30.0 },
            seed: 7,
            steps: Some(20),
            ..Request::default()
        }
    }

    #[test]
    fn defaults_fill_absent_fields_and_unknown_fields_are_refused() {
        let r = Request::parse(br#"{"prompt": "open the drawer", "object": "drawer"}"#, "r.json")
            .unwrap();
        assert_eq!(
            r,
            Request {
                prompt: "open the drawer".into(),
                object: "drawer".into(),
                ..Request::default()
            }
        );
        let e = Request::parse(br#"{"prompt": "open it", "objet": "drawer"}"#, "r.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("r.json") && e.contains("objet"), "{e}");
        // JSON round trip.
        let json = serde_json::to_string(&request()).unwrap();
        assert_eq!(Request::parse(json.as_bytes(), "x").unwrap(), request());
    }

    #[test]
    fn validation_names_the_problem() {
        let bad = |f: &dyn Fn(&mut Request), needle: &str| {
            let mut r = request();
            f(&mut r);
            let e = r.validate().unwrap_err().to_string();
            assert!(e.contains(needle), "{needle}: {e}");
        };
        bad(&|r| r.prompt = "   ".into(), "empty");
        bad(&|r| r.prompt = "x".repeat(MAX_PROMPT_CHARS + 1), "characters");
        bad(&|r| r.object = "sofa".into(), "sofa");
        bad(&|r| r.object = UPLOAD_PREFIX.into(), "file name");
        bad(&|r| r.placement.x = f32::NAN, "placement");
        bad(&|r| r.scale = 0.0, "scale");
        bad(&|r| r.scale = 1e9, "scale");
        bad(&|r| r.state = f32::INFINITY, "state");
        bad(&|r| r.distance = -1.0, "distance");
        bad(&|r| r.distance = 1e6, "distance");
        bad(&|r| r.windows = 0, "windows");
        bad(&|r| r.windows = 100, "windows");
        bad(&|r| r.steps = Some(0), "steps");
        bad(&|r| r.guidance = Some(-1.0), "guidance");
        bad(
            &|r| {
                r.start_pose =
                    Some(StartPose { root_translation: [0.0; 3], rotations_6d: vec![1.0; 5] })
            },
            "rotations_6d",
        );
        bad(&|r| r.dno = Some(DnoConfig { ddim_steps: 0, ..DnoConfig::default() }), "ddim_steps");
        assert!(request().validate().is_ok());
        // 1000 characters of any script are fine; the count is in characters, not bytes.
        Request { prompt: "ö".repeat(MAX_PROMPT_CHARS), ..request() }.validate().unwrap();
    }

    #[test]
    fn scene_places_the_person_facing_the_object_or_at_the_given_pose() {
        let rig = crate::data::rig::tests::test_rig();
        let standing = rig.skeleton.rest_pose();
        let r = request();
        let s = r.scene(&standing, &[]).unwrap();
        let (spec, object) = s.object.as_ref().unwrap();
        assert_eq!(
            *spec,
            ObjectSpec::catalog(
                ObjectCategory::Refrigerator,
                CatalogParams::default_for(ObjectCategory::Refrigerator)
            )
        );
        assert_eq!(
            object.placement,
            Placement { position_xz: [0.5, -1.0], yaw_rad: 30f32.to_radians(), scale: 1.0 }
        );
        assert_eq!(s.start_pose, place_facing(&standing, object, r.distance, 0.0));
        assert_eq!(s.initial_state, 0.0);
        // An explicit start pose is used as it is.
        let mut moved = standing.clone();
        moved.root_translation += glam::Vec3::new(3.0, 0.0, 1.0);
        let with = Request { start_pose: Some(StartPose::from_pose(&moved)), ..r.clone() };
        let s2 = with.scene(&standing, &[]).unwrap();
        assert!((s2.start_pose.root_translation - moved.root_translation).length() < 1e-6);
        // Uploads are found by name and placed; a missing one is named.
        let uploaded = vec![("upload:box.glb".to_string(), object.clone())];
        let up = Request {
            object: "upload:box.glb".into(),
            placement: PlacementRequest { x: 2.0, z: 0.0, yaw_deg: 0.0 },
            ..r.clone()
        };
        let s3 = up.scene(&standing, &uploaded).unwrap();
        assert_eq!(
            s3.object.as_ref().unwrap().0,
            ObjectSpec::Glb { name: "box".into(), path: "box.glb".into() }
        );
        assert_eq!(s3.object.as_ref().unwrap().1.placement.position_xz, [2.0, 0.0]);
        let e = Request { object: "upload:other.glb".into(), ..r }
            .scene(&standing, &uploaded)
            .unwrap_err()
            .to_string();
        assert!(e.contains("other.glb"), "{e}");
    }

    #[test]
    fn options_take_the_models_defaults_and_the_requests_overrides() {
        let b = crate::generate::tests::tiny_bundle(2.0);
        let o = Request { steps: None, guidance: None, windows: 3, seed: 5, ..request() }
            .options(&b)
            .unwrap();
        assert_eq!(
            (o.sample_steps, o.guidance_scale, o.windows, o.seed),
            (b.config.diffusion.sample_steps, 2.0, 3, 5)
        );
        let o = Request { steps: Some(4), guidance: Some(1.0), ..request() }.options(&b).unwrap();
        assert_eq!((o.sample_steps, o.guidance_scale), (4, 1.0));
        let e = Request { steps: Some(100_000), ..request() }.options(&b).unwrap_err().to_string();
        assert!(e.contains("sample steps"), "{e}");
    }

    #[test]
    fn share_links_round_trip_and_old_links_still_open() {
        let r = Request {
            dno: Some(DnoConfig::default()),
            prompt: "öffne den Kühlschrank & <script>alert(1)</script> #1 100%".into(),
            ..request()
        };
        let f = r.share_fragment();
        assert!(
            f.starts_with("r=")
                && f.bytes().all(|b| b.is_ascii_alphanumeric() || b"-_.~%=".contains(&b)),
            "{f}"
        );
        assert_eq!(Request::from_share_fragment(&format!("#{f}")).unwrap(), r);
        // The form the page wrote before (URLSearchParams: '+' for spaces).
        let old = "#prompt=a+person+opens+the+drawer&object=drawer&x=0.5&z=-1&yaw=30&scale=1&state=0&distance=2&seed=3&steps=50&windows=2&guidance=2&dno=0";
        let o = Request::from_share_fragment(old).unwrap();
        assert_eq!(
            o,
            Request {
                prompt: "a person opens the drawer".into(),
                object: "drawer".into(),
                placement: PlacementRequest { x: 0.5, z: -1.0, yaw_deg: 30.0 },
                seed: 3,
                steps: Some(50),
                windows: 2,
                guidance: Some(2.0),
                ..Request::default()
            }
        );
        assert!(Request::from_share_fragment("prompt=open+it&object=drawer&dno=1")
            .unwrap()
            .dno
            .is_some());
    }

    #[test]
    fn hostile_share_links_are_refused_with_a_reason() {
        for (f, needle) in [
            ("", "empty"),
            ("#", "empty"),
            ("r=%7Bnot%20json", "share link"),
            ("r=%ZZ", "escape"),
            ("r=%C3", "UTF-8"),
            ("prompt=open&object=sofa", "sofa"),
            ("prompt=open&object=drawer&x=NaN", "finite"),
            ("prompt=open&object=drawer&x=1e39", "finite"),
            ("prompt=open&object=drawer&windows=-1", "whole number"),
            ("prompt=open&object=drawer&windows=1000", "windows"),
            ("prompt=open&object=drawer&seed=-5", "seed"),
            ("prompt=open&object=drawer&evil=1", "unknown field"),
            ("prompt=&object=drawer", "empty"),
            ("r=%7B%7D&prompt=x", "both"),
        ] {
            let e = Request::from_share_fragment(f).unwrap_err().to_string();
            assert!(e.contains(needle), "{f:?}: {e}");
        }
        let huge = format!("prompt={}&object=drawer", "a".repeat(1 << 20));
        let e = Request::from_share_fragment(&huge).unwrap_err().to_string();
        assert!(e.contains("bytes"), "{e}");
    }

    mod hostile {
        //! Random requests, finite, huge, infinite and NaN alike: each is refused with a reason
        //! or generates on the tiny model, through the whole native path the page's worker
        //! takes (scene, options, sampling, decoding, the clip overview), never a panic — as a
        //! JSON request, a share link and an old-style share link.
        use super::*;
        use crate::generate::tests::tiny_bundle;
        use proptest::prelude::*;

        /// Numbers people mean (90 %), and numbers that break things.
        fn number(lo: f32, hi: f32) -> impl Strategy<Value = f32> {
            let hostile = [
                0.0,
                -0.0,
                1e-30,
                -1e-3,
                100.0,
                100.5,
                1e7,
                -1e7,
                1e19,
                1e30,
                -1e30,
                f32::MAX,
                f32::MIN,
                f32::INFINITY,
                f32::NEG_INFINITY,
                f32::NAN,
            ];
            prop_oneof![9 => lo..hi, 1 => proptest::sample::select(hostile.to_vec())]
        }

        fn count(lo: usize, hi: usize) -> impl Strategy<Value = usize> {
            prop_oneof![9 => lo..=hi, 1 => proptest::sample::select(vec![0, 65, 1001, usize::MAX])]
        }

        prop_compose! {
            fn request()(
                object in proptest::sample::select(vec!["microwave", "drawer", "refrigerator", "closet", "sofa"]),
                (x, z) in (number(-3.0, 3.0), number(-3.0, 3.0)),
                yaw_deg in number(-360.0, 360.0),
                scale in number(0.5, 2.0),
                state in number(0.0, 1.0),
                distance in number(0.0, 4.0),
                seed in any::<u64>(),
                steps in proptest::option::of(count(1, 3)),
                windows in count(1, 2),
                guidance in proptest::option::of(number(0.0, 4.0)),
                start in proptest::option::weighted(0.2, (number(-3.0, 3.0), number(0.5, 1.2), number(-3.0, 3.0))),
            ) -> Request {
                Request {
                    prompt: "a person opens it with the left hand".into(),
                    object: object.into(),
                    placement: PlacementRequest { x, z, yaw_deg },
                    scale,
                    state,
                    distance,
                    start_pose: start.map(|(x, y, z)| {
                        let mut p = crate::data::rig::tests::test_rig().skeleton.rest_pose();
                        p.root_translation = glam::Vec3::new(x, y, z);
                        StartPose::from_pose(&p)
                    }),
                    seed,
                    steps,
                    windows,
                    guidance,
                    dno: None,
                }
            }
        }

        /// What the page's worker does with a request (crates/giraf-core/src/web/model.rs: `generate`), on the
        /// tiny model with a fixed embedding.
        fn generate(r: &Request) -> Result<()> {
            thread_local! {
                // Loaded once: the property test generates up to 96 requests.
                static BODY: crate::body::Body = crate::body::tests::shipped_body();
            }
            BODY.with(|body| generate_on(body, r))
        }

        fn generate_on(body: &crate::body::Body, r: &Request) -> Result<()> {
            let b = tiny_bundle(2.0);
            let device = burn::prelude::Device::flex();
            let generator = crate::generator::Generator::new(&b, body, &device);
            let generation = generator.prepare_request(
                r,
                r.scene(&body.skeleton.rest_pose(), &[])?,
                &[0.1; 8],
            )?;
            let g = generator.generate(&generation)?;
            let scene = &generation.scene;
            let (_, object) = scene.object.as_ref().expect("a request has an object");
            let s = &g.sequence;
            crate::clip_view::ClipView::new(
                &body.skeleton,
                object,
                &s.poses,
                &s.object_states,
                s.fps,
            )?;
            Ok(())
        }

        /// The old `prompt=…&x=…` link of a request (without a start pose, which it cannot
        /// carry), numbers as JavaScript's `String(n)` would write most of them.
        fn legacy_link(r: &Request) -> String {
            let mut f = format!(
                "prompt={}&object={}&x={}&z={}&yaw={}&scale={}&state={}&distance={}&seed={}&windows={}",
                percent_encode(&r.prompt), r.object, r.placement.x, r.placement.z,
                r.placement.yaw_deg, r.scale, r.state, r.distance, r.seed, r.windows
            );
            if let Some(s) = r.steps {
                f += &format!("&steps={s}");
            }
            if let Some(g) = r.guidance {
                f += &format!("&guidance={g}");
            }
            f
        }

        proptest! {
            #![proptest_config(ProptestConfig { cases: 96, failure_persistence: None, ..ProptestConfig::default() })]

            #[test]
            fn every_request_is_refused_or_generates(r in request()) {
                match r.validate() {
                    Err(e) => {
                        let e = e.to_string();
                        prop_assert!(!e.is_empty());
                    }
                    Ok(()) => {
                        // Valid numbers: the scene may still refuse a state beyond this part's
                        // limits, and the tiny model more steps than it was trained with;
                        // anything else must generate.
                        if let Err(e) = generate(&r) {
                            let standing = crate::data::rig::tests::test_rig().skeleton.rest_pose();
                            let refused_state = r.scene(&standing, &[]).is_err() && e.to_string().contains("state");
                            let too_many_steps = e.to_string().contains("sample steps");
                            prop_assert!(refused_state || too_many_steps, "{e}");
                        }
                    }
                }
                // A share link says the same, whichever form it takes.
                let shared = Request::from_share_fragment(&r.share_fragment());
                match (&shared, r.validate()) {
                    (Ok(back), Ok(())) => prop_assert_eq!(back, &r),
                    (Err(_), Err(_)) => {}
                    // JSON has no NaN or infinity: those links read as null and are refused.
                    (Err(e), Ok(())) => prop_assert!(false, "valid request refused as a link: {e}"),
                    (Ok(_), Err(e)) => prop_assert!(false, "a link let through what validation refuses: {e}"),
                }
                if r.start_pose.is_none() {
                    let old = Request::from_share_fragment(&legacy_link(&r));
                    prop_assert_eq!(old.is_ok(), r.validate().is_ok(), "{:?}", old.err());
                    if let Ok(old) = old {
                        let standing = crate::data::rig::tests::test_rig().skeleton.rest_pose();
                        let e = generate(&old).err().map(|e| e.to_string());
                        prop_assert!(
                            e.is_none() || old.scene(&standing, &[]).is_err() || e.as_deref().is_some_and(|e| e.contains("sample steps")),
                            "{e:?}"
                        );
                    }
                }
            }
        }

        /// The link of the report that started this: a fridge a septillion metres away.
        #[test]
        fn the_reported_link_is_refused_naming_the_field() {
            let f = "r=%7B%22prompt%22%3A%22open%20the%20fridge%22%2C%22object%22%3A%22refrigerator%22%2C%22placement%22%3A%7B%22x%22%3A1e30%2C%22z%22%3A0%2C%22yaw_deg%22%3A0%7D%7D";
            let e = Request::from_share_fragment(f).unwrap_err().to_string();
            assert!(
                e.contains("placement.x") && e.contains("1000000000000000000000000000000"),
                "{e}"
            );
            let e = Request {
                prompt: "open the fridge".into(),
                placement: PlacementRequest { x: 1e7, z: 0.0, yaw_deg: 0.0 },
                ..Request::default()
            }
            .validate()
            .unwrap_err()
            .to_string();
            assert!(e.contains("placement.x") && e.contains("[-100, 100]"), "{e}");
        }
    }
}
