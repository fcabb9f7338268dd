//! Hard homes: 10 to 26 rooms over 200 to 450 m² off a spine corridor. Each side of the corridor
//! is cut into rooms by binary space partition (one door per cut, so the rooms of a side form a
//! tree), and only one or two of a side's rooms open onto the corridor: the others are reached
//! through them, and the leaves of the tree are dead ends. Room types follow size and draw;
//! furniture and goal categories follow the room-type probabilities of `semantics.rs`, and a
//! goal is placed, where the room allows, out of sight from outside the room's doors.

use crate::tensor::random::SplitMix;

use super::scene::{
    cut_walls, furnish, outer_walls, partition, Cut, Homes, Item, Room, RoomType, Scene,
};
use super::semantics::{bathrooms, goal_probability};

const CORRIDOR_WIDTH: [f32; 2] = [1.3, 1.6];
const ROOMS: std::ops::RangeInclusive<usize> = 10..=26;
const AREA: std::ops::RangeInclusive<f32> = 200.0..=450.0;
/// How far outside a door the points lie from which a goal must not be seen (m).
const LOOKOUT: [f32; 2] = [0.8, 2.2];

/// The hard home of `seed`.
pub fn generate(seed: u64) -> Scene {
    let mut rng = SplitMix::named(seed, "hard home");
    loop {
        if let Some(scene) = attempt(seed, &mut rng) {
            return scene;
        }
    }
}

/// One draw of a layout; None when its room count or area is out of range.
fn attempt(seed: u64, rng: &mut SplitMix) -> Option<Scene> {
    let size = [rng.range(20.0, 28.0), rng.range(11.0, 16.5)];
    let area = size[0] * size[1];
    if !AREA.contains(&area) {
        return None;
    }
    let width = rng.range(CORRIDOR_WIDTH[0], CORRIDOR_WIDTH[1]);
    let y0 = size[1] * rng.range(0.38, 0.55) - width / 2.0;
    let y1 = y0 + width;
    if y0 < 2.6 || size[1] - y1 < 2.6 {
        return None;
    }
    let (mut south, mut north, mut cuts) = (vec![], vec![], vec![]);
    partition([0.0, 0.0], [size[0], y0], 0, rng, &mut south, &mut cuts);
    partition([0.0, y1], [size[0], size[1]], 0, rng, &mut north, &mut cuts);
    if !ROOMS.contains(&(south.len() + north.len() + 1)) {
        return None;
    }
    // Each side opens onto the corridor through one or two of the rooms along it.
    for (side, edge) in [(&south, y0), (&north, y1)] {
        let mut along: Vec<&([f32; 2], [f32; 2])> = side
            .iter()
            .filter(|(min, max)| (max[1] - edge).abs() < 1e-4 || (min[1] - edge).abs() < 1e-4)
            .collect();
        let n = if along.len() >= 3 && rng.unit() < 0.5 {
            2
        } else {
            1
        };
        let mut doors = vec![];
        for _ in 0..n {
            let (min, max) = along.remove(rng.below(along.len()));
            let margin = 0.6 + 0.45;
            doors.push(rng.range(min[0] + margin, max[0] - margin));
        }
        cuts.push(Cut {
            axis: 1,
            pos: edge,
            lo: 0.0,
            hi: size[0],
            doors,
        });
    }
    let mut leaves: Vec<([f32; 2], [f32; 2])> = south.into_iter().chain(north).collect();
    let mut rooms = room_types(&leaves, rng);
    leaves.push(([0.0, y0], [size[0], y1]));
    rooms.push(Room {
        kind: RoomType::Corridor,
        min: [0.0, y0],
        max: [size[0], y1],
    });
    let mut walls = outer_walls(size);
    for c in &cuts {
        walls.extend(cut_walls(c));
    }
    let mut scene = Scene::from_parts(size, rooms, walls, vec![]);
    scene.seed = seed;
    scene.homes = Homes::Hard;
    let doors: Vec<[f32; 2]> = cuts.iter().flat_map(Cut::door_points).collect();
    for r in 0..scene.rooms.len() {
        let lookouts = lookouts(&scene.rooms[r], &cuts);
        let items = items(scene.rooms[r].kind);
        furnish(&mut scene, r, &doors, &lookouts, &items, rng);
        scene.index();
    }
    Some(scene)
}

/// Room types: the largest room is the living room, the next the kitchen, the smallest one or
/// two bathrooms, long narrow ones hallways; the rest are bedrooms (at least one) or offices.
fn room_types(leaves: &[([f32; 2], [f32; 2])], rng: &mut SplitMix) -> Vec<Room> {
    let area = |i: usize| {
        let (a, b) = leaves[i];
        (b[0] - a[0]) * (b[1] - a[1])
    };
    let mut order: Vec<usize> = (0..leaves.len()).collect();
    order.sort_by(|&a, &b| area(b).total_cmp(&area(a)));
    let bathrooms = bathrooms(leaves.len());
    let mut kinds = vec![RoomType::Bedroom; leaves.len()];
    let mut bedrooms = 0;
    for (rank, &i) in order.iter().enumerate() {
        let (a, b) = leaves[i];
        let (w, h) = (b[0] - a[0], b[1] - a[1]);
        kinds[i] = if rank == 0 {
            RoomType::LivingRoom
        } else if rank == 1 {
            RoomType::Kitchen
        } else if rank >= order.len() - bathrooms {
            RoomType::Bathroom
        } else if w.max(h) / w.min(h) > 2.2 && w.min(h) < 2.8 {
            RoomType::Corridor
        } else if bedrooms == 0 || rng.unit() < 0.6 {
            bedrooms += 1;
            RoomType::Bedroom
        } else {
            RoomType::Office
        };
    }
    leaves
        .iter()
        .zip(kinds)
        .map(|(&(min, max), kind)| Room { kind, min, max })
        .collect()
}

/// Points outside the room's doors, in the rooms they open onto, from which its goals are
/// kept out of sight.
fn lookouts(room: &Room, cuts: &[Cut]) -> Vec<[f32; 2]> {
    let mut out = vec![];
    for c in cuts {
        let a = c.axis;
        for p in c.door_points() {
            let within = p[1 - a] > room.min[1 - a] && p[1 - a] < room.max[1 - a];
            let outward = if (p[a] - room.max[a]).abs() < 1e-3 {
                1.0
            } else if (p[a] - room.min[a]).abs() < 1e-3 {
                -1.0
            } else {
                continue;
            };
            if !within {
                continue;
            }
            let at = |along: f32, across: f32| {
                let mut q = p;
                q[a] += outward * along;
                q[1 - a] += across;
                q
            };
            out.extend([
                at(LOOKOUT[0], 0.0),
                at(LOOKOUT[1], 0.0),
                at(1.5, -0.9),
                at(1.5, 0.9),
            ]);
        }
    }
    out
}

/// What a room of `kind` holds in a hard home; goal categories at their `goal_probability`
/// (chairs come with a table or desk, or as an armchair in a living room).
fn items(kind: RoomType) -> Vec<Item> {
    let [chair, sofa, plant, bed, toilet, tv] = goal_probability(kind);
    let armchair: Item = ("chair", [0.7, 0.7], [0.0, 0.9], false, chair);
    let sofa: Item = ("sofa", [2.0, 0.9], [0.0, 0.85], true, sofa);
    let plant: Item = ("plant", [0.35, 0.35], [0.0, 0.8], true, plant);
    let tv: Item = ("tv", [1.3, 0.45], [0.0, 0.5], true, tv);
    let desk = |p: f32| -> Item { ("desk", [1.3, 0.65], [0.0, 0.75], true, p) };
    let cabinet = |p: f32| -> Item { ("cabinet", [0.9, 0.5], [0.0, 1.8], true, p) };
    match kind {
        RoomType::LivingRoom => vec![
            sofa,
            tv,
            ("coffee_table", [1.0, 0.6], [0.0, 0.45], false, 0.6),
            armchair,
            plant,
            ("bookshelf", [1.0, 0.35], [0.0, 1.9], true, 0.5),
        ],
        RoomType::Kitchen => vec![
            ("counter", [2.2, 0.6], [0.0, 0.9], true, 1.0),
            ("refrigerator", [0.7, 0.7], [0.0, 1.8], true, 0.95),
            ("table", [1.2, 0.8], [0.0, 0.75], false, chair),
            plant,
            tv,
        ],
        RoomType::Bedroom => vec![
            ("bed", [1.9, 1.3], [0.0, 0.6], true, bed),
            ("nightstand", [0.45, 0.4], [0.0, 0.55], true, 0.8),
            cabinet(0.6),
            desk(chair),
            sofa,
            plant,
            tv,
        ],
        RoomType::Bathroom => vec![
            ("toilet", [0.45, 0.7], [0.0, 0.75], true, toilet),
            ("sink", [0.6, 0.45], [0.0, 0.9], true, 0.95),
            ("bathtub", [1.6, 0.75], [0.0, 0.55], true, 0.5),
            plant,
        ],
        RoomType::Office => vec![
            desk(chair),
            desk(0.5 * chair),
            ("bookshelf", [1.0, 0.35], [0.0, 1.9], true, 0.6),
            cabinet(0.4),
            sofa,
            plant,
            tv,
        ],
        RoomType::Corridor => vec![plant, cabinet(0.3)],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::semantics::OTHER_ROOMS;

    #[test]
    fn the_other_rooms_shares_are_the_generators() {
        // Of the rooms that are not the living room, the kitchen or a bathroom, over train
        // homes: the shares `OTHER_ROOMS` states.
        let mut counts = [0usize; 3];
        for seed in 0..300 {
            let scene = generate(seed);
            for room in &scene.rooms[..scene.rooms.len() - 1] {
                if let Some(i) = OTHER_ROOMS.iter().position(|(k, _)| *k == room.kind) {
                    counts[i] += 1;
                }
            }
        }
        let total: usize = counts.iter().sum();
        for ((kind, share), n) in OTHER_ROOMS.iter().zip(counts) {
            let measured = n as f32 / total as f32;
            assert!(
                (measured - share).abs() < 0.03,
                "{kind:?}: {measured} against {share}"
            );
        }
    }
}
