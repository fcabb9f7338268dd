//! One full memory update (four RGB-D views at 640 x 480, D_f = 64) and map-token extraction,
//! on one thread, median of runs, into an empty map and into one that holds the room already:
//! with one feature per pixel, and with features on 8-pixel patches as a ViT encoder gives them.
//! Beside them, the ceiling of the per-pixel case: one pass reading the features' bytes. The
//! back-projected points are written to target/memory_bench_points.bin (f32 xyz) for
//! `scripts/bench_open3d.py`, which times Open3D's voxel down-sampling of the same points on the
//! same machine; the same job here (mean xyz per 0.1 m voxel) is timed as "down-sample".
//!
//! `cargo bench --bench memory` (GLAM_BENCH_RUNS to change the run count).

use std::time::Instant;

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

use glam_engine::memory::{Fusion, VoxelMap};
use glam_engine::perception::{back_project, Cloud, DepthView, Features};
use glam_engine::robot::Intrinsics;
use glam_engine::tensor::random::uniform;
use glam_engine::tokens::map_tokens;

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
    let per_pixel: Vec<Vec<f32>> = (0..4)
        .map(|i| uniform(i, "features", W * H * D_F, 1.0))
        .collect();
    let patch: Vec<Vec<f32>> = (0..4)
        .map(|i| uniform(i, "patch", (W / 8) * (H / 8) * D_F, 1.0))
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
    let views = |features: &'static [Vec<f32>], stride: usize| -> Vec<DepthView<'_>> {
        (0..4)
            .map(|i| DepthView {
                name: "view",
                intrinsics: k,
                camera_to_robot: cams[i],
                depth: &depths[i],
                features: Features {
                    data: &features[i],
                    stride,
                },
            })
            .collect()
    };
    let (per_pixel, patch): (&'static [Vec<f32>], &'static [Vec<f32>]) =
        (per_pixel.leak(), patch.leak());
    let cases = [
        ("per pixel", views(per_pixel, 1)),
        ("8-px patches", views(patch, 8)),
    ];

    let mut cloud = Cloud::default();
    for v in &cases[0].1 {
        back_project(v, &robot, 10.0, D_F, &mut cloud).expect("back-projection");
    }
    let bytes: Vec<u8> = cloud
        .points
        .iter()
        .flat_map(|p| p.iter().flat_map(|v| v.to_le_bytes()))
        .collect();
    std::fs::write("target/memory_bench_points.bin", bytes).expect("write points");
    let xyz = Cloud {
        features: cloud.points.iter().flatten().copied().collect(),
        points: cloud.points,
        origins: cloud.origins,
        skipped: 0,
    };
    drop(cloud.features);

    let time = |f: &mut dyn FnMut()| -> f64 {
        f();
        let mut t: Vec<f64> = (0..runs)
            .map(|_| {
                let t = Instant::now();
                f();
                t.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        median(std::mem::take(&mut t))
    };
    let mut rows = vec![];
    let mut json = serde_json::Map::new();
    json.insert("points".into(), xyz.points.len().into());
    for (name, views) in &cases {
        let (mut fuse, mut integrate) = (vec![], vec![]);
        let mut map = VoxelMap::new(0.1, D_F);
        // Steady state: one update's buffers serve the next.
        let mut update = map.fusion();
        for _ in 0..runs + 1 {
            map = VoxelMap::new(0.1, D_F);
            let t = Instant::now();
            update.clear();
            for v in views {
                update.add_view(v, &robot, 10.0).expect("fusion");
            }
            let a = t.elapsed().as_secs_f64() * 1e3;
            map.integrate(&update, 1);
            fuse.push(a);
            integrate.push(t.elapsed().as_secs_f64() * 1e3 - a);
        }
        let (f, i) = (median(fuse[1..].to_vec()), median(integrate[1..].to_vec()));
        // The same views again, into a map that holds the room from the first update: what a
        // robot's next step looks like, with no voxel new.
        let again = median(
            (0..runs + 1)
                .map(|_| {
                    let mut room = map.clone();
                    let t = Instant::now();
                    update.clear();
                    for v in views {
                        update.add_view(v, &robot, 10.0).expect("fusion");
                    }
                    room.integrate(&update, 2);
                    t.elapsed().as_secs_f64() * 1e3
                })
                .skip(1)
                .collect(),
        );
        rows.push(format!(
            "| {name}: back-project, group, sum features | {f:.1} |"
        ));
        rows.push(format!(
            "| {name}: integrate (means, occupancy rays) | {i:.1} |"
        ));
        rows.push(format!(
            "| {name}: **one full update** (into an empty map) | {:.1} |",
            f + i
        ));
        rows.push(format!(
            "| {name}: one full update of a map that holds the room | {again:.1} |"
        ));
        let key = if name.starts_with("per") {
            "per_pixel"
        } else {
            "patch8"
        };
        json.insert(format!("{key}_update_ms"), (f + i).into());
        json.insert(format!("{key}_fuse_ms"), f.into());
        json.insert(format!("{key}_integrate_ms"), i.into());
        json.insert(format!("{key}_update_known_room_ms"), again.into());
        if key == "per_pixel" {
            let tk = time(&mut || {
                std::hint::black_box(map_tokens(&map, 0.2));
            });
            eprintln!(
                "{} voxels, {} tokens",
                map.len(),
                map_tokens(&map, 0.2).centers.len()
            );
            rows.push(format!("| map tokens (0.2 m) | {tk:.1} |"));
            json.insert("tokens_ms".into(), tk.into());
        }
    }
    let read = time(&mut || {
        let s: f32 = per_pixel
            .iter()
            .map(|f| {
                f.chunks_exact(16)
                    .fold([0.0f32; 16], |mut a, c| {
                        a.iter_mut().zip(c).for_each(|(a, b)| *a += b);
                        a
                    })
                    .iter()
                    .sum::<f32>()
            })
            .sum();
        std::hint::black_box(s);
    });
    rows.push(format!(
        "| ceiling: read the per-pixel features once | {read:.1} |"
    ));
    json.insert("read_features_ms".into(), read.into());
    let down = time(&mut || {
        let mut f = Fusion::new(0.1, 3);
        f.add_cloud(&xyz).expect("cloud");
        let means: Vec<f32> = f
            .sums
            .chunks_exact(3)
            .zip(&f.counts)
            .flat_map(|(s, &n)| s.iter().map(move |v| v / n as f32))
            .collect();
        std::hint::black_box(means);
    });
    rows.push(format!(
        "| down-sample: mean xyz per 0.1 m voxel | {down:.1} |"
    ));
    json.insert("downsample_ms".into(), down.into());
    json.insert("runs".into(), runs.into());
    println!("| step | median (ms) |\n|---|---|\n{}", rows.join("\n"));
    println!("{}", serde_json::Value::Object(json));
}
