//! One history step's map tokens (the occupied voxels coarsened to token voxels), their
//! coords in a robot's frame, and GLaM's map inputs of one sample.

use nalgebra::{Isometry3, Point3};

use super::select_tokens;
use crate::memory::{Occupancy, Voxel, VoxelMap};

/// One history step's tokens: token-voxel centres in the world frame and their features.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepTokens {
    pub centers: Vec<[f32; 3]>,
    /// `[tokens, D_f]`.
    pub features: Vec<f32>,
    /// The frontier cells at this step (world x, y), for version-2 tokens; empty where the
    /// maker of the step did not ask for them.
    pub frontier: Vec<[f32; 2]>,
}

/// Coarsens the occupied voxels of `map` into token voxels of `token_size` metres.
pub fn map_tokens(map: &VoxelMap, token_size: f32) -> StepTokens {
    let d = map.d_f;
    let token_key = |key: &[i32; 3]| {
        key.map(|k| (((k as f32 + 0.5) * map.voxel_size) / token_size).floor() as i32)
    };
    // Tokens in key order, and a token's voxels summed in key order, so that a map gives the
    // same tokens to the bit on every run; only the occupied voxels are sorted.
    let mut occupied: Vec<([i32; 3], &[i32; 3], &Voxel)> = map
        .iter_unordered()
        .filter(|(key, v)| v.count > 0 && map.occupancy(**key) == Occupancy::Occupied)
        .map(|(key, v)| (token_key(key), key, v))
        .collect();
    occupied.sort_unstable_by_key(|&(tk, key, _)| (tk, *key));
    let mut out = StepTokens::default();
    let (mut sum, mut n) = (vec![0.0f64; d], 0u64);
    for (i, &(tk, _, v)) in occupied.iter().enumerate() {
        for (s, &f) in sum.iter_mut().zip(&v.feature) {
            *s += f64::from(f) * v.count as f64;
        }
        n += v.count;
        if occupied.get(i + 1).is_none_or(|next| next.0 != tk) {
            out.centers.push(tk.map(|k| (k as f32 + 0.5) * token_size));
            out.features
                .extend(sum.iter().map(|s| (s / n as f64) as f32));
            sum.fill(0.0);
            n = 0;
        }
    }
    out
}

/// The places an explorer asks about around frontier targets (world x, y): the points of a
/// world-aligned lattice of `spacing` metres (at odd multiples of half of it, so that a place
/// stays put as the robot moves) within `reach` metres of some target, nearest `from` (the
/// robot) first; at most `limit` of them, spread evenly over that order (the i-th of `limit`
/// is the (i len / limit)-th), so that a training sample's Q slots lie as far from the robot
/// as the places an explorer asks about, all of them. What lies metres behind and beside a
/// frontier is what going there reveals; the place a feature is predicted at says how far
/// from the frontier it is.
pub fn lattice(
    targets: &[[f32; 2]],
    from: [f32; 2],
    spacing: f32,
    reach: f32,
    limit: usize,
) -> Vec<[f32; 2]> {
    let index = |v: f32| (v / spacing - 0.5).round() as i64;
    let at = |i: i64| (i as f32 + 0.5) * spacing;
    let mut seen = rustc_hash::FxHashSet::default();
    let mut places: Vec<[f32; 2]> = vec![];
    for t in targets {
        for iy in index(t[1] - reach)..=index(t[1] + reach) {
            for ix in index(t[0] - reach)..=index(t[0] + reach) {
                let p = [at(ix), at(iy)];
                if (p[0] - t[0]).hypot(p[1] - t[1]) <= reach && seen.insert((ix, iy)) {
                    places.push(p);
                }
            }
        }
    }
    let d2 = |p: &[f32; 2]| (p[0] - from[0]).powi(2) + (p[1] - from[1]).powi(2);
    places.sort_by(|a, b| {
        d2(a)
            .total_cmp(&d2(b))
            .then(a.map(f32::to_bits).cmp(&b.map(f32::to_bits)))
    });
    if places.len() <= limit {
        return places;
    }
    let len = places.len();
    (0..limit).map(|i| places[i * len / limit]).collect()
}

/// The coords GLaM is asked about for a place on the floor (world x, y), as an explorer asks
/// at a frontier: 0.5 m up, in token voxels of the robot frame, clamped to `max_abs_coord`.
pub fn query_coord(
    p: [f32; 2],
    world_to_robot: &Isometry3<f32>,
    token_size: f32,
    max_abs_coord: i32,
) -> [i32; 3] {
    let q = world_to_robot * Point3::new(p[0], p[1], 0.5);
    [q.x, q.y, q.z].map(|v| ((v / token_size).floor() as i32).clamp(-max_abs_coord, max_abs_coord))
}

/// Token-voxel indices, in the frame `world_to_frame` maps into, of world points.
pub fn frame_coords(
    centers: &[[f32; 3]],
    world_to_frame: &Isometry3<f32>,
    token_size: f32,
) -> Vec<[i32; 3]> {
    centers
        .iter()
        .map(|c| {
            let p = world_to_frame * Point3::new(c[0], c[1], c[2]);
            [p.x, p.y, p.z].map(|v| (v / token_size).floor() as i32)
        })
        .collect()
}

/// The `limit` nearest of the world points `centers` that `keep_index` and then `keep_coords`
/// (on their token-voxel coords in the frame `world_to_frame` maps into) keep, in the order of
/// [`select_tokens`] on those coords, with the coords. The same as transforming every point and
/// selecting, but only the points near enough to be among the nearest are transformed: floored
/// coords are within sqrt(3) voxels of the exact ones, so none of the nearest lies farther from
/// the frame's origin than the limit-th nearest point plus 2 sqrt(3) voxels.
pub fn nearest_in_frame(
    centers: &[[f32; 3]],
    world_to_frame: &Isometry3<f32>,
    token_size: f32,
    limit: usize,
    keep_index: impl Fn(usize) -> bool,
    keep_coords: impl Fn([i32; 3]) -> bool,
) -> Vec<(usize, [i32; 3])> {
    if limit == 0 {
        return vec![];
    }
    let kept: Vec<usize> = (0..centers.len()).filter(|&i| keep_index(i)).collect();
    let select = |ids: &[usize]| {
        let coords = frame_coords(
            &ids.iter().map(|&i| centers[i]).collect::<Vec<_>>(),
            world_to_frame,
            token_size,
        );
        let valid: Vec<bool> = coords.iter().map(|&c| keep_coords(c)).collect();
        let order = select_tokens(&coords, &valid, Some(limit));
        let all_valid = valid.iter().all(|&v| v);
        (
            order
                .iter()
                .map(|&j| (ids[j], coords[j]))
                .collect::<Vec<_>>(),
            all_valid,
        )
    };
    if kept.len() <= limit {
        return select(&kept).0;
    }
    let o = world_to_frame.inverse() * Point3::origin();
    let dist: Vec<f32> = kept
        .iter()
        .map(|&i| (Point3::from(centers[i]) - o).norm())
        .collect();
    let mut sorted = dist.clone();
    let r = *sorted.select_nth_unstable_by(limit - 1, f32::total_cmp).1;
    // Rounding of the transform, far below a voxel.
    let slack = 1e-4 * (1.0 + r + o.coords.norm());
    let reach = r + 2.0 * 3f32.sqrt() * token_size + slack;
    let near: Vec<usize> = kept
        .iter()
        .zip(&dist)
        .filter(|(_, &d)| d <= reach)
        .map(|(&i, _)| i)
        .collect();
    match select(&near) {
        // A point dropped for its coords may leave a farther one among the nearest.
        (chosen, true) => chosen,
        _ => select(&kept).0,
    }
}

/// GLaM's map inputs of one sample: `[H*N, D_f]` features, `[H*N]` coords and mask, and for
/// version 2 the `[H*N]` cells (level, kind); empty for version 1.
#[derive(Clone, Debug, PartialEq)]
pub struct MapInputs {
    pub features: Vec<f32>,
    pub coords: Vec<[i32; 3]>,
    pub mask: Vec<bool>,
    pub cells: Vec<[u8; 2]>,
}

impl MapInputs {
    /// `slots` padded slots of `d` features, with cells where `cells` (version 2).
    pub fn padding(slots: usize, d: usize, cells: bool) -> Self {
        Self {
            features: vec![0.0; slots * d],
            coords: vec![[0; 3]; slots],
            mask: vec![false; slots],
            cells: if cells { vec![[0; 2]; slots] } else { vec![] },
        }
    }

    /// Turns slots whose coords exceed `limit` in any axis into padding (a model takes coords
    /// up to its `max_abs_coord`).
    pub fn drop_beyond(&mut self, limit: i32) {
        for (c, m) in self.coords.iter_mut().zip(&mut self.mask) {
            if c.iter().any(|v| v.unsigned_abs() > limit.unsigned_abs()) {
                *m = false;
                *c = [0; 3];
            }
        }
    }
}
