//! Procedural indoor scenes from a seed: an apartment or an office cut into rooms by binary space
//! partition (every cut is a wall with one door, so every room is reachable), room types by size
//! and shape, and furniture placed as a home has it: beds in bedrooms, toilets in bathrooms,
//! sofas and TVs in living rooms, chairs at tables and desks, plants anywhere. Everything is an
//! axis-aligned box, so views are ray casts against boxes, the floor and the ceiling.

use crate::tensor::random::SplitMix;

/// The six ObjectNav goal categories.
pub const GOAL_CATEGORIES: [&str; 6] = ["chair", "sofa", "plant", "bed", "toilet", "tv"];
pub const WALL_HEIGHT: f32 = 2.6;
const WALL_THICKNESS: f32 = 0.1;
const DOOR_WIDTH: f32 = 0.9;
/// Space kept free around furniture, so the agent (0.36 m wide) can pass.
const CLEARANCE: f32 = 0.45;
/// Cell of the ray-casting grid (m).
const CAST_CELL: f32 = 0.5;
/// The eye height (m) from which hidden goals are placed out of sight (the rig's cameras).
const EYE_HEIGHT: f32 = 0.88;

/// Instance ids of surfaces in the instance images (0: nothing); objects count from
/// [`FIRST_OBJECT`].
pub const FLOOR: u32 = 1;
pub const CEILING: u32 = 2;
pub const WALL: u32 = 3;
pub const FIRST_OBJECT: u32 = 16;
/// In hard homes each room's floor and walls have ids of their own, from here: room `r`'s floor
/// is `ROOM_SURFACES + 2 r` and its walls `ROOM_SURFACES + 2 r + 1`.
pub const ROOM_SURFACES: u32 = 1 << 24;

/// Which homes a scene seed makes: `easy` (the first benchmark's small apartments and offices)
/// or `hard` (10 to 26 rooms off corridors, room-typed surfaces, hidden goals, a detector that
/// confuses categories). An episode file carries it.
#[derive(
    Clone,
    Copy,
    Debug,
    Default,
    PartialEq,
    Eq,
    Hash,
    serde::Serialize,
    serde::Deserialize,
    clap::ValueEnum,
)]
#[serde(rename_all = "snake_case")]
pub enum Homes {
    #[default]
    Easy,
    Hard,
}

impl Homes {
    pub fn name(self) -> &'static str {
        match self {
            Self::Easy => "easy",
            Self::Hard => "hard",
        }
    }

    pub fn is_easy(&self) -> bool {
        *self == Self::Easy
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RoomType {
    LivingRoom,
    Bedroom,
    Bathroom,
    Kitchen,
    Office,
    Corridor,
}

impl RoomType {
    pub fn name(self) -> &'static str {
        match self {
            Self::LivingRoom => "living_room",
            Self::Bedroom => "bedroom",
            Self::Bathroom => "bathroom",
            Self::Kitchen => "kitchen",
            Self::Office => "office",
            Self::Corridor => "corridor",
        }
    }
}

/// An axis-aligned box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Box3 {
    pub min: [f32; 3],
    pub max: [f32; 3],
}

impl Box3 {
    fn footprint(min: [f32; 2], max: [f32; 2], z: [f32; 2]) -> Self {
        Self {
            min: [min[0], min[1], z[0]],
            max: [max[0], max[1], z[1]],
        }
    }

    /// Distance in the floor plane from (x, y) to the box's footprint (0 inside).
    pub fn distance_2d(&self, x: f32, y: f32) -> f32 {
        let dx = (self.min[0] - x).max(x - self.max[0]).max(0.0);
        let dy = (self.min[1] - y).max(y - self.max[1]).max(0.0);
        dx.hypot(dy)
    }

    fn overlaps_2d(&self, o: &Box3, margin: f32) -> bool {
        self.min[0] < o.max[0] + margin
            && o.min[0] < self.max[0] + margin
            && self.min[1] < o.max[1] + margin
            && o.min[1] < self.max[1] + margin
    }

    pub fn centre(&self) -> [f32; 3] {
        std::array::from_fn(|i| 0.5 * (self.min[i] + self.max[i]))
    }

    /// The points a line of sight aims at: the centre, the top, and a point near each corner
    /// of the footprint (at the centre's height).
    pub fn sight_points(&self) -> [[f32; 3]; 6] {
        let c = self.centre();
        let (mx, my) = (
            0.3 * (self.max[0] - self.min[0]),
            0.3 * (self.max[1] - self.min[1]),
        );
        let corner = |sx: f32, sy: f32| [c[0] + sx * mx, c[1] + sy * my, c[2]];
        [
            c,
            [c[0], c[1], self.max[2] - 0.02],
            corner(-1.0, -1.0),
            corner(1.0, -1.0),
            corner(-1.0, 1.0),
            corner(1.0, 1.0),
        ]
    }

    /// Where the ray `o + t d` enters the box, with the axis of the face it enters through.
    fn enter(&self, o: [f32; 3], inv: [f32; 3]) -> Option<(f32, usize)> {
        let (mut t0, mut t1, mut axis) = (0.0f32, f32::INFINITY, 0);
        for i in 0..3 {
            let (a, b) = ((self.min[i] - o[i]) * inv[i], (self.max[i] - o[i]) * inv[i]);
            let (near, far) = if a < b { (a, b) } else { (b, a) };
            // NaN (a ray parallel to a face, starting on it) leaves the interval as it is.
            if near > t0 {
                (t0, axis) = (near, i);
            }
            if far < t1 {
                t1 = far;
            }
        }
        (t0 <= t1).then_some((t0, axis))
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Room {
    pub kind: RoomType,
    pub min: [f32; 2],
    pub max: [f32; 2],
}

#[derive(Clone, Debug, PartialEq)]
pub struct Object {
    /// Instance id in the instance images.
    pub id: u32,
    pub category: &'static str,
    pub bounds: Box3,
    pub room: usize,
}

/// A ray's first hit: distance in units of the ray direction, instance id, and the axis of the
/// face hit (2 for floor and ceiling).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    pub t: f32,
    pub id: u32,
    pub axis: usize,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    pub seed: u64,
    pub homes: Homes,
    /// The outline spans `[0, size[0]] x [0, size[1]]`.
    pub size: [f32; 2],
    pub rooms: Vec<Room>,
    pub walls: Vec<Box3>,
    pub objects: Vec<Object>,
    /// Per cast-grid cell, the solids (walls then objects, as `solid` numbers them) over it.
    cells: Vec<Vec<u32>>,
    /// Per cast-grid cell, the rooms over it, for `room_at`.
    room_cells: Vec<Vec<u8>>,
    grid: [usize; 2],
}

/// A cut of the partition: the wall at `pos` along `axis`, spanning `lo..hi` across it, with
/// doors centred at `doors`.
pub(super) struct Cut {
    pub axis: usize,
    pub pos: f32,
    pub lo: f32,
    pub hi: f32,
    pub doors: Vec<f32>,
}

impl Cut {
    /// The centres of its doors in the floor plane.
    pub fn door_points(&self) -> impl Iterator<Item = [f32; 2]> + '_ {
        self.doors.iter().map(|&d| {
            let mut p = [0.0; 2];
            p[self.axis] = self.pos;
            p[1 - self.axis] = d;
            p
        })
    }
}

impl Scene {
    /// The easy home of `seed`.
    pub(super) fn easy(seed: u64) -> Self {
        let mut rng = SplitMix::named(seed, "scene");
        let office = rng.unit() < 0.25;
        let size = [rng.range(7.0, 12.0), rng.range(6.0, 9.0)];
        let (mut leaves, mut cuts) = (vec![], vec![]);
        partition([0.0; 2], size, 0, &mut rng, &mut leaves, &mut cuts);
        let rooms = room_types(&leaves, office);
        let mut walls = outer_walls(size);
        for c in &cuts {
            walls.extend(cut_walls(c));
        }
        let mut scene = Self {
            seed,
            homes: Homes::Easy,
            size,
            rooms,
            walls,
            objects: vec![],
            cells: vec![],
            room_cells: vec![],
            grid: [0; 2],
        };
        let doors: Vec<[f32; 2]> = cuts.iter().flat_map(Cut::door_points).collect();
        for r in 0..scene.rooms.len() {
            let items = contents(scene.rooms[r].kind);
            furnish(&mut scene, r, &doors, &[], items, &mut rng);
        }
        scene.index();
        scene
    }

    /// A scene from given parts (for closed-form layouts).
    pub fn from_parts(
        size: [f32; 2],
        rooms: Vec<Room>,
        walls: Vec<Box3>,
        objects: Vec<Object>,
    ) -> Self {
        let mut s = Self {
            seed: 0,
            homes: Homes::Easy,
            size,
            rooms,
            walls,
            objects,
            cells: vec![],
            room_cells: vec![],
            grid: [0; 2],
        };
        s.index();
        s
    }

    /// An empty rectangular room with walls around `[0, size]`.
    pub fn empty_room(size: [f32; 2]) -> Self {
        Self::from_parts(
            size,
            vec![Room {
                kind: RoomType::LivingRoom,
                min: [0.0; 2],
                max: size,
            }],
            outer_walls(size),
            vec![],
        )
    }

    /// The object with instance `id`.
    pub fn object(&self, id: u32) -> Option<&Object> {
        id.checked_sub(FIRST_OBJECT)
            .and_then(|i| self.objects.get(i as usize))
    }

    /// What an instance id is: an object's category or a surface type.
    pub fn class_of(&self, id: u32) -> &'static str {
        match id {
            FLOOR => "floor",
            CEILING => "ceiling",
            WALL => "wall",
            _ if id >= ROOM_SURFACES => {
                let s = (id - ROOM_SURFACES) as usize;
                self.rooms
                    .get(s / 2)
                    .map_or("nothing", |r| surface_class(r.kind, s % 2 == 1))
            }
            _ => self.object(id).map_or("nothing", |o| o.category),
        }
    }

    /// The room that holds the point (x, y), if any (the first of two that share a wall).
    pub fn room_at(&self, x: f32, y: f32) -> Option<usize> {
        let [cx, cy] = self.cell_of(x, y);
        self.room_cells[cy * self.grid[0] + cx]
            .iter()
            .map(|&r| usize::from(r))
            .find(|&r| {
                let r = &self.rooms[r];
                x >= r.min[0] && x <= r.max[0] && y >= r.min[1] && y <= r.max[1]
            })
    }

    fn solid(&self, i: u32) -> (&Box3, u32) {
        let i = i as usize;
        match self.walls.get(i) {
            Some(w) => (w, WALL),
            None => {
                let o = &self.objects[i - self.walls.len()];
                (&o.bounds, o.id)
            }
        }
    }

    pub(super) fn index(&mut self) {
        self.grid = [
            ((self.size[0] + 1.0) / CAST_CELL).ceil() as usize + 1,
            ((self.size[1] + 1.0) / CAST_CELL).ceil() as usize + 1,
        ];
        self.cells = vec![vec![]; self.grid[0] * self.grid[1]];
        self.room_cells = vec![vec![]; self.grid[0] * self.grid[1]];
        for (r, room) in self.rooms.iter().enumerate() {
            let (lo, hi) = (
                self.cell_of(room.min[0], room.min[1]),
                self.cell_of(room.max[0], room.max[1]),
            );
            for y in lo[1]..=hi[1] {
                for x in lo[0]..=hi[0] {
                    self.room_cells[y * self.grid[0] + x].push(r as u8);
                }
            }
        }
        let n = (self.walls.len() + self.objects.len()) as u32;
        for i in 0..n {
            let b = *self.solid(i).0;
            let (lo, hi) = (
                self.cell_of(b.min[0], b.min[1]),
                self.cell_of(b.max[0], b.max[1]),
            );
            for y in lo[1]..=hi[1] {
                for x in lo[0]..=hi[0] {
                    self.cells[y * self.grid[0] + x].push(i);
                }
            }
        }
    }

    /// The cast-grid cell of a point, clamped to the grid (which starts at -0.5 m).
    fn cell_of(&self, x: f32, y: f32) -> [usize; 2] {
        // A cast of a non-negative float truncates, which is its floor (and no libm call).
        let c = |v: f32, n: usize| (((v + 0.5) / CAST_CELL).max(0.0) as usize).min(n - 1);
        [c(x, self.grid[0]), c(y, self.grid[1])]
    }

    /// The first hit of the ray `o + t d`, `0 < t <= max_t`: a wall, an object, the floor or
    /// the ceiling; in hard homes a floor or wall is the surface of the room the hit is in.
    pub fn cast(&self, o: [f32; 3], d: [f32; 3], max_t: f32) -> Option<Hit> {
        let hit = self.cast_solids(o, d, max_t)?;
        if self.homes.is_easy() || !matches!(hit.id, FLOOR | WALL) {
            return Some(hit);
        }
        // A wall's face lies 5 cm inside the room it faces, so the hit point names the room.
        Some(
            match self.room_at(o[0] + hit.t * d[0], o[1] + hit.t * d[1]) {
                Some(r) => Hit {
                    id: ROOM_SURFACES + 2 * r as u32 + u32::from(hit.id == WALL),
                    ..hit
                },
                None => hit,
            },
        )
    }

    /// A 2-D walk over the cast grid tests only the solids over each cell.
    fn cast_solids(&self, o: [f32; 3], d: [f32; 3], max_t: f32) -> Option<Hit> {
        let inv = [1.0 / d[0], 1.0 / d[1], 1.0 / d[2]];
        let mut best = match d[2] {
            z if z < 0.0 => Some(Hit {
                t: -o[2] / z,
                id: FLOOR,
                axis: 2,
            }),
            z if z > 0.0 => Some(Hit {
                t: (WALL_HEIGHT - o[2]) / z,
                id: CEILING,
                axis: 2,
            }),
            _ => None,
        }
        .filter(|h| h.t <= max_t);
        let limit = best.map_or(max_t, |h| h.t);
        let [cx, cy] = self.cell_of(o[0], o[1]);
        let mut cell = [cx as i64, cy as i64];
        let step = [d[0].signum() as i64, d[1].signum() as i64];
        let boundary = |c: i64, s: i64| (c + i64::from(s > 0)) as f32 * CAST_CELL - 0.5;
        let next = |i: usize| {
            if d[i] == 0.0 {
                f32::INFINITY
            } else {
                (boundary(cell[i], step[i]) - o[i]) * inv[i]
            }
        };
        let mut t_next = [next(0), next(1)];
        let t_delta = [(CAST_CELL * inv[0]).abs(), (CAST_CELL * inv[1]).abs()];
        loop {
            if cell[0] < 0
                || cell[1] < 0
                || cell[0] >= self.grid[0] as i64
                || cell[1] >= self.grid[1] as i64
            {
                return best;
            }
            for &s in &self.cells[cell[1] as usize * self.grid[0] + cell[0] as usize] {
                let (b, id) = self.solid(s);
                if let Some((t, axis)) = b.enter(o, inv) {
                    if t > 0.0 && t <= max_t && best.is_none_or(|h| t < h.t) {
                        best = Some(Hit { t, id, axis });
                    }
                }
            }
            let exit = t_next[0].min(t_next[1]);
            if best.is_some_and(|h| h.t <= exit) || exit > limit {
                return best;
            }
            let i = usize::from(t_next[1] < t_next[0]);
            cell[i] += step[i];
            t_next[i] += t_delta[i];
        }
    }
}

pub(super) fn outer_walls(size: [f32; 2]) -> Vec<Box3> {
    let h = WALL_THICKNESS / 2.0;
    let z = [0.0, WALL_HEIGHT];
    vec![
        Box3::footprint([-h, -h], [size[0] + h, h], z),
        Box3::footprint([-h, size[1] - h], [size[0] + h, size[1] + h], z),
        Box3::footprint([-h, -h], [h, size[1] + h], z),
        Box3::footprint([size[0] - h, -h], [size[0] + h, size[1] + h], z),
    ]
}

/// A cut's wall as boxes between its doors.
pub(super) fn cut_walls(c: &Cut) -> Vec<Box3> {
    let h = WALL_THICKNESS / 2.0;
    let z = [0.0, WALL_HEIGHT];
    let seg = |lo: f32, hi: f32| {
        let (mut a, mut b) = ([0.0; 2], [0.0; 2]);
        (a[c.axis], b[c.axis]) = (c.pos - h, c.pos + h);
        (a[1 - c.axis], b[1 - c.axis]) = (lo, hi);
        Box3::footprint(a, b, z)
    };
    let mut doors = c.doors.clone();
    doors.sort_by(f32::total_cmp);
    let mut spans = vec![];
    let mut lo = c.lo;
    for d in doors {
        spans.push((lo, d - DOOR_WIDTH / 2.0));
        lo = d + DOOR_WIDTH / 2.0;
    }
    spans.push((lo, c.hi));
    spans
        .into_iter()
        .filter(|(lo, hi)| hi - lo > 0.01)
        .map(|(lo, hi)| seg(lo, hi))
        .collect()
}

/// Binary space partition into rooms of at least 2.4 m a side; a cut avoids the doors on the
/// walls it meets.
pub(super) fn partition(
    min: [f32; 2],
    max: [f32; 2],
    depth: usize,
    rng: &mut SplitMix,
    leaves: &mut Vec<([f32; 2], [f32; 2])>,
    cuts: &mut Vec<Cut>,
) {
    let ext = [max[0] - min[0], max[1] - min[1]];
    let area = ext[0] * ext[1];
    let axis = usize::from(ext[1] > ext[0]);
    if depth >= 4 || ext[axis] < 4.8 || (depth >= 1 && area < 14.0) {
        leaves.push((min, max));
        return;
    }
    let o = 1 - axis;
    // Doors of earlier cuts that lie on this rectangle's sides across the cut.
    let blocked: Vec<f32> = cuts
        .iter()
        .filter(|c| c.axis == o && (c.pos - min[o]).abs().min((c.pos - max[o]).abs()) < 1e-4)
        .flat_map(|c| c.doors.iter().copied())
        .filter(|&d| d > min[axis] && d < max[axis])
        .collect();
    let pos = (0..16).find_map(|_| {
        let p = min[axis] + ext[axis] * rng.range(0.38, 0.62);
        blocked
            .iter()
            .all(|d| (d - p).abs() > DOOR_WIDTH / 2.0 + 0.2)
            .then_some(p)
    });
    let Some(pos) = pos else {
        leaves.push((min, max));
        return;
    };
    let door = rng.range(
        min[o] + 0.6 + DOOR_WIDTH / 2.0,
        max[o] - 0.6 - DOOR_WIDTH / 2.0,
    );
    cuts.push(Cut {
        axis,
        pos,
        lo: min[o],
        hi: max[o],
        doors: vec![door],
    });
    let (mut a_max, mut b_min) = (max, min);
    a_max[axis] = pos;
    b_min[axis] = pos;
    partition(min, a_max, depth + 1, rng, leaves, cuts);
    partition(b_min, max, depth + 1, rng, leaves, cuts);
}

/// Room types by size and shape: the largest is the living room (an office's main office), the
/// smallest the bathroom, long narrow ones corridors, the rest in a home's order.
fn room_types(leaves: &[([f32; 2], [f32; 2])], office: bool) -> Vec<Room> {
    let area = |i: usize| {
        let (a, b) = leaves[i];
        (b[0] - a[0]) * (b[1] - a[1])
    };
    let mut order: Vec<usize> = (0..leaves.len()).collect();
    order.sort_by(|&a, &b| area(b).total_cmp(&area(a)));
    let rest: &[RoomType] = if office {
        &[
            RoomType::Kitchen,
            RoomType::Office,
            RoomType::LivingRoom,
            RoomType::Office,
        ]
    } else {
        &[
            RoomType::Kitchen,
            RoomType::Bedroom,
            RoomType::Bedroom,
            RoomType::Office,
            RoomType::Bedroom,
        ]
    };
    let mut kinds = vec![RoomType::Office; leaves.len()];
    let mut next = 0;
    for (rank, &i) in order.iter().enumerate() {
        let (a, b) = leaves[i];
        let (w, h) = (b[0] - a[0], b[1] - a[1]);
        kinds[i] = if rank == 0 {
            if office {
                RoomType::Office
            } else {
                RoomType::LivingRoom
            }
        } else if rank == order.len() - 1 && order.len() >= 3 {
            RoomType::Bathroom
        } else if w.max(h) / w.min(h) > 2.2 && w.min(h) < 2.8 {
            RoomType::Corridor
        } else {
            next += 1;
            rest[(next - 1) % rest.len()]
        };
    }
    leaves
        .iter()
        .zip(kinds)
        .map(|(&(min, max), kind)| Room { kind, min, max })
        .collect()
}

/// What a room holds: (category, footprint w x d, z range, against a wall, probability).
pub(super) type Item = (&'static str, [f32; 2], [f32; 2], bool, f32);

fn contents(kind: RoomType) -> &'static [Item] {
    match kind {
        RoomType::LivingRoom => &[
            ("sofa", [2.0, 0.9], [0.0, 0.85], true, 1.0),
            ("tv", [1.4, 0.45], [0.0, 0.5], true, 0.9),
            ("table", [1.2, 0.8], [0.0, 0.75], false, 0.5),
            ("plant", [0.4, 0.4], [0.0, 0.9], true, 0.8),
            ("bookshelf", [1.0, 0.35], [0.0, 1.9], true, 0.5),
            ("plant", [0.4, 0.4], [0.0, 0.9], false, 0.3),
        ],
        RoomType::Bedroom => &[
            ("bed", [2.0, 1.6], [0.0, 0.6], true, 1.0),
            ("cabinet", [0.9, 0.5], [0.0, 1.8], true, 0.6),
            ("desk", [1.2, 0.6], [0.0, 0.75], true, 0.4),
            ("plant", [0.4, 0.4], [0.0, 0.9], true, 0.5),
            ("tv", [1.2, 0.4], [0.0, 0.5], true, 0.2),
        ],
        RoomType::Bathroom => &[
            ("toilet", [0.45, 0.7], [0.0, 0.75], true, 1.0),
            ("sink", [0.6, 0.45], [0.0, 0.9], true, 0.9),
            ("plant", [0.35, 0.35], [0.0, 0.7], true, 0.2),
        ],
        RoomType::Kitchen => &[
            ("counter", [2.0, 0.6], [0.0, 0.9], true, 1.0),
            ("refrigerator", [0.7, 0.7], [0.0, 1.8], true, 0.9),
            ("table", [1.2, 0.8], [0.0, 0.75], false, 0.8),
            ("plant", [0.4, 0.4], [0.0, 0.9], true, 0.3),
        ],
        RoomType::Office => &[
            ("desk", [1.4, 0.7], [0.0, 0.75], true, 1.0),
            ("desk", [1.4, 0.7], [0.0, 0.75], true, 0.5),
            ("bookshelf", [1.0, 0.35], [0.0, 1.9], true, 0.6),
            ("plant", [0.4, 0.4], [0.0, 0.9], true, 0.5),
            ("sofa", [1.8, 0.85], [0.0, 0.85], true, 0.2),
        ],
        RoomType::Corridor => &[
            ("plant", [0.4, 0.4], [0.0, 0.9], true, 0.5),
            ("cabinet", [0.8, 0.4], [0.0, 1.2], true, 0.3),
        ],
    }
}

/// Places a room's items; a table gets chairs around it, a desk one, a TV stand its TV. A goal
/// category's item is placed, where it can be, out of sight from every point of `lookouts`
/// (eye height), so that it is seen only from inside its room or close by.
pub(super) fn furnish(
    scene: &mut Scene,
    room: usize,
    doors: &[[f32; 2]],
    lookouts: &[[f32; 2]],
    items: &[Item],
    rng: &mut SplitMix,
) {
    let r = scene.rooms[room].clone();
    let inner = |m: f32| {
        let h = WALL_THICKNESS / 2.0 + m;
        ([r.min[0] + h, r.min[1] + h], [r.max[0] - h, r.max[1] - h])
    };
    // Inside the room, clear of the doors, and `CLEARANCE` from every object but `skip`.
    let free = |scene: &Scene, b: &Box3, skip: Option<u32>| {
        let (lo, hi) = inner(0.0);
        b.min[0] >= lo[0] - 1e-4
            && b.min[1] >= lo[1] - 1e-4
            && b.max[0] <= hi[0] + 1e-4
            && b.max[1] <= hi[1] + 1e-4
            && doors.iter().all(|d| b.distance_2d(d[0], d[1]) > 1.0)
            && scene
                .objects
                .iter()
                .filter(|o| Some(o.id) != skip)
                .all(|o| !b.overlaps_2d(&o.bounds, CLEARANCE))
    };
    let push = |scene: &mut Scene, category: &'static str, bounds: Box3| {
        let id = FIRST_OBJECT + scene.objects.len() as u32;
        scene.objects.push(Object {
            id,
            category,
            bounds,
            room,
        });
        id
    };
    for &(category, fp, z, wall, p) in items {
        if rng.unit() >= p {
            continue;
        }
        let (lo, hi) = inner(0.0);
        let hide = !lookouts.is_empty() && GOAL_CATEGORIES.contains(&category);
        let placed = (0..40).find_map(|attempt| {
            let (min, w, d) = if wall {
                // Against a wall, the long side runs along it.
                let side = rng.below(4);
                let (w, d) = if side < 2 {
                    (fp[0], fp[1])
                } else {
                    (fp[1], fp[0])
                };
                let min = match side {
                    0 => [rng.range(lo[0], hi[0] - w), lo[1]],
                    1 => [rng.range(lo[0], hi[0] - w), hi[1] - d],
                    2 => [lo[0], rng.range(lo[1], hi[1] - d)],
                    _ => [hi[0] - w, rng.range(lo[1], hi[1] - d)],
                };
                (min, w, d)
            } else {
                let (w, d) = if rng.unit() < 0.5 {
                    (fp[0], fp[1])
                } else {
                    (fp[1], fp[0])
                };
                let (a, b) = inner(0.6);
                let min = [
                    rng.range(a[0], (b[0] - w).max(a[0])),
                    rng.range(a[1], (b[1] - d).max(a[1])),
                ];
                (min, w, d)
            };
            let b = Box3::footprint(min, [min[0] + w, min[1] + d], z);
            let seen = |t: &Box3| lookouts.iter().any(|l| in_sight(scene, *l, t));
            // The last tries take any free place, so a small room still gets its goal.
            let hidden =
                !hide || attempt >= 30 || !seen(&if category == "tv" { screen(&b) } else { b });
            (free(scene, &b, None) && hidden).then_some(b)
        });
        let Some(b) = placed else { continue };
        match category {
            "tv" => {
                push(scene, "tv_stand", b);
                push(scene, "tv", screen(&b));
            }
            "table" | "desk" => {
                let table = push(scene, category, b);
                let c = b.centre();
                let seats = [
                    [c[0], b.min[1] - 0.3],
                    [c[0], b.max[1] + 0.3],
                    [b.min[0] - 0.3, c[1]],
                    [b.max[0] + 0.3, c[1]],
                ];
                let wanted = if category == "desk" {
                    1
                } else {
                    2 + rng.below(3)
                };
                let mut n = 0;
                for s in seats {
                    let chair = Box3::footprint(
                        [s[0] - 0.22, s[1] - 0.22],
                        [s[0] + 0.22, s[1] + 0.22],
                        [0.0, 0.9],
                    );
                    // A chair stands by its table but keeps clear of everything else.
                    if n < wanted && free(scene, &chair, Some(table)) {
                        push(scene, "chair", chair);
                        n += 1;
                    }
                }
                if category == "desk" && !scene.homes.is_easy() {
                    // A monitor on the desk, where a detector may take it for a TV.
                    let mut m = b;
                    let across = usize::from(b.max[0] - b.min[0] > b.max[1] - b.min[1]);
                    let c = 0.5 * (b.min[across] + b.max[across]);
                    (m.min[across], m.max[across]) = (c - 0.03, c + 0.03);
                    (m.min[2], m.max[2]) = (0.75, 1.15);
                    push(scene, "monitor", m);
                }
            }
            _ => {
                push(scene, category, b);
            }
        }
    }
}

/// A TV's screen on its stand: a thin box along the stand's long side.
fn screen(stand: &Box3) -> Box3 {
    let mut s = *stand;
    let across = usize::from(stand.max[0] - stand.min[0] > stand.max[1] - stand.min[1]);
    let c = 0.5 * (stand.min[across] + stand.max[across]);
    (s.min[across], s.max[across]) = (c - 0.05, c + 0.05);
    (s.min[2], s.max[2]) = (0.5, 1.2);
    s
}

/// Whether a box not yet in the scene would be in sight from eye height at `at`: a ray to one
/// of its sight points reaches it before anything in the scene.
fn in_sight(scene: &Scene, at: [f32; 2], b: &Box3) -> bool {
    let eye = [at[0], at[1], EYE_HEIGHT];
    b.sight_points().iter().any(|t| {
        let d = [t[0] - eye[0], t[1] - eye[1], t[2] - eye[2]];
        let Some((enter, _)) = b.enter(eye, d.map(|v| 1.0 / v)) else {
            return false;
        };
        scene.cast(eye, d, 1.5).is_none_or(|h| h.t > enter)
    })
}

/// The surface class of a room type's floor or wall, as the feature service names it.
pub fn surface_class(kind: RoomType, wall: bool) -> &'static str {
    match (kind, wall) {
        (RoomType::LivingRoom, false) => "living_room floor",
        (RoomType::LivingRoom, true) => "living_room wall",
        (RoomType::Bedroom, false) => "bedroom floor",
        (RoomType::Bedroom, true) => "bedroom wall",
        (RoomType::Bathroom, false) => "bathroom floor",
        (RoomType::Bathroom, true) => "bathroom wall",
        (RoomType::Kitchen, false) => "kitchen floor",
        (RoomType::Kitchen, true) => "kitchen wall",
        (RoomType::Office, false) => "office floor",
        (RoomType::Office, true) => "office wall",
        (RoomType::Corridor, false) => "corridor floor",
        (RoomType::Corridor, true) => "corridor wall",
    }
}
