//! What one backbone call takes, checked against the model before anything runs.

use std::path::Path;

use crate::tensor::{read_tensors, FileTensor, IntTensor, Tensor};

use crate::model::{BackboneConfig, ModelError};

/// The tokens of a batch `[B, T]`: ids into the embedding table, or embeddings themselves.
#[derive(Clone, Debug)]
pub enum Tokens {
    Ids(IntTensor),
    Embeds(Tensor),
}

/// One backbone call: tokens plus optional `attention_mask [B, T]` (1 = valid) and
/// `position_ids` (`[B, T]`, or `[3, B, T]` for multi-section RoPE).
#[derive(Clone, Debug)]
pub struct BackboneInput {
    pub tokens: Tokens,
    pub attention_mask: Option<IntTensor>,
    pub position_ids: Option<IntTensor>,
}

/// A validated input: sizes, the key mask (absent when every token is valid) and three
/// position rows of `B*T` each.
pub(crate) struct Batch {
    pub batch: usize,
    pub seq: usize,
    pub valid: Option<Vec<bool>>,
    pub positions: [Vec<i64>; 3],
}

/// The tensor names a backbone input file may hold.
const INPUT_NAMES: [&str; 4] = [
    "input_ids",
    "inputs_embeds",
    "attention_mask",
    "position_ids",
];

impl BackboneInput {
    /// Reads an input file: `input_ids` (integer `[B, T]`) or `inputs_embeds` (f32
    /// `[B, T, hidden]`), and optionally `attention_mask` and `position_ids` (integers).
    pub fn from_file(path: &Path) -> Result<Self, ModelError> {
        let file_err = |name: &str, reason: String| ModelError::InputFile {
            path: path.to_path_buf(),
            name: name.into(),
            reason,
        };
        let mut tensors = read_tensors(path)?;
        if let Some(name) = tensors.keys().find(|n| !INPUT_NAMES.contains(&n.as_str())) {
            return Err(file_err(
                name,
                format!("unexpected tensor (expected {})", INPUT_NAMES.join(", ")),
            ));
        }
        let tokens = match (tensors.remove("input_ids"), tensors.remove("inputs_embeds")) {
            (Some(ids), None) => Tokens::Ids(ids.to_i64()?),
            (None, Some(e)) => Tokens::Embeds(e.to_f32()?),
            (Some(_), Some(_)) => {
                return Err(file_err(
                    "input_ids",
                    "give input_ids or inputs_embeds, not both".into(),
                ))
            }
            (None, None) => {
                return Err(file_err(
                    "input_ids",
                    "missing (give input_ids or inputs_embeds)".into(),
                ))
            }
        };
        let int = |t: Option<FileTensor>| t.map(|t| t.to_i64()).transpose();
        Ok(Self {
            tokens,
            attention_mask: int(tensors.remove("attention_mask"))?,
            position_ids: int(tensors.remove("position_ids"))?,
        })
    }

    /// Ids with default positions and no padding.
    pub fn ids(ids: IntTensor) -> Self {
        Self {
            tokens: Tokens::Ids(ids),
            attention_mask: None,
            position_ids: None,
        }
    }

    pub(crate) fn validate(&self, cfg: &BackboneConfig) -> Result<Batch, ModelError> {
        let (batch, seq) = match &self.tokens {
            Tokens::Ids(ids) => {
                let [b, t] = ids.shape[..] else {
                    return Err(ModelError::input(
                        "input_ids",
                        format!("expected shape [B, T], found {:?}", ids.shape),
                    ));
                };
                if let Some((i, &id)) = ids
                    .data
                    .iter()
                    .enumerate()
                    .find(|(_, &id)| id < 0 || id as usize >= cfg.vocab_size)
                {
                    return Err(ModelError::input(
                        "input_ids",
                        format!(
                            "id {id} at [{}, {}] is outside the vocabulary 0..{}",
                            i / t,
                            i % t,
                            cfg.vocab_size
                        ),
                    ));
                }
                (b, t)
            }
            Tokens::Embeds(e) => {
                let [b, t, h] = e.shape[..] else {
                    return Err(ModelError::input(
                        "inputs_embeds",
                        format!(
                            "expected shape [B, T, {}], found {:?}",
                            cfg.hidden_size, e.shape
                        ),
                    ));
                };
                if h != cfg.hidden_size {
                    return Err(ModelError::input(
                        "inputs_embeds",
                        format!(
                            "expected shape [B, T, {}], found {:?}",
                            cfg.hidden_size, e.shape
                        ),
                    ));
                }
                if let Some(i) = e.data.iter().position(|v| !v.is_finite()) {
                    return Err(ModelError::input(
                        "inputs_embeds",
                        format!("non-finite value {} at flat index {i}", e.data[i]),
                    ));
                }
                (b, t)
            }
        };
        if batch == 0 || seq == 0 {
            return Err(ModelError::input(
                "tokens",
                format!("empty batch [B, T] = [{batch}, {seq}]"),
            ));
        }
        if let Some(max) = cfg.max_position_embeddings.filter(|&m| seq > m) {
            return Err(ModelError::input(
                "tokens",
                format!("T = {seq} tokens, more than the model's max_position_embeddings {max}"),
            ));
        }
        let valid = match &self.attention_mask {
            None => None,
            Some(m) => {
                if m.shape != [batch, seq] {
                    return Err(ModelError::input(
                        "attention_mask",
                        format!("expected shape [{batch}, {seq}], found {:?}", m.shape),
                    ));
                }
                if let Some(v) = m.data.iter().find(|&&v| v != 0 && v != 1) {
                    return Err(ModelError::input(
                        "attention_mask",
                        format!("values must be 0 or 1, found {v}"),
                    ));
                }
                let valid: Vec<bool> = m.data.iter().map(|&v| v == 1).collect();
                (!valid.iter().all(|&v| v)).then_some(valid)
            }
        };
        let n = batch * seq;
        let positions = match &self.position_ids {
            None => {
                let row: Vec<i64> = (0..n).map(|i| (i % seq) as i64).collect();
                [row.clone(), row.clone(), row]
            }
            Some(p) if p.shape == [batch, seq] => [p.data.clone(), p.data.clone(), p.data.clone()],
            Some(p) if p.shape == [3, batch, seq] => {
                let rows = [
                    p.data[..n].to_vec(),
                    p.data[n..2 * n].to_vec(),
                    p.data[2 * n..].to_vec(),
                ];
                if cfg.mrope_section.is_none() && (rows[0] != rows[1] || rows[0] != rows[2]) {
                    return Err(ModelError::input(
                        "position_ids",
                        format!("three different rows need multi-section RoPE, which a {} backbone does not have; give [B, T]", cfg.model_type),
                    ));
                }
                rows
            }
            Some(p) => {
                return Err(ModelError::input(
                    "position_ids",
                    format!(
                        "expected shape [{batch}, {seq}] or [3, {batch}, {seq}], found {:?}",
                        p.shape
                    ),
                ));
            }
        };
        Ok(Batch {
            batch,
            seq,
            valid,
            positions,
        })
    }
}
