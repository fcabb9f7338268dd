//! A goal in a scene: its success places (free cells within [`SUCCESS_DISTANCE`] of an
//! instance, from which it is in sight) and every cell's geodesic distance to them.

use super::grid::NavGrid;
use super::scene::Scene;

/// How near a goal instance a success place is (m).
pub const SUCCESS_DISTANCE: f32 = 1.0;

/// A goal in a scene: its success cells and the geodesic distance of every cell to them.
#[derive(Clone, Debug)]
pub struct GoalMap {
    pub success: Vec<bool>,
    pub distance: Vec<f32>,
}

/// Whether instance `id` is in sight from the eye at (x, y, eye height): a ray to its centre,
/// its top or a point near one of its footprint's corners meets it first.
pub fn sees(scene: &Scene, eye: [f32; 3], id: u32) -> bool {
    let Some(o) = scene.object(id) else {
        return false;
    };
    o.bounds.sight_points().iter().any(|t| {
        let d = [t[0] - eye[0], t[1] - eye[1], t[2] - eye[2]];
        scene.cast(eye, d, 1.5).is_some_and(|h| h.id == id)
    })
}

impl GoalMap {
    pub fn new(scene: &Scene, grid: &NavGrid, instances: &[u32], eye_height: f32) -> Self {
        let mut success = vec![false; grid.w * grid.h];
        for &id in instances {
            let Some(o) = scene.object(id) else { continue };
            let b = &o.bounds;
            let r = SUCCESS_DISTANCE;
            let (Some(lo), Some(hi)) = (
                grid.cell((b.min[0] - r).max(0.0), (b.min[1] - r).max(0.0)),
                grid.cell(
                    (b.max[0] + r).min(scene.size[0] - 1e-3),
                    (b.max[1] + r).min(scene.size[1] - 1e-3),
                ),
            ) else {
                continue;
            };
            for y in lo / grid.w..=hi / grid.w {
                for x in lo % grid.w..=hi % grid.w {
                    let c = y * grid.w + x;
                    let p = grid.centre(c);
                    if grid.free[c]
                        && !success[c]
                        && b.distance_2d(p[0], p[1]) <= r
                        && sees(scene, [p[0], p[1], eye_height], id)
                    {
                        success[c] = true;
                    }
                }
            }
        }
        let sources: Vec<usize> = (0..success.len()).filter(|&c| success[c]).collect();
        let distance = grid.distances(&sources);
        Self { success, distance }
    }

    /// Geodesic distance (m) from (x, y) to the nearest success place.
    pub fn distance_at(&self, grid: &NavGrid, x: f32, y: f32) -> f32 {
        grid.cell(x, y).map_or(f32::INFINITY, |c| self.distance[c])
    }

    /// Geodesic distance (m) from a point the agent's own map chose (a frontier at the edge of
    /// what it has seen, often on a cell this grid counts as blocked, a wall's margin): from
    /// the free cell within 0.3 m of it that is nearest the goal, plus the way to that cell.
    pub fn distance_near(&self, grid: &NavGrid, p: [f32; 2]) -> f32 {
        let steps = (-6..=6).map(|i| i as f32 * 0.05);
        steps
            .clone()
            .flat_map(|dx| steps.clone().map(move |dy| (dx, dy)))
            .filter(|(dx, dy)| dx.hypot(*dy) <= 0.3)
            .map(|(dx, dy)| self.distance_at(grid, p[0] + dx, p[1] + dy) + dx.hypot(dy))
            .fold(f32::INFINITY, f32::min)
    }
}
