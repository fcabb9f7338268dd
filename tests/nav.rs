//! GLaM Nav in the simulator: with an oracle's waypoints the agent succeeds on a sample of val
//! episodes, and it never calls STOP without the goal in view, even with a detector that misses
//! everything or half of what it sees.

use glam::eval::{run, MakeAgent};
use glam::memory::{Memory, TokenHistory};
use glam::nav::{AgentConfig, Explorer, NavAgent, NearestFrontier, OracleExplorer, Perception};
use glam::sim::{generate, DetectorConfig, Homes, SimConfig, Simulator, Split, SyntheticFeatures};

fn agent(sim: &Simulator, explorer: Box<dyn Explorer>) -> NavAgent {
    let mut service = SyntheticFeatures::new(16, 1);
    service.set_scene(sim.scene().unwrap());
    NavAgent::new(
        AgentConfig::default(),
        Perception {
            service: Box::new(service),
            max_range: 10.0,
            mask_stride: 4,
        },
        explorer,
        Box::new(|| {
            (
                Memory::new(0.1, 16, 0.5, 3, 1.0),
                TokenHistory::new(2, 16, 0.1, 16),
            )
        }),
    )
}

fn small_views() -> SimConfig {
    let mut c = SimConfig::default();
    c.rig.width = 64;
    c.rig.height = 64;
    c
}

#[test]
fn with_the_oracle_waypoint_the_agent_succeeds_on_val_episodes() {
    let episodes = generate(Split::Val, Homes::Easy, 8, 11, 0.88);
    let make: &MakeAgent = &|sim: &Simulator| {
        let oracle = OracleExplorer {
            goal: sim.goal().unwrap().clone(),
            grid: sim.grid().unwrap().clone(),
        };
        Ok(agent(sim, Box::new(oracle)))
    };
    let results = run(make, &episodes, small_views(), 2, &|_| {}, &|_, _, _| {}).unwrap();
    for r in &results {
        assert!(r.metrics.success, "{:?}", r.metrics);
    }
    let spl = results.iter().map(|r| r.metrics.spl).sum::<f32>() / results.len() as f32;
    assert!(spl > 0.6, "mean SPL {spl}");
}

#[test]
fn the_agent_never_stops_without_the_goal_in_view() {
    let episodes = generate(Split::Val, Homes::Easy, 4, 12, 0.88);
    let make: &MakeAgent = &|sim: &Simulator| Ok(agent(sim, Box::new(NearestFrontier)));
    // A detector that sees nothing: the goal is never verified, so no STOP at all.
    let mut blind = small_views();
    blind.detector = DetectorConfig {
        miss_rate: 1.0,
        ..DetectorConfig::default()
    };
    blind.max_steps = 120;
    for r in run(make, &episodes[..2], blind, 2, &|_| {}, &|_, _, _| {}).unwrap() {
        assert!(
            r.metrics.timeout && !r.metrics.false_stop,
            "{:?}",
            r.metrics
        );
    }
    // A detector that misses half and invents some: every STOP is at a success place.
    let mut flaky = small_views();
    flaky.detector = DetectorConfig {
        miss_rate: 0.5,
        false_positive_rate: 0.2,
        min_pixels: 10,
    };
    for r in run(make, &episodes, flaky, 2, &|_| {}, &|_, _, _| {}).unwrap() {
        assert!(!r.metrics.false_stop, "{:?}", r.metrics);
    }
}

#[test]
fn asked_where_a_seen_object_is_the_agent_goes_back_to_it_from_the_saved_memory() {
    use glam::eval::return_demo;
    let make: &MakeAgent = &|sim: &Simulator| Ok(agent(sim, Box::new(NearestFrontier)));
    let file = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("demo-memory.bin");
    // The first of these episodes in which another goal object was seen on the way.
    let demo = generate(Split::Val, Homes::Easy, 6, 0, 0.88)
        .iter()
        .find_map(|ep| return_demo(make, ep, small_views(), &file).ok())
        .expect("a demo episode");
    assert!(demo.first.success);
    assert!(
        demo.answer
            .contains(&format!("A {} was last seen", demo.back.goal)),
        "{}",
        demo.answer
    );
    let back = &demo.back_metrics;
    assert!(back.success, "{back:?}");
    // Straight there from memory, not by exploring again.
    assert!(
        back.path_length <= 1.5 * demo.back.geodesic_distance + 1.0,
        "{back:?} vs {}",
        demo.back.geodesic_distance
    );
    assert!(Memory::load(&file).is_ok());
}
