//! The kept corpus, `fuzz/corpus/<target>/`: the inputs that reached new edges. It is committed,
//! so that fuzzing adds up from one machine to the next and CI fuzzes from it, not from the
//! seeds alone. Each entry is zstd-compressed against the target's seed file where it has one:
//! an input of a model-file target is the 3 MB model with a few bytes changed, which alone would
//! not compress.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use crate::targets::{root, seed_file, Target};

pub struct Corpus {
    pub dir: PathBuf,
    /// The target's seed file, the dictionary its entries are compressed against.
    dictionary: Option<(PathBuf, Vec<u8>)>,
}

/// Room for a model file and what the mutations add to it, so that the whole dictionary stays
/// in reach.
const WINDOW_LOG: u32 = 23;

impl Corpus {
    pub fn open(target: &Target) -> Self {
        let dir = root().join("fuzz/corpus").join(target.name);
        std::fs::create_dir_all(&dir).expect("fuzz/corpus/<target>");
        let dictionary = seed_file(target).map(|p| {
            let path = root().join(p);
            let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{p}: {e}"));
            (path, bytes)
        });
        Self { dir, dictionary }
    }

    fn dict(&self) -> &[u8] {
        self.dictionary.as_ref().map_or(&[], |d| &d.1)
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
        zstd::stream::Decoder::with_ref_prefix(std::io::BufReader::new(file), self.dict())
            .and_then(|mut d| d.read_to_end(&mut input))
            .map_err(|e| {
                let against = self.dictionary.as_ref().map_or(String::new(), |d| {
                    format!(
                        " against {} (if that file changed since, the entries kept against it \
                         no longer decode: remove the folder and fuzz again)",
                        d.0.display()
                    )
                });
                format!(
                    "{}: not a zstd frame compressed{against}: {e}",
                    path.display()
                )
            })?;
        Ok(input)
    }

    /// Keeps `input`, named by its hash.
    pub fn keep(&self, input: &[u8], hash: u64) {
        let path = self.dir.join(format!("{hash:016x}.zst"));
        let mut out = vec![];
        let mut encoder = zstd::stream::Encoder::with_ref_prefix(&mut out, 3, self.dict())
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
