//! The seeds that the engine writes itself (fuzz/seeds/), made anew by `--make-seeds`. A seed
//! that changes leaves its target's corpus undecodable (fuzz/corpus.rs): fuzz that target again.

use glam_engine::memory::{Memory, MemoryConfig};
use glam_engine::sim::EpisodeSet;

use crate::targets::{root, scratch, seed_file, TARGETS};

/// Writes the seeds of the targets whose input the engine writes.
pub fn write() -> Result<(), String> {
    for t in TARGETS {
        if seed_file(t).starts_with("fuzz/seeds/") {
            let path = root().join(seed_file(t));
            std::fs::write(&path, made(t.name)).map_err(|e| format!("{}: {e}", path.display()))?;
            eprintln!("wrote {}", path.display());
        }
    }
    Ok(())
}

/// A file of the engine's own making: one episode set, a memory after a few steps, a
/// three-step recording with small views.
fn made(kind: &str) -> Vec<u8> {
    use glam_engine::data::record_episode;
    use glam_engine::perception::Perception;
    use glam_engine::robot::Environment;
    use glam_engine::sim::{generate, Homes, Rig, SimConfig, Simulator, Split, SyntheticFeatures};
    let dir = scratch(&format!("seed-{kind}"));
    let config = SimConfig {
        rig: Rig {
            width: 16,
            height: 12,
            ..Rig::default()
        },
        max_steps: 3,
        ..SimConfig::default()
    };
    let episodes = generate(Split::Val, Homes::Easy, 1, 7, config.rig.camera_height);
    let path = dir.join("seed");
    let mut sim = Simulator::new(config);
    let perception = |sim: &Simulator| {
        let mut f = SyntheticFeatures::new(32, 1);
        if let Some(s) = sim.scene() {
            f.set_scene(s);
        }
        Perception {
            service: Box::new(f),
            max_range: config.rig.max_depth,
            mask_stride: 4,
        }
    };
    if kind == "episodes" {
        let set = EpisodeSet {
            split: Split::Val,
            homes: Homes::Easy,
            seed: 7,
            episodes,
        };
        std::fs::write(&path, serde_json::to_vec(&set).expect("json")).expect("write");
    } else {
        let obs = sim.reset(&episodes[0]).expect("reset");
        let mut p = perception(&sim);
        let mut memory = Memory::new(&MemoryConfig::default(), 32);
        if kind == "memory" {
            p.update(&mut memory, &obs, 0, &mut Default::default())
                .expect("observe");
            memory.save(&path).expect("save");
        } else {
            let map = glam_engine::nav::MapConfig::new(32, 0.1, config.rig.max_depth);
            record_episode(&mut sim, &episodes[0], &map, &path, None, &mut |_, _| {
                Ok(glam_engine::robot::Action::TurnLeft)
            })
            .expect("record");
        }
    }
    let bytes = std::fs::read(&path).expect("read the seed");
    let _ = std::fs::remove_dir_all(dir);
    bytes
}
