//! `glam tokens reach`: how much of the explored map each token policy gives the model, over
//! the steps of recordings, for each budget N.

use std::error::Error;
use std::path::PathBuf;

use rayon::prelude::*;

use crate::data::Recording;
use crate::tokens::lod::LodConfig;
use crate::tokens::reach::{step_reach, Policy, StepReach, BANDS};

use super::progress::bar;
use super::progress::percentile;
use super::record::recordings_in;

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    what: What,
}

#[derive(clap::Subcommand)]
enum What {
    /// Per policy and N: the share of the explored floor under some token, the farthest token,
    /// and the tokens' cell sides by distance, over the steps of recordings.
    Reach(ReachArgs),
}

#[derive(clap::Args)]
struct ReachArgs {
    /// A folder of recordings (`glam record`).
    #[arg(long)]
    recordings: PathBuf,
    /// Token budgets N to measure.
    #[arg(long, value_delimiter = ',', default_value = "64,128,256,512")]
    n: Vec<usize>,
    /// Version 2's coarsest level (cells of token_size * 2^levels).
    #[arg(long, default_value_t = LodConfig::default().levels)]
    levels: u8,
    /// Measure every this many steps of each recording.
    #[arg(long, default_value_t = 5)]
    every: usize,
    /// Write the table's figures as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
}

pub fn run(args: Args) -> Result<(), Box<dyn Error>> {
    let What::Reach(args) = args.what;
    if args.every == 0 || args.n.contains(&0) || args.levels > 16 {
        return Err("--every and each --n must be at least 1, --levels at most 16".into());
    }
    let files = recordings_in(&args.recordings)?;
    if files.is_empty() {
        return Err(format!("{}: no .mcap recordings", args.recordings.display()).into());
    }
    let policies: Vec<Policy> = args
        .n
        .iter()
        .flat_map(|&n| {
            [
                Policy::Nearest { n },
                Policy::Lod(LodConfig {
                    n,
                    levels: args.levels,
                }),
            ]
        })
        .collect();
    let progress = bar(files.len(), "reach");
    // Per policy, every measured step's reach.
    let mut all: Vec<Vec<StepReach>> = vec![vec![]; policies.len()];
    for (i, file) in files.iter().enumerate() {
        let rec = Recording::read(file)?;
        let steps: Vec<Vec<StepReach>> = rec
            .steps
            .par_iter()
            .step_by(args.every)
            .map(|s| {
                let to_world = s.pose.robot_to_world();
                policies
                    .iter()
                    .map(|&p| step_reach(&s.tokens, &to_world, rec.token_size, rec.d_f, p))
                    .collect()
            })
            .collect();
        for step in steps {
            for (acc, r) in all.iter_mut().zip(step) {
                acc.push(r);
            }
        }
        progress.set_position(i as u64 + 1);
    }
    progress.finish_and_clear();

    let bands: Vec<String> = (0..=BANDS.len())
        .map(|b| match b {
            0 => format!("< {} m", BANDS[0]),
            b if b == BANDS.len() => format!(">= {} m", BANDS[b - 1]),
            b => format!("{}-{} m", BANDS[b - 1], BANDS[b]),
        })
        .collect();
    println!(
        "{} recordings, {} steps measured (every {})\n",
        files.len(),
        all[0].len(),
        args.every
    );
    println!(
        "| policy | N | tokens | explored floor reached (median, p10) | farthest token, m (median, p90) | cell side by distance, m (median): {} |",
        bands.join(" / ")
    );
    println!("|---|---|---|---|---|---|");
    let mut rows = vec![];
    for (p, steps) in policies.iter().zip(&all) {
        let sorted = |f: &dyn Fn(&StepReach) -> f64| {
            let mut v: Vec<f64> = steps.iter().map(f).collect();
            v.sort_by(f64::total_cmp);
            v
        };
        let tokens = percentile(&sorted(&|r| r.tokens as f64), 0.5);
        let share = sorted(&|r| r.floor_share);
        let far = sorted(&|r| f64::from(r.farthest_m));
        let sides: Vec<Option<f64>> = (0..=BANDS.len())
            .map(|b| {
                let mut v: Vec<f64> = steps
                    .iter()
                    .flat_map(|r| r.sides[b].iter().map(|&s| f64::from(s)))
                    .collect();
                v.sort_by(f64::total_cmp);
                (!v.is_empty()).then(|| percentile(&v, 0.5))
            })
            .collect();
        let (name, n) = match p {
            Policy::Nearest { n } => ("v1 nearest", *n),
            Policy::Lod(c) => ("v2 multi-resolution", c.n),
        };
        let side_cells: Vec<String> = sides
            .iter()
            .map(|s| s.map_or("-".into(), |s| format!("{s:.1}")))
            .collect();
        println!(
            "| {name} | {n} | {tokens:.0} | {:.3}, {:.3} | {:.2}, {:.2} | {} |",
            percentile(&share, 0.5),
            percentile(&share, 0.1),
            percentile(&far, 0.5),
            percentile(&far, 0.9),
            side_cells.join(" / ")
        );
        rows.push(serde_json::json!({
            "policy": p,
            "tokens_median": tokens,
            "floor_share_median": percentile(&share, 0.5),
            "floor_share_p10": percentile(&share, 0.1),
            "farthest_m_median": percentile(&far, 0.5),
            "farthest_m_p90": percentile(&far, 0.9),
            "side_m_median_by_band": sides,
        }));
    }
    if let Some(path) = &args.json {
        let doc = serde_json::json!({
            "recordings": files.len(),
            "steps": all[0].len(),
            "every": args.every,
            "bands_m": BANDS,
            "rows": rows,
        });
        std::fs::write(path, serde_json::to_string_pretty(&doc)?)
            .map_err(|e| format!("{}: {e}", path.display()))?;
    }
    Ok(())
}
