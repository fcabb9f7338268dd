//! A scene from its seed, by which homes it is among: the easy homes (`scene.rs`) or the hard
//! ones (`hard_homes.rs`).

use super::scene::{Homes, Scene};

impl Scene {
    /// The scene of `seed` among `homes`.
    pub fn generate(seed: u64, homes: Homes) -> Self {
        match homes {
            Homes::Easy => Self::easy(seed),
            Homes::Hard => super::hard_homes::generate(seed),
        }
    }
}
