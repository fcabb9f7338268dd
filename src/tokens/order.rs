//! The order map slots become tokens in (token policy version 1, docs/design.md section 2).

/// The map slots that become tokens, in token order (policy version 1): valid slots only,
/// by squared distance from the robot `x^2 + y^2 + z^2`, ties by `(x, y, z)`, then by slot; the
/// first `limit` kept. Used per history step by GLaM, and to cut memory to N tokens.
pub fn select_tokens(coords: &[[i32; 3]], valid: &[bool], limit: Option<usize>) -> Vec<usize> {
    let mut slots: Vec<usize> = (0..coords.len()).filter(|&i| valid[i]).collect();
    // In u64 of the absolute values: three squares of i32::MIN overflow an i64.
    let key = |i: usize| {
        let [x, y, z] = coords[i].map(|v| u64::from(v.unsigned_abs()));
        (x * x + y * y + z * z, coords[i], i)
    };
    // Keys are unique (they hold the slot), so taking the nearest first and sorting only them
    // gives the order a full sort would.
    if let Some(n) = limit.filter(|&n| n < slots.len()) {
        if n == 0 {
            return vec![];
        }
        slots.select_nth_unstable_by_key(n - 1, |&i| key(i));
        slots.truncate(n);
    }
    slots.sort_unstable_by_key(|&i| key(i));
    slots
}
