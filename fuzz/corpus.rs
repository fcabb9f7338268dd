//! The kept corpus, `fuzz/corpus/<target>/`: the inputs that reached new edges. It is committed,
//! so that fuzzing adds up from one machine to the next and CI fuzzes from it, not from the
//! seeds alone. Each entry is zstd-compressed against the target's seed file, as
//! `zstd --patch-from` does: an input is mostly its seed (a model-file target's is the 3 MB
//! model with a few bytes changed), and alone it would compress little.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use crate::targets::{root, seed_file, Target};

pub struct Corpus {
    dir: PathBuf,
    /// The target's seed file, and its bytes: what the entries are compressed against.
    seed: (&'static str, Vec<u8>),
}

/// Room for a model file and what the mutations add to it, so that the whole dictionary stays
/// in reach.
const WINDOW_LOG: u32 = 23;

impl Corpus {
    pub fn open(target: &Target, seed: Vec<u8>) -> Self {
        let dir = root().join("fuzz/corpus").join(target.name);
        std::fs::create_dir_all(&dir).expect("fuzz/corpus/<target>");
        Self {
            dir,
            seed: (seed_file(target), seed),
        }
    }

    /// Every entry, in the order of their names (so that a run is reproducible from --seed).
    pub fn read(&self) -> Result<Vec<Vec<u8>>, String> {
        let mut names: Vec<PathBuf> = std::fs::read_dir(&self.dir)
            .map_err(|e| format!("{}: {e}", self.dir.display()))?
            .map(|e| e.map(|e| e.path()))
            .collect::<Result<_, _>>()
            .map_err(|e| format!("{}: {e}", self.dir.display()))?;
        names.sort();
        names.iter().map(|p| self.decode(p)).collect()
    }

    fn decode(&self, path: &Path) -> Result<Vec<u8>, String> {
        let file = std::fs::File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let mut input = vec![];
        zstd::stream::Decoder::with_ref_prefix(std::io::BufReader::new(file), &self.seed.1)
            .and_then(|mut d| d.read_to_end(&mut input))
            .map_err(|e| {
                format!(
                    "{}: not a zstd frame compressed against {} ({e}); if that file changed \
                     since, the entries kept against it no longer decode: remove the folder and \
                     fuzz again",
                    path.display(),
                    self.seed.0
                )
            })?;
        Ok(input)
    }

    /// Keeps `input`, named by its hash.
    pub fn keep(&self, input: &[u8], hash: u64) {
        let path = self.dir.join(format!("{hash:016x}.zst"));
        let mut out = vec![];
        let mut encoder = zstd::stream::Encoder::with_ref_prefix(&mut out, 3, &self.seed.1)
            .expect("a zstd encoder");
        // As `zstd --patch-from` does: a window over the whole seed, and long matches found in it.
        encoder.window_log(WINDOW_LOG).expect("zstd window");
        encoder
            .long_distance_matching(true)
            .expect("zstd long matching");
        // A checksum, so that an entry decoded against another dictionary is an error.
        encoder.include_checksum(true).expect("zstd checksum");
        encoder.write_all(input).expect("compress a corpus entry");
        encoder.finish().expect("compress a corpus entry");
        std::fs::write(&path, out).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    }
}
