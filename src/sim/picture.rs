//! Pictures of the simulator: an episode from above (rooms, walls, objects labelled, goal
//! instances and success places, the path walked, marks such as subgoals, start and end) and a
//! step's four views (RGB, depth, instances).

use std::path::Path;

use crate::picture::{colour, Canvas};
use crate::robot::CameraFrame;

use super::grid::NavGrid;
use super::scene::{Scene, FIRST_OBJECT};
use super::{GoalMap, RoomType, SimError};

fn room_colour(kind: RoomType) -> [u8; 3] {
    match kind {
        RoomType::LivingRoom => [250, 240, 215],
        RoomType::Bedroom => [225, 235, 250],
        RoomType::Bathroom => [215, 245, 245],
        RoomType::Kitchen => [250, 228, 228],
        RoomType::Office => [235, 245, 220],
        RoomType::Corridor => [238, 238, 238],
    }
}

/// Writes the top-down picture of an episode at `ppm` pixels per metre.
pub fn episode_png(
    path: &Path,
    scene: &Scene,
    grid: &NavGrid,
    goal: Option<(&GoalMap, &[u32])>,
    walked: &[[f32; 2]],
    marks: &[[f32; 2]],
    ppm: f32,
) -> Result<(), SimError> {
    let margin = 0.5;
    let (w, h) = (
        ((scene.size[0] + 2.0 * margin) * ppm).ceil() as usize,
        ((scene.size[1] + 2.0 * margin) * ppm).ceil() as usize,
    );
    let mut c = Canvas::new(w, h, [255; 3]);
    let px = |x: f32, y: f32| {
        (
            ((x + margin) * ppm) as i64,
            ((scene.size[1] + margin - y) * ppm) as i64,
        )
    };
    for r in &scene.rooms {
        c.rect(
            px(r.min[0], r.min[1]),
            px(r.max[0], r.max[1]),
            room_colour(r.kind),
        );
    }
    if let Some((goal, _)) = goal {
        for (cell, _) in goal.success.iter().enumerate().filter(|(_, s)| **s) {
            let p = grid.centre(cell);
            let (x, y) = px(p[0], p[1]);
            c.set(x, y, [150, 230, 150]);
        }
    }
    for wall in &scene.walls {
        c.rect(
            px(wall.min[0], wall.min[1]),
            px(wall.max[0], wall.max[1]),
            [70, 70, 70],
        );
    }
    let goals = goal.map_or(&[][..], |g| g.1);
    for o in &scene.objects {
        let (a, b) = (
            px(o.bounds.min[0], o.bounds.min[1]),
            px(o.bounds.max[0], o.bounds.max[1]),
        );
        if goals.contains(&o.id) {
            c.rect((a.0 - 2, a.1 + 2), (b.0 + 2, b.1 - 2), [220, 30, 30]);
        }
        c.rect(a, b, colour(o.category));
    }
    for r in &scene.rooms {
        let (x, y) = px(r.min[0] + 0.15, r.max[1] - 0.15);
        c.text(x, y, r.kind.name(), [120, 120, 120]);
    }
    for o in &scene.objects {
        let (x, y) = px(o.bounds.min[0], o.bounds.max[1]);
        c.text(x, y - 12, o.category, [0, 0, 0]);
    }
    for pair in walked.windows(2) {
        let (a, b) = (px(pair[0][0], pair[0][1]), px(pair[1][0], pair[1][1]));
        c.line(a, b, [30, 60, 220]);
    }
    for m in marks {
        let (x, y) = px(m[0], m[1]);
        c.line((x - 4, y - 4), (x + 4, y + 4), [230, 130, 0]);
        c.line((x - 4, y + 4), (x + 4, y - 4), [230, 130, 0]);
    }
    if let (Some(s), Some(e)) = (walked.first(), walked.last()) {
        let (x, y) = px(s[0], s[1]);
        c.fill(x, y, 4, [20, 170, 40]);
        let (x, y) = px(e[0], e[1]);
        c.fill(x, y, 4, [220, 30, 30]);
    }
    c.save(path).map_err(|e| SimError::file(path, e))
}

/// Writes the four views side by side: RGB on top, depth (near dark, far light, unmeasured
/// red) in the middle, instances by colour below.
pub fn views_png(path: &Path, scene: &Scene, frames: &[CameraFrame]) -> Result<(), SimError> {
    let (fw, fh) = frames
        .first()
        .map_or((1, 1), |f| (f.intrinsics.width, f.intrinsics.height));
    let gap = 4;
    let mut c = Canvas::new(frames.len() * (fw + gap), 3 * (fh + gap), [255; 3]);
    for (k, f) in frames.iter().enumerate() {
        let x0 = (k * (fw + gap)) as i64;
        for v in 0..fh {
            for u in 0..fw {
                let i = v * fw + u;
                let (x, y) = (x0 + u as i64, v as i64);
                c.set(x, y, [f.rgb[i * 3], f.rgb[i * 3 + 1], f.rgb[i * 3 + 2]]);
                let d = f.depth[i];
                let g = if d > 0.0 {
                    (255.0 * (d / 8.0).min(1.0)) as u8
                } else {
                    0
                };
                c.set(
                    x,
                    y + (fh + gap) as i64,
                    if d > 0.0 { [g, g, g] } else { [200, 0, 0] },
                );
                let id = f.instances.as_ref().map_or(0, |ids| ids[i]);
                let col = if id >= FIRST_OBJECT {
                    colour(scene.class_of(id))
                } else {
                    [40 * id as u8, 40 * id as u8, 40 * id as u8]
                };
                c.set(x, y + 2 * (fh + gap) as i64, col);
            }
        }
        c.text(x0 + 2, 2, &f.name, [255, 255, 255]);
    }
    c.save(path).map_err(|e| SimError::file(path, e))
}
