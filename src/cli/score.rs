//! `glam score`: per-sample losses and waypoint errors of sample shards, and their summary.

use std::error::Error;
use std::io::Write;
use std::path::PathBuf;

use super::backend::BackendChoice;
use super::progress::bar;
use crate::data::{part, score_shards, shard_files, ScoreRow, ScoreSummary};
use crate::model::Glam;

#[derive(clap::Args)]
pub struct Args {
    #[arg(long, default_value = "models/glam-tiny")]
    model: PathBuf,
    /// A folder of shards (as `glam slice` writes them, or any `glam predict` inputs with targets).
    #[arg(long)]
    samples: PathBuf,
    #[arg(long, value_enum, env = "GLAM_BACKEND", default_value = "auto")]
    backend: BackendChoice,
    /// Samples scored at once.
    #[arg(long, default_value_t = 64)]
    batch: usize,
    /// This machine's part of the work, "i/n" (0-based): the i-th of n contiguous runs of shards.
    #[arg(long, default_value = "0/1", value_parser = super::parse::parse_part)]
    shard: (usize, usize),
    /// Per-sample results: `.csv`, or JSON lines otherwise.
    #[arg(long)]
    out: PathBuf,
}

pub fn run(args: Args) -> Result<(), Box<dyn Error>> {
    let backend = super::backend::select_backend(args.backend)?;
    let mut glam = Glam::load(&args.model)?;
    backend.place(&mut glam, args.backend);
    let all = shard_files(&args.samples).map_err(|e| format!("{}: {e}", args.samples.display()))?;
    let shards = part(&all, args.shard.0, args.shard.1);
    let csv = args.out.extension().is_some_and(|e| e == "csv");
    let mut out = std::io::BufWriter::new(
        std::fs::File::create(&args.out).map_err(|e| format!("{}: {e}", args.out.display()))?,
    );
    if csv {
        writeln!(out, "{}", ScoreRow::CSV_HEADER)?;
    }
    let progress = bar(shards.len(), "score");
    let t = std::time::Instant::now();
    let mut summary = ScoreSummary::default();
    let mut scored = 0usize;
    let mut failures = vec![];
    let mut write_err = None;
    score_shards(
        &glam,
        shards,
        args.batch,
        &mut |r| {
            let line = if csv {
                r.csv()
            } else {
                serde_json::to_string(&r).expect("plain data")
            };
            if let Err(e) = writeln!(out, "{line}") {
                write_err.get_or_insert(e);
            }
            summary.add(&r);
            scored += 1;
        },
        &mut |p, e| {
            progress.println(format!("error: {}: {e}", p.display()));
            failures.push(p.to_path_buf());
        },
        &|k| progress.set_position(k as u64),
    );
    progress.finish_and_clear();
    if let Some(e) = write_err {
        return Err(format!("{}: {e}", args.out.display()).into());
    }
    out.flush()?;
    let secs = t.elapsed().as_secs_f64();
    println!("{}", summary.table());
    println!(
        "{} samples from {} of {} shards in {secs:.2} s ({:.1} samples/s); {} shards failed; results in {}",
        scored,
        shards.len() - failures.len(),
        shards.len(),
        scored as f64 / secs.max(1e-9),
        failures.len(),
        args.out.display()
    );
    match failures.first() {
        // Every other shard's rows are written; the exit status says that some are missing.
        Some(first) => Err(format!(
            "{} of {} shards could not be scored and have no rows in {} (the first: {})",
            failures.len(),
            shards.len(),
            args.out.display(),
            first.display()
        )
        .into()),
        None => Ok(()),
    }
}
