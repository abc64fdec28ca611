//! Training-seed groups in one results.json. Runs named `NAME` and `NAME-seedK` whose model
//! descriptions are equal are one config trained from different seeds (initial weights, batch
//! order, training noise); the test samples' noise is the same for every run. At the 1,000-step
//! budget two seeds of one config differ by as much as any two methods do, and the single-run
//! paired intervals in `results` see only test-sample noise, so these tables put the runs of a
//! config together: their mean and spread, and differences whose interval also resamples runs.
use crate::eval::scores::{
    MethodSummary, PairedDifference, ResultsReport, SampleScores, BOOTSTRAP_RESAMPLES,
};

const SEED_SUFFIX: &str = "-seed";

/// `ours-1000-seed1` → `ours-1000`; a name without a `-seed<digits>` suffix is its own stem.
pub fn seed_stem(name: &str) -> &str {
    match name.rfind(SEED_SUFFIX) {
        Some(i)
            if i > 0 && {
                let digits = &name[i + SEED_SUFFIX.len()..];
                !digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit())
            } =>
        {
            &name[..i]
        }
        _ => name,
    }
}

/// A methods-table description without its leading "`RUN_DIR`: " (`protocol::Method::describe`):
/// the runs of one config live in different directories.
fn config_description(model: &str) -> &str {
    model
        .strip_prefix('`')
        .and_then(|rest| rest.split_once("`: "))
        .map_or(model, |(_, config)| config)
}

/// One config's runs, in the report's order.
pub struct SeedGroup<'a> {
    pub stem: String,
    pub runs: Vec<&'a MethodSummary>,
}

/// The methods of `r` grouped by (stem, model description apart from the run directory), in
/// order of first appearance, with groups of one run included. A `-seedK` run whose description differs from its stem's is
/// another config and gets a group of its own.
pub fn seed_groups(r: &ResultsReport) -> Vec<SeedGroup<'_>> {
    let mut groups: Vec<SeedGroup<'_>> = Vec::new();
    for m in &r.methods {
        let stem = seed_stem(&m.method);
        match groups.iter_mut().find(|g| {
            g.stem == stem && config_description(&g.runs[0].model) == config_description(&m.model)
        }) {
            Some(g) => g.runs.push(m),
            None => groups.push(SeedGroup { stem: stem.to_string(), runs: vec![m] }),
        }
    }
    groups
}

/// Mean over runs, per test sample, of `value(method run) − value(reference run)`, averaged over
/// the seen-category samples every run of both groups has (matched by sequence id and sample
/// index, finite values only). The 95 % interval is a two-level percentile bootstrap: each
/// resample draws the runs of each group with replacement, then the samples with replacement.
/// With two runs a group the run level underestimates seed variance (the resampled mean of two
/// runs varies half as much as a new pair of runs would), but it is no longer blind to it.
pub fn seed_level_difference(
    method: &[&[SampleScores]],
    reference: &[&[SampleScores]],
    value: impl Fn(&SampleScores) -> Option<f64>,
) -> Option<PairedDifference> {
    let first = method.first()?;
    reference.first()?;
    let lookup = |run: &[SampleScores], s: &SampleScores| -> Option<f64> {
        let x = run.iter().find(|x| x.id == s.id && x.sample == s.sample && !x.held_out)?;
        value(x).filter(|v| v.is_finite())
    };
    // rows[k] = (method run values, reference run values) for sample k.
    let rows: Vec<(Vec<f64>, Vec<f64>)> = first
        .iter()
        .filter(|s| !s.held_out)
        .filter_map(|s| {
            let m: Option<Vec<f64>> = method.iter().map(|run| lookup(run, s)).collect();
            let r: Option<Vec<f64>> = reference.iter().map(|run| lookup(run, s)).collect();
            Some((m?, r?))
        })
        .collect();
    if rows.is_empty() {
        return None;
    }
    let n = rows.len();
    let stat = |keys: &[usize], mr: &[usize], rr: &[usize]| -> f64 {
        keys.iter()
            .map(|&k| {
                let (m, r) = &rows[k];
                mr.iter().map(|&i| m[i]).sum::<f64>() / mr.len() as f64
                    - rr.iter().map(|&i| r[i]).sum::<f64>() / rr.len() as f64
            })
            .sum::<f64>()
            / keys.len() as f64
    };
    let all_keys: Vec<usize> = (0..n).collect();
    let all_m: Vec<usize> = (0..method.len()).collect();
    let all_r: Vec<usize> = (0..reference.len()).collect();
    let mean = stat(&all_keys, &all_m, &all_r);
    let mut rng = crate::rng::SplitMix64::new(0);
    let mut draw =
        |len: usize| -> Vec<usize> { (0..len).map(|_| rng.below(len as u64) as usize).collect() };
    let means: Vec<f64> = (0..BOOTSTRAP_RESAMPLES)
        .map(|_| {
            let (mr, rr) = (draw(method.len()), draw(reference.len()));
            stat(&draw(n), &mr, &rr)
        })
        .collect();
    Some(PairedDifference::from_resamples(mean, means, n))
}

fn spread(
    runs: &[&MethodSummary],
    value: impl Fn(&MethodSummary) -> Option<f64>,
    digits: usize,
    scale: f64,
    unit: &str,
) -> String {
    let v: Vec<f64> = runs
        .iter()
        .map(|m| value(m).filter(|x| x.is_finite()).map_or(f64::NAN, |x| x * scale))
        .collect();
    if v.iter().any(|x| x.is_nan()) {
        return "–".into();
    }
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    if v.len() == 1 {
        return format!("{mean:.digits$}{unit}");
    }
    let each: Vec<String> = v.iter().map(|x| format!("{x:.digits$}")).collect();
    format!("{mean:.digits$}{unit} ({})", each.join(" / "))
}

/// The "Across training seeds" section of docs/results.md: empty unless some config has two or
/// more runs. `reference`: the method whose group the differences are taken against.
pub fn markdown(r: &ResultsReport, reference: &str) -> String {
    let groups = seed_groups(r);
    if !groups.iter().any(|g| g.runs.len() > 1) {
        return String::new();
    }
    let mut s = String::from("## Across training seeds\n\nRuns named `NAME` and `NAME-seedK` with the same model description are one config trained from different seeds (initial weights, batch order, training noise; the test samples' noise is the same for every run). Each cell: the mean over the config's runs, then (with several) each run's value in the order listed. A difference between configs smaller than the spread between the runs of one config is not a finding.\n\n| config | runs | MPJPE (cm) ↓ | hand error (cm) ↓ | contact distance (cm) ↓ | F1 ↑ | penetration (cm) ↓ | FID ↓ | success ↑ |\n|---|---|---|---|---|---|---|---|---|\n");
    for g in &groups {
        let names: Vec<&str> = g.runs.iter().map(|m| m.method.as_str()).collect();
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            g.stem,
            names.join(", "),
            spread(&g.runs, |m| Some(m.mpjpe_cm as f64), 1, 1.0, ""),
            spread(&g.runs, |m| Some(m.hand_error_cm as f64), 1, 1.0, ""),
            spread(&g.runs, |m| Some(m.contact_distance_cm as f64), 1, 1.0, ""),
            spread(&g.runs, |m| Some(m.contact_f1 as f64), 3, 1.0, ""),
            spread(&g.runs, |m| Some(m.penetration_cm as f64), 2, 1.0, ""),
            spread(&g.runs, |m| m.retrieval.as_ref().map(|x| x.fid), 3, 1.0, ""),
            spread(&g.runs, |m| Some(m.success_rate as f64), 0, 100.0, "%"),
        ));
    }
    let Some(base) = groups.iter().find(|g| g.runs.iter().any(|m| m.method == reference)) else {
        s.push('\n');
        return s;
    };
    let compared: Vec<&SeedGroup<'_>> =
        groups.iter().filter(|g| g.runs.len() > 1 && !std::ptr::eq(*g, base)).collect();
    if compared.is_empty() {
        s.push('\n');
        return s;
    }
    let scores = |g: &SeedGroup<'_>| -> Vec<&[SampleScores]> {
        g.runs
            .iter()
            .filter_map(|m| {
                r.samples.iter().find(|(n, _)| *n == m.method).map(|(_, v)| v.as_slice())
            })
            .collect()
    };
    let base_scores = scores(base);
    let cell = PairedDifference::cell;
    s.push_str(&format!(
        "\nDifferences against the {} runs of {} ({}), per test sample averaged over each config's runs; the 95 % interval resamples the runs of both configs and then the samples ({BOOTSTRAP_RESAMPLES} two-level bootstrap resamples; with two runs a config it still underestimates seed noise). • marks intervals that exclude 0. Configs with several runs only.\n\n| config | runs | pairs | Δ MPJPE (cm) | Δ hand error (cm) | Δ contact distance (cm) | Δ penetration (cm) | Δ contact F1 per sample | Δ success (points) |\n|---|---|---|---|---|---|---|---|---|\n",
        base.runs.len(),
        base.stem,
        base.runs.iter().map(|m| m.method.as_str()).collect::<Vec<_>>().join(", ")
    ));
    for g in compared {
        let m = scores(g);
        let d = |value: &dyn Fn(&SampleScores) -> Option<f64>| {
            seed_level_difference(&m, &base_scores, value)
        };
        let pairs = d(&|x| Some(x.mpjpe_cm as f64)).map_or(0, |d| d.pairs);
        s.push_str(&format!(
            "| {} | {} | {pairs} | {} | {} | {} | {} | {} | {} |\n",
            g.stem,
            g.runs.len(),
            cell(d(&|x| Some(x.mpjpe_cm as f64)), 1.0, 1),
            cell(d(&|x| Some(x.hand_error_cm as f64)), 1.0, 1),
            cell(d(&|x| x.contact_distance_cm.map(|v| v as f64)), 1.0, 1),
            cell(d(&|x| Some(x.penetration_cm as f64)), 1.0, 2),
            cell(d(&|x| Some(x.contact.f1() as f64)), 1.0, 3),
            cell(d(&|x| Some(x.success.success as u8 as f64)), 100.0, 0),
        ));
    }
    s.push('\n');
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::sequence::HandUse;
    use crate::eval::metrics::ContactCounts;
    use crate::eval::results::summarize;
    use crate::eval::success::SuccessReport;

    fn scores(mpjpe: impl Fn(usize) -> f32) -> Vec<SampleScores> {
        (0..20)
            .map(|i| SampleScores {
                id: format!("s{i}"),
                category: "drawer".into(),
                held_out: false,
                text: String::new(),
                sample: 0,
                seed: i as u64,
                frames_generated: 10,
                frames_compared: 10,
                mpjpe_cm: mpjpe(i),
                mpvpe_cm: 1.0,
                hand_error_cm: 1.0,
                object_error_cm: 1.0,
                contact: ContactCounts::default(),
                contact_distance_cm: Some(3.0),
                penetration_cm: 0.5,
                penetration_frequency: 0.1,
                jitter_m_s2: 2.0,
                success: SuccessReport {
                    reach: true,
                    contact: true,
                    direction: true,
                    held: true,
                    success: true,
                    min_hand_distance_m: 0.0,
                    contact_frames: 0,
                    moved_fraction: 0.0,
                    unheld_travel_fraction: 0.0,
                    interaction_frames: 1,
                },
                hands_named: HandUse::None,
                hands_used: [false; 2],
                seconds: 1.0,
                peer: None,
            })
            .collect()
    }

    #[test]
    fn seed_stems_strip_only_a_numeric_seed_suffix() {
        assert_eq!(seed_stem("ours-1000-seed1"), "ours-1000");
        assert_eq!(seed_stem("chois-1000-seed12"), "chois-1000");
        assert_eq!(seed_stem("ours-1000"), "ours-1000");
        assert_eq!(seed_stem("ours-seedling"), "ours-seedling");
        assert_eq!(seed_stem("ours-seed"), "ours-seed");
        assert_eq!(seed_stem("-seed3"), "-seed3");
    }

    /// Two runs of a config that sit 10 cm apart around a reference at 15: the mean difference
    /// is 0, and the interval spans the two runs' own differences (−5 and +5), where each run
    /// paired alone would claim a zero-width interval at ±5.
    #[test]
    fn seed_level_interval_covers_the_spread_between_runs() {
        let (a, b, r) = (scores(|_| 10.0), scores(|_| 20.0), scores(|_| 15.0));
        let d = seed_level_difference(&[&a, &b], &[&r], |x| Some(x.mpjpe_cm as f64)).unwrap();
        assert_eq!(d.pairs, 20);
        assert!(d.mean.abs() < 1e-9, "{d:?}");
        assert!((d.lo + 5.0).abs() < 1e-9 && (d.hi - 5.0).abs() < 1e-9, "{d:?}");
        let single =
            crate::eval::results::paired_difference(&a, &r, |x| Some(x.mpjpe_cm as f64)).unwrap();
        assert!((single.lo + 5.0).abs() < 1e-9 && (single.hi + 5.0).abs() < 1e-9, "{single:?}");
        // A sample missing from one run drops out for all; no reference run, no difference.
        let mut short = b.clone();
        short.pop();
        assert_eq!(
            seed_level_difference(&[&a, &short], &[&r], |x| Some(x.mpjpe_cm as f64)).unwrap().pairs,
            19
        );
        assert!(seed_level_difference(&[&a], &[], |x| Some(x.mpjpe_cm as f64)).is_none());
    }

    /// Runs group by stem and model description (not by run directory); the section lists each
    /// run's value and the two-level differences against the reference's config.
    #[test]
    fn seed_section_groups_runs_of_one_config() {
        let (a, b, r0, r1, other) = (
            scores(|_| 10.0),
            scores(|_| 20.0),
            scores(|_| 15.0),
            scores(|_| 15.0),
            scores(|_| 99.0),
        );
        let with_model = |name: &str, s: &[SampleScores], model: &str| MethodSummary {
            model: model.into(),
            ..summarize(name, s)
        };
        let methods = vec![
            with_model("ours-1000", &r0, "`/runs/o`: m"),
            with_model("chois-1000", &a, "`/runs/c`: c"),
            with_model("ours-1000-seed1", &r1, "`/runs/o1`: m"),
            with_model("chois-1000-seed1", &b, "`/runs/c1`: c"),
            with_model("chois-1000-seed2", &other, "`/runs/c2`: another config"),
        ];
        let samples = vec![
            ("ours-1000".to_string(), r0.clone()),
            ("chois-1000".into(), a),
            ("ours-1000-seed1".into(), r1),
            ("chois-1000-seed1".into(), b),
            ("chois-1000-seed2".into(), other),
        ];
        let report = ResultsReport {
            command: String::new(),
            dataset: serde_json::json!({}),
            protocol: serde_json::json!({}),
            evaluator: None,
            ground_truth: summarize("recorded", &r0),
            methods,
            samples,
        };
        let groups = seed_groups(&report);
        let shape: Vec<(&str, usize)> =
            groups.iter().map(|g| (g.stem.as_str(), g.runs.len())).collect();
        assert_eq!(shape, [("ours-1000", 2), ("chois-1000", 2), ("chois-1000", 1)]);
        let md = markdown(&report, "ours-1000");
        assert!(
            md.contains("| chois-1000 | chois-1000, chois-1000-seed1 | 15.0 (10.0 / 20.0) |"),
            "{md}"
        );
        assert!(md.contains("| chois-1000 | 2 | 20 | +0.0 [-5.0, +5.0] |"), "{md}");
        assert!(!md.contains("| chois-1000 | 1 |"), "single runs have no seed-level row: {md}");
        assert!(
            md.contains(
                "| chois-1000 | chois-1000-seed2 | 99.0 | 1.0 | 3.0 | 0.000 | 0.50 | – | 100% |"
            ),
            "a single run is its value: {md}"
        );
        let only_reference = ResultsReport {
            methods: vec![
                report.methods[0].clone(),
                report.methods[2].clone(),
                report.methods[1].clone(),
            ],
            ..report.clone()
        };
        let md = markdown(&only_reference, "ours-1000");
        assert!(
            md.contains("## Across training seeds") && !md.contains("Differences against"),
            "no Δ table without a second config of several runs: {md}"
        );
        let singles = ResultsReport { methods: report.methods[..2].to_vec(), ..report };
        assert_eq!(markdown(&singles, "ours-1000"), "");
    }
}
