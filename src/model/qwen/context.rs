//! What the layers of one call share (its sizes, masks and RoPE tables) and what each keeps of
//! a context for the queries that read it later.

use crate::backend::Backend;

/// RoPE tables `[tokens, half]` for the tokens of one call.
pub(crate) struct Rope<B: Backend> {
    pub half: usize,
    pub cos: B::Tensor,
    pub sin: B::Tensor,
}

/// Per-call state every layer reads: sizes, key validity, the padding mask of rows, RoPE
/// tables, and whether to keep what a later query read needs.
pub(crate) struct Context<B: Backend> {
    pub batch: usize,
    pub seq: usize,
    pub key_valid: B::Flags,
    /// `[B*T, hidden]`, 0 on padded tokens; none when every token is valid.
    pub row_mask: Option<B::Tensor>,
    pub rope: Rope<B>,
    pub capture: bool,
}

/// What one layer keeps of a context for query reading.
pub(crate) enum LayerCache<B: Backend> {
    /// Keys (after norm and RoPE) and values, `[T, kv_heads, head_dim]`.
    Attention { k: B::Tensor, v: B::Tensor },
    /// The last `K - 1` conv inputs `[K - 1, conv_dim]` and the final state `[nv, dk, dv]`.
    DeltaNet { window: B::Tensor, state: B::Tensor },
}
