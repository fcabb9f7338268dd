//! The memory against closed-form cases: known planes seen from known poses give known points
//! and voxels, fused features are exact means, rays free what they cross, tokens are ordered,
//! cut and padded as docs/design.md section 2 says, and a saved memory loads back identical.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use glam_engine::memory::{MemoryConfig, Occupancy, VoxelMap};
use glam_engine::perception::{back_project, Cloud, DepthView, Features};
use glam_engine::robot::Intrinsics;
use glam_engine::tokens::{map_tokens, StepTokens, TokenHistory, TokenPolicy};

const K: Intrinsics = Intrinsics {
    fx: 50.0,
    fy: 40.0,
    cx: 15.5,
    cy: 9.5,
    width: 32,
    height: 20,
};

fn integrate(map: &mut VoxelMap, cloud: &Cloud, step: u64) {
    let mut update = map.fusion();
    update.add_cloud(cloud).unwrap();
    map.integrate(&update, step);
}

#[test]
fn a_plane_back_projects_to_closed_form_points_and_invalid_depth_is_counted() {
    let mut depth = vec![2.0f32; K.width * K.height];
    depth[0] = 0.0;
    depth[1] = f32::NAN;
    depth[2] = 50.0; // beyond the range of 10 m
    let features: Vec<f32> = (0..K.width * K.height).map(|i| i as f32).collect();
    let view = DepthView {
        name: "front",
        intrinsics: K,
        camera_to_robot: Isometry3::identity(),
        depth: &depth,
        features: Features::per_pixel(&features),
    };
    let robot = Isometry3::from_parts(Translation3::new(1.0, 2.0, 0.5), UnitQuaternion::identity());
    let mut cloud = Cloud::default();
    back_project(&view, &robot, 10.0, 1, &mut cloud).unwrap();
    assert_eq!(cloud.skipped, 3);
    assert_eq!(cloud.points.len(), K.width * K.height - 3);
    for (p, f) in cloud.points.iter().zip(&cloud.features) {
        let i = *f as usize;
        let (u, v) = ((i % K.width) as f32, (i / K.width) as f32);
        let want = [
            1.0 + (u - K.cx) * 2.0 / K.fx,
            2.0 + (v - K.cy) * 2.0 / K.fy,
            2.5,
        ];
        for c in 0..3 {
            assert!(
                (p[c] - want[c]).abs() < 1e-5,
                "pixel ({u}, {v}): {p:?} vs {want:?}"
            );
        }
        assert_eq!(cloud.origins[0], [1.0, 2.0, 0.5]);
    }
    let bad = DepthView {
        name: "left",
        intrinsics: K,
        camera_to_robot: Isometry3::identity(),
        depth: &depth[1..],
        features: Features::per_pixel(&features),
    };
    let msg = back_project(&bad, &robot, 10.0, 1, &mut cloud)
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("view 'left'") && msg.contains("depth has 639 values"),
        "{msg}"
    );
}

#[test]
fn fused_features_are_exact_means_over_updates() {
    let mut map = VoxelMap::new(0.1, 2);
    // Three points in voxel (0, 0, 0), one in (1, 0, 0); then two more in (0, 0, 0).
    let a = Cloud {
        points: vec![
            [0.01, 0.02, 0.03],
            [0.05, 0.05, 0.05],
            [0.09, 0.01, 0.0],
            [0.15, 0.0, 0.0],
        ],
        features: vec![1.0, 10.0, 2.0, 20.0, 3.0, 30.0, 7.0, 70.0],
        origins: vec![[0.05, 0.05, 0.05]; 4],
        skipped: 0,
    };
    integrate(&mut map, &a, 1);
    let b = Cloud {
        points: vec![[0.02, 0.02, 0.02], [0.08, 0.08, 0.08]],
        features: vec![4.0, 40.0, 5.0, 50.0],
        origins: vec![[0.05, 0.05, 0.05]; 2],
        skipped: 0,
    };
    integrate(&mut map, &b, 2);
    let v = map.get([0, 0, 0]).unwrap();
    assert_eq!(v.count, 5);
    assert_eq!(v.feature, vec![3.0, 30.0]); // (1 + 2 + 3 + 4 + 5) / 5
    assert_eq!((v.hit_updates, v.last_seen), (2, 2));
    let w = map.get([1, 0, 0]).unwrap();
    assert_eq!(
        (w.count, w.feature.clone(), w.last_seen),
        (1, vec![7.0, 70.0], 1)
    );
}

/// Whether the segment from `a` to `b` passes through the box of voxel `k` (slab test in f64).
fn crosses(a: [f32; 3], b: [f32; 3], k: [i32; 3], size: f64) -> bool {
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for i in 0..3 {
        let (o, d) = (f64::from(a[i]), f64::from(b[i]) - f64::from(a[i]));
        let (lo, hi) = (f64::from(k[i]) * size, f64::from(k[i] + 1) * size);
        if d == 0.0 {
            if o < lo || o >= hi {
                return false;
            }
            continue;
        }
        let (ta, tb) = ((lo - o) / d, (hi - o) / d);
        t0 = t0.max(ta.min(tb));
        t1 = t1.min(ta.max(tb));
    }
    t0 < t1
}

#[test]
fn rays_free_exactly_the_voxels_their_segment_crosses() {
    use glam_engine::tensor::random::uniform;
    let r = uniform(21, "rays", 300 * 6, 1.0);
    let size = 0.1f32;
    for c in r.chunks(6) {
        let origin = [c[0] * 2.0, c[1] * 2.0, 1.0 + c[2] * 0.5];
        let point = [c[3] * 2.0, c[4] * 2.0, 1.0 + c[5] * 0.5];
        let mut map = VoxelMap::new(size, 1);
        let cloud = Cloud {
            points: vec![point],
            features: vec![1.0],
            origins: vec![origin],
            skipped: 0,
        };
        integrate(&mut map, &cloud, 1);
        // One ray per hit voxel, to its centre.
        let end = map.key(point);
        let centre = end.map(|k| (k as f32 + 0.5) * size);
        let start = map.key(origin);
        let mut want = vec![];
        for x in start[0].min(end[0])..=start[0].max(end[0]) {
            for y in start[1].min(end[1])..=start[1].max(end[1]) {
                for z in start[2].min(end[2])..=start[2].max(end[2]) {
                    let k = [x, y, z];
                    if k != end && crosses(origin, centre, k, f64::from(size)) {
                        want.push(k);
                    }
                }
            }
        }
        let free: Vec<[i32; 3]> = map
            .iter()
            .filter(|(k, _)| map.occupancy(**k) == Occupancy::Free)
            .map(|(k, _)| *k)
            .collect();
        assert_eq!(free, want, "ray from {origin:?} to {centre:?}");
        assert_eq!(map.occupancy(end), Occupancy::Occupied);
    }
}

#[test]
fn rays_free_the_voxels_before_a_wall() {
    // A camera at the origin looking along +x (z forward rotated onto x) at a wall 1.05 m away.
    let rot = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f32::consts::FRAC_PI_2);
    let view_k = Intrinsics {
        fx: 10.0,
        fy: 10.0,
        cx: 0.0,
        cy: 0.0,
        width: 1,
        height: 1,
    };
    let depth = [1.05f32];
    let view = DepthView {
        name: "front",
        intrinsics: view_k,
        camera_to_robot: Isometry3::from_parts(Translation3::new(0.0, 0.0, 0.0), rot),
        depth: &depth,
        features: Features::per_pixel(&[1.0]),
    };
    let mut cloud = Cloud::default();
    back_project(&view, &Isometry3::identity(), 5.0, 1, &mut cloud).unwrap();
    let p = cloud.points[0];
    assert!(
        (p[0] - 1.05).abs() < 1e-5 && p[1].abs() < 1e-5 && p[2].abs() < 1e-5,
        "{p:?}"
    );
    let mut map = VoxelMap::new(0.1, 1);
    integrate(&mut map, &cloud, 1);
    assert_eq!(map.occupancy([10, 0, 0]), Occupancy::Occupied);
    for x in 0..10 {
        assert_eq!(
            map.occupancy([x, 0, 0]),
            Occupancy::Free,
            "voxel {x} on the ray"
        );
    }
    assert_eq!(map.occupancy([11, 0, 0]), Occupancy::Unknown);
    assert_eq!(map.occupancy([5, 1, 0]), Occupancy::Unknown);
}

#[test]
fn tokens_are_coarsened_ordered_cut_and_padded() {
    let mut map = VoxelMap::new(0.1, 1);
    // Occupied voxels at x = 0.05, 0.15 (one token voxel of 0.2 m) and at x = 1.05.
    let cloud = Cloud {
        points: vec![
            [0.05, 0.05, 0.05],
            [0.15, 0.05, 0.05],
            [0.15, 0.06, 0.05],
            [1.05, 0.05, 0.05],
        ],
        features: vec![1.0, 2.0, 3.0, 9.0],
        origins: vec![[0.0, 0.0, 0.0]; 4],
        skipped: 0,
    };
    integrate(&mut map, &cloud, 1);
    let step = map_tokens(&map, 0.2);
    // Token (0,0,0): mean of points 1, 2, 3 = 2; token (5,0,0): 9.
    assert_eq!(step.centers, vec![[0.1, 0.1, 0.1], [1.1, 0.1, 0.1]]);
    assert_eq!(step.features, vec![2.0, 9.0]);

    let far_first = StepTokens {
        centers: vec![[3.1, 0.1, 0.1], [-0.3, 0.1, 0.1], [1.1, 0.1, 0.1]],
        features: vec![30.0, -3.0, 11.0],
        frontier: vec![],
    };
    let mut hist = TokenHistory::new(3, 2, 0.2, 1, TokenPolicy::Nearest);
    hist.push(step);
    hist.push(far_first);
    let inputs = hist.assemble(&Isometry3::identity());
    // Step 0 was never recorded: padding. Step 1 has 2 tokens. Step 2 keeps the 2 nearest of 3.
    assert_eq!(inputs.mask, vec![false, false, true, true, true, true]);
    assert_eq!(inputs.coords[2..4], [[0, 0, 0], [5, 0, 0]]);
    assert_eq!(inputs.coords[4..6], [[-2, 0, 0], [5, 0, 0]]); // |-2| < 5 < 15: 3.1 m is cut
    assert_eq!(inputs.features[2..6], [2.0, 9.0, -3.0, 11.0]);
    // A robot 1 m along x and turned by 90 degrees sees the same tokens in its own frame.
    let robot = Isometry3::from_parts(
        Translation3::new(1.0, 0.0, 0.0),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f32::consts::FRAC_PI_2),
    );
    let turned = hist.assemble(&robot);
    // World (1.1, 0.1) is robot (0.1, -0.1): token voxel (0, -1, 0).
    assert!(
        turned.coords[2..6].contains(&[0, -1, 0]),
        "{:?}",
        turned.coords
    );
}

#[test]
fn save_then_load_is_identical_and_bad_files_are_errors() {
    use glam_engine::memory::{LandmarkMemory, Memory, PlaceGraph};
    let mut voxels = VoxelMap::new(0.1, 3);
    let n = 200;
    let points: Vec<[f32; 3]> = (0..n)
        .map(|i| {
            [
                (i % 7) as f32 * 0.13,
                (i % 5) as f32 * 0.11,
                (i % 3) as f32 * 0.2,
            ]
        })
        .collect();
    let cloud = Cloud {
        features: (0..n * 3).map(|i| (i as f32).sin()).collect(),
        origins: vec![[0.0, 0.0, 1.0]; n],
        points,
        skipped: 0,
    };
    integrate(&mut voxels, &cloud, 4);
    let mut landmarks = LandmarkMemory::new(0.5, 0.5, 3);
    landmarks.observe(
        &[
            detection("tv_monitor", [1.0, 2.0, 0.5], 0.25, 0.7),
            detection("bed", [4.0, 0.0, 0.0], -1.0, 0.4),
        ],
        |_| true,
        4,
    );
    let mut places = PlaceGraph::new(1.0);
    places.visit([0.0, 0.0, 0.0], &[0], 4, &voxels);
    places.visit([1.5, 0.0, 0.0], &[1], 5, &voxels);
    let memory = Memory::from_parts(voxels, landmarks, places);
    let path = std::env::temp_dir().join(format!("glam-memory-{}.bin", std::process::id()));
    memory.save(&path).unwrap();
    assert_eq!(Memory::load(&path).unwrap(), memory);
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() - 9]).unwrap();
    let msg = Memory::load(&path).unwrap_err().to_string();
    assert!(msg.contains("truncated"), "{msg}");
    let mut flipped = bytes.clone();
    flipped[40] ^= 0x10;
    std::fs::write(&path, &flipped).unwrap();
    let msg = Memory::load(&path).unwrap_err().to_string();
    assert!(
        msg.contains("checksum") && msg.contains(&*path.to_string_lossy()),
        "{msg}"
    );
    std::fs::write(&path, b"not a memory").unwrap();
    assert!(Memory::load(&path)
        .unwrap_err()
        .to_string()
        .contains("bad magic"));
    // Fields that parse but cannot be, with the checksum mended: each is named.
    assert_eq!(memory.places.edges.iter().collect::<Vec<_>>(), [&(0, 1)]);
    let edited = |at: usize, with: &[u8]| {
        let mut b = bytes.clone();
        b[at..at + with.len()].copy_from_slice(with);
        let n = b.len() - 4;
        let crc = crc32fast::hash(&b[..n]);
        b[n..].copy_from_slice(&crc.to_le_bytes());
        std::fs::write(&path, &b).unwrap();
        Memory::load(&path).unwrap_err().to_string()
    };
    // After the magic and the version: the voxel size.
    let msg = edited(12, &0f32.to_le_bytes());
    assert!(
        msg.contains("voxel size 0, expected a positive number"),
        "{msg}"
    );
    let msg = edited(12, &f32::NAN.to_le_bytes());
    assert!(msg.contains("non-finite number NaN at byte 12"), "{msg}");
    // The file ends with the last place edge's two ends, then the checksum.
    let msg = edited(bytes.len() - 12, &7u64.to_le_bytes());
    assert!(
        msg.contains("place edge (0, 7), but there are 2 places"),
        "{msg}"
    );
}

fn detection(
    category: &str,
    at: [f32; 3],
    feature: f32,
    confidence: f32,
) -> glam_engine::perception::Detection {
    // Two points symmetric about `at`, so the centroid is `at`.
    let points = vec![[at[0] - 0.1, at[1], at[2]], [at[0] + 0.1, at[1], at[2]]];
    glam_engine::perception::Detection {
        category: category.into(),
        points,
        feature: vec![feature],
        confidence,
    }
}

#[test]
fn landmarks_are_added_fused_and_forgotten() {
    use glam_engine::memory::LandmarkMemory;
    let mut mem = LandmarkMemory::new(0.5, 0.5, 2);
    let everywhere = |_: [f32; 3]| true;
    let u = mem.observe(
        &[
            detection("chair", [1.0, 0.0, 0.0], 2.0, 0.5),
            detection("plant", [3.0, 0.0, 0.0], 5.0, 0.8),
        ],
        everywhere,
        1,
    );
    assert_eq!((u.added.len(), u.fused.len()), (2, 0));
    // The same chair 0.2 m away fuses; a chair 2 m away is another chair.
    let u = mem.observe(
        &[
            detection("chair", [1.2, 0.0, 0.0], 4.0, 0.5),
            detection("chair", [3.2, 0.0, 0.0], 1.0, 0.9),
        ],
        everywhere,
        2,
    );
    assert_eq!((u.added.len(), u.fused.len()), (1, 1));
    let chair = mem.get(u.fused[0]).unwrap().clone();
    assert!((chair.centroid[0] - 1.1).abs() < 1e-6);
    assert_eq!(
        (
            chair.feature.clone(),
            chair.observations,
            chair.first_seen,
            chair.last_seen
        ),
        (vec![3.0], 2, 1, 2)
    );
    assert!((chair.confidence - 0.75).abs() < 1e-6); // 1 - 0.5 * 0.5
    assert_eq!(
        chair.extent,
        [[1.0f32 - 0.1, 0.0, 0.0], [1.2f32 + 0.1, 0.0, 0.0]]
    );
    // The plant was visible but missed at step 2; missed again at step 3: dropped (limit 2).
    let plant = mem
        .landmarks
        .iter()
        .find(|l| l.category == "plant")
        .unwrap()
        .id;
    assert_eq!(mem.get(plant).unwrap().missed, 1);
    let only_far = |c: [f32; 3]| c[0] > 2.5;
    let u = mem.observe(
        &[detection("chair", [3.2, 0.0, 0.0], 1.0, 0.9)],
        only_far,
        3,
    );
    assert_eq!(u.dropped, vec![plant]);
    // The first chair was not visible at step 3, so it was not penalised.
    assert_eq!(mem.get(chair.id).map(|l| l.missed), Some(0));
}

#[test]
fn places_every_spacing_with_consecutive_and_visible_edges() {
    use glam_engine::memory::PlaceGraph;
    let mut map = VoxelMap::new(0.1, 1);
    // A wall of occupied voxels at y = 1.0 between the corridor y = 0 and a place at y = 2.
    let wall: Vec<[f32; 3]> = (0..40)
        .map(|i| [i as f32 * 0.1 + 0.05, 1.05, 0.05])
        .collect();
    let cloud = Cloud {
        features: vec![1.0; wall.len()],
        origins: wall.iter().map(|p| [p[0], 0.05, 0.05]).collect(),
        points: wall,
        skipped: 0,
    };
    integrate(&mut map, &cloud, 1);
    let mut graph = PlaceGraph::new(1.0);
    let a = graph.visit([0.05, 0.05, 0.05], &[7], 1, &map);
    assert_eq!(
        graph.visit([0.5, 0.05, 0.05], &[8], 2, &map),
        a,
        "within 1 m: the same place"
    );
    let b = graph.visit([1.55, 0.05, 0.05], &[], 3, &map);
    let c = graph.visit([1.55, 2.05, 0.05], &[], 4, &map);
    assert_eq!(graph.places.len(), 3);
    assert!(
        graph.edges.contains(&(a, b)) && graph.edges.contains(&(b, c)),
        "consecutive places are linked"
    );
    assert!(!graph.edges.contains(&(a, c)), "the wall hides c from a");
    assert_eq!(
        graph.places[a]
            .landmarks
            .iter()
            .copied()
            .collect::<Vec<_>>(),
        vec![7, 8]
    );
    assert_eq!(graph.neighbours(b), vec![a, c]);
}

#[test]
fn spatial_questions_are_answered_from_memory() {
    use glam_engine::memory::questions::{last_seen, next_to};
    use glam_engine::memory::retrieve;
    use glam_engine::memory::LandmarkMemory;
    let mut mem = LandmarkMemory::new(0.5, 0.5, 3);
    let all = |_: [f32; 3]| true;
    mem.observe(
        &[
            detection("plant", [0.0, 0.0, 0.0], 1.0, 0.9),
            detection("chair", [1.0, 0.0, 0.0], 0.0, 0.5),
            detection("sofa", [0.0, 3.0, 0.0], -1.0, 0.6),
        ],
        all,
        1,
    );
    let a = next_to(&mem, "plant", 2);
    assert_eq!(
        a.landmarks.iter().map(|&(_, d)| d).collect::<Vec<_>>(),
        vec![1.0, 3.0]
    );
    assert_eq!(
        a.text,
        "Next to the plant: a chair (1.0 m), a sofa (3.0 m)."
    );
    assert_eq!(next_to(&mem, "bed", 2).text, "I have not seen a bed.");
    let s = last_seen(&mem, "sofa", [0.0, 0.0, 0.0]);
    assert_eq!(
        s.text,
        "A sofa was last seen at step 1 at (0.0, 3.0, 0.0), 3.0 m away."
    );
    // A category match comes first; then the feature most like the goal's.
    let r = retrieve(&mem, "chair", Some(&[1.0]), 3);
    assert_eq!(mem.get(r[0].0).unwrap().category, "chair");
    assert_eq!(mem.get(r[1].0).unwrap().category, "plant");
}

#[test]
fn the_memory_renders_to_a_top_down_png() {
    use glam_engine::memory::{LandmarkMemory, Memory, PlaceGraph};
    let mut voxels = VoxelMap::new(0.1, 1);
    // A room: walls on two sides seen from the middle, so the floor between is free.
    let mut points = vec![];
    for i in 0..40 {
        points.push([i as f32 * 0.1 + 0.05, 3.05, 0.05]);
        points.push([0.05, i as f32 * 0.075 + 0.05, 0.05]);
    }
    let cloud = Cloud {
        features: vec![1.0; points.len()],
        origins: vec![[2.05, 1.55, 0.05]; points.len()],
        points,
        skipped: 0,
    };
    integrate(&mut voxels, &cloud, 1);
    let mut landmarks = LandmarkMemory::new(0.5, 0.5, 3);
    landmarks.observe(
        &[
            detection("plant", [1.0, 2.5, 0.0], 1.0, 0.9),
            detection("sofa", [3.0, 1.0, 0.0], 0.0, 0.8),
        ],
        |_| true,
        1,
    );
    let mut places = PlaceGraph::new(1.0);
    for (i, p) in [[2.05, 1.55, 0.05], [1.0, 1.5, 0.05], [1.0, 0.5, 0.05]]
        .into_iter()
        .enumerate()
    {
        places.visit(p, &[], i as u64, &voxels);
    }
    let memory = Memory::from_parts(voxels, landmarks, places);
    let path = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("memory.png");
    memory.render(&path, 50.0, None).unwrap();
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    // Voxel corners span x 0 .. 3.9 m and y 0 .. 3.0 m; one metre of margin; 50 px/m.
    assert_eq!((info.width, info.height), (295, 250));
    let pixel = |x: f32, y: f32| {
        let (px, py) = (((x + 1.0) * 50.0) as usize, ((4.0 - y) * 50.0) as usize);
        let i = (py * info.width as usize + px) * 3;
        [buf[i], buf[i + 1], buf[i + 2]]
    };
    assert_eq!(
        pixel(2.05, 3.05),
        [60, 60, 60],
        "an occupied wall voxel is dark"
    );
    assert_eq!(
        pixel(0.55, 1.05),
        [220, 220, 220],
        "the floor seen through is free"
    );
    assert_eq!(pixel(4.5, -0.5), [255, 255, 255], "unseen space is white");
    assert_eq!(pixel(2.05, 1.55), [40, 90, 220], "a place is blue");
    assert_ne!(pixel(3.0, 1.0), [255, 255, 255], "the sofa is drawn");
    // Voxels far larger than the picture are clipped to it, at a cost bounded by its pixels.
    let mut huge = VoxelMap::new(1e6, 1);
    let cloud = Cloud {
        features: vec![1.0],
        origins: vec![[0.0, 0.0, 5e6]],
        points: vec![[0.0, 0.0, 0.0]],
        skipped: 0,
    };
    integrate(&mut huge, &cloud, 1);
    let memory = Memory::from_parts(huge, LandmarkMemory::new(0.5, 0.5, 3), PlaceGraph::new(1.0));
    let start = std::time::Instant::now();
    memory.render(&path, 50.0, None).unwrap();
    assert!(start.elapsed().as_secs_f32() < 5.0, "{:?}", start.elapsed());
}

#[test]
fn an_observation_updates_voxels_landmarks_and_places() {
    use glam_engine::memory::Memory;
    // One forward camera (optical axis along robot +x) seeing a wall 2 m ahead; a chair is
    // detected in front of it.
    let k = Intrinsics {
        fx: 8.0,
        fy: 8.0,
        cx: 3.5,
        cy: 2.5,
        width: 8,
        height: 6,
    };
    // Camera z (forward) -> robot x, camera x (right) -> robot -y, camera y (down) -> robot -z.
    let axes = nalgebra::Matrix3::new(0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0);
    let look_x =
        UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(axes));
    let cam = Isometry3::from_parts(Translation3::new(0.0, 0.0, 0.0), look_x);
    let depth = vec![2.0f32; 48];
    let features = vec![0.5f32; 48];
    let front = || DepthView {
        name: "front",
        intrinsics: k,
        camera_to_robot: cam,
        depth: &depth,
        features: Features::per_pixel(&features),
    };
    let mut memory = Memory::new(
        &MemoryConfig {
            miss_limit: 2,
            ..Default::default()
        },
        1,
    );
    let chair = detection("chair", [1.5, 0.0, 0.0], 1.0, 0.8);
    let skipped = memory
        .observe(&[front()], &[chair], &Isometry3::identity(), 1, 5.0)
        .unwrap();
    assert_eq!(skipped, 0);
    assert!(!memory.voxels.is_empty());
    // Pixel (3, 2) sees the wall at robot (2, 0.125, 0.125).
    assert_eq!(
        memory
            .voxels
            .occupancy(memory.voxels.key([2.0, 0.125, 0.125])),
        Occupancy::Occupied
    );
    assert_eq!(
        memory
            .voxels
            .occupancy(memory.voxels.key([1.0, 0.06, 0.06])),
        Occupancy::Free
    );
    assert_eq!(memory.landmarks.landmarks.len(), 1);
    assert_eq!(memory.places.places.len(), 1);
    assert_eq!(memory.places.places[0].landmarks.len(), 1);
    // Next observation, from 0.1 m back: the chair is gone but would be in view: one miss.
    // Another from that place counts none (turning on a spot looks again at the same views,
    // and three such misses dropped a goal the robot stood next to); after two, dropped.
    let back = |x: f32| Isometry3::translation(-x, 0.0, 0.0);
    for step in 0..2 {
        memory
            .observe(&[front()], &[], &back(0.1), 2 + step, 5.0)
            .unwrap();
        assert_eq!(memory.landmarks.landmarks[0].missed, 1);
    }
    memory.observe(&[front()], &[], &back(0.2), 4, 5.0).unwrap();
    assert!(
        memory.landmarks.landmarks.is_empty(),
        "a moved object is forgotten"
    );
}

/// A view of random depth (some invalid) and random features on `stride`-pixel cells.
fn random_view(seed: u64, stride: usize) -> (Vec<f32>, Vec<f32>) {
    use glam_engine::tensor::random::uniform;
    let depth: Vec<f32> = uniform(seed, "depth", K.width * K.height, 1.0)
        .iter()
        .enumerate()
        .map(|(i, r)| if i % 17 == 0 { 0.0 } else { 2.0 + r })
        .collect();
    let cells = K.width.div_ceil(stride) * K.height.div_ceil(stride);
    (depth, uniform(seed, "features", cells * 5, 1.0))
}

#[test]
fn views_fuse_as_their_back_projected_points_and_patch_features_as_their_pixels() {
    let robot = Isometry3::from_parts(
        Translation3::new(0.3, -0.2, 0.1),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.7),
    );
    let cam = Isometry3::from_parts(
        Translation3::new(0.1, 0.0, 1.2),
        UnitQuaternion::from_euler_angles(-1.4, 0.1, -1.5),
    );
    // Stride 3 does not divide 32 x 20: the last cells are partial.
    let stride = 3;
    let (random_depth, patches) = random_view(5, stride);
    // A tilted plane as well, whose neighbouring pixels share voxels and cells for long runs.
    let plane: Vec<f32> = (0..K.width * K.height)
        .map(|i| 2.0 + 0.002 * (i % K.width) as f32 + 0.003 * (i / K.width) as f32)
        .collect();
    let per_pixel: Vec<f32> = (0..K.width * K.height)
        .flat_map(|i| {
            let cell = (i / K.width / stride) * K.width.div_ceil(stride) + (i % K.width) / stride;
            patches[cell * 5..(cell + 1) * 5].to_vec()
        })
        .collect();
    for (depth, smooth) in [(random_depth, false), (plane, true)] {
        let view = |features: Features<'static>| DepthView {
            name: "front",
            intrinsics: K,
            camera_to_robot: cam,
            depth: depth.clone().leak(),
            features,
        };
        let patch_view = view(Features {
            data: patches.clone().leak(),
            stride,
        });
        let pixel_view = view(Features::per_pixel(per_pixel.clone().leak()));

        let mut direct = VoxelMap::new(0.1, 5);
        let mut update = direct.fusion();
        update.add_view(&patch_view, &robot, 2.8).unwrap();
        direct.integrate(&update, 3);
        let mut cloud = Cloud::default();
        back_project(&pixel_view, &robot, 2.8, 5, &mut cloud).unwrap();
        assert_eq!(update.skipped, cloud.skipped);
        assert_eq!(cloud.skipped > 0, !smooth);
        let mut via_points = VoxelMap::new(0.1, 5);
        integrate(&mut via_points, &cloud, 3);
        // The same voxels, counts and occupancy; a run of pixels in one voxel and one cell adds
        // its feature once times its length, so the means agree to rounding.
        assert_eq!(direct.len(), via_points.len());
        for ((ka, a), (kb, b)) in direct.iter().zip(via_points.iter()) {
            assert_eq!(ka, kb);
            assert_eq!(
                (a.count, a.hit_updates, a.free_updates, a.last_seen),
                (b.count, b.hit_updates, b.free_updates, b.last_seen),
                "voxel {ka:?}"
            );
            assert_eq!(a.feature.len(), b.feature.len(), "voxel {ka:?}");
            for (x, y) in a.feature.iter().zip(&b.feature) {
                assert!(
                    (x - y).abs() <= 1e-6 * y.abs().max(1.0),
                    "voxel {ka:?}: {x} vs {y}"
                );
            }
        }
        if smooth {
            assert!(
                direct.iter().any(|(_, v)| v.count >= 6),
                "no voxel of many pixels"
            );
        }

        let bad = DepthView {
            features: Features {
                data: &patches[1..],
                stride,
            },
            ..patch_view
        };
        let msg = update.add_view(&bad, &robot, 2.8).unwrap_err().to_string();
        assert!(
            msg.contains("view 'front'") && msg.contains("expected 11 x 7 x 5 (stride 3)"),
            "{msg}"
        );
    }
}

#[test]
fn retrieval_clusters_landmarks_and_voxels_into_scored_candidate_places() {
    use glam_engine::memory::{LandmarkMemory, Memory, PlaceGraph, Retrieval};
    let mut voxels = VoxelMap::new(0.1, 2);
    // A patch of voxels whose feature is the goal's direction, around (3.05, 0.05), seen from
    // (3.05, -1); and a voxel with an orthogonal feature, which is not relevant.
    let mut points = vec![];
    let mut features = vec![];
    for i in 0..3 {
        points.push([3.05 + 0.1 * i as f32, 0.05, 0.05]);
        features.extend([0.0, 2.0]);
    }
    points.push([-2.05, 0.05, 0.05]);
    features.extend([1.0, 0.0]);
    let cloud = Cloud {
        origins: points.iter().map(|p| [p[0], -1.0, 0.05]).collect(),
        points,
        features,
        skipped: 0,
    };
    integrate(&mut voxels, &cloud, 1);
    let mut landmarks = LandmarkMemory::new(0.5, 0.5, 3);
    landmarks.observe(
        &[
            detection("chair", [0.0, 0.0, 0.0], 1.0, 0.8),
            detection("chair", [0.6, 0.0, 0.0], 1.0, 0.4),
            detection("chair", [5.0, 5.0, 0.0], 1.0, 0.6),
        ],
        |_| true,
        1,
    );
    let mut places = PlaceGraph::new(1.0);
    places.visit([0.2, 0.5, 0.0], &[], 1, &voxels);
    places.visit([3.0, -1.0, 0.0], &[], 2, &voxels);
    let memory = Memory::from_parts(voxels, landmarks, places);
    let goal = [0.0f32, 1.0];
    let how = Retrieval {
        min_similarity: 0.5,
        cluster_radius: 1.0,
        k: 5,
    };
    let c = memory.candidates("chair", Some(&goal), how);
    // The two chairs 0.6 m apart are one candidate, scored by the more confident (1 + 0.8);
    // the far chair is another (1.6); the voxel patch a third (cosine 1).
    assert_eq!(c.len(), 3, "{c:?}");
    assert!((c[0].score - 1.8).abs() < 1e-6 && c[0].landmarks.len() == 2);
    // Score-weighted: (0 * 1.8 + 0.6 * 1.4) / 3.2.
    assert!((c[0].position[0] - 0.2625).abs() < 1e-5, "{:?}", c[0]);
    assert_eq!(c[0].place, Some(0));
    assert!((c[1].score - 1.6).abs() < 1e-6 && c[1].landmarks.len() == 1);
    assert_eq!((c[2].score, c[2].voxels.len()), (1.0, 3));
    assert!((c[2].position[0] - 3.15).abs() < 1e-5);
    assert_eq!(c[2].place, Some(1));
    // Without the goal's feature, only the category counts.
    assert_eq!(memory.candidates("chair", None, how).len(), 2);
}

#[test]
fn non_finite_features_or_poses_are_reported_and_leave_the_memory_unchanged() {
    use glam_engine::memory::Memory;
    let (depth, mut features) = random_view(9, 2);
    features[(3 * K.width.div_ceil(2) + 4) * 5 + 2] = f32::NAN;
    let view = DepthView {
        name: "left",
        intrinsics: K,
        camera_to_robot: Isometry3::identity(),
        depth: &depth,
        features: Features {
            data: &features,
            stride: 2,
        },
    };
    let mut memory = Memory::new(&MemoryConfig::default(), 5);
    let before = memory.clone();
    let msg = memory
        .observe(&[view], &[], &Isometry3::identity(), 1, 10.0)
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("view 'left'") && msg.contains("feature 2 of cell (4, 3) is NaN"),
        "{msg}"
    );
    assert_eq!(memory, before, "nothing was integrated");
    let (depth, features) = random_view(9, 1);
    let view = DepthView {
        name: "front",
        intrinsics: K,
        camera_to_robot: Isometry3::identity(),
        depth: &depth,
        features: Features::per_pixel(&features),
    };
    let bad = Isometry3::from_parts(
        Translation3::new(f32::INFINITY, 0.0, 0.0),
        UnitQuaternion::identity(),
    );
    let msg = memory
        .observe(&[view], &[], &bad, 1, 10.0)
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("view 'front'") && msg.contains("pose is not finite"),
        "{msg}"
    );
}

/// The nearest tokens in a robot's frame, found by transforming only the points near enough,
/// are those of transforming every point and sorting, on random clouds (on a lattice, so that
/// many points tie), frames, limits and predicates.
#[test]
fn the_nearest_tokens_in_a_frame_are_those_of_a_full_sort() {
    use glam_engine::tensor::random::uniform;
    use glam_engine::tokens::select_tokens;
    use glam_engine::tokens::{frame_coords, nearest_in_frame};
    for seed in 0..60u64 {
        let n = 1 + (seed as usize * 37) % 400;
        let u = uniform(seed, "points", n * 3, 1.0);
        let size = [0.1f32, 0.25][seed as usize % 2];
        // Half the clouds on the token lattice's centres, the others anywhere.
        let centers: Vec<[f32; 3]> = u
            .chunks(3)
            .map(|p| {
                let c = [p[0] * 8.0, p[1] * 8.0, p[2] * 2.0];
                if seed % 2 == 0 {
                    c.map(|v| ((v / size).floor() + 0.5) * size)
                } else {
                    c
                }
            })
            .collect();
        let g = uniform(seed, "frame", 3, 1.0);
        let frame = Isometry3::from_parts(
            Translation3::new(g[0] * 5.0, g[1] * 5.0, 0.0),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), g[2] * 3.2),
        );
        let limit = [1usize, 16, 64, 500][seed as usize % 4];
        let keep_index = |i: usize| seed % 3 != 0 || i % 3 != 1;
        let bound = [4i32, 128][seed as usize % 2];
        let keep_coords = |c: [i32; 3]| c.iter().all(|v| v.abs() <= bound);
        let coords = frame_coords(&centers, &frame, size);
        let valid: Vec<bool> = (0..n)
            .map(|i| keep_index(i) && keep_coords(coords[i]))
            .collect();
        let want: Vec<(usize, [i32; 3])> = select_tokens(&coords, &valid, Some(limit))
            .into_iter()
            .map(|i| (i, coords[i]))
            .collect();
        let got = nearest_in_frame(&centers, &frame, size, limit, keep_index, keep_coords);
        assert_eq!(got, want, "seed {seed}: {n} points, limit {limit}");
    }
}
