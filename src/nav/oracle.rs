//! The ceilings: explorers that know where the goal is, from the built-in simulator's own
//! geodesics. `oracle` leads along the shortest way to the goal; `oracle-frontier` takes the
//! reachable frontier nearest the goal, the best choice any explorer that picks among frontiers
//! can make. Only where they go is privileged: they perceive, verify and stop through the loop
//! every agent uses, so an instance the loop gives up on (its votes or its features, the
//! feature check's own errors) is given up by the ceiling too, which goes to the goal's other
//! instances.

use crate::planner::{Frontier, GlobalPlanner};
use crate::sim::{Box3, GoalMap, NavGrid, Simulator, SUCCESS_DISTANCE};

use super::{ExploreContext, Explorer, NavError};

/// The goal's instances, each with its geodesics, and the geodesics to those the loop has not
/// given up on.
pub struct OracleGoals {
    pub grid: NavGrid,
    instances: Vec<(Box3, GoalMap)>,
    live: Vec<bool>,
    goal: GoalMap,
}

impl OracleGoals {
    /// The goals of the episode `sim` was reset on.
    pub fn of(sim: &Simulator) -> Option<Self> {
        let (scene, grid, episode) = (sim.scene()?, sim.grid()?, sim.episode()?);
        let eye = sim.config.rig.camera_height;
        let instances: Vec<(Box3, GoalMap)> = episode
            .goal_instances
            .iter()
            .filter_map(|&id| {
                let bounds = scene.object(id)?.bounds;
                Some((bounds, GoalMap::new(scene, grid, &[id], eye)))
            })
            .collect();
        Some(Self {
            grid: grid.clone(),
            live: vec![true; instances.len()],
            instances,
            goal: sim.goal()?.clone(),
        })
    }

    /// The geodesics to the goal's instances not given up on.
    pub fn goal(&self) -> &GoalMap {
        &self.goal
    }

    /// Gives up the instances a rejected candidate (`rejected`, where the loop saw it) lies
    /// on, unless that would leave none.
    fn give_up(&mut self, rejected: &[[f32; 2]]) {
        let live: Vec<bool> = self
            .instances
            .iter()
            .map(|(b, _)| {
                rejected
                    .iter()
                    .all(|p| b.distance_2d(p[0], p[1]) > SUCCESS_DISTANCE)
            })
            .collect();
        if live == self.live || !live.contains(&true) {
            return;
        }
        let maps: Vec<&GoalMap> = (self.instances.iter().zip(&live))
            .filter(|(_, &l)| l)
            .map(|((_, m), _)| m)
            .collect();
        self.goal = GoalMap {
            success: (0..maps[0].success.len())
                .map(|c| maps.iter().any(|m| m.success[c]))
                .collect(),
            distance: (0..maps[0].distance.len())
                .map(|c| {
                    maps.iter()
                        .map(|m| m.distance[c])
                        .fold(f32::INFINITY, f32::min)
                })
                .collect(),
        };
        self.live = live;
    }
}

/// An oracle: a point along the geodesic shortest path to the goal, from the simulator's own
/// grid, 2 m ahead, or nearer when the agent's own map cannot plan that far; at the goal, the
/// success place nearest the robot that gives another viewpoint. The agent still plans, moves,
/// verifies and stops with its own memory and loop.
pub struct OracleExplorer {
    pub goals: OracleGoals,
}

/// How far along the geodesic the oracle leads (m), in the order it tries them.
const ORACLE_LEADS: [f32; 6] = [2.0, 1.5, 1.0, 3.0, 0.5, 4.0];

impl OracleExplorer {
    /// The cells of the geodesic path from `c`, with the length walked to each.
    fn path(&self, mut c: usize, up_to: f32) -> Vec<(usize, f32)> {
        let (goal, grid) = (self.goals.goal(), &self.goals.grid);
        let mut out = vec![(c, 0.0)];
        let mut walked = 0.0;
        while walked < up_to && goal.distance[c] > 0.0 {
            let Some((n, step)) = grid
                .neighbours(c)
                .min_by(|a, b| goal.distance[a.0].total_cmp(&goal.distance[b.0]))
            else {
                break;
            };
            if goal.distance[n] >= goal.distance[c] {
                break;
            }
            (c, walked) = (n, walked + step);
            out.push((c, walked));
        }
        out
    }
}

impl Explorer for OracleExplorer {
    fn name(&self) -> String {
        "oracle".into()
    }

    fn subgoal(&mut self, ctx: &ExploreContext) -> Result<Option<[f32; 2]>, NavError> {
        self.goals.give_up(ctx.rejected);
        let (goal, grid) = (self.goals.goal(), &self.goals.grid);
        let here = [ctx.pose.x, ctx.pose.y];
        let Some(c) = grid.cell(here[0], here[1]) else {
            return Ok(None);
        };
        let open = |p: [f32; 2]| {
            ctx.excluded
                .iter()
                .all(|e| (e[0] - p[0]).hypot(e[1] - p[1]) > 0.3)
        };
        let reaches = |p: [f32; 2]| ctx.planner.plan(ctx.grid, here, p).is_some();
        // Another viewpoint of the goal, nearest first: a success place 0.5 to 3 m away.
        let viewpoint = || {
            let mut places: Vec<([f32; 2], f32)> = (0..goal.success.len())
                .filter(|&i| goal.success[i])
                .map(|i| grid.centre(i))
                .map(|p| (p, (p[0] - here[0]).hypot(p[1] - here[1])))
                .filter(|&(p, d)| (0.5..3.0).contains(&d) && open(p))
                .collect();
            places.sort_by(|a, b| a.1.total_cmp(&b.1));
            places.into_iter().map(|(p, _)| p).find(|&p| reaches(p))
        };
        if goal.distance[c] <= 0.0 {
            return Ok(viewpoint());
        }
        let path = self.path(c, 4.0);
        let at = |lead: f32| {
            let i = path.partition_point(|&(_, w)| w < lead).min(path.len() - 1);
            grid.centre(path[i].0)
        };
        let leads = ORACLE_LEADS.map(at);
        // Where the agent's map cannot plan (an obstacle it shows a voxel too near, a way it
        // has not seen), a shorter or longer lead along the same path; where it has given them
        // all up (a step there collides, just short of the goal), another way to the goal's
        // view; a lead it cannot plan to only while it has not tried it.
        Ok(leads
            .iter()
            .copied()
            .find(|&p| open(p) && reaches(p))
            .or_else(viewpoint)
            .or_else(|| leads.iter().copied().find(|&p| open(p))))
    }
}

/// The best choice among frontiers: the reachable frontier geodesically nearest the goal, by
/// the simulator's own distances. What any explorer that picks among frontiers (GLaM's, the
/// value map's, the nearest) could at best choose, with the same loop around it.
pub struct OracleFrontier {
    pub goals: OracleGoals,
}

impl Explorer for OracleFrontier {
    fn name(&self) -> String {
        "oracle-frontier".into()
    }

    fn subgoal(&mut self, ctx: &ExploreContext) -> Result<Option<[f32; 2]>, NavError> {
        self.goals.give_up(ctx.rejected);
        let (goal, grid) = (self.goals.goal(), &self.goals.grid);
        let to_goal = |f: &Frontier| goal.distance_near(grid, f.target);
        Ok(ctx
            .reachable()
            .iter()
            .min_by(|a, b| to_goal(a.0).total_cmp(&to_goal(b.0)))
            .map(|(f, _)| f.target))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::Environment;
    use crate::sim::{generate, Homes, SimConfig, Split};

    /// The centre of instance `id`'s footprint.
    fn centre(sim: &Simulator, id: u32) -> [f32; 2] {
        let b = sim.scene().unwrap().object(id).unwrap().bounds;
        [0.5 * (b.min[0] + b.max[0]), 0.5 * (b.min[1] + b.max[1])]
    }

    #[test]
    fn an_instance_the_loop_rejected_is_given_up_for_the_others() {
        // An episode whose first goal instance has another farther than the success distance.
        let mut sim = Simulator::new(SimConfig::default());
        let (ep, others) = generate(Split::Val, Homes::Easy, 40, 5, 0.88)
            .into_iter()
            .find_map(|ep| {
                sim.reset(&ep).unwrap();
                let at = centre(&sim, ep.goal_instances[0]);
                let scene = sim.scene().unwrap();
                let others: Vec<u32> = (ep.goal_instances[1..].iter().copied())
                    .filter(|&id| {
                        scene.object(id).unwrap().bounds.distance_2d(at[0], at[1])
                            > SUCCESS_DISTANCE
                    })
                    .collect();
                (!others.is_empty()).then_some((ep, others))
            })
            .expect("an episode with two goal instances apart");
        sim.reset(&ep).unwrap();
        let (scene, grid) = (sim.scene().unwrap(), sim.grid().unwrap());
        let mut goals = OracleGoals::of(&sim).unwrap();
        // Nothing rejected: the episode's own goal.
        goals.give_up(&[]);
        assert_eq!(goals.goal().distance, sim.goal().unwrap().distance);
        // A candidate rejected on the first instance: the geodesics to the others alone, as
        // the simulator makes them for those instances.
        goals.give_up(&[centre(&sim, ep.goal_instances[0])]);
        let expected = GoalMap::new(scene, grid, &others, sim.config.rig.camera_height);
        assert_eq!(goals.goal().success, expected.success);
        assert_eq!(goals.goal().distance, expected.distance);
        // Every instance rejected: none is given up, so the oracle still has a goal.
        let all: Vec<[f32; 2]> = ep
            .goal_instances
            .iter()
            .map(|&id| centre(&sim, id))
            .collect();
        goals.give_up(&all);
        assert_eq!(goals.goal().distance, expected.distance);
    }
}
