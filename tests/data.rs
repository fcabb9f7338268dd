//! The data path: a recording reads back whole (in Rust and with Python's `mcap` package),
//! slicing a scripted trajectory gives closed-form counts and waypoints, and a truncated
//! recording is an error that names the file.

use std::path::PathBuf;

use glam_engine::data::{
    record_expert, samples, Encoding, QuerySampling, RecordedStep, Recorder, Recording, Reveal,
    SliceConfig, SlicedSample,
};
use glam_engine::memory::{Memory, MemoryConfig};
use glam_engine::model::{EncoderFamily, FeatureSource};
use glam_engine::nav::{AgentConfig, MapConfig, Revealed, QUERY_RADIUS};
use glam_engine::perception::Perception;
use glam_engine::planner::map_frontier;
use glam_engine::robot::{Action, Environment, Pose};
use glam_engine::sim::{generate, Homes, SimConfig, Simulator, Split, SyntheticFeatures};
use glam_engine::tokens::{map_tokens, StepTokens, TokenPolicy};

fn tmp(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name)
}

fn small() -> SimConfig {
    let mut c = SimConfig::default();
    c.rig.width = 24;
    c.rig.height = 16;
    c
}

/// The recorded map of the small tests: D_f 8, 0.1 m voxels, 0.2 m tokens.
fn map_config() -> MapConfig {
    MapConfig {
        token_size: 0.2,
        ..MapConfig::new(8, 0.1, 10.0)
    }
}

/// Records the expert on one val episode; returns the file and the episode's step count.
fn recording(name: &str) -> (PathBuf, Simulator, glam_engine::sim::Episode) {
    let ep = generate(Split::Val, Homes::Easy, 1, 21, 0.88).remove(0);
    let mut sim = Simulator::new(small());
    let path = tmp(name);
    record_expert(&mut sim, &ep, &map_config(), &path).unwrap();
    (path, sim, ep)
}

/// A map of an encoder's features (the tiny SigLIP of tests/fixtures/encoder) is recorded with
/// the encoder named, rebuilt by the reader from the recorded colour images to the recorder's
/// digest at every step, and differs from the synthetic features' map.
#[test]
fn a_recording_of_encoder_features_rebuilds_from_its_colour_images() {
    let dir = std::fs::canonicalize(common::fixtures().join("encoder/siglip")).unwrap();
    let map = MapConfig {
        features: FeatureSource::Encoder {
            family: EncoderFamily::Siglip,
            dir: dir.clone(),
        },
        ..MapConfig::new(64, 0.1, 10.0)
    };
    let ep = generate(Split::Val, Homes::Easy, 1, 21, 0.88).remove(0);
    let path = tmp("encoder.mcap");
    record_expert(&mut Simulator::new(small()), &ep, &map, &path).unwrap();
    let rec = Recording::read(&path).unwrap();
    assert_eq!(rec.d_f, 64);
    assert_eq!(
        rec.features.to_string(),
        format!("siglip:{}", dir.display())
    );
    assert!(rec.steps.iter().all(|s| !s.tokens.centers.is_empty()));
    // The goal's feature is the encoder's text embedding of the goal.
    let enc = glam_engine::model::Encoder::load(&dir).unwrap();
    assert_eq!(rec.goal_feature, enc.encode_text(&[&ep.goal]).unwrap());
    // A D_f the encoder does not give is refused by name.
    let wrong = MapConfig {
        d_f: 8,
        ..map.clone()
    };
    let err = record_expert(
        &mut Simulator::new(small()),
        &ep,
        &wrong,
        &tmp("wrong.mcap"),
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("D_f = 64"), "{err}");
}

#[test]
fn a_recording_reads_back_whole_and_replays_to_the_same_poses() {
    let (path, sim, ep) = recording("expert.mcap");
    let rec = Recording::read(&path).unwrap();
    assert_eq!(rec.episode, ep);
    let m = sim.metrics();
    assert_eq!(
        rec.steps.len() as u32,
        m.steps + 1,
        "every observation, the last included"
    );
    assert_eq!((rec.d_f, rec.token_size), (8, 0.2));
    assert!(rec.steps.last().unwrap().action.is_none());
    assert!(rec.steps.iter().all(|s| !s.tokens.centers.is_empty()));
    // The recorded actions replayed in a fresh simulator give the recorded poses.
    let mut replay = Simulator::new(SimConfig {
        observe: false,
        ..small()
    });
    let mut obs = replay.reset(&ep).unwrap();
    for s in &rec.steps {
        assert!((s.pose.x - obs.pose.x).abs() < 1e-5 && (s.pose.y - obs.pose.y).abs() < 1e-5);
        let turn =
            (s.pose.yaw - obs.pose.yaw + std::f32::consts::PI).rem_euclid(std::f32::consts::TAU);
        assert!(
            (turn - std::f32::consts::PI).abs() < 1e-4,
            "{:?} vs {:?}",
            s.pose,
            obs.pose
        );
        if let Some(a) = s.action {
            obs = replay.step(a).unwrap();
        }
    }
    assert_eq!(rec.steps[rec.steps.len() - 2].action, Some(Action::Stop));

    // Python's mcap package reads the same file, decoding the protobuf messages from the
    // schemas the file carries: topics, schemas, counts, depth values, and the map's points.
    let have = std::process::Command::new("python3")
        .args(["-c", "import mcap, mcap_protobuf"])
        .status();
    if !have.is_ok_and(|s| s.success()) {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must install Python's mcap and mcap-protobuf-support packages"
        );
        eprintln!(
            "skipped the Python check: no `mcap` or `mcap_protobuf` package \
             (pip install mcap mcap-protobuf-support)"
        );
        return;
    }
    let out = std::process::Command::new("python3")
        .arg(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/scripts/check_recording.py"
        ))
        .arg(&path)
        .args(["--pixels", "0,100,383"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let n = rec.steps.len() as u64;
    for view in ["front", "left", "back", "right"] {
        for (kind, schema) in [
            ("depth", "foxglove.RawImage"),
            ("rgb", "foxglove.RawImage"),
            ("semantics", "foxglove.RawImage"),
            ("calibration", "foxglove.CameraCalibration"),
        ] {
            let t = &v["topics"][format!("/camera/{view}/{kind}")];
            assert_eq!(
                (t["count"].as_u64(), t["schema"].as_str()),
                (Some(n), Some(schema)),
                "{view}/{kind}"
            );
        }
    }
    assert_eq!(v["topics"]["/robot/pose"]["schema"], "foxglove.PoseInFrame");
    assert_eq!(
        v["topics"]["/map/new_tokens"]["schema"],
        "foxglove.PointCloud"
    );
    assert_eq!(v["topics"]["/camera/front/depth"]["encoding"], "protobuf");
    let last = rec.steps.last().unwrap().tokens.centers.len() as u64;
    assert_eq!(v["last_step_tokens"].as_u64(), Some(last));
    // Tokens can go (a voxel seen through later), so at least as many were ever new.
    assert!(v["new_token_points"].as_u64().unwrap() >= last);
    assert_eq!(v["topics"]["/robot/action"]["count"].as_u64(), Some(n - 1));
    assert_eq!(
        v["topics"]["/tf"]["count"].as_u64(),
        Some(5 * n),
        "base_link and four cameras"
    );
    assert_eq!(v["topics"]["/episode"]["count"].as_u64(), Some(1));
    // The depth Python decodes is the depth the simulator renders at the start.
    let frames = small().rig.render(
        sim.scene().unwrap(),
        &Pose {
            x: ep.start[0],
            y: ep.start[1],
            yaw: ep.start[2],
        },
    );
    let d = &v["front_depth"];
    assert_eq!(
        (
            d["width"].as_u64(),
            d["height"].as_u64(),
            d["encoding"].as_str()
        ),
        (Some(24), Some(16), Some("32FC1"))
    );
    for (k, i) in [0usize, 100, 383].iter().enumerate() {
        assert_eq!(d["values"][k].as_f64().unwrap() as f32, frames[0].depth[*i]);
    }
}

#[test]
fn a_truncated_recording_is_an_error_that_names_the_file_and_slicing_goes_on() {
    let (good, _, _) = recording("good.mcap");
    let (path, _, _) = recording("truncated.mcap");
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let msg = Recording::read(&path).unwrap_err().to_string();
    assert!(msg.contains("truncated.mcap"), "{msg}");
    let cfg = SliceConfig {
        h: 2,
        n: 8,
        f: 2,
        q: 4,
        d_f: 8,
        intervals: vec![1, 2],
        max_abs_coord: 128,
        shard_size: 5,
        stride: 1,
        queries: QuerySampling::Nearest,
        policy: TokenPolicy::Nearest,
        query_radius: QUERY_RADIUS,
        query_target: Revealed::Mean,
        query_decay: 0.0,
        place_spacing: 0.0,
        place_reach: 8.0,
        reveal: Reveal::Horizon,
        zero_where_nothing: false,
        unit_targets: false,
    };
    let out = tmp("sliced");
    let _ = std::fs::remove_dir_all(&out);
    let done = glam_engine::data::slice(
        &[good.clone(), path.clone()],
        &cfg,
        &|_| Ok(vec![3, 4]),
        &out,
        &|_, _| {},
    )
    .unwrap();
    assert_eq!(done.failed.len(), 1);
    assert!(done.failed[0].0.ends_with("truncated.mcap"));
    let val = &done.splits["val"];
    let steps = Recording::read(&good).unwrap().steps.len();
    assert_eq!((val.episodes, val.steps), (1, steps));
    assert_eq!(val.per_interval[&1], steps - 3);
    assert_eq!(val.per_interval[&2], steps - 6);
    assert!(out.join("val/interval-2/shard-00000.safetensors").exists());
    // The share of query slots with a target, counted from the shards' masks as written
    // (`[B, F = 2, Q = 4]`), and of the last horizon step's alone.
    let (mut valid, mut slots, mut last_valid) = (0usize, 0usize, 0usize);
    for shard in &val.shards {
        let bytes = std::fs::read(shard).unwrap();
        let st = safetensors::SafeTensors::deserialize(&bytes).unwrap();
        let mask = st.tensor("target_mask").unwrap();
        slots += mask.data().len();
        valid += mask.data().iter().filter(|&&m| m != 0).count();
        for sample in mask.data().chunks_exact(8) {
            last_valid += sample[4..].iter().filter(|&&m| m != 0).count();
        }
    }
    assert!(valid > 0 && slots > 0);
    let share = valid as f32 / slots as f32;
    assert!((val.queries_with_target - share).abs() < 1e-6, "{share}");
    let last_share = last_valid as f32 / (slots / 2) as f32;
    assert!(
        (val.last_step_with_target - last_share).abs() < 1e-6,
        "{last_share}"
    );
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(
        manifest["splits"]["val"]["samples"].as_u64(),
        Some(2 * steps as u64 - 9)
    );
    assert_eq!(manifest["failed_recordings"].as_array().unwrap().len(), 1);
}

/// 20 steps along x with a turn of 0.1 rad per step; one token per step at (5, 1, 0.5) whose
/// feature is the step's index.
fn scripted() -> Recording {
    let steps = (0..20)
        .map(|t| RecordedStep {
            pose: Pose {
                x: 0.25 * t as f32,
                y: 0.0,
                yaw: 0.1 * t as f32,
            },
            action: (t < 19).then_some(Action::Forward),
            tokens: StepTokens {
                centers: vec![[5.0, 1.0, 0.5]],
                features: vec![t as f32],
                frontier: vec![],
            },
            frontier_targets: vec![],
            expert: None,
        })
        .collect();
    Recording {
        path: "scripted".into(),
        episode: generate(Split::Val, Homes::Easy, 1, 0, 0.88).remove(0),
        steps,
        d_f: 1,
        token_size: 0.2,
        features: Default::default(),
        goal_feature: vec![1.0],
    }
}

#[test]
fn slicing_gives_closed_form_counts_and_robot_frame_waypoints_within_the_episode() {
    let rec = scripted();
    let cfg = SliceConfig {
        h: 2,
        n: 4,
        f: 2,
        q: 3,
        d_f: 1,
        intervals: vec![1, 3],
        max_abs_coord: 128,
        shard_size: 8,
        stride: 1,
        queries: QuerySampling::Nearest,
        policy: TokenPolicy::Nearest,
        query_radius: QUERY_RADIUS,
        query_target: Revealed::Mean,
        query_decay: 0.0,
        place_spacing: 0.0,
        place_reach: 8.0,
        reveal: Reveal::Horizon,
        zero_where_nothing: false,
        unit_targets: false,
    };
    for d in [1usize, 3] {
        let s = samples(&rec, &cfg, d, &[7, 8], None).unwrap();
        // t runs from (H - 1) d to 19 - F d.
        assert_eq!(s.len(), 20 - d - 2 * d, "interval {d}");
        for (i, (sample, queries, targets)) in s.iter().enumerate() {
            let t = d + i;
            let (x, yaw) = (0.25 * t as f32, 0.1 * t as f32);
            assert_eq!(sample.pose, [x, 0.0, yaw.sin(), yaw.cos()]);
            // History: steps t - d and t, oldest first.
            assert_eq!(sample.map_mask.iter().filter(|m| **m).count(), 2);
            assert_eq!(
                (sample.map_features[0], sample.map_features[4]),
                ((t - d) as f32, t as f32)
            );
            for k in 0..2 {
                let u = t + (k + 1) * d;
                assert!(u < 20, "no sample crosses the episode's end");
                let (dx, dy) = (0.25 * (u - t) as f32, 0.0);
                let (c, sn) = (yaw.cos(), yaw.sin());
                let want = [c * dx + sn * dy, -sn * dx + c * dy, 0.1 * (u - t) as f32];
                for j in 0..3 {
                    assert!(
                        (targets.target_waypoints[k][j] - want[j]).abs() < 1e-5,
                        "t {t} k {k}: {:?} vs {want:?}",
                        targets.target_waypoints[k]
                    );
                }
                // One future token, at its coords in the robot frame at t; the rest padding.
                assert_eq!(targets.target_mask[k * 3..k * 3 + 3], [true, false, false]);
                assert_eq!(targets.target_map[k * 3], u as f32);
                let (px, py) = (5.0 - x, 1.0);
                let q = [
                    ((c * px + sn * py) / 0.2).floor() as i32,
                    ((-sn * px + c * py) / 0.2).floor() as i32,
                    (0.5f32 / 0.2).floor() as i32,
                ];
                assert_eq!(queries[k * 3], q);
            }
            assert_eq!(sample.goal_ids, vec![7, 8]);
        }
        // With a stride of 4, the samples at the steps that are multiples of 4, as they were.
        let strided = SliceConfig {
            stride: 4,
            ..cfg.clone()
        };
        let key = |(sample, queries, targets): &SlicedSample| {
            format!("{sample:?} {queries:?} {targets:?}")
        };
        let every4: Vec<_> = s
            .iter()
            .enumerate()
            .filter(|(i, _)| (d + i) % 4 == 0)
            .map(|(_, x)| key(x))
            .collect();
        let want = (d..20 - 2 * d).filter(|t| t % 4 == 0).count();
        assert_eq!(every4.len(), want);
        let got: Vec<_> = samples(&rec, &strided, d, &[7, 8], None).unwrap();
        assert_eq!(
            got.iter().map(key).collect::<Vec<_>>(),
            every4,
            "interval {d}"
        );
    }
}

/// A robot driving along x (yaw 0) whose map gains one token a step: step t holds tokens
/// 0..=t, token i at (0.5 i + 0.25, 1, 0.5) with feature i.
fn growing() -> Recording {
    let mut rec = scripted();
    for (t, step) in rec.steps.iter_mut().enumerate() {
        step.pose = Pose {
            x: 0.3 * t as f32 + 0.07,
            y: 0.0,
            yaw: 0.0,
        };
        step.tokens = StepTokens {
            centers: (0..=t).map(|i| [0.5 * i as f32 + 0.25, 1.0, 0.5]).collect(),
            features: (0..=t).map(|i| i as f32).collect(),
            frontier: vec![],
        };
    }
    rec
}

/// Frontier queries within 0.6 m, H = F = 2, at one interval.
fn frontier_config(q: usize, d: usize, d_f: usize, target: Revealed) -> SliceConfig {
    SliceConfig {
        h: 2,
        n: 4,
        f: 2,
        q,
        d_f,
        intervals: vec![d],
        max_abs_coord: 128,
        shard_size: 8,
        stride: 1,
        queries: QuerySampling::Frontier,
        policy: TokenPolicy::Nearest,
        query_radius: 0.6,
        query_target: target,
        query_decay: 0.0,
        place_spacing: 0.0,
        place_reach: 8.0,
        reveal: Reveal::Horizon,
        zero_where_nothing: false,
        unit_targets: false,
    }
}

#[test]
fn frontier_queries_ask_at_the_frontier_for_what_the_horizon_reveals_around_it() {
    let mut rec = growing();
    // One frontier target a step, 1.5 m ahead of the newest token.
    for (t, step) in rec.steps.iter_mut().enumerate() {
        step.frontier_targets = vec![[0.5 * (t + 3) as f32 + 0.25, 1.0]];
    }
    let (q, d) = (2usize, 2usize);
    let cfg = frontier_config(q, d, 1, Revealed::Mean);
    let s = samples(&rec, &cfg, d, &[7], None).unwrap();
    assert!(!s.is_empty());
    for (i, (sample, queries, targets)) in s.iter().enumerate() {
        let t = d + i;
        let x = sample.pose[0];
        let target_x = 0.5 * (t + 3) as f32 + 0.25;
        for k in 0..2 {
            let u = t + (k + 1) * d;
            // Tokens t+1..=u are new at u; those within 0.6 m of the target are t+2..=t+4.
            let revealed: Vec<usize> = (t + 1..=u)
                .filter(|&j| (t + 2..=t + 4).contains(&j))
                .collect();
            let at = k * q;
            assert_eq!(
                queries[at],
                [((target_x - x) / 0.2).floor() as i32, 5, 2],
                "t {t}: asked at the frontier target, 0.5 m up"
            );
            assert_eq!(targets.target_mask[at], !revealed.is_empty(), "t {t} k {k}");
            if !revealed.is_empty() {
                let mean = revealed.iter().sum::<usize>() as f32 / revealed.len() as f32;
                assert!((targets.target_map[at] - mean).abs() < 1e-6, "t {t} k {k}");
            }
            // One frontier, so the second query slot is padding.
            assert!(!targets.target_mask[at + 1]);
        }
    }
}

/// Checks `growing()`'s frontier samples `s` (Q = `q`, at one interval `d`, F = 2, the mean
/// target): at each step t the query slots are `places(t, robot x)` in order, then padding,
/// each asked 0.5 m up with the mean of the tokens new by the horizon step within `radius` of
/// it as its target (token m at (0.5 m + 0.25, 1), feature m, new at u when t < m <= u).
fn check_places(
    s: &[SlicedSample],
    (q, d, radius): (usize, usize, f32),
    places: &dyn Fn(usize, f32) -> Vec<[f32; 2]>,
) {
    assert!(!s.is_empty());
    let mut with_target = 0;
    for (i, (sample, queries, targets)) in s.iter().enumerate() {
        let (t, x) = (d + i, sample.pose[0]);
        let at_t = places(t, x);
        assert!(at_t.len() <= q);
        for k in 0..2 {
            let u = t + (k + 1) * d;
            for (j, p) in at_t.iter().enumerate() {
                let at = k * q + j;
                let want = [
                    ((p[0] - x) / 0.2).floor() as i32,
                    (p[1] / 0.2).floor() as i32,
                    2,
                ];
                assert_eq!(queries[at], want, "t {t} k {k}: place {j} at {p:?}");
                let revealed: Vec<usize> = (t + 1..=u)
                    .filter(|&m| (0.5 * m as f32 + 0.25 - p[0]).hypot(1.0 - p[1]) <= radius)
                    .collect();
                assert_eq!(
                    targets.target_mask[at],
                    !revealed.is_empty(),
                    "t {t} k {k} j {j}"
                );
                if !revealed.is_empty() {
                    with_target += 1;
                    let mean = revealed.iter().sum::<usize>() as f32 / revealed.len() as f32;
                    assert!(
                        (targets.target_map[at] - mean).abs() < 1e-6,
                        "t {t} k {k} j {j}"
                    );
                }
            }
            for j in at_t.len()..q {
                assert!(
                    !targets.target_mask[k * q + j],
                    "t {t} k {k}: slot {j} is padding"
                );
            }
        }
    }
    assert!(with_target > 0, "some place has a target");
}

/// One frontier target a step, at y = `y`, 1.5 m ahead of the newest token's x.
fn one_frontier_a_step(y: f32) -> Recording {
    let mut rec = growing();
    for (t, step) in rec.steps.iter_mut().enumerate() {
        step.frontier_targets = vec![[0.5 * (t + 3) as f32 + 0.25, y]];
    }
    rec
}

/// `--place-spacing 1 --place-reach 1`: the slots are the points (i + 0.5, j + 0.5) within
/// 1 m of the frontier target, nearest the robot first.
#[test]
fn lattice_queries_ask_at_the_places_around_the_frontiers_spread_from_the_nearest() {
    let (q, d) = (8usize, 2usize);
    let cfg = SliceConfig {
        query_radius: 0.6,
        place_spacing: 1.0,
        place_reach: 1.0,
        ..frontier_config(q, d, 1, Revealed::Mean)
    };
    let s = samples(&one_frontier_a_step(1.0), &cfg, d, &[7], None).unwrap();
    check_places(&s, (q, d, 0.6), &|t, x| {
        let target = [0.5 * (t + 3) as f32 + 0.25, 1.0];
        let mut near: Vec<[f32; 2]> = (-4..40)
            .flat_map(|i| (-4..6).map(move |j| [i as f32 + 0.5, j as f32 + 0.5]))
            .filter(|p| (p[0] - target[0]).hypot(p[1] - target[1]) <= 1.0)
            .collect();
        near.sort_by(|a, b| (a[0] - x).hypot(a[1]).total_cmp(&(b[0] - x).hypot(b[1])));
        assert_eq!(near.len(), 4, "t {t}: four lattice points within 1 m");
        near
    });
    // Within 3 m the lattice holds more places than Q: the slots spread over all of them,
    // nearest first, the i-th of Q the (i len / Q)-th, so they reach as far as the places
    // asked about at inference.
    let cfg = SliceConfig {
        place_reach: 3.0,
        ..cfg
    };
    let s = samples(&one_frontier_a_step(1.0), &cfg, d, &[7], None).unwrap();
    check_places(&s, (q, d, 0.6), &|t, x| {
        let target = [0.5 * (t + 3) as f32 + 0.25, 1.0];
        let mut near: Vec<[f32; 2]> = (-8..44)
            .flat_map(|i| (-8..10).map(move |j| [i as f32 + 0.5, j as f32 + 0.5]))
            .filter(|p| (p[0] - target[0]).hypot(p[1] - target[1]) <= 3.0)
            .collect();
        let d2 = |p: &[f32; 2]| (p[0] - x).powi(2) + p[1].powi(2);
        near.sort_by(|a, b| {
            d2(a)
                .total_cmp(&d2(b))
                .then(a.map(f32::to_bits).cmp(&b.map(f32::to_bits)))
        });
        let len = near.len();
        assert!(len > 3 * q, "t {t}: {len} lattice points within 3 m");
        (0..q).map(|i| near[i * len / q]).collect()
    });
}

/// `--reveal end`: the last horizon step's frontier targets are what the recording's last
/// step holds and step t does not; the steps before it keep the horizon's.
#[test]
fn revealed_to_the_end_the_last_horizon_steps_targets_are_what_the_episode_sees() {
    let (q, d) = (2usize, 2usize);
    let cfg = SliceConfig {
        query_radius: 2.0,
        reveal: Reveal::End,
        ..frontier_config(q, d, 1, Revealed::Mean)
    };
    let rec = one_frontier_a_step(1.0);
    let last = rec.steps.len() - 1;
    let s = samples(&rec, &cfg, d, &[7], None).unwrap();
    assert!(!s.is_empty());
    for (i, (_, _, targets)) in s.iter().enumerate() {
        let t = d + i;
        // Token m lies within 2 m of the target where |m - t - 3| <= 4.
        let mean_new_by = |u: usize| {
            let m: Vec<usize> = (t + 1..=u).filter(|&m| m + 1 >= t && m <= t + 7).collect();
            m.iter().sum::<usize>() as f32 / m.len() as f32
        };
        for (k, u) in [(0, t + d), (1, last)] {
            assert!(targets.target_mask[k * q], "t {t} k {k}");
            let want = mean_new_by(u);
            assert!(
                (targets.target_map[k * q] - want).abs() < 1e-5,
                "t {t} k {k}: {want}"
            );
        }
    }
}

/// `--query-target best`: of the voxels a frontier reveals within the radius, the feature of
/// the one most like the goal's text. Token i has the feature [i, 1], the goal [1, 0]: the
/// cosine i / sqrt(i^2 + 1) grows with i, so the target is the newest revealed token's.
#[test]
fn a_best_frontier_target_is_the_revealed_voxel_most_like_the_goal() {
    let mut rec = growing();
    rec.d_f = 2;
    rec.goal_feature = vec![1.0, 0.0];
    for (t, step) in rec.steps.iter_mut().enumerate() {
        step.tokens.features = (0..=t).flat_map(|i| [i as f32, 1.0]).collect();
        step.frontier_targets = vec![[0.5 * (t + 3) as f32 + 0.25, 1.0]];
    }
    let (q, d) = (2usize, 2usize);
    let cfg = frontier_config(q, d, 2, Revealed::Best);
    let s = samples(&rec, &cfg, d, &[7], None).unwrap();
    assert!(!s.is_empty());
    for (i, (_, _, targets)) in s.iter().enumerate() {
        let t = d + i;
        for k in 0..2 {
            let u = t + (k + 1) * d;
            // As in the mean's test: tokens t+2..=t+4 lie within 0.6 m, new by u if <= u.
            let best = (t + 1..=u).filter(|&j| (t + 2..=t + 4).contains(&j)).max();
            let at = k * q;
            assert_eq!(targets.target_mask[at], best.is_some(), "t {t} k {k}");
            if let Some(j) = best {
                assert_eq!(targets.target_map[at * 2..at * 2 + 2], [j as f32, 1.0]);
            }
        }
    }
}

#[test]
fn unseen_queries_take_the_future_tokens_the_present_map_lacks_first_then_the_nearest() {
    let rec = growing();
    let (q, d) = (3usize, 2usize);
    let cfg = SliceConfig {
        h: 2,
        n: 4,
        f: 2,
        q,
        d_f: 1,
        intervals: vec![d],
        max_abs_coord: 128,
        shard_size: 8,
        stride: 1,
        queries: QuerySampling::Unseen,
        policy: TokenPolicy::Nearest,
        query_radius: QUERY_RADIUS,
        query_target: Revealed::Mean,
        query_decay: 0.0,
        place_spacing: 0.0,
        place_reach: 8.0,
        reveal: Reveal::Horizon,
        zero_where_nothing: false,
        unit_targets: false,
    };
    let s = samples(&rec, &cfg, d, &[7], None).unwrap();
    assert_eq!(s.len(), 20 - d - 2 * d);
    for (i, (_, queries, targets)) in s.iter().enumerate() {
        let t = d + i;
        let rx = 0.3 * t as f32 + 0.07;
        // Nearest by token-voxel coords in the robot frame, as the model orders tokens.
        let coords = |j: usize| {
            [(0.5 * j as f32 + 0.25 - rx) / 0.2, 1.0 / 0.2, 0.5 / 0.2].map(|v| v.floor() as i32)
        };
        let nearest = |mut ids: Vec<usize>, take: usize| {
            ids.sort_by_key(|&j| {
                let c = coords(j);
                (c.iter().map(|v| i64::from(*v).pow(2)).sum::<i64>(), c, j)
            });
            ids.truncate(take);
            ids.sort_unstable();
            ids
        };
        for k in 0..2 {
            let u = t + (k + 1) * d;
            let got: Vec<usize> = (0..q)
                .filter(|&j| targets.target_mask[k * q + j])
                .map(|j| targets.target_map[k * q + j] as usize)
                .collect();
            assert_eq!(got.len(), q, "t {t}: the future map has more than Q tokens");
            let fresh = nearest((t + 1..=u).collect(), q);
            let old = nearest((0..=t).collect(), q - fresh.len());
            let mut head = got[..fresh.len()].to_vec();
            head.sort_unstable();
            let mut tail = got[fresh.len()..].to_vec();
            tail.sort_unstable();
            assert_eq!((head, tail), (fresh, old), "t {t} k {k}");
            for j in 0..q {
                assert_eq!(queries[k * q + j], coords(got[j]), "t {t} k {k} slot {j}");
            }
        }
    }
}

mod common;

#[test]
fn scoring_reproduces_the_reference_losses_and_parts_concatenate_to_the_whole() {
    use glam_engine::data::{part, score_shards, shard_files, ScoreRow};
    use glam_engine::model::Glam;
    use glam_engine::tensor::read_tensors;
    let glam = Glam::load(&common::model_dir("glam-qwen3_5")).unwrap();
    let case = common::fixtures().join("glam_cases");
    let dir = tmp("shards");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("val")).unwrap();
    for name in ["a", "b", "c"] {
        std::fs::copy(
            case.join("glam-qwen3_5.batch.in.safetensors"),
            dir.join(format!("val/{name}.safetensors")),
        )
        .unwrap();
    }
    // A truncated shard fails and is counted; the others still score.
    let bytes = std::fs::read(case.join("glam-qwen3_5.batch.in.safetensors")).unwrap();
    std::fs::write(dir.join("val/d.safetensors"), &bytes[..bytes.len() / 2]).unwrap();
    let shards = shard_files(&dir).unwrap();
    assert_eq!(shards.len(), 4);
    let run = |s: &[std::path::PathBuf]| {
        let (mut rows, mut failed) = (vec![], vec![]);
        score_shards(
            &glam,
            s,
            2,
            &mut |r: ScoreRow| rows.push(r),
            &mut |p, e| failed.push((p.to_path_buf(), e.to_string())),
            &|_| {},
        );
        (rows, failed)
    };
    let (whole, failed) = run(&shards);
    assert_eq!(failed.len(), 1);
    assert!(failed[0].0.ends_with("d.safetensors"), "{failed:?}");
    let want = read_tensors(&case.join("glam-qwen3_5.batch.ref.safetensors")).unwrap();
    let loss = want["loss"].to_f32().unwrap().data;
    let tr = want["translation_error_m"].to_f32().unwrap().data;
    assert_eq!(whole.len(), 3 * loss.len());
    for r in &whole {
        let close = |a: Option<f32>, b: f32| match a {
            Some(a) => ((a - b).abs() / b.abs().max(1e-6)) < 1e-4,
            None => b.is_nan(),
        };
        assert!(
            close(r.loss, loss[r.index]) && close(r.translation_error_m, tr[r.index]),
            "{r:?} vs {}",
            loss[r.index]
        );
    }
    // Parts 0/3, 1/3, 2/3 of the shard list, concatenated, are the whole.
    let mut parts = vec![];
    for i in 0..3 {
        parts.extend(run(part(&shards, i, 3)).0);
    }
    assert_eq!(parts, whole);
}

/// The frontier agent of the small tests, on the goal of `sim`'s episode `ep` (reset already).
fn frontier_agent(sim: &Simulator, ep: &glam_engine::sim::Episode) -> glam_engine::nav::NavAgent {
    use glam_engine::nav::{Agent, AgentConfig, NavAgent, NearestFrontier};
    use glam_engine::tokens::TokenHistory;
    let mut service = SyntheticFeatures::new(8, 1);
    service.set_scene(sim.scene().unwrap());
    let mut agent = NavAgent::new(
        AgentConfig::default(),
        Perception {
            service: Box::new(service),
            max_range: 10.0,
            mask_stride: 4,
        },
        Box::new(NearestFrontier),
        Box::new(|| {
            (
                Memory::new(&MemoryConfig::default(), 8),
                TokenHistory::new(2, 8, 0.1, 8, TokenPolicy::Nearest),
            )
        }),
    );
    agent.reset(&ep.goal).unwrap();
    agent
}

#[test]
fn an_agent_can_be_recorded_too() {
    use glam_engine::data::record_episode;
    use glam_engine::nav::Agent;
    let ep = generate(Split::Val, Homes::Easy, 1, 22, 0.88).remove(0);
    let mut sim = Simulator::new(small());
    sim.reset(&ep).unwrap();
    let mut agent = frontier_agent(&sim, &ep);
    let path = tmp("frontier.mcap");
    let mut actions = vec![];
    let steps = record_episode(&mut sim, &ep, &map_config(), &path, None, &mut |_, obs| {
        let a = agent.act(obs)?;
        actions.push(a);
        Ok(a)
    })
    .unwrap()
    .steps;
    let rec = Recording::read(&path).unwrap();
    assert_eq!(rec.steps.len() as u32, steps);
    let recorded: Vec<Action> = rec.steps.iter().filter_map(|s| s.action).collect();
    assert_eq!(recorded, actions);
}

/// A copy of the recording at `from` in `to`, each message's bytes passed through `edit`
/// (topic, step); a message it returns false for is left out.
fn rewrite(
    from: &std::path::Path,
    to: &std::path::Path,
    edit: impl Fn(&str, u32, &mut Vec<u8>) -> bool,
) {
    let bytes = std::fs::read(from).unwrap();
    let mut out = Recorder::create(to).unwrap();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().map_or("", |s| s.name.as_str());
        let encoding = match m.channel.message_encoding.as_str() {
            "json" => Encoding::Json,
            _ => Encoding::Protobuf,
        };
        let mut data = m.data.to_vec();
        if edit(&m.channel.topic, m.sequence, &mut data) {
            out.write_bytes(&m.channel.topic, schema, encoding, m.sequence, &data)
                .unwrap();
        }
    }
    out.finish().unwrap();
}

#[test]
fn a_frame_changed_or_missing_after_recording_is_an_error_that_names_the_topic_and_step() {
    use glam_engine::data::foxglove::{Message, RawImage};
    let (good, _, _) = recording("frames.mcap");
    // One depth pixel of step 2's front view a centimetre further: the map no longer rebuilds.
    let changed = tmp("changed.mcap");
    rewrite(&good, &changed, |topic, step, data| {
        if topic == "/camera/front/depth" && step == 2 {
            let mut img = RawImage::decode(&data[..]).unwrap();
            let i = (0..img.data.len() / 4)
                .find(|i| img.data[4 * i..4 * i + 4] != [0; 4])
                .unwrap();
            let d = f32::from_le_bytes(img.data[4 * i..4 * i + 4].try_into().unwrap()) + 0.01;
            img.data[4 * i..4 * i + 4].copy_from_slice(&d.to_le_bytes());
            *data = img.encode_to_vec();
        }
        true
    });
    let msg = Recording::read(&changed).unwrap_err().to_string();
    assert!(
        msg.contains("changed.mcap")
            && msg.contains("/map/check")
            && msg.contains("step 2: the map rebuilt from the recorded frames"),
        "{msg}"
    );
    let dropped = tmp("dropped.mcap");
    rewrite(&good, &dropped, |topic, step, _| {
        !(topic == "/camera/left/semantics" && step == 1)
    });
    let msg = Recording::read(&dropped).unwrap_err().to_string();
    assert!(
        msg.contains("dropped.mcap: topic /camera/left/semantics: step 1: missing"),
        "{msg}"
    );
    // The copy itself reads back as the original does.
    let same = tmp("same.mcap");
    rewrite(&good, &same, |_, _, _| true);
    assert_eq!(Recording::read(&same).unwrap(), {
        let mut r = Recording::read(&good).unwrap();
        r.path = same.clone();
        r
    });
}

/// A hard episode at the simulator's own size (four 128 x 128 views): its recording is at most
/// 150 KB a step, and every step's map read back is, bit for bit, the memory that an agent's
/// perception builds from the live simulator's observations.
#[test]
fn a_hard_episode_records_in_at_most_150_kb_a_step_and_reads_back_to_the_simulators_maps() {
    let ep = generate(Split::Val, Homes::Hard, 1, 5, 0.88).remove(0);
    let config = SimConfig::default();
    let map = MapConfig::new(32, 0.1, config.rig.max_depth);
    let path = tmp("hard.mcap");
    let mut sim = Simulator::new(config);
    let done = record_expert(&mut sim, &ep, &map, &path).unwrap();
    let per_step = done.bytes as f64 / f64::from(done.steps);
    println!(
        "{}: {} steps, {:.1} KB per step",
        ep.id,
        done.steps,
        per_step / 1e3
    );
    assert!(done.steps > 20, "a search, not a glance");
    assert!(per_step <= 150e3, "{per_step} bytes per step");
    let rec = Recording::read(&path).unwrap();
    assert_eq!(rec.steps.len() as u32, done.steps);
    // The live side: the recorded actions in a fresh simulator, its observations fused into a
    // memory by a perception set up here.
    let mut live = Simulator::new(config);
    let mut obs = live.reset(&ep).unwrap();
    let mut service = SyntheticFeatures::new(32, 1);
    service.set_scene(live.scene().unwrap());
    let mut perception = Perception {
        service: Box::new(service),
        max_range: live.config.rig.max_depth,
        mask_stride: 4,
    };
    let mut memory = Memory::new(&MemoryConfig::default(), 32);
    let mut visited = vec![];
    let agent = AgentConfig::default();
    for (t, s) in rec.steps.iter().enumerate() {
        perception
            .update(&mut memory, &obs, t as u64, &mut Default::default())
            .unwrap();
        let want = map_tokens(&memory.voxels, 0.1);
        assert!(
            s.tokens.centers == want.centers && s.tokens.features == want.features,
            "step {t}: the map read back differs"
        );
        visited.push([obs.pose.x, obs.pose.y]);
        let frontier = map_frontier(
            &memory.voxels,
            &visited,
            &agent.grid,
            agent.min_frontier_cells,
        );
        assert_eq!(s.tokens.frontier, frontier.cells, "step {t}: the frontier");
        assert_eq!(
            s.frontier_targets, frontier.targets,
            "step {t}: the frontier's targets"
        );
        if let Some(a) = s.action {
            obs = live.step(a).unwrap();
        }
    }
}

#[test]
fn chunks_nested_in_chunks_are_an_error_not_a_stack_overflow() {
    // 100000 uncompressed chunks, each the only record of the one around it (49 bytes a level):
    // nothing stops a reader that follows them but the stack.
    let levels = 100_000u64;
    let magic = b"\x89MCAP0\r\n";
    let mut b = magic.to_vec();
    for level in 0..levels {
        let inner = (levels - 1 - level) * 49;
        b.push(0x06);
        b.extend_from_slice(&(40 + inner).to_le_bytes());
        b.extend_from_slice(&0u64.to_le_bytes()); // message start time
        b.extend_from_slice(&0u64.to_le_bytes()); // message end time
        b.extend_from_slice(&inner.to_le_bytes()); // uncompressed size
        b.extend_from_slice(&0u32.to_le_bytes()); // CRC: none
        b.extend_from_slice(&0u32.to_le_bytes()); // compression: none
        b.extend_from_slice(&inner.to_le_bytes()); // records
    }
    b.extend_from_slice(magic);
    let path = tmp("nested.mcap");
    std::fs::write(&path, b).unwrap();
    let msg = Recording::read(&path).unwrap_err().to_string();
    assert!(
        msg.contains("nested.mcap") && msg.contains("a Chunk record inside a chunk"),
        "{msg}"
    );
}

#[test]
fn an_agents_states_relabelled_with_the_experts_walk_slice_to_the_experts_waypoints() {
    use glam_engine::data::record_episode;
    use glam_engine::nav::Agent;
    use glam_engine::sim::{expert_action, GoalMap, NavGrid};
    let cfg = SliceConfig {
        h: 2,
        n: 8,
        f: 4,
        q: 4,
        d_f: 8,
        intervals: vec![1, 2, 4, 8],
        max_abs_coord: 128,
        shard_size: 64,
        stride: 1,
        queries: QuerySampling::Nearest,
        policy: TokenPolicy::Nearest,
        query_radius: QUERY_RADIUS,
        query_target: Revealed::Mean,
        query_decay: 0.0,
        place_spacing: 0.0,
        place_reach: 8.0,
        reveal: Reveal::Horizon,
        zero_where_nothing: false,
        unit_targets: false,
    };
    let ep = generate(Split::Val, Homes::Easy, 1, 23, 0.88).remove(0);
    let mut sim = Simulator::new(small());
    // The expert, relabelled: its walk from each pose it stood on is the way it went on, so
    // the waypoints from the walks are those of the recorded trajectory.
    let expert = tmp("expert-relabelled.mcap");
    record_episode(
        &mut sim,
        &ep,
        &map_config(),
        &expert,
        Some(32),
        &mut |sim, _| Ok(expert_action(sim)),
    )
    .unwrap();
    let rec = Recording::read(&expert).unwrap();
    assert!(rec
        .steps
        .iter()
        .all(|s| s.expert.as_ref().is_some_and(|w| w.len() == 32)));
    let mut plain = rec.clone();
    plain.steps.iter_mut().for_each(|s| s.expert = None);
    let waypoints = |r: &Recording, d: usize| -> Vec<Vec<[f32; 3]>> {
        samples(r, &cfg, d, &[3], None)
            .unwrap()
            .into_iter()
            .map(|(_, _, t)| t.target_waypoints)
            .collect()
    };
    // (Interval 8 needs a walk of 40 steps and more; this one is shorter.)
    for d in [1, 2, 4] {
        let (a, b) = (waypoints(&rec, d), waypoints(&plain, d));
        assert!(!a.is_empty(), "interval {d}");
        for (wa, wb) in a.iter().flatten().zip(b.iter().flatten()) {
            assert!(
                (0..3).all(|i| (wa[i] - wb[i]).abs() < 1e-5),
                "interval {d}: {wa:?} {wb:?}"
            );
        }
    }

    // The frontier agent, relabelled: every pose of each walk is no farther from the goal than
    // the state it labels, and the slicer's waypoints are the walk's, not the agent's own way.
    let ep = generate(Split::Val, Homes::Easy, 1, 24, 0.88).remove(0);
    sim.reset(&ep).unwrap();
    let mut agent = frontier_agent(&sim, &ep);
    let learner = tmp("frontier-relabelled.mcap");
    record_episode(
        &mut sim,
        &ep,
        &map_config(),
        &learner,
        Some(32),
        &mut |_, obs| Ok(agent.act(obs)?),
    )
    .unwrap();
    let rec = Recording::read(&learner).unwrap();
    let scene = sim.scene().unwrap();
    let grid = NavGrid::new(scene);
    let goal = GoalMap::new(scene, &grid, &ep.goal_instances, 0.88);
    for s in &rec.steps {
        let walk = s.expert.as_ref().unwrap();
        let d0 = goal.distance_at(&grid, s.pose.x, s.pose.y);
        for p in walk {
            assert!(goal.distance_at(&grid, p.x, p.y) <= d0 + 1e-3);
        }
    }
    let mut plain = rec.clone();
    plain.steps.iter_mut().for_each(|s| s.expert = None);
    let (a, b) = (waypoints(&rec, 4), waypoints(&plain, 4));
    assert_eq!(a.len(), b.len());
    assert!(a != b, "the agent went the expert's way throughout");

    // The two kinds are never sliced into one data set.
    let out = tmp("sliced-mixed");
    let _ = std::fs::remove_dir_all(&out);
    let (plain_expert, _, _) = recording("plain-expert.mcap");
    let err = glam_engine::data::slice(
        &[plain_expert, learner],
        &cfg,
        &|_| Ok(vec![3]),
        &out,
        &|_, _| {},
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("frontier-relabelled.mcap") && err.contains("--relabel"),
        "{err}"
    );
}

/// `--reveal scene`: the last horizon step's lattice targets are what the episode's whole
/// scene holds (`MapConfig::full_map`, seen with the simulator's default cameras) and step t
/// does not, here found by a scan of every scene voxel; the steps before keep the horizon's,
/// and the scene reveals some targets the horizon does not; with `--zero-where-nothing` a
/// place with nothing left to reveal has a zero target, and with `--unit-targets` the others
/// are scaled to unit length.
#[test]
fn revealed_from_the_scene_the_last_horizon_steps_targets_are_what_going_anywhere_reveals() {
    let (path, _, ep) = recording("scene.mcap");
    let rec = Recording::read(&path).unwrap();
    let (q, d, d_f, radius) = (4usize, 2usize, 8usize, 1.0f32);
    // A lattice of 2 m within 6 m of the targets: places beyond the home's walls have nothing
    // to reveal.
    let horizon = SliceConfig {
        query_radius: radius,
        place_spacing: 2.0,
        place_reach: 6.0,
        ..frontier_config(q, d, d_f, Revealed::Mean)
    };
    let scene = SliceConfig {
        reveal: Reveal::Scene,
        ..horizon.clone()
    };
    let zero = SliceConfig {
        zero_where_nothing: true,
        ..scene.clone()
    };
    let unit = SliceConfig {
        unit_targets: true,
        ..zero.clone()
    };
    // The scene's map from the recording's episode, made once for every slicing of it.
    let map = glam_engine::data::scene_map(&rec).unwrap();
    let (s, h, z) = (
        samples(&rec, &scene, d, &[7], Some(&map)).unwrap(),
        samples(&rec, &horizon, d, &[7], None).unwrap(),
        samples(&rec, &zero, d, &[7], Some(&map)).unwrap(),
    );
    let u = samples(&rec, &unit, d, &[7], Some(&map)).unwrap();
    let missing = samples(&rec, &scene, d, &[7], None)
        .unwrap_err()
        .to_string();
    assert!(
        missing.contains("scene.mcap") && missing.contains("--reveal scene"),
        "{missing}"
    );
    assert_eq!(s.len(), h.len());
    let mut zeroed = 0;
    let mut sim = Simulator::new(SimConfig::default());
    sim.reset(&ep).unwrap();
    let full = MapConfig::new(d_f, rec.token_size, sim.config.rig.max_depth)
        .full_map(&sim)
        .unwrap();
    let key = |c: [f32; 3]| c.map(|v| (v / rec.token_size).floor() as i32);
    let (mut with_target, mut beyond_horizon) = (0, 0);
    for (i, ((_, qs, st), (_, hq, ht))) in s.iter().zip(&h).enumerate() {
        let t = d + i;
        assert_eq!(qs, hq, "t {t}: the same places");
        assert_eq!(
            st.target_mask[..q],
            ht.target_mask[..q],
            "t {t}: step 1 as the horizon's"
        );
        assert_eq!(st.target_map[..q * d_f], ht.target_map[..q * d_f]);
        let now = rec.steps[t].pose;
        let mut places = rec.steps[t].frontier_targets.clone();
        let d2 = |p: &[f32; 2]| (p[0] - now.x).powi(2) + (p[1] - now.y).powi(2);
        places.sort_by(|a, b| {
            d2(a)
                .total_cmp(&d2(b))
                .then(a.map(f32::to_bits).cmp(&b.map(f32::to_bits)))
        });
        places.truncate(q);
        let places = glam_engine::tokens::lattice(&places, [now.x, now.y], 2.0, 6.0, q);
        let held: std::collections::HashSet<[i32; 3]> = rec.steps[t]
            .tokens
            .centers
            .iter()
            .map(|&c| key(c))
            .collect();
        for (j, p) in places.iter().enumerate() {
            let near: Vec<usize> = (0..full.centers.len())
                .filter(|&v| {
                    let c = full.centers[v];
                    (c[0] - p[0]).hypot(c[1] - p[1]) <= radius && !held.contains(&key(c))
                })
                .collect();
            let at = q + j;
            assert_eq!(st.target_mask[at], !near.is_empty(), "t {t} place {j}");
            // --zero-where-nothing: every place has a target, zero where nothing is left.
            let zt = &z[i].2;
            assert!(zt.target_mask[at], "t {t} place {j}");
            if near.is_empty() {
                assert!(zt.target_map[at * d_f..(at + 1) * d_f]
                    .iter()
                    .all(|&v| v == 0.0));
                zeroed += 1;
                continue;
            }
            let target = &st.target_map[at * d_f..(at + 1) * d_f];
            assert_eq!(zt.target_map[at * d_f..(at + 1) * d_f], *target);
            // --unit-targets: the same target scaled to unit length.
            let norm = target.iter().map(|v| v * v).sum::<f32>().sqrt();
            for (got, v) in u[i].2.target_map[at * d_f..(at + 1) * d_f]
                .iter()
                .zip(target)
            {
                assert!(
                    (got - v / norm).abs() < 1e-5,
                    "t {t} place {j}: {got} vs {}",
                    v / norm
                );
            }
            with_target += 1;
            beyond_horizon += usize::from(!ht.target_mask[at]);
            for k in 0..d_f {
                let mean = near
                    .iter()
                    .map(|&v| f64::from(full.features[v * d_f + k]))
                    .sum::<f64>()
                    / near.len() as f64;
                let got = st.target_map[at * d_f + k];
                assert!(
                    (f64::from(got) - mean).abs() < 1e-5,
                    "t {t} place {j}: {got} vs {mean}"
                );
            }
        }
    }
    assert!(
        with_target > 0 && beyond_horizon > 0 && zeroed > 0,
        "{with_target} targets, {beyond_horizon} beyond the horizon, {zeroed} zeroed"
    );
}
