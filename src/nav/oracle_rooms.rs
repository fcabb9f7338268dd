//! The ceiling of what the memory implies about where the goal is (`oracle-rooms`): the reachable
//! frontier with the most probability that the goal lies in what it opens onto, less the path
//! cost. It knows the home's geometry (the simulator's free floor and rooms: what each frontier
//! opens onto), the type of every room the memory has seen inside (a predictor can infer it, as
//! room surfaces carry their type's feature) and, of the rooms not seen, only the generator's
//! tables (`sim::goal_probability`, the layout's room-type rule). Not where the goal is: that is
//! `oracle-frontier`'s. The rule, in docs/nav.md:
//!
//! - a seen room of type T holds the goal in its unseen part with the posterior
//!   `p u / (p u + 1 - p)`, `p` the probability that a room of type T holds the goal and `u`
//!   the share of its free floor the memory has not seen (the goal was not found in the rest);
//! - an unseen room holds it with the mean `p` of the types it may be: of the living room, the
//!   kitchen and the bathrooms, those not yet seen, and the other rooms at `sim::OTHER_ROOMS`'
//!   shares;
//! - a room's probability is spread over its unseen free floor, each unseen cell goes to the
//!   frontier nearest it through unseen floor, and a frontier scores the sum of its cells'
//!   shares less [`PATH_WEIGHT`] per metre of path.

use crate::planner::Cell;
use crate::sim::{bathrooms, goal_probability, RoomType, Simulator, GOAL_CATEGORIES, OTHER_ROOMS};

use super::{ExploreContext, Explorer, NavError};

/// The side of the cells the probability is spread over (m).
const CELL: f32 = 0.1;
/// How far inside its room a cell lies to count as that room's (m): neither a wall nor a door.
const INSET: f32 = 0.15;
/// What a metre of path costs in probability: GLaM Nav's measured recipe's `path_weight`
/// (docs/results/hard500-whole).
const PATH_WEIGHT: f32 = 0.02;

pub struct OracleRooms {
    w: usize,
    h: usize,
    /// Per cell, whether the robot's centre may be there (the simulator's grid).
    free: Vec<bool>,
    /// Per cell, the room whose inside holds it.
    room: Vec<Option<usize>>,
    kinds: Vec<RoomType>,
    /// Per room, its free cells.
    room_free: Vec<usize>,
    /// The goal's column in `goal_probability`.
    goal: usize,
}

impl OracleRooms {
    /// The rooms of the episode `sim` was reset on; None without one, or where its goal is not
    /// a goal category.
    pub fn of(sim: &Simulator) -> Option<Self> {
        let (scene, grid, episode) = (sim.scene()?, sim.grid()?, sim.episode()?);
        let goal = GOAL_CATEGORIES.iter().position(|&g| g == episode.goal)?;
        let (w, h) = (
            (scene.size[0] / CELL).ceil() as usize,
            (scene.size[1] / CELL).ceil() as usize,
        );
        let centre = |c: usize| [((c % w) as f32 + 0.5) * CELL, ((c / w) as f32 + 0.5) * CELL];
        let free: Vec<bool> = (0..w * h)
            .map(|c| {
                let [x, y] = centre(c);
                grid.is_free(x, y)
            })
            .collect();
        let room: Vec<Option<usize>> = (0..w * h)
            .map(|c| {
                let [x, y] = centre(c);
                scene.rooms.iter().position(|r| {
                    x > r.min[0] + INSET
                        && x < r.max[0] - INSET
                        && y > r.min[1] + INSET
                        && y < r.max[1] - INSET
                })
            })
            .collect();
        let mut room_free = vec![0; scene.rooms.len()];
        for (r, _) in room.iter().zip(&free).filter(|(_, &f)| f) {
            if let Some(r) = r {
                room_free[*r] += 1;
            }
        }
        Some(Self {
            w,
            h,
            free,
            room,
            kinds: scene.rooms.iter().map(|r| r.kind).collect(),
            room_free,
            goal,
        })
    }

    /// The probability that a room of `kind` holds the goal.
    fn p(&self, kind: RoomType) -> f32 {
        goal_probability(kind)[self.goal]
    }

    /// The probability that a room not seen holds the goal, given the rooms `seen`: the mean
    /// over the types the rooms not seen may be. The last room is the spine corridor, whose
    /// type the geometry tells.
    fn unseen(&self, seen: &[bool]) -> f32 {
        let leaves = self.kinds.len() - 1;
        let unseen = (0..leaves).filter(|&r| !seen[r]).count();
        if unseen == 0 {
            return 0.0;
        }
        let left = |kind: RoomType, of: usize| {
            let found = (0..leaves)
                .filter(|&r| seen[r] && self.kinds[r] == kind)
                .count();
            of.saturating_sub(found)
        };
        let fixed = [
            (RoomType::LivingRoom, left(RoomType::LivingRoom, 1)),
            (RoomType::Kitchen, left(RoomType::Kitchen, 1)),
            (
                RoomType::Bathroom,
                left(RoomType::Bathroom, bathrooms(leaves)),
            ),
        ];
        let fixed_count: usize = fixed.iter().map(|f| f.1).sum();
        let others = unseen.saturating_sub(fixed_count) as f32;
        let other_p: f32 = OTHER_ROOMS.iter().map(|&(k, s)| s * self.p(k)).sum();
        let expected: f32 = fixed
            .iter()
            .map(|&(k, n)| n as f32 * self.p(k))
            .sum::<f32>()
            + others * other_p;
        expected / (fixed_count as f32 + others)
    }

    /// Each frontier's probability that the goal lies in what it opens onto (the order of
    /// `frontiers`, each its cells' centres), given what the memory has seen (`known`, per cell
    /// centre).
    fn scores(&self, frontiers: &[Vec<[f32; 2]>], known: impl Fn([f32; 2]) -> bool) -> Vec<f32> {
        let centre = |c: usize| {
            [
                ((c % self.w) as f32 + 0.5) * CELL,
                ((c / self.w) as f32 + 0.5) * CELL,
            ]
        };
        let known: Vec<bool> = (0..self.w * self.h).map(|c| known(centre(c))).collect();
        let rooms = self.kinds.len();
        let mut seen = vec![false; rooms];
        let mut unknown = vec![0usize; rooms];
        for ((room, &known), &free) in self.room.iter().zip(&known).zip(&self.free) {
            if let Some(r) = *room {
                seen[r] |= known;
                unknown[r] += usize::from(free && !known);
            }
        }
        // The spine corridor's type is its geometry's.
        seen[rooms - 1] = true;
        let prior = self.unseen(&seen);
        let share: Vec<f32> = (0..rooms)
            .map(|r| {
                if unknown[r] == 0 {
                    return 0.0;
                }
                let held = if seen[r] {
                    let (p, u) = (
                        self.p(self.kinds[r]),
                        unknown[r] as f32 / self.room_free[r] as f32,
                    );
                    if p * u > 0.0 {
                        p * u / (p * u + 1.0 - p)
                    } else {
                        0.0
                    }
                } else {
                    prior
                };
                held / unknown[r] as f32
            })
            .collect();
        // Unseen floor to the frontier nearest through it: a breadth-first search from all
        // frontiers' cells at once.
        let mut owner: Vec<Option<usize>> = vec![None; self.w * self.h];
        let mut queue = std::collections::VecDeque::new();
        let at = |p: [f32; 2]| {
            let (x, y) = ((p[0] / CELL).floor(), (p[1] / CELL).floor());
            (x >= 0.0 && y >= 0.0 && (x as usize) < self.w && (y as usize) < self.h)
                .then(|| y as usize * self.w + x as usize)
        };
        for (k, cells) in frontiers.iter().enumerate() {
            for c in cells.iter().filter_map(|&p| at(p)) {
                if owner[c].is_none() {
                    owner[c] = Some(k);
                    queue.push_back(c);
                }
            }
        }
        let mut out = vec![0.0; frontiers.len()];
        while let Some(c) = queue.pop_front() {
            let k = owner[c].expect("queued cells have an owner");
            let (x, y) = (c % self.w, c / self.w);
            let next = [
                (x > 0).then(|| c - 1),
                (x + 1 < self.w).then(|| c + 1),
                (y > 0).then(|| c - self.w),
                (y + 1 < self.h).then(|| c + self.w),
            ];
            for n in next.into_iter().flatten() {
                if owner[n].is_none() && self.free[n] && !known[n] {
                    owner[n] = Some(k);
                    out[k] += self.room[n].map_or(0.0, |r| share[r]);
                    queue.push_back(n);
                }
            }
        }
        out
    }
}

impl Explorer for OracleRooms {
    fn name(&self) -> String {
        "oracle-rooms".into()
    }

    fn subgoal(&mut self, ctx: &ExploreContext) -> Result<Option<[f32; 2]>, NavError> {
        let reach = ctx.reachable();
        let cells: Vec<Vec<[f32; 2]>> = reach
            .iter()
            .map(|(f, _)| f.cells.iter().map(|&c| ctx.grid.centre(c)).collect())
            .collect();
        let known = |p: [f32; 2]| {
            ctx.grid
                .index(p)
                .is_some_and(|i| ctx.grid.cells[i] != Cell::Unknown)
        };
        let scores = self.scores(&cells, known);
        // The first best, so that among equals the nearest wins.
        let mut best: Option<([f32; 2], f32)> = None;
        for ((f, path), s) in reach.iter().zip(scores) {
            let s = s - PATH_WEIGHT * path;
            if best.is_none_or(|b| s > b.1) {
                best = Some((f.target, s));
            }
        }
        Ok(best.map(|b| b.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two rooms of 1 m by 1 m side by side (x in [0, 1] and [1, 2]), all floor free, and a
    /// spine corridor with no cells; the goal `goal`.
    fn two_rooms(kinds: [RoomType; 2], goal: &str) -> OracleRooms {
        let (w, h) = (20, 10);
        OracleRooms {
            w,
            h,
            free: vec![true; w * h],
            room: (0..w * h).map(|c| Some(usize::from(c % w >= 10))).collect(),
            kinds: vec![kinds[0], kinds[1], RoomType::Corridor],
            room_free: vec![100, 100, 0],
            goal: GOAL_CATEGORIES.iter().position(|&g| g == goal).unwrap(),
        }
    }

    /// The centres of column `x`'s cells.
    fn column(x: usize) -> Vec<[f32; 2]> {
        (0..10)
            .map(|y| [(x as f32 + 0.5) * CELL, (y as f32 + 0.5) * CELL])
            .collect()
    }

    /// Seen: the cells of columns below `left` and from `right` on.
    fn seen(left: usize, right: usize) -> impl Fn([f32; 2]) -> bool {
        move |p: [f32; 2]| {
            let x = (p[0] / CELL) as usize;
            x < left || x >= right
        }
    }

    #[test]
    fn a_seen_room_holds_the_goal_in_its_unseen_part_by_the_posterior() {
        // A bedroom seen in its first three columns, a bed goal: the bedroom holds a bed
        // (probability 1), not in what is seen, so all of it is behind the frontier there; the
        // bathroom seen in its last column holds none.
        let rooms = two_rooms([RoomType::Bedroom, RoomType::Bathroom], "bed");
        let s = rooms.scores(&[column(2), column(19)], seen(3, 19));
        assert!((s[0] - 1.0).abs() < 1e-5 && s[1] == 0.0, "{s:?}");
        // A chair goal, with an office for the bathroom: the bedroom holds a chair with
        // probability 0.25, 0.7 of it unseen: 0.25 0.7 / (0.25 0.7 + 0.75); the office 0.9, 0.9
        // unseen (its columns 10 to 18), and its column 10 is nearer the first frontier.
        let rooms = two_rooms([RoomType::Bedroom, RoomType::Office], "chair");
        let s = rooms.scores(&[column(2), column(19)], seen(3, 19));
        let (bedroom, office) = (0.175 / (0.175 + 0.75), 0.81 / (0.81 + 0.1));
        assert!((s[0] - (bedroom + office / 9.0)).abs() < 1e-5, "{s:?}");
        assert!((s[1] - office * 8.0 / 9.0).abs() < 1e-5, "{s:?}");
    }

    #[test]
    fn an_unseen_room_holds_the_goal_by_the_types_it_may_be() {
        // Two rooms besides the spine: one bathroom, a living room and a kitchen to be drawn.
        // The bedroom seen, the other room may be any of the three: a sofa with probability
        // (0.95 + 0 + 0) / 3, all of it behind the one frontier.
        let rooms = two_rooms([RoomType::Bedroom, RoomType::LivingRoom], "sofa");
        let s = rooms.scores(&[column(2)], seen(3, 20));
        assert!(
            (s[0] - (0.1 * 0.7 / (0.1 * 0.7 + 0.9) + 0.95 / 3.0)).abs() < 1e-5,
            "{s:?}"
        );
        // Ten rooms besides the spine, the living room seen: the others are the kitchen, two
        // bathrooms and six of `OTHER_ROOMS`' shares.
        let mut kinds = vec![RoomType::Office; 10];
        kinds[0] = RoomType::LivingRoom;
        kinds.push(RoomType::Corridor);
        let rooms = OracleRooms {
            kinds,
            ..two_rooms([RoomType::LivingRoom; 2], "sofa")
        };
        let mut seen = vec![false; 11];
        seen[0] = true;
        let other = 0.03 * 0.0 + 0.62 * 0.1 + 0.35 * 0.15;
        assert!((rooms.unseen(&seen) - 6.0 * other / 9.0).abs() < 1e-6);
    }
}
