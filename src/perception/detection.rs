//! A detection of an observation, back-projected: what the landmarks take.

/// One detection of an observation, its mask's points already back-projected to the world.
#[derive(Clone, Debug)]
pub struct Detection {
    pub category: String,
    pub points: Vec<[f32; 3]>,
    /// Mean visual feature of the detection, `[D_f]`.
    pub feature: Vec<f32>,
    pub confidence: f32,
}

impl Detection {
    /// The mean of its points; None without points.
    pub fn centroid(&self) -> Option<[f32; 3]> {
        if self.points.is_empty() {
            return None;
        }
        let n = self.points.len() as f64;
        let mut s = [0.0f64; 3];
        for p in &self.points {
            (0..3).for_each(|i| s[i] += f64::from(p[i]));
        }
        Some(s.map(|v| (v / n) as f32))
    }
}
