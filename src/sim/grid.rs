//! The navigation grid of a scene: 5 cm cells, blocked where the agent's disc (radius 0.18 m)
//! would touch a wall or an object, and geodesic distances over it: Dijkstra over 32 moves
//! (every direction (dx, dy) with |dx|, |dy| <= 3), whose paths are within 1.3% of the
//! straight line (1 / cos(9.2 degrees), half the widest angle between two moves).

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use super::Scene;

pub const CELL: f32 = 0.05;
pub const AGENT_RADIUS: f32 = 0.18;

#[derive(Clone, Debug, PartialEq)]
pub struct NavGrid {
    pub w: usize,
    pub h: usize,
    /// Per cell, whether the agent's centre may be there.
    pub free: Vec<bool>,
}

/// The 32 moves of at most 3 cells a side that no shorter move repeats, each with its length in
/// cells and the cells its segment passes through (which must be free too).
struct Move {
    dx: i64,
    dy: i64,
    length: f32,
    passes: Vec<(i64, i64)>,
}

fn moves() -> &'static [Move] {
    static MOVES: std::sync::OnceLock<Vec<Move>> = std::sync::OnceLock::new();
    MOVES.get_or_init(|| {
        let gcd = |a: i64, b: i64| {
            (1..=a.max(b))
                .rev()
                .find(|g| a % g == 0 && b % g == 0)
                .unwrap_or(1)
        };
        let mut out = vec![];
        for dy in -3i64..=3 {
            for dx in -3i64..=3 {
                if (dx, dy) == (0, 0) || gcd(dx.abs(), dy.abs()) != 1 {
                    continue;
                }
                // Cells the centre-to-centre segment touches, sampled finely, ends excluded.
                let mut passes = vec![];
                for k in 1..64 {
                    let t = k as f32 / 64.0;
                    for (ex, ey) in [(0.02, 0.02), (-0.02, 0.02), (0.02, -0.02), (-0.02, -0.02)] {
                        let c = (
                            (0.5 + ex + t * dx as f32).floor() as i64,
                            (0.5 + ey + t * dy as f32).floor() as i64,
                        );
                        if c != (0, 0) && c != (dx, dy) && !passes.contains(&c) {
                            passes.push(c);
                        }
                    }
                }
                out.push(Move {
                    dx,
                    dy,
                    length: ((dx * dx + dy * dy) as f32).sqrt(),
                    passes,
                });
            }
        }
        out
    })
}

impl NavGrid {
    pub fn new(scene: &Scene) -> Self {
        let (w, h) = (
            (scene.size[0] / CELL).ceil() as usize,
            (scene.size[1] / CELL).ceil() as usize,
        );
        let mut free = vec![true; w * h];
        let solids = scene
            .walls
            .iter()
            .chain(scene.objects.iter().map(|o| &o.bounds));
        for b in solids {
            let lo = |v: f32| ((v - AGENT_RADIUS) / CELL).floor().max(0.0) as usize;
            let hi =
                |v: f32, n: usize| (((v + AGENT_RADIUS) / CELL).ceil().max(0.0) as usize).min(n);
            for y in lo(b.min[1])..hi(b.max[1], h) {
                for x in lo(b.min[0])..hi(b.max[0], w) {
                    let (cx, cy) = ((x as f32 + 0.5) * CELL, (y as f32 + 0.5) * CELL);
                    if b.distance_2d(cx, cy) < AGENT_RADIUS {
                        free[y * w + x] = false;
                    }
                }
            }
        }
        Self { w, h, free }
    }

    /// The cell of a point, if it is on the grid.
    pub fn cell(&self, x: f32, y: f32) -> Option<usize> {
        let (cx, cy) = ((x / CELL).floor(), (y / CELL).floor());
        (cx >= 0.0 && cy >= 0.0 && (cx as usize) < self.w && (cy as usize) < self.h)
            .then(|| cy as usize * self.w + cx as usize)
    }

    pub fn centre(&self, cell: usize) -> [f32; 2] {
        [
            ((cell % self.w) as f32 + 0.5) * CELL,
            ((cell / self.w) as f32 + 0.5) * CELL,
        ]
    }

    /// Whether the agent's centre may stand at (x, y).
    pub fn is_free(&self, x: f32, y: f32) -> bool {
        self.cell(x, y).is_some_and(|c| self.free[c])
    }

    /// The free neighbours of `cell` with the length of the step; a long move needs the cells
    /// it passes free too.
    pub fn neighbours(&self, cell: usize) -> impl Iterator<Item = (usize, f32)> + '_ {
        let (x, y) = ((cell % self.w) as i64, (cell / self.w) as i64);
        let ok = move |dx: i64, dy: i64| {
            let (nx, ny) = (x + dx, y + dy);
            (nx >= 0 && ny >= 0 && nx < self.w as i64 && ny < self.h as i64)
                .then(|| ny as usize * self.w + nx as usize)
                .filter(|&c| self.free[c])
        };
        moves().iter().filter_map(move |m| {
            let c = ok(m.dx, m.dy)?;
            m.passes
                .iter()
                .all(|&(px, py)| ok(px, py).is_some())
                .then_some((c, m.length * CELL))
        })
    }

    /// Geodesic distance (m) from the nearest of `sources` to every cell; infinite where none
    /// can be reached.
    pub fn distances(&self, sources: &[usize]) -> Vec<f32> {
        let mut dist = vec![f32::INFINITY; self.w * self.h];
        let mut heap = BinaryHeap::new();
        for &s in sources.iter().filter(|&&s| self.free[s]) {
            dist[s] = 0.0;
            heap.push(Reverse((0u32, s)));
        }
        // Non-negative f32 order as their bit patterns do.
        while let Some(Reverse((d, c))) = heap.pop() {
            let d = f32::from_bits(d);
            if d > dist[c] {
                continue;
            }
            for (n, step) in self.neighbours(c) {
                let nd = d + step;
                if nd < dist[n] {
                    dist[n] = nd;
                    heap.push(Reverse((nd.to_bits(), n)));
                }
            }
        }
        dist
    }
}
