//! The planner parts against closed forms: A* lengths on small grids, inflation, frontiers on
//! scripted maps, and the controller in the simulator (reaching a goal, recovering from a
//! collision the map did not predict).

use glam_engine::memory::VoxelMap;
use glam_engine::perception::Cloud;
use glam_engine::planner::{
    frontiers, AStar, Cell, Controller, GlobalPlanner, GridConfig, PathFollower, PlanGrid,
};
use glam_engine::robot::Environment;
use glam_engine::sim::{Box3, Episode, Homes, Scene, SimConfig, Simulator, Split};

fn length(path: &[[f32; 2]]) -> f32 {
    path.windows(2)
        .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
        .sum()
}

fn free_grid(w: usize, h: usize) -> Vec<Cell> {
    vec![Cell::Free; w * h]
}

#[test]
fn a_star_is_optimal_on_closed_form_grids() {
    // 1 m cells, a radius too small to matter: the octile distance, 10 across and 4 up.
    let g = PlanGrid::from_cells([0.0; 2], 1.0, 20, 8, free_grid(20, 8), 0.01);
    let p = AStar::default().plan(&g, [0.5, 0.5], [10.5, 4.5]).unwrap();
    assert_eq!(p.first(), Some(&[0.5, 0.5]));
    assert_eq!(p.last(), Some(&[10.5, 4.5]));
    let want = 6.0 + 4.0 * std::f32::consts::SQRT_2;
    assert!((length(&p) - want).abs() < 1e-4, "{} vs {want}", length(&p));
    // A wall at x = 5 with one gap at y = 7: the path goes through the gap.
    let mut cells = free_grid(20, 8);
    for y in 0..7 {
        cells[y * 20 + 5] = Cell::Occupied;
    }
    let g = PlanGrid::from_cells([0.0; 2], 1.0, 20, 8, cells, 0.01);
    let p = AStar::default().plan(&g, [0.5, 0.5], [10.5, 0.5]).unwrap();
    assert!(p.contains(&[5.5, 7.5]), "{p:?}");
    // No corner is cut, so the path crosses the gap straight, from (4, 7) to (6, 7); either side
    // the octile distance.
    let octile = |a: [f32; 2], b: [f32; 2]| {
        let (dx, dy) = ((a[0] - b[0]).abs(), (a[1] - b[1]).abs());
        dx.max(dy) - dx.min(dy) + dx.min(dy) * std::f32::consts::SQRT_2
    };
    let best = octile([0.5, 0.5], [4.5, 7.5]) + 2.0 + octile([6.5, 7.5], [10.5, 0.5]);
    assert!((length(&p) - best).abs() < 1e-3, "{} vs {best}", length(&p));
    // Blocked completely: no path.
    let mut cells = free_grid(20, 8);
    for y in 0..8 {
        cells[y * 20 + 5] = Cell::Occupied;
    }
    let g = PlanGrid::from_cells([0.0; 2], 1.0, 20, 8, cells, 0.01);
    assert!(AStar::default().plan(&g, [0.5, 0.5], [10.5, 0.5]).is_none());
}

#[test]
fn inflation_blocks_the_cells_within_the_radius() {
    // 0.1 m cells, one occupied cell at (10, 10), radius 0.25 m.
    let mut cells = free_grid(21, 21);
    cells[10 * 21 + 10] = Cell::Occupied;
    let g = PlanGrid::from_cells([0.0; 2], 0.1, 21, 21, cells, 0.25);
    assert!(!g.passable(10 * 21 + 10));
    assert!(!g.passable(10 * 21 + 12), "0.2 m away");
    assert!(g.passable(10 * 21 + 13), "0.3 m away");
    // Diagonally (2, 2) is 0.28 m away; the chamfer distance says 0.283.
    assert!(g.passable(12 * 21 + 12));
    assert!(!g.passable(11 * 21 + 11));
}

#[test]
fn a_coarser_cell_is_occupied_when_any_voxel_column_in_it_is_and_free_when_any_is_seen() {
    // Scattered hits in a 2 m box from a few eyes: obstacles in the body band, floor below it.
    let mut seed = 7u64;
    let mut next = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 40) as f32 / (1u64 << 24) as f32
    };
    let mut cloud = Cloud {
        points: vec![],
        features: vec![],
        origins: vec![],
        skipped: 0,
    };
    for i in 0..300 {
        let z = if i % 3 == 0 { 0.05 } else { 0.2 + 1.2 * next() };
        cloud.points.push([2.0 * next(), 2.0 * next(), z]);
        cloud.features.push(1.0);
        cloud
            .origins
            .push([[0.3, 0.3, 0.9], [1.7, 1.5, 0.9]][i % 2]);
    }
    let mut map = VoxelMap::new(0.1, 1);
    let mut update = map.fusion();
    update.add_cloud(&cloud).unwrap();
    map.integrate(&update, 1);
    let grid = |cell: f32| {
        let config = GridConfig {
            cell,
            ..GridConfig::default()
        };
        PlanGrid::from_voxels(&map, [-0.4, -0.4], [2.4, 2.4], &config, &[])
    };
    let fine = grid(0.1);
    assert!(fine.cells.contains(&Cell::Occupied) && fine.cells.contains(&Cell::Free));
    for k in [2usize, 4] {
        let coarse = grid(0.1 * k as f32);
        assert_eq!(
            (coarse.w, coarse.h),
            (fine.w.div_ceil(k), fine.h.div_ceil(k))
        );
        for (i, &c) in coarse.cells.iter().enumerate() {
            let (cx, cy) = (i % coarse.w, i / coarse.w);
            let inside: Vec<Cell> = (0..k * k)
                .map(|j| (cx * k + j % k, cy * k + j / k))
                .filter(|&(x, y)| x < fine.w && y < fine.h)
                .map(|(x, y)| fine.cells[y * fine.w + x])
                .collect();
            let want = if inside.contains(&Cell::Occupied) {
                Cell::Occupied
            } else if inside.contains(&Cell::Free) {
                Cell::Free
            } else {
                Cell::Unknown
            };
            assert_eq!(c, want, "cell {cx}, {cy} of {} m", coarse.cell);
        }
    }
}

#[test]
fn frontiers_are_free_cells_next_to_unknown_ones_clustered() {
    // Known free on x < 10, unknown beyond, a wall on the left half of the top row.
    let (w, h) = (16, 10);
    let mut cells = vec![Cell::Unknown; w * h];
    for y in 0..h {
        for x in 0..10 {
            cells[y * w + x] = Cell::Free;
        }
    }
    let g = PlanGrid::from_cells([0.0; 2], 0.5, w, h, cells.clone(), 0.1);
    let f = frontiers(&g, 2);
    assert_eq!(f.len(), 1);
    assert_eq!(f[0].cells.len(), 10);
    assert!(f[0].cells.iter().all(|c| c % w == 9));
    assert!((f[0].centroid[0] - 4.75).abs() < 1e-5 && (f[0].centroid[1] - 2.5).abs() < 1e-5);
    // A wall cuts the frontier in two; a one-cell cluster is below the minimum.
    for y in [3usize, 8] {
        cells[y * w + 9] = Cell::Occupied;
    }
    let g = PlanGrid::from_cells([0.0; 2], 0.5, w, h, cells, 0.1);
    let f = frontiers(&g, 2);
    let sizes: Vec<usize> = f.iter().map(|c| c.cells.len()).collect();
    assert_eq!(
        sizes,
        vec![3, 4],
        "rows 0-2 and 4-7; row 9 alone is too small"
    );
}

fn walk(sim: &mut Simulator, grid: &mut PlanGrid, goal: [f32; 2], steps: usize) -> (bool, u32) {
    let mut follower = PathFollower::default();
    let mut collisions = 0;
    for _ in 0..steps {
        let pose = sim.pose().unwrap();
        if (pose.x - goal[0]).hypot(pose.y - goal[1]) < 0.3 {
            return (true, collisions);
        }
        let path = AStar::default()
            .plan(grid, [pose.x, pose.y], goal)
            .expect("a path");
        let obs = sim.step(follower.next_action(&pose, &path)).unwrap();
        if obs.collided {
            collisions += 1;
            grid.block(&[follower.collided(&pose)]);
        }
    }
    (false, collisions)
}

fn episode_at(start: [f32; 3]) -> Episode {
    Episode {
        id: "walk".into(),
        split: Split::Val,
        scene_seed: 0,
        homes: Homes::Easy,
        start,
        goal: "chair".into(),
        goal_instances: vec![],
        geodesic_distance: f32::INFINITY,
    }
}

#[test]
fn the_controller_reaches_a_goal_and_recovers_from_a_collision() {
    let config = SimConfig {
        observe: false,
        ..SimConfig::default()
    };
    // An empty 6 x 4 room, known to the planner (walls inside the grid).
    let room = Scene::empty_room([6.0, 4.0]);
    let known = |scene: &Scene| {
        let (w, h) = (60, 40);
        let cells = (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f32 * 0.1 + 0.05, (i / w) as f32 * 0.1 + 0.05);
                let inside =
                    |b: &Box3| x >= b.min[0] && x <= b.max[0] && y >= b.min[1] && y <= b.max[1];
                if room.walls.iter().any(inside) || scene.walls.iter().any(inside) {
                    Cell::Occupied
                } else {
                    Cell::Free
                }
            })
            .collect();
        PlanGrid::from_cells([0.0; 2], 0.1, w, h, cells, 0.18)
    };
    let mut sim = Simulator::with_scene(config, room.clone());
    sim.reset(&episode_at([1.0, 1.0, 2.0])).unwrap();
    let mut grid = known(&room);
    let (reached, collisions) = walk(&mut sim, &mut grid, [4.95, 2.95], 80);
    assert!(reached && collisions == 0);
    // A box the planner does not know stands in the way: the robot runs into it, blocks the
    // cell, re-plans and still arrives.
    let mut walls = room.walls.clone();
    walls.push(Box3 {
        min: [2.6, 0.0, 0.0],
        max: [3.0, 3.2, 1.0],
    });
    let blocked = Scene::from_parts(room.size, room.rooms.clone(), walls, vec![]);
    let mut sim = Simulator::with_scene(config, blocked);
    sim.reset(&episode_at([1.0, 1.0, 0.0])).unwrap();
    let mut grid = known(&room);
    let (reached, collisions) = walk(&mut sim, &mut grid, [4.95, 1.0], 200);
    assert!(collisions >= 1, "the box was unknown");
    assert!(reached, "recovered after {collisions} collisions");
}
