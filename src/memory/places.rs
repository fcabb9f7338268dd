//! The place graph: nodes at visited places (a new one when the robot is farther than
//! `spacing` from every place), edges between consecutive places and between places that see
//! each other through known free space, and for each place the landmarks seen from it.

use std::collections::BTreeSet;

use super::{Occupancy, VoxelMap};

#[derive(Clone, Debug, PartialEq)]
pub struct Place {
    pub position: [f32; 3],
    pub landmarks: BTreeSet<u64>,
    pub first_visit: u64,
    pub last_visit: u64,
}

#[derive(Clone, Debug, Default, PartialEq)]
pub struct PlaceGraph {
    pub places: Vec<Place>,
    /// Undirected edges `(a, b)` with `a < b`.
    pub edges: BTreeSet<(usize, usize)>,
    pub spacing: f32,
    pub(crate) current: Option<usize>,
}

pub(crate) fn dist(a: [f32; 3], b: [f32; 3]) -> f32 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

impl PlaceGraph {
    pub fn new(spacing: f32) -> Self {
        Self {
            spacing,
            ..Self::default()
        }
    }

    /// Records the robot at `position` at `step`, seeing `landmarks`; returns its place. A new
    /// place links to the previous one, and to every place within `3 * spacing` that `map` shows
    /// in line of sight (no occupied voxel between them).
    pub fn visit(
        &mut self,
        position: [f32; 3],
        landmarks: &[u64],
        step: u64,
        map: &VoxelMap,
    ) -> usize {
        let near = (0..self.places.len())
            .filter(|&i| dist(self.places[i].position, position) <= self.spacing)
            .min_by(|&a, &b| {
                dist(self.places[a].position, position)
                    .total_cmp(&dist(self.places[b].position, position))
            });
        let id = match near {
            Some(i) => i,
            None => {
                self.places.push(Place {
                    position,
                    landmarks: BTreeSet::new(),
                    first_visit: step,
                    last_visit: step,
                });
                let id = self.places.len() - 1;
                for j in 0..id {
                    let pj = self.places[j].position;
                    if dist(pj, position) <= 3.0 * self.spacing && line_of_sight(map, pj, position)
                    {
                        self.edges.insert((j, id));
                    }
                }
                id
            }
        };
        if let Some(prev) = self.current.filter(|&p| p != id) {
            self.edges.insert((prev.min(id), prev.max(id)));
        }
        let place = &mut self.places[id];
        place.landmarks.extend(landmarks.iter().copied());
        place.last_visit = step;
        self.current = Some(id);
        id
    }

    /// Places linked to `place`.
    pub fn neighbours(&self, place: usize) -> Vec<usize> {
        self.edges
            .iter()
            .filter_map(|&(a, b)| {
                if a == place {
                    Some(b)
                } else if b == place {
                    Some(a)
                } else {
                    None
                }
            })
            .collect()
    }
}

/// Whether no occupied voxel lies between `a` and `b`.
pub fn line_of_sight(map: &VoxelMap, a: [f32; 3], b: [f32; 3]) -> bool {
    let mut clear = true;
    map.traverse(a, b, |k| clear &= map.occupancy(k) != Occupancy::Occupied);
    clear && map.occupancy(map.key(b)) != Occupancy::Occupied
}
