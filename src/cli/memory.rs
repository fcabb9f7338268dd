//! `glam memory`: look into a saved memory file: a top-down picture and a summary (questions:
//! `glam ask`).

use std::error::Error;
use std::path::PathBuf;

use clap::Subcommand;

use crate::memory::{Memory, Occupancy};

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
        /// Occupancy from voxels between these heights only, "lo,hi" in metres (for example a
        /// robot's body, 0.1,1.5); default all.
        #[arg(long, value_parser = parse_band)]
        heights: Option<[f32; 2]>,
    },
    /// Counts of voxels, landmarks and places.
    Summary {
        #[arg(long)]
        memory: PathBuf,
    },
}

/// `N` comma-separated numbers, `what` naming them in the error ("x,y,z").
fn parse_floats<const N: usize>(s: &str, what: &str) -> Result<[f32; N], String> {
    let v: Vec<f32> = s
        .split(',')
        .map(|x| x.trim().parse::<f32>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("{s:?}: {e}"))?;
    <[f32; N]>::try_from(v).map_err(|v| format!("{s:?}: expected {what}, found {} values", v.len()))
}

fn parse_band(s: &str) -> Result<[f32; 2], String> {
    parse_floats(s, "lo,hi")
}

pub(crate) fn parse_point(s: &str) -> Result<[f32; 3], String> {
    parse_floats(s, "x,y,z")
}

pub fn run(args: Args) -> Result<(), Box<dyn Error>> {
    match args.command {
        MemoryCommand::Render {
            memory,
            output,
            pixels_per_metre,
            heights,
        } => {
            Memory::load(&memory)?.render(&output, pixels_per_metre, heights)?;
            println!("wrote {}", output.display());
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
