//! The token voxels a step reveals, bucketed on the floor: the frontier queries' targets (the
//! slicer's) and `oracle-map`'s truth read what lies within a radius of each place asked
//! about, and a lattice asks about a hundred places of a map of thousands, so a place reads
//! the buckets around it instead of scanning the map.

use rustc_hash::{FxHashMap, FxHashSet};

use super::lod::key0 as key;
use super::StepTokens;

pub struct FreshVoxels<'a> {
    tokens: &'a StepTokens,
    d: usize,
    /// Bucket side (m): the radius read around a place, so that a place reads 3 x 3 buckets.
    cell: f32,
    /// Token indices per bucket, ascending.
    buckets: FxHashMap<[i32; 2], Vec<usize>>,
}

impl<'a> FreshVoxels<'a> {
    /// The voxels `i` of `tokens` (D_f = `d`) with `fresh(i)`, to be read within `radius`.
    pub fn new(
        tokens: &'a StepTokens,
        d: usize,
        radius: f32,
        fresh: impl Fn(usize) -> bool,
    ) -> Self {
        let cell = radius.max(0.1);
        let mut buckets: FxHashMap<[i32; 2], Vec<usize>> = FxHashMap::default();
        for (i, c) in tokens.centers.iter().enumerate() {
            if fresh(i) {
                buckets.entry(bucket(c[0], c[1], cell)).or_default().push(i);
            }
        }
        Self {
            tokens,
            d,
            cell,
            buckets,
        }
    }

    /// The token voxels of `full` (everything there is to see: `nav::MapConfig::full_map`)
    /// that `held` (a memory's token voxels now) lacks, matched by their token voxel, of D_f
    /// and side `(d, token_size)`: what is left to reveal.
    pub fn unheld(
        full: &'a StepTokens,
        held: &StepTokens,
        (d, token_size): (usize, f32),
        radius: f32,
    ) -> Self {
        let held: FxHashSet<[i32; 3]> = held.centers.iter().map(|&c| key(c, token_size)).collect();
        Self::new(full, d, radius, |i| {
            !held.contains(&key(full.centers[i], token_size))
        })
    }

    /// The fresh voxels within `radius` (at most the one given to [`FreshVoxels::new`]) of
    /// `place`, each with its distance from it, in the order of the tokens: what a scan of
    /// them all would give, so a mean or a first-of-equals choice over them is the same.
    pub fn within(&self, place: [f32; 2], radius: f32) -> impl Iterator<Item = (f32, &'a [f32])> {
        let [lo, hi] = [-radius, radius].map(|r| bucket(place[0] + r, place[1] + r, self.cell));
        let mut near: Vec<(usize, f32)> = (lo[0]..=hi[0])
            .flat_map(|bx| (lo[1]..=hi[1]).map(move |by| [bx, by]))
            .filter_map(|b| self.buckets.get(&b))
            .flatten()
            .map(|&i| {
                let c = self.tokens.centers[i];
                (i, (c[0] - place[0]).hypot(c[1] - place[1]))
            })
            .filter(|&(_, dist)| dist <= radius)
            .collect();
        near.sort_unstable_by_key(|&(i, _)| i);
        let (features, d) = (&self.tokens.features, self.d);
        near.into_iter()
            .map(move |(i, dist)| (dist, &features[i * d..(i + 1) * d]))
    }
}

fn bucket(x: f32, y: f32, cell: f32) -> [i32; 2] {
    [(x / cell).floor() as i32, (y / cell).floor() as i32]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_place_reads_what_a_scan_of_the_fresh_voxels_within_its_radius_reads() {
        // A deterministic scatter of voxels over 20 m, feature [i, 1]; every third held.
        let centers: Vec<[f32; 3]> = (0..2000)
            .map(|i| {
                let t = i as f32;
                [
                    (t * 7.31).rem_euclid(20.0) - 10.0,
                    (t * 3.17).rem_euclid(20.0) - 10.0,
                    0.05,
                ]
            })
            .collect();
        let features = (0..2000).flat_map(|i| [i as f32, 1.0]).collect();
        let tokens = StepTokens {
            centers: centers.clone(),
            features,
            frontier: vec![],
        };
        let fresh = |i: usize| !i.is_multiple_of(3);
        let index = FreshVoxels::new(&tokens, 2, 1.5, fresh);
        for (place, radius) in [([0.0, 0.0], 1.5), ([-9.7, 4.2], 1.5), ([3.3, -2.9], 0.7)] {
            let scan: Vec<(f32, f32)> = (0..centers.len())
                .filter(|&i| fresh(i))
                .map(|i| {
                    (
                        i,
                        (centers[i][0] - place[0]).hypot(centers[i][1] - place[1]),
                    )
                })
                .filter(|&(_, dist)| dist <= radius)
                .map(|(i, dist)| (dist, i as f32))
                .collect();
            let read: Vec<(f32, f32)> = index
                .within(place, radius)
                .map(|(d, f)| (d, f[0]))
                .collect();
            assert!(
                !scan.is_empty(),
                "the test's place {place:?} holds no voxel"
            );
            assert_eq!(read, scan, "at {place:?} within {radius} m");
        }
    }
}
