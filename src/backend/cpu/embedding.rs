//! Token embedding lookup.

use crate::tensor::Weight;

/// Gathers rows `ids` of the `[vocab, hidden]` table into `out[ids.len(), hidden]`. Ids must be
/// in range (checked by the caller, which knows the input's name).
pub fn embedding(table: &Weight, ids: &[usize], out: &mut [f32]) {
    let hidden = table.shape[1];
    for (row, &id) in out.chunks_exact_mut(hidden).zip(ids) {
        table.read_f32(id * hidden, row);
    }
}
