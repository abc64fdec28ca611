//! The sentence embeddings of a run's prompts, cached in the run directory
//! (`text_embeddings.json`): a resumed run embeds only what is new, and every window looks its
//! prompt up by text.
use std::path::Path;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::dataset::WindowDataset;
use super::trainer::TextEmbedder;
use crate::error::{read_file, write_file, Error, Result};

#[derive(Serialize, Deserialize)]
struct TextCache {
    texts: Vec<String>,
    embeddings: Vec<Vec<f32>>,
}

/// One embedding per entry of each dataset's `texts`, embedding (and caching in `out`) the
/// prompts the cache does not hold yet.
pub(crate) fn embed_splits(
    out: &Path,
    splits: [&WindowDataset; 2],
    embed: &mut TextEmbedder,
    text_dim: usize,
    log: &mut dyn FnMut(&str),
) -> Result<[Vec<Vec<f32>>; 2]> {
    let cache_path = out.join("text_embeddings.json");
    let mut cache: TextCache = if cache_path.exists() {
        serde_json::from_slice(&read_file(&cache_path)?)
            .map_err(|e| Error::invalid(format!("{}: {e}", cache_path.display())))?
    } else {
        TextCache { texts: Vec::new(), embeddings: Vec::new() }
    };
    let missing: Vec<String> = splits
        .iter()
        .flat_map(|ds| &ds.texts)
        .filter(|t| !cache.texts.contains(t))
        .cloned()
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    if !missing.is_empty() {
        let t = Instant::now();
        let e = embed(&missing)?;
        if e.len() != missing.len() || e.iter().any(|v| v.len() != text_dim) {
            return Err(Error::invalid(
                "text embedder returned the wrong number or size of embeddings",
            ));
        }
        cache.texts.extend(missing.iter().cloned());
        cache.embeddings.extend(e);
        write_file(&cache_path, &serde_json::to_vec(&cache).expect("cache serialises"))?;
        log(&format!(
            "embedded {} distinct prompts in {:.1} s",
            missing.len(),
            t.elapsed().as_secs_f64()
        ));
    }
    Ok([embeddings_for(splits[0], &cache)?, embeddings_for(splits[1], &cache)?])
}

fn embeddings_for(ds: &WindowDataset, cache: &TextCache) -> Result<Vec<Vec<f32>>> {
    ds.texts
        .iter()
        .map(|t| {
            cache
                .texts
                .iter()
                .position(|c| c == t)
                .map(|i| cache.embeddings[i].clone())
                .ok_or_else(|| Error::invalid(format!("no embedding for prompt {t:?}")))
        })
        .collect()
}
