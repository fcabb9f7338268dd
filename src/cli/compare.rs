//! `glam compare`: finished `glam eval` runs, each an agent's folder, compared on the episodes
//! they share: the metrics table and the paired comparisons against the first. Runs made with
//! other settings (`scripts/tune_score.sh`) or at other times are paired as one run's agents are.

use std::error::Error;
use std::path::PathBuf;

use crate::eval::{paired, read_results, summary_json, Paired};

#[derive(clap::Args)]
pub struct Args {
    /// Agents' result folders (`OUT/AGENT` of `glam eval`), the first compared with each other;
    /// their `episodes.jsonl`, or the `progress.jsonl` of a run not finished.
    #[arg(required = true, num_args = 2..)]
    runs: Vec<PathBuf>,
    /// Also write the paired comparisons here as JSON.
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn run(args: Args) -> Result<(), Box<dyn Error>> {
    let runs = args
        .runs
        .iter()
        .map(|dir| Ok((dir.display().to_string(), read_results(dir)?)))
        .collect::<Result<Vec<_>, crate::eval::EvalError>>()?;
    let (first, base) = &runs[0];
    // The episodes of the first run that every run holds, in its order.
    let shared: Vec<&str> = base
        .iter()
        .map(|r| r.metrics.episode.as_str())
        .filter(|id| {
            runs.iter()
                .all(|(_, rs)| rs.iter().any(|r| r.metrics.episode == *id))
        })
        .collect();
    if shared.is_empty() {
        return Err(format!("{first} shares no episode with the other runs").into());
    }
    let pick = |rs: &[crate::eval::EpisodeResult]| -> Vec<crate::eval::EpisodeResult> {
        shared
            .iter()
            .map(|id| {
                rs.iter()
                    .find(|r| r.metrics.episode == *id)
                    .expect("a shared episode")
                    .clone()
            })
            .collect()
    };
    let aligned: Vec<(String, Vec<_>)> = runs.iter().map(|(n, rs)| (n.clone(), pick(rs))).collect();
    for (name, rs) in &runs {
        if rs.len() != shared.len() {
            println!(
                "{name}: {} of its {} episodes are in every run",
                shared.len(),
                rs.len()
            );
        }
    }
    let mut table = String::new();
    for (i, (name, rs)) in aligned.iter().enumerate() {
        let (s, _) = summary_json(name, rs);
        table += &if i == 0 {
            s.table()
        } else {
            format!("\n{}", s.row())
        };
    }
    println!("{table}\n");
    let pairs: Vec<Paired> = aligned[1..]
        .iter()
        .map(|(n, rs)| paired(&aligned[0].0, &aligned[0].1, n, rs))
        .collect();
    println!("{}", Paired::table(&pairs));
    if let Some(out) = &args.out {
        std::fs::write(out, serde_json::to_string_pretty(&pairs)? + "\n")?;
    }
    Ok(())
}
