//! BERT WordPiece tokenizer read from a Hugging Face `tokenizer.json`, reproducing the `tokenizers`
//! pipeline that BERT-family checkpoints (MiniLM, DistilBERT, BERT uncased) ship with:
//!
//! 1. added (special) tokens such as `[MASK]` are matched verbatim in the raw text;
//! 2. `BertNormalizer`: clean_text (drop NUL, U+FFFD and control/format/private-use characters, map
//!    whitespace to a space), space-pad CJK ideographs, strip accents (NFD, then drop Mn marks),
//!    lowercase;
//! 3. `BertPreTokenizer`: split on whitespace, isolate every punctuation character;
//! 4. `WordPiece`: greedy longest-match-first with the `##` continuation prefix; a word longer than
//!    `max_input_chars_per_word` characters, or one that cannot be covered, becomes `[UNK]`;
//! 5. `[CLS] … [SEP]`, truncated to [`Tokenizer::max_len`] tokens in all.
//!
//! The Unicode tables (unicode_tables.rs) are generated from Unicode 14.0; HF tokenizers carries
//! older tables, so a character added to Unicode after ~2016 may be split or dropped differently.
//! Characters are decomposed one at a time (no canonical reordering of the remaining marks), which
//! only differs from a full NFD for spacing marks with a non-zero combining class.
//!
//! Everything works on bytes and strings (no file access), so it runs unchanged on wasm32.
use std::collections::HashMap;

use serde_json::Value;

use super::unicode_tables::{NONSPACING_MARK, OTHER, PUNCTUATION, STRIPPED};
use crate::error::{Error, Result};

/// sentence-transformers' `max_seq_length` for all-MiniLM-L6-v2 (the checkpoint has 512 positions).
pub const DEFAULT_MAX_LEN: usize = 256;

/// The token ids of one prompt: `[CLS] pieces… [SEP]`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Encoding {
    /// Token ids including the leading `[CLS]` and the trailing `[SEP]`.
    pub ids: Vec<u32>,
    /// True when the prompt had more word pieces than fit and its tail was dropped.
    pub truncated: bool,
}

/// Several prompts padded to one length, ready to become `[batch, seq]` tensors.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TokenBatch {
    /// Row-major `[batch, seq_len]` ids, padded on the right with the pad id.
    pub ids: Vec<u32>,
    /// Real (unpadded) length of every row, `[CLS]` and `[SEP]` included.
    pub lengths: Vec<usize>,
    /// Length of the longest row: the padded width.
    pub seq_len: usize,
    /// Which prompts were truncated.
    pub truncated: Vec<bool>,
}

impl TokenBatch {
    /// Pads the encodings on the right with `pad_id`.
    pub fn from_encodings(encodings: &[Encoding], pad_id: u32) -> Self {
        let seq_len = encodings.iter().map(|e| e.ids.len()).max().unwrap_or(0);
        let mut ids = Vec::with_capacity(encodings.len() * seq_len);
        for e in encodings {
            ids.extend_from_slice(&e.ids);
            ids.resize(ids.len() + seq_len - e.ids.len(), pad_id);
        }
        TokenBatch {
            ids,
            lengths: encodings.iter().map(|e| e.ids.len()).collect(),
            seq_len,
            truncated: encodings.iter().map(|e| e.truncated).collect(),
        }
    }

    /// Number of prompts.
    pub fn len(&self) -> usize {
        self.lengths.len()
    }

    /// True when the batch holds no prompt.
    pub fn is_empty(&self) -> bool {
        self.lengths.is_empty()
    }

    /// Row-major `[batch, seq_len]` mask: true on padding.
    pub fn padding_mask(&self) -> Vec<bool> {
        self.lengths.iter().flat_map(|&n| (0..self.seq_len).map(move |i| i >= n)).collect()
    }
}

/// The `BertNormalizer` switches.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BertNormalizer {
    /// Drop control characters and map every whitespace to a plain space.
    pub clean_text: bool,
    /// Put spaces around CJK ideographs so that each becomes a word of its own.
    pub handle_chinese_chars: bool,
    /// NFD-decompose and drop nonspacing marks (`strip_accents: null` follows `lowercase`).
    pub strip_accents: bool,
    /// Lowercase (Unicode, as Rust's `char::to_lowercase`).
    pub lowercase: bool,
}

/// A BERT WordPiece tokenizer (see the module docs for the pipeline).
#[derive(Clone, Debug)]
pub struct Tokenizer {
    vocab: HashMap<String, u32>,
    normalizer: BertNormalizer,
    continuing_prefix: String,
    max_input_chars_per_word: usize,
    unk_id: u32,
    cls_id: u32,
    sep_id: u32,
    pad_id: u32,
    /// Added tokens matched verbatim in the raw text, longest first.
    added: Vec<(String, u32)>,
    max_len: usize,
}

impl Tokenizer {
    /// Parses a Hugging Face `tokenizer.json` (model `WordPiece`, normaliser `BertNormalizer`,
    /// pre-tokeniser `BertPreTokenizer`); `source_name` names it in errors. The truncation and
    /// padding settings in the file are ignored: truncation is [`Tokenizer::max_len`]
    /// ([`DEFAULT_MAX_LEN`] unless changed) and batches pad to their longest prompt.
    pub fn from_json(bytes: &[u8], source_name: &str) -> Result<Self> {
        let bad = |problem: String| Error::asset(source_name, problem);
        let root: Value =
            serde_json::from_slice(bytes).map_err(|e| bad(format!("not valid JSON: {e}")))?;
        let model = root.get("model").ok_or_else(|| bad("no `model` object".into()))?;
        let model_type = model.get("type").and_then(Value::as_str).unwrap_or("<missing>");
        if model_type != "WordPiece" {
            return Err(bad(format!(
                "model type `{model_type}` is not supported (only WordPiece)"
            )));
        }
        let vocab_json = model
            .get("vocab")
            .and_then(Value::as_object)
            .ok_or_else(|| bad("model.vocab is missing or not an object".into()))?;
        let mut vocab = HashMap::with_capacity(vocab_json.len());
        for (piece, id) in vocab_json {
            let id = id
                .as_u64()
                .and_then(|i| u32::try_from(i).ok())
                .ok_or_else(|| bad(format!("model.vocab[{piece:?}] is not a token id: {id}")))?;
            vocab.insert(piece.clone(), id);
        }
        if vocab.is_empty() {
            return Err(bad("model.vocab is empty".into()));
        }
        let str_field = |v: &Value, key: &str, default: &str| -> Result<String> {
            match v.get(key) {
                None | Some(Value::Null) => Ok(default.to_string()),
                Some(Value::String(s)) => Ok(s.clone()),
                Some(other) => Err(bad(format!("model.{key} is not a string: {other}"))),
            }
        };
        let unk = str_field(model, "unk_token", "[UNK]")?;
        let continuing_prefix = str_field(model, "continuing_subword_prefix", "##")?;
        let max_input_chars_per_word = match model.get("max_input_chars_per_word") {
            None | Some(Value::Null) => 100,
            Some(v) => v.as_u64().map(|n| n as usize).ok_or_else(|| {
                bad(format!("model.max_input_chars_per_word is not a count: {v}"))
            })?,
        };
        let normalizer = parse_normalizer(root.get("normalizer"), source_name)?;
        match root.get("pre_tokenizer") {
            None | Some(Value::Null) => {}
            Some(p) => {
                let t = p.get("type").and_then(Value::as_str).unwrap_or("<missing>");
                if t != "BertPreTokenizer" {
                    return Err(bad(format!(
                        "pre_tokenizer `{t}` is not supported (only BertPreTokenizer)"
                    )));
                }
            }
        }
        let (cls, sep) = parse_post_processor(root.get("post_processor"), source_name)?;
        let id_of = |piece: &str, role: &str| {
            vocab
                .get(piece)
                .copied()
                .ok_or_else(|| bad(format!("{role} token {piece:?} is not in the vocabulary")))
        };
        let unk_id = id_of(&unk, "unknown")?;
        let cls_id = id_of(&cls, "classifier")?;
        let sep_id = id_of(&sep, "separator")?;
        let pad = match root.get("padding").and_then(|p| p.get("pad_token")).and_then(Value::as_str)
        {
            Some(p) => p.to_string(),
            None => "[PAD]".to_string(),
        };
        let pad_id = id_of(&pad, "padding")?;
        let mut added = Vec::new();
        if let Some(list) = root.get("added_tokens") {
            let list = list.as_array().ok_or_else(|| bad("added_tokens is not a list".into()))?;
            for (i, t) in list.iter().enumerate() {
                let content = t.get("content").and_then(Value::as_str);
                let id = t.get("id").and_then(Value::as_u64).and_then(|i| u32::try_from(i).ok());
                match (content, id) {
                    (Some(c), Some(id)) if !c.is_empty() => added.push((c.to_string(), id)),
                    _ => return Err(bad(format!("added_tokens[{i}] has no content or id: {t}"))),
                }
            }
        }
        added.sort_by_key(|a| std::cmp::Reverse(a.0.len()));
        Ok(Tokenizer {
            vocab,
            normalizer,
            continuing_prefix,
            max_input_chars_per_word,
            unk_id,
            cls_id,
            sep_id,
            pad_id,
            added,
            max_len: DEFAULT_MAX_LEN,
        })
    }

    /// Sets the truncation length (tokens in all, `[CLS]` and `[SEP]` included; at least 3).
    pub fn with_max_len(mut self, max_len: usize) -> Result<Self> {
        if max_len < 3 {
            return Err(Error::invalid(format!(
                "tokenizer max_len {max_len}: needs room for [CLS], one piece and [SEP]"
            )));
        }
        self.max_len = max_len;
        Ok(self)
    }

    /// Longest encoding produced, `[CLS]` and `[SEP]` included.
    pub fn max_len(&self) -> usize {
        self.max_len
    }

    /// Number of entries in the vocabulary.
    pub fn vocab_size(&self) -> usize {
        self.vocab.len()
    }

    /// Largest token id the tokenizer can emit.
    pub fn max_id(&self) -> u32 {
        self.vocab.values().copied().chain(self.added.iter().map(|a| a.1)).max().unwrap_or(0)
    }

    /// The id of a vocabulary entry.
    pub fn token_id(&self, piece: &str) -> Option<u32> {
        self.vocab.get(piece).copied()
    }

    /// The id batches are padded with.
    pub fn pad_id(&self) -> u32 {
        self.pad_id
    }

    /// The normaliser switches read from the file.
    pub fn normalizer(&self) -> BertNormalizer {
        self.normalizer
    }

    /// Tokenizes one prompt into `[CLS] pieces… [SEP]`.
    ///
    /// A prompt with more than `max_len - 2` word pieces is truncated to its first ones (as
    /// sentence-transformers does), with [`Encoding::truncated`] set; the rest of the text is not
    /// tokenized at all, so a huge prompt costs no more than a long one. A prompt that is empty
    /// after normalisation (empty, only whitespace or control characters) is an error.
    pub fn encode(&self, text: &str) -> Result<Encoding> {
        let budget = self.max_len - 2;
        let mut ids = Vec::with_capacity(budget.min(64) + 2);
        ids.push(self.cls_id);
        let mut word = String::new();
        // Set once `budget` pieces are in; from then on we only look for anything that would
        // still have become a token, to report truncation.
        let mut full = false;
        let mut truncated = false;
        let mut rest = text;
        while !rest.is_empty() && !truncated {
            let (plain, special) = self.next_added(rest);
            for c in plain.chars() {
                self.normalize_char(c, &mut |n| {
                    if full {
                        truncated |= !n.is_whitespace();
                    } else if n.is_whitespace() || is_bert_punctuation(n) {
                        self.flush_word(&mut word, &mut ids);
                        if !n.is_whitespace() {
                            word.push(n);
                            self.flush_word(&mut word, &mut ids);
                        }
                        full = ids.len() > budget;
                    } else {
                        word.push(n);
                    }
                });
                if truncated {
                    break;
                }
            }
            if !full {
                self.flush_word(&mut word, &mut ids);
                full = ids.len() > budget;
            }
            match special {
                Some((id, after)) => {
                    if full {
                        truncated = true;
                    } else {
                        ids.push(id);
                        full = ids.len() > budget;
                    }
                    rest = after;
                }
                None => break,
            }
        }
        if ids.len() > budget + 1 {
            // The last word's pieces ran past the budget.
            ids.truncate(budget + 1);
            truncated = true;
        }
        if ids.len() == 1 {
            return Err(Error::invalid(format!(
                "prompt {:?} has no tokens (it is empty or only whitespace)",
                clip(text)
            )));
        }
        ids.push(self.sep_id);
        Ok(Encoding { ids, truncated })
    }

    /// Tokenizes several prompts and pads them to the longest; an empty prompt is an error naming
    /// its index.
    pub fn encode_batch(&self, texts: &[&str]) -> Result<TokenBatch> {
        if texts.is_empty() {
            return Err(Error::invalid("no prompts to encode"));
        }
        let encodings = texts
            .iter()
            .enumerate()
            .map(|(i, t)| self.encode(t).map_err(|e| Error::invalid(format!("prompt {i}: {e}"))))
            .collect::<Result<Vec<_>>>()?;
        Ok(TokenBatch::from_encodings(&encodings, self.pad_id))
    }

    /// Splits `text` at its first added token: the text before it, and (id, text after it).
    fn next_added<'t>(&self, text: &'t str) -> (&'t str, Option<(u32, &'t str)>) {
        if self.added.is_empty() {
            return (text, None);
        }
        for (at, _) in text.char_indices() {
            let tail = &text[at..];
            // `added` is sorted longest first, so the first hit is the longest match here.
            if let Some((content, id)) =
                self.added.iter().find(|(c, _)| tail.starts_with(c.as_str()))
            {
                return (&text[..at], Some((*id, &tail[content.len()..])));
            }
        }
        (text, None)
    }

    /// WordPiece of one pre-token, appended to `ids`; clears `word`.
    fn flush_word(&self, word: &mut String, ids: &mut Vec<u32>) {
        if word.is_empty() {
            return;
        }
        let start_len = ids.len();
        let n_chars = word.chars().count();
        if n_chars > self.max_input_chars_per_word {
            ids.push(self.unk_id);
            word.clear();
            return;
        }
        let mut start = 0;
        let mut candidate = String::new();
        while start < word.len() {
            let mut end = word.len();
            let mut found = None;
            while end > start {
                candidate.clear();
                if start > 0 {
                    candidate.push_str(&self.continuing_prefix);
                }
                candidate.push_str(&word[start..end]);
                if let Some(&id) = self.vocab.get(&candidate) {
                    found = Some(id);
                    break;
                }
                end = word[..end].char_indices().next_back().map(|(i, _)| i).unwrap_or(start);
            }
            match found {
                Some(id) => {
                    ids.push(id);
                    start = end;
                }
                None => {
                    ids.truncate(start_len);
                    ids.push(self.unk_id);
                    break;
                }
            }
        }
        word.clear();
    }

    /// The `BertNormalizer` steps for one input character, in the library's order (clean,
    /// CJK padding, accent stripping, lowercasing), emitting the resulting characters.
    fn normalize_char(&self, c: char, out: &mut impl FnMut(char)) {
        let n = self.normalizer;
        let mut c = c;
        if n.clean_text {
            if c == '\0' || c == '\u{FFFD}' || is_control(c) {
                return;
            }
            if c.is_whitespace() {
                c = ' ';
            }
        }
        let cjk = n.handle_chinese_chars && is_chinese_char(c);
        if cjk {
            out(' ');
        }
        let mut lower = |d: char| {
            if n.lowercase {
                d.to_lowercase().for_each(&mut *out);
            } else {
                out(d);
            }
        };
        if n.strip_accents {
            strip_accents(c, &mut lower);
        } else {
            lower(c);
        }
        if cjk {
            out(' ');
        }
    }
}

fn parse_normalizer(v: Option<&Value>, source_name: &str) -> Result<BertNormalizer> {
    let bad = |problem: String| Error::asset(source_name, problem);
    let Some(v) = v.filter(|v| !v.is_null()) else {
        return Err(bad("no normalizer: a BERT tokenizer needs a BertNormalizer".into()));
    };
    let t = v.get("type").and_then(Value::as_str).unwrap_or("<missing>");
    if t != "BertNormalizer" {
        return Err(bad(format!("normalizer `{t}` is not supported (only BertNormalizer)")));
    }
    let flag = |key: &str, default: bool| -> Result<Option<bool>> {
        match v.get(key) {
            None => Ok(Some(default)),
            Some(Value::Null) => Ok(None),
            Some(Value::Bool(b)) => Ok(Some(*b)),
            Some(other) => Err(bad(format!("normalizer.{key} is not a boolean: {other}"))),
        }
    };
    let lowercase = flag("lowercase", true)?.unwrap_or(true);
    Ok(BertNormalizer {
        clean_text: flag("clean_text", true)?.unwrap_or(true),
        handle_chinese_chars: flag("handle_chinese_chars", true)?.unwrap_or(true),
        // `strip_accents: null` means "same as lowercase" in both BERT and HF tokenizers.
        strip_accents: flag("strip_accents", lowercase)?.unwrap_or(lowercase),
        lowercase,
    })
}

/// The `[CLS]` and `[SEP]` pieces from a `TemplateProcessing` or `BertProcessing` post-processor.
fn parse_post_processor(v: Option<&Value>, source_name: &str) -> Result<(String, String)> {
    let bad = |problem: String| Error::asset(source_name, problem);
    let Some(v) = v.filter(|v| !v.is_null()) else {
        return Ok(("[CLS]".into(), "[SEP]".into()));
    };
    match v.get("type").and_then(Value::as_str).unwrap_or("<missing>") {
        "BertProcessing" => {
            let piece = |key: &str| {
                v.get(key)
                    .and_then(|p| p.get(0))
                    .and_then(Value::as_str)
                    .map(str::to_string)
                    .ok_or_else(|| bad(format!("post_processor.{key} is not [piece, id]")))
            };
            Ok((piece("cls")?, piece("sep")?))
        }
        "TemplateProcessing" => {
            let single = v
                .get("single")
                .and_then(Value::as_array)
                .ok_or_else(|| bad("post_processor.single is missing".into()))?;
            let specials: Vec<&str> =
                single.iter().filter_map(|p| p.get("SpecialToken")?.get("id")?.as_str()).collect();
            let has_sequence = single.iter().any(|p| p.get("Sequence").is_some());
            match (specials.as_slice(), has_sequence) {
                ([cls, sep], true) => Ok((cls.to_string(), sep.to_string())),
                _ => Err(bad(format!(
                    "post_processor.single is not `[CLS] $A [SEP]`: {}",
                    Value::Array(single.clone())
                ))),
            }
        }
        other => Err(bad(format!(
            "post_processor `{other}` is not supported (BertProcessing or TemplateProcessing)"
        ))),
    }
}

/// At most 60 characters of a prompt, for error messages.
fn clip(text: &str) -> String {
    let mut s: String = text.chars().take(60).collect();
    if text.chars().nth(60).is_some() {
        s.push('…');
    }
    s
}

fn in_ranges(c: char, table: &[(u32, u32)]) -> bool {
    let c = c as u32;
    table
        .binary_search_by(|&(lo, hi)| {
            if hi < c {
                std::cmp::Ordering::Less
            } else if lo > c {
                std::cmp::Ordering::Greater
            } else {
                std::cmp::Ordering::Equal
            }
        })
        .is_ok()
}

/// HF tokenizers' `is_control`: categories Cc, Cf, Co (not Cn), except tab, newline, return.
fn is_control(c: char) -> bool {
    !matches!(c, '\t' | '\n' | '\r') && in_ranges(c, OTHER)
}

/// ASCII punctuation (which includes symbols like `$`, `+`, `^`) or Unicode category P.
pub(crate) fn is_bert_punctuation(c: char) -> bool {
    c.is_ascii_punctuation() || in_ranges(c, PUNCTUATION)
}

/// The CJK Unified Ideographs blocks BERT treats as one word each.
fn is_chinese_char(c: char) -> bool {
    matches!(c as u32,
        0x4E00..=0x9FFF | 0x3400..=0x4DBF | 0x20000..=0x2A6DF | 0x2A700..=0x2B73F
        | 0x2B740..=0x2B81F | 0x2B920..=0x2CEAF | 0xF900..=0xFAFF | 0x2F800..=0x2FA1F)
}

/// NFD of one character with the nonspacing marks (Mn) removed.
fn strip_accents(c: char, out: &mut impl FnMut(char)) {
    const S_BASE: u32 = 0xAC00;
    const L_BASE: u32 = 0x1100;
    const V_BASE: u32 = 0x1161;
    const T_BASE: u32 = 0x11A7;
    const N_COUNT: u32 = 21 * 28;
    let cp = c as u32;
    if (S_BASE..S_BASE + 19 * N_COUNT).contains(&cp) {
        // Hangul syllables decompose algorithmically into conjoining jamo (none of them Mn).
        let s = cp - S_BASE;
        let jamo = [L_BASE + s / N_COUNT, V_BASE + (s % N_COUNT) / 28, T_BASE + s % 28];
        for (i, j) in jamo.into_iter().enumerate() {
            if i < 2 || j != T_BASE {
                out(char::from_u32(j).expect("Hangul jamo are valid chars"));
            }
        }
        return;
    }
    if let Ok(i) = STRIPPED.binary_search_by_key(&cp, |&(k, _)| k) {
        STRIPPED[i].1.chars().for_each(out);
    } else if !in_ranges(c, NONSPACING_MARK) {
        out(c);
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A small tokenizer.json in the MiniLM layout, with the given extra vocabulary.
    pub(crate) fn tiny_tokenizer_json(words: &[&str]) -> String {
        let mut vocab = serde_json::Map::new();
        for (i, w) in ["[PAD]", "[UNK]", "[CLS]", "[SEP]", "[MASK]"].iter().chain(words).enumerate()
        {
            vocab.insert(w.to_string(), Value::from(i as u64));
        }
        serde_json::json!({
            "version": "1.0",
            "added_tokens": [
                {"id": 0, "content": "[PAD]", "special": true},
                {"id": 1, "content": "[UNK]", "special": true},
                {"id": 2, "content": "[CLS]", "special": true},
                {"id": 3, "content": "[SEP]", "special": true},
                {"id": 4, "content": "[MASK]", "special": true}
            ],
            "normalizer": {"type": "BertNormalizer", "clean_text": true, "handle_chinese_chars": true, "strip_accents": null, "lowercase": true},
            "pre_tokenizer": {"type": "BertPreTokenizer"},
            "post_processor": {"type": "TemplateProcessing",
                "single": [{"SpecialToken": {"id": "[CLS]", "type_id": 0}}, {"Sequence": {"id": "A", "type_id": 0}}, {"SpecialToken": {"id": "[SEP]", "type_id": 0}}]},
            "model": {"type": "WordPiece", "unk_token": "[UNK]", "continuing_subword_prefix": "##", "max_input_chars_per_word": 100, "vocab": vocab}
        })
        .to_string()
    }

    fn tiny() -> Tokenizer {
        let words =
            ["open", "the", "door", "##s", "cafe", "!", ".", "a", "##b", "##c", "abc", "x", "中"];
        Tokenizer::from_json(tiny_tokenizer_json(&words).as_bytes(), "tiny tokenizer.json").unwrap()
    }

    fn pieces(t: &Tokenizer, text: &str) -> Vec<u32> {
        t.encode(text).unwrap().ids
    }

    #[test]
    fn wordpiece_normalisation_and_specials() {
        let t = tiny();
        let id = |p: &str| t.token_id(p).unwrap();
        assert_eq!(
            pieces(&t, "Open the DOORS!"),
            [2, id("open"), id("the"), id("door"), id("##s"), id("!"), 3]
        );
        // Accents stripped, zero-width/format chars dropped, CJK isolated, [MASK] kept verbatim.
        assert_eq!(
            pieces(&t, "Café\u{200B}中x [MASK]."),
            [2, id("cafe"), id("中"), id("x"), 4, id("."), 3]
        );
        // A word that cannot be covered is one [UNK]; longest match first.
        assert_eq!(pieces(&t, "abc abq ab"), [2, id("abc"), 1, id("a"), id("##b"), 3]);
        // Over-long words are [UNK].
        assert_eq!(pieces(&t, &"a".repeat(101)), [2, 1, 3]);
    }

    #[test]
    fn empty_prompts_are_errors() {
        let t = tiny();
        for p in ["", "   \t\n", "\u{7}\u{200B}"] {
            let err = t.encode(p).unwrap_err().to_string();
            assert!(err.contains("no tokens"), "{err}");
        }
        let err = t.encode_batch(&["open", " "]).unwrap_err().to_string();
        assert!(err.contains("prompt 1"), "{err}");
        assert!(t.encode_batch(&[]).is_err());
    }

    #[test]
    fn huge_prompts_are_truncated() {
        let t = tiny().with_max_len(6).unwrap();
        let e = t.encode("open the door open the door").unwrap();
        assert_eq!(e.ids.len(), 6);
        assert!(e.truncated);
        let e = t.encode("open the door . ").unwrap();
        assert_eq!(e.ids.len(), 6);
        assert!(!e.truncated, "exactly full is not truncated");
        // A huge prompt stops being tokenized once full.
        let huge = "open the door ".repeat(200_000);
        let t = tiny();
        let e = t.encode(&huge).unwrap();
        assert_eq!(e.ids.len(), DEFAULT_MAX_LEN);
        assert!(e.truncated);
        // Truncation also applies across added tokens.
        let t = tiny().with_max_len(4).unwrap();
        let e = t.encode("open [MASK] the").unwrap();
        assert_eq!(e.ids, [2, t.token_id("open").unwrap(), 4, 3]);
        assert!(e.truncated);
        assert!(tiny().with_max_len(2).is_err());
    }

    #[test]
    fn batches_pad_on_the_right() {
        let t = tiny();
        let b = t.encode_batch(&["open", "open the door"]).unwrap();
        assert_eq!(b.seq_len, 5);
        assert_eq!(b.lengths, [3, 5]);
        assert_eq!(&b.ids[..5], &[2, t.token_id("open").unwrap(), 3, 0, 0]);
        assert_eq!(b.padding_mask()[..5], [false, false, false, true, true]);
    }

    #[test]
    fn malformed_tokenizer_json_is_a_clear_error() {
        let cases: [(&str, &str); 5] = [
            ("{not json", "not valid JSON"),
            ("{}", "no `model`"),
            (r#"{"model": {"type": "BPE", "vocab": {}}}"#, "BPE"),
            (
                r#"{"model": {"type": "WordPiece", "vocab": {"a": 0}}, "normalizer": {"type": "BertNormalizer"}}"#,
                "[UNK]",
            ),
            (r#"{"model": {"type": "WordPiece", "vocab": {"[UNK]": "x"}}}"#, "not a token id"),
        ];
        for (json, needle) in cases {
            let err = Tokenizer::from_json(json.as_bytes(), "bad/tokenizer.json")
                .unwrap_err()
                .to_string();
            assert!(err.contains("bad/tokenizer.json") && err.contains(needle), "{json}: {err}");
        }
    }

    #[test]
    fn unicode_helpers() {
        let strip = |s: &str| {
            let mut out = String::new();
            s.chars().for_each(|c| strip_accents(c, &mut |d| out.push(d)));
            out
        };
        assert_eq!(strip("Café naïve résumé Ǻ"), "Cafe naive resume A");
        assert_eq!(strip("e\u{301}"), "e");
        assert_eq!(strip("한"), "\u{1112}\u{1161}\u{11AB}");
        assert!(is_bert_punctuation('$') && is_bert_punctuation('¿') && is_bert_punctuation('—'));
        assert!(!is_bert_punctuation('a') && !is_bert_punctuation('€'));
        assert!(
            is_control('\u{AD}')
                && is_control('\u{7}')
                && !is_control('\n')
                && !is_control('\u{378}')
        );
    }
}
