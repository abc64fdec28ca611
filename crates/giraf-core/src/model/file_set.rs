//! The files a generative model is made of, handed over by the path each was fetched from.
//! The page fetches them (it owns caching) and passes them in one set instead of nine
//! positional byte arrays, where two arrays swapped by mistake were read as each other's
//! format and failed far from the cause. A file under a path that is not one of [`PATHS`], the
//! same path twice, or a needed file missing is an error naming the path.
use crate::error::{Error, Result};

/// The bundle's model configuration.
pub const MODEL_CONFIG: &str = "assets/model/config.json";
/// The bundle's normalisation statistics.
pub const MODEL_STATS: &str = "assets/model/stats.json";
/// The denoiser's weights (burnpack).
pub const MODEL_WEIGHTS: &str = "assets/model/denoiser.bpk";
/// The standing pose generations start from.
pub const START_POSE: &str = "assets/model/start_pose.json";
/// MiniLM's configuration.
pub const TEXT_CONFIG: &str = "models/minilm/config.json";
/// MiniLM's tokenizer.
pub const TEXT_TOKENIZER: &str = "models/minilm/tokenizer.json";
/// MiniLM's weights (safetensors); the page's warm-up model does without them.
pub const TEXT_WEIGHTS: &str = "models/minilm/model.safetensors";
/// The skinned body.
pub const BODY: &str = "assets/body.glb";

/// Every path a set may hold, as the page's web/src/model.ts `FILES` lists them.
pub const PATHS: [&str; 8] = [
    MODEL_CONFIG,
    MODEL_STATS,
    MODEL_WEIGHTS,
    START_POSE,
    TEXT_CONFIG,
    TEXT_TOKENIZER,
    TEXT_WEIGHTS,
    BODY,
];

/// Files by the path they were fetched from (see the module doc).
#[derive(Default)]
pub struct ModelFileSet {
    files: Vec<(&'static str, Vec<u8>)>,
}

impl ModelFileSet {
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds the bytes fetched from `path`.
    pub fn add(&mut self, path: &str, bytes: Vec<u8>) -> Result<()> {
        let Some(known) = PATHS.iter().copied().find(|p| *p == path) else {
            return Err(Error::invalid(format!(
                "model files: {path:?} is not a model file (expected one of {})",
                PATHS.join(", ")
            )));
        };
        if self.files.iter().any(|(p, _)| *p == known) {
            return Err(Error::invalid(format!("model files: {path} was handed over twice")));
        }
        self.files.push((known, bytes));
        Ok(())
    }

    /// Takes the bytes of `path` out of the set.
    pub fn take(&mut self, path: &str) -> Result<Vec<u8>> {
        match self.files.iter().position(|(p, _)| *p == path) {
            Some(i) => Ok(self.files.swap_remove(i).1),
            None => Err(Error::asset(path, "model files: this file was not handed over")),
        }
    }

    /// The paths held, in the order they were added.
    pub fn paths(&self) -> Vec<&'static str> {
        self.files.iter().map(|(p, _)| *p).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn files_are_taken_by_path_and_bad_sets_name_the_path() {
        let mut set = ModelFileSet::new();
        for (i, p) in PATHS.iter().enumerate() {
            set.add(p, vec![i as u8]).unwrap();
        }
        assert_eq!(set.paths(), PATHS.to_vec());
        // Taken by path whatever the order they came in.
        assert_eq!(set.take(BODY).unwrap(), vec![7]);
        assert_eq!(set.take(MODEL_CONFIG).unwrap(), vec![0]);
        let e = set.take(BODY).unwrap_err().to_string();
        assert!(e.contains(BODY) && e.contains("not handed over"), "{e}");
        let e = set.add(TEXT_WEIGHTS, vec![]).unwrap_err().to_string();
        assert!(e.contains(TEXT_WEIGHTS) && e.contains("twice"), "{e}");
        let e = set.add("assets/model/weights.bin", vec![]).unwrap_err().to_string();
        assert!(e.contains("assets/model/weights.bin") && e.contains(MODEL_WEIGHTS), "{e}");
    }

    /// The page's list of files is this one (web/src/model.ts `FILES`), so a file added on one
    /// side only fails here, not in a browser.
    #[test]
    fn the_page_lists_the_same_paths() {
        let ts = std::fs::read_to_string(
            std::path::Path::new(crate::REPO_ROOT).join("web/src/model.ts"),
        )
        .unwrap();
        let start = ts.find("const FILES = [").expect("web/src/model.ts has a FILES list");
        let list = &ts[start..start + ts[start..].find("] as const").unwrap()];
        let listed: Vec<&str> = list.split('\'').skip(1).step_by(2).collect();
        assert_eq!(listed, PATHS.to_vec());
    }
}
