//! Where to go when no frontier is left and the goal is not verified: the space seen only from
//! afar, least recently observed first. A goal seen from afar is often missed (a detector's
//! recall falls with distance), so going closer is what can still find it.

use crate::memory::Memory;
use crate::planner::PlanGrid;

/// A passable cell about `far` metres or more from every place the robot stood on, whose column the
/// memory observed least recently (nearest the robot among equals); None when there is none
/// left outside `excluded` (0.5 m around each).
pub fn least_recently_observed(
    grid: &PlanGrid,
    memory: &Memory,
    visited: &[[f32; 2]],
    excluded: &[[f32; 2]],
    from: [f32; 2],
    far: f32,
) -> Option<[f32; 2]> {
    let mut last = vec![0u64; grid.w * grid.h];
    let vs = memory.voxels.voxel_size;
    for (k, v) in memory.voxels.iter_unordered() {
        let c = [(k[0] as f32 + 0.5) * vs, (k[1] as f32 + 0.5) * vs];
        if let Some(i) = grid.index(c) {
            last[i] = last[i].max(v.last_seen);
        }
    }
    // The robot's track thinned to one point per half metre: the distance test is per cell.
    let mut stood: Vec<[f32; 2]> = vec![];
    for p in visited {
        if stood.iter().all(|q| (q[0] - p[0]).hypot(q[1] - p[1]) > 0.5) {
            stood.push(*p);
        }
    }
    let away = |p: [f32; 2], d: f32, from: &[[f32; 2]]| {
        from.iter().all(|q| (q[0] - p[0]).hypot(q[1] - p[1]) >= d)
    };
    (0..grid.w * grid.h)
        .filter(|&i| grid.passable(i) && last[i] > 0)
        .map(|i| (i, grid.centre(i)))
        .filter(|&(_, p)| away(p, far, &stood) && away(p, 0.5, excluded))
        .min_by(|a, b| {
            let d = |p: [f32; 2]| (p[0] - from[0]).hypot(p[1] - from[1]);
            last[a.0].cmp(&last[b.0]).then(d(a.1).total_cmp(&d(b.1)))
        })
        .map(|(_, p)| p)
}
