//! The sparse voxel memory: per voxel the mean fused feature, the point count, occupancy
//! evidence (updates that hit it, updates whose rays passed through it) and when it was last
//! seen. An update's points are grouped and summed by [`Fusion`], then integrated here.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use rustc_hash::FxHashMap;

use super::fusion::voxel_key;
use super::Fusion;

/// One voxel of the memory.
#[derive(Clone, Debug, PartialEq)]
pub struct Voxel {
    /// Mean feature of every point fused into the voxel, `[D_f]`; empty while no point has
    /// (a voxel only seen through), which most voxels of a room are.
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

impl Voxel {
    fn new(step: u64) -> Self {
        Self {
            feature: Vec::new(),
            count: 0,
            hit_updates: 0,
            free_updates: 0,
            last_seen: step,
        }
    }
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
    pub(crate) voxels: HashMap<[i32; 3], Voxel, BuildHasherDefault<BlockHasher>>,
}

/// Hashes a voxel key so that the 64 voxels of a 4 x 4 x 4 block land in neighbouring buckets
/// of the table (the block picks 64 aligned buckets, the voxel one of them) and so tend to share
/// cache lines. Rays and surfaces visit neighbouring voxels, and a room's table is larger than
/// the L2 cache: scattered, nearly every lookup would miss it.
#[derive(Default)]
pub(crate) struct BlockHasher {
    coords: [i32; 3],
    n: usize,
}

impl Hasher for BlockHasher {
    /// std hashes an `[i32; 3]` as its bytes.
    fn write(&mut self, bytes: &[u8]) {
        for c in bytes.chunks_exact(4) {
            self.write_i32(i32::from_ne_bytes([c[0], c[1], c[2], c[3]]));
        }
    }

    fn write_i32(&mut self, v: i32) {
        if let Some(c) = self.coords.get_mut(self.n) {
            *c = v;
        }
        self.n += 1;
    }

    /// The array's length, which every key shares.
    fn write_usize(&mut self, _: usize) {}

    fn finish(&self) -> u64 {
        let [x, y, z] = self.coords.map(|c| c as u32 as u64);
        let local = (x & 3) << 4 | (y & 3) << 2 | (z & 3);
        let mut h = (x >> 2).wrapping_mul(0x9E37_79B9_7F4A_7C15)
            ^ (y >> 2).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
            ^ (z >> 2).wrapping_mul(0x1656_67B1_9E37_79F9);
        h ^= h >> 29;
        h = h.wrapping_mul(0xBF58_476D_1CE4_E5B9);
        h ^= h >> 32;
        // The table takes a bucket from the low bits and a tag from the top 7: the voxel picks
        // both within its block's, so that its block's voxels do not share one tag.
        let tag = local.wrapping_mul(0x9E37_79B9_7F4A_7C15) & (0x7F << 57);
        ((h & !63) | local) ^ tag
    }
}

impl VoxelMap {
    pub fn new(voxel_size: f32, d_f: usize) -> Self {
        Self {
            voxel_size,
            d_f,
            voxels: HashMap::default(),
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

    /// Voxels in no particular order, for work whose result does not depend on it.
    pub fn iter_unordered(&self) -> impl Iterator<Item = (&[i32; 3], &Voxel)> {
        self.voxels.iter()
    }

    /// The voxel index of a world point.
    pub fn key(&self, p: [f32; 3]) -> [i32; 3] {
        voxel_key(p, self.voxel_size)
    }

    /// Occupied when more updates hit the voxel than saw through it.
    pub fn occupancy(&self, key: [i32; 3]) -> Occupancy {
        match self.voxels.get(&key) {
            Some(v) if v.hit_updates > v.free_updates => Occupancy::Occupied,
            Some(v) if v.free_updates > 0 => Occupancy::Free,
            _ => Occupancy::Unknown,
        }
    }

    /// An empty update for this map.
    pub fn fusion(&self) -> Fusion {
        Fusion::new(self.voxel_size, self.d_f)
    }

    /// Integrates an update observed at `step`: each voxel's batch sum merges into its running
    /// mean, and rays from each origin to each voxel it hit mark the voxels they cross as seen
    /// free. One ray per (hit voxel, origin) to the voxel's centre, not one per point: the voxels
    /// a ray crosses are what occupancy needs, at a fraction of the cost (OctoMap's
    /// "discretized" insertion).
    ///
    /// # Panics
    /// If `update` was made for another voxel size or feature width (make it with [`Self::fusion`]).
    pub fn integrate(&mut self, update: &Fusion, step: u64) {
        assert!(
            update.voxel_size == self.voxel_size && update.d_f == self.d_f,
            "an update for {} m voxels with {} features integrated into a map of {} m and {}",
            update.voxel_size,
            update.d_f,
            self.voxel_size,
            self.d_f
        );
        let d = self.d_f;
        let mut seen = Bricks::default();
        self.voxels.reserve(update.keys.len());
        for (s, key) in update.keys.iter().enumerate() {
            let n = u64::from(update.counts[s]);
            let v = self.voxels.entry(*key).or_insert_with(|| Voxel::new(step));
            if v.feature.is_empty() {
                v.feature.resize(d, 0.0);
            }
            let total = (v.count + n) as f64;
            for (m, &sum) in v.feature.iter_mut().zip(&update.sums[s * d..(s + 1) * d]) {
                *m = ((f64::from(*m) * v.count as f64 + f64::from(sum)) / total) as f32;
            }
            v.count += n;
            v.hit_updates += 1;
            v.last_seen = step;
            *seen.cell(*key) = HIT;
        }
        let mut passed = vec![];
        for (slot, origin) in update.rays() {
            let centre = update.keys[slot].map(|k| (k as f32 + 0.5) * self.voxel_size);
            self.traverse(update.origins[origin], centre, |k| {
                let c = seen.cell(k);
                if *c == UNSEEN {
                    *c = PASSED;
                    passed.push(k);
                }
            });
        }
        // A hint, not a bound: a map that holds as many voxels already (the robot's next step
        // in a known room) finds most of them, and reserving room for all would grow a table
        // that needs no growth, which makes every later lookup miss the cache more.
        self.voxels
            .reserve(passed.len().saturating_sub(self.voxels.len()));
        for k in passed {
            let v = self.voxels.entry(k).or_insert_with(|| Voxel::new(step));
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

const UNSEEN: u8 = 0;
const HIT: u8 = 1;
const PASSED: u8 = 2;

/// One update's per-voxel states in sparse 8 x 8 x 8 bricks: a ray steps through neighbouring
/// voxels, so most steps stay in the brick of the step before and need no hash lookup.
#[derive(Default)]
struct Bricks {
    index: FxHashMap<[i32; 3], usize>,
    cells: Vec<[u8; 512]>,
    last: Option<([i32; 3], usize)>,
}

impl Bricks {
    fn cell(&mut self, key: [i32; 3]) -> &mut u8 {
        let brick = key.map(|c| c >> 3);
        let b = match self.last {
            Some((k, b)) if k == brick => b,
            _ => {
                let next = self.cells.len();
                let b = *self.index.entry(brick).or_insert(next);
                if b == next {
                    self.cells.push([UNSEEN; 512]);
                }
                self.last = Some((brick, b));
                b
            }
        };
        let [x, y, z] = key.map(|c| (c & 7) as usize);
        &mut self.cells[b][x << 6 | y << 3 | z]
    }
}
