//! The protocol's numbers, aggregated per method, and docs/results.md. Means are over samples
//! (every test sequence × sample); contact precision / recall / F1 / accuracy pool the
//! (frame, hand) counts of all samples before dividing, so short clips do not weigh as much
//! as long ones. The held-out category (closet) is left out of the main tables and reported
//! in the generalisation table.

use crate::data::sequence::HandUse;
use crate::error::{Error, Result};
use crate::eval::metrics::ContactCounts;
pub use crate::eval::scores::{
    CategorySuccess, HandControl, MethodSummary, PairedDifference, PeerScores, PeerSummary,
    ResultsReport, Retrieval, SampleScores, BOOTSTRAP_RESAMPLES,
};

fn mean(xs: impl Iterator<Item = f32>) -> f32 {
    let (s, n) =
        xs.filter(|x| x.is_finite()).fold((0.0f64, 0usize), |(s, n), x| (s + x as f64, n + 1));
    if n == 0 {
        f32::NAN
    } else {
        (s / n as f64) as f32
    }
}

/// Aggregates a method's samples: the main numbers over the seen categories, success and hand
/// control per category including the held-out one.
pub fn summarize(method: &str, scores: &[SampleScores]) -> MethodSummary {
    let seen: Vec<&SampleScores> = scores.iter().filter(|s| !s.held_out).collect();
    let mut contact = ContactCounts::default();
    for s in &seen {
        contact.merge(&s.contact);
    }
    let mut hand_control = [HandControl::default(); 3];
    for s in &seen {
        let (k, named) = match s.hands_named {
            HandUse::Left => (0, [true, false]),
            HandUse::Right => (1, [false, true]),
            HandUse::Both => (2, [true, true]),
            HandUse::None => continue,
        };
        let h = &mut hand_control[k];
        h.samples += 1;
        h.named_used += ((!named[0] || s.hands_used[0]) && (!named[1] || s.hands_used[1])) as usize;
        h.only_named += (s.hands_used == named) as usize;
    }
    let mut per_category: Vec<CategorySuccess> = Vec::new();
    for s in scores {
        let c = match per_category.iter_mut().find(|c| c.category == s.category) {
            Some(c) => c,
            None => {
                per_category.push(CategorySuccess {
                    category: s.category.clone(),
                    held_out: s.held_out,
                    ..Default::default()
                });
                per_category.last_mut().expect("just pushed")
            }
        };
        c.samples += 1;
        c.success += s.success.success as usize;
        c.reach += s.success.reach as usize;
        c.contact += s.success.contact as usize;
        c.direction += s.success.direction as usize;
    }
    per_category.sort_by(|a, b| (a.held_out, &a.category).cmp(&(b.held_out, &b.category)));
    MethodSummary {
        method: method.to_string(),
        model: String::new(),
        samples: seen.len(),
        mpjpe_cm: mean(seen.iter().map(|s| s.mpjpe_cm)),
        mpvpe_cm: mean(seen.iter().map(|s| s.mpvpe_cm)),
        hand_error_cm: mean(seen.iter().map(|s| s.hand_error_cm)),
        object_error_cm: mean(seen.iter().map(|s| s.object_error_cm)),
        contact_distance_cm: mean(seen.iter().filter_map(|s| s.contact_distance_cm)),
        contact_precision: contact.precision(),
        contact_recall: contact.recall(),
        contact_f1: contact.f1(),
        contact_accuracy: contact.accuracy(),
        contact,
        penetration_cm: mean(seen.iter().map(|s| s.penetration_cm)),
        penetration_frequency: mean(seen.iter().map(|s| s.penetration_frequency)),
        jitter_m_s2: mean(seen.iter().map(|s| s.jitter_m_s2)),
        success_rate: seen.iter().filter(|s| s.success.success).count() as f32
            / seen.len().max(1) as f32,
        seconds_per_sample: seen.iter().map(|s| s.seconds).sum::<f64>() / seen.len().max(1) as f64,
        retrieval: None,
        hand_control,
        per_category,
        peer: summarize_peer(&seen),
    }
}

/// The peers' metrics over `seen` (None when no sample carries them).
fn summarize_peer(seen: &[&SampleScores]) -> Option<PeerSummary> {
    let peers: Vec<&PeerScores> = seen.iter().filter_map(|s| s.peer.as_ref()).collect();
    if peers.is_empty() {
        return None;
    }
    let moved: Vec<&&PeerScores> =
        peers.iter().filter(|p| p.hand_part.interaction_frames > 0).collect();
    let thresholds = crate::eval::peer_metrics::HAND_CONTACT_THRESHOLDS_M.len();
    Some(PeerSummary {
        samples: peers.len(),
        never_moved: peers.len() - moved.len(),
        contact_ratio: (0..thresholds)
            .map(|k| mean(moved.iter().filter_map(|p| p.hand_part.contact_ratio.get(k).copied())))
            .collect(),
        penetrating_share: mean(moved.iter().map(|p| p.hand_part.penetrating_share)),
        deepest_cm: mean(moved.iter().map(|p| p.hand_part.deepest_cm)),
        articulation_success_rate: peers.iter().filter(|p| p.articulation.success).count() as f32
            / peers.len() as f32,
        foot_sliding_mm: mean(peers.iter().map(|p| p.foot_sliding_mm)),
    })
}

/// Table 2b: the peers' stricter metrics (docs/metrics.md, "The peers' metrics").
fn peer_table(rows: &[&MethodSummary]) -> String {
    let f = |x: f32, d: usize| if x.is_finite() { format!("{x:.d$}") } else { "–".into() };
    let mut s = String::from("\n## Table 2b — the peers' metrics: CoDA's hand contact ratio (share of a hand's mesh vertices within 5 mm of the part, on frames where it moves; also at 1, 2 and 5 cm) and interpenetration, ArtiGrasp's articulation success (≥ 0.3 rad or 10 cm the asked way, held), CHOIS's foot sliding\n\n| method | contact ratio @5 mm ↑ | @1 cm | @2 cm | @5 cm | hand vertices inside the part ↓ | deepest (cm) ↓ | articulation success ↑ | part never moved | foot sliding (mm) ↓ |\n|---|---|---|---|---|---|---|---|---|---|\n");
    for m in rows {
        let Some(p) = &m.peer else {
            s.push_str(&format!("| {} | – | – | – | – | – | – | – | – | – |\n", m.method));
            continue;
        };
        let r = |k: usize| p.contact_ratio.get(k).map_or("–".into(), |&x| f(x, 3));
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {}% | {}/{} | {} |\n",
            m.method,
            r(0),
            r(1),
            r(2),
            r(3),
            f(p.penetrating_share, 4),
            f(p.deepest_cm, 2),
            f(p.articulation_success_rate * 100.0, 0),
            p.never_moved,
            p.samples,
            f(p.foot_sliding_mm, 2)
        ));
    }
    s
}

/// `giraf eval --append`: adds the methods of `new` to `base`, both from the same protocol on the
/// same data, so that a new checkpoint is scored and paired against methods evaluated earlier
/// without running them again (every sample's noise comes from its own seed). A method of `new`
/// that `base` already has replaces it in place. Refuses reports whose dataset, protocol,
/// evaluator or recorded test samples differ: their numbers would not be comparable.
pub fn merge(base: ResultsReport, new: ResultsReport) -> Result<ResultsReport> {
    let differs = |what: &str, a: &serde_json::Value, b: &serde_json::Value| -> Result<()> {
        if a == b {
            Ok(())
        } else {
            Err(Error::invalid(format!("--append: the existing results have another {what} ({a}) than this run ({b}); evaluate all methods again instead")))
        }
    };
    differs("dataset", &base.dataset, &new.dataset)?;
    differs("protocol", &base.protocol, &new.protocol)?;
    differs(
        "evaluator",
        &base.evaluator.clone().unwrap_or_default(),
        &new.evaluator.clone().unwrap_or_default(),
    )?;
    // The recorded clips scored against themselves fingerprint the corpus: the same sequences,
    // frame counts, contact distances and penetration, or the pairs would not be pairs.
    let recorded = |r: &ResultsReport| -> Vec<(String, usize, usize)> {
        r.samples
            .first()
            .map(|(_, s)| s.iter().map(|x| (x.id.clone(), x.sample, x.frames_compared)).collect())
            .unwrap_or_default()
    };
    let close =
        |a: f32, b: f32| (a.is_nan() && b.is_nan()) || (a - b).abs() <= 1e-4 * (1.0 + a.abs());
    let same_values = match (base.samples.first(), new.samples.first()) {
        (Some((_, a)), Some((_, b))) => a.iter().zip(b).all(|(x, y)| {
            close(x.penetration_cm, y.penetration_cm)
                && close(
                    x.contact_distance_cm.unwrap_or(f32::NAN),
                    y.contact_distance_cm.unwrap_or(f32::NAN),
                )
        }),
        _ => true,
    };
    if recorded(&base) != recorded(&new) || !same_values {
        return Err(Error::invalid("--append: the existing results were scored on other test samples (or another corpus) than this run; evaluate all methods again instead"));
    }
    let mut out = base;
    for m in new.methods {
        let scores = new
            .samples
            .iter()
            .find(|(n, _)| *n == m.method)
            .map(|(_, s)| s.clone())
            .unwrap_or_default();
        match out.methods.iter().position(|x| x.method == m.method) {
            Some(i) => out.methods[i] = m.clone(),
            None => out.methods.push(m.clone()),
        }
        match out.samples.iter().position(|(n, _)| *n == m.method) {
            Some(i) => out.samples[i].1 = scores,
            None => out.samples.push((m.method.clone(), scores)),
        }
    }
    // Each command once, in the order last run: re-running a method replaces its earlier run.
    let mut steps: Vec<&str> = out
        .command
        .split(COMMAND_SEPARATOR)
        .filter(|c| !c.is_empty() && *c != new.command)
        .collect();
    steps.push(&new.command);
    out.command = steps.join(COMMAND_SEPARATOR);
    Ok(out)
}

/// Between the commands of a merged report, inside the markdown's backticks.
const COMMAND_SEPARATOR: &str = "` then `";

fn f(x: f32, digits: usize) -> String {
    if x.is_finite() {
        format!("{x:.digits$}")
    } else {
        "–".into()
    }
}

fn pct(n: usize, d: usize) -> String {
    if d == 0 {
        "–".into()
    } else {
        format!("{:.0}% ({n}/{d})", 100.0 * n as f64 / d as f64)
    }
}

/// docs/results.md: the protocol, then the tables (ground truth first as the reference row).
/// `value(method) − value(reference)` over the seen-category samples present in both (matched
/// by sequence id and sample index); pairs where either value is not finite are skipped.
/// `None` with no pair.
pub fn paired_difference(
    method: &[SampleScores],
    reference: &[SampleScores],
    value: impl Fn(&SampleScores) -> Option<f64>,
) -> Option<PairedDifference> {
    let d: Vec<f64> = method
        .iter()
        .filter(|m| !m.held_out)
        .filter_map(|m| {
            let r = reference.iter().find(|r| r.id == m.id && r.sample == m.sample)?;
            let (a, b) = (value(m)?, value(r)?);
            (a.is_finite() && b.is_finite()).then_some(a - b)
        })
        .collect();
    if d.is_empty() {
        return None;
    }
    let n = d.len();
    let mean = d.iter().sum::<f64>() / n as f64;
    let mut rng = crate::rng::SplitMix64::new(0);
    let means: Vec<f64> = (0..BOOTSTRAP_RESAMPLES)
        .map(|_| (0..n).map(|_| d[rng.below(n as u64) as usize]).sum::<f64>() / n as f64)
        .collect();
    Some(PairedDifference::from_resamples(mean, means, n))
}

/// The paired-differences table against `reference` (a method name in the report).
fn paired_table(r: &ResultsReport, reference: &str) -> String {
    let Some((_, base)) = r.samples.iter().find(|(n, _)| n == reference) else {
        return String::new();
    };
    let cell = PairedDifference::cell;
    let mut s = format!("## Paired differences against {reference}\n\nEach method minus {reference} on the same seen-category test samples (same sequence, same sample index), the mean with a 95 % bootstrap interval ({BOOTSTRAP_RESAMPLES} resamples of the pairs); • marks intervals that exclude 0. Lower is better for the distances, higher for success and F1.\n\n| method | pairs | Δ MPJPE (cm) | Δ hand error (cm) | Δ contact distance (cm) | Δ penetration (cm) | Δ contact F1 per sample | Δ success (points) |\n|---|---|---|---|---|---|---|---|\n");
    for (name, samples) in r.samples.iter().filter(|(n, _)| n != reference && n != "recorded") {
        let pairs =
            paired_difference(samples, base, |x| Some(x.mpjpe_cm as f64)).map_or(0, |d| d.pairs);
        s.push_str(&format!(
            "| {name} | {pairs} | {} | {} | {} | {} | {} | {} |\n",
            cell(paired_difference(samples, base, |x| Some(x.mpjpe_cm as f64)), 1.0, 1),
            cell(paired_difference(samples, base, |x| Some(x.hand_error_cm as f64)), 1.0, 1),
            cell(
                paired_difference(samples, base, |x| x.contact_distance_cm.map(|v| v as f64)),
                1.0,
                1
            ),
            cell(paired_difference(samples, base, |x| Some(x.penetration_cm as f64)), 1.0, 2),
            cell(paired_difference(samples, base, |x| Some(x.contact.f1() as f64)), 1.0, 3),
            cell(
                paired_difference(samples, base, |x| Some(x.success.success as u8 as f64)),
                100.0,
                0
            ),
        ));
    }
    s.push('\n');
    s
}

/// The share of the part's travel that happened with no hand within 5 cm of it, averaged over
/// the seen-category samples whose part moved (`SuccessReport::unheld_travel_fraction`); `None`
/// when no part moved. The decoding's hand coupling makes it 0 by construction; the column
/// shows that it holds on the whole test split, for every method.
pub fn unheld_travel_share(scores: &[SampleScores]) -> Option<f32> {
    let moved: Vec<f32> = scores
        .iter()
        .filter(|s| !s.held_out && s.success.moved_fraction > 0.0)
        .map(|s| s.success.unheld_travel_fraction)
        .collect();
    (!moved.is_empty()).then(|| mean(moved.into_iter()))
}

/// docs/results.md. `reference`: the method (or comma-separated methods) the paired differences
/// are taken against (default: the first method).
pub fn markdown(r: &ResultsReport, reference: Option<&str>) -> String {
    let command = if r.command.is_empty() {
        "(the command was not recorded in this results.json)"
    } else {
        r.command.as_str()
    };
    let mut s = String::new();
    s.push_str("# Results\n\n");
    s.push_str(&format!(
        "Regenerate with `{command}` (every number below is also in its `results.json`), on the corpus `giraf data synth --out {} --sequences {} --seed {}` writes (deterministic).\n\n",
        r.dataset["dir"].as_str().unwrap_or("DIR"),
        r.dataset["corpus_sequences"],
        r.dataset["corpus_seed"]
    ));
    s.push_str("These numbers are on **our synthetic corpus** (docs/data.md), not on the paper's ParaHome + BABEL: the paper's own numbers are not reproduced here (no copy of the paper's tables is available offline), and they would not be comparable anyway — different data, body model and test set.\n\n");
    s.push_str("## Protocol\n\n");
    s.push_str(&format!("- dataset: `{}`\n", r.dataset));
    s.push_str(&format!("- protocol: `{}`\n", r.protocol));
    s.push_str("- Every test sequence with an object is generated again from its recorded first frame (pose), the part's recorded state in that frame, the object and placement, and its text; the generation is compared frame by frame with the recorded continuation over the first min(generated, recorded) frames at 30 fps. Definitions: docs/metrics.md. Contact: per (frame, hand), a hand is in contact when its nearest effector is within 5 cm of the part's surface, on the generated and on the recorded clip alike. Penetration: deepest body vertex per frame, exact geometry, frequency = frames deeper than 5 mm.\n");
    s.push_str("- The main tables average over the seen categories (drawer, microwave, refrigerator, washing machine); the held-out closet is only in the generalisation table. The first row scores the recorded clips themselves: it is the reference for contact, penetration and success, not a method.\n\n");
    if let Some(e) = &r.evaluator {
        s.push_str(&format!("Evaluator (text–motion embeddings for R-precision, FID, MM distance, diversity): `{e}`\n\n"));
    }
    s.push_str("## Methods\n\nEvery model is the same denoiser (`model::denoiser`), trained by the same `giraf train` on the same corpus; only what its config switches differs. The object reaches it as `model.conditioning` says: **giraf** — the part's BPS o_d + geometry token, and per-frame hand distances and contacts to M basis points (dynamic BPS) fed through FiLM, with a learned embedding on locomotion frames (`zeros` = the \"without FiLM\" ablation); **chois** (CHOIS-style) — the part's BPS o_d + geometry as one static token, no per-frame object channels, no FiLM (the same model is GIRAF's \"without dynamic BPS\" ablation); **lingo** (LINGO-style) — a 12³ occupancy grid of the object and a hand goal (the handle centre), both in the canonical frame, + geometry as one static token (`model::object_condition`); **+ hand goal** — that same handle centre appended to the giraf or chois static token (`hand_goal` in the config). The baselines are re-implementations of the conditioning idea on our network, not the original systems (CHOIS also has waypoints and guidance, LINGO a body-centred occupancy per frame).\n\n| method | model |\n|---|---|\n");
    for m in &r.methods {
        s.push_str(&format!("| {} | {} |\n", m.method, m.model));
    }
    s.push('\n');
    let rows: Vec<&MethodSummary> = std::iter::once(&r.ground_truth).chain(&r.methods).collect();
    s.push_str("## Table 1 — reconstruction and contact\n\n| method | samples | MPJPE (cm) ↓ | MPVPE (cm) ↓ | hand error (cm) ↓ | object error (cm) ↓ | contact distance (cm) ↓ | contact precision ↑ | recall ↑ | F1 ↑ | accuracy ↑ |\n|---|---|---|---|---|---|---|---|---|---|---|\n");
    for m in &rows {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            m.method,
            m.samples,
            f(m.mpjpe_cm, 1),
            f(m.mpvpe_cm, 1),
            f(m.hand_error_cm, 1),
            f(m.object_error_cm, 1),
            f(m.contact_distance_cm, 1),
            f(m.contact_precision, 3),
            f(m.contact_recall, 3),
            f(m.contact_f1, 3),
            f(m.contact_accuracy, 3)
        ));
    }
    s.push_str("\n## Table 2 — physical plausibility and text–motion agreement\n\n| method | penetration (cm) ↓ | penetration frequency ↓ | jitter (m/s²) ↓ | R-precision top-1 / 2 / 3 ↑ | MM distance ↓ | FID ↓ | diversity → | success ↑ | part travel with no hand near ↓ | s per sample |\n|---|---|---|---|---|---|---|---|---|---|---|\n");
    for m in &rows {
        let (rp, mm, fid, div) = match &m.retrieval {
            Some(x) => (
                x.r_precision.iter().map(|v| format!("{v:.3}")).collect::<Vec<_>>().join(" / "),
                f(x.multimodal_distance, 3),
                format!("{:.3}", x.fid),
                f(x.diversity, 3),
            ),
            None => ("–".into(), "–".into(), "–".into(), "–".into()),
        };
        let unheld = r
            .samples
            .iter()
            .find(|(name, _)| {
                *name == m.method || (std::ptr::eq(*m, &r.ground_truth) && name == "recorded")
            })
            .and_then(|(_, scores)| unheld_travel_share(scores))
            .map_or("–".into(), |u| format!("{:.1}%", u * 100.0));
        s.push_str(&format!(
            "| {} | {} | {} | {} | {rp} | {mm} | {fid} | {div} | {} | {unheld} | {:.1} |\n",
            m.method,
            f(m.penetration_cm, 2),
            f(m.penetration_frequency, 3),
            f(m.jitter_m_s2, 1),
            f(m.success_rate * 100.0, 0) + "%",
            m.seconds_per_sample
        ));
    }
    s.push_str("\ns per sample: wall-clock seconds of one generation on the machine that ran the evaluation, under whatever else it was running then (methods evaluated together share its cores); compare it only between methods of one `giraf eval` run.\n");
    if rows.iter().any(|m| m.peer.is_some()) {
        s.push_str(&peer_table(&rows));
    }
    s.push_str("\n## Table 3 — generalisation: success per category (test placements and scales are outside the training ranges; the closet is never seen in training)\n\n");
    let cats: Vec<(String, bool)> =
        r.ground_truth.per_category.iter().map(|c| (c.category.clone(), c.held_out)).collect();
    s.push_str("| method |");
    for (c, held) in &cats {
        s.push_str(&format!(" {c}{} |", if *held { " (held out)" } else { "" }));
    }
    s.push_str("\n|---|");
    s.push_str(&"---|".repeat(cats.len()));
    s.push('\n');
    for m in &rows {
        s.push_str(&format!("| {} |", m.method));
        for (c, _) in &cats {
            let v = m.per_category.iter().find(|x| &x.category == c);
            s.push_str(&format!(" {} |", v.map_or("–".into(), |v| pct(v.success, v.samples))));
        }
        s.push('\n');
    }
    s.push_str("\nSuccess = reach ∧ a hand within 2 cm of the part on ≥ 6 frames ∧ the part moved ≥ 25 % of its range the way the text asks first (open for open / open-close / put-in / take-out, close for close); `eval::success`.\n\n");
    s.push_str("## Hand control\n\nFor texts that name the hand(s): how often the clip uses them (a hand is used when its nearest effector is within 5 cm of the part on ≥ 6 frames), and how often it uses exactly them.\n\n| method | left: named used / only | right: named used / only | both: named used / only |\n|---|---|---|---|\n");
    for m in &rows {
        let h = |c: &HandControl| {
            format!("{} / {}", pct(c.named_used, c.samples), pct(c.only_named, c.samples))
        };
        s.push_str(&format!(
            "| {} | {} | {} | {} |\n",
            m.method,
            h(&m.hand_control[0]),
            h(&m.hand_control[1]),
            h(&m.hand_control[2])
        ));
    }
    s.push('\n');
    let references = reference_names(r, reference);
    if r.methods.len() > 1 {
        for reference in &references {
            s.push_str(&paired_table(r, reference));
        }
        if let Some(first) = references.first() {
            s.push_str(&crate::eval::seeds::markdown(r, first));
        }
    }
    s
}

/// `--reference`: one method name or several, comma-separated (a paired table against each; the
/// across-seeds differences against the first); none given, the first method.
pub fn reference_names<'a>(r: &'a ResultsReport, reference: Option<&'a str>) -> Vec<&'a str> {
    match reference {
        Some(list) => split_references(list),
        None => r.methods.first().map(|m| m.method.as_str()).into_iter().collect(),
    }
}

/// The names in a `--reference` list ("a, b" → ["a", "b"]).
pub fn split_references(list: &str) -> Vec<&str> {
    list.split(',').map(str::trim).filter(|x| !x.is_empty()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::success::SuccessReport;

    fn sample(
        category: &str,
        held_out: bool,
        mpjpe: f32,
        contact: ContactCounts,
        hands: HandUse,
        used: [bool; 2],
        success: bool,
    ) -> SampleScores {
        SampleScores {
            id: format!("{category}-{mpjpe}"),
            category: category.into(),
            held_out,
            text: String::new(),
            sample: 0,
            seed: 0,
            frames_generated: 10,
            frames_compared: 10,
            mpjpe_cm: mpjpe,
            mpvpe_cm: mpjpe,
            hand_error_cm: mpjpe,
            object_error_cm: 1.0,
            contact,
            contact_distance_cm: None,
            penetration_cm: 0.5,
            penetration_frequency: 0.1,
            jitter_m_s2: 2.0,
            success: SuccessReport {
                reach: true,
                contact: success,
                direction: success,
                held: true,
                success,
                min_hand_distance_m: 0.0,
                contact_frames: 0,
                moved_fraction: 0.0,
                unheld_travel_fraction: 0.0,
                interaction_frames: 1,
            },
            hands_named: hands,
            hands_used: used,
            seconds: 1.0,
            peer: None,
        }
    }

    /// Means skip the held-out category; contact counts are pooled before dividing; hand
    /// control counts "named used" and "only named" separately; success is per category.
    #[test]
    fn summary_pools_and_separates_the_held_out_category() {
        let c = |tp, fp, tn, fn_| ContactCounts {
            true_positive: tp,
            false_positive: fp,
            true_negative: tn,
            false_negative: fn_,
        };
        let scores = vec![
            sample("drawer", false, 10.0, c(9, 1, 0, 0), HandUse::Left, [true, true], true),
            sample("drawer", false, 20.0, c(1, 0, 10, 9), HandUse::Left, [true, false], false),
            sample("microwave", false, 30.0, c(0, 0, 5, 0), HandUse::Both, [true, false], true),
            sample("closet", true, 1000.0, c(0, 50, 0, 50), HandUse::Right, [false, true], true),
        ];
        let m = summarize("x", &scores);
        assert_eq!(m.samples, 3);
        assert!((m.mpjpe_cm - 20.0).abs() < 1e-5, "held out excluded: {}", m.mpjpe_cm);
        // Pooled: TP 10, FP 1, FN 9 → P 10/11, R 10/19.
        assert!(
            (m.contact_precision - 10.0 / 11.0).abs() < 1e-6
                && (m.contact_recall - 10.0 / 19.0).abs() < 1e-6
        );
        assert_eq!(
            (m.hand_control[0].samples, m.hand_control[0].named_used, m.hand_control[0].only_named),
            (2, 2, 1)
        );
        assert_eq!((m.hand_control[2].samples, m.hand_control[2].named_used), (1, 0));
        assert_eq!(
            m.hand_control[1].samples, 0,
            "the held-out right-hand sample is not in hand control"
        );
        assert!((m.success_rate - 2.0 / 3.0).abs() < 1e-6);
        let closet = m.per_category.iter().find(|c| c.category == "closet").unwrap();
        assert!(closet.held_out && closet.success == 1 && closet.samples == 1);
        assert_eq!(m.per_category.last().unwrap().category, "closet", "held out listed last");
    }

    /// A constant shift is recovered exactly (interval of zero width); unmatched and held-out
    /// samples are not paired; a noisy difference gets an interval that contains its mean.
    #[test]
    fn paired_differences_match_hand_made_cases() {
        let c = ContactCounts::default();
        let base: Vec<SampleScores> = (0..10)
            .map(|i| SampleScores {
                id: format!("s{i}"),
                ..sample(
                    "drawer",
                    false,
                    10.0 + i as f32,
                    c,
                    HandUse::Left,
                    [true, false],
                    i % 2 == 0,
                )
            })
            .collect();
        let mut shifted: Vec<SampleScores> =
            base.iter().map(|b| SampleScores { mpjpe_cm: b.mpjpe_cm + 2.0, ..b.clone() }).collect();
        shifted.push(SampleScores { id: "only-here".into(), ..base[0].clone() });
        shifted.push(SampleScores {
            id: "s1".into(),
            held_out: true,
            mpjpe_cm: 1e6,
            ..base[1].clone()
        });
        let d = paired_difference(&shifted, &base, |x| Some(x.mpjpe_cm as f64)).unwrap();
        assert_eq!(d.pairs, 10);
        assert!(
            (d.mean - 2.0).abs() < 1e-9 && (d.lo - 2.0).abs() < 1e-9 && (d.hi - 2.0).abs() < 1e-9,
            "{d:?}"
        );
        let noisy: Vec<SampleScores> = base
            .iter()
            .enumerate()
            .map(|(i, b)| SampleScores {
                mpjpe_cm: b.mpjpe_cm + if i % 2 == 0 { 3.0 } else { -1.0 },
                ..b.clone()
            })
            .collect();
        let d = paired_difference(&noisy, &base, |x| Some(x.mpjpe_cm as f64)).unwrap();
        assert!(
            (d.mean - 1.0).abs() < 1e-9 && d.lo < 1.0 && d.hi > 1.0 && d.lo >= -1.0 && d.hi <= 3.0,
            "{d:?}"
        );
        assert!(paired_difference(&noisy, &base, |_| None).is_none());
    }

    /// results.json reads back (NaN written as null comes back NaN) and renders the same
    /// results.md, with the paired table against the first method.
    #[test]
    fn unheld_travel_share_averages_the_seen_samples_whose_part_moved() {
        let c = ContactCounts::default();
        let with = |held_out: bool, moved: f32, unheld: f32| {
            let mut s = sample("drawer", held_out, 1.0, c, HandUse::Left, [true, false], true);
            s.success.moved_fraction = moved;
            s.success.unheld_travel_fraction = unheld;
            s
        };
        // The still part (moved 0) and the held-out closet do not count.
        let scores = [
            with(false, 0.5, 0.2),
            with(false, 0.8, 0.0),
            with(false, 0.0, 0.0),
            with(true, 0.5, 1.0),
        ];
        assert!((unheld_travel_share(&scores).unwrap() - 0.1).abs() < 1e-6);
        assert_eq!(unheld_travel_share(&scores[2..3]), None);
    }

    #[test]
    fn report_round_trips_through_json() {
        let c = ContactCounts {
            true_positive: 1,
            false_positive: 0,
            true_negative: 3,
            false_negative: 1,
        };
        let a: Vec<SampleScores> = (0..4)
            .map(|i| SampleScores {
                id: format!("s{i}"),
                ..sample("drawer", false, 5.0 + i as f32, c, HandUse::Left, [true, false], true)
            })
            .collect();
        let b: Vec<SampleScores> =
            a.iter().map(|x| SampleScores { mpjpe_cm: x.mpjpe_cm + 1.0, ..x.clone() }).collect();
        let mut gt = summarize("recorded", &a);
        gt.contact_distance_cm = f32::NAN;
        let report = ResultsReport {
            command: "giraf eval --test".into(),
            dataset: serde_json::json!({ "dir": "d", "corpus_sequences": 4, "corpus_seed": 0 }),
            protocol: serde_json::json!({}),
            evaluator: None,
            ground_truth: gt,
            methods: vec![
                summarize("one", &a),
                MethodSummary { model: "m".into(), ..summarize("two", &b) },
            ],
            samples: vec![("recorded".into(), a.clone()), ("one".into(), a), ("two".into(), b)],
        };
        let json = serde_json::to_string(&report).unwrap();
        let back: ResultsReport = serde_json::from_str(&json).unwrap();
        assert!(back.ground_truth.contact_distance_cm.is_nan());
        let md = markdown(&back, None);
        assert_eq!(md, markdown(&report, None));
        assert!(
            md.contains("## Paired differences against one")
                && md.contains("| two | 4 | +1.0 [+1.0, +1.0] •"),
            "{md}"
        );
        assert!(md.contains("giraf eval --test"));
        let both = markdown(&back, Some("one, two"));
        assert!(
            both.contains("## Paired differences against one")
                && both.contains("## Paired differences against two")
                && both.contains("| one | 4 | -1.0 [-1.0, -1.0] •"),
            "{both}"
        );
    }

    /// Appending adds a method with its samples, replaces one of the same name in place, and
    /// refuses results from another protocol or other test samples.
    #[test]
    fn merge_appends_replaces_and_refuses_other_protocols() {
        let c = ContactCounts::default();
        let a: Vec<SampleScores> = (0..3)
            .map(|i| SampleScores {
                id: format!("s{i}"),
                ..sample("drawer", false, 5.0 + i as f32, c, HandUse::Left, [true, false], true)
            })
            .collect();
        let shift = |d: f32| -> Vec<SampleScores> {
            a.iter().map(|x| SampleScores { mpjpe_cm: x.mpjpe_cm + d, ..x.clone() }).collect()
        };
        let report = |methods: &[(&str, Vec<SampleScores>)], command: &str| ResultsReport {
            command: command.into(),
            dataset: serde_json::json!({ "dir": "d" }),
            protocol: serde_json::json!({ "steps": 50 }),
            evaluator: None,
            ground_truth: summarize("recorded", &a),
            methods: methods.iter().map(|(n, s)| summarize(n, s)).collect(),
            samples: std::iter::once(("recorded".to_string(), a.clone()))
                .chain(methods.iter().map(|(n, s)| (n.to_string(), s.clone())))
                .collect(),
        };
        let base = report(&[("one", shift(0.0)), ("two", shift(1.0))], "giraf eval A");
        let merged = merge(
            base.clone(),
            report(&[("three", shift(3.0)), ("one", shift(10.0))], "giraf eval B --append"),
        )
        .unwrap();
        let names: Vec<&str> = merged.methods.iter().map(|m| m.method.as_str()).collect();
        assert_eq!(names, ["one", "two", "three"]);
        assert_eq!(
            merged.samples.iter().map(|(n, _)| n.as_str()).collect::<Vec<_>>(),
            ["recorded", "one", "two", "three"]
        );
        assert!(
            (merged.methods[0].mpjpe_cm - 16.0).abs() < 1e-5
                && (merged.samples[1].1[0].mpjpe_cm - 15.0).abs() < 1e-5
        );
        assert!((merged.methods[2].mpjpe_cm - 9.0).abs() < 1e-5);
        assert_eq!(merged.command, "giraf eval A` then `giraf eval B --append");
        // Appending C, then B again: B's earlier run is superseded, so it is listed once, last.
        let c = merge(merged.clone(), report(&[("four", shift(4.0))], "giraf eval C --append"));
        let again = merge(c.unwrap(), report(&[("three", shift(2.0))], "giraf eval B --append"));
        assert_eq!(
            again.unwrap().command,
            "giraf eval A` then `giraf eval C --append` then `giraf eval B --append"
        );
        let mut other = report(&[("three", shift(3.0))], "x");
        other.protocol = serde_json::json!({ "steps": 20 });
        assert!(merge(base.clone(), other).unwrap_err().to_string().contains("another protocol"));
        let mut fewer = report(&[("three", shift(3.0))], "x");
        fewer.samples[0].1.pop();
        assert!(merge(base.clone(), fewer).unwrap_err().to_string().contains("other test samples"));
        let mut other_corpus = report(&[("three", shift(3.0))], "x");
        other_corpus.samples[0].1[1].penetration_cm += 0.5;
        assert!(merge(base, other_corpus).unwrap_err().to_string().contains("another corpus"));
    }
}
