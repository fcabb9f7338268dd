//! Map tokens, version 2 (docs/glam-model.md, "Map tokens, version 2"): the whole explored map
//! in a budget of N tokens, fine near the robot and coarser with distance.
//!
//! A cell of level l is a world-aligned cube of side `token_size * 2^l`, l = 0 (the token
//! voxels of [`super::map_tokens`]) to `levels`. Two kinds of content fill the cells: the token
//! voxels (surfaces) and the planner's frontier cells (where the known floor meets unknown
//! space), laid on the floor. A cell yields one token per kind it holds. A surface token's
//! feature is the mean of its token voxels' features, each voxel once: a far wall seen by few
//! points weighs as much as a near one. The cut starts from the coarsest cells and, while the
//! tokens stay within N, splits the cell that is largest for its distance, the highest
//! `side / (distance + token_size)` with the distance in the floor plane from the robot to the
//! cell. Where the coarsest cells alone exceed N, the nearest of them are kept.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use rustc_hash::{FxHashMap, FxHashSet};

use nalgebra::{Isometry3, Point3};

use super::{nearest_in_frame, MapInputs, StepTokens};

/// What a token summarises.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum TokenKind {
    /// Observed surfaces: the mean feature of the cell's token voxels.
    Surface = 0,
    /// Frontier cells: the edge of the known floor. Its feature is zero.
    Frontier = 1,
}

/// The budget and the coarsest cell of the cut.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct LodConfig {
    /// Tokens per step (N).
    pub n: usize,
    /// The coarsest level: its cells are `token_size * 2^levels` on a side.
    pub levels: u8,
}

impl Default for LodConfig {
    fn default() -> Self {
        // 6.4 m cells at 0.1 m token voxels: a 50 m home is 64 of them.
        Self { n: 256, levels: 6 }
    }
}

/// One token of the cut: a cell and the kind of content it stands for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct LodToken {
    pub level: u8,
    /// The cell's index at its level, `floor(p / (token_size * 2^level))` in the world frame.
    pub key: [i32; 3],
    pub kind: TokenKind,
}

impl LodToken {
    /// The cell's side (m).
    pub fn side(&self, token_size: f32) -> f32 {
        token_size * (1u32 << self.level) as f32
    }

    /// The cell's centre in the world frame.
    pub fn center(&self, token_size: f32) -> [f32; 3] {
        let s = self.side(token_size);
        self.key.map(|k| (k as f32 + 0.5) * s)
    }

    /// Whether the floor-plane column of token voxel `key0` lies under this cell.
    pub fn covers_column(&self, key0: [i32; 2]) -> bool {
        (0..2).all(|a| key0[a] >> self.level == self.key[a])
    }
}

/// A step's tokens under the cut, in (level, key, kind) order, with `[tokens, D_f]` features.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LodTokens {
    pub tokens: Vec<LodToken>,
    pub features: Vec<f32>,
}

/// What one cell holds.
#[derive(Clone, Copy, Default)]
struct Content {
    surface: bool,
    frontier: bool,
}

impl Content {
    fn tokens(self) -> usize {
        usize::from(self.surface) + usize::from(self.frontier)
    }
}

/// A cell waiting to be split, most deserving first.
struct Split {
    priority: f32,
    level: u8,
    key: [i32; 3],
}

impl Ord for Split {
    fn cmp(&self, o: &Self) -> Ordering {
        self.priority
            .total_cmp(&o.priority)
            .then(self.level.cmp(&o.level))
            .then(o.key.cmp(&self.key))
    }
}

impl PartialOrd for Split {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}

impl PartialEq for Split {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o) == Ordering::Equal
    }
}

impl Eq for Split {}

/// The floor-plane distance from `p` to the cell `key` of side `s` (0 inside it).
fn distance_to_cell(p: [f32; 2], key: [i32; 3], s: f32) -> f32 {
    let gap = |a: usize| {
        let (lo, hi) = (key[a] as f32 * s, (key[a] + 1) as f32 * s);
        (lo - p[a]).max(p[a] - hi).max(0.0)
    };
    gap(0).hypot(gap(1))
}

/// The level-0 key of a point: its token voxel's index.
pub(crate) fn key0(p: [f32; 3], token_size: f32) -> [i32; 3] {
    p.map(|v| (v / token_size).floor() as i32)
}

/// The cut of one step, its token voxels and frontier cells, for a robot at `robot` (world
/// x, y).
pub fn lod_tokens(
    step: &StepTokens,
    robot: [f32; 2],
    token_size: f32,
    d_f: usize,
    config: &LodConfig,
) -> LodTokens {
    let top = config.levels;
    let mut cells: Vec<FxHashMap<[i32; 3], Content>> =
        vec![FxHashMap::default(); usize::from(top) + 1];
    let surfaces: Vec<[i32; 3]> = step.centers.iter().map(|&c| key0(c, token_size)).collect();
    let mark = |cells: &mut Vec<FxHashMap<[i32; 3], Content>>, k: [i32; 3], frontier: bool| {
        for (l, level) in cells.iter_mut().enumerate() {
            let c = level.entry(k.map(|v| v >> l)).or_default();
            if frontier {
                c.frontier = true;
            } else {
                c.surface = true;
            }
        }
    };
    for &k in &surfaces {
        mark(&mut cells, k, false);
    }
    for p in &step.frontier {
        mark(
            &mut cells,
            key0([p[0], p[1], 0.5 * token_size], token_size),
            true,
        );
    }

    let priority = |level: u8, key: [i32; 3]| {
        let s = token_size * (1u32 << level) as f32;
        s / (distance_to_cell(robot, key, s) + token_size)
    };
    let mut roots: Vec<([i32; 3], Content)> = cells[usize::from(top)]
        .iter()
        .map(|(k, c)| (*k, *c))
        .collect();
    let side = token_size * (1u32 << top) as f32;
    roots.sort_unstable_by(|a, b| {
        distance_to_cell(robot, a.0, side)
            .total_cmp(&distance_to_cell(robot, b.0, side))
            .then(a.0.cmp(&b.0))
    });
    let mut leaves: FxHashMap<(u8, [i32; 3]), Content> = FxHashMap::default();
    let mut used = 0usize;
    for (k, c) in roots {
        if used + c.tokens() > config.n {
            break;
        }
        used += c.tokens();
        leaves.insert((top, k), c);
    }
    let mut heap: BinaryHeap<Split> = leaves
        .keys()
        .filter(|(l, _)| *l > 0)
        .map(|&(level, key)| Split {
            priority: priority(level, key),
            level,
            key,
        })
        .collect();
    while let Some(Split { level, key, .. }) = heap.pop() {
        let below = level - 1;
        let children: Vec<([i32; 3], Content)> = (0..8)
            .map(|i| [0, 1, 2].map(|a| 2 * key[a] + (i >> a & 1)))
            .filter_map(|k| cells[usize::from(below)].get(&k).map(|c| (k, *c)))
            .collect();
        let parent = leaves[&(level, key)];
        let after = used - parent.tokens() + children.iter().map(|c| c.1.tokens()).sum::<usize>();
        if after > config.n {
            break;
        }
        used = after;
        leaves.remove(&(level, key));
        for (k, c) in children {
            leaves.insert((below, k), c);
            if below > 0 {
                heap.push(Split {
                    priority: priority(below, k),
                    level: below,
                    key: k,
                });
            }
        }
    }

    let mut tokens: Vec<LodToken> = leaves
        .iter()
        .flat_map(|(&(level, key), c)| {
            let kinds = [
                c.surface.then_some(TokenKind::Surface),
                c.frontier.then_some(TokenKind::Frontier),
            ];
            kinds
                .into_iter()
                .flatten()
                .map(move |kind| LodToken { level, key, kind })
        })
        .collect();
    tokens.sort_unstable();
    // Each token voxel's surface token, by its leaf; the voxels summed in key order, so that a
    // map gives the same features to the bit on every run.
    let index: FxHashMap<(u8, [i32; 3]), usize> = tokens
        .iter()
        .enumerate()
        .filter(|(_, t)| t.kind == TokenKind::Surface)
        .map(|(i, t)| ((t.level, t.key), i))
        .collect();
    let mut order: Vec<usize> = (0..surfaces.len()).collect();
    order.sort_unstable_by_key(|&i| surfaces[i]);
    let mut sums = vec![0.0f64; tokens.len() * d_f];
    let mut counts = vec![0u32; tokens.len()];
    for i in order {
        let k = surfaces[i];
        let Some(&t) = (0..=top).find_map(|l| index.get(&(l, k.map(|v| v >> l)))) else {
            continue;
        };
        counts[t] += 1;
        for (s, &f) in sums[t * d_f..(t + 1) * d_f]
            .iter_mut()
            .zip(&step.features[i * d_f..(i + 1) * d_f])
        {
            *s += f64::from(f);
        }
    }
    let features = sums
        .chunks(d_f.max(1))
        .zip(&counts)
        .flat_map(|(s, &n)| s.iter().map(move |v| (v / f64::from(n.max(1))) as f32))
        .collect();
    LodTokens { tokens, features }
}

/// How a version-2 sample's H history steps are filled.
#[derive(
    Clone,
    Copy,
    Debug,
    Default,
    PartialEq,
    Eq,
    serde::Serialize,
    serde::Deserialize,
    clap::ValueEnum,
)]
#[serde(rename_all = "kebab-case")]
pub enum HistoryLayout {
    /// Every step the cut of that step's map.
    #[default]
    Full,
    /// The newest step the cut of its map; the older ones their N nearest token voxels
    /// (version 1's tokens, as level-0 surface cells): the whole map once, and how the robot's
    /// surroundings changed.
    NowPlusLocal,
}

/// GLaM's version-2 map inputs from the last of H steps (oldest first; fewer than H when the
/// history is young), in the frame of a robot at `robot_to_world`: slot `h*N + i` is token i
/// of step h, every step cut around the robot's place now. Coords are the cells' centres in
/// token voxels of the robot frame.
#[allow(clippy::too_many_arguments)]
pub fn assemble_cut(
    steps: &[&StepTokens],
    h: usize,
    n: usize,
    levels: u8,
    layout: HistoryLayout,
    token_size: f32,
    d: usize,
    robot_to_world: &Isometry3<f32>,
) -> MapInputs {
    let mut out = MapInputs::padding(h * n, d, true);
    let world_to_robot = robot_to_world.inverse();
    let o = robot_to_world.translation.vector;
    let config = LodConfig { n, levels };
    let first = h - steps.len();
    for (s, step) in steps.iter().enumerate() {
        let base = (first + s) * n;
        let mut put = |slot: usize, coords: [i32; 3], cell: [u8; 2], feature: &[f32]| {
            let at = base + slot;
            out.coords[at] = coords;
            out.mask[at] = true;
            out.cells[at] = cell;
            out.features[at * d..(at + 1) * d].copy_from_slice(feature);
        };
        if layout == HistoryLayout::NowPlusLocal && s + 1 < steps.len() {
            let near = nearest_in_frame(
                &step.centers,
                &world_to_robot,
                token_size,
                n,
                |_| true,
                |_| true,
            );
            for (slot, &(t, c)) in near.iter().enumerate() {
                let cell = [0, TokenKind::Surface as u8];
                put(slot, c, cell, &step.features[t * d..(t + 1) * d]);
            }
            continue;
        }
        let cut = lod_tokens(step, [o.x, o.y], token_size, d, &config);
        for (slot, t) in cut.tokens.iter().enumerate() {
            let c = t.center(token_size);
            let p = world_to_robot * Point3::new(c[0], c[1], c[2]);
            let coords = [p.x, p.y, p.z].map(|v| (v / token_size).floor() as i32);
            put(
                slot,
                coords,
                [t.level, t.kind as u8],
                &cut.features[slot * d..(slot + 1) * d],
            );
        }
    }
    out
}

/// The floor-plane columns (level-0 x, y keys) that hold any content: the explored floor.
pub fn explored_columns(step: &StepTokens, token_size: f32) -> Vec<[i32; 2]> {
    let mut set: FxHashSet<[i32; 2]> = FxHashSet::default();
    for &c in &step.centers {
        let k = key0(c, token_size);
        set.insert([k[0], k[1]]);
    }
    for p in &step.frontier {
        set.insert([p[0], p[1]].map(|v| (v / token_size).floor() as i32));
    }
    let mut out: Vec<[i32; 2]> = set.into_iter().collect();
    out.sort_unstable();
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tensor::random::SplitMix;

    const TS: f32 = 0.1;
    const D: usize = 3;

    /// Distinct token voxels at random keys over `extent` token voxels in x and y (z 0..8),
    /// random features; and random frontier points.
    fn scene(seed: u64, voxels: usize, extent: i32, frontier: usize) -> StepTokens {
        let mut rng = SplitMix(seed);
        let mut keys = FxHashSet::default();
        while keys.len() < voxels {
            let mut at = |n: i32| rng.below((2 * n) as usize) as i32 - n;
            keys.insert([at(extent), at(extent), at(4)]);
        }
        let mut keys: Vec<[i32; 3]> = keys.into_iter().collect();
        keys.sort_unstable();
        let features = (0..keys.len() * D).map(|_| rng.uniform()).collect();
        let e = extent as f32 * TS;
        let frontier = (0..frontier)
            .map(|_| {
                let mut at = || ((rng.range(-e, e) / TS).floor() + 0.5) * TS;
                [at(), at()]
            })
            .collect();
        StepTokens {
            centers: keys
                .iter()
                .map(|k| k.map(|v| (v as f32 + 0.5) * TS))
                .collect(),
            features,
            frontier,
        }
    }

    /// Whether world point `p` lies inside the token's cell, by the cell's bounds in metres.
    fn inside(t: &LodToken, p: [f32; 3]) -> bool {
        let (c, h) = (t.center(TS), 0.5 * t.side(TS));
        (0..3).all(|a| p[a] >= c[a] - h && p[a] < c[a] + h)
    }

    #[test]
    fn a_budget_above_the_content_keeps_every_voxel_as_it_is() {
        let step = scene(1, 300, 20, 40);
        let cut = lod_tokens(
            &step,
            [0.3, -0.2],
            TS,
            D,
            &LodConfig {
                n: 10_000,
                levels: 5,
            },
        );
        let surface: Vec<&LodToken> = cut
            .tokens
            .iter()
            .filter(|t| t.kind == TokenKind::Surface)
            .collect();
        assert_eq!(surface.len(), step.centers.len());
        assert!(cut.tokens.iter().all(|t| t.level == 0));
        for (i, c) in step.centers.iter().enumerate() {
            let t = cut
                .tokens
                .iter()
                .position(|t| t.kind == TokenKind::Surface && inside(t, *c));
            let t = t.expect("every voxel has its token");
            assert_eq!(
                cut.features[t * D..(t + 1) * D],
                step.features[i * D..(i + 1) * D]
            );
        }
        let frontier = cut.tokens.iter().filter(|t| t.kind == TokenKind::Frontier);
        let mut cells: Vec<[i32; 2]> = step
            .frontier
            .iter()
            .map(|p| p.map(|v| (v / TS).floor() as i32))
            .collect();
        cells.sort_unstable();
        cells.dedup();
        assert_eq!(frontier.count(), cells.len());
    }

    #[test]
    fn the_tokens_partition_the_map_within_the_budget_each_the_mean_of_its_voxels() {
        for (seed, n) in [(2, 40), (3, 97), (4, 256)] {
            let step = scene(seed, 2_000, 60, 200);
            let cut = lod_tokens(&step, [1.1, 0.4], TS, D, &LodConfig { n, levels: 6 });
            assert!(
                cut.tokens.len() <= n,
                "{} tokens for N = {n}",
                cut.tokens.len()
            );
            for (t, token) in cut.tokens.iter().enumerate() {
                if token.kind == TokenKind::Frontier {
                    assert!(cut.features[t * D..(t + 1) * D].iter().all(|&f| f == 0.0));
                    continue;
                }
                let under: Vec<usize> = (0..step.centers.len())
                    .filter(|&i| inside(token, step.centers[i]))
                    .collect();
                assert!(!under.is_empty());
                for d in 0..D {
                    let mean = under
                        .iter()
                        .map(|&i| f64::from(step.features[i * D + d]))
                        .sum::<f64>()
                        / under.len() as f64;
                    assert!((f64::from(cut.features[t * D + d]) - mean).abs() < 1e-6);
                }
            }
            for c in &step.centers {
                let of = cut
                    .tokens
                    .iter()
                    .filter(|t| t.kind == TokenKind::Surface && inside(t, *c))
                    .count();
                assert_eq!(of, 1, "a voxel under {of} surface tokens (N = {n})");
            }
            for p in &step.frontier {
                let floor = [p[0], p[1], 0.5 * TS];
                let of = cut
                    .tokens
                    .iter()
                    .filter(|t| t.kind == TokenKind::Frontier && inside(t, floor))
                    .count();
                assert_eq!(
                    of, 1,
                    "a frontier cell under {of} frontier tokens (N = {n})"
                );
            }
        }
    }

    #[test]
    fn fine_cells_under_the_robot_and_coarse_ones_far_away() {
        // A floor of 20 x 20 m, one layer of token voxels.
        let centers: Vec<[f32; 3]> = (0..200)
            .flat_map(|x| {
                (0..200).map(move |y| [(x as f32 + 0.5) * TS, (y as f32 + 0.5) * TS, 0.05])
            })
            .collect();
        let step = StepTokens {
            features: vec![1.0; centers.len() * D],
            centers,
            frontier: vec![],
        };
        let robot = [5.05, 5.05];
        let cut = lod_tokens(&step, robot, TS, D, &LodConfig { n: 256, levels: 6 });
        let at = |p: [f32; 2]| {
            cut.tokens
                .iter()
                .find(|t| inside(t, [p[0], p[1], 0.05]))
                .map(|t| t.level)
                .unwrap_or_else(|| panic!("{p:?} under no token: {:?}", &cut.tokens[..8]))
        };
        assert_eq!(at(robot), 0);
        assert!(
            at([19.95, 19.95]) >= 4,
            "the far corner at level {}",
            at([19.95, 19.95])
        );
        // The robot's quadrant of the 12.8 m root is finer than the rest.
        assert!(at([5.65, 5.65]) < at([12.05, 12.05]));
    }

    #[test]
    fn only_the_nearest_coarsest_cells_when_they_alone_exceed_the_budget() {
        let step = scene(5, 3_000, 400, 0);
        let roots: FxHashSet<[i32; 3]> = step
            .centers
            .iter()
            .map(|&c| key0(c, TS).map(|v| v >> 3))
            .collect();
        let n = roots.len() / 2;
        let robot = [0.0, 0.0];
        let cut = lod_tokens(&step, robot, TS, D, &LodConfig { n, levels: 3 });
        assert_eq!(cut.tokens.len(), n);
        // A kept root may be split where that adds no token (its content in one child).
        let kept: FxHashSet<[i32; 3]> = cut
            .tokens
            .iter()
            .map(|t| t.key.map(|v| v >> (3 - t.level)))
            .collect();
        assert_eq!(kept.len(), n);
        let far = kept
            .iter()
            .map(|&k| distance_to_cell(robot, k, 0.8))
            .fold(0.0, f32::max);
        let dropped = roots
            .difference(&kept)
            .map(|&k| distance_to_cell(robot, k, 0.8))
            .fold(f32::INFINITY, f32::min);
        assert!(far <= dropped);
    }

    #[test]
    fn a_sample_holds_each_steps_cut_or_its_nearest_voxels_at_robot_frame_coords() {
        let (old, new) = (scene(6, 400, 30, 30), scene(7, 500, 30, 30));
        let (x, y) = (1.0f32, 2.0f32);
        let robot = Isometry3::translation(x, y, 0.0);
        let (h, n) = (3, 40);
        let steps = [&old, &new];
        let full = assemble_cut(&steps, h, n, 4, HistoryLayout::Full, TS, D, &robot);
        // Step 0 of H = 3 is not recorded yet: padding.
        assert!(full.mask[..n].iter().all(|m| !m));
        for (s, step) in steps.iter().enumerate() {
            let cut = lod_tokens(step, [x, y], TS, D, &LodConfig { n, levels: 4 });
            let base = (s + 1) * n;
            assert_eq!(
                full.mask[base..base + n].iter().filter(|m| **m).count(),
                cut.tokens.len()
            );
            for (i, t) in cut.tokens.iter().enumerate() {
                let c = t.center(TS);
                let want = [c[0] - x, c[1] - y, c[2]].map(|v| (v / TS).floor() as i32);
                assert_eq!(full.coords[base + i], want);
                assert_eq!(full.cells[base + i], [t.level, t.kind as u8]);
                assert_eq!(
                    full.features[(base + i) * D..(base + i + 1) * D],
                    cut.features[i * D..(i + 1) * D]
                );
            }
        }
        let local = assemble_cut(&steps, h, n, 4, HistoryLayout::NowPlusLocal, TS, D, &robot);
        let v1 = super::super::assemble(&steps, h, n, TS, D, &robot);
        let older = n..2 * n;
        assert_eq!(local.coords[older.clone()], v1.coords[older.clone()]);
        assert_eq!(local.mask[older.clone()], v1.mask[older.clone()]);
        assert_eq!(
            local.features[n * D..2 * n * D],
            v1.features[n * D..2 * n * D]
        );
        assert!(local.cells[older].iter().all(|c| *c == [0, 0]));
        assert_eq!(local.coords[2 * n..], full.coords[2 * n..]);
        assert_eq!(local.cells[2 * n..], full.cells[2 * n..]);
    }
}
