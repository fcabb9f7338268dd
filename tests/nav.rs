//! GLaM Nav in the simulator: with an oracle's waypoints the agent succeeds on a sample of val
//! episodes, and it never calls STOP without the goal in view, even with a detector that misses
//! everything or half of what it sees.

mod common;

use glam_engine::eval::{run, EpisodeResult, MakeAgent};
use glam_engine::memory::{Memory, MemoryConfig};
use glam_engine::nav::{
    build_agent, AgentConfig, AgentKind, AgentState, Check, ExploreContext, Explorer, Mode,
    NavAgent, NavError, NearestFrontier, OracleExplorer, OracleGoals, Prediction, Predictor,
    Rejection,
};

use glam_engine::perception::Perception;
use glam_engine::robot::{Environment, FeatureService};
use glam_engine::sim::{
    generate, Box3, DetectorConfig, EpisodeMetrics, Homes, Object, Room, RoomType, Scene,
    SimConfig, Simulator, Split, SyntheticFeatures,
};
use glam_engine::tokens::{TokenHistory, TokenPolicy};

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
                Memory::new(&MemoryConfig::default(), 16),
                TokenHistory::new(2, 16, 0.1, 16, TokenPolicy::Nearest),
            )
        }),
    )
}

/// Every episode with 64 x 64 views on two workers.
fn run_small(make: &MakeAgent, episodes: &[glam_engine::sim::Episode]) -> Vec<EpisodeResult> {
    run(
        make,
        episodes,
        small_views(),
        2,
        &|_| Ok(()),
        &|_, _, _| {},
        None,
    )
    .unwrap()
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
            goals: OracleGoals::of(sim).unwrap(),
        };
        Ok(agent(sim, Box::new(oracle)))
    };
    let results = run_small(make, &episodes);
    for r in &results {
        assert!(r.metrics.success, "{:?}", r.metrics);
    }
    let spl = results.iter().map(|r| r.metrics.spl).sum::<f32>() / results.len() as f32;
    assert!(spl > 0.6, "mean SPL {spl}");
    // The decision log against the simulator's geodesics: the oracle's subgoals, 2 m along the
    // shortest way, are nearer the goal than the nearest frontier more often than not.
    let d: Vec<_> = results
        .iter()
        .filter_map(|r| r.decisions.as_ref())
        .collect();
    assert_eq!(d.len(), results.len());
    let (nearer, farther) = d.iter().fold((0, 0), |(a, b), d| {
        (a + d.nearer_goal, b + d.farther_from_goal)
    });
    assert!(nearer > 2 * farther, "nearer {nearer}, farther {farther}");
}

#[test]
fn nearest_frontier_exploration_logs_every_choice_as_the_nearest() {
    let episodes = generate(Split::Val, Homes::Easy, 3, 12, 0.88);
    let make: &MakeAgent = &|sim: &Simulator| Ok(agent(sim, Box::new(NearestFrontier)));
    let results = run(
        make,
        &episodes,
        small_views(),
        2,
        &|_| Ok(()),
        &|_, _, _| {},
        None,
    )
    .unwrap();
    for r in &results {
        let d = r
            .decisions
            .as_ref()
            .expect("the simulator judges the choices");
        assert!(d.made > 0 && d.not_nearest == 0, "{d:?}");
        assert_eq!(d.mean_extra_to_goal_m, None);
        // Every choice is among at least one reachable frontier, and asks about at most Q.
        let asked: u32 = d.asked_m_histogram.iter().sum();
        assert!(
            d.made <= asked && asked <= 16 * d.made,
            "{asked} asked in {} choices",
            d.made
        );
    }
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
    for r in run(
        make,
        &episodes[..2],
        blind,
        2,
        &|_| Ok(()),
        &|_, _, _| {},
        None,
    )
    .unwrap()
    {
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
    for r in run(make, &episodes, flaky, 2, &|_| Ok(()), &|_, _, _| {}, None).unwrap() {
        assert!(!r.metrics.false_stop, "{:?}", r.metrics);
    }
}

#[test]
fn asked_where_a_seen_object_is_the_agent_goes_back_to_it_from_the_saved_memory() {
    use glam_engine::eval::return_demo;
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

#[test]
fn the_exact_mcnemar_test_matches_its_binomial_closed_form() {
    use glam_engine::eval::mcnemar_exact;
    // 5 discordant episodes all one way: 2 * (1/2)^5.
    assert!((mcnemar_exact(5, 0) - 0.0625).abs() < 1e-12);
    assert_eq!(mcnemar_exact(0, 5), mcnemar_exact(5, 0));
    // 3 against 7: 2 * (C(10,0) + C(10,1) + C(10,2) + C(10,3)) / 2^10 = 352 / 1024.
    assert!((mcnemar_exact(3, 7) - 352.0 / 1024.0).abs() < 1e-12);
    // Ties, and nothing discordant, are no evidence; thousands of episodes do not overflow.
    assert_eq!(mcnemar_exact(6, 6), 1.0);
    assert_eq!(mcnemar_exact(0, 0), 1.0);
    let p = mcnemar_exact(950, 1050);
    // The normal approximation with continuity correction: z = (|b - c| - 1) / sqrt(b + c).
    let z: f64 = 99.0 / 2000f64.sqrt();
    let normal_tail = 0.5 * common::erfc(z / std::f64::consts::SQRT_2);
    assert!(
        p > 0.0 && (p / (2.0 * normal_tail) - 1.0).abs() < 0.05,
        "{p} against {}",
        2.0 * normal_tail
    );
}

#[test]
fn the_paired_bootstrap_interval_agrees_with_the_normal_one_on_many_episodes() {
    use glam_engine::eval::bootstrap_mean;
    // Constant differences: no spread, the interval is the point.
    let e = bootstrap_mean(&[0.25; 50], 2000, 7);
    assert_eq!((e.mean, e.ci95), (0.25, [0.25, 0.25]));
    // 400 differences from a fixed generator: the bootstrap's 95% interval is within 10% of
    // mean -+ 1.96 s / sqrt(n), and a seed gives the same interval again.
    let mut rng = glam_engine::tensor::random::SplitMix::named(3, "differences");
    let v: Vec<f32> = (0..400).map(|_| 0.05 + 0.3 * rng.normal()).collect();
    let normal = glam_engine::sim::Estimate::of(&v);
    let boot = bootstrap_mean(&v, 10_000, 1);
    assert_eq!(boot.mean, normal.mean);
    for k in 0..2 {
        let (hb, hn) = (boot.ci95[k] - boot.mean, normal.ci95[k] - normal.mean);
        assert!((hb / hn - 1.0).abs() < 0.1, "{boot:?} against {normal:?}");
    }
    assert_eq!(bootstrap_mean(&v, 10_000, 1), boot);
}

/// The scene a hard episode of the tests ran in, as the generator made it then
/// (`tests/fixtures/scenes/<episode>.json`): the hard homes have been re-calibrated since, and
/// a failure a test reproduces lives in its home.
fn fixture_scene(episode: &str) -> Scene {
    /// An object: id, category, its box's corners, its room.
    type ObjectRow = (u32, String, [f32; 3], [f32; 3], usize);
    #[derive(serde::Deserialize)]
    struct SceneFile {
        seed: u64,
        size: [f32; 2],
        rooms: Vec<(RoomType, [f32; 2], [f32; 2])>,
        walls: Vec<([f32; 3], [f32; 3])>,
        objects: Vec<ObjectRow>,
    }
    let path = format!(
        "{}/tests/fixtures/scenes/{episode}.json",
        env!("CARGO_MANIFEST_DIR")
    );
    let f: SceneFile = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let rooms = f
        .rooms
        .into_iter()
        .map(|(kind, min, max)| Room { kind, min, max })
        .collect();
    let walls = f
        .walls
        .into_iter()
        .map(|(min, max)| Box3 { min, max })
        .collect();
    let objects = f
        .objects
        .into_iter()
        .map(|(id, category, min, max, room)| Object {
            id,
            // A scene's categories are static names; a test can leak its few.
            category: Box::leak(category.into_boxed_str()),
            bounds: Box3 { min, max },
            room,
        })
        .collect();
    let mut scene = Scene::from_parts(f.size, rooms, walls, objects);
    (scene.seed, scene.homes) = (f.seed, Homes::Hard);
    scene
}

/// One episode run by an agent as `glam eval` builds it, at the simulator's own size: the
/// metrics and the agent's state after each step.
fn episode_in(
    kind: AgentKind,
    sim: Simulator,
    ep: &glam_engine::sim::Episode,
) -> (EpisodeMetrics, Vec<AgentState>) {
    episode_with(kind, sim, ep, |sim| {
        let mut service = SyntheticFeatures::new(32, 1);
        service.set_scene(sim.scene().unwrap());
        service
    })
}

/// [`episode_in`] with the features `service` makes for the simulator once reset.
fn episode_with(
    kind: AgentKind,
    mut sim: Simulator,
    ep: &glam_engine::sim::Episode,
    service: impl FnOnce(&Simulator) -> SyntheticFeatures,
) -> (EpisodeMetrics, Vec<AgentState>) {
    let mut obs = Environment::reset(&mut sim, ep).unwrap();
    let service = service(&sim);
    let max_range = sim.config.rig.max_depth;
    let mut agent =
        glam_engine::nav::build_agent(kind, &None, Box::new(service), max_range, Some(&sim), None)
            .unwrap();
    glam_engine::nav::Agent::reset(&mut agent, &ep.goal).unwrap();
    let mut states = vec![];
    while !obs.done {
        let a = glam_engine::nav::Agent::act(&mut agent, &obs).unwrap();
        states.push(agent.state().clone());
        obs = Environment::step(&mut sim, a).unwrap();
    }
    (sim.metrics(), states)
}

#[test]
fn a_sofa_seen_as_a_chair_from_some_headings_is_approached_and_stopped_at() {
    // One of the loop's development episodes (hard train, seed 99, in the homes of
    // docs/results/hard200): the oracle reached the sofa and timed out beside it. Its label
    // votes, one per detection, went for and against as it turned, so it switched between
    // approaching it and exploring; then, turning on the spot at a success place, it missed the
    // sofa three times and the memory dropped it. Now a viewpoint casts one vote, its majority, and turning where the
    // robot already looked counts no misses. (A chair on the way, taken for a sofa and nearest
    // the chair's text by a small margin, is now undecided and looked at from other sides
    // when the robot passes close: one approach more, two switches.)
    let (m, states) = agent_on(
        AgentKind::Oracle,
        r#"{"id":"train-hard-99-8","split":"train","scene_seed":313481,"homes":"hard","start":[14.225,10.125,2.7251966],"goal":"sofa","goal_instances":[25],"geodesic_distance":35.951992}"#,
    );
    assert!(m.success, "{m:?}");
    let switches = states
        .windows(2)
        .filter(|w| (w[0].mode == Mode::Approach) != (w[1].mode == Mode::Approach))
        .count();
    assert!(
        switches <= 8,
        "{switches} switches between approaching and not"
    );
}

#[test]
fn a_goal_whose_final_approach_failed_is_reached_from_another_side() {
    // The oracle stood 0.96 m from a sofa, not a success place, and went back and forth between
    // the spot and the final approach from it for the rest of the episode. The final approach
    // now starts from no spot the agent has given up on.
    let (m, _) = agent_on(
        AgentKind::Oracle,
        r#"{"id":"train-hard-99-7","split":"train","scene_seed":37300,"homes":"hard","start":[11.925,7.125,1.9567282],"goal":"sofa","goal_instances":[16,37],"geodesic_distance":13.125206}"#,
    );
    assert!(m.success, "{m:?}");
}

#[test]
fn a_robot_between_two_headings_steps_instead_of_turning_back_and_forth() {
    // The oracle's start in this episode of docs/results/hard200-finish: the path, planned
    // again on the map seen from each heading, lay just beyond the turn tolerance on the right
    // from one heading and on the left from the next, and the robot turned right, left, right
    // for all 500 steps, 18.4 m from the sofa. It now reaches the sofa; whether it stops there
    // is the look-alike rule's (this sofa's feature is nearest the chair's text, and it is seen
    // as a sofa from fewer close sides than `look_alike_votes` asks for).
    let (m, _) = agent_on(
        AgentKind::Oracle,
        r#"{"id":"val-hard-2028-114","split":"val","scene_seed":1079321,"homes":"hard","start":[8.675,2.4750001,-0.1905098],"goal":"sofa","goal_instances":[58,67],"geodesic_distance":18.383148}"#,
    );
    assert!(m.distance_to_goal == 0.0 && m.path_length > 10.0, "{m:?}");
}

#[test]
fn a_path_round_a_corner_is_followed_round_it_not_cut_across() {
    // Two of the oracle's failures on docs/results/hard200-finish's episodes (round 2, in
    // their fixture scenes). The path follower stepped at the path's point 0.4 m ahead, which
    // cut the corner the path went round: at the start of val-hard-2029-131 the step clipped a
    // wall the map showed a few centimetres farther off, the block put ahead after the
    // collision closed the alcove's only way out, and the robot turned on the spot for 500
    // steps, 35 m from the tv; in val-hard-2029-52 the same cut collided 0.05 m from a
    // success place, and the robot turned back and forth there until the time ran out. The
    // robot now steps only at path points its straight line reaches as clear of obstacles as
    // the path itself.
    let (m, _) = agent_on(
        AgentKind::Oracle,
        r#"{"id":"val-hard-2029-131","split":"val","scene_seed":1082681,"homes":"hard","start":[14.825,12.025001,2.7480977],"goal":"tv","goal_instances":[24],"geodesic_distance":35.23899}"#,
    );
    assert!(m.success, "{m:?}");
    let (m, _) = agent_on(
        AgentKind::Oracle,
        r#"{"id":"val-hard-2029-52","split":"val","scene_seed":1026117,"homes":"hard","start":[16.875,7.775,-3.0479364],"goal":"plant","goal_instances":[35,53,61],"geodesic_distance":18.686869}"#,
    );
    assert!(m.success && m.collisions <= 1, "{m:?}");
}

#[test]
fn the_oracle_reaches_every_goal_and_stops_only_there() {
    // Both ceilings go where the simulator's geodesics say and verify as every agent does.
    let episodes = generate(Split::Train, Homes::Hard, 6, 99, 0.88);
    let results = |kind: AgentKind| {
        let make: &MakeAgent = &|sim: &Simulator| {
            let mut service = SyntheticFeatures::new(32, 1);
            service.set_scene(sim.scene().unwrap());
            let range = sim.config.rig.max_depth;
            build_agent(kind, &None, Box::new(service), range, Some(sim), None)
        };
        let config = SimConfig::default();
        run(make, &episodes, config, 2, &|_| Ok(()), &|_, _, _| {}, None).unwrap()
    };
    for r in results(AgentKind::Oracle) {
        assert!(r.metrics.success, "oracle: {:?}", r.metrics);
    }
    let results = results(AgentKind::OracleFrontier);
    for r in &results {
        assert!(!r.metrics.false_stop, "oracle-frontier: {:?}", r.metrics);
    }
    assert!(results.iter().filter(|r| r.metrics.success).count() >= 4);
}

#[test]
fn oracle_rooms_reads_the_hard_homes_tables_only() {
    // Its room-type rule is the hard homes' layout's: in an easy home it says so.
    let ep = generate(Split::Val, Homes::Easy, 1, 3, 0.88).remove(0);
    let mut sim = Simulator::new(SimConfig::default());
    sim.reset(&ep).unwrap();
    let service = Box::new(SyntheticFeatures::new(32, 1));
    let err = build_agent(
        AgentKind::OracleRooms,
        &None,
        service,
        5.0,
        Some(&sim),
        None,
    )
    .err()
    .expect("oracle-rooms in an easy home");
    assert!(err.to_string().contains("hard homes"), "{err}");
}

/// One episode (a hard episode of earlier homes, `docs/results/hard200-calibration` unless it
/// says otherwise, in its fixture scene), run by `kind`.
fn agent_on(kind: AgentKind, episode: &str) -> (EpisodeMetrics, Vec<AgentState>) {
    let ep: glam_engine::sim::Episode = serde_json::from_str(episode).unwrap();
    let sim = match ep.homes {
        Homes::Hard => Simulator::with_scene(SimConfig::default(), fixture_scene(&ep.id)),
        Homes::Easy => Simulator::new(SimConfig::default()),
    };
    episode_in(kind, sim, &ep)
}

fn frontier_on(episode: &str) -> EpisodeMetrics {
    agent_on(AgentKind::Frontier, episode).0
}

#[test]
fn a_goal_whose_detection_comes_and_goes_with_the_view_is_approached_not_turned_at() {
    // The chair is detected from one heading and taken for a sofa from the next, so the
    // landmark's confidence halved and doubled at every turn: the agent, 0.2 m from a success
    // place, switched between approaching it and exploring, turning on the spot for 470 steps.
    // A verified goal now stays the target while the memory keeps it.
    let m = frontier_on(
        r#"{"id": "val-hard-2026-34", "split": "val", "scene_seed": 1050321, "homes": "hard", "start": [11.325, 4.875, -2.2992187], "goal": "chair", "goal_instances": [22, 23, 26, 29, 32, 34, 44], "geodesic_distance": 4.387133}"#,
    );
    assert!(m.success && m.steps < 100, "{m:?}");
}

#[test]
fn a_collision_neither_seals_the_agent_in_nor_repeats_hundreds_of_times() {
    // Started against furniture the map shows as free: the point the first collision blocked,
    // inflated by the robot's radius, covered the robot's own cell and closed every way out
    // for good (500 steps without moving).
    let m = frontier_on(
        r#"{"id": "val-hard-2026-58", "split": "val", "scene_seed": 1044827, "homes": "hard", "start": [11.675, 3.025, 1.502291], "goal": "bed", "goal_instances": [16, 18, 28, 38, 45], "geodesic_distance": 4.0623074}"#,
    );
    assert!(m.success && m.path_length > 1.0, "{m:?}");
    // Here the same blocked forward step was taken 336 times.
    let m = frontier_on(
        r#"{"id": "val-hard-2026-176", "split": "val", "scene_seed": 1008300, "homes": "hard", "start": [13.375, 1.575, 1.8044026], "goal": "tv", "goal_instances": [29], "geodesic_distance": 11.002987}"#,
    );
    assert!(m.success && m.collisions <= 10, "{m:?}");
}

#[test]
fn a_false_detection_seen_twice_from_the_start_is_not_stopped_at() {
    // A patch of wall by the start was taken for a sofa in two views as the robot turned (the
    // hard detector's false detections persist at a place): two observations, confidence
    // 0.82, and a STOP at the second step, 4.1 m from the nearest sofa. STOP now needs the
    // goal's label from two places (`nav/votes.rs`).
    let m = frontier_on(
        r#"{"id": "val-hard-2026-132", "split": "val", "scene_seed": 1043433, "homes": "hard", "start": [4.275, 0.425, 2.242482], "goal": "sofa", "goal_instances": [23, 27], "geodesic_distance": 4.148423}"#,
    );
    assert!(m.success && !m.false_stop, "{m:?}");
}

#[test]
fn a_robot_the_inflated_map_closes_in_walks_out_the_way_it_came() {
    // Easy val episode 158 of the fresh-seed run (`docs/results/val500`): after a collision
    // the map, its obstacles a voxel nearer than they are and inflated by the robot's radius,
    // left no passable cell around the robot, and it turned on the spot for 400 steps. The
    // cells it stood on are now passable whatever their clearance.
    let m = frontier_on(
        r#"{"id": "val-2027-158", "split": "val", "scene_seed": 1090374, "start": [2.675, 5.425, 0.86439204], "goal": "tv", "goal_instances": [25], "geodesic_distance": 7.0221562}"#,
    );
    assert!(m.success, "{m:?}");
}

/// A scripted scene of seed `seed`: a room of `size` with `walls` inside it and `objects`
/// (category, box), numbered as the scene numbers them; the frontier agent runs one episode in
/// it from `start` to the goal `goal` (all instances of that category), as `glam eval` builds
/// the agent: the metrics and its state after each step.
fn scripted(
    seed: u64,
    homes: Homes,
    size: [f32; 2],
    walls: &[([f32; 3], [f32; 3])],
    objects: &[(&'static str, [f32; 3], [f32; 3])],
    start: [f32; 3],
    goal: &str,
) -> (EpisodeMetrics, Vec<AgentState>) {
    let scene = scripted_scene(seed, homes, size, walls, objects);
    let instances = scene
        .objects
        .iter()
        .filter(|o| o.category == goal)
        .map(|o| o.id)
        .collect();
    let ep = scripted_episode(&scene, start, goal, instances);
    let sim = Simulator::with_scene(SimConfig::default(), scene);
    episode_in(AgentKind::Frontier, sim, &ep)
}

/// The scene of [`scripted`].
fn scripted_scene(
    seed: u64,
    homes: Homes,
    size: [f32; 2],
    walls: &[([f32; 3], [f32; 3])],
    objects: &[(&'static str, [f32; 3], [f32; 3])],
) -> Scene {
    let mut scene = Scene::empty_room(size);
    scene.homes = homes;
    let mut walls_all = scene.walls.clone();
    walls_all.extend(walls.iter().map(|&(min, max)| Box3 { min, max }));
    let objects: Vec<Object> = objects
        .iter()
        .enumerate()
        .map(|(i, &(category, min, max))| Object {
            id: 16 + i as u32,
            category,
            bounds: Box3 { min, max },
            room: 0,
        })
        .collect();
    let mut scene = Scene::from_parts(size, scene.rooms.clone(), walls_all, objects);
    (scene.seed, scene.homes) = (seed, homes);
    scene
}

/// An episode in `scene` from `start` to `goal`, succeeding at `instances`.
fn scripted_episode(
    scene: &Scene,
    start: [f32; 3],
    goal: &str,
    instances: Vec<u32>,
) -> glam_engine::sim::Episode {
    glam_engine::sim::Episode {
        id: "scripted".into(),
        split: Split::Val,
        scene_seed: scene.seed,
        homes: scene.homes,
        start,
        goal: goal.into(),
        goal_instances: instances,
        geodesic_distance: 1.0,
    }
}

/// A look-alike pair in a scripted room, the detector and the features told apart: the
/// simulator's scene is of easy homes, whose detector reports every object as what it is, and
/// the features are of the hard homes' scene in which object 16 is `features_as` (its
/// feature leaning as that scene's seed draws it). The first seed below 4000 for which
/// `wanted` holds of the feature check of object 16 for `goal` against `look_alike` (nearest
/// category, margin) is taken. Returns the episode's metrics and states, and that check.
fn look_alike_run(
    objects: &[(&'static str, [f32; 3], [f32; 3])],
    features_as: &'static str,
    [goal, look_alike]: [&str; 2],
    instances: Vec<u32>,
    wanted: impl Fn(&Check) -> bool,
) -> (EpisodeMetrics, Vec<AgentState>, Check) {
    let size = [9.0, 4.0];
    let mut as_featured = objects.to_vec();
    as_featured[0].0 = features_as;
    let (seed, service, check) = (0..4000)
        .find_map(|seed| {
            let scene = scripted_scene(seed, Homes::Hard, size, &[], &as_featured);
            let mut service = SyntheticFeatures::new(32, 1);
            service.set_scene(&scene);
            let feature = service.instance_feature(16).unwrap().to_vec();
            let text = |s: &mut SyntheticFeatures, c: &str| s.text_feature(c).unwrap();
            let (goal_text, other) = (text(&mut service, goal), text(&mut service, look_alike));
            let check = Check::of(&feature, goal, &goal_text, [(look_alike, &other[..])]);
            wanted(&check).then_some((seed, service, check))
        })
        .expect("a seed for the wanted check");
    let scene = scripted_scene(seed, Homes::Easy, size, &[], objects);
    let ep = scripted_episode(&scene, [1.0, 2.0, 0.0], goal, instances);
    let sim = Simulator::with_scene(SimConfig::default(), scene);
    let (m, states) = episode_with(AgentKind::Frontier, sim, &ep, |_| service);
    (m, states, check)
}

#[test]
fn a_sofa_whose_feature_is_nearest_the_chairs_text_is_stopped_at_once_seen_close_as_a_sofa() {
    // The traced sofa of issue 60's oracle: 13 of its landmarks rejected for good by their
    // features, 0.806 with the sofa's text and a hair nearer the chair's, while it was seen
    // as a sofa from close again and again. Close views now outweigh so small a margin.
    let rule = AgentConfig::default();
    let (m, states, check) = look_alike_run(
        &[("sofa", [5.0, 1.2, 0.0], [6.8, 2.1, 0.8])],
        "sofa",
        ["sofa", "chair"],
        vec![16],
        |c| c.nearest == "chair" && c.similarity >= 0.6 && c.margin < 0.5 * rule.look_alike_margin,
    );
    assert!(m.success && !m.false_stop, "{m:?} {check:?}");
    // It was looked at and stopped at, never given up on.
    assert!(
        states.iter().all(|s| s.rejected.is_empty()),
        "{:?}",
        states.last()
    );
    assert_eq!(modes(&states).last(), Some(&Mode::Stop));
}

#[test]
fn a_look_alike_the_detector_always_reports_as_the_goal_is_rejected_by_its_feature() {
    // Issue 60's false stop: a monitor 0.88 m from the start reported as a tv in all nine of
    // its detections, stopped at 15 m from the only tv. The detector never said "monitor", so
    // the check, against the categories it had named, did not hold the monitor's text. Here
    // the detector reports the monitor as a tv every time; the tv is across the room.
    let (m, states, check) = look_alike_run(
        &[
            ("tv", [2.2, 2.6, 0.4], [2.6, 2.7, 0.8]),
            ("tv", [8.4, 0.5, 0.4], [8.9, 0.7, 1.0]),
        ],
        "monitor",
        ["tv", "monitor"],
        vec![17],
        |c| c.nearest == "monitor" && c.similarity >= 0.6 && c.margin > 0.15,
    );
    assert!(m.success && !m.false_stop, "{m:?} {check:?}");
    let last = states.last().unwrap();
    let decoy: Vec<_> = last.rejected.iter().filter(|r| r.at[0] < 4.0).collect();
    assert!(
        !decoy.is_empty(),
        "the monitor was not rejected: {:?}",
        last.rejected
    );
    for r in decoy {
        assert_eq!(
            (r.why, r.nearest.as_str()),
            (Rejection::Features, "monitor"),
            "{r:?}"
        );
    }
}

fn modes(states: &[AgentState]) -> Vec<Mode> {
    states.iter().map(|s| s.mode).collect()
}

#[test]
fn two_goal_instances_seen_as_one_are_stopped_at_by_their_surface_not_their_box() {
    // Two chairs corner to corner fuse into one landmark whose box holds two empty corners;
    // from the top-left, 0.9 m from the box is 1.1 m from either chair. Stopping by the box
    // was a false stop there; by the nearest point seen on the chairs it is a success.
    let (m, states) = scripted(
        0,
        Homes::Easy,
        [6.0, 6.0],
        &[],
        &[
            ("chair", [2.7, 2.7, 0.0], [3.0, 3.0, 0.9]),
            ("chair", [3.0, 3.0, 0.0], [3.3, 3.3, 0.9]),
        ],
        [1.0, 5.0, -std::f32::consts::FRAC_PI_4],
        "chair",
    );
    assert!(m.success && !m.false_stop, "{m:?} {:?}", modes(&states));
}

#[test]
fn an_obstacle_the_map_shows_as_free_is_learned_from_its_collisions_not_retried() {
    // A shelf across the near door, above the robot's body band: the map shows the door free,
    // the simulator blocks it, and grazing rays leave gaps in the long wall beside the way
    // round. Blocking one point per collision, forgotten after 40 steps, the agent bumped 22
    // times (7 at the door, coming back to it) and took 373 steps; a collision now blocks
    // the robot's width, for longer each time it comes back, a forward step that collided is
    // not taken again from that pose and heading, and no step is taken that the map shows
    // ends against an obstacle.
    let (m, states) = scripted(
        0,
        Homes::Easy,
        [10.0, 12.0],
        &[
            ([4.95, 0.0, 0.0], [5.05, 0.6, 2.6]),
            ([4.95, 1.6, 0.0], [5.05, 10.6, 2.6]),
            ([4.6, 0.6, 1.6], [5.4, 1.6, 2.0]),
        ],
        &[("toilet", [8.8, 0.8, 0.0], [9.3, 1.3, 0.5])],
        [1.0, 1.1, 0.0],
        "toilet",
    );
    assert!(
        m.success && m.collisions <= 12 && m.steps < 300,
        "{m:?} {:?}",
        modes(&states)
    );
}

#[test]
fn with_no_frontier_left_the_agent_goes_closer_to_what_it_saw_only_from_afar() {
    // A room seen whole from its centre: no frontier is left at once, and the toilet in a
    // corner is too small at 4 m for the detector (of hard homes) to see. The agent turned on
    // the spot until the budget ran out; it now goes to the space seen only from afar.
    let (m, states) = scripted(
        0,
        Homes::Hard,
        [7.0, 7.0],
        &[],
        &[("toilet", [6.5, 6.5, 0.0], [6.9, 6.9, 0.4])],
        [3.5, 3.5, 0.0],
        "toilet",
    );
    assert!(m.success, "{m:?}");
    assert!(modes(&states).contains(&Mode::Revisit), "{states:?}");
}

/// A predictor that knows the goal: the map score of a place asked about falls with its geodesic
/// distance to the goal (the simulator's), from 0 at the goal; no waypoint.
struct GoalDistance(OracleGoals);

impl Predictor for GoalDistance {
    fn queries(&self) -> usize {
        16
    }

    fn predict(
        &mut self,
        _ctx: &ExploreContext,
        asked: &[[f32; 2]],
    ) -> Result<Prediction, NavError> {
        let (goal, grid) = (self.0.goal(), &self.0.grid);
        Ok(Prediction {
            map: asked
                .iter()
                .map(|&p| Some(-goal.distance_near(grid, p) / 100.0))
                .collect(),
            waypoint: None,
        })
    }
}

/// The planning expert's one choice: retrieved candidates score their cosine (>= 0.5) and this
/// predictor's frontiers at most 0, so the candidates come first, then the frontier nearest
/// the goal. More of the choices lead nearer the goal than with retrieval's nearest frontier,
/// and every episode succeeds.
#[test]
fn the_expert_takes_the_candidates_and_the_predicted_frontiers_in_one_choice() {
    use glam_engine::nav::{Outputs, PlanningExpert, RetrievalExplorer};
    let episodes = generate(Split::Val, Homes::Easy, 6, 13, 0.88);
    let nearer = |results: &[EpisodeResult]| -> u32 {
        results
            .iter()
            .map(|r| {
                r.decisions
                    .as_ref()
                    .expect("the simulator judges the choices")
                    .nearer_goal
            })
            .sum()
    };
    let baseline = run_small(
        &|sim: &Simulator| Ok(agent(sim, Box::<RetrievalExplorer>::default())),
        &episodes,
    );
    let with_truth = run_small(
        &|sim: &Simulator| {
            let predictor = Box::new(GoalDistance(OracleGoals::of(sim).unwrap()));
            let expert = PlanningExpert::new("goal-distance", predictor, Outputs::Map);
            Ok(agent(sim, Box::new(expert)))
        },
        &episodes,
    );
    for r in &with_truth {
        assert!(r.metrics.success, "{:?}", r.metrics);
    }
    let (a, b) = (nearer(&baseline), nearer(&with_truth));
    assert!(
        b > a,
        "choices nearer the goal: {a} with the nearest frontier, {b} with the goal's distance"
    );
}

/// [`GoalDistance`] with no answer at every second place asked.
struct EverySecond(GoalDistance);

impl Predictor for EverySecond {
    fn queries(&self) -> usize {
        self.0.queries()
    }

    fn predict(
        &mut self,
        ctx: &ExploreContext,
        asked: &[[f32; 2]],
    ) -> Result<Prediction, NavError> {
        let mut p = self.0.predict(ctx, asked)?;
        p.map.iter_mut().skip(1).step_by(2).for_each(|m| *m = None);
        Ok(p)
    }
}

/// With `place_spacing`, the expert asks its predictor at a lattice of places around the
/// frontiers, and the decision log counts those places (`asked_m`): more a decision than the
/// at most 16 frontiers' targets it asks at by default (a disc of 8 m holds 50 places of 2 m);
/// and, apart, those it answered (`answered_m`): all of them, or, with no answer at every
/// second place, the first, third and so on of each decision's.
#[test]
fn the_decision_log_counts_the_places_the_predictor_is_asked_about() {
    use glam_engine::nav::{Outputs, PlanningExpert};
    let episodes = generate(Split::Val, Homes::Easy, 1, 13, 0.88);
    let answered = |spacing: f32, every_second: bool| -> (u32, u32, u32) {
        let results = run_small(
            &|sim: &Simulator| {
                let goal = GoalDistance(OracleGoals::of(sim).unwrap());
                let predictor: Box<dyn Predictor> = if every_second {
                    Box::new(EverySecond(goal))
                } else {
                    Box::new(goal)
                };
                let expert = PlanningExpert::new("goal-distance", predictor, Outputs::Map);
                let mut a = agent(sim, Box::new(expert));
                a.config.place_spacing = spacing;
                Ok(a)
            },
            &episodes,
        );
        let d = results[0].decisions.as_ref().expect("the simulator judges");
        assert!(d.made > 0);
        let sum = |h: &[u32]| h.iter().sum();
        (
            sum(&d.asked_m_histogram),
            sum(&d.answered_m_histogram),
            d.made,
        )
    };
    let ((targets, all, made), (places, _, made_lattice)) =
        (answered(0.0, false), answered(2.0, false));
    assert_eq!(all, targets, "every place answered");
    let (asked, half, made_half) = answered(2.0, true);
    assert!(
        2 * half >= asked && 2 * half <= asked + made_half && half < asked,
        "{half} of {asked} places answered over {made_half} decisions"
    );
    assert!(
        targets > 0 && targets <= 16 * made,
        "{targets} targets, {made} decisions"
    );
    assert!(
        places > 16 * made_lattice,
        "{places} places, {made_lattice} decisions"
    );
}

#[test]
fn a_look_alike_whose_features_are_not_the_goals_is_given_up_on_for_good() {
    // A sofa between the start and the chair: the hard detector takes it for a chair from some
    // viewpoints. Its fused feature is nearer the sofa's text than the chair's, so it is
    // rejected with that evidence, and from then on neither verified nor gone to again.
    let (m, states) = scripted(
        // The detector takes the sofa for a chair from two viewpoints in this scene's draws.
        0,
        Homes::Hard,
        [9.0, 4.0],
        &[],
        &[
            ("sofa", [3.0, 1.5, 0.0], [3.9, 2.5, 0.8]),
            ("chair", [8.3, 0.3, 0.0], [8.7, 0.7, 0.9]),
        ],
        [1.0, 2.0, 0.0],
        "chair",
    );
    assert!(m.success && !m.false_stop, "{m:?}");
    let last = states.last().unwrap();
    let rejected: Vec<_> = last
        .rejected
        .iter()
        .filter(|r| r.why == Rejection::Features)
        .collect();
    assert!(!rejected.is_empty(), "the sofa was never taken for a chair");
    for r in rejected {
        assert_eq!(r.nearest, "sofa", "{r:?}");
        assert!(r.at[0] > 2.5 && r.at[0] < 4.4, "{r:?}");
        let from = states
            .iter()
            .position(|s| s.rejected.iter().any(|x| x.id == r.id))
            .unwrap();
        for s in &states[from..] {
            assert_ne!(
                s.verified.as_ref().map(|l| l.id),
                Some(r.id),
                "{:?}",
                s.mode
            );
        }
    }
}

/// A version-2 model (tests/fixtures/glam-qwen3_5-v2) in the loop: the agent keeps the frontier
/// cells with each history step, GLaM's samples hold the whole map cut into cells of several
/// levels, and every prediction is accepted (coords within the model's 51 m, cells in range).
#[test]
fn a_version_2_model_explores_from_the_whole_map() {
    let glam = std::sync::Arc::new(
        glam_engine::model::Glam::load(&common::model_dir("glam-qwen3_5-v2")).unwrap(),
    );
    let ep = generate(Split::Val, Homes::Hard, 1, 31, 0.88).remove(0);
    let mut sim = Simulator::new(small_views());
    let mut obs = Environment::reset(&mut sim, &ep).unwrap();
    let mut service = SyntheticFeatures::new(glam.config.d_f, 1);
    service.set_scene(sim.scene().unwrap());
    let range = sim.config.rig.max_depth;
    let mut agent = build_agent(
        AgentKind::Glam,
        &Some(glam.clone()),
        Box::new(service),
        range,
        Some(&sim),
        None,
    )
    .unwrap();
    glam_engine::nav::Agent::reset(&mut agent, &ep.goal).unwrap();
    let mut farthest = 0.0f32;
    let mut levels = std::collections::BTreeSet::new();
    for _ in 0..120 {
        if obs.done {
            break;
        }
        let a = glam_engine::nav::Agent::act(&mut agent, &obs).unwrap();
        let inputs = agent.history.assemble(&obs.pose.robot_to_world());
        assert_eq!(inputs.cells.len(), inputs.mask.len());
        for ((c, cell), _) in inputs
            .coords
            .iter()
            .zip(&inputs.cells)
            .zip(&inputs.mask)
            .filter(|(_, m)| **m)
        {
            farthest = farthest.max((c[0] as f32).hypot(c[1] as f32) * glam.config.token_size);
            levels.insert(cell[0]);
        }
        obs = Environment::step(&mut sim, a).unwrap();
    }
    assert!(!agent.decisions.is_empty(), "GLaM chose among frontiers");
    assert!(
        agent.explorer.predictor_ms() > 0.0,
        "and predicted to do so"
    );
    assert!(farthest > 3.0, "the farthest token {farthest} m away");
    // N = 30 and cells up to 1.6 m: the coarsest cells nearly fill the budget.
    assert!(levels.len() >= 2, "cells of levels {levels:?}");
}

/// GLaM's predictor as the loop uses it, each answer checked against the same place asked
/// alone, and the most places a decision asked.
struct AskedAlone {
    inner: glam_engine::nav::GlamPredictor,
    checked: std::sync::Arc<std::sync::atomic::AtomicUsize>,
    most: std::sync::Arc<std::sync::atomic::AtomicUsize>,
}

impl Predictor for AskedAlone {
    fn queries(&self) -> usize {
        self.inner.queries()
    }

    fn needs_history(&self) -> bool {
        true
    }

    fn predict(
        &mut self,
        ctx: &ExploreContext,
        asked: &[[f32; 2]],
    ) -> Result<Prediction, NavError> {
        use std::sync::atomic::Ordering;
        let all = self.inner.predict(ctx, asked)?;
        assert_eq!(all.map.len(), asked.len(), "a score for every place");
        for j in [0, asked.len() / 2, asked.len().saturating_sub(1)] {
            if let Some(p) = asked.get(j) {
                let alone = self.inner.predict(ctx, std::slice::from_ref(p))?;
                let (a, b) = (all.map[j].unwrap(), alone.map[0].unwrap());
                assert!(
                    (a - b).abs() < 1e-5,
                    "place {j} of {}: {a} vs {b} alone",
                    asked.len()
                );
                self.checked.fetch_add(1, Ordering::Relaxed);
            }
        }
        self.most.fetch_max(asked.len(), Ordering::Relaxed);
        Ok(all)
    }
}

/// With a lattice of places (`place_spacing`) GLaM is asked at every place, more than its Q
/// = 16 queries, and each place's score is the one it gets asked alone: a place's answer reads
/// the cached context by itself (`Glam::read`), so the lattice the ceiling scores
/// (docs/results/hard-ceiling-map) is what the model answers, not its nearest Q places.
#[test]
fn glam_answers_every_place_of_the_lattice_each_as_if_asked_alone() {
    use glam_engine::nav::{GlamPredictor, Outputs, PlanningExpert};
    use std::sync::atomic::{AtomicUsize, Ordering};
    let glam = std::sync::Arc::new(
        glam_engine::model::Glam::load(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/models/glam-tiny"
        )))
        .unwrap(),
    );
    let c = glam.config.clone();
    let (checked, most) = (
        std::sync::Arc::new(AtomicUsize::new(0)),
        std::sync::Arc::new(AtomicUsize::new(0)),
    );
    let episodes = generate(Split::Val, Homes::Easy, 1, 13, 0.88);
    run_small(
        &|sim: &Simulator| {
            let predictor = Box::new(AskedAlone {
                inner: GlamPredictor::new(glam.clone()),
                checked: checked.clone(),
                most: most.clone(),
            });
            let expert = PlanningExpert::new("glam", predictor, Outputs::Map);
            let mut service = SyntheticFeatures::new(c.d_f, 1);
            service.set_scene(sim.scene().unwrap());
            let (d_f, h, n, ts) = (c.d_f, c.h, c.n, c.token_size);
            let mut a = NavAgent::new(
                AgentConfig::default(),
                Perception {
                    service: Box::new(service),
                    max_range: sim.config.rig.max_depth,
                    mask_stride: 4,
                },
                Box::new(expert),
                Box::new(move || {
                    (
                        Memory::new(&MemoryConfig::default(), d_f),
                        TokenHistory::new(h, n, ts, d_f, TokenPolicy::Nearest),
                    )
                }),
            );
            a.config.place_spacing = 2.0;
            Ok(a)
        },
        &episodes,
    );
    let (checked, most) = (
        checked.load(Ordering::Relaxed),
        most.load(Ordering::Relaxed),
    );
    assert!(checked > 0, "no decision asked GLaM");
    assert!(most > c.q, "at most {most} places a decision, Q = {}", c.q);
}
