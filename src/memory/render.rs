//! A top-down picture of the memory as PNG: occupancy (white unknown, light grey free, dark
//! occupied, from the highest evidence in each column), the place graph (blue), and the
//! landmarks (a coloured square each, labelled with their category).

use std::path::Path;

use super::{Memory, MemoryError, Occupancy};

/// 3 x 5 glyphs, rows top to bottom, 3 bits each (left bit first), for a-z, 0-9 and '_'.
const GLYPHS: &str = "abcdefghijklmnopqrstuvwxyz0123456789_";
const FONT: [[u8; 5]; 37] = [
    [2, 5, 7, 5, 5],
    [6, 5, 6, 5, 6],
    [3, 4, 4, 4, 3],
    [6, 5, 5, 5, 6],
    [7, 4, 6, 4, 7],
    [7, 4, 6, 4, 4],
    [3, 4, 5, 5, 3],
    [5, 5, 7, 5, 5],
    [7, 2, 2, 2, 7],
    [1, 1, 1, 5, 2],
    [5, 5, 6, 5, 5],
    [4, 4, 4, 4, 7],
    [5, 7, 7, 5, 5],
    [6, 5, 5, 5, 5],
    [2, 5, 5, 5, 2],
    [6, 5, 6, 4, 4],
    [2, 5, 5, 6, 3],
    [6, 5, 6, 5, 5],
    [3, 4, 2, 1, 6],
    [7, 2, 2, 2, 2],
    [5, 5, 5, 5, 7],
    [5, 5, 5, 5, 2],
    [5, 5, 7, 7, 5],
    [5, 5, 2, 5, 5],
    [5, 5, 2, 2, 2],
    [7, 1, 2, 4, 7],
    [7, 5, 5, 5, 7],
    [2, 6, 2, 2, 7],
    [6, 1, 2, 4, 7],
    [6, 1, 2, 1, 6],
    [5, 5, 7, 1, 1],
    [7, 4, 6, 1, 6],
    [3, 4, 7, 5, 7],
    [7, 1, 2, 2, 2],
    [7, 5, 7, 5, 7],
    [7, 5, 7, 1, 6],
    [0, 0, 0, 0, 7],
];

struct Canvas {
    w: usize,
    h: usize,
    rgb: Vec<u8>,
}

impl Canvas {
    fn set(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if (0..self.w as i64).contains(&x) && (0..self.h as i64).contains(&y) {
            let i = (y as usize * self.w + x as usize) * 3;
            self.rgb[i..i + 3].copy_from_slice(&c);
        }
    }

    fn fill(&mut self, x: i64, y: i64, r: i64, c: [u8; 3]) {
        for dy in -r..=r {
            for dx in -r..=r {
                self.set(x + dx, y + dy, c);
            }
        }
    }

    fn line(&mut self, a: (i64, i64), b: (i64, i64), c: [u8; 3]) {
        let n = (b.0 - a.0).abs().max((b.1 - a.1).abs()).max(1);
        for i in 0..=n {
            self.set(a.0 + (b.0 - a.0) * i / n, a.1 + (b.1 - a.1) * i / n, c);
        }
    }

    /// Text at 2x scale; characters outside the font are left blank.
    fn text(&mut self, x: i64, y: i64, s: &str, c: [u8; 3]) {
        for (n, ch) in s.to_lowercase().chars().enumerate() {
            let Some(g) = GLYPHS.find(ch) else { continue };
            for (row, bits) in FONT[g].iter().enumerate() {
                for col in 0..3 {
                    if bits & (4 >> col) != 0 {
                        let (px, py) = (x + (n as i64 * 4 + col) * 2, y + row as i64 * 2);
                        self.fill(px, py, 0, c);
                        self.set(px + 1, py, c);
                        self.set(px, py + 1, c);
                        self.set(px + 1, py + 1, c);
                    }
                }
            }
        }
    }
}

/// A colour per category, stable across runs.
fn colour(category: &str) -> [u8; 3] {
    let h = category.bytes().fold(2166136261u32, |h, b| {
        (h ^ u32::from(b)).wrapping_mul(16777619)
    });
    [
        (h & 0xff) as u8 | 0x40,
        ((h >> 8) & 0xff) as u8 | 0x40,
        ((h >> 16) & 0x7f) as u8,
    ]
}

impl Memory {
    /// Writes the top-down PNG at `pixels_per_metre`, with one metre of margin.
    pub fn render(&self, path: &Path, pixels_per_metre: f32) -> Result<(), MemoryError> {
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
        if w * h > 64 << 20 {
            return Err(err(format!(
                "a {w} x {h} picture is too large; lower the resolution"
            )));
        }
        let mut c = Canvas {
            w,
            h,
            rgb: vec![255; w * h * 3],
        };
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
                if self.voxels.occupancy(*k) == pass {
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
        let file = std::fs::File::create(path).map_err(|e| err(e.to_string()))?;
        let mut enc = png::Encoder::new(std::io::BufWriter::new(file), w as u32, h as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header().map_err(|e| err(e.to_string()))?;
        writer
            .write_image_data(&c.rgb)
            .map_err(|e| err(e.to_string()))
    }
}
