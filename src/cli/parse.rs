//! The command line's value parsers: numbers that must be finite, distances, weights, parts.

/// `--shard i/n`: this machine's part of a command's work, 0 <= i < n.
pub(crate) fn parse_part(s: &str) -> Result<(usize, usize), String> {
    let (i, n) = s
        .split_once('/')
        .ok_or_else(|| format!("{s:?}: expected i/n"))?;
    let (i, n): (usize, usize) = (
        i.trim().parse().map_err(|e| format!("{s:?}: {e}"))?,
        n.trim().parse().map_err(|e| format!("{s:?}: {e}"))?,
    );
    if n == 0 || i >= n {
        return Err(format!("{s:?}: expected 0 <= i < n"));
    }
    Ok((i, n))
}

/// `s` as a finite number >= 0, or an error saying it should be `what`.
fn at_least_zero(s: &str, what: &str) -> Result<f32, String> {
    match s.parse::<f32>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        _ => Err(format!("{s:?}: expected {what}")),
    }
}

/// A weight per metre: finite and not negative.
pub(crate) fn per_metre(s: &str) -> Result<f32, String> {
    at_least_zero(s, "a finite weight >= 0 per metre")
}

/// A margin: finite and not negative.
pub(crate) fn non_negative(s: &str) -> Result<f32, String> {
    at_least_zero(s, "a finite number >= 0")
}

/// A finite number.
pub(crate) fn finite(s: &str) -> Result<f32, String> {
    match s.parse::<f32>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(format!("{s:?}: expected a finite number")),
    }
}

/// A distance: finite and positive.
pub(crate) fn metres(s: &str) -> Result<f32, String> {
    match s.parse::<f32>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("{s:?}: expected a finite distance > 0 in metres")),
    }
}
