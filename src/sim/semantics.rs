//! What the hard homes know about rooms, in one place: which goal categories a room type holds
//! (and how often), how much a room's surfaces and furniture look like the goals that room type
//! usually holds (the feature service's affinities), and which categories a real detector
//! confuses. The README prints these tables; the generator, the feature service and the
//! detector read them from here.

use super::scene::RoomType;

/// The room types of a hard home, in the order the tables list them.
pub const ROOM_TYPES: [RoomType; 6] = [
    RoomType::LivingRoom,
    RoomType::Kitchen,
    RoomType::Bedroom,
    RoomType::Bathroom,
    RoomType::Office,
    RoomType::Corridor,
];

/// The probability that a room of a type holds at least one instance of a goal category
/// (the goal categories' order of `GOAL_CATEGORIES`: chair, sofa, plant, bed, toilet, tv).
pub fn goal_probability(kind: RoomType) -> [f32; 6] {
    match kind {
        RoomType::LivingRoom => [0.3, 0.95, 0.5, 0.0, 0.0, 0.85],
        RoomType::Kitchen => [0.85, 0.0, 0.25, 0.0, 0.0, 0.05],
        RoomType::Bedroom => [0.25, 0.1, 0.2, 1.0, 0.0, 0.2],
        RoomType::Bathroom => [0.0, 0.0, 0.1, 0.0, 1.0, 0.0],
        RoomType::Office => [0.9, 0.15, 0.3, 0.0, 0.0, 0.05],
        RoomType::Corridor => [0.0, 0.0, 0.25, 0.0, 0.0, 0.0],
    }
}

/// How much a class's feature leans towards the text features of goal categories: the class's
/// own direction plus these multiples of the goal directions, normalised. With unit, nearly
/// orthogonal directions, a weight `a` alone gives a cosine of `a / sqrt(1 + a^2)` with that
/// goal's text (0.3: 0.29, 0.45: 0.41, 0.6: 0.51). Classes not listed lean nowhere.
pub fn affinity(class: &str) -> &'static [(&'static str, f32)] {
    match class {
        "bathroom floor" | "bathroom wall" => &[("toilet", 0.45)],
        "bedroom floor" | "bedroom wall" => &[("bed", 0.4)],
        "living_room floor" | "living_room wall" => &[("sofa", 0.35), ("tv", 0.3)],
        "kitchen floor" | "kitchen wall" => &[("chair", 0.2)],
        "office floor" | "office wall" => &[("chair", 0.25)],
        "corridor floor" | "corridor wall" => &[("plant", 0.1)],
        "sink" => &[("toilet", 0.5)],
        "nightstand" => &[("bed", 0.45)],
        "tv_stand" => &[("tv", 0.5)],
        "monitor" => &[("tv", 0.6)],
        "coffee_table" => &[("sofa", 0.4)],
        "table" | "desk" => &[("chair", 0.4)],
        "bathtub" => &[("toilet", 0.4)],
        _ => &[],
    }
}

/// Categories a detector mistakes for others: (true category, reported category, rate).
pub const CONFUSIONS: [(&str, &str, f32); 10] = [
    ("chair", "sofa", 0.10),
    ("sofa", "chair", 0.10),
    ("tv", "monitor", 0.12),
    ("monitor", "tv", 0.20),
    ("table", "desk", 0.15),
    ("desk", "table", 0.15),
    ("counter", "table", 0.10),
    ("coffee_table", "table", 0.25),
    ("bathtub", "toilet", 0.05),
    ("sink", "toilet", 0.08),
];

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
