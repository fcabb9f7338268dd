//! The planning grid: the voxel memory projected to the floor plane. A column is occupied when a
//! voxel between `min_height` and `max_height` (the robot's body) is occupied, free when its
//! floor was seen or its body-height voxels were seen through, unknown otherwise. Blocked cells
//! are the occupied ones inflated by the robot radius, plus cells marked blocked after a
//! collision.

use crate::memory::{Occupancy, VoxelMap};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Cell {
    Unknown,
    Free,
    Occupied,
}

/// The grid's geometry: its cell, and the robot's body, which decides what blocks a cell.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct GridConfig {
    /// Metres per cell side; the memory's voxels are projected onto cells of this size, so it
    /// may be coarser than a voxel.
    pub cell: f32,
    /// The robot's body height band (m): an occupied voxel in it blocks its cell.
    pub body: [f32; 2],
    /// The robot's radius (m): obstacles are inflated by it.
    pub radius: f32,
}

impl Default for GridConfig {
    fn default() -> Self {
        Self {
            cell: 0.1,
            body: [0.1, 1.5],
            radius: 0.18,
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct PlanGrid {
    /// World position of cell (0, 0)'s corner.
    pub origin: [f32; 2],
    pub cell: f32,
    pub w: usize,
    pub h: usize,
    pub cells: Vec<Cell>,
    /// Per cell, metres to the nearest occupied cell (capped at `4 * radius`).
    pub clearance: Vec<f32>,
    pub radius: f32,
    /// Per cell, whether the robot stood there: passable unless occupied, whatever the
    /// clearance. The map's voxels put an obstacle up to a voxel nearer than it is, and the
    /// inflation could close a narrow way the robot came in by, leaving it nothing to plan to.
    pub walked: Vec<bool>,
}

impl PlanGrid {
    /// A grid of given cells (for tests and other sources of occupancy).
    pub fn from_cells(
        origin: [f32; 2],
        cell: f32,
        w: usize,
        h: usize,
        cells: Vec<Cell>,
        radius: f32,
    ) -> Self {
        let mut g = Self {
            origin,
            cell,
            w,
            h,
            walked: vec![false; cells.len()],
            cells,
            clearance: vec![],
            radius,
        };
        g.update_clearance();
        g
    }

    /// The memory's voxels projected over the box `lo..hi` (world x, y) onto `config`'s cells;
    /// `visited` are places the robot stood on, free whatever the voxels say.
    pub fn from_voxels(
        map: &VoxelMap,
        lo: [f32; 2],
        hi: [f32; 2],
        config: &GridConfig,
        visited: &[[f32; 2]],
    ) -> Self {
        let GridConfig { cell, body, radius } = *config;
        let vs = map.voxel_size;
        let (w, h) = (
            ((hi[0] - lo[0]) / cell).ceil().max(1.0) as usize,
            ((hi[1] - lo[1]) / cell).ceil().max(1.0) as usize,
        );
        let mut cells = vec![Cell::Unknown; w * h];
        let (zb0, zb1) = ((body[0] / vs).floor() as i32, (body[1] / vs).floor() as i32);
        for (k, _) in map.iter_unordered() {
            let x = ((k[0] as f32 + 0.5) * vs - lo[0]) / cell;
            let y = ((k[1] as f32 + 0.5) * vs - lo[1]) / cell;
            if x < 0.0 || y < 0.0 || x as usize >= w || y as usize >= h {
                continue;
            }
            let c = &mut cells[y as usize * w + x as usize];
            let occ = map.occupancy(*k);
            if (zb0..=zb1).contains(&k[2]) {
                match occ {
                    Occupancy::Occupied => *c = Cell::Occupied,
                    Occupancy::Free if *c == Cell::Unknown => *c = Cell::Free,
                    _ => {}
                }
            } else if k[2] < zb0 && occ == Occupancy::Occupied && *c == Cell::Unknown {
                *c = Cell::Free;
            }
        }
        let mut g = Self {
            origin: lo,
            cell,
            w,
            h,
            walked: vec![false; cells.len()],
            cells,
            clearance: vec![],
            radius,
        };
        for p in visited {
            if let Some(i) = g.index(*p) {
                g.cells[i] = Cell::Free;
                g.walked[i] = true;
            }
        }
        g.update_clearance();
        g
    }

    /// [`Self::from_voxels`] over the box of the memory's voxels and the places the robot
    /// stood on, with a metre's margin.
    pub fn around(map: &VoxelMap, config: &GridConfig, visited: &[[f32; 2]]) -> Self {
        let mut lo = [f32::INFINITY; 2];
        let mut hi = [f32::NEG_INFINITY; 2];
        let vs = map.voxel_size;
        for (k, _) in map.iter_unordered() {
            for a in 0..2 {
                lo[a] = lo[a].min(k[a] as f32 * vs);
                hi[a] = hi[a].max((k[a] + 1) as f32 * vs);
            }
        }
        for p in visited {
            for a in 0..2 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
        let (lo, hi) = ([lo[0] - 1.0, lo[1] - 1.0], [hi[0] + 1.0, hi[1] + 1.0]);
        Self::from_voxels(map, lo, hi, config, visited)
    }

    pub fn index(&self, p: [f32; 2]) -> Option<usize> {
        let x = ((p[0] - self.origin[0]) / self.cell).floor();
        let y = ((p[1] - self.origin[1]) / self.cell).floor();
        (x >= 0.0 && y >= 0.0 && (x as usize) < self.w && (y as usize) < self.h)
            .then(|| y as usize * self.w + x as usize)
    }

    pub fn centre(&self, i: usize) -> [f32; 2] {
        [
            self.origin[0] + ((i % self.w) as f32 + 0.5) * self.cell,
            self.origin[1] + ((i / self.w) as f32 + 0.5) * self.cell,
        ]
    }

    /// Whether the robot's centre may be in cell `i`: not within the radius of an obstacle, or
    /// where the robot stood.
    pub fn passable(&self, i: usize) -> bool {
        self.cells[i] != Cell::Occupied && (self.clearance[i] > self.radius || self.walked[i])
    }

    /// The part of `path` (cell centres from the robot at `from`) the robot can step straight
    /// at: up to the first point, beyond the first one `near` or farther, whose straight line
    /// from `from` crosses a cell that is not passable. Only points up to `reach` away are
    /// looked at. Stepping at a point further along cuts the corner the path goes round, through
    /// the margin the inflation keeps from the obstacle.
    pub fn in_line<'a>(
        &self,
        from: [f32; 2],
        path: &'a [[f32; 2]],
        near: f32,
        reach: f32,
    ) -> &'a [[f32; 2]] {
        let d = |p: &[f32; 2]| (p[0] - from[0]).hypot(p[1] - from[1]);
        let mut stepped = false;
        for (k, p) in path.iter().enumerate() {
            if d(p) < near {
                continue;
            }
            // The first point beyond `near` stays, so that the robot can move at all.
            if stepped && !self.line_passable(from, *p) {
                return &path[..k];
            }
            stepped = true;
            if d(p) >= reach {
                break;
            }
        }
        path
    }

    /// Whether every cell the straight line from `a` to `b` passes, beyond the cell of `a`, is
    /// passable.
    fn line_passable(&self, a: [f32; 2], b: [f32; 2]) -> bool {
        let n = ((b[0] - a[0]).hypot(b[1] - a[1]) / (0.5 * self.cell)).ceil() as usize;
        let start = self.index(a);
        (1..=n).all(|j| {
            let t = j as f32 / n as f32;
            let p = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
            self.index(p)
                .is_some_and(|i| Some(i) == start || self.passable(i))
        })
    }

    /// Marks the cells at `points` occupied (collisions there) and updates the clearances.
    pub fn block(&mut self, points: &[[f32; 2]]) {
        let mut changed = false;
        for &p in points {
            if let Some(i) = self.index(p) {
                self.cells[i] = Cell::Occupied;
                changed = true;
            }
        }
        if changed {
            self.update_clearance();
        }
    }

    /// Distances to the nearest occupied cell, by a two-pass chamfer transform (3-4 weights,
    /// within 8% of Euclidean), capped at 4 radii.
    fn update_clearance(&mut self) {
        let cap = 4.0 * self.radius.max(self.cell);
        let (w, h) = (self.w, self.h);
        let mut d: Vec<f32> = self
            .cells
            .iter()
            .map(|c| if *c == Cell::Occupied { 0.0 } else { cap })
            .collect();
        let (a, b) = (self.cell, self.cell * std::f32::consts::SQRT_2);
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                let mut v = d[i];
                if x > 0 {
                    v = v.min(d[i - 1] + a);
                }
                if y > 0 {
                    v = v.min(d[i - w] + a);
                    if x > 0 {
                        v = v.min(d[i - w - 1] + b);
                    }
                    if x + 1 < w {
                        v = v.min(d[i - w + 1] + b);
                    }
                }
                d[i] = v;
            }
        }
        for y in (0..h).rev() {
            for x in (0..w).rev() {
                let i = y * w + x;
                let mut v = d[i];
                if x + 1 < w {
                    v = v.min(d[i + 1] + a);
                }
                if y + 1 < h {
                    v = v.min(d[i + w] + a);
                    if x + 1 < w {
                        v = v.min(d[i + w + 1] + b);
                    }
                    if x > 0 {
                        v = v.min(d[i + w - 1] + b);
                    }
                }
                d[i] = v;
            }
        }
        self.clearance = d;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 3 m square of 0.1 m cells with a block filling x in [1, 3], y in [0, 0.9].
    fn corner() -> PlanGrid {
        let (w, h) = (30, 30);
        let cells = (0..w * h)
            .map(|i| {
                if i % w >= 10 && i / w < 9 {
                    Cell::Occupied
                } else {
                    Cell::Free
                }
            })
            .collect();
        PlanGrid::from_cells([0.0; 2], 0.1, w, h, cells, 0.18)
    }

    /// Distance from segment a-b to the block x in [1, 3], y in [0, 0.9], by dense sampling.
    fn to_block(a: [f32; 2], b: [f32; 2]) -> f32 {
        (0..=1000)
            .map(|j| {
                let t = j as f32 / 1000.0;
                let p = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
                let dx = (1.0 - p[0]).max(0.0);
                let dy = (p[1] - 0.9).max(0.0);
                dx.hypot(dy)
            })
            .fold(f32::INFINITY, f32::min)
    }

    #[test]
    fn a_path_round_a_corner_is_clipped_where_the_straight_line_would_cut_it() {
        let g = corner();
        // West along y = 1.25, above the block, then south beside its west face (x = 0.75).
        let start = [1.55, 1.25];
        let mut path: Vec<[f32; 2]> = (0..8).map(|i| [1.45 - 0.1 * i as f32, 1.25]).collect();
        path.extend((1..8).map(|i| [0.75, 1.25 - 0.1 * i as f32]));
        let kept = g.in_line(start, &path, 0.125, 2.0);
        assert!(kept.len() < path.len(), "the corner was cut: {kept:?}");
        // At the cells' resolution: a line is judged by the cells it crosses, each by its
        // centre's clearance, half a cell's diagonal from the line at most.
        let margin = g.radius - 0.1 * std::f32::consts::FRAC_1_SQRT_2;
        for p in kept {
            assert!(to_block(start, *p) >= margin, "{p:?} cuts the corner");
        }
        // The next point's line comes within the radius and a cell's diagonal of the block
        // (the inflation's margin, at the cells' resolution): the clip is where the corner
        // starts to be cut, not before.
        let next = path[kept.len()];
        assert!(to_block(start, next) < g.radius + 0.1 * std::f32::consts::SQRT_2);
        // Nothing in the way: the whole path.
        let open = [2.5, 2.5];
        let straight: Vec<[f32; 2]> = (1..15).map(|i| [2.5 - 0.1 * i as f32, 2.5]).collect();
        assert_eq!(g.in_line(open, &straight, 0.125, 2.0).len(), straight.len());
    }
}
