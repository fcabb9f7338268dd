//! Saving and loading the whole memory (voxels, landmarks, places), exactly: a little-endian
//! file of a magic word, a version, three sections, and a CRC-32 of everything before it. A
//! truncated or corrupt file is an error naming what was wrong.

use std::collections::BTreeSet;
use std::path::Path;

use super::{Landmark, LandmarkMemory, Memory, MemoryError, Place, PlaceGraph, Voxel, VoxelMap};

const MAGIC: &[u8; 8] = b"GLAMMEM\0";
const VERSION: u32 = 3;

#[derive(Default)]
struct Writer(Vec<u8>);

impl Writer {
    fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f32(&mut self, v: f32) {
        self.u32(v.to_bits());
    }
    fn f32s(&mut self, v: &[f32]) {
        self.u64(v.len() as u64);
        v.iter().for_each(|&x| self.f32(x));
    }
    fn point(&mut self, p: [f32; 3]) {
        p.iter().for_each(|&x| self.f32(x));
    }
    fn str(&mut self, s: &str) {
        self.u64(s.len() as u64);
        self.0.extend_from_slice(s.as_bytes());
    }
}

/// Reads fields, failing (not panicking) when the data ends early.
struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn take(&mut self, n: usize) -> Result<&[u8], String> {
        let end = self
            .at
            .checked_add(n)
            .filter(|&e| e <= self.b.len())
            .ok_or_else(|| {
                format!(
                    "ends at byte {} where {n} more were expected (truncated?)",
                    self.b.len()
                )
            })?;
        let s = &self.b[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn u32(&mut self) -> Result<u32, String> {
        Ok(u32::from_le_bytes(
            self.take(4)?.try_into().unwrap_or_default(),
        ))
    }
    fn u64(&mut self) -> Result<u64, String> {
        Ok(u64::from_le_bytes(
            self.take(8)?.try_into().unwrap_or_default(),
        ))
    }
    /// Every number a memory holds is finite; a NaN or infinity here is corruption.
    fn f32(&mut self) -> Result<f32, String> {
        let at = self.at;
        let v = f32::from_bits(self.u32()?);
        if v.is_finite() {
            Ok(v)
        } else {
            Err(format!("non-finite number {v} at byte {at} (corrupt?)"))
        }
    }
    /// A size or distance, which must be above zero.
    fn positive(&mut self, what: &str) -> Result<f32, String> {
        let v = self.f32()?;
        if v > 0.0 {
            Ok(v)
        } else {
            Err(format!("{what} {v}, expected a positive number (corrupt?)"))
        }
    }
    fn len(&mut self) -> Result<usize, String> {
        let n = self.u64()?;
        usize::try_from(n)
            .ok()
            .filter(|&n| n <= self.b.len())
            .ok_or_else(|| format!("length {n} is larger than the file (corrupt?)"))
    }
    fn f32s(&mut self) -> Result<Vec<f32>, String> {
        let n = self.len()?;
        (0..n).map(|_| self.f32()).collect()
    }
    fn point(&mut self) -> Result<[f32; 3], String> {
        Ok([self.f32()?, self.f32()?, self.f32()?])
    }
    fn str(&mut self) -> Result<String, String> {
        let n = self.len()?;
        String::from_utf8(self.take(n)?.to_vec())
            .map_err(|_| "a category name is not UTF-8 (corrupt?)".to_string())
    }
}

impl Memory {
    /// Writes the whole memory to `path`.
    pub fn save(&self, path: &Path) -> Result<(), MemoryError> {
        let mut w = Writer::default();
        w.0.extend_from_slice(MAGIC);
        w.u32(VERSION);
        let v = &self.voxels;
        w.f32(v.voxel_size);
        w.u64(v.d_f as u64);
        w.u64(v.len() as u64);
        for (k, x) in v.iter() {
            k.iter().for_each(|&c| w.u32(c as u32));
            w.u64(x.count);
            w.u32(x.hit_updates);
            w.u32(x.free_updates);
            w.u64(x.last_seen);
            w.f32s(&x.feature);
        }
        let l = &self.landmarks;
        w.f32(l.merge_distance);
        w.f32(l.miss_decay);
        w.u32(l.miss_limit);
        w.u64(l.next_id);
        w.u64(l.landmarks.len() as u64);
        for m in &l.landmarks {
            w.u64(m.id);
            w.str(&m.category);
            w.point(m.centroid);
            w.point(m.extent[0]);
            w.point(m.extent[1]);
            w.u64(m.surface.len() as u64);
            for (k, p) in &m.surface {
                k.iter().for_each(|&c| w.u32(c as u32));
                p.iter().for_each(|&x| w.f32(x));
            }
            w.f32s(&m.feature);
            w.f32(m.confidence);
            w.u32(m.observations);
            w.u64(m.first_seen);
            w.u64(m.last_seen);
            w.u32(m.missed);
        }
        let g = &self.places;
        w.f32(g.spacing);
        w.u64(g.current.map_or(u64::MAX, |c| c as u64));
        w.u64(g.places.len() as u64);
        for p in &g.places {
            w.point(p.position);
            w.u64(p.landmarks.len() as u64);
            p.landmarks.iter().for_each(|&id| w.u64(id));
            w.u64(p.first_visit);
            w.u64(p.last_visit);
        }
        w.u64(g.edges.len() as u64);
        for &(a, b) in &g.edges {
            w.u64(a as u64);
            w.u64(b as u64);
        }
        let crc = crc32fast::hash(&w.0);
        w.u32(crc);
        std::fs::write(path, w.0).map_err(|e| MemoryError::File {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })
    }

    /// Reads a memory written by [`Memory::save`].
    pub fn load(path: &Path) -> Result<Self, MemoryError> {
        let err = |reason: String| MemoryError::File {
            path: path.to_path_buf(),
            reason,
        };
        let b = std::fs::read(path).map_err(|e| err(e.to_string()))?;
        if b.len() < 16 || &b[..8] != MAGIC {
            return Err(err("not a GLaM memory file (bad magic or too short)".into()));
        }
        let (body, tail) = b.split_at(b.len() - 4);
        if crc32fast::hash(body) != u32::from_le_bytes(tail.try_into().unwrap_or_default()) {
            return Err(err(
                "checksum mismatch: the file is truncated or corrupt".into()
            ));
        }
        Self::parse(&mut Reader { b: body, at: 8 }).map_err(err)
    }

    fn parse(r: &mut Reader) -> Result<Self, String> {
        let version = r.u32()?;
        if version != VERSION {
            return Err(format!("version {version}, expected {VERSION}"));
        }
        let (voxel_size, d_f) = (r.positive("voxel size")?, r.len()?);
        let mut voxels = VoxelMap::new(voxel_size, d_f);
        for _ in 0..r.len()? {
            let key = [r.u32()? as i32, r.u32()? as i32, r.u32()? as i32];
            let (count, hit_updates, free_updates, last_seen) =
                (r.u64()?, r.u32()?, r.u32()?, r.u64()?);
            let feature = r.f32s()?;
            if !(feature.is_empty() && count == 0 || feature.len() == d_f) {
                return Err(format!(
                    "voxel {key:?} has {} feature values and {count} points, expected {d_f} (none before its first point)",
                    feature.len()
                ));
            }
            voxels.voxels.insert(
                key,
                Voxel {
                    feature,
                    count,
                    hit_updates,
                    free_updates,
                    last_seen,
                },
            );
        }
        let mut landmarks = LandmarkMemory::new(r.f32()?, r.f32()?, r.u32()?);
        landmarks.next_id = r.u64()?;
        for _ in 0..r.len()? {
            landmarks.landmarks.push(Landmark {
                id: r.u64()?,
                category: r.str()?,
                centroid: r.point()?,
                extent: [r.point()?, r.point()?],
                surface: (0..r.len()?)
                    .map(|_| {
                        let k = [r.u32()? as i32, r.u32()? as i32];
                        Ok((k, [r.f32()?, r.f32()?]))
                    })
                    .collect::<Result<_, String>>()?,
                feature: r.f32s()?,
                confidence: r.f32()?,
                observations: r.u32()?,
                first_seen: r.u64()?,
                last_seen: r.u64()?,
                missed: r.u32()?,
            });
        }
        let mut places = PlaceGraph::new(r.positive("place spacing")?);
        let current = r.u64()?;
        places.current = (current != u64::MAX).then_some(current as usize);
        for _ in 0..r.len()? {
            let position = r.point()?;
            let ids: BTreeSet<u64> = (0..r.len()?).map(|_| r.u64()).collect::<Result<_, _>>()?;
            places.places.push(Place {
                position,
                landmarks: ids,
                first_visit: r.u64()?,
                last_visit: r.u64()?,
            });
        }
        let n = places.places.len();
        if places.current.is_some_and(|c| c >= n) {
            return Err(format!("current place {current}, but there are {n} places"));
        }
        for _ in 0..r.len()? {
            let (a, b) = (r.u64()?, r.u64()?);
            if a.max(b) >= n as u64 {
                return Err(format!("place edge ({a}, {b}), but there are {n} places"));
            }
            places.edges.insert((a as usize, b as usize));
        }
        if r.at != r.b.len() {
            return Err(format!(
                "{} bytes after the last section (corrupt?)",
                r.b.len() - r.at
            ));
        }
        Ok(Memory::from_parts(voxels, landmarks, places))
    }
}
