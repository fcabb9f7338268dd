//! The masked losses of paper eq. 5-6 and the decoded waypoint errors.

/// Targets of one sample.
#[derive(Clone, Debug)]
pub struct Targets {
    /// `[F, Q, D_f]`.
    pub target_map: Vec<f32>,
    /// `[F, Q]`.
    pub target_mask: Vec<bool>,
    /// `[F]` robot-centric `(dx, dy, dθ)`.
    pub target_waypoints: Vec<[f32; 3]>,
    /// `[F]`.
    pub waypoint_mask: Vec<bool>,
}

/// Scores of one sample. A term without any valid target is `None`: it is undefined, never 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scores {
    pub loss_map: Option<f32>,
    pub loss_waypoint: Option<f32>,
    /// `lambda_v * loss_map + lambda_w * loss_waypoint` over the defined terms.
    pub loss: Option<f32>,
    /// Mean over valid waypoints of the translation error, metres.
    pub translation_error_m: Option<f32>,
    /// Mean over valid waypoints of the absolute wrapped heading error, degrees.
    pub heading_error_deg: Option<f32>,
}

/// `sum_l m_l ||x_l - y_l||^2 / (d sum_l m_l)` over rows of width `d`; `None` when no row is valid.
pub fn masked_mse(pred: &[f32], target: &[f32], mask: &[bool], d: usize) -> Option<f32> {
    let mut sum = 0.0f64;
    let mut count = 0usize;
    for ((p, t), &m) in pred.chunks_exact(d).zip(target.chunks_exact(d)).zip(mask) {
        if m {
            sum += p
                .iter()
                .zip(t)
                .map(|(a, b)| (f64::from(*a) - f64::from(*b)).powi(2))
                .sum::<f64>();
            count += 1;
        }
    }
    (count > 0).then(|| (sum / (d * count) as f64) as f32)
}

/// Mean translation (metres) and heading (degrees) errors of decoded waypoints `[F, 3]` over
/// the valid targets; `None` when none is valid.
pub fn waypoint_errors(
    waypoints: &[f32],
    targets: &[[f32; 3]],
    mask: &[bool],
) -> Option<(f32, f32)> {
    let (mut trans, mut head, mut n) = (0.0f64, 0.0f64, 0usize);
    for ((w, t), &m) in waypoints.chunks_exact(3).zip(targets).zip(mask) {
        if m {
            trans += (f64::from(w[0] - t[0])).hypot(f64::from(w[1] - t[1]));
            let d = f64::from(w[2]) - f64::from(t[2]);
            head += d.sin().atan2(d.cos()).abs().to_degrees();
            n += 1;
        }
    }
    (n > 0).then(|| ((trans / n as f64) as f32, (head / n as f64) as f32))
}
