//! A mutation fuzzer on the stable toolchain for the parsers of outside data (fuzz/targets.rs).
//! cargo-fuzz's libFuzzer needs nightly; this one takes its edge coverage from SanitizerCoverage
//! counters, which stable rustc adds to a build that asks for them (fuzz/coverage.rs,
//! scripts/fuzz_coverage.sh). An input that reaches a new edge joins the corpus that later
//! inputs are mutated from; without the instrumentation every input is a mutated seed or kept
//! input. The mutations: bit flips, boundary bytes, numbers swapped for extreme ones, deleted,
//! repeated and spliced ranges, and truncation. A panic, an allocation beyond the limit (the
//! engine must check sizes against the file before allocating) or a run slower than the limit is
//! a finding; the input is kept under fuzz/out/<target>/. The corpus is kept in
//! fuzz/corpus/<target>/ (committed; fuzz/corpus.rs), and a later run starts from it as well as
//! from the seeds, so that runs add up (`--fresh` ignores it). `--quiet S` ends a target once S
//! seconds pass without a new edge: its coverage has reached a plateau. Each run writes its
//! coverage over time to fuzz/out/<target>/coverage.csv.
//!
//!     cargo run --release --example fuzz -- [--seconds 30] [--target NAME] [--seed 1] [--fresh]
//!                                            [--quiet S]
//!     cargo run --release --example fuzz -- --make-seeds  (fuzz/seeds/ anew, from the engine)
//!     scripts/fuzz_coverage.sh [--seconds 60] ...       (instrumented: coverage-guided)

#[path = "corpus.rs"]
mod corpus;
#[path = "coverage.rs"]
mod coverage;
#[path = "make_seeds.rs"]
mod make_seeds;
#[path = "targets.rs"]
mod targets;

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use corpus::Corpus;
use targets::{run, scratch, seed, Target, TARGETS};

/// A run slower than this is a finding (a hang, or work not bounded by the input's size).
const SLOW: Duration = Duration::from_secs(10);

#[global_allocator]
static ALLOC: targets::Guarded = targets::Guarded;

/// SplitMix64: the mutator's random numbers, reproducible from --seed.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

const NUMBERS: &[&[u8]] = &[
    b"0",
    b"-1",
    b"4294967296",
    b"18446744073709551615",
    b"1e308",
    b"-1e308",
    b"NaN",
    b"1e-45",
    b"9223372036854775807",
    b"65536",
    b"null",
    b"[]",
    b"{}",
    b"\"\"",
];
const BYTES: &[u8] = &[0, 1, 0x7f, 0x80, 0xff, b'"', b'{', b'[', b','];

fn mutate(seed: &[u8], rng: &mut Rng) -> Vec<u8> {
    let mut v = seed.to_vec();
    for _ in 0..1 + rng.below(6) {
        let n = v.len();
        match rng.below(8) {
            0 if n > 0 => {
                let i = rng.below(n);
                v[i] ^= 1 << rng.below(8);
            }
            1 if n > 0 => {
                let i = rng.below(n);
                v[i] = BYTES[rng.below(BYTES.len())];
            }
            2 => {
                // A run of digits (in JSON, or a header) swapped for an extreme number.
                let starts: Vec<usize> = (0..n)
                    .filter(|&i| v[i].is_ascii_digit() && (i == 0 || !v[i - 1].is_ascii_digit()))
                    .collect();
                if !starts.is_empty() {
                    let s = starts[rng.below(starts.len())];
                    let e = (s..n).find(|&i| !v[i].is_ascii_digit()).unwrap_or(n);
                    let with = NUMBERS[rng.below(NUMBERS.len())];
                    v.splice(s..e, with.iter().copied());
                }
            }
            3 if n > 1 => {
                let s = rng.below(n);
                let e = (s + 1 + rng.below(64)).min(n);
                v.drain(s..e);
            }
            4 if n > 0 => {
                let s = rng.below(n);
                let e = (s + 1 + rng.below(64)).min(n);
                let chunk = v[s..e].to_vec();
                let at = rng.below(n);
                v.splice(at..at, chunk);
            }
            5 if n > 0 => v.truncate(rng.below(n)),
            6 if n >= 8 => {
                // Little-endian length fields: one of the first words set to a boundary value.
                let at = rng.below(n.min(64) / 8) * 8;
                let val: u64 = [0, 1, u32::MAX as u64, u64::MAX, 1 << 40][rng.below(5)];
                v[at..at + 8].copy_from_slice(&val.to_le_bytes());
            }
            _ if n > 0 => {
                let i = rng.below(n);
                v.insert(i, BYTES[rng.below(BYTES.len())]);
            }
            _ => v.push(0),
        }
    }
    v
}

struct Report {
    execs: u64,
    errors: u64,
    findings: Vec<PathBuf>,
    seconds: f64,
    /// Inputs at the start (seeds and the kept corpus) and at the end.
    corpus: [usize; 2],
    /// Edges reached by the starting inputs, at half time, at the end, and when the last new one
    /// was.
    edges: Option<[usize; 3]>,
    last_new: f64,
    /// Ended by `--quiet`, not by `--seconds`.
    plateau: bool,
}

/// How long a target runs: at most `seconds`, and with `quiet`, no longer than that past its
/// last new edge.
struct Limits {
    seconds: f64,
    quiet: Option<f64>,
}

fn fuzz(target: &Target, limits: &Limits, fresh: bool, rng: &mut Rng) -> Result<Report, String> {
    let seconds = limits.seconds;
    let out = targets::root().join("fuzz/out").join(target.name);
    std::fs::create_dir_all(&out).expect("fuzz/out/<target>");
    let seed = seed(target)?;
    let dir = scratch(target.name);
    let mut coverage = coverage::Coverage::new();
    // What earlier targets left in the counters is not this target's.
    if let Some(c) = coverage.as_mut() {
        c.take();
        c.edges = 0;
    }
    run(target, &dir, &seed).map_err(|e| {
        format!(
            "its seed {} does not parse: {e}",
            targets::seed_file(target)
        )
    })?;
    let kept = Corpus::open(target, seed.clone());
    let mut corpus = vec![seed];
    let mut findings = vec![];
    if !fresh {
        for input in kept.read()? {
            // Most of the corpus is refused by the parser, which is what reached its edges; one
            // that now crashes (the code changed since it was kept) is a finding, not a parent.
            let crashed = std::panic::catch_unwind(|| run(target, &dir, &input)).is_err();
            // Taken after each run, so that no 8-bit counter wraps to zero over many.
            if let Some(c) = coverage.as_mut() {
                c.take();
            }
            if crashed {
                findings.push(keep_finding(&out, target, "crash", &input));
            } else {
                corpus.push(input);
            }
        }
    }
    let at_start = corpus.len();
    let from_start = coverage.as_mut().map_or(0, |c| {
        c.take();
        c.edges
    });
    let start = Instant::now();
    let mut report = Report {
        execs: 0,
        errors: 0,
        findings,
        seconds: 0.0,
        corpus: [at_start, 0],
        edges: None,
        last_new: 0.0,
        plateau: false,
    };
    let mut trace = Trace::create(&out.join("coverage.csv"));
    trace.row(0.0, 0, from_start, at_start);
    let current = out.join("current");
    while start.elapsed().as_secs_f64() < seconds {
        if limits
            .quiet
            .is_some_and(|q| start.elapsed().as_secs_f64() - report.last_new >= q)
        {
            report.plateau = true;
            break;
        }
        let mut input = mutate(&corpus[rng.below(corpus.len())], rng);
        // Half the time past the checksum, half the time at it.
        if let (Some(mend), true) = (target.mend, rng.below(2) == 0) {
            mend(&mut input);
        }
        std::fs::write(&current, &input).expect("write the current input");
        let t = Instant::now();
        let outcome = std::panic::catch_unwind(|| run(target, &dir, &input));
        let slow = t.elapsed() > SLOW;
        report.execs += 1;
        // An input that crashes is a finding, not a parent for later inputs.
        let new = match coverage.as_mut() {
            Some(c) if outcome.is_ok() && !slow => stable(c, || {
                let _ = std::panic::catch_unwind(|| run(target, &dir, &input));
            }),
            Some(c) => {
                c.unseen();
                0
            }
            None => 0,
        };
        if new > 0 {
            report.last_new = start.elapsed().as_secs_f64();
            kept.keep(&input, hash(&input));
            corpus.push(input.clone());
            let edges = coverage.as_ref().map_or(0, |c| c.edges);
            trace.row(report.last_new, report.execs, edges, corpus.len());
        }
        match outcome {
            Ok(Ok(())) => {}
            Ok(Err(_)) => report.errors += 1,
            Err(_) => {}
        }
        if outcome.is_err() || slow {
            let kind = if slow { "slow" } else { "crash" };
            report
                .findings
                .push(keep_finding(&out, target, kind, &input));
        }
    }
    let _ = std::fs::remove_dir_all(dir);
    let _ = std::fs::remove_file(current);
    report.seconds = start.elapsed().as_secs_f64();
    report.corpus[1] = corpus.len();
    let edges = coverage.as_ref().map_or(0, |c| c.edges);
    trace.row(report.seconds, report.execs, edges, corpus.len());
    let at_half = trace.edges_at(report.seconds / 2.0);
    report.edges = coverage.map(|c| [from_start, at_half, c.edges]);
    Ok(report)
}

/// Keeps a crashing or slow input in fuzz/out/<target>/ and says where.
fn keep_finding(out: &Path, target: &Target, kind: &str, input: &[u8]) -> PathBuf {
    let name = out.join(format!("{kind}-{:016x}", hash(input)));
    std::fs::write(&name, input).expect("keep the finding");
    eprintln!("{}: {kind}, input kept in {}", target.name, name.display());
    name
}

/// Of the edges the last run reached for the first time, counts (and marks seen) those that
/// `again`, the same input run once more, reaches too. Some paths vary from run to run of one
/// input (hash maps seeded per process and per map, thread scheduling), and those would trickle
/// in as new edges for ever. Replaying a run's corpus in a fresh process found about 7% fewer
/// edges than the run had counted.
fn stable(c: &mut coverage::Coverage, again: impl FnOnce()) -> usize {
    let first = c.unseen();
    if first.is_empty() {
        return 0;
    }
    again();
    let second = c.unseen();
    let both: Vec<_> = first
        .into_iter()
        .filter(|e| second.binary_search(e).is_ok())
        .collect();
    c.confirm(&both)
}

/// Coverage over time, a row per new edge (scripts/plot_fuzz.py draws it). Written as it goes,
/// so that a run that aborts (an allocation beyond the limit) still leaves its curve.
struct Trace {
    file: std::io::LineWriter<std::fs::File>,
    /// (seconds, edges) of each row.
    rows: Vec<(f64, usize)>,
}

impl Trace {
    fn create(path: &std::path::Path) -> Self {
        let mut file = std::io::LineWriter::new(
            std::fs::File::create(path).expect("fuzz/out/<target>/coverage.csv"),
        );
        writeln!(file, "seconds,runs,edges,corpus").expect("write coverage.csv");
        Self { file, rows: vec![] }
    }
    fn row(&mut self, seconds: f64, runs: u64, edges: usize, corpus: usize) {
        writeln!(self.file, "{seconds:.3},{runs},{edges},{corpus}").expect("write coverage.csv");
        self.rows.push((seconds, edges));
    }
    /// The edges reached by `seconds` into the run.
    fn edges_at(&self, seconds: f64) -> usize {
        self.rows
            .iter()
            .take_while(|r| r.0 <= seconds)
            .last()
            .map_or(0, |r| r.1)
    }
}

fn hash(b: &[u8]) -> u64 {
    b.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &x| {
        (h ^ u64::from(x)).wrapping_mul(0x100_0000_01b3)
    })
}

static QUIET: AtomicU64 = AtomicU64::new(0);

fn main() -> std::process::ExitCode {
    let args: Vec<String> = std::env::args().collect();
    let value = |flag: &str| {
        args.iter()
            .position(|a| a == flag)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let limits = Limits {
        seconds: value("--seconds").map_or(30.0, |s| s.parse().expect("--seconds N")),
        quiet: value("--quiet").map(|s| s.parse().expect("--quiet S")),
    };
    let seed: u64 = value("--seed").map_or(1, |s| s.parse().expect("--seed N"));
    let only = value("--target");
    let fresh = args.iter().any(|a| a == "--fresh");
    if args.iter().any(|a| a == "--make-seeds") {
        return match make_seeds::write() {
            Ok(()) => std::process::ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("{e}");
                std::process::ExitCode::FAILURE
            }
        };
    }
    let chosen: Vec<&Target> = TARGETS
        .iter()
        .filter(|t| only.as_deref().is_none_or(|o| o == t.name))
        .collect();
    if chosen.is_empty() {
        let names: Vec<_> = TARGETS.iter().map(|t| t.name).collect();
        eprintln!("unknown --target; the targets are {}", names.join(", "));
        return std::process::ExitCode::FAILURE;
    }
    // Panics are findings, reported once each above; their default message would repeat them.
    std::panic::set_hook(Box::new(|info| {
        if QUIET.fetch_add(1, Ordering::Relaxed) < 5 {
            eprintln!("panic: {info}");
        }
    }));
    let mut rng = Rng(seed);
    match coverage::Coverage::new() {
        Some(c) => eprintln!("coverage-guided: {} edge counters", c.size()),
        None => eprintln!(
            "no coverage counters in this build (scripts/fuzz_coverage.sh makes one): mutating seeds only"
        ),
    }
    println!("| target | runs | seconds | runs/s | rejected inputs | corpus: start, end | edges: start, half time, end | last new edge at | ended by | findings |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let mut found = 0;
    for t in chosen {
        let r = match fuzz(t, &limits, fresh, &mut rng) {
            Ok(r) => r,
            Err(e) => {
                eprintln!("{}: {e}", t.name);
                return std::process::ExitCode::FAILURE;
            }
        };
        let (edges, last) = match r.edges {
            Some([s, h, e]) => (format!("{s}, {h}, {e}"), format!("{:.1} s", r.last_new)),
            None => ("-".into(), "-".into()),
        };
        println!(
            "| {} | {} | {:.1} | {:.0} | {} | {}, {} | {edges} | {last} | {} | {} |",
            t.name,
            r.execs,
            r.seconds,
            r.execs as f64 / r.seconds,
            r.errors,
            r.corpus[0],
            r.corpus[1],
            if r.plateau { "plateau" } else { "time" },
            r.findings.len()
        );
        found += r.findings.len();
    }
    if found > 0 {
        eprintln!(
            "{found} finding(s); fix each and copy its input into fuzz/regressions/<target>/"
        );
        return std::process::ExitCode::FAILURE;
    }
    std::process::ExitCode::SUCCESS
}
