//! How far a generation is: one report per step, what the page's progress callback receives (as
//! JSON) and what the page shows. Typed so that the page reads `step` for sampling and
//! `iteration` for DNO by the phase, not by guessing which field is there; its TypeScript type
//! (web/src/generated/Progress.ts) is derived from this one and kept equal by a test.
use serde::Serialize;

use crate::dno::IterationReport;

#[derive(Clone, Debug, PartialEq, Serialize)]
#[cfg_attr(test, derive(ts_rs::TS))]
#[serde(tag = "phase", rename_all = "snake_case")]
pub enum Progress {
    /// The prompt is being embedded.
    Text,
    /// DDIM step `step` (1-based: steps done) of `of`.
    Sampling { step: usize, of: usize },
    /// DNO iteration `iteration` (0-based) of `of`, with its losses before the update.
    Dno {
        of: usize,
        #[serde(flatten)]
        report: IterationReport,
    },
}

impl Progress {
    /// The share of the phase that is done, in [0, 1].
    pub fn fraction(&self) -> f64 {
        match self {
            Progress::Text => 0.0,
            Progress::Sampling { step, of } => *step as f64 / (*of).max(1) as f64,
            Progress::Dno { of, report } => (report.iteration + 1) as f64 / (*of).max(1) as f64,
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// `web/src/generated/<name>.ts` equals `decl`, or is rewritten with `GIRAF_WRITE_GENERATED=1`.
    pub(crate) fn check_generated(name: &str, decl: String) {
        let path = format!("{}/web/src/generated/{name}.ts", crate::REPO_ROOT);
        let want = format!(
            "// Generated from the Rust type `{name}` by ts-rs (cargo test); do not edit.\n{decl}\n"
        );
        if std::env::var_os("GIRAF_WRITE_GENERATED").is_some() {
            crate::error::write_file(&path, want.as_bytes()).unwrap();
        }
        let have = std::fs::read_to_string(&path).unwrap_or_default();
        assert_eq!(have, want, "{path} is stale: run the test with GIRAF_WRITE_GENERATED=1");
    }

    #[test]
    fn the_page_progress_type_is_the_rust_one() {
        use ts_rs::TS;
        let cfg = ts_rs::Config::new();
        // The DNO report is flattened into its variant: the file stands alone.
        check_generated("Progress", format!("export {}", Progress::decl(&cfg)));
    }

    #[test]
    fn progress_serialises_as_the_page_reads_it() {
        let json = |p: &Progress| serde_json::to_value(p).unwrap();
        assert_eq!(json(&Progress::Text), serde_json::json!({ "phase": "text" }));
        let s = Progress::Sampling { step: 3, of: 10 };
        assert_eq!(json(&s), serde_json::json!({ "phase": "sampling", "step": 3, "of": 10 }));
        assert!((s.fraction() - 0.3).abs() < 1e-12);
        let report = IterationReport {
            iteration: 4,
            stage: 1,
            stage_name: "contact".into(),
            learning_rate: 0.05,
            total: 1.0,
            contact: 0.5,
            collision: 0.25,
            smooth: 0.25,
        };
        let d = Progress::Dno { of: 10, report };
        let v = json(&d);
        assert_eq!(v["phase"], "dno");
        assert_eq!(v["iteration"], 4);
        assert_eq!(v["of"], 10);
        assert_eq!(v["stage_name"], "contact");
        assert!((d.fraction() - 0.5).abs() < 1e-12);
    }
}
