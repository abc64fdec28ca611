//! DNO against references: the tensor decoding against CPU forward kinematics, skinning and
//! object transforms; the SDF losses against exact geometry; gradients against finite
//! differences; and the loop's behaviour (losses fall, stages in order, final clip regenerated).
use burn::tensor::{Device, Tensor, TensorData};
use glam::{Affine3A, Vec3};

use super::config::MAX_LEARNING_RATE;
use super::*;
use crate::body::Body;
use crate::data::labels::Labeller;
use crate::generate::{prepare, sample_clip_from_noise, Prepared, SampleOptions, Scene};
use crate::geometry::{Bvh, WindingNumber};
use crate::model::bundle::ModelBundle;
use crate::model::motion_features::{canonical_frame, decode, MotionFeaturizer, MotionStats};
use crate::object::ObjectState;

fn body() -> Body {
    crate::body::tests::shipped_body()
}

/// A tiny untrained bundle whose statistics come from a real synthetic interaction, with the
/// spread shrunk: its outputs are poses near that interaction's (near the object, hands near
/// the part), so every loss has something to work on.
fn realistic_tiny(body: &Body) -> (ModelBundle, Scene) {
    let rig = crate::data::rig::Rig::new(&body.skeleton);
    let limits = crate::data::limits::JointLimits::new(&rig);
    let (seq, obj) = crate::data::synth::sample_interaction(
        &rig,
        &limits,
        "t".into(),
        11,
        crate::data::synth::Split::Train,
    )
    .unwrap();
    let mut b = crate::generate::tests::tiny_bundle(2.0);
    let d = b.config.denoiser.clone();
    let labels =
        Labeller::new(&body.skeleton, Some(&obj), &d.bps_config()).unwrap().label(&seq).unwrap();
    let f = MotionFeaturizer::new(d.bps_points, d.bps_seed, &d.bps_motion_indices);
    // Frames around the grasp: the labeller's contact frames.
    let contact: Vec<usize> = (0..seq.num_frames())
        .filter(|&i| labels.hand_part_distance[i][0].min(labels.hand_part_distance[i][1]) < 0.03)
        .collect();
    assert!(!contact.is_empty(), "the synthetic sequence has a grasp");
    let rows = f.features(&seq, &labels, &contact);
    let w = f.layout.width();
    let mut stats = MotionStats::from_rows(w, rows.chunks(w));
    stats.std.iter_mut().for_each(|s| *s = (*s * 0.3).max(0.01));
    b.stats = stats;
    // Start 30 cm closer to the object than the grasp (the denoiser predicts relative to the
    // known first frame): the torso penetrates the front, so the collision loss has work to do.
    let mut start = seq.poses[contact[0]].clone();
    start.root_translation -= obj.world_from_base().transform_vector3(Vec3::Z).normalize() * 0.3;
    let state = seq.object_states[contact[0]];
    (
        b,
        Scene {
            object: Some((seq.object.clone().unwrap().0, obj)),
            initial_state: state,
            start_pose: start,
        },
    )
}

fn setup() -> (Body, ModelBundle, Scene, Prepared) {
    let body = body();
    let (b, scene) = realistic_tiny(&body);
    let prepared = prepare(&b, &body.skeleton, &scene, &[0.1; 8]).unwrap();
    (body, b, scene, prepared)
}

/// The contact radius is wide because the tiny model starts 30 cm from the grasp (see
/// [`realistic_tiny`]): its predicted hands are that far off the handle.
fn test_config(stages: Vec<DnoStage>) -> DnoConfig {
    DnoConfig {
        ddim_steps: 3,
        stages,
        contact_radius_m: 0.35,
        learning_rate: 0.25,
        collision_vertices: 256,
        sdf_resolution: 24,
        ..DnoConfig::default()
    }
}

fn only(name: &str, iterations: usize, contact: f32, collision: f32, smooth: f32) -> DnoStage {
    DnoStage { name: name.into(), iterations, weights: LossWeights { contact, collision, smooth } }
}

fn options(b: &ModelBundle, seed: u64) -> SampleOptions {
    SampleOptions { windows: 1, ..SampleOptions::from_bundle(b, seed) }
}

fn read1(t: Tensor<1>) -> Vec<f32> {
    t.into_data().try_to_vec::<f32>().unwrap()
}

/// The tensor decoding equals the CPU path: `decode` + forward kinematics + skinning, and the
/// object transforms equal the part's joint transform.
#[test]
fn decoding_matches_cpu_kinematics_skinning_and_object_transforms() {
    let (body, b, scene, prepared) = setup();
    let device = Device::flex();
    let config = test_config(vec![only("c", 1, 1.0, 0.0, 0.0)]);
    let s = scene::DnoScene::new(&b, &body, &scene, &config, &device).unwrap();
    let o = options(&b, 5);
    let rows = crate::generate::sample_clip(&b, &prepared, &o, &device).unwrap();
    let m = s.decode(rows.clone());
    let mut raw = rows.into_data().try_to_vec::<f32>().unwrap();
    b.stats.denormalize(&mut raw);
    let frames = decode(&b.config.denoiser.layout(), &raw, Affine3A::IDENTITY);
    let joints = m.joints.into_data().try_to_vec::<f32>().unwrap();
    let eff = m.effectors.into_data().try_to_vec::<f32>().unwrap();
    let verts = m.vertices.into_data().try_to_vec::<f32>().unwrap();
    let subset = crate::model::config::farthest_point_subset(&body.mesh.positions, 256);
    let mut worst = 0.0f32;
    for (fi, fr) in frames.iter().enumerate() {
        let fk = crate::skeleton::forward_kinematics(&body.skeleton, &fr.pose);
        for (j, p) in fk.positions().iter().enumerate() {
            worst = worst.max(p.distance(Vec3::from_slice(&joints[(fi * 52 + j) * 3..][..3])));
        }
        for (e, p) in fk.hand_effectors(&body.skeleton).iter().enumerate() {
            worst = worst.max(p.distance(Vec3::from_slice(&eff[(fi * 12 + e) * 3..][..3])));
        }
        let posed = body.posed_vertices(&fr.pose);
        for (n, &vi) in subset.iter().enumerate() {
            worst =
                worst.max(posed[vi].distance(Vec3::from_slice(&verts[(fi * 256 + n) * 3..][..3])));
        }
    }
    assert!(worst < 1e-4, "tensor vs CPU kinematics: {worst} m");
    // Part rest frame → canonical at a few states, against the joint transform.
    let (_, obj) = scene.object.as_ref().unwrap();
    let ot = s.object.as_ref().unwrap();
    let c_from_w = canonical_frame(Some(obj), &scene.start_pose).inverse();
    let q = [Vec3::new(0.1, 0.5, 0.2), Vec3::new(-0.3, 1.0, 0.0)];
    let (lo, hi) = obj.primary().joint.limits;
    let states = [lo, (lo + hi) * 0.5, hi];
    let pts = Tensor::<3>::from_data(
        TensorData::new(q.iter().flat_map(|v| v.to_array()).collect::<Vec<f32>>(), [1, 2, 3]),
        &device,
    );
    let st = Tensor::<1>::from_data(TensorData::new(states.to_vec(), [3]), &device);
    let c = ot.part_to_canonical(pts, st.clone());
    let back = ot.canonical_to_part(c.clone(), st).into_data().try_to_vec::<f32>().unwrap();
    let c = c.into_data().try_to_vec::<f32>().unwrap();
    for (k, &sv) in states.iter().enumerate() {
        let w = obj.world_from_part(
            obj.primary_part,
            &ObjectState::from_joint_value(obj.primary().joint.kind, sv),
        );
        for (n, p) in q.iter().enumerate() {
            let want = c_from_w.transform_point3(w.transform_point3(*p));
            let got = Vec3::from_slice(&c[(k * 2 + n) * 3..][..3]);
            assert!(got.distance(want) < 1e-5, "state {sv}: {got} vs {want}");
            assert!(Vec3::from_slice(&back[(k * 2 + n) * 3..][..3]).distance(*p) < 1e-5);
        }
    }
}

/// The collision SDFs agree with exact geometry (BVH distance, winding-number sign) to within
/// the grid's interpolation error, and the collision loss is the mean penetration.
#[test]
fn collision_sdf_matches_exact_geometry() {
    let (body, b, scene, _) = setup();
    let device = Device::flex();
    let config = DnoConfig { sdf_resolution: 48, ..test_config(vec![only("c", 1, 0.0, 1.0, 0.0)]) };
    let s = scene::DnoScene::new(&b, &body, &scene, &config, &device).unwrap();
    let (_, obj) = scene.object.as_ref().unwrap();
    let ot = s.object.as_ref().unwrap();
    let c_from_w = canonical_frame(Some(obj), &scene.start_pose).inverse();
    let state = obj.primary().joint.limits.1 * 0.6;
    let os = ObjectState::from_joint_value(obj.primary().joint.kind, state);
    let base = obj.world_base_mesh().transformed(|p| c_from_w.transform_point3(p));
    let part =
        obj.world_part_mesh(obj.primary_part, &os).transformed(|p| c_from_w.transform_point3(p));
    let (lo, hi) = part.bounds();
    let mut rng = crate::rng::SplitMix64::new(3);
    let pts: Vec<Vec3> = (0..2000)
        .map(|_| {
            lo - Vec3::splat(0.05)
                + (hi - lo + Vec3::splat(0.1))
                    * Vec3::new(rng.uniform(0.0, 1.0), rng.uniform(0.0, 1.0), rng.uniform(0.0, 1.0))
        })
        .collect();
    let t = Tensor::<3>::from_data(
        TensorData::new(
            pts.iter().flat_map(|p| p.to_array()).collect::<Vec<f32>>(),
            [1, pts.len(), 3],
        ),
        &device,
    );
    let st = Tensor::<1>::from_data(TensorData::new(vec![state], [1]), &device);
    let part_rest: Vec<Vec3> = ot
        .canonical_to_part(t.clone(), st.clone())
        .into_data()
        .try_to_vec::<f32>()
        .unwrap()
        .chunks(3)
        .map(Vec3::from_slice)
        .collect();
    let (gb, gp) = ot.signed_distances(t, st);
    let (gb, gp) =
        (gb.into_data().try_to_vec::<f32>().unwrap(), gp.into_data().try_to_vec::<f32>().unwrap());
    let exact = |mesh: &crate::geometry::TriMesh, p: Vec3| {
        let d = Bvh::build(mesh).unwrap().distance(p);
        if WindingNumber::new(mesh).unwrap().is_inside(p) {
            -d
        } else {
            d
        }
    };
    let cell = obj.primary().mesh.bounds().1.max_element() * 2.0 / 48.0 + 0.05;
    let mut inside = 0;
    for (i, p) in pts.iter().enumerate() {
        let ep = exact(&part, *p);
        let eb = exact(&base, *p);
        // Near the surface a trilinear grid is accurate to about a cell; the sign matters most
        // where a vertex is clearly inside.
        let in_box = |g: &crate::geometry::SdfGridTensor, q: Vec3| {
            (0..3).all(|a| {
                q[a] >= g.origin[a] && q[a] <= g.origin[a] + g.spacing * (g.dims[a] - 1) as f32
            })
        };
        let q_part = part_rest[i];
        if in_box(&ot.part_sdf, q_part) {
            assert!((gp[i] - ep).abs() < cell, "part at {p}: grid {} vs exact {ep}", gp[i]);
        } else {
            assert!(
                gp[i] > 0.0 && gp[i] <= ep + cell,
                "part at {p} outside the grid: {} vs exact {ep}",
                gp[i]
            );
        }
        // Outside its box the base grid returns the (positive) value at the box: a lower bound.
        if in_box(&ot.base_sdf, *p / ot.scale) {
            assert!((gb[i] - eb).abs() < cell, "base at {p}: grid {} vs exact {eb}", gb[i]);
        } else {
            assert!(
                gb[i] > 0.0 && gb[i] <= eb + cell,
                "base at {p} outside the grid: {} vs exact {eb}",
                gb[i]
            );
        }
        // A point a cell deep reads inside.
        if ep < -ot.part_sdf.spacing * ot.scale {
            inside += 1;
            assert!(gp[i] < 0.0, "a point {ep} m inside the part reads outside: {}", gp[i]);
        }
    }
    assert!(inside > 5, "the sample reaches inside the part ({inside} points)");
}

/// d(loss)/d(noise) through the whole DDIM solver equals central finite differences along a
/// random direction, for each loss on its own.
#[test]
fn gradients_match_finite_differences() {
    let (body, b, scene, prepared) = setup();
    let device = Device::flex();
    let config = test_config(vec![
        only("contact", 1, 1.0, 0.0, 0.0),
        only("collision", 1, 0.0, 1.0, 0.0),
        only("smooth", 1, 0.0, 0.0, 1.0),
    ]);
    let mut run =
        DnoRun::new(&b, &body, &scene, &prepared, &options(&b, 2), config, &device).unwrap();
    let z = run.noise.clone();
    let dims = z[0].dims();
    let n: usize = dims.iter().product();
    let random = crate::generate::window_noise(99, 0, n);
    // A unit direction against noise of norm ~70: small enough for curvature not to matter,
    // large enough that f32 rounding of the losses stays far below the difference measured.
    let eps = 2e-2f32;
    for k in 0..3 {
        let za: Vec<Tensor<3>> = z.iter().map(|t| t.clone().autodiff().require_grad()).collect();
        let (total, _) = run.losses(za.clone(), k).unwrap();
        let value = read1(total.clone())[0];
        let g = za[0].grad(&total.backward()).unwrap().inner();
        // Direction: half the gradient's, half random — a random direction alone sees a
        // derivative too small for f32 differences of the loss; the gradient's alone could not
        // catch a gradient that is wrong only off its own direction.
        let gv = g.clone().into_data().try_to_vec::<f32>().unwrap();
        let unit = |v: &[f32]| {
            let l = v.iter().map(|x| x * x).sum::<f32>().sqrt().max(1e-30);
            v.iter().map(|x| x / l).collect::<Vec<f32>>()
        };
        let dir =
            unit(&unit(&gv).iter().zip(unit(&random)).map(|(a, b)| a + b).collect::<Vec<f32>>());
        let u = Tensor::<3>::from_data(TensorData::new(dir, dims), &device);
        let analytic = read1((g * u.clone()).sum())[0];
        let mut at = |s: f32| {
            read1(run.losses(vec![z[0].clone() + u.clone().mul_scalar(s)], k).unwrap().0)[0]
        };
        let numeric = (at(eps) - at(-eps)) / (2.0 * eps);
        assert!(value > 0.0, "loss {k} is zero at the start: nothing to test");
        let scale = analytic.abs().max(numeric.abs()).max(1e-8);
        // 10 %: the losses have kinks (nearest effector, penetration > 0)
        // that a finite difference may straddle; a wrong gradient (a missing term, a factor of
        // two, a sign) is far outside it.
        assert!(
            (analytic - numeric).abs() / scale < 0.1,
            "loss {k}: analytic {analytic} vs finite difference {numeric} (value {value})"
        );
    }
}

/// Stages run in the configured order with their own weights; the final clip is the
/// regeneration from the optimised noise; the native helper is the loop plus regeneration.
#[test]
fn stages_run_in_order_and_the_clip_is_regenerated() {
    let (body, b, scene, prepared) = setup();
    let device = Device::flex();
    let n = 4;
    let config = test_config(vec![
        only("contact", n, 1.0, 0.0, 0.0),
        only("collision", n, 0.0, 1.0, 0.0),
        only("smooth", n, 0.0, 0.0, 1.0),
    ]);
    let o = options(&b, 4);
    let mut run = DnoRun::new(&b, &body, &scene, &prepared, &o, config.clone(), &device).unwrap();
    let start = run.noise.clone();
    let mut reports = Vec::new();
    while let Some(v) = run.step().unwrap() {
        reports.push(run.report(run.iterations_done() - 1, &read1(v)));
    }
    assert!(run.is_done() && run.step().unwrap().is_none());
    assert_eq!(reports.len(), 3 * n);
    let names: Vec<&str> = reports.iter().map(|r| r.stage_name.as_str()).collect();
    assert!(
        names[..n].iter().all(|s| *s == "contact")
            && names[n..2 * n].iter().all(|s| *s == "collision")
            && names[2 * n..].iter().all(|s| *s == "smooth"),
        "{names:?}"
    );
    for (k, r) in reports.iter().enumerate() {
        let want = [r.contact, r.collision, r.smooth][k / n];
        assert!(
            (r.total - want).abs() <= 1e-6 * want.abs().max(1.0),
            "iteration {k}: total {} is not the stage's loss {want}",
            r.total
        );
        assert_eq!(r.stage, k / n);
    }
    // The final clip: DDIM from the optimised noise, not from the seed's.
    let got = run.regenerate().unwrap().into_data().try_to_vec::<f32>().unwrap();
    let want = sample_clip_from_noise(&b, &prepared, run.noise.clone(), &run.final_options)
        .unwrap()
        .into_data()
        .try_to_vec::<f32>()
        .unwrap();
    assert_eq!(got, want);
    let plain = sample_clip_from_noise(&b, &prepared, start, &run.final_options)
        .unwrap()
        .into_data()
        .try_to_vec::<f32>()
        .unwrap();
    assert_ne!(got, plain);
    let refined =
        refine(DnoRun::new(&b, &body, &scene, &prepared, &o, config, &device).unwrap(), |_| {})
            .unwrap();
    assert_eq!(refined.rows, got, "refine is the loop plus regeneration");
    assert_eq!(refined.iterations, reports);
    // The noise moved but stayed on its shell (keep_noise_norm).
    let norm = |t: &Tensor<3>| read1(t.clone().powi_scalar(2).sum().sqrt())[0];
    let (n0, n1) = (norm(&plain_noise(&b, &o)[0]), norm(&run.noise[0]));
    assert!((n0 - n1).abs() < 1e-3 * n0, "{n0} vs {n1}");
}

/// A stage ends on the best noise it saw. The selection itself, on constructed losses: an
/// overshoot (0.9 after 0.5), the lowest (0.3), a NaN and a later, worse one (0.4) — the run
/// ends on the 0.3 noise. Then a real run with a learning rate at the limit: the noise it ends
/// on scores no worse than any iterate the stage reported (each report is the loss before that
/// iteration's update), the plain sample's included.
#[test]
fn a_stage_ends_on_its_best_iterate() {
    let (body, b, scene, prepared) = setup();
    let device = Device::flex();
    let config = test_config(vec![only("contact", 2, 1.0, 0.0, 0.0)]);
    let mut run =
        DnoRun::new(&b, &body, &scene, &prepared, &options(&b, 4), config, &device).unwrap();
    let dims = run.noise[0].dims();
    for (k, loss) in [0.5, 0.9, 0.3, f32::NAN, 0.4].into_iter().enumerate() {
        let total = Tensor::<1>::from_data(TensorData::new(vec![loss], [1]), &device);
        run.keep_if_better(total, vec![Tensor::<3>::full(dims, k as f32, &device)]);
    }
    run.end_stage();
    let kept = read1(run.noise[0].clone().flatten(0, 2));
    assert!(kept.iter().all(|&v| v == 2.0), "kept the noise of loss {} (expected 0.3)", kept[0]);

    let n = 5;
    let config = DnoConfig {
        learning_rate: MAX_LEARNING_RATE,
        warmup_fraction: 0.0,
        keep_noise_norm: false,
        ..test_config(vec![only("contact", n, 1.0, 0.0, 0.0)])
    };
    let mut run =
        DnoRun::new(&b, &body, &scene, &prepared, &options(&b, 4), config, &device).unwrap();
    let mut totals = Vec::new();
    while let Some(v) = run.step().unwrap() {
        totals.push(read1(v)[0]);
    }
    let (end, _) = run.losses(run.noise.clone(), 0).unwrap();
    let end = read1(end)[0];
    let lowest = totals.iter().copied().fold(f32::INFINITY, f32::min);
    assert!(
        end <= lowest * (1.0 + 1e-5),
        "the run ended at {end}, above its best iterate {lowest} (iterates {totals:?})"
    );
}

fn plain_noise(b: &ModelBundle, o: &SampleOptions) -> Vec<Tensor<3>> {
    crate::generate::clip_noise(b, o, &Device::flex())
}

/// With the shipped weights and a real prompt, each loss optimised on its own ends lower than it
/// started (fixed seed; one window and four solver steps to keep the test short).
#[test]
fn each_loss_falls_with_the_shipped_model() {
    let repo = std::path::Path::new(crate::REPO_ROOT);
    let device = Device::flex();
    let b = ModelBundle::load_dir(&repo.join("assets/model"), &device).unwrap();
    let body = body();
    let text = crate::text::TextEncoder::from_default_wheel(&device)
        .unwrap()
        .embed_to_vec(&["a person opens the microwave with the right hand"])
        .unwrap()
        .remove(0);
    let cat = crate::object::ObjectCategory::Microwave;
    let spec = crate::data::sequence::ObjectSpec::catalog(
        cat,
        crate::object::CatalogParams::default_for(cat),
    );
    let object = spec.build_catalog(crate::object::Placement::default()).unwrap();
    let pose_path = repo.join("assets/model/start_pose.json");
    let pose =
        crate::generate::read_start_pose(&std::fs::read(&pose_path).unwrap(), "start_pose.json")
            .unwrap();
    // Close enough that one 4 s window reaches the object.
    let start = crate::generate::place_facing(&pose, &object, 0.5, 0.0);
    let scene = Scene { object: Some((spec, object)), initial_state: 0.0, start_pose: start };
    let prepared = prepare(&b, &body.skeleton, &scene, &text).unwrap();
    let n = 8;
    let config = DnoConfig {
        ddim_steps: 4,
        stages: vec![
            only("contact", n, 1.0, 0.0, 0.0),
            only("collision", n, 0.0, 1.0, 0.0),
            only("smooth", n, 0.0, 0.0, 1.0),
        ],
        collision_vertices: 512,
        sdf_resolution: 32,
        // Two warm-up iterations per stage, as the default (0.1 of 20) has: with one (0.1 of 8),
        // the stage-21 weights' first full-rate step took seed 0's contact loss from 0.018 to
        // 0.62 m², and eight iterations did not bring it back (0.071).
        warmup_fraction: 0.25,
        ..DnoConfig::default()
    };
    // The seed among 0-7 whose plain sample leaves the hand farthest off the part (its contact
    // loss at least 0.01 m²), so the contact stage has the most to fix; which seed that is
    // changes with the weights. A sample nearly touching starts near 0 and Adam's first
    // full-rate step overshoots it (stage 26, seed 0: 0.017 → 0.27 m², back to 0.019 after
    // eight iterations).
    let plain_contact = |seed: u64| {
        let probe = DnoConfig { stages: vec![only("contact", 1, 1.0, 0.0, 0.0)], ..config.clone() };
        let run = DnoRun::new(&b, &body, &scene, &prepared, &options(&b, seed), probe, &device);
        refine(run.unwrap(), |_| {}).unwrap().iterations[0].contact
    };
    let (seed, off) = (0..8u64)
        .map(|s| (s, plain_contact(s)))
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .expect("eight seeds");
    assert!(off >= 0.01, "one of seeds 0-7 leaves the hand off the part (at most {off} m²)");
    let run = DnoRun::new(&b, &body, &scene, &prepared, &options(&b, seed), config, &device);
    let r = refine(run.unwrap(), |_| {}).unwrap();
    let pick = |r: &IterationReport, k: usize| [r.contact, r.collision, r.smooth][k];
    for (k, name) in ["contact", "collision", "smooth"].iter().enumerate() {
        let (first, last) = (pick(&r.iterations[k * n], k), pick(&r.iterations[k * n + n - 1], k));
        assert!(
            first > 0.0 && last < first,
            "{name}: {first} → {last} ({:?})",
            r.iterations.iter().map(|i| pick(i, k)).collect::<Vec<_>>()
        );
    }
}
