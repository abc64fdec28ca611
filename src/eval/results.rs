//! The protocol's numbers, aggregated per method, and docs/results.md. Means are over samples
//! (every test sequence × sample); contact precision / recall / F1 / accuracy pool the
//! (frame, hand) counts of all samples before dividing, so short clips do not weigh as much
//! as long ones. The held-out category (closet) is left out of the main tables and reported
//! in the generalisation table.
use serde::Serialize;

use crate::data::sequence::HandUse;
use crate::eval::metrics::ContactCounts;
use crate::eval::protocol::SampleScores;

/// Text–motion metrics of a method's clips (from the evaluator).
#[derive(Clone, Debug, Default, Serialize)]
pub struct Retrieval {
    /// Top-1, 2, 3 in batches of 32 (mean over shuffles), and their standard deviation.
    pub r_precision: Vec<f32>,
    pub r_precision_std: Vec<f32>,
    pub multimodal_distance: f32,
    pub fid: f64,
    pub diversity: f32,
    pub diversity_pairs: usize,
}

/// "The text names this hand (these hands); how often does the clip use them?"
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct HandControl {
    pub samples: usize,
    /// The named hand(s) are used (both, for "both hands").
    pub named_used: usize,
    /// Exactly the named hand(s), no other.
    pub only_named: usize,
}

#[derive(Clone, Debug, Default, Serialize)]
pub struct CategorySuccess {
    pub category: String,
    pub held_out: bool,
    pub samples: usize,
    pub success: usize,
    pub reach: usize,
    pub contact: usize,
    pub direction: usize,
}

#[derive(Clone, Debug, Default, Serialize)]
pub struct MethodSummary {
    pub method: String,
    /// What the method's model is (conditioning, FiLM input, size, training budget and
    /// switches), from its saved config tree; empty for the recorded reference.
    pub model: String,
    pub samples: usize,
    pub mpjpe_cm: f32,
    pub mpvpe_cm: f32,
    pub hand_error_cm: f32,
    pub object_error_cm: f32,
    /// Mean over samples whose recording has contact.
    pub contact_distance_cm: f32,
    pub contact: ContactCounts,
    pub contact_precision: f32,
    pub contact_recall: f32,
    pub contact_f1: f32,
    pub contact_accuracy: f32,
    pub penetration_cm: f32,
    pub penetration_frequency: f32,
    pub jitter_m_s2: f32,
    pub success_rate: f32,
    pub seconds_per_sample: f64,
    pub retrieval: Option<Retrieval>,
    /// Left, right, both.
    pub hand_control: [HandControl; 3],
    pub per_category: Vec<CategorySuccess>,
}

fn mean(xs: impl Iterator<Item = f32>) -> f32 {
    let (s, n) = xs.filter(|x| x.is_finite()).fold((0.0f64, 0usize), |(s, n), x| (s + x as f64, n + 1));
    if n == 0 { f32::NAN } else { (s / n as f64) as f32 }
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
                per_category.push(CategorySuccess { category: s.category.clone(), held_out: s.held_out, ..Default::default() });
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
        success_rate: seen.iter().filter(|s| s.success.success).count() as f32 / seen.len().max(1) as f32,
        seconds_per_sample: seen.iter().map(|s| s.seconds).sum::<f64>() / seen.len().max(1) as f64,
        retrieval: None,
        hand_control,
        per_category,
    }
}

/// Everything `giraf eval` writes (results.json) and renders (docs/results.md).
#[derive(Clone, Debug, Serialize)]
pub struct ResultsReport {
    pub dataset: serde_json::Value,
    pub protocol: serde_json::Value,
    pub evaluator: Option<serde_json::Value>,
    /// The recorded test sequences scored as if generated (reference row).
    pub ground_truth: MethodSummary,
    pub methods: Vec<MethodSummary>,
    pub samples: Vec<(String, Vec<SampleScores>)>,
}

fn f(x: f32, digits: usize) -> String {
    if x.is_finite() { format!("{x:.digits$}") } else { "–".into() }
}

fn pct(n: usize, d: usize) -> String {
    if d == 0 { "–".into() } else { format!("{:.0}% ({n}/{d})", 100.0 * n as f64 / d as f64) }
}

/// docs/results.md: the protocol, then the tables (ground truth first as the reference row).
pub fn markdown(r: &ResultsReport, command: &str) -> String {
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
    s.push_str("## Methods\n\nEvery model is the same denoiser (`model::denoiser`), trained by the same `giraf train` on the same corpus; only what its config switches differs. The object reaches it as `model.conditioning` says: **giraf** — the part's BPS o_d + geometry token, and per-frame hand distances and contacts to M basis points (dynamic BPS) fed through FiLM, with a learned embedding on locomotion frames (`zeros` = the \"without FiLM\" ablation); **chois** (CHOIS-style) — the part's BPS o_d + geometry as one static token, no per-frame object channels, no FiLM (the same model is GIRAF's \"without dynamic BPS\" ablation); **lingo** (LINGO-style) — a 12³ occupancy grid of the object and a hand goal (the handle centre), both in the canonical frame, + geometry as one static token (`features::object_condition`). The baselines are re-implementations of the conditioning idea on our network, not the original systems (CHOIS also has waypoints and guidance, LINGO a body-centred occupancy per frame).\n\n| method | model |\n|---|---|\n");
    for m in &r.methods {
        s.push_str(&format!("| {} | {} |\n", m.method, m.model));
    }
    s.push('\n');
    let rows: Vec<&MethodSummary> = std::iter::once(&r.ground_truth).chain(&r.methods).collect();
    s.push_str("## Table 1 — reconstruction and contact\n\n| method | samples | MPJPE (cm) ↓ | MPVPE (cm) ↓ | hand error (cm) ↓ | object error (cm) ↓ | contact distance (cm) ↓ | contact precision ↑ | recall ↑ | F1 ↑ | accuracy ↑ |\n|---|---|---|---|---|---|---|---|---|---|---|\n");
    for m in &rows {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            m.method, m.samples, f(m.mpjpe_cm, 1), f(m.mpvpe_cm, 1), f(m.hand_error_cm, 1), f(m.object_error_cm, 1), f(m.contact_distance_cm, 1),
            f(m.contact_precision, 3), f(m.contact_recall, 3), f(m.contact_f1, 3), f(m.contact_accuracy, 3)
        ));
    }
    s.push_str("\n## Table 2 — physical plausibility and text–motion agreement\n\n| method | penetration (cm) ↓ | penetration frequency ↓ | jitter (m/s²) ↓ | R-precision top-1 / 2 / 3 ↑ | MM distance ↓ | FID ↓ | diversity → | success ↑ | s per sample |\n|---|---|---|---|---|---|---|---|---|---|\n");
    for m in &rows {
        let (rp, mm, fid, div) = match &m.retrieval {
            Some(x) => (x.r_precision.iter().map(|v| format!("{v:.3}")).collect::<Vec<_>>().join(" / "), f(x.multimodal_distance, 3), format!("{:.3}", x.fid), f(x.diversity, 3)),
            None => ("–".into(), "–".into(), "–".into(), "–".into()),
        };
        s.push_str(&format!(
            "| {} | {} | {} | {} | {rp} | {mm} | {fid} | {div} | {} | {:.1} |\n",
            m.method, f(m.penetration_cm, 2), f(m.penetration_frequency, 3), f(m.jitter_m_s2, 1), f(m.success_rate * 100.0, 0) + "%", m.seconds_per_sample
        ));
    }
    s.push_str("\n## Table 3 — generalisation: success per category (test placements and scales are outside the training ranges; the closet is never seen in training)\n\n");
    let cats: Vec<(String, bool)> = r.ground_truth.per_category.iter().map(|c| (c.category.clone(), c.held_out)).collect();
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
        let h = |c: &HandControl| format!("{} / {}", pct(c.named_used, c.samples), pct(c.only_named, c.samples));
        s.push_str(&format!("| {} | {} | {} | {} |\n", m.method, h(&m.hand_control[0]), h(&m.hand_control[1]), h(&m.hand_control[2])));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::success::SuccessReport;

    fn sample(category: &str, held_out: bool, mpjpe: f32, contact: ContactCounts, hands: HandUse, used: [bool; 2], success: bool) -> SampleScores {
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
            success: SuccessReport { reach: true, contact: success, direction: success, success, min_hand_distance_m: 0.0, contact_frames: 0, moved_fraction: 0.0, interaction_frames: 1 },
            hands_named: hands,
            hands_used: used,
            seconds: 1.0,
        }
    }

    /// Means skip the held-out category; contact counts are pooled before dividing; hand
    /// control counts "named used" and "only named" separately; success is per category.
    #[test]
    fn summary_pools_and_separates_the_held_out_category() {
        let c = |tp, fp, tn, fn_| ContactCounts { true_positive: tp, false_positive: fp, true_negative: tn, false_negative: fn_ };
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
        assert!((m.contact_precision - 10.0 / 11.0).abs() < 1e-6 && (m.contact_recall - 10.0 / 19.0).abs() < 1e-6);
        assert_eq!((m.hand_control[0].samples, m.hand_control[0].named_used, m.hand_control[0].only_named), (2, 2, 1));
        assert_eq!((m.hand_control[2].samples, m.hand_control[2].named_used), (1, 0));
        assert_eq!(m.hand_control[1].samples, 0, "the held-out right-hand sample is not in hand control");
        assert!((m.success_rate - 2.0 / 3.0).abs() < 1e-6);
        let closet = m.per_category.iter().find(|c| c.category == "closet").unwrap();
        assert!(closet.held_out && closet.success == 1 && closet.samples == 1);
        assert_eq!(m.per_category.last().unwrap().category, "closet", "held out listed last");
    }
}
