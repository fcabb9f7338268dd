//! `glam ask`: a spatial question in words, answered from a saved memory, as a sentence and as
//! data.

use std::error::Error;
use std::path::PathBuf;

use crate::memory::{questions, Memory};

#[derive(clap::Args)]
pub struct Args {
    #[arg(long)]
    memory: PathBuf,
    /// "what is next to the plant?", "where is the chair?"
    question: String,
    /// Where the robot is, "x,y,z" in metres (for distances).
    #[arg(long, default_value = "0,0,0", value_parser = super::memory::parse_point)]
    from: [f32; 3],
}

pub fn run(args: Args) -> Result<(), Box<dyn Error>> {
    let m = Memory::load(&args.memory)?;
    let answer = questions::ask(&m.landmarks, &args.question, args.from)?;
    println!("{}", answer.text);
    let data: Vec<_> = answer
        .landmarks
        .iter()
        .map(|(id, d)| serde_json::json!({ "id": id, "distance_m": d }))
        .collect();
    println!("{}", serde_json::json!({ "landmarks": data }));
    Ok(())
}
