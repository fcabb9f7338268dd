//! Retrieval of a goal from memory: the landmarks and voxels most relevant to it (a category
//! match first (ignoring case), then similarity of features to the goal's text feature), clustered into
//! candidate places, each with a score.

use super::places::dist;
use super::{same_category, LandmarkMemory, Memory, Occupancy};

fn cosine(a: &[f32], b: &[f32]) -> f32 {
    let dot: f32 = a.iter().zip(b).map(|(x, y)| x * y).sum();
    let n =
        a.iter().map(|x| x * x).sum::<f32>().sqrt() * b.iter().map(|x| x * x).sum::<f32>().sqrt();
    if n > 0.0 {
        dot / n
    } else {
        0.0
    }
}

/// Landmarks most relevant to a goal, best first, at most `k`: a category match scores
/// `1 + confidence`; otherwise, with a goal feature, `confidence * cosine(feature, goal)`.
pub fn retrieve(
    memory: &LandmarkMemory,
    category: &str,
    goal_feature: Option<&[f32]>,
    k: usize,
) -> Vec<(u64, f32)> {
    let mut scored: Vec<(u64, f32)> = memory
        .landmarks
        .iter()
        .filter_map(|l| {
            if same_category(&l.category, category) {
                Some((l.id, 1.0 + l.confidence))
            } else {
                goal_feature.map(|g| (l.id, l.confidence * cosine(&l.feature, g)))
            }
        })
        .collect();
    scored.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    scored.truncate(k);
    scored
}

/// How retrieval keeps and groups what it finds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Retrieval {
    /// Voxels, and landmarks of other categories, count when their feature's cosine with the
    /// goal feature is at least this.
    pub min_similarity: f32,
    /// A finding joins the best candidate whose seed lies within this distance (m).
    pub cluster_radius: f32,
    /// Candidates returned, best first.
    pub k: usize,
}

impl Default for Retrieval {
    fn default() -> Self {
        Self {
            min_similarity: 0.5,
            cluster_radius: 1.0,
            k: 5,
        }
    }
}

/// A candidate place for the goal.
#[derive(Clone, Debug, PartialEq)]
pub struct Candidate {
    /// Score-weighted mean position of what it holds.
    pub position: [f32; 3],
    /// The best score it holds: `1 + confidence` for a landmark of the goal category, else
    /// `confidence * cosine` for a landmark and `cosine` for a voxel.
    pub score: f32,
    pub landmarks: Vec<u64>,
    pub voxels: Vec<[i32; 3]>,
    /// The place of the place graph nearest to it.
    pub place: Option<usize>,
}

impl Memory {
    /// Candidate places for a goal of `category` (and, if known, its text feature), best first.
    /// Findings are taken best first; each joins the first candidate seeded within the cluster
    /// radius, else seeds a new one, so a candidate's score is its seed's.
    pub fn candidates(
        &self,
        category: &str,
        goal_feature: Option<&[f32]>,
        how: Retrieval,
    ) -> Vec<Candidate> {
        enum Finding {
            Landmark(u64),
            Voxel([i32; 3]),
        }
        let mut found: Vec<(f32, [f32; 3], Finding)> = vec![];
        for l in &self.landmarks.landmarks {
            let score = if same_category(&l.category, category) {
                1.0 + l.confidence
            } else {
                match goal_feature {
                    Some(g) if cosine(&l.feature, g) >= how.min_similarity => {
                        l.confidence * cosine(&l.feature, g)
                    }
                    _ => continue,
                }
            };
            found.push((score, l.centroid, Finding::Landmark(l.id)));
        }
        if let Some(g) = goal_feature {
            let vs = self.voxels.voxel_size;
            for (key, v) in self.voxels.iter() {
                if v.count == 0 || self.voxels.occupancy(*key) != Occupancy::Occupied {
                    continue;
                }
                let c = cosine(&v.feature, g);
                if c >= how.min_similarity {
                    let centre = key.map(|k| (k as f32 + 0.5) * vs);
                    found.push((c, centre, Finding::Voxel(*key)));
                }
            }
        }
        // Stable: equal scores keep landmark-then-voxel-key order.
        found.sort_by(|a, b| b.0.total_cmp(&a.0));
        let mut out: Vec<(Candidate, [f32; 3], [f64; 4])> = vec![];
        for (score, at, what) in found {
            let i = match out
                .iter()
                .position(|(_, seed, _)| dist(*seed, at) <= how.cluster_radius)
            {
                Some(i) => i,
                None => {
                    let empty = Candidate {
                        position: at,
                        score,
                        landmarks: vec![],
                        voxels: vec![],
                        place: None,
                    };
                    out.push((empty, at, [0.0; 4]));
                    out.len() - 1
                }
            };
            let (cand, _, acc) = &mut out[i];
            let w = f64::from(score.max(1e-6));
            for a in 0..3 {
                acc[a] += w * f64::from(at[a]);
            }
            acc[3] += w;
            match what {
                Finding::Landmark(id) => cand.landmarks.push(id),
                Finding::Voxel(k) => cand.voxels.push(k),
            }
        }
        out.into_iter()
            .take(how.k)
            .map(|(mut c, _, acc)| {
                c.position = std::array::from_fn(|a| (acc[a] / acc[3]) as f32);
                c.place = (0..self.places.places.len()).min_by(|&a, &b| {
                    let d = |i: usize| dist(self.places.places[i].position, c.position);
                    d(a).total_cmp(&d(b))
                });
                c
            })
            .collect()
    }
}
