//! A* over the planning grid, 8-connected, with an octile-distance heuristic (admissible, so the
//! path is shortest for its cost). The cost of a step is its length, times more near walls
//! (`wall_weight` over the band from the radius to twice it), times more through unknown
//! cells (`unknown_weight`, planning optimistically through what was not seen).

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use super::{Cell, GlobalPlanner, PlanGrid};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AStar {
    pub wall_weight: f32,
    pub unknown_weight: f32,
}

impl Default for AStar {
    fn default() -> Self {
        Self {
            wall_weight: 2.0,
            unknown_weight: 1.5,
        }
    }
}

impl AStar {
    fn cost(&self, g: &PlanGrid, i: usize) -> f32 {
        let near = ((2.0 * g.radius - g.clearance[i]) / g.radius.max(1e-6)).clamp(0.0, 1.0);
        let unknown = if g.cells[i] == Cell::Unknown {
            self.unknown_weight
        } else {
            1.0
        };
        (1.0 + self.wall_weight * near) * unknown
    }
}

impl GlobalPlanner for AStar {
    fn plan(&self, g: &PlanGrid, from: [f32; 2], to: [f32; 2]) -> Option<Vec<[f32; 2]>> {
        let (s, t) = (g.index(from)?, g.index(to)?);
        if !g.passable(t) {
            return None;
        }
        let (w, h) = (g.w as i64, g.h as i64);
        let (tx, ty) = ((t % g.w) as i64, (t / g.w) as i64);
        let heuristic = |i: usize| {
            let (dx, dy) = (((i % g.w) as i64 - tx).abs(), ((i / g.w) as i64 - ty).abs());
            let (lo, hi) = (dx.min(dy) as f32, dx.max(dy) as f32);
            g.cell * (hi - lo + lo * std::f32::consts::SQRT_2)
        };
        let mut dist = vec![f32::INFINITY; g.w * g.h];
        let mut prev = vec![usize::MAX; g.w * g.h];
        let mut heap = BinaryHeap::new();
        dist[s] = 0.0;
        heap.push(Reverse((heuristic(s).to_bits(), s)));
        while let Some(Reverse((_, c))) = heap.pop() {
            if c == t {
                let mut path = vec![g.centre(t)];
                let mut at = t;
                while at != s {
                    at = prev[at];
                    path.push(g.centre(at));
                }
                path.reverse();
                return Some(path);
            }
            let (x, y) = ((c % g.w) as i64, (c / g.w) as i64);
            for (dx, dy) in [
                (1, 0),
                (-1, 0),
                (0, 1),
                (0, -1),
                (1, 1),
                (1, -1),
                (-1, 1),
                (-1, -1),
            ] {
                let (nx, ny) = (x + dx, y + dy);
                if nx < 0 || ny < 0 || nx >= w || ny >= h {
                    continue;
                }
                let n = (ny * w + nx) as usize;
                // The start may be in an inflated cell (the robot got close); leave it freely.
                if !g.passable(n) {
                    continue;
                }
                if dx != 0
                    && dy != 0
                    && (!g.passable((y * w + nx) as usize) || !g.passable((ny * w + x) as usize))
                {
                    continue;
                }
                let len = if dx != 0 && dy != 0 {
                    std::f32::consts::SQRT_2
                } else {
                    1.0
                } * g.cell;
                let nd = dist[c] + len * self.cost(g, n);
                if nd < dist[n] {
                    dist[n] = nd;
                    prev[n] = c;
                    heap.push(Reverse(((nd + heuristic(n)).to_bits(), n)));
                }
            }
        }
        None
    }
}
