//! Drawing for the PNG pictures (maps, episodes, views): a canvas with points, lines, boxes and
//! a 3 x 5 pixel font, written as PNG.

use std::path::Path;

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

/// An RGB picture to draw on; what falls outside is clipped.
pub struct Canvas {
    pub w: usize,
    pub h: usize,
    pub rgb: Vec<u8>,
}

impl Canvas {
    pub fn new(w: usize, h: usize, background: [u8; 3]) -> Self {
        Self {
            w,
            h,
            rgb: background.repeat(w * h),
        }
    }

    /// Writes the picture as an 8-bit RGB PNG.
    pub fn save(&self, path: &Path) -> Result<(), String> {
        let file = std::fs::File::create(path).map_err(|e| e.to_string())?;
        let mut enc =
            png::Encoder::new(std::io::BufWriter::new(file), self.w as u32, self.h as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header().map_err(|e| e.to_string())?;
        writer
            .write_image_data(&self.rgb)
            .map_err(|e| e.to_string())
    }

    /// A filled axis-aligned rectangle, corners included.
    pub fn rect(&mut self, a: (i64, i64), b: (i64, i64), c: [u8; 3]) {
        for y in a.1.min(b.1)..=a.1.max(b.1) {
            for x in a.0.min(b.0)..=a.0.max(b.0) {
                self.set(x, y, c);
            }
        }
    }

    pub fn set(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if (0..self.w as i64).contains(&x) && (0..self.h as i64).contains(&y) {
            let i = (y as usize * self.w + x as usize) * 3;
            self.rgb[i..i + 3].copy_from_slice(&c);
        }
    }

    /// The square of half-width `r` around (x, y), clipped to the picture: its cost is bounded
    /// by the picture whatever `r` is.
    pub fn fill(&mut self, x: i64, y: i64, r: i64, c: [u8; 3]) {
        let (w, h) = (self.w as i64, self.h as i64);
        for py in y.saturating_sub(r).max(0)..=y.saturating_add(r).min(h - 1) {
            for px in x.saturating_sub(r).max(0)..=x.saturating_add(r).min(w - 1) {
                self.set(px, py, c);
            }
        }
    }

    pub fn line(&mut self, a: (i64, i64), b: (i64, i64), c: [u8; 3]) {
        let n = (b.0 - a.0).abs().max((b.1 - a.1).abs()).max(1);
        for i in 0..=n {
            self.set(a.0 + (b.0 - a.0) * i / n, a.1 + (b.1 - a.1) * i / n, c);
        }
    }

    /// Text at 2x scale; characters outside the font are left blank.
    pub fn text(&mut self, x: i64, y: i64, s: &str, c: [u8; 3]) {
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
pub fn colour(category: &str) -> [u8; 3] {
    let h = category.bytes().fold(2166136261u32, |h, b| {
        (h ^ u32::from(b)).wrapping_mul(16777619)
    });
    [
        (h & 0xff) as u8 | 0x40,
        ((h >> 8) & 0xff) as u8 | 0x40,
        ((h >> 16) & 0x7f) as u8,
    ]
}
