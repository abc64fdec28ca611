//! The loader against fixtures it writes (SMPL-X fits, joint positions, object transforms and
//! states as pickles), and the readers against malformed files.
use std::collections::HashMap;
use std::sync::atomic::{AtomicUsize, Ordering};

use serde_pickle::SerOptions;

use super::*;
use crate::rng::SplitMix64;
use crate::skeleton::joints::{joint_index, JOINT_NAMES};

const F: usize = 8;

fn skeleton() -> Skeleton {
    let path = std::path::PathBuf::from(crate::REPO_ROOT).join("assets/body.glb");
    let bytes = read_file(&path).expect("assets/body.glb is committed");
    crate::body::Body::from_glb(&bytes, "assets/body.glb").unwrap().skeleton
}

/// A fresh, empty temp folder; removed by `Drop`.
struct TempDir(PathBuf);
impl TempDir {
    fn new(name: &str) -> Self {
        static N: AtomicUsize = AtomicUsize::new(0);
        let p = std::env::temp_dir().join(format!(
            "giraf-parahome-{}-{name}-{}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        ));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).unwrap();
        TempDir(p)
    }
}
impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

// ---- pickle writers -----------------------------------------------------------------

fn fv(x: f64) -> Value {
    Value::F64(x)
}
fn list(items: impl IntoIterator<Item = Value>) -> Value {
    Value::List(items.into_iter().collect())
}
fn dict(entries: impl IntoIterator<Item = (String, Value)>) -> Value {
    Value::Dict(entries.into_iter().map(|(k, v)| (HashableValue::String(k), v)).collect())
}
fn mat_value(m: DMat4) -> Value {
    let t = m.transpose().to_cols_array(); // rows of m
    list((0..4).map(|r| list((0..4).map(|c| fv(t[r * 4 + c])))))
}
fn write_plain(path: &Path, v: &Value) {
    crate::error::write_file(path, &serde_pickle::value_to_vec(v, SerOptions::new()).unwrap())
        .unwrap();
}

/// Hand-assembled pickles as CPython writes numpy arrays: protocol 2 (`GLOBAL`, `BINPUT`,
/// raw data as `_codecs.encode(latin-1 text)`) or protocol 4 (`STACK_GLOBAL`, `MEMOIZE`,
/// `BINBYTES`); memoised globals, strings and dtypes are referenced with `BINGET`.
struct Pk {
    out: Vec<u8>,
    memo: HashMap<String, u32>,
    next: u32,
    proto4: bool,
}

impl Pk {
    fn new(proto4: bool) -> Self {
        let mut out = vec![0x80, if proto4 { 4 } else { 2 }];
        if proto4 {
            out.push(0x95); // FRAME (length ignored by readers)
            out.extend(0u64.to_le_bytes());
        }
        Pk { out, memo: HashMap::new(), next: 0, proto4 }
    }
    fn finish(mut self) -> Vec<u8> {
        self.out.push(b'.');
        self.out
    }
    fn put(&mut self) -> u32 {
        let id = self.next;
        self.next += 1;
        if self.proto4 {
            self.out.push(0x94);
        } else if id < 256 {
            self.out.extend([b'q', id as u8]);
        } else {
            self.out.push(b'r');
            self.out.extend(id.to_le_bytes());
        }
        id
    }
    fn recall(&mut self, key: &str) -> bool {
        match self.memo.get(key).copied() {
            Some(id) if id < 256 => self.out.extend([b'h', id as u8]),
            Some(id) => {
                self.out.push(b'j');
                self.out.extend(id.to_le_bytes());
            }
            None => return false,
        }
        true
    }
    fn remember(&mut self, key: &str) {
        let id = self.put();
        self.memo.insert(key.into(), id);
    }
    fn raw_str(&mut self, s: &str) {
        if self.proto4 && s.len() < 256 {
            self.out.extend([0x8c, s.len() as u8]);
        } else {
            self.out.push(b'X');
            self.out.extend((s.len() as u32).to_le_bytes());
        }
        self.out.extend(s.as_bytes());
    }
    fn str(&mut self, s: &str) {
        let key = format!("s:{s}");
        if !self.recall(&key) {
            self.raw_str(s);
            self.remember(&key);
        }
    }
    fn global(&mut self, module: &str, name: &str) {
        let key = format!("g:{module}.{name}");
        if self.recall(&key) {
            return;
        }
        if self.proto4 {
            self.str(module);
            self.str(name);
            self.out.push(0x93);
        } else {
            self.out.push(b'c');
            self.out.extend(format!("{module}\n{name}\n").as_bytes());
        }
        self.remember(&key);
    }
    fn int(&mut self, i: i64) {
        match i {
            0..=255 => self.out.extend([b'K', i as u8]),
            256..=65535 => {
                self.out.push(b'M');
                self.out.extend((i as u16).to_le_bytes());
            }
            _ => {
                self.out.push(b'J');
                self.out.extend((i as i32).to_le_bytes());
            }
        }
    }
    fn ints_tuple(&mut self, v: &[i64]) {
        match v.len() {
            0 => self.out.push(b')'),
            1..=3 => {
                for &i in v {
                    self.int(i);
                }
                self.out.push(0x84 + v.len() as u8);
            }
            _ => {
                self.out.push(b'(');
                for &i in v {
                    self.int(i);
                }
                self.out.push(b't');
            }
        }
        self.put();
    }
    fn bytes(&mut self, raw: &[u8]) {
        if self.proto4 {
            if raw.len() < 256 {
                self.out.extend([b'C', raw.len() as u8]);
            } else {
                self.out.push(b'B');
                self.out.extend((raw.len() as u32).to_le_bytes());
            }
            self.out.extend(raw);
        } else {
            self.global("_codecs", "encode");
            let latin1: String = raw.iter().map(|&b| char::from(b)).collect();
            self.raw_str(&latin1);
            self.put();
            self.str("latin1");
            self.out.push(0x86);
            self.put();
            self.out.push(b'R');
        }
        self.put();
    }
    fn ndarray(&mut self, shape: &[usize], dtype: &str, raw: &[u8]) {
        self.global("numpy.core.multiarray", "_reconstruct");
        self.global("numpy", "ndarray");
        self.ints_tuple(&[0]);
        if !self.recall("b:b") {
            self.bytes(b"b");
            self.memo.insert("b:b".into(), self.next - 1);
        }
        self.out.push(0x87);
        self.put();
        self.out.push(b'R');
        self.put();
        self.out.push(b'(');
        self.int(1);
        self.ints_tuple(&shape.iter().map(|&d| d as i64).collect::<Vec<_>>());
        let key = format!("d:{dtype}");
        if !self.recall(&key) {
            self.global("numpy", "dtype");
            self.str(dtype);
            self.out.extend([0x89, 0x88, 0x87]); // False, True, TUPLE3
            self.put();
            self.out.push(b'R');
            self.remember(&key);
            self.out.push(b'(');
            self.int(3);
            self.str("<");
            self.out.extend(b"NNN");
            for _ in 0..2 {
                self.out.push(b'J');
                self.out.extend((-1i32).to_le_bytes());
            }
            self.int(0);
            self.out.push(b't');
            self.put();
            self.out.push(b'b');
        }
        self.out.push(0x89); // not Fortran order
        self.bytes(raw);
        self.out.push(b't');
        self.put();
        self.out.push(b'b');
    }
    fn f64_array(&mut self, shape: &[usize], data: &[f64]) {
        let raw: Vec<u8> = data.iter().flat_map(|x| x.to_le_bytes()).collect();
        self.ndarray(shape, "f8", &raw);
    }
    fn f32_array(&mut self, shape: &[usize], data: &[f32]) {
        let raw: Vec<u8> = data.iter().flat_map(|x| x.to_le_bytes()).collect();
        self.ndarray(shape, "f4", &raw);
    }
    fn dict_of_f32(mut self, entries: &[(&str, Vec<usize>, Vec<f32>)]) -> Vec<u8> {
        self.out.push(b'}');
        self.put();
        self.out.push(b'(');
        for (k, shape, data) in entries {
            self.str(k);
            self.f32_array(shape, data);
        }
        self.out.push(b'u');
        self.finish()
    }
}

// ---- the fixture ----------------------------------------------------------------------

/// How the fixture's data world relates to ours (y-up) and how its object frames are laid out.
#[derive(Clone, Copy)]
struct Frame {
    /// data ← ours.
    d: DMat3,
    /// The object's local up and front axes in its own frame.
    local_up: DVec3,
    local_front: DVec3,
}

const Z_UP: Frame = Frame {
    d: DMat3::from_cols(DVec3::X, DVec3::Z, DVec3::NEG_Y), // Rx(+90°): y → z
    local_up: DVec3::Z,
    local_front: DVec3::NEG_Y,
};
const Y_UP: Frame = Frame { d: DMat3::IDENTITY, local_up: DVec3::Y, local_front: DVec3::X };

struct Fixture {
    frame: Frame,
    object: String,
    states: Vec<f64>,
    /// object_transformations.pkl per key ("<obj>_<part>" → (F, 4, 4) numpy) instead of per
    /// frame (plain lists).
    transforms_per_key: bool,
}

/// What the fixture encodes, in our y-up frame.
struct Truth {
    dir: PathBuf,
    /// Axis-angles per frame in GIRAF order, as written (f32-rounded); the root's is in the
    /// data world.
    aa: Vec<[DVec3; NUM_JOINTS]>,
    pelvis: Vec<DVec3>,
    yaw: f64,
    base_xz: [f64; 2],
}

impl Fixture {
    fn new(frame: Frame) -> Self {
        Fixture {
            frame,
            object: "refrigerator".into(),
            states: (0..F).map(|f| f as f64 / (F - 1) as f64).collect(), // 0 → 1 rad
            transforms_per_key: false,
        }
    }

    /// Writes `<root>/seq/<name>/…`, `<root>/smplx_seq/<name>/…`, `<root>/joint_info.pkl`.
    fn write(&self, root: &Path, name: &str) -> Truth {
        let d = self.frame.d;
        let seq = root.join("seq").join(name);
        let fit = root.join("smplx_seq").join(name);
        std::fs::create_dir_all(&seq).unwrap();
        std::fs::create_dir_all(&fit).unwrap();

        // Body: fixed random pose per joint with a slow drift; root turning slowly about up.
        let mut rng = SplitMix64::new(7);
        let base: Vec<DVec3> = (0..NUM_JOINTS)
            .map(|_| {
                let axis =
                    DVec3::new(rng.normal() as f64, rng.normal() as f64, rng.normal() as f64)
                        .normalize();
                axis * rng.uniform(0.05, 0.4) as f64
            })
            .collect();
        let round = |v: DVec3| v.as_vec3().as_dvec3();
        let aa: Vec<[DVec3; NUM_JOINTS]> = (0..F)
            .map(|f| {
                let mut a = [DVec3::ZERO; NUM_JOINTS];
                for j in 1..NUM_JOINTS {
                    a[j] = round(base[j] * (1.0 + 0.002 * f as f64));
                }
                let g0 = d * DMat3::from_rotation_y(0.3 + 0.002 * f as f64);
                let (axis, angle) = DQuat::from_mat3(&g0).to_axis_angle();
                a[0] = round(axis * angle);
                a
            })
            .collect();
        let pelvis: Vec<DVec3> =
            (0..F).map(|f| DVec3::new(0.1, 0.93, 0.3 + 0.004 * f as f64)).collect();

        // The fridge 1.2 m ahead, its front turned 0.35 rad off facing the person.
        let psi = PI - 0.35;
        let front = DVec3::new(psi.sin(), 0.0, psi.cos());
        let mean = pelvis.iter().sum::<DVec3>() / F as f64;
        let origin = DVec3::new(mean.x, 0.0, mean.z) - front * 1.2;
        let (lu, lf) = (self.frame.local_up, self.frame.local_front);
        let world = DMat3::from_cols(d * front, d * DVec3::Y, d * front.cross(DVec3::Y));
        let local = DMat3::from_cols(lf, lu, lf.cross(lu));
        let r_base = world * local.transpose();
        let base_m = DMat4::from_mat3_translation(r_base, d * origin);
        let door = |s: f64| {
            DMat4::from_mat3_translation(
                r_base * DMat3::from_axis_angle(lu, s),
                d * (origin + DVec3::Y * 1.0),
            )
        };
        let mw_base = DMat4::from_translation(d * DVec3::new(-1.5, 0.9, 1.0));
        let cup =
            |f: usize| DMat4::from_translation(d * DVec3::new(0.5, 0.8, 0.2 + 0.01 * f as f64));
        let mw_states: Vec<f64> = (0..F).map(|f| if f % 2 == 0 { 0.0 } else { 0.05 }).collect();

        // SMPL-X fit: a dict of float32 numpy arrays, protocol 2.
        let flat = |r: std::ops::Range<usize>| -> Vec<f32> {
            aa.iter()
                .flat_map(|a| a[r.clone()].iter().flat_map(|v| v.as_vec3().to_array()))
                .collect()
        };
        let transl: Vec<f32> = pelvis
            .iter()
            .flat_map(|p| (d * *p - SMPLX_NEUTRAL_PELVIS).as_vec3().to_array())
            .collect();
        let pose = Pk::new(false).dict_of_f32(&[
            ("body_pose", vec![F, 63], flat(1..22)),
            ("global_orient", vec![F, 3], flat(0..1)),
            ("hand_pose", vec![F, 30, 3], flat(22..NUM_JOINTS)),
            ("transl", vec![F, 3], transl),
        ]);
        crate::error::write_file(fit.join("smplx_pose.pkl"), &pose).unwrap();
        write_plain(
            &fit.join("smplx_params.pkl"),
            &dict([
                ("beta".into(), list((0..10).map(|_| fv(0.0)))),
                ("gender".into(), Value::String("male".into())),
            ]),
        );

        // Joint positions: a float64 numpy array, protocol 4. Pelvis, head above it, the right
        // wrist reaching toward the fridge, the left one back; the rest at the pelvis.
        let mut jp = Vec::with_capacity(F * JP_JOINTS * 3);
        for &p in &pelvis {
            for j in 0..JP_JOINTS {
                let q = match j {
                    JP_HEAD => p + DVec3::Y * 0.55,
                    JP_RIGHT_WRIST => p + (origin - p).normalize() * 0.6,
                    JP_LEFT_WRIST => p + DVec3::new(0.3, -0.2, -0.3),
                    _ => p,
                };
                jp.extend((d * q).to_array());
            }
        }
        let mut pk = Pk::new(true);
        pk.f64_array(&[F, JP_JOINTS, 3], &jp);
        crate::error::write_file(seq.join("joint_positions.pkl"), &pk.finish()).unwrap();

        // Object transforms.
        let obj = &self.object;
        let keyed: Vec<(String, Vec<DMat4>)> = vec![
            (format!("{obj}_base"), vec![base_m; F]),
            (format!("{obj}_part1"), self.states.iter().map(|&s| door(s)).collect()),
            ("microwave_base".into(), vec![mw_base; F]),
            ("microwave_part1".into(), vec![mw_base; F]),
            ("cup_base".into(), (0..F).map(cup).collect()),
        ];
        let ot = seq.join("object_transformations.pkl");
        if self.transforms_per_key {
            let mut pk = Pk::new(true);
            pk.out.push(b'}');
            pk.put();
            pk.out.push(b'(');
            for (k, ms) in &keyed {
                pk.str(k);
                let data: Vec<f64> =
                    ms.iter().flat_map(|m| m.transpose().to_cols_array()).collect();
                pk.f64_array(&[F, 4, 4], &data);
            }
            pk.out.push(b'u');
            crate::error::write_file(&ot, &pk.finish()).unwrap();
        } else {
            let frames =
                (0..F).map(|f| dict(keyed.iter().map(|(k, ms)| (k.clone(), mat_value(ms[f])))));
            write_plain(&ot, &list(frames));
        }

        // Joint states: object → (F, 1) nested lists.
        let col = |v: &[f64]| list(v.iter().map(|&x| list([fv(x)])));
        write_plain(
            &seq.join("joint_states.pkl"),
            &dict([
                (obj.clone(), col(&self.states)),
                ("microwave".into(), col(&mw_states)),
                ("cabinet".into(), col(&[0.0; F])),
            ]),
        );
        crate::error::write_file(
            seq.join("object_in_scene.json"),
            format!(r#"{{"{obj}": true, "microwave": true, "cup": true, "cabinet": true}}"#)
                .as_bytes(),
        )
        .unwrap();
        crate::error::write_file(
            seq.join("text_annotation.json"),
            br#"{"0 4": "Open refrigerator", "5 7": "Take out ingredients from refrigerator"}"#,
        )
        .unwrap();
        let info = |axis: [f64; 3]| {
            dict([(
                "part1".into(),
                dict([
                    ("axis".into(), list(axis.map(fv))),
                    ("pivot".into(), list([0.3, 0.3, 0.0].map(fv))),
                    ("type".into(), Value::String("revolute".into())),
                ]),
            )])
        };
        write_plain(
            &root.join("joint_info.pkl"),
            &dict([
                ("refrigerator".into(), info([0.0, 0.0, 1.0])),
                ("microwave".into(), info([0.0, 0.0, 1.0])),
            ]),
        );

        Truth { dir: seq, aa, pelvis, yaw: front.x.atan2(front.z), base_xz: [origin.x, origin.z] }
    }
}

/// World rotations of the SMPL-X fit in our frame (C · G_smplx, C = D⁻¹).
fn smplx_world(aa: &[DVec3; NUM_JOINTS], d: DMat3) -> Vec<DMat3> {
    let mut g = vec![DMat3::IDENTITY; NUM_JOINTS];
    for j in 0..NUM_JOINTS {
        let r = axis_angle(aa[j]);
        g[j] = match PARENTS[j] {
            p if p < 0 => r,
            p => g[p as usize] * r,
        };
    }
    g.into_iter().map(|m| d.transpose() * m).collect()
}

fn j(name: &str) -> usize {
    joint_index(name).unwrap()
}

fn check_round_trip(frame: Frame, transforms_per_key: bool) {
    let tmp = TempDir::new("roundtrip");
    let mut fx = Fixture::new(frame);
    fx.transforms_per_key = transforms_per_key;
    let truth = fx.write(&tmp.0, "s1");
    let skel = skeleton();
    let seq = load_sequence(&truth.dir, &skel).unwrap();

    assert_eq!(seq.id, "parahome-s1");
    assert_eq!(seq.num_frames(), F);
    assert_eq!(seq.fps, 30.0);
    assert_eq!(seq.provenance.generator, "parahome");
    assert!(
        seq.provenance.detail.starts_with(&truth.dir.display().to_string()),
        "{}",
        seq.provenance.detail
    );

    // Pelvis path: xz as captured, y shifted by one constant, the lowest foot at rest height.
    let dy = seq.poses[0].root_translation.y as f64 - truth.pelvis[0].y;
    for (p, t) in seq.poses.iter().zip(&truth.pelvis) {
        let p = p.root_translation.as_dvec3();
        assert!((p.x - t.x).abs() < 1e-4 && (p.z - t.z).abs() < 1e-4, "{p} vs {t}");
        assert!((p.y - t.y - dy).abs() < 1e-4, "{p} vs {t} (+{dy})");
    }
    let lowest = seq
        .poses
        .iter()
        .flat_map(|p| {
            let pos = forward_kinematics(&skel, p).positions();
            [J_LEFT_ANKLE, J_RIGHT_ANKLE, J_LEFT_FOOT, J_RIGHT_FOOT]
                .map(|k| pos[k].y - skel.rest_positions[k].y)
        })
        .fold(f32::INFINITY, f32::min);
    assert!(lowest.abs() < 1e-4, "lowest foot {lowest}");

    // Retargeting keeps world bone directions: arms along ±x in the T-pose, legs and spine as
    // ours, fingers rigid with the hand.
    let rest = |a: usize, b: usize| {
        (skel.rest_positions[b] - skel.rest_positions[a]).as_dvec3().normalize()
    };
    let left_hand = DQuat::from_rotation_arc(DVec3::X, rest(j("left_wrist"), j("left_middle1")));
    let right_hand =
        DQuat::from_rotation_arc(-DVec3::X, rest(j("right_wrist"), j("right_middle1")));
    let bones: Vec<(usize, usize, DVec3)> = vec![
        (j("left_shoulder"), j("left_elbow"), DVec3::X),
        (j("left_elbow"), j("left_wrist"), DVec3::X),
        (j("right_shoulder"), j("right_elbow"), -DVec3::X),
        (j("right_elbow"), j("right_wrist"), -DVec3::X),
        (j("left_wrist"), j("left_middle1"), DVec3::X),
        (
            j("right_wrist"),
            j("right_index1"),
            right_hand.inverse() * rest(j("right_wrist"), j("right_index1")),
        ),
        (
            j("left_index2"),
            j("left_index3"),
            left_hand.inverse() * rest(j("left_index2"), j("left_index3")),
        ),
        (
            j("right_thumb1"),
            j("right_thumb2"),
            right_hand.inverse() * rest(j("right_thumb1"), j("right_thumb2")),
        ),
        (j("left_knee"), j("left_ankle"), rest(j("left_knee"), j("left_ankle"))),
        (j("right_hip"), j("right_knee"), rest(j("right_hip"), j("right_knee"))),
        (j("spine1"), j("spine2"), rest(j("spine1"), j("spine2"))),
        (j("neck"), j("head"), rest(j("neck"), j("head"))),
    ];
    for (f, pose) in seq.poses.iter().enumerate() {
        let pos = forward_kinematics(&skel, pose).positions();
        let g = smplx_world(&truth.aa[f], frame.d);
        for &(a, b, t_pose_dir) in &bones {
            let got = (pos[b] - pos[a]).as_dvec3().normalize();
            let want = g[a] * t_pose_dir;
            assert!(got.distance(want) < 1e-3, "frame {f} {}: {got} vs {want}", JOINT_NAMES[a]);
        }
    }

    // Object: the refrigerator, placed where the fixture put it, opening 0 → 1 rad.
    let (spec, placement) = seq.object.as_ref().unwrap();
    assert_eq!(spec.category(), "refrigerator");
    assert!((placement.position_xz[0] as f64 - truth.base_xz[0]).abs() < 1e-4);
    assert!((placement.position_xz[1] as f64 - truth.base_xz[1]).abs() < 1e-4);
    let dyaw = (placement.yaw_rad as f64 - truth.yaw + PI).rem_euclid(2.0 * PI) - PI;
    assert!(dyaw.abs() < 1e-4, "yaw {} vs {}", placement.yaw_rad, truth.yaw);
    assert_eq!(placement.scale, 1.0);
    for (s, t) in seq.object_states.iter().zip(&fx.states) {
        assert!((*s as f64 - t).abs() < 1e-6, "{:?}", seq.object_states);
    }
    assert!(seq.provenance.detail.contains("clamped_states=0"), "{}", seq.provenance.detail);

    // Text, segments, labels.
    assert_eq!(seq.text, "open refrigerator");
    assert_eq!(seq.action, Action::Open);
    assert_eq!(seq.hands, HandUse::Right);
    let labels: Vec<_> = seq.segments.iter().map(|s| (s.start, s.end, s.label.as_str())).collect();
    assert_eq!(
        labels,
        [(0, 5, "open refrigerator"), (5, 8, "take out ingredients from refrigerator")]
    );
    assert_eq!(seq.hand_contact, vec![[false, true]; F]);
    assert_eq!(seq.foot_contact.len(), F);
    assert!(seq.foot_contact.iter().flatten().any(|&c| c), "{:?}", seq.foot_contact);
}

#[test]
fn round_trip_z_up_numpy_and_plain_pickles() {
    check_round_trip(Z_UP, false);
}

#[test]
fn round_trip_y_up_transforms_per_key() {
    check_round_trip(Y_UP, true);
}

#[test]
fn joint_constants_match_names() {
    for (i, name) in [
        (J_LEFT_ANKLE, "left_ankle"),
        (J_RIGHT_ANKLE, "right_ankle"),
        (J_LEFT_FOOT, "left_foot"),
        (J_RIGHT_FOOT, "right_foot"),
        (J_LEFT_SHOULDER, "left_shoulder"),
        (J_RIGHT_SHOULDER, "right_shoulder"),
        (J_LEFT_ELBOW, "left_elbow"),
        (J_RIGHT_ELBOW, "right_elbow"),
        (J_LEFT_WRIST, "left_wrist"),
        (J_RIGHT_WRIST, "right_wrist"),
        (J_LEFT_MIDDLE1, "left_middle1"),
        (J_RIGHT_MIDDLE1, "right_middle1"),
    ] {
        assert_eq!(JOINT_NAMES[i], name);
    }
}

#[test]
fn load_root_finds_sequences_in_natural_order() {
    let tmp = TempDir::new("root");
    let fx = Fixture::new(Z_UP);
    fx.write(&tmp.0, "s10");
    fx.write(&tmp.0, "s2");
    let skel = skeleton();
    let seqs = load_root(&tmp.0, &skel).unwrap();
    let ids: Vec<_> = seqs.iter().map(|s| s.id.as_str()).collect();
    assert_eq!(ids, ["parahome-seq_s2", "parahome-seq_s10"]);

    // One unsupported sequence fails load_root but not load_root_skipping.
    let mut bad = Fixture::new(Z_UP);
    bad.object = "gasstove".into();
    bad.write(&tmp.0, "s3");
    let e = load_root(&tmp.0, &skel).unwrap_err().to_string();
    assert!(e.contains("s3") && e.contains("gasstove"), "{e}");
    let (ok, failed) = load_root_skipping(&tmp.0, &skel).unwrap();
    assert_eq!(ok.len(), 2);
    assert_eq!(failed.len(), 1);
    assert!(failed[0].0.ends_with("seq/s3"));

    let empty = TempDir::new("empty");
    assert!(sequence_dirs(&empty.0).unwrap_err().to_string().contains("no ParaHome sequence"));
}

#[test]
fn states_beyond_the_limit_are_clamped_and_counted() {
    let tmp = TempDir::new("clamp");
    let mut fx = Fixture::new(Z_UP);
    // Negative (ParaHome axis convention) and past the refrigerator's 110° on the last frame.
    fx.states = (0..F).map(|f| -0.3 * f as f64).collect();
    let truth = fx.write(&tmp.0, "s1");
    let seq = load_sequence(&truth.dir, &skeleton()).unwrap();
    let hi = 110f32.to_radians();
    assert!(seq.object_states.iter().all(|&s| (0.0..=hi + 1e-6).contains(&s)));
    assert!((seq.object_states[3] - 0.9).abs() < 1e-6);
    assert!((seq.object_states[F - 1] - hi).abs() < 1e-6);
    let clamped = (0..F).filter(|&f| 0.3 * f as f64 > hi as f64 + 1e-6).count();
    assert!(seq.provenance.detail.contains("sign_flipped=true"), "{}", seq.provenance.detail);
    assert!(
        seq.provenance.detail.contains(&format!("clamped_states={clamped}")),
        "{}",
        seq.provenance.detail
    );
}

#[test]
fn unknown_object_with_a_glb_loads_as_glb() {
    let tmp = TempDir::new("glb");
    let mut fx = Fixture::new(Z_UP);
    fx.object = "cabinet2".into();
    fx.states = (0..F).map(|f| 0.05 * f as f64).collect();
    let truth = fx.write(&tmp.0, "s1");
    let drawer = ArticulatedObject::catalog(ObjectCategory::Drawer);
    crate::error::write_file(tmp.0.join("objects/cabinet2.glb"), &drawer.to_glb().unwrap())
        .unwrap();
    let seqs = load_root(&tmp.0, &skeleton()).unwrap();
    let (spec, _) = seqs[0].object.as_ref().unwrap();
    assert_eq!(
        spec,
        &ObjectSpec::Glb { name: "cabinet2".into(), path: "objects/cabinet2.glb".into() }
    );
    let hi = drawer.primary().joint.limits.1;
    assert!(seqs[0].object_states.iter().all(|&s| s <= hi + 1e-6));
    let _ = truth;
}

fn load_err(dir: &Path) -> String {
    load_sequence(dir, &skeleton()).unwrap_err().to_string()
}

#[test]
fn missing_file_is_named() {
    let tmp = TempDir::new("missing");
    let truth = Fixture::new(Z_UP).write(&tmp.0, "s1");
    std::fs::remove_file(truth.dir.join("joint_states.pkl")).unwrap();
    let e = load_err(&truth.dir);
    assert!(e.contains("joint_states.pkl") && e.contains("missing"), "{e}");

    std::fs::remove_file(tmp.0.join("smplx_seq/s1/smplx_pose.pkl")).unwrap();
    let e = load_err(&truth.dir);
    assert!(e.contains("smplx_pose.pkl") && e.contains("missing"), "{e}");
}

#[test]
fn wrong_shape_is_named() {
    let tmp = TempDir::new("shape");
    let truth = Fixture::new(Z_UP).write(&tmp.0, "s1");
    let frame = list((0..72).map(|_| list([fv(0.0), fv(0.0), fv(1.0)])));
    write_plain(&truth.dir.join("joint_positions.pkl"), &list((0..F).map(|_| frame.clone())));
    let e = load_err(&truth.dir);
    assert!(
        e.contains("joint_positions.pkl") && e.contains("(8, 72, 3)") && e.contains("(F, 73, 3)"),
        "{e}"
    );
}

#[test]
fn mismatched_frame_count_is_named() {
    let tmp = TempDir::new("frames");
    let truth = Fixture::new(Z_UP).write(&tmp.0, "s1");
    let frame = list((0..JP_JOINTS).map(|_| list([fv(0.0), fv(0.0), fv(1.0)])));
    write_plain(&truth.dir.join("joint_positions.pkl"), &list((0..F - 1).map(|_| frame.clone())));
    let e = load_err(&truth.dir);
    assert!(
        e.contains("joint_positions.pkl") && e.contains("7 frames") && e.contains("smplx_pose.pkl"),
        "{e}"
    );
}

#[test]
fn nan_is_named() {
    let tmp = TempDir::new("nan");
    let truth = Fixture::new(Z_UP).write(&tmp.0, "s1");
    let mut body = vec![0.1f32; F * 63];
    body[63 * 2 + 5] = f32::NAN;
    let pose = Pk::new(false).dict_of_f32(&[
        ("body_pose", vec![F, 63], body),
        ("global_orient", vec![F, 3], vec![0.0; F * 3]),
        ("hand_pose", vec![F, 90], vec![0.0; F * 90]),
        ("transl", vec![F, 3], vec![0.0; F * 3]),
    ]);
    crate::error::write_file(tmp.0.join("smplx_seq/s1/smplx_pose.pkl"), &pose).unwrap();
    let e = load_err(&truth.dir);
    assert!(
        e.contains("smplx_pose.pkl") && e.contains("body_pose") && e.contains("NaN at frame 2"),
        "{e}"
    );
}

#[test]
fn unknown_object_is_named_with_supported_list() {
    let tmp = TempDir::new("unknown");
    let mut fx = Fixture::new(Z_UP);
    fx.object = "cabinet2".into();
    let truth = fx.write(&tmp.0, "s1");
    let e = load_err(&truth.dir);
    assert!(
        e.contains("joint_states.pkl") && e.contains("\"cabinet2\"") && e.contains("refrigerator"),
        "{e}"
    );
}

#[test]
fn undecodable_files_are_named() {
    let tmp = TempDir::new("garbage");
    let truth = Fixture::new(Z_UP).write(&tmp.0, "s1");
    let ot = truth.dir.join("object_transformations.pkl");
    crate::error::write_file(&ot, b"not a pickle").unwrap();
    let e = load_err(&truth.dir);
    assert!(e.contains("object_transformations.pkl") && e.contains("pickle"), "{e}");

    // An object the decoder cannot resolve (here a custom class) where a 4×4 is expected.
    let mut pk = Pk::new(false);
    pk.out.push(b']');
    pk.put();
    pk.out.push(b'(');
    for _ in 0..F {
        pk.out.push(b'}');
        pk.put();
        pk.str("refrigerator_base");
        pk.global("mylib", "Transform");
        pk.out.push(b')');
        pk.out.push(0x81); // NEWOBJ
        pk.put();
        pk.out.push(b's');
    }
    pk.out.push(b'e');
    crate::error::write_file(&ot, &pk.finish()).unwrap();
    let e = load_err(&truth.dir);
    assert!(e.contains("object_transformations.pkl") && e.contains("refrigerator_base"), "{e}");
}

// ---- the array decoder ----------------------------------------------------------------

fn decode(bytes: &[u8]) -> Array {
    let v = serde_pickle::value_from_slice(
        bytes,
        DeOptions::new().replace_unresolved_globals().keep_restore_state(),
    )
    .unwrap();
    to_array(&v).unwrap()
}

#[test]
fn numpy_protocol_2_and_4_decode() {
    let data: Vec<f64> = (0..6).map(|i| i as f64 * 0.5 - 1.0).collect();
    for proto4 in [false, true] {
        let mut pk = Pk::new(proto4);
        pk.f64_array(&[2, 3], &data);
        assert_eq!(decode(&pk.finish()), Array { shape: vec![2, 3], data: data.clone() });
    }
    // A list of float32 arrays: the second reuses the memoised dtype.
    let mut pk = Pk::new(false);
    pk.out.push(b']');
    pk.put();
    pk.out.push(b'(');
    pk.f32_array(&[2], &[1.5, -2.0]);
    pk.f32_array(&[2], &[3.0, 4.25]);
    pk.out.push(b'e');
    assert_eq!(decode(&pk.finish()), Array { shape: vec![2, 2], data: vec![1.5, -2.0, 3.0, 4.25] });
}

#[test]
fn numpy_states_fortran_big_endian_and_ints() {
    let state = |dtype: Value, fortran: bool, raw: Vec<u8>| {
        Value::Tuple(vec![
            Value::I64(1),
            Value::Tuple(vec![Value::I64(2), Value::I64(3)]),
            dtype,
            Value::Bool(fortran),
            Value::Bytes(raw),
        ])
    };
    let order3 = |o: &str| {
        Value::Tuple(vec![
            Value::I64(3),
            Value::String(o.into()),
            Value::None,
            Value::None,
            Value::None,
        ])
    };
    // Fortran order: column-major bytes of [[0, 1, 2], [3, 4, 5]].
    let raw: Vec<u8> =
        [0.0f64, 3.0, 1.0, 4.0, 2.0, 5.0].iter().flat_map(|x| x.to_le_bytes()).collect();
    let a = to_array(&state(order3("<"), true, raw)).unwrap();
    assert_eq!(a.data, [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
    // Big-endian float32 from a memoised dtype ('>f4', False, True).
    let raw: Vec<u8> = (0..6).flat_map(|i| (i as f32 + 0.5).to_be_bytes()).collect();
    let dt = Value::Tuple(vec![Value::String(">f4".into()), Value::Bool(false), Value::Bool(true)]);
    assert_eq!(to_array(&state(dt, false, raw)).unwrap().data, [0.5, 1.5, 2.5, 3.5, 4.5, 5.5]);
    // An int64 array with an unknown dtype reads as integers, not denormal floats.
    let raw: Vec<u8> = [0i64, 1, -2, 3, 4, 5].iter().flat_map(|x| x.to_le_bytes()).collect();
    assert_eq!(
        to_array(&state(order3("<"), false, raw)).unwrap().data,
        [0.0, 1.0, -2.0, 3.0, 4.0, 5.0]
    );
    // A size mismatch is an error, not a panic.
    assert!(to_array(&state(order3("<"), false, vec![0; 7])).unwrap_err().contains("7 bytes"));
    // Protocol 5: _frombuffer(buffer, dtype, shape, order) arguments.
    let raw: Vec<u8> = [1.0f64, 2.0].iter().flat_map(|x| x.to_le_bytes()).collect();
    let buf = Value::Tuple(vec![
        Value::Bytes(raw.clone()),
        order3("<"),
        Value::Tuple(vec![Value::I64(2)]),
        Value::String("C".into()),
    ]);
    assert_eq!(to_array(&buf).unwrap(), Array { shape: vec![2], data: vec![1.0, 2.0] });
    // A numpy scalar: scalar(dtype, raw).
    let scalar = Value::Tuple(vec![order3("<"), Value::Bytes(raw[..8].to_vec())]);
    assert_eq!(to_array(&scalar).unwrap(), Array { shape: vec![], data: vec![1.0] });
}

#[test]
fn torch_tensor_pickle_decodes() {
    // Legacy torch.save bytes of a FloatStorage [0, 1, …, 5]: magic, protocol, sys info,
    // the storage's persistent id, the storage keys, then count + data.
    let mut legacy = Vec::new();
    legacy.extend(b"\x80\x02\x8a\x0a\x6c\xfc\x9c\x46\xf9\x20\x6a\xa8\x50\x19.");
    legacy.extend(b"\x80\x02M\xe9\x03.");
    legacy.extend(b"\x80\x02}q\x00(X\x0d\x00\x00\x00little_endianq\x01\x88u.");
    legacy.extend(
        b"\x80\x02(X\x07\x00\x00\x00storageq\x00ctorch\nFloatStorage\nq\x01X\x01\x00\x00\x000q\x02",
    );
    legacy.extend(b"X\x03\x00\x00\x00cpuq\x03K\x06Ntq\x04Q.");
    legacy.extend(b"\x80\x02]q\x00X\x01\x00\x00\x000q\x01a.");
    legacy.extend(6u64.to_le_bytes());
    legacy.extend((0..6).flat_map(|i| (i as f32).to_le_bytes()));
    // pickle.dump of a transposed 2×2 view at offset 1: _rebuild_tensor_v2(storage, 1,
    // (2, 2), (1, 2), False, OrderedDict()).
    let mut pk = Pk::new(false);
    pk.global("torch._utils", "_rebuild_tensor_v2");
    pk.out.push(b'(');
    pk.global("torch.storage", "_load_from_bytes");
    pk.bytes(&legacy);
    pk.out.push(0x85);
    pk.put();
    pk.out.push(b'R');
    pk.put();
    pk.int(1);
    pk.ints_tuple(&[2, 2]);
    pk.ints_tuple(&[1, 2]);
    pk.out.push(0x89);
    pk.global("collections", "OrderedDict");
    pk.out.push(b')');
    pk.out.push(b'R');
    pk.put();
    pk.out.push(b't');
    pk.put();
    pk.out.push(b'R');
    pk.put();
    assert_eq!(decode(&pk.finish()), Array { shape: vec![2, 2], data: vec![1.0, 3.0, 2.0, 4.0] });
}

#[test]
fn text_rules() {
    assert_eq!(parse_action("take out ingredients from refrigerator"), Some(Action::TakeOut));
    assert_eq!(parse_action("put ingredients in microwave"), Some(Action::PutIn));
    assert_eq!(parse_action("put pan on gas stove"), None);
    assert_eq!(parse_action("a person opens the fridge and closes it"), Some(Action::OpenClose));
    assert_eq!(parse_action("close drawer"), Some(Action::Close));
    assert_eq!(parse_hands("open the door with the left hand"), Some(HandUse::Left));
    assert_eq!(parse_hands("open it with both hands"), Some(HandUse::Both));
    assert_eq!(parse_hands("open refrigerator"), None);
    assert_eq!(action_from_states(&[0.0, 0.5, 1.0, 0.1]), Action::OpenClose);
    assert_eq!(action_from_states(&[1.0, 0.5, 0.0]), Action::Close);
    assert_eq!(catalog_category("washingmachine"), Some(ObjectCategory::WashingMachine));
    assert_eq!(catalog_category("Freezer"), Some(ObjectCategory::Refrigerator));
    assert_eq!(catalog_category("dishwasher"), None);
    assert_eq!(catalog_category("cabinet"), None);
    assert!(natural_cmp("seq/s2", "seq/s10").is_lt());
}

/// Seeds of the ParaHome fuzz target (`giraf::fuzz`): the fixture sequence, z-up with numpy
/// arrays and y-up with transforms per key, packed as `fuzz::Files`.
#[test]
fn seed_fuzz_parahome() {
    for (name, frame, per_key) in
        [("z-up-numpy.files", Z_UP, false), ("y-up-per-key.files", Y_UP, true)]
    {
        let tmp = TempDir::new("fuzz-seed");
        let mut fx = Fixture::new(frame);
        fx.transforms_per_key = per_key;
        fx.write(&tmp.0, "s1");
        let mut files = crate::fuzz_inputs::Files::new();
        for rel in crate::fuzz_inputs::PARAHOME_FILES {
            if let Ok(bytes) = std::fs::read(tmp.0.join(rel)) {
                files.add(rel, bytes);
            }
        }
        crate::fuzz_inputs::seed("parahome_sequence", name, &files.pack());
    }
}
