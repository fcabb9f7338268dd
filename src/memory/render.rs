//! A top-down picture of the memory as PNG: occupancy (white unknown, light grey free, dark
//! occupied, from the highest evidence in each column, or in a band of heights such as a robot's
//! body so that the floor does not darken everything), the place graph (blue), and the landmarks
//! (a coloured square each, labelled with their category).

use std::path::Path;

use crate::picture::{colour, Canvas};

use super::{Memory, MemoryError, Occupancy};

impl Memory {
    /// Writes the top-down PNG at `pixels_per_metre`, with one metre of margin; occupancy from
    /// the voxels whose centres lie within `heights` (metres), or from all.
    pub fn render(
        &self,
        path: &Path,
        pixels_per_metre: f32,
        heights: Option<[f32; 2]>,
    ) -> Result<(), MemoryError> {
        let err = |reason: String| MemoryError::File {
            path: path.to_path_buf(),
            reason,
        };
        let vs = self.voxels.voxel_size;
        let mut lo = [f32::INFINITY; 2];
        let mut hi = [f32::NEG_INFINITY; 2];
        let mut grow =
            |p: [f32; 2]| (0..2).for_each(|i| (lo[i], hi[i]) = (lo[i].min(p[i]), hi[i].max(p[i])));
        self.voxels
            .iter()
            .for_each(|(k, _)| grow([k[0] as f32 * vs, k[1] as f32 * vs]));
        self.places
            .places
            .iter()
            .for_each(|p| grow([p.position[0], p.position[1]]));
        self.landmarks
            .landmarks
            .iter()
            .for_each(|l| grow([l.centroid[0], l.centroid[1]]));
        if !lo[0].is_finite() {
            (lo, hi) = ([0.0; 2], [0.0; 2]);
        }
        let (lo, hi) = ([lo[0] - 1.0, lo[1] - 1.0], [hi[0] + 1.0, hi[1] + 1.0]);
        let (w, h) = (
            ((hi[0] - lo[0]) * pixels_per_metre).ceil() as usize,
            ((hi[1] - lo[1]) * pixels_per_metre).ceil() as usize,
        );
        if w.checked_mul(h).is_none_or(|n| n > 64 << 20) {
            return Err(err(format!(
                "a {w} x {h} picture is too large; lower the resolution"
            )));
        }
        let mut c = Canvas::new(w, h, [255; 3]);
        // y grows up in the world and down in the picture.
        let px = |x: f32, y: f32| {
            (
                ((x - lo[0]) * pixels_per_metre) as i64,
                ((hi[1] - y) * pixels_per_metre) as i64,
            )
        };
        let cell = ((vs * pixels_per_metre) / 2.0).floor().max(0.0) as i64;
        for pass in [Occupancy::Free, Occupancy::Occupied] {
            for (k, _) in self.voxels.iter() {
                let z = (k[2] as f32 + 0.5) * vs;
                let within = heights.is_none_or(|[lo, hi]| (lo..=hi).contains(&z));
                if within && self.voxels.occupancy(*k) == pass {
                    let (x, y) = px((k[0] as f32 + 0.5) * vs, (k[1] as f32 + 0.5) * vs);
                    c.fill(
                        x,
                        y,
                        cell,
                        if pass == Occupancy::Free {
                            [220, 220, 220]
                        } else {
                            [60, 60, 60]
                        },
                    );
                }
            }
        }
        let at = |i: usize| {
            let p = self.places.places[i].position;
            px(p[0], p[1])
        };
        for &(a, b) in &self.places.edges {
            c.line(at(a), at(b), [40, 90, 220]);
        }
        for i in 0..self.places.places.len() {
            let (x, y) = at(i);
            c.fill(x, y, 3, [40, 90, 220]);
        }
        for l in &self.landmarks.landmarks {
            let (x, y) = px(l.centroid[0], l.centroid[1]);
            c.fill(x, y, 4, colour(&l.category));
            c.text(x + 7, y - 5, &l.category, [0, 0, 0]);
        }
        c.save(path).map_err(err)
    }
}
