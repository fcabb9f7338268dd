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

/// The bathrooms of a hard home of `leaves` rooms besides the spine corridor: its smallest one
/// or two.
pub fn bathrooms(leaves: usize) -> usize {
    if leaves >= 9 {
        2
    } else {
        1
    }
}

/// What a hard home's room is when it is not the living room (the largest), the kitchen (the
/// next) or one of its [`bathrooms`] (the smallest): a hallway where it is long and narrow, else
/// a bedroom (at least one) or an office, at these shares over 300 train homes
/// (`hard_homes.rs`'s test measures them).
pub const OTHER_ROOMS: [(RoomType, f32); 3] = [
    (RoomType::Corridor, 0.03),
    (RoomType::Bedroom, 0.62),
    (RoomType::Office, 0.35),
];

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

/// Categories a CLIP-like encoder places near one another: in hard homes the members of a group
/// share a direction, so that any two of them have directions of cosine [`LOOK_ALIKE_COSINE`]
/// (the text features of the goals among them too), on top of the room leans of [`affinity`].
/// The groups are those of the detector's `CONFUSIONS`.
pub const LOOK_ALIKES: [&[&str]; 4] = [
    &["chair", "sofa"],
    &["tv", "monitor"],
    &["table", "desk", "counter", "coffee_table"],
    &["toilet", "sink", "bathtub"],
];

/// The cosine of two look-alikes' directions. CLIP ViT-B/32 scores an image against a related
/// wrong caption about halfway between its own caption and an unrelated one: in OpenAI's CLIP
/// notebook (`Interacting_with_CLIP.ipynb`) an astronaut photo scores 0.28 with its caption, 0.22
/// with a rocket's and 0.11 to 0.18 with unrelated ones; in CLIP issue 405 a vehicle photo 0.25
/// for "vehicle", 0.22 for "motor", 0.19 for "Computer". Measured from the unrelated level,
/// the related caption has (0.22 - 0.15) / (0.28 - 0.15) = 0.54 and (0.22 - 0.19) /
/// (0.25 - 0.19) = 0.5 of the match; here unrelated directions are orthogonal, so 0.5.
pub const LOOK_ALIKE_COSINE: f32 = 0.5;

/// How far each instance of a look-alike category leans towards the one the detector confuses it
/// with (`CONFUSIONS`): its direction is `(1 - t) own + t other` with `t ~ N(0, spread)` drawn per
/// instance, so the share past the midpoint (`t > 0.5`), nearer the other's text than its own,
/// is `1 - Phi(0.5 / spread)` = 3.2%. A CLIP check of a crop errs about that often: the margin
/// between related labels in the sources of [`LOOK_ALIKE_COSINE`] (0.03 to 0.06) over the spread
/// of the notebook's matching scores across images (0.28 to 0.35, about 0.025) gives 0.1% to
/// 11%, about 2% at the middle.
pub const LOOK_ALIKE_SPREAD: f32 = 0.27;

/// The look-alike group of a category.
pub fn look_alike_group(category: &str) -> Option<usize> {
    LOOK_ALIKES.iter().position(|g| g.contains(&category))
}

/// The category a detector confuses `category` with, if any.
pub fn confused_with(category: &str) -> Option<&'static str> {
    CONFUSIONS
        .iter()
        .find(|(from, _, _)| *from == category)
        .map(|&(_, to, _)| to)
}
