//! The encoder's architecture, read from a Hugging Face `config.json` of a BERT or a DistilBERT
//! checkpoint, and saved (as JSON) beside anything that depends on it.
use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::error::{Error, Result};

/// Which checkpoint layout (tensor names) the weights follow.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BertFlavor {
    /// `model_type: "bert"` (BERT, MiniLM): `embeddings.*`, `encoder.layer.N.*`, token types.
    Bert,
    /// `model_type: "distilbert"`: `embeddings.*`, `transformer.layer.N.*`, no token types.
    DistilBert,
}

/// Architecture of a BERT-family encoder (post-norm transformer, absolute position embeddings,
/// GELU feed-forward).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BertConfig {
    /// Checkpoint layout of the weights.
    pub flavor: BertFlavor,
    /// Rows of the word embedding table (`vocab_size`).
    pub vocab_size: usize,
    /// Width of every hidden state (`hidden_size`; DistilBERT `dim`).
    pub hidden_size: usize,
    /// Attention heads per layer (`num_attention_heads`; DistilBERT `n_heads`).
    pub num_attention_heads: usize,
    /// Transformer layers (`num_hidden_layers`; DistilBERT `n_layers`).
    pub num_hidden_layers: usize,
    /// Inner width of the feed-forward block (`intermediate_size`; DistilBERT `hidden_dim`).
    pub intermediate_size: usize,
    /// Rows of the position embedding table: the longest sequence the model accepts.
    pub max_position_embeddings: usize,
    /// Rows of the token-type (segment) table; 0 for DistilBERT, which has none.
    pub type_vocab_size: usize,
    /// Epsilon of every LayerNorm (`layer_norm_eps`; DistilBERT uses 1e-12).
    pub layer_norm_eps: f64,
}

impl BertConfig {
    /// all-MiniLM-L6-v2's architecture (what its config.json says).
    pub fn minilm_l6() -> Self {
        BertConfig {
            flavor: BertFlavor::Bert,
            vocab_size: 30522,
            hidden_size: 384,
            num_attention_heads: 12,
            num_hidden_layers: 6,
            intermediate_size: 1536,
            max_position_embeddings: 512,
            type_vocab_size: 2,
            layer_norm_eps: 1e-12,
        }
    }

    /// Parses a Hugging Face `config.json` (`model_type` "bert" or "distilbert"); `source_name`
    /// names the file in errors.
    pub fn from_json(bytes: &[u8], source_name: &str) -> Result<Self> {
        let bad = |problem: String| Error::asset(source_name, problem);
        let root: Value =
            serde_json::from_slice(bytes).map_err(|e| bad(format!("not valid JSON: {e}")))?;
        if !root.is_object() {
            return Err(bad("not a JSON object".into()));
        }
        let count = |key: &str| -> Result<usize> {
            match root.get(key) {
                None => Err(bad(format!("missing `{key}`"))),
                Some(v) => v
                    .as_u64()
                    .map(|n| n as usize)
                    .ok_or_else(|| bad(format!("`{key}` is not a non-negative integer: {v}"))),
            }
        };
        let check_act = |key: &str| -> Result<()> {
            match root.get(key).and_then(Value::as_str) {
                None | Some("gelu") => Ok(()),
                Some(other) => {
                    Err(bad(format!("`{key}` is {other:?}: only \"gelu\" (erf GELU) is supported")))
                }
            }
        };
        let model_type = root
            .get("model_type")
            .and_then(Value::as_str)
            .ok_or_else(|| bad("missing `model_type`".into()))?;
        let config = match model_type {
            "bert" => {
                check_act("hidden_act")?;
                match root.get("position_embedding_type").and_then(Value::as_str) {
                    None | Some("absolute") => {}
                    Some(other) => {
                        return Err(bad(format!("position_embedding_type {other:?}: only \"absolute\" is supported")))
                    }
                }
                let eps = match root.get("layer_norm_eps") {
                    None => 1e-12,
                    Some(v) => v.as_f64().ok_or_else(|| bad(format!("`layer_norm_eps` is not a number: {v}")))?,
                };
                BertConfig {
                    flavor: BertFlavor::Bert,
                    vocab_size: count("vocab_size")?,
                    hidden_size: count("hidden_size")?,
                    num_attention_heads: count("num_attention_heads")?,
                    num_hidden_layers: count("num_hidden_layers")?,
                    intermediate_size: count("intermediate_size")?,
                    max_position_embeddings: count("max_position_embeddings")?,
                    type_vocab_size: match root.get("type_vocab_size") {
                        None => 2,
                        Some(_) => count("type_vocab_size")?,
                    },
                    layer_norm_eps: eps,
                }
            }
            "distilbert" => {
                check_act("activation")?;
                BertConfig {
                    flavor: BertFlavor::DistilBert,
                    vocab_size: count("vocab_size")?,
                    hidden_size: count("dim")?,
                    num_attention_heads: count("n_heads")?,
                    num_hidden_layers: count("n_layers")?,
                    intermediate_size: count("hidden_dim")?,
                    max_position_embeddings: count("max_position_embeddings")?,
                    type_vocab_size: 0,
                    layer_norm_eps: 1e-12,
                }
            }
            other => {
                return Err(bad(format!(
                    "model_type {other:?} is not supported (\"bert\" — BERT, MiniLM — or \"distilbert\")"
                )))
            }
        };
        config.validate(source_name)?;
        Ok(config)
    }

    /// Checks that the sizes are usable: non-zero, heads dividing the width, a finite epsilon.
    pub fn validate(&self, source_name: &str) -> Result<()> {
        let bad = |problem: String| Err(Error::asset(source_name, problem));
        for (name, v) in [
            ("vocab_size", self.vocab_size),
            ("hidden_size", self.hidden_size),
            ("num_attention_heads", self.num_attention_heads),
            ("num_hidden_layers", self.num_hidden_layers),
            ("intermediate_size", self.intermediate_size),
            ("max_position_embeddings", self.max_position_embeddings),
        ] {
            if v == 0 {
                return bad(format!("{name} is 0"));
            }
        }
        if !self.hidden_size.is_multiple_of(self.num_attention_heads) {
            return bad(format!(
                "hidden size {} is not a multiple of the {} attention heads",
                self.hidden_size, self.num_attention_heads
            ));
        }
        if self.flavor == BertFlavor::Bert && self.type_vocab_size == 0 {
            return bad("type_vocab_size is 0 for a BERT model".into());
        }
        if !(self.layer_norm_eps.is_finite() && self.layer_norm_eps > 0.0) {
            return bad(format!("layer_norm_eps {} is not a positive number", self.layer_norm_eps));
        }
        Ok(())
    }

    /// The config as the Hugging Face `config.json` of its flavour would write it (enough for
    /// [`BertConfig::from_json`] to read it back).
    pub fn to_hf_json(&self) -> String {
        let v = match self.flavor {
            BertFlavor::Bert => serde_json::json!({
                "model_type": "bert",
                "vocab_size": self.vocab_size,
                "hidden_size": self.hidden_size,
                "num_attention_heads": self.num_attention_heads,
                "num_hidden_layers": self.num_hidden_layers,
                "intermediate_size": self.intermediate_size,
                "max_position_embeddings": self.max_position_embeddings,
                "type_vocab_size": self.type_vocab_size,
                "layer_norm_eps": self.layer_norm_eps,
                "hidden_act": "gelu",
            }),
            BertFlavor::DistilBert => serde_json::json!({
                "model_type": "distilbert",
                "vocab_size": self.vocab_size,
                "dim": self.hidden_size,
                "n_heads": self.num_attention_heads,
                "n_layers": self.num_hidden_layers,
                "hidden_dim": self.intermediate_size,
                "max_position_embeddings": self.max_position_embeddings,
                "activation": "gelu",
            }),
        };
        serde_json::to_string_pretty(&v).expect("a JSON value serialises")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_both_flavours_and_round_trips() {
        let minilm = BertConfig::minilm_l6();
        assert_eq!(BertConfig::from_json(minilm.to_hf_json().as_bytes(), "c").unwrap(), minilm);
        let distil = BertConfig { flavor: BertFlavor::DistilBert, type_vocab_size: 0, ..minilm };
        assert_eq!(BertConfig::from_json(distil.to_hf_json().as_bytes(), "c").unwrap(), distil);
    }

    #[test]
    fn bad_configs_are_clear_errors() {
        let cases = [
            (r#"{"model_type": "roberta"}"#, "roberta"),
            (r#"{"hidden_size": 8}"#, "model_type"),
            (r#"{"model_type": "bert", "vocab_size": 10}"#, "missing `hidden_size`"),
            (
                r#"{"model_type": "distilbert", "vocab_size": 10, "dim": 8, "n_heads": 3, "n_layers": 1, "hidden_dim": 4, "max_position_embeddings": 4}"#,
                "multiple",
            ),
            (r#"{"model_type": "bert", "hidden_act": "relu"}"#, "relu"),
            ("[1, 2", "not valid JSON"),
        ];
        for (json, needle) in cases {
            let err =
                BertConfig::from_json(json.as_bytes(), "x/config.json").unwrap_err().to_string();
            assert!(err.contains("x/config.json") && err.contains(needle), "{json}: {err}");
        }
    }
}
