//! Saving and loading the voxel memory, exactly: a little-endian file of a magic word, a
//! version, the sizes, the voxels in key order, and a CRC-32 of everything before it. A
//! truncated or corrupt file is an error naming what was wrong.

use std::path::Path;

use super::{MemoryError, Voxel, VoxelMap};

const MAGIC: &[u8; 8] = b"GLAMMEM\0";
const VERSION: u32 = 1;

impl VoxelMap {
    /// Writes the memory to `path`.
    pub fn save(&self, path: &Path) -> Result<(), MemoryError> {
        let mut b = Vec::new();
        b.extend_from_slice(MAGIC);
        b.extend_from_slice(&VERSION.to_le_bytes());
        b.extend_from_slice(&self.voxel_size.to_le_bytes());
        b.extend_from_slice(&(self.d_f as u32).to_le_bytes());
        b.extend_from_slice(&(self.len() as u64).to_le_bytes());
        for (k, v) in self.iter() {
            k.iter().for_each(|c| b.extend_from_slice(&c.to_le_bytes()));
            b.extend_from_slice(&v.count.to_le_bytes());
            b.extend_from_slice(&v.hit_updates.to_le_bytes());
            b.extend_from_slice(&v.free_updates.to_le_bytes());
            b.extend_from_slice(&v.last_seen.to_le_bytes());
            v.feature
                .iter()
                .for_each(|f| b.extend_from_slice(&f.to_le_bytes()));
        }
        let crc = crc32fast::hash(&b);
        b.extend_from_slice(&crc.to_le_bytes());
        std::fs::write(path, b).map_err(|e| MemoryError::File {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })
    }

    /// Reads a memory written by [`VoxelMap::save`].
    pub fn load(path: &Path) -> Result<Self, MemoryError> {
        let err = |reason: String| MemoryError::File {
            path: path.to_path_buf(),
            reason,
        };
        let b = std::fs::read(path).map_err(|e| err(e.to_string()))?;
        if b.len() < 32 || &b[..8] != MAGIC {
            return Err(err("not a GLaM memory file (bad magic or too short)".into()));
        }
        let (body, tail) = b.split_at(b.len() - 4);
        let crc = u32::from_le_bytes([tail[0], tail[1], tail[2], tail[3]]);
        let mut r = Reader { b: body, at: 8 };
        let version = r.u32();
        if version != VERSION {
            return Err(err(format!("version {version}, expected {VERSION}")));
        }
        let voxel_size = f32::from_bits(r.u32());
        let d_f = r.u32() as usize;
        let n = r.u64() as usize;
        let record = 12 + 8 + 4 + 4 + 8 + 4 * d_f;
        let expected = 28 + n.saturating_mul(record);
        if body.len() != expected {
            return Err(err(format!(
                "{} bytes of voxels for {n} voxels of D_f = {d_f}, expected {} (truncated?)",
                body.len().saturating_sub(28),
                expected - 28
            )));
        }
        if crc32fast::hash(body) != crc {
            return Err(err("checksum mismatch: the file is corrupt".into()));
        }
        let mut map = VoxelMap::new(voxel_size, d_f);
        for _ in 0..n {
            let key = [r.u32() as i32, r.u32() as i32, r.u32() as i32];
            let count = r.u64();
            let (hit_updates, free_updates) = (r.u32(), r.u32());
            let last_seen = r.u64();
            let feature = (0..d_f).map(|_| f32::from_bits(r.u32())).collect();
            map.voxels.insert(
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
        Ok(map)
    }
}

/// Reads fields from a buffer whose length was checked beforehand.
struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let mut out = [0u8; N];
        out.copy_from_slice(&self.b[self.at..self.at + N]);
        self.at += N;
        out
    }

    fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }

    fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.take())
    }
}
