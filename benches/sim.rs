//! Simulator speed: steps per second with four 128 x 128 views, each ray cast (depth, instances,
//! RGB) with detections and D_f = 32 synthetic features per pixel, on one thread, while the
//! expert walks val episodes, in easy and in hard homes. Median over steps, by part.
//!
//! `cargo bench --bench sim` (GLAM_BENCH_STEPS to change the step count).

use std::time::Instant;

use glam_engine::robot::{Environment, FeatureService};
use glam_engine::sim::{
    expert_action, generate, Homes, SimConfig, Simulator, Split, SyntheticFeatures,
};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Median simulator and feature times (ms) per step over `steps` expert steps in `homes`.
fn measure(homes: Homes, steps: usize, d_f: usize) -> (f64, f64) {
    let episodes = generate(Split::Val, homes, 20, 1, 0.88);
    let mut sim = Simulator::new(SimConfig::default());
    let mut features = SyntheticFeatures::new(d_f, 1);
    let (mut t_sim, mut t_feat) = (vec![], vec![]);
    let mut scene_seed = None;
    'outer: for ep in episodes.iter().cycle() {
        let mut obs = sim.reset(ep).expect("reset");
        if scene_seed != Some(ep.scene_seed) {
            features.set_scene(sim.scene().expect("scene"));
            scene_seed = Some(ep.scene_seed);
        }
        while !obs.done {
            let t = Instant::now();
            let f: usize = obs
                .frames
                .iter()
                .map(|fr| features.frame_features(fr).expect("features").data.len())
                .sum();
            std::hint::black_box(f);
            t_feat.push(t.elapsed().as_secs_f64());
            let a = expert_action(&sim);
            let t = Instant::now();
            obs = sim.step(a).expect("step");
            t_sim.push(t.elapsed().as_secs_f64());
            if t_sim.len() == steps {
                break 'outer;
            }
        }
    }
    (median(t_sim) * 1e3, median(t_feat) * 1e3)
}

fn main() {
    let steps: usize = std::env::var("GLAM_BENCH_STEPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(400);
    let d_f = 32;
    let (es, ef) = measure(Homes::Easy, steps, d_f);
    let (hs, hf) = measure(Homes::Hard, steps, d_f);
    println!("| part (per step, 4 views of 128 x 128) | easy homes (ms) | hard homes (ms) |");
    println!("|---|---|---|");
    println!("| simulator step: move, ray-cast 4 views, detections | {es:.2} | {hs:.2} |");
    println!("| synthetic features, D_f = {d_f} per pixel | {ef:.2} | {hf:.2} |");
    println!(
        "| **one step with features** | {:.2} ({:.0} steps/s) | {:.2} ({:.0} steps/s) |",
        es + ef,
        1e3 / (es + ef),
        hs + hf,
        1e3 / (hs + hf)
    );
    let json = |s: f64, f: f64| serde_json::json!({ "step_ms": s, "features_ms": f, "steps_per_s": 1e3 / (s + f) });
    println!(
        "{}",
        serde_json::json!({ "steps": steps, "easy": json(es, ef), "hard": json(hs, hf) })
    );
}
