//! A check of an MCAP file's framing before the `mcap` crate parses it: every record, and every
//! length-prefixed string, byte array and map inside one, must fit in what holds it, and so must
//! the records inside each chunk (decompressed here, bounded by the size the chunk declares, and
//! checked against its CRC). The crate allocates what a length field says before it reads, so
//! a corrupt length would otherwise ask for gigabytes (found by fuzzing); here it is an error
//! naming the record and its offset.

use std::io::Read;

/// The largest uncompressed chunk accepted (the recorder writes chunks of about a megabyte).
pub const MAX_CHUNK: u64 = 256 << 20;

const MAGIC: &[u8] = b"\x89MCAP0\r\n";

#[derive(Clone, Copy)]
enum Field {
    U8,
    U16,
    U32,
    U64,
    /// u32 byte length, then UTF-8.
    Str,
    /// u32 byte length, then bytes.
    Bytes,
    /// u64 byte length, then bytes.
    Bytes64,
    /// u32 byte length, then string pairs.
    StrMap,
    /// u32 byte length, then fixed-size entries.
    Fixed,
    /// The rest of the record.
    Rest,
}

use Field::*;

fn layout(op: u8) -> Option<(&'static str, &'static [Field])> {
    Some(match op {
        0x01 => ("Header", &[Str, Str]),
        0x02 => ("Footer", &[U64, U64, U32]),
        0x03 => ("Schema", &[U16, Str, Str, Bytes]),
        0x04 => ("Channel", &[U16, U16, Str, Str, StrMap]),
        0x05 => ("Message", &[U16, U32, U64, U64, Rest]),
        0x06 => ("Chunk", &[U64, U64, U64, U32, Str, Bytes64]),
        0x07 => ("MessageIndex", &[U16, Fixed]),
        0x08 => (
            "ChunkIndex",
            &[U64, U64, U64, U64, Fixed, U64, Str, U64, U64],
        ),
        0x09 => ("Attachment", &[U64, U64, Str, Str, Bytes64, U32]),
        0x0A => ("AttachmentIndex", &[U64, U64, U64, U64, U64, Str, Str]),
        0x0B => (
            "Statistics",
            &[U64, U16, U32, U32, U32, U32, U64, U64, Fixed],
        ),
        0x0C => ("Metadata", &[Str, StrMap]),
        0x0D => ("MetadataIndex", &[U64, U64, Str]),
        0x0E => ("SummaryOffset", &[U8, U64, U64]),
        0x0F => ("DataEnd", &[U32]),
        _ => return None,
    })
}

struct Cursor<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> Cursor<'a> {
    fn take(&mut self, n: u64) -> Option<&'a [u8]> {
        let end = self.at.checked_add(usize::try_from(n).ok()?)?;
        let s = self.b.get(self.at..end)?;
        self.at = end;
        Some(s)
    }
    fn uint(&mut self, n: usize) -> Option<u64> {
        let s = self.take(n as u64)?;
        let mut w = [0u8; 8];
        w[..n].copy_from_slice(s);
        Some(u64::from_le_bytes(w))
    }
}

/// Checks one record's fields; `Err` says which field does not fit.
fn fields(name: &str, body: &[u8], layout: &[Field]) -> Result<(), String> {
    let mut c = Cursor { b: body, at: 0 };
    let short = |what: &str| {
        format!(
            "{name} record: {what} does not fit in its {} bytes",
            body.len()
        )
    };
    let mut uncompressed = 0;
    for (i, f) in layout.iter().enumerate() {
        match f {
            U8 => c.uint(1).map(|_| ()),
            U16 => c.uint(2).map(|_| ()),
            U32 => c.uint(4).map(|_| ()),
            U64 => c.uint(8).map(|v| {
                if name == "Chunk" && i == 2 {
                    uncompressed = v;
                }
            }),
            Str | Bytes | Fixed => c.uint(4).and_then(|n| c.take(n)).map(|_| ()),
            Bytes64 => c.uint(8).and_then(|n| c.take(n)).map(|_| ()),
            StrMap => c.uint(4).and_then(|n| c.take(n)).and_then(|m| {
                let mut e = Cursor { b: m, at: 0 };
                while e.at < m.len() {
                    for _ in 0..2 {
                        let n = e.uint(4)?;
                        e.take(n)?;
                    }
                }
                Some(())
            }),
            Rest => Some(()),
        }
        .ok_or_else(|| short(&format!("field {i}")))?;
    }
    if uncompressed > MAX_CHUNK {
        return Err(format!(
            "{name} record: {uncompressed} bytes uncompressed, more than the {MAX_CHUNK} a chunk may hold"
        ));
    }
    Ok(())
}

/// A chunk's records, decompressed (zstd or none) within its declared size, CRC checked.
fn chunk_records(body: &[u8]) -> Result<std::borrow::Cow<'_, [u8]>, String> {
    let bad = || "Chunk record: fields do not fit".to_string();
    let mut c = Cursor { b: body, at: 16 };
    let size = c.uint(8).ok_or_else(bad)?;
    let crc = c.uint(4).ok_or_else(bad)? as u32;
    let n = c.uint(4).ok_or_else(bad)?;
    let compression = c.take(n).ok_or_else(bad)?;
    let n = c.uint(8).ok_or_else(bad)?;
    let data = c.take(n).ok_or_else(bad)?;
    let records: std::borrow::Cow<[u8]> = match compression {
        b"" => data.into(),
        b"zstd" => {
            // Streamed, so that memory grows with what the data really holds, not with the size
            // the chunk declares (a 100-byte file may declare 256 MiB); one byte past the declared
            // size is enough to tell it is wrong.
            let mut out = Vec::new();
            zstd::stream::read::Decoder::new(data)
                .and_then(|d| d.take(size + 1).read_to_end(&mut out))
                .map_err(|e| format!("Chunk record: zstd: {e}"))?;
            out.into()
        }
        other => {
            return Err(format!(
                "Chunk record: compression {:?} is not read (only zstd and none)",
                String::from_utf8_lossy(other)
            ))
        }
    };
    if records.len() as u64 != size {
        return Err(format!(
            "Chunk record: {} bytes uncompressed, the chunk says {size}",
            records.len()
        ));
    }
    if crc != 0 && crc32fast::hash(&records) != crc {
        return Err("Chunk record: the uncompressed records fail their CRC".into());
    }
    Ok(records)
}

/// Checks a run of records; `base` is the offset of `b` in the file, for messages. A chunk holds
/// schemas, channels and messages only: a chunk inside one would let a small file nest deep
/// enough to overflow the stack.
fn records(b: &[u8], base: usize, in_chunk: bool) -> Result<(), String> {
    let mut c = Cursor { b, at: 0 };
    while c.at < b.len() {
        let at = base + c.at;
        let (op, len) = (c.uint(1), c.uint(8));
        let body = match (op, len) {
            (Some(_), Some(len)) => c.take(len),
            _ => None,
        }
        .ok_or_else(|| format!("the record at byte {at} runs past what holds it"))?;
        let op = op.unwrap_or_default() as u8;
        if let Some((name, layout)) = layout(op) {
            fields(name, body, layout).map_err(|e| format!("{e} (at byte {at})"))?;
        }
        if op == 0x06 {
            if in_chunk {
                return Err(format!("a Chunk record inside a chunk (at byte {at})"));
            }
            let inner = chunk_records(body).map_err(|e| format!("{e} (at byte {at})"))?;
            records(&inner, at, true)?;
        }
    }
    Ok(())
}

/// Checks the framing of a whole file (magic, records, magic).
pub fn check(bytes: &[u8]) -> Result<(), String> {
    if bytes.len() < 2 * MAGIC.len() || !bytes.starts_with(MAGIC) {
        return Err("not an MCAP file (no magic at the start)".into());
    }
    if !bytes.ends_with(MAGIC) {
        return Err("truncated (no magic at the end)".into());
    }
    records(
        &bytes[MAGIC.len()..bytes.len() - MAGIC.len()],
        MAGIC.len(),
        false,
    )
}
