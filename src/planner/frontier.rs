//! Frontiers: free cells next to unknown ones, grouped into clusters (8-connected), each with
//! its size and the member cell nearest its centroid (a place the robot can be sent to).

use crate::memory::VoxelMap;

use super::{Cell, GridConfig, PlanGrid};

#[derive(Clone, Debug, PartialEq)]
pub struct Frontier {
    pub cells: Vec<usize>,
    /// The mean of the cells' centres.
    pub centroid: [f32; 2],
    /// The member cell nearest the centroid, passable where one is.
    pub target: [f32; 2],
}

/// The frontier clusters of `g` with at least `min_cells` cells.
pub fn frontiers(g: &PlanGrid, min_cells: usize) -> Vec<Frontier> {
    let (w, h) = (g.w as i64, g.h as i64);
    let at = |x: i64, y: i64| (x >= 0 && y >= 0 && x < w && y < h).then(|| (y * w + x) as usize);
    let is_frontier = |i: usize| {
        let (x, y) = ((i % g.w) as i64, (i / g.w) as i64);
        g.cells[i] == Cell::Free
            && [(1, 0), (-1, 0), (0, 1), (0, -1)]
                .iter()
                .any(|&(dx, dy)| at(x + dx, y + dy).is_some_and(|n| g.cells[n] == Cell::Unknown))
    };
    let mut seen = vec![false; g.w * g.h];
    let mut out = vec![];
    for start in 0..g.w * g.h {
        if seen[start] || !is_frontier(start) {
            continue;
        }
        let mut cluster = vec![];
        let mut stack = vec![start];
        seen[start] = true;
        while let Some(c) = stack.pop() {
            cluster.push(c);
            let (x, y) = ((c % g.w) as i64, (c / g.w) as i64);
            for dy in -1..=1 {
                for dx in -1..=1 {
                    if let Some(n) = at(x + dx, y + dy) {
                        if !seen[n] && is_frontier(n) {
                            seen[n] = true;
                            stack.push(n);
                        }
                    }
                }
            }
        }
        if cluster.len() < min_cells {
            continue;
        }
        cluster.sort_unstable();
        let n = cluster.len() as f32;
        let centroid = cluster.iter().fold([0.0f32; 2], |a, &c| {
            let p = g.centre(c);
            [a[0] + p[0] / n, a[1] + p[1] / n]
        });
        let d = |c: usize| {
            let p = g.centre(c);
            (p[0] - centroid[0]).hypot(p[1] - centroid[1]) + if g.passable(c) { 0.0 } else { 1e3 }
        };
        let best = *cluster
            .iter()
            .min_by(|&&a, &&b| d(a).total_cmp(&d(b)))
            .expect("a cluster has cells");
        out.push(Frontier {
            target: g.centre(best),
            centroid,
            cells: cluster,
        });
    }
    out
}

/// The frontier of a memory as an agent's grid has it (without the blocks its collisions
/// leave: they mark cells occupied from the robot's bumps, which a recording's reader cannot
/// know, so training and use would see different frontiers).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MapFrontier {
    /// The clusters' cells' centres (world x, y).
    pub cells: Vec<[f32; 2]>,
    /// The clusters' targets, in the order of [`frontiers`].
    pub targets: Vec<[f32; 2]>,
}

/// [`frontiers`] of the grid over `map`, the robot having stood on `visited`.
pub fn map_frontier(
    map: &VoxelMap,
    visited: &[[f32; 2]],
    grid: &GridConfig,
    min_cells: usize,
) -> MapFrontier {
    let g = PlanGrid::around(map, grid, visited);
    let found = frontiers(&g, min_cells);
    MapFrontier {
        cells: found
            .iter()
            .flat_map(|f| f.cells.iter().map(|&c| g.centre(c)))
            .collect(),
        targets: found.iter().map(|f| f.target).collect(),
    }
}
