//! One full memory update (four RGB-D views at 640 x 480, D_f = 64) and map-token extraction,
//! on one thread, median of runs. The back-projected points are also written to
//! target/memory_bench_points.bin (f32 xyz) for `scripts/bench_open3d.py`, which times Open3D's
//! voxel down-sampling of the same points on the same machine.
//!
//! `RAYON_NUM_THREADS=1 cargo bench --bench memory` (GLAM_BENCH_RUNS to change the run count).

use std::time::Instant;

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

use glam::memory::{
    back_project, fuse_segments, map_tokens, segment_points, Cloud, DepthView, Intrinsics, VoxelMap,
};
use glam::tensor::random::uniform;

const W: usize = 640;
const H: usize = 480;
const D_F: usize = 64;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Depth of a 6 m x 5 m x 2.5 m room seen from its middle by a camera looking along `yaw`.
fn room_depth(k: &Intrinsics, yaw: f32) -> Vec<f32> {
    let mut d = vec![0.0f32; W * H];
    for v in 0..H {
        for u in 0..W {
            // Ray in robot frame: forward x, left y, up z.
            let (x, y, z) = (1.0, -(u as f32 - k.cx) / k.fx, -(v as f32 - k.cy) / k.fy);
            let (c, s) = (yaw.cos(), yaw.sin());
            let (wx, wy) = (c * x - s * y, s * x + c * y);
            let t = [
                (3.0 / wx.abs()),
                (2.5 / wy.abs()),
                if z > 0.0 { 1.5 / z } else { 1.0 / -z },
            ];
            d[v * W + u] = t.iter().cloned().fold(f32::INFINITY, f32::min);
        }
    }
    d
}

fn main() {
    let runs: usize = std::env::var("GLAM_BENCH_RUNS")
        .ok()
        .and_then(|r| r.parse().ok())
        .unwrap_or(5);
    let k = Intrinsics {
        fx: 320.0,
        fy: 320.0,
        cx: 319.5,
        cy: 239.5,
        width: W,
        height: H,
    };
    let axes = Matrix3::new(0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0);
    let forward = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(axes));
    let yaws = [0.0f32, 0.5, 1.0, 1.5].map(|q| q * std::f32::consts::PI);
    let depths: Vec<Vec<f32>> = yaws.iter().map(|&y| room_depth(&k, y)).collect();
    let features: Vec<Vec<f32>> = (0..4)
        .map(|i| uniform(i, "features", W * H * D_F, 1.0))
        .collect();
    let cams: Vec<Isometry3<f32>> = yaws
        .iter()
        .map(|&y| {
            Isometry3::from_parts(
                Translation3::new(0.0, 0.0, 1.0),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), y) * forward,
            )
        })
        .collect();
    let robot = Isometry3::identity();
    let (mut t_proj, mut t_fuse, mut t_integrate, mut t_tokens) = (vec![], vec![], vec![], vec![]);
    let mut points = 0;
    for r in 0..runs + 1 {
        let mut map = VoxelMap::new(0.1, D_F);
        let t = Instant::now();
        let mut cloud = Cloud::default();
        for i in 0..4 {
            let view = DepthView {
                name: "view",
                intrinsics: k,
                camera_to_robot: cams[i],
                depth: &depths[i],
                features: &features[i],
            };
            back_project(&view, &robot, 10.0, D_F, &mut cloud).expect("back-projection");
        }
        let a = t.elapsed().as_secs_f64();
        let seg = segment_points(&cloud.points, map.voxel_size);
        let sums = fuse_segments(&cloud.features, D_F, &seg);
        let b = t.elapsed().as_secs_f64();
        map.integrate(&cloud, &seg, &sums, 1);
        let c = t.elapsed().as_secs_f64();
        let tokens = map_tokens(&map, 0.2);
        let d = t.elapsed().as_secs_f64();
        assert!(!tokens.centers.is_empty() && cloud.skipped == 0);
        points = cloud.points.len();
        if r == 0 {
            let bytes: Vec<u8> = cloud
                .points
                .iter()
                .flat_map(|p| p.iter().flat_map(|v| v.to_le_bytes()))
                .collect();
            std::fs::write("target/memory_bench_points.bin", bytes).expect("write points");
            eprintln!(
                "{points} points, {} voxels, {} tokens",
                map.len(),
                tokens.centers.len()
            );
            continue;
        }
        t_proj.push(a);
        t_fuse.push(b - a);
        t_integrate.push(c - b);
        t_tokens.push(d - c);
    }
    let ms = |v: Vec<f64>| median(v) * 1e3;
    let (p, f, i, tk) = (ms(t_proj), ms(t_fuse), ms(t_integrate), ms(t_tokens));
    println!("| step | median (ms) |\n|---|---|");
    println!("| back-projection, 4 x {W} x {H} | {p:.1} |\n| group by voxel + fuse {D_F}-d features | {f:.1} |\n| integrate (means, occupancy rays) | {i:.1} |\n| map tokens | {tk:.1} |\n| one full update | {:.1} |", p + f + i);
    println!(
        "{}",
        serde_json::json!({ "points": points, "back_projection_ms": p, "segment_fuse_ms": f, "integrate_ms": i, "tokens_ms": tk, "update_ms": p + f + i, "runs": runs })
    );
}
