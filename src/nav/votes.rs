//! Label votes: from which viewpoints each goal landmark's place was seen with the goal's label,
//! and from which with another label. A detector's confusion (a monitor taken for a tv) tends to
//! persist while the object is seen from the same place, as does a false detection on a wall, so
//! sightings from one viewpoint are one vote, and a place that other viewpoints see as
//! something else is not the goal.

use std::collections::{BTreeMap, HashMap};

use crate::memory::{same_category, Detection, Landmark};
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

#[derive(Clone, Debug, Default)]
pub struct LabelVotes {
    /// Per landmark id, per viewpoint, whether the latest look from there gave the goal label.
    votes: HashMap<u64, BTreeMap<Viewpoint, bool>>,
}

/// The votes for one landmark.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Tally {
    pub goal: usize,
    pub other: usize,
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

    /// Takes one observation: each landmark of the goal category gets the vote of this
    /// viewpoint when a detection with the goal's label is at its place, or else one with
    /// another label is there and over its surface.
    pub fn record(
        &mut self,
        pose: &Pose,
        landmarks: &[Landmark],
        detections: &[Detection],
        goal: &str,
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
            self.votes
                .entry(l.id)
                .or_default()
                .insert(viewpoint(pose), vote);
        }
    }

    pub fn tally(&self, id: u64) -> Tally {
        let Some(v) = self.votes.get(&id) else {
            return Tally::default();
        };
        let goal = v.values().filter(|&&g| g).count();
        Tally {
            goal,
            other: v.len() - goal,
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
        // Three looks with the tv label from one place (3 m west) are one vote.
        for _ in 0..3 {
            votes.record(&from(2.1, 5.0), &tv, &[detection("TV", &points)], "tv");
        }
        assert_eq!(votes.tally(id), Tally { goal: 1, other: 0 });
        // From 1 m east the same points are a monitor.
        let east = from(6.2, 5.01);
        votes.record(&east, &tv, &[detection("monitor", &points)], "tv");
        let t = votes.tally(id);
        assert_eq!(t, Tally { goal: 1, other: 1 });
        assert!(t.contradicted());
        // A monitor beside it (0.5 m north, at its place but over none of its surface) says
        // nothing of this landmark, nor does a view without detections.
        let beside: Vec<[f32; 3]> = points.iter().map(|p| [p[0], p[1] + 0.5, p[2]]).collect();
        votes.record(&from(5.2, 2.0), &tv, &[detection("monitor", &beside)], "tv");
        votes.record(&from(5.2, 8.0), &tv, &[], "tv");
        assert_eq!(votes.tally(id), Tally { goal: 1, other: 1 });
        // The latest look from a viewpoint is its vote; a second viewpoint with the goal's
        // label outvotes the other.
        votes.record(&east, &tv, &[detection("tv", &points)], "tv");
        votes.record(&from(5.2, 7.5), &tv, &[detection("tv", &points)], "tv");
        let t = votes.tally(id);
        assert_eq!(t, Tally { goal: 3, other: 0 });
        assert!(!t.contradicted());
        // Landmarks of other categories get no votes.
        let mut chair = landmark("chair", &points);
        chair.id = id + 1;
        votes.record(
            &east,
            std::slice::from_ref(&chair),
            &[detection("chair", &points)],
            "tv",
        );
        assert_eq!(votes.tally(chair.id), Tally::default());
    }
}
