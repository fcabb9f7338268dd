//! How much of the explored map a step's tokens reach, under either token policy: the share
//! of the explored floor (the floor-plane columns of the token voxels and frontier cells)
//! that lies under some token's cell, the farthest token from the robot, and the cells' sides
//! by distance. What chooses N and the levels of version 2 (docs/glam-model.md).

use nalgebra::Isometry3;
use rustc_hash::FxHashSet;

use super::lod::{explored_columns, lod_tokens, LodConfig};
use super::{nearest_in_frame, StepTokens};

/// Distance bands (m) of [`StepReach::sides`]: `[0, 1), [1, 2), [2, 5), [5, 10), [10, inf)`.
pub const BANDS: [f32; 4] = [1.0, 2.0, 5.0, 10.0];

/// Which tokens a step gives the model.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub enum Policy {
    /// Version 1: the N nearest token voxels.
    Nearest { n: usize },
    /// Version 2: the multi-resolution cut.
    Lod(LodConfig),
}

/// What one step's tokens reach.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct StepReach {
    pub tokens: usize,
    /// Share of the explored floor columns under some token's cell.
    pub floor_share: f64,
    /// The farthest token's centre from the robot, in the floor plane (m).
    pub farthest_m: f32,
    /// Per distance band ([`BANDS`]), the sides (m) of the tokens whose centres lie in it.
    pub sides: [Vec<f32>; 5],
}

fn band(d: f32) -> usize {
    BANDS.iter().take_while(|&&b| d >= b).count()
}

/// The reach of a step's tokens for a robot at `robot_to_world`.
pub fn step_reach(
    step: &StepTokens,
    robot_to_world: &Isometry3<f32>,
    token_size: f32,
    d_f: usize,
    policy: Policy,
) -> StepReach {
    let o = robot_to_world.translation.vector;
    let robot = [o.x, o.y];
    // Each token as (level, floor-plane key at its level, centre).
    let cells: Vec<(u8, [i32; 2], [f32; 3])> = match policy {
        Policy::Nearest { n } => {
            let world_to_robot = robot_to_world.inverse();
            nearest_in_frame(
                &step.centers,
                &world_to_robot,
                token_size,
                n,
                |_| true,
                |_| true,
            )
            .into_iter()
            .map(|(i, _)| {
                let c = step.centers[i];
                let k = [c[0], c[1]].map(|v| (v / token_size).floor() as i32);
                (0, k, c)
            })
            .collect()
        }
        Policy::Lod(config) => lod_tokens(step, robot, token_size, d_f, &config)
            .tokens
            .iter()
            .map(|t| (t.level, [t.key[0], t.key[1]], t.center(token_size)))
            .collect(),
    };
    let under: FxHashSet<(u8, [i32; 2])> = cells.iter().map(|&(l, k, _)| (l, k)).collect();
    let levels: FxHashSet<u8> = cells.iter().map(|c| c.0).collect();
    let explored = explored_columns(step, token_size);
    let reached = explored
        .iter()
        .filter(|c| {
            levels
                .iter()
                .any(|&l| under.contains(&(l, c.map(|v| v >> l))))
        })
        .count();
    let mut out = StepReach {
        tokens: cells.len(),
        floor_share: reached as f64 / explored.len().max(1) as f64,
        ..StepReach::default()
    };
    for &(l, _, c) in &cells {
        let d = (c[0] - robot[0]).hypot(c[1] - robot[1]);
        out.farthest_m = out.farthest_m.max(d);
        out.sides[band(d)].push(token_size * (1u32 << l) as f32);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Isometry3, Vector3};

    #[test]
    fn nearest_n_voxels_of_a_one_layer_floor_reach_n_of_its_columns() {
        let ts = 0.1;
        let centers: Vec<[f32; 3]> = (0..40)
            .flat_map(|x| {
                (0..30).map(move |y| [(x as f32 + 0.5) * ts, (y as f32 + 0.5) * ts, 0.05])
            })
            .collect();
        let step = StepTokens {
            features: vec![0.5; centers.len()],
            centers,
            frontier: vec![],
        };
        let robot = Isometry3::new(Vector3::new(2.0, 1.5, 0.0), Vector3::new(0.0, 0.0, 0.3));
        let v1 = step_reach(&step, &robot, ts, 1, Policy::Nearest { n: 120 });
        assert_eq!(v1.tokens, 120);
        assert!((v1.floor_share - 120.0 / 1200.0).abs() < 1e-12);
        // 120 tokens cover a disc of about sqrt(120 / pi) voxels' radius.
        assert!(v1.farthest_m < 0.1 * (120.0f32 / std::f32::consts::PI).sqrt() + 0.15);
        let v2 = step_reach(
            &step,
            &robot,
            ts,
            1,
            Policy::Lod(LodConfig { n: 120, levels: 5 }),
        );
        assert!(v2.tokens <= 120);
        assert_eq!(v2.floor_share, 1.0);
        // The farthest floor corner (0, 0) is 2.5 m away; its cell's centre is within a cell.
        assert!(v2.farthest_m > 1.5, "{}", v2.farthest_m);
        assert_eq!(v2.sides.iter().map(Vec::len).sum::<usize>(), v2.tokens);
    }
}
