//! GLaM Nav's planning expert (the paper's): the subgoal chosen from the retrieved memory
//! context and the predictions together, in one choice. The options are the goal's retrieved
//! candidates the planner reaches (`nav/retrieval.rs`, the same candidates and visiting rule
//! as the baseline) and the nearest Q reachable frontiers, which the predictor is asked about:
//!
//! - a candidate scores its retrieval score (the cosine of its feature with the goal's text,
//!   or 1 + confidence for a landmark of the goal's category) plus `candidate_margin`;
//! - a frontier scores the predicted map's cosine with the goal's text there (-1 where
//!   nothing is predicted), less `waypoint_weight` per metre from the last predicted waypoint;
//!   with `place_spacing` the predictor is asked at the places of a lattice around the
//!   frontiers instead (`tokens::lattice`), and a frontier scores the best of the places within
//!   `place_reach` of its target, each less `place_weight` per metre from it: a predicted
//!   feature does not say how far behind the frontier a goal-like thing lies, the place does;
//! - both less `path_weight` per metre of path;
//! - an option within [`KEEP_RADIUS`] of the subgoal chosen last plus `switch_margin`: another
//!   must beat it by that much to replace it, so that the small changes of each replanning
//!   (the truth of a frontier being gone to shrinks as the robot sees it) do not turn the
//!   robot back and forth.
//!
//! The best option wins. With one output off (the ablations) its term is left out; with no
//! candidate left and no frontier the expert has nothing to offer.

use crate::tokens::lattice;

use super::explore::{ExploreContext, Explorer};
use super::predict::{Prediction, Predictor};
use super::retrieval::{Candidates, Reached};
use super::NavError;

/// Which of the predictor's outputs the expert uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outputs {
    Both,
    /// The waypoint only (predicted map switched off).
    Waypoints,
    /// The predicted map only (waypoint switched off).
    Map,
}

/// The weights of the one choice (`AgentConfig`'s fields of the same names).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Weights {
    pub candidate_margin: f32,
    pub waypoint_weight: f32,
    pub path_weight: f32,
    pub switch_margin: f32,
}

/// Where the expert asks about the frontiers, and what a place's score loses per metre from a
/// frontier's target (`AgentConfig`'s `place_spacing`, `place_reach` and `place_weight`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Places {
    /// The lattice's spacing and reach (m); None: at the frontiers' targets.
    pub lattice: Option<(f32, f32)>,
    pub weight: f32,
}

impl Places {
    pub fn of(c: &super::AgentConfig) -> Self {
        Self {
            lattice: (c.place_spacing > 0.0).then_some((c.place_spacing, c.place_reach)),
            weight: c.place_weight,
        }
    }

    /// The places asked about for `targets`, seen from `from`: the targets, or the lattice's
    /// places, nearest `from` first.
    pub fn asked(&self, from: [f32; 2], targets: &[[f32; 2]]) -> Vec<[f32; 2]> {
        match self.lattice {
            None => targets.to_vec(),
            Some((spacing, reach)) => lattice(targets, from, spacing, reach, usize::MAX),
        }
    }

    /// Each frontier's score from the places it owns (`places`, predicted `map`): its target,
    /// or the lattice's within reach; the best place's less `weight` per metre from the
    /// target; None where none has a prediction.
    pub fn scores(
        &self,
        targets: &[[f32; 2]],
        places: &[[f32; 2]],
        map: &[Option<f32>],
    ) -> Vec<Option<f32>> {
        let owns = |f: usize, j: usize, dist: f32| match self.lattice {
            None => j == f,
            Some((_, reach)) => dist <= reach,
        };
        targets
            .iter()
            .enumerate()
            .map(|(f, t)| {
                places
                    .iter()
                    .zip(map)
                    .enumerate()
                    .filter_map(|(j, (p, s))| {
                        let dist = (p[0] - t[0]).hypot(p[1] - t[1]);
                        let s = (*s)?;
                        owns(f, j, dist).then_some(s - self.weight * dist)
                    })
                    .reduce(f32::max)
            })
            .collect()
    }
}

/// How near (m) the subgoal chosen last an option must lie to count as keeping it.
pub const KEEP_RADIUS: f32 = 1.0;

/// A frontier asked about: its target and path length.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Asked {
    pub target: [f32; 2],
    pub path: f32,
}

/// The option the expert takes: the subgoal, and the candidate's place where it is one.
/// `last` is the subgoal it chose the time before.
pub fn choose(
    candidates: &[Reached],
    asked: &[Asked],
    prediction: &Prediction,
    outputs: Outputs,
    w: Weights,
    last: Option<[f32; 2]>,
) -> Option<([f32; 2], Option<[f32; 2]>)> {
    let kept = |at: [f32; 2]| {
        last.filter(|l| (l[0] - at[0]).hypot(l[1] - at[1]) <= KEEP_RADIUS)
            .map_or(0.0, |_| w.switch_margin)
    };
    let candidate = candidates.iter().map(|c| {
        let s = c.score + w.candidate_margin - w.path_weight * c.path + kept(c.cell);
        (s, c.cell, Some(c.at))
    });
    let frontier = asked.iter().enumerate().map(|(j, f)| {
        let map = || prediction.map.get(j).copied().flatten().unwrap_or(-1.0);
        let from_wp = || {
            prediction
                .waypoint
                .map_or(0.0, |p| (f.target[0] - p[0]).hypot(f.target[1] - p[1]))
        };
        let s = match outputs {
            Outputs::Both => map() - w.waypoint_weight * from_wp(),
            Outputs::Map => map(),
            Outputs::Waypoints => -w.waypoint_weight * from_wp(),
        } - w.path_weight * f.path
            + kept(f.target);
        (s, f.target, None)
    });
    // The first of equals wins: candidates before frontiers, each nearest-first.
    candidate
        .chain(frontier)
        .fold(
            None,
            |best: Option<(f32, [f32; 2], Option<[f32; 2]>)>, o| match best {
                Some(b) if b.0 >= o.0 => Some(b),
                _ => Some(o),
            },
        )
        .map(|(_, at, candidate)| (at, candidate))
}

pub struct PlanningExpert {
    name: String,
    pub predictor: Box<dyn Predictor>,
    pub outputs: Outputs,
    pub candidates: Candidates,
    last: Option<[f32; 2]>,
    asked: Vec<[f32; 2]>,
    answered: Vec<[f32; 2]>,
}

impl PlanningExpert {
    pub fn new(name: &str, predictor: Box<dyn Predictor>, outputs: Outputs) -> Self {
        Self {
            name: name.into(),
            predictor,
            outputs,
            candidates: Candidates::default(),
            last: None,
            asked: vec![],
            answered: vec![],
        }
    }
}

impl Explorer for PlanningExpert {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn reset(&mut self) {
        self.candidates.reset();
        self.last = None;
        self.asked.clear();
    }

    fn needs_history(&self) -> bool {
        self.predictor.needs_history()
    }

    fn predictor_ms(&self) -> f64 {
        self.predictor.predictor_ms()
    }

    fn asked(&self) -> &[[f32; 2]] {
        &self.asked
    }

    fn answered(&self) -> &[[f32; 2]] {
        &self.answered
    }

    fn subgoal(&mut self, ctx: &ExploreContext) -> Result<Option<[f32; 2]>, NavError> {
        let c = ctx.config;
        let at = Places::of(c);
        let candidates = self.candidates.all_reached(ctx);
        let reach = ctx.reachable();
        let shown: Vec<_> = reach.iter().take(self.predictor.queries()).collect();
        let targets: Vec<[f32; 2]> = shown.iter().map(|(f, _)| f.target).collect();
        let places = at.asked([ctx.pose.x, ctx.pose.y], &targets);
        let mut prediction = self.predictor.predict(ctx, &places)?;
        self.answered = (places.iter().zip(&prediction.map))
            .filter_map(|(&p, m)| m.map(|_| p))
            .collect();
        prediction.map = at.scores(&targets, &places, &prediction.map);
        self.asked = places;
        let asked: Vec<Asked> = shown
            .iter()
            .map(|(f, path)| Asked {
                target: f.target,
                path: *path,
            })
            .collect();
        let w = Weights {
            candidate_margin: c.candidate_margin,
            waypoint_weight: c.waypoint_weight,
            path_weight: c.path_weight,
            switch_margin: c.switch_margin,
        };
        let chosen = choose(&candidates, &asked, &prediction, self.outputs, w, self.last);
        if let Some((_, Some(at))) = chosen {
            self.candidates.going_to(at);
        }
        self.last = chosen.map(|(subgoal, _)| subgoal);
        Ok(self.last)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn weights() -> Weights {
        Weights {
            candidate_margin: 0.0,
            waypoint_weight: 0.25,
            path_weight: 0.0,
            switch_margin: 0.0,
        }
    }

    fn candidate(score: f32, at: [f32; 2], path: f32) -> Reached {
        Reached {
            at,
            cell: [at[0] + 0.1, at[1]],
            score,
            path,
        }
    }

    fn asked(x: f32, path: f32) -> Asked {
        Asked {
            target: [x, 0.0],
            path,
        }
    }

    #[test]
    fn a_frontier_predicted_more_like_the_goal_than_a_candidate_wins_over_it() {
        let cands = [candidate(0.55, [5.0, 5.0], 8.0)];
        let fronts = [asked(1.0, 1.0), asked(4.0, 4.0)];
        let p = Prediction {
            map: vec![Some(0.2), Some(0.7)],
            waypoint: Some([4.0, 0.0]),
        };
        // Both: the frontier at 4 m scores 0.7 - 0 > 0.55.
        let got = choose(&cands, &fronts, &p, Outputs::Both, weights(), None);
        assert_eq!(got, Some(([4.0, 0.0], None)));
        // A margin of 0.2 makes the candidate's 0.75 the best: its cell, and its place.
        let w = Weights {
            candidate_margin: 0.2,
            ..weights()
        };
        let got = choose(&cands, &fronts, &p, Outputs::Both, w, None);
        assert_eq!(got, Some(([5.1, 5.0], Some([5.0, 5.0]))));
        // Per metre of path 0.1: candidate 0.55 - 0.8, frontiers 0.2 - 0.1 - 0.75 (Both) and
        // 0.7 - 0.4: the second frontier.
        let w = Weights {
            path_weight: 0.1,
            ..weights()
        };
        let got = choose(&cands, &fronts, &p, Outputs::Both, w, None);
        assert_eq!(got, Some(([4.0, 0.0], None)));
    }

    #[test]
    fn with_one_output_off_its_term_is_left_out() {
        let fronts = [asked(1.0, 1.0), asked(4.0, 4.0)];
        // The map says the first, the waypoint the second (0.25 per metre: 0.9 - 0.75 against
        // 0.3 with both).
        let p = Prediction {
            map: vec![Some(0.9), Some(0.3)],
            waypoint: Some([4.0, 0.0]),
        };
        let both = choose(&[], &fronts, &p, Outputs::Both, weights(), None);
        assert_eq!(both, Some(([4.0, 0.0], None)));
        let map = choose(&[], &fronts, &p, Outputs::Map, weights(), None);
        assert_eq!(map, Some(([1.0, 0.0], None)));
        let wp = choose(&[], &fronts, &p, Outputs::Waypoints, weights(), None);
        assert_eq!(wp, Some(([4.0, 0.0], None)));
        // With the map off, a candidate's cosine (>= 0 always beats a frontier's distance
        // term, <= 0): the candidates come first, as retrieval has them.
        let cands = [candidate(0.5, [9.0, 9.0], 20.0)];
        let wp = choose(&cands, &fronts, &p, Outputs::Waypoints, weights(), None);
        assert_eq!(wp, Some(([9.1, 9.0], Some([9.0, 9.0]))));
    }

    #[test]
    fn nothing_predicted_scores_the_lowest_cosine_and_no_option_is_none() {
        let fronts = [asked(1.0, 1.0), asked(4.0, 4.0)];
        let p = Prediction {
            map: vec![None, Some(-0.5)],
            waypoint: None,
        };
        let got = choose(&[], &fronts, &p, Outputs::Map, weights(), None);
        assert_eq!(got, Some(([4.0, 0.0], None)));
        // Equal scores: the nearer frontier.
        let p = Prediction {
            map: vec![None, None],
            waypoint: None,
        };
        let got = choose(&[], &fronts, &p, Outputs::Map, weights(), None);
        assert_eq!(got, Some(([1.0, 0.0], None)));
        assert_eq!(choose(&[], &[], &p, Outputs::Both, weights(), None), None);
    }

    #[test]
    fn a_frontier_scores_its_best_place_less_the_weight_per_metre_from_its_target() {
        let targets = [[1.0, 1.0], [5.0, 1.0]];
        // At the targets: the places are the targets, each frontier's score its own.
        let at_targets = Places {
            lattice: None,
            weight: 0.1,
        };
        let places = at_targets.asked([0.0, 0.0], &targets);
        assert_eq!(places, targets.to_vec());
        let got = at_targets.scores(&targets, &places, &[Some(0.3), None]);
        assert_eq!(got, vec![Some(0.3), None]);
        // The lattice of 2 m within 3 m of (1, 1) and of (5, 1): the points (2i + 1, 2j + 1)
        // within 3 m of either, shared; nearest the robot at (0, 0) first.
        let grid = Places {
            lattice: Some((2.0, 3.0)),
            weight: 0.1,
        };
        let places = grid.asked([0.0, 0.0], &targets);
        let mut want = vec![];
        for iy in -3..=3 {
            for ix in -3..=5 {
                let p = [(2 * ix + 1) as f32, (2 * iy + 1) as f32];
                let near = |t: [f32; 2]| (p[0] - t[0]).hypot(p[1] - t[1]) <= 3.0;
                if near(targets[0]) || near(targets[1]) {
                    want.push(p);
                }
            }
        }
        let norm = |p: &[f32; 2]| p[0].hypot(p[1]);
        assert_eq!(places.len(), want.len(), "{places:?}");
        assert!(want.iter().all(|w| places.contains(w)), "{places:?}");
        assert!(places.windows(2).all(|w| norm(&w[0]) <= norm(&w[1])));
        // The slicer's Q slots: spread evenly over them, nearest first.
        let len = places.len();
        let spread = [0, len / 3, 2 * len / 3].map(|i| places[i]);
        assert_eq!(lattice(&targets, [0.0, 0.0], 2.0, 3.0, 3), spread);
        // 0.6 at (3, 1), 2 m from both; 0.9 at (7, 1), 2 m from the second only: the first
        // scores 0.6 - 0.2, the second 0.9 - 0.2; nothing predicted anywhere: None.
        let map: Vec<Option<f32>> = places
            .iter()
            .map(|p| match p {
                [3.0, 1.0] => Some(0.6),
                [7.0, 1.0] => Some(0.9),
                _ => None,
            })
            .collect();
        let got = grid.scores(&targets, &places, &map);
        assert!((got[0].unwrap() - 0.4).abs() < 1e-6, "{got:?}");
        assert!((got[1].unwrap() - 0.7).abs() < 1e-6, "{got:?}");
        let none = grid.scores(&targets, &places, &vec![None; places.len()]);
        assert_eq!(none, vec![None, None]);
    }

    #[test]
    fn the_subgoal_chosen_last_is_kept_unless_another_beats_it_by_the_margin() {
        let fronts = [asked(1.0, 1.0), asked(4.0, 4.0)];
        let p = Prediction {
            map: vec![Some(0.5), Some(0.4)],
            waypoint: None,
        };
        let w = Weights {
            switch_margin: 0.15,
            ..weights()
        };
        // Chosen last near the second (within 1 m): 0.4 + 0.15 beats 0.5.
        let got = choose(&[], &fronts, &p, Outputs::Map, w, Some([4.5, 0.5]));
        assert_eq!(got, Some(([4.0, 0.0], None)));
        // Farther than 1 m from it, or with no margin, the better score wins.
        let got = choose(&[], &fronts, &p, Outputs::Map, w, Some([5.0, 1.0]));
        assert_eq!(got, Some(([1.0, 0.0], None)));
        let got = choose(&[], &fronts, &p, Outputs::Map, weights(), Some([4.0, 0.0]));
        assert_eq!(got, Some(([1.0, 0.0], None)));
        // A candidate kept (its cell is what was chosen): 0.4 + 0.15 beats 0.5.
        let cands = [candidate(0.4, [9.0, 9.0], 20.0)];
        let got = choose(&cands, &fronts, &p, Outputs::Map, w, Some([9.1, 9.0]));
        assert_eq!(got, Some(([9.1, 9.0], Some([9.0, 9.0]))));
    }
}
