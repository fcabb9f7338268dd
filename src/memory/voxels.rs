//! The sparse voxel memory: per voxel the mean fused feature, the point count, occupancy
//! evidence (updates that hit it, updates whose rays passed through it) and when it was last
//! seen. Fusion is sort-and-segment: points are grouped by voxel in a fixed order, so the CPU
//! path and the GPU kernel (`shaders/voxel_fusion.wgsl`) sum them in the same order.

use std::collections::{HashMap, HashSet};

use super::Cloud;

/// One voxel of the memory.
#[derive(Clone, Debug, PartialEq)]
pub struct Voxel {
    /// Mean feature of every point fused into the voxel, `[D_f]`.
    pub feature: Vec<f32>,
    /// Points fused so far.
    pub count: u64,
    /// Updates in which points fell into the voxel.
    pub hit_updates: u32,
    /// Updates in which a ray passed through the voxel to a point beyond it.
    pub free_updates: u32,
    /// The last update step that observed the voxel (hit or passed through).
    pub last_seen: u64,
}

/// What the map knows of a voxel, for planning.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Occupancy {
    Unknown,
    Free,
    Occupied,
}

/// A sparse voxel grid keyed by integer voxel index `floor(p / voxel_size)` in the world frame.
#[derive(Clone, Debug, PartialEq)]
pub struct VoxelMap {
    pub voxel_size: f32,
    pub d_f: usize,
    pub(crate) voxels: HashMap<[i32; 3], Voxel>,
}

/// Points grouped by voxel: `order` lists point indices sorted by (voxel key, index), and the
/// points of segment s are `order[offsets[s] .. offsets[s + 1]]`, all in voxel `keys[s]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Segments {
    pub keys: Vec<[i32; 3]>,
    pub order: Vec<u32>,
    pub offsets: Vec<u32>,
}

/// Groups points by the voxel they fall in (sort, then cut where the key changes). When keys and
/// indices fit, each point sorts as one u64 (three 14-bit offset coordinates, then a 22-bit
/// index), which orders exactly as (key, index) does.
pub fn segment_points(points: &[[f32; 3]], voxel_size: f32) -> Segments {
    const BIAS: i32 = 1 << 13;
    let keys: Vec<[i32; 3]> = points
        .iter()
        .map(|p| p.map(|c| (c / voxel_size).floor() as i32))
        .collect();
    let packable = points.len() < (1 << 22)
        && keys
            .iter()
            .all(|k| k.iter().all(|&c| (-BIAS..BIAS).contains(&c)));
    let order: Vec<u32> = if packable {
        let mut packed: Vec<u64> = keys
            .iter()
            .enumerate()
            .map(|(i, k)| {
                let [x, y, z] = k.map(|c| (c + BIAS) as u64);
                (x << 50) | (y << 36) | (z << 22) | i as u64
            })
            .collect();
        packed.sort_unstable();
        packed
            .iter()
            .map(|p| (p & ((1 << 22) - 1)) as u32)
            .collect()
    } else {
        let mut order: Vec<u32> = (0..points.len() as u32).collect();
        order.sort_by_key(|&i| (keys[i as usize], i));
        order
    };
    let mut seg_keys = Vec::new();
    let mut offsets = vec![];
    for (pos, &i) in order.iter().enumerate() {
        if seg_keys.last() != Some(&keys[i as usize]) {
            seg_keys.push(keys[i as usize]);
            offsets.push(pos as u32);
        }
    }
    offsets.push(order.len() as u32);
    Segments {
        keys: seg_keys,
        order,
        offsets,
    }
}

/// Sum of the features of each segment's points, in segment order, `[S, D_f]`.
pub fn fuse_segments(features: &[f32], d_f: usize, seg: &Segments) -> Vec<f32> {
    let mut sums = vec![0.0f32; seg.keys.len() * d_f];
    for (s, out) in sums.chunks_exact_mut(d_f).enumerate() {
        for &i in &seg.order[seg.offsets[s] as usize..seg.offsets[s + 1] as usize] {
            let f = &features[i as usize * d_f..(i as usize + 1) * d_f];
            out.iter_mut().zip(f).for_each(|(a, b)| *a += b);
        }
    }
    sums
}

impl VoxelMap {
    pub fn new(voxel_size: f32, d_f: usize) -> Self {
        Self {
            voxel_size,
            d_f,
            voxels: HashMap::new(),
        }
    }

    pub fn len(&self) -> usize {
        self.voxels.len()
    }

    pub fn is_empty(&self) -> bool {
        self.voxels.is_empty()
    }

    pub fn get(&self, key: [i32; 3]) -> Option<&Voxel> {
        self.voxels.get(&key)
    }

    /// Voxels in key order (deterministic).
    pub fn iter(&self) -> impl Iterator<Item = (&[i32; 3], &Voxel)> {
        let mut keys: Vec<&[i32; 3]> = self.voxels.keys().collect();
        keys.sort_unstable();
        keys.into_iter().map(|k| (k, &self.voxels[k]))
    }

    /// The voxel index of a world point.
    pub fn key(&self, p: [f32; 3]) -> [i32; 3] {
        p.map(|c| (c / self.voxel_size).floor() as i32)
    }

    /// Occupied when more updates hit the voxel than saw through it.
    pub fn occupancy(&self, key: [i32; 3]) -> Occupancy {
        match self.voxels.get(&key) {
            Some(v) if v.hit_updates > v.free_updates => Occupancy::Occupied,
            Some(v) if v.free_updates > 0 => Occupancy::Free,
            _ => Occupancy::Unknown,
        }
    }

    /// Fuses a cloud observed at update `step`: per voxel the batch sum of features (from
    /// `sums`, as [`fuse_segments`] computes them, on the CPU or the GPU) merges into the
    /// running mean; rays from each origin to each voxel it hit mark the voxels they cross as
    /// seen free.
    pub fn integrate(&mut self, cloud: &Cloud, seg: &Segments, sums: &[f32], step: u64) {
        let d = self.d_f;
        for (s, key) in seg.keys.iter().enumerate() {
            let n = u64::from(seg.offsets[s + 1] - seg.offsets[s]);
            let v = self.voxels.entry(*key).or_insert_with(|| Voxel {
                feature: vec![0.0; d],
                count: 0,
                hit_updates: 0,
                free_updates: 0,
                last_seen: step,
            });
            let total = (v.count + n) as f64;
            for (m, &sum) in v.feature.iter_mut().zip(&sums[s * d..(s + 1) * d]) {
                *m = ((f64::from(*m) * v.count as f64 + f64::from(sum)) / total) as f32;
            }
            v.count += n;
            v.hit_updates += 1;
            v.last_seen = step;
        }
        // One ray per (hit voxel, origin) to the voxel's centre, not one per point: the voxels a
        // ray crosses are what occupancy needs, at a fraction of the cost (OctoMap's
        // "discretized" insertion).
        let hit: HashSet<[i32; 3]> = seg.keys.iter().copied().collect();
        let mut rays = HashSet::new();
        for (s, key) in seg.keys.iter().enumerate() {
            for &i in &seg.order[seg.offsets[s] as usize..seg.offsets[s + 1] as usize] {
                rays.insert((*key, cloud.origins[i as usize].map(f32::to_bits)));
            }
        }
        let mut passed = HashSet::new();
        for (key, origin) in rays {
            let centre = key.map(|k| (k as f32 + 0.5) * self.voxel_size);
            self.traverse(origin.map(f32::from_bits), centre, |k| {
                if !hit.contains(&k) {
                    passed.insert(k);
                }
            });
        }
        for k in passed {
            let v = self.voxels.entry(k).or_insert_with(|| Voxel {
                feature: vec![0.0; d],
                count: 0,
                hit_updates: 0,
                free_updates: 0,
                last_seen: step,
            });
            v.free_updates += 1;
            v.last_seen = step;
        }
    }

    /// Calls `visit` for every voxel the segment from `a` to `b` crosses before the voxel of `b`
    /// (3-D DDA, Amanatides and Woo).
    pub(crate) fn traverse(&self, a: [f32; 3], b: [f32; 3], mut visit: impl FnMut([i32; 3])) {
        let s = self.voxel_size;
        let (mut cur, end) = (self.key(a), self.key(b));
        let dir = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let mut step = [0i32; 3];
        let mut t_max = [f32::INFINITY; 3];
        let mut t_delta = [f32::INFINITY; 3];
        for i in 0..3 {
            if dir[i] > 0.0 {
                step[i] = 1;
                t_max[i] = ((cur[i] + 1) as f32 * s - a[i]) / dir[i];
                t_delta[i] = s / dir[i];
            } else if dir[i] < 0.0 {
                step[i] = -1;
                t_max[i] = (cur[i] as f32 * s - a[i]) / dir[i];
                t_delta[i] = -s / dir[i];
            }
        }
        let limit: i32 = (0..3).map(|i| (end[i] - cur[i]).abs()).sum::<i32>() + 1;
        for _ in 0..limit {
            if cur == end {
                return;
            }
            visit(cur);
            let i = (0..3)
                .min_by(|&x, &y| t_max[x].total_cmp(&t_max[y]))
                .unwrap_or(0);
            if t_max[i] > 1.0 {
                return;
            }
            cur[i] += step[i];
            t_max[i] += t_delta[i];
        }
    }
}
