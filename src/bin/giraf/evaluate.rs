//! `giraf eval success | heights | dno`: the acceptance prompts, the drawer-height sweep and DNO
//! before/after.
use std::path::{Path, PathBuf};

use burn::tensor::Device;
use giraf::generate::{finish, prepare, sample_clip, SampleOptions};
use giraf::model::ModelBundle;
use giraf::{Error, Result};

/// `giraf eval success`: `eval::acceptance`, printed as a table and written as one .glb + motion
/// JSON per prompt, a contact sheet and success.json.
#[allow(clippy::too_many_arguments)]
pub fn success(
    model: &Path,
    body: &Path,
    out: &Path,
    steps: Option<usize>,
    windows: usize,
    guidance: Option<f32>,
    seed: u64,
    distance: f32,
    prompt_set: &str,
    hand_coupling: bool,
) -> Result<()> {
    use giraf::eval::acceptance::{AcceptanceOptions, AcceptanceReport, PromptSet};
    use giraf::eval::success::Direction;
    let options = AcceptanceOptions {
        prompts: PromptSet::from_name(prompt_set)
            .map_err(|e| Error::invalid(format!("--prompts: {e}")))?,
        steps,
        windows,
        guidance,
        seed,
        distance,
        hand_coupling,
    };
    let device = Device::flex();
    let bundle = ModelBundle::load_dir(model, &device)?;
    let body =
        giraf::body::Body::from_glb(&giraf::error::read_file(body)?, &body.display().to_string())?;
    let encoder = giraf::text::TextEncoder::from_default_wheel(&device)?;
    let p = model.join("start_pose.json");
    let standing =
        giraf::generate::read_start_pose(&giraf::error::read_file(&p)?, &p.display().to_string())?;
    println!("{}", AcceptanceReport::TABLE_HEADER);
    let report =
        giraf::eval::acceptance::run(&bundle, &body, &encoder, &standing, &options, |s| {
            let file = out.join(format!(
                "{:02}-{}-{}.glb",
                s.index,
                s.object,
                if s.direction == Direction::Open { "open" } else { "close" }
            ));
            let obj = s.scene.object.as_ref().map(|(_, o)| o);
            giraf::export::gltf_animation::write_sequence_glb(
                &file,
                &body,
                obj,
                &s.generated.sequence,
            )?;
            let mut motion = giraf::generate::motion_json(&s.generated, &s.scene, s.request.seed);
            motion["request"] = serde_json::to_value(&s.request).expect("a request serialises");
            giraf::error::write_file(file.with_extension("json"), motion.to_string().as_bytes())?;
            println!("{}", AcceptanceReport::table_row(s));
            Ok(())
        })?;
    println!("\n{}", report.summary());
    let sheet: Vec<_> = report
        .samples
        .iter()
        .map(|s| (s.generated.sequence.clone(), s.scene.object.as_ref().map(|(_, o)| o.clone())))
        .collect();
    giraf::data::preview::write_contact_sheet(
        out.join("contact_sheet.png"),
        &body,
        &sheet,
        8,
        (120, 120),
    )?;
    giraf::error::write_file(
        out.join("success.json"),
        report.to_json(&model.display().to_string()).to_string().as_bytes(),
    )?;
    Ok(())
}

/// `giraf eval heights`: the drawer-height sweep (`eval::sweep`) for each method.
#[allow(clippy::too_many_arguments)]
pub fn heights(
    methods: &[String],
    heights: &[f32],
    samples: usize,
    steps: Option<usize>,
    windows: usize,
    seed: u64,
    distance: f32,
    prompt: &str,
    body: &Path,
    out: &Path,
    results_md: &Path,
    jobs: usize,
    append: bool,
) -> Result<()> {
    use giraf::eval::sweep::{
        drawer_height_sweep, SweepSample, SweepScore, TRAINING_DRAWER_HANDLE_HEIGHTS_M,
    };
    if samples == 0 || heights.is_empty() {
        return Err(Error::invalid(
            "giraf eval heights: --samples must be at least 1 and --heights non-empty",
        ));
    }
    let specs: Vec<(String, PathBuf)> = methods
        .iter()
        .map(|m| match crate::protocol::method_spec(m, &giraf::dno::DnoConfig::default())? {
            s if s.dno.is_some() => {
                Err(Error::invalid(format!("--methods: {m:?}: the sweep samples without DNO")))
            }
            s => Ok((s.name, s.model_dir)),
        })
        .collect::<Result<_>>()?;
    let device = Device::flex();
    let body =
        giraf::body::Body::from_glb(&giraf::error::read_file(body)?, &body.display().to_string())?;
    let encoder = giraf::text::TextEncoder::from_default_wheel(&device)?;
    let text = encoder.embed_to_vec(&[prompt])?.remove(0);
    let run = |(name, dir): &(String, PathBuf)| -> Result<(String, Vec<SweepSample>)> {
        let bundle = ModelBundle::load_dir(dir, &device)?;
        let p = dir.join("start_pose.json");
        let p = if p.exists() { p } else { PathBuf::from("assets/model/start_pose.json") };
        let pose = giraf::generate::read_start_pose(
            &giraf::error::read_file(&p)?,
            &p.display().to_string(),
        )?;
        let mut opts = SampleOptions::from_bundle(&bundle, seed);
        opts.windows = windows;
        if let Some(s) = steps {
            opts.sample_steps = s;
        }
        eprintln!("heights: {name} ({})", dir.display());
        Ok((
            name.clone(),
            drawer_height_sweep(
                &bundle, &body, &pose, &text, heights, samples, &opts, distance, &device,
            )?,
        ))
    };
    let results = crate::util::in_parallel(&specs, jobs, run)?;
    // Everything but the methods: an appended sweep must have been run with the same.
    let settings = format!(
        "--heights {} --samples {samples}{} --windows {windows} --seed {seed} --distance {distance} --prompt {prompt:?}",
        heights.iter().map(|h| h.to_string()).collect::<Vec<_>>().join(","),
        steps.map_or(String::new(), |s| format!(" --steps {s}"))
    );
    if let Some(d) = out.parent() {
        std::fs::create_dir_all(d).map_err(|e| Error::io(d.display().to_string(), e))?;
    }
    // One row per method and height (its first sample), to look at, not only count.
    let sheet_path = |name: &str| out.with_file_name(format!("heights-{name}.png"));
    for (name, samples) in &results {
        let sheet: Vec<_> = heights
            .iter()
            .filter_map(|&h| samples.iter().find(|s| s.handle_height_m == h))
            .map(|s| (s.clip.clone(), Some(s.object.clone())))
            .collect();
        giraf::data::preview::write_contact_sheet(sheet_path(name), &body, &sheet, 8, (120, 120))?;
    }
    let mut table: Vec<(String, Vec<SweepScore>)> = Vec::new();
    // NAME → the NAME=DIR it was given as, for the merged "regenerate with" line.
    let mut prior_specs = std::collections::HashMap::new();
    if append {
        #[derive(serde::Deserialize)]
        struct Earlier {
            command: String,
            methods: Vec<EarlierMethod>,
        }
        #[derive(serde::Deserialize)]
        struct EarlierMethod {
            method: String,
            samples: Vec<SweepScore>,
        }
        let earlier: Earlier = serde_json::from_slice(&giraf::error::read_file(out)?)
            .map_err(|e| Error::invalid(format!("{}: {e}", out.display())))?;
        let earlier_settings =
            earlier.command.split_once(" --heights ").map(|(_, s)| format!("--heights {s}"));
        if earlier_settings.as_deref() != Some(settings.as_str()) {
            return Err(Error::invalid(format!("--append: {} was swept with other settings ({:?}) than this run ({settings:?}); sweep all methods again instead", out.display(), earlier.command)));
        }
        let listed = earlier
            .command
            .split_once("--methods ")
            .and_then(|(_, r)| r.split(' ').next())
            .unwrap_or("");
        for m in listed.split(',').filter(|m| !m.is_empty()) {
            prior_specs.insert(m.split_once('=').map_or(m, |(k, _)| k).to_string(), m.to_string());
        }
        table = earlier.methods.into_iter().map(|m| (m.method, m.samples)).collect();
    }
    for (name, samples) in &results {
        let scores = samples.iter().map(|s| s.score()).collect();
        match table.iter().position(|(n, _)| n == name) {
            Some(i) => table[i].1 = scores,
            None => table.push((name.clone(), scores)),
        }
    }
    let method_specs: Vec<String> = table
        .iter()
        .map(|(n, _)| {
            methods
                .iter()
                .find(|m| m.split_once('=').map_or(m.as_str(), |(k, _)| k) == n)
                .cloned()
                .or_else(|| prior_specs.get(n).cloned())
                .unwrap_or_else(|| n.clone())
        })
        .collect();
    let command = format!("giraf eval heights --methods {} {settings}", method_specs.join(","));
    let (lo, hi) = TRAINING_DRAWER_HANDLE_HEIGHTS_M;
    let mut md = format!("# Drawer-height sweep\n\nRegenerate with `{command}`; every sample is in `{}`.\n\nThe default drawer rebuilt with its handle (the front's centre) at each height, the body starting {distance} m in front of it, facing it, the prompt {prompt:?}; {samples} samples per height and method. The corpus's training drawers have handles at {lo}–{hi} m (before augmentation), so heights outside are extrapolation (marked *). Success as in docs/results.md (reach ∧ a hand within 2 cm of the part on ≥ 6 frames ∧ the part opened ≥ 25 % of its range); contact distance: mean nearest-hand distance to the part over the frames it moves (– when it never moves); penetration: mean deepest body vertex, cm.\n\n", out.display());
    md.push_str("| handle height (m) |");
    for (name, _) in &table {
        md.push_str(&format!(
            " {name}: success | {name}: contact (cm) | {name}: penetration (cm) |"
        ));
    }
    md.push_str("\n|---|");
    md.push_str(&"---|---|---|".repeat(table.len()));
    md.push('\n');
    let mean = |xs: Vec<f32>| -> String {
        let v: Vec<f32> = xs.into_iter().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            "–".into()
        } else {
            format!("{:.1}", v.iter().sum::<f32>() / v.len() as f32)
        }
    };
    for &h in heights {
        let outside = h < lo - 1e-4 || h > hi + 1e-4;
        md.push_str(&format!("| {h:.2}{} |", if outside { "*" } else { "" }));
        for (_, samples) in &table {
            let at: Vec<&SweepScore> = samples.iter().filter(|s| s.handle_height_m == h).collect();
            let ok = at.iter().filter(|s| s.success.success).count();
            md.push_str(&format!(
                " {ok}/{} | {} | {} |",
                at.len(),
                mean(at.iter().map(|s| s.contact_distance_cm).collect()),
                mean(at.iter().map(|s| s.penetration_cm).collect())
            ));
        }
        md.push('\n');
    }
    md.push_str("\n| all heights |");
    for (_, samples) in &table {
        let ok = samples.iter().filter(|s| s.success.success).count();
        md.push_str(&format!(
            " {ok}/{} | {} | {} |",
            samples.len(),
            mean(samples.iter().map(|s| s.contact_distance_cm).collect()),
            mean(samples.iter().map(|s| s.penetration_cm).collect())
        ));
    }
    md.push('\n');
    md.push_str("\nContact sheets (one row per height, lowest first; first sample of each):");
    for (name, _) in &table {
        let png = sheet_path(name);
        if png.exists() {
            let base = results_md.parent().unwrap_or(Path::new(""));
            let link = png.strip_prefix(base).unwrap_or(&png);
            md.push_str(&format!(" [{name}]({})", link.display()));
        }
    }
    md.push('\n');
    let json = serde_json::json!({ "command": command, "methods": table.iter().map(|(n, s)| serde_json::json!({ "method": n, "samples": s })).collect::<Vec<_>>() });
    giraf::error::write_file(
        out,
        serde_json::to_string_pretty(&json).map_err(|e| Error::invalid(e.to_string()))?.as_bytes(),
    )?;
    giraf::error::write_file(results_md, md.as_bytes())?;
    println!("{md}");
    Ok(())
}

/// `giraf eval dno`: every acceptance prompt sampled plainly (with the DNO solver's steps,
/// the noise DNO starts from) and refined, both measured by `eval::physical` and
/// `eval::success`.
#[allow(clippy::too_many_arguments)]
pub fn dno_eval(
    model: &Path,
    body: &Path,
    out: &Path,
    windows: usize,
    seed: u64,
    distance: f32,
    config: giraf::dno::DnoConfig,
    pick: &[usize],
    stride: usize,
) -> Result<()> {
    use giraf::eval::physical::{measure as physical, ObjectGeometry, PhysicalReport};
    use giraf::eval::success::{acceptance_prompts, measure as success, Direction};
    let device = Device::flex();
    let bundle = ModelBundle::load_dir(model, &device)?;
    let body =
        giraf::body::Body::from_glb(&giraf::error::read_file(body)?, &body.display().to_string())?;
    let encoder = giraf::text::TextEncoder::from_default_wheel(&device)?;
    let p = model.join("start_pose.json");
    let pose =
        giraf::generate::read_start_pose(&giraf::error::read_file(&p)?, &p.display().to_string())?;
    let final_steps = config.final_steps.unwrap_or(config.ddim_steps);
    let mut rows_json = Vec::new();
    let (mut before, mut after): (Vec<PhysicalReport>, Vec<PhysicalReport>) =
        (Vec::new(), Vec::new());
    let (mut ok_before, mut ok_after, mut secs) = (0, 0, Vec::new());
    // The default sampler (the model's 100 steps) as a second reference, and contact sheets.
    let (mut reference, mut ok_reference) = (Vec::new(), 0);
    let (mut sheet_before, mut sheet_after) = (Vec::new(), Vec::new());
    println!("| # | object | prompt | penetration cm (before → after) | frequency | contact cm | jitter m/s² | success |\n|---|---|---|---|---|---|---|---|");
    let prompts = acceptance_prompts();
    if let Some(bad) = pick.iter().find(|&&i| i >= prompts.len()) {
        return Err(Error::invalid(format!("--pick {bad}: there are {} prompts", prompts.len())));
    }
    let mut n = 0;
    for (i, (name, prompt, direction, start_fraction)) in prompts.into_iter().enumerate() {
        if !pick.is_empty() && !pick.contains(&i) {
            continue;
        }
        n += 1;
        let scene = giraf::eval::acceptance::prompt_request(
            name,
            &prompt,
            start_fraction,
            distance,
            seed + i as u64,
        )?
        .scene(&pose, &[])?;
        let text = encoder.embed_to_vec(&[prompt.as_str()])?.remove(0);
        let prepared = prepare(&bundle, &body.skeleton, &scene, &text)?;
        let mut opts = SampleOptions::from_bundle(&bundle, seed + i as u64);
        opts.windows = windows;
        let obj = &scene.object.as_ref().expect("has object").1;
        let geometry = ObjectGeometry::new(obj)?;
        let refined = giraf::dno::refine(
            &bundle,
            &body,
            &scene,
            &prepared,
            &opts,
            config.clone(),
            &device,
            |_| {},
        )?;
        secs.push(refined.seconds_per_iteration);
        let plain_opts = SampleOptions { sample_steps: final_steps, ..opts.clone() };
        let plain = sample_clip(&bundle, &prepared, &plain_opts, &device)?
            .into_data()
            .try_to_vec::<f32>()
            .map_err(|e| Error::invalid(format!("{e:?}")))?;
        let g0 = finish(&bundle, &scene, &prepared, plain, &prompt, opts.seed)?;
        let g1 = finish(&bundle, &scene, &prepared, refined.rows, &prompt, opts.seed)?;
        let (m0, m1) = (
            physical(&body, obj, &geometry, &g0.sequence, stride)?,
            physical(&body, obj, &geometry, &g1.sequence, stride)?,
        );
        let (s0, s1) = (
            success(&body.skeleton, obj, &g0.sequence, direction)?,
            success(&body.skeleton, obj, &g1.sequence, direction)?,
        );
        let full = sample_clip(&bundle, &prepared, &opts, &device)?
            .into_data()
            .try_to_vec::<f32>()
            .map_err(|e| Error::invalid(format!("{e:?}")))?;
        let g2 = finish(&bundle, &scene, &prepared, full, &prompt, opts.seed)?;
        let (m2, s2) = (
            physical(&body, obj, &geometry, &g2.sequence, stride)?,
            success(&body.skeleton, obj, &g2.sequence, direction)?,
        );
        ok_reference += s2.success as usize;
        sheet_before.push((g0.sequence.clone(), Some(obj.clone())));
        sheet_after.push((g1.sequence.clone(), Some(obj.clone())));
        ok_before += s0.success as usize;
        ok_after += s1.success as usize;
        let file = out.join(format!(
            "{i:02}-{name}-{}-dno.glb",
            if direction == Direction::Open { "open" } else { "close" }
        ));
        giraf::export::gltf_animation::write_sequence_glb(&file, &body, Some(obj), &g1.sequence)?;
        giraf::error::write_file(
            file.with_extension("json"),
            giraf::generate::motion_json(&g1, &scene, opts.seed).to_string().as_bytes(),
        )?;
        let yn = |b: bool| if b { "yes" } else { "no" };
        println!(
            "| {i} | {name} | {prompt} | {:.2} → {:.2} | {:.2} → {:.2} | {:.1} → {:.1} | {:.2} → {:.2} | {} → {} |",
            m0.penetration_depth_cm, m1.penetration_depth_cm, m0.penetration_frequency, m1.penetration_frequency, m0.contact_distance_cm, m1.contact_distance_cm, m0.jitter_m_s2, m1.jitter_m_s2, yn(s0.success), yn(s1.success)
        );
        rows_json.push(serde_json::json!({ "object": name, "prompt": prompt, "seed": opts.seed, "before": m0, "after": m1, "reference": m2, "success_before": s0, "success_after": s1, "success_reference": s2, "losses_before": refined.before, "losses_after": refined.after, "iterations": refined.iterations }));
        reference.push(m2);
        before.push(m0);
        after.push(m1);
    }
    let mean = |v: &[PhysicalReport], f: fn(&PhysicalReport) -> f32| {
        let xs: Vec<f32> = v.iter().map(f).filter(|x| x.is_finite()).collect();
        xs.iter().sum::<f32>() / xs.len().max(1) as f32
    };
    let summary = |f: fn(&PhysicalReport) -> f32| (mean(&before, f), mean(&after, f));
    let pen = summary(|r| r.penetration_depth_cm);
    let freq = summary(|r| r.penetration_frequency);
    let con = summary(|r| r.contact_distance_cm);
    let jit = summary(|r| r.jitter_m_s2);
    let change =
        |(a, b): (f32, f32)| format!("{a:.3} → {b:.3} ({:+.0}%)", (b - a) / a.max(1e-9) * 100.0);
    secs.sort_by(|a, b| a.partial_cmp(b).unwrap());
    println!("\nmean over {n} prompts (plain sample with {final_steps} DDIM steps → DNO, {} iterations, {:.2} s per iteration median):", config.total_iterations(), secs[secs.len() / 2]);
    println!("- penetration depth (cm, mean per-frame deepest vertex): {}", change(pen));
    println!("- penetration frequency (frames deeper than 0.5 cm): {}", change(freq));
    println!("- contact distance (cm, nearest hand to the part while it moves): {}", change(con));
    println!("- jitter (m/s², mean joint acceleration): {}", change(jit));
    println!("- success: {ok_before}/{n} → {ok_after}/{n}");
    let r = |f: fn(&PhysicalReport) -> f32| mean(&reference, f);
    let reference_steps = bundle.config.diffusion.sample_steps;
    println!(
        "- the default sampler ({reference_steps} DDIM steps, no DNO) for reference: penetration {:.3} cm, frequency {:.3}, contact {:.3} cm, jitter {:.3} m/s², success {ok_reference}/{n}",
        r(|m| m.penetration_depth_cm), r(|m| m.penetration_frequency), r(|m| m.contact_distance_cm), r(|m| m.jitter_m_s2)
    );
    giraf::data::preview::write_contact_sheet(
        out.join("contact_sheet_before.png"),
        &body,
        &sheet_before,
        8,
        (120, 120),
    )?;
    giraf::data::preview::write_contact_sheet(
        out.join("contact_sheet_after.png"),
        &body,
        &sheet_after,
        8,
        (120, 120),
    )?;
    let json = serde_json::json!({
        "model": model.display().to_string(), "config": config, "windows": windows, "seed": seed, "final_steps": final_steps,
        "summary": { "penetration_depth_cm": pen, "penetration_frequency": freq, "contact_distance_cm": con, "jitter_m_s2": jit, "success": (ok_before, ok_after), "seconds_per_iteration_median": secs[secs.len() / 2] },
        "reference_sampler": { "steps": bundle.config.diffusion.sample_steps, "penetration_depth_cm": mean(&reference, |m| m.penetration_depth_cm), "penetration_frequency": mean(&reference, |m| m.penetration_frequency), "contact_distance_cm": mean(&reference, |m| m.contact_distance_cm), "jitter_m_s2": mean(&reference, |m| m.jitter_m_s2), "success": ok_reference },
        "samples": rows_json,
    });
    giraf::error::write_file(out.join("dno.json"), json.to_string().as_bytes())?;
    Ok(())
}
