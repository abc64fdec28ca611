//! The BERT-family encoder as burn modules: embeddings (word + position [+ token type], LayerNorm),
//! burn's post-norm [`TransformerEncoder`], and sentence pooling (mean over real tokens, then L2
//! normalisation — what sentence-transformers does for all-MiniLM-L6-v2).
//!
//! Checkpoint names → modules (a leading `bert.` / `distilbert.` is accepted):
//!
//! | BERT / MiniLM | DistilBERT | here |
//! | --- | --- | --- |
//! | `embeddings.word_embeddings` | same | `embeddings.word_embeddings` |
//! | `embeddings.position_embeddings` | same | `embeddings.position_embeddings` |
//! | `embeddings.token_type_embeddings` | — | `embeddings.token_type_embeddings` |
//! | `embeddings.LayerNorm` | same | `embeddings.layer_norm` |
//! | `encoder.layer.N.attention.self.{query,key,value}` | `transformer.layer.N.attention.{q,k,v}_lin` | `encoder.layers.N.mha.{query,key,value}` |
//! | `encoder.layer.N.attention.output.dense` | `….attention.out_lin` | `encoder.layers.N.mha.output` |
//! | `encoder.layer.N.attention.output.LayerNorm` | `….sa_layer_norm` | `encoder.layers.N.norm_1` |
//! | `encoder.layer.N.intermediate.dense` | `….ffn.lin1` | `encoder.layers.N.pwff.linear_inner` |
//! | `encoder.layer.N.output.dense` | `….ffn.lin2` | `encoder.layers.N.pwff.linear_outer` |
//! | `encoder.layer.N.output.LayerNorm` | `….output_layer_norm` | `encoder.layers.N.norm_2` |
//!
//! Nothing here reads a tensor back, so the forward pass runs unchanged on WebGPU.
use burn::module::Module;
use burn::nn::transformer::{
    TransformerEncoder, TransformerEncoderConfig, TransformerEncoderInput,
};
use burn::nn::{Embedding, EmbeddingConfig, LayerNorm, LayerNormConfig};
use burn::tensor::{Bool, Device, Int, Tensor};

use super::config::{BertConfig, BertFlavor};
use super::weights::Checkpoint;
use crate::error::Result;

/// Word, position and (BERT only) token-type embeddings, summed and layer-normalised.
#[derive(Module, Debug)]
pub struct BertEmbeddings {
    /// `[vocab_size, hidden]`.
    pub word_embeddings: Embedding,
    /// `[max_position_embeddings, hidden]`.
    pub position_embeddings: Embedding,
    /// `[type_vocab_size, hidden]`; None for DistilBERT. Every token here is of type 0.
    pub token_type_embeddings: Option<Embedding>,
    /// LayerNorm over the summed embeddings.
    pub layer_norm: LayerNorm,
}

impl BertEmbeddings {
    /// # Shapes
    /// - `ids`: `[batch, seq]` token ids
    /// - output: `[batch, seq, hidden]`
    pub fn forward(&self, ids: Tensor<2, Int>) -> Tensor<3> {
        let [_, seq] = ids.dims();
        let device = ids.device();
        let positions = Tensor::<1, Int>::arange(0..seq as i64, &device).reshape([1, seq]);
        let mut x = self.word_embeddings.forward(ids) + self.position_embeddings.forward(positions);
        if let Some(types) = &self.token_type_embeddings {
            let [_, hidden] = types.weight.dims();
            x = x + types.weight.val().narrow(0, 0, 1).reshape([1, 1, hidden]);
        }
        self.layer_norm.forward(x)
    }
}

/// A BERT-family encoder: embeddings and a post-norm transformer encoder (dropout 0).
#[derive(Module, Debug)]
pub struct BertModel {
    /// The input embeddings.
    pub embeddings: BertEmbeddings,
    /// The transformer layers.
    pub encoder: TransformerEncoder,
}

impl BertConfig {
    fn encoder_config(&self) -> TransformerEncoderConfig {
        TransformerEncoderConfig::new(
            self.hidden_size,
            self.intermediate_size,
            self.num_attention_heads,
            self.num_hidden_layers,
        )
        .with_dropout(0.0)
        .with_norm_first(false)
        .with_layer_norm_eps(self.layer_norm_eps)
    }

    /// A randomly initialised model of this architecture.
    pub fn init(&self, device: &Device) -> BertModel {
        let h = self.hidden_size;
        BertModel {
            embeddings: BertEmbeddings {
                word_embeddings: EmbeddingConfig::new(self.vocab_size, h).init(device),
                position_embeddings: EmbeddingConfig::new(self.max_position_embeddings, h)
                    .init(device),
                token_type_embeddings: (self.type_vocab_size > 0)
                    .then(|| EmbeddingConfig::new(self.type_vocab_size, h).init(device)),
                layer_norm: LayerNormConfig::new(h).with_epsilon(self.layer_norm_eps).init(device),
            },
            encoder: self.encoder_config().init(device),
        }
    }
}

/// Per-flavour checkpoint names (see the module docs).
struct Names {
    prefixes: &'static [&'static str],
    layer: &'static str,
    query: &'static str,
    key: &'static str,
    value: &'static str,
    attn_out: &'static str,
    attn_norm: &'static str,
    ffn_in: &'static str,
    ffn_out: &'static str,
    out_norm: &'static str,
}

const BERT_NAMES: Names = Names {
    prefixes: &["", "bert."],
    layer: "encoder.layer",
    query: "attention.self.query",
    key: "attention.self.key",
    value: "attention.self.value",
    attn_out: "attention.output.dense",
    attn_norm: "attention.output.LayerNorm",
    ffn_in: "intermediate.dense",
    ffn_out: "output.dense",
    out_norm: "output.LayerNorm",
};

const DISTILBERT_NAMES: Names = Names {
    prefixes: &["", "distilbert."],
    layer: "transformer.layer",
    query: "attention.q_lin",
    key: "attention.k_lin",
    value: "attention.v_lin",
    attn_out: "attention.out_lin",
    attn_norm: "sa_layer_norm",
    ffn_in: "ffn.lin1",
    ffn_out: "ffn.lin2",
    out_norm: "output_layer_norm",
};

impl BertModel {
    /// Loads the weights of a BERT or DistilBERT checkpoint (`config.flavor` says which) from a
    /// safetensors buffer; `source` names the file in errors. Tensors the encoder does not use
    /// (pooler, MLM head, `position_ids`) are ignored. The parameters do not require gradients:
    /// the text encoder is frozen.
    pub fn from_safetensors(
        config: &BertConfig,
        bytes: &[u8],
        source: &str,
        device: &Device,
    ) -> Result<Self> {
        config.validate(source)?;
        let mut ck = Checkpoint::parse(bytes, source)?;
        let (names, other, other_names, flavor) = match config.flavor {
            BertFlavor::Bert => (&BERT_NAMES, &DISTILBERT_NAMES, "DistilBERT", "BERT"),
            BertFlavor::DistilBert => (&DISTILBERT_NAMES, &BERT_NAMES, "BERT", "DistilBERT"),
        };
        let probe = format!("{}.0.{}.weight", names.layer, names.query);
        let other_probe = format!("{}.0.{}.weight", other.layer, other.query);
        if let Err(e) = ck.select_prefix(&probe, names.prefixes, flavor) {
            if other.prefixes.iter().any(|p| ck.has(&format!("{p}{other_probe}"))) {
                return Err(crate::error::Error::asset(
                    source,
                    format!("holds {other_names} tensors but config.json says {flavor} (model_type mismatch)"),
                ));
            }
            return Err(e);
        }
        let h = config.hidden_size;
        let eps = config.layer_norm_eps;
        let embeddings = BertEmbeddings {
            word_embeddings: ck.embedding(
                "embeddings.word_embeddings.weight",
                config.vocab_size,
                h,
                device,
            )?,
            position_embeddings: ck.embedding(
                "embeddings.position_embeddings.weight",
                config.max_position_embeddings,
                h,
                device,
            )?,
            token_type_embeddings: match config.flavor {
                BertFlavor::Bert => Some(ck.embedding(
                    "embeddings.token_type_embeddings.weight",
                    config.type_vocab_size,
                    h,
                    device,
                )?),
                BertFlavor::DistilBert => None,
            },
            layer_norm: ck.layer_norm("embeddings.LayerNorm", h, eps, device)?,
        };
        let layer_key = format!("{}.{}", names.layer, config.num_hidden_layers);
        if ck.has_prefixed(&format!("{layer_key}.{}.weight", names.query)) {
            return Err(crate::error::Error::asset(
                source,
                format!(
                    "has more layers than num_hidden_layers = {} (found `{layer_key}`)",
                    config.num_hidden_layers
                ),
            ));
        }
        let mut encoder = config.encoder_config().init(device);
        for (n, layer) in encoder.layers.iter_mut().enumerate() {
            let k = |part: &str| format!("{}.{n}.{part}", names.layer);
            layer.mha.query = ck.linear(&k(names.query), h, h, device)?;
            layer.mha.key = ck.linear(&k(names.key), h, h, device)?;
            layer.mha.value = ck.linear(&k(names.value), h, h, device)?;
            layer.mha.output = ck.linear(&k(names.attn_out), h, h, device)?;
            layer.norm_1 = ck.layer_norm(&k(names.attn_norm), h, eps, device)?;
            layer.pwff.linear_inner =
                ck.linear(&k(names.ffn_in), h, config.intermediate_size, device)?;
            layer.pwff.linear_outer =
                ck.linear(&k(names.ffn_out), config.intermediate_size, h, device)?;
            layer.norm_2 = ck.layer_norm(&k(names.out_norm), h, eps, device)?;
        }
        Ok(BertModel { embeddings, encoder }.no_grad())
    }

    /// Hidden states of the last layer.
    ///
    /// # Shapes
    /// - `ids`: `[batch, seq]` token ids, `seq` ≤ max_position_embeddings
    /// - `padding`: `[batch, seq]`, true on padding (those keys get no attention)
    /// - output: `[batch, seq, hidden]`
    pub fn forward(&self, ids: Tensor<2, Int>, padding: Tensor<2, Bool>) -> Tensor<3> {
        let x = self.embeddings.forward(ids);
        self.encoder.forward(TransformerEncoderInput::new(x).mask_pad(padding))
    }
}

/// Mean of the hidden states over the real tokens, L2-normalised (sentence-transformers' Pooling
/// with `pooling_mode_mean_tokens` followed by Normalize).
///
/// # Shapes
/// - `hidden`: `[batch, seq, hidden]`
/// - `valid`: `[batch, seq]`, 1.0 on real tokens and 0.0 on padding
/// - output: `[batch, hidden]`, unit rows
pub fn mean_pool_normalized(hidden: Tensor<3>, valid: Tensor<2>) -> Tensor<2> {
    let weights = valid.unsqueeze_dim::<3>(2);
    let summed: Tensor<2> = (hidden * weights.clone()).sum_dim(1).squeeze_dim(1);
    let count: Tensor<2> = weights.sum_dim(1).squeeze_dim::<2>(1).clamp_min(1e-9);
    let mean = summed / count;
    let norm = mean.clone().powi_scalar(2).sum_dim(1).sqrt().clamp_min(1e-12);
    mean / norm
}
