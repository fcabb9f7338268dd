//! `glam memory`: look into a saved memory file: a top-down picture, spatial questions, a summary.

use std::error::Error;
use std::path::PathBuf;

use clap::Subcommand;

use crate::memory::{questions, Memory, Occupancy};

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: MemoryCommand,
}

#[derive(Subcommand)]
enum MemoryCommand {
    /// Write a top-down PNG: occupancy, the place graph and labelled landmarks.
    Render {
        #[arg(long)]
        memory: PathBuf,
        #[arg(long, default_value = "memory.png")]
        output: PathBuf,
        #[arg(long, default_value_t = 50.0)]
        pixels_per_metre: f32,
    },
    /// Answer a spatial question from memory.
    Ask {
        #[arg(long)]
        memory: PathBuf,
        /// "What is next to the CATEGORY?"
        #[arg(long, conflicts_with = "last_seen")]
        next_to: Option<String>,
        /// "Where did I last see a CATEGORY?" (distance from --from)
        #[arg(long)]
        last_seen: Option<String>,
        /// Where the robot is, "x,y,z" in metres.
        #[arg(long, default_value = "0,0,0", value_parser = parse_point)]
        from: [f32; 3],
    },
    /// Counts of voxels, landmarks and places.
    Summary {
        #[arg(long)]
        memory: PathBuf,
    },
}

fn parse_point(s: &str) -> Result<[f32; 3], String> {
    let v: Vec<f32> = s
        .split(',')
        .map(|x| x.trim().parse::<f32>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("{s:?}: {e}"))?;
    <[f32; 3]>::try_from(v).map_err(|v| format!("{s:?}: expected x,y,z, found {} values", v.len()))
}

pub fn run(args: Args) -> Result<(), Box<dyn Error>> {
    match args.command {
        MemoryCommand::Render {
            memory,
            output,
            pixels_per_metre,
        } => {
            Memory::load(&memory)?.render(&output, pixels_per_metre)?;
            println!("wrote {}", output.display());
        }
        MemoryCommand::Ask {
            memory,
            next_to,
            last_seen,
            from,
        } => {
            let m = Memory::load(&memory)?;
            let answer = match (next_to, last_seen) {
                (Some(c), _) => questions::next_to(&m.landmarks, &c, 5),
                (None, Some(c)) => questions::last_seen(&m.landmarks, &c, from),
                (None, None) => {
                    return Err("give --next-to CATEGORY or --last-seen CATEGORY".into())
                }
            };
            println!("{}", answer.text);
            println!(
                "{}",
                serde_json::json!({ "landmarks": answer.landmarks.iter().map(|(id, d)| serde_json::json!({"id": id, "distance_m": d})).collect::<Vec<_>>() })
            );
        }
        MemoryCommand::Summary { memory } => {
            let m = Memory::load(&memory)?;
            let occupied = m
                .voxels
                .iter()
                .filter(|(k, _)| m.voxels.occupancy(**k) == Occupancy::Occupied)
                .count();
            println!("| field | value |\n|---|---|");
            println!(
                "| voxels | {} ({occupied} occupied, {} m, D_f = {}) |",
                m.voxels.len(),
                m.voxels.voxel_size,
                m.voxels.d_f
            );
            println!("| landmarks | {} |", m.landmarks.landmarks.len());
            println!(
                "| places | {} ({} edges) |",
                m.places.places.len(),
                m.places.edges.len()
            );
        }
    }
    Ok(())
}
