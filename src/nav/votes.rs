//! Label votes: from which viewpoints each goal landmark's place was seen with the goal's label,
//! and from which with another label. A detector's confusion (a monitor taken for a tv) tends to
//! persist while the object is seen from the same place, as does a false detection on a wall, so
//! sightings from one viewpoint are one vote, and a place that other viewpoints see as
//! something else is not the goal.

use std::collections::{BTreeMap, HashMap};

use crate::memory::{same_category, Landmark};
use crate::perception::Detection;
use crate::robot::Pose;

/// A viewpoint: the robot's place in 1 m cells. Not the bearing and distance to the landmark,
/// since its centroid moves as points fuse into it, so that one place would give several.
type Viewpoint = [i32; 2];

fn viewpoint(pose: &Pose) -> Viewpoint {
    [pose.x.floor() as i32, pose.y.floor() as i32]
}

/// How near a landmark's centroid (m) a detection's centroid is at its place.
pub const SAME_PLACE: f32 = 0.75;

/// Share of a detection's points over a landmark's surface from which it counts as the same
/// object seen with another label.
const SAME_OBJECT: f32 = 0.5;

/// The looks at one landmark from one viewpoint: with the goal's label, with another, whether
/// the goal's label came from within the close range, and from which side of the landmark.
#[derive(Clone, Copy, Debug, Default)]
struct Looks {
    goal: u32,
    other: u32,
    close: bool,
    side: Side,
}

/// The side of a landmark a viewpoint looks from: the bearing from its centroid in 45-degree
/// sectors. Neighbouring viewpoints on one side see it alike, and a detector's confusion
/// persists there as it does from one viewpoint; from another side it is a new look.
type Side = i8;

fn side(pose: &Pose, l: &Landmark) -> Side {
    let bearing = (pose.y - l.centroid[1]).atan2(pose.x - l.centroid[0]);
    (bearing / std::f32::consts::FRAC_PI_4).floor() as Side
}

impl Looks {
    /// The viewpoint's vote: the label it gave most often, another on a tie (a label that
    /// alternates as the robot turns on one spot is no confirmation, and a vote that flipped
    /// with it flipped the agent between approaching and exploring at every step).
    fn goal(self) -> bool {
        self.goal > self.other
    }
}

#[derive(Clone, Debug, Default)]
pub struct LabelVotes {
    votes: HashMap<u64, BTreeMap<Viewpoint, Looks>>,
}

/// The votes for one landmark.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct Tally {
    pub goal: usize,
    pub other: usize,
    /// Of the viewpoints that vote for the goal, those that saw it from close range...
    pub close: usize,
    /// ... and the sides of the landmark they saw it from.
    pub close_sides: usize,
}

impl Tally {
    /// Other labels from at least as many viewpoints as the goal's.
    pub fn contradicted(self) -> bool {
        self.other > 0 && self.other >= self.goal
    }
}

/// Whether `d` is at the place of `l`: its centroid within [`SAME_PLACE`] of the landmark's.
pub fn at(d: &Detection, l: &Landmark) -> bool {
    d.centroid()
        .is_some_and(|c| (c[0] - l.centroid[0]).hypot(c[1] - l.centroid[1]) < SAME_PLACE)
}

impl LabelVotes {
    pub fn clear(&mut self) {
        self.votes.clear();
    }

    /// Takes one observation: each landmark of the goal category gets a look from this
    /// viewpoint when a detection with the goal's label is at its place, or else one with
    /// another label is there and over its surface. A look with the goal's label counts as
    /// close when the robot is within `close` (m) of the landmark's nearest surface point.
    pub fn record(
        &mut self,
        pose: &Pose,
        landmarks: &[Landmark],
        detections: &[Detection],
        goal: &str,
        close: f32,
    ) {
        for l in landmarks
            .iter()
            .filter(|l| same_category(&l.category, goal))
        {
            let vote = if detections
                .iter()
                .any(|d| same_category(&d.category, goal) && at(d, l))
            {
                true
            } else if detections.iter().any(|d| {
                !same_category(&d.category, goal) && at(d, l) && l.covers(&d.points) >= SAME_OBJECT
            }) {
                false
            } else {
                continue;
            };
            let looks = self
                .votes
                .entry(l.id)
                .or_default()
                .entry(viewpoint(pose))
                .or_default();
            if vote {
                looks.goal += 1;
                if !looks.close && l.surface_distance(pose.x, pose.y) <= close {
                    (looks.close, looks.side) = (true, side(pose, l));
                }
            } else {
                looks.other += 1;
            }
        }
    }

    pub fn tally(&self, id: u64) -> Tally {
        let Some(v) = self.votes.get(&id) else {
            return Tally::default();
        };
        let goal = v.values().filter(|l| l.goal()).count();
        let close: Vec<Side> = v
            .values()
            .filter(|l| l.goal() && l.close)
            .map(|l| l.side)
            .collect();
        let mut sides = close.clone();
        sides.sort_unstable();
        sides.dedup();
        Tally {
            goal,
            other: v.len() - goal,
            close: close.len(),
            close_sides: sides.len(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn landmark(category: &str, points: &[[f32; 3]]) -> Landmark {
        let mut m = crate::memory::LandmarkMemory::new(0.75, 0.8, 8);
        let d = Detection {
            category: category.into(),
            points: points.to_vec(),
            feature: vec![0.0; 2],
            confidence: 0.9,
        };
        m.observe(&[d], |_| false, 1);
        m.landmarks.remove(0)
    }

    fn detection(category: &str, points: &[[f32; 3]]) -> Detection {
        Detection {
            category: category.into(),
            points: points.to_vec(),
            feature: vec![0.0; 2],
            confidence: 0.6,
        }
    }

    #[test]
    fn one_viewpoint_is_one_vote_and_the_object_seen_as_another_is_a_vote_against() {
        // A monitor at (5, 5) taken for a tv: its landmark, and the same points seen again.
        let points: Vec<[f32; 3]> = (0..10).map(|i| [5.0 + 0.04 * i as f32, 5.0, 1.0]).collect();
        let tv = [landmark("tv", &points)];
        let id = tv[0].id;
        let mut votes = LabelVotes::default();
        let from = |x: f32, y: f32| Pose { x, y, yaw: 0.0 };
        let tally = |goal, other, close| Tally {
            goal,
            other,
            close,
            close_sides: close,
        };
        // Three looks with the tv label from one place (2.9 m west, beyond the close range of
        // 2 m) are one vote.
        for _ in 0..3 {
            votes.record(&from(2.1, 5.0), &tv, &[detection("TV", &points)], "tv", 2.0);
        }
        assert_eq!(votes.tally(id), tally(1, 0, 0));
        // From 0.8 m east the same points are a monitor.
        let east = from(6.2, 5.01);
        votes.record(&east, &tv, &[detection("monitor", &points)], "tv", 2.0);
        let t = votes.tally(id);
        assert_eq!(t, tally(1, 1, 0));
        assert!(t.contradicted());
        // A monitor beside it (0.5 m north, at its place but over none of its surface) says
        // nothing of this landmark, nor does a view without detections.
        let beside: Vec<[f32; 3]> = points.iter().map(|p| [p[0], p[1] + 0.5, p[2]]).collect();
        votes.record(
            &from(5.2, 2.0),
            &tv,
            &[detection("monitor", &beside)],
            "tv",
            2.0,
        );
        votes.record(&from(5.2, 8.0), &tv, &[], "tv", 2.0);
        assert_eq!(votes.tally(id), tally(1, 1, 0));
        // A viewpoint votes the label it gave most often, the other on a tie: a tv label
        // alternating with the monitor's does not turn it.
        votes.record(&east, &tv, &[detection("tv", &points)], "tv", 2.0);
        assert_eq!(votes.tally(id), tally(1, 1, 0));
        votes.record(&east, &tv, &[detection("tv", &points)], "tv", 2.0);
        assert_eq!(votes.tally(id), tally(2, 0, 1));
        // A third viewpoint with the goal's label, 2.5 m north: not close.
        votes.record(&from(5.2, 7.5), &tv, &[detection("tv", &points)], "tv", 2.0);
        let t = votes.tally(id);
        assert_eq!(t, tally(3, 0, 1));
        assert!(!t.contradicted());
        // Landmarks of other categories get no votes.
        let mut chair = landmark("chair", &points);
        chair.id = id + 1;
        votes.record(
            &east,
            std::slice::from_ref(&chair),
            &[detection("chair", &points)],
            "tv",
            2.0,
        );
        assert_eq!(votes.tally(chair.id), Tally::default());
    }

    #[test]
    fn close_viewpoints_on_one_side_of_a_landmark_are_one_side() {
        // A sofa along x from 5 to 7 at y = 5, its centroid at (6, 5).
        let points: Vec<[f32; 3]> = (0..21).map(|i| [5.0 + 0.1 * i as f32, 5.0, 0.5]).collect();
        let sofa = [landmark("sofa", &points)];
        let id = sofa[0].id;
        let mut votes = LabelVotes::default();
        let look = |votes: &mut LabelVotes, x: f32, y: f32| {
            let pose = Pose { x, y, yaw: 0.0 };
            votes.record(&pose, &sofa, &[detection("sofa", &points)], "sofa", 2.0);
        };
        // Three viewpoints south of it, 1.5 m off, bearings from -112 to -47 degrees: three
        // close votes from two sectors (-135 to -90 and -90 to -45).
        for x in [5.4, 6.4, 7.4] {
            look(&mut votes, x, 3.5);
        }
        let t = votes.tally(id);
        assert_eq!((t.goal, t.close, t.close_sides), (3, 3, 2), "{t:?}");
        // One from the north (bearing 90 degrees) is a third side; one 3 m off is not close.
        look(&mut votes, 6.1, 6.5);
        look(&mut votes, 6.1, 8.2);
        let t = votes.tally(id);
        assert_eq!((t.goal, t.close, t.close_sides), (5, 4, 3), "{t:?}");
    }
}
